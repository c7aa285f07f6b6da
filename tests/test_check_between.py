"""The check between samples (:mod:`companion.planner.check`): a zero-order-hold turn worked out by hand.

Velocity samples ``V e(k D)`` (speed V, the heading turning D a step) with ``a_k = (v_k+1 - v_k) / h``: at the
samples the curvature is ``sin D / (V h)`` and the body-y acceleration ``V sin D / h``; inside each step the
velocity runs along the chord, slowest at its middle, ``V cos(D / 2)``, where ``v x a`` is the same, so the
curvature is ``1 / cos^3(D / 2)`` and the lateral acceleration ``1 / cos(D / 2)`` times the sample value.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.dynamics import VehicleLimits
from companion.planner import PlanSamples, Scenario, StartState, TargetCircle
from companion.planner.check import CheckOptions, between_excess, check_samples

V_MPS, H_S, N_STEPS = 20.0, 2.0, 12


def _turn(step_rad: float, r_min_m: float, ay_hi_mps2: float, v_min_mps: float) -> tuple[PlanSamples, Scenario]:
    """A right (cw) turn of ``N_STEPS`` steps from north, and its scenario (the circle through the samples)."""
    head = step_rad * np.arange(N_STEPS + 1)
    vel = V_MPS * np.stack([np.cos(head), np.sin(head)], axis=1)
    acc = np.vstack([np.diff(vel, axis=0) / H_S, [[0.0, 0.0]]])
    pos = np.zeros_like(vel)
    for k in range(N_STEPS):
        pos[k + 1] = pos[k] + H_S * vel[k] + 0.5 * H_S * H_S * acc[k]
    samples = PlanSamples.from_arrays(H_S * np.arange(N_STEPS + 1.0), pos, vel, acc)
    # the samples lie on a circle (each step is the last one rotated); its radius from three of them
    a, b, c = pos[0], pos[N_STEPS // 2], pos[N_STEPS]
    d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    ux = (a @ a * (b[1] - c[1]) + b @ b * (c[1] - a[1]) + c @ c * (a[1] - b[1])) / d
    uy = (a @ a * (c[0] - b[0]) + b @ b * (a[0] - c[0]) + c @ c * (b[0] - a[0])) / d
    centre = np.array([ux, uy])
    limits = VehicleLimits(
        v_min_mps=v_min_mps,
        v_max_mps=2 * V_MPS,
        accel_body_x_mps2=(-3.0, 3.0),
        accel_body_y_mps2=(-ay_hi_mps2, ay_hi_mps2),
        r_min_m=r_min_m,
    )
    circle = TargetCircle(
        north_m=float(centre[0]), east_m=float(centre[1]), radius_m=float(np.hypot(*(a - centre))), direction="cw"
    )
    start = StartState(north_m=0.0, east_m=0.0, v_north_mps=V_MPS, v_east_mps=0.0)
    return samples, Scenario(start=start, circle=circle, limits=limits)


def _step_for(excess: float, power: int) -> float:
    """The heading step D at which ``1 / cos^power(D / 2) = 1 + excess``, rad."""
    return 2.0 * math.acos((1.0 + excess) ** (-1.0 / power))


def test_a_turn_held_at_r_min_only_at_the_samples_tightens_between_them() -> None:
    step = _step_for(0.005, 3)  # 0.5 % tighter mid-step: the allowance plans use (random-1-192: 0.24 %)
    r_min = V_MPS * H_S / math.sin(step)  # the samples turn at exactly r_min
    samples, sc = _turn(step, r_min, 10.0, V_MPS * 0.9)
    assert between_excess(samples, sc) == pytest.approx(0.005, rel=1e-6)
    assert check_samples(samples, sc) == []  # within the interface's 2 %
    strict = check_samples(samples, sc, CheckOptions(between_tol=1e-3))
    assert any("below r_min" in p and "between samples" in p for p in strict), strict


def test_a_turn_beyond_the_allowance_is_refused() -> None:
    step = _step_for(0.03, 3)
    samples, sc = _turn(step, V_MPS * H_S / math.sin(step), 10.0, V_MPS * 0.9)
    assert any("below r_min" in p and "between samples" in p for p in check_samples(samples, sc))


def test_the_lateral_box_is_checked_between_samples_too() -> None:
    # r_min 0: the box alone limits the turn; the samples sit at its edge, mid-step 3 % beyond it. Speed dips
    # 2.9 % (v_min is 10 % below), so only the lateral acceleration between samples can catch it
    step = _step_for(0.03, 1)
    ay = V_MPS * math.sin(step) / H_S
    samples, sc = _turn(step, 0.0, ay, V_MPS * 0.9)
    problems = check_samples(samples, sc)
    assert any("body-y acceleration" in p and "between samples" in p for p in problems), problems
    assert not any("at a sample" in p or ("outside" in p and "between" not in p) for p in problems), problems
    assert between_excess(samples, sc) == pytest.approx(0.03, rel=1e-6)
