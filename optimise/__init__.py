"""Gain tuning for turnpoint-jax: gradient descent on a surrogate of time-to-goal, and black-box tuners.

``optimise.params`` (bounded parameterisation), ``optimise.objective`` (surrogate and hard objectives),
``optimise.tune`` (the loop, checkpoints, outputs), ``optimise.methods`` (a run's settings and the method
interface), ``optimise.batches`` (the batched rollouts and gradients), ``optimise.gradient`` (Adam on a
gradient estimate), ``optimise.estimators`` (the estimates), ``optimise.blackbox`` (CMA-ES, random search),
``optimise.bias`` (pathwise gradients against finite differences), ``optimise.compare`` (tables of eval
reports), ``optimise.data`` (training and validation worlds), ``optimise.cli`` (``turnpoint tune``).
See ``optimise/README.md``.
"""
