"""Velocity fields: the next heading velocity over the workspace (the paper's section 5, Figs. 10b, 11b
and 12)."""

from __future__ import annotations

import functools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from turnpoint_jax.geometry import safe_norm
from turnpoint_jax.plotting.common import (
    BLACK,
    BLUE,
    ORANGE,
    PALETTE,
    SPEED_CMAP,
    VERMILLION,
    plot_world,
    styled,
)
from turnpoint_jax.types import Gains
from turnpoint_jax.velocity import next_linear_velocity
from turnpoint_jax.world import WorldSpec

FIELD_TITLES = {
    "arrival": "Eq. 8: slow start and arrival",
    "turning": "Eq. 9: turning point",
    "combined": "combined field (Eqs. 8-9)",
}
_FIELD_CELLS = 400  # grid cells along the longer side at most


def _field_points(world_or_points) -> tuple[WorldSpec | None, np.ndarray, np.ndarray]:
    if isinstance(world_or_points, WorldSpec):
        return (
            world_or_points,
            np.asarray(world_or_points.start[:2], float),
            np.asarray(world_or_points.goal, float),
        )
    start, goal = (np.asarray(p, float).reshape(-1)[:2] for p in world_or_points)
    return None, start, goal


def velocity_field(
    world_or_points,
    gains: Gains,
    turning_point=None,
    *,
    field: str = "combined",
    bounds=None,
    resolution: float = 0.05,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The next heading velocity v_nv over a grid of robot positions, from ``velocity.next_linear_velocity``.

    Args:
        world_or_points: a ``WorldSpec`` (its start p_i, goal p_g and bounds) or a pair ``(p_i, p_g)``.
        gains: the velocity-field gains (Vmax, Ki, Ka, Kg, Kd, Ktp, Kdc).
        turning_point: (2,) [m] p_t, for the ``"turning"`` and ``"combined"`` fields (None: no p_t).
        field: ``"arrival"`` (Eq. 8, no turning point), ``"turning"`` (Eq. 9 alone: p_i and p_g far away)
            or ``"combined"`` (both, as the robot uses it).
        bounds: (xmin, ymin, xmax, ymax) [m] of the grid (default: the world's, or a box 1 m around the
            points).
        resolution: [m] grid step (coarsened to at most 400 cells along the longer side).

    Returns:
        (xs (nx,), ys (ny,), v (ny, nx)) in [m], [m] and [m/s].
    """
    if field not in FIELD_TITLES:
        raise ValueError(f"unknown field {field!r} (known: {', '.join(FIELD_TITLES)})")
    spec, start, goal = _field_points(world_or_points)
    if field == "turning" and turning_point is None:
        raise ValueError("the 'turning' field needs a turning point")
    if bounds is None:
        if spec is not None:
            bounds = spec.bounds
        else:
            pts = np.stack(
                [start, goal] + ([np.asarray(turning_point, float)] if turning_point is not None else [])
            )
            bounds = (*(pts.min(axis=0) - 1.0), *(pts.max(axis=0) + 1.0))
    x0, y0, x1, y1 = (float(b) for b in bounds)
    step = max(float(resolution), max(x1 - x0, y1 - y0) / _FIELD_CELLS)
    xs = np.linspace(x0, x1, max(2, int(round((x1 - x0) / step)) + 1))
    ys = np.linspace(y0, y1, max(2, int(round((y1 - y0) / step)) + 1))
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    has_tp = turning_point is not None
    tp = jnp.asarray(turning_point if has_tp else (0.0, 0.0), jnp.float32)
    g = jax.tree.map(lambda a: jnp.asarray(a, jnp.float32), gains)
    pts = jnp.asarray(grid, jnp.float32)
    v = _field_on_grid(
        pts,
        jnp.asarray(start, jnp.float32),
        jnp.asarray(goal, jnp.float32),
        tp,
        g,
        field=field,
        has_tp=has_tp,
    )
    return xs, ys, np.asarray(v, np.float64).reshape(len(ys), len(xs))


@functools.partial(jax.jit, static_argnames=("field", "has_tp"))
def _field_on_grid(points, start, goal, tp, gains, *, field: str, has_tp: bool):
    """(N,) v_nv at (N, 2) robot positions: ``next_linear_velocity`` vmapped over the points."""
    far = jnp.inf

    def at(p):
        d_ci = far if field == "turning" else safe_norm(p - start)
        d_cg = far if field == "turning" else safe_norm(p - goal)
        d_ct = far if (field == "arrival" or not has_tp) else safe_norm(p - tp)
        return next_linear_velocity(d_ci, d_cg, d_ct, gains)

    return jax.vmap(at)(points)


@styled
def velocity_field_figure(
    world_or_points,
    gains: Gains,
    turning_point=None,
    *,
    fields: Sequence[str] | None = None,
    bounds=None,
    resolution: float = 0.05,
    normalise: bool = False,
    profile: bool = False,
) -> Figure:
    """Heat maps of the next heading velocity over the workspace (Figs. 10b, 11b and 12a).

    One panel per field, each an image with its colour bar and contours at 0.5, 0.9 and 0.99 Vmax; the
    start, goal, turning point with its DRC and, for a world, the obstacles are drawn on top.

    Args:
        world_or_points: a ``WorldSpec`` or a pair ``(p_i, p_g)`` of (2,) [m] points.
        gains: the velocity-field gains.
        turning_point: (2,) [m] p_t or None.
        fields: names from ``FIELD_TITLES`` (default: ``("arrival",)`` without a turning point, all
            three with one).
        bounds, resolution: as for ``velocity_field``.
        normalise: colour by v_nv / Vmax instead of m/s (the paper's "normalised linear velocity").
        profile: add a panel with each field along the straight line from p_i to p_g (Figs. 10a, 11a,
            12b).
    """
    if fields is None:
        fields = ("arrival",) if turning_point is None else tuple(FIELD_TITLES)
    fields = tuple(fields)
    if not fields:
        raise ValueError("no field to draw")
    spec, start, goal = _field_points(world_or_points)
    vmax = float(np.asarray(gains.Vmax))
    rd = float(np.asarray(gains.RD))
    scale = 1.0 / vmax if normalise else 1.0
    unit = "v_nv / Vmax [-]" if normalise else "v_nv [m/s]"
    panels = len(fields) + int(profile)
    fig = Figure(figsize=(4.6 * panels, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(1, panels))
    for ax, name in zip(axes, fields, strict=False):
        xs, ys, v = velocity_field(
            world_or_points, gains, turning_point, field=name, bounds=bounds, resolution=resolution
        )
        _draw_heat_map(fig, ax, xs, ys, v, vmax, scale, unit)
        _draw_scene(ax, spec, start, goal, xs, ys, zoom=bounds is not None)
        if turning_point is not None and name != "arrival":
            tx, ty = (float(c) for c in turning_point)
            ax.plot([tx], [ty], "D", color=ORANGE, markersize=6, zorder=6, label="turning point p_t")
            ax.add_patch(
                Circle((tx, ty), rd, fill=False, edgecolor=ORANGE, linestyle="--", linewidth=1.0, zorder=6)
            )
        ax.set_title(FIELD_TITLES[name])
        ax.legend(loc="lower left", fontsize=7, framealpha=0.85)
    if profile:
        _draw_profile(axes[-1], fields, start, goal, turning_point, gains, vmax, scale, unit)
    return fig


def _draw_heat_map(fig: Figure, ax: Axes, xs, ys, v, vmax: float, scale: float, unit: str) -> None:
    """Field ``v`` (ny, nx) [m/s] times ``scale`` as an image, with contours at 0.5, 0.9 and 0.99 Vmax
    and a colour bar."""
    image = ax.imshow(
        v * scale,
        origin="lower",
        extent=(xs[0], xs[-1], ys[0], ys[-1]),
        cmap=SPEED_CMAP,
        vmin=0.0,
        vmax=vmax * scale,
        interpolation="bilinear",
        zorder=0,
    )
    levels = [f * vmax * scale for f in (0.5, 0.9, 0.99)]
    ax.contour(xs, ys, v * scale, levels=levels, colors="white", linewidths=0.6, alpha=0.8, zorder=1)
    fig.colorbar(image, ax=ax, label=unit, shrink=0.85)


def _draw_scene(ax: Axes, spec: WorldSpec | None, start, goal, xs, ys, *, zoom: bool) -> None:
    """The world over a field panel, or the start and goal alone; the grid's extent for a zoom or for
    two points."""
    if spec is not None:
        plot_world(spec, ax)
        if zoom:  # the grid's extent, not the world's
            ax.set_xlim(xs[0], xs[-1])
            ax.set_ylim(ys[0], ys[-1])
    else:
        ax.plot(*start, "o", color=BLUE, markersize=7, label="start p_i", zorder=6)
        ax.plot(*goal, "*", color=VERMILLION, markersize=12, label="goal p_g", zorder=6)
        ax.set_xlim(xs[0], xs[-1])
        ax.set_ylim(ys[0], ys[-1])
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")


def _draw_profile(ax: Axes, fields, start, goal, turning_point, gains: Gains, vmax, scale, unit) -> None:
    """Each field along the straight line from p_i to p_g (Figs. 10a, 11a, 12b)."""
    s = np.linspace(0.0, 1.0, 400)
    line = start[None] + s[:, None] * (goal - start)[None]
    dist = s * float(np.linalg.norm(goal - start))
    for name, colour, style in zip(fields, PALETTE, ("-", "--", "-."), strict=False):
        v = _field_along(line, start, goal, turning_point, gains, name)
        ax.plot(dist, v * scale, color=colour, linestyle=style, linewidth=1.6, label=FIELD_TITLES[name])
    ax.axhline(vmax * scale, color=BLACK, linestyle=":", linewidth=1.0, label="Vmax")
    ax.set_xlabel("distance from p_i along p_i p_g [m]")
    ax.set_ylabel(unit)
    ax.set_ylim(0.0, 1.1 * vmax * scale)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower center", fontsize=7)
    ax.set_title("profile along p_i p_g")


def _field_along(points, start, goal, turning_point, gains, field) -> np.ndarray:
    far = np.inf
    d_ci = np.full(len(points), far) if field == "turning" else np.linalg.norm(points - start, axis=-1)
    d_cg = np.full(len(points), far) if field == "turning" else np.linalg.norm(points - goal, axis=-1)
    if field == "arrival" or turning_point is None:
        d_ct = np.full(len(points), far)
    else:
        d_ct = np.linalg.norm(points - np.asarray(turning_point, float), axis=-1)
    g = jax.tree.map(lambda a: jnp.asarray(a, jnp.float32), gains)
    v = next_linear_velocity(*(jnp.asarray(d, jnp.float32) for d in (d_ci, d_cg, d_ct)), g)
    return np.asarray(v, np.float64)
