"""Figures of many worlds: a grid of trajectories, outcome rates and per-world distributions per
planner, and several planners overlaid on one world."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from turnpoint_jax import planner
from turnpoint_jax.plotting.common import (
    BLACK,
    BLUE,
    GREEN,
    METRIC_LABELS,
    ORANGE,
    PALETTE,
    VERMILLION,
    labelled_reports,
    plot_world,
    styled,
)
from turnpoint_jax.types import Result, StepRecord
from turnpoint_jax.world import WorldSpec

OUTCOME_COLOURS = {"reached": GREEN, "collided": VERMILLION, "timed_out": ORANGE}


@styled
def suite_grid_figure(
    specs: list[WorldSpec], records: StepRecord, results: Result, outcomes: list[str], *, columns: int = 4
) -> Figure:
    """A grid of worlds with their recorded trajectories; ``records`` and ``results`` are batched (B, ...)."""
    n = len(specs)
    cols = min(columns, n)
    rows = -(-n // cols)
    fig = Figure(figsize=(3.4 * cols, 3.0 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    colour = {"reached": GREEN, "collided": VERMILLION, "timed out": ORANGE}
    for i, spec in enumerate(specs):
        ax = fig.add_subplot(rows, cols, i + 1)
        plot_world(spec, ax)
        done = np.asarray(records.done[i])
        pose = np.asarray(records.pose[i])[~done]
        final = np.asarray(results.final_pose[i])
        xy = np.vstack([pose[:, :2], final[None, :2]]) if len(pose) else final[None, :2]
        ax.plot(xy[:, 0], xy[:, 1], color=colour.get(outcomes[i], BLUE), linewidth=1.4, zorder=4)
        ax.set_title(f"{spec.name}: {outcomes[i]}", fontsize=8, color=colour.get(outcomes[i], BLACK))
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
        ax.set_xlabel("x [m]", fontsize=7)
        ax.set_ylabel("y [m]", fontsize=7)
    return fig


@styled
def suite_figure(
    reports, *, metrics: Sequence[str] = ("path_ratio", "time_to_goal_s"), title: str | None = None
) -> Figure:
    """Outcome rates and per-world distributions of an evaluation, one row of bars or boxes per planner.

    Left: the fractions of worlds reached, collided and timed out (stacked, with counts). Then one panel
    per metric of the rows in ``report["worlds"]`` (default: path / shortest path and time to goal, over
    the worlds where they are defined, i.e. the reached ones): a box plot with every world as a dot.

    Args:
        reports: an eval report dict (``turnpoint_jax.evaluate.evaluate``) or ``{planner label: report}``.
        metrics: keys of the world rows to show.
        title: figure title (default: none).
    """
    reports = labelled_reports(reports)
    if not reports:
        raise ValueError("no report to draw")
    labels = list(reports)
    fig = Figure(figsize=(4.2 * (1 + len(metrics)), 1.2 + 0.55 * len(labels) + 1.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(1, 1 + len(metrics), sharey=True))
    ypos = np.arange(len(labels))[::-1]

    _draw_outcomes(axes[0], [reports[label]["worlds"] for label in labels], ypos)
    rng = np.random.default_rng(0)  # jitter of the dots only
    for ax, metric in zip(axes[1:], metrics, strict=True):
        data = [
            np.array([float(r[metric]) for r in reports[label]["worlds"] if r.get(metric) is not None], float)
            for label in labels
        ]
        _draw_metric(ax, data, ypos, metric, rng)
    axes[0].set_yticks(ypos, [f"{label} (n={len(reports[label]['worlds'])})" for label in labels])
    axes[0].set_ylim(-0.6, len(labels) - 0.4)
    if title:
        fig.suptitle(title)
    return fig


def _draw_outcomes(ax: Axes, rows: list[list], ypos: np.ndarray) -> None:
    """The fractions of worlds reached, collided and timed out, stacked, one bar per planner's world rows."""
    left = np.zeros(len(rows))
    for key, colour in OUTCOME_COLOURS.items():
        counts = np.array([sum(bool(r.get(key)) for r in rs) for rs in rows], float)
        totals = np.array([max(len(rs), 1) for rs in rows], float)
        frac = counts / totals
        ax.barh(
            ypos, frac, left=left, color=colour, edgecolor="white", height=0.6, label=key.replace("_", " ")
        )
        for y, l, f, c in zip(ypos, left, frac, counts, strict=True):
            if f >= 0.08:
                ax.text(l + f / 2, y, f"{int(c)}", ha="center", va="center", fontsize=7, color="white")
        left += frac
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel("fraction of worlds [-]")
    ax.set_title("outcomes")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=3, fontsize=7, frameon=False)


