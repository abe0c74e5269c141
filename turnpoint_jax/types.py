"""Pytrees and static configuration shared by every module.

Traced data are ``NamedTuple`` pytrees (``World``, ``Gains``, ``Scan``, ``SimState``, ...); static sizes
and switches live in the frozen, hashable ``SimConfig`` passed as a static argument. Shapes are given for
one robot in one world; batching adds leading axes with ``vmap``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

# Modes of the turning-point search (the paper's sections 2-3).
MODE_STRAIGHT = 0  # corridor to the goal is free: p_nv = p_g
MODE_TURNING = 1  # a turning point was found through a free segment
MODE_LOCAL_MINIMUM = 2  # no passage: end point of the scan, remembered side


class World(NamedTuple):
    """One world as fixed-capacity padded arrays (leading batch axes added by ``pack_worlds``).

    The walled ``bounds`` rectangle is included in ``segments``. Padding entries hold finite values and are
    masked out by the ``*_valid`` arrays, so a world's result does not depend on its padding.
    """

    segments: Array  # (S, 2, 2) [m] end points of wall segments (polygon edges, walls, bounds)
    segment_valid: Array  # (S,) bool
    circles: Array  # (C, 3) [m] x, y, radius
    circle_valid: Array  # (C,) bool
    start: Array  # (3,) [m, m, rad] start pose
    goal: Array  # (2,) [m] goal position
    goal_radius: Array  # () [m] success tolerance around the goal
    bounds: Array  # (4,) [m] xmin, ymin, xmax, ymax


class Gains(NamedTuple):
    """Controller gains (Eq. 4) and velocity-field coefficients (Eqs. 8-9), as the paper's Table 1 names them.

    Every field is a scalar array (or a batch of them when gains are vmapped).
    """

    k1: Array  # [1/s] along-track gain
    k2: Array  # [1/m^2] cross-track gain
    k3: Array  # [1/m] heading gain, multiplied by exp(|e3|)
    k4: Array  # [1/m] heading gain
    Vmax: Array  # [m/s] top speed of the velocity field
    Ki: Array  # [-] slow-start coefficient (Eq. 8)
    Ka: Array  # [1/m] slow-start rate (Eq. 8)
    Kg: Array  # [-] arrival coefficient (Eq. 8)
    Kd: Array  # [1/m] arrival rate (Eq. 8)
    Ktp: Array  # [-] turning-point coefficient (Eq. 9)
    Kdc: Array  # [1/m] turning-point rate (Eq. 9)
    RD: Array  # [m] radius of the dangerous region circle (DRC)

    @classmethod
    def from_dict(cls, values: dict) -> Gains:
        return cls(**{k: jnp.asarray(float(values[k]), jnp.float32) for k in cls._fields})

    def to_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in zip(self._fields, self, strict=True)}

    @classmethod
    def paper(cls) -> Gains:
        """Table 1 of the paper as printed, read in SI units (docs/method-notes.md, table row 5)."""
        return cls.from_dict(PAPER_GAINS)

    @classmethod
    def paper_dm(cls) -> Gains:
        """Table 1 with the controller's lengths read in decimetres, converted to SI
        (docs/method-notes.md, table row 5)."""
        return cls.from_dict({**PAPER_GAINS, "k2": 30.0, "k3": 1.0, "k4": 4.0})

    @classmethod
    def paper_cm(cls) -> Gains:
        """Table 1 with the controller's lengths read in centimetres, converted to SI
        (docs/method-notes.md, table row 5)."""
        return cls.from_dict({**PAPER_GAINS, "k2": 3000.0, "k3": 10.0, "k4": 40.0})


PAPER_GAINS: dict[str, float] = {
    "k1": 1.0,
    "k2": 0.3,
    "k3": 0.1,
    "k4": 0.4,
    "Vmax": 0.33,
    "Ki": 0.538,
    "Ka": 7.97,
    "Kg": 0.7,
    "Kd": 7.97,
    "Ktp": 1.0,
    "Kdc": 9.21,
    "RD": 0.4,
}


#: The most free segments A2-B1 can try in one step (``SimConfig.max_segment_tries``).
MAX_SEGMENT_TRIES = 31

#: Planners a rollout can run: the turning-point method and the baselines (turnpoint_jax.baselines).
PLANNERS = ("tps", "vfh", "cvm", "dwa")


#: ``SimConfig``'s whole-number fields and their least values.
_INT_FIELDS = {
    "num_beams": 1,
    "split_iterations": 0,
    "max_corners": 1,
    "path_test_iterations": 0,
    "chunk_steps": 1,
}
#: ``SimConfig``'s fields that must be finite and positive.
_POSITIVE_FIELDS = ("fov", "max_range", "radius", "w_max", "a_max", "alpha_max", "dt", "max_time")


@dataclasses.dataclass(frozen=True, kw_only=True)
class SimConfig:
    """Static configuration: sizes, switches and the robot's fixed limits (hashable, never traced).

    A new value compiles a new program; the gains, worlds and PRNG keys are traced and never do.
    """

    # Laser scanner (SICK LMS 200 like, the paper's section 6; docs/method-notes.md, 'Sensor and scan').
    num_beams: int = 181  # beams over the field of view, first beam on the robot's right
    fov: float = math.pi  # [rad] field of view, centred on the heading
    max_range: float = 8.0  # [m] a beam with no return reads this
    range_noise_std: float = 0.0  # [m] Gaussian range noise (needs a PRNG key when > 0)
    # Robot (GIMOR: 0.5 m wide) and its limits.
    radius: float = 0.25  # [m] robot disc
    w_max: float = 1.5  # [rad/s] angular speed limit
    a_max: float = 0.5  # [m/s^2] linear acceleration limit
    alpha_max: float = 3.0  # [rad/s^2] angular acceleration limit
    v_min: float = 0.0  # [m/s] lowest linear speed (0: no reversing; the laser sees only ahead)
    dt: float = 0.05  # [s] control period (20 Hz)
    max_time: float = 90.0  # [s] horizon of a rollout
    # Scan segmentation and corner extraction (the paper's Step A1; docs/method-notes.md, 'Groups, free
    # segments, corners (A1)').
    break_distance: float = 0.5  # [m] consecutive returns farther apart start a new group
    split_threshold: float = 0.05  # [m] iterative end-point fit splits while a point is this far off
    split_iterations: int = 4  # rounds of splitting: up to 15 splits per group
    max_corners: int = 96  # capacity of the corner list of one scan (a clutter scan reaches 88)
    # Turning-point search (the paper's Steps A2-B2).
    max_segment_tries: int = 12  # free segments tried by A2-B1 before declaring a local minimum
    path_test_iterations: int = 6  # B2 corner replacements at most
    # Planner margins (docs/method-notes.md, table row 7; docs/margins.md): the defaults are measured; the
    # values in PAPER_SETTINGS (None / 0.0) turn each off, the method as printed (SimConfig.paper_settings()).
    passage_margin: float | None = 0.1  # [m] A3/B1 need R_D + radius + this (None: the diameter)
    corridor_margin: float = 0.05  # [m] straight corridor half-width: radius + this
    side_guard: float | None = 0.25  # [m] candidates within R_D + this must lie on their side of the heading
    clearance_brake: float | None = 0.05  # [m] cap v so the disc + this stops before a scan point (None: off)
    body_clearance: float | None = 0.05  # [m] a turning point's path must clear the scan by radius + this
    minimum_patience: float | None = 10.0  # [s] flip the remembered side after this long without progress
    turn_hold: float | None = 0.05  # [m/s] below this speed an in-place turn keeps its direction (None: off)
    # Rollout.
    record: bool = False  # keep per-step records (pose, speeds, mode, turning point)
    chunk_steps: int = 100  # evaluation steps between early-exit checks (no-gradient rollouts)
    # Planner: "tps" (the turning-point method) or a baseline of turnpoint_jax.baselines.
    planner: str = "tps"

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise ValueError(f"unknown planner {self.planner!r} (known: {', '.join(PLANNERS)})")
        # Sizes set array shapes and loop counts: whole numbers (numpy's too), at least 1 (0 for rounds).
        for name, low in _INT_FIELDS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
                raise ValueError(f"{name}: expected a whole number >= {low}, got {value!r}")
        for name in _POSITIVE_FIELDS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0.0 < value < math.inf:
                raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")
        if not 1 <= self.num_steps < 2**31:  # the step counter is an int32
            raise ValueError(f"max_time: {self.max_time!r} s at dt {self.dt!r} s is {self.num_steps} steps")
        tries = self.max_segment_tries
        whole = isinstance(tries, numbers.Integral) and not isinstance(tries, bool)
        if not (whole and 1 <= tries <= MAX_SEGMENT_TRIES):
            # B1 holds one bit per tried candidate in an int32 (turning_point.passages_too_narrow).
            raise ValueError(f"max_segment_tries: expected 1 to {MAX_SEGMENT_TRIES}, got {tries!r}")

    @property
    def num_steps(self) -> int:
        return int(round(self.max_time / self.dt))

    @classmethod
    def paper_settings(cls, **changes) -> SimConfig:
        """Every planner margin off, the method as printed (``PAPER_SETTINGS``); other fields as given."""
        return cls(**{**PAPER_SETTINGS, **changes})

    def with_settings(self, name: str) -> SimConfig:
        """This configuration with the planner margins of ``name``: "paper" (all off) or "default"."""
        if name not in SETTINGS:
            raise ValueError(f"unknown settings {name!r} (known: {', '.join(SETTINGS)})")
        return dataclasses.replace(self, **SETTINGS[name])

    def settings(self) -> dict[str, float | None]:
        """The planner margins of this configuration, by field name (for records and provenance)."""
        return {name: getattr(self, name) for name in PAPER_SETTINGS}


#: The planner margins (docs/method-notes.md, table row 7; docs/margins.md) with the values that turn
#: them off.
PAPER_SETTINGS: dict[str, float | None] = {
    "passage_margin": None,
    "corridor_margin": 0.0,
    "side_guard": None,
    "clearance_brake": None,
    "body_clearance": None,
    "minimum_patience": None,
    "turn_hold": None,
}
#: Named sets of planner margins: "default" holds ``SimConfig``'s own defaults.
SETTINGS: dict[str, dict[str, float | None]] = {
    "paper": PAPER_SETTINGS,
    "default": {name: f.default for f in dataclasses.fields(SimConfig) if (name := f.name) in PAPER_SETTINGS},
}


class Scan(NamedTuple):
    """One laser scan in the world frame."""

    ranges: Array  # (K,) [m] distance along each beam, max_range where nothing is hit
    hit: Array  # (K,) bool, the beam returned a point
    angles: Array  # (K,) [rad] world-frame beam directions
    points: Array  # (K, 2) [m] world-frame end points of the beams


class Corners(NamedTuple):
    """Corner points of a scan (iterative end-point fit), packed into a fixed capacity."""

    points: Array  # (M, 2) [m]
    beam: Array  # (M,) int32 beam index of each corner
    group: Array  # (M,) int32 group id (the beam index where its group starts)
    valid: Array  # (M,) bool


class TurningPoint(NamedTuple):
    """Outcome of the turning-point search for one scan."""

    point: Array  # (2,) [m] turning point p_t (the goal in straight mode)
    side: Array  # () int32, +1: keep p_t on the robot's left (turn left), -1: on its right
    mode: Array  # () int32, MODE_STRAIGHT / MODE_TURNING / MODE_LOCAL_MINIMUM
    memory: Array  # () int32, remembered local-minimum side (0: none yet)


class SimState(NamedTuple):
    """Carry of a rollout."""

    pose: Array  # (3,) [m, m, rad]
    v: Array  # () [m/s] linear speed applied in the last step
    w: Array  # () [rad/s] angular speed applied in the last step
    memory: Array  # () int32 remembered local-minimum side (the weight method)
    steps: Array  # () int32 control steps taken while running
    t: Array  # () [s] time elapsed while running (steps * dt)
    done: Array  # () bool
    reached: Array  # () bool
    collided: Array  # () bool
    time_to_goal: Array  # () [s] time when the rollout ended: arrival, collision or num_steps * dt
    path_length: Array  # () [m]
    min_clearance: Array  # () [m] smallest distance between the robot's disc and an obstacle
    turning_steps: Array  # () int32 steps spent in turning mode
    local_minimum_steps: Array  # () int32 steps spent in local-minimum mode
    local_minima: Array  # () int32 times a local minimum was entered
    escapes: Array  # () int32 times a remembered local-minimum side was released (corridor free again)
    turning_points: Array  # () int32 turning points used (a new one: more than 5 cm from the last)
    last_turning_point: Array  # (2,) [m] the turning point of the last non-straight step
    stall_steps: Array  # () int32 steps with a remembered side and no progress (``minimum_patience``)
    progress_distance: Array  # () [m] distance to the goal to beat for progress (``minimum_patience``)
    key: Array  # PRNG key for range noise


class StepRecord(NamedTuple):
    """Per-step output of a recorded rollout (one row per control step)."""

    pose: Array  # (3,) [m, m, rad] pose at the start of the step
    v: Array  # () [m/s]
    w: Array  # () [rad/s]
    v_nv: Array  # () [m/s] next heading velocity
    mode: Array  # () int32
    turning_point: Array  # (2,) [m]
    via: Array  # (3,) [m, m, rad] next via pose
    lyapunov: Array  # () Eq. 6 at the start of the step
    done: Array  # () bool, the rollout had already ended


class Result(NamedTuple):
    """Per-rollout outcome."""

    reached: Array  # () bool
    collided: Array  # () bool
    timed_out: Array  # () bool
    time_to_goal: Array  # () [s] time when the rollout ended: arrival, collision or num_steps * dt
    steps: Array  # () int32 control steps run (until reached, collided or out of time)
    path_length: Array  # () [m]
    mean_speed: Array  # () [m/s] path length over time driven
    min_clearance: Array  # () [m]
    final_pose: Array  # (3,)
    turning_steps: Array  # () int32
    local_minimum_steps: Array  # () int32
    local_minima: Array  # () int32
    escapes: Array  # () int32
    turning_points: Array  # () int32
