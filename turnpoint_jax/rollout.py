"""One control step of any planner and whole rollouts, batched over worlds (and gains) with vmap.

``step`` is written for one robot in one world: ``observe`` (the sensor models), the planner's ``act``
(``planner.get(cfg.planner)``), ``move`` (the robot's limits and motion) and ``measure`` (collision,
arrival and the metrics), over a ``SimState`` of separate robot, planner and metrics pytrees.
``rollout`` scans it over the horizon; ``simulate`` vmaps rollouts over a batch of worlds and is jitted
once per static configuration. Without per-step records the batch runs in chunks of
``rollout.chunk_steps`` with an early exit once every world is done, so worlds that finish early do not
pay for the whole horizon. A finished rollout's state is frozen, so a world's result does not depend on
the batch it runs in.

The horizon is carried in the state (``Metrics.horizon``, traced), not compiled in: the programs of
``simulate`` (without records), ``init_states`` and ``advance`` are keyed by ``program_config(cfg)``, so
rollouts that differ only in ``rollout.max_time`` run one compiled program. Recorded rollouts keep a
static length (their records' time axis), so they compile per horizon.
"""

from __future__ import annotations

import collections
import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from turnpoint_jax import programs
from turnpoint_jax.geometry import safe_norm
from turnpoint_jax.observe import observe
from turnpoint_jax.planner import Plan
from turnpoint_jax.planner import get as get_planner
from turnpoint_jax.robot import clearance, integrate, saturate
from turnpoint_jax.types import (
    MODE_LOCAL_MINIMUM,
    MODE_STRAIGHT,
    MODE_TURNING,
    Gains,
    Metrics,
    Result,
    RobotState,
    SimConfig,
    SimState,
    StepRecord,
    World,
)

_SAME_POINT = 0.05  # [m] a turning point this close to the last one is the same one

#: Times ``simulate`` and ``advance`` were traced, per compiled configuration (``program_config``; for
#: compile-once checks). Mutated only while tracing (never inside a traced computation): it counts
#: compilations, as ``jax.jit``'s own cache would. It is global mutable state on purpose, and the only
#: such state here: the number of programs ``jax.jit`` holds is not public API, the count is read by
#: tests and benchmarks only, and nothing a rollout computes depends on it (a cleared or concurrent
#: count changes no result).
TRACE_COUNT: collections.Counter = collections.Counter()


def program_config(cfg: SimConfig) -> SimConfig:
    """The configuration a horizon-free program is compiled for: ``cfg`` with its horizon set to one
    control step. The horizon itself travels in the state (``Metrics.horizon``), so nothing inside such
    a program may read ``cfg.num_steps`` or ``cfg.rollout.max_time``."""
    return cfg.replace(max_time=cfg.robot.dt)


def default_keys(batch: int) -> np.ndarray:
    """The noise keys of a batch when none are given: ``PRNGKey(0)`` for every world, (batch, 2) uint32
    (host numpy, also when called while tracing). ``simulate``, the evaluation stream, the tuner's
    objective and the benchmark all use these."""
    with jax.ensure_compile_time_eval():
        key = np.asarray(jax.random.PRNGKey(0))
    return np.broadcast_to(key, (batch, 2))


def init_metrics(horizon: int | Array, dtype=jnp.float32) -> Metrics:
    """No step taken, nothing measured; the rollout times out after ``horizon`` steps."""
    zero = jnp.zeros((), dtype)
    izero = jnp.zeros((), jnp.int32)
    return Metrics(
        steps=izero,
        horizon=jnp.asarray(horizon, jnp.int32),
        t=zero,
        done=jnp.array(False),
        reached=jnp.array(False),
        collided=jnp.array(False),
        time_to_goal=zero,
        path_length=zero,
        min_clearance=jnp.full((), jnp.inf, dtype),
        turning_steps=izero,
        local_minimum_steps=izero,
        local_minima=izero,
        escapes=izero,
        turning_points=izero,
        last_turning_point=jnp.full((2,), jnp.inf, dtype),
        remembered=izero,
        turn_change=zero,
    )


