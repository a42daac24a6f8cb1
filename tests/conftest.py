"""Shared test setup: ``tests/`` on ``sys.path`` (for ``from strategies import ...``) and
the Hypothesis profiles, chosen by the environment variable ``HYPOTHESIS_PROFILE``:
``ci`` (the default: 50 examples per property, no deadline) or ``fuzz`` (10,000)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from hypothesis import HealthCheck, settings

sys.path.insert(0, str(Path(__file__).resolve().parent))

settings.register_profile("ci", max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("fuzz", max_examples=10_000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def pytest_configure(config):
    config.addinivalue_line("markers", "fuzz: long-running property tests (make fuzz)")
