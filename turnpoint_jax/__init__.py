"""turnpoint-jax: the turning-point navigation method of Hong & Park (2011), batched and differentiable.

Importing the package registers the built-in planners (``tps`` and the baselines ``vfh``, ``cvm``, ``dwa``)
before anything else runs.
"""

from turnpoint_jax import (
    baselines,
    control,
    lyapunov,
    planner,
    tps,  # noqa: F401  (registers "tps"; registry.BUILT_IN fixes the table order)
    velocity,
)
from turnpoint_jax.env import Env, Policy, Reward
from turnpoint_jax.evaluate import Suite, evaluate
from turnpoint_jax.rollout import init_state, rollout, simulate, step
from turnpoint_jax.shortest_path import shortest_path_length
from turnpoint_jax.types import (
    Gains,
    Margins,
    Observation,
    Result,
    Robot,
    RobotState,
    Rollout,
    Scanner,
    Search,
    SimConfig,
    SimState,
    StepRecord,
    World,
)
from turnpoint_jax.version import __version__
from turnpoint_jax.world import WorldError, WorldSpec, load_world, pack_worlds, to_world

__all__ = [
    "__version__",
    "Env",
    "Gains",
    "Margins",
    "Observation",
    "Policy",
    "Result",
    "Reward",
    "RobotState",
    "Robot",
    "Rollout",
    "Scanner",
    "Search",
    "SimConfig",
    "SimState",
    "StepRecord",
    "Suite",
    "World",
    "WorldError",
    "baselines",
    "WorldSpec",
    "control",
    "evaluate",
    "init_state",
    "load_world",
    "lyapunov",
    "pack_worlds",
    "planner",
    "rollout",
    "shortest_path_length",
    "simulate",
    "step",
    "to_world",
    "velocity",
]
