"""The laser scanner: exact ray/segment and ray/circle intersection (docs/method-notes.md, 'Sensor and scan').

One scan is the closed-form intersection of every beam with every segment and circle followed by a
masked min. The beams' running minimum is carried over the obstacles, 8 of them unrolled into each loop
iteration, so that each iteration is one fused elementwise kernel over the beams (and the batch, under
vmap) with no (beams, obstacles) array in memory. The beams are padded to whole vectors of 8 floats for
that kernel and cut back after it. Beam directions are kept as separate x and y rows: an interleaved
(K, 2) array would make that kernel read with a stride of two and lose its vectorisation.
Ranges are differentiable in the pose and in the obstacles' coordinates, by their own derivative rule
(``_nearest``, a ``jax.custom_jvp``): under differentiation a second pass finds each beam's nearest
obstacle, and the slope is that obstacle's closed form. Differentiating the min chain itself would make
reverse mode keep (or recompute) a value per beam and obstacle and run a select per beam and obstacle
backwards, more than the scan costs; the rule leaves a few (K,) rows per scan.

The segment window. A map turned into walls (``movingai:``, ``rosmap:``) has tens of thousands of
segments, and a scan against all of them costs beams x segments. A world whose segment capacity exceeds
``cfg.scanner.segment_window`` (W, static) is scanned against at most W segments, those nearest the
robot's scanner, chosen at each scan (``window``); smaller worlds, every generated and shipped one among
them, are scanned whole, by the same program as before. The window changes nothing while at most W
segments come within ``max_range`` of the scanner: a beam's return at t < max_range lies on a segment at
most t away, so every segment a return can come from is in the window, and the minimum over the window is
the minimum over all, bit for bit. With more segments in range, a beam whose return is nearer than every
segment left out is still exact; only a beam that would pass beyond them can miss one (``window_exact``
says whether a scan is affected). Circles are never windowed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from turnpoint_jax.types import Scan, SimConfig, World

_PARALLEL_EPS = 1e-12  # |d x e| below this: the beam is parallel to the segment and misses it
_GRAZE_EPS = 1e-12  # floor of sqrt(b^2 - c) in a circle's slope (an exact graze has an infinite one)
_BLOCK = 8  # obstacles tested in one fused kernel per loop iteration (benchmarks/raycast_unroll.py)
_LANES = 8  # beams are padded to a multiple of this: whole 256-bit vectors of float32 in XLA:CPU kernels


def beam_offsets(cfg: SimConfig, lanes: int = 1) -> np.ndarray:
    """(K,) [rad] beam angles relative to the heading, from the robot's right (-fov/2) to its left.

    A scanner of less than a full turn has K - 1 equal steps from -fov/2 to +fov/2, both ends included. A
    full turn (``Scanner.full_circle``) has K equal steps of 2 pi / K from just right of straight behind
    (-pi + 2 pi / K) round to straight behind (+pi): one beam straight ahead for even K, and no direction
    read twice. With ``lanes`` > 1 the K offsets are followed by copies of the last, up to a multiple of
    ``lanes``.
    """
    k = cfg.scanner.num_beams
    if k == 1:
        off = np.zeros(1)
    elif cfg.scanner.full_circle:
        off = -np.pi + 2.0 * np.pi * np.arange(1, k + 1) / k
    else:
        off = np.linspace(-cfg.scanner.fov / 2.0, cfg.scanner.fov / 2.0, k)
    return np.concatenate([off, np.full(-len(off) % lanes, off[-1])])


def _running_min(hits: Callable[..., Array], params: Sequence[Array], init: Array) -> Array:
    """(K,) minimum of ``init`` and of ``hits(*p) -> (K,)`` over the obstacles.

    ``params`` are (n,) arrays, one value per obstacle. The loop runs over the obstacles with
    ``_BLOCK`` of them unrolled into each iteration, so that each iteration is one fused kernel that
    updates the carried (K,) minimum. Unrolling every obstacle into one kernel instead is no faster,
    compiles for longer, and lets XLA copy that whole chain into each consumer of the ranges.
    """
    n = params[0].shape[0]
    if n == 0:
        return init

    def one(i, t):
        return jnp.minimum(t, hits(*(jax.lax.dynamic_index_in_dim(p, i, keepdims=False) for p in params)))

    return jax.lax.fori_loop(0, n, one, init, unroll=min(n, _BLOCK))


def _segment_rows(ox: Array, oy: Array, segments: Array, valid: Array) -> tuple[Array, ...]:
    """(S,) rows (ex, ey, wx, wy, num_t) of every segment for beams from (ox, oy)."""
    ax, ay = segments[:, 0, 0], segments[:, 0, 1]
    # An invalid segment gets a zero direction: every beam is parallel to it and misses it.
    ex = jnp.where(valid, segments[:, 1, 0] - ax, 0.0)
    ey = jnp.where(valid, segments[:, 1, 1] - ay, 0.0)
    wx, wy = ax - ox, ay - oy
    return ex, ey, wx, wy, wx * ey - wy * ex  # num_t is independent of the beam


def _segment_hit(dx: Array, dy: Array, ex, ey, wx, wy, num_t) -> Array:
    """(K,) distance along each unit beam (dx, dy) to one segment, inf where it misses."""
    # o + t d = a + u e: t = num_t / denom along the beam, u = num_u / denom along the segment. The
    # tests t >= 0 and 0 <= u <= 1 are made on the numerators, with the signs flipped to make the
    # denominator positive: one division, for the t of the hit.
    denom = dx * ey - dy * ex  # (K,)
    num_u = wx * dy - wy * dx  # (K,)
    positive = denom > 0.0
    size = jnp.abs(denom)
    nt = jnp.where(positive, num_t, -num_t)
    nu = jnp.where(positive, num_u, -num_u)
    hit = (size > _PARALLEL_EPS) & (nt >= 0.0) & (nu >= 0.0) & (nu <= size)
    return jnp.where(hit, nt / jnp.where(hit, size, 1.0), jnp.inf)


def _circle_rows(ox: Array, oy: Array, circles: Array, valid: Array) -> tuple[Array, ...]:
    """(C,) rows (px, py, c, valid) of every circle: centre to origin, and |p|^2 - r^2 (< 0 inside)."""
    px, py = ox - circles[:, 0], oy - circles[:, 1]
    r = circles[:, 2]
    return px, py, px * px + py * py - r * r, valid


def _circle_hit(dx: Array, dy: Array, px, py, c, valid) -> Array:
    """(K,) distance along each unit beam to one circle, inf where it misses."""
    b = dx * px + dy * py  # (K,): d . (o - centre)
    disc = b * b - c
    ok = disc >= 0.0
    root = jnp.sqrt(jnp.where(ok, disc, 0.0))
    # Nearest non-negative root: entering the circle from outside, or leaving it from inside.
    t = jnp.where(c > 0.0, -b - root, -b + root)
    return jnp.where(ok & (t >= 0.0) & valid, t, jnp.inf)


@jax.custom_jvp
def _nearest(ox, oy, dx, dy, segments, segment_valid, circles, circle_valid) -> Array:
    """(K,) distance along each unit beam (dx, dy) from (ox, oy) to the nearest valid obstacle, or inf."""
    t = jnp.full(dx.shape, jnp.inf, dx.dtype)
    seg = _segment_rows(ox, oy, segments, segment_valid)
    t = _running_min(lambda *r: _segment_hit(dx, dy, *r), seg, t)
    circ = _circle_rows(ox, oy, circles, circle_valid)
    return _running_min(lambda *r: _circle_hit(dx, dy, *r), circ, t)


def _running_argmin(hits: Callable[..., Array], params: Sequence[Array], like: Array) -> tuple[Array, Array]:
    """((K,) minimum of ``hits(*p) -> (K,)`` over the obstacles, (K,) index of the first one at it)."""
    t, idx = jnp.full(like.shape, jnp.inf, like.dtype), jnp.zeros(like.shape, jnp.int32)
    if params[0].shape[0] == 0:
        return t, idx

    def body(j, carry):
        t, idx = carry
        h = hits(*(p[j] for p in params))
        closer = h < t
        return jnp.where(closer, h, t), jnp.where(closer, j, idx)

    return jax.lax.fori_loop(0, params[0].shape[0], body, (t, idx))


def _cross(ux, uy, vx, vy):
    return ux * vy - uy * vx


@_nearest.defjvp
def _nearest_jvp(primals, tangents):
    """The slope of each beam's range is that of its nearest obstacle's closed form (zero on a miss).

    Segment a + u e: t = ((a - o) x e) / (d x e). Circle (centre q, radius r), p = o - q, b = d . p:
    t = -b - s sqrt(b^2 - |p|^2 + r^2), s = +1 for the entering root (from outside) and -1 for the
    leaving one (from inside), read off the root the scan took. A tie goes to the segment, then to the
    lowest index; the recomputed denominators are guarded, so no tangent or cotangent is 0 / 0.
    """
    ox, oy, dx, dy, segments, segment_valid, circles, circle_valid = primals
    tox, toy, tdx, tdy, tsegments, _, tcircles, _ = tangents
    # The ranges come from the primal's own fused minimum, so that they are bitwise those of an
    # undifferentiated scan; the argmin passes only say which obstacle each beam saw.
    t = _nearest(*primals)
    seg = _segment_rows(ox, oy, segments, segment_valid)
    t_seg, i_seg = _running_argmin(lambda *r: _segment_hit(dx, dy, *r), seg, dx)
    circ = _circle_rows(ox, oy, circles, circle_valid)
    t_circ, i_circ = _running_argmin(lambda *r: _circle_hit(dx, dy, *r), circ, dx)
    on_seg, on_circ = jnp.isfinite(t_seg) & (t_seg <= t_circ), jnp.isfinite(t_circ) & (t_circ < t_seg)

    if segments.shape[0]:
        ex, ey, wx, wy = (row[i_seg] for row in seg[:4])  # (K,): each beam's segment, w = a - o
        ta, te = tsegments[i_seg, 0], tsegments[i_seg, 1] - tsegments[i_seg, 0]  # (K, 2)
        denom = _cross(dx, dy, ex, ey)
        denom = jnp.where(on_seg & (jnp.abs(denom) > _PARALLEL_EPS), denom, 1.0)
        ts = jnp.where(on_seg, t_seg, 0.0)
        d_num = _cross(ta[:, 0] - tox, ta[:, 1] - toy, ex, ey) + _cross(wx, wy, te[:, 0], te[:, 1])
        d_den = _cross(tdx, tdy, ex, ey) + _cross(dx, dy, te[:, 0], te[:, 1])
        dt_seg = jnp.where(on_seg, (d_num - ts * d_den) / denom, 0.0)
    else:
        dt_seg = jnp.zeros_like(dx)
    if circles.shape[0]:
        px, py, c = (row[i_circ] for row in circ[:3])  # (K,): each beam's circle, p = o - q
        r = circles[i_circ, 2]
        tq, tr = tcircles[i_circ, :2], tcircles[i_circ, 2]
        b = dx * px + dy * py
        root = jnp.sqrt(jnp.where(on_circ, jnp.maximum(b * b - c, 0.0), 1.0))
        sign = jnp.where(t_circ + b <= 0.0, 1.0, -1.0)  # t = -b - root: the entering root
        tpx, tpy = tox - tq[:, 0], toy - tq[:, 1]
        d_b = tdx * px + tdy * py + dx * tpx + dy * tpy
        d_c = 2.0 * (px * tpx + py * tpy) - 2.0 * r * tr
        d_root = (2.0 * b * d_b - d_c) / (2.0 * jnp.maximum(root, _GRAZE_EPS))
        dt_circ = jnp.where(on_circ, -d_b - sign * d_root, 0.0)
    else:
        dt_circ = jnp.zeros_like(dx)
    return t, jnp.where(on_circ, dt_circ, dt_seg)


_WINDOW_BLOCK = 64  # segments per block: the window keeps or leaves whole blocks of consecutive segments


def _blocks(segments: Array, valid: Array) -> tuple[Array, Array, Array]:
    """Segments padded to whole blocks, (B, _WINDOW_BLOCK, 2, 2) and (B, _WINDOW_BLOCK), and each block's
    bounding box of its valid segments (B, 4): x_lo, y_lo, x_hi, y_hi (an empty block's is inverted)."""
    pad = -segments.shape[0] % _WINDOW_BLOCK
    segments = jnp.pad(segments, ((0, pad), (0, 0), (0, 0))).reshape(-1, _WINDOW_BLOCK, 2, 2)
    valid = jnp.pad(valid, (0, pad)).reshape(-1, _WINDOW_BLOCK)
    ends = segments.reshape(segments.shape[0], -1, 2)  # (B, 2 * _WINDOW_BLOCK, 2)
    mask = jnp.repeat(valid, 2, axis=1)[..., None]
    lo = jnp.min(jnp.where(mask, ends, jnp.inf), axis=1)
    hi = jnp.max(jnp.where(mask, ends, -jnp.inf), axis=1)
    return segments, valid, jnp.concatenate([lo, hi], axis=1)


def window(pose: Array, world: World, cfg: SimConfig) -> tuple[Array, Array, Array]:
    """The wall segments a scan from ``pose`` is taken against: (segments, valid, radius).

    All of them (and ``radius`` = inf) when the world's segment capacity is at most
    ``cfg.scanner.segment_window`` (W, at least one block). Else the segments are taken in blocks of
    ``_WINDOW_BLOCK`` consecutive ones, and the window holds the W / ``_WINDOW_BLOCK`` blocks whose
    bounding boxes come nearest the scanner; ``radius`` [m] is the distance of the nearest block left
    out, so any segment left out is at least that far away (inf when only empty blocks were left out).
    The fewer blocks a disc meets, the larger that radius: the map loaders store their walls in spatial
    order (``movingai.spatial_order``). The choice is an integer selection: no gradient flows through it,
    only through the chosen segments' coordinates.
    """
    w, n = cfg.scanner.segment_window, world.segments.shape[0]
    if n <= w:
        return world.segments, world.segment_valid, jnp.asarray(jnp.inf, pose.dtype)
    segments, valid, box = _blocks(world.segments, world.segment_valid)
    box = jax.lax.stop_gradient(box)
    gx = jnp.maximum(jnp.maximum(box[:, 0] - pose[0], pose[0] - box[:, 2]), 0.0)
    gy = jnp.maximum(jnp.maximum(box[:, 1] - pose[1], pose[1] - box[:, 3]), 0.0)
    d2 = jax.lax.stop_gradient(jnp.where(box[:, 0] <= box[:, 2], gx * gx + gy * gy, jnp.inf))  # (B,)
    slots = w // _WINDOW_BLOCK  # whole blocks: W rounded down to a multiple of _WINDOW_BLOCK
    # slots < B: n > W >= slots * _WINDOW_BLOCK. Nearest first; the last is the nearest left out.
    neg, keep = jax.lax.top_k(-d2, slots + 1)
    radius = jnp.sqrt(-neg[slots])
    return segments[keep[:slots]].reshape(-1, 2, 2), valid[keep[:slots]].reshape(-1), radius


def _directions(pose: Array, cfg: SimConfig) -> tuple[Array, Array, Array]:
    """(K',) beam offsets [rad] and unit directions x, y in the world frame, the K beams padded with copies
    of the last to whole vectors of _LANES (so that no kernel of the obstacle loop ends each scan with a
    scalar loop over the remainder; callers cut the copies off). The directions rotate the fixed offsets
    by the heading: two trig calls per robot, not per beam."""
    offsets = jnp.asarray(beam_offsets(cfg, _LANES), pose.dtype)
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    oc, os_ = jnp.cos(offsets), jnp.sin(offsets)
    return offsets, c * oc - s * os_, s * oc + c * os_


def window_exact(pose: Array, world: World, cfg: SimConfig) -> Array:
    """() bool: the scan from ``pose`` is that of every segment (module docstring, 'The segment window').

    True when nothing was left out within ``max_range``, or when every beam's return in the window is no
    farther than the window's radius (the nearest segment left out).
    """
    segments, valid, radius = window(pose, world, cfg)
    _, dx, dy = _directions(pose, cfg)
    t = _nearest(pose[0], pose[1], dx, dy, segments, valid, world.circles, world.circle_valid)
    t = t[: cfg.scanner.num_beams]
    reach = jnp.minimum(t, cfg.scanner.max_range)
    return (radius >= cfg.scanner.max_range) | jnp.all(reach <= radius)


def raycast(pose: Array, world: World, cfg: SimConfig, key: Array | None = None) -> Scan:
    """Scan of one robot in one world.

    Args:
      pose: (3,) [m, m, rad] robot pose; the scanner sits at the robot's centre.
      world: one world (no batch axis).
      cfg: static configuration (beams, field of view, range, noise).
      key: PRNG key for Gaussian range noise; required when ``cfg.scanner.range_noise_std > 0``.

    Returns:
      The scan in the world frame. Beams with no return within ``max_range`` read ``max_range``.
    """
    k = cfg.scanner.num_beams
    offsets, dx, dy = _directions(pose, cfg)  # (K',): padded, cut back to K below
    ox, oy = pose[0], pose[1]
    segments, segment_valid, _ = window(pose, world, cfg)
    t = _nearest(ox, oy, dx, dy, segments, segment_valid, world.circles, world.circle_valid)
    t, dx, dy, offsets = t[:k], dx[:k], dy[:k], offsets[:k]
    hit = t < cfg.scanner.max_range
    ranges = jnp.where(hit, t, cfg.scanner.max_range)
    if cfg.scanner.range_noise_std > 0.0:
        if key is None:
            raise ValueError("range_noise_std > 0 needs a PRNG key")
        noise = cfg.scanner.range_noise_std * jax.random.normal(key, ranges.shape, ranges.dtype)
        ranges = jnp.where(hit, jnp.clip(ranges + noise, 0.0, cfg.scanner.max_range), ranges)
    return place_scan(pose, ranges, hit, cfg)


def place_scan(pose: Array, ranges: Array, hit: Array, cfg: SimConfig) -> Scan:
    """The scan of ``ranges`` (K,) and ``hit`` (K,) placed in the world frame as seen from ``pose`` (3,).

    ``raycast`` ends with it at the pose the ranges were taken from; at a pose estimate it is the scan the
    robot believes it sees (``observe``).
    """
    k = cfg.scanner.num_beams
    offsets, dx, dy = _directions(pose, cfg)
    offsets, dx, dy = offsets[:k], dx[:k], dy[:k]
    points = jnp.stack([pose[0] + ranges * dx, pose[1] + ranges * dy], axis=-1)
    return Scan(ranges=ranges, hit=hit, angles=pose[2] + offsets, points=points)
