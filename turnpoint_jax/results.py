"""Rollout results as plain Python: per-world rows, run reports, trajectories, tables and CSV.

Host-side numpy only. ``world_row`` gives one world's entry of the eval report that
``turnpoint_jax.evaluate.evaluate`` assembles (its docstring has the layout); ``time_to_goal_s`` is null
unless the world was reached, ``summary`` averages time over the reached worlds and speed over all.
Rates are fractions in [0, 1].
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from turnpoint_jax import lyapunov, planner
from turnpoint_jax.files import atomic_write_text, check_writable
from turnpoint_jax.gains_io import gains_to_dict
from turnpoint_jax.robots import NOISE_KEYS
from turnpoint_jax.types import (
    MODE_LOCAL_MINIMUM,
    MODE_STRAIGHT,
    MODE_TURNING,
    Gains,
    Result,
    SimConfig,
    StepRecord,
)
from turnpoint_jax.version import __version__
from turnpoint_jax.world import WorldSpec

MODE_NAMES = {MODE_STRAIGHT: "straight", MODE_TURNING: "turning", MODE_LOCAL_MINIMUM: "local minimum"}
#: The run report's trajectory columns: the pose at the step's start, the applied command, the search's
#: mode, the via pose and its velocities, the command before the margins and limits (the law's) and after
#: the margins (the planner's), V (Eq. 6) at the step's start, and the step's change of V split into the
#: motion and the re-planning with the cause of a rise (``turnpoint_jax.lyapunov``; None where the step
#: has no next record or the planner has no turning points).
TRAJECTORY_COLUMNS = (
    *("t_s", "x_m", "y_m", "theta_rad", "v_mps", "w_radps", "mode"),
    *("via_x_m", "via_y_m", "via_theta_rad", "v_nv_mps", "w_nv_radps"),
    *("v_law_mps", "w_law_radps", "v_cmd_mps", "w_cmd_radps", "lyapunov"),
    *("lyapunov_dv_motion", "lyapunov_dv_replan", "lyapunov_rise"),
)
TURNING_POINT_COLUMNS = ("t_s", "x_m", "y_m", "mode")
TURNING_POINT_TOLERANCE = 0.05  # [m] turning points closer than this to a kept one are the same point


def _num(x: Any, digits: int = 4) -> float | None:
    """A JSON-safe float (None for NaN / inf), rounded to ``digits`` decimals."""
    x = float(x)
    return round(x, digits) if math.isfinite(x) else None


def _is_batched(result: Result) -> bool:
    return np.ndim(result.reached) >= 1


def unbatch(tree, index: int = 0):
    """Element ``index`` of a batched pytree (``Result`` or ``StepRecord``) as numpy arrays."""
    return type(tree)(*(np.asarray(a)[index] for a in tree))


def _as_numpy(tree):
    return type(tree)(*(np.asarray(a) for a in tree))


def single_result(result: Result) -> Result:
    """One world's ``Result`` as numpy, taking world 0 of a batch of one."""
    return unbatch(result) if _is_batched(result) else _as_numpy(result)


def single_records(records: StepRecord) -> StepRecord:
    """One world's ``StepRecord`` (T, ...) as numpy, taking world 0 of a batched (B, T, ...) record."""
    return unbatch(records) if np.ndim(records.pose) == 3 else _as_numpy(records)


class Trajectory(NamedTuple):
    """The steps of one recorded rollout before it ended (numpy)."""

    t: np.ndarray  # (N,) [s] time at the start of each step
    pose: np.ndarray  # (N, 3) [m, m, rad] pose at the start of each step
    v: np.ndarray  # (N,) [m/s] linear speed applied during the step
    w: np.ndarray  # (N,) [rad/s] angular speed applied during the step
    v_nv: np.ndarray  # (N,) [m/s] next heading velocity asked by the velocity field
    mode: np.ndarray  # (N,) int mode of the turning-point search
    turning_point: np.ndarray  # (N, 2) [m] turning point (the goal in straight mode)


def trajectory(records: StepRecord, cfg: SimConfig) -> Trajectory:
    """Steps of a recorded rollout that ran (``done`` still False at their start)."""
    rec = single_records(records)
    keep = ~np.asarray(rec.done, bool)
    n = int(np.sum(keep))
    return Trajectory(
        t=np.arange(n) * cfg.robot.dt,
        pose=np.asarray(rec.pose, np.float64)[keep],
        v=np.asarray(rec.v, np.float64)[keep],
        w=np.asarray(rec.w, np.float64)[keep],
        v_nv=np.asarray(rec.v_nv, np.float64)[keep],
        mode=np.asarray(rec.mode, np.int64)[keep],
        turning_point=np.asarray(rec.turning_point, np.float64)[keep],
    )


