"""Animations of recorded rollouts: the robot with its live scan, trail and turning point (GIF or MP4).

An animation is built from ``StepRecord``s, so it works for any planner that ``simulate`` records. Each
frame shows, per planner, the world, the trail so far (coloured by speed), the robot's disc and heading,
the scan it sees from that pose (recomputed, noise-free), and while it avoids an obstacle the planner's
current turning point with its DRC and the next via position. A speed panel below (or beside) the maps
draws v(t) with a moving cursor.

Frames are a subsample of the control steps (``frame_indices``), evenly spread in time and always
ending on the final pose. GIFs are written with matplotlib's ``PillowWriter``; MP4 needs ``ffmpeg`` on
the PATH. Files are written atomically: into a hidden temporary folder beside the target, then renamed.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib import animation as mpl_animation
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from turnpoint_jax.plotting import (
    BLACK,
    BLUE,
    GREEN,
    ORANGE,
    PALETTE,
    PURPLE,
    SPEED_CMAP,
    STYLE,
    padded_world,
    plot_world,
)
from turnpoint_jax.raycast import raycast
from turnpoint_jax.results import MODE_NAMES, check_output_path, single_records, single_result
from turnpoint_jax.types import MODE_STRAIGHT, MODE_TURNING, Gains, Result, SimConfig, StepRecord
from turnpoint_jax.world import WorldSpec

DEFAULT_FRAMES = 120  # frames of an animation at most
DEFAULT_FPS = 15  # [1/s] frames per second of the written file
DEFAULT_DPI = 80  # [dots per inch] of the written frames
FORMATS = ("gif", "mp4")


class AnimationPathError(ValueError):
    """An animation output that cannot be written (its suffix, or a missing ffmpeg for MP4)."""


def check_animation_path(path: str | os.PathLike) -> str:
    """The animation format of ``path`` from its suffix: ``"gif"``, or ``"mp4"`` when ffmpeg exists.

    Raises:
        AnimationPathError: another suffix, or ``.mp4`` without ffmpeg on the PATH.
    """
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in FORMATS:
        shown = suffix or "(none)"
        raise AnimationPathError(
            f"{path}: unsupported animation type {shown!r} (use .gif, or .mp4 with ffmpeg)"
        )
    if suffix == "mp4" and not mpl_animation.writers.is_available("ffmpeg"):
        raise AnimationPathError(
            f"{path}: writing MP4 needs ffmpeg, which is not on the PATH (or write a .gif)"
        )
    return suffix


def frame_indices(num_states: int, frames: int = DEFAULT_FRAMES) -> np.ndarray:
    """Indices of ``min(frames, num_states)`` states spread evenly from the first to the last.

    Args:
        num_states: states of the rollout (its steps plus the final pose).
        frames: frames wanted (>= 1).

    Returns:
        (F,) int increasing indices, the first 0 and (for F > 1) the last ``num_states - 1``.
    """
    if num_states < 1:
        raise ValueError("an animation needs at least one state")
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    count = min(int(frames), int(num_states))
    if count == 1:
        return np.zeros(1, int)
    # Spacing (num_states - 1) / (count - 1) >= 1: the rounded indices are distinct.
    return np.round(np.linspace(0.0, num_states - 1, count)).astype(int)


class Track(NamedTuple):
    """One planner's rollout as states: each control step's start, then the final pose (numpy)."""

    t: np.ndarray  # (N + 1,) [s]
    pose: np.ndarray  # (N + 1, 3) [m, m, rad]
    v: np.ndarray  # (N + 1,) [m/s] speed applied from this state (the last repeats the last step's)
    mode: np.ndarray  # (N + 1,) int planner mode at this state
    turning_point: np.ndarray  # (N + 1, 2) [m]
    via: np.ndarray  # (N + 1, 3) [m, m, rad] next via pose
    outcome: str  # "reached", "collided", "timed out" or "" (unknown)


def track(records: StepRecord, cfg: SimConfig, result: Result | None = None) -> Track:
    """The states of one recorded rollout ((T, ...) or a batch of one), ending on the final pose.

    Without ``result`` the last recorded pose stands for the final one.
    """
    rec = single_records(records)
    keep = ~np.asarray(rec.done, bool)
    pose = np.asarray(rec.pose, np.float64)[keep]
    v = np.asarray(rec.v, np.float64)[keep]
    mode = np.asarray(rec.mode, np.int64)[keep]
    tp = np.asarray(rec.turning_point, np.float64)[keep]
    via = np.asarray(rec.via, np.float64)[keep]
    outcome = ""
    if result is not None:
        res = single_result(result)
        final = np.asarray(res.final_pose, np.float64)
        outcome = "reached" if bool(res.reached) else "collided" if bool(res.collided) else "timed out"
    else:
        final = pose[-1] if len(pose) else np.asarray(rec.pose, np.float64)[0]
    if not len(pose):  # a rollout that never ran: its start is its only state
        pose, v = final[None], np.zeros(1)
        mode, tp, via = np.zeros(1, np.int64), final[None, :2], final[None]
    n = len(pose)
    return Track(
        t=np.arange(n + 1) * cfg.robot.dt,
        pose=np.vstack([pose, final[None]]),
        v=np.append(v, v[-1]),
        mode=np.append(mode, mode[-1]),
        turning_point=np.vstack([tp, tp[-1:]]),
        via=np.vstack([via, via[-1:]]),
        outcome=outcome,
    )


@functools.partial(jax.jit, static_argnames=("cfg",))
def _scans(poses, world, cfg):
    scan = jax.vmap(lambda p: raycast(p, world, cfg))(poses)
    return scan.points, scan.hit


@dataclasses.dataclass
class RolloutAnimation:
    """A figure, the artists that move, and a function that sets them for frame i.

    Frames are rendered by blitting: the still parts (world, axes, legends) are drawn once and each frame
    draws only the moving artists over them. ``frame(i)`` gives one frame as an image array, ``save``
    writes them all.
    """

    figure: Figure
    num_frames: int
    update: Callable[[int], None]
    animated: list = dataclasses.field(default_factory=list)

    def frames(self, *, dpi: int = DEFAULT_DPI) -> Iterator[np.ndarray]:
        """Every frame in order, as (H, W, 4) uint8 RGBA arrays at ``dpi``."""
        fig = self.figure
        fig.set_dpi(dpi)
        canvas = fig.canvas
        for artist in self.animated:
            artist.set_animated(True)
        with rc_context(STYLE):
            canvas.draw()  # the still background: animated artists are left out
            background = canvas.copy_from_bbox(fig.bbox)
            for i in range(self.num_frames):
                self.update(i)
                canvas.restore_region(background)
                for artist in self.animated:
                    fig.draw_artist(artist)
                yield np.asarray(canvas.buffer_rgba()).copy()

    def frame(self, i: int, *, dpi: int = DEFAULT_DPI) -> np.ndarray:
        """Frame ``i`` as an (H, W, 4) uint8 RGBA array (negative: from the end)."""
        if not -self.num_frames <= i < self.num_frames:
            raise IndexError(f"frame {i} of {self.num_frames}")
        i %= self.num_frames
        for k, image in enumerate(self.frames(dpi=dpi)):
            if k == i:
                return image
        raise AssertionError("unreachable")

    def save(
        self,
        path: str | os.PathLike,
        *,
        fps: int = DEFAULT_FPS,
        dpi: int = DEFAULT_DPI,
        force: bool = False,
    ) -> int:
        """Write every frame to ``path`` (``.gif``, or ``.mp4`` with ffmpeg), atomically.

        Returns:
            The number of frames written.

        Raises:
            AnimationPathError: the suffix is not one of ``FORMATS``, or ffmpeg is missing for MP4.
            FileExistsError: ``path`` exists and ``force`` is False.
        """
        fmt = check_animation_path(path)
        path = check_output_path(path, force=force)
        if fps < 1:
            raise ValueError(f"fps must be >= 1, got {fps}")
        writer = mpl_animation.PillowWriter(fps=fps) if fmt == "gif" else mpl_animation.FFMpegWriter(fps=fps)
        frames = self.frames(dpi=dpi)
        first = next(frames)
        # The writer grabs frames from a bare figure that only shows the rendered image: one cheap draw
        # per frame instead of the whole figure's.
        height, width = first.shape[:2]
        screen = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        FigureCanvasAgg(screen)
        shown = screen.figimage(first, origin="upper")
        # A hidden temporary folder beside the target: the writer sees the real suffix, a glob for it in
        # the target's folder never sees a half-written file, and the rename stays on one file system.
        folder = tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        count = 0
        try:
            tmp = Path(folder) / path.name
            with writer.saving(screen, tmp, dpi):
                for image in itertools.chain([first], frames):
                    shown.set_data(image)
                    writer.grab_frame()
                    count += 1
            os.replace(tmp, path)
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        return count


def _freeze_layout(fig: Figure) -> None:
    """Lay the figure out once, so that frames do not jitter as their titles change."""
    fig.draw_without_rendering()
    fig.set_layout_engine("none")


def _map_panel(ax, spec: WorldSpec, tr: Track, scans, cfg: SimConfig, rd: float, vmax: float, title: str):
    """One planner's map: returns a function setting its artists to state i (of frame f), and the artists."""
    plot_world(spec, ax)
    norm = Normalize(0.0, max(vmax, float(tr.v.max(initial=0.0))))
    trail = LineCollection([], cmap=SPEED_CMAP, norm=norm, linewidths=2.0, zorder=4)
    ax.add_collection(trail)
    (scan_line,) = ax.plot([], [], ".", color=GREEN, markersize=2.0, zorder=5)
    disc = Circle((0.0, 0.0), cfg.robot.radius, facecolor="white", edgecolor=BLACK, linewidth=1.2, zorder=7)
    ax.add_patch(disc)
    (heading,) = ax.plot([], [], color=BLACK, linewidth=1.2, zorder=8)
    drc = Circle((0.0, 0.0), rd, fill=False, edgecolor=ORANGE, linewidth=1.4, zorder=6, visible=False)
    ax.add_patch(drc)
    (tp_marker,) = ax.plot([], [], "D", color=ORANGE, markersize=5, zorder=7)
    (via_line,) = ax.plot([], [], "--", color=BLUE, linewidth=1.0, zorder=6)
    ax.set_title(title, fontsize=9)
    # The clock and state inside the map's corner: a changing title could outgrow the space laid out for it.
    clock = ax.text(
        0.02,
        0.98,
        "",
        transform=ax.transAxes,
        ha="left",
        va="top",
        fontsize=7.5,
        zorder=9,
        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1.5},
    )
    points, hits = scans

    def draw(i: int, frame: int) -> None:
        i = min(i, len(tr.t) - 1)
        xy = tr.pose[: i + 1, :2]
        trail.set_segments(np.stack([xy[:-1], xy[1:]], axis=1) if i > 0 else [])
        trail.set_array(tr.v[:i] if i > 0 else np.zeros(0))
        pts = points[frame][hits[frame]]
        scan_line.set_data(pts[:, 0], pts[:, 1])
        x, y, th = tr.pose[i]
        disc.center = (x, y)
        heading.set_data([x, x + cfg.robot.radius * np.cos(th)], [y, y + cfg.robot.radius * np.sin(th)])
        mode = int(tr.mode[i])
        avoiding = mode != MODE_STRAIGHT and i < len(tr.t) - 1
        colour = ORANGE if mode == MODE_TURNING else PURPLE
        drc.set_visible(avoiding)
        drc.center = tuple(tr.turning_point[i])
        drc.set_edgecolor(colour)
        tp_marker.set_data(
            [tr.turning_point[i, 0]] if avoiding else [], [tr.turning_point[i, 1]] if avoiding else []
        )
        tp_marker.set_color(colour)
        via_line.set_data([x, tr.via[i, 0]] if avoiding else [], [y, tr.via[i, 1]] if avoiding else [])
        ended = i == len(tr.t) - 1
        state = (tr.outcome or "end") if ended else f"{MODE_NAMES[mode]}, v = {tr.v[i]:.2f} m/s"
        clock.set_text(f"t = {tr.t[i]:5.2f} s   {state}")

    return draw, [trail, scan_line, drc, via_line, tp_marker, disc, heading, clock]


