"""The pure vehicle core: limits respected, planes never slow below v_min, copters hover, setpoints tracked."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.dynamics import DEFAULT_THESIS_LIMITS, body_from_ned
from companion.errors import ConfigError
from sitl_bridge.vehicle import (
    DEFAULT_COPTER_LIMITS,
    Circle,
    Idle,
    Launch,
    Setpoint,
    Track,
    VehicleConfig,
    VehicleState,
    WindModel,
    hold_circle,
    measure,
    step,
)

PLANE = VehicleConfig(kind="plane", limits=DEFAULT_THESIS_LIMITS)
COPTER = VehicleConfig(kind="copter", limits=DEFAULT_COPTER_LIMITS)


def flying_plane(speed=25.0, heading=0.0, down=-100.0):
    return VehicleState(
        position_ned_m=(0.0, 0.0, down),
        landed=False,
        velocity_air_ned_mps=(speed * math.cos(heading), speed * math.sin(heading), 0.0),
        yaw_rad=heading,
    )


def fly(state, guidance, cfg, duration_s, rng=None):
    states = [state]
    for _ in range(round(duration_s / cfg.physics_dt_s)):
        state = step(state, guidance, cfg, rng)
        states.append(state)
    return states


finite = st.floats(min_value=-2000.0, max_value=2000.0, allow_nan=False)
small = st.floats(min_value=-40.0, max_value=40.0, allow_nan=False)


@settings(max_examples=15, deadline=None)
@given(
    pn=finite,
    pe=finite,
    vn=small,
    ve=small,
    an=small,
    ae=small,
    heading=st.floats(-3.2, 3.2),
    speed=st.floats(20.0, 30.0),
)
def test_plane_stays_within_its_limits_whatever_it_is_asked(pn, pe, vn, ve, an, ae, heading, speed):
    lim = PLANE.limits
    sp = Setpoint(position_ne_m=(pn, pe), velocity_ne_mps=(vn, ve), accel_ne_mps2=(an, ae), down_m=-100.0)
    states = fly(flying_plane(speed, heading), Track(setpoint=sp), PLANE, 10.0)
    for prev, s in itertools.pairwise(states):
        v = np.array(prev.velocity_air_ned_mps[:2])
        a = np.array(s.accel_ned_mps2[:2])
        along, right = body_from_ned(v, a)
        assert lim.accel_body_x_mps2[0] - 1e-9 <= along <= lim.accel_body_x_mps2[1] + 1e-9
        assert abs(right) <= min(lim.accel_lat_max_mps2, float(v @ v) / lim.r_min_m) + 1e-9
        assert lim.v_min_mps - 1e-6 <= s.airspeed_mps <= lim.v_max_mps + 1e-3


@settings(max_examples=8, deadline=None)
@given(pn=finite, pe=finite)
def test_copter_reaches_and_holds_a_position_target(pn, pe):
    start = VehicleState(position_ned_m=(0.0, 0.0, -20.0), landed=False)
    sp = Setpoint(position_ne_m=(pn / 10, pe / 10), down_m=-20.0)
    states = fly(start, Track(setpoint=sp), COPTER, 50.0)
    end = states[-1]
    assert math.dist(end.position_ned_m[:2], sp.position_ne_m) < 0.5
    assert end.airspeed_mps < 0.2
    assert max(s.airspeed_mps for s in states) <= COPTER.limits.v_max_mps + 1e-6


def test_plane_hold_circle_passes_through_the_plane_and_is_flown():
    start = flying_plane(25.0, heading=0.3)
    circle = hold_circle(start, PLANE)
    assert math.dist(circle.centre_ne_m, start.position_ned_m[:2]) == pytest.approx(circle.radius_m)
    assert circle.radius_m >= PLANE.limits.turn_radius_m
    states = fly(start, circle, PLANE, 2 * math.pi * circle.radius_m / circle.speed_mps)
    radii = [math.dist(s.position_ned_m[:2], circle.centre_ne_m) for s in states]
    assert max(abs(r - circle.radius_m) for r in radii) < 5.0
    assert min(s.airspeed_mps for s in states) >= PLANE.limits.v_min_mps - 1e-6
    assert math.dist(states[-1].position_ned_m[:2], start.position_ned_m[:2]) < 20.0  # one lap, back at start


def test_plane_turns_round_for_a_target_behind_it():
    start = flying_plane(25.0, heading=0.0)
    sp = Setpoint(position_ne_m=(-1500.0, 0.0), down_m=-100.0)  # straight behind
    states = fly(start, Track(setpoint=sp), PLANE, 200.0)
    assert min(math.dist(s.position_ned_m[:2], sp.position_ne_m) for s in states) < 100.0


def test_circle_direction_is_as_seen_from_above():
    for direction, sign in (("cw", 1.0), ("ccw", -1.0)):
        c = Circle(centre_ne_m=(0.0, 0.0), radius_m=600.0, direction=direction, speed_mps=25.0, down_m=-100.0)
        start = VehicleState(
            position_ned_m=(600.0, 0.0, -100.0), landed=False, velocity_air_ned_mps=(0.0, sign * 25.0, 0.0)
        )
        s = fly(start, c, PLANE, 60.0)[-1]
        r = s.position_ned_m[:2]
        v = s.velocity_ned_mps[:2]
        assert sign * (r[0] * v[1] - r[1] * v[0]) > 0  # cross(r, v) > 0 is cw in NED


def _circle_reference(radius_m, speed_mps, t_s):
    w = speed_mps / radius_m
    th = w * t_s
    return (
        (radius_m * math.cos(th), radius_m * math.sin(th)),
        (-speed_mps * math.sin(th), speed_mps * math.cos(th)),
        (-speed_mps * w * math.cos(th), -speed_mps * w * math.sin(th)),
    )


@pytest.mark.parametrize("speed_mps", [20.0, 25.0, 29.0])
def test_plane_tracks_a_500m_circle_fed_at_20hz(speed_mps):
    """Issue 3 item 6 in the pure core: thesis limits, pos+vel+acc at 20 Hz, one lap, no wind."""
    radius = 500.0
    p0, v0, _ = _circle_reference(radius, speed_mps, 0.0)
    state = VehicleState(
        position_ned_m=(p0[0] + 5.0, p0[1], -100.0), landed=False, velocity_air_ned_mps=(v0[0], v0[1], 0.0)
    )
    lap_s = 2 * math.pi * radius / speed_mps
    errors, flown, prev = [], 0.0, state.position_ned_m
    while state.t_s < lap_s:
        t_sp = math.floor(state.t_s * 20.0 + 1e-9) / 20.0  # setpoints arrive at 20 Hz and are held
        p, v, a = _circle_reference(radius, speed_mps, t_sp)
        sp = Setpoint(position_ne_m=p, velocity_ne_mps=v, accel_ne_mps2=a, down_m=-100.0)
        state = step(state, Track(setpoint=sp), PLANE)
        errors.append(math.dist(state.position_ned_m[:2], _circle_reference(radius, speed_mps, state.t_s)[0]))
        flown += math.dist(state.position_ned_m[:2], prev[:2])
        prev = state.position_ned_m
    assert max(errors) < 6.0
    assert errors[-1] < 1.5
    assert abs(math.hypot(*state.position_ned_m[:2]) - radius) < 2.0
    assert flown / (2 * math.pi * radius) == pytest.approx(1.0, abs=0.01)


def test_plane_launch_climbs_at_v_min_or_more():
    ground = VehicleState()
    states = fly(ground, Launch(heading_rad=0.5, speed_mps=25.0, down_m=-50.0), PLANE, 60.0)
    assert states[-1].altitude_m == pytest.approx(50.0, abs=1.0)
    assert all(s.airspeed_mps >= PLANE.limits.v_min_mps - 1e-6 for s in states[1:])
    assert not states[-1].landed


def test_idle_on_the_ground_does_not_move():
    s = fly(VehicleState(), Idle(), PLANE, 5.0)[-1]
    assert s.position_ned_m == (0.0, 0.0, 0.0)
    assert s.landed


def test_copter_lands_and_stops():
    start = VehicleState(position_ned_m=(3.0, 4.0, -10.0), landed=False)
    sp = Setpoint(position_ne_m=(3.0, 4.0), v_down_mps=1.0)
    s = fly(start, Track(setpoint=sp, landing=True), COPTER, 20.0)[-1]
    assert s.landed
    assert s.position_ned_m[2] == 0.0
    assert s.velocity_ned_mps == (0.0, 0.0, 0.0)


def test_wind_drifts_and_gusts_are_seeded():
    cfg = VehicleConfig(
        kind="copter", limits=DEFAULT_COPTER_LIMITS, wind=WindModel(north_mps=2.0, east_mps=0.0, gust_std_mps=1.0)
    )
    start = VehicleState(position_ned_m=(0.0, 0.0, -20.0), landed=False)
    sp = Setpoint(velocity_ne_mps=(0.0, 0.0), down_m=-20.0)  # a velocity target holds airspeed, not position
    a = fly(start, Track(setpoint=sp), cfg, 10.0, np.random.default_rng(1))[-1]
    b = fly(start, Track(setpoint=sp), cfg, 10.0, np.random.default_rng(1))[-1]
    c = fly(start, Track(setpoint=sp), cfg, 10.0, np.random.default_rng(2))[-1]
    assert a == b
    assert a != c
    # holding a position against the wind: stays within a metre
    hold = Setpoint(position_ne_m=(0.0, 0.0), down_m=-20.0)
    h = fly(start, Track(setpoint=hold), cfg, 60.0, np.random.default_rng(1))[-1]
    assert math.dist(h.position_ned_m[:2], (0.0, 0.0)) < 2.0


def test_measurement_noise_is_seeded_and_truth_is_untouched():
    cfg = VehicleConfig(kind="plane", limits=DEFAULT_THESIS_LIMITS, position_noise_std_m=2.0)
    s = flying_plane()
    m1 = measure(s, cfg, np.random.default_rng(5))
    m2 = measure(s, cfg, np.random.default_rng(5))
    assert m1 == m2
    assert m1.position_ned_m != s.position_ned_m
    assert measure(s, PLANE, np.random.default_rng(5)).position_ned_m == s.position_ned_m


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        (dict(kind="boat"), "vehicle"),
        (dict(physics_dt_s=0.0), "physics_dt_s"),
        (dict(position_noise_std_m=-1.0), "position_noise_std_m"),
        (dict(wind=WindModel(north_mps=math.nan)), "wind.north_mps"),
    ],
)
def test_bad_vehicle_config_names_the_field(kwargs, field):
    args = dict(kind="plane", limits=DEFAULT_THESIS_LIMITS) | kwargs
    with pytest.raises(ConfigError) as info:
        VehicleConfig(**args)
    assert info.value.field == field


def test_a_plane_needs_v_min_above_zero():
    with pytest.raises(ConfigError, match="v_min_mps"):
        VehicleConfig(kind="plane", limits=DEFAULT_COPTER_LIMITS)


@pytest.mark.parametrize("exit_angle_deg", [-30.0, 30.0])
def test_plane_tracks_a_planner_transfer_fed_at_20hz(exit_angle_deg):
    """Issue 3 item 6 with the real planner: the thesis transfer, pos+vel+acc setpoints at 20 Hz, no wind."""
    from companion.planner import plan_transfer
    from companion.planner.scenarios import thesis_scenario

    scenario = thesis_scenario(exit_angle_deg)
    plan = plan_transfer(scenario)
    assert plan.status in ("optimal", "feasible"), plan.message
    s = plan.samples
    cfg = VehicleConfig(kind="plane", limits=scenario.limits)

    def reference(t_s):  # the plan's own ZOH trajectory between samples
        k = min(int(np.searchsorted(s.t_s, t_s, side="right")) - 1, len(s.t_s) - 1)
        tau = t_s - s.t_s[k]
        a = (s.a_north_mps2[k], s.a_east_mps2[k])
        v = (s.v_north_mps[k] + a[0] * tau, s.v_east_mps[k] + a[1] * tau)
        p = (
            s.north_m[k] + s.v_north_mps[k] * tau + 0.5 * a[0] * tau * tau,
            s.east_m[k] + s.v_east_mps[k] * tau + 0.5 * a[1] * tau * tau,
        )
        return p, v, a

    st0 = scenario.start
    state = VehicleState(
        position_ned_m=(st0.north_m, st0.east_m, -100.0),
        landed=False,
        velocity_air_ned_mps=(st0.v_north_mps, st0.v_east_mps, 0.0),
    )
    errors, flown, prev = [], 0.0, state.position_ned_m
    while state.t_s < s.t_s[-1]:
        p, v, a = reference(math.floor(state.t_s * 20.0 + 1e-9) / 20.0)
        sp = Setpoint(position_ne_m=p, velocity_ne_mps=v, accel_ne_mps2=a, down_m=-100.0)
        state = step(state, Track(setpoint=sp), cfg)
        errors.append(math.dist(state.position_ned_m[:2], reference(state.t_s)[0]))
        flown += math.dist(state.position_ned_m[:2], prev[:2])
        prev = state.position_ned_m
    circle = scenario.circle
    assert max(errors) < 4.0
    assert abs(flown - plan.length_m) / plan.length_m < 0.01
    assert abs(math.dist(state.position_ned_m[:2], (circle.north_m, circle.east_m)) - circle.radius_m) < 4.0