def distinct_turning_points(traj: Trajectory, tol: float = TURNING_POINT_TOLERANCE) -> list[tuple]:
    """Turning points used (turning and local-minimum steps), each once, in order of first use.

    Returns:
        ``(t, x, y, mode)`` per point: the first step using it, its position and that step's mode.
    """
    kept: list[tuple] = []
    for i in np.flatnonzero(traj.mode != MODE_STRAIGHT):
        p = traj.turning_point[i]
        if all(math.hypot(p[0] - q[1], p[1] - q[2]) > tol for q in kept):
            kept.append((float(traj.t[i]), float(p[0]), float(p[1]), int(traj.mode[i])))
    return kept


def world_row(
    spec: WorldSpec,
    result: Result,
    *,
    vmax: float | None = None,
    shortest: float | None = None,
    suite: str | None = None,
) -> dict[str, Any]:
    """One world's entry of the eval report, from its (unbatched) ``Result``.

    A rollout that produced NaN or infinity gets ``"non_finite": [fields]`` (``non_finite_fields``) and
    counts as neither reached, collided nor timed out; sound rows have no such key.

    Args:
      spec: the world.
      result: its outcome.
      vmax: [m/s] the robot's top speed, for the speed and time ratios.
      shortest: [m] the true shortest path for the robot's disc to the goal (None: unknown; inf:
        unreachable). ``path_ratio`` and ``time_ratio`` compare with it less the goal radius.
      suite: the label of the suite the world came from.
    """
    reached = bool(result.reached)
    time = float(result.time_to_goal)
    path = float(result.path_length)
    # The rollout ends on entering the goal disc, so its path is compared with the shortest path to the
    # disc's edge: the shortest path to the goal less the goal radius (exact when the shortest path enters
    # the disc along a straight piece, as it does unless an obstacle is within radius + goal radius of it).
    to_disc = None if shortest is None else shortest - spec.goal_radius
    known = to_disc is not None and math.isfinite(to_disc) and to_disc > 0.0
    row: dict[str, Any] = {"name": spec.name}
    if suite is not None:
        row["suite"] = suite
    row.update(
        {
            "reached": reached,
            "collided": bool(result.collided),
            "timed_out": bool(result.timed_out),
            "time_to_goal_s": _num(time, 3) if reached else None,
            "path_length_m": _num(path),
            "mean_speed_mps": _num(result.mean_speed),
            "min_clearance_m": _num(result.min_clearance),
            "local_minima": int(result.local_minima),
            "local_minimum_escapes": int(result.escapes),
            "turning_points": int(result.turning_points),
            "angular_accel_mean_radps2": _num(result.angular_accel),
        }
    )
    if vmax is not None:
        row["speed_ratio"] = _num(float(result.mean_speed) / vmax)
    if shortest is not None:
        row["shortest_path_m"] = _num(shortest) if known else None
        row["path_ratio"] = _num(path / to_disc) if known and reached else None
        if vmax is not None:
            row["time_ratio"] = _num(time / (to_disc / vmax)) if known and reached else None
    if "barn_path_length_m" in spec.meta:
        from turnpoint_jax.barn import barn_score

        row["barn_score"] = _num(barn_score(reached, time, float(spec.meta["barn_path_length_m"])))
    bad = non_finite_fields(result)
    if bad:  # a NaN pose never arrives nor collides: it is not a time-out either
        row["timed_out"] = False
        row["non_finite"] = bad
    return row


#: ``Result`` fields that are finite in every sound rollout (min_clearance: after its first step).
FINITE_FIELDS = ("path_length", "mean_speed", "min_clearance", "final_pose", "time_to_goal", "angular_accel")


def non_finite_fields(result: Result) -> list[str]:
    """Names of the fields of one (unbatched) ``Result`` that hold NaN or infinity; [] when sound."""
    return [k for k in FINITE_FIELDS if not np.all(np.isfinite(np.asarray(getattr(result, k), np.float64)))]


def summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Totals over world rows: rates over all worlds, time to goal over the reached ones."""
    n = len(rows)
    times = [r["time_to_goal_s"] for r in rows if r["reached"] and r["time_to_goal_s"] is not None]
    speeds = [r["mean_speed_mps"] for r in rows if r["mean_speed_mps"] is not None]

    def rate(key: str) -> float | None:
        return round(sum(bool(r[key]) for r in rows) / n, 4) if n else None

    return {
        "n": n,
        "success_rate": rate("reached"),
        "collision_rate": rate("collided"),
        "timeout_rate": rate("timed_out"),
        "mean_time_to_goal_s": round(sum(times) / len(times), 3) if times else None,
        "mean_speed_mps": round(sum(speeds) / len(speeds), 4) if speeds else None,
    }


def config_dict(cfg: SimConfig, gains_name: str | None = None) -> dict[str, Any]:
    """The report's ``config``: horizon [s], step [s], planner, and the gains' name when given."""
    d: dict[str, Any] = {"max_time_s": cfg.rollout.max_time, "dt_s": cfg.robot.dt, "planner": cfg.planner}
    if gains_name is not None:
        d["gains"] = gains_name
    return d


def robot_dict(cfg: SimConfig, name: str) -> dict[str, Any]:
    """The report's ``config.robot``: the robot's name and the limits and scan a run used."""
    r, s = cfg.robot, cfg.scanner
    out: dict[str, Any] = {
        "name": name,
        "radius_m": r.radius,
        "w_max_radps": r.w_max,
        "a_max_mps2": r.a_max,
        "alpha_max_radps2": r.alpha_max,
        "scanner": {
            "beams": s.num_beams,
            "fov_deg": math.degrees(s.fov),
            "max_range_m": s.max_range,
            "range_noise_m": s.range_noise_std,
        },
    }
    # A noisy run says so, under the profile's names; a noise-free one reads as before.
    out.update({key: getattr(r, field) for key, field in NOISE_KEYS.items() if getattr(r, field)})
    return out


def run_report(
    spec: WorldSpec,
    result: Result,
    records: StepRecord,
    gains: Gains,
    cfg: SimConfig,
    *,
    gains_name: str | None = None,
    shortest: float | None = None,
    suite: str | None = None,
) -> dict[str, Any]:
    """The run JSON report: the world's summary row, mode counts, trajectory and turning points."""
    r = single_result(result)
    traj = trajectory(records, cfg)
    counts = np.bincount(traj.mode, minlength=3) if len(traj.mode) else np.zeros(3, int)
    rows, check = _trajectory_rows(traj, single_records(records), gains, cfg)
    return {
        "world": {"name": spec.name, "source": spec.source},
        planner.get(cfg.planner).params_key: gains_to_dict(gains),
        "config": config_dict(cfg, gains_name),
        "summary": world_row(spec, r, vmax=float(gains.Vmax), shortest=shortest, suite=suite),
        "mode_steps": {
            "straight": int(counts[MODE_STRAIGHT]),
            "turning": int(counts[MODE_TURNING]),
            "local_minimum": int(counts[MODE_LOCAL_MINIMUM]),
        },
        "final_pose": [_num(x, 6) for x in r.final_pose],
        "trajectory_columns": list(TRAJECTORY_COLUMNS),
        "trajectory": rows,
        "turning_point_columns": list(TURNING_POINT_COLUMNS),
        "turning_points": [
            [_num(t, 3), _num(x, 6), _num(y, 6), m] for t, x, y, m in distinct_turning_points(traj)
        ],
        "lyapunov": check,
    }


def _trajectory_rows(
    traj: Trajectory, rec: StepRecord, gains: Gains, cfg: SimConfig
) -> tuple[list[list], dict[str, Any] | None]:
    """The run report's trajectory rows (``TRAJECTORY_COLUMNS``) and its Lyapunov counts
    (``lyapunov.summary``; None for a planner without turning points, a rollout of one step, or a robot
    with pose noise)."""
    keep = ~np.asarray(rec.done, bool)
    n = len(traj.t)
    noise_free = cfg.robot.pose_noise_xy == 0.0 and cfg.robot.pose_noise_heading == 0.0
    checked = planner.get(cfg.planner).turning_points and len(keep) >= 2 and noise_free
    steps = lyapunov.analyse(rec, gains, cfg) if checked else None
    numbers = np.column_stack(
        [
            np.asarray(rec.via, np.float64)[keep],
            *(np.asarray(getattr(rec, f), np.float64)[keep] for f in ("v_nv", "w_nv", "v_law", "w_law")),
            *(np.asarray(getattr(rec, f), np.float64)[keep] for f in ("v_cmd", "w_cmd", "lyapunov")),
        ]
    )
    rows = []
    for k in range(n):
        row = [_num(x, 6) for x in (traj.t[k], *traj.pose[k], traj.v[k], traj.w[k])] + [int(traj.mode[k])]
        row += [_num(x, 6) for x in numbers[k]]
        if steps is not None and k < len(steps.dv):
            cause = int(steps.cause[k])
            row += [_num(steps.dv_motion[k], 9), _num(steps.dv_replan[k], 9)]
            row += [None if cause == lyapunov.NO_RISE else lyapunov.CAUSES[cause]]
        else:
            row += [None, None, None]
        rows.append(row)
    return rows, None if steps is None else lyapunov.summary(steps)


