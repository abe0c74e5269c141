"""The README stays true: its Python API example runs, and the commands it opens with exist."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from turnpoint_jax import cli

README = Path(__file__).resolve().parents[1] / "README.md"


def _section(title: str) -> str:
    text = README.read_text(encoding="utf-8")
    start = text.index(f"## {title}")
    return text[start : text.index("\n## ", start + 1)]


def test_the_python_api_example_runs(capsys):
    (code,) = re.findall(r"```python\n(.*?)```", _section("The Python API in ten lines"), re.S)
    assert len(code.strip().splitlines()) <= 12
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    # The four paper experiments are reached, V of Eq. 6 is a finite, non-negative series along them.
    assert np.asarray(scope["results"].reached).all()
    V = np.asarray(scope["V"])
    assert V.shape[0] == 4 and np.isfinite(V).all() and (V >= 0).all()
    # No step of the law's own command raises V past the zero-order-hold bound (docs/lyapunov.md).
    check = scope["check"]
    assert check["rises"]["law"] == 0 and check["law_steps"] > 0
    assert check["not_rising"] + sum(check["rises"].values()) == check["steps"] > 1000
    assert "True" in capsys.readouterr().out


def test_the_two_opening_commands_name_real_entry_points():
    opening = README.read_text(encoding="utf-8").split("```bash", 1)[1].split("```", 1)[0]
    assert "pip install . && turnpoint demo" in opening
    assert 'pip install ".[test]" && python -m pytest -q' in opening
    # `turnpoint demo` is a subcommand of the installed entry point.
    assert "demo" in cli.build_parser()._subparsers._group_actions[0].choices


def test_the_environment_example_runs(capsys):
    """The go-to-goal policy of "Driving the simulator with your own policy" reaches all four goals."""
    text = README.read_text(encoding="utf-8")
    start = text.index("### Driving the simulator with your own policy")
    (code,) = re.findall(r"```python\n(.*?)```", text[start : text.index("\n## ", start)], re.S)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    assert np.asarray(scope["info"]["reached"]).all()
    assert not np.asarray(scope["info"]["collided"]).any()
    assert "True  True  True  True" in capsys.readouterr().out