def init_state(
    world: World, key: Array, cfg: SimConfig | None = None, params=None, *, horizon: int | Array | None = None
) -> SimState:
    """The robot at rest at the world's start, with ``cfg.planner``'s initial state (default: tps).

    ``horizon``: steps before the rollout times out (default ``cfg.num_steps``; a traced value may be
    given, so that one program serves every horizon)."""
    cfg = SimConfig() if cfg is None else cfg
    dtype = world.start.dtype
    zero = jnp.zeros((), dtype)
    robot = RobotState(pose=world.start, v=zero, w=zero)
    planner_state = get_planner(cfg.planner).init(params, cfg, dtype)
    horizon = cfg.num_steps if horizon is None else horizon
    return SimState(robot=robot, planner=planner_state, metrics=init_metrics(horizon, dtype), key=key)


def move(
    robot: RobotState, v_cmd: Array, w_cmd: Array, v_max: Array, cfg: SimConfig, key: Array | None = None
) -> RobotState:
    """The robot after one control period of the command (v_cmd, w_cmd): the acceleration and speed
    limits (``robot.saturate``), then the exact unicycle motion (``robot.integrate``).

    With command noise (``Robot.command_noise_v``, ``command_noise_w``; ``key`` needed) the wheels execute
    the limited command with Gaussian errors, v kept at or above ``v_min``; the executed (v, w) is what the
    robot moves with and what it reads back next step.
    """
    v, w = saturate(v_cmd, w_cmd, robot.v, robot.w, v_max, cfg)
    r = cfg.robot
    if r.command_noise_v > 0.0 or r.command_noise_w > 0.0:
        if key is None:
            raise ValueError("command noise needs a PRNG key")
        z = jax.random.normal(key, (2,), v.dtype)
        v = jnp.maximum(v + r.command_noise_v * z[0], r.v_min)
        w = w + r.command_noise_w * z[1]
    return RobotState(pose=integrate(robot.pose, v, w, cfg.robot.dt), v=v, w=w)


def measure(
    metrics: Metrics, p: Plan, before: RobotState, robot: RobotState, world: World, cfg: SimConfig
) -> Metrics:
    """The metrics after a step that planned ``p`` and took the robot from ``before`` to ``robot``:
    collision (the disc overlaps an obstacle), arrival, time, path, clearance, the change of the angular
    speed (smoothness), and the modes and turning points reported."""
    pose = robot.pose
    clear = clearance(pose[:2], world, cfg.robot.radius)
    collided = clear < 0.0
    reached = ~collided & (safe_norm(pose[:2] - world.goal) <= world.goal_radius)
    steps = metrics.steps + 1
    t = steps * jnp.asarray(cfg.robot.dt, pose.dtype)  # not a running sum: no float drift over the horizon
    out_of_time = steps >= metrics.horizon
    entered_minimum = (p.mode == MODE_LOCAL_MINIMUM) & (metrics.remembered == 0)
    escaped = (metrics.remembered != 0) & (p.memory == 0)
    avoiding = p.mode != MODE_STRAIGHT
    new_point = avoiding & ~(safe_norm(p.turning_point - metrics.last_turning_point) <= _SAME_POINT)
    return Metrics(
        steps=steps,
        horizon=metrics.horizon,
        t=t,
        done=collided | reached | out_of_time,
        reached=reached,
        collided=collided,
        time_to_goal=t,
        path_length=metrics.path_length + jnp.abs(robot.v) * cfg.robot.dt,
        min_clearance=jnp.minimum(metrics.min_clearance, clear),
        turning_steps=metrics.turning_steps + (p.mode == MODE_TURNING),
        local_minimum_steps=metrics.local_minimum_steps + (p.mode == MODE_LOCAL_MINIMUM),
        local_minima=metrics.local_minima + entered_minimum,
        escapes=metrics.escapes + escaped,
        turning_points=metrics.turning_points + new_point,
        last_turning_point=jnp.where(avoiding, p.turning_point, metrics.last_turning_point),
        remembered=p.memory,
        turn_change=metrics.turn_change + jnp.abs(robot.w - before.w),
    )


def keep_finished(state: SimState, new: SimState) -> SimState:
    """``new``, except where ``state`` had already finished: a finished rollout stays as it ended."""
    return jax.tree.map(lambda old, nxt: jnp.where(state.done, old, nxt), state, new)


