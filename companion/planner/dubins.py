"""Shortest curvature-bounded (Dubins) paths, and the shortest such path to a tangent pose on a circle.

This is the analytic half of the planner. The shortest path from the start pose to *any* pose tangent to the
target circle (in the asked direction) is a lower bound on the length of every feasible transfer, because no
feasible path can turn tighter than ``turn_radius_m = max(r_min, v_min^2 / a_lat_max)`` (Manyam et al.,
"Shortest Dubins Path to a Circle", arXiv:1804.07238; Chen, arXiv:1907.09265). It also warm-starts the shooting
solve, so that transfers that must loop round are found rather than lost to a local minimum.

Frames: inputs and outputs are local NED ``(north, east)`` with headings measured from north towards east.
Internally the classic Dubins formulas run in a right-handed ``x = east, y = north`` frame, where a left (``L``)
turn is counter-clockwise as seen from above and a right (``R``) turn is clockwise.

The path to a circle is found by minimising the six-word Dubins length over the arrival point: a dense
vectorised sweep of the arrival angle, then golden-section refinement of the best local minima. Its error is far
below a millimetre, which is what a certificate needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
SegmentKind = Literal["L", "R", "S"]
TWO_PI = 2.0 * math.pi

__all__ = [
    "WORDS",
    "DubinsPath",
    "DubinsSegment",
    "DubinsToCircle",
    "clear_path_cache",
    "dubins_path",
    "least_word_lengths",
    "shortest_path_to_circle",
    "shortest_path_to_circle_per_word",
    "tangent_goals_xy",
    "word_lengths",
]

#: the zoom's grid around a minimum, in half-widths (a constant: np.linspace costs some 10 us a call)
_ZOOM_OFFSETS = np.linspace(-1.0, 1.0, 21)
_ZOOM_OFFSETS.setflags(write=False)

# The six words, as segment kinds.
WORDS: tuple[str, ...] = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")


@dataclass(frozen=True, slots=True)
class DubinsSegment:
    """One segment: ``L`` (left, ccw from above), ``R`` (right, cw) or ``S`` (straight); length in metres."""

    kind: SegmentKind
    length_m: float


@dataclass(frozen=True, slots=True)
class DubinsPath:
    """A curvature-bounded path from a start pose (local NED, heading from north towards east)."""

    start_ne: tuple[float, float]
    start_heading_rad: float
    turn_radius_m: float  #: the radius of every arc, or of the left (ccw) ones where ``right_radius_m`` is set
    segments: tuple[DubinsSegment, ...]
    #: the right (cw) arcs' radius where it differs (:mod:`companion.planner._warm_side`); None: ``turn_radius_m``
    right_radius_m: float | None = None

    def radius_of(self, kind: SegmentKind) -> float:
        """The radius of an arc of ``kind``, m."""
        return self.right_radius_m if kind == "R" and self.right_radius_m is not None else self.turn_radius_m

    @property
    def length_m(self) -> float:
        return float(sum(s.length_m for s in self.segments))

    @property
    def word(self) -> str:
        return "".join(s.kind for s in self.segments)

    def sample(self, s_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Pose at arclengths ``s_m`` (clipped to ``[0, length]``).

        Returns
        -------
        pos_ne : (k, 2) array, m (local NED)
        heading_rad : (k,) array, from north towards east
        curvature_per_m : (k,) array, positive = right turn (cw seen from above)
        """
        s = np.clip(np.atleast_1d(np.asarray(s_m, dtype=float)), 0.0, self.length_m)
        x = np.empty_like(s)
        y = np.empty_like(s)
        th = np.empty_like(s)
        kappa = np.zeros_like(s)
        # start in x=east, y=north, heading theta from +x towards +y
        x0, y0 = self.start_ne[1], self.start_ne[0]
        th0 = math.pi / 2.0 - self.start_heading_rad
        s0 = 0.0
        assigned = np.zeros(s.shape, dtype=bool)
        for i, seg in enumerate(self.segments):
            last = i == len(self.segments) - 1
            mask = ~assigned & ((s <= s0 + seg.length_m) | last)
            ds = s[mask] - s0
            r = self.radius_of(seg.kind)
            if seg.kind == "S":
                x[mask] = x0 + ds * math.cos(th0)
                y[mask] = y0 + ds * math.sin(th0)
                th[mask] = th0
            elif seg.kind == "L":
                x[mask] = x0 + r * (np.sin(th0 + ds / r) - math.sin(th0))
                y[mask] = y0 - r * (np.cos(th0 + ds / r) - math.cos(th0))
                th[mask] = th0 + ds / r
                kappa[mask] = -1.0 / r
            else:
                x[mask] = x0 - r * (np.sin(th0 - ds / r) - math.sin(th0))
                y[mask] = y0 + r * (np.cos(th0 - ds / r) - math.cos(th0))
                th[mask] = th0 - ds / r
                kappa[mask] = 1.0 / r
            assigned |= mask
            x0, y0, th0 = _advance(x0, y0, th0, seg, r)
            s0 += seg.length_m
        pos_ne = np.stack([y, x], axis=-1)
        heading = np.mod(math.pi / 2.0 - th, TWO_PI)
        return pos_ne, heading, kappa

    def end_pose(self) -> tuple[FloatArray, float]:
        pos, heading, _ = self.sample([self.length_m])
        return pos[0], float(heading[0])


