"""Exact shortest path of the robot's disc through a world, for path-length / shortest-path scores.

The robot is a disc of radius ``r``. Its free configuration space is the world less every obstacle
grown by ``r``: each segment (the 4 bounds edges, every polygon edge, every wall) becomes a capsule
(points closer than ``r`` to the segment), each circle of radius ``R`` a disc of radius ``R + r``.
The boundary of that space is made of circular arcs (radius ``r`` around segment end points, radius
``R + r`` around circles) and straight offset sides of capsules, and a shortest path is a chain of
straight segments tangent to those circles and arcs along them. The offset side of a capsule is the
outer common tangent of its two equal end circles, so every capsule is handled by its end circles
alone, and the path is found exactly on a tangent visibility graph:

1. Arc circles: every distinct segment end point (radius ``r``) and every circle (radius ``R + r``);
   circles wholly inside another grown obstacle are dropped.
2. Free arcs: each circle is cut at every point where it crosses the boundary of another grown
   obstacle (circle-circle and circle-offset-line intersections, found in closed form); each piece is
   free or blocked as a whole, decided by testing its mid point. Points outside the bounds or inside a
   polygon count as blocked, so nothing is built in regions the start cannot reach. This test is exact
   up to the tolerances below; nothing is sampled.
3. Nodes: the start, the goal, and the tangent points of every common tangent of two circles (4 per
   pair: 2 outer, 2 inner) and of every tangent from the start or the goal to a circle, kept where the
   tangent point lies on a free arc.
4. Tangent edges: the straight tangent segments that enter no capsule (segment-segment distance
   ``>= r``) and no disc (centre distance ``>= R + r``), all tested at once with numpy; plus the direct
   start-goal segment. Arc edges join consecutive tangent points (in angle) on each circle where the
   arc between them is free.
5. Dijkstra (``scipy.sparse.csgraph``) from the start to the goal.

A path may touch a grown obstacle: it is blocked only ``_TOL`` metres inside, so a gap exactly ``2 r``
wide is passable. A start or goal within ``r`` of an obstacle is unreachable (``reachable`` False,
``length`` inf, ``reason`` saying why).

``grid_shortest_path`` is an independent, brute-force reference: a 16-connected Dijkstra on a grid of
cell centres whose clearance exceeds ``r`` (every grid move checked exactly), then the best shortcut
path through the grid path's vertices. It is a collision-free path, so it is an upper bound of the
exact length, and it comes within about 1 % of it at a cell of 0.02-0.05 m.

Host-side numpy and scipy (no JAX): run once per world, outside ``jit``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from turnpoint_jax.world import WorldSpec

DEFAULT_RADIUS = 0.25  # [m] robot radius
_TOL = 1e-9  # [m] a path this far inside a grown obstacle still only touches it
_ANGLE_TOL = 1e-9  # [rad] the same on an arc circle
_SAME = 1e-9  # [m] two end points (or circles) this close are one
_SAGITTA = 1e-7  # [m] most an arc sample chord strays inside its arc (relative length error ~ 1e-7)
_CHUNK = 1 << 21  # elements per block of a pairwise (rows x obstacles) test, to bound memory
_TWO_PI = 2.0 * math.pi
_ANGLE_KEY = 8.0  # > 2 pi: circle q's angles live in [q * 8, q * 8 + 2 pi) of one sorted key array
# 16-connected grid neighbourhood: the 8 king moves and the 8 knight moves.
_GRID_MOVES = ((1, 0), (0, 1), (1, 1), (1, -1), (1, 2), (2, 1), (1, -2), (2, -1))


class ShortestPath(NamedTuple):
    """A shortest path of the robot's disc from the start to the goal of one world."""

    length: float  # [m] path length; inf when unreachable
    points: np.ndarray  # (n, 2) [m] polyline from start to goal, arcs sampled; (0, 2) when unreachable
    reachable: bool  # a collision-free path exists
    reason: str = ""  # why not reachable; "" when reachable


class _Grown(NamedTuple):
    """The world's obstacles grown by the robot radius (numpy float64)."""

    seg_a: np.ndarray  # (K, 2) [m] capsule axis start (bounds edges, polygon edges, walls)
    seg_b: np.ndarray  # (K, 2) [m] capsule axis end
    disc_c: np.ndarray  # (C, 2) [m] grown disc centres
    disc_rho: np.ndarray  # (C,) [m] grown disc radii, R + r
    poly_edges: np.ndarray  # (P, 2, 2) [m] polygon edges, for the inside-a-polygon test
    bounds: tuple[float, float, float, float]  # [m] xmin, ymin, xmax, ymax
    r: float  # [m] robot radius = capsule radius


# ---------------------------------------------------------------------------------------------
# Distances (numpy, broadcasting).


def _point_segment_distance(px, py, ax, ay, bx, by):
    """Distance from points (px, py) to segments [a, b]; all arrays broadcast together."""
    dx, dy = bx - ax, by - ay
    len2 = dx * dx + dy * dy
    wx, wy = px - ax, py - ay
    # t = clip((w . d) / |d|^2, 0, 1) and hypot(w - t d), operation for operation, in place on the
    # pairwise tables (those of ``_clearance`` and ``_segments_blocked`` are most of a path's time).
    t = wx * dx
    t += wy * dy
    t /= np.where(len2 > 0.0, len2, 1.0)
    np.maximum(t, 0.0, out=t)
    np.minimum(t, 1.0, out=t)
    rx = t * dx
    np.subtract(wx, rx, out=rx)
    ry = np.multiply(t, dy, out=t)  # t is not needed after this
    np.subtract(wy, ry, out=ry)
    return np.hypot(rx, ry, out=ry)