def step(state: SimState, world: World, gains, cfg: SimConfig) -> tuple[SimState, StepRecord]:
    """One control period: observe, plan and command (``cfg.planner``), move, measure.

    ``gains`` are the planner's parameters (``Gains`` for the turning-point method, a baseline's params
    otherwise; ``planner.get(cfg.planner).params_type``). The observation (``observe.observe``), the motion
    (``move``) and the metrics (``measure``) are the same for every planner. A finished rollout stays as
    it ended.
    """
    key, noise_key = jax.random.split(state.key)
    obs = observe(state.robot, world, cfg, noise_key)
    planner_state, (v_cmd, w_cmd), p = get_planner(cfg.planner).act(state.planner, obs, gains, cfg)
    robot = move(state.robot, v_cmd, w_cmd, gains.Vmax, cfg, jax.random.fold_in(noise_key, 2))
    metrics = measure(state.metrics, p, state.robot, robot, world, cfg)
    new = keep_finished(state, SimState(robot, planner_state, metrics, key))
    record = StepRecord(
        pose=state.pose,
        v=robot.v,
        w=robot.w,
        v_nv=p.v_nv,
        w_nv=p.w_nv,
        v_law=v_cmd if p.v_law is None else p.v_law,
        w_law=w_cmd if p.w_law is None else p.w_law,
        v_cmd=v_cmd,
        w_cmd=w_cmd,
        mode=p.mode,
        turning_point=p.turning_point,
        via=p.via,
        lyapunov=p.lyapunov,
        done=state.done,
    )
    return new, record


def result(state: SimState) -> Result:
    """Per-rollout outcome from a final state."""
    m = state.metrics
    return Result(
        reached=m.reached,
        collided=m.collided,
        timed_out=~m.reached & ~m.collided,
        time_to_goal=m.time_to_goal,
        steps=m.steps,
        path_length=m.path_length,
        mean_speed=m.path_length / jnp.maximum(m.t, 1e-9),
        min_clearance=m.min_clearance,
        final_pose=state.pose,
        turning_steps=m.turning_steps,
        local_minimum_steps=m.local_minimum_steps,
        local_minima=m.local_minima,
        escapes=m.escapes,
        turning_points=m.turning_points,
        angular_accel=m.turn_change / jnp.maximum(m.t, 1e-9),
    )


def rollout(world: World, gains: Gains, cfg: SimConfig, key: Array) -> tuple[Result, StepRecord]:
    """Scan ``step`` over the whole horizon for one world; records have a leading time axis."""
    final, records = jax.lax.scan(
        lambda s, _: step(s, world, gains, cfg),
        init_state(world, key, cfg, gains),
        None,
        length=cfg.num_steps,
    )
    return result(final), records


