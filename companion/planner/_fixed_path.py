"""The quickest speed profile along a fixed path: the time plan's warm start (pure).

Frame: local NED, horizontal plane.

The time cost's plan starts from the distance plan: a zero-order-hold path that already keeps the turn radius,
the speed bounds, the acceleration box and the arrival. Along that *fixed* path the quickest way to fly is the
classic time-optimal speed profile of a curve:

* along-track acceleration within the body-x box ``[a_x,lo, a_x,hi]``;
* lateral acceleration ``v^2 kappa`` within the body-y box on the side the path turns (``a_y,hi`` for a right
  turn, ``kappa > 0``; ``-a_y,lo`` for a left one), i.e. ``v <= sqrt(a_y,side / |kappa|)``;
* ``v <= v_max``, and at the end slow enough to hold the orbit (``v^2 <= a_y,side R``, the arrival row of
  :mod:`companion.planner._inner`).

The body box is a box, not an ellipse, so the lateral limit is only a speed cap and the along-track limit only a
bound on ``d(v^2)/ds``. The quickest profile is then the least of a forward pass (accelerate as hard as allowed
from the start speed, never above a cap) and a backward pass (brake as hard as allowed into every cap), computed
in speed squared, which is piecewise linear in arc length under constant acceleration
(:func:`companion.planner._warmstart._accelerate_within`). Every feasible speed profile along the path lies below
it pointwise, the distance plan's own among them: so it is never below v_min where the plan is not, and its
duration is at most the distance plan's.

The profile is continuous; :meth:`FixedPathProfile.sample` samples it at a shooting grid whose final time is a
little longer (the zero-order hold needs some slack at the limits), and :func:`companion.planner._warmstart.
fit_controls` turns that into the inner solve's warm start. The solve, not this module, makes the plan feasible,
and the independent check (:mod:`companion.planner.check`) judges it like every plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from companion.planner._inner import SolverLimits
from companion.planner._types import Direction, PlanSamples
from companion.planner._warmstart import _accelerate_within, _brake_in_time

FloatArray = NDArray[np.float64]

__all__ = ["FixedPathProfile", "fixed_path_profile"]


@dataclass(frozen=True, slots=True)
class FixedPathProfile:
    """Dense points along the path (local NED) with the quickest speed at each and the time it is reached."""

    t_s: FloatArray  #: (k,) time at each point along the quickest profile, s
    pos_ne: FloatArray  #: (k, 2) position, m
    tangent_ne: FloatArray  #: (k, 2) unit direction of travel
    speed_mps: FloatArray  #: (k,) the quickest speed, m/s
    #: (k,) the plan's own speed at each point, m/s, and (k - 1,) the arc length between points, m (None: not
    #: known); see :meth:`sample_between`
    own_speed_mps: FloatArray | None = None
    ds_m: FloatArray | None = None

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def sample(self, t_f_s: float, n_steps: int) -> tuple[FloatArray, FloatArray]:
        """Positions and velocities (N+1, 2, local NED) at a grid of ``n_steps`` steps over ``t_f_s``: the profile
        flown uniformly slower so that it takes ``t_f_s`` (``t_f_s >= duration_s`` leaves the zero-order hold some
        slack at the limits)."""
        scale = self.duration_s / t_f_s
        tq = np.linspace(0.0, self.duration_s, n_steps + 1)
        pos = np.stack([np.interp(tq, self.t_s, self.pos_ne[:, i]) for i in range(2)], axis=1)
        tangent = np.stack([np.interp(tq, self.t_s, self.tangent_ne[:, i]) for i in range(2)], axis=1)
        tangent /= np.maximum(np.hypot(tangent[:, 0], tangent[:, 1]), 1e-12)[:, None]
        speed = np.interp(tq, self.t_s, self.speed_mps) * scale
        return pos, speed[:, None] * tangent

    def sample_between(self, t_f_s: float, n_steps: int) -> tuple[FloatArray, FloatArray] | None:
        """Like :meth:`sample`, but for a final time between the quickest profile's and the plan's own: the
        speed profile ``(1 - lam) own + lam quickest`` (pointwise along the path) whose duration is ``t_f_s``.
        Both profiles keep the path's speed caps and floor, so their blend does too, and it starts at the plan's
        start speed (the quicker distance plan's warm start, :meth:`companion.planner._search.DirectionSearch.
        search_distance`). None where ``t_f_s`` is not between the two durations."""
        own, ds = self.own_speed_mps, self.ds_m
        if own is None or ds is None:
            return None

        def duration(lam: float) -> float:
            u = (1.0 - lam) * own + lam * self.speed_mps
            return float(np.sum(2.0 * ds / (u[1:] + u[:-1])))

        if not duration(1.0) <= t_f_s <= duration(0.0):
            return None
        lo, hi = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if duration(mid) > t_f_s else (lo, mid)
        u = (1.0 - hi) * own + hi * self.speed_mps
        t = np.concatenate([[0.0], np.cumsum(2.0 * ds / (u[1:] + u[:-1]))])
        tq = np.linspace(0.0, float(t[-1]), n_steps + 1)
        pos = np.stack([np.interp(tq, t, self.pos_ne[:, i]) for i in range(2)], axis=1)
        tangent = np.stack([np.interp(tq, t, self.tangent_ne[:, i]) for i in range(2)], axis=1)
        tangent /= np.maximum(np.hypot(tangent[:, 0], tangent[:, 1]), 1e-12)[:, None]
        return pos, np.interp(tq, t, u)[:, None] * tangent


def fixed_path_profile(
    samples: PlanSamples, lim: SolverLimits, radius_m: float, direction: Direction, *, sub_steps: int = 16
) -> FixedPathProfile:
    """The quickest speed profile along ``samples``' zero-order-hold path (module docstring).

    ``lim`` are the solver's (shrunk) limits; ``radius_m`` and ``direction`` are the circle's and the plan's
    arrival direction (for the orbit's speed cap). The path is sampled ``sub_steps`` times a step.
    """
    t, p, v, a = samples.t_s, samples.position_ne, samples.velocity_ne, samples.accel_ne[:-1]
    h = np.diff(t)
    tau = h[:, None] * (np.arange(sub_steps) / sub_steps)[None, :]  # (N, sub) time into each step
    vel = np.concatenate([(v[:-1, None, :] + tau[..., None] * a[:, None, :]).reshape(-1, 2), v[-1:]])
    pos = p[:-1, None, :] + tau[..., None] * v[:-1, None, :] + 0.5 * (tau**2)[..., None] * a[:, None, :]
    pos = np.concatenate([pos.reshape(-1, 2), p[-1:]])
    acc = np.concatenate([np.repeat(a, sub_steps, axis=0), a[-1:]])
    speed = np.maximum(np.hypot(vel[:, 0], vel[:, 1]), 1e-9)
    kappa = (vel[:, 0] * acc[:, 1] - vel[:, 1] * acc[:, 0]) / speed**3  # > 0: turning right (cw from above)
    ds = 0.5 * (speed[1:] + speed[:-1]) * np.repeat(h / sub_steps, sub_steps)

    cap2 = np.full(len(speed), lim.v_max_mps**2)
    right, left = kappa > 1e-12, kappa < -1e-12
    cap2[right] = np.minimum(cap2[right], lim.ay_hi / kappa[right])
    cap2[left] = np.minimum(cap2[left], lim.ay_lo / kappa[left])
    side_mps2 = lim.ay_hi if direction == "cw" else -lim.ay_lo
    cap2[-1] = min(cap2[-1], side_mps2 * radius_m)
    w = _accelerate_within(float(speed[0] ** 2), cap2, 2.0 * lim.ax_hi * ds)
    w = _brake_in_time(np.append(w[:-1], min(w[-1], cap2[-1])), -2.0 * lim.ax_lo * ds)
    u = np.maximum(np.sqrt(np.maximum(w, 0.0)), lim.v_min_mps)
    u[0] = speed[0]
    dt = 2.0 * ds / (u[1:] + u[:-1])  # exact for constant acceleration along each piece
    return FixedPathProfile(
        t_s=np.concatenate([[0.0], np.cumsum(dt)]),
        pos_ne=pos,
        tangent_ne=vel / speed[:, None],
        speed_mps=u,
        own_speed_mps=speed,
        ds_m=ds,
    )