def _segment_segment_distance(px, py, qx, qy, ax, ay, bx, by):
    """Distance between segments [p, q] and [a, b]; all arrays broadcast together (0 when they cross)."""
    d = np.minimum(
        np.minimum(
            _point_segment_distance(px, py, ax, ay, bx, by), _point_segment_distance(qx, qy, ax, ay, bx, by)
        ),
        np.minimum(
            _point_segment_distance(ax, ay, px, py, qx, qy), _point_segment_distance(bx, by, px, py, qx, qy)
        ),
    )
    ux, uy, vx, vy = qx - px, qy - py, bx - ax, by - ay
    o1 = ux * (ay - py) - uy * (ax - px)
    o2 = ux * (by - py) - uy * (bx - px)
    o3 = vx * (py - ay) - vy * (px - ax)
    o4 = vx * (qy - ay) - vy * (qx - ax)
    crossing = (o1 * o2 < 0.0) & (o3 * o4 < 0.0)
    return np.where(crossing, 0.0, d)


def _rows_per_chunk(cols: int) -> int:
    return max(1, _CHUNK // max(cols, 1))


def _inside_polygons(x: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(n,) even-odd rule over all polygon edges at once: True inside an odd number of polygons.

    A point outside every polygon crosses each one's boundary an even number of times, so it is never
    reported inside; a point in two overlapping polygons may be (harmless: used to skip work only).
    """
    if len(edges) == 0:
        return np.zeros(x.shape, bool)
    x0, y0 = edges[None, :, 0, 0], edges[None, :, 0, 1]
    x1, y1 = edges[None, :, 1, 0], edges[None, :, 1, 1]
    out = np.empty(x.shape, bool)
    step = _rows_per_chunk(len(edges))
    for s in range(0, len(x), step):
        xs, ys = x[s : s + step, None], y[s : s + step, None]
        straddles = (y0 > ys) != (y1 > ys)
        dy = np.where(straddles, y1 - y0, 1.0)
        crosses = straddles & (xs < x0 + (ys - y0) * (x1 - x0) / dy)
        out[s : s + step] = (np.count_nonzero(crosses, axis=1) % 2) == 1
    return out


def _clearance(points: np.ndarray, g: _Grown) -> np.ndarray:
    """(n,) [m] distance from each point to the nearest grown obstacle, negative inside one.

    -inf outside the bounds or inside a polygon (space the start cannot reach).
    """
    points = np.asarray(points, np.float64).reshape(-1, 2)
    x, y = points[:, 0], points[:, 1]
    out = np.full(len(points), np.inf)
    ax, ay, bx, by = g.seg_a[None, :, 0], g.seg_a[None, :, 1], g.seg_b[None, :, 0], g.seg_b[None, :, 1]
    cx, cy, rho = g.disc_c[None, :, 0], g.disc_c[None, :, 1], g.disc_rho[None, :]
    step = _rows_per_chunk(len(g.seg_a) + len(g.disc_c))
    for s in range(0, len(points), step):
        xs, ys = x[s : s + step, None], y[s : s + step, None]
        c = np.min(_point_segment_distance(xs, ys, ax, ay, bx, by), axis=1, initial=np.inf) - g.r
        if len(g.disc_c):
            c = np.minimum(c, np.min(np.hypot(xs - cx, ys - cy) - rho, axis=1))
        out[s : s + step] = c
    x0, y0, x1, y1 = g.bounds
    outside = (x < x0) | (x > x1) | (y < y0) | (y > y1)
    return np.where(outside | _inside_polygons(x, y, g.poly_edges), -np.inf, out)


def _segments_blocked(p: np.ndarray, q: np.ndarray, g: _Grown, tol: float = _TOL) -> np.ndarray:
    """(M,) True where segment [p, q] goes more than ``tol`` into a capsule or a grown disc.

    Args:
        p, q: (M, 2) [m] segment ends.
        g: the grown obstacles.
        tol: [m] allowed depth, so that segments tangent to an obstacle pass.
    """
    p = np.asarray(p, np.float64).reshape(-1, 2)
    q = np.asarray(q, np.float64).reshape(-1, 2)
    blocked = np.zeros(len(p), bool)
    ax, ay, bx, by = g.seg_a[None, :, 0], g.seg_a[None, :, 1], g.seg_b[None, :, 0], g.seg_b[None, :, 1]
    cx, cy, rho = g.disc_c[None, :, 0], g.disc_c[None, :, 1], g.disc_rho[None, :]
    step = _rows_per_chunk(len(g.seg_a) + len(g.disc_c))
    for s in range(0, len(p), step):
        px, py = p[s : s + step, 0:1], p[s : s + step, 1:2]
        qx, qy = q[s : s + step, 0:1], q[s : s + step, 1:2]
        hit = np.zeros(len(px), bool)
        if len(g.disc_c):
            hit |= np.any(_point_segment_distance(cx, cy, px, py, qx, qy) < rho - tol, axis=1)
        rest = ~hit
        if len(g.seg_a) and np.any(rest):
            d = _segment_segment_distance(px[rest], py[rest], qx[rest], qy[rest], ax, ay, bx, by)
            hit[rest] = np.any(d < g.r - tol, axis=1)
        blocked[s : s + step] = hit
    return blocked


# ---------------------------------------------------------------------------------------------
# Grown obstacles and arc circles.


def _grow(spec: WorldSpec, radius: float) -> _Grown:
    if not (isinstance(radius, int | float | np.floating) and math.isfinite(radius) and radius > 0.0):
        raise ValueError(f"radius must be a finite number > 0, got {radius!r}")
    segs = np.asarray(spec.segments(), np.float64).reshape(-1, 2, 2)
    circles = np.asarray(spec.circles, np.float64).reshape(-1, 3)
    polys = [np.asarray(v, np.float64).reshape(-1, 2) for v in spec.obstacles]
    poly_edges = (
        np.concatenate([np.stack([v, np.roll(v, -1, axis=0)], axis=1) for v in polys])
        if polys
        else np.zeros((0, 2, 2))
    )
    return _Grown(
        seg_a=segs[:, 0].copy(),
        seg_b=segs[:, 1].copy(),
        disc_c=circles[:, :2].copy(),
        disc_rho=circles[:, 2] + radius,
        poly_edges=poly_edges,
        bounds=tuple(float(v) for v in spec.bounds),
        r=float(radius),
    )


def _arc_circles(g: _Grown) -> tuple[np.ndarray, np.ndarray]:
    """Distinct arc circles, those wholly inside another grown obstacle dropped.

    Returns:
        centres (N, 2) [m] and radii (N,) [m]: segment end points (radius r), then grown discs.
    """
    ends = np.concatenate([g.seg_a, g.seg_b])
    centres = np.concatenate([ends, g.disc_c])
    radii = np.concatenate([np.full(len(ends), g.r), g.disc_rho])
    if len(centres) == 0:
        return centres.reshape(0, 2), radii
    dist = np.hypot(centres[:, None, 0] - centres[None, :, 0], centres[:, None, 1] - centres[None, :, 1])
    same = (dist <= _SAME) & (np.abs(radii[:, None] - radii[None, :]) <= _SAME)
    first = np.argmax(same, axis=1) == np.arange(len(centres))  # keep the first of each duplicate group
    centres, radii, dist = centres[first], radii[first], dist[np.ix_(first, first)]
    inside_disc = (dist + radii[:, None] <= radii[None, :] + _TOL) & ~np.eye(len(radii), dtype=bool)
    keep = ~np.any(inside_disc, axis=1)
    if len(g.seg_a):
        cx, cy = centres[:, 0:1], centres[:, 1:2]
        ax, ay, bx, by = g.seg_a[None, :, 0], g.seg_a[None, :, 1], g.seg_b[None, :, 0], g.seg_b[None, :, 1]
        d = _point_segment_distance(cx, cy, ax, ay, bx, by)
        own_end = ((np.hypot(cx - ax, cy - ay) <= _SAME) | (np.hypot(cx - bx, cy - by) <= _SAME)) & (
            np.abs(radii[:, None] - g.r) <= _SAME
        )
        keep &= ~np.any((d + radii[:, None] <= g.r + _TOL) & ~own_end, axis=1)
    return centres[keep], radii[keep]


def _circle_cuts(centres: np.ndarray, radii: np.ndarray, g: _Grown) -> tuple[np.ndarray, np.ndarray]:
    """Angles [rad] in [0, 2 pi) where each circle (centres (Q, 2), radii (Q,)) crosses or touches a grown
    obstacle's boundary, for every circle at once.

    Returns:
        angles (Q, A) and found (Q, A) bool: row q holds circle q's crossings where ``found``; A is the
        same for every circle (two per other circle, four per capsule).
    """
    cx, cy, rho = centres[:, 0:1], centres[:, 1:2], radii[:, None]
    angles, found = [], []
    # Circles: grown discs and the capsules' end circles.
    ends = np.concatenate([g.seg_a, g.seg_b])
    oc = np.concatenate([g.disc_c, ends])
    orho = np.concatenate([g.disc_rho, np.full(len(ends), g.r)])[None, :]
    if len(oc):
        dx, dy = oc[None, :, 0] - cx, oc[None, :, 1] - cy
        d = np.hypot(dx, dy)
        meet = (d > _SAME) & (d >= np.abs(rho - orho) - _TOL) & (d <= rho + orho + _TOL)
        dm = np.where(meet, d, 1.0)
        half = np.arccos(np.clip((dm * dm + rho * rho - orho * orho) / (2.0 * dm * rho), -1.0, 1.0))
        base = np.arctan2(dy, dx)
        angles += [base - half, base + half]
        found += [meet, meet]
    # Offset sides of the capsules: lines at +-r from the axis, between its ends.
    if len(g.seg_a):
        ax, ay = g.seg_a[None, :, 0], g.seg_a[None, :, 1]
        ux, uy = g.seg_b[None, :, 0] - ax, g.seg_b[None, :, 1] - ay
        length = np.hypot(ux, uy)
        ux, uy = ux / length, uy / length
        lx = (cx - ax) * ux + (cy - ay) * uy  # centre along the axis
        ly = -(cx - ax) * uy + (cy - ay) * ux  # centre across the axis
        for side in (g.r, -g.r):
            disc = rho * rho - (side - ly) ** 2
            ok = disc >= -2.0 * _TOL * rho
            root = np.sqrt(np.clip(disc, 0.0, None))
            for t in (lx - root, lx + root):
                px = ax + t * ux - side * uy
                py = ay + t * uy + side * ux
                angles.append(np.arctan2(py - cy, px - cx))
                found.append(ok & (t >= -_TOL) & (t <= length + _TOL))
    if not angles:
        return np.zeros((len(centres), 0)), np.zeros((len(centres), 0), bool)
    return np.mod(np.concatenate(angles, axis=1), _TWO_PI), np.concatenate(found, axis=1)


def _free_pieces(centres: np.ndarray, radii: np.ndarray, g: _Grown) -> tuple[list, list]:
    """Each circle cut into pieces that are each wholly free or wholly blocked.

    The circles' crossings are found a block of circles at a time, and the mid points of every piece
    of every circle are tested in one call.

    Returns:
        starts and free, lists of Q arrays (n_q,): circle q's piece k runs from starts[q][k] [rad] (sorted
        in [0, 2 pi)) to starts[q][k + 1], the last one round to starts[q][0] + 2 pi; free[q][k] bool.
    """
    starts = []
    cols = 2 * (len(g.disc_c) + 2 * len(g.seg_a)) + 4 * len(g.seg_a)
    step = _rows_per_chunk(cols)
    for s in range(0, len(centres), step):
        angles, found = _circle_cuts(centres[s : s + step], radii[s : s + step], g)
        for row, keep in zip(angles, found, strict=True):
            cuts = np.unique(row[keep])
            starts.append(cuts if len(cuts) else np.zeros(1))
    sizes = [len(c) for c in starts]
    flat = np.concatenate(starts + [np.zeros(0)])
    ends = np.concatenate([np.append(c[1:], c[0] + _TWO_PI) for c in starts] + [np.zeros(0)])
    mid = 0.5 * (flat + ends)
    circle = np.repeat(np.arange(len(starts)), sizes)
    pts = centres[circle] + radii[circle, None] * np.stack([np.cos(mid), np.sin(mid)], axis=1)
    free = _clearance(pts, g) >= -_TOL
    return starts, np.split(free, np.cumsum(sizes)[:-1]) if starts else []


# ---------------------------------------------------------------------------------------------
# The tangent visibility graph.


def _common_tangents(ci, ri, cj, rj, allow_inner):
    """All common tangents of circle pairs (i, j): 2 outer, and 2 inner where ``allow_inner``.

    Args:
        ci, cj: (M, 2) [m] centres; ri, rj: (M,) [m] radii (0 for a point); allow_inner: (M,) bool.

    Returns:
        pair (T,) index into the M pairs, ti (T, 2) and tj (T, 2) tangent points [m], ai and aj (T,)
        [rad] angles of the tangent points seen from each centre.
    """
    d = np.hypot(cj[:, 0] - ci[:, 0], cj[:, 1] - ci[:, 1])
    out = []
    for s in (1.0, -1.0):  # outer, inner
        k = ri - s * rj
        ok = (d > _SAME) & (np.abs(k) <= d + _TOL) & ((s > 0) | allow_inner)
        idx = np.nonzero(ok)[0]
        if len(idx) == 0:
            continue
        dd = d[idx]
        ux, uy = (cj[idx, 0] - ci[idx, 0]) / dd, (cj[idx, 1] - ci[idx, 1]) / dd
        cos_phi = np.clip(k[idx] / dd, -1.0, 1.0)
        sin_phi = np.sqrt(1.0 - cos_phi * cos_phi)
        for sigma in (1.0, -1.0):
            nx = cos_phi * ux - sigma * sin_phi * uy  # unit normal of the tangent line
            ny = cos_phi * uy + sigma * sin_phi * ux
            ti = ci[idx] + ri[idx, None] * np.stack([nx, ny], 1)
            tj = cj[idx] + (s * rj[idx])[:, None] * np.stack([nx, ny], 1)
            ai = np.mod(np.arctan2(ny, nx), _TWO_PI)
            aj = np.mod(np.arctan2(s * ny, s * nx), _TWO_PI)
            out.append((idx, ti, tj, ai, aj))
    if not out:
        z = np.zeros(0)
        return np.zeros(0, int), z.reshape(0, 2), z.reshape(0, 2), z, z
    return tuple(np.concatenate(parts) for parts in zip(*out, strict=True))


class _Pieces(NamedTuple):
    """The free pieces of all arc circles, flattened (circle q's pieces at offsets[q]:offsets[q+1])."""

    keys: np.ndarray  # (E,) q * _ANGLE_KEY + piece start angle, sorted
    free: np.ndarray  # (E,) bool
    offsets: np.ndarray  # (N + 1,) int


def _on_free_piece(pieces: _Pieces, q: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(T,) True where angle [rad] on circle q lies on (or within _ANGLE_TOL of) a free piece."""

    def free_at(a):
        pos = np.searchsorted(pieces.keys, q * _ANGLE_KEY + np.mod(a, _TWO_PI), side="right") - 1
        pos = np.where(pos < pieces.offsets[q], pieces.offsets[q + 1] - 1, pos)  # before the first cut
        return pieces.free[pos]

    return free_at(angle - _ANGLE_TOL) | free_at(angle + _ANGLE_TOL)


def _arc_edges(cuts: np.ndarray, free: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Free arcs between angularly consecutive tangent points on one circle.

    Args:
        cuts, free: the circle's pieces (see ``_free_pieces``).
        angles: (n,) [rad] tangent-point angles in [0, 2 pi), sorted, n >= 2.

    Returns:
        first (m,) index into ``angles`` of each free arc's start and sweep (m,) [rad] counter-clockwise
        to the next point (the last arc wraps round to the first point).
    """
    n = len(angles)
    start = np.arange(n)
    sweep = np.append(angles[1:], angles[0] + _TWO_PI) - angles
    # Piece starts over [-2 pi, 4 pi), so any angle in [0, 4 pi) finds the piece it lies on.
    ext = np.concatenate([[cuts[-1] - _TWO_PI], cuts, cuts + _TWO_PI])
    ext_blocked = ~np.concatenate([[free[-1]], free, free])
    cum = np.concatenate([[0], np.cumsum(ext_blocked)])
    i1 = np.maximum(np.searchsorted(ext, angles + _ANGLE_TOL, side="right") - 1, 0)
    i2 = np.maximum(np.searchsorted(ext, angles + sweep - _ANGLE_TOL, side="right") - 1, 0)
    ok = (sweep <= 2.0 * _ANGLE_TOL) | (cum[i2 + 1] - cum[i1] == 0)
    return start[ok], sweep[ok]


def _dijkstra(n: int, u: np.ndarray, v: np.ndarray, w: np.ndarray, src: int, dst: int):
    """Shortest path on an undirected graph; returns (length, [edge ids from src to dst]) or (inf, []).

    Parallel edges keep their lightest; ``scipy.sparse.csgraph.dijkstra`` runs on the rest (a sparse
    matrix keeps explicit zero weights as edges)."""
    u, v = np.asarray(u, np.int64), np.asarray(v, np.int64)
    w = np.asarray(w, np.float64)
    if src == dst:
        return 0.0, []
    lo, hi = np.minimum(u, v), np.maximum(u, v)
    key = lo * n + hi
    order = np.lexsort((w, key))  # by pair, lightest first
    first = order[np.r_[True, key[order][1:] != key[order][:-1]]] if len(order) else order
    keep = first[lo[first] != hi[first]]  # a loop never shortens a path
    graph = sparse.csr_matrix((w[keep], (lo[keep], hi[keep])), shape=(n, n))
    dist, pred = csgraph.dijkstra(graph, directed=False, indices=src, return_predecessors=True)
    if not math.isfinite(dist[dst]):
        return math.inf, []
    nodes = [dst]
    while nodes[-1] != src:
        nodes.append(int(pred[nodes[-1]]))
    nodes = np.asarray(nodes[::-1], np.int64)
    pairs = np.minimum(nodes[:-1], nodes[1:]) * n + np.maximum(nodes[:-1], nodes[1:])
    kept = key[keep]
    by_key = np.argsort(kept, kind="stable")
    edges = keep[by_key[np.searchsorted(kept[by_key], pairs)]]
    return float(dist[dst]), edges.tolist()


def _arc_samples(c: np.ndarray, rho: float, a0: float, sweep: float) -> np.ndarray:
    """(n, 2) [m] points on an arc after its start, at most ``_SAGITTA`` from the arc between them."""
    step = 2.0 * math.acos(max(1.0 - _SAGITTA / rho, -1.0))
    n = max(1, math.ceil(abs(sweep) / step))
    a = a0 + sweep * np.arange(1, n + 1) / n
    return c[None, :] + rho * np.stack([np.cos(a), np.sin(a)], axis=1)


def _start_goal_problem(spec: WorldSpec, g: _Grown) -> str:
    pts = np.array([spec.start[:2], spec.goal], np.float64)
    clear = _clearance(pts, g)
    for name, p, c in zip(("start", "goal"), pts, clear, strict=True):
        if c < -_TOL:
            return (
                f"{name} ({p[0]:g}, {p[1]:g}) is within the robot radius {g.r:g} m of an obstacle, "
                "inside a polygon or outside the bounds"
            )
    return ""


def _prepare(spec: WorldSpec, radius: float):
    """Grown obstacles, start and goal as float64 points, and why the disc cannot be at either ("")."""
    g = _grow(spec, radius)
    start = np.asarray(spec.start[:2], np.float64)
    goal = np.asarray(spec.goal, np.float64)
    return g, start, goal, _start_goal_problem(spec, g)


#: Walls beyond which the exact path is not attempted: its visibility graph pairs every arc circle (one per
#: wall end) with every other, so memory grows with the square of the walls (a 512 x 512 MovingAI map's
#: 35,000 walls would need 37 GiB for one table of it).
MAX_WALLS = 4096


def too_many_walls(spec: WorldSpec) -> bool:
    """The world has more than ``MAX_WALLS`` wall segments: ``shortest_path`` refuses it."""
    return len(spec.segments()) > MAX_WALLS


def shortest_path(spec: WorldSpec, radius: float = DEFAULT_RADIUS) -> ShortestPath:
    """The exact shortest collision-free path of a disc of ``radius`` from the start to the goal.

    Args:
        spec: the world.
        radius: [m] robot radius, > 0.

    Returns:
        The path: its length, a polyline through it (arcs sampled so that the polyline strays at most
        1e-7 m inside them) and whether it exists.

    Raises:
        ValueError: ``radius`` is not a finite number > 0, or the world has more than ``MAX_WALLS``
            wall segments.

    >>> from turnpoint_jax.world import world_from_dict
    >>> w = world_from_dict({"name": "room", "bounds": [0, 0, 6, 4], "start": [1, 2], "goal": [5, 2]})
    >>> round(shortest_path(w).length, 12)
    4.0
    """
    if too_many_walls(spec):
        raise ValueError(
            f"{spec.name}: {len(spec.segments())} walls, more than the {MAX_WALLS} the exact shortest path "
            "takes (its visibility graph grows with their square)"
        )
    g, start, goal, problem = _prepare(spec, radius)
    if problem:
        return ShortestPath(math.inf, np.zeros((0, 2)), False, problem)
    arcs = _free_arcs(g)
    graph = _visibility_graph(start, goal, arcs, _free_tangents(start, goal, arcs, g), g)
    length, path_edges = _dijkstra(len(graph.node_xy), graph.u, graph.v, graph.w, 0, 1)
    if math.isinf(length):
        reason = f"no collision-free path from start to goal for a disc of radius {g.r:g} m"
        return ShortestPath(math.inf, np.zeros((0, 2)), False, reason)
    return ShortestPath(float(length), _polyline(path_edges, graph, arcs, start, goal), True, "")


class _Arcs(NamedTuple):
    """The arc circles that are not wholly blocked, and their pieces (step 2 of the module docstring)."""

    centres: np.ndarray  # (Q, 2) [m]
    radii: np.ndarray  # (Q,) [m]
    cuts: list  # Q arrays (n_q,) [rad]: the pieces' start angles (``_free_pieces``)
    free: list  # Q arrays (n_q,) bool: which pieces are free
    pieces: _Pieces  # the same pieces flattened, for ``_on_free_piece``


class _Tangents(NamedTuple):
    """Free tangent edges; their ends in the combined index: 0 start, 1 goal (points), 2 + q circle q."""

    ci: np.ndarray  # (M,) int, the first end's circle
    cj: np.ndarray  # (M,) int, the second end's circle
    ti: np.ndarray  # (M, 2) [m] tangent point on the first
    tj: np.ndarray  # (M, 2) [m] tangent point on the second
    ai: np.ndarray  # (M,) [rad] angle of ti seen from its circle's centre
    aj: np.ndarray  # (M,) [rad] angle of tj


class _Graph(NamedTuple):
    """The tangent visibility graph: nodes 0 start, 1 goal, then both ends of every tangent edge."""

    node_xy: np.ndarray  # (N, 2) [m]
    u: np.ndarray  # (E,) int, an edge's first node
    v: np.ndarray  # (E,) int, its second node
    w: np.ndarray  # (E,) [m] its length
    circle: np.ndarray  # (E,) int, the arc circle of an arc edge; -1 for a straight edge
    angle: np.ndarray  # (E,) [rad] an arc edge's start angle (at u)
    sweep: np.ndarray  # (E,) [rad] its counter-clockwise sweep to v


def _free_arcs(g: _Grown) -> _Arcs:
    """Every arc circle cut into free and blocked pieces; the circles with no free piece dropped."""
    centres, radii = _arc_circles(g)
    cut_list, free_list = _free_pieces(centres, radii, g)
    useful = np.array([bool(np.any(f)) for f in free_list], bool)  # circles not wholly blocked
    centres, radii = centres[useful], radii[useful]
    cut_list = [c for c, k in zip(cut_list, useful, strict=True) if k]
    free_list = [f for f, k in zip(free_list, useful, strict=True) if k]
    sizes = np.array([len(c) for c in cut_list], int)
    pieces = _Pieces(
        keys=np.concatenate([q * _ANGLE_KEY + c for q, c in enumerate(cut_list)] + [np.zeros(0)]),
        free=np.concatenate(free_list + [np.zeros(0, bool)]),
        offsets=np.concatenate([[0], np.cumsum(sizes)]).astype(int),
    )
    return _Arcs(centres, radii, cut_list, free_list, pieces)


def _free_tangents(start: np.ndarray, goal: np.ndarray, arcs: _Arcs, g: _Grown) -> _Tangents:
    """The common tangents of the start, the goal and the arc circles whose tangent points lie on free
    pieces and whose segments enter no grown obstacle (steps 3-4); the start-goal segment is left out."""
    all_c = np.concatenate([start[None], goal[None], arcs.centres])
    all_r = np.concatenate([[0.0, 0.0], arcs.radii])
    i, j = np.triu_indices(len(all_c), 1)
    keep = ~((i == 0) & (j == 1))
    i, j = i[keep], j[keep]
    pair, ti, tj, ai, aj = _common_tangents(all_c[i], all_r[i], all_c[j], all_r[j], (i >= 2) & (j >= 2))
    ci, cj = i[pair], j[pair]
    ok = np.ones(len(pair), bool)
    for cq, aq in ((ci, ai), (cj, aj)):
        on_circle = cq >= 2
        ok[on_circle] &= _on_free_piece(arcs.pieces, cq[on_circle] - 2, aq[on_circle])
    ci, cj, ti, tj, ai, aj = ci[ok], cj[ok], ti[ok], tj[ok], ai[ok], aj[ok]
    ok = ~_segments_blocked(ti, tj, g)
    return _Tangents(ci[ok], cj[ok], ti[ok], tj[ok], ai[ok], aj[ok])


def _visibility_graph(
    start: np.ndarray, goal: np.ndarray, arcs: _Arcs, tangents: _Tangents, g: _Grown
) -> _Graph:
    """The graph of the tangent edges, the direct start-goal edge where it is free, and the free arc
    edges between consecutive tangent points on each circle (step 4)."""
    ci, cj, ti, tj, ai, aj = tangents
    # Nodes: 0 start, 1 goal, then both ends of every tangent edge (the point ends mapped to 0 and 1).
    m = len(ci)
    node_id_i = np.where(ci < 2, ci, 2 + np.arange(m))
    node_id_j = np.where(cj < 2, cj, 2 + m + np.arange(m))
    node_xy = np.concatenate([start[None], goal[None], ti, tj])
    node_circle = np.concatenate([[-1, -1], ci - 2, cj - 2])  # -1 for the start and the goal
    node_angle = np.concatenate([[0.0, 0.0], ai, aj])
    used = np.zeros(len(node_xy), bool)
    used[node_id_i], used[node_id_j] = True, True
    used[node_circle < 0] = False

    eu, ev = [node_id_i], [node_id_j]
    ew = [np.hypot(tj[:, 0] - ti[:, 0], tj[:, 1] - ti[:, 1])]
    e_circle, e_angle, e_sweep = [np.full(m, -1)], [np.zeros(m)], [np.zeros(m)]
    if not _segments_blocked(start[None], goal[None], g)[0]:
        eu.append(np.array([0]))
        ev.append(np.array([1]))
        ew.append(np.array([float(np.hypot(*(goal - start)))]))
        e_circle.append(np.array([-1]))
        e_angle.append(np.zeros(1))
        e_sweep.append(np.zeros(1))
    nodes = np.nonzero(used)[0]
    nodes = nodes[np.lexsort((node_angle[nodes], node_circle[nodes]))]
    bounds_at = np.searchsorted(node_circle[nodes], np.arange(len(arcs.centres) + 1))
    for q in range(len(arcs.centres)):
        on_q = nodes[bounds_at[q] : bounds_at[q + 1]]
        if len(on_q) < 2:
            continue
        first, sweep = _arc_edges(arcs.cuts[q], arcs.free[q], node_angle[on_q])
        eu.append(on_q[first])
        ev.append(on_q[(first + 1) % len(on_q)])
        ew.append(arcs.radii[q] * sweep)
        e_circle.append(np.full(len(first), q))
        e_angle.append(node_angle[on_q[first]])
        e_sweep.append(sweep)
    return _Graph(
        node_xy,
        *(np.concatenate(parts) for parts in (eu, ev, ew, e_circle, e_angle, e_sweep)),
    )


def _polyline(
    path_edges: list[int], graph: _Graph, arcs: _Arcs, start: np.ndarray, goal: np.ndarray
) -> np.ndarray:
    """(n, 2) [m] the path through ``path_edges`` from the start, arcs sampled (``_arc_samples``)."""
    pts, at = [start[None]], 0
    for e in path_edges:
        forward = int(graph.u[e]) == at
        at = int(graph.v[e]) if forward else int(graph.u[e])
        q = int(graph.circle[e])
        if q < 0:
            pts.append(graph.node_xy[at][None])
            continue
        centre, rho = arcs.centres[q], float(arcs.radii[q])
        if forward:
            pts.append(_arc_samples(centre, rho, float(graph.angle[e]), float(graph.sweep[e])))
        else:
            a_end = float(graph.angle[e] + graph.sweep[e])
            pts.append(_arc_samples(centre, rho, a_end, -float(graph.sweep[e])))
    pts = np.concatenate(pts)
    pts[-1] = goal
    return pts


def shortest_path_length(spec: WorldSpec, radius: float = DEFAULT_RADIUS) -> float:
    """[m] length of the exact shortest path of a disc of ``radius``; inf when there is none."""
    return shortest_path(spec, radius).length


# ---------------------------------------------------------------------------------------------
# Brute-force grid reference.


def grid_shortest_path(spec: WorldSpec, radius: float = DEFAULT_RADIUS, cell: float = 0.05) -> ShortestPath:
    """A near-shortest path found on a grid: an independent check of ``shortest_path``.

    Cell centres whose clearance exceeds ``radius`` are nodes; 16-connected moves (king and knight)
    whose segment is exactly collision-free are edges; the start and the goal join the free centres
    within 2 cells that they see. Dijkstra finds a grid path, then the shortest path through its
    vertices using exactly collision-free shortcuts (any vertex to any later one) smooths it. The
    result is a real collision-free path, so its length is >= the exact shortest length, typically
    within 1 % at ``cell`` 0.02-0.05 m. Cost grows as (extent / cell)^2.

    Args:
        spec: the world.
        radius: [m] robot radius, > 0.
        cell: [m] grid spacing, > 0.

    Raises:
        ValueError: ``radius`` or ``cell`` is not a finite number > 0.
    """
    if not (math.isfinite(cell) and cell > 0.0):
        raise ValueError(f"cell must be a finite number > 0, got {cell!r}")
    g, start, goal, problem = _prepare(spec, radius)
    if problem:
        return ShortestPath(math.inf, np.zeros((0, 2)), False, problem)
    x0, y0, x1, y1 = g.bounds
    nx, ny = max(1, int((x1 - x0) / cell)), max(1, int((y1 - y0) / cell))
    gx = x0 + 0.5 * (x1 - x0 - (nx - 1) * cell) + cell * np.arange(nx)
    gy = y0 + 0.5 * (y1 - y0 - (ny - 1) * cell) + cell * np.arange(ny)
    cx, cy = np.meshgrid(gx, gy, indexing="ij")
    centres = np.stack([cx.ravel(), cy.ravel()], axis=1)  # cell (ix, iy) is node ix * ny + iy
    clear = _clearance(centres, g).reshape(nx, ny)
    free = clear > 0.0

    eu, ev, ew = [], [], []
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    for dx, dy in _GRID_MOVES:
        jx, jy = ix + dx, iy + dy
        inside = (jx >= 0) & (jx < nx) & (jy >= 0) & (jy < ny)
        a = np.nonzero(inside & free)
        b = (jx[a], jy[a])
        both = free[b]
        a, b = (a[0][both], a[1][both]), (b[0][both], b[1][both])
        step = cell * math.hypot(dx, dy)
        # Clearance is 1-Lipschitz and every point of the move is within step / 2 of an end.
        sure = np.minimum(clear[a], clear[b]) >= 0.5 * step
        ua, ub = a[0] * ny + a[1], b[0] * ny + b[1]
        check = ~sure
        ok = sure.copy()
        ok[check] = ~_segments_blocked(centres[ua[check]], centres[ub[check]], g)
        eu.append(ua[ok])
        ev.append(ub[ok])
        ew.append(np.full(int(ok.sum()), step))
    n_cells = nx * ny
    s_node, g_node = n_cells, n_cells + 1
    reach = 2.0 * math.sqrt(2.0) * cell  # [m] the start and the goal join free centres this close
    for node, p in ((s_node, start), (g_node, goal)):
        near = np.nonzero(np.hypot(centres[:, 0] - p[0], centres[:, 1] - p[1]) <= reach)[0]
        near = near[free.ravel()[near]]
        near = near[~_segments_blocked(np.broadcast_to(p, (len(near), 2)), centres[near], g)]
        eu.append(np.full(len(near), node))
        ev.append(near)
        ew.append(np.hypot(centres[near, 0] - p[0], centres[near, 1] - p[1]))
    if not _segments_blocked(start[None], goal[None], g)[0]:
        eu.append(np.array([s_node]))
        ev.append(np.array([g_node]))
        ew.append(np.array([float(np.hypot(*(goal - start)))]))
    eu, ev, ew = np.concatenate(eu), np.concatenate(ev), np.concatenate(ew)
    grid_length, path_edges = _dijkstra(n_cells + 2, eu, ev, ew, s_node, g_node)
    if math.isinf(grid_length):
        reason = f"no collision-free grid path from start to goal for a disc of radius {g.r:g} m"
        return ShortestPath(math.inf, np.zeros((0, 2)), False, reason)
    node_xy = np.concatenate([centres, start[None], goal[None]])
    nodes, at = [s_node], s_node
    for e in path_edges:
        at = int(ev[e]) if int(eu[e]) == at else int(eu[e])
        nodes.append(at)
    verts = node_xy[nodes]
    length, best = _smooth(verts, g)
    return ShortestPath(length, verts[best], True, "")


def _smooth(verts: np.ndarray, g: _Grown) -> tuple[float, list[int]]:
    """Shortest path through ``verts`` (a collision-free polyline) by collision-free shortcuts.

    Returns:
        its length [m] and the indices of the vertices it keeps, first and last included.
    """
    n = len(verts)
    i, j = np.triu_indices(n, 1)
    seen = np.zeros((n, n), bool)
    seen[i, j] = ~_segments_blocked(verts[i], verts[j], g)
    seen[np.arange(n - 1), np.arange(1, n)] = True  # the grid moves themselves, already checked
    dist = np.hypot(verts[:, None, 0] - verts[None, :, 0], verts[:, None, 1] - verts[None, :, 1])
    best = np.full(n, np.inf)
    back = np.zeros(n, int)
    best[0] = 0.0
    for k in range(1, n):
        cand = np.where(seen[:k, k], best[:k] + dist[:k, k], np.inf)
        back[k] = int(np.argmin(cand))
        best[k] = cand[back[k]]
    keep, k = [n - 1], n - 1
    while k:
        k = int(back[k])
        keep.append(k)
    return float(best[-1]), keep[::-1]


def grid_shortest_path_length(spec: WorldSpec, radius: float = DEFAULT_RADIUS, cell: float = 0.05) -> float:
    """[m] length of ``grid_shortest_path`` (an upper bound of the exact length); inf when none."""
    return grid_shortest_path(spec, radius, cell).length
