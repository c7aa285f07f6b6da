"""The mission model: paired, seeded draws; closed-loop flight; the visibility indices in cases known by hand."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from companion.study._field import Building, UrbanField, generate_field
from companion.study._mission import MissionConfig, draw_run, fly_mission, run_pair
from companion.study._target import TargetWalk, walk_target

SHORT = MissionConfig(duration_s=20.0)  # two plans per mission


def test_a_run_depends_only_on_seed_and_index() -> None:
    a = run_pair(SHORT, 7, 3)
    run_pair(SHORT, 7, 2)  # something else computed in between changes nothing
    b = run_pair(SHORT, 7, 3)
    for m in ("distance", "switching"):
        ra, rb = a.results[m], b.results[m]
        assert (ra.rho_uav, ra.rho_target, ra.cost_kinds, ra.statuses) == (
            rb.rho_uav,
            rb.rho_target,
            rb.cost_kinds,
            rb.statuses,
        )
    d1, d2 = draw_run(SHORT, 7, 3), draw_run(SHORT, 7, 4)
    assert not np.array_equal(d1.start_pos_ne, d2.start_pos_ne)


def test_both_methods_fly_the_same_draws_and_plan_every_update() -> None:
    pair = run_pair(SHORT, 11, 0, trace=True)
    assert pair.draws is not None
    dist, sw = pair.results["distance"], pair.results["switching"]
    assert dist.n_plans == sw.n_plans == 2  # 20 s, a plan every 10 s
    assert set(dist.cost_kinds) == {"distance"}
    assert set(sw.cost_kinds) <= {"time", "distance", "speed"}
    assert dist.path_ne is not None and sw.path_ne is not None
    assert np.array_equal(dist.path_ne[0], sw.path_ne[0])  # same start
    again = fly_mission(SHORT, pair.draws, "distance")
    assert again.rho_uav == dist.rho_uav and again.cost_kinds == dist.cost_kinds


def test_open_ground_and_a_wide_cone_sees_every_second() -> None:
    """No buildings, and a cone of 80 deg (200 tan 80 = 1134 m) wider than the UAV ever gets from the target
    (it starts 500 m away and joins a 500 m circle): rho_vis^UAV = 1. A 1 deg cone (3.5 m) never sees: 0."""
    cfg = replace(
        SHORT, start_distance_m=(500.0, 500.0), camera_half_angle_rad=math.radians(80.0), target_detection_range_m=1e4
    )
    fld = UrbanField(())
    draws = draw_run(cfg, 3, 0, fld)
    res = fly_mission(cfg, draws, "distance", trace=True)
    assert res.path_ne is not None
    steps = round(cfg.visibility_period_s / cfg.sim_dt_s)
    horiz = np.hypot(*(res.path_ne[steps::steps] - draws.target.pos_ne[1:]).T)
    assert horiz.max() < 1134.0
    assert res.rho_uav == 1.0 and res.rho_target == 1.0
    narrow = fly_mission(replace(cfg, camera_half_angle_rad=math.radians(1.0)), draws, "distance")
    assert narrow.rho_uav == 0.0 and narrow.rho_target == 1.0


def test_a_wall_of_towers_hides_everything() -> None:
    """Towers of 250 m, above the UAV's 200 m, fill the field except the target's street: no line of sight."""
    cfg = replace(SHORT, start_distance_m=(900.0, 900.0))
    fld = generate_field(np.random.default_rng(0), replace(cfg.city, height_range_m=(250.0, 250.0), empty_share=0.0))
    res = fly_mission(cfg, draw_run(cfg, 5, 0, fld), "distance")
    assert res.rho_uav == 0.0 and res.rho_target == 0.0


def test_closed_loop_flies_the_plan_onto_the_circle() -> None:
    """One plan from 500 m away (under 60 s of flight), then the orbit: the UAV ends on the circle."""
    cfg = replace(MissionConfig(), duration_s=90.0, update_period_s=90.0, start_distance_m=(500.0, 500.0))
    res = fly_mission(cfg, draw_run(cfg, 2, 0, UrbanField(())), "distance", trace=True)
    assert res.n_plans == 1 and res.statuses[0] in ("optimal", "feasible")
    draws = draw_run(cfg, 2, 0, UrbanField(()))
    assert res.path_ne is not None
    err = abs(float(np.hypot(*(res.path_ne[-1] - draws.circles[0].centre_ne))) - draws.circles[0].radius_m)
    assert err < 5.0


def test_street_walk_stays_on_the_streets() -> None:
    fld = generate_field(np.random.default_rng(1))
    path = walk_target(np.random.default_rng(2), fld, TargetWalk(), 300.0)
    pitch = fld.street_pitch_m
    assert pitch is not None
    on_street = np.isclose(np.mod(path.pos_ne + pitch / 2, pitch), pitch / 2, atol=1e-6)
    assert np.all(on_street.any(axis=1))  # on a north-south or an east-west centreline
    speeds = np.hypot(*path.vel_ne.T)
    assert speeds.min() >= 2.0 and speeds.max() <= 5.0
    step = np.hypot(*np.diff(path.pos_ne, axis=0).T)
    assert step.max() <= 5.0 + 1e-9
    assert not fld.inside_building(path.pos_ne).any()


def test_free_walk_never_enters_a_building() -> None:
    blocks = tuple(
        Building(np.array([[n, e], [n + 30, e], [n + 30, e + 30], [n, e + 30]], dtype=float), 20.0)
        for n in range(-200, 200, 50)
        for e in range(-200, 200, 50)
        if (n, e) != (0, 0)
    )
    fld = UrbanField(blocks)  # no street pitch: free-space walk from a clear start
    path = walk_target(np.random.default_rng(3), fld, TargetWalk(), 300.0, start_ne=np.array([40.0, 40.0]))
    assert not fld.inside_building(path.pos_ne).any()
    assert np.hypot(*np.diff(path.pos_ne, axis=0).T).max() <= 5.0 + 1e-9


def test_a_switching_plan_taken_from_the_distance_mission_is_the_plan_it_would_solve() -> None:
    reused = 0
    for run in range(3):
        pair = run_pair(SHORT, 11, run, trace=True)
        assert pair.draws is not None
        sw = pair.results["switching"]
        assert pair.results["distance"].reused == (False, False)  # the distance mission solves every plan
        reused += sum(sw.reused)
        # the same mission with every plan solved: the same flight to the last bit
        solved = fly_mission(SHORT, pair.draws, "switching", trace=True)
        assert solved.reused == (False, False)
        assert (solved.cost_kinds, solved.statuses, solved.rho_uav, solved.rho_target) == (
            sw.cost_kinds,
            sw.statuses,
            sw.rho_uav,
            sw.rho_target,
        )
        assert solved.path_ne is not None and sw.path_ne is not None
        assert np.array_equal(solved.path_ne, sw.path_ne)
        # only a plan the rule solved with the distance cost, while both missions were still on the same states
        for k, r in enumerate(sw.reused):
            assert not r or (sw.cost_kinds[k] == "distance" and all(c == "distance" for c in sw.cost_kinds[:k]))
    assert reused > 0  # the case is exercised
