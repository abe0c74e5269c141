"""One step of the planner, recomputed for a recorded pose (the paper's Figs. 2-6 and 14-15).

``step_view`` recomputes what the planner sees and decides at a pose, ``record_step_view`` does it at a
step of a recorded rollout, and ``plot_step`` draws it.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from turnpoint_jax import planner
from turnpoint_jax.corners import extract_corners
from turnpoint_jax.plotting.common import (
    BLACK,
    BLUE,
    GREEN,
    ORANGE,
    PURPLE,
    SKY_BLUE,
    draw_robot,
    padded_world,
)
from turnpoint_jax.raycast import raycast
from turnpoint_jax.results import MODE_NAMES, single_records, trajectory
from turnpoint_jax.tps import plan
from turnpoint_jax.types import MODE_STRAIGHT, MODE_TURNING, Gains, SimConfig, StepRecord
from turnpoint_jax.world import WorldSpec


class StepView(NamedTuple):
    """What the planner sees and decides at one pose, recomputed from the world (numpy arrays).

    The scan is noise-free (a rollout with range noise saw a slightly different one).
    """

    t: float  # [s] time of the step (0 for a free-standing pose)
    pose: np.ndarray  # (3,) [m, m, rad] robot pose
    scan_points: np.ndarray  # (K, 2) [m] end points of the beams (at maximum range where nothing returns)
    hit: np.ndarray  # (K,) bool, the beam returned a point
    groups: list  # [(n_i, 2)] [m] the points of each group of the scanning line, in scan order
    corners: np.ndarray  # (C, 2) [m] corner points (iterative end-point fit)
    free_segments: np.ndarray  # (F, 2, 2) [m] the two end points of each free segment
    free_width: np.ndarray  # (F,) [m] width of each free segment
    turning_point: np.ndarray  # (2,) [m] p_t (the goal in straight mode)
    via: np.ndarray  # (3,) [m, m, rad] next via pose p_nv (the DRC tangent point)
    mode: int  # MODE_STRAIGHT / MODE_TURNING / MODE_LOCAL_MINIMUM
    v_nv: float  # [m/s] next heading velocity


@functools.partial(jax.jit, static_argnames=("cfg",))
def _planner_view(pose, memory, world, gains, cfg):
    scan = raycast(pose, world, cfg)
    corners, groups = extract_corners(scan, cfg)
    return scan, corners, groups, plan(pose, memory, scan, world.goal, world.start[:2], gains, cfg)


@functools.partial(jax.jit, static_argnames=("cfg",))
def _scan_view(pose, world, cfg):
    scan = raycast(pose, world, cfg)
    return (scan, *extract_corners(scan, cfg))


def _free_segments(points: np.ndarray, start: np.ndarray, end: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(F, 2, 2) gaps of the scanning line between consecutive groups, and at the edges of the view.

    A group's first point (not on the first beam) closes the gap on its right, opened by the previous
    group's last point or by the right edge beam at maximum range; the last group's last point (not on
    the last beam) opens a gap closed by the left edge beam (the paper's Steps A1-A2; docs/method-notes.md,
    table row 4).
    """
    k = len(points)
    starts, ends = np.flatnonzero(start), np.flatnonzero(end)
    segments = []
    for i, s in enumerate(starts):
        if s > 0:
            segments.append((points[ends[i - 1]] if i > 0 else edges[0], points[s]))
    if len(ends) and ends[-1] < k - 1:
        segments.append((points[ends[-1]], edges[1]))
    return np.asarray(segments, np.float64).reshape(-1, 2, 2)


