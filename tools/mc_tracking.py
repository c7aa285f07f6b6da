"""How the simulator's multicopter responses track a planned copter transfer (issue 10 row 5), with numbers.

Plans a copter transfer with the real planner (or, when the planner cannot plan this copter scenario, flies a
hand-made transfer: 6 -> 10 m/s along a straight line, a 90 deg turn of radius 80 m, 150 m straight, onto a 100 m
circle; ``--reference``), then feeds its timed position + velocity + acceleration
setpoints at 20 Hz (as the service streams them) to each response (PX4 mc_pos_control on the SIH quad's airframe drag,
ArduCopter GUIDED on the ArduPilot SITL quad's, the ideal tracker with no drag), starting from the plan's own start state, and after arrival the circle's setpoints for 60 s.
Prints, per response: mean/max cross-track error (distance to the planned path), mean along-track lag (how far
behind, in time, the nearest point of the plan is), mean distance to the timed setpoint, and the mean radius
error on the circle. ``--no-accel`` leaves the acceleration feed-forward out (MAVSDK's
``set_position_velocity_ned``); ``--v-max`` plans with another speed limit.

    .venv/bin/python tools/mc_tracking.py [--no-accel] [--v-max 12]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from companion.dynamics import VehicleLimits
from companion.modes import Flavor
from companion.planner import Scenario, StartState, TargetCircle, plan_transfer
from sitl_bridge._response import ResponseInput, ResponseKind, response_for
from sitl_bridge.vehicle import (
    DEFAULT_COPTER_LIMITS,
    SITL_COPTER_DRAG,
    Setpoint,
    Track,
    VehicleConfig,
    VehicleState,
    step,
)

ALT_M = 20.0


def plan(v_max: float):
    limits = VehicleLimits(
        v_min_mps=5.0, v_max_mps=v_max, accel_body_x_mps2=(-3.0, 3.0), accel_body_y_mps2=(-3.0, 3.0), r_min_m=50.0
    )
    sc = Scenario(
        start=StartState(north_m=0.0, east_m=0.0, v_north_mps=6.0, v_east_mps=0.0),
        circle=TargetCircle(north_m=300.0, east_m=150.0, radius_m=100.0),
        limits=limits,
        id="copter",
    )
    p = plan_transfer(sc)
    if p.samples is None:
        raise SystemExit(f"planner: {p.status} {p.message}")
    return sc, p


def reference(top_mps: float = 10.0):
    """A hand-made copter transfer at 10 Hz: accelerate 6 -> ``top_mps`` north, turn right (80 m), 150 m east."""
    from types import SimpleNamespace

    from companion.planner import PlanSamples

    dt, fine = 0.1, 100
    p, v = np.array([0.0, 0.0]), np.array([6.0, 0.0])
    ts, ps, vs, acs = [], [], [], []

    t_acc = top_mps - 6.0  # at 1 m/s^2
    t_turn = math.pi / 2 * 80.0 / top_mps

    def accel(t: float) -> np.ndarray:
        if t < t_acc:
            return np.array([1.0, 0.0])
        if t < t_acc + t_turn:
            speed = float(np.hypot(*v))
            u = v / speed
            return speed * speed / 80.0 * np.array([-u[1], u[0]])  # right of the velocity (cw seen from above)
        return np.zeros(2)

    t, t_end = 0.0, t_acc + t_turn + 150.0 / top_mps
    while t < t_end - 1e-9:
        a = accel(t)
        ts.append(t)
        ps.append(p.copy())
        vs.append(v.copy())
        acs.append(a)
        for _ in range(fine):  # integrate finely; the 10 Hz samples hold the acceleration as the planner's do
            a_f = accel(t)
            p, v, t = p + v * dt / fine + 0.5 * a_f * (dt / fine) ** 2, v + a_f * dt / fine, t + dt / fine
    ts.append(t)
    ps.append(p.copy())
    vs.append(v.copy())
    acs.append(np.array([-0.0, 1.0]) * 0.0)
    samples = PlanSamples.from_arrays(np.array(ts), np.array(ps), np.array(vs), np.array(acs))
    circle = SimpleNamespace(north_m=float(p[0]) + 100.0, east_m=float(p[1]), radius_m=100.0)
    sc = SimpleNamespace(start=SimpleNamespace(v_north_mps=6.0, v_east_mps=0.0), circle=circle)
    length = float(np.sum(np.hypot(*np.diff(np.array(ps), axis=0).T)))
    return sc, SimpleNamespace(samples=samples, length_m=length, duration_s=t)


def setpoint_at(t: float, s, sc, accel: bool) -> Setpoint:
    """The plan's state at ``t`` (zero-order hold on the acceleration), then the circle's after arrival."""
    ts = s.t_s
    if t <= ts[-1]:
        k = min(int(np.searchsorted(ts, t, side="right")) - 1, len(ts) - 2)
        dt = t - ts[k]
        a = np.array([s.a_north_mps2[k], s.a_east_mps2[k]])
        v0 = np.array([s.v_north_mps[k], s.v_east_mps[k]])
        p = np.array([s.north_m[k], s.east_m[k]]) + v0 * dt + 0.5 * a * dt * dt
        v = v0 + a * dt
    else:
        c = sc.circle
        p_end = np.array([s.north_m[-1] - c.north_m, s.east_m[-1] - c.east_m])
        v_end = np.array([s.v_north_mps[-1], s.v_east_mps[-1]])
        speed = float(np.hypot(*v_end))
        sign = 1.0 if p_end[0] * v_end[1] - p_end[1] * v_end[0] > 0 else -1.0  # cw (seen from above) when > 0
        th = math.atan2(p_end[1], p_end[0]) + sign * speed / c.radius_m * (t - ts[-1])
        u = np.array([math.cos(th), math.sin(th)])
        p = np.array([c.north_m, c.east_m]) + c.radius_m * u
        v = sign * speed * np.array([-u[1], u[0]])
        a = -speed * speed / c.radius_m * u
    return Setpoint(
        position_ne_m=(float(p[0]), float(p[1])),
        down_m=-ALT_M,
        velocity_ne_mps=(float(v[0]), float(v[1])),
        accel_ne_mps2=(float(a[0]), float(a[1])) if accel else None,
    )


def fly(flavor: Flavor, response: ResponseKind, sc, s, accel: bool):
    drag = SITL_COPTER_DRAG[flavor] if response == "autopilot" else (0.0, 0.0)
    cfg = VehicleConfig(
        kind="copter", limits=DEFAULT_COPTER_LIMITS, drag_linear_per_s=drag[0], drag_quadratic_per_m=drag[1]
    )
    mod = response_for(flavor, "copter", response)
    prm = {p.name: p.default for p in mod.PARAMS}
    state = VehicleState(
        position_ned_m=(0.0, 0.0, -ALT_M),
        landed=False,
        velocity_air_ned_mps=(sc.start.v_north_mps, sc.start.v_east_mps, 0.0),
    )
    ctrl, next_sp, out = None, 0.0, []
    sp = setpoint_at(0.0, s, sc, accel)
    t_end = float(s.t_s[-1]) + 60.0
    mode = "OFFBOARD" if flavor == "px4" else "GUIDED"
    while state.t_s < t_end:
        if state.t_s >= next_sp - 1e-9:
            sp, next_sp = setpoint_at(state.t_s, s, sc, accel), next_sp + 0.05
        g = Track(setpoint=sp)
        r = mod.respond(
            ResponseInput(guidance=g, state=state, cfg=cfg, params=prm, dt_s=cfg.physics_dt_s, mode=mode), ctrl
        )
        ctrl = r.ctrl
        state = step(state, g, cfg, accel_cmd_ned_mps2=r.accel_ned_mps2)
        out.append(state)
    return out


def measure(states, s, sc, accel: bool) -> dict[str, float]:
    fine_t = np.linspace(0.0, float(s.t_s[-1]), 4000)
    path = np.array([setpoint_at(float(t), s, sc, accel).position_ne_m for t in fine_t])
    xt, lag, dist, rad = [], [], [], []
    for st in states:
        p = np.array(st.position_ned_m[:2])
        sp = np.array(setpoint_at(st.t_s, s, sc, accel).position_ne_m)
        if st.t_s <= s.t_s[-1]:
            d = np.hypot(*(path - p).T)
            k = int(np.argmin(d))
            xt.append(float(d[k]))
            lag.append(st.t_s - float(fine_t[k]))
            dist.append(float(np.hypot(*(sp - p))))
        elif st.t_s > s.t_s[-1] + 20.0:
            rad.append(abs(math.dist(p, (sc.circle.north_m, sc.circle.east_m)) - sc.circle.radius_m))
    return {
        "xt_mean_m": np.mean(xt),
        "xt_max_m": np.max(xt),
        "lag_mean_s": np.mean(lag),
        "dist_to_timed_mean_m": np.mean(dist),
        "circle_radius_err_mean_m": np.mean(rad),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-accel", action="store_true", help="leave out the acceleration feed-forward")
    ap.add_argument("--v-max", type=float, default=12.0, help="planner speed limit, m/s (default 12)")
    ap.add_argument("--reference", action="store_true", help="fly the hand-made transfer, not a planned one")
    ap.add_argument("--top-speed", type=float, default=10.0, help="the hand-made transfer's top speed, m/s")
    args = ap.parse_args()
    try:
        if args.reference:
            raise SystemExit("reference asked for")
        sc, p = plan(args.v_max)
        print("planned by companion.planner.plan_transfer")
    except SystemExit as exc:
        print(f"{exc}: flying the hand-made transfer instead")
        sc, p = reference(args.top_speed)
    s = p.samples
    accel = not args.no_accel
    print(
        f"plan: {p.length_m:.0f} m in {p.duration_s:.1f} s, top speed "
        f"{float(np.max(np.hypot(s.v_north_mps, s.v_east_mps))):.1f} m/s; setpoints pos+vel{'+acc' if accel else ''}"
        " at 20 Hz"
    )
    runs: tuple[tuple[Flavor, ResponseKind], ...] = (("px4", "autopilot"), ("ardupilot", "autopilot"), ("px4", "ideal"))
    for flavor, response in runs:
        m = measure(fly(flavor, response, sc, s, accel), s, sc, accel)
        name = (
            "ideal" if response == "ideal" else {"px4": "PX4 mc_pos_control", "ardupilot": "ArduCopter GUIDED"}[flavor]
        )
        print(
            f"{name:20s} cross-track mean {m['xt_mean_m']:.2f} m max {m['xt_max_m']:.2f} m, along-track lag "
            f"{m['lag_mean_s']:.2f} s, distance to the timed setpoint {m['dist_to_timed_mean_m']:.2f} m, "
            f"circle radius error {m['circle_radius_err_mean_m']:.2f} m"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
