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

    __slots__ = ("box", "height_m", "normal", "owner", "vertex")

    def __init__(self, pieces: list[FloatArray], heights_m: list[float], owners: list[int]) -> None:
        n_edges = max((len(p) for p in pieces), default=3)
        n = len(pieces)
        self.vertex = np.zeros((n, n_edges, 2))
        self.normal = np.zeros((n, n_edges, 2))
        self.box = np.zeros((n, 4))
        for i, p in enumerate(pieces):
            d = np.roll(p, -1, axis=0) - p
            self.vertex[i, : len(p)] = p
            self.normal[i, : len(p), 0] = d[:, 1]
            self.normal[i, : len(p), 1] = -d[:, 0]
            self.box[i] = (p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max())
        self.height_m = np.asarray(heights_m, dtype=float)
        self.owner = np.asarray(owners, dtype=int)

    def __len__(self) -> int:
        return len(self.height_m)


def convex_pieces(footprints_ne: list[FloatArray], heights_m: list[float]) -> ConvexPieces:
    """Split each footprint into convex pieces (see the module header)."""
    pieces: list[FloatArray] = []
    heights: list[float] = []
    owners: list[int] = []
    for i, (fp, h) in enumerate(zip(footprints_ne, heights_m, strict=True)):
        p = _clean(fp)
        parts = [p] if _is_convex(p) else _ear_clip(p)
        for part in parts:
            if abs(_signed_area(part)) > 0:
                pieces.append(part)
                heights.append(float(h))
                owners.append(i)
    return ConvexPieces(pieces, heights, owners)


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
    b = pieces.box
    cand = (
        (lo[:, None, 0] < b[None, :, 2])
        & (hi[:, None, 0] > b[None, :, 0])
        & (lo[:, None, 1] < b[None, :, 3])
        & (hi[:, None, 1] > b[None, :, 1])
        & (pieces.height_m[None, :] > target_alt_m)
    )
    si, pi = np.nonzero(cand)
    if si.size == 0:
        return out
    h = pieces.height_m[pi]
    th = np.clip((zu[si] - h) / (zu[si] - target_alt_m), 0.0, 1.0)
    a = u[si] + th[:, None] * (t[si] - u[si])
    d = t[si] - a
    nrm = pieces.normal[pi]
    num = np.einsum("kej,kej->ke", nrm, pieces.vertex[pi] - a[:, None, :])
    den = np.einsum("kej,kj->ke", nrm, d)
    pad = np.all(nrm == 0.0, axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = num / den
    lower = np.max(np.where(den < 0, ratio, 0.0), axis=1, initial=0.0)
    upper = np.min(np.where(den > 0, ratio, 1.0), axis=1, initial=1.0)
    parallel_out = np.any((den == 0) & (num <= 0) & ~pad, axis=1)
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
