"""Session setup: one persistent XLA compilation cache shared by every test and every subprocess.

Many tests compile the same programs (the rollout, the scanner, the tuner's gradient) from new function
objects, and the CLI tests start fresh processes that compile them again. With JAX's disk cache a program
is compiled once per test session and loaded afterwards; results are those of the same executable. The
cache lives in a temporary folder made for this session and removed at its end, so no state is carried
from one session to the next. A cache folder already set in the environment is left as it is.
"""

from __future__ import annotations

import os
import shutil
import tempfile

_OWN_CACHE: list[str] = []


def pytest_configure(config):
    # Runs before any test module (and so JAX) is imported: JAX reads these variables at import.
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return
    folder = tempfile.mkdtemp(prefix="turnpoint-jax-test-cache-")
    _OWN_CACHE.append(folder)
    os.environ["JAX_COMPILATION_CACHE_DIR"] = folder
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")


def pytest_unconfigure(config):
    for folder in _OWN_CACHE:
        shutil.rmtree(folder, ignore_errors=True)
