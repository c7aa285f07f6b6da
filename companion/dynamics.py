"""Point-mass dynamics and vehicle limits, shared by the planner and the simulator.

Frame: local NED, horizontal plane only; a 2-vector is ``(north, east)``. Body frame is FRD: body x along the
velocity, body y to its right (seen from above). A positive signed curvature turns right, which is clockwise
(``cw``) as seen from above.

Everything here is pure: numpy in, numpy out, no I/O and no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from companion.errors import ConfigError

FloatArray = NDArray[np.float64]

#: Below this speed a vehicle that can hover (``v_min_mps == 0``) has no heading: its acceleration is limited in
#: norm (:attr:`VehicleLimits.hover_accel_mps2`) instead of by the body box and the turn radius, m/s.
HOVER_SPEED_MPS = 0.5

__all__ = [
    "DEFAULT_THESIS_LIMITS",
    "HOVER_SPEED_MPS",
    "VehicleLimits",
    "body_from_ned",
    "cross2",
    "curvature_per_m",
    "ned_from_body",
    "saturate_accel",
    "zoh_propagate",
    "zoh_step",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleLimits:
    """Speed, body-frame acceleration and turn-radius limits of a point-mass vehicle.

    Parameters
    ----------
    v_min_mps, v_max_mps : float
        Bounds on horizontal speed, m/s. ``v_min_mps`` is 0 for a vehicle that can hover.
    accel_body_x_mps2, accel_body_y_mps2 : tuple of float
        ``(lo, hi)`` box on the acceleration along the velocity (x) and to its right (y), m/s^2. Must contain 0.
    r_min_m : float
        Minimum turn radius, m (curvature ``|v x a| / |v|^3 <= 1 / r_min_m``); 0 for none.
    """

    v_min_mps: float
    v_max_mps: float
    accel_body_x_mps2: tuple[float, float]
    accel_body_y_mps2: tuple[float, float]
    r_min_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "accel_body_x_mps2", tuple(float(x) for x in self.accel_body_x_mps2))
        object.__setattr__(self, "accel_body_y_mps2", tuple(float(x) for x in self.accel_body_y_mps2))
        self.check(prefix="limits")

    def check(self, *, prefix: str = "limits", allow_hover: bool = True) -> None:
        """Raise :class:`ConfigError` naming the first field that is out of range."""
        for name in ("v_min_mps", "v_max_mps", "r_min_m"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ConfigError(f"{prefix}.{name}", f"must be a finite number, got {value!r}")
        for name in ("accel_body_x_mps2", "accel_body_y_mps2"):
            box = getattr(self, name)
            if len(box) != 2 or not all(math.isfinite(x) for x in box):
                raise ConfigError(f"{prefix}.{name}", f"must be two finite numbers [lo, hi], got {box!r}")
            lo, hi = box
            if not lo < 0.0 < hi:
                raise ConfigError(f"{prefix}.{name}", f"box [{lo}, {hi}] must contain 0 strictly (lo < 0 < hi)")
        if allow_hover:
            if self.v_min_mps < 0.0:
                raise ConfigError(f"{prefix}.v_min_mps", f"must be >= 0, got {self.v_min_mps}")
        elif self.v_min_mps <= 0.0:
            raise ConfigError(f"{prefix}.v_min_mps", f"must be > 0, got {self.v_min_mps}")
        if self.v_max_mps <= self.v_min_mps:
            raise ConfigError(f"{prefix}.v_max_mps", f"must be > v_min_mps ({self.v_min_mps}), got {self.v_max_mps}")
        if self.r_min_m < 0.0:
            raise ConfigError(f"{prefix}.r_min_m", f"must be >= 0, got {self.r_min_m}")

    @property
    def can_hover(self) -> bool:
        """True for a vehicle with no minimum speed (``v_min_mps == 0``): it can stop, hover and turn on the spot
        (unless ``r_min_m`` is configured, which then limits its curvature whenever it moves)."""
        return self.v_min_mps == 0.0

    @property
    def hover_accel_mps2(self) -> float:
        """Largest acceleration available in every direction, m/s^2: the smallest half-width of the two boxes.

        Below :data:`HOVER_SPEED_MPS` the heading is undefined, so this norm bound replaces the body box."""
        return min(-self.accel_body_x_mps2[0], self.accel_body_x_mps2[1], self.accel_lat_max_mps2)

    @property
    def accel_lat_max_mps2(self) -> float:
        """Largest lateral acceleration available in either direction, m/s^2."""
        return min(-self.accel_body_y_mps2[0], self.accel_body_y_mps2[1])

    @property
    def turn_radius_m(self) -> float:
        """Tightest turn radius the vehicle can fly in both directions, m: ``max(r_min, v_min^2 / a_lat_max)``."""
        return max(self.r_min_m, self.v_min_mps**2 / self.accel_lat_max_mps2)

    @property
    def bound_turn_radius_m(self) -> float:
        """Tightest turn radius in the easier direction, m: ``max(r_min, v_min^2 / max|a_y|)``.

        No feasible path turns tighter than this either way, so it is the radius of the analytic lower bound.
        """
        a = max(-self.accel_body_y_mps2[0], self.accel_body_y_mps2[1])
        return max(self.r_min_m, self.v_min_mps**2 / a)

    def turn_radius_for_m(self, direction: str) -> float:
        """Tightest turn radius clockwise (right turns, body +y) or counter-clockwise (body -y), m."""
        a = self.accel_body_y_mps2[1] if direction == "cw" else -self.accel_body_y_mps2[0]
        return max(self.r_min_m, self.v_min_mps**2 / a)

    def max_turn_speed_mps(self, radius_m: float) -> float:
        """Fastest speed at which a turn of ``radius_m`` respects the lateral box, m/s (capped at v_max)."""
        return min(self.v_max_mps, math.sqrt(self.accel_lat_max_mps2 * radius_m))

    def to_dict(self) -> dict[str, object]:
        return {
            "v_min_mps": self.v_min_mps,
            "v_max_mps": self.v_max_mps,
            "accel_body_x_mps2": list(self.accel_body_x_mps2),
            "accel_body_y_mps2": list(self.accel_body_y_mps2),
            "r_min_m": self.r_min_m,
        }


#: The thesis' vehicle (Section 3.4.3.3 and 5.2).
DEFAULT_THESIS_LIMITS = VehicleLimits(
    v_min_mps=20.0,
    v_max_mps=30.0,
    accel_body_x_mps2=(-3.0, 3.0),
    accel_body_y_mps2=(-3.0, 3.0),
    r_min_m=500.0,
)


def cross2(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """z-component (down) of ``a x b`` for NED 2-vectors: ``a_n b_e - a_e b_n``. Positive = b is right of a."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return np.asarray(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], dtype=np.float64)


