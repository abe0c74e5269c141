"""The project's metadata: its licence, citation, version and type marker agree with pyproject.toml."""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

import turnpoint_jax
from turnpoint_jax import cli

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def test_the_licence_is_mit_in_a_file_and_as_an_spdx_field():
    assert PYPROJECT["license"] == "MIT" and PYPROJECT["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text


def test_the_citation_file_names_this_version_and_the_paper():
    cff = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    assert re.search(r'^version: "([^"]+)"$', cff, re.M).group(1) == PYPROJECT["version"]
    assert 'doi: "10.1007/s00170-010-2749-5"' in cff  # the DOI printed on the paper (shared/seed)
    assert "given-names: Jinpyo" in cff and "given-names: Kyihwan" in cff
    assert re.search(r"^license: MIT$", cff, re.M)


def test_the_version_is_the_distributions_and_the_cli_prints_it(capsys):
    assert turnpoint_jax.__version__ == PYPROJECT["version"]
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"turnpoint {PYPROJECT['version']}"


def test_the_package_is_typed():
    assert (Path(turnpoint_jax.__file__).parent / "py.typed").is_file()


def test_cmaes_is_an_extra_and_its_absence_is_one_line(tmp_path, monkeypatch, capsys):
    """evosax (and the flax stack it brings) is not installed with the package: the ``cmaes`` extra holds
    it, the test extra installs it, and ``tune --method cmaes`` without it is one line naming the extra."""
    assert not any(d.startswith("evosax") for d in PYPROJECT["dependencies"])
    assert any(d.startswith("evosax") for d in PYPROJECT["optional-dependencies"]["cmaes"])
    assert "turnpoint-jax[cmaes]" in PYPROJECT["optional-dependencies"]["test"]
    monkeypatch.setitem(sys.modules, "evosax", None)  # import evosax now raises ImportError
    out = tmp_path / "out"
    argv = ["tune", "--method", "cmaes", "--train", "builtin:rooms", "--val", "builtin:paper", "--steps", "1"]
    assert cli.main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "turnpoint: error: --method cmaes needs evosax, an optional dependency: pip install 'turnpoint-jax[cmaes]'"
    ]
    assert not out.exists()


def test_the_floor_check_pins_every_dependency_to_its_lower_bound():
    """``.ci/floor`` installs ``.ci/floor-constraints.txt``: each dependency at the lowest version
    pyproject.toml allows (jaxlib with jax), so the floors it tests are the floors declared."""
    pins = {}
    for line in (ROOT / ".ci" / "floor-constraints.txt").read_text(encoding="utf-8").splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            pins[name.strip().lower()] = version.strip()
    floors = {}
    for dep in PYPROJECT["dependencies"]:
        name, version = re.fullmatch(r"([A-Za-z0-9_.-]+)>=([0-9][0-9.]*)", dep).groups()
        floors[name.lower()] = version
    assert pins == {**floors, "jaxlib": floors["jax"]}