def _rollout_early_exit(worlds: World, gains: Gains, cfg: SimConfig, keys: Array, gains_axis, horizon):
    """Batched rollout of ``horizon`` steps (traced) in chunks of ``cfg.rollout.chunk_steps``, stopping
    once every world is done."""
    batched_step = jax.vmap(lambda s, w, g: step(s, w, g, cfg)[0], in_axes=(0, 0, gains_axis))
    state = jax.vmap(lambda w, k: init_state(w, k, cfg, horizon=horizon))(worlds, keys)
    num_chunks = -(-horizon // cfg.rollout.chunk_steps)

    def chunk(carry):
        i, s = carry
        s, _ = jax.lax.scan(
            lambda s, _: (batched_step(s, worlds, gains), None), s, None, length=cfg.rollout.chunk_steps
        )
        return i + 1, s

    def running(carry):
        i, s = carry
        return (i < num_chunks) & ~jnp.all(s.done)

    _, state = jax.lax.while_loop(running, chunk, (jnp.array(0), state))
    return jax.vmap(result)(state)


def advance(states: SimState, worlds: World, gains: Gains, *, cfg: SimConfig) -> SimState:
    """``cfg.rollout.chunk_steps`` steps of a batch of rollouts (one set of gains); finished ones stay frozen.

    With ``init_states`` and ``results`` this lets a caller stream worlds through a fixed batch: run a
    chunk, collect the finished rollouts, put new worlds in their slots, and run on (``evaluate`` does).
    The horizon is the one ``init_states`` put in the states; one program serves every horizon.
    """
    statics = {"cfg": program_config(cfg)}
    return programs.call(_advance, (states, worlds, gains), statics, uses=_planner_code(cfg))


@functools.partial(jax.jit, static_argnames=("cfg",))
def _advance(states: SimState, worlds: World, gains: Gains, *, cfg: SimConfig) -> SimState:
    TRACE_COUNT[cfg] += 1
    batched_step = jax.vmap(lambda s, w: step(s, w, gains, cfg)[0])
    states, _ = jax.lax.scan(
        lambda s, _: (batched_step(s, worlds), None), states, None, length=cfg.rollout.chunk_steps
    )
    return states


def _planner_code(cfg: SimConfig) -> tuple:
    """The functions of ``cfg.planner`` that a rollout traces (for ``programs.call``)."""
    planner = get_planner(cfg.planner)
    return (planner.init, planner.act)


def init_states(worlds: World, keys: Array, *, cfg: SimConfig) -> SimState:
    """``init_state`` of a batch of worlds (keys (B, 2)) for ``cfg.planner``, ``cfg.num_steps`` each."""
    args = (worlds, keys, jnp.int32(cfg.num_steps))
    return programs.call(_init_states, args, {"cfg": program_config(cfg)}, uses=_planner_code(cfg))


@functools.partial(jax.jit, static_argnames=("cfg",))
def _init_states(worlds: World, keys: Array, horizon: Array, *, cfg: SimConfig) -> SimState:
    return jax.vmap(lambda w, k: init_state(w, k, cfg, horizon=horizon))(worlds, keys)


def results(states: SimState) -> Result:
    """``result`` of a batch of states (leading axis B), one program per batch shape."""
    return programs.call(_results, (states,), {})


@jax.jit
def _results(states: SimState) -> Result:
    return jax.vmap(result)(states)


@functools.partial(jax.jit, static_argnames=("cfg", "gains_batched"))
def _simulate(worlds, gains, keys, horizon, *, cfg, gains_batched):
    TRACE_COUNT[cfg] += 1
    gains_axis = 0 if gains_batched else None
    if cfg.rollout.record:  # records of a static length: cfg keeps its horizon (horizon == cfg.num_steps)
        return jax.vmap(lambda w, g, k: rollout(w, g, cfg, k), in_axes=(0, gains_axis, 0))(
            worlds, gains, keys
        )
    return _rollout_early_exit(worlds, gains, cfg, keys, gains_axis, horizon), None


def simulate(
    worlds: World,
    gains: Gains,
    cfg: SimConfig | None = None,
    *,
    keys: Array | None = None,
    gains_batched: bool = False,
) -> tuple[Result, StepRecord | None]:
    """Run the method on a batch of worlds.

    Args:
      worlds: batched worlds from ``pack_worlds`` (leading axis B).
      gains: the planner's parameters (``planner.get(cfg.planner).params_type``: ``Gains`` for the
        turning-point method): one set for every world, or one per world with ``gains_batched=True``.
      cfg: static configuration (default ``SimConfig()``); ``cfg.planner`` picks the planner.
      keys: (B, ...) PRNG keys of the noise (range, pose, command), one per world; default: all
        ``PRNGKey(0)``. Without noise they are never read.
      gains_batched: gains carry a leading axis B.

    Returns:
      (results, records): batched ``Result`` (B,), and with ``cfg.rollout.record`` the per-step ``StepRecord``
      (B, T, ...); otherwise None.

    Raises:
      ValueError: ``worlds`` is one world, not a batch (``pack_worlds``), or batched gains do not have
        the batch's leading axis.
      TypeError: ``gains`` are not the parameters of ``cfg.planner``.
    """
    cfg = SimConfig() if cfg is None else cfg
    if jnp.ndim(worlds.start) != 2:
        shape = jnp.shape(worlds.start)
        raise ValueError(f"simulate takes a batch of worlds (pack_worlds); its start has shape {shape}")
    batch = worlds.start.shape[0]
    kind = get_planner(cfg.planner).params_type
    if not isinstance(gains, kind):
        raise TypeError(f"planner {cfg.planner!r} takes {kind.__name__}, got {type(gains).__name__}")
    if gains_batched and any(jnp.shape(g)[:1] != (batch,) for g in gains):
        raise ValueError(f"gains_batched: every gain needs a leading axis of the batch's {batch} worlds")
    if keys is None:
        keys = default_keys(batch)
    gains = jax.tree.map(lambda g: jnp.asarray(g, worlds.start.dtype), gains)
    horizon = jnp.int32(cfg.num_steps)
    program = cfg if cfg.rollout.record else program_config(cfg)
    statics = {"cfg": program, "gains_batched": gains_batched}
    return programs.call(_simulate, (worlds, gains, keys, horizon), statics, uses=_planner_code(cfg))