# ---------------------------------------------------------------------------------------------
# Files and text.


def check_output_path(path: str | os.PathLike, *, force: bool) -> Path:
    """Raise now what writing ``path`` later would: an existing file without ``force``, a missing folder.

    Raises:
        FileExistsError: ``path`` exists and ``force`` is False.
        FileNotFoundError: its folder does not exist.
        IsADirectoryError: ``path`` is a folder.
        PermissionError: no file can be made in its folder (tried with a temporary file, removed again).
    """
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path}: is a folder, not a file")
    if path.exists() and not force:
        raise FileExistsError(f"{path}: exists, use --force to overwrite")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise FileNotFoundError(f"{path}: folder {str(parent)!r} does not exist")
    try:
        check_writable(parent)
    except OSError as e:
        raise PermissionError(f"{path}: cannot write in folder {str(parent)!r} ({e.strerror})") from None
    return path


def write_text_atomic(text: str, path: str | os.PathLike, *, force: bool = False) -> None:
    """Write ``text`` to ``path`` through a temp file in the same folder and a rename.

    Raises:
        FileExistsError: ``path`` exists and ``force`` is False.
    """
    atomic_write_text(path, text, force=force, exists="exists, use --force to overwrite")


def write_json_atomic(obj: Any, path: str | os.PathLike, *, force: bool = False) -> None:
    """Write ``obj`` as strict JSON (no NaN or Infinity) atomically; see ``write_text_atomic``."""
    text = json.dumps(obj, indent=2, allow_nan=False) + "\n"
    write_text_atomic(text, path, force=force)


#: The layout of the JSON reports of ``run``, ``eval``, ``compare``, ``bench`` and the demo. It rises
#: when a field is removed, renamed or changes its meaning or unit; new fields leave it as it is, so a
#: reader of version N reads every report of version N (README, 'Reports').
REPORT_SCHEMA_VERSION = 1


def stamped(report: Mapping[str, Any]) -> dict[str, Any]:
    """``report`` led by ``schema_version`` and ``turnpoint_jax_version`` (the package that wrote it)."""
    head = {"schema_version": REPORT_SCHEMA_VERSION, "turnpoint_jax_version": __version__}
    return {**head, **{k: v for k, v in report.items() if k not in head}}


def write_report(report: Mapping[str, Any], path: str | os.PathLike, *, force: bool = False) -> None:
    """Write a JSON report, ``stamped``, atomically (``write_json_atomic``)."""
    write_json_atomic(stamped(report), path, force=force)


def _cell(value: Any, digits: int = 2) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def format_table(
    rows: Sequence[Mapping[str, Any] | Sequence[Any]],
    headers: Sequence[str] | None = None,
    *,
    digits: Sequence[int] | None = None,
) -> str:
    """Plain-text table, columns padded, numbers right-aligned.

    Args:
        rows: dicts (columns: their keys, in the first row's order) or sequences of cells.
        headers: column titles; default the dict keys (for sequence rows: no header line).
        digits: decimals shown for floats in each column (default 2).

    Booleans are shown as yes/no and None as ``-``.
    """
    if not rows:
        return ""
    if isinstance(rows[0], Mapping):
        keys = list(rows[0].keys())
        headers = list(headers) if headers is not None else keys
        raw = [[r.get(k) for k in keys] for r in rows]  # type: ignore[union-attr]
    else:
        raw = [list(r) for r in rows]
    places = list(digits) if digits is not None else []
    cells = [[_cell(c, places[j] if j < len(places) else 2) for j, c in enumerate(r)] for r in raw]
    table = ([[str(h) for h in headers]] if headers is not None else []) + cells
    ncol = max(len(r) for r in table)
    numeric = [
        all(
            isinstance(r[j], int | float) and not isinstance(r[j], bool) or r[j] is None
            for r in raw
            if j < len(r)
        )
        and any(j < len(r) for r in raw)
        for j in range(ncol)
    ]
    widths = [max(len(r[j]) for r in table if j < len(r)) for j in range(ncol)]

    def line(r: Sequence[str]) -> str:
        parts = [c.rjust(widths[j]) if numeric[j] else c.ljust(widths[j]) for j, c in enumerate(r)]
        return "  ".join(parts).rstrip()

    out = [line(r) for r in table]
    if headers is not None:
        out.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(out)


