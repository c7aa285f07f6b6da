"""The service's configuration: one TOML file (stdlib ``tomllib``), validated at start.

Every value is checked here; a bad one raises :class:`companion.errors.ConfigError` naming the dotted key
(``rates.setpoint_hz``) and the problem, which the CLI prints as one line and exits 2. Unknown keys are refused
too (a typo must not silently fall back to a default). All times are in the vehicle's clock (seconds).

Sections and keys (defaults in ``DEFAULT_*`` below and in ``deploy/companion.toml``)::

    [link]      endpoint, flavor ("auto"|"px4"|"ardupilot"), vehicle ("auto"|"plane"|"copter"),
                system_id (0 = learn), component_id, target_component
    [gcs]       allowed_system_ids (list; who may command the companion)
    [rates]     setpoint_hz, heartbeat_hz, position_hz, speedup (clock multiplier, for simulators only)
    [failsafe]  heartbeat_timeout_s, position_timeout_s, mode_switch_timeout_s, stream_warmup_s,
                geofence_radius_m, altitude_min_m, altitude_max_m,
                cross_track_max_m, altitude_error_max_m, divergence_time_s (divergence failsafe: further than
                this from the streamed path or its altitude for this long -> hold and go idle),
                arrival_tolerance_m ("arrived on the circle" only this close to it)
    [limits]    v_min_mps, v_max_mps, accel_body_x_mps2, accel_body_y_mps2, r_min_m  (VehicleLimits)
    [orbit]     default_speed_mps (0 = v_min), hold_accel_mps2
    [replan]    period_s, centre_moved_m
    [planning]  latency_min_s (vehicle s), latency_factor, latency_margin_s (wall s), expected_solve_s (wall s),
                workers: a plan takes effect max(latency_min_s, (factor * solve + margin) * speedup) after the
                request; solve is the expected solve time, learnt from every solve
    [recording] path ("" = off; "{time}" is replaced by a UTC time stamp)
    [security]  signing_key_file ("" = no MAVLink 2 signing; 64 hex characters, mode 0600 or stricter),
                require_signed (the autopilot's own messages must be signed too), timestamp_file (the last
                signing timestamp reserved, so a restart never reuses one); see docs/security.md
"""

from __future__ import annotations

import math

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10 (Ubuntu 22.04, JetPack 6): the same parser as the tomli package
    import tomli as tomllib  # type: ignore[no-redef]
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from companion.dynamics import DEFAULT_THESIS_LIMITS, VehicleLimits
from companion.errors import ConfigError

__all__ = ["ServiceConfig", "check_plannable", "config_from_dict", "load_config"]

DEFAULT_ENDPOINT = "udpin:127.0.0.1:14540"
DEFAULT_COMPONENT_ID = 191
DEFAULT_SETPOINT_HZ = 20.0
DEFAULT_HEARTBEAT_HZ = 1.0
DEFAULT_POSITION_HZ = 20.0
DEFAULT_HEARTBEAT_TIMEOUT_S = 3.0
DEFAULT_POSITION_TIMEOUT_S = 0.5
DEFAULT_MODE_SWITCH_TIMEOUT_S = 3.0
DEFAULT_STREAM_WARMUP_S = 1.2
DEFAULT_GEOFENCE_RADIUS_M = 10_000.0
DEFAULT_REPLAN_PERIOD_S = 10.0
DEFAULT_CENTRE_MOVED_M = 50.0
DEFAULT_GCS_IDS = (255,)
DEFAULT_CROSS_TRACK_MAX_M = 50.0
DEFAULT_ALTITUDE_ERROR_MAX_M = 20.0
DEFAULT_DIVERGENCE_TIME_S = 3.0
DEFAULT_ARRIVAL_TOLERANCE_M = 10.0
DEFAULT_TIMESTAMP_FILE = "/var/lib/companion/signing-timestamp"


