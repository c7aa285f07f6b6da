"""The reachable-set fast-start bound (:mod:`companion.planner._bound_reach`): the enclosing sets by brute force,
the sampled minimum against a denser one and against the exact answer, flown feasible paths and the planner's plans."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_planner_bound_start import _circle_at_end, _fly, flown_transfer

from companion.dynamics import VehicleLimits
from companion.planner import Scenario, StartState, TargetCircle, plan_transfer
from companion.planner import _bound_reach as reach
from companion.planner._bound import BELOW_BOUND_TOL, lower_bound_m
from companion.planner._bound_reach import heading_intervals, reach_bounds_m, support_points
from companion.planner._bound_side import side_radii_m
from companion.planner._bound_start import braking_distance_m
from companion.planner.dubins import shortest_path_to_circle
from companion.planner.scenarios import random_scenarios


def _limits(**kw: object) -> VehicleLimits:
    base: dict[str, object] = {
        "v_min_mps": 20.0,
        "v_max_mps": 40.0,
        "accel_body_x_mps2": (-2.0, 3.0),
        "accel_body_y_mps2": (-2.5, 4.5),
        "r_min_m": 260.0,
    }
    base.update(kw)
    return VehicleLimits(**base)  # type: ignore[arg-type]


def _sets(lim: VehicleLimits, v0: float, s_end: float, theta_f: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The binned intervals (k, bins) of :func:`heading_intervals` for a start heading of 0, and the bin length."""
    ds, k_l, k_r = reach._curvature_sums(lim, v0, s_end)
    k = len(theta_f)
    lo, hi = heading_intervals(0.0, np.tile(k_l, (k, 1)), np.tile(k_r, (k, 1)), theta_f)
    return lo, hi, ds


