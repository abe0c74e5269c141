"""What the tuner's tests share: small world dicts (``world_format`` v1 fields, read by
``world_from_dict``) and a gradient tuner built on given settings."""

from __future__ import annotations

from optimise.gradient import GradientDescent
from optimise.methods import Hyper, RunSettings
from turnpoint_jax.types import Gains


def room(name: str, start, goal, circles=()) -> dict:
    """A 6 m x 4 m room with the robot's start (x, y[, theta]), the goal (x, y) and discs (x, y, r)."""
    return {
        "name": name,
        "bounds": [0.0, 0.0, 6.0, 4.0],
        "start": list(start),
        "goal": list(goal),
        "circles": [list(c) for c in circles],
    }


def gradient_tuner(space, cfg, scfg, *, start: Gains | None = None, **hyper) -> GradientDescent:
    """``--method grad`` on ``space``, ``cfg`` and ``scfg`` from ``start`` (default: the ``paper-dm``
    gains) with ``Hyper(**hyper)``, minibatches of 2; the training and validation names are labels only."""
    settings = RunSettings(
        method="grad",
        train=("t",),
        val=("v",),
        batch=2,
        seed=0,
        gains_name="paper-dm",
        start=Gains.paper_dm() if start is None else start,
        space=space,
        cfg=cfg,
        scfg=scfg,
        hyper=Hyper(**hyper),
    )
    return GradientDescent(settings)
