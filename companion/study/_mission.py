"""One tracking mission (thesis Section 5.3), flown in closed loop; and a pair of them on the same draws.

A run lasts ``duration_s`` (100 s). Every ``update_period_s`` (10 s) a new tracking circle is chosen from where
the target is then (:mod:`companion.study._circle`), and the transfer onto it is planned by
:func:`~companion.planner.plan_transfer` from the state the vehicle is really in, with ``cost`` ``distance``
or ``switching`` (thesis eq. 5.13; the switching rule sees the target's position and velocity). The vehicle
flies the plan with the shared point-mass physics (:func:`companion.dynamics.zoh_step` after
:func:`companion.dynamics.saturate_accel`, every ``sim_dt_s``), following the planned trajectory's states
with the planned acceleration as feed-forward plus a PD correction on the position and velocity errors; once
the plan has ended it holds the circle (centripetal feed-forward, the same PD towards the nearest circle
point). A plan that fails keeps the vehicle on its previous reference (its current safe state) and is counted.
Planning takes no simulated time: the study compares the paths, not the solver's latency.

Each ``visibility_period_s`` (1 s) it is recorded whether the UAV sees the target (the segment between them
clears every building and the target is inside the camera cone of half-angle ``camera_half_angle_rad``) and
whether the target sees the UAV (the segment is clear and the UAV within ``target_detection_range_m``, 3-D).
The indices are eqs. 5.14-5.15: ``rho_vis^target = sum(dt_target_sees) / T``, ``rho_vis^UAV = sum(dt_UAV_sees) / T``.

**Paired draws.** A run's field, target walk, circle samples and UAV start come from
``numpy.random.SeedSequence([seed, run_index])`` only, and both methods fly the same field, target path and
circles (the circles depend on the target alone), so the two results of a run are paired and a run's numbers
do not depend on which worker computed it. Everything here is pure: no I/O, no clock but the planner's own
solve-time measurement, which is returned separately and never feeds back into the flight.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from companion.dynamics import DEFAULT_THESIS_LIMITS, VehicleLimits, saturate_accel, zoh_step
from companion.errors import ConfigError
from companion.planner import MovingTarget, Plan, Scenario, StartState, TargetCircle
from companion.study._circle import CircleChoice, CircleConfig, choose_circle
from companion.study._field import DEFAULT_FIELD_CONFIG, FieldConfig, UrbanField, generate_field
from companion.study._geometry import camera_sees, horizontal_distance_m, segments_blocked
from companion.study._target import TargetPath, TargetWalk, walk_target

__all__ = ["METHODS", "MissionConfig", "MissionResult", "PairResult", "RunDraws", "draw_run", "fly_mission", "run_pair"]

METHODS: tuple[str, ...] = ("distance", "switching")


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionConfig:
    """Every parameter of a run (defaults: the thesis' set-up, Section 5.3, with its vehicle)."""

    duration_s: float = 100.0
    update_period_s: float = 10.0
    visibility_period_s: float = 1.0
    sim_dt_s: float = 0.1
    limits: VehicleLimits = DEFAULT_THESIS_LIMITS
    uav_alt_m: float = 200.0
    target_alt_m: float = 0.0
    camera_half_angle_rad: float = math.radians(75.0)
    target_detection_range_m: float = 600.0
    start_distance_m: tuple[float, float] = (800.0, 1500.0)  #: the UAV starts this far from the target
    city: FieldConfig = DEFAULT_FIELD_CONFIG
    walk: TargetWalk = field(default_factory=TargetWalk)
    circle: CircleConfig = field(default_factory=CircleConfig)
    kp_per_s2: float = 0.04
    kd_per_s: float = 0.4

    def check(self) -> None:
        """Raise :class:`ConfigError` naming the first parameter out of range."""
        for name in ("duration_s", "update_period_s", "visibility_period_s", "sim_dt_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(name, f"must be > 0, got {v}")
        if not 0 < self.camera_half_angle_rad < math.pi / 2:
            raise ConfigError("camera_half_angle_rad", f"must be in (0, pi/2), got {self.camera_half_angle_rad}")
        if not self.uav_alt_m > self.target_alt_m:
            raise ConfigError("uav_alt_m", f"must be above target_alt_m {self.target_alt_m}, got {self.uav_alt_m}")
        d_lo, d_hi = self.start_distance_m
        if not 0 <= d_lo <= d_hi:
            raise ConfigError("start_distance_m", f"must be 0 <= lo <= hi, got {self.start_distance_m}")
        lo, hi = self.walk.speed_range_mps
        if not 0 < lo <= hi:
            raise ConfigError("walk.speed_range_mps", f"must be 0 < lo <= hi, got {self.walk.speed_range_mps}")


@dataclass(frozen=True, slots=True, eq=False)
class RunDraws:
    """What both methods of a run share: the field, the target's path, the circles and the UAV's start."""

    city: UrbanField
    target: TargetPath
    circles: tuple[CircleChoice, ...]
    update_times_s: tuple[float, ...]
    start_pos_ne: NDArray[np.float64]
    start_vel_ne: NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionResult:
    """One method's mission. ``cost_kinds`` is what each plan was solved with (the switching branch)."""

    method: str
    rho_uav: float
    rho_target: float
    n_plans: int
    n_failed: int
    cost_kinds: tuple[str, ...]
    statuses: tuple[str, ...]
    solve_ms: tuple[float, ...]  #: wall-clock, not deterministic: kept apart from the paired results
    #: per plan: True when it is the other method's plan of the same scenario, not solved again (``run_pair``)
    reused: tuple[bool, ...] = ()
    outer_evals: tuple[int, ...]
    mean_circle_error_m: float
    uav_sees: NDArray[np.bool_] | None = None  #: per visibility sample, only with ``trace``
    target_sees: NDArray[np.bool_] | None = None
    path_ne: NDArray[np.float64] | None = None  #: UAV positions every sim step, only with ``trace``


@dataclass(frozen=True, slots=True, kw_only=True)
class PairResult:
    run_index: int
    results: dict[str, MissionResult]
    draws: RunDraws | None = None


def draw_run(config: MissionConfig, seed: int, run_index: int, fld: UrbanField | None = None) -> RunDraws:
    """The shared random draws of run ``run_index`` of the study seeded ``seed`` (see the module header)."""
    ss_field, ss_target, ss_circle, ss_start = np.random.SeedSequence([seed, run_index]).spawn(4)
    if fld is None:
        fld = generate_field(np.random.default_rng(ss_field), config.city)
    target = walk_target(
        np.random.default_rng(ss_target), fld, config.walk, config.duration_s, config.visibility_period_s
    )
    n_updates = math.ceil(config.duration_s / config.update_period_s - 1e-9)
    times = tuple(k * config.update_period_s for k in range(n_updates))
    rng_c = np.random.default_rng(ss_circle)
    reach = config.walk.speed_range_mps[1] * config.update_period_s
    circles = []
    for t in times:
        k = round(t / config.visibility_period_s)
        circles.append(
            choose_circle(
                rng_c,
                fld,
                target.pos_ne[k],
                reach,
                config=config.circle,
                limits=config.limits,
                uav_alt_m=config.uav_alt_m,
                target_alt_m=config.target_alt_m,
                camera_half_angle_rad=config.camera_half_angle_rad,
            )
        )
    rng_s = np.random.default_rng(ss_start)
    d = rng_s.uniform(*config.start_distance_m)
    bearing, heading = rng_s.uniform(-math.pi, math.pi, 2)
    speed = rng_s.uniform(config.limits.v_min_mps, config.limits.v_max_mps)
    start = target.pos_ne[0] + d * np.array([math.cos(bearing), math.sin(bearing)])
    vel = speed * np.array([math.cos(heading), math.sin(heading)])
    return RunDraws(fld, target, tuple(circles), times, start, vel)


class _Reference:
    """What the vehicle follows: a plan's samples from ``t0_s``, then (or without a plan) its circle.

    The plan's samples are kept as Python lists and ``at`` works on floats: it runs every simulation step, where
    numpy's per-call overhead on 2-vectors would cost more than the arithmetic.
    """

    def __init__(
        self,
        t0_s: float,
        plan: Plan | None,
        centre_ne: NDArray[np.float64] | None,
        radius_m: float,
        direction: str,
        speed_mps: float,
    ) -> None:
        self.t0_s = t0_s
        s = plan.samples if plan is not None else None
        self.t_s: list[float] = s.t_s.tolist() if s is not None else []
        self.end_s = self.t_s[-1] if self.t_s else -math.inf
        if s is not None:
            self.rows = list(
                zip(
                    s.north_m.tolist(),
                    s.east_m.tolist(),
                    s.v_north_mps.tolist(),
                    s.v_east_mps.tolist(),
                    s.a_north_mps2.tolist(),
                    s.a_east_mps2.tolist(),
                    strict=True,
                )
            )
        self.centre = None if centre_ne is None else (float(centre_ne[0]), float(centre_ne[1]))
        self.radius = radius_m
        self.sign = 1.0 if direction == "cw" else -1.0
        self.speed = speed_mps

    def at(
        self, t_s: float, p: NDArray[np.float64], v: NDArray[np.float64]
    ) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """Reference position, velocity and acceleration (NED) at time ``t_s`` for a vehicle at ``p``."""
        tau = t_s - self.t0_s
        if tau < self.end_s:
            k = max(0, bisect.bisect_right(self.t_s, tau) - 1)
            dt = tau - self.t_s[k]
            pn, pe, vn, ve, an, ae = self.rows[k]
            return (
                (pn + vn * dt + 0.5 * an * dt * dt, pe + ve * dt + 0.5 * ae * dt * dt),
                (vn + an * dt, ve + ae * dt),
                (an, ae),
            )
        if self.centre is None:  # no plan yet and no circle: hold the velocity
            return (float(p[0]), float(p[1])), (float(v[0]), float(v[1])), (0.0, 0.0)
        cn, ce = self.centre
        th = math.atan2(float(p[1]) - ce, float(p[0]) - cn)
        c, s = math.cos(th), math.sin(th)
        centripetal = -(self.speed**2 / self.radius)
        # tangent: cw is north -> east seen from above
        return (
            (cn + self.radius * c, ce + self.radius * s),
            (-self.sign * self.speed * s, self.sign * self.speed * c),
            (centripetal * c, centripetal * s),
        )


def _visibility(
    config: MissionConfig, draws: RunDraws, uav_ne: NDArray[np.float64], circle_index: NDArray[np.int64]
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.float64]]:
    """Who sees whom at each visibility sample ``k`` = 1, 2, ... (the UAV at ``uav_ne[k - 1]``, the target at
    its sample ``k``), and the distance from the circle flown then (only once there is one), in one batch."""
    tgt = draws.target.pos_ne
    k = np.minimum(np.arange(1, len(uav_ne) + 1), len(tgt) - 1)
    tp = tgt[k]
    clear = ~segments_blocked(uav_ne, config.uav_alt_m, tp, config.target_alt_m, draws.city.pieces)
    horiz = horizontal_distance_m(uav_ne, tp)
    dz = config.uav_alt_m - config.target_alt_m
    uav_sees = clear & camera_sees(horiz, dz, config.camera_half_angle_rad)
    tgt_sees = clear & (np.hypot(horiz, dz) <= config.target_detection_range_m)
    flown = circle_index >= 0
    centres = np.array([c.centre_ne for c in draws.circles]).reshape(-1, 2)
    radii = np.array([c.radius_m for c in draws.circles])
    ci = circle_index[flown]
    err = np.abs(horizontal_distance_m(uav_ne[flown], centres[ci]) - radii[ci])
    return uav_sees, tgt_sees, err


def fly_mission(
    config: MissionConfig,
    draws: RunDraws,
    method: str,
    *,
    trace: bool = False,
    plans: dict[int, tuple[Scenario, Plan]] | None = None,
) -> MissionResult:
    """Fly one method's mission on the run's draws (see the module header).

    ``plans``: the distance plans of this run's other mission, by update: the ``distance`` method fills it, and
    the ``switching`` method takes a plan from it instead of solving again when the rule picks ``distance`` for
    the very same scenario (see :func:`run_pair`).
    """
    from companion.planner import plan_transfer
    from companion.planner._switching import choose_cost

    if method not in METHODS:
        raise ConfigError("method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    lim = config.limits
    dt = config.sim_dt_s
    p = draws.start_pos_ne.copy()
    v = draws.start_vel_ne.copy()
    ref = _Reference(0.0, None, None, 0.0, "cw", float(np.hypot(*v)))
    steps_per_update = round(config.update_period_s / dt)
    steps_per_vis = round(config.visibility_period_s / dt)
    n_steps = round(config.duration_s / dt)
    kinds: list[str] = []
    statuses: list[str] = []
    solve_ms: list[float] = []
    reused: list[bool] = []
    iters: list[int] = []
    vis_pos: list[NDArray[np.float64]] = []  #: the UAV at each visibility sample, tested all at once at the end
    vis_circle: list[int] = []  #: which circle was flown then (-1: none yet)
    path: list[NDArray[np.float64]] = [p.copy()] if trace else []
    u = -1
    kp, kd = config.kp_per_s2, config.kd_per_s
    for step in range(n_steps):
        t = step * dt
        if step % steps_per_update == 0 and step // steps_per_update < len(draws.circles):
            u = step // steps_per_update
            circle = draws.circles[u]
            k = round(t / config.visibility_period_s)
            tp, tv = draws.target.pos_ne[k], draws.target.vel_ne[k]
            sc = Scenario(
                start=StartState(
                    north_m=float(p[0]), east_m=float(p[1]), v_north_mps=float(v[0]), v_east_mps=float(v[1])
                ),
                circle=TargetCircle(
                    north_m=float(circle.centre_ne[0]), east_m=float(circle.centre_ne[1]), radius_m=circle.radius_m
                ),
                limits=lim,
                cost=method,  # type: ignore[arg-type]
                target=MovingTarget(
                    north_m=float(tp[0]), east_m=float(tp[1]), v_north_mps=float(tv[0]), v_east_mps=float(tv[1])
                ),
                id=f"t{t:.0f}",
            )
            same = plans.get(u) if plans is not None and method == "switching" else None
            if same is not None and same[0] == replace(sc, cost="distance") and choose_cost(sc)[0] == "distance":
                plan = same[1]
            else:
                same = None
                plan = plan_transfer(sc)
                if plans is not None and method == "distance":
                    plans[u] = (sc, plan)
            reused.append(same is not None)
            kinds.append(plan.cost_kind or "none")
            statuses.append(plan.status)
            solve_ms.append(plan.solve_time_ms)
            iters.append(len(plan.outer_search))
            if plan.ok and plan.samples is not None:
                end_v = float(math.hypot(plan.samples.v_north_mps[-1], plan.samples.v_east_mps[-1]))
                ref = _Reference(t, plan, circle.centre_ne, circle.radius_m, plan.arrival_direction or "cw", end_v)
        (prn, pre), (vrn, vre), (arn, are) = ref.at(t, p, v)
        a_cmd = np.array([arn + kp * (prn - p[0]) + kd * (vrn - v[0]), are + kp * (pre - p[1]) + kd * (vre - v[1])])
        a = saturate_accel(v, a_cmd, lim, dt)
        p, v = zoh_step(p, v, a, dt)
        if trace:
            path.append(p)
        if (step + 1) % steps_per_vis == 0:
            vis_pos.append(p)
            vis_circle.append(u)
    uav_sees, tgt_sees, circle_err = _visibility(config, draws, np.array(vis_pos), np.array(vis_circle))
    n_vis = len(uav_sees)
    return MissionResult(
        method=method,
        rho_uav=int(np.count_nonzero(uav_sees)) / n_vis,
        rho_target=int(np.count_nonzero(tgt_sees)) / n_vis,
        n_plans=len(statuses),
        n_failed=sum(s not in ("optimal", "feasible") for s in statuses),
        cost_kinds=tuple(kinds),
        statuses=tuple(statuses),
        solve_ms=tuple(solve_ms),
        reused=tuple(reused),
        outer_evals=tuple(iters),
        mean_circle_error_m=float(np.mean(circle_err)) if len(circle_err) else math.nan,
        uav_sees=uav_sees if trace else None,
        target_sees=tgt_sees if trace else None,
        path_ne=np.array(path) if trace else None,
    )


def run_pair(
    config: MissionConfig, seed: int, run_index: int, *, fld: UrbanField | None = None, trace: bool = False
) -> PairResult:
    """Both methods on run ``run_index``'s draws (paired; see the module header).

    Until the switching rule first picks another cost, both missions fly the same states, so they ask for the
    same distance plans: the switching mission takes the distance mission's plan for a scenario equal to its own
    (with ``cost`` distance) instead of solving it again. The planner is deterministic (its decisions count
    iterations, never wall time), so this is the plan it would compute; only the solve is saved (a fifth of a
    study's planning on seed 1). Such plans are flagged ``reused`` and left out of the solve times.
    """
    draws = draw_run(config, seed, run_index, fld)
    plans: dict[int, tuple[Scenario, Plan]] = {}
    results = {m: fly_mission(config, draws, m, trace=trace, plans=plans) for m in METHODS}
    return PairResult(run_index=run_index, results=results, draws=draws if trace else None)