def _advance(x0: float, y0: float, th0: float, seg: DubinsSegment, r: float) -> tuple[float, float, float]:
    d = seg.length_m
    if seg.kind == "S":
        return x0 + d * math.cos(th0), y0 + d * math.sin(th0), th0
    if seg.kind == "L":
        return (
            x0 + r * (math.sin(th0 + d / r) - math.sin(th0)),
            y0 - r * (math.cos(th0 + d / r) - math.cos(th0)),
            th0 + d / r,
        )
    return (
        x0 - r * (math.sin(th0 - d / r) - math.sin(th0)),
        y0 + r * (math.cos(th0 - d / r) - math.cos(th0)),
        th0 - d / r,
    )


def _mod2pi(a: FloatArray) -> FloatArray:
    return np.mod(a, TWO_PI)


#: The six words' existence masks and normalised segment lengths, each ``(6, k)`` in :data:`WORDS` order.
_WordSegments = tuple[NDArray[np.bool_], FloatArray, FloatArray, FloatArray]


def _word_segments(alpha: FloatArray, beta: FloatArray, d: FloatArray) -> _WordSegments:
    """``(exists, first, middle, last)``: each word's existence mask and its segment lengths (valid where it
    exists), arrays ``(6, k)``. A word that exists for no goal is not computed (a far goal has no ``CCC`` word).

    Classic formulas in the frame where the goal lies on the +x axis at distance ``d`` (in turn radii),
    start heading ``alpha``, goal heading ``beta``. A subexpression that several words share is computed once,
    but only where it is literally the same expression in the same order (floating point is not associative:
    ``2 + d^2 - 2 cos(a - b) + 2 d (sa - sb)`` is summed left to right as written), so every length is
    bit-identical to the formula spelled out per word. The arcs' angles are reduced to ``[0, 2 pi)`` for all six
    words in one call (np.mod is elementwise: the same bits as word by word), which is most of the saving where a
    call has only tens of goals.
    """
    shape = (6, *np.shape(d))
    exists = np.empty(shape, dtype=bool)
    first, middle, last = np.zeros((3, *shape))  # the arcs before np.mod, one allocation
    sa, ca, sb, cb = np.sin(alpha), np.cos(alpha), np.sin(beta), np.cos(beta)
    a_minus_b = alpha - beta
    cab = np.cos(a_minus_b)
    dd, two_d, two_cab = d * d, 2.0 * d, 2.0 * cab
    two_d_sa_sb = two_d * (sa - sb)  # 2 d (sa - sb)
    two_d_sb_sa = two_d * (sb - sa)
    x_plus = d + sa - sb  # (d + sa) - sb
    x_minus = d - sa + sb  # (d - sa) + sb
    ca_cb = ca - cb
    # The segments are written into their rows with out= (no temporary and copy per row): each numpy call has a
    # fixed cost of about a microsecond, most of the time on the 84 goals of a zoom round. ``t - a`` stands for
    # the formula's ``-a + t``: the same bits in IEEE arithmetic (x - y is x + (-y), and addition commutes).
    with np.errstate(invalid="ignore"):
        # LSL and RSR: 2 + d^2 - 2 cab + 2 d (sa - sb), and the same with sb - sa
        lsl_rsr = 2.0 + dd - two_cab
        p2 = lsl_rsr + two_d_sa_sb
        tmp = np.arctan2(cb - ca, x_plus)
        np.greater_equal(p2, 0, out=exists[0])
        np.subtract(tmp, alpha, out=first[0])  # -alpha + tmp
        np.sqrt(np.maximum(p2, 0.0), out=middle[0])
        np.subtract(beta, tmp, out=last[0])
        p2 = lsl_rsr + two_d_sb_sa
        atan_rsr = np.arctan2(ca_cb, x_minus)  # RLR's too
        np.greater_equal(p2, 0, out=exists[1])
        np.subtract(alpha, atan_rsr, out=first[1])
        np.sqrt(np.maximum(p2, 0.0), out=middle[1])
        np.subtract(atan_rsr, beta, out=last[1])  # -beta + atan_rsr
        # LSR and RSL: d^2 - 2 + 2 cab +/- 2 d (sa + sb) (-2 + d^2 = d^2 - 2: addition commutes exactly)
        lsr_rsl = dd - 2.0 + two_cab
        two_d_sum = two_d * (sa + sb)
        p2 = lsr_rsl + two_d_sum
        np.greater_equal(p2, 0, out=exists[2])
        if exists[2].any():
            p = np.sqrt(np.maximum(p2, 0.0), out=middle[2])
            tmp = np.arctan2(-ca - cb, d + sa + sb) - np.arctan2(-2.0, p)
            np.subtract(tmp, alpha, out=first[2])  # -alpha + tmp
            np.subtract(tmp, _mod2pi(beta), out=last[2])  # -mod(beta) + tmp
        p2 = lsr_rsl - two_d_sum
        np.greater_equal(p2, 0, out=exists[3])
        if exists[3].any():
            p = np.sqrt(np.maximum(p2, 0.0), out=middle[3])
            tmp = np.arctan2(ca + cb, d - sa - sb) - np.arctan2(2.0, p)
            np.subtract(alpha, tmp, out=first[3])
            np.subtract(beta, tmp, out=last[3])
        # RLR and LRL: (6 - d^2 + 2 cab +/- 2 d (sa - sb)) / 8; none where the goal is too far for a middle circle.
        # Both words in one (2, k) array from here on (elementwise: the same bits as one word at a time).
        ccc = 6.0 - dd + two_cab
        c_ccc = np.empty((2, *np.shape(d)))
        np.add(ccc, two_d_sa_sb, out=c_ccc[0])  # RLR
        np.add(ccc, two_d_sb_sa, out=c_ccc[1])  # LRL
        np.divide(c_ccc, 8.0, out=c_ccc)
        np.less_equal(np.abs(c_ccc), 1.0, out=exists[4:])
        ccc_any = bool(exists[4:].any())
        if ccc_any:
            # the middle arcs first: the first arcs need them (clip as maximum then minimum: np.clip's own
            # arithmetic, without its Python wrapper)
            np.subtract(TWO_PI, np.arccos(np.minimum(np.maximum(c_ccc, -1.0), 1.0)), out=middle[4:])
            np.mod(middle[4:], TWO_PI, out=middle[4:])
            first[4] = alpha - atan_rsr + middle[4] / 2.0
            first[5] = -alpha - np.arctan2(ca_cb, x_plus) + middle[5] / 2.0
        np.mod(first, TWO_PI, out=first)
        if ccc_any:  # the last arcs need the first ones
            last[4] = a_minus_b - first[4] + middle[4]
            last[5] = beta - alpha - first[5] + middle[5]
        np.mod(last, TWO_PI, out=last)
    return exists, first, middle, last


