"""The fast-start lower bound (:mod:`companion.planner._bound_start`): hand values, brute force, flown paths."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from companion.dynamics import VehicleLimits, body_from_ned, ned_from_body, saturate_accel, zoh_step
from companion.planner import Scenario, StartState, TargetCircle
from companion.planner._bound import lower_bound_m
from companion.planner._bound_start import braking_distance_m, compression, min_length_to_circle
from companion.planner.dubins import shortest_path_to_circle
from companion.planner.scenarios import THESIS_EXIT_ANGLES_DEG, thesis_reference, thesis_scenario


def _limits(**kw: object) -> VehicleLimits:
    base: dict[str, object] = {
        "v_min_mps": 20.0,
        "v_max_mps": 40.0,
        "accel_body_x_mps2": (-2.0, 3.0),
        "accel_body_y_mps2": (-4.0, 4.0),
        "r_min_m": 0.0,
    }
    base.update(kw)
    return VehicleLimits(**base)  # type: ignore[arg-type]


@pytest.mark.parametrize("exit_deg", THESIS_EXIT_ANGLES_DEG)
def test_the_thesis_set_keeps_its_bound(exit_deg: int) -> None:
    # a start at v_min with a symmetric box: the reference values (companion/data/thesis_scenario.json, 0.1 m)
    expected = thesis_reference()["continuous_lower_bound_m"]["values"][str(exit_deg)]
    assert lower_bound_m(thesis_scenario(exit_deg), ["cw", "ccw"]) == pytest.approx(expected, abs=0.051)


def test_no_compression_at_v_min_or_where_the_turn_radius_binds_from_the_start() -> None:
    assert compression(_limits(), 20.0) == (0.0, (0.0, 0.0), (0.0, 0.0))
    # at 30 m/s with 4 m/s^2 the lateral box allows 225 m, but r_min = 300 m binds at every speed
    assert compression(_limits(r_min_m=300.0), 30.0)[0] == 0.0
    # braking distance by hand: (30^2 - 20^2) / (2 * 2) = 125 m
    assert braking_distance_m(_limits(), 30.0) == pytest.approx(125.0)


def test_the_compressed_length_by_hand() -> None:
    # r_min = 0: K*(s) = a / V(s)^2 with V^2 = v0^2 - 2 b s, so W = s_b - v_min^2 / (2 b) ln(v0^2 / v_min^2)
    lim, v0, b = _limits(), 30.0, 2.0
    exact = 125.0 - 400.0 / (2 * b) * math.log(900.0 / 400.0)  # 43.91 m
    w_m, (f_lo, f_hi), (y_lo, y_hi) = compression(lim, v0)
    assert exact * (1 - 5e-3) <= w_m <= exact  # a lower Riemann sum: never above the true value
    assert f_lo <= exact <= f_hi and f_hi <= exact * (1 + 5e-3)
    assert y_lo == pytest.approx(-y_hi) and y_hi > 0.0  # a symmetric box turns as far either way


def test_the_set_of_start_offsets_encloses_every_heading_history() -> None:
    # brute force: random bang / straight heading histories within the per-side curvature bounds; the
    # offset u = int w(s) e(theta(s)) ds (fine quadrature) must lie in the rectangle, in the start's frame
    lim = _limits(accel_body_y_mps2=(-2.5, 4.5), r_min_m=60.0)
    v0 = 34.0
    s_b = braking_distance_m(lim, v0)
    w_m, (f_lo, f_hi), (y_lo, y_hi) = compression(lim, v0)
    s = np.linspace(0.0, s_b, 20001)
    ds = s[1] - s[0]
    v2 = np.maximum(lim.v_min_mps**2, v0**2 - 2 * 2.0 * s)
    k_l = np.minimum(1 / 60.0, 2.5 / v2)
    k_r = np.minimum(1 / 60.0, 4.5 / v2)
    k_f = max(k_l[-1], k_r[-1])
    w = 1 - np.maximum(k_l, k_r) / k_f
    assert w_m <= float(np.trapezoid(w, s)) + 1e-9
    rng = np.random.default_rng(3)
    seen_y = []
    for trial in range(400):
        n_seg = int(rng.integers(1, 6)) if trial > 1 else 1
        cuts = np.sort(rng.uniform(0, s_b, n_seg - 1)) if n_seg > 1 else np.array([])
        kinds = rng.integers(-1, 2, n_seg) if trial > 1 else np.array([trial * 2 - 1])  # first two: hard L, hard R
        seg = np.searchsorted(cuts, s)
        rate = np.where(kinds[seg] > 0, k_r, np.where(kinds[seg] < 0, -k_l, 0.0))
        theta = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * ds)])
        f = float(np.trapezoid(w * np.cos(theta), s))
        y = float(np.trapezoid(w * np.sin(theta), s))
        assert f_lo - 1e-6 <= f <= f_hi + 1e-6
        assert y_lo - 1e-6 <= y <= y_hi + 1e-6
        seen_y.append(y)
    # the rectangle is not loose beyond Riemann error either way (the hard turns reach its sides)
    assert max(seen_y) >= y_hi * 0.98 and min(seen_y) <= y_lo * 0.98


def test_the_batched_circle_search_matches_the_single_start_one() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        start = rng.uniform(-800, 800, 2)
        heading = float(rng.uniform(-math.pi, math.pi))
        centre = rng.uniform(-800, 800, 2)
        radius, turn = float(rng.uniform(150, 600)), float(rng.uniform(100, 400))
        d = str(rng.choice(["cw", "ccw"]))
        one = shortest_path_to_circle(start, heading, centre, radius, d, turn).length_m  # type: ignore[arg-type]
        assert min_length_to_circle(start[None, :], heading, centre, radius, d, turn) == pytest.approx(one, abs=1e-3)


def _fly(
    limits: VehicleLimits, v0: float, heading: float, segments: list[tuple[float, float, int]], dt: float
) -> tuple[np.ndarray, np.ndarray, float, bool]:
    """Fly (along, turn, steps) commands, saturated by the shared dynamics; returns the end state, the flown
    length (m) and whether the limits held at 21 points of every step (body box, speed, curvature; the bound
    needs them along the whole path)."""
    p = np.zeros(2)
    v = v0 * np.array([math.cos(heading), math.sin(heading)])
    length, ok = 0.0, True
    ax_lo, ax_hi = limits.accel_body_x_mps2
    ay_lo, ay_hi = limits.accel_body_y_mps2
    for along, turn, steps in segments:
        for _ in range(steps):
            s = float(np.hypot(*v))
            t = v / s
            a = saturate_accel(v, 100.0 * (along * t + turn * np.array([-t[1], t[0]])), limits, dt)
            # 5 % inside the box: the velocity turns during the step, which moves a held NED acceleration
            # across the body axes (braking while turning would leave the lateral box late in the step)
            a_along, a_right = body_from_ned(v, a)
            a = ned_from_body(v, 0.95 * float(a_along), 0.95 * float(a_right))
            frac = np.linspace(0.0, 1.0, 21)
            w = v[None, :] + (dt * frac)[:, None] * a[None, :]
            sw = np.hypot(w[:, 0], w[:, 1])
            length += float(np.sum(0.5 * (sw[1:] + sw[:-1]) * np.diff(dt * frac)))
            a_x = (w @ a) / sw  # along the velocity at each point of the step
            a_y = (w[:, 0] * a[1] - w[:, 1] * a[0]) / sw  # to its right
            tol = 1e-9
            ok &= bool(np.all(a_x >= ax_lo * (1 + tol)) and np.all(a_x <= ax_hi * (1 + tol)))
            ok &= bool(np.all(a_y >= ay_lo * (1 + tol)) and np.all(a_y <= ay_hi * (1 + tol)))
            ok &= bool(np.all(sw >= limits.v_min_mps * (1 - tol)) and np.all(sw <= limits.v_max_mps * (1 + tol)))
            if limits.r_min_m > 0.0:
                ok &= bool(np.all(np.abs(a_y) / sw**2 <= (1 + tol) / limits.r_min_m))
            p, v = zoh_step(p, v, a, dt)
    return p, v, length, ok


def _circle_at_end(limits: VehicleLimits, p: np.ndarray, v: np.ndarray, direction: str, scale: float) -> TargetCircle:
    """The circle of ``scale`` x the turn radius tangent to the velocity at ``p`` in ``direction``."""
    t = v / float(np.hypot(*v))
    side = np.array([-t[1], t[0]]) if direction == "cw" else np.array([t[1], -t[0]])  # the centre's side
    radius = limits.turn_radius_m * scale
    centre = p + radius * side
    return TargetCircle(north_m=float(centre[0]), east_m=float(centre[1]), radius_m=radius, direction=direction)  # type: ignore[arg-type]


def test_brute_force_every_brake_and_turn_word_is_at_least_the_bound() -> None:
    # exhaustive small case: a fast start brakes as hard as it can while it turns at the tightest it may
    # (the agile paths the bound relaxes), then a straight and a last turn; the circle is put where each ends,
    # tangent, so each flown path is a feasible transfer that the bound may never exceed
    lim = _limits(v_max_mps=36.0, accel_body_y_mps2=(-3.0, 4.5), r_min_m=80.0)
    start = StartState(north_m=0.0, east_m=0.0, v_north_mps=35.0, v_east_mps=0.0)
    checked, raised = 0, 0
    for first in (-1.0, 1.0):
        for n1 in (5, 15, 30):
            for n2 in (0, 10, 40):
                for last in (-1.0, 1.0):
                    for n3 in (5, 20):
                        segs = [(-1.0, first, n1), (0.0, 0.0, n2), (-1.0, last, n3)]
                        p, v, flown, ok = _fly(lim, 35.0, 0.0, segs, 0.25)
                        if not ok:
                            continue
                        d = "cw" if last > 0 else "ccw"
                        sc = Scenario(start=start, circle=_circle_at_end(lim, p, v, d, 1.3), limits=lim)
                        bound = lower_bound_m(sc, [d])  # type: ignore[list-item]
                        assert bound <= flown * (1 + 1e-6) + 1e-6, (segs, bound, flown)
                        checked += 1
                        c = sc.circle
                        old = shortest_path_to_circle(
                            (0.0, 0.0), 0.0, c.centre_ne, c.radius_m, d, lim.bound_turn_radius_m
                        )  # type: ignore[arg-type]
                        raised += bound > old.length_m + 1.0
    assert checked >= 60  # the limits held for nearly every word
    # the circle tangent at a word's end is often joined sooner elsewhere, so the bound sits well below most of
    # these lengths; but the fast-start term must be at work, above the v_min bound on most words
    assert raised >= checked // 2


@st.composite
def braking_transfers(draw: st.DrawFn) -> tuple[Scenario, float]:
    """A fast start flies random along-track and turn commands (braking included), saturated by the shared
    dynamics; the circle is then put where it ends, tangent. Returns (scenario, flown length m)."""
    v_min = draw(st.floats(10.0, 25.0))
    limits = VehicleLimits(
        v_min_mps=v_min,
        v_max_mps=v_min * draw(st.floats(1.3, 2.0)),
        accel_body_x_mps2=(-draw(st.floats(1.5, 5.0)), draw(st.floats(1.5, 5.0))),
        accel_body_y_mps2=(-draw(st.floats(1.5, 5.0)), draw(st.floats(1.5, 5.0))),
        r_min_m=draw(st.floats(0.0, 250.0)),
    )
    return flown_transfer(draw, limits, v_min * 1.05, [-1.0, 0.0, 1.0])


def flown_transfer(
    draw: st.DrawFn, limits: VehicleLimits, v0_lo_mps: float, first_turns: list[float]
) -> tuple[Scenario, float]:
    """A start between ``v0_lo_mps`` and v_max that brakes hard while turning (one of ``first_turns``), then
    flies up to three random commands; the circle is put where it ends, tangent. Returns (scenario, flown m)."""
    v0 = draw(st.floats(v0_lo_mps, limits.v_max_mps))
    heading = draw(st.floats(-math.pi, math.pi))
    dt = draw(st.floats(0.1, 0.5))
    first = (-1.0, draw(st.sampled_from(first_turns)), draw(st.integers(1, 80)))  # brake hard and turn
    rest = draw(
        st.lists(
            st.tuples(st.sampled_from([-1.0, -0.3, 0.0, 0.5]), st.sampled_from([-1.0, 0.0, 1.0]), st.integers(1, 100)),
            max_size=3,
        )
    )
    p, v, flown, ok = _fly(limits, v0, heading, [first, *rest], dt)
    assume(ok)
    direction = draw(st.sampled_from(["cw", "ccw"]))
    circle = _circle_at_end(limits, p, v, direction, draw(st.floats(1.0, 3.0)))
    start = StartState(north_m=0.0, east_m=0.0, v_north_mps=v0 * math.cos(heading), v_east_mps=v0 * math.sin(heading))
    return Scenario(start=start, circle=circle, limits=limits), flown


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(braking_transfers())
def test_the_bound_never_exceeds_a_braking_path_flown_with_feasible_controls(case: tuple[Scenario, float]) -> None:
    sc, flown_m = case
    bound = lower_bound_m(sc, [sc.circle.direction])  # type: ignore[list-item]
    assert bound <= flown_m * (1 + 1e-6) + 1e-6, (bound, flown_m)


def test_a_fast_start_next_to_the_circle_is_not_bounded_by_a_loop() -> None:
    # found by the property test above: one braking step turning left, 5.4 m, onto a cw circle that the start is
    # 0.2 m outside of; the bound for a transfer shorter than the braking distance (85 m), searching at the
    # radius the start speed allows (294 m > the circle's 96 m), once found no such short join and claimed 10.6 m
    lim = _limits(v_min_mps=12.0, v_max_mps=24.0, accel_body_x_mps2=(-2.0, 2.0), accel_body_y_mps2=(-1.5, 1.5))
    p, v, flown, ok = _fly(lim, 22.0, 0.0, [(-1.0, -1.0, 1)], 0.25)
    assert ok and 5.0 < flown < 5.6
    start = StartState(north_m=0.0, east_m=0.0, v_north_mps=22.0, v_east_mps=0.0)
    sc = Scenario(start=start, circle=_circle_at_end(lim, p, v, "cw", 1.0), limits=lim)
    assert lower_bound_m(sc, ["cw"]) <= flown
