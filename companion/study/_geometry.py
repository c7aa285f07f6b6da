"""Line-of-sight geometry against buildings (pure numpy).

Frame: local NED, horizontal coordinates ``(north_m, east_m)``; heights are metres *up* from the ground (a
building's roof at ``height_m``, the UAV at ``alt_m``), the sign flip from NED's down being made here once.

A building is a vertical prism: a footprint polygon and a roof height. Footprints are split into convex
pieces (a convex footprint is one piece; a non-convex one is ear-clipped into triangles), and a line of sight
is blocked when it passes through the *open* interior of some piece below its roof. Touching a wall, a corner
or the roof edge does not block (a grazing line is clear).

How a segment from the UAV ``U`` (height ``z_u``) to the target ``T`` (height ``z_t < z_u``) is tested against
a piece of roof height ``h``: the height along the segment, ``z(t) = z_u + t (z_t - z_u)`` for ``t`` in [0, 1],
falls monotonically, so it is below the roof exactly for ``t > t_h = (z_u - h) / (z_u - z_t)``. The segment is
blocked by the piece iff its horizontal part from ``A = U + t_h (T - U)`` to ``T`` meets the open interior of
the footprint, which for a convex piece is a Cyrus-Beck clip: for every edge with outward normal ``n`` through
vertex ``v``, ``n . (A + s (T - A) - v) < 0``; the surviving interval of ``s`` must have positive length.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = ["ConvexPieces", "convex_pieces", "point_in_polygon", "segments_blocked"]

#: A clip interval shorter than this (in the segment's own parameter) is a graze, not a crossing.
GRAZE_EPS = 1e-12


def _signed_area(poly: FloatArray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _clean(poly: FloatArray) -> FloatArray:
    """Drop a closing vertex equal to the first and consecutive duplicates; orient counter-clockwise in (n, e)."""
    p = np.asarray(poly, dtype=float)
    if len(p) > 1 and np.array_equal(p[0], p[-1]):
        p = p[:-1]
    keep = np.ones(len(p), dtype=bool)
    keep[1:] = np.any(p[1:] != p[:-1], axis=1)
    p = p[keep]
    if _signed_area(p) < 0:
        p = p[::-1]
    return p


def _is_convex(p: FloatArray) -> bool:
    d = np.roll(p, -1, axis=0) - p
    cross = d[:, 0] * np.roll(d, -1, axis=0)[:, 1] - d[:, 1] * np.roll(d, -1, axis=0)[:, 0]
    return bool(np.all(cross >= 0))


def _ear_clip(p: FloatArray) -> list[FloatArray]:
    """Triangles of a simple counter-clockwise polygon (O(n^2) ear clipping)."""
    idx = list(range(len(p)))
    tris: list[FloatArray] = []
    guard = 0
    while len(idx) > 3 and guard < 10 * len(p) ** 2:
        guard += 1
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = p[i0], p[i1], p[i2]
            if (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) <= 0:
                continue  # reflex or flat corner: not an ear
            tri = np.array([a, b, c])
            others = [p[j] for j in idx if j not in (i0, i1, i2)]
            if others and np.any(point_in_polygon(np.array(others), tri, closed=True)):
                continue
            tris.append(tri)
            del idx[k]
            break
        else:
            break  # degenerate polygon: stop with what we have
    if len(idx) == 3:
        tris.append(p[idx])
    return tris


def point_in_polygon(points_ne: FloatArray, poly_ne: FloatArray, *, closed: bool = False) -> NDArray[np.bool_]:
    """Whether each point (M, 2) lies inside the polygon (crossing rule; ``closed`` also counts the boundary
    of a convex polygon as inside, as the ear test needs)."""
    pts = np.atleast_2d(np.asarray(points_ne, dtype=float))
    poly = np.asarray(poly_ne, dtype=float)
    if closed:  # convex polygon, counter-clockwise: inside or on every edge
        d = np.roll(poly, -1, axis=0) - poly
        rel = pts[:, None, :] - poly[None, :, :]
        cross = d[None, :, 0] * rel[:, :, 1] - d[None, :, 1] * rel[:, :, 0]
        return np.asarray(np.all(cross >= 0, axis=1), dtype=np.bool_)
    x, y = pts[:, 0:1], pts[:, 1:2]
    x0, y0 = poly[:, 0][None, :], poly[:, 1][None, :]
    x1, y1 = np.roll(poly[:, 0], -1)[None, :], np.roll(poly[:, 1], -1)[None, :]
    straddle = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.asarray(np.count_nonzero(straddle & (x < x_cross), axis=1) % 2 == 1, dtype=np.bool_)


class ConvexPieces:
    """All buildings' convex pieces as padded arrays, for vectorised clipping.

    ``vertex[p, k]`` and ``normal[p, k]`` (outward, unnormalised) of edge ``k`` of piece ``p``; padding edges
    have a zero normal and never constrain. ``height_m[p]`` is the roof, ``box[p]`` = (n_lo, e_lo, n_hi, e_hi).
    """

    __slots__ = ("box", "height_m", "n_east", "n_north", "n_offset", "normal", "owner", "vertex")

    def __init__(self, pieces: list[FloatArray], heights_m: list[float], owners: list[int]) -> None:
        n_edges = max((len(p) for p in pieces), default=3)
        n = len(pieces)
        self.vertex = np.zeros((n, n_edges, 2))
        self.normal = np.zeros((n, n_edges, 2))
        self.box = np.zeros((n, 4))
        by_size: dict[int, list[int]] = {}
        for i, p in enumerate(pieces):
            by_size.setdefault(len(p), []).append(i)
        for k, idx in by_size.items():  # one vectorised pass per vertex count
            v = np.stack([pieces[i] for i in idx])
            d = np.roll(v, -1, axis=1) - v
            self.vertex[idx, :k] = v
            self.normal[idx, :k, 0] = d[:, :, 1]
            self.normal[idx, :k, 1] = -d[:, :, 0]
            self.box[idx] = np.concatenate([v.min(axis=1), v.max(axis=1)], axis=1)
        self.height_m = np.asarray(heights_m, dtype=float)
        self.owner = np.asarray(owners, dtype=int)
        # each edge's half-plane n . x <= n . v as three contiguous (P, K) tables for the clip
        self.n_north = np.ascontiguousarray(self.normal[:, :, 0])
        self.n_east = np.ascontiguousarray(self.normal[:, :, 1])
        self.n_offset = self.n_north * self.vertex[:, :, 0] + self.n_east * self.vertex[:, :, 1]

    def __len__(self) -> int:
        return len(self.height_m)


def _simple_convex(v: FloatArray) -> tuple[NDArray[np.bool_], FloatArray]:
    """For B polygons of K vertices each (B, K, 2): which are already clean (no repeated vertex, so nothing for
    :func:`_clean` to drop) and convex once oriented counter-clockwise, and those oriented so (vectorised
    :func:`_clean` + :func:`_is_convex` for the common case, a city of boxes)."""
    nxt = np.roll(v, -1, axis=1)
    area2 = np.sum(v[:, :, 0] * nxt[:, :, 1] - nxt[:, :, 0] * v[:, :, 1], axis=1)
    clean = np.all(np.any(nxt != v, axis=2), axis=1) & (area2 != 0.0)
    ccw = np.where((area2 < 0)[:, None, None], v[:, ::-1], v)
    d = np.roll(ccw, -1, axis=1) - ccw
    d1 = np.roll(d, -1, axis=1)
    cross = d[:, :, 0] * d1[:, :, 1] - d[:, :, 1] * d1[:, :, 0]
    return clean & np.all(cross >= 0, axis=1), ccw


def convex_pieces(footprints_ne: list[FloatArray], heights_m: list[float]) -> ConvexPieces:
    """Split each footprint into convex pieces (see the module header)."""
    parts_of: list[list[FloatArray]] = [[] for _ in footprints_ne]
    by_size: dict[int, list[int]] = {}
    for i, fp in enumerate(footprints_ne):
        a = np.asarray(fp, dtype=float)
        if a.ndim == 2 and a.shape[1] == 2 and len(a) >= 3:
            by_size.setdefault(len(a), []).append(i)
    done = np.zeros(len(footprints_ne), dtype=bool)
    for idx in by_size.values():  # clean convex footprints of one vertex count at once
        ok, ccw = _simple_convex(np.stack([np.asarray(footprints_ne[i], dtype=float) for i in idx]))
        for k in np.flatnonzero(ok):
            parts_of[idx[k]] = [ccw[k]]
            done[idx[k]] = True
    for i, fp in enumerate(footprints_ne):
        if not done[i]:  # anything else: one by one
            p = _clean(fp)
            parts_of[i] = [part for part in ([p] if _is_convex(p) else _ear_clip(p)) if abs(_signed_area(part)) > 0]
    pieces: list[FloatArray] = []
    heights: list[float] = []
    owners: list[int] = []
    for i, (parts, h) in enumerate(zip(parts_of, heights_m, strict=True)):
        for part in parts:
            pieces.append(part)
            heights.append(float(h))
            owners.append(i)
    return ConvexPieces(pieces, heights, owners)


#: Segments are grouped by where they end (the target), in tiles this size, for the bounding-box pre-filter.
TILE_M = 100.0


def _box_pairs(
    lo: FloatArray, hi: FloatArray, t: FloatArray, pieces: ConvexPieces, target_alt_m: float
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Pairs (segment, piece) whose boxes overlap: the low part ``lo``..``hi`` of a segment and a piece taller
    than the target. The segments are taken in groups ending in one ``TILE_M`` tile; each group is tested only
    against the pieces that overlap the union of its boxes (the low parts end at the target, so they are close
    together: a few dozen pieces instead of all)."""
    b = pieces.box
    tall = pieces.height_m > target_alt_m
    tile = np.floor(t / TILE_M)
    key = tile[:, 0] * 1e6 + tile[:, 1]
    order = np.argsort(key, kind="stable")
    starts = np.flatnonzero(np.r_[True, key[order][1:] != key[order][:-1]])
    ends = np.r_[starts[1:], len(order)]
    seg_parts: list[NDArray[np.intp]] = []
    piece_parts: list[NDArray[np.intp]] = []
    for s0, s1 in zip(starts, ends, strict=True):
        idx = order[s0:s1]
        glo, ghi = lo[idx].min(axis=0), hi[idx].max(axis=0)
        sel = np.flatnonzero((glo[0] < b[:, 2]) & (ghi[0] > b[:, 0]) & (glo[1] < b[:, 3]) & (ghi[1] > b[:, 1]) & tall)
        if sel.size == 0:
            continue
        bs = b[sel]
        lg, hg = lo[idx], hi[idx]
        cand = (
            (lg[:, None, 0] < bs[None, :, 2])
            & (hg[:, None, 0] > bs[None, :, 0])
            & (lg[:, None, 1] < bs[None, :, 3])
            & (hg[:, None, 1] > bs[None, :, 1])
        )
        k, j = np.nonzero(cand)
        seg_parts.append(idx[k])
        piece_parts.append(sel[j])
    if not seg_parts:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    return np.concatenate(seg_parts), np.concatenate(piece_parts)