def _word_lengths(alpha: FloatArray, beta: FloatArray, d: FloatArray) -> FloatArray:
    """Normalised segment lengths ``(6, 3, k)`` of the six words (NaN where a word does not exist)."""
    exists, *segments = _word_segments(alpha, beta, d)
    out = np.full((6, 3, *np.shape(d)), np.nan)
    for i, seg in enumerate(segments):
        np.copyto(out[:, i], seg, where=exists)
    return out


def _word_totals(alpha: FloatArray, beta: FloatArray, d: FloatArray, missing: float = math.nan) -> FloatArray:
    """Normalised length ``(6, k)`` of each word (``missing`` where it does not exist): the sum over the
    segments of :func:`_word_lengths`, in the same order (``(first + middle) + last``, as numpy reduces a
    length-3 axis), without building the segments' array."""
    exists, first, middle, last = _word_segments(alpha, beta, d)
    total = first + middle
    total += last
    return np.where(exists, total, missing)


def least_word_lengths(alpha: FloatArray, beta: FloatArray, d: FloatArray) -> FloatArray:
    """Normalised length ``(k,)`` of the shortest of the six words (inf where none exists): the minimum over
    the words of :func:`_word_totals` (a minimum is exact, so its order does not matter)."""
    return np.asarray(_word_totals(alpha, beta, d, math.inf).min(axis=0), dtype=np.float64)