def step_view(
    spec: WorldSpec,
    pose,
    gains: Gains,
    cfg: SimConfig,
    *,
    memory: int = 0,
    t: float = 0.0,
) -> StepView:
    """The scan, groups, corners, free segments and planner decision at ``pose``.

    Recomputed with ``raycast``, ``corners.extract_corners`` and ``tps.plan`` (the search and the via
    pose), exactly as the rollout's step computes them, but without range noise. For a planner without
    turning points (``Planner.turning_points`` false) the scan and its segmentation are the same and the
    decision is the straight line to the goal (``v_nv`` NaN), as its records hold.

    Args:
        spec: the world.
        pose: (3,) [m, m, rad] robot pose.
        gains: the gains (R_D and the velocity field).
        cfg: the configuration (scanner, segmentation, search budgets).
        memory: remembered local-minimum side (0 none, +1 left, -1 right), as the rollout carried it.
        t: [s] time of the step, for labels.
    """
    cfg = cfg.replace(range_noise_std=0.0, record=False)
    pose = jnp.asarray(pose, jnp.float32)
    gains = jax.tree.map(lambda g: jnp.asarray(g, jnp.float32), gains)
    world = padded_world(spec)
    if planner.get(getattr(cfg, "planner", "tps")).turning_points:
        scan, corners, groups, p = _planner_view(pose, jnp.int32(memory), world, gains, cfg)
        turning_point, via, mode, v_nv = p.turning_point, p.via, int(p.mode), float(p.v_nv)
    else:  # a baseline planner: the same scan and segmentation, no turning point (as its records hold)
        scan, corners, groups = _scan_view(pose, world, cfg)
        to_goal = np.asarray(spec.goal, np.float64) - np.asarray(pose[:2], np.float64)
        turning_point = np.asarray(spec.goal, np.float64)
        via = np.append(turning_point, math.atan2(to_goal[1], to_goal[0]))
        mode, v_nv = MODE_STRAIGHT, math.nan
    points = np.asarray(scan.points, np.float64)
    hit = np.asarray(scan.hit, bool)
    start, end = np.asarray(groups.start, bool), np.asarray(groups.end, bool)
    angles = np.asarray(scan.angles, np.float64)[[0, -1]]
    origin = np.asarray(pose[:2], np.float64)
    edges = origin + cfg.scanner.max_range * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    free = _free_segments(points, start, end, edges)
    return StepView(
        t=float(t),
        pose=np.asarray(pose, np.float64),
        scan_points=points,
        hit=hit,
        groups=[points[s : e + 1] for s, e in zip(np.flatnonzero(start), np.flatnonzero(end), strict=True)],
        corners=np.asarray(corners.points, np.float64)[np.asarray(corners.valid, bool)],
        free_segments=free,
        free_width=np.linalg.norm(free[:, 1] - free[:, 0], axis=-1),
        turning_point=np.asarray(turning_point, np.float64),
        via=np.asarray(via, np.float64),
        mode=mode,
        v_nv=v_nv,
    )


def record_step_view(
    spec: WorldSpec, records: StepRecord, step: int, gains: Gains, cfg: SimConfig
) -> StepView:
    """``step_view`` at step ``step`` of a recorded rollout (negative: from its last step).

    The planner's remembered local-minimum side is not recorded: it is the one of 0, +1, -1 whose
    recomputed turning point is the recorded one. The recorded turning point, via pose, mode and v_nv
    are what the view shows.

    Raises:
        IndexError: ``step`` is outside the steps the rollout ran.
    """
    traj = trajectory(records, cfg)
    n = len(traj.t)
    if not -n <= step < n:
        raise IndexError(f"step {step} is outside the {n} steps of the rollout")
    step %= n
    rec = single_records(records)
    index = np.flatnonzero(~np.asarray(rec.done, bool))[step]
    recorded_tp = np.asarray(rec.turning_point[index], np.float64)
    view = None
    for memory in (0, 1, -1):
        view = step_view(spec, traj.pose[step], gains, cfg, memory=memory, t=float(traj.t[step]))
        if view.mode == int(traj.mode[step]) and np.allclose(view.turning_point, recorded_tp, atol=1e-3):
            break
    return view._replace(
        turning_point=recorded_tp,
        via=np.asarray(rec.via[index], np.float64),
        mode=int(traj.mode[step]),
        v_nv=float(traj.v_nv[step]),
    )


FREE_COLOUR = SKY_BLUE  # free segments of the scanning line
CORNER_COLOUR = BLACK


