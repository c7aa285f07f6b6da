"""The simulated autopilot as a pure core: MAVLink bytes in, MAVLink bytes out, time passed in as ``now_s``.

:class:`Autopilot` owns the codec (:mod:`sitl_bridge.protocol`), the flight-mode/arming state machine
(:mod:`sitl_bridge._transitions`), the point-mass vehicle (:mod:`sitl_bridge.vehicle`), the parameter table and
the message streams. It has no sockets and never reads a clock: a shell calls

- ``receive(data, now_s)`` with each datagram (it first advances the physics to ``now_s``);
- ``advance(now_s)`` whenever time passes (physics steps of ``physics_dt_s``, timeouts, streams);
- ``data_to_send()`` to collect the frames to send to *every* client.

Flavour behaviour (see ENVIRONMENT.md): PX4 enters OFFBOARD as soon as one offboard setpoint is fresh (younger than
``COM_OF_LOSS_T``; commander's ``offboardCheck.cpp`` below) and falls back to AUTO.LOITER with a STATUSTEXT when none
came for ``COM_OF_LOSS_T``;
ArduPilot's GUIDED keeps a position target forever but drops a velocity/acceleration target after
``GUID_TIMEOUT`` (the vehicle stops and holds where it is); an ArduPilot ``plane`` ignores
SET_POSITION_TARGET_LOCAL_NED (a STATUSTEXT says so once) and takes altitude only from _GLOBAL_INT.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from companion.dynamics import VehicleLimits
from companion.errors import ConfigError
from companion.modes import Flavor, mode_name, px4_mode_name
from sitl_bridge import _fw_arduplane as apl
from sitl_bridge import _outbound as out
from sitl_bridge._limit_params import limit_params_for
from sitl_bridge._response import ResponseInput, ResponseKind, response_for
from sitl_bridge._transitions import Conditions, Event, FlightState, TransitionDenied, initial_state, transition
from sitl_bridge.protocol import (
    BadSetpoint,
    Command,
    GlobalSetpoint,
    Home,
    LocalSetpoint,
    MavlinkCodec,
    Message,
    Other,
    local_from_global,
    to_event,
)
from sitl_bridge.vehicle import (
    SITL_COPTER_DRAG,
    Circle,
    Guidance,
    Idle,
    Launch,
    Setpoint,
    Track,
    VehicleConfig,
    VehicleState,
    hold_circle,
    measure,
    step,
)

__all__ = ["DEFAULT_STREAM_INTERVALS_S", "OFFBOARD_STREAM_MIN_S", "Autopilot", "AutopilotConfig", "StatusText"]

#: How long setpoints must have streamed before PX4 accepts OFFBOARD, s: none. PX4's commander makes OFFBOARD
#: available when the last ``offboard_control_mode`` (published by the mavlink receiver with every
#: SET_POSITION_TARGET_*) is younger than ``COM_OF_LOSS_T`` and names a controlled quantity
#: (``src/modules/commander/HealthAndArmingChecks/checks/offboardCheck.cpp:46-66`` @0254017); there is no
#: minimum stream duration. MAVSDK's ``set_position_velocity_ned(...)`` then ``offboard.start()`` at once therefore
#: works on real PX4 (issue 10 row 13), and so it does here.
OFFBOARD_STREAM_MIN_S = 0.0
HEARTBEAT_INTERVAL_S = 1.0
#: Default stream intervals (simulation time), s; changed with MAV_CMD_SET_MESSAGE_INTERVAL.
DEFAULT_STREAM_INTERVALS_S: dict[str, float] = {
    "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "GPS_RAW_INT": 1.0,
    "HOME_POSITION": 2.0,
    "ATTITUDE": 0.1,
    "LOCAL_POSITION_NED": 0.1,
    "GLOBAL_POSITION_INT": 0.1,
}
_STREAM_IDS = {name: getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in DEFAULT_STREAM_INTERVALS_S}
_ID_STREAMS = {v: k for k, v in _STREAM_IDS.items()}

_SEV_WARNING = mavlink.MAV_SEVERITY_WARNING
_SEV_INFO = mavlink.MAV_SEVERITY_INFO
_FORCE_DISARM_MAGIC = 21196

_LIMIT_PARAMS = {
    "SIM_V_MIN": ("v_min_mps", None),
    "SIM_V_MAX": ("v_max_mps", None),
    "SIM_AX_LO": ("accel_body_x_mps2", 0),
    "SIM_AX_HI": ("accel_body_x_mps2", 1),
    "SIM_AY_LO": ("accel_body_y_mps2", 0),
    "SIM_AY_HI": ("accel_body_y_mps2", 1),
    "SIM_R_MIN": ("r_min_m", None),
}
_PARAM_RANGES = {
    "COM_OF_LOSS_T": (0.0, 60.0),
    "MIS_TAKEOFF_ALT": (0.5, 10000.0),
    "GUID_TIMEOUT": (0.1, 60.0),
    "TKOFF_ALT": (1.0, 10000.0),
}


@dataclass(frozen=True, slots=True, kw_only=True)
class AutopilotConfig:
    flavor: Flavor
    vehicle: VehicleConfig
    home: Home = field(default_factory=Home)
    system_id: int = 1
    seed: int | None = 0
    #: ``"autopilot"``: the flavour's own position control (:mod:`sitl_bridge._response`); ``"ideal"``: the
    #: perfect point-mass tracker, for tests of the planner that must not see an autopilot's lag.
    response: ResponseKind = "autopilot"

    def __post_init__(self) -> None:
        if self.flavor not in ("px4", "ardupilot"):
            raise ConfigError("flavor", f"must be 'px4' or 'ardupilot', got {self.flavor!r}")
        if self.response not in ("autopilot", "ideal"):
            raise ConfigError("response", f"must be 'autopilot' or 'ideal', got {self.response!r}")
        if not 1 <= self.system_id <= 255:
            raise ConfigError("system_id", f"must be in 1..255, got {self.system_id}")


@dataclass(frozen=True, slots=True)
class StatusText:
    t_s: float
    severity: int
    text: str


def _at_altitude(guidance: Guidance, down_m: float) -> Guidance:
    """The same guidance holding ``down_m`` (a hold entered just short of the take-off altitude)."""
    if isinstance(guidance, Circle):
        return replace(guidance, down_m=down_m)
    if isinstance(guidance, Track) and guidance.setpoint.down_m is not None:
        return replace(guidance, setpoint=replace(guidance.setpoint, down_m=down_m))
    return guidance


def _finite(x: float) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)


class Autopilot:
    """The pure simulated autopilot. Read-only views for tests: ``state``, ``flight``, ``params``, ``statustexts``."""

    def __init__(self, config: AutopilotConfig) -> None:
        self.config = config
        self.flavor: Flavor = config.flavor
        vcfg = config.vehicle
        if (
            vcfg.kind == "copter"
            and config.response == "autopilot"
            and vcfg.drag_linear_per_s is None
            and vcfg.drag_quadratic_per_m is None
        ):
            # the autopilot-like response flies the airframe the real SITL runs flew (PX4 SIH, ArduPilot SITL)
            k_lin, c_quad = SITL_COPTER_DRAG[config.flavor]
            vcfg = replace(vcfg, drag_linear_per_s=k_lin, drag_quadratic_per_m=c_quad)
        self.vcfg = vcfg
        self.kind = config.vehicle.kind
        self.home = config.home
        self.codec = MavlinkCodec(system_id=config.system_id, component_id=1)
        self.response = response_for(config.flavor, config.vehicle.kind, config.response)
        self._limit_params = limit_params_for(
            config.flavor, config.vehicle.kind, owned_elsewhere=frozenset(p.name for p in self.response.PARAMS)
        )
        self._ctrl: Any = None
        self.flight: FlightState = initial_state(self.flavor, self.kind)
        self.state = VehicleState()
        seq = np.random.SeedSequence(config.seed)
        wind_seed, noise_seed = seq.spawn(2)
        self._rng_wind = np.random.default_rng(wind_seed)
        self._rng_noise = np.random.default_rng(noise_seed)
        self.params: dict[str, float] = self._default_params()
        self._param_ranges = dict(_PARAM_RANGES) | {p.name: (p.lo, p.hi) for p in self.response.PARAMS}
        self.statustexts: list[StatusText] = []
        self._statustext_id = 0
        self.ignored_setpoints = 0
        self.guided_timeouts = 0
        self._out: list[bytes] = []
        self._intervals = dict(DEFAULT_STREAM_INTERVALS_S)
        self._next_due = dict.fromkeys(self._intervals, 0.0)
        self._hb_next_s = 0.0
        self._said: dict[str, float] = {}
        # PX4 offboard setpoint stream
        self._sp: Setpoint | None = None
        self._sp_last_s: float | None = None
        self._sp_stream_start_s = 0.0
        # ArduPilot GUIDED target
        self._guided_sp: Setpoint | None = None
        self._guided_sp_s = 0.0
        self._guided_takeoff = False
        # ArduPlane GUIDED: what the companion commanded (CHANGE_SPEED/ALTITUDE/HEADING, SET_ATTITUDE_TARGET)
        self._apl = apl.GuidedCommands()
        # what the current (non-setpoint) mode flies
        self._mode_guidance: Guidance = Idle()
        self._takeoff_down_m: float | None = None
        self._orbit: Circle | None = None
        self._enter_mode(self.flight.mode, self.state.t_s)

    # ------------------------------------------------------------------------------------------- public API

    @property
    def mode(self) -> str:
        return self.flight.mode

    @property
    def armed(self) -> bool:
        return self.flight.armed

    @property
    def limits(self) -> VehicleLimits:
        return self.vcfg.limits

    def data_to_send(self) -> list[bytes]:
        frames, self._out = self._out, []
        return frames

    def send(self, msg: Message) -> None:
        self._out.append(self.codec.pack(msg))

    def next_deadline_s(self) -> float:
        """When the shell should call :meth:`advance` next (simulation time)."""
        due = [self._hb_next_s, self.state.t_s + 0.1]
        due += [t for name, t in self._next_due.items() if self._intervals[name] > 0.0]
        return min(due)

    def receive(self, data: bytes, now_s: float, link: object = None) -> None:
        """Handle one datagram (any number of frames, or junk) from ``link`` (a remote address). Never raises."""
        self.advance(now_s)
        for msg in self.codec.receive(data, link):
            self.handle(msg, now_s)

    def handle(self, msg: Message, now_s: float) -> None:
        event = to_event(msg, self.home)
        if isinstance(event, Command):
            self._on_command(event, now_s)
        elif isinstance(event, LocalSetpoint | GlobalSetpoint):
            if event.target_system in (0, self.config.system_id):
                self._on_setpoint(event, now_s)
        elif isinstance(event, BadSetpoint):
            if event.target_system in (0, self.config.system_id):
                self.ignored_setpoints += 1
                self._say(_SEV_WARNING, event.reason, key=event.reason, every_s=5.0, now_s=now_s)
        elif isinstance(event, Other):
            self._on_other(event.msg, now_s)

    def advance(self, now_s: float) -> None:
        """Step the physics up to ``now_s``, run timeouts, and emit the streams that are due."""
        dt = self.vcfg.physics_dt_s
        while self.state.t_s + dt <= now_s + 1e-9:
            guidance = self._current_guidance(self.state.t_s)
            was_landed = self.state.landed
            accel = None
            if not isinstance(guidance, Idle):
                res = self.response.respond(
                    ResponseInput(
                        guidance=guidance,
                        state=self.state,
                        cfg=self.vcfg,
                        params=self.params,
                        dt_s=dt,
                        mode=self.flight.mode,
                    ),
                    self._ctrl,
                )
                accel, self._ctrl = res.accel_ned_mps2, res.ctrl
            else:
                self._ctrl = None
            self.state = step(self.state, guidance, self.vcfg, self._rng_wind, accel_cmd_ned_mps2=accel)
            self._after_step(was_landed)
        self._emit_streams(max(now_s, self.state.t_s))

    # ----------------------------------------------------------------------------------------- parameters

    def _default_params(self) -> dict[str, float]:
        params: dict[str, float] = {}
        if self.flavor == "px4":
            params["COM_OF_LOSS_T"] = 1.0
            params["MIS_TAKEOFF_ALT"] = 2.5 if self.kind == "copter" else 30.0
        else:
            params["GUID_TIMEOUT"] = 3.0
            if self.kind == "plane":
                params["TKOFF_ALT"] = 50.0
        lim = self.vcfg.limits
        for name, (attr, idx) in _LIMIT_PARAMS.items():
            value = getattr(lim, attr)
            params[name] = float(value if idx is None else value[idx])
        for p in self.response.PARAMS:
            params[p.name] = float(p.default)
        # simfw hook: defaults that depend on the airframe (e.g. a trim airspeed inside the speed range)
        params.update(getattr(self.response, "vehicle_param_defaults", lambda _cfg: {})(self.vcfg))
        for lp in self._limit_params.values():
            params[lp.name] = float(lp.get(self.vcfg))
        return params

    def _set_param(self, name: str, value: float, now_s: float) -> None:
        if name not in self.params:
            self._say(_SEV_WARNING, f"param {name} unknown", now_s=now_s)
            return
        if not _finite(value):
            self._say(_SEV_WARNING, f"param {name}: must be finite", now_s=now_s)
        elif name in _LIMIT_PARAMS or name in self._limit_params:
            try:
                new_cfg = self._with_limit_param(name, float(value))
            except ConfigError as exc:
                self._say(_SEV_WARNING, f"param {name} rejected: {exc}", now_s=now_s)
            else:
                self.vcfg = new_cfg
                self._refresh_airframe_params()
        else:
            lo, hi = self._param_ranges[name]
            if lo <= value <= hi:
                self.params[name] = float(value)
            else:
                self._say(_SEV_WARNING, f"param {name}: must be in [{lo}, {hi}]", now_s=now_s)
        self._send_param(name)

    def _with_limit_param(self, name: str, value: float) -> VehicleConfig:
        """The airframe with one limit parameter set (raises ConfigError when that makes it invalid)."""
        if name in self._limit_params:
            return self._limit_params[name].set(self.vcfg, value)
        lim = self.vcfg.limits.to_dict()
        attr, idx = _LIMIT_PARAMS[name]
        if idx is None:
            lim[attr] = value
        else:
            box = list(lim[attr])  # type: ignore[call-overload]
            box[idx] = value
            lim[attr] = box
        # replace() re-runs VehicleConfig's checks: a set cruise speed or loiter radius must still fit the limits
        return replace(self.vcfg, limits=VehicleLimits(**lim))  # type: ignore[arg-type]

    def _refresh_airframe_params(self) -> None:
        """Every parameter that reflects the airframe, after one of them changed it."""
        lim = self.vcfg.limits
        for name, (attr, idx) in _LIMIT_PARAMS.items():
            value = getattr(lim, attr)
            self.params[name] = float(value if idx is None else value[idx])
        for lp in self._limit_params.values():
            self.params[lp.name] = float(lp.get(self.vcfg))

    def _send_param(self, name: str) -> None:
        names = list(self.params)
        self.send(out.param_value(name, self.params[name], names.index(name), len(names)))

    # ------------------------------------------------------------------------------------------- messages

    def _say(
        self, severity: int, text: str, *, now_s: float, key: str | None = None, every_s: float | None = None
    ) -> None:
        if key is not None:
            last = self._said.get(key)
            if last is not None and (every_s is None or now_s - last < every_s):
                return
            self._said[key] = now_s
        self.statustexts.append(StatusText(now_s, severity, text))
        for frame in out.statustext_chunks(self.flavor, severity, text, self._statustext_id):
            self.send(frame)
        self._statustext_id += 1

    def _on_other(self, msg: Message, now_s: float) -> None:
        kind = msg.get_type()
        sysid = self.config.system_id
        if kind == "TIMESYNC":
            if msg.tc1 == 0:
                self.send(out.timesync_reply(now_s, int(msg.ts1)))
        elif kind == "PARAM_REQUEST_LIST":
            if msg.target_system in (0, sysid):
                for name in self.params:
                    self._send_param(name)
        elif kind == "PARAM_REQUEST_READ":
            if msg.target_system in (0, sysid):
                names = list(self.params)
                wanted: str | None = (
                    str(msg.param_id)
                    if msg.param_index < 0
                    else (names[msg.param_index] if 0 <= msg.param_index < len(names) else None)
                )
                if wanted in self.params:
                    self._send_param(wanted)
        elif kind == "PARAM_SET":
            if msg.target_system in (0, sysid):
                self._set_param(str(msg.param_id), float(msg.param_value), now_s)
        elif kind == "SET_ATTITUDE_TARGET" and self.flavor == "ardupilot" and self.kind == "plane":
            if msg.target_system in (0, sysid):
                self._apl = apl.on_attitude_target(
                    self._apl,
                    in_guided=self.flight.mode == "GUIDED",
                    type_mask=int(msg.type_mask),
                    q=tuple(float(x) for x in msg.q),
                    thrust=float(msg.thrust),
                    now_s=now_s,
                )
        elif kind == "SET_MODE":
            if msg.target_system == sysid:
                name = mode_name(self.flavor, self.kind, int(msg.custom_mode))
                try:
                    self._request_mode(name, now_s)
                except TransitionDenied as exc:
                    self._say(_SEV_WARNING, exc.reason, now_s=now_s)
        elif kind == "MISSION_REQUEST_LIST" and msg.target_system in (0, sysid):
            self.send(
                mavlink.MAVLink_mission_count_message(
                    target_system=msg.get_srcSystem(),
                    target_component=msg.get_srcComponent(),
                    count=0,
                    mission_type=msg.mission_type,
                )
            )

    # ---------------------------------------------------------------------------------------------- modes

    def _conditions(self, now_s: float) -> Conditions:
        return Conditions(landed=self.state.landed, setpoints_ready=self._setpoints_ready(now_s))

    def _setpoints_ready(self, now_s: float) -> bool:
        if self._sp is None or self._sp_last_s is None:
            return False
        fresh = now_s - self._sp_last_s <= self.params.get("COM_OF_LOSS_T", 1.0)
        return fresh and now_s - self._sp_stream_start_s >= OFFBOARD_STREAM_MIN_S - 1e-9

    def _apply(self, event: Event, now_s: float, *, target: str | None = None) -> None:
        """Run a transition (raises TransitionDenied) and the entry actions of a new mode."""
        old = self.flight
        new = transition(self.flavor, self.kind, old, event, self._conditions(now_s), target=target)
        self.flight = new
        if new.mode != old.mode:
            self._apl = apl.GuidedCommands()  # ArduPlane Mode::enter clears guided_state
        if new.armed != old.armed:
            self._say(_SEV_INFO, "Armed" if new.armed else "Disarmed", now_s=now_s)
        if new.mode != old.mode or event in (Event.SET_MODE, Event.ORBIT, Event.REPOSITION, Event.TAKEOFF):
            self._enter_mode(new.mode, now_s)

    def _request_mode(self, name: str, now_s: float) -> None:
        self._apply(Event.SET_MODE, now_s, target=name)

    def _hold(self) -> Guidance:
        s = self.state
        if self.kind == "plane":
            return hold_circle(s, self.vcfg)
        return Track(setpoint=Setpoint(position_ne_m=s.position_ned_m[:2], down_m=s.position_ned_m[2]))

    def _enter_mode(self, mode: str, now_s: float) -> None:
        self._ctrl = None  # the response starts afresh from the vehicle's state, as on a real mode switch
        s = self.state
        n, e, d = s.position_ned_m
        if mode in ("AUTO.TAKEOFF", "TAKEOFF"):
            if self._takeoff_down_m is None or mode == "TAKEOFF":
                alt = self.params.get("MIS_TAKEOFF_ALT", self.params.get("TKOFF_ALT", 10.0))
                self._takeoff_down_m = -alt
            if self.kind == "plane":
                self._mode_guidance = Launch(
                    heading_rad=s.yaw_rad, speed_mps=self.vcfg.cruise_speed_mps, down_m=self._takeoff_down_m
                )
            else:
                self._mode_guidance = Track(setpoint=Setpoint(position_ne_m=(n, e), down_m=self._takeoff_down_m))
        elif mode in ("AUTO.LAND", "LAND"):
            if self.kind == "plane":
                c = hold_circle(s, self.vcfg)
                self._mode_guidance = replace(c, down_m=10.0, landing=True)
            else:
                sp = Setpoint(position_ne_m=(n, e), v_down_mps=min(1.0, self.vcfg.sink_rate_mps))
                self._mode_guidance = Track(setpoint=sp, landing=True)
        elif mode == "POSCTL.ORBIT" and self._orbit is not None:
            self._mode_guidance = self._orbit
        elif mode == "GUIDED" and self.flavor == "ardupilot":
            if self.kind == "plane":
                self._mode_guidance = self._orbit if self._orbit is not None else self._plane_guided_entry()
            elif self._guided_sp is None or not self._guided_takeoff:
                self._guided_sp = Setpoint(position_ne_m=(n, e), down_m=d)
                self._guided_sp_s = now_s
                self._mode_guidance = self._hold()
        elif mode in ("MANUAL", "FBWA") and self.kind == "plane":
            speed = max(s.airspeed_mps, self.vcfg.limits.v_min_mps)
            self._mode_guidance = Launch(heading_rad=s.yaw_rad, speed_mps=speed, down_m=d)
        elif mode == "LOITER" and self.kind == "plane" and self.flavor == "ardupilot":
            # simfw hook: ArduPlane ModeLoiter::_enter -> do_loiter_at_location(): WP_LOITER_RAD round here
            self._mode_guidance = self._plane_guided_entry()
        else:  # AUTO.LOITER, LOITER, CIRCLE, STABILIZE, ALT_HOLD, BRAKE, OFFBOARD's fallback
            self._mode_guidance = self._hold()
        if mode not in ("GUIDED", "POSCTL.ORBIT"):
            self._orbit = None
        if mode != "GUIDED":
            self._guided_sp = None
            self._guided_takeoff = False

    def _plane_guided_entry(self) -> Circle:
        """ArduPlane GUIDED/LOITER entry: loiter WP_LOITER_RAD clockwise round where the plane is (simfw hook)."""
        s = self.state
        if self.config.response == "ideal" or "WP_LOITER_RAD" not in self.params:
            return hold_circle(s, self.vcfg)
        n, e, d = s.position_ned_m
        radius = self.params["WP_LOITER_RAD"]
        return Circle(
            centre_ne_m=(n, e),
            radius_m=radius,
            direction="cw",
            speed_mps=self.vcfg.circle_speed_mps(radius, self.params.get("AIRSPEED_CRUISE")),
            down_m=d,
        )

    def _may_fly_from_ground(self) -> bool:
        if not self.flight.armed:
            return False
        mode = self.flight.mode
        if mode in ("AUTO.TAKEOFF", "TAKEOFF"):
            return True
        if self.kind == "copter" and mode == "OFFBOARD":
            return True
        return self.kind == "copter" and mode == "GUIDED" and self._guided_takeoff

    def _current_guidance(self, now_s: float) -> Guidance:
        if self.state.landed and not self._may_fly_from_ground():
            return Idle()
        mode = self.flight.mode
        if self.flavor == "px4" and mode == "OFFBOARD" and self._sp is not None:
            return Track(setpoint=self._sp)
        if (
            self.flavor == "ardupilot"
            and self.kind == "plane"
            and isinstance(self._mode_guidance, Circle)
            and not self._mode_guidance.landing
            and self.config.response != "ideal"
        ):  # simfw hook: ArduPlane's L1 loiter and GUIDED commands
            cmds = self._apl if mode == "GUIDED" else apl.GuidedCommands()
            return apl.ArduPlaneGuided(
                loiter=self._mode_guidance,
                commands=cmds,  # type: ignore[return-value]
                home_alt_m=self.home.alt_m,
            )
        if self.flavor == "ardupilot" and self.kind == "copter" and mode == "GUIDED" and self._guided_sp:
            sp = self._guided_sp
            timeout = self.params["GUID_TIMEOUT"]
            stopped = sp.velocity_ne_mps == (0.0, 0.0) and sp.accel_ne_mps2 is None and sp.v_down_mps is None
            if sp.has_velocity_or_accel and not stopped and now_s - self._guided_sp_s > timeout:
                # ArduCopter (mode_guided.cpp, posvelaccel_control_run / velaccel_control_run): a target older
                # than GUID_TIMEOUT has its velocity and acceleration zeroed; the position it came with stays,
                # moved on by what AC_PosControl extrapolated until then; the response brakes to a stop
                n, e, d = self.state.position_ned_m
                pos = sp.position_ne_m
                if pos is not None and sp.velocity_ne_mps is not None:
                    age = now_s - self._guided_sp_s
                    an, ae = sp.accel_ne_mps2 or (0.0, 0.0)
                    pos = (
                        pos[0] + sp.velocity_ne_mps[0] * age + 0.5 * an * age * age,
                        pos[1] + sp.velocity_ne_mps[1] * age + 0.5 * ae * age * age,
                    )
                if self.config.response == "ideal" and pos is None:
                    # the ideal tracker has no braking of its own: aim at its stopping point
                    vn, ve, _ = self.state.velocity_ned_mps
                    lim = self.vcfg.limits
                    a_brake = 0.5 * min(-lim.accel_body_x_mps2[0], lim.accel_lat_max_mps2)
                    ahead_s = math.hypot(vn, ve) / (2.0 * a_brake)
                    pos = (n + vn * ahead_s, e + ve * ahead_s)
                self._guided_sp = Setpoint(
                    position_ne_m=pos,
                    velocity_ne_mps=None if pos is not None else (0.0, 0.0),
                    down_m=sp.down_m if sp.down_m is not None else d,
                    yaw_rad=sp.yaw_rad,
                )
                self._guided_sp_s = now_s
                self.guided_timeouts += 1
                sp = self._guided_sp
            return Track(setpoint=sp)
        return self._mode_guidance

    def _after_step(self, was_landed: bool) -> None:
        t = self.state.t_s
        mode = self.flight.mode
        d = self.state.position_ned_m[2]
        target = self._takeoff_down_m
        if mode in ("AUTO.TAKEOFF", "TAKEOFF") and target is not None and abs(d - target) < 1.0:
            self._takeoff_down_m = None
            self._apply(Event.TAKEOFF_DONE, t)
            self._mode_guidance = _at_altitude(self._mode_guidance, target)
            self._say(_SEV_INFO, "Takeoff complete", now_s=t)
        guided = self._guided_sp
        if self._guided_takeoff and guided is not None and guided.down_m is not None and abs(d - guided.down_m) < 1:
            self._guided_takeoff = False
        if not was_landed and self.state.landed:
            self._say(_SEV_INFO, "Landing detected", now_s=t)
            if self.flight.armed:
                try:
                    self._apply(Event.LANDED, t)
                except TransitionDenied:
                    self.flight = replace(self.flight, armed=False)
                    self._say(_SEV_INFO, "Disarmed", now_s=t)
        if self.flavor == "px4" and mode == "OFFBOARD":
            loss_s = self.params["COM_OF_LOSS_T"]
            if self._sp_last_s is None or t - self._sp_last_s > loss_s:
                self._apply(Event.SETPOINT_LOSS, t)
                self._say(_SEV_WARNING, "Failsafe: offboard signal lost, switching to Hold", now_s=t)

    # ------------------------------------------------------------------------------------------ setpoints

    def _on_setpoint(self, event: LocalSetpoint | GlobalSetpoint, now_s: float) -> None:
        sp = event.setpoint
        if self.flavor == "px4":
            if self._sp_last_s is None or now_s - self._sp_last_s > self.params["COM_OF_LOSS_T"]:
                self._sp_stream_start_s = now_s
            self._sp, self._sp_last_s = sp, now_s
            return
        if self.kind == "plane":
            if isinstance(event, LocalSetpoint):
                self.ignored_setpoints += 1
                self._say(
                    _SEV_WARNING, "ArduPlane ignores SET_POSITION_TARGET_LOCAL_NED", key="plane-local", now_s=now_s
                )
            elif self.flight.mode == "GUIDED" and sp.down_m is not None and isinstance(self._mode_guidance, Circle):
                self._mode_guidance = replace(self._mode_guidance, down_m=sp.down_m)
                if self._orbit is not None:
                    self._orbit = self._mode_guidance
            return
        if self.flight.mode != "GUIDED":
            self.ignored_setpoints += 1
            return
        if sp.down_m is None and sp.v_down_mps is None and self._guided_sp is not None:
            sp = replace(sp, down_m=self._guided_sp.down_m)
        self._guided_sp, self._guided_sp_s = sp, now_s

    # ------------------------------------------------------------------------------------------- commands

    def _ack(self, cmd: Command, result: int) -> None:
        self.send(out.command_ack(cmd.command, result, cmd.source))

    def _on_command(self, cmd: Command, now_s: float) -> None:
        if cmd.target_system not in (0, self.config.system_id) or cmd.target_component not in (0, 1):
            return
        handler = _COMMANDS.get(cmd.command)
        if handler is None:
            self._ack(cmd, mavlink.MAV_RESULT_UNSUPPORTED)
            return
        try:
            result = handler(self, cmd, now_s)
        except TransitionDenied as exc:
            self._say(_SEV_WARNING, exc.reason, now_s=now_s)
            result = mavlink.MAV_RESULT_DENIED
        except (ValueError, OverflowError) as exc:  # bad numbers in a command's params
            self._say(_SEV_WARNING, f"command {cmd.command}: {exc}", now_s=now_s)
            result = mavlink.MAV_RESULT_DENIED
        if result is not None:
            self._ack(cmd, result)

    def _cmd_set_mode(self, cmd: Command, now_s: float) -> int:
        base, main, sub = cmd.params[0], cmd.params[1], cmd.params[2]
        if not (_finite(base) and _finite(main)) or not int(base) & 1:
            self._say(_SEV_WARNING, "DO_SET_MODE: only custom modes are supported", now_s=now_s)
            return mavlink.MAV_RESULT_DENIED
        if self.flavor == "px4":
            sub_i = int(sub) if _finite(sub) else 0
            name = px4_mode_name((int(main) & 0xFF) << 16 | (sub_i & 0xFF) << 24)
        else:
            name = mode_name(self.flavor, self.kind, int(main))
        self._request_mode(name, now_s)
        return mavlink.MAV_RESULT_ACCEPTED

    def _cmd_arm(self, cmd: Command, now_s: float) -> int:
        arm = _finite(cmd.params[0]) and cmd.params[0] >= 0.5
        self._apply(Event.ARM if arm else Event.DISARM, now_s)
        return mavlink.MAV_RESULT_ACCEPTED

    def _cmd_takeoff(self, cmd: Command, now_s: float) -> int:
        alt_param = cmd.params[6]
        if self.flavor == "px4":  # param7 is AMSL
            alt = (alt_param - self.home.alt_m) if _finite(alt_param) else self.params["MIS_TAKEOFF_ALT"]
        else:  # ArduCopter: param7 is above home
            alt = alt_param if _finite(alt_param) else 10.0
        if not alt > 0.5:
            self._say(_SEV_WARNING, f"takeoff altitude {alt:.1f} m above home must be > 0.5", now_s=now_s)
            return mavlink.MAV_RESULT_DENIED
        before = self._takeoff_down_m
        self._takeoff_down_m = -alt
        try:
            self._apply(Event.TAKEOFF, now_s)
        except TransitionDenied:
            self._takeoff_down_m = before
            raise
        if self.flavor == "ardupilot":
            n, e, _ = self.state.position_ned_m
            self._guided_sp = Setpoint(position_ne_m=(n, e), down_m=-alt)
            self._guided_sp_s = now_s
            self._guided_takeoff = True
            self._takeoff_down_m = None
        return mavlink.MAV_RESULT_ACCEPTED

    def _cmd_land(self, cmd: Command, now_s: float) -> int:
        self._apply(Event.LAND, now_s)
        return mavlink.MAV_RESULT_ACCEPTED

    def _command_position(self, cmd: Command) -> tuple[float, float, float]:
        """(north_m, east_m, down_m) of a command's x/y/z (NaN/INT32_MAX = the current position)."""
        n, e, d = self.state.position_ned_m
        if cmd.is_int:
            if cmd.frame in (mavlink.MAV_FRAME_LOCAL_NED,):
                if cmd.x != 2**31 - 1:
                    n, e = cmd.x / 1e4, cmd.y / 1e4
                z = cmd.params[6]
                if _finite(z):
                    d = float(z)
                return n, e, d
            if cmd.x != 2**31 - 1 and cmd.x != 0:
                n, e = local_from_global(self.home, cmd.x * 1e-7, cmd.y * 1e-7)
        else:
            lat, lon = cmd.params[4], cmd.params[5]
            if _finite(lat) and _finite(lon):
                n, e = local_from_global(self.home, lat, lon)
        z = cmd.params[6]
        if _finite(z):
            relative = cmd.frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
            d = -float(z) if relative else self.home.alt_m - float(z)
        return n, e, d

    def _circle_from(
        self, centre: tuple[float, float, float], radius_signed: float, speed: float, now_s: float
    ) -> Circle | None:
        if not _finite(radius_signed) or radius_signed == 0.0:
            radius_signed = self.vcfg.loiter_radius_m if self.kind == "plane" else 20.0
        radius = abs(radius_signed)
        floor = self.vcfg.limits.turn_radius_m if self.kind == "plane" else 1.0
        if radius < floor:
            self._say(_SEV_WARNING, f"orbit radius {radius:.0f} m below minimum {floor:.0f} m", now_s=now_s)
            return None
        return Circle(
            centre_ne_m=centre[:2],
            radius_m=radius,
            direction="cw" if radius_signed > 0 else "ccw",
            speed_mps=self.vcfg.circle_speed_mps(radius, speed if _finite(speed) else None),
            down_m=centre[2],
        )

    def _cmd_orbit(self, cmd: Command, now_s: float) -> int:
        if self.flavor == "ardupilot":
            raise TransitionDenied("DO_ORBIT not supported by this autopilot")
        circle = self._circle_from(self._command_position(cmd), cmd.params[0], cmd.params[1], now_s)
        if circle is None:
            return mavlink.MAV_RESULT_DENIED
        self._orbit = circle
        self._apply(Event.ORBIT, now_s)
        return mavlink.MAV_RESULT_ACCEPTED

    def _cmd_reposition(self, cmd: Command, now_s: float) -> int:
        if self.flavor == "px4":
            raise TransitionDenied("DO_REPOSITION not supported by this simulator")
        target = self._command_position(cmd)
        if self.kind == "plane":
            radius = cmd.params[2]
            if _finite(cmd.params[3]) and cmd.params[3] != 0.0 and _finite(radius):
                radius = -abs(radius)  # ArduPlane: param4 != 0 loiters counter-clockwise (loiter_ccw)
            circle = self._circle_from(target, radius, cmd.params[0], now_s)
            if circle is None:
                return mavlink.MAV_RESULT_DENIED
            self._orbit = circle
            self._apply(Event.REPOSITION, now_s)
            self._apl = replace(self._apl, heading_type="none")  # GCS_MAVLink_Plane: GUIDED_HEADING_NONE
            return mavlink.MAV_RESULT_ACCEPTED
        self._apply(Event.REPOSITION, now_s)
        self._guided_sp = Setpoint(position_ne_m=target[:2], down_m=target[2])
        self._guided_sp_s = now_s
        return mavlink.MAV_RESULT_ACCEPTED

    def _cmd_guided_slew(self, cmd: Command, now_s: float) -> int:
        """ArduPlane MAV_CMD_GUIDED_CHANGE_SPEED/ALTITUDE/HEADING (43000-43002), in :mod:`_fw_arduplane` (simfw)."""
        if not (self.flavor == "ardupilot" and self.kind == "plane"):
            return mavlink.MAV_RESULT_UNSUPPORTED
        p1, p2, p3 = cmd.params[0], cmd.params[1], cmd.params[2]
        in_guided = self.flight.mode == "GUIDED"
        if cmd.command == mavlink.MAV_CMD_GUIDED_CHANGE_SPEED:
            result, self._apl = apl.change_speed(
                self._apl, in_guided=in_guided, params=self.params, speed_type=p1, airspeed_mps=p2, accel_mps2=p3
            )
        elif cmd.command == mavlink.MAV_CMD_GUIDED_CHANGE_ALTITUDE:
            z = cmd.params[6]
            frame = cmd.frame if cmd.is_int else mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
            relative = frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
            down = -z if relative else self.home.alt_m - z
            result, self._apl = apl.change_altitude(self._apl, in_guided=in_guided, z_m=z, down_m=down, rate_mps=p3)
        else:
            result, self._apl = apl.change_heading(
                self._apl, in_guided=in_guided, heading_type=p1, heading_deg=p2, accel_limit_mps2=p3, now_s=now_s
            )
        return result

    def _cmd_message_interval(self, cmd: Command, now_s: float) -> int:
        msg_id, interval_us = cmd.params[0], cmd.params[1]
        if not (_finite(msg_id) and _finite(interval_us)):
            return mavlink.MAV_RESULT_DENIED
        name = _ID_STREAMS.get(int(msg_id))
        if name is None:
            return mavlink.MAV_RESULT_DENIED
        if interval_us < 0:
            self._intervals[name] = 0.0
        elif interval_us == 0:
            self._intervals[name] = DEFAULT_STREAM_INTERVALS_S[name]
        else:
            self._intervals[name] = max(interval_us * 1e-6, 0.005)
        self._next_due[name] = now_s
        return mavlink.MAV_RESULT_ACCEPTED

    def _cmd_request_message(self, cmd: Command, now_s: float) -> int | None:
        msg_id = int(cmd.params[0]) if _finite(cmd.params[0]) else -1
        if cmd.command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            msg_id = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            msgs = [out.autopilot_version(self.flavor)]
        elif msg_id in _ID_STREAMS:
            msgs = self._stream_messages([_ID_STREAMS[msg_id]], now_s)
        else:
            return mavlink.MAV_RESULT_DENIED
        self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)
        for m in msgs:
            self.send(m)
        return None

    # -------------------------------------------------------------------------------------------- streams

    def _stream_messages(self, names: list[str], now_s: float) -> list[Message]:
        s = self.state
        meas = (
            measure(s, self.vcfg, self._rng_noise)
            if any(n in ("ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "GPS_RAW_INT") for n in names)
            else None
        )
        t = s.t_s
        msgs: list[Any] = []
        for name in names:
            if name == "SYS_STATUS":
                msgs.append(out.sys_status())
            elif name == "EXTENDED_SYS_STATE":
                mode = self.flight.mode
                msgs.append(
                    out.extended_sys_state(
                        s,
                        self.flavor,
                        self.kind,
                        taking_off=mode in ("AUTO.TAKEOFF", "TAKEOFF") or self._guided_takeoff,
                        landing=mode in ("AUTO.LAND", "LAND") and not s.landed,
                    )
                )
            elif name == "HOME_POSITION":
                msgs.append(out.home_position(t, self.home))
            elif meas is not None and name == "ATTITUDE":
                msgs.append(out.attitude(t, meas))
            elif meas is not None and name == "LOCAL_POSITION_NED":
                msgs.append(out.local_position_ned(t, meas))
            elif meas is not None and name == "GLOBAL_POSITION_INT":
                msgs.append(out.global_position_int(t, meas, self.home))
            elif meas is not None and name == "GPS_RAW_INT":
                msgs.append(out.gps_raw_int(t, meas, self.home))
        return msgs

    def _emit_streams(self, now_s: float) -> None:
        if now_s >= self._hb_next_s:
            self.send(out.heartbeat(self.flavor, self.kind, self.flight.mode, self.flight.armed))
            self._hb_next_s = max(self._hb_next_s + HEARTBEAT_INTERVAL_S, now_s)
        due = []
        for name, interval in self._intervals.items():
            if interval > 0.0 and now_s >= self._next_due[name]:
                due.append(name)
                nxt = self._next_due[name] + interval
                self._next_due[name] = nxt if nxt > now_s else now_s + interval
        for m in self._stream_messages(due, now_s):
            self.send(m)


_COMMANDS = {
    mavlink.MAV_CMD_DO_SET_MODE: Autopilot._cmd_set_mode,
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: Autopilot._cmd_arm,
    mavlink.MAV_CMD_NAV_TAKEOFF: Autopilot._cmd_takeoff,
    mavlink.MAV_CMD_NAV_LAND: Autopilot._cmd_land,
    mavlink.MAV_CMD_DO_ORBIT: Autopilot._cmd_orbit,
    mavlink.MAV_CMD_DO_REPOSITION: Autopilot._cmd_reposition,
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: Autopilot._cmd_message_interval,
    mavlink.MAV_CMD_REQUEST_MESSAGE: Autopilot._cmd_request_message,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: Autopilot._cmd_request_message,
    mavlink.MAV_CMD_GUIDED_CHANGE_SPEED: Autopilot._cmd_guided_slew,
    mavlink.MAV_CMD_GUIDED_CHANGE_ALTITUDE: Autopilot._cmd_guided_slew,
    mavlink.MAV_CMD_GUIDED_CHANGE_HEADING: Autopilot._cmd_guided_slew,
}
