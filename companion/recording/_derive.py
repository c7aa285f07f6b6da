"""Pure helpers the recorder uses to derive its metrics (no rerun, no I/O, no clock).

Frame: local NED. Horizontal quantities use ``(north, east)``; the body frame is FRD about the horizontal velocity
(x along it, y to its right seen from above), as in :mod:`companion.dynamics`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from companion.dynamics import body_from_ned, curvature_per_m

#: Below this horizontal speed the body frame and the curvature are undefined (reported as NaN).
MIN_SPEED_FOR_BODY_MPS = 0.5

Vec3 = tuple[float, float, float]


def vec3(value: Sequence[float], *, name: str) -> Vec3:
    """``value`` as a tuple of three floats (raises ``ValueError`` naming ``name`` otherwise)."""
    if len(value) != 3:
        raise ValueError(f"{name}: expected 3 components (north, east, down), got {len(value)}")
    return (float(value[0]), float(value[1]), float(value[2]))


def horizontal_speed_mps(velocity_ned_mps: Vec3) -> float:
    return math.hypot(velocity_ned_mps[0], velocity_ned_mps[1])


def body_accel_mps2(velocity_ned_mps: Vec3, accel_ned_mps2: Vec3) -> tuple[float, float]:
    """Horizontal acceleration in the body frame ``(along, right)``, m/s^2; NaN when the speed is near 0."""
    if horizontal_speed_mps(velocity_ned_mps) < MIN_SPEED_FOR_BODY_MPS:
        return (math.nan, math.nan)
    along, right = body_from_ned(velocity_ned_mps[:2], accel_ned_mps2[:2])
    return (float(along), float(right))


def signed_curvature_per_m(velocity_ned_mps: Vec3, accel_ned_mps2: Vec3) -> float:
    """Signed horizontal curvature, 1/m (positive turns right = cw from above); NaN when the speed is near 0."""
    if horizontal_speed_mps(velocity_ned_mps) < MIN_SPEED_FOR_BODY_MPS:
        return math.nan
    return float(curvature_per_m(velocity_ned_mps[:2], accel_ned_mps2[:2]))


def finite_difference_accel_mps2(v_prev: Vec3, v_now: Vec3, dt_s: float) -> Vec3 | None:
    """Acceleration between two velocity samples ``dt_s`` apart (NED), or ``None`` if ``dt_s`` is too small."""
    if not dt_s > 1e-3:
        return None
    return ((v_now[0] - v_prev[0]) / dt_s, (v_now[1] - v_prev[1]) / dt_s, (v_now[2] - v_prev[2]) / dt_s)


def circle_distance_m(position_ned_m: Vec3, centre_ne_m: tuple[float, float], radius_m: float) -> float:
    """Signed horizontal distance to a circle, m: > 0 outside, < 0 inside."""
    return math.hypot(position_ned_m[0] - centre_ne_m[0], position_ned_m[1] - centre_ne_m[1]) - radius_m


def extrapolate_m(position_ned_m: Vec3, velocity_ned_mps: Vec3, dt_s: float) -> Vec3:
    """Position ``dt_s`` later at constant velocity (NED)."""
    return (
        position_ned_m[0] + velocity_ned_mps[0] * dt_s,
        position_ned_m[1] + velocity_ned_mps[1] * dt_s,
        position_ned_m[2] + velocity_ned_mps[2] * dt_s,
    )


def horizontal_error_m(a_ned_m: Vec3, b_ned_m: Vec3) -> float:
    return math.hypot(a_ned_m[0] - b_ned_m[0], a_ned_m[1] - b_ned_m[1])


def circle_points_ned_m(
    centre_ne_m: tuple[float, float], radius_m: float, down_m: float, *, n: int = 181
) -> np.ndarray:
    """A closed polyline of ``n`` points on a horizontal circle at ``down_m`` (NED), shape ``(n, 3)``."""
    theta = np.linspace(0.0, 2.0 * math.pi, n)
    return np.stack(
        [centre_ne_m[0] + radius_m * np.cos(theta), centre_ne_m[1] + radius_m * np.sin(theta), np.full(n, down_m)],
        axis=-1,
    )


class PathDecimator:
    """Keeps a flown path short enough to re-log whole: a point is kept when it is ``spacing_m`` from the last
    kept one; when more than ``max_points`` are kept, the spacing doubles and the path is thinned.

    Not pure in the functional sense (it accumulates), but free of I/O and clocks.
    """

    __slots__ = ("_points", "max_points", "spacing_m")

    def __init__(self, *, spacing_m: float = 1.0, max_points: int = 4000) -> None:
        self.spacing_m = spacing_m
        self.max_points = max_points
        self._points: list[Vec3] = []

    def add(self, p: Vec3) -> None:
        if self._points:
            q = self._points[-1]
            if math.dist(p, q) < self.spacing_m:
                return
        self._points.append(p)
        if len(self._points) > self.max_points:
            self.spacing_m *= 2.0
            self._points = self._points[::2]

    def points(self, last: Vec3 | None = None) -> list[Vec3]:
        """The kept points, plus ``last`` (the newest sample) so the strip reaches the vehicle."""
        return (
            [*self._points, last]
            if last is not None and (not self._points or last != self._points[-1])
            else list(self._points)
        )