def zoh_step(p_ne: ArrayLike, v_ne: ArrayLike, a_ne: ArrayLike, dt_s: float) -> tuple[FloatArray, FloatArray]:
    """One zero-order-hold step of the double integrator (thesis eq. 3.61).

    ``p' = p + dt v + dt^2/2 a``, ``v' = v + dt a``. Arrays broadcast; last axis is (north, east) or
    (north, east, down).
    """
    p = np.asarray(p_ne, dtype=float)
    v = np.asarray(v_ne, dtype=float)
    a = np.asarray(a_ne, dtype=float)
    return p + dt_s * v + 0.5 * dt_s * dt_s * a, v + dt_s * a


def zoh_propagate(p0_ne: ArrayLike, v0_ne: ArrayLike, a_ne: ArrayLike, dt_s: float) -> tuple[FloatArray, FloatArray]:
    """States ``(p, v)`` of shape (N+1, 2) from controls ``a`` of shape (N, 2) held over steps of ``dt_s``."""
    a = np.asarray(a_ne, dtype=float)
    v0 = np.asarray(v0_ne, dtype=float)
    p0 = np.asarray(p0_ne, dtype=float)
    v = np.empty((a.shape[0] + 1, a.shape[1]))
    v[0] = v0
    np.cumsum(a * dt_s, axis=0, out=v[1:])
    v[1:] += v0
    p = np.empty_like(v)
    p[0] = p0
    np.cumsum(v[:-1] * dt_s + 0.5 * dt_s * dt_s * a, axis=0, out=p[1:])
    p[1:] += p0
    return p, v


