"""Black-box tuners on the same surrogate and budget: CMA-ES (evosax) and random search.

Both evaluate candidates with ``population_losses`` (forward rollouts only, every candidate on the same
minibatch of the step), so one step costs population x batch rollouts (random search: one more candidate,
the incumbent, re-evaluated on the new minibatch so that it is compared on the same worlds).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from optimise.batches import population_losses
from optimise.methods import Method, RunSettings, StepInfo


class CMAES(Method):
    """CMA-ES (evosax ``CMA_ES``, its default weights and learning rates) in the raw parameter space.

    Validation and the kept gains use the distribution's mean.
    """

    def __init__(self, settings: RunSettings):
        super().__init__(settings)
        from evosax.algorithms import CMA_ES

        d = settings.space.size
        self.es = CMA_ES(population_size=settings.hyper.population, solution=jnp.zeros((d,), jnp.float32))
        self.es_params = self.es.default_params.replace(
            std_init=jnp.asarray(settings.hyper.sigma, jnp.float32)
        )

    def init(self, raw0):
        key = jax.random.fold_in(jax.random.PRNGKey(self.s.seed), -1 % (2**31))
        return self.es.init(key, jnp.asarray(raw0, jnp.float32), self.es_params)

    def step(self, state, index, key, worlds):
        population, state = self.es.ask(jax.random.fold_in(key, 2), state, self.es_params)
        fitness = population_losses(population, worlds, self.s.start, **self.static)
        state, _ = self.es.tell(jax.random.fold_in(key, 3), population, fitness, state, self.es_params)
        fitness = np.asarray(fitness)
        return state, StepInfo(float(fitness.min()), population.shape[0] * worlds.start.shape[0])

    def params(self, state):
        return np.asarray(state.mean)


class RandomSearch(Method):
    """Candidates drawn uniformly in [-r, r] raw units (r = ``hyper.random_range``: sigmoid 0.018-0.982
    of each log-range for r = 4), compared with the incumbent on each step's minibatch; the best is kept.
    """

    def init(self, raw0):
        return {"raw": jnp.asarray(raw0, jnp.float32)}

    def step(self, state, index, key, worlds):
        d, p, r = self.s.space.size, self.s.hyper.population, self.s.hyper.random_range
        draws = jax.random.uniform(jax.random.fold_in(key, 2), (p, d), jnp.float32, -r, r)
        candidates = jnp.concatenate([state["raw"][None, :], draws], axis=0)
        losses = np.asarray(population_losses(candidates, worlds, self.s.start, **self.static))
        best = int(np.argmin(losses))  # ties keep the incumbent (index 0)
        return {"raw": candidates[best]}, StepInfo(float(losses[best]), (p + 1) * worlds.start.shape[0])

    def params(self, state):
        return np.asarray(state["raw"])