def _curvature_bounds(lim: VehicleLimits, v0: float, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``K_L(s)``, ``K_R(s)`` (1/m) written out from the module docstring, not taken from the module: the speed
    squared falls at most ``2 |a_x,lo|`` per metre down to v_min, and each side turns at most ``min(1/r_min,
    |a_y,side| / v^2)``."""
    v2 = np.maximum(lim.v_min_mps**2, v0**2 - 2 * -lim.accel_body_x_mps2[0] * s)
    k_l = np.minimum(1 / lim.r_min_m, -lim.accel_body_y_mps2[0] / v2)
    return k_l, np.minimum(1 / lim.r_min_m, lim.accel_body_y_mps2[1] / v2)


def test_the_sets_enclose_every_heading_history() -> None:
    # brute force: random bang / straight heading histories within the per-side curvature bounds (a box
    # asymmetric only at the start speed: the right side at r_min from the first metre, the left weak until s_b);
    # each history's headings lie in its intervals and its end point in the set (every support inequality holds)
    lim, v0 = _limits(), 34.0
    s_b = braking_distance_m(lim, v0)
    s = np.linspace(0.0, s_b, 20001)
    ds = s[1] - s[0]
    k_l, k_r = _curvature_bounds(lim, v0, s)
    assert k_r[0] == pytest.approx(1 / 260.0) and k_l[0] < 0.6 * k_l[-1]  # the case the compression cannot see
    rng = np.random.default_rng(5)
    normals = np.linspace(0.0, 2 * math.pi, 72, endpoint=False)
    checked = 0
    for trial in range(300):
        n_seg = int(rng.integers(1, 6)) if trial > 1 else 1
        cuts = np.sort(rng.uniform(0, s_b, n_seg - 1))
        kinds = rng.integers(-1, 2, n_seg) if trial > 1 else np.array([2 * trial - 1])  # first two: hard L, hard R
        frac = rng.uniform(0.3, 1.0, n_seg) if trial > 1 else np.ones(1)
        seg = np.searchsorted(cuts, s)
        rate = np.where(kinds[seg] > 0, k_r, np.where(kinds[seg] < 0, -k_l, 0.0)) * frac[seg]
        theta = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * ds)])
        u = np.array([np.trapezoid(np.cos(theta), s), np.trapezoid(np.sin(theta), s)])
        lo, hi, bin_m = _sets(lim, v0, s_b, np.array([theta[-1]]))
        b = np.minimum((s / bin_m).astype(int), lo.shape[1] - 1)
        assert np.all(theta >= lo[0, b] - 1e-9) and np.all(theta <= hi[0, b] + 1e-9)
        pts = support_points(np.array([bin_m]), lo, hi, normals[None, :])[0]  # (q, 2)
        n = np.stack([np.cos(normals), np.sin(normals)], axis=1)
        assert np.all(n @ u <= np.sum(n * pts, axis=1) + 1e-6), trial
        checked += 1
    assert checked == 300


def test_the_support_points_are_reached_by_feasible_heading_histories() -> None:
    # the other way: the heading of the exact I(s) nearest a direction (within a quarter turn of the intervals) is
    # itself a feasible history (it starts at theta0, ends at theta_f and turns within the bounds), and its end
    # point is the binned set's support point to within the bins' widening: the set is no larger than that
    lim, v0 = _limits(), 34.0
    s_b = braking_distance_m(lim, v0)
    s = np.linspace(0.0, s_b, 40001)
    ds = s[1] - s[0]
    k_l, k_r = _curvature_bounds(lim, v0, s)
    cum_l = np.concatenate([[0.0], np.cumsum(0.5 * (k_l[1:] + k_l[:-1]) * ds)])
    cum_r = np.concatenate([[0.0], np.cumsum(0.5 * (k_r[1:] + k_r[:-1]) * ds)])
    for tf in (-0.3, 0.0, 0.25):
        lo = np.maximum(-cum_l, tf - (cum_r[-1] - cum_r))
        hi = np.minimum(cum_r, tf + (cum_l[-1] - cum_l))
        blo, bhi, bin_m = _sets(lim, v0, s_b, np.array([tf]))
        for phi in np.linspace(-math.pi / 2, math.pi / 2, 9):  # clipping is the nearest heading on this side
            theta = np.clip(phi, lo, hi)
            rate = np.diff(theta) / ds
            assert np.all(rate <= k_r[1:] + 1e-9) and np.all(rate >= -k_l[1:] - 1e-9)
            assert theta[0] == 0.0 and theta[-1] == pytest.approx(tf, abs=1e-12)
            u = np.array([np.trapezoid(np.cos(theta), s), np.trapezoid(np.sin(theta), s)])
            sp = support_points(np.array([bin_m]), blo, bhi, np.array([[phi]]))[0, 0]
            n = np.array([math.cos(phi), math.sin(phi)])
            assert n @ u <= n @ sp + 1e-6  # the exact set inside the binned one
            assert float(np.hypot(*(sp - u))) <= 0.01 * s_b  # and not much larger


def test_with_a_constant_curvature_bound_the_bound_is_the_dubins_bound() -> None:
    # r_min binds at every speed (the box allows 35^2 / 4.5 = 272 m < 300 m at the start): the relaxation then
    # contains the shortest path's own state at s_b, so the sampled minimum may not be above the exact answer
    # (shortest_path_to_circle) by more than its numerical slack; and it is not far below it either
    lim = _limits(accel_body_y_mps2=(-4.5, 4.5), r_min_m=300.0)
    rng = np.random.default_rng(21)
    checked = 0
    for _ in range(40):
        v0 = float(rng.uniform(25.0, 36.0))
        start = rng.uniform(-300.0, 300.0, 2)
        heading = float(rng.uniform(-math.pi, math.pi))
        centre = rng.uniform(-1500.0, 1500.0, 2)
        radius = float(rng.uniform(320.0, 700.0))
        d = str(rng.choice(["cw", "ccw"]))
        s_b = braking_distance_m(lim, v0)
        exact = shortest_path_to_circle(start, heading, centre, radius, d, 300.0).length_m  # type: ignore[arg-type]
        if exact < s_b + 300.0:  # the term is for transfers at least s_b long, the rest at least a turn radius
            continue
        got = reach_bounds_m(lim, start, v0, heading, centre, radius, [d], (300.0, 300.0), [0.5 * s_b, s_b])[d]
        assert got <= exact * (1 + 1e-4) + 1e-6, (got, exact)
        assert got == 0.0 or got >= exact * (1 - 0.02)  # 0: the rest of the path found shorter than a turn radius
        checked += got > 0.0
    assert checked >= 25, checked


def test_a_join_next_to_the_circle_is_not_bounded_by_the_reachable_set() -> None:
    # found by the property test below: 59.8 m flown from 14 m/s (s_b 17 m) onto a cw circle the start is 1.6 m
    # outside of; D has a narrow valley inside the set there, which the support points missed (the bound said
    # 61.6 m). The rest of the path is shorter than a turn radius, so the term is not used
    lim = VehicleLimits(
        v_min_mps=12.0, v_max_mps=24.0, accel_body_x_mps2=(-1.5, 2.0), accel_body_y_mps2=(-3.0, 1.0), r_min_m=192.0
    )
    start = StartState(north_m=0.0, east_m=0.0, v_north_mps=14.0, v_east_mps=0.0)
    circle = TargetCircle(north_m=35.221101767289994, east_m=190.4072927525927, radius_m=192.0, direction="cw")
    assert lower_bound_m(Scenario(start=start, circle=circle, limits=lim), ["cw"]) <= 17.90639536943836


def test_the_sampled_minimum_matches_a_dense_search(monkeypatch: pytest.MonkeyPatch) -> None:
    # the planner's search settings against one about ten times denser in every dimension (headings, fan,
    # arrival angles, windows): the sampled minimum is an upper estimate of the set's, so the planner's may not
    # be higher by more than a small slack (on the bench's three random sets the largest was 0.03 %)
    scs = [sc for sc in random_scenarios(24, 3, "distance") if sc.start.speed_mps > sc.limits.v_min_mps * 1.05][:8]

    def values() -> list[float]:
        out = []
        for sc in scs:
            lim, s0, c = sc.limits, sc.start, sc.circle
            dirs = ["cw", "ccw"] if c.direction == "either" else [c.direction]
            s_b = braking_distance_m(lim, s0.speed_mps)
            radii = side_radii_m(lim.v_min_mps, lim.accel_body_y_mps2, lim.r_min_m)
            got = reach_bounds_m(
                lim, s0.position_ne, s0.speed_mps, s0.heading_rad, c.centre_ne, c.radius_m, dirs, radii, [s_b]
            )
            out.extend(got[d] for d in dirs)
        return out

    fast = values()
    monkeypatch.setattr(reach, "_HEADINGS", 25)
    monkeypatch.setattr(reach, "_HEADING_ROUNDS", 6)
    monkeypatch.setattr(reach, "_FAN_RAD", np.radians(np.arange(-60.0, 61.0, 10.0)))
    monkeypatch.setattr(reach, "_SWEEP", 720)
    monkeypatch.setattr(reach, "_KEEP", 4)
    monkeypatch.setattr(reach, "_WINDOW_RAD", 0.25)
    monkeypatch.setattr(reach, "_WINDOW_POINTS", 41)
    monkeypatch.setattr(reach, "_WINDOW_STEP_RAD", 0.5 / 40)
    monkeypatch.setattr(reach, "_WINDOW_ROUNDS", 6)
    monkeypatch.setattr(reach, "_POLISH", 30)
    dense = values()
    for f, d in zip(fast, dense, strict=True):
        assert f <= d * (1 + 5e-4), (f, d)


def test_brute_force_every_brake_and_turn_word_is_at_least_the_bound() -> None:
    # exhaustive small case, the box asymmetric only at the start speed (right at r_min = 260 m from the first
    # metre, left 462 m at 34 m/s and r_min at v_min): brake while turning either way, a straight, a last turn;
    # the circle is put where each ends, tangent, so each flown path is a feasible transfer the bound may not beat
    lim = _limits(v_max_mps=36.0)
    start = StartState(north_m=0.0, east_m=0.0, v_north_mps=34.0, v_east_mps=0.0)
    checked, raised = 0, 0
    for first in (-1.0, -0.5, 1.0):
        for n1 in (8, 20, 28):  # 28 steps of 0.25 s at -2 m/s^2: 34 -> 20 m/s, v_min
            for n2 in (10, 60, 120):  # the rest of the path at least a turn radius long: the term is used
                for last in (-1.0, 1.0):
                    for n3 in (20, 60):
                        segs = [(-1.0, first, n1), (0.0, 0.0, n2), (0.0, last, n3)]
                        p, v, flown, ok = _fly(lim, 34.0, 0.0, segs, 0.25)
                        if not ok:
                            continue
                        d = "cw" if last > 0 else "ccw"
                        sc = Scenario(start=start, circle=_circle_at_end(lim, p, v, d, 1.3), limits=lim)
                        bound = lower_bound_m(sc, [d])  # type: ignore[list-item]
                        assert bound <= flown * (1 + 1e-6) + 1e-6, (segs, bound, flown)
                        checked += 1
                        s_b = braking_distance_m(lim, 34.0)
                        radii = side_radii_m(lim.v_min_mps, lim.accel_body_y_mps2, lim.r_min_m)
                        c = sc.circle
                        got = reach_bounds_m(lim, np.zeros(2), 34.0, 0.0, c.centre_ne, c.radius_m, [d], radii, [s_b])
                        old = shortest_path_to_circle(
                            (0.0, 0.0), 0.0, c.centre_ne, c.radius_m, d, lim.bound_turn_radius_m
                        )  # type: ignore[arg-type]
                        raised += got[d] > old.length_m + 1.0
    assert checked >= 30, checked
    # the circle tangent at a word's end is often joined sooner elsewhere, so the bound sits below most of these
    # lengths; but the reachable-set term must be at work where the compression is not (W = 0 here)
    assert raised >= checked // 5, (raised, checked)


@st.composite
def asymmetric_start_transfers(draw: st.DrawFn) -> tuple[Scenario, float]:
    """A fast start whose lateral box is asymmetric at the start speed flies random commands (braking included);
    the circle is put where it ends, tangent. Returns (scenario, flown length m)."""
    v_min = draw(st.floats(12.0, 25.0))
    a_strong, a_weak = draw(st.floats(3.0, 6.0)), draw(st.floats(1.0, 3.0))
    strong_right = draw(st.booleans())
    ay = (-a_weak, a_strong) if strong_right else (-a_strong, a_weak)
    v_max = v_min * draw(st.floats(1.3, 2.0))
    r_min = draw(st.floats(0.3, 1.0)) * v_max**2 / a_strong  # binds on the strong side from some speed on
    limits = VehicleLimits(
        v_min_mps=v_min,
        v_max_mps=v_max,
        accel_body_x_mps2=(-draw(st.floats(1.5, 5.0)), draw(st.floats(1.5, 5.0))),
        accel_body_y_mps2=ay,
        r_min_m=r_min,
    )
    return flown_transfer(draw, limits, v_min * 1.1, [-1.0, -0.5, 0.0, 0.5, 1.0])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(asymmetric_start_transfers())
def test_the_bound_never_exceeds_a_path_flown_with_feasible_controls(case: tuple[Scenario, float]) -> None:
    sc, flown_m = case
    bound = lower_bound_m(sc, [sc.circle.direction])  # type: ignore[list-item]
    assert bound <= flown_m * (1 + 1e-6) + 1e-6, (bound, flown_m)


@pytest.mark.parametrize("index", [8, 82, 184])
def test_the_planners_plans_are_not_shorter_than_the_bound(index: int) -> None:
    # seed 3's fast starts that the bound now certifies: each plan is at least the bound (less the allowance for
    # limits held only at the samples) and within 1 % of it
    sc = random_scenarios(index + 1, 3, "distance")[index]
    plan = plan_transfer(sc)
    assert plan.ok and plan.length_m is not None and plan.lower_bound_m is not None
    assert plan.length_m >= plan.lower_bound_m * (1 - BELOW_BOUND_TOL)
    assert plan.length_m <= plan.lower_bound_m * 1.01 + 1e-6