def body_from_ned(v_ne: ArrayLike, a_ne: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Acceleration in the FRD body frame ``(along, right)`` of velocity ``v_ne``, m/s^2 (eqs. 3.7a-b)."""
    v = np.asarray(v_ne, dtype=float)
    a = np.asarray(a_ne, dtype=float)
    speed = np.hypot(v[..., 0], v[..., 1])
    along = (v[..., 0] * a[..., 0] + v[..., 1] * a[..., 1]) / speed
    right = cross2(v, a) / speed
    return along, right


def ned_from_body(v_ne: ArrayLike, a_along: ArrayLike, a_right: ArrayLike) -> FloatArray:
    """NED acceleration from FRD body components about velocity ``v_ne``."""
    v = np.asarray(v_ne, dtype=float)
    speed = np.hypot(v[..., 0], v[..., 1])
    t_n = v[..., 0] / speed
    t_e = v[..., 1] / speed
    a_along = np.asarray(a_along, dtype=float)
    a_right = np.asarray(a_right, dtype=float)
    # right of (t_n, t_e) seen from above is (-t_e, t_n)
    return np.stack([a_along * t_n - a_right * t_e, a_along * t_e + a_right * t_n], axis=-1)


def curvature_per_m(v_ne: ArrayLike, a_ne: ArrayLike) -> FloatArray:
    """Signed path curvature ``(v x a) / |v|^3``, 1/m; positive turns right (cw seen from above)."""
    v = np.asarray(v_ne, dtype=float)
    speed = np.hypot(v[..., 0], v[..., 1])
    return np.asarray(cross2(v, np.asarray(a_ne, dtype=float)) / speed**3, dtype=np.float64)


def saturate_accel(
    v_ne: ArrayLike,
    a_cmd_ne: ArrayLike,
    limits: VehicleLimits,
    dt_s: float,
    *,
    hover_speed_mps: float = HOVER_SPEED_MPS,
) -> FloatArray:
    """The acceleration closest to ``a_cmd_ne`` that the vehicle can fly for ``dt_s`` from velocity ``v_ne``.

    The along-track part is clipped to the body-x box and so that the speed stays within
    ``[v_min, v_max]`` after ``dt_s``; the lateral part to the body-y box and to the turn radius
    (``|a_right| <= |v|^2 / r_min``). Below ``hover_speed_mps`` (a vehicle that can hover) the heading is
    undefined, so the command is limited in norm to the smaller box half-width instead.
    """
    v = np.asarray(v_ne, dtype=float)
    a = np.asarray(a_cmd_ne, dtype=float)
    speed = float(math.hypot(v[0], v[1]))
    if speed < max(hover_speed_mps, 1e-9):
        a_max = limits.hover_accel_mps2
        norm = float(math.hypot(a[0], a[1]))
        return a if norm <= a_max else a * (a_max / norm)
    # body_from_ned, the clips and ned_from_body on Python floats: the same operations in the same order, so the
    # same bits (np.hypot as there), without numpy's per-call cost on 2-vectors (every simulator step calls this)
    vn, ve, an, ae = float(v[0]), float(v[1]), float(a[0]), float(a[1])
    norm_v = float(np.hypot(vn, ve))
    x_lo, x_hi = limits.accel_body_x_mps2
    y_lo, y_hi = limits.accel_body_y_mps2
    along = min(max((vn * an + ve * ae) / norm_v, x_lo), x_hi)
    if dt_s > 0.0:
        along = min(along, (limits.v_max_mps - speed) / dt_s) if speed <= limits.v_max_mps else min(along, 0.0)
        along = max(along, (limits.v_min_mps - speed) / dt_s) if speed >= limits.v_min_mps else max(along, 0.0)
    right = min(max((vn * ae - ve * an) / norm_v, y_lo), y_hi)
    if limits.r_min_m > 0.0:
        lat_max = speed * speed / limits.r_min_m
        right = min(max(right, -lat_max), lat_max)
    t_n, t_e = vn / norm_v, ve / norm_v  # right of (t_n, t_e) seen from above is (-t_e, t_n)
    return np.array([along * t_n - right * t_e, along * t_e + right * t_n])
