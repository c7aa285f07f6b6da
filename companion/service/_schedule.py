"""Setpoint scheduling (pure): plans, circle holds and predicted arcs as functions of vehicle time.

A :class:`Schedule` is a time-ordered tuple of segments; ``setpoint_at(t_s)`` evaluates the last segment that
has started. A replan *splices* a new segment in at ``t_s``: segments starting later are dropped. Because a
replan is planned from ``setpoint_at(t_effect)`` of the schedule it replaces, position and velocity are
continuous across the splice (only the acceleration may step).

Segments (all local NED, horizontal motion at a constant down coordinate ``down_m``):

- :class:`PlanSegment`  a :class:`companion.planner.Plan`'s samples, control ``k`` held over ``[t_k, t_k+1)``
  (zero-order hold, the planner's own model), started at vehicle time ``t0_s``;
- :class:`CircleHold`   flying a circle (centre, radius, ``cw``/``ccw``) from a phase, with the speed ramped
  from ``speed0_mps`` to ``speed_mps`` at ``accel_mps2`` and the centripetal acceleration fed forward;
- :class:`ArcSegment`   constant speed and turn rate from a state: the prediction of a vehicle that is
  loitering on its own (or hovering, at zero speed).

Angles: a circle phase ``phase_rad`` is measured at the centre from north towards east, so ``cw`` (seen from
above) increases it.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from companion.dynamics import VehicleLimits

__all__ = [
    "ArcSegment",
    "CircleHold",
    "PlanSegment",
    "Schedule",
    "Segment",
    "Setpoint",
    "check_setpoint",
    "distance_to_path_m",
    "hold_after_plan",
    "sample_path",
]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Setpoint:
    """What to send at vehicle time ``t_s`` (local NED)."""

    t_s: float
    position_ned_m: Vec3
    velocity_ned_mps: Vec3
    accel_ned_mps2: Vec3

    @property
    def speed_mps(self) -> float:
        return math.hypot(self.velocity_ned_mps[0], self.velocity_ned_mps[1])


@dataclass(frozen=True, slots=True, eq=False)
class PlanSegment:
    t0_s: float
    t_rel_s: np.ndarray
    p_ne_m: np.ndarray  # (N+1, 2)
    v_ne_mps: np.ndarray  # (N+1, 2)
    a_ne_mps2: np.ndarray  # (N+1, 2)
    down_m: float

    @classmethod
    def from_samples(cls, samples: object, *, t0_s: float, down_m: float) -> PlanSegment:
        s: Any = samples
        return cls(
            t0_s,
            np.asarray(s.t_s, float),
            np.asarray(s.position_ne, float),
            np.asarray(s.velocity_ne, float),
            np.asarray(s.accel_ne, float),
            down_m,
        )

    @property
    def duration_s(self) -> float:
        return float(self.t_rel_s[-1])

    @property
    def t_end_s(self) -> float:
        return self.t0_s + self.duration_s

    def at(self, t_s: float) -> Setpoint:
        tau = min(max(t_s - self.t0_s, 0.0), self.duration_s)
        n = len(self.t_rel_s) - 1
        k = min(max(int(np.searchsorted(self.t_rel_s, tau, side="right")) - 1, 0), max(n - 1, 0))
        dt = tau - float(self.t_rel_s[k])
        p, v, a = self.p_ne_m[k], self.v_ne_mps[k], self.a_ne_mps2[k]
        pn, pe = p + v * dt + 0.5 * a * dt * dt
        vn, ve = v + a * dt
        an, ae = a if tau < self.duration_s else self.a_ne_mps2[-1]
        return Setpoint(
            t_s, (float(pn), float(pe), self.down_m), (float(vn), float(ve), 0.0), (float(an), float(ae), 0.0)
        )


@dataclass(frozen=True, slots=True)
class CircleHold:
    t0_s: float
    centre_ne_m: tuple[float, float]
    radius_m: float
    direction: str  # "cw" | "ccw"
    phase0_rad: float
    speed0_mps: float
    speed_mps: float
    accel_mps2: float
    down_m: float

    def _arc(self, tau: float) -> tuple[float, float, float]:
        """(arc length, speed, along-track acceleration) at ``tau`` s after the start."""
        dv = self.speed_mps - self.speed0_mps
        sgn = 1.0 if dv >= 0 else -1.0
        t_ramp = abs(dv) / self.accel_mps2 if self.accel_mps2 > 0 else 0.0
        if tau < t_ramp:
            return (
                self.speed0_mps * tau + 0.5 * sgn * self.accel_mps2 * tau * tau,
                self.speed0_mps + sgn * self.accel_mps2 * tau,
                sgn * self.accel_mps2,
            )
        s_ramp = self.speed0_mps * t_ramp + 0.5 * sgn * self.accel_mps2 * t_ramp * t_ramp
        return s_ramp + self.speed_mps * (tau - t_ramp), self.speed_mps, 0.0

    def at(self, t_s: float) -> Setpoint:
        tau = max(t_s - self.t0_s, 0.0)
        arc, v, a_t = self._arc(tau)
        sign = 1.0 if self.direction == "cw" else -1.0
        phi = self.phase0_rad + sign * arc / self.radius_m
        c, s = math.cos(phi), math.sin(phi)
        r = self.radius_m
        tn, te = -s * sign, c * sign  # unit tangent in the direction of travel
        a_c = v * v / r
        return Setpoint(
            t_s,
            (self.centre_ne_m[0] + r * c, self.centre_ne_m[1] + r * s, self.down_m),
            (v * tn, v * te, 0.0),
            (-a_c * c + a_t * tn, -a_c * s + a_t * te, 0.0),
        )


@dataclass(frozen=True, slots=True)
class ArcSegment:
    t0_s: float
    p0_ne_m: tuple[float, float]
    v0_ne_mps: tuple[float, float]
    turn_rate_rps: float  # heading rate, > 0 turns right (cw)
    down_m: float

    def at(self, t_s: float) -> Setpoint:
        tau = t_s - self.t0_s
        speed = math.hypot(*self.v0_ne_mps)
        if speed < 1e-6:
            return Setpoint(t_s, (self.p0_ne_m[0], self.p0_ne_m[1], self.down_m), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        psi0 = math.atan2(self.v0_ne_mps[1], self.v0_ne_mps[0])
        w = self.turn_rate_rps
        psi = psi0 + w * tau
        if abs(w) < 1e-9:
            pn = self.p0_ne_m[0] + self.v0_ne_mps[0] * tau
            pe = self.p0_ne_m[1] + self.v0_ne_mps[1] * tau
        else:
            pn = self.p0_ne_m[0] + speed / w * (math.sin(psi) - math.sin(psi0))
            pe = self.p0_ne_m[1] - speed / w * (math.cos(psi) - math.cos(psi0))
        vn, ve = speed * math.cos(psi), speed * math.sin(psi)
        return Setpoint(
            t_s, (pn, pe, self.down_m), (vn, ve, 0.0), (-speed * w * math.sin(psi), speed * w * math.cos(psi), 0.0)
        )


Segment = PlanSegment | CircleHold | ArcSegment


@dataclass(frozen=True, slots=True)
class Schedule:
    """Segments with their start times (vehicle clock), sorted."""

    starts_s: tuple[float, ...] = ()
    segments: tuple[Segment, ...] = ()

    @property
    def empty(self) -> bool:
        return not self.segments

    def segment_at(self, t_s: float) -> Segment:
        if not self.segments:
            raise ValueError("empty schedule")
        i = max(bisect.bisect_right(self.starts_s, t_s) - 1, 0)
        return self.segments[i]

    def setpoint_at(self, t_s: float) -> Setpoint:
        return self.segment_at(t_s).at(t_s)

    def splice(self, t_s: float, *segments: tuple[float, Segment]) -> Schedule:
        """Keep what starts before ``t_s``, then the given ``(start, segment)`` pairs (start >= t_s)."""
        i = bisect.bisect_left(self.starts_s, t_s)
        starts = self.starts_s[:i] + tuple(s for s, _ in segments)
        return Schedule(starts, self.segments[:i] + tuple(seg for _, seg in segments))

    def drop_before(self, t_s: float) -> Schedule:
        """Forget segments that ended before ``t_s`` (keeps the one running at ``t_s``)."""
        i = max(bisect.bisect_right(self.starts_s, t_s) - 1, 0)
        return Schedule(self.starts_s[i:], self.segments[i:])


def hold_after_plan(
    seg: PlanSegment,
    *,
    centre_ne_m: tuple[float, float],
    radius_m: float,
    direction: str,
    speed_mps: float,
    accel_mps2: float,
) -> CircleHold:
    """The circle hold that takes over at the plan's end, from the plan's arrival phase and speed."""
    end = seg.at(seg.t_end_s)
    phase = math.atan2(end.position_ned_m[1] - centre_ne_m[1], end.position_ned_m[0] - centre_ne_m[0])
    return CircleHold(
        seg.t_end_s, centre_ne_m, radius_m, direction, phase, end.speed_mps, speed_mps, accel_mps2, seg.down_m
    )


def sample_path(schedule: Schedule, t0_s: float, t1_s: float, step_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The schedule's setpoint positions every ``step_s`` over ``[t0_s, t1_s]``: times (n,) and local NED (n, 3)."""
    n = max(math.ceil((t1_s - t0_s) / step_s), 1) + 1
    t = np.linspace(t0_s, t0_s + (n - 1) * step_s, n)
    p = np.array([schedule.setpoint_at(float(x)).position_ned_m for x in t], float)
    return t, p


