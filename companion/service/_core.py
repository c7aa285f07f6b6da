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
once and never resumes without a new request; so does a vehicle that stays off the streamed path or its
altitude beyond the ``[failsafe]`` limits (the divergence failsafe), after asking the autopilot to hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from companion.dynamics import VehicleLimits
from companion.errors import ScenarioError
from companion.modes import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED, OFFBOARD_MODE
from companion.planner import MovingTarget, Plan, Scenario, StartState, TargetCircle, validate_scenario
from companion.service._autopilot_limits import (
    cap_violations,
    cap_warnings,
    decode_param_value,
    limits_from_params,
    parameter_names,
)
from companion.service._config import ServiceConfig, check_plannable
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
    ParamValue,
    SendCommand,
    SendCommandAck,
    SendCommandInt,
    SendHeartbeat,
    SendParamRequestRead,
    SendSetpoint,
    SendStatusText,
    SendTimesync,
    TimesyncIn,
)
from companion.service._executors import (
    ExecInput,
    Executor,
    LinkTarget,
    Progress,
    cruise_param,
    executor_for,
    planning_limits,
)
from companion.service._offboard import STREAMING_STATES, ControlEvent, ControlState, next_state
from companion.service._requests import (
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    OrbitRequest,
    RequestRefused,
    StopRequest,
    parse_request,
)
from companion.service._resend import RecentRequests, Resend
from companion.service._schedule import (
    ArcSegment,
    PlanSegment,
    Schedule,
    Setpoint,
    check_setpoint,
    distance_to_path_m,
    hold_after_plan,
    sample_path,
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
_RTT_SAMPLES = 15  # TIMESYNC round trips kept for the link-delay median (one a second)
#: Commands whose ACCEPTED ack (to someone else) means the autopilot changed mode: set mode, orbit, reposition,
#: RTL, land, take-off, loiter, mission start, pause/continue.
_MODE_CHANGING_COMMANDS = frozenset({176, 34, 192, 20, 21, 22, 17, 300, 193})
_MAX_TAKEOVER_DEVIATION_M = 30.0
#: The divergence failsafe measures the vehicle against the streamed path over this window of schedule time
#: around now (a vehicle lags its timed setpoints by seconds, so it sits on the path where the setpoint was
#: earlier): far enough back for any sane lag, short enough that a circle's other side is not "the path".
_PATH_WINDOW_BEHIND_S = 30.0
_PATH_WINDOW_AHEAD_S = 5.0
_PATH_STEP_S = 0.25
_PATH_CACHE_S = 60.0


_SPEED_TOLERANCE = 0.02
#: A TIMESYNC answer this far (s, or its round trip if longer) from the vehicle-clock estimate is an outlier;
#: this many in a row that agree are a real jump of the vehicle's clock.
_TIMESYNC_TOLERANCE_S = 0.25
_TIMESYNC_JUMP_COUNT = 5
#: PARAM_REQUEST_READ rounds (one a second) before an unanswered limit parameter counts as missing
_PARAM_ATTEMPTS = 3
_PARAM_PERIOD_S = 1.0


def _at_speed(sp: Setpoint, speed_mps: float) -> Setpoint:
    """The start of a fixed-wing plan at the speed it will fly (its direction kept; geometry is what it follows)."""
    vn, ve, vd = sp.velocity_ned_mps
    speed = math.hypot(vn, ve)
    if speed < 1e-6:
        return sp
    return Setpoint(sp.t_s, sp.position_ned_m, (vn * speed_mps / speed, ve * speed_mps / speed, vd), sp.accel_ned_mps2)


def _speed_into_limits(sp: Setpoint, limits: VehicleLimits) -> Setpoint:
    """A start a hair outside [v_min, v_max] (rounding, a measured 19.9 m/s of a plane at v_min = 20) is put on
    the bound so the planner does not refuse it; anything further out is left for the planner to refuse."""
    vn, ve, vd = sp.velocity_ned_mps
    speed = math.hypot(vn, ve)
    lo, hi = limits.v_min_mps, limits.v_max_mps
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
    divergences: int = 0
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
        #: when the vehicle was first seen on the target circle (within arrival_tolerance_m) after the plan's end
        self.arrived_s: float | None = None
        self._arrival_miss_logged = False
        #: the divergence failsafe's last measurements (m) and since when they are beyond the limits
        self.cross_track_m: float | None = None
        self.altitude_error_m: float | None = None
        self._diverged_since_s: float | None = None
        self._path_cache: tuple[Schedule, np.ndarray, np.ndarray] | None = None
        self._plan_ids = 0
        self._stream_start_s: float | None = None
        self._mode_requested_s: float | None = None
        self._planned_centre: tuple[float, float] | None = None
        self._last_plan_request_s = -math.inf
        self._expected_solve_wall_s = config.expected_solve_s
        self._clock_offset_s: float | None = None
        self._rtt_s: list[float] = []
        self._timesync_outliers: list[float] = []
        #: the autopilot's limit parameters (see _autopilot_limits): asked once its flavour and kind are known
        self.params: dict[str, float] = {}
        self._param_names: tuple[str, ...] = ()
        self._param_rounds = 0
        self._param_next_s = -math.inf
        self.limits_ready = config.limits_source == "config"  # requests wait for autopilot-sourced limits
        self.limits_read = False
        self.limit_problems: list[str] = []
        self._intervals_requested_s = -math.inf
        self._replan_holdoff_until_s = -math.inf
        self.last_refusal: str = ""
        self.cruise_mps: float | None = (
            None  # a fixed-wing's cruise/trim airspeed read from the autopilot (FW_AIRSPD_TRIM)
        )
        self.plan_speed_mps: float | None = None  # the speed the last plan assumed (fixed-wing), m/s
        self.progress: Progress | None = None  # the executor's last word on where along the plan the vehicle is
        self.reference: Setpoint | None = None  # the point of the plan its last commands aimed at (local NED)
        self._executor: Executor | None = None
        self._executor_key: tuple[str | None, str | None] = (None, None)
        self._exec_state: object = None
        self.stream_session = 0  # +1 each time streaming starts (setpoint intervals are per session)
        # commands that survive loss (see _resend.py): the mode command being repeated, and recent requests
        self.resend: Resend | None = None
        self._resend_kind = ""  # "offboard" | "hold"
        self.recent = RecentRequests()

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
                out.append(
                    Log(
                        "info",
                        "link",
                        f"vehicle {event.system_id}: {self.vehicle.flavor} "
                        f"{self.vehicle.kind}, mode {self.vehicle.mode}",
                    )
                )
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
        elif isinstance(event, ParamValue):
            if (
                not self.limits_read
                and v.flavor is not None
                and v.kind is not None
                and event.param_id in parameter_names(v.flavor, v.kind)
            ):
                self.params[event.param_id] = decode_param_value(v.flavor or "", event.value, event.param_type)
            out += self._on_param(event)
        elif isinstance(event, CommandAckIn):
            out += self._on_ack(event, now_s)
        return out

    def _on_param(self, ev: ParamValue) -> list[Output]:
        """The airspeed a fixed-wing will fly (PX4: FW_AIRSPD_TRIM), read from the autopilot for its plans."""
        name = cruise_param(self.vehicle.flavor, self.vehicle.kind)
        if name is None or ev.param_id != name or not (math.isfinite(ev.value) and ev.value > 0):
            return []
        if self.cruise_mps != ev.value:
            self.cruise_mps = ev.value
            return [Log("info", "limits", f"{name} = {ev.value:g} m/s: fixed-wing plans are made at that speed")]
        return []

    def _on_timesync(self, ev: TimesyncIn, now_s: float) -> list[Output]:
        now_ns = int(now_s * 1e9)
        if ev.tc1 == 0:  # a request from the vehicle: answer with our clock
            return [SendTimesync(now_ns, ev.ts1)]
        rtt_ns = now_ns - ev.ts1
        if not 0 <= rtt_ns < 1e9:  # not an answer to one of ours (ts1 is our stamp)
            return []
        self._rtt_s.append(rtt_ns * 1e-9)  # (issue 13: the link's delay, to lead the setpoints by)
        del self._rtt_s[:-_RTT_SAMPLES]
        offset = ev.tc1 * 1e-9 - (ev.ts1 + now_ns) * 0.5e-9
        if self._clock_offset_s is None:
            self._clock_offset_s = offset
            return []
        # issue 10 row 12: vehicle samples around a takeover were stamped 6-116 s early, decaying like this
        # filter recovering from one wrong measurement mixed in at 20 %. A measurement further from the estimate
        # than its own round trip (the most a true answer can be off) is not mixed in; several that agree
        # with each other are a clock that really jumped (an autopilot reboot) and replace the estimate.
        tol_s = max(_TIMESYNC_TOLERANCE_S, rtt_ns * 1e-9)
        if abs(offset - self._clock_offset_s) <= tol_s:
            self._clock_offset_s = 0.8 * self._clock_offset_s + 0.2 * offset
            self._timesync_outliers.clear()
            return []
        self._timesync_outliers.append(offset)
        out: list[Output] = [
            Log(
                "debug",
                "link",
                f"TIMESYNC answer {offset - self._clock_offset_s:+.3f} s off the vehicle clock estimate: ignored",
            )
        ]
        recent = self._timesync_outliers[-_TIMESYNC_JUMP_COUNT:]
        if len(recent) == _TIMESYNC_JUMP_COUNT and max(recent) - min(recent) <= 2 * _TIMESYNC_TOLERANCE_S:
            new = sorted(recent)[len(recent) // 2]
            out = [
                Log(
                    "warn",
                    "link",
                    f"vehicle clock jumped by {new - self._clock_offset_s:+.3f} s "
                    f"({_TIMESYNC_JUMP_COUNT} TIMESYNC answers agree): re-synchronised",
                )
            ]
            self._clock_offset_s = new
            self._timesync_outliers.clear()
        del self._timesync_outliers[:-_TIMESYNC_JUMP_COUNT]
        return out

    def _on_ack(self, ack: CommandAckIn, now_s: float) -> list[Output]:
        """Entering our mode is trusted from the HEARTBEAT only, never from an ACK. But the autopilot accepting
        someone else's mode-changing command means the pilot or a GCS has taken over: let go at once (stopping
        is always safe), without waiting up to a heartbeat period for the HEARTBEAT to say so."""
        ours = ack.target_system == (self.vehicle.system_id or 0) and ack.target_component == self.cfg.component_id
        if (
            ours
            or ack.source_component != 1
            or ack.result != MAV_RESULT_ACCEPTED
            or ack.command not in _MODE_CHANGING_COMMANDS
            or self.state not in STREAMING_STATES
        ):
            return []
        self.stats.mode_losses += 1
        return self._fire(ControlEvent.MODE_LOST, now_s) + self._say(
            SEV_WARNING, "warn", "control", f"command {ack.command} from {ack.target_system}: companion idle"
        )

    def _check_mode(self, now_s: float) -> list[Output]:
        v = self.vehicle
        ours = v.flavor is not None and v.mode == OFFBOARD_MODE[v.flavor]
        if self.state is ControlState.STARTING and ours and self._mode_requested_s is not None:
            out = self._fire(ControlEvent.MODE_CONFIRMED, now_s) + self._retime_hover_start()
            return [*out, Log("info", "control", f"{v.mode} confirmed by HEARTBEAT: streaming the plan")]
        if self.state is ControlState.ACTIVE and not ours:
            self.stats.mode_losses += 1
            out = self._fire(ControlEvent.MODE_LOST, now_s)
            return out + self._say(SEV_WARNING, "warn", "control", f"mode changed to {v.mode}: companion idle")
        if self.streaming and not v.armed:
            return self._fire(ControlEvent.NOT_FLYING, now_s) + self._say(
                SEV_WARNING, "warn", "control", "vehicle disarmed: companion idle"
            )
        return []

    # ------------------------------------------------------------------ requests
    def _on_command(self, cmd: CommandRequest, now_s: float) -> list[Output]:
        if cmd.target_component != self.cfg.component_id:
            return []  # not ours (the autopilot answers its own commands)
        if self.vehicle.system_id is not None and cmd.target_system not in (0, self.vehicle.system_id):
            return []
        again = self.recent.answered(cmd, now_s)
        if again is not None:  # a resend whose ACK was lost: the same answer, not a second start
            return [
                SendCommandAck(cmd.command, again, cmd.source_system, cmd.source_component),
                Log("info", "request", f"command {cmd.command} resent by {cmd.source_system}: answered {again} again"),
            ]
        try:
            req = parse_request(
                cmd,
                vehicle=self.vehicle,
                limits=self.cfg.limits,
                allowed_gcs=self.cfg.allowed_gcs_ids,
                fence_radius_m=self.cfg.geofence_radius_m,
                configured_speed_mps=self.cfg.default_speed_mps,
                altitude_min_m=self.cfg.altitude_min_m,
                now_s=now_s,
                position_timeout_s=self.cfg.position_timeout_s,
            )
        except RequestRefused as exc:
            self.stats.requests_denied += 1
            self.last_refusal = exc.reason
            return [
                SendCommandAck(cmd.command, exc.result, cmd.source_system, cmd.source_component),
                *self._say(SEV_WARNING, "warn", "request", f"refused: {exc.reason}"),
            ]
        if isinstance(req, OrbitRequest) and (self.limit_problems or not self.limits_ready):
            why = self.limit_problems[0] if self.limit_problems else "reading the autopilot's limits"
            result = MAV_RESULT_DENIED if self.limit_problems else MAV_RESULT_TEMPORARILY_REJECTED
            self.stats.requests_denied += 1
            self.last_refusal = why
            return [
                SendCommandAck(cmd.command, result, cmd.source_system, cmd.source_component),
                *self._say(SEV_WARNING, "warn", "request", f"refused: {why}"),
            ]
        if isinstance(req, OrbitRequest):
            # the planner's own check of the very problem it will get, before ACCEPTED: a request is never
            # accepted and then refused by the planner for its input (a solve that finds no plan still can)
            target, self.target = self.target, None
            try:
                validate_scenario(self._scenario(now_s, req, req.centre_ne_m, 0)[0])
            except ScenarioError as exc:
                self.stats.requests_denied += 1
                self.last_refusal = f"not plannable: {exc}"
                return [
                    SendCommandAck(cmd.command, MAV_RESULT_DENIED, cmd.source_system, cmd.source_component),
                    *self._say(
                        SEV_WARNING,
                        "warn",
                        "request",
                        f"refused: {exc}"[:200],
                        log_text=f"refused: not plannable: {exc}",
                    ),
                ]
            finally:
                self.target = target
        ack = SendCommandAck(cmd.command, MAV_RESULT_ACCEPTED, cmd.source_system, cmd.source_component)
        self.recent.remember(cmd, MAV_RESULT_ACCEPTED, now_s)
        if isinstance(req, StopRequest):
            return [ack, *self.stop(now_s, "stop requested")]
        self.request = req
        self.target = None
        text = (
            f"orbit accepted: r {req.radius_m:.0f} m {'either' if req.either_direction else req.direction} "
            f"{req.speed_mps:.0f} m/s"
        )
        out: list[Output] = [
            ack,
            *self._say(SEV_INFO, "info", "request", text),
            CircleSet("target", req.centre_ne_m, req.radius_m, "either" if req.either_direction else req.direction),
        ]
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

    def _scenario(
        self, now_s: float, req: OrbitRequest, centre_ne_m: tuple[float, float], retries: int
    ) -> tuple[Scenario, float, ArcSegment | None, tuple[float, float]]:
        """The planning problem for ``req`` asked at ``now_s``: the start predicted at the moment the plan takes
        effect (the vehicle's own arc, or our schedule when we fly it), the circle (moved with the target).
        Returns (scenario, t_effect_s, pre_arc, centre_ne_m). Pure: changes nothing."""
        t_eff = now_s + self._latency_s() * (1.5**retries)
        if self.state is ControlState.ACTIVE:  # a path-indexed executor predicts from where the aircraft is
            own = getattr(self.executor, "replan_start", None)
            ahead = own(self._exec_input(now_s), self._exec_state, t_eff) if own is not None else None
            start = ahead if ahead is not None else self.schedule.setpoint_at(t_eff)
            pre_arc = None
        else:
            pre_arc = predict_arc(self.vehicle)
            start = pre_arc.at(t_eff)
        limits, v_plan = planning_limits(
            self.cfg.limits,
            flavor=self.vehicle.flavor,
            kind=self.vehicle.kind,
            cruise_mps=self.cruise_mps or self.cfg.default_speed_mps or None,
        )
        start = _speed_into_limits(start, limits) if v_plan is None else _at_speed(start, v_plan)
        target = self.target
        moving = None
        if target is not None:
            centre_ne_m = (
                target.north_m + target.v_north_mps * (t_eff - target.t_s),
                target.east_m + target.v_east_mps * (t_eff - target.t_s),
            )
            moving = MovingTarget(
                north_m=centre_ne_m[0],
                east_m=centre_ne_m[1],
                v_north_mps=target.v_north_mps,
                v_east_mps=target.v_east_mps,
            )
        direction = "either" if req.either_direction else req.direction
        scenario = Scenario(
            start=StartState(
                north_m=start.position_ned_m[0],
                east_m=start.position_ned_m[1],
                v_north_mps=start.velocity_ned_mps[0],
                v_east_mps=start.velocity_ned_mps[1],
            ),
            circle=TargetCircle(
                north_m=centre_ne_m[0],
                east_m=centre_ne_m[1],
                radius_m=req.radius_m,
                direction=direction,  # type: ignore[arg-type]
            ),
            limits=limits,
            target=moving,
            id=f"plan-{self._plan_ids + 1}",
        )
        return scenario, t_eff, pre_arc, centre_ne_m

    def _begin_planning(
        self, now_s: float, reason: str, centre_ne_m: tuple[float, float], retries: int = 0
    ) -> list[Output]:
        req = self.request
        assert req is not None
        scenario, t_eff, pre_arc, centre_ne_m = self._scenario(now_s, req, centre_ne_m, retries)
        out: list[Output] = self._fire(ControlEvent.REQUEST, now_s)
        self._plan_ids += 1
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
            return [
                Log("warn", "plan", f"plan {plan_id} arrived {now_s - p.t_effect_s:.1f} s late: replanning"),
                *self._begin_planning(
                    now_s, p.reason, self.request.centre_ne_m if self.request else p.centre_ne_m, retries=p.retries + 1
                ),
            ]
        if p.pre_arc is not None and self.vehicle.position_age_s(now_s) > self.cfg.position_timeout_s:
            return self._plan_failed(now_s, "vehicle position stale when the plan arrived")
        if p.pre_arc is not None and self.vehicle.position_ned_m is not None:
            expected = p.pre_arc.at(now_s).position_ned_m
            actual = self.vehicle.position_ned_m
            dev = math.hypot(expected[0] - actual[0], expected[1] - actual[1])
            if dev > _MAX_TAKEOVER_DEVIATION_M:
                self.pending = None
                return [
                    Log("warn", "plan", f"vehicle {dev:.0f} m off its predicted path: replanning"),
                    *self._begin_planning(now_s, p.reason, p.centre_ne_m, retries=p.retries),
                ]
        req = self.request
        assert req is not None and plan.samples is not None
        down = p.pre_arc.down_m if p.pre_arc is not None else self.schedule.setpoint_at(p.t_effect_s).position_ned_m[2]
        seg = PlanSegment.from_samples(plan.samples, t0_s=p.t_effect_s, down_m=down)
        direction = plan.arrival_direction or req.direction
        hold = hold_after_plan(
            seg,
            centre_ne_m=p.centre_ne_m,
            radius_m=req.radius_m,
            direction=direction,
            speed_mps=req.speed_mps,
            accel_mps2=self.cfg.hold_accel_mps2,
        )
        self.pending = None
        self.stats.plans_ok += 1
        self.plan_index += 1
        self.active_plan = plan
        self.active_plan_start_s = p.t_effect_s
        self.arrival_s = seg.t_end_s
        self._arrived_logged = False
        self.arrived_s = None
        self._arrival_miss_logged = False
        self._planned_centre = p.centre_ne_m
        self._exec_state = None
        self.plan_speed_mps = planning_limits(
            self.cfg.limits,
            flavor=self.vehicle.flavor,
            kind=self.vehicle.kind,
            cruise_mps=self.cruise_mps or self.cfg.default_speed_mps or None,
        )[1]
        out: list[Output] = []
        if self.state is ControlState.PLANNING:
            assert p.pre_arc is not None
            self.schedule = Schedule((now_s, p.t_effect_s, seg.t_end_s), (p.pre_arc, seg, hold))
            self._stream_start_s = now_s
            self._mode_requested_s = None
            out += self._fire(ControlEvent.PLAN_READY, now_s)
        else:
            self.stats.replans += 1
            self.schedule = self.schedule.drop_before(now_s).splice(
                p.t_effect_s, (p.t_effect_s, seg), (seg.t_end_s, hold)
            )
            out += self._fire(ControlEvent.PLAN_READY, now_s)
        out.append(PlanStarted(plan, self.plan_index, p.t_effect_s, p.reason, -down))
        out.append(CircleSet("target", p.centre_ne_m, req.radius_m, direction))
        text = (
            f"plan {self.plan_index}: {plan.length_m or 0:.0f} m, {plan.duration_s or 0:.0f} s, "
            f"arrive {direction}" + ("" if self.plan_speed_mps is None else f", at {self.plan_speed_mps:.1f} m/s")
        )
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
        return out + self._say(SEV_ERROR, "error", "plan", f"{reason[:80]}; {keep}", log_text=f"{reason}; {keep}")

    # ------------------------------------------------------------------ timers
    def on_setpoint_timer(self, now_s: float) -> list[Output]:
        """Every setpoint period: link and flight checks, mode request, replan policy, one setpoint."""
        out: list[Output] = self.resend_due(now_s) + self._param_tick(now_s)
        v = self.vehicle
        if self.state is not ControlState.IDLE:
            # while only planning (not streaming) a late position is no danger: it is checked again when the
            # plan arrives; a silent autopilot is
            stale_hb = v.heartbeat_age_s(now_s) > self.cfg.heartbeat_timeout_s
            stale_pos = self.streaming and v.position_age_s(now_s) > self.cfg.position_timeout_s
            if stale_hb or stale_pos:
                self.stats.link_losses += 1
                what, age = (
                    ("heartbeat", v.heartbeat_age_s(now_s)) if stale_hb else ("position", v.position_age_s(now_s))
                )
                return self._fire(ControlEvent.LINK_LOST, now_s) + self._say(
                    SEV_ERROR,
                    "error",
                    "link",
                    f"vehicle {what} stale: stopped streaming",
                    log_text=f"vehicle {what} stale ({age:.2f} s): stopped streaming",
                )
            if not v.armed or not v.airborne(altitude_min_m=self.cfg.altitude_min_m):
                return self._fire(ControlEvent.NOT_FLYING, now_s) + self._say(
                    SEV_WARNING, "warn", "control", "vehicle not flying: companion idle"
                )
        if self.state is ControlState.STARTING:
            assert self._stream_start_s is not None
            if self._mode_requested_s is not None and now_s - self._mode_requested_s > self.cfg.mode_switch_timeout_s:
                return self._fire(ControlEvent.MODE_TIMEOUT, now_s) + self._say(
                    SEV_ERROR, "error", "control", f"autopilot did not enter {OFFBOARD_MODE[v.flavor or 'px4']}"
                )
            if self._mode_requested_s is None and now_s - self._stream_start_s >= self.cfg.stream_warmup_s:
                self._mode_requested_s = now_s
                self._start_resend("offboard", self._mode_command(offboard=True, now_s=now_s), now_s)
                out.append(Log("info", "control", f"requesting {OFFBOARD_MODE[v.flavor or 'px4']}"))
            if self._resend_kind == "offboard" and self.resend is not None:
                again = self.resend.due(now_s)  # every 0.5 s until the HEARTBEAT shows it (or the timeout above)
                if again is not None:
                    out.append(again)
        if self.state is ControlState.ACTIVE:
            diverged = self._divergence(now_s)
            if diverged:
                return out + diverged
            out += self._replan_policy(now_s)
            out += self._arrival(now_s)
        if self.streaming:
            out += self._emit_setpoint(now_s)
        return out

    def _retime_hover_start(self) -> list[Output]:
        """A plan from a hover that took effect before we even asked for the mode starts when we asked.

        Issue 10 row 5: a vehicle that enters OFFBOARD/GUIDED after its plan took effect starts that much behind
        (when a long solve has eaten the planning budget and the stream's warm-up ends after the plan's start;
        the 1.3 s a simulated copter runs behind from a hover is the airframe's drag, see docs/service.md
        "Tracking", not this). The autopilot flies itself until it switches; hovering,
        it is still at the plan's start, so the plan (and the hold after it) is moved to begin at the mode
        request: an exact shift in time, no jump. A vehicle that was moving has moved on: nothing is shifted.
        """
        t_eff, t_req = self.active_plan_start_s, self._mode_requested_s
        segs = self.schedule.segments
        if t_eff is None or t_req is None or t_req <= t_eff or len(segs) != 3:
            return []
        pre, seg, hold = segs
        if not isinstance(pre, ArcSegment) or math.hypot(*pre.v0_ne_mps) > 0.0 or not isinstance(seg, PlanSegment):
            return []
        dt = t_req - t_eff
        seg2, hold2 = replace(seg, t0_s=seg.t0_s + dt), replace(hold, t0_s=hold.t0_s + dt)
        self.schedule = Schedule((self.schedule.starts_s[0], seg2.t0_s, hold2.t0_s), (pre, seg2, hold2))
        self.active_plan_start_s = seg2.t0_s
        self.arrival_s = seg2.t_end_s
        return [
            Log(
                "info",
                "plan",
                f"plan from the hover moved {dt:.2f} s later, to the mode request: the "
                "vehicle was still hovering at its start",
            )
        ]

    # ------------------------------------------------------------------ limits from the autopilot
    def _param_tick(self, now_s: float) -> list[Output]:
        """Ask for the autopilot's limit parameters (once its flavour and kind are known), a round a second,
        three rounds at most; then settle the limits (``limits.source``) and check them against the caps."""
        v = self.vehicle
        if self.limits_read or v.flavor is None or v.kind is None or v.system_id is None or now_s < self._param_next_s:
            return []
        if not self._param_names:
            self._param_names = parameter_names(v.flavor, v.kind)
        missing = [n for n in self._param_names if n not in self.params]
        if self._param_rounds >= _PARAM_ATTEMPTS or not missing or not self._param_names:
            return self._settle_limits(now_s)
        self._param_rounds += 1
        self._param_next_s = now_s + _PARAM_PERIOD_S
        out: list[Output] = [SendParamRequestRead(v.system_id, self.cfg.target_component, n) for n in missing]
        if self._param_rounds == 1:
            out.append(Log("info", "limits", f"reading {', '.join(missing)} from the autopilot"))
        return out

    def _settle_limits(self, now_s: float) -> list[Output]:
        from companion.errors import ConfigError

        v = self.vehicle
        assert v.flavor is not None and v.kind is not None
        self.limits_read = True
        out: list[Output] = []
        got = ", ".join(f"{k} = {x:g}" for k, x in sorted(self.params.items())) or "none"
        out.append(Log("info", "limits", f"autopilot parameters: {got}"))
        if self.cfg.limits_source == "autopilot":
            try:
                limits, sources, warnings = limits_from_params(
                    v.flavor, v.kind, self.params, self.cfg.limits, speed_margin=self.cfg.autopilot_speed_margin
                )
                check_plannable(limits)
            except ConfigError as exc:
                self.limit_problems = [f"limits from the autopilot refused: {exc}"]
                return out + self._say(
                    SEV_ERROR, "error", "limits", "autopilot limits unusable", log_text=self.limit_problems[0]
                )
            for w in warnings:
                out.append(Log("warn", "limits", w))
            for src in sources:
                value = getattr(limits, src.field)
                out.append(Log("info", "limits", f"limits.{src.field} = {value} from {src.source}"))
            self.cfg = replace(self.cfg, limits=limits)
            self._executor = None  # (re)made with the new limits on next use
            self.limits_ready = True
            return out
        problems = cap_violations(self.cfg.limits, v.flavor, v.kind, self.params)
        for w in cap_warnings(
            self.cfg.limits, v.flavor, v.kind, self.params, speed_margin=self.cfg.autopilot_speed_margin
        ):
            out.append(Log("warn", "limits", w))
        if not self.params and self._param_names:
            out.append(
                Log(
                    "warn",
                    "limits",
                    f"the autopilot answered none of {', '.join(self._param_names)}: configured limits not checked",
                )
            )
        if problems:
            self.limit_problems = problems
            for pr in problems:
                out += self._say(
                    SEV_ERROR,
                    "error",
                    "limits",
                    "limit above the autopilot's cap",
                    log_text=f'{pr}: requests refused until [limits] is fixed (or source = "autopilot")',
                )
        return out

    def _arrival(self, now_s: float) -> list[Output]:
        """ "Arrived on the circle" once the plan has ended *and* the vehicle is within arrival_tolerance_m of
        the circle; a plan whose clock ran out with the vehicle elsewhere is said so, once."""
        # a time-indexed stream ends with the plan's clock; a path-indexed one (fixed-wing) by arc length
        progress = self.progress
        if progress is None or getattr(self._executor, "name", "time") == "time":
            ended = self.arrival_s is not None and now_s >= self.arrival_s
        else:
            ended = progress.on_circle
        if self.arrival_s is None or not ended or self._arrived_logged or self.request is None:
            return []
        p, centre = self.vehicle.position_ned_m, self._planned_centre
        if p is None or centre is None:
            return []
        off = abs(math.hypot(p[0] - centre[0], p[1] - centre[1]) - self.request.radius_m)
        if off <= self.cfg.arrival_tolerance_m:
            self._arrived_logged = True
            self.arrived_s = now_s
            late = now_s - self.arrival_s
            return self._say(
                SEV_INFO,
                "info",
                "plan",
                "arrived on the circle: holding it",
                log_text=f"arrived on the circle ({off:.1f} m off it, {late:.1f} s after the plan's end): holding it",
            )
        if not self._arrival_miss_logged:
            self._arrival_miss_logged = True
            return self._say(
                SEV_WARNING,
                "warn",
                "plan",
                f"plan ended {off:.0f} m off the circle",
                log_text=f"plan ended with the vehicle {off:.1f} m off the circle "
                f"(tolerance {self.cfg.arrival_tolerance_m:g} m): not arrived yet",
            )
        return []

    def _path_near(self, now_s: float) -> np.ndarray:
        """The streamed path (n, 3) over [now - behind, now + ahead], from a cache rebuilt when the schedule
        changes or runs out."""
        c = self._path_cache
        t0, t1 = now_s - _PATH_WINDOW_BEHIND_S, now_s + _PATH_WINDOW_AHEAD_S
        if c is None or c[0] is not self.schedule or c[1][0] > t0 + _PATH_STEP_S or c[1][-1] < t1:
            t, pts = sample_path(self.schedule, t0, t1 + _PATH_CACHE_S, _PATH_STEP_S)
            c = self._path_cache = (self.schedule, t, pts)
        t, pts = c[1], c[2]
        i0, i1 = np.searchsorted(t, t0, side="left"), np.searchsorted(t, t1, side="right")
        return pts[max(i0 - 1, 0) : i1 + 1]

    def _divergence(self, now_s: float) -> list[Output]:
        """The divergence failsafe: cross-track (distance to the streamed path) or altitude error beyond the
        ``[failsafe]`` limits for ``divergence_time_s`` -> ask the autopilot to hold and go idle, saying why."""
        p = self.vehicle.position_ned_m
        if p is None or self.schedule.empty:
            return []
        pr = self.progress
        if getattr(self.executor, "path_indexed", False) and pr is not None and math.isfinite(pr.cross_track_m):
            xt = abs(pr.cross_track_m)  # a path-indexed executor's own geometric cross-track (it may run ahead
        else:  # of or behind the clock without leaving the path)
            path = self._path_near(now_s)
            xt = distance_to_path_m(path[:, :2], (p[0], p[1]))
        d_alt = abs(p[2] - self.schedule.setpoint_at(now_s).position_ned_m[2])
        self.cross_track_m, self.altitude_error_m = xt, d_alt
        cfg = self.cfg
        if xt <= cfg.cross_track_max_m and d_alt <= cfg.altitude_error_max_m:
            self._diverged_since_s = None
            return []
        if self._diverged_since_s is None:
            self._diverged_since_s = now_s
        held = now_s - self._diverged_since_s
        if held < cfg.divergence_time_s:
            return []
        self._diverged_since_s = None
        self.stats.divergences += 1
        if xt > cfg.cross_track_max_m:
            short = f"{xt:.0f} m off the path"
            long = f"vehicle {xt:.1f} m off the path (limit {cfg.cross_track_max_m:g} m)"
        else:
            short = f"altitude {d_alt:.0f} m off"
            long = f"vehicle altitude {d_alt:.1f} m off the setpoint's (limit {cfg.altitude_error_max_m:g} m)"
        return self._fire(ControlEvent.DIVERGED, now_s) + self._say(
            SEV_ERROR,
            "error",
            "failsafe",
            f"{short}: hold",
            log_text=f"{long} for {held:.1f} s: hold requested, companion idle",
        )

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

    @property
    def executor(self) -> Executor:
        """The executor for this vehicle (:mod:`companion.service._executors`), chosen by flavour and kind."""
        key = (self.vehicle.flavor, self.vehicle.kind)
        if self._executor is None or key != self._executor_key:
            self._executor = executor_for(*key, limits=self.cfg.limits)
            self._executor_key = key
            self._exec_state = None
        return self._executor

    @property
    def link_delay_s(self) -> float:
        """One-way delay of the link to the autopilot, s: half the median TIMESYNC round trip (0 before any).

        A setpoint sent now reaches the autopilot this much later, so the executors are asked for the setpoint
        of that moment (issue 13: on a 300-500 ms link, setpoints aimed at "now" arrived late by that much)."""
        if not self._rtt_s:
            return 0.0
        rtts = sorted(self._rtt_s)
        return 0.5 * rtts[len(rtts) // 2]

    def _exec_input(self, now_s: float) -> ExecInput:
        ms = int(self.vehicle_time_s(now_s) * 1000) & 0xFFFFFFFF
        return ExecInput(
            now_s + self.link_delay_s,
            self.schedule,
            self.vehicle,
            LinkTarget(self.vehicle.system_id or 1, self.cfg.target_component, ms),
            active=self.state is ControlState.ACTIVE,
            arrival_tolerance_m=getattr(self.cfg, "arrival_tolerance_m", 10.0),
        )

    def _emit_setpoint(self, now_s: float) -> list[Output]:
        step = self.executor.step(self._exec_input(now_s), self._exec_state)
        self._exec_state, self.progress, self.reference = step.state, step.progress, step.reference
        sp = step.reference
        why = check_setpoint(
            sp,
            self.cfg.limits,
            fence_radius_m=self.cfg.geofence_radius_m,
            altitude_min_m=self.cfg.altitude_min_m,
            altitude_max_m=self.cfg.altitude_max_m,
            can_hover=self.vehicle.kind == "copter",
        )
        if why is not None:
            self.stats.setpoints_refused += 1
            return self._fire(ControlEvent.UNSAFE, now_s) + self._say(SEV_ERROR, "error", "setpoint", f"{why}: holding")
        self.stats.setpoints_sent += 1 if step.commands else 0
        return list(step.commands)

    def setpoint_command(self, sp: Setpoint, now_s: float) -> SendSetpoint:
        ms = int(self.vehicle_time_s(now_s) * 1000) & 0xFFFFFFFF
        return SendSetpoint(
            ms,
            self.vehicle.system_id or 1,
            self.cfg.target_component,
            TYPE_MASK[self.vehicle.flavor or "px4"],
            sp.position_ned_m,
            sp.velocity_ned_mps,
            sp.accel_ned_mps2,
        )

    def on_heartbeat_timer(self, now_s: float) -> list[Output]:
        """Every heartbeat period: our HEARTBEAT, a TIMESYNC probe, and stream-rate requests when needed."""
        out: list[Output] = [
            SendHeartbeat(MAV_STATE_ACTIVE if self.streaming else MAV_STATE_STANDBY),
            SendTimesync(0, int(now_s * 1e9)),
        ]
        v = self.vehicle
        if (
            v.system_id is not None
            and v.heartbeat_s is not None
            and now_s - self._intervals_requested_s >= 5.0
            and (v.position_age_s(now_s) > 0.5 or v.home is None or self._intervals_requested_s < 0)
        ):
            self._intervals_requested_s = now_s
            sysid, comp = v.system_id, self.cfg.target_component
            us = 1e6 / self.cfg.position_hz
            out += [
                SendCommand(sysid, comp, MAV_CMD_SET_MESSAGE_INTERVAL, (MSG_LOCAL_POSITION_NED, us, 0, 0, 0, 0, 0)),
                SendCommand(sysid, comp, MAV_CMD_SET_MESSAGE_INTERVAL, (MSG_EXTENDED_SYS_STATE, 5e5, 0, 0, 0, 0, 0)),
            ]
            if v.home is None:
                out.append(SendCommand(sysid, comp, MAV_CMD_REQUEST_MESSAGE, (MSG_HOME_POSITION, 0, 0, 0, 0, 0, 0)))
        name = cruise_param(v.flavor, v.kind)
        if name is not None and self.cruise_mps is None and v.system_id is not None:
            out.append(SendParamRequestRead(v.system_id, self.cfg.target_component, name))  # until answered
        return out

    # ------------------------------------------------------------------ stop
    def stop(self, now_s: float, reason: str) -> list[Output]:
        """Stop streaming; if we had (or were taking) control, ask the autopilot to hold. Idempotent."""
        if self.state is ControlState.IDLE:
            return [Log("info", "control", f"{reason}: already idle")]
        had_control = self.state in STREAMING_STATES
        out = self._fire(ControlEvent.STOP, now_s)
        if had_control:
            out += self._start_hold(now_s)
        return out + self._say(SEV_INFO, "info", "control", f"{reason}: hold requested" if had_control else reason)

    # ------------------------------------------------------------------ helpers
    def _fire(self, event: ControlEvent, now_s: float) -> list[Output]:
        old = self.state
        self.state = next_state(old, event)
        out: list[Output] = []
        if old in STREAMING_STATES and self.state is ControlState.IDLE and not self.schedule.empty:
            out += self.executor.release(self._exec_input(now_s))  # (ArduPlane: clear its heading mode)
        if self.state is ControlState.IDLE:
            self.recent.forget()  # what was accepted is over: the same request again is a new one
            self.pending = None
            self.schedule = Schedule()
            self._stream_start_s = None
            self._mode_requested_s = None
            self._diverged_since_s = None
            self._exec_state = None
            self.progress = None
            if event in (ControlEvent.UNSAFE, ControlEvent.DIVERGED):
                out += self._start_hold(now_s)
        if self.state is ControlState.STARTING and old is not ControlState.STARTING:
            self.stream_session += 1
        if (self._resend_kind == "offboard" and self.state is not ControlState.STARTING) or (
            self._resend_kind == "hold" and self.state is not ControlState.IDLE
        ):
            self.resend, self._resend_kind = None, ""  # confirmed, given up, or a new request: stop repeating
        if old is not self.state:
            out.append(Log("info", "state", f"{old.name} -> {self.state.name} on {event.name}"))
        return out

    def _start_resend(self, kind: str, cmd: SendCommand | SendCommandInt, now_s: float) -> None:
        self.resend, self._resend_kind = Resend(cmd, now_s, self.cfg.mode_switch_timeout_s), kind

    def _start_hold(self, now_s: float) -> list[Output]:
        self._start_resend("hold", self._mode_command(offboard=False, now_s=now_s), now_s)
        return self.resend_due(now_s)

    @property
    def hold_pending(self) -> bool:
        """A hold command is being repeated until the HEARTBEAT shows the vehicle left our mode."""
        return self._resend_kind == "hold" and self.resend is not None

    def resend_due(self, now_s: float) -> list[Output]:
        """The hold command again (every 0.5 s) while the HEARTBEAT still shows our mode, up to the timeout."""
        r = self.resend
        if r is None or self._resend_kind != "hold":
            return []
        v = self.vehicle
        if r.sent and (v.flavor is None or v.mode != OFFBOARD_MODE[v.flavor] or not v.armed):
            self.resend, self._resend_kind = None, ""
            return [Log("info", "control", f"hold confirmed by HEARTBEAT ({v.mode}) after {r.sent} command(s)")]
        if r.expired(now_s):
            self.resend, self._resend_kind = None, ""
            return [
                Log(
                    "warn",
                    "control",
                    f"vehicle still {v.mode} after {r.sent} hold command(s): the autopilot's "
                    "offboard-loss failsafe takes over",
                )
            ]
        again = r.due(now_s)
        return [again] if again is not None else []

    def _mode_command(self, *, offboard: bool, now_s: float = 0.0) -> SendCommand | SendCommandInt:
        own = self.executor.mode_command(self._exec_input(now_s), offboard=offboard)
        if own is not None:  # (ArduPlane: DO_REPOSITION to the safe loiter point; LOITER is 12, not 5)
            return own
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
        # up to 126 characters, sent in MAVLink 2 chunks (companion._statustext), not cut at 50
        return [SendStatusText(severity, f"companion: {text}"), Log(level, kind, log_text or text)]