def outcome(row: Mapping[str, Any]) -> str:
    """The outcome of a result row: "reached", "collided" or "timed out" (reaching counts first)."""
    if row["reached"]:
        return "reached"
    if row["collided"]:
        return "collided"
    return "timed out"


EVAL_HEADERS = (
    "world",
    "outcome",
    "time [s]",
    "path [m]",
    "speed [m/s]",
    "clearance [m]",
    "minima",
    "|dw/dt| [rad/s^2]",
)


TOTALS_NOTE = (
    "all: time = mean over reached worlds; path, speed = means; clearance = smallest; minima = total; "
    "|dw/dt| (the mean angular acceleration, smoothness) = mean"
)
EVAL_DIGITS = (0, 0, 2, 2, 3, 3, 0, 3)


def eval_table(report: Mapping[str, Any]) -> str:
    """The eval report as a table: one row per world, then a totals row."""
    rows: list[list[Any]] = [
        [
            w["name"],
            outcome(w),
            w["time_to_goal_s"],
            w["path_length_m"],
            w["mean_speed_mps"],
            w["min_clearance_m"],
            w["local_minima"],
            w.get("angular_accel_mean_radps2"),
        ]
        for w in report["worlds"]
    ]
    s = report["summary"]
    n = s["n"]
    worlds = report["worlds"]
    reached = sum(w["reached"] for w in worlds)
    collided = sum(w["collided"] for w in worlds)
    timed_out = sum(w["timed_out"] for w in worlds)
    clearances = [w["min_clearance_m"] for w in worlds if w["min_clearance_m"] is not None]
    lengths = [w["path_length_m"] for w in worlds if w["path_length_m"] is not None]
    calm = [w["angular_accel_mean_radps2"] for w in worlds if w.get("angular_accel_mean_radps2") is not None]
    rows.append(
        [
            f"all ({n} worlds)",
            f"{reached} reached, {collided} collided, {timed_out} timed out",
            s["mean_time_to_goal_s"],
            round(sum(lengths) / len(lengths), 4) if lengths else None,
            s["mean_speed_mps"],
            min(clearances) if clearances else None,
            sum(w["local_minima"] for w in worlds),
            round(sum(calm) / len(calm), 4) if calm else None,
        ]
    )
    table = format_table(rows, EVAL_HEADERS, digits=EVAL_DIGITS)
    lines = table.split("\n")
    # A rule above the totals row.
    lines.insert(len(lines) - 1, lines[1])
    lines.append(TOTALS_NOTE)
    return "\n".join(lines)


SUITE_HEADERS = (
    "suite",
    "worlds",
    "success",
    "collision",
    "timeout",
    "path / shortest",
    "time / (shortest/Vmax)",
    "speed / Vmax",
    "BARN score",
)


def _median(stats: Mapping[str, Any], key: str) -> Any:
    block = stats.get(key)
    return None if not block or block.get("median") is None else block["median"]


def _rate(stats: Mapping[str, Any], key: str) -> str:
    block = stats[key]
    if block["rate"] is None:
        return "-"
    lo, hi = block["ci95"]
    return f"{block['rate']:.3f} [{lo:.2f}, {hi:.2f}]"


def suite_table(report: Mapping[str, Any]) -> str:
    """One row per suite: rates with 95% intervals, median ratios (reached worlds), mean BARN score."""
    rows = []
    for label, st in report["suites"].items():
        barn = st.get("barn_score")
        rows.append(
            [
                label,
                st["n"],
                _rate(st, "success"),
                _rate(st, "collision"),
                _rate(st, "timeout"),
                _median(st, "path_ratio"),
                _median(st, "time_ratio"),
                _median(st, "speed_ratio"),
                None if not barn or barn.get("mean") is None else barn["mean"],
            ]
        )
    table = format_table(rows, SUITE_HEADERS, digits=(0, 0, 0, 0, 0, 3, 3, 3, 4))
    return table + "\nrates: fraction [95% Wilson interval]; ratios: medians over reached worlds (speed: all)"


def worlds_csv(rows: Sequence[Mapping[str, Any]]) -> str:
    """Per-world rows as CSV text: the union of their keys, in first-seen order; empty cells for None."""
    import csv
    import io

    columns = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: "" if r.get(k) is None else r[k] for k in columns})
    return buf.getvalue()
