"""The per-side warm path (companion.planner._warm_side): as long as the per-side bound, flyable, tangent on arrival.

Expected values come from independent constructions: the per-side bound's word lengths
(:mod:`companion.planner._bound_side`, proved there), the classic Dubins path for equal radii, and the path's own
sampled geometry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.planner._bound_side import side_lengths_to_circle
from companion.planner._warm_side import side_path_to_circle
from companion.planner.dubins import shortest_path_to_circle

coords = st.floats(-2000.0, 2000.0)


@settings(max_examples=60)
@given(
    n=coords, e=coords, heading=st.floats(0.0, 2 * math.pi), cn=coords, ce=coords,
    radius=st.floats(200.0, 900.0), r_left=st.floats(40.0, 300.0), r_right=st.floats(40.0, 300.0),
    direction=st.sampled_from(["cw", "ccw"]),
)  # fmt: skip
def test_the_path_is_the_per_side_shortest_and_ends_tangent_to_the_circle(
    n: float, e: float, heading: float, cn: float, ce: float, radius: float, r_left: float, r_right: float,
    direction: str,
) -> None:  # fmt: skip
    start, centre = np.array([n, e]), np.array([cn, ce])
    db = side_path_to_circle(start, heading, centre, radius, direction, r_left, r_right)
    bound = side_lengths_to_circle(start[None, :], heading, centre, radius, direction, r_left, r_right)
    if bound < math.pi * (r_left + r_right) * (1 - 1e-6):  # below pi (r_L + r_R) the bound is a word's length
        assert db.length_m == pytest.approx(bound, rel=1e-4, abs=1e-3)
    else:
        assert db.length_m >= bound * (1 - 1e-6)
    # the path's own geometry: it starts at the pose, turns each way at that side's radius, ends on the circle
    # tangent to it in the asked direction
    s = np.linspace(0.0, db.length_m, 2001)
    pos, head, kappa = db.path.sample(s)
    assert pos[0] == pytest.approx(start) and head[0] == pytest.approx(heading % (2 * math.pi), abs=1e-9)
    assert set(np.round(kappa[kappa > 0] * r_right, 9)) <= {1.0}
    assert set(np.round(-kappa[kappa < 0] * r_left, 9)) <= {1.0}
    offset = pos[-1] - centre
    assert float(np.hypot(*offset)) == pytest.approx(radius, abs=1e-3)
    tangent = np.array([math.cos(head[-1]), math.sin(head[-1])])
    cross = offset[0] * tangent[1] - offset[1] * tangent[0]  # > 0: cw seen from above (NED)
    assert abs(float(offset @ tangent)) <= 1e-3 * radius
    assert (cross > 0) == (direction == "cw")


def test_with_equal_radii_it_is_the_dubins_path() -> None:
    rng = np.random.default_rng(7)
    for _ in range(40):
        start, centre = rng.uniform(-1500, 1500, 2), rng.uniform(-1500, 1500, 2)
        heading, radius, r = rng.uniform(0, 2 * math.pi), rng.uniform(200, 800), rng.uniform(40, 300)
        for direction in ("cw", "ccw"):
            side = side_path_to_circle(start, heading, centre, radius, direction, r, r)
            dubins = shortest_path_to_circle(start, heading, centre, radius, direction, r)
            assert side.length_m == pytest.approx(dubins.length_m, rel=1e-6, abs=1e-6)


def test_the_shortest_path_to_a_circle_is_kept_and_given_again_for_the_same_arguments() -> None:
    from companion.planner.dubins import clear_path_cache

    clear_path_cache()
    args = (np.array([100.0, -50.0]), 0.3, np.array([900.0, 700.0]), 400.0, "cw", 150.0)
    first = shortest_path_to_circle(*args)  # type: ignore[arg-type]
    assert shortest_path_to_circle(*args) is first  # type: ignore[arg-type]
    # the same values as lists are the same arguments; another radius is another path
    assert shortest_path_to_circle([100.0, -50.0], 0.3, [900.0, 700.0], 400.0, "cw", 150.0) is first
    assert shortest_path_to_circle(*args[:5], 151.0) is not first  # type: ignore[arg-type]
    clear_path_cache()
    again = shortest_path_to_circle(*args)  # type: ignore[arg-type]
    assert again is not first and again == first
