"""What a tuning run is, and what a tuning method must do: the settings (``Hyper``, ``RunSettings``,
saved in ``run.json``) and the ``Method`` interface that the gradient tuner (``optimise.gradient``) and
the black-box tuners (``optimise.blackbox``) implement. ``optimise.tune`` runs any of them.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import numpy as np

from optimise.objective import SurrogateConfig
from optimise.params import Space
from turnpoint_jax.gains_io import gains_to_dict
from turnpoint_jax.robots import DEFAULT_ROBOT
from turnpoint_jax.types import Gains, SimConfig, World

RUN_FORMAT = 1  # the format of run.json


@dataclasses.dataclass(frozen=True, kw_only=True)
class Hyper:
    """Method settings (saved in run.json and compared on resume)."""

    lr: float = 0.05  # [raw units] Adam's peak learning rate; rprop: every coordinate's first step
    optimizer: str = "adam"  # grad: adam, or rprop (per-coordinate steps grown while the sign holds)
    warmup: int = 5  # steps of linear warm-up
    half_life: int = 100  # steps: the learning rate halves every this many steps after warm-up
    global_clip: float = 10.0  # optax clip_by_global_norm of the aggregated gradient
    world_clip: float = 3.0  # a world's gradient norm is cut to this times the minibatch median
    decay: float = 1.0  # backward pass: a step's influence on later costs fades by this factor per step
    state_clip: float = 10.0  # backward pass: cotangent of the robot's state cut to this norm per step
    smooth: float = 0.0  # [raw units] randomised smoothing: each world's gains perturbed by N(0, smooth^2)
    estimator: str = "pathwise"  # grad: pathwise, zeroth or blend (optimise.estimators)
    zo_samples: int = 4  # grad, zeroth and blend: antithetic pairs per world
    zo_sigma: float = 0.1  # [raw units] grad, zeroth and blend: the zeroth-order estimate's smoothing
    zo_shaping: str = "none"  # grad, zeroth and blend: weights of the differences (estimators.SHAPINGS)
    line_search: int = 0  # grad: step lengths tried along Adam's update on each minibatch (0: off)
    ls_margin: float = 0.0  # grad, line search: a length is taken if it beats standing still by this many
    #   standard errors of the paired change over the minibatch's worlds (optimise.gradient.pick_length)
    ls_split: bool = (
        False  # grad, line search: direction from the minibatch's first half, length from the rest
    )
    population: int = 8  # cmaes / random: candidates per step
    sigma: float = 0.3  # [raw units] cmaes initial step size
    random_range: float = 4.0  # random: candidates uniform in [-range, range] raw units
    val_every: int = 5  # validate every this many steps (and at step 0)
    checkpoint_every: int = 1  # checkpoint every this many steps


@dataclasses.dataclass(frozen=True, kw_only=True)
class RunSettings:
    """Everything that defines a run; two runs with equal settings compute the same steps."""

    method: str
    train: tuple[str, ...]
    val: tuple[str, ...]
    batch: int
    seed: int
    gains_name: str
    start: Gains  # start gains (the setting's Vmax)
    space: Space
    cfg: SimConfig
    scfg: SurrogateConfig
    hyper: Hyper
    robot: str = DEFAULT_ROBOT  # the robot profile tuned for (``--robot``)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": RUN_FORMAT,
            "method": self.method,
            "train": list(self.train),
            "val": list(self.val),
            "batch": self.batch,
            "seed": self.seed,
            "gains": self.gains_name,
            "start_gains": gains_to_dict(self.start),
            "tuned": {
                f: [lo, hi] for f, lo, hi in zip(self.space.fields, self.space.lo, self.space.hi, strict=True)
            },
            "robot": {
                "name": self.robot,
                "radius_m": self.cfg.robot.radius,
                "vmax_mps": float(self.start.Vmax),
            },
            "planner_settings": self.cfg.settings() if hasattr(self.cfg, "settings") else None,
            "max_time_s": self.cfg.rollout.max_time,
            "surrogate": dataclasses.asdict(self.scfg),
            "hyper": dataclasses.asdict(self.hyper),
        }


class StepInfo(NamedTuple):
    loss: float  # [s] training loss of the step (see README: what each method reports)
    rollouts: int  # training rollouts the step spent


class Method:
    """Interface: ``init(raw0) -> state``, ``step(state, i, key, worlds) -> (state, info)``, ``params``."""

    def __init__(self, settings: RunSettings):
        self.s = settings
        self.static = {"space": settings.space, "cfg": settings.cfg, "scfg": settings.scfg}

    def init(self, raw0: np.ndarray) -> Any:
        raise NotImplementedError

    def step(self, state: Any, index: int, key: jax.Array, worlds: World) -> tuple[Any, StepInfo]:
        raise NotImplementedError

    def params(self, state: Any) -> np.ndarray:
        raise NotImplementedError
