"""Session setup: one persistent XLA compilation cache shared by every test and every subprocess.

Many tests compile the same programs (the rollout, the scanner, the tuner's gradient) from new function
objects, and the CLI tests start fresh processes that compile them again. With JAX's disk cache a program
is compiled once per test session and loaded afterwards; results are those of the same executable. The
cache lives in a temporary folder made for this session and removed at its end, so no state is carried
from one session to the next. A cache folder already set in the environment is left as it is.

Hypothesis runs under the ``repeatable`` profile below.

The suite runs on two pytest-xdist workers, a test file at a time (``addopts`` in pyproject.toml). The
files that take longest are collected first, so that the two workers finish at about the same time
instead of one running the slowest file alone at the end.
"""

from __future__ import annotations

import gc
import os
import shutil
import tempfile

import pytest
from hypothesis import HealthCheck, settings

# Property tests draw the same examples on every run (derandomize), keep no example database between
# runs, and have no time limit per example: the suite gives the same verdict on a fast machine and on a
# loaded one. `pytest --hypothesis-profile=explore` draws new examples each run, for looking for bugs.
_NO_CLOCK = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow]}
settings.register_profile("repeatable", derandomize=True, database=None, **_NO_CLOCK)
settings.register_profile("explore", max_examples=500, **_NO_CLOCK)
settings.load_profile("repeatable")

_OWN_CACHE: list[str] = []

# Test files by their running time on the 2-core development machine under two workers, longest first
# (a whole run's time per test, summed per file, 2026-12-24); the others follow in their usual order.
# Only the order changes, never which tests run.
_LONGEST_FIRST = (
    "test_tuning_improves.py",
    "test_optimise.py",
    "test_sharding.py",
    "test_notebooks.py",
    "test_estimators.py",
    "test_tuner_gradient.py",
    "test_rollout.py",
    "test_noise.py",
    "test_determinism.py",
    "test_margins.py",
    "test_segment_window.py",
    "test_demo.py",
    "test_raycast.py",
    "test_nans.py",
    "test_baselines.py",
    "test_golden.py",
    "test_turning_point.py",
    "test_lyapunov_rollouts.py",
    "test_smoothness.py",
    "test_resume.py",
    "test_env.py",
    "test_wide_scan.py",
    "test_cli.py",
    "test_api_inputs.py",
    "test_compare.py",
    "test_figures.py",
    "test_bench.py",
    "test_numpy_reference.py",
    "test_compile_cache.py",
    "test_cli_inputs.py",
    "test_control.py",
    "test_corners.py",
    "test_evaluate.py",
)


def pytest_configure(config):
    # Runs before any test module (and so JAX) is imported: JAX reads these variables at import.
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return
    folder = tempfile.mkdtemp(prefix="turnpoint-jax-test-cache-")
    _OWN_CACHE.append(folder)
    os.environ["JAX_COMPILATION_CACHE_DIR"] = folder
    # Every program, however quick to compile: after each file's in-memory caches are dropped (below),
    # the many small ones (single operations of eager code, a few milliseconds each) load from disk
    # instead of compiling again. On test_margins, test_raycast and test_corners in one process, user
    # CPU time was 115 s against 138 s with a 0.2 s floor, and 140 s against 154 s run again the other way
    # round (2026-12-24); over the whole suite the change was smaller than the machine's day-to-day noise.
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")


def pytest_unconfigure(config):
    for folder in _OWN_CACHE:
        shutil.rmtree(folder, ignore_errors=True)


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(_LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: file order kept within


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop JAX's in-memory caches (traced and compiled programs) after each test file.

    A worker runs many files, and their programs add up (a worker held 4.3 GB by the end). A program a
    later file needs again is loaded from the session's compilation cache on disk instead. The freed
    memory is then handed back to the system (glibc's ``malloc_trim``, where there is one): without it a
    worker kept 1.0-1.2 GB resident between files, with it 0.36-0.40 GB (measured over four files).
    """
    yield
    import jax

    jax.clear_caches()
    gc.collect()
    if _LIBC is not None:
        _LIBC.malloc_trim(0)


@pytest.fixture(autouse=True)
def _traced_programs_off_after_each_test():
    """An in-process ``cli.main`` keeps traced programs (``turnpoint_jax/programs.py``) in the session's
    cache folder, as the command line does; the Python API does not, so they are turned off again after
    the test, and no later test's traces depend on which CLI test ran before it in the worker."""
    yield
    from turnpoint_jax import programs

    programs.enable(None)


def _glibc():
    """glibc, for ``malloc_trim``; None on other C libraries and systems."""
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        return libc if hasattr(libc, "malloc_trim") else None
    except OSError:
        return None


_LIBC = _glibc()
