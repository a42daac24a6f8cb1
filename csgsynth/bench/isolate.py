"""Run one task in a child process with a hard time and memory limit.

The child is a fresh interpreter (``python -m csgsynth.bench.isolate``), so a task that
crashes, leaks or hangs cannot take its caller down, and this works from inside Dask
workers (daemonic processes may not fork multiprocessing children). A task is named
``"module:function"``; it takes JSON arguments and returns a JSON-serialisable dict.
"""

from __future__ import annotations

import importlib
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field


@dataclass
class Outcome:
    """What happened to one isolated task.

    ``status`` is ``ok``, ``error`` (the task raised), ``timeout``, ``memory`` (it hit
    the memory limit) or ``crashed`` (killed by a signal or died without a result).
    """

    status: str
    value: dict | None = None
    error: str | None = None
    seconds: float = 0.0
    peak_rss_mb: float | None = None
    extra: dict = field(default_factory=dict)


def _limit_memory(limit_bytes: int | None):
    def apply():
        os.setsid()  # own process group: a timeout kills the task's children too
        if limit_bytes:
            resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))

    return apply


def run_isolated(task: str, kwargs: dict, *, time_limit: float | None = None,
                 memory_limit_mb: float | None = None, env: dict | None = None) -> Outcome:
    """Run ``task(**kwargs)`` in a child interpreter.

    Parameters
    ----------
    task : str
        ``"package.module:function"``.
    kwargs : dict
        JSON-serialisable keyword arguments.
    time_limit : float, optional
        Wall seconds before the child is killed (status ``timeout``).
    memory_limit_mb : float, optional
        Address-space limit of the child (status ``memory`` when exceeded).
    """
    with tempfile.TemporaryDirectory(prefix="csgsynth-task-") as tmp:
        request = os.path.join(tmp, "request.json")
        reply = os.path.join(tmp, "reply.json")
        with open(request, "w") as handle:
            json.dump({"task": task, "kwargs": kwargs}, handle)
        limit = int(memory_limit_mb * 2**20) if memory_limit_mb else None
        start = time.perf_counter()
        proc = subprocess.Popen(
            [sys.executable, "-m", "csgsynth.bench.isolate", request, reply],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, preexec_fn=_limit_memory(limit),
            env={**os.environ, **(env or {})},
        )
        try:
            _, stderr = proc.communicate(timeout=time_limit)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.communicate()
            return Outcome("timeout", error=f"killed after {time_limit:g} s", seconds=time.perf_counter() - start)
        seconds = time.perf_counter() - start
        tail = stderr.decode("utf-8", "replace").strip().splitlines()[-3:]
        if not os.path.exists(reply):
            status = "memory" if any("MemoryError" in line for line in tail) else "crashed"
            return Outcome(status, error=f"exit code {proc.returncode}: {' | '.join(tail)}", seconds=seconds)
        with open(reply) as handle:
            data = json.load(handle)
        status = data["status"]
        if status == "error" and "MemoryError" in (data.get("error") or ""):
            status = "memory"
        return Outcome(status, data.get("value"), data.get("error"), seconds, data.get("peak_rss_mb"))


def _child(request_path: str, reply_path: str) -> None:
    with open(request_path) as handle:
        request = json.load(handle)
    module_name, _, func_name = request["task"].partition(":")
    try:
        func = getattr(importlib.import_module(module_name), func_name)
        value, status, error = func(**request["kwargs"]), "ok", None
    except MemoryError:
        value, status, error = None, "memory", "MemoryError"
    except Exception as exc:  # the task's failure is data for the caller
        value, status, error = None, "error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}"
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    tmp = reply_path + ".tmp"
    with open(tmp, "w") as handle:
        json.dump({"status": status, "value": value, "error": error, "peak_rss_mb": peak}, handle)
    os.replace(tmp, reply_path)


if __name__ == "__main__":
    _child(sys.argv[1], sys.argv[2])