@dataclass(frozen=True, slots=True, kw_only=True)
class ServiceConfig:
    """Validated configuration (see the module docstring for the keys)."""

    endpoint: str = DEFAULT_ENDPOINT
    flavor: str = "auto"
    vehicle: str = "auto"
    system_id: int = 0
    component_id: int = DEFAULT_COMPONENT_ID
    target_component: int = 1
    allowed_gcs_ids: tuple[int, ...] = DEFAULT_GCS_IDS
    setpoint_hz: float = DEFAULT_SETPOINT_HZ
    heartbeat_hz: float = DEFAULT_HEARTBEAT_HZ
    position_hz: float = DEFAULT_POSITION_HZ
    speedup: float = 1.0
    heartbeat_timeout_s: float = DEFAULT_HEARTBEAT_TIMEOUT_S
    position_timeout_s: float = DEFAULT_POSITION_TIMEOUT_S
    mode_switch_timeout_s: float = DEFAULT_MODE_SWITCH_TIMEOUT_S
    stream_warmup_s: float = DEFAULT_STREAM_WARMUP_S
    geofence_radius_m: float = DEFAULT_GEOFENCE_RADIUS_M
    altitude_min_m: float = 5.0
    altitude_max_m: float = 1000.0
    cross_track_max_m: float = DEFAULT_CROSS_TRACK_MAX_M
    altitude_error_max_m: float = DEFAULT_ALTITUDE_ERROR_MAX_M
    divergence_time_s: float = DEFAULT_DIVERGENCE_TIME_S
    arrival_tolerance_m: float = DEFAULT_ARRIVAL_TOLERANCE_M
    limits: VehicleLimits = field(default_factory=lambda: DEFAULT_THESIS_LIMITS)
    default_speed_mps: float = 0.0
    hold_accel_mps2: float = 0.5
    replan_period_s: float = DEFAULT_REPLAN_PERIOD_S
    centre_moved_m: float = DEFAULT_CENTRE_MOVED_M
    latency_min_s: float = 2.0
    latency_factor: float = 2.0
    expected_solve_s: float = 1.0
    latency_margin_s: float = 0.5
    workers: int = 1
    recording_path: str = ""
    signing_key_file: str = ""
    require_signed: bool = False
    timestamp_file: str = DEFAULT_TIMESTAMP_FILE

    @property
    def setpoint_period_s(self) -> float:
        return 1.0 / self.setpoint_hz