def _animation(
    spec: WorldSpec,
    tracks: Mapping[str, Track],
    cfg: SimConfig,
    gains: Gains | None,
    *,
    frames: int,
    scan: bool,
    side_by_side_speed: bool,
) -> RolloutAnimation:
    labels = list(tracks)
    if not labels:
        raise ValueError("no rollout to animate")
    rd = float(np.asarray(getattr(gains, "RD", 0.4)))  # [m] the DRC radius; baselines have none
    vmax = (
        float(np.asarray(gains.Vmax)) if gains is not None else max(float(t.v.max()) for t in tracks.values())
    )
    longest = max(len(t.t) for t in tracks.values())
    states = frame_indices(longest, frames)
    scans = _frame_scans(spec, tracks, cfg, states, scan=scan)

    with rc_context(STYLE):
        n = len(labels)
        fig, map_axes, speed_ax = _layout(spec, n, side_by_side_speed=side_by_side_speed)
        panels = [
            _map_panel(ax, spec, tracks[label], scans[label], cfg, rd, vmax, label if n > 1 else spec.name)
            for ax, label in zip(map_axes, labels, strict=True)
        ]
        cursor = _speed_panel(speed_ax, tracks, cfg, vmax)
        map_axes[0].legend(
            handles=[
                Line2D([], [], color=GREEN, marker=".", linestyle="none", label="scan"),
                Line2D([], [], color=ORANGE, marker="D", label="turning point + DRC"),
                Line2D([], [], color=PURPLE, marker="D", label="local minimum point + DRC"),
                Line2D([], [], color=BLUE, linestyle="--", label="to next via position p_nv"),
            ],
            loc="upper center",
            bbox_to_anchor=(0.5, -0.12),
            ncol=2,
            fontsize=6.5,
            frameon=False,
        )
        _freeze_layout(fig)

    def update(frame: int) -> None:
        i = int(states[frame])
        for draw, _ in panels:
            draw(i, frame)
        cursor.set_xdata([i * cfg.robot.dt, i * cfg.robot.dt])

    update(0)
    moving = [cursor] + [artist for _, artists in panels for artist in artists]
    return RolloutAnimation(figure=fig, num_frames=len(states), update=update, animated=moving)


