"""The table of registered planners, by name (``turnpoint_jax.planner`` fills and reads it).

It imports nothing of the project, so that ``types.SimConfig`` can refuse an unknown planner's name when
it is built without an import cycle. Use ``turnpoint_jax.planner.register`` and ``planner.get``.
"""

from __future__ import annotations

from typing import Any

#: Planner name -> ``planner.Planner``.
PLANNERS: dict[str, Any] = {}

#: The built-in planners in table order (the method, then the paper's baselines and the DWA); the order
#: they register in follows the imports, so it is fixed here.
BUILT_IN = ("tps", "vfh", "cvm", "dwa")


def names() -> tuple[str, ...]:
    """The registered planners' names: the built-ins in table order, then the others as registered."""
    return tuple(n for n in BUILT_IN if n in PLANNERS) + tuple(n for n in PLANNERS if n not in BUILT_IN)
