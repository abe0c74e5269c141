"""The notebooks under notebooks/ run top to bottom, in their reduced size, in a fresh kernel.

Each is executed with nbclient as a user would run it (working folder: the repository root), with
``TURNPOINT_NOTEBOOK_SMALL=1``; a cell that raises fails the test. The notebooks hold their own checks
(``assert`` cells) on what they compute. They are stored without outputs, which is checked too.
"""

from __future__ import annotations

import os
from pathlib import Path

import ipykernel  # noqa: F401 - the kernel the notebooks run in (a test extra: missing is a failure)
import nbclient
import nbformat
import pytest

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((REPO / "notebooks").glob("*.ipynb"))
EXPECTED = {"01_quickstart", "02_paper_experiments", "03_lyapunov", "04_tuning"}
# [s] per cell: a hang guard, not a speed check (a cell takes seconds to a minute in the reduced size,
# several times that on a loaded machine)
TIMEOUT = 3000


def test_the_notebooks_are_there():
    assert {p.stem for p in NOTEBOOKS} >= EXPECTED


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, f"{path.name}: a cell holds outputs"


@pytest.fixture(scope="module")
def compilation_cache(tmp_path_factory) -> str:
    """A JAX compilation cache shared by the notebooks' kernels (several run the same programs): the test
    session's (tests/conftest.py), or this module's own where there is none."""
    return os.environ.get("JAX_COMPILATION_CACHE_DIR") or str(tmp_path_factory.mktemp("jax-cache"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_in_reduced_size(path, monkeypatch, compilation_cache):
    monkeypatch.setenv("TURNPOINT_NOTEBOOK_SMALL", "1")
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", compilation_cache)
    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    )
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=TIMEOUT, kernel_name="python3", resources={"metadata": {"path": str(REPO)}}
    )
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
