"""Training and validation worlds of a tuning run: resolved, checked for one robot setting, packed once.

All worlds of a run must share one robot setting (``turnpoint_jax.evaluate.world_setting``: radius, top
speed, horizon). BARN worlds carry the Jackal profile and generated worlds the default robot, so a run
that mixes them is refused with a one-line error rather than silently tuning one robot's gains on
another's worlds: tune each robot in its own run.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from turnpoint_jax.evaluate import world_setting
from turnpoint_jax.robots import RobotProfile
from turnpoint_jax.suites import resolve_suites
from turnpoint_jax.types import Gains, SimConfig, World
from turnpoint_jax.world import WorldSpec, batch_capacities, pack_worlds


class SettingError(ValueError):
    """Worlds of one run that need different robot settings; one line."""


class WorldSet(NamedTuple):
    """A packed set of worlds on the host (numpy), one robot setting."""

    label: str  # the spec strings, joined
    specs: tuple[WorldSpec, ...]
    worlds: World  # numpy arrays with a leading axis N

    @property
    def size(self) -> int:
        return len(self.specs)


def _setting_text(cfg: SimConfig, gains: Gains) -> str:
    return (
        f"radius {cfg.robot.radius:g} m, Vmax {float(gains.Vmax):g} m/s, horizon {cfg.rollout.max_time:g} s"
    )


def robot_setting(
    groups: Sequence[tuple[str, Sequence[WorldSpec]]], cfg: SimConfig, gains: Gains
) -> tuple[SimConfig, Gains]:
    """The one (config, gains) every world of ``groups`` runs with.

    Raises:
      SettingError: two worlds need different settings (names the two suites and their settings).
    """
    first = None
    for label, specs in groups:
        for spec in specs:
            c, g = world_setting(spec, cfg, gains)
            key = (c, float(g.Vmax))
            if first is None:
                first = (key, label, c, g)
            elif key != first[0]:
                raise SettingError(
                    f"{first[1]} ({_setting_text(first[2], first[3])}) and {label} "
                    f"({_setting_text(c, g)}) need different robot settings; tune one setting per run"
                )
    assert first is not None
    return first[2], first[3]


def pack_host(specs: Sequence[WorldSpec]) -> World:
    """Worlds packed to ``world.batch_capacities`` (as ``evaluate`` packs them), as numpy arrays."""
    seg, circ = batch_capacities(specs)
    return jax.tree.map(np.asarray, pack_worlds(specs, segment_capacity=seg, circle_capacity=circ))


def load_sets(
    train: Sequence[str],
    val: Sequence[str],
    *,
    data_dir: str | None,
    max_time: float | None,
    gains: Gains,
    robot: RobotProfile | None = None,
    settings: dict | None = None,
) -> tuple[WorldSet, WorldSet, SimConfig, Gains]:
    """Resolve, check and pack the training and validation suites.

    The horizon is the robot setting's (``SimConfig``'s 90 s, or a world's own limit such as BARN's
    100 s), shortened to ``max_time`` when given: training rollouts are the cost of tuning. ``robot``
    (``--robot``) sets the robot, its scanner and Vmax for the worlds that do not name their own;
    ``settings`` (``turning_point.parse_settings``'s, ``--settings``) the planner margins (default: the
    default settings).

    Returns:
      (train set, validation set, config, gains with the setting's Vmax).
    """
    train_suites = resolve_suites(train, data_dir=data_dir)
    val_suites = resolve_suites(val, data_dir=data_dir)
    cfg, gains = _setting(train_suites + val_suites, gains, max_time, robot, settings)
    val_set = _world_set(val_suites)
    # A world named in both is a validation world only: training never sees it.
    return _world_set(train_suites, frozenset(s.name for s in val_set.specs)), val_set, cfg, gains


def load_set(
    args: Sequence[str],
    *,
    data_dir: str | None,
    max_time: float | None,
    gains: Gains,
    robot: RobotProfile | None = None,
) -> tuple[WorldSet, SimConfig, Gains]:
    """One set of worlds with no validation split (studies of the objective, such as ``optimise.bias``):
    resolved, checked for one robot setting and packed as ``load_sets`` does.

    Returns:
      (the set, config, gains with the setting's Vmax).
    """
    suites = resolve_suites(args, data_dir=data_dir)
    cfg, gains = _setting(suites, gains, max_time, robot)
    return _world_set(suites), cfg, gains


def _setting(
    suites, gains: Gains, max_time: float | None, robot: RobotProfile | None = None, settings=None
) -> tuple[SimConfig, Gains]:
    cfg = SimConfig().replace(**(settings or {}))
    if robot is not None:
        cfg, gains = robot.apply(cfg, gains)
    cfg, gains = robot_setting([(s.label, s.specs) for s in suites], cfg, gains)
    if max_time is not None:
        cfg = cfg.replace(max_time=min(cfg.rollout.max_time, float(max_time)))
    return cfg, gains


def _world_set(suites, drop=frozenset()) -> WorldSet:
    specs = tuple(spec for s in suites for spec in s.specs if spec.name not in drop)
    if not specs:
        raise SettingError(f"{' '.join(s.label for s in suites)}: every world is also a validation world")
    return WorldSet(" ".join(s.label for s in suites), specs, pack_host(specs))


def export_subset(arg: str, folder: str, *, every: int, offset: int = 0, data_dir: str | None = None) -> int:
    """Write worlds ``offset, offset + every, ...`` of suite ``arg`` as world files into ``folder``.

    With the rule above, ``--train barn:train --val FOLDER`` then holds those worlds out of training
    (BARN has no validation split of its own, and its test split must stay unseen). Returns the count.
    """
    from pathlib import Path

    from turnpoint_jax.suites import resolve_suite
    from turnpoint_jax.world import save_world

    specs = resolve_suite(arg, data_dir=data_dir).specs[offset::every]
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    for spec in specs:
        save_world(spec, out / f"{spec.name}.json", force=True)
    return len(specs)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(prog="python -m optimise.data", description=export_subset.__doc__)
    parser.add_argument("suite")
    parser.add_argument("--every", type=int, required=True)
    parser.add_argument("--offset", type=int, default=0)
    parser.add_argument("--data")
    parser.add_argument("--out", required=True)
    a = parser.parse_args()
    n = export_subset(a.suite, a.out, every=a.every, offset=a.offset, data_dir=a.data)
    print(f"wrote {n} worlds to {a.out}")


def take(worlds: World, index: np.ndarray) -> World:
    """Rows ``index`` of host-packed worlds, as device arrays."""
    return jax.tree.map(lambda x: jnp.asarray(x[index]), worlds)
