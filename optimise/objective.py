"""The tuning objective: a differentiable surrogate of mean time-to-goal, and its hard counterpart.

For one world, with the rollout's own steps (``turnpoint_jax.rollout.step``), d_t the distance from the
robot to the goal after step t, r_g the goal radius, c_t the clearance of the robot's disc, T the horizon
and dt the control period, the surrogate is, in seconds,

    J = dt * sum_t a_t                                      smooth "not yet arrived", summed over time
        + [not reached] * d_T / Vmax                        what is left of the way at top speed
        + w_b * dt * sum_t softplus((m - c_t) / s) * s / m   clearance barrier (about w_b per second at c = 0)
        + w_s * sum_t |w_t - w_(t-1)|                       smoothness, off by default (w_s = 0)

with a_t = sigmoid((d_t - r_g - n tau) / tau) until the goal is reached and 0 after. The sigmoid's centre
lies n temperatures outside the goal disc, so that its whole transition is driven through before the
rollout ends on arrival: its gradient is then that of the arrival time, -(dd/dgains) / v. A rollout that
collides is frozen where it hit, so its a_t stays about 1 until the horizon: a collision costs about the
whole horizon, like a failure in the hard objective, and the barrier pushes the path away from the wall
before that happens. Sums over the frozen steps after a collision are taken in closed form (the state no
longer changes), which is what lets a batch skip the chunks where every rollout is done.

The smoothness term weighs a calm robot against a fast one: sum_t |w_t - w_(t-1)| is the mean angular
acceleration ``Result.angular_accel`` times the time driven, so w_s = 0.1 s per rad/s charges 0.1 s for
every rad/s of turning rate the robot gains or sheds (``turnpoint tune --smoothness``).

The hard objective is what ``simulate`` reports: mean time to goal with failures counted as the horizon,
success and collision rates.

Gradients go through the whole rollout: a ``lax.scan`` over equal chunks of at most ``chunk`` steps
(``chunks``), each step rematerialised (``jax.checkpoint``), so reverse mode keeps one carry per step (the
robot's state and the running sums, about 120 bytes a world) and one step's intermediates, not every
step's: 256 worlds x 2400 steps take under 0.5 GB (``benchmarks/gradient_memory.py``), and a gradient
costs the forward pass, the step's recomputation and the reverse pass. ``remat_chunk`` rematerialises
each chunk as well, keeping a carry per chunk boundary and per step of the chunk being differentiated
(memory T / chunk + chunk carries, for horizons too long for one carry per step) for one more forward
pass.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from turnpoint_jax.geometry import safe_norm
from turnpoint_jax.robot import clearance
from turnpoint_jax.rollout import default_keys, init_state, step
from turnpoint_jax.turning_point import DECISION
from turnpoint_jax.types import Gains, RobotState, SimConfig, SimState, World


@dataclasses.dataclass(frozen=True, kw_only=True)
class SurrogateConfig:
    """Static settings of the surrogate (hashable)."""

    temperature: float = 0.05  # [m] tau, width of the not-arrived sigmoid
    offset: float = 3.0  # [-] n: the sigmoid's centre lies r_g + n tau from the goal
    margin: float = 0.1  # [m] m: clearance below which the barrier acts
    softness: float = 0.02  # [m] s: softplus scale of the barrier
    barrier_weight: float = 1.0  # [-] w_b: seconds of penalty per second spent at zero clearance
    chunk: int = 50  # most steps per chunk (``chunks``; a batch whose rollouts are all done skips the rest)
    remat_step: bool = True  # rematerialise each step (reverse mode keeps its carry, not its intermediates)
    remat_chunk: bool = False  # also rematerialise each chunk (a carry per chunk, one more forward pass)
    noise_samples: int = 1  # noise draws per world, averaged (domain randomisation; the robot's noise)
    smoothness_weight: float = 0.0  # [s per rad/s] w_s: penalty per rad/s of summed |change of w|

    def __post_init__(self) -> None:
        if (
            isinstance(self.noise_samples, bool)
            or not isinstance(self.noise_samples, int)
            or self.noise_samples < 1
        ):
            raise ValueError(f"noise_samples: expected a whole number >= 1, got {self.noise_samples!r}")
        w = self.smoothness_weight
        if isinstance(w, bool) or not isinstance(w, int | float) or not 0.0 <= w < float("inf"):
            raise ValueError(f"smoothness_weight: expected a finite number >= 0, got {w!r}")


#: What a rematerialised step keeps for reverse mode besides its carry: the turning-point search's
#: decisions (a few integers per world), so that the backward pass recomputes neither the corners nor
#: the search, which only feed those decisions.
STEP_POLICY = jax.checkpoint_policies.save_only_these_names(DECISION)


class Terms(NamedTuple):
    """Per-world parts of the surrogate, each () [s] (or (B,) for a batch)."""

    total: Array  # J
    arrival: Array  # dt * sum of a_t
    remaining: Array  # [not reached] d_T / Vmax
    barrier: Array  # w_b * dt * sum of the barrier
    smoothness: Array  # w_s * sum over the steps driven of |w_t - w_(t-1)| (0 unless weighted)


class _Carry(NamedTuple):
    state: SimState
    arrival: Array  # () [s] running dt * sum a_t over the steps that ran
    barrier: Array  # () [s] running barrier sum


def _not_arrived(state: SimState, world: World, scfg: SurrogateConfig) -> Array:
    d = safe_norm(state.pose[:2] - world.goal)
    centre = world.goal_radius + scfg.offset * scfg.temperature
    return jnp.where(state.reached, 0.0, jax.nn.sigmoid((d - centre) / scfg.temperature))


@jax.custom_vjp
def _damp(x: Array, damping: Array) -> Array:
    """Identity on the robot's motion state x (5,); its cotangent scaled by ``decay``, cut to norm ``clip``.

    ``damping`` = (decay, clip): reverse mode then forgets a step's influence on the future by a factor
    ``decay`` per step (a truncated, discounted backpropagation through time) and never carries more
    than ``clip`` seconds per unit of state from one step to the one before. Only steps that run are
    damped (``_one_step``): a finished rollout's frozen steps pass the cotangent on unchanged, so how
    many of them a chunk runs (which depends on the other worlds of the batch) changes nothing.
    """
    del damping
    return x


def _damp_fwd(x, damping):
    return x, damping


def _damp_bwd(damping, g):
    norm = jnp.sqrt(jnp.sum(g * g))
    scale = damping[0] * jnp.minimum(1.0, damping[1] / jnp.maximum(norm, 1e-30))
    return g * scale, jnp.zeros_like(damping)


_damp.defvjp(_damp_fwd, _damp_bwd)


def _damped(state: SimState, damping: Array | None) -> SimState:
    if damping is None:
        return state
    x = _damp(jnp.concatenate([state.pose, state.v[None], state.w[None]]), damping.astype(state.pose.dtype))
    return state._replace(robot=RobotState(pose=x[:3], v=x[3], w=x[4]))


def _one_step(
    carry: _Carry, world: World, gains: Gains, damping, *, cfg: SimConfig, scfg: SurrogateConfig
) -> _Carry:
    running = ~carry.state.done  # the step ran (a done rollout stays frozen)
    if damping is not None:  # a frozen step forgets nothing: its damping is the identity (decay 1, no clip)
        identity = jnp.asarray([1.0, jnp.inf], damping.dtype)
        damping = jnp.where(running, damping, identity)
    new, _ = step(_damped(carry.state, damping), world, gains, cfg)
    a = _not_arrived(new, world, scfg)
    c = clearance(new.pose[:2], world, cfg.robot.radius)
    b = jax.nn.softplus((scfg.margin - c) / scfg.softness) * (scfg.softness / scfg.margin)
    dt = jnp.asarray(cfg.robot.dt, a.dtype)
    return _Carry(
        new,
        carry.arrival + jnp.where(running, dt * a, 0.0),
        carry.barrier + jnp.where(running, dt * b, 0.0),
    )


def _chunk(
    carries: _Carry, worlds: World, gains: Gains, damping, length: int, cfg, scfg, gains_axis
) -> _Carry:
    """``length`` steps of a batch; skipped (frozen states need no steps) once every rollout is done."""
    one = functools.partial(_one_step, cfg=cfg, scfg=scfg)
    if scfg.remat_step:
        one = jax.checkpoint(one, policy=STEP_POLICY)
    batched = jax.vmap(one, in_axes=(0, 0, gains_axis, None))

    def run(c):
        c, _ = jax.lax.scan(lambda c, _: (batched(c, worlds, gains, damping), None), c, None, length=length)
        return c

    return jax.lax.cond(jnp.all(carries.state.done), lambda c: c, run, carries)


def surrogate_terms(
    worlds: World,
    gains: Gains,
    cfg: SimConfig,
    scfg: SurrogateConfig,
    *,
    gains_batched: bool = False,
    damping: Array | None = None,
) -> Terms:
    """The surrogate of every world of a batch (differentiable in ``gains``).

    Args:
      worlds: batched worlds (leading axis B), one robot setting (``cfg``).
      gains: one set of gains for every world, or (B,) gains, one per world, with ``gains_batched``.
      cfg: static configuration; ``cfg.num_steps`` is the horizon T.
      scfg: surrogate settings.
      gains_batched: gains carry a leading axis B.
      damping: optional (2,) (decay, clip) of the backward pass through the robot's state (``_damp``);
        the values are unchanged, only the gradient is shaped. None: the exact pathwise gradient.

    With ``scfg.noise_samples`` K > 1 each world's terms are the mean over K draws of the robot's noise
    (``_noise_averaged``): the objective a noise-robust tuning minimises.

    Returns:
      ``Terms`` of (B,) [s].
    """
    if scfg.noise_samples > 1:
        return _noise_averaged(worlds, gains, cfg, scfg, gains_batched=gains_batched, damping=damping)
    batch = worlds.start.shape[0]
    keys = default_keys(batch)  # simulate's
    return _terms(worlds, gains, keys, cfg, scfg, gains_batched=gains_batched, damping=damping)


def _noise_averaged(worlds, gains, cfg, scfg, *, gains_batched, damping) -> Terms:
    """Each world's terms averaged over ``scfg.noise_samples`` noise draws: K copies of every world, copy
    k with key ``fold_in(PRNGKey(0), k)`` (the same K draws for every world and every gains, so that two
    gains are compared on the same noise; draw 0 is not ``simulate``'s default key)."""
    k = scfg.noise_samples
    batch = worlds.start.shape[0]
    draws = jax.vmap(lambda i: jax.random.fold_in(jax.random.PRNGKey(0), i))(jnp.arange(k))  # (K, 2)
    keys = jnp.tile(draws, (batch, 1))  # world-major: row b * K + i is world b, draw i
    worlds_k = jax.tree.map(lambda x: jnp.repeat(x, k, axis=0), worlds)
    gains_k = jax.tree.map(lambda g: jnp.repeat(g, k, axis=0), gains) if gains_batched else gains
    terms = _terms(worlds_k, gains_k, keys, cfg, scfg, gains_batched=gains_batched, damping=damping)
    return Terms(*(t.reshape(batch, k).mean(axis=1) for t in terms))


def chunks(total: int, chunk: int) -> tuple[int, int]:
    """(count, size): ``total`` steps as ``count`` equal chunks of ``size`` <= ``chunk`` steps, the fewest
    chunks, each as short as they allow. ``count * size`` may pass ``total`` by fewer than ``count``
    steps: every rollout is done at its horizon, and the steps after it are frozen, so they add nothing.

    Equal chunks put one chunk body in the program: a shorter last chunk would be a second copy of the
    step and its reverse pass, compiled again. The value and gradient of the surrogate of 4 worlds over a
    320-step horizon (chunks of at most 50) compiled in 15.7-19.8 s against 25.4-26.4 s with 6 chunks of
    50 and one of 20, and traced and lowered in 7.9-10.4 s against 8.8-12.5 s
    (``benchmarks/surrogate_chunks.py``, 2-core development machine, 2026-12-25).
    """
    total, chunk = max(1, total), max(1, chunk)
    count = -(-total // chunk)
    return count, -(-total // count)


def _terms(worlds, gains, keys, cfg, scfg, *, gains_batched, damping) -> Terms:
    """``surrogate_terms`` for one noise draw per world (``keys`` (B, 2))."""
    batch = worlds.start.shape[0]
    states = jax.vmap(lambda w, k: init_state(w, k, cfg))(worlds, keys)
    zero = jnp.zeros((batch,), worlds.start.dtype)
    carry = _Carry(states, zero, zero)
    total = cfg.num_steps
    count, size = chunks(total, scfg.chunk)
    axis = 0 if gains_batched else None
    remat = jax.checkpoint if scfg.remat_chunk else (lambda f: f)
    body = remat(lambda c: _chunk(c, worlds, gains, damping, size, cfg, scfg, axis))
    carry, _ = jax.lax.scan(lambda c, _: (body(c), None), carry, None, length=count)

    final = carry.state
    dt = jnp.asarray(cfg.robot.dt, zero.dtype)
    frozen = (total - final.steps).astype(zero.dtype)  # steps after the rollout ended
    arrival = carry.arrival + dt * frozen * jax.vmap(lambda s, w: _not_arrived(s, w, scfg))(final, worlds)
    d_final = safe_norm(final.pose[:, :2] - worlds.goal)
    remaining = jnp.where(final.reached, 0.0, d_final / gains.Vmax)
    barrier = scfg.barrier_weight * carry.barrier
    smooth = scfg.smoothness_weight * final.metrics.turn_change  # 0 unless weighted: x + 0.0 is x
    return Terms(arrival + remaining + barrier + smooth, arrival, remaining, barrier, smooth)


def surrogate(worlds: World, gains: Gains, cfg: SimConfig, scfg: SurrogateConfig) -> Array:
    """Mean surrogate time-to-goal over the batch, () [s]."""
    return jnp.mean(surrogate_terms(worlds, gains, cfg, scfg).total)


class Hard(NamedTuple):
    """The hard objective of a batch (host floats)."""

    time: float  # [s] mean time to goal, failures counted as the horizon
    success: float  # [-] fraction reached
    collision: float  # [-] fraction collided
    reached_time: float  # [s] mean time to goal over the reached worlds (nan if none)


def hard_objective(worlds: World, gains: Gains, cfg: SimConfig, *, weight=None) -> Hard:
    """Real time-to-goal, success and collisions of a batch (``turnpoint_jax.rollout.simulate``).

    Args:
      worlds: batched worlds (leading axis B), possibly split over devices and padded.
      gains: one set of gains for every world.
      cfg: static configuration; ``cfg.rollout.max_time`` is what a failure counts.
      weight: optional (B,) 1 for the worlds to count, 0 for padding rows (``optimise.batches.place``);
        default: every world counts.
    """
    from turnpoint_jax.rollout import simulate

    results, _ = simulate(worlds, gains, cfg.replace(record=False))
    real = slice(None) if weight is None else np.asarray(weight) > 0
    reached = np.asarray(results.reached)[real]
    t = np.asarray(results.time_to_goal, np.float64)[real]
    time = np.where(reached, t, cfg.rollout.max_time)
    return Hard(
        time=float(time.mean()),
        success=float(reached.mean()),
        collision=float(np.asarray(results.collided)[real].mean()),
        reached_time=float(t[reached].mean()) if reached.any() else float("nan"),
    )
