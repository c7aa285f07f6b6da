"""Plan geometry of the path-indexed executors: sampling, projection, the circle, against hand-computed answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.service._executors._path import project, project_circle, sample_segment
from companion.service._schedule import PlanSegment


def straight(v_n: float = 20.0, v_e: float = 0.0, n: int = 10, dt: float = 1.0, t0: float = 0.0) -> PlanSegment:
    t = np.arange(n + 1) * dt
    p = np.stack([v_n * t, v_e * t], axis=1)
    v = np.tile([v_n, v_e], (n + 1, 1)).astype(float)
    return PlanSegment(t0, t, p, v, np.zeros((n + 1, 2)), -100.0)


def arc(radius: float = 500.0, speed: float = 20.0, turn: str = "cw", n: int = 100, dt: float = 0.5) -> PlanSegment:
    """A circle arc from (0, 0) heading north, sampled from the analytic circle (centre east for cw)."""
    sign = 1.0 if turn == "cw" else -1.0
    w = sign * speed / radius
    t = np.arange(n + 1) * dt
    psi = w * t
    pn = (speed / w) * np.sin(psi)
    pe = -(speed / w) * (np.cos(psi) - 1.0)
    v = np.stack([speed * np.cos(psi), speed * np.sin(psi)], axis=1)
    a = np.stack([-speed * w * np.sin(psi), speed * w * np.cos(psi)], axis=1)
    return PlanSegment(0.0, t, np.stack([pn, pe], axis=1), v, a, -100.0)


# ------------------------------------------------------------------------------------------------ sampling


def test_a_straight_plan_has_its_length_no_curvature_and_one_tangent() -> None:
    path = sample_segment(straight(20.0, 0.0, n=10))
    assert path.length_m == pytest.approx(200.0, abs=1e-9)
    assert np.allclose(path.kappa_inv_m, 0.0)
    assert np.allclose(path.tangent_ne, [1.0, 0.0])
    assert path.t_s[0] == 0.0 and path.t_s[-1] == pytest.approx(10.0)


def test_an_arc_has_curvature_one_over_r_signed_by_the_turn() -> None:
    # 100 steps of 0.5 s at 20 m/s: 1000 m of a 500 m circle (about 115 degrees)
    cw = sample_segment(arc(500.0, 20.0, "cw"))
    ccw = sample_segment(arc(500.0, 20.0, "ccw"))
    # inside a step the ZOH velocity v_k + a tau grows to v sqrt(1 + (w tau)^2), w tau <= 0.02: kappa within 0.06 %
    assert np.allclose(cw.kappa_inv_m, 1.0 / 500.0, rtol=6e-4)
    assert np.allclose(ccw.kappa_inv_m, -1.0 / 500.0, rtol=6e-4)
    # the ZOH model is not exactly the circle: the chord sum is within a metre of 20 m/s * 50 s
    assert cw.length_m == pytest.approx(1000.0, abs=1.0)


# ------------------------------------------------------------------------------------------------ projection


def test_projection_onto_a_straight_path_by_hand() -> None:
    path = sample_segment(straight(20.0, 0.0, n=5))  # north from (0, 0) to (100, 0)
    right = project(path, (30.0, 5.0))
    assert right.s_m == pytest.approx(30.0) and right.cross_track_m == pytest.approx(5.0)
    assert right.position_ne_m == pytest.approx((30.0, 0.0))
    assert right.course_rad == pytest.approx(0.0)
    left = project(path, (30.0, -5.0))
    assert left.cross_track_m == pytest.approx(-5.0)
    before = project(path, (-10.0, 3.0))
    assert before.s_m == 0.0 and before.cross_track_m == pytest.approx(3.0)
    past = project(path, (120.0, -2.0), s_hint_m=90.0)
    assert past.s_m == pytest.approx(100.0) and past.cross_track_m == pytest.approx(-2.0)


def test_projection_interpolates_the_time_the_plan_put_there() -> None:
    path = sample_segment(straight(20.0, 0.0, n=5, t0=100.0))
    assert project(path, (30.0, 1.0)).t_s == pytest.approx(101.5)


def test_the_window_keeps_progress_from_jumping_to_a_nearby_part_of_the_path() -> None:
    # north 100 m, a 10 m half-turn to the right, then south 100 m at 20 m east: a hairpin
    north = straight(20.0, 0.0, n=5)
    turn = arc(10.0, 20.0, "cw", n=20, dt=math.pi * 10.0 / 20.0 / 20.0)
    p = np.vstack(
        [
            north.p_ne_m[:-1],
            turn.p_ne_m[:-1] + np.array([100.0, 0.0]),
            np.stack([100.0 - 20.0 * np.arange(6), np.full(6, 20.0)], axis=1),
        ]
    )
    seg = PlanSegment(0.0, np.arange(len(p)) * 1.0, p, np.gradient(p, axis=0), np.zeros_like(p), -100.0)
    path = sample_segment(seg, substeps=1)
    q = (50.0, 12.0)  # 12 m right of the way out, 8 m left of the way back
    assert project(path, q, s_hint_m=45.0, ahead_m=40.0).s_m == pytest.approx(50.0, abs=0.5)
    assert project(path, q, s_hint_m=0.0, ahead_m=1000.0).s_m > 150.0  # no window: the nearer way back


def test_projection_onto_the_circle_by_hand() -> None:
    cw = project_circle((0.0, 0.0), 100.0, "cw", (110.0, 0.0), speed_mps=20.0)
    assert cw.position_ne_m == pytest.approx((100.0, 0.0))
    assert cw.tangent_ne == pytest.approx((0.0, 1.0))  # north of the centre, cw: flying east
    assert cw.cross_track_m == pytest.approx(-10.0)  # outside a cw circle is left of the track
    assert cw.kappa_inv_m == pytest.approx(0.01)
    ccw = project_circle((0.0, 0.0), 100.0, "ccw", (0.0, 90.0), speed_mps=20.0)
    assert ccw.position_ne_m == pytest.approx((0.0, 100.0))
    assert ccw.tangent_ne == pytest.approx((1.0, 0.0))  # east of the centre, ccw: flying north
    assert ccw.cross_track_m == pytest.approx(-10.0)  # inside a ccw circle is left of the track
    assert ccw.kappa_inv_m == pytest.approx(-0.01)
    with pytest.raises(ValueError, match="radius"):
        project_circle((0.0, 0.0), 0.0, "cw", (1.0, 0.0), speed_mps=1.0)


@settings(max_examples=60, deadline=None)
@given(qn=st.floats(-600, 1200), qe=st.floats(-100, 900))
def test_the_projection_is_the_nearest_point_of_the_path(qn: float, qe: float) -> None:
    path = sample_segment(arc(500.0, 20.0, "cw"))
    pt = project(path, (qn, qe), s_hint_m=0.0, back_m=1e9, ahead_m=1e9)
    d = math.hypot(qn - pt.position_ne_m[0], qe - pt.position_ne_m[1])
    # no vertex is nearer (the chord between vertices can only be nearer than both of its ends)
    assert d <= float(np.min(np.hypot(path.p_ne_m[:, 0] - qn, path.p_ne_m[:, 1] - qe))) + 1e-9
    if 0.0 < pt.s_m < path.length_m:  # inside: the error is all cross-track
        assert abs(pt.cross_track_m) == pytest.approx(d, rel=1e-4, abs=1e-3)  # (tangent vs chord)


@settings(max_examples=40, deadline=None)
@given(offsets=st.lists(st.floats(-20.0, 20.0), min_size=30, max_size=30))
def test_progress_of_an_aircraft_flying_along_the_path_never_goes_back(offsets: list[float]) -> None:
    path = sample_segment(arc(500.0, 20.0, "ccw"))
    s_prev = 0.0
    for i, off in enumerate(offsets):
        p = path.point_at(i * 30.0)
        n_right = (-p.tangent_ne[1], p.tangent_ne[0])
        q = (p.position_ne_m[0] + off * n_right[0], p.position_ne_m[1] + off * n_right[1])
        pt = project(path, q, s_hint_m=s_prev)
        assert pt.s_m >= s_prev - 1e-6
        assert pt.cross_track_m == pytest.approx(off, abs=0.5)  # the arc bends: off the normal by the sagitta
        s_prev = pt.s_m