#: Public name of the six-word length kernel (vectorised; used by the receding-horizon cost-to-go table).
word_lengths = _word_lengths


def _normalise(
    start_xy: FloatArray, th0: float, goal_xy: FloatArray, th1: FloatArray, r: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    dx = goal_xy[..., 0] - start_xy[0]
    dy = goal_xy[..., 1] - start_xy[1]
    d = np.hypot(dx, dy) / r
    phi = np.arctan2(dy, dx)
    return _mod2pi(th0 - phi), _mod2pi(th1 - phi), d


def _lengths_to_goals(
    start_xy: FloatArray, th0: float, goal_xy: FloatArray, th1: FloatArray, r: float, missing: float = math.nan
) -> FloatArray:
    """Length (m) of every word to every goal: array ``(6, k)``, ``missing`` where a word does not exist."""
    alpha, beta, d = _normalise(start_xy, th0, goal_xy, th1, r)
    return np.asarray(r * _word_totals(alpha, beta, d, missing), dtype=np.float64)


def dubins_path(
    start_ne: ArrayLike, start_heading_rad: float, goal_ne: ArrayLike, goal_heading_rad: float, turn_radius_m: float
) -> DubinsPath:
    """The shortest of the six Dubins words between two poses (local NED, headings from north towards east)."""
    s = np.asarray(start_ne, dtype=float)
    g = np.asarray(goal_ne, dtype=float)
    start_xy = np.array([s[1], s[0]])
    goal_xy = np.array([[g[1], g[0]]])
    th0 = math.pi / 2.0 - start_heading_rad
    th1 = np.array([math.pi / 2.0 - goal_heading_rad])
    return _best_path(start_ne, start_heading_rad, start_xy, th0, goal_xy, th1, turn_radius_m)[0]


def _best_path(
    start_ne: ArrayLike,
    start_heading_rad: float,
    start_xy: FloatArray,
    th0: float,
    goal_xy: FloatArray,
    th1: FloatArray,
    r: float,
) -> tuple[DubinsPath, float]:
    alpha, beta, d = _normalise(start_xy, th0, goal_xy, th1, r)
    segs = _word_lengths(alpha, beta, d)[:, :, 0]  # (6, 3)
    total = segs.sum(axis=1)
    total = np.where(np.isnan(total), np.inf, total)
    w = int(np.argmin(total))
    return _word_path(start_ne, start_heading_rad, r, w, segs[w]), float(r * total[w])


def _word_path(start_ne: ArrayLike, start_heading_rad: float, r: float, word: int, segs: FloatArray) -> DubinsPath:
    """The path of ``WORDS[word]`` with normalised segment lengths ``segs`` (3,) (in turn radii)."""
    s = np.asarray(start_ne, dtype=float)
    kinds = WORDS[word]
    segments = tuple(DubinsSegment(kinds[i], float(r * segs[i])) for i in range(3))  # type: ignore[arg-type]
    return DubinsPath((float(s[0]), float(s[1])), float(start_heading_rad), float(r), segments)


def _bearing_ned(phi: float) -> float:
    """An arrival angle in the internal x = east, y = north frame as a bearing from north towards east, rad."""
    return float(np.mod(math.pi / 2.0 - phi, TWO_PI))


@dataclass(frozen=True, slots=True)
class DubinsToCircle:
    """The shortest curvature-bounded path to a tangent pose on a circle."""

    path: DubinsPath
    arrival_direction: Literal["cw", "ccw"]
    arrival_angle_rad: float  # bearing of the arrival point from the circle centre, from north towards east

    @property
    def length_m(self) -> float:
        return self.path.length_m


def tangent_goals_xy(
    centre_xy: FloatArray, radius_m: float, phi: FloatArray, direction: str
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The poses tangent to the circle at arrival angles ``phi`` (internal x = east, y = north frame, ccw angles
    from +x): their x and y, m, and the heading, rad, of an orbit flown ``direction`` (``cw``/``ccw`` as seen from
    above; ccw from above is counter-clockwise in this frame)."""
    gx = centre_xy[0] + radius_m * np.cos(phi)
    gy = centre_xy[1] + radius_m * np.sin(phi)
    return gx, gy, phi + (math.pi / 2.0 if direction == "ccw" else -math.pi / 2.0)


def _circle_goals(
    centre_xy: FloatArray, radius_m: float, phi: FloatArray, direction: str
) -> tuple[FloatArray, FloatArray]:
    gx, gy, th1 = tangent_goals_xy(centre_xy, radius_m, phi, direction)
    return np.stack([gx, gy], axis=-1), th1


def _to_xy(
    start_ne: ArrayLike, heading_rad: float, centre_ne: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """The start (NED), and the start, circle centre and heading in the internal x = east, y = north frame."""
    s = np.asarray(start_ne, dtype=float)
    c = np.asarray(centre_ne, dtype=float)
    return s, np.array([s[1], s[0]]), np.array([c[1], c[0]]), math.pi / 2.0 - heading_rad


def _directions(direction: str) -> tuple[str, ...]:
    return ("cw", "ccw") if direction == "either" else (direction,)


def shortest_path_to_circle(
    start_ne: ArrayLike,
    heading_rad: float,
    centre_ne: ArrayLike,
    radius_m: float,
    direction: Literal["cw", "ccw", "either"],
    turn_radius_m: float,
    *,
    n_sweep: int = 720,
) -> DubinsToCircle:
    """Shortest curvature-bounded path from a pose to any pose tangent to a circle in ``direction``.

    Parameters
    ----------
    start_ne : (2,) local NED position, m
    heading_rad : start heading, rad from north towards east
    centre_ne : (2,) circle centre, local NED, m
    radius_m : circle radius, m
    direction : ``"cw"``, ``"ccw"`` (as seen from above) or ``"either"``
    turn_radius_m : minimum turn radius of the path, m

    The answer is a pure function of its arguments and immutable, so the last few are kept
    (:func:`_shortest_path_to_circle`): one plan asks for the same path for its lower bound, its warm start and
    its refinement, at 2-4 ms each.
    """
    s = np.asarray(start_ne, dtype=float)
    c = np.asarray(centre_ne, dtype=float)
    return _shortest_path_to_circle(
        (float(s[0]), float(s[1])),
        float(heading_rad),
        (float(c[0]), float(c[1])),
        float(radius_m),
        direction,
        float(turn_radius_m),
        int(n_sweep),
    )


def clear_path_cache() -> None:
    """Forget the paths :func:`shortest_path_to_circle` keeps (``companion bench`` times every plan cold)."""
    _shortest_path_to_circle.cache_clear()


@lru_cache(maxsize=64)
def _shortest_path_to_circle(
    start_ne: tuple[float, float],
    heading_rad: float,
    centre_ne: tuple[float, float],
    radius_m: float,
    direction: Literal["cw", "ccw", "either"],
    turn_radius_m: float,
    n_sweep: int,
) -> DubinsToCircle:
    """:func:`shortest_path_to_circle`, memoised on its (hashable) arguments."""
    s, start_xy, centre_xy, th0 = _to_xy(start_ne, heading_rad, centre_ne)
    r, directions, phi = float(turn_radius_m), _directions(direction), np.linspace(0.0, TWO_PI, n_sweep, endpoint=False)
    best: tuple[float, str, float] | None = None
    for dirn in directions:

        def length(ph: FloatArray, dirn: str = dirn) -> FloatArray:
            # _normalise spelled out on the goals' x and y apart (no (k, 2) array to stack and take apart again
            # each zoom round): the same operations on each element
            gx, gy, th1 = tangent_goals_xy(centre_xy, radius_m, ph, dirn)
            dx, dy = gx - start_xy[0], gy - start_xy[1]
            ang = np.arctan2(dy, dx)
            alpha, beta = _mod2pi(th0 - ang), _mod2pi(th1 - ang)
            # r times the least is the least of r times each: rounding is monotone, so the same bits
            return np.asarray(r * least_word_lengths(alpha, beta, np.hypot(dx, dy) / r), dtype=np.float64)

        values = length(phi)
        # local minima of the periodic sweep; refine the best few together by repeated zooming
        prev = np.roll(values, 1)
        nxt = np.roll(values, -1)
        minima = np.flatnonzero((values <= prev) & (values <= nxt))
        centres = phi[minima[np.argsort(values[minima])][:4]]
        half = TWO_PI / n_sweep
        offsets = _ZOOM_OFFSETS
        for _ in range(9):
            grid = centres[:, None] + half * offsets[None, :]
            vals = length(grid.ravel()).reshape(grid.shape)
            j = np.argmin(vals, axis=1)
            centres = grid[np.arange(len(centres)), j]
            half *= 0.2
        final = length(centres)
        k = int(np.argmin(final))
        if best is None or final[k] < best[0]:
            best = (float(final[k]), dirn, float(centres[k]))
    assert best is not None
    _val, dirn, ph = best
    goal, th1 = _circle_goals(centre_xy, radius_m, np.array([ph]), dirn)
    path, _ = _best_path((float(s[0]), float(s[1])), heading_rad, start_xy, th0, goal, th1, r)
    return DubinsToCircle(path=path, arrival_direction=dirn, arrival_angle_rad=_bearing_ned(ph))  # type: ignore[arg-type]


def shortest_path_to_circle_per_word(
    start_ne: ArrayLike,
    heading_rad: float,
    centre_ne: ArrayLike,
    radius_m: float,
    direction: Literal["cw", "ccw", "either"],
    turn_radius_m: float,
    *,
    n_sweep: int = 720,
) -> list[DubinsToCircle]:
    """For every Dubins word and arrival direction, that word's shortest path to the circle; shortest first.

    The overall shortest (:func:`shortest_path_to_circle`) is the first. The others are the warm starts of other
    shapes of transfer: when the vehicle cannot fly the shortest word's first turn (it starts too fast to turn
    at the v_min radius), a word that is a little longer on paper can be the shortest flyable one.
    """
    s, start_xy, centre_xy, th0 = _to_xy(start_ne, heading_rad, centre_ne)
    r, directions, phi = float(turn_radius_m), _directions(direction), np.linspace(0.0, TWO_PI, n_sweep, endpoint=False)
    out: list[DubinsToCircle] = []
    for dirn in directions:

        def lengths(ph: FloatArray, dirn: str = dirn) -> FloatArray:  # (6, k), inf where a word does not exist
            goal, th1 = _circle_goals(centre_xy, radius_m, ph, dirn)
            return _lengths_to_goals(start_xy, th0, goal, th1, r, math.inf)

        values = lengths(phi)
        exists = np.isfinite(values).any(axis=1)
        centres = phi[np.argmin(values, axis=1)]
        half = TWO_PI / n_sweep
        offsets = _ZOOM_OFFSETS
        rows = np.arange(6)
        for _ in range(9):
            grid = centres[:, None] + half * offsets[None, :]  # (6, 21): each word zooms on its own minimum
            vals = lengths(grid.ravel()).reshape(6, 6, -1)[rows, rows]
            centres = grid[rows, np.argmin(vals, axis=1)]
            half *= 0.2
        for w in np.flatnonzero(exists):
            goal, th1 = _circle_goals(centre_xy, radius_m, centres[w : w + 1], dirn)
            alpha, beta, d = _normalise(start_xy, th0, goal, th1, r)
            segs = _word_lengths(alpha, beta, d)[w, :, 0]
            if not np.all(np.isfinite(segs)):
                continue
            path = _word_path(s, heading_rad, r, int(w), segs)
            out.append(
                DubinsToCircle(
                    path=path,
                    arrival_direction=dirn,  # type: ignore[arg-type]
                    arrival_angle_rad=_bearing_ned(float(centres[w])),
                )
            )
    return sorted(out, key=lambda p: p.length_m)