def _frame_scans(spec: WorldSpec, tracks: Mapping[str, Track], cfg: SimConfig, states, *, scan: bool) -> dict:
    """``{label: (points (F, K, 2) [m], hit (F, K) bool)}``: each track's noise-free scan at the pose of
    every frame's state (``states`` (F,)); one empty beam per frame without ``scan``."""
    world = padded_world(spec)
    scan_cfg = cfg.replace(range_noise_std=0.0, record=False)
    scans = {}
    for label, tr in tracks.items():
        poses = tr.pose[np.minimum(states, len(tr.t) - 1)]
        if scan:
            # Padded to a multiple of 32 poses, so that animations of other lengths share the compiled scan.
            padded = np.concatenate([poses, np.repeat(poses[-1:], -len(poses) % 32, axis=0)])
            pts, hit = _scans(jnp.asarray(padded, jnp.float32), world, scan_cfg)
            scans[label] = (np.asarray(pts, np.float64)[: len(poses)], np.asarray(hit, bool)[: len(poses)])
        else:
            scans[label] = (np.zeros((len(states), 1, 2)), np.zeros((len(states), 1), bool))
    return scans


def _layout(spec: WorldSpec, n: int, *, side_by_side_speed: bool):
    """The figure, its ``n`` map axes and the speed axes: the speed beside a single map, or below ``n``
    maps side by side."""
    x0, y0, x1, y1 = spec.bounds
    aspect = (y1 - y0) / max(x1 - x0, 1e-9)
    if side_by_side_speed:
        fig = Figure(figsize=(10.0, 4.8), layout="constrained")
        grid = fig.add_gridspec(1, 2, width_ratios=[1.7, 1.0])
        map_axes = [fig.add_subplot(grid[0, 0])]
        speed_ax = fig.add_subplot(grid[0, 1])
    else:
        width = min(4.6 * n, 16.0)
        fig = Figure(figsize=(width, width / n * aspect + 2.6), layout="constrained")
        grid = fig.add_gridspec(2, n, height_ratios=[max(aspect, 0.4) * 3.0, 1.2])
        map_axes = [fig.add_subplot(grid[0, j]) for j in range(n)]
        speed_ax = fig.add_subplot(grid[1, :])
    FigureCanvasAgg(fig)
    return fig, map_axes, speed_ax


