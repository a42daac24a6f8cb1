"""Small tasks for testing the runner: they sleep, fail, crash or hog memory on request."""

from __future__ import annotations

import os
import time


def sleep_task(seconds: float = 0.1, value: int = 0) -> dict:
    time.sleep(seconds)
    return {"value": value, "pid": os.getpid()}


def failing_task() -> dict:
    raise ValueError("this task always fails")


def crashing_task() -> dict:
    os._exit(9)


def memory_task(megabytes: int = 4096) -> dict:
    block = bytearray(megabytes * 2**20)
    return {"size": len(block)}
