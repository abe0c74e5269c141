"""The generators' feasibility check: a configuration-space grid and its connected components.

Host side, numpy and scipy; ``is_feasible`` on a ``WorldSpec``, ``layout_feasible`` on a drawn layout's
parts (what ``family.Generator`` checks before it returns a world).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy import ndimage

from turnpoint_jax.generators.common import (
    FEASIBILITY_CELL,
    FEASIBILITY_MARGIN,
    ROBOT_RADIUS,
    point_clearance,
    polygon_edges,
)
from turnpoint_jax.world import WorldSpec


def _axis(lo: float, hi: float, cell: float) -> tuple[np.ndarray, float]:
    n = max(2, math.ceil((hi - lo) / cell - 1e-9))
    step = (hi - lo) / n
    return lo + (np.arange(n) + 0.5) * step, step


_BATCH_WINDOW = 40  # [cells] obstacles whose window fits this are stamped in batches
_BATCH = 8  # obstacles per batch


def _segment_hits(X, Y, seg, solid, c2):
    """Cells within sqrt(c2) of a group's segments, or inside it when it is a solid polygon.

    Args:
        X: (G, 1, 1, kw) and Y: (G, 1, kh, 1) cell centres, float32. [m]
        seg: (G, E, 2, 2) float32 segments of each group (padding: repeated points). [m]
        solid: (G,) bool, groups that are polygons thick enough to need the inside test.
        c2: squared clearance. [m^2]

    Returns:
        (G, kh, kw) bool.
    """
    ax, ay = seg[:, :, 0, 0, None, None], seg[:, :, 0, 1, None, None]
    ex = seg[:, :, 1, 0, None, None] - ax
    ey = seg[:, :, 1, 1, None, None] - ay
    inv = 1.0 / np.maximum(ex * ex + ey * ey, np.float32(1e-30))
    qx, qy = X - ax, Y - ay
    t = qx * (ex * inv) + qy * (ey * inv)
    np.clip(t, 0.0, 1.0, out=t)
    qx = qx - t * ex
    qy = qy - t * ey
    qx *= qx
    qy *= qy
    qx += qy
    hit = qx.min(axis=1) <= c2
    if solid.any():
        x, y = X[solid], Y[solid]
        ax, ay, ex, ey = ax[solid], ay[solid], ex[solid], ey[solid]
        crossing = ((ay > y) != (ay + ey > y)) & (x < ax + (y - ay) * ex / np.where(ey == 0, 1, ey))
        hit[solid] |= (np.count_nonzero(crossing, axis=1) % 2).astype(bool)
    return hit


class _Grid(NamedTuple):
    """The configuration-space grid of ``_blocked_grid``: its cell centres and the cells blocked so far.

    Obstacles are stamped in float32 coordinates relative to the room's corner (about 1e-6 m of rounding
    on a 10 m room, far below the cell).
    """

    x0: float  # [m] the room's corner
    y0: float  # [m]
    xs: np.ndarray  # (nx,) [m] cell centres along x
    ys: np.ndarray  # (ny,) [m] cell centres along y
    dx: float  # [m] cell steps
    dy: float  # [m]
    clearance: float  # [m] a cell centre this close to an obstacle is blocked
    blocked: np.ndarray  # (ny, nx) bool, written in place by ``_stamp``
    xs_local: np.ndarray  # (nx,) float32 [m] cell centres from the corner
    ys_local: np.ndarray  # (ny,) float32 [m]


def _windows(grid: _Grid, lo: np.ndarray, hi: np.ndarray):
    """First cell and size of each window, along x and y: cells within clearance of the boxes [lo, hi]."""
    nx, ny, clearance = len(grid.xs), len(grid.ys), grid.clearance
    i0 = np.clip(np.ceil((lo[:, 0] - clearance - grid.x0) / grid.dx - 0.5), 0, nx).astype(int)
    i1 = np.clip(np.floor((hi[:, 0] + clearance - grid.x0) / grid.dx - 0.5) + 1, 0, nx).astype(int)
    j0 = np.clip(np.ceil((lo[:, 1] - clearance - grid.y0) / grid.dy - 0.5), 0, ny).astype(int)
    j1 = np.clip(np.floor((hi[:, 1] + clearance - grid.y0) / grid.dy - 0.5) + 1, 0, ny).astype(int)
    return i0, np.maximum(i1 - i0, 0), j0, np.maximum(j1 - j0, 0)


def _stamp(grid: _Grid, i0, w, j0, h, fn) -> None:
    """Block the cells of the windows where fn(X (G, 1, 1, kw), Y (G, 1, kh, 1)) -> (G, kh, kw) holds."""
    nx, ny = len(grid.xs), len(grid.ys)
    kw, kh = int(w.max()), int(h.max())
    if kw == 0 or kh == 0:
        return
    ii = i0[:, None] + np.arange(kw)
    jj = j0[:, None] + np.arange(kh)
    X = grid.xs_local[np.minimum(ii, nx - 1)][:, None, None, :]
    Y = grid.ys_local[np.minimum(jj, ny - 1)][:, None, :, None]
    hit = fn(X, Y)
    hit &= (np.arange(kw) < w[:, None])[:, None, :] & (np.arange(kh) < h[:, None])[:, :, None]
    g, r, q = np.nonzero(hit)
    grid.blocked[jj[g, r], ii[g, q]] = True


def _stamp_segment_groups(grid: _Grid, edges, walls) -> None:
    """Block the cells near polygons and walls, each a group of segments, similar small ones in batches.

    Padding repeats a group's first point, which changes neither distances nor crossings.
    """
    clearance = grid.clearance
    corner = np.array([grid.x0, grid.y0])
    c2 = np.float32(clearance * clearance)
    groups, solid = [], []
    for e in edges:
        groups.append(e)
        # A point inside a polygon is no farther from its edges than from its bounding box's sides,
        # so a polygon at most 2 clearance thick needs no inside test.
        solid.append(bool((e[:, 0].max(axis=0) - e[:, 0].min(axis=0)).min() > 2.0 * clearance))
    for w in np.asarray(walls, np.float64).reshape(-1, 2, 2):
        groups.append(w[None])
        solid.append(False)
    if not groups:
        return
    lo = np.array([g.min(axis=(0, 1)) for g in groups])
    hi = np.array([g.max(axis=(0, 1)) for g in groups])
    i0, w, j0, h = _windows(grid, lo, hi)
    # Batches of similar groups (edge count, window size) keep the padding small.
    order = np.lexsort((np.maximum(w, h), [len(g) for g in groups]))
    small = [k for k in order if w[k] <= _BATCH_WINDOW and h[k] <= _BATCH_WINDOW]
    batches = [small[n : n + _BATCH] for n in range(0, len(small), _BATCH)]
    batches += [[k] for k in order if w[k] > _BATCH_WINDOW or h[k] > _BATCH_WINDOW]
    for idx in batches:
        seg = np.empty((len(idx), max(len(groups[k]) for k in idx), 2, 2))
        for n, k in enumerate(idx):
            seg[n, : len(groups[k])] = groups[k]
            seg[n, len(groups[k]) :] = groups[k][0, 0]
        seg = (seg - corner).astype(np.float32)
        is_solid = np.array([solid[k] for k in idx])
        _stamp(
            grid, i0[idx], w[idx], j0[idx], h[idx],
            lambda X, Y, seg=seg, is_solid=is_solid: _segment_hits(X, Y, seg, is_solid, c2),
        )  # fmt: skip


def _stamp_discs(grid: _Grid, circles) -> None:
    """Block the cells near discs, the small ones in one batch."""
    corner = np.array([grid.x0, grid.y0])
    circ = np.asarray(circles, np.float64).reshape(-1, 3)
    if not len(circ):
        return
    i0, w, j0, h = _windows(grid, circ[:, :2] - circ[:, 2:3], circ[:, :2] + circ[:, 2:3])
    small = np.flatnonzero((w <= _BATCH_WINDOW) & (h <= _BATCH_WINDOW))
    batches = [small] + [[k] for k in np.flatnonzero((w > _BATCH_WINDOW) | (h > _BATCH_WINDOW))]
    for idx in batches:
        if len(idx) == 0:
            continue
        cx, cy = ((circ[idx, :2] - corner).astype(np.float32)[:, :, None, None]).transpose(1, 0, 2, 3)
        reach2 = ((circ[idx, 2] + grid.clearance) ** 2).astype(np.float32)[:, None, None]

        def disc_hits(X, Y, cx=cx, cy=cy, reach2=reach2):
            return (X[:, 0] - cx) ** 2 + (Y[:, 0] - cy) ** 2 <= reach2  # (G, kh, kw)

        _stamp(grid, i0[idx], w[idx], j0[idx], h[idx], disc_hits)


def _blocked_grid(bounds, edges, circles, walls, clearance: float, cell: float):
    """Configuration-space grid: True where a cell centre is within ``clearance`` of an obstacle.

    The room's walls block a border; every obstacle is evaluated on the window of cells within
    ``clearance`` of its bounding box (``_Grid``).

    Returns:
        blocked (ny, nx) bool, xs (nx,) and ys (ny,) cell centres [m], cell steps dx, dy [m].
    """
    x0, y0, x1, y1 = bounds
    xs, dx = _axis(x0, x1, cell)
    ys, dy = _axis(y0, y1, cell)
    blocked = np.zeros((len(ys), len(xs)), bool)
    blocked[:, (xs - x0 <= clearance) | (x1 - xs <= clearance)] = True
    blocked[(ys - y0 <= clearance) | (y1 - ys <= clearance), :] = True
    xs_local, ys_local = (xs - x0).astype(np.float32), (ys - y0).astype(np.float32)
    grid = _Grid(x0, y0, xs, ys, dx, dy, clearance, blocked, xs_local, ys_local)
    _stamp_segment_groups(grid, edges, walls)
    _stamp_discs(grid, circles)
    return blocked, xs, ys, dx, dy


def _surrounding_cells(p, xs, ys, dx, dy) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the (up to) 4 cell centres around point ``p``."""
    fi = math.floor((p[0] - xs[0]) / dx)
    fj = math.floor((p[1] - ys[0]) / dy)
    i = np.clip([fi, fi + 1], 0, len(xs) - 1)
    j = np.clip([fj, fj + 1], 0, len(ys) - 1)
    return np.repeat(j, 2), np.tile(i, 2)