def _draw_metric(ax: Axes, data: list[np.ndarray], ypos: np.ndarray, metric: str, rng) -> None:
    """A box plot of one metric per planner with every world as a dot (jittered by ``rng``)."""
    present = [i for i, d in enumerate(data) if len(d)]
    if present:
        _horizontal_boxplot(
            ax,
            [data[i] for i in present],
            positions=ypos[present],
            widths=0.5,
            manage_ticks=False,
            showfliers=False,
            medianprops={"color": BLACK},
            boxprops={"color": "#555555"},
            whiskerprops={"color": "#555555"},
            capprops={"color": "#555555"},
        )
    for i, d in enumerate(data):
        colour = PALETTE[i % len(PALETTE)]
        if len(d):
            ax.plot(
                d,
                ypos[i] + rng.uniform(-0.18, 0.18, len(d)),
                "o",
                color=colour,
                alpha=0.6,
                markersize=3,
                zorder=3,
            )
        else:
            ax.text(
                0.5,
                ypos[i],
                "no value",
                transform=ax.get_yaxis_transform(),
                ha="center",
                va="center",
                fontsize=7,
                color="#555555",
            )
    ax.set_xlabel(METRIC_LABELS.get(metric, metric))
    ax.grid(True, axis="x", alpha=0.3)
    ax.set_title(f"{METRIC_LABELS.get(metric, metric).split(' [')[0]} (per world)")


def _horizontal_boxplot(ax: Axes, data, **kwargs) -> None:
    """``ax.boxplot`` with horizontal boxes, in the spelling of the installed matplotlib."""
    import inspect

    if "orientation" in inspect.signature(ax.boxplot).parameters:  # matplotlib >= 3.10
        ax.boxplot(data, orientation="horizontal", **kwargs)
    else:
        ax.boxplot(data, vert=False, **kwargs)


@styled
def compare_figure(
    spec: WorldSpec,
    tracks: Mapping[str, tuple[np.ndarray, str]],
    *,
    radius: float | None = None,
    titles: Mapping[str, str] | None = None,
) -> Figure:
    """Several planners' trajectories overlaid on one world (``turnpoint compare --plot``).

    Args:
        spec: the world.
        tracks: ``{planner: (xy, outcome)}``: (N, 2) [m] positions from start to final pose, and a short
            outcome text for the legend ("reached 25.3 s, 8.12 m").
        radius: [m] robot radius: a disc is drawn at each final position (None: a dot).
        titles: legend names of the planners (default: each registered planner's ``title``).
    """
    titles = {**{n: planner.get(n).title for n in planner.names()}, **(titles or {})}
    fig = Figure(figsize=(7.6, 7.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    plot_world(spec, ax)
    for i, (name, (xy, text)) in enumerate(tracks.items()):
        colour, dash = (
            planner.get(name).style if name in planner.names() else (PALETTE[i % len(PALETTE)], "-")
        )
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        label = f"{titles.get(name, name)}: {text}"
        ax.plot(xy[:, 0], xy[:, 1], color=colour, linestyle=dash, linewidth=2.0, zorder=4, label=label)
        if len(xy):
            end = xy[-1]
            if radius is not None:
                ax.add_patch(Circle(end, radius, fill=False, edgecolor=colour, linewidth=1.0, zorder=5))
            else:
                ax.plot([end[0]], [end[1]], marker="o", markersize=4, color=colour, zorder=5)
    ax.set_aspect("equal")
    ax.set_title(f"{spec.name}: planners on the same world, robot and scan")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=1, frameon=False)
    return fig
