"""The analytic shortest path to a circle: known answers and invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.planner.dubins import dubins_path, shortest_path_to_circle
from companion.planner.scenarios import THESIS_EXIT_ANGLES_DEG, thesis_reference, thesis_scenario

angles = st.floats(-math.pi, math.pi)
coords = st.floats(-3000.0, 3000.0)


@pytest.mark.parametrize("exit_deg", THESIS_EXIT_ANGLES_DEG)
def test_thesis_lower_bounds_match_the_project_reference_values(exit_deg: int) -> None:
    # Not the thesis' numbers: the thesis never published a lower bound. These values (0.1 m resolution) were
    # computed for this project's reference data (companion/data/thesis_scenario.json, continuous_lower_bound_m)
    # before this implementation; the test checks that the analytic sweep reproduces that earlier computation.
    sc = thesis_scenario(exit_deg)
    s = sc.start
    res = shortest_path_to_circle(
        s.position_ne, math.atan2(s.v_east_mps, s.v_north_mps), sc.circle.centre_ne, 500.0, "either", 500.0
    )
    expected = thesis_reference()["continuous_lower_bound_m"]["values"][str(exit_deg)]
    assert res.length_m == pytest.approx(expected, abs=0.06)


def test_straight_ahead_onto_tangent_is_a_straight_line() -> None:
    # heading east along north = -500 towards a circle whose south point is at (−500, 1500): tangent ccw there
    res = shortest_path_to_circle((-500.0, 0.0), math.pi / 2, (0.0, 1500.0), 500.0, "ccw", 100.0)
    assert res.length_m <= 1500.0 + 1e-6
    assert res.arrival_direction == "ccw"


def test_already_on_circle_costs_nothing() -> None:
    # on the circle's west point heading south: ccw seen from above
    res = shortest_path_to_circle((0.0, 1000.0), math.pi, (0.0, 1500.0), 500.0, "ccw", 500.0)
    assert res.length_m == pytest.approx(0.0, abs=1e-6)


@settings(max_examples=200, deadline=None)
@given(coords, coords, angles, coords, coords, angles, st.floats(50.0, 800.0))
def test_dubins_path_reaches_its_goal(
    n0: float, e0: float, h0: float, n1: float, e1: float, h1: float, r: float
) -> None:
    path = dubins_path((n0, e0), h0, (n1, e1), h1, r)
    end, heading = path.end_pose()
    assert np.allclose(end, (n1, e1), atol=1e-6 * max(1.0, r))
    assert math.cos(heading - h1) == pytest.approx(1.0, abs=1e-9)
    assert path.length_m == pytest.approx(sum(s.length_m for s in path.segments))
    _, _, kappa = path.sample(np.linspace(0.0, path.length_m, 50))
    assert np.all(np.abs(kappa) <= 1.0 / r + 1e-12)


@settings(max_examples=60, deadline=None)
@given(
    coords, coords, angles, coords, coords, st.floats(1.0, 3.0), st.floats(50.0, 500.0), st.sampled_from(["cw", "ccw"])
)
def test_shortest_path_to_circle_is_no_longer_than_any_arrival(
    n0: float, e0: float, h0: float, cn: float, ce: float, k: float, r: float, direction: str
) -> None:
    radius = k * r
    res = shortest_path_to_circle((n0, e0), h0, (cn, ce), radius, direction, r)  # type: ignore[arg-type]
    end, heading = res.path.end_pose()
    rel = end - np.array([cn, ce])
    assert float(np.hypot(*rel)) == pytest.approx(radius, abs=1e-6 * radius)
    # tangent, in the asked direction (cross(r, v) > 0 is cw in NED)
    v = np.array([math.cos(heading), math.sin(heading)])
    assert abs(float(rel @ v)) <= 1e-6 * radius
    assert (rel[0] * v[1] - rel[1] * v[0] > 0) == (direction == "cw")
    for phi in np.linspace(0, 2 * math.pi, 37):
        goal = (cn + radius * math.cos(phi), ce + radius * math.sin(phi))
        # tangent heading for the direction: cw = velocity at bearing phi + 90 deg (NED, seen from above)
        gh = phi + (math.pi / 2 if direction == "cw" else -math.pi / 2)
        assert res.length_m <= dubins_path((n0, e0), h0, goal, gh, r).length_m + 1e-6


def test_per_word_paths_start_with_the_shortest_and_each_reach_the_circle_tangent() -> None:
    import math

    from companion.planner.dubins import shortest_path_to_circle, shortest_path_to_circle_per_word

    start, heading, centre, radius, turn = (0.0, 0.0), 2.7586, (-27.0, 320.0), 361.5, 212.8
    words = shortest_path_to_circle_per_word(start, heading, centre, radius, "either", turn)
    best = shortest_path_to_circle(start, heading, centre, radius, "either", turn)
    assert words[0].length_m == pytest.approx(best.length_m, rel=1e-6)
    assert [w.length_m for w in words] == sorted(w.length_m for w in words)
    assert len({(w.arrival_direction, w.path.word) for w in words}) == len(words) >= 6
    for w in words:
        end, end_heading = w.path.end_pose()
        offset = (end[0] - centre[0], end[1] - centre[1])
        assert math.hypot(*offset) == pytest.approx(radius, abs=1e-6)
        velocity = (math.cos(end_heading), math.sin(end_heading))
        assert offset[0] * velocity[0] + offset[1] * velocity[1] == pytest.approx(0.0, abs=1e-6)  # tangent
        cw = offset[0] * velocity[1] - offset[1] * velocity[0] > 0  # NED: +z down, so > 0 is cw from above
        assert cw == (w.arrival_direction == "cw")
