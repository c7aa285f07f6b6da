"""Independent verification of a planned trajectory against its scenario (pure).

The planner runs this on every plan before it calls it ``optimal`` or ``feasible`` (so it never returns a wrong
plan), the service runs it before it streams one, and the tests run it on everything. It knows nothing of how
the plan was made: it re-derives every quantity from the samples.

Checked: the zero-order-hold dynamics between samples; the start state; speed and the body-frame acceleration
box at every sample; curvature at every sample; speed, curvature and (for a vehicle that cannot hover) body-y
acceleration *between* samples on the path the vehicle actually flies (dense sub-sampling and each step's exact
slowest point, where all three are worst, within ``between_tol``); steps of at most ``max_step_s``; arrival on
the circle (``arrival_tol_m``), tangent (``tangent_tol_deg``) in the asked direction.

**Between samples the limits are not held exactly.** The planner holds them exactly at the samples and within
0.25 % at each step's middle and end and 1 % at its slowest point (:mod:`companion.planner._inner`): a
zero-order-hold step that follows an arc at the limit dips in speed along its chord and so turns tighter
inside the step. On the bench's 597 random plans (seeds 1-3) the worst is 0.97 % tighter than ``r_min``, 0.45 %
beyond the lateral box and 0.29 % below v_min. :func:`between_excess` measures it exactly; the lower bound is
for paths that keep the limits everywhere, so a plan may come out that much shorter than the bound
(``random-1-192``: 0.24 % tighter than ``r_min``, 1.17 % shorter, where the shortest path switches between
Dubins words). ``CheckOptions(between_tol=...)`` tightens the check (``between_tol = 1e-3`` refuses it).

A vehicle that can hover (``v_min_mps == 0``) has no heading below :data:`companion.dynamics.HOVER_SPEED_MPS`:
where it is that slow, the acceleration is checked in norm against ``hover_accel_mps2`` instead of the body box,
and the turn radius is not checked (it may turn on the spot); everywhere else the usual limits hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from companion.dynamics import HOVER_SPEED_MPS, VehicleLimits, cross2
from companion.planner._types import PlanSamples, Scenario

__all__ = ["DEFAULT_CHECK", "CheckOptions", "arrival_errors", "between_excess", "between_speeds_mps", "check_samples"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class CheckOptions:
    sample_rel_tol: float = 1e-6  # limits at the samples
    between_tol: float = 0.02  # speed and curvature between samples
    arrival_tol_m: float = 0.5
    tangent_tol_deg: float = 0.5
    dynamics_tol_m: float = 1e-6
    max_step_s: float = 2.0
    sub_samples: int = 16


DEFAULT_CHECK = CheckOptions()


def arrival_errors(samples: PlanSamples, scenario: Scenario) -> tuple[float, float, str]:
    """``(radius error m, tangent error deg, direction "cw"/"ccw")`` at the last sample."""
    c = scenario.circle
    r = np.array([samples.north_m[-1] - c.north_m, samples.east_m[-1] - c.east_m])
    v = np.array([samples.v_north_mps[-1], samples.v_east_mps[-1]])
    radius_err = abs(float(np.hypot(*r)) - c.radius_m)
    cosang = float(r @ v) / (float(np.hypot(*r)) * float(np.hypot(*v)) + 1e-300)
    tangent_err = abs(math.degrees(math.asin(max(-1.0, min(1.0, cosang)))))
    direction = "cw" if float(cross2(r, v)) > 0 else "ccw"
    return radius_err, tangent_err, direction


def between_speeds_mps(samples: PlanSamples, sub_samples: int = 16) -> FloatArray:
    """Speed on the zero-order-hold path inside every step, m/s: ``(n_steps, sub_samples)``, the step's
    ``sub_samples - 1`` evenly spaced interior points and its exact slowest point ``v + tau* a``,
    ``tau* = clip(-(v . a) / |a|^2, 0, h)`` (``|v(t)|^2`` is a convex quadratic along a step), where speed is
    lowest and curvature ``|v x a| / |v|^3`` and lateral acceleration ``(v x a) / |v|`` are largest."""
    t = np.asarray(samples.t_s, dtype=float)
    v, a = samples.velocity_ne[:-1], samples.accel_ne[:-1]
    h = np.diff(t)
    frac = np.linspace(0.0, 1.0, sub_samples + 1)[1:-1]
    aa = np.einsum("ij,ij->i", a, a)
    tau = np.clip(-np.einsum("ij,ij->i", v, a) / np.maximum(aa, 1e-300), 0.0, h)
    times = np.concatenate([h[:, None] * frac[None, :], tau[:, None]], axis=1)
    vt = v[:, None, :] + times[:, :, None] * a[:, None, :]
    return np.asarray(np.hypot(vt[..., 0], vt[..., 1]), dtype=np.float64)


def between_excess(samples: PlanSamples, scenario: Scenario) -> float:
    """The most by which the flown zero-order-hold path exceeds a limit between samples, as a fraction of the
    limit (0 where it keeps them all): speed below v_min or above v_max, curvature above ``1 / r_min``, body-y
    acceleration outside the box. Not defined for a vehicle that can hover (returns 0)."""
    lim = scenario.limits
    if lim.can_hover or len(samples.t_s) < 2:
        return 0.0
    st = between_speeds_mps(samples)
    c = cross2(samples.velocity_ne[:-1], samples.accel_ne[:-1])[:, None]
    lo, hi = lim.accel_body_y_mps2
    excess = [
        1.0 - float(np.min(st)) / lim.v_min_mps,
        float(np.max(st)) / lim.v_max_mps - 1.0,
        float(np.max(c / st)) / hi - 1.0,
        float(np.min(c / st)) / lo - 1.0,
    ]
    if lim.r_min_m > 0:
        excess.append(float(np.max(np.abs(c) / st**3)) * lim.r_min_m - 1.0)
    return max(0.0, *excess)


def check_samples(samples: PlanSamples, scenario: Scenario, options: CheckOptions = DEFAULT_CHECK) -> list[str]:
    """Every way ``samples`` break ``scenario``'s limits or boundary conditions; empty when the plan is sound."""
    problems: list[str] = []
    lim: VehicleLimits = scenario.limits
    t = np.asarray(samples.t_s, dtype=float)
    p = samples.position_ne
    v = samples.velocity_ne
    a = samples.accel_ne
    n = len(t) - 1
    if n < 1:
        return ["samples: need at least two"]
    arrays = (t, p, v, a)
    if not all(np.all(np.isfinite(x)) for x in arrays):
        return ["samples: non-finite values"]
    if len(a) != n + 1:
        problems.append(f"samples: {len(a)} accelerations for {n + 1} states (expected {n + 1})")
        return problems
    h = np.diff(t)
    if np.any(h <= 0):
        problems.append("samples: time not increasing")
        return problems
    if np.max(h) > options.max_step_s + 1e-9:
        problems.append(f"step {np.max(h):.3f} s exceeds {options.max_step_s} s")
    s0 = scenario.start
    start_err = max(
        abs(p[0, 0] - s0.north_m), abs(p[0, 1] - s0.east_m), abs(v[0, 0] - s0.v_north_mps), abs(v[0, 1] - s0.v_east_mps)
    )
    if start_err > 1e-6:
        problems.append(f"start state differs from the scenario by {start_err:.3g}")
    hk = h[:, None]
    p_next = p[:-1] + hk * v[:-1] + 0.5 * hk * hk * a[:-1]
    v_next = v[:-1] + hk * a[:-1]
    dyn = max(float(np.max(np.abs(p_next - p[1:]))), float(np.max(np.abs(v_next - v[1:]))))
    if dyn > options.dynamics_tol_m * max(1.0, float(np.max(np.abs(p)))):
        problems.append(f"dynamics: zero-order-hold mismatch {dyn:.3g}")

    tol = options.sample_rel_tol
    speed = np.hypot(v[:, 0], v[:, 1])
    planned = speed[1:]  # sample 0 is the given start state, validated on its own
    if np.min(planned) < lim.v_min_mps * (1 - tol):
        problems.append(f"speed {np.min(planned):.4f} m/s below v_min {lim.v_min_mps} at a sample")
    if np.max(planned) > lim.v_max_mps * (1 + tol):
        problems.append(f"speed {np.max(planned):.4f} m/s above v_max {lim.v_max_mps} at a sample")
    vk, ak = v[:-1], a[:-1]
    sk = speed[:-1]
    # where a hovering vehicle has no heading, its acceleration is bounded in norm (see the module docstring)
    hovering = sk < HOVER_SPEED_MPS if lim.can_hover else np.zeros(len(sk), dtype=bool)
    if np.any(hovering):
        a_norm = np.hypot(ak[hovering, 0], ak[hovering, 1])
        if np.max(a_norm) > lim.hover_accel_mps2 * (1 + tol):
            problems.append(
                f"acceleration {np.max(a_norm):.4f} m/s^2 above {lim.hover_accel_mps2:g} m/s^2 while hovering "
                f"(below {HOVER_SPEED_MPS:g} m/s)"
            )
    moving = ~hovering
    vk, ak, sk = vk[moving], ak[moving], sk[moving]
    if len(sk):
        ax = np.einsum("ij,ij->i", vk, ak) / sk
        ay = cross2(vk, ak) / sk
        for name, values, (lo, hi) in (("x", ax, lim.accel_body_x_mps2), ("y", ay, lim.accel_body_y_mps2)):
            slack = tol * max(abs(lo), abs(hi))
            if np.min(values) < lo - slack or np.max(values) > hi + slack:
                problems.append(
                    f"body-{name} acceleration [{np.min(values):.4f}, {np.max(values):.4f}] outside [{lo}, {hi}] m/s^2"
                )
    cross = cross2(vk, ak)
    if lim.r_min_m > 0 and len(sk):
        kappa = np.abs(cross) / sk**3
        if np.max(kappa) > (1 + tol) / lim.r_min_m:
            problems.append(f"turn radius {1 / np.max(kappa):.2f} m below r_min {lim.r_min_m} m at a sample")
    # between samples, on the zero-order-hold path (every step: a step that starts in a hover is checked where
    # it is fast enough to have a heading): dense sub-samples and each step's exact slowest point
    st_all = between_speeds_mps(samples, options.sub_samples)
    if np.min(st_all) < lim.v_min_mps * (1 - options.between_tol):
        problems.append(f"speed {np.min(st_all):.3f} m/s below v_min {lim.v_min_mps} between samples")
    if np.max(st_all) > lim.v_max_mps * (1 + options.between_tol):
        problems.append(f"speed {np.max(st_all):.3f} m/s above v_max {lim.v_max_mps} between samples")
    if lim.r_min_m > 0:
        cross_all = np.abs(cross2(v[:-1], a[:-1]))[:, None]
        fast = st_all >= (HOVER_SPEED_MPS * (1 - options.between_tol) if lim.can_hover else 0.0)
        if np.any(fast):
            kt = np.broadcast_to(cross_all, st_all.shape)[fast] / st_all[fast] ** 3
            if np.max(kt) > (1 + options.between_tol) / lim.r_min_m:
                problems.append(f"turn radius {1 / np.max(kt):.2f} m below r_min {lim.r_min_m} m between samples")
    if not lim.can_hover:
        # the body-y acceleration between samples, (v x a) / |v(t)| (v x a is constant along a step): it grows
        # where the speed dips, which tightens the turn where the lateral box, not r_min, limits it
        ay_all = cross2(v[:-1], a[:-1])[:, None] / st_all
        lo, hi = lim.accel_body_y_mps2
        if np.min(ay_all) < lo * (1 + options.between_tol) or np.max(ay_all) > hi * (1 + options.between_tol):
            problems.append(
                f"body-y acceleration [{np.min(ay_all):.4f}, {np.max(ay_all):.4f}] outside [{lo}, {hi}] m/s^2"
                " between samples"
            )
    radius_err, tangent_err, direction = arrival_errors(samples, scenario)
    if radius_err > options.arrival_tol_m:
        problems.append(f"arrival {radius_err:.3f} m off the circle (limit {options.arrival_tol_m} m)")
    if tangent_err > options.tangent_tol_deg:
        problems.append(f"arrival {tangent_err:.3f} deg off tangent (limit {options.tangent_tol_deg} deg)")
    if scenario.circle.direction != "either" and direction != scenario.circle.direction:
        problems.append(f"arrives {direction}, asked {scenario.circle.direction}")
    return problems