def segments_blocked(
    uav_ne: FloatArray, uav_alt_m: FloatArray | float, target_ne: FloatArray, target_alt_m: float, pieces: ConvexPieces
) -> NDArray[np.bool_]:
    """Whether each UAV-target segment (M of them) passes through a building (see the module header).

    Parameters
    ----------
    uav_ne, target_ne : (M, 2) arrays
        Horizontal positions (north, east), m. Either may be a single (2,) position, broadcast.
    uav_alt_m : float or (M,) array
        UAV height above the ground, m; must be above ``target_alt_m``.
    target_alt_m : float
        Target height above the ground, m.
    """
    u = np.asarray(uav_ne, dtype=float)
    t = np.asarray(target_ne, dtype=float)
    m = max(u.shape[0] if u.ndim == 2 else 1, t.shape[0] if t.ndim == 2 else 1)
    u = np.broadcast_to(u, (m, 2))
    t = np.broadcast_to(t, (m, 2))
    zu = np.broadcast_to(np.asarray(uav_alt_m, dtype=float), (m,))
    out = np.zeros(m, dtype=bool)
    if len(pieces) == 0 or m == 0:
        return out
    # only the part of the segment below the tallest roof can be blocked: box that part for the pre-filter
    th_max = np.clip((zu - pieces.height_m.max()) / (zu - target_alt_m), 0.0, 1.0)
    low_start = u + th_max[:, None] * (t - u)
    lo = np.minimum(low_start, t)
    hi = np.maximum(low_start, t)
    si, pi = _box_pairs(lo, hi, t, pieces, target_alt_m)
    if si.size == 0:
        return out
    h = pieces.height_m[pi]
    th = np.clip((zu[si] - h) / (zu[si] - target_alt_m), 0.0, 1.0)
    us, ts = u[si], t[si]
    a_n = us[:, 0] + th * (ts[:, 0] - us[:, 0])
    a_e = us[:, 1] + th * (ts[:, 1] - us[:, 1])
    d_n, d_e = ts[:, 0] - a_n, ts[:, 1] - a_e
    lower = np.zeros(len(si))
    upper = np.ones(len(si))
    parallel_out = np.zeros(len(si), dtype=bool)
    # edge by edge (a reduction over the short edge axis is slow in numpy): for outward normal n through v,
    # n . (A + s (T - A) - v) < 0  <=>  s * den < num, with num = n . v - n . A and den = n . (T - A)
    for k in range(pieces.n_north.shape[1]):
        nn, ne = pieces.n_north[pi, k], pieces.n_east[pi, k]
        num = pieces.n_offset[pi, k] - (nn * a_n + ne * a_e)
        den = nn * d_n + ne * d_e
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = num / den
        np.maximum(lower, ratio, out=lower, where=den < 0)
        np.minimum(upper, ratio, out=upper, where=den > 0)
        parallel_out |= (den == 0) & (num <= 0) & ((nn != 0.0) | (ne != 0.0))  # a padding edge never constrains
    hit = (upper - lower > GRAZE_EPS) & ~parallel_out
    out[si[hit]] = True
    return out


def horizontal_distance_m(a_ne: FloatArray, b_ne: FloatArray) -> FloatArray:
    d = np.asarray(a_ne, dtype=float) - np.asarray(b_ne, dtype=float)
    return np.asarray(np.hypot(d[..., 0], d[..., 1]), dtype=np.float64)


def camera_sees(
    horizontal_m: FloatArray | float, height_above_m: FloatArray | float, half_angle_rad: float
) -> NDArray[np.bool_]:
    """Whether a ground point this far horizontally from the UAV is inside a nadir camera's cone."""
    return np.asarray(horizontal_m) <= np.asarray(height_above_m) * math.tan(half_angle_rad)
