"""Reproducible world generators (host side, numpy and scipy) and a grid feasibility check.

``generate(kind, count, seed=..., **params)`` draws ``count`` worlds of one family as validated
``WorldSpec`` objects (built through ``world_from_dict``; ``validate=False`` builds the same objects
directly, about three times as fast for ``random``, see ``generate``). World ``i`` depends only on
``(kind, seed, i, params)``: it is drawn from its own stream ``np.random.default_rng([seed, i, kind_id])``,
so ``generate(k, 10)[3]`` and ``generate(k, 100)[3]`` are the same world. Worlds are named
``f"{kind}_{seed}_{i:05d}"`` and carry ``meta = {"suite", "seed", "index", "generator", "layout"}``:
``generator`` holds every parameter (defaults filled in), ``layout`` the facts of the drawing that the
geometry does not state plainly (gap end points, U size, rooms). Coordinates are rounded to 0.1 mm;
the start heading faces the goal.

Every world is checked with ``is_feasible`` for the robot's disc (``robot_radius``, ``margin``) before
it is returned; an infeasible draw is drawn again from the same stream, and after ``MAX_ATTEMPTS``
draws ``generate`` raises ``RuntimeError``. In every kind, no obstacle (room walls excepted) comes
within ``START_GOAL_CLEARANCE`` (0.6 m) of the start or the goal.

``scale`` (every kind, default 1) makes the worlds for a larger robot: a world is drawn at scale 1 for a
disc of ``robot_radius / scale``, every length of it (the start and goal clearance too) is multiplied by
``scale``, and the feasibility check runs on the result for ``robot_radius`` itself.

Kinds (``describe_generators()`` lists every parameter with its default):

- ``random``: convex polygons (3-7 vertices on a circle 0.2-1.0 m across, squashed by up to half) and
  discs (radius 0.1-0.5 m), not overlapping, in a 10 m x 8 m room up to an area ``density``; start
  near the left wall, goal near the right. By default the obstacles keep clear of a hidden random
  route (start, 2 via points, goal), so dense rooms (up to ``density=0.25``) stay passable without
  endless redraws.
- ``utrap``: a U-shaped trap across the start-goal line, open toward the start, of random size,
  orientation and offset, in thin walls or 0.1 m polygons; optional clutter.
- ``gaps``: a wall across the room with a gap narrower than the robot on the start-goal line and a
  wide gap elsewhere.
- ``rooms``: offices along a corridor, each with a door onto it (some with doors to the next room);
  start and goal in different rooms.
- ``paperlike``: the layout of ``worlds/paper/paper_1a.json`` with every obstacle, the start and the
  goal jittered, plus a few boxes.

Spec strings (command lines, benchmark configs)::

    KIND:COUNT[:KEY=VALUE[,KEY=VALUE...]]

``KEY=VALUE`` pairs are separated by ``,`` or ``:`` (``random:100:seed=1,density=0.2`` and
``random:100:seed=1:density=0.2`` are the same); ``seed`` is a non-negative int (default 0); other
keys are the kind's parameters. ``parse_spec`` checks everything and raises ``SpecError`` with a
one-line message naming the spec and the problem.

One module per kind (``random_obstacles``, ``utrap``, ``gaps``, ``rooms``, ``paperlike``), what they share
in ``common`` (constants, plane geometry, layout pieces), the feasibility check in ``feasibility``, the
parameters and the drawing of a suite's worlds in ``family``, and the spec language and the registry of
kinds in ``spec``. A new kind is a module with its ``draw`` and its ``Generator``, added to
``spec.GENERATORS`` with a ``kind_id`` of its own.
"""

from turnpoint_jax.generators.common import (
    COORD_DECIMALS,
    FEASIBILITY_CELL,
    FEASIBILITY_MARGIN,
    MAX_ATTEMPTS,
    MAX_COUNT,
    ROBOT_RADIUS,
    START_GOAL_CLEARANCE,
    STYLES,
    THICKNESS,
    obstacle_clearance,
)
from turnpoint_jax.generators.family import Generator, Param, SpecError
from turnpoint_jax.generators.feasibility import is_feasible
from turnpoint_jax.generators.spec import (
    GENERATORS,
    describe_generators,
    generate,
    parse_spec,
    worlds_from_spec,
)

__all__ = [
    "COORD_DECIMALS",
    "FEASIBILITY_CELL",
    "FEASIBILITY_MARGIN",
    "GENERATORS",
    "MAX_ATTEMPTS",
    "MAX_COUNT",
    "ROBOT_RADIUS",
    "START_GOAL_CLEARANCE",
    "STYLES",
    "THICKNESS",
    "Generator",
    "Param",
    "SpecError",
    "describe_generators",
    "generate",
    "is_feasible",
    "obstacle_clearance",
    "parse_spec",
    "worlds_from_spec",
]
