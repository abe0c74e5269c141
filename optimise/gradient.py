"""The gradient tuner: Adam or Rprop (optax) on a gradient estimate of the surrogate (``--method grad``).

The pathwise estimate is each world's autodiff gradient through the rollout, damped in the backward pass
and cut per world (``optimise.batches``); the zeroth-order and blended estimates come from
``optimise.estimators``.

**Rprop** (``--optimizer rprop``; Adam by default). Adam scales each coordinate's step by its estimate's
running size, so a step is about ``lr`` whatever the estimate's sign history; on a fast robot the gains
that matter are several raw units from the start (``optimise/results/README.md``, section 5), and a
noisy minibatch estimate sends Adam's fixed-length steps back and forth. Rprop keeps one step size per
coordinate: it grows by 1.2 while the estimate's sign holds from one step to the next and halves when
the sign flips, starting at ``lr`` (``RPROP_ETA``, ``RPROP_STEP_BOUNDS``). A coordinate whose sign is
noise takes shrinking steps; one with a steady sign accelerates, up to 1 raw unit a step.

**Line search** (``--line-search N``, off by default). On a fast robot the minibatch objective has no
slope at the scale of one Adam step (``optimise/README.md``, "Gradient estimators on a fast robot"): a
step of 0.05 raw units changes nothing or flips a world. With N > 0 the step's length is chosen rather
than fixed: Adam's update u (the estimate's direction, scaled per coordinate) is tried at N lengths
s * 2^(j - N // 2), j = 0..N-1, and at length 0 (the current gains), all on the step's own minibatch in
one batch of (N + 1) x B rollouts (``batches.candidate_losses``), and the gains move by the best of them
(``pick_length``). On its own minibatch a step then never raises the objective, whichever estimate gave
the direction. The centre s follows the chosen length (``next_scale``), so the search widens while
longer steps win and narrows when none beats standing still. Adam's rate has no warm-up here (the search
sets the length from the first step) and still halves every ``half_life`` steps, which the search can
make up for.

Two variants: ``--ls-margin Z`` takes a length only where it beats standing still by Z standard errors
of its change, paired world by world, so that a minibatch's noise alone is not taken for progress; with
``--ls-split`` the direction comes from the first half of the minibatch and the length is chosen on the
other half, so that the length is not chosen on the worlds the direction came from. Measured on the
fast robot, neither helped (``optimise/results/README.md``, section 5).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax

from optimise.batches import aggregate, candidate_losses, world_gradients
from optimise.estimators import estimate
from optimise.methods import Method, RunSettings, StepInfo

#: The line search's centre length stays within these bounds (times Adam's step).
SCALE_BOUNDS = (1.0 / 64.0, 64.0)

#: Rprop (``--optimizer rprop``): a coordinate's step is multiplied by the second factor while the sign of
#: its estimate holds from one step to the next and by the first when it flips (the flipped step is not
#: taken: optax's iRprop-), within these bounds [raw units].
RPROP_ETA = (0.5, 1.2)
RPROP_STEP_BOUNDS = {"min_step_size": 1e-4, "max_step_size": 1.0}


def line_search_lengths(scale: float, n: int) -> np.ndarray:
    """(n + 1,) the lengths tried: 0 (stand still), then ``scale`` * 2^(j - n // 2) for j = 0..n-1."""
    return np.concatenate([[0.0], scale * 2.0 ** (np.arange(n) - n // 2)])


def pick_length(losses: np.ndarray, margin: float) -> int:
    """The length to take, from the losses (L, B) of each length tried (row 0: standing still) on each
    world of the minibatch.

    A length j > 0 qualifies where its mean change over standing still, paired world by world, is below
    zero by at least ``margin`` standard errors of that mean: mean_i d_ij + margin * se_j < 0, with
    d_ij = losses[j, i] - losses[0, i]. Of those, the one with the lowest mean is taken (ties: the
    shorter); none, or a non-finite loss anywhere on a length, leaves that length out; with none left
    the gains stand still (index 0). ``margin`` 0 takes any length that lowers the minibatch's mean.
    """
    losses = np.asarray(losses, np.float64)
    n, b = losses.shape
    with np.errstate(invalid="ignore"):  # inf - inf: that length is left out below
        d = losses[1:] - losses[0]
    finite = np.all(np.isfinite(d), axis=1)
    d = np.where(finite[:, None], d, 0.0)
    mean = d.mean(axis=1)
    se = d.std(axis=1, ddof=1) / np.sqrt(b) if b > 1 else np.zeros(n - 1)
    ok = finite & (mean + margin * se < 0.0)
    if not ok.any():
        return 0
    score = np.where(ok, mean, np.inf)
    return 1 + int(np.flatnonzero(score == score.min())[0])


def next_scale(lengths: np.ndarray, index: int) -> float:
    """The next search's centre: the chosen length, or, where standing still won, half the shortest
    length tried; kept within ``SCALE_BOUNDS``."""
    chosen = lengths[index] if index > 0 else 0.5 * lengths[1]
    return float(np.clip(chosen, *SCALE_BOUNDS))


class GradientDescent(Method):
    """Adam (optax) on ``hyper.estimator``'s estimate of the surrogate's gradient: the pathwise one (per-world
    clipping, optional smoothing) or a zeroth-order or blended one; with ``hyper.line_search`` > 0 the
    length of each step is searched on the step's minibatch (module docstring)."""

    def __init__(self, settings: RunSettings):
        super().__init__(settings)
        h = settings.hyper
        schedule = optax.warmup_exponential_decay_schedule(
            init_value=0.0,
            peak_value=h.lr,
            warmup_steps=0 if h.line_search else h.warmup,  # the search sets the length from the start
            transition_steps=h.half_life,
            decay_rate=0.5,
        )
        if h.optimizer == "rprop":
            inner = optax.rprop(h.lr, eta_minus=RPROP_ETA[0], eta_plus=RPROP_ETA[1], **RPROP_STEP_BOUNDS)
        else:
            inner = optax.adam(schedule)
        self.opt = optax.chain(optax.clip_by_global_norm(h.global_clip), inner)
        self._update = jax.jit(self._updates)

    def _updates(self, raw, opt_state, grad):
        return self.opt.update(grad, opt_state, raw)

    def init(self, raw0):
        raw = jnp.asarray(raw0, jnp.float32)
        state = {"raw": raw, "opt": self.opt.init(raw)}
        if self.s.hyper.line_search > 0:
            state["scale"] = jnp.asarray(1.0, jnp.float32)
        return state

    def step(self, state, index, key, worlds):
        h = self.s.hyper
        search_worlds = worlds
        if h.line_search > 0 and h.ls_split:  # the first half of the minibatch for the direction
            half = int(worlds.start.shape[0]) // 2
            worlds, search_worlds = (
                jax.tree.map(lambda x, s=s: x[s], worlds) for s in (slice(half), slice(half, None))
            )
        if h.estimator != "pathwise":
            grad, loss, rollouts = self._estimated(state, key, worlds)
        else:
            grad, loss, rollouts = self._pathwise(state, key, worlds)
        updates, opt = self._update(state["raw"], state["opt"], jnp.asarray(grad, jnp.float32))
        if h.line_search == 0:
            return {"raw": optax.apply_updates(state["raw"], updates), "opt": opt}, StepInfo(loss, rollouts)
        return self._searched(state, opt, updates, search_worlds, rollouts)

    def _pathwise(self, state, key, worlds):
        b = worlds.start.shape[0]
        raw_b = jnp.broadcast_to(state["raw"], (b, state["raw"].shape[0]))
        if self.s.hyper.smooth > 0.0:
            noise = jax.random.normal(jax.random.fold_in(key, 1), raw_b.shape, raw_b.dtype)
            raw_b = raw_b + self.s.hyper.smooth * noise
        damping = jnp.asarray([self.s.hyper.decay, self.s.hyper.state_clip], jnp.float32)
        losses, grads = world_gradients(raw_b, worlds, self.s.start, damping, **self.static)
        grad, _ = aggregate(grads, self.s.hyper.world_clip)
        return grad, float(np.mean(np.asarray(losses))), b

    def _estimated(self, state, key, worlds):
        """The zeroth-order or blended estimate (``optimise.estimators``)."""
        h = self.s.hyper
        est = estimate(
            h.estimator,
            np.asarray(state["raw"]),
            worlds,
            self.s.start,
            key=jax.random.fold_in(key, 4),
            damping=np.asarray([h.decay, h.state_clip], np.float32),
            world_clip=h.world_clip,
            samples=h.zo_samples,
            sigma=h.zo_sigma,
            shaping=h.zo_shaping,
            **self.static,
        )
        return est.grad, float(np.mean(est.losses)), est.rollouts

    def _searched(self, state, opt, updates, worlds, rollouts):
        """The step along Adam's update at the best of the line search's lengths (module docstring)."""
        lengths = line_search_lengths(float(state["scale"]), self.s.hyper.line_search)
        raw, u = np.asarray(state["raw"], np.float32), np.asarray(updates, np.float32)
        candidates = raw[None, :] + lengths[:, None].astype(np.float32) * u[None, :]
        losses = candidate_losses(candidates, worlds, self.s.start, **self.static)  # (L, B)
        index = pick_length(losses, self.s.hyper.ls_margin)
        state = {
            "raw": jnp.asarray(candidates[index]),
            "opt": opt,
            "scale": jnp.asarray(next_scale(lengths, index), jnp.float32),
        }
        b = int(worlds.start.shape[0])
        return state, StepInfo(float(losses[index].mean()), rollouts + len(lengths) * b)

    def params(self, state):
        return np.asarray(state["raw"])
