"""The per-side lower bound (:mod:`companion.planner._bound_side`): hand values, the classic words, brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.dynamics import VehicleLimits
from companion.planner import Scenario, StartState, TargetCircle
from companion.planner._bound import lower_bound_m
from companion.planner._bound_side import side_lengths_to_circle, side_radii_m, side_word_lengths
from companion.planner._bound_start import compression
from companion.planner.dubins import dubins_path, shortest_path_to_circle


def _words_ned(p0: tuple[float, float], h0: float, p1: tuple[float, float], h1: float, r_l: float, r_r: float) -> float:
    """``side_word_lengths`` between two NED poses (north, east; headings from north towards east)."""
    return float(
        side_word_lengths(
            np.array(p0[1]),
            np.array(p0[0]),
            math.pi / 2 - h0,
            np.array(p1[1]),
            np.array(p1[0]),
            np.array(math.pi / 2 - h1),
            r_l,
            r_r,
        )
    )


def _fly(h0: float, segments: list[tuple[float, float]]) -> tuple[float, float, float, float]:
    """Exact arcs and straights from the origin (NED): ``segments`` of (curvature 1/m, right positive; length m).
    Returns (north, east, heading, length)."""
    n = e = 0.0
    h, length = h0, 0.0
    for kappa, s in segments:
        if kappa == 0.0:
            n, e = n + s * math.cos(h), e + s * math.sin(h)
        else:
            h2 = h + kappa * s
            n += (math.sin(h2) - math.sin(h)) / kappa
            e += (math.cos(h) - math.cos(h2)) / kappa
            h = h2
        length += s
    return n, e, h, length


def test_the_radii_per_side_by_hand() -> None:
    # v_min 20 m/s: 400 / 2 = 200 m to the left, 400 / 4 = 100 m to the right, never below r_min
    assert side_radii_m(20.0, (-2.0, 4.0), 0.0) == (200.0, 100.0)
    assert side_radii_m(20.0, (-2.0, 4.0), 150.0) == (200.0, 150.0)


def test_a_quarter_turn_each_way_by_hand() -> None:
    # heading north from the origin; a quarter turn left ends at (r_L, -r_L) heading west, right at (r_R, r_R)
    # heading east: r pi / 2 each, the weak side's radius for the left turn
    r_l, r_r = 200.0, 100.0
    assert _words_ned((0, 0), 0.0, (r_l, -r_l), -math.pi / 2, r_l, r_r) == pytest.approx(r_l * math.pi / 2, rel=1e-9)
    assert _words_ned((0, 0), 0.0, (r_r, r_r), math.pi / 2, r_l, r_r) == pytest.approx(r_r * math.pi / 2, rel=1e-9)
    # a straight: its own length
    assert _words_ned((0, 0), 0.3, (50 * math.cos(0.3), 50 * math.sin(0.3)), 0.3, r_l, r_r) == pytest.approx(50.0)


def test_equal_radii_give_the_classic_dubins_words() -> None:
    rng = np.random.default_rng(7)
    for _ in range(300):
        p0, p1 = rng.uniform(-400, 400, 2), rng.uniform(-400, 400, 2)
        h0, h1, r = rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi), rng.uniform(30, 300)
        expected = dubins_path(p0, h0, p1, h1, r).length_m
        assert _words_ned(tuple(p0), h0, tuple(p1), h1, r, r) == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_brute_force_no_path_of_the_class_is_shorter_than_the_words_or_the_cap() -> None:
    # random arcs (each side at its own tightest radius or wider) and straights, up to six pieces: every such
    # path ends at some pose; the bound between the two poses may never exceed the path's length
    rng = np.random.default_rng(11)
    tight = 0
    for _ in range(4000):
        r_l, r_r = rng.uniform(40, 300, 2)
        h0 = rng.uniform(-math.pi, math.pi)
        segments = []
        for _ in range(int(rng.integers(1, 7))):
            kind = int(rng.integers(0, 3))
            widen = 1.0 if rng.random() < 0.6 else rng.uniform(0.1, 1.0)
            kappa = (-widen / r_l, widen / r_r, 0.0)[kind]
            segments.append((kappa, rng.uniform(0.0, 1.6) * (r_l, r_r, 200.0)[kind]))
        n, e, h, length = _fly(h0, segments)
        bound = min(_words_ned((0, 0), h0, (n, e), h, r_l, r_r), math.pi * (r_l + r_r))
        assert bound <= length * (1 + 1e-9) + 1e-9, (segments, r_l, r_r, bound, length)
        tight += bound >= length * (1 - 1e-9) - 1e-9
    assert tight >= 400  # and it is the path's own length often (a single arc, a short CSC)


@settings(max_examples=150, deadline=None)
@given(
    st.floats(30.0, 300.0),
    st.floats(30.0, 300.0),
    st.floats(-math.pi, math.pi),
    st.lists(st.tuples(st.sampled_from([-1.0, 0.0, 1.0]), st.floats(0.0, 1.5)), min_size=1, max_size=5),
    st.sampled_from(["cw", "ccw"]),
    st.floats(1.0, 3.0),
)
def test_the_bound_to_a_circle_never_exceeds_a_path_of_the_class(
    r_l: float, r_r: float, h0: float, pieces: list[tuple[float, float]], direction: str, scale: float
) -> None:
    # the circle is put where the path ends, tangent to it in ``direction``: the path is a transfer of the class
    segments = [(turn / (r_r if turn > 0 else r_l) if turn else 0.0, frac * 250.0) for turn, frac in pieces]
    n, e, h, length = _fly(h0, segments)
    radius = scale * max(r_l, r_r)
    side = math.pi / 2 if direction == "cw" else -math.pi / 2  # the centre lies to the right of a cw arrival
    centre = np.array([n + radius * math.cos(h + side), e + radius * math.sin(h + side)])
    bound = side_lengths_to_circle(np.zeros((1, 2)), h0, centre, radius, direction, r_l, r_r)
    assert bound <= length * (1 + 1e-9) + 1e-6, (bound, length)


def _limits(**kw: object) -> VehicleLimits:
    base: dict[str, object] = {
        "v_min_mps": 20.0,
        "v_max_mps": 40.0,
        "accel_body_x_mps2": (-2.0, 3.0),
        "accel_body_y_mps2": (-2.0, 4.0),  # 200 m to the left, 100 m to the right at v_min
        "r_min_m": 0.0,
    }
    base.update(kw)
    return VehicleLimits(**base)  # type: ignore[arg-type]


def test_a_transfer_that_must_turn_the_weak_way_is_bounded_at_its_radius() -> None:
    # heading north at v_min; the circle is put where a left quarter turn at the weak side's 200 m ends, tangent
    # (ccw), so that turn is a feasible transfer of 314.2 m. The symmetric bound turns at 100 m both ways; the
    # per-side bound must lie between it and the flown turn, and well above it
    lim = _limits()
    n, e, h, flown = _fly(0.0, [(-1.0 / 200.0, 200.0 * math.pi / 2)])
    radius = 300.0
    centre = (n + radius * math.cos(h - math.pi / 2), e + radius * math.sin(h - math.pi / 2))
    circle = TargetCircle(north_m=centre[0], east_m=centre[1], radius_m=radius, direction="ccw")
    sc = Scenario(
        start=StartState(north_m=0.0, east_m=0.0, v_north_mps=20.0, v_east_mps=0.0), circle=circle, limits=lim
    )
    symmetric = shortest_path_to_circle((0.0, 0.0), 0.0, circle.centre_ne, radius, "ccw", 100.0).length_m
    bound = lower_bound_m(sc, ["ccw"])
    assert bound <= flown * (1 + 1e-9)
    assert bound > symmetric * 1.05, (bound, symmetric, flown)


def test_the_per_side_compression_by_hand() -> None:
    # r_min = 0: both sides' ratios are v_min^2 / V(s)^2, so the per-side W is the symmetric one,
    # s_b - v_min^2 / (2 b) ln(v0^2 / v_min^2) = 43.91 m for v0 30 m/s, b 2 m/s^2
    exact = 125.0 - 400.0 / 4.0 * math.log(900.0 / 400.0)
    w_m = compression(_limits(), 30.0, per_side=True)[0]
    assert exact * (1 - 5e-3) <= w_m <= exact
    # r_min 150 m binds the right side at every speed below 24.5 m/s, so only the left side's ratio grows:
    # the per-side ratio max(K_L / K_L(s_b), K_R / K_R(s_b)) is 1 once the right side is at r_min, W smaller
    w_r = compression(_limits(r_min_m=150.0), 30.0, per_side=True)[0]
    assert 0.0 < w_r < w_m


@pytest.mark.parametrize(("seed", "index"), [(3, 92), (2, 160)])
def test_plans_that_turn_the_weak_way_are_certified_and_never_beat_the_bound(seed: int, index: int) -> None:
    # bench plans that must turn towards the weak side (3-92: 232 m left, 179 m right at v_min; 2-160: 272 m
    # left, 214 m right): 3.1 % and 4.9 % above the symmetric bound, a path of the class like any other
    from companion.planner import path_length_m, plan_transfer
    from companion.planner.scenarios import random_scenarios

    sc = random_scenarios(index + 1, seed)[index]
    plan = plan_transfer(sc)
    assert plan.ok and plan.samples is not None and plan.lower_bound_m is not None and plan.gap is not None
    lim, c = sc.limits, sc.circle
    r_sym = lim.bound_turn_radius_m
    dirs = ["cw", "ccw"] if c.direction == "either" else [c.direction]
    symmetric = min(
        shortest_path_to_circle(sc.start.position_ne, sc.start.heading_rad, c.centre_ne, c.radius_m, d, r_sym).length_m
        for d in dirs
    )
    assert plan.lower_bound_m > symmetric * 1.02
    # the plan may turn up to 1 % tighter between samples (check.py); never more than that below the bound
    assert path_length_m(plan.samples) >= plan.lower_bound_m * (1 - 0.005)
    assert plan.gap <= 0.01