def distance_to_path_m(path_ne_m: np.ndarray, point_ne_m: tuple[float, float]) -> float:
    """Horizontal distance from ``point_ne_m`` to the polyline ``path_ne_m`` (n, 2), m (local NED)."""
    pts = np.asarray(path_ne_m, float)
    q = np.asarray(point_ne_m, float)
    if pts.shape[0] == 1:
        return float(np.hypot(*(q - pts[0])))
    a, b = pts[:-1], pts[1:]
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    u = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    d = a + u[:, None] * ab - q
    return float(np.sqrt(np.min(np.einsum("ij,ij->i", d, d))))


def check_setpoint(
    sp: Setpoint,
    limits: VehicleLimits,
    *,
    fence_radius_m: float,
    altitude_min_m: float,
    altitude_max_m: float,
    can_hover: bool,
    tolerance: float = 0.05,
) -> str | None:
    """Why ``sp`` must not be sent, or None if it is finite and inside the limits and the fence."""
    values = sp.position_ned_m + sp.velocity_ned_mps + sp.accel_ned_mps2
    if not all(math.isfinite(x) for x in values):
        return "setpoint not finite"
    if math.hypot(sp.position_ned_m[0], sp.position_ned_m[1]) > fence_radius_m:
        return f"setpoint outside the fence ({fence_radius_m:g} m from home)"
    alt = -sp.position_ned_m[2]
    if not altitude_min_m <= alt <= altitude_max_m:
        return f"setpoint altitude {alt:.1f} m outside [{altitude_min_m:g}, {altitude_max_m:g}] m"
    speed = sp.speed_mps
    if speed > limits.v_max_mps * (1 + tolerance):
        return f"setpoint speed {speed:.1f} m/s above v_max {limits.v_max_mps:g}"
    if not can_hover and speed < limits.v_min_mps * (1 - 2 * tolerance):
        return f"setpoint speed {speed:.1f} m/s below v_min {limits.v_min_mps:g}"
    a = math.hypot(sp.accel_ned_mps2[0], sp.accel_ned_mps2[1])
    a_max = math.hypot(
        max(-limits.accel_body_x_mps2[0], limits.accel_body_x_mps2[1]),
        max(-limits.accel_body_y_mps2[0], limits.accel_body_y_mps2[1]),
    )
    if a > a_max * (1 + tolerance):
        return f"setpoint acceleration {a:.2f} m/s^2 above {a_max:.2f}"
    return None