def _num(section: str, key: str, value: Any, *, lo: float | None = None, hi: float | None = None,
         lo_open: bool = False) -> float:
    name = f"{section}.{key}"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(name, f"must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ConfigError(name, f"must be finite, got {value!r}")
    if lo is not None and (x <= lo if lo_open else x < lo):
        raise ConfigError(name, f"must be {'>' if lo_open else '>='} {lo:g}, got {value!r}")
    if hi is not None and x > hi:
        raise ConfigError(name, f"must be <= {hi:g}, got {value!r}")
    return x


def _int(section: str, key: str, value: Any, *, lo: int, hi: int) -> int:
    name = f"{section}.{key}"
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(name, f"must be an integer, got {value!r}")
    if not lo <= value <= hi:
        raise ConfigError(name, f"must be in [{lo}, {hi}], got {value!r}")
    return value


def _choice(section: str, key: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ConfigError(f"{section}.{key}", f"must be one of {', '.join(choices)}, got {value!r}")
    return str(value)


def _str(section: str, key: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{section}.{key}", f"must be a string, got {value!r}")
    return value


_SCHEMA: dict[str, tuple[str, ...]] = {
    "link": ("endpoint", "flavor", "vehicle", "system_id", "component_id", "target_component"),
    "gcs": ("allowed_system_ids",),
    "rates": ("setpoint_hz", "heartbeat_hz", "position_hz", "speedup"),
    "failsafe": ("heartbeat_timeout_s", "position_timeout_s", "mode_switch_timeout_s", "stream_warmup_s",
                 "geofence_radius_m", "altitude_min_m", "altitude_max_m", "cross_track_max_m",
                 "altitude_error_max_m", "divergence_time_s", "arrival_tolerance_m"),
    "limits": ("v_min_mps", "v_max_mps", "accel_body_x_mps2", "accel_body_y_mps2", "r_min_m"),
    "orbit": ("default_speed_mps", "hold_accel_mps2"),
    "replan": ("period_s", "centre_moved_m"),
    "planning": ("latency_min_s", "latency_factor", "latency_margin_s", "expected_solve_s", "workers"),
    "recording": ("path",),
    "security": ("signing_key_file", "require_signed", "timestamp_file"),
}


def check_plannable(limits: VehicleLimits) -> None:
    """Raise ConfigError if the planner refuses these limits themselves (e.g. ``v_min_mps = 0`` with a planner
    that cannot plan from a hover). The check is the planner's own validation of a probe problem, so the
    configuration check and every request's check agree by construction (issue 10 row 2: ``v_min_mps = 0``
    passed here and then failed every request)."""
    from companion.errors import ScenarioError
    from companion.planner._types import Scenario, StartState, TargetCircle
    from companion.planner._validate import validate_scenario

    r = max(limits.turn_radius_m, limits.bound_turn_radius_m, 1.0)
    speed = limits.v_min_mps if limits.v_min_mps > 0 else 0.0
    probe = Scenario(start=StartState(north_m=0.0, east_m=0.0, v_north_mps=speed, v_east_mps=0.0),
                     circle=TargetCircle(north_m=0.0, east_m=10.0 * r, radius_m=r, direction="cw"),
                     limits=limits, id="config-check")
    try:
        validate_scenario(probe)
    except ScenarioError as exc:
        if exc.field.startswith("limits"):
            raise ConfigError(exc.field, exc.problem) from None


def config_from_dict(data: dict[str, Any]) -> ServiceConfig:
    """Validate a parsed TOML document into a :class:`ServiceConfig`; raise ConfigError naming the key."""
    if not isinstance(data, dict):
        raise ConfigError("config", "must be a TOML table")
    for section, table in data.items():
        if section not in _SCHEMA:
            raise ConfigError(section, f"unknown section (known: {', '.join(_SCHEMA)})")
        if not isinstance(table, dict):
            raise ConfigError(section, "must be a table")
        for key in table:
            if key not in _SCHEMA[section]:
                raise ConfigError(f"{section}.{key}", f"unknown key (known: {', '.join(_SCHEMA[section])})")
    d = ServiceConfig()
    link = data.get("link", {})
    kw: dict[str, Any] = {}
    if "endpoint" in link:
        from companion.service._transport import parse_endpoint

        kw["endpoint"] = _str("link", "endpoint", link["endpoint"])
        parse_endpoint(kw["endpoint"], field="link.endpoint")
    if "flavor" in link:
        kw["flavor"] = _choice("link", "flavor", link["flavor"], ("auto", "px4", "ardupilot"))
    if "vehicle" in link:
        kw["vehicle"] = _choice("link", "vehicle", link["vehicle"], ("auto", "plane", "copter"))
    if "system_id" in link:
        kw["system_id"] = _int("link", "system_id", link["system_id"], lo=0, hi=255)
    if "component_id" in link:
        kw["component_id"] = _int("link", "component_id", link["component_id"], lo=1, hi=255)
    if "target_component" in link:
        kw["target_component"] = _int("link", "target_component", link["target_component"], lo=0, hi=255)
    gcs = data.get("gcs", {})
    if "allowed_system_ids" in gcs:
        ids = gcs["allowed_system_ids"]
        if not isinstance(ids, list) or not ids:
            raise ConfigError("gcs.allowed_system_ids", f"must be a non-empty list of ids, got {ids!r}")
        kw["allowed_gcs_ids"] = tuple(_int("gcs", "allowed_system_ids", i, lo=1, hi=255) for i in ids)
    rates = data.get("rates", {})
    for key, hi in (("setpoint_hz", 100.0), ("heartbeat_hz", 10.0), ("position_hz", 100.0)):
        if key in rates:
            kw[key] = _num("rates", key, rates[key], lo=0.0, lo_open=True, hi=hi)
    if "setpoint_hz" in kw and kw["setpoint_hz"] < 2.0:
        raise ConfigError("rates.setpoint_hz", f"must be >= 2 (PX4 drops offboard below 2 Hz), got {kw['setpoint_hz']}")
    if "speedup" in rates:
        kw["speedup"] = _num("rates", "speedup", rates["speedup"], lo=0.0, lo_open=True, hi=100.0)
    fs = data.get("failsafe", {})
    for key in ("heartbeat_timeout_s", "position_timeout_s", "mode_switch_timeout_s", "stream_warmup_s"):
        if key in fs:
            kw[key] = _num("failsafe", key, fs[key], lo=0.0, lo_open=True, hi=60.0)
    if "geofence_radius_m" in fs:
        kw["geofence_radius_m"] = _num("failsafe", "geofence_radius_m", fs["geofence_radius_m"], lo=0.0,
                                       lo_open=True)
    for key in ("altitude_min_m", "altitude_max_m"):
        if key in fs:
            kw[key] = _num("failsafe", key, fs[key], lo=0.0)
    for key in ("cross_track_max_m", "altitude_error_max_m", "arrival_tolerance_m"):
        if key in fs:
            kw[key] = _num("failsafe", key, fs[key], lo=0.0, lo_open=True)
    if "divergence_time_s" in fs:
        kw["divergence_time_s"] = _num("failsafe", "divergence_time_s", fs["divergence_time_s"], lo=0.0, hi=600.0)
    if kw.get("arrival_tolerance_m", d.arrival_tolerance_m) > kw.get("cross_track_max_m", d.cross_track_max_m):
        raise ConfigError("failsafe.arrival_tolerance_m", "must be <= failsafe.cross_track_max_m")
    if kw.get("altitude_max_m", d.altitude_max_m) <= kw.get("altitude_min_m", d.altitude_min_m):
        raise ConfigError("failsafe.altitude_max_m", "must be > failsafe.altitude_min_m")
    lim = data.get("limits")
    if lim is not None:
        merged = {**DEFAULT_THESIS_LIMITS.to_dict(), **lim}
        for key in ("v_min_mps", "v_max_mps", "r_min_m"):
            _num("limits", key, merged[key])
        for key in ("accel_body_x_mps2", "accel_body_y_mps2"):
            box = merged[key]
            if not isinstance(box, list) or len(box) != 2:
                raise ConfigError(f"limits.{key}", f"must be a list [lo, hi], got {box!r}")
            for x in box:
                _num("limits", key, x)
        kw["limits"] = VehicleLimits(**{k: (tuple(v) if isinstance(v, list) else v)  # type: ignore[arg-type]
                                        for k, v in merged.items()})
        check_plannable(kw["limits"])
    limits: VehicleLimits = kw.get("limits", d.limits)
    orbit = data.get("orbit", {})
    if "default_speed_mps" in orbit:
        v = _num("orbit", "default_speed_mps", orbit["default_speed_mps"], lo=0.0)
        if v and not limits.v_min_mps <= v <= limits.v_max_mps:
            raise ConfigError("orbit.default_speed_mps",
                              f"must be 0 (= v_min) or in [{limits.v_min_mps:g}, {limits.v_max_mps:g}], got {v:g}")
        kw["default_speed_mps"] = v
    if "hold_accel_mps2" in orbit:
        kw["hold_accel_mps2"] = _num("orbit", "hold_accel_mps2", orbit["hold_accel_mps2"], lo=0.0, lo_open=True,
                                     hi=limits.accel_body_x_mps2[1])
    rp = data.get("replan", {})
    if "period_s" in rp:
        kw["replan_period_s"] = _num("replan", "period_s", rp["period_s"], lo=1.0)
    if "centre_moved_m" in rp:
        kw["centre_moved_m"] = _num("replan", "centre_moved_m", rp["centre_moved_m"], lo=0.0, lo_open=True)
    pl = data.get("planning", {})
    if "latency_min_s" in pl:
        kw["latency_min_s"] = _num("planning", "latency_min_s", pl["latency_min_s"], lo=0.0, lo_open=True, hi=120.0)
    if "latency_factor" in pl:
        kw["latency_factor"] = _num("planning", "latency_factor", pl["latency_factor"], lo=1.0, hi=10.0)
    if "expected_solve_s" in pl:
        kw["expected_solve_s"] = _num("planning", "expected_solve_s", pl["expected_solve_s"], lo=0.0,
                                      lo_open=True, hi=60.0)
    if "latency_margin_s" in pl:
        kw["latency_margin_s"] = _num("planning", "latency_margin_s", pl["latency_margin_s"], lo=0.0, hi=60.0)
    if "workers" in pl:
        kw["workers"] = _int("planning", "workers", pl["workers"], lo=1, hi=8)
    rec = data.get("recording", {})
    if "path" in rec:
        kw["recording_path"] = _str("recording", "path", rec["path"])
    sec = data.get("security", {})
    for key in ("signing_key_file", "timestamp_file"):
        if key in sec:
            kw[key] = _str("security", key, sec[key])
    if "require_signed" in sec:
        if not isinstance(sec["require_signed"], bool):
            raise ConfigError("security.require_signed", f"must be true or false, got {sec['require_signed']!r}")
        kw["require_signed"] = sec["require_signed"]
    if kw.get("require_signed") and not kw.get("signing_key_file"):
        raise ConfigError("security.require_signed", "needs security.signing_key_file")
    return ServiceConfig(**kw)


def load_config(path: str | Path) -> ServiceConfig:
    """Read and validate a TOML file. Unreadable or unparsable files raise ConfigError too."""
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ConfigError(str(p), f"cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(str(p), "is not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(p), f"invalid TOML: {exc}") from None
    return config_from_dict(data)