def _speed_panel(speed_ax, tracks: Mapping[str, Track], cfg: SimConfig, vmax: float):
    """Every track's speed against time with Vmax; returns the cursor line that marks a frame's time."""
    labels = list(tracks)
    for j, label in enumerate(labels):
        tr = tracks[label]
        speed_ax.plot(tr.t, tr.v, color=PALETTE[j % len(PALETTE)], linewidth=1.4, label=label)
    speed_ax.axhline(vmax, color=BLACK, linestyle=":", linewidth=1.0)
    cursor = speed_ax.axvline(0.0, color=BLACK, linewidth=0.8)
    t_end = max(float(t.t[-1]) for t in tracks.values())
    speed_ax.set_xlim(0.0, max(t_end, cfg.robot.dt))
    speed_ax.set_ylim(0.0, 1.15 * vmax)
    speed_ax.set_xlabel("time t [s]")
    speed_ax.set_ylabel("speed v [m/s]")
    speed_ax.grid(True, alpha=0.3)
    handles = [Line2D([], [], color=PALETTE[j % len(PALETTE)], label=lab) for j, lab in enumerate(labels)]
    handles.append(Line2D([], [], color=BLACK, linestyle=":", label=f"Vmax = {vmax:g} m/s"))
    speed_ax.legend(handles=handles, loc="lower right", fontsize=7, ncol=min(len(handles), 4))
    return cursor


