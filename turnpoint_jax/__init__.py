"""turnpoint-jax: the turning-point navigation method of Hong & Park (2011), batched and differentiable."""

from turnpoint_jax import control, velocity
from turnpoint_jax.evaluate import Suite, evaluate
from turnpoint_jax.rollout import rollout, simulate, step
from turnpoint_jax.shortest_path import shortest_path_length
from turnpoint_jax.types import Gains, Result, SimConfig, StepRecord, World
from turnpoint_jax.world import WorldError, WorldSpec, load_world, pack_worlds, to_world

__all__ = [
    "Gains",
    "Result",
    "SimConfig",
    "StepRecord",
    "Suite",
    "World",
    "WorldError",
    "WorldSpec",
    "control",
    "evaluate",
    "load_world",
    "pack_worlds",
    "rollout",
    "shortest_path_length",
    "simulate",
    "step",
    "to_world",
    "velocity",
]
