"""The sans-I/O companion core: events and timer ticks in, link commands and shell effects out.

No socket, no clock, no process: the shell passes ``now_s`` (the service clock, which runs at the vehicle's
rate; at ``--speedup K`` it runs K times wall time) and carries out what comes back:

- link commands (:mod:`companion.service._events` ``Send*``) go to the codec and the transport;
- :class:`StartPlanning` asks the shell to run the planner on a worker and to call :meth:`plan_done` /
  :meth:`plan_error` with the same ``plan_id`` when it finishes;
- :class:`Log`, :class:`PlanStarted`, :class:`CircleSet` are for the log and the recorder.

Control state lives in :mod:`companion.service._offboard`; every change goes through :meth:`_fire`.
Safety rules enforced here: control is taken only on request and only of an armed, airborne vehicle; a mode
change away from ours, a stale heartbeat or position, or a setpoint that fails its check stops the stream at
once and never resumes without a new request.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from companion.modes import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED, OFFBOARD_MODE
from companion.planner import MovingTarget, Plan, Scenario, StartState, TargetCircle
from companion.service._config import ServiceConfig
from companion.service._events import (
    CommandAckIn,
    CommandRequest,
    ExtendedSysState,
    FollowTarget,
    Heartbeat,
    HomePosition,
    InEvent,
    LocalPosition,
    OutCommand,
    SendCommand,
    SendCommandAck,
    SendHeartbeat,
    SendSetpoint,
    SendStatusText,
    SendTimesync,
    TimesyncIn,
)
from companion.service._offboard import STREAMING_STATES, ControlEvent, ControlState, next_state
from companion.service._requests import (
    MAV_RESULT_ACCEPTED,
    OrbitRequest,
    RequestRefused,
    StopRequest,
    parse_request,
)
from companion.service._schedule import (
    ArcSegment,
    PlanSegment,
    Schedule,
    Setpoint,
    check_setpoint,
    hold_after_plan,
)
from companion.service._vehicle import (
    VehicleState,
    local_from_global,
    on_extended_state,
    on_heartbeat,
    on_home,
    on_position,
    predict_arc,
)

__all__ = ["TYPE_MASK_POS_VEL_ACC", "CircleSet", "CompanionCore", "Log", "PlanStarted", "StartPlanning"]

MAV_CMD_DO_SET_MODE = 176
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MSG_LOCAL_POSITION_NED = 32
MSG_EXTENDED_SYS_STATE = 245
MSG_HOME_POSITION = 242
MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
SEV_ERROR, SEV_WARNING, SEV_NOTICE, SEV_INFO = 3, 4, 5, 6

#: SET_POSITION_TARGET_LOCAL_NED type_mask: position + velocity + acceleration used, yaw and yaw rate ignored
#: (bits 10, 11), acceleration as acceleration (bit 9 clear). PX4 and ArduCopter read it the same way.
TYPE_MASK_POS_VEL_ACC = 0x0C00
TYPE_MASK: dict[str, int] = {"px4": TYPE_MASK_POS_VEL_ACC, "ardupilot": TYPE_MASK_POS_VEL_ACC}
_PX4_OFFBOARD = (6, 0)
_PX4_HOLD = (4, 3)  # AUTO.LOITER
_ARDUCOPTER_GUIDED = 4
_ARDUCOPTER_LOITER = 5
_MAX_LATE_RETRIES = 3
#: Commands whose ACCEPTED ack (to someone else) means the autopilot changed mode: set mode, orbit, reposition,
#: RTL, land, take-off, loiter, mission start, pause/continue.
_MODE_CHANGING_COMMANDS = frozenset({176, 34, 192, 20, 21, 22, 17, 300, 193})
_MAX_TAKEOVER_DEVIATION_M = 30.0


_SPEED_TOLERANCE = 0.02


def _speed_into_limits(sp: Setpoint, limits: object) -> Setpoint:
    """A start a hair outside [v_min, v_max] (rounding, a measured 19.9 m/s of a plane at v_min = 20) is put on
    the bound so the planner does not refuse it; anything further out is left for the planner to refuse."""
    vn, ve, vd = sp.velocity_ned_mps
    speed = math.hypot(vn, ve)
    lo, hi = limits.v_min_mps, limits.v_max_mps  # type: ignore[attr-defined]
    target = speed
    if lo > 0 and lo * (1 - _SPEED_TOLERANCE) <= speed < lo:
        target = lo
    elif hi < speed <= hi * (1 + _SPEED_TOLERANCE):
        target = hi
    if target == speed or speed == 0.0:
        return sp
    f = target / speed
    return Setpoint(sp.t_s, sp.position_ned_m, (vn * f, ve * f, vd), sp.accel_ned_mps2)


@dataclass(frozen=True, slots=True)
class StartPlanning:
    plan_id: int
    scenario: Scenario
    t_effect_s: float
    reason: str


@dataclass(frozen=True, slots=True)
class Log:
    level: str  # "debug" | "info" | "warn" | "error"
    kind: str
    text: str


@dataclass(frozen=True, slots=True)
class PlanStarted:
    plan: Plan
    plan_index: int
    t_start_s: float
    reason: str
    altitude_m: float


@dataclass(frozen=True, slots=True)
class CircleSet:
    name: str
    centre_ne_m: tuple[float, float]
    radius_m: float
    direction: str


Output = OutCommand | StartPlanning | Log | PlanStarted | CircleSet


@dataclass(slots=True)
class _Pending:
    plan_id: int
    t_effect_s: float
    reason: str
    centre_ne_m: tuple[float, float]
    requested_s: float
    pre_arc: ArcSegment | None  # the vehicle's own motion (takeover only)
    retries: int = 0


@dataclass(slots=True)
class _Target:
    north_m: float
    east_m: float
    v_north_mps: float
    v_east_mps: float
    t_s: float


@dataclass(slots=True)
class _Stats:
    setpoints_sent: int = 0
    setpoints_refused: int = 0
    requests_denied: int = 0
    plans_ok: int = 0
    plans_failed: int = 0
    replans: int = 0
    mode_losses: int = 0
    link_losses: int = 0
    solve_wall_s: list[float] = field(default_factory=list)


class CompanionCore:
    """One vehicle, one companion. Mutable (like h11's Connection); not thread-safe; no I/O."""

    def __init__(self, config: ServiceConfig) -> None:
        self.cfg = config
        self.state = ControlState.IDLE
        self.vehicle = VehicleState(system_id=config.system_id or None)
        self.schedule = Schedule()
        self.request: OrbitRequest | None = None
        self.pending: _Pending | None = None
        self.target: _Target | None = None
        self.stats = _Stats()
        self.plan_index = 0
        self.active_plan: Plan | None = None
        self.active_plan_start_s: float | None = None
        self.arrival_s: float | None = None
        self._arrived_logged = False
        self._plan_ids = 0
        self._stream_start_s: float | None = None
        self._mode_requested_s: float | None = None
        self._planned_centre: tuple[float, float] | None = None
        self._last_plan_request_s = -math.inf
        self._expected_solve_wall_s = config.expected_solve_s
        self._clock_offset_s: float | None = None
        self._intervals_requested_s = -math.inf
        self._replan_holdoff_until_s = -math.inf
        self.last_refusal: str = ""
        self.stream_session = 0  # +1 each time streaming starts (setpoint intervals are per session)

    # ------------------------------------------------------------------ clock
    def vehicle_time_s(self, now_s: float) -> float:
        """The vehicle's clock (time since its boot) at service time ``now_s``, once TIMESYNC has mapped it."""
        return now_s + (self._clock_offset_s or 0.0)

    @property
    def clock_synced(self) -> bool:
        return self._clock_offset_s is not None

    @property
    def streaming(self) -> bool:
        return self.state in STREAMING_STATES

    # ------------------------------------------------------------------ events
    def handle(self, event: InEvent, now_s: float) -> list[Output]:
        out: list[Output] = []
        v = self.vehicle
        if isinstance(event, Heartbeat):
            if event.component_id != 1 or (v.system_id is not None and event.system_id != v.system_id):
                return out
            if event.mav_type in (6, 18):  # a GCS or another companion on the same system id
                return out
            first = v.heartbeat_s is None
            self.vehicle = on_heartbeat(v, event, now_s, flavor=self.cfg.flavor, vehicle=self.cfg.vehicle)
            if first:
                out.append(Log("info", "link", f"vehicle {event.system_id}: {self.vehicle.flavor} "
                                               f"{self.vehicle.kind}, mode {self.vehicle.mode}"))
            if v.mode != self.vehicle.mode and not first:
                out.append(Log("info", "mode", f"vehicle mode {v.mode} -> {self.vehicle.mode}"))
            out += self._check_mode(now_s)
            return out
        if isinstance(event, CommandRequest):  # GCS messages come from other system ids
            return self._on_command(event, now_s)
        if isinstance(event, FollowTarget):
            return self._on_follow_target(event, now_s)
        if v.system_id is None or getattr(event, "system_id", None) != v.system_id:
            return out
        if isinstance(event, LocalPosition):
            self.vehicle = on_position(v, event, now_s)
        elif isinstance(event, ExtendedSysState):
            self.vehicle = on_extended_state(v, event)
        elif isinstance(event, HomePosition):
            self.vehicle = on_home(v, event)
        elif isinstance(event, TimesyncIn):
            out += self._on_timesync(event, now_s)
        elif isinstance(event, CommandAckIn):
            out += self._on_ack(event, now_s)
        return out

    def _on_timesync(self, ev: TimesyncIn, now_s: float) -> list[Output]:
        now_ns = int(now_s * 1e9)
        if ev.tc1 == 0:  # a request from the vehicle: answer with our clock
            return [SendTimesync(now_ns, ev.ts1)]
        rtt_ns = now_ns - ev.ts1
        if 0 <= rtt_ns < 1e9:  # an answer to one of ours (ts1 is our stamp)
            offset = ev.tc1 * 1e-9 - (ev.ts1 + now_ns) * 0.5e-9
            self._clock_offset_s = offset if self._clock_offset_s is None else \
                0.8 * self._clock_offset_s + 0.2 * offset
        return []

    def _on_ack(self, ack: CommandAckIn, now_s: float) -> list[Output]:
        """Entering our mode is trusted from the HEARTBEAT only, never from an ACK. But the autopilot accepting
        someone else's mode-changing command means the pilot or a GCS has taken over: let go at once (stopping
        is always safe), without waiting up to a heartbeat period for the HEARTBEAT to say so."""
        ours = ack.target_system == (self.vehicle.system_id or 0) and ack.target_component == self.cfg.component_id
        if ours or ack.source_component != 1 or ack.result != MAV_RESULT_ACCEPTED or \
                ack.command not in _MODE_CHANGING_COMMANDS or self.state not in STREAMING_STATES:
            return []
        self.stats.mode_losses += 1
        return self._fire(ControlEvent.MODE_LOST, now_s) + self._say(
            SEV_WARNING, "warn", "control", f"command {ack.command} from {ack.target_system}: companion idle")

    def _check_mode(self, now_s: float) -> list[Output]:
        v = self.vehicle
        ours = v.flavor is not None and v.mode == OFFBOARD_MODE[v.flavor]
        if self.state is ControlState.STARTING and ours and self._mode_requested_s is not None:
            out = self._fire(ControlEvent.MODE_CONFIRMED, now_s)
            return [*out, Log("info", "control", f"{v.mode} confirmed by HEARTBEAT: streaming the plan")]
        if self.state is ControlState.ACTIVE and not ours:
            self.stats.mode_losses += 1
            out = self._fire(ControlEvent.MODE_LOST, now_s)
            return out + self._say(SEV_WARNING, "warn", "control", f"mode changed to {v.mode}: companion idle")
        if self.streaming and not v.armed:
            return self._fire(ControlEvent.NOT_FLYING, now_s) + self._say(SEV_WARNING, "warn", "control",
                                                                          "vehicle disarmed: companion idle")
        return []

    # ------------------------------------------------------------------ requests
    def _on_command(self, cmd: CommandRequest, now_s: float) -> list[Output]:
        if cmd.target_component != self.cfg.component_id:
            return []  # not ours (the autopilot answers its own commands)
        if self.vehicle.system_id is not None and cmd.target_system not in (0, self.vehicle.system_id):
            return []
        try:
            req = parse_request(cmd, vehicle=self.vehicle, limits=self.cfg.limits,
                                allowed_gcs=self.cfg.allowed_gcs_ids, fence_radius_m=self.cfg.geofence_radius_m,
                                configured_speed_mps=self.cfg.default_speed_mps,
                                altitude_min_m=self.cfg.altitude_min_m, now_s=now_s,
                                position_timeout_s=self.cfg.position_timeout_s)
        except RequestRefused as exc:
            self.stats.requests_denied += 1
            self.last_refusal = exc.reason
            return [SendCommandAck(cmd.command, exc.result, cmd.source_system, cmd.source_component),
                    *self._say(SEV_WARNING, "warn", "request", f"refused: {exc.reason}")]
        ack = SendCommandAck(cmd.command, MAV_RESULT_ACCEPTED, cmd.source_system, cmd.source_component)
        if isinstance(req, StopRequest):
            return [ack, *self.stop(now_s, "stop requested")]
        self.request = req
        self.target = None
        text = (f"orbit accepted: r {req.radius_m:.0f} m {'either' if req.either_direction else req.direction} "
                f"{req.speed_mps:.0f} m/s")
        out: list[Output] = [ack, *self._say(SEV_INFO, "info", "request", text),
                             CircleSet("target", req.centre_ne_m, req.radius_m,
                                       "either" if req.either_direction else req.direction)]
        return out + self._begin_planning(now_s, "request", req.centre_ne_m)

    def _on_follow_target(self, ev: FollowTarget, now_s: float) -> list[Output]:
        if ev.source_system not in self.cfg.allowed_gcs_ids or self.vehicle.home is None:
            return []
        if not (math.isfinite(ev.lat_deg) and math.isfinite(ev.lon_deg)):
            return [Log("warn", "target", "FOLLOW_TARGET with a non-finite position ignored")]
        n, e = local_from_global(self.vehicle.home, ev.lat_deg, ev.lon_deg)
        vn, ve = ev.velocity_ned_mps[0], ev.velocity_ned_mps[1]
        if not (math.isfinite(vn) and math.isfinite(ve)):
            vn = ve = 0.0
        self.target = _Target(n, e, vn, ve, now_s)
        return []

    # ------------------------------------------------------------------ planning
    def set_expected_solve(self, wall_s: float) -> None:
        """Tell the core how long a solve takes (wall seconds); the latency budget scales with it."""
        self._expected_solve_wall_s = float(wall_s)

    def latency_s(self) -> float:
        """Planning latency budget, service seconds: a plan takes effect this long after it is asked for."""
        return self._latency_s()

    def _latency_s(self) -> float:
        wall_s = self.cfg.latency_factor * self._expected_solve_wall_s + self.cfg.latency_margin_s
        return max(self.cfg.latency_min_s, wall_s * self.cfg.speedup)

    def _begin_planning(self, now_s: float, reason: str, centre_ne_m: tuple[float, float],
                        retries: int = 0) -> list[Output]:
        req = self.request
        assert req is not None
        out: list[Output] = self._fire(ControlEvent.REQUEST, now_s)
        t_eff = now_s + self._latency_s() * (1.5 ** retries)
        if self.state is ControlState.ACTIVE:
            start = self.schedule.setpoint_at(t_eff)
            pre_arc = None
        else:
            pre_arc = predict_arc(self.vehicle)
            start = pre_arc.at(t_eff)
        start = _speed_into_limits(start, self.cfg.limits)
        target = self.target
        moving = None
        if target is not None:
            centre_ne_m = (target.north_m + target.v_north_mps * (t_eff - target.t_s),
                           target.east_m + target.v_east_mps * (t_eff - target.t_s))
            moving = MovingTarget(north_m=centre_ne_m[0], east_m=centre_ne_m[1], v_north_mps=target.v_north_mps,
                                  v_east_mps=target.v_east_mps)
        self._plan_ids += 1
        direction = "either" if req.either_direction else req.direction
        scenario = Scenario(
            start=StartState(north_m=start.position_ned_m[0], east_m=start.position_ned_m[1],
                             v_north_mps=start.velocity_ned_mps[0], v_east_mps=start.velocity_ned_mps[1]),
            circle=TargetCircle(north_m=centre_ne_m[0], east_m=centre_ne_m[1], radius_m=req.radius_m,
                                direction=direction),  # type: ignore[arg-type]
            limits=self.cfg.limits, target=moving, id=f"plan-{self._plan_ids}")
        self.pending = _Pending(self._plan_ids, t_eff, reason, centre_ne_m, now_s, pre_arc, retries)
        self._last_plan_request_s = now_s
        out.append(StartPlanning(self._plan_ids, scenario, t_eff, reason))
        return out

    def plan_done(self, plan_id: int, plan: Plan, now_s: float, *, solve_wall_s: float | None = None) -> list[Output]:
        """The worker's answer for ``plan_id`` (answers for superseded ids are ignored)."""
        p = self.pending
        if p is None or p.plan_id != plan_id or self.state not in (ControlState.PLANNING, ControlState.ACTIVE):
            return [Log("debug", "plan", f"stale plan {plan_id} ignored")]
        if solve_wall_s is not None:
            self.stats.solve_wall_s.append(solve_wall_s)
            self._expected_solve_wall_s = max(0.7 * self._expected_solve_wall_s + 0.3 * solve_wall_s, solve_wall_s)
        if not plan.ok:
            return self._plan_failed(now_s, f"plan {plan.status}: {plan.message or 'no reason given'}")
        if now_s > p.t_effect_s:
            if p.retries + 1 >= _MAX_LATE_RETRIES:
                return self._plan_failed(now_s, f"plan late {_MAX_LATE_RETRIES} times (solve {solve_wall_s} s)")
            self.pending = None
            return [Log("warn", "plan", f"plan {plan_id} arrived {now_s - p.t_effect_s:.1f} s late: replanning"),
                    *self._begin_planning(now_s, p.reason, self.request.centre_ne_m if self.request else
                                          p.centre_ne_m, retries=p.retries + 1)]
        if p.pre_arc is not None and self.vehicle.position_age_s(now_s) > self.cfg.position_timeout_s:
            return self._plan_failed(now_s, "vehicle position stale when the plan arrived")
        if p.pre_arc is not None and self.vehicle.position_ned_m is not None:
            expected = p.pre_arc.at(now_s).position_ned_m
            actual = self.vehicle.position_ned_m
            dev = math.hypot(expected[0] - actual[0], expected[1] - actual[1])
            if dev > _MAX_TAKEOVER_DEVIATION_M:
                self.pending = None
                return [Log("warn", "plan", f"vehicle {dev:.0f} m off its predicted path: replanning"),
                        *self._begin_planning(now_s, p.reason, p.centre_ne_m, retries=p.retries)]
        req = self.request
        assert req is not None and plan.samples is not None
        down = p.pre_arc.down_m if p.pre_arc is not None else self.schedule.setpoint_at(p.t_effect_s).position_ned_m[2]
        seg = PlanSegment.from_samples(plan.samples, t0_s=p.t_effect_s, down_m=down)
        direction = plan.arrival_direction or req.direction
        hold = hold_after_plan(seg, centre_ne_m=p.centre_ne_m, radius_m=req.radius_m, direction=direction,
                               speed_mps=req.speed_mps, accel_mps2=self.cfg.hold_accel_mps2)
        self.pending = None
        self.stats.plans_ok += 1
        self.plan_index += 1
        self.active_plan = plan
        self.active_plan_start_s = p.t_effect_s
        self.arrival_s = seg.t_end_s
        self._arrived_logged = False
        self._planned_centre = p.centre_ne_m
        out: list[Output] = []
        if self.state is ControlState.PLANNING:
            assert p.pre_arc is not None
            self.schedule = Schedule((now_s, p.t_effect_s, seg.t_end_s), (p.pre_arc, seg, hold))
            self._stream_start_s = now_s
            self._mode_requested_s = None
            out += self._fire(ControlEvent.PLAN_READY, now_s)
        else:
            self.stats.replans += 1
            self.schedule = self.schedule.drop_before(now_s).splice(p.t_effect_s, (p.t_effect_s, seg),
                                                                     (seg.t_end_s, hold))
            out += self._fire(ControlEvent.PLAN_READY, now_s)
        out.append(PlanStarted(plan, self.plan_index, p.t_effect_s, p.reason, -down))
        out.append(CircleSet("target", p.centre_ne_m, req.radius_m, direction))
        text = (f"plan {self.plan_index}: {plan.length_m or 0:.0f} m, {plan.duration_s or 0:.0f} s, "
                f"arrive {direction}")
        return out + self._say(SEV_INFO, "info", "plan", text)

    def plan_error(self, plan_id: int, reason: str, now_s: float) -> list[Output]:
        """The worker raised (ScenarioError, a crash): the same as an infeasible plan."""
        p = self.pending
        if p is None or p.plan_id != plan_id or self.state not in (ControlState.PLANNING, ControlState.ACTIVE):
            return [Log("debug", "plan", f"stale plan error {plan_id} ignored: {reason}")]
        return self._plan_failed(now_s, reason)

    def _plan_failed(self, now_s: float, reason: str) -> list[Output]:
        self.pending = None
        self._replan_holdoff_until_s = now_s + 0.5 * self.cfg.replan_period_s
        self.stats.plans_failed += 1
        keep = "holding the current circle" if self.state is ControlState.ACTIVE else "not taking control"
        out = self._fire(ControlEvent.PLAN_FAILED, now_s)
        return out + self._say(SEV_ERROR, "error", "plan", f"{reason[:40]}; {keep}", log_text=f"{reason}; {keep}")

    # ------------------------------------------------------------------ timers
    def on_setpoint_timer(self, now_s: float) -> list[Output]:
        """Every setpoint period: link and flight checks, mode request, replan policy, one setpoint."""
        out: list[Output] = []
        v = self.vehicle
        if self.state is not ControlState.IDLE:
            # while only planning (not streaming) a late position is no danger: it is checked again when the
            # plan arrives; a silent autopilot is
            stale_hb = v.heartbeat_age_s(now_s) > self.cfg.heartbeat_timeout_s
            stale_pos = self.streaming and v.position_age_s(now_s) > self.cfg.position_timeout_s
            if stale_hb or stale_pos:
                self.stats.link_losses += 1
                what, age = ("heartbeat", v.heartbeat_age_s(now_s)) if stale_hb else \
                    ("position", v.position_age_s(now_s))
                return self._fire(ControlEvent.LINK_LOST, now_s) + self._say(
                    SEV_ERROR, "error", "link", f"vehicle {what} stale: stopped streaming",
                    log_text=f"vehicle {what} stale ({age:.2f} s): stopped streaming")
            if not v.armed or not v.airborne(altitude_min_m=self.cfg.altitude_min_m):
                return self._fire(ControlEvent.NOT_FLYING, now_s) + self._say(
                    SEV_WARNING, "warn", "control", "vehicle not flying: companion idle")
        if self.state is ControlState.STARTING:
            assert self._stream_start_s is not None
            if self._mode_requested_s is not None and now_s - self._mode_requested_s > self.cfg.mode_switch_timeout_s:
                return self._fire(ControlEvent.MODE_TIMEOUT, now_s) + self._say(
                    SEV_ERROR, "error", "control", f"autopilot did not enter {OFFBOARD_MODE[v.flavor or 'px4']}")
            if self._mode_requested_s is None and now_s - self._stream_start_s >= self.cfg.stream_warmup_s:
                self._mode_requested_s = now_s
                out.append(self._mode_command(offboard=True))
                out.append(Log("info", "control", f"requesting {OFFBOARD_MODE[v.flavor or 'px4']}"))
        if self.state is ControlState.ACTIVE:
            out += self._replan_policy(now_s)
            if self.arrival_s is not None and now_s >= self.arrival_s and not self._arrived_logged:
                self._arrived_logged = True
                out += self._say(SEV_INFO, "info", "plan", "arrived on the circle: holding it")
        if self.streaming:
            out += self._emit_setpoint(now_s)
        return out

    def _replan_policy(self, now_s: float) -> list[Output]:
        t = self.target
        if self.pending is not None or t is None or self.request is None or self._planned_centre is None:
            return []
        if now_s < self._replan_holdoff_until_s:
            return []  # a replan just failed: do not hammer the planner
        if now_s - t.t_s > self.cfg.replan_period_s:
            return []  # the target went quiet: keep the last circle
        moved = math.hypot(t.north_m - self._planned_centre[0], t.east_m - self._planned_centre[1])
        if moved > self.cfg.centre_moved_m:
            return self._begin_planning(now_s, f"target moved {moved:.0f} m", (t.north_m, t.east_m))
        if now_s - self._last_plan_request_s >= self.cfg.replan_period_s:
            return self._begin_planning(now_s, "periodic replan", (t.north_m, t.east_m))
        return []

    def _emit_setpoint(self, now_s: float) -> list[Output]:
        sp = self.schedule.setpoint_at(now_s)
        why = check_setpoint(sp, self.cfg.limits, fence_radius_m=self.cfg.geofence_radius_m,
                             altitude_min_m=self.cfg.altitude_min_m, altitude_max_m=self.cfg.altitude_max_m,
                             can_hover=self.vehicle.kind == "copter")
        if why is not None:
            self.stats.setpoints_refused += 1
            return self._fire(ControlEvent.UNSAFE, now_s) + self._say(SEV_ERROR, "error", "setpoint",
                                                                      f"{why}: holding")
        self.stats.setpoints_sent += 1
        return [self.setpoint_command(sp, now_s)]

    def setpoint_command(self, sp: Setpoint, now_s: float) -> SendSetpoint:
        ms = int(self.vehicle_time_s(now_s) * 1000) & 0xFFFFFFFF
        return SendSetpoint(ms, self.vehicle.system_id or 1, self.cfg.target_component,
                            TYPE_MASK[self.vehicle.flavor or "px4"], sp.position_ned_m, sp.velocity_ned_mps,
                            sp.accel_ned_mps2)

    def on_heartbeat_timer(self, now_s: float) -> list[Output]:
        """Every heartbeat period: our HEARTBEAT, a TIMESYNC probe, and stream-rate requests when needed."""
        out: list[Output] = [SendHeartbeat(MAV_STATE_ACTIVE if self.streaming else MAV_STATE_STANDBY),
                             SendTimesync(0, int(now_s * 1e9))]
        v = self.vehicle
        if v.system_id is not None and v.heartbeat_s is not None and now_s - self._intervals_requested_s >= 5.0 \
                and (v.position_age_s(now_s) > 0.5 or v.home is None or self._intervals_requested_s < 0):
            self._intervals_requested_s = now_s
            sysid, comp = v.system_id, self.cfg.target_component
            us = 1e6 / self.cfg.position_hz
            out += [SendCommand(sysid, comp, MAV_CMD_SET_MESSAGE_INTERVAL, (MSG_LOCAL_POSITION_NED, us, 0, 0, 0, 0, 0)),
                    SendCommand(sysid, comp, MAV_CMD_SET_MESSAGE_INTERVAL, (MSG_EXTENDED_SYS_STATE, 5e5, 0, 0, 0, 0, 0))]
            if v.home is None:
                out.append(SendCommand(sysid, comp, MAV_CMD_REQUEST_MESSAGE, (MSG_HOME_POSITION, 0, 0, 0, 0, 0, 0)))
        return out

    # ------------------------------------------------------------------ stop
    def stop(self, now_s: float, reason: str) -> list[Output]:
        """Stop streaming; if we had (or were taking) control, ask the autopilot to hold. Idempotent."""
        if self.state is ControlState.IDLE:
            return [Log("info", "control", f"{reason}: already idle")]
        had_control = self.state in STREAMING_STATES
        out = self._fire(ControlEvent.STOP, now_s)
        if had_control:
            out.append(self._mode_command(offboard=False))
        return out + self._say(SEV_INFO, "info", "control", f"{reason}: hold requested" if had_control else reason)

    # ------------------------------------------------------------------ helpers
    def _fire(self, event: ControlEvent, now_s: float) -> list[Output]:
        old = self.state
        self.state = next_state(old, event)
        out: list[Output] = []
        if self.state is ControlState.IDLE:
            self.pending = None
            self.schedule = Schedule()
            self._stream_start_s = None
            self._mode_requested_s = None
            if event in (ControlEvent.UNSAFE,):
                out.append(self._mode_command(offboard=False))
        if self.state is ControlState.STARTING and old is not ControlState.STARTING:
            self.stream_session += 1
        if old is not self.state:
            out.append(Log("info", "state", f"{old.name} -> {self.state.name} on {event.name}"))
        return out

    def _mode_command(self, *, offboard: bool) -> SendCommand:
        v = self.vehicle
        base = float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0))
        if v.flavor == "ardupilot":
            mode = _ARDUCOPTER_GUIDED if offboard else _ARDUCOPTER_LOITER
            params = (base, float(mode), 0.0, 0.0, 0.0, 0.0, 0.0)
        else:
            main, sub = _PX4_OFFBOARD if offboard else _PX4_HOLD
            params = (base, float(main), float(sub), 0.0, 0.0, 0.0, 0.0)
        return SendCommand(v.system_id or 1, self.cfg.target_component, MAV_CMD_DO_SET_MODE, params)

    def _say(self, severity: int, level: str, kind: str, text: str, *, log_text: str | None = None) -> list[Output]:
        return [SendStatusText(severity, f"companion: {text}"[:50]), Log(level, kind, log_text or text)]
