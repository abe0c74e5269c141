"""Planners compared on the same worlds: the paper's Tables 3-4 (its section 6), on any suite.

Every planner runs through ``turnpoint_jax.evaluate.evaluate`` with the same robot, limits, scanner,
horizon and worlds; only ``SimConfig.planner`` and the planner's parameters differ. The true shortest
paths are computed once and shared. A small suite (``SMALL_SUITE`` worlds or fewer, such as the paper's
four experiments ``builtin:paper``) is tabulated as the paper does, path length and time per world per
planner; a larger one by rates with 95% Wilson intervals and by means over the worlds that every
planner reached (the only fair ground for path length and time).

The report (``--json``)::

    {"planners": [name, ...], "config": {...}, "params": {planner: {"name": ..., "values": {...}}},
     "summary": {planner: eval summary},
     "suites": {label: {"n", "worlds": [names], "layout": "worlds" | "rates",
                        "planners": {planner: suite statistics},
                        "common": {"n", "worlds": [names], planner: {"path_length_m", "time_to_goal_s"}},
                        "reference": {...} (builtin:paper only: the paper's own Tables 3-4)}},
     "worlds": {planner: [eval rows]}}
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from turnpoint_jax import planner
from turnpoint_jax.evaluate import (
    DEFAULT_CHUNK,
    Suite,
    evaluate,
    large_worlds_note,
    shortest_path_pool,
    world_setting,
)
from turnpoint_jax.gains_io import gains_to_dict
from turnpoint_jax.metrics import bootstrap_interval
from turnpoint_jax.results import format_table
from turnpoint_jax.types import SimConfig

SMALL_SUITE = 8  # worlds: a suite this small is tabulated world by world, as the paper's Tables 3-4

#: Row names of the paper's own rows (its Tables 3-4 name the baselines so).
PAPER_TITLES = {"tps": "paper: proposed method", "cvm": "paper: curvature velocity", "vfh": "paper: VFH"}

#: The paper's Tables 3 and 4 (path length [m], time [s]) for its four experiments, by world name.
_PAPER_WORLDS = ("paper_1a", "paper_1b", "paper_2a", "paper_2b")
PAPER_TABLES: dict[str, dict[str, tuple[float, float]]] = {
    "tps": dict(zip(_PAPER_WORLDS, ((8.0, 25.5), (7.5, 23.4), (11.0, 34.6), (11.4, 35.8)), strict=True)),
    "cvm": dict(zip(_PAPER_WORLDS, ((8.5, 27.0), (8.1, 25.0), (12.2, 36.5), (12.6, 38.2)), strict=True)),
    "vfh": dict(zip(_PAPER_WORLDS, ((8.2, 27.3), (7.9, 25.4), (12.0, 36.8), (11.8, 38.7)), strict=True)),
}


def parse_planners(text: str) -> tuple[str, ...]:
    """``"tps,vfh"`` -> ``("tps", "vfh")``.

    Raises:
        ValueError: an empty list, an unknown name or a name given twice.
    """
    names = tuple(n.strip() for n in text.split(","))
    if not names or any(not n for n in names):
        known = ", ".join(planner.names())
        raise ValueError(f"expected a comma-separated list of planners ({known}), got {text!r}")
    for n in names:
        planner.get(n)  # ValueError naming the known planners
    if len(set(names)) != len(names):
        raise ValueError(f"a planner is named twice in {text!r}")
    return names


def shortest_lengths(
    suites: Sequence[Suite], cfg: SimConfig, params: NamedTuple, warn=None
) -> dict[int, float]:
    """[m] The true shortest path of every world (index into the suites' worlds), for its robot's disc;
    worlds too large for it are left out, and ``warn`` is told once (``evaluate.large_worlds_note``)."""
    from turnpoint_jax.shortest_path import shortest_path_length, too_many_walls

    specs = [spec for suite in suites for spec in suite.specs]
    large = {i for i, spec in enumerate(specs) if too_many_walls(spec)}  # left unknown, as --no-shortest
    if large and warn is not None:
        warn(large_worlds_note([specs[i] for i in sorted(large)]))
    pool = shortest_path_pool(len(specs))
    try:
        futures = {
            i: pool.submit(shortest_path_length, spec, world_setting(spec, cfg, params)[0].robot.radius)
            for i, spec in enumerate(specs)
            if i not in large
        }
        return {i: f.result() for i, f in futures.items()}
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def _mean_block(values: list[float]) -> dict[str, Any]:
    if not values:
        return {"mean": None, "mean_ci95": None}
    ci = bootstrap_interval(values)
    return {"mean": round(float(np.mean(values)), 4), "mean_ci95": [round(v, 4) for v in ci]}


def _reference(names: Sequence[str]) -> dict[str, Any] | None:
    """The paper's own figures when a suite is exactly worlds of its Tables 3-4."""
    if not names or not all(n in PAPER_TABLES["tps"] for n in names):
        return None
    return {
        planner: {n: {"path_length_m": table[n][0], "time_to_goal_s": table[n][1]} for n in names}
        for planner, table in PAPER_TABLES.items()
    }


def compare(
    suites: Sequence[Suite],
    planners: Sequence[str],
    params: Mapping[str, NamedTuple],
    cfg: SimConfig,
    *,
    names: Mapping[str, str] | None = None,
    chunk: int = DEFAULT_CHUNK,
    shortest: bool = True,
    progress: bool = False,
    warn=None,
) -> tuple[dict[str, Any], dict[str, dict[str, float | None]]]:
    """Evaluate every planner on every world of ``suites``; the comparison report and each run's timing.

    Args:
      suites: labelled groups of worlds.
      planners: registered planner names (``turnpoint_jax.planner.names``), in table order.
      params: each planner's parameters (its ``params_type``).
      cfg: the base configuration; its ``planner`` is replaced by each planner in turn.
      names: where each planner's parameters came from (a preset or file name), for the report.
      chunk: slots of the streaming batch.
      shortest: compute the true shortest paths (once, for all planners).
      progress: progress bars on stderr.
      warn: called with one line when some worlds are too large for the exact shortest path.

    Returns:
      (report, timing): the report laid out in the module docstring, and ``{planner: evaluate timing}``.
    """
    names = dict(names or {})
    lengths = shortest_lengths(suites, cfg, params[planners[0]], warn) if shortest else None
    reports, timing = {}, {}
    for name in planners:
        c = cfg.replace(planner=name)
        reports[name], timing[name] = evaluate(
            suites,
            params[name],
            c,
            gains_name=names.get(name),
            chunk=chunk,
            shortest=False,
            progress=progress,
            shortest_lengths=lengths,
        )
    first = reports[planners[0]]
    config = {k: v for k, v in first["config"].items() if k not in ("planner", "gains")}
    out: dict[str, Any] = {
        "planners": list(planners),
        "config": config,
        "params": {n: {"name": names.get(n), "values": gains_to_dict(params[n])} for n in planners},
        "summary": {n: reports[n]["summary"] for n in planners},
        "suites": {},
        "worlds": {n: reports[n]["worlds"] for n in planners},
    }
    for label in first["suites"]:
        idx = [i for i, row in enumerate(first["worlds"]) if row["suite"] == label]
        world_names = [first["worlds"][i]["name"] for i in idx]
        common = [i for i in idx if all(reports[n]["worlds"][i]["reached"] for n in planners)]
        block: dict[str, Any] = {
            "n": len(idx),
            "worlds": world_names,
            "layout": "worlds" if len(idx) <= SMALL_SUITE else "rates",
            "planners": {n: reports[n]["suites"][label] for n in planners},
            "common": {"n": len(common), "worlds": [first["worlds"][i]["name"] for i in common]},
        }
        for n in planners:
            rows = [reports[n]["worlds"][i] for i in common]
            block["common"][n] = {
                "path_length_m": _mean_block([r["path_length_m"] for r in rows]),
                "time_to_goal_s": _mean_block([r["time_to_goal_s"] for r in rows]),
            }
        ref = _reference(world_names)
        if ref is not None:
            block["reference"] = ref
        out["suites"][label] = block
    return out, timing


def track(records, results, cfg: SimConfig) -> tuple[np.ndarray, str]:
    """One recorded rollout as ``compare_figure`` draws it: (N, 2) [m] positions and an outcome text.

    Args:
      records: the ``StepRecord`` of a batch of one world (``simulate`` with ``cfg.rollout.record``).
      results: its ``Result`` (a batch of one).
      cfg: the configuration it ran with.

    Returns:
      The positions from the start to the final pose, and e.g. "reached 22.8 s, 7.40 m" or
      "timed out at 90.0 s, 0.63 m".
    """
    from turnpoint_jax.results import outcome, single_result, trajectory

    res = single_result(results)
    traj = trajectory(records, cfg)
    xy = np.concatenate([traj.pose[:, :2], np.asarray(res.final_pose, np.float64)[None, :2]])
    row = {"reached": bool(res.reached), "collided": bool(res.collided)}
    detail = (
        f"{float(res.time_to_goal):.1f} s" if row["reached"] else f"at {len(traj.t) * cfg.robot.dt:.1f} s"
    )
    return xy, f"{outcome(row)} {detail}, {float(res.path_length):.2f} m"


# ---------------------------------------------------------------------------------------------
# Tables.


def _outcome_cell(row: Mapping[str, Any]) -> str:
    if row["reached"]:
        return f"{row['time_to_goal_s']:.1f}"
    return "collided" if row["collided"] else "timed out"


def worlds_table(report: Mapping[str, Any], label: str) -> str:
    """A small suite in the layout of the paper's Tables 3-4: per world, path [m] and time [s]."""
    block = report["suites"][label]
    names = block["worlds"]
    headers = ["planner"] + [h for w in names for h in (f"{w} path [m]", f"{w} time [s]")]
    rows: list[list[Any]] = []
    for n in report["planners"]:
        cells: list[Any] = [planner.get(n).short_title]
        for r in (r for r in report["worlds"][n] if r["suite"] == label):
            cells += [f"{r['path_length_m']:.2f}", _outcome_cell(r)]
        rows.append(cells)
    ref = block.get("reference")
    if ref is not None:
        for n, table in ref.items():
            cells = [PAPER_TITLES[n]]
            for w in names:
                cells += [f"{table[w]['path_length_m']:.1f}", f"{table[w]['time_to_goal_s']:.1f}"]
            rows.append(cells)
    note = "time: to the goal when reached; a path that did not reach is its length until the rollout ended"
    if ref is not None:
        note += "; 'paper:' rows are Hong & Park's Tables 3-4 (their robot and worlds)"
    return format_table(rows, headers) + "\n" + note


def _rate(stats: Mapping[str, Any], key: str) -> str:
    block = stats[key]
    if block["rate"] is None:
        return "-"
    lo, hi = block["ci95"]
    return f"{block['rate']:.3f} [{lo:.2f}, {hi:.2f}]"


def _mean(block: Mapping[str, Any], digits: int) -> str:
    if block["mean"] is None:
        return "-"
    lo, hi = block["mean_ci95"]
    return f"{block['mean']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _median(stats: Mapping[str, Any], key: str) -> float | None:
    block = stats.get(key)
    return None if not block or block.get("median") is None else block["median"]


def head_to_head(report: Mapping[str, Any], label: str, planner: str) -> tuple[int, int, int]:
    """On the worlds of ``label`` that every planner reached: in how many the first planner's path was
    shorter than ``planner``'s, in how many it was faster, and how many there are."""
    first = report["planners"][0]
    rows = {n: [r for r in report["worlds"][n] if r["suite"] == label] for n in report["planners"]}
    common = [i for i in range(len(rows[first])) if all(rows[n][i]["reached"] for n in rows)]
    a, b = rows[first], rows[planner]
    shorter = sum(a[i]["path_length_m"] < b[i]["path_length_m"] for i in common)
    faster = sum(a[i]["time_to_goal_s"] < b[i]["time_to_goal_s"] for i in common)
    return shorter, faster, len(common)


def rates_table(report: Mapping[str, Any], label: str) -> str:
    """A larger suite: rates with 95% intervals, and path and time over the worlds all planners reached."""
    block = report["suites"][label]
    common = block["common"]
    first = report["planners"][0]
    headers = [
        "planner",
        "worlds",
        "success",
        "collision",
        "timeout",
        f"path [m] ({common['n']} common)",
        f"time [s] ({common['n']} common)",
        "path / shortest",
        "speed / Vmax",
        f"{planner.get(first).short_title.split()[0]} shorter / faster",
    ]
    rows = []
    for n in report["planners"]:
        st = block["planners"][n]
        rows.append(
            [
                planner.get(n).short_title,
                st["n"],
                _rate(st, "success"),
                _rate(st, "collision"),
                _rate(st, "timeout"),
                _mean(common[n]["path_length_m"], 2),
                _mean(common[n]["time_to_goal_s"], 1),
                _median(st, "path_ratio"),
                _median(st, "speed_ratio"),
                "-" if n == first else "{} / {} of {}".format(*head_to_head(report, label, n)),
            ]
        )
    barn = [block["planners"][n].get("barn_score") for n in report["planners"]]
    if any(b and b.get("mean") is not None for b in barn):  # BARN worlds: the challenge's score
        headers.append("BARN score")
        for row, b in zip(rows, barn, strict=True):
            row.append(None if not b else b.get("mean"))
    table = format_table(rows, headers, digits=(0, 0, 0, 0, 0, 0, 0, 3, 3, 0, 4))
    return (
        table + "\nrates: fraction [95% Wilson interval]; path, time: means [95% interval] over the worlds "
        "every planner reached; path / shortest: median over reached worlds; speed / Vmax: median over all; "
        f"shorter / faster: common worlds where {planner.get(first).short_title}'s path was shorter, "
        "its time shorter"
    )


def suite_tables(report: Mapping[str, Any]) -> str:
    """Every suite's table, each under its label."""
    parts = []
    for label, block in report["suites"].items():
        table = worlds_table(report, label) if block["layout"] == "worlds" else rates_table(report, label)
        parts.append(f"{label} ({block['n']} worlds)\n{table}")
    return "\n\n".join(parts)


def compare_csv_rows(report: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every planner's per-world rows, each with a leading ``planner`` column."""
    return [{"planner": n, **row} for n in report["planners"] for row in report["worlds"][n]]