def rollout_animation(
    spec: WorldSpec,
    records: StepRecord,
    result: Result | None,
    cfg: SimConfig,
    gains: Gains,
    *,
    frames: int = DEFAULT_FRAMES,
    scan: bool = True,
) -> RolloutAnimation:
    """Animation of one recorded rollout: the map with the live scan and the speed profile beside it.

    Args:
        spec: the world.
        records: its ``StepRecord`` ((T, ...) or a batch of one).
        result: its ``Result`` (for the final pose and outcome), or None.
        cfg: the configuration it ran with.
        gains: the gains it ran with (R_D, Vmax).
        frames: frames at most (``frame_indices``).
        scan: draw the scan seen from each frame's pose.
    """
    tr = track(records, cfg, result)
    return _animation(spec, {spec.name: tr}, cfg, gains, frames=frames, scan=scan, side_by_side_speed=True)


def compare_animation(
    spec: WorldSpec,
    records_by_planner: Mapping[str, StepRecord],
    cfg: SimConfig,
    gains: Gains | None = None,
    *,
    results_by_planner: Mapping[str, Result] | None = None,
    frames: int = DEFAULT_FRAMES,
    scan: bool = True,
) -> RolloutAnimation:
    """Side-by-side animation of several planners on one world, in step with one clock.

    A planner whose rollout ended early stays at its final pose. The speed panel below the maps holds one
    line per planner (with a legend entry each) and a cursor at the frame's time.

    Args:
        spec: the world.
        records_by_planner: ``{label: StepRecord}`` ((T, ...) or a batch of one), for any planner.
        cfg: the configuration the rollouts ran with (dt, radius, scanner).
        gains: for R_D and Vmax (default: R_D = 0.4 m, Vmax the highest recorded speed).
        results_by_planner: ``{label: Result}`` for final poses and outcomes (optional).
        frames: frames at most.
        scan: draw each robot's scan.
    """
    results_by_planner = results_by_planner or {}
    tracks = {
        label: track(rec, cfg, results_by_planner.get(label)) for label, rec in records_by_planner.items()
    }
    return _animation(spec, tracks, cfg, gains, frames=frames, scan=scan, side_by_side_speed=False)