def layout_feasible(bounds, start, goal, edges, circles, walls, robot_radius, margin, cell) -> bool:
    """``is_feasible`` on the parts of a world; ``edges`` as in ``point_clearance``."""
    clearance = robot_radius + margin
    ends = np.array([start[:2], goal[:2]], np.float64)
    if np.any(point_clearance(ends, edges, circles, walls, bounds=bounds) < clearance):
        return False
    blocked, xs, ys, dx, dy = _blocked_grid(bounds, edges, circles, walls, clearance, cell)
    free = ~blocked
    sj, si = _surrounding_cells(ends[0], xs, ys, dx, dy)
    gj, gi = _surrounding_cells(ends[1], xs, ys, dx, dy)
    start_free, goal_free = free[sj, si], free[gj, gi]
    if not start_free.any() or not goal_free.any():
        return False
    # 4-connected components of the free cells (scipy's default structure for 2-D is the cross).
    labels, _ = ndimage.label(free)
    return bool(np.isin(labels[gj, gi][goal_free], labels[sj, si][start_free]).any())


def is_feasible(
    spec: WorldSpec,
    robot_radius: float = ROBOT_RADIUS,
    margin: float = FEASIBILITY_MARGIN,
    cell: float = FEASIBILITY_CELL,
) -> bool:
    """Whether a disc of ``robot_radius`` can drive from the start to the goal of ``spec``.

    The start and the goal must have ``robot_radius + margin`` of clearance (room walls included),
    and the goal must be reachable on a grid of ``cell``-sized cells over the room whose free cells
    are those whose centre keeps ``robot_radius + margin`` from every wall, polygon edge and disc
    (and is outside every polygon), moving between 4-neighbours, starting from the free cells among
    the 4 centres around the start and ending at one around the goal.

    With ``margin >= cell / sqrt(2)`` (the defaults: 0.05 >= 0.035) a True answer is a proof: the
    polyline through the cell centres keeps more than ``robot_radius`` from every obstacle. A passage
    narrower than about ``2 (robot_radius + margin) + cell`` may be reported closed.

    Args:
        spec: the world.
        robot_radius: the robot's disc. [m]
        margin: extra clearance. [m]
        cell: grid cell size (the room is split into whole cells of at most this size). [m]
    """
    if not robot_radius > 0.0 or not margin >= 0.0 or not cell > 0.0:
        raise ValueError(
            f"need robot_radius > 0, margin >= 0, cell > 0; got {robot_radius}, {margin}, {cell}"
        )
    return layout_feasible(
        spec.bounds,
        spec.start,
        spec.goal,
        [polygon_edges(v) for v in spec.obstacles],
        spec.circles,
        spec.walls,
        robot_radius,
        margin,
        cell,
    )
