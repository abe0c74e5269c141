"""Pytrees and static configuration shared by every module.

Traced data are ``NamedTuple`` pytrees (``World``, ``Gains``, ``Scan``, ``SimState``, ...); static sizes
and switches live in the frozen, hashable ``SimConfig`` passed as a static argument. Shapes are given for
one robot in one world; batching adds leading axes with ``vmap``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any, NamedTuple

import jax.numpy as jnp
from jax import Array

from turnpoint_jax.registry import names as planner_names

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


#: The most free segments A2-B1 can try in one step (``Search.max_segment_tries``).
MAX_SEGMENT_TRIES = 31


def _check_whole(name: str, value, low: int) -> None:
    """Sizes set array shapes and loop counts: whole numbers (numpy's too) of at least ``low``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
        raise ValueError(f"{name}: expected a whole number >= {low}, got {value!r}")


def _check_positive(name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0.0 < value < math.inf:
        raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")


def _check_non_negative(name: str, value, *, off_allowed: bool = False) -> None:
    if value is None and off_allowed:
        return
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0.0 <= value < math.inf:
        off = " or None (off)" if off_allowed else ""
        raise ValueError(f"{name}: expected a finite number >= 0{off}, got {value!r}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Scanner:
    """The laser scanner (a SICK LMS 200, the paper's section 6; docs/method-notes.md, 'Sensor and scan')."""

    num_beams: int = 181  # beams over the field of view, first beam on the robot's right
    fov: float = math.pi  # [rad] field of view, centred on the heading
    max_range: float = 8.0  # [m] a beam with no return reads this
    range_noise_std: float = 0.0  # [m] Gaussian range noise (needs a PRNG key when > 0)
    # The simulator's, not the scanner's: a world with more wall segments than this is scanned against the
    # nearest this many to the robot, chosen afresh at each scan (raycast.py, 'The segment window').
    segment_window: int = 4096

    def __post_init__(self) -> None:
        _check_whole("num_beams", self.num_beams, 1)
        _check_whole("segment_window", self.segment_window, 64)  # one block of raycast._WINDOW_BLOCK
        _check_positive("fov", self.fov)
        _check_positive("max_range", self.max_range)
        _check_non_negative("range_noise_std", self.range_noise_std)
        if self.fov > 2.0 * math.pi + 1e-9:
            raise ValueError(f"fov: expected at most 2 pi (a full turn), got {self.fov!r}")

    @property
    def full_circle(self) -> bool:
        """The scan covers a full turn (its K beams then have equal steps: ``raycast.beam_offsets``)."""
        return self.fov >= 2.0 * math.pi - 1e-9

    @property
    def wide(self) -> bool:
        """The scan reaches behind the robot's side line (more than the method's 180 degrees)."""
        return self.fov > math.pi + 1e-9


#: The ``Robot`` fields that are noise (each off at 0; docs/robots.md, 'Noise').
ROBOT_NOISE = ("command_noise_v", "command_noise_w", "pose_noise_xy", "pose_noise_heading")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Robot:
    """The robot's body and limits (GIMOR, the paper's robot: a 0.5 m wide disc), its control period, and
    how far its motion and its pose estimate stray (noise, off by default)."""

    radius: float = 0.25  # [m] robot disc
    w_max: float = 1.5  # [rad/s] angular speed limit
    a_max: float = 0.5  # [m/s^2] linear acceleration limit
    alpha_max: float = 3.0  # [rad/s^2] angular acceleration limit
    v_min: float = 0.0  # [m/s] lowest linear speed (0: no reversing; the laser sees only ahead)
    dt: float = 0.05  # [s] control period (20 Hz)
    # Noise (docs/robots.md, 'Noise'); each needs the rollout's PRNG key when > 0 and is off at 0.
    command_noise_v: float = 0.0  # [m/s] std of the executed v about the limited command (wheel error)
    command_noise_w: float = 0.0  # [rad/s] std of the executed w about the limited command
    pose_noise_xy: float = 0.0  # [m] std of each coordinate of the pose estimate the planner sees
    pose_noise_heading: float = 0.0  # [rad] std of the heading of the pose estimate

    def __post_init__(self) -> None:
        for name in ("radius", "w_max", "a_max", "alpha_max", "dt"):
            _check_positive(name, getattr(self, name))
        for name in ROBOT_NOISE:
            _check_non_negative(name, getattr(self, name))
        v_min = self.v_min
        if isinstance(v_min, bool) or not isinstance(v_min, numbers.Real) or not -math.inf < v_min < math.inf:
            raise ValueError(f"v_min: expected a finite number, got {v_min!r}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Search:
    """Capacities and iteration budgets of the turning-point search (the paper's Steps A1-B2).

    Scan segmentation and corner extraction: docs/method-notes.md, 'Groups, free segments, corners (A1)'.
    """

    break_distance: float = 0.5  # [m] consecutive returns farther apart start a new group
    split_threshold: float = 0.05  # [m] iterative end-point fit splits while a point is this far off
    split_iterations: int = 4  # rounds of splitting: up to 15 splits per group
    max_corners: int = 96  # capacity of the corner list of one scan (a clutter scan reaches 88)
    max_segment_tries: int = 12  # free segments tried by A2-B1 before declaring a local minimum
    path_test_iterations: int = 6  # B2 corner replacements at most

    def __post_init__(self) -> None:
        _check_positive("break_distance", self.break_distance)
        _check_positive("split_threshold", self.split_threshold)
        _check_whole("split_iterations", self.split_iterations, 0)
        _check_whole("max_corners", self.max_corners, 1)
        _check_whole("path_test_iterations", self.path_test_iterations, 0)
        tries = self.max_segment_tries
        whole = isinstance(tries, numbers.Integral) and not isinstance(tries, bool)
        if not (whole and 1 <= tries <= MAX_SEGMENT_TRIES):
            # B1 holds one bit per tried candidate in an int32 (turning_point.passages_too_narrow).
            raise ValueError(f"max_segment_tries: expected 1 to {MAX_SEGMENT_TRIES}, got {tries!r}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Margins:
    """The planner margins (docs/method-notes.md, table row 7; docs/margins.md).

    The defaults are measured; ``Margins.paper()`` turns every one off (None or 0.0): the method as printed.
    """

    passage_margin: float | None = 0.1  # [m] A3/B1 need R_D + radius + this (None: the diameter)
    corridor_margin: float = 0.05  # [m] straight corridor half-width: radius + this
    side_guard: float | None = 0.25  # [m] candidates within R_D + this must lie on their side of the heading
    clearance_brake: float | None = 0.05  # [m] cap v so the disc + this stops before a scan point (None: off)
    body_clearance: float | None = 0.05  # [m] a turning point's path must clear the scan by radius + this
    minimum_patience: float | None = 10.0  # [s] flip the remembered side after this long without progress
    turn_hold: float | None = 0.05  # [m/s] below this speed an in-place turn keeps its direction (None: off)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _check_non_negative(f.name, getattr(self, f.name), off_allowed=f.name != "corridor_margin")

    @classmethod
    def paper(cls) -> Margins:
        """Every margin off: the method as printed."""
        return cls(**PAPER_SETTINGS)

    @classmethod
    def named(cls, name: str) -> Margins:
        """The margins of ``name``: "paper" (all off) or "default" (measured)."""
        if name not in SETTINGS:
            raise ValueError(f"unknown settings {name!r} (known: {', '.join(SETTINGS)})")
        return cls(**SETTINGS[name])

    def as_dict(self) -> dict[str, float | None]:
        """The margins by field name (for records and provenance)."""
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Rollout:
    """The rollout: its horizon, whether steps are recorded, and the early-exit period."""

    max_time: float = 90.0  # [s] horizon of a rollout (traced where nothing is recorded: rollout.py)
    record: bool = False  # keep per-step records (pose, speeds, mode, turning point)
    chunk_steps: int = 100  # evaluation steps between early-exit checks (no-gradient rollouts)

    def __post_init__(self) -> None:
        _check_positive("max_time", self.max_time)
        _check_whole("chunk_steps", self.chunk_steps, 1)
        if not isinstance(self.record, bool):
            raise ValueError(f"record: expected True or False, got {self.record!r}")


#: The parts of ``SimConfig`` and the type of each.
_PARTS = {"scanner": Scanner, "robot": Robot, "search": Search, "margins": Margins, "rollout": Rollout}
#: Every field of a part, mapped to the part that owns it (field names are unique across the parts).
_OWNER = {f.name: part for part, kind in _PARTS.items() for f in dataclasses.fields(kind)}


@dataclasses.dataclass(frozen=True, kw_only=True)
class SimConfig:
    """Static configuration (hashable, never traced), composed of one part per idea.

    ``scanner`` (what the robot sees), ``robot`` (its body, limits and control period), ``search`` (the
    turning-point search's capacities), ``margins`` (the planner margins), ``rollout`` (horizon and
    recording) and ``planner`` (its name). Each part validates its own fields. A new value compiles a new
    program; the gains, worlds and PRNG keys are traced and never do, and nor does the horizon
    (``rollout.max_time``) of rollouts without records, which the state carries (``Metrics.horizon``).

    ``SimConfig.create(max_time=20.0, radius=0.3)`` and ``cfg.replace(...)`` take field names of any part
    and route each to its part.
    """

    scanner: Scanner = Scanner()
    robot: Robot = Robot()
    search: Search = Search()
    margins: Margins = Margins()
    rollout: Rollout = Rollout()
    # Planner: a registered planner's name (turnpoint_jax.planner): "tps" (the method), "vfh", "cvm", "dwa".
    planner: str = "tps"

    def __post_init__(self) -> None:
        for part, kind in _PARTS.items():
            if not isinstance(getattr(self, part), kind):
                raise TypeError(f"{part}: expected a {kind.__name__}, got {getattr(self, part)!r}")
        if self.planner not in planner_names():  # turnpoint_jax.planner.register adds to them
            raise ValueError(f"unknown planner {self.planner!r} (known: {', '.join(planner_names())})")
        if not 1 <= self.num_steps < 2**31:  # the step counter is an int32
            max_time, dt = self.rollout.max_time, self.robot.dt
            raise ValueError(f"max_time: {max_time!r} s at dt {dt!r} s is {self.num_steps} steps")

    @property
    def num_steps(self) -> int:
        """Control steps in the horizon."""
        return int(round(self.rollout.max_time / self.robot.dt))

    @classmethod
    def create(cls, **changes) -> SimConfig:
        """The default configuration with ``changes`` (field names of any part, or whole parts)."""
        return cls().replace(**changes)

    def replace(self, **changes) -> SimConfig:
        """This configuration with ``changes``: whole parts (``robot=Robot(...)``), ``planner``, or single
        fields of any part by name (``max_time=20.0``), routed to the part that owns them."""
        top = {k: changes.pop(k) for k in list(changes) if k in _PARTS or k == "planner"}
        grouped: dict[str, dict] = {}
        for name, value in changes.items():
            if name not in _OWNER:
                raise TypeError(f"SimConfig has no field {name!r}")
            grouped.setdefault(_OWNER[name], {})[name] = value
        for part, fields in grouped.items():
            top[part] = dataclasses.replace(top.get(part, getattr(self, part)), **fields)
        return dataclasses.replace(self, **top)

    def flat(self) -> dict[str, object]:
        """Every field of every part by name, and ``planner`` (for fingerprints and provenance)."""
        out: dict[str, object] = {}
        for part in _PARTS:
            out.update(dataclasses.asdict(getattr(self, part)))
        out["planner"] = self.planner
        return out

    @classmethod
    def paper_settings(cls, **changes) -> SimConfig:
        """Every planner margin off, the method as printed (``PAPER_SETTINGS``); other fields as given."""
        return cls(margins=Margins.paper()).replace(**changes)

    def noisy(self) -> bool:
        """Whether any noise is set (range, command or pose): a rollout then depends on its PRNG key."""
        return self.scanner.range_noise_std > 0.0 or any(getattr(self.robot, n) > 0.0 for n in ROBOT_NOISE)

    def with_settings(self, name: str) -> SimConfig:
        """This configuration with the planner margins of ``name``: "paper" (all off) or "default"."""
        return dataclasses.replace(self, margins=Margins.named(name))

    def settings(self) -> dict[str, float | None]:
        """The planner margins of this configuration, by field name (for records and provenance)."""
        return self.margins.as_dict()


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
#: Named sets of planner margins: "default" holds ``Margins``' own defaults.
SETTINGS: dict[str, dict[str, float | None]] = {
    "paper": PAPER_SETTINGS,
    "default": {f.name: f.default for f in dataclasses.fields(Margins)},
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


class RobotState(NamedTuple):
    """The robot's true motion state."""

    pose: Array  # (3,) [m, m, rad]
    v: Array  # () [m/s] linear speed applied in the last step
    w: Array  # () [rad/s] angular speed applied in the last step


class Observation(NamedTuple):
    """What a planner sees at one step (``observe.observe``): the one input of ``Planner.act``."""

    scan: Array  # (K,) [m] the ranges, max_range where a beam returns nothing
    goal: Array  # (2,) [m] the goal in the robot's frame (x ahead, y to the left), from ``pose``
    velocity: Array  # (2,) [m/s, rad/s] the robot's v and w (odometry)
    pose: Array  # (3,) [m, m, rad] the pose the robot believes it has (its true pose without pose noise)
    target: Array  # (2,) [m] the goal in the world frame
    rays: Scan  # the scan placed in the world frame from ``pose`` (what the geometry of the planners reads)


class Metrics(NamedTuple):
    """The running figures of one rollout (``Result`` is made of them)."""

    steps: Array  # () int32 control steps taken while running
    horizon: Array  # () int32 the rollout times out after this many steps (SimConfig.num_steps)
    t: Array  # () [s] time elapsed while running (steps * dt)
    done: Array  # () bool
    reached: Array  # () bool
    collided: Array  # () bool
    time_to_goal: Array  # () [s] time when the rollout ended: arrival, collision or horizon * dt
    path_length: Array  # () [m]
    min_clearance: Array  # () [m] smallest distance between the robot's disc and an obstacle
    turning_steps: Array  # () int32 steps spent in turning mode
    local_minimum_steps: Array  # () int32 steps spent in local-minimum mode
    local_minima: Array  # () int32 times a local minimum was entered
    escapes: Array  # () int32 times a remembered local-minimum side was released (corridor free again)
    turning_points: Array  # () int32 turning points used (a new one: more than 5 cm from the last)
    last_turning_point: Array  # (2,) [m] the turning point of the last non-straight step
    remembered: Array  # () int32 the remembered side the planner reported last step (0: none)
    turn_change: Array  # () [rad/s] sum over the steps driven of |w after - w before| (smoothness)


class SimState(NamedTuple):
    """Carry of a rollout: the robot, the planner's own state, the metrics and the PRNG key.

    The planner's state is whatever its ``init`` returns (``tps.TPSState`` for the turning-point method,
    ``()`` for a planner without memory). ``pose``, ``v``, ``w``, ``done``, ``reached``, ``collided``,
    ``steps`` and ``t`` read through to the robot and the metrics.
    """

    robot: RobotState
    planner: Any
    metrics: Metrics
    key: Array  # PRNG key of the noise models (range, pose and command noise)

    pose = property(lambda self: self.robot.pose)
    v = property(lambda self: self.robot.v)
    w = property(lambda self: self.robot.w)
    done = property(lambda self: self.metrics.done)
    reached = property(lambda self: self.metrics.reached)
    collided = property(lambda self: self.metrics.collided)
    steps = property(lambda self: self.metrics.steps)
    t = property(lambda self: self.metrics.t)


class StepRecord(NamedTuple):
    """Per-step output of a recorded rollout (one row per control step).

    The command at three stages: the tracking law's (``v_law``, ``w_law``: Eq. 4, before any margin or
    limit; for a planner without a law, its command), the planner's (``v_cmd``, ``w_cmd``: after its
    margins, ``turn_hold`` and the clearance brake) and the applied one (``v``, ``w``: after the speed
    and acceleration limits, and the wheels' command noise). ``turnpoint_jax.lyapunov`` reads them.
    """

    pose: Array  # (3,) [m, m, rad] pose at the start of the step
    v: Array  # () [m/s] applied during the step
    w: Array  # () [rad/s] applied during the step
    v_nv: Array  # () [m/s] next heading velocity
    w_nv: Array  # () [rad/s] angular velocity of the via pose
    v_law: Array  # () [m/s] the tracking law's v, before any margin or limit
    w_law: Array  # () [rad/s] the tracking law's w, before any margin or limit
    v_cmd: Array  # () [m/s] the planner's v, after its margins, before the robot's limits
    w_cmd: Array  # () [rad/s] the planner's w, after its margins, before the robot's limits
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
    angular_accel: Array  # () [rad/s^2] mean |dw/dt| over the time driven: how calm the motion is