def plot_step(ax: Axes, view: StepView, gains: Gains, cfg: SimConfig, *, legend: bool = False) -> list:
    """Draw one planner step on ``ax``: the scanning line, corners, free segments, robot and decision.

    Free segments wider than the robot's diameter are solid, narrower ones dotted. In turning and
    local-minimum mode the turning point is drawn with its DRC (radius ``gains.RD``) and the straight
    path to the DRC's tangent point (the via pose).

    Returns:
        Legend handles of what was drawn.
    """
    rd = float(np.asarray(getattr(gains, "RD", np.nan)))  # baseline planners have no DRC
    handles = _draw_scan_line(ax, view)
    handles += _draw_free_segments(ax, view, cfg.robot.radius)
    draw_robot(ax, view.pose, cfg.robot.radius, linewidth=1.2, zorder=7)
    handles.append(Line2D([], [], color=BLACK, marker="o", fillstyle="none", linestyle="none", label="robot"))
    handles += _draw_decision(ax, view, rd)
    if legend:
        ax.legend(handles=handles, loc="best", fontsize=7)
    return handles


def _draw_scan_line(ax: Axes, view: StepView) -> list:
    """The scan's points, its groups joined up, and the corners."""
    handles = []
    hits = view.scan_points[view.hit]
    if len(hits):
        ax.plot(hits[:, 0], hits[:, 1], ".", color=GREEN, markersize=2.5, zorder=5)
    for group in view.groups:
        ax.plot(group[:, 0], group[:, 1], color=GREEN, linewidth=0.9, zorder=5)
    handles.append(
        Line2D([], [], color=GREEN, marker=".", linewidth=0.9, label=f"scan at t = {view.t:.2f} s")
    )
    if len(view.corners):
        ax.plot(
            view.corners[:, 0],
            view.corners[:, 1],
            "o",
            markersize=3.5,
            markerfacecolor="white",
            markeredgecolor=CORNER_COLOUR,
            markeredgewidth=0.8,
            zorder=6,
        )
        handles.append(
            Line2D(
                [],
                [],
                marker="o",
                markerfacecolor="white",
                markeredgecolor=CORNER_COLOUR,
                linestyle="none",
                label="corners",
            )
        )
    return handles


def _draw_free_segments(ax: Axes, view: StepView, radius: float) -> list:
    """The free segments: solid where wider than the robot's diameter (``radius`` [m]), dotted where not."""
    handles = []
    wide = view.free_width > 2.0 * radius
    for style, mask, label in (("-", wide, "free segment"), (":", ~wide, "free segment < robot diameter")):
        if mask.any():
            ax.add_collection(
                LineCollection(
                    view.free_segments[mask], colors=FREE_COLOUR, linewidths=2.0, linestyles=style, zorder=4
                )
            )
            handles.append(Line2D([], [], color=FREE_COLOUR, linewidth=2.0, linestyle=style, label=label))
    return handles


def _draw_decision(ax: Axes, view: StepView, rd: float) -> list:
    """The turning point with its DRC (radius ``rd`` [m]) in turning and local-minimum mode, and the
    straight path from the robot to the next via position."""
    handles = []
    x, y, _ = view.pose
    if view.mode != MODE_STRAIGHT:
        colour = ORANGE if view.mode == MODE_TURNING else PURPLE
        tx, ty = view.turning_point
        ax.add_patch(Circle((tx, ty), rd, fill=False, edgecolor=colour, linewidth=1.6, zorder=6))
        ax.plot([tx], [ty], "D" if view.mode == MODE_TURNING else "s", color=colour, markersize=6, zorder=7)
        handles.append(
            Line2D(
                [],
                [],
                color=colour,
                marker="D" if view.mode == MODE_TURNING else "s",
                linewidth=1.6,
                label=f"{MODE_NAMES[view.mode]} point p_t at the step + DRC",
            )
        )
    vx, vy, _ = view.via
    ax.plot([x, vx], [y, vy], color=BLUE, linestyle="--", linewidth=1.2, zorder=6)
    ax.plot([vx], [vy], "^", color=BLUE, markersize=5, zorder=7)
    handles.append(Line2D([], [], color=BLUE, marker="^", linestyle="--", label="next via position p_nv"))
    return handles
