"""The gradient tuner: Adam (optax) on a gradient estimate of the surrogate (``--method grad``).

The pathwise estimate is each world's autodiff gradient through the rollout, damped in the backward pass
and cut per world (``optimise.batches``); the zeroth-order and blended estimates come from
``optimise.estimators``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax

from optimise.batches import aggregate, world_gradients
from optimise.estimators import estimate
from optimise.methods import Method, RunSettings, StepInfo


class GradientDescent(Method):
    """Adam (optax) on ``hyper.estimator``'s estimate of the surrogate's gradient: the pathwise one (per-world
    clipping, optional smoothing) or a zeroth-order or blended one."""

    def __init__(self, settings: RunSettings):
        super().__init__(settings)
        h = settings.hyper
        schedule = optax.warmup_exponential_decay_schedule(
            init_value=0.0,
            peak_value=h.lr,
            warmup_steps=h.warmup,
            transition_steps=h.half_life,
            decay_rate=0.5,
        )
        self.opt = optax.chain(optax.clip_by_global_norm(h.global_clip), optax.adam(schedule))
        self._update = jax.jit(self._apply)

    def _apply(self, raw, opt_state, grad):
        updates, opt_state = self.opt.update(grad, opt_state, raw)
        return optax.apply_updates(raw, updates), opt_state

    def init(self, raw0):
        raw = jnp.asarray(raw0, jnp.float32)
        return {"raw": raw, "opt": self.opt.init(raw)}

    def step(self, state, index, key, worlds):
        if self.s.hyper.estimator != "pathwise":
            return self._estimated_step(state, key, worlds)
        b = worlds.start.shape[0]
        raw_b = jnp.broadcast_to(state["raw"], (b, state["raw"].shape[0]))
        if self.s.hyper.smooth > 0.0:
            noise = jax.random.normal(jax.random.fold_in(key, 1), raw_b.shape, raw_b.dtype)
            raw_b = raw_b + self.s.hyper.smooth * noise
        damping = jnp.asarray([self.s.hyper.decay, self.s.hyper.state_clip], jnp.float32)
        losses, grads = world_gradients(raw_b, worlds, self.s.start, damping, **self.static)
        grad, _ = aggregate(grads, self.s.hyper.world_clip)
        raw, opt = self._update(state["raw"], state["opt"], jnp.asarray(grad, jnp.float32))
        return {"raw": raw, "opt": opt}, StepInfo(float(np.mean(np.asarray(losses))), b)

    def _estimated_step(self, state, key, worlds):
        """A step on the zeroth-order or blended estimate (``optimise.estimators``)."""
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
        raw, opt = self._update(state["raw"], state["opt"], jnp.asarray(est.grad, jnp.float32))
        return {"raw": raw, "opt": opt}, StepInfo(float(np.mean(est.losses)), est.rollouts)

    def params(self, state):
        return np.asarray(state["raw"])
