"""The service's configuration: one TOML file (stdlib ``tomllib``), validated at start, declared once.

Every key is declared exactly once, as a field of :class:`ServiceConfig` whose metadata (:func:`_key`) gives its
TOML name (``section.key``), its type and limits, and one line of documentation. From that one declaration come
the defaults, the validation (:func:`config_from_dict`), the table in ``docs/service.md``
(:func:`markdown_table`) and the example file ``deploy/companion.toml`` (:func:`example_toml`); a test checks that
the two files are what the declaration says. Adding a key is one field here.

Every value is checked; a bad one raises :class:`companion.errors.ConfigError` naming the dotted key
(``rates.setpoint_hz``) and the problem, which the CLI prints as one line and exits 2. Unknown sections and keys
are refused too (a typo must not silently fall back to a default). Checks that involve two keys are the
``_CROSS_CHECKS`` below. ``[limits]`` is a :class:`~companion.dynamics.VehicleLimits` (its five keys are
declared in :data:`LIMIT_KEYS`), checked by the planner's own validation so that a configuration the planner
would refuse never starts. All times are in the vehicle's clock (seconds) unless a key says "wall".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10 (Ubuntu 22.04, JetPack 6): the same parser as the tomli package
    import tomli as tomllib  # type: ignore[no-redef]

from companion.dynamics import DEFAULT_THESIS_LIMITS, VehicleLimits
from companion.errors import ConfigError

__all__ = [
    "LIMIT_KEYS",
    "SECTIONS",
    "ServiceConfig",
    "check_plannable",
    "config_from_dict",
    "example_toml",
    "keys",
    "load_config",
    "markdown_table",
]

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
DEFAULT_CROSS_TRACK_MAX_M = 100.0
DEFAULT_ALTITUDE_ERROR_MAX_M = 20.0
DEFAULT_DIVERGENCE_TIME_S = 5.0
DEFAULT_ARRIVAL_TOLERANCE_M = 10.0
DEFAULT_TIMESTAMP_FILE = "/var/lib/companion/signing-timestamp"

#: TOML sections in file order, with the comment the example file gives each.
SECTIONS: dict[str, str] = {
    "link": "the MAVLink link to the autopilot",
    "gcs": "who may command the companion",
    "rates": "",
    "failsafe": "",
    "limits": "the vehicle (thesis values); the planner and every setpoint check use them",
    "orbit": "",
    "replan": "",
    "planning": "",
    "recording": "",
    "security": "MAVLink 2 signing (docs/security.md)",
}


@dataclass(frozen=True, slots=True)
class KeySpec:
    """One configuration key: where it lives in TOML, what it accepts, what it means."""

    section: str
    name: str
    kind: str  # "number" | "integer" | "string" | "bool" | "choice" | "ids" | "endpoint" | "limits"
    doc: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] = ()
    example: Any = None  # the example file's value, where it differs from the default (None: the default)

    @property
    def dotted(self) -> str:
        return f"{self.section}.{self.name}"

    def limit_text(self) -> str:
        if self.kind == "choice":
            return ", ".join(self.choices)
        if self.kind == "ids":
            return "list of 1..255"
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"<= {self.hi:g}")
        return ", ".join(parts)


def _key(
    default: Any,
    dotted: str,
    doc: str,
    *,
    kind: str = "number",
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    choices: tuple[str, ...] = (),
    example: Any = None,
    factory: Callable[[], Any] | None = None,
) -> Any:
    section, _, name = dotted.partition(".")
    spec = KeySpec(section, name, kind, doc, lo, hi, lo_open, choices, example)
    if factory is not None:
        return field(default_factory=factory, metadata={"key": spec})
    return field(default=default, metadata={"key": spec})


@dataclass(frozen=True, slots=True, kw_only=True)
class ServiceConfig:
    """Validated configuration. Every field is one TOML key (see its metadata, or ``docs/service.md``)."""

    endpoint: str = _key(
        DEFAULT_ENDPOINT,
        "link.endpoint",
        "where the autopilot is (udpin:HOST:PORT, udpout:, tcp:, "
        "tcpin:, /dev/X:BAUD or MAVSDK's udpin://, serial://...)",
        kind="endpoint",
    )
    flavor: Literal["auto", "px4", "ardupilot"] = _key(
        "auto",
        "link.flavor",
        "autopilot (auto: learnt from its HEARTBEAT)",
        kind="choice",
        choices=("auto", "px4", "ardupilot"),
    )
    vehicle: Literal["auto", "plane", "copter"] = _key(
        "auto",
        "link.vehicle",
        "vehicle kind (auto: learnt from HEARTBEAT.type)",
        kind="choice",
        choices=("auto", "plane", "copter"),
    )
    system_id: int = _key(
        0,
        "link.system_id",
        "the autopilot's system id (0: the first autopilot heard; the companion takes the same)",
        kind="integer",
        lo=0,
        hi=255,
    )
    component_id: int = _key(
        DEFAULT_COMPONENT_ID,
        "link.component_id",
        "our component id (191 = MAV_COMP_ID_ONBOARD_COMPUTER)",
        kind="integer",
        lo=1,
        hi=255,
    )
    target_component: int = _key(
        1, "link.target_component", "the autopilot's component id", kind="integer", lo=0, hi=255
    )
    allowed_gcs_ids: tuple[int, ...] = _key(
        DEFAULT_GCS_IDS,
        "gcs.allowed_system_ids",
        "system ids that may send DO_ORBIT / FOLLOW_TARGET / stop to the companion",
        kind="ids",
    )
    setpoint_hz: float = _key(
        DEFAULT_SETPOINT_HZ,
        "rates.setpoint_hz",
        "setpoint stream rate (PX4 drops offboard below 2 Hz)",
        lo=2.0,
        hi=100.0,
    )
    heartbeat_hz: float = _key(
        DEFAULT_HEARTBEAT_HZ, "rates.heartbeat_hz", "our HEARTBEAT rate", lo=0.0, lo_open=True, hi=10.0
    )
    position_hz: float = _key(
        DEFAULT_POSITION_HZ,
        "rates.position_hz",
        "position rate asked of the autopilot (SET_MESSAGE_INTERVAL)",
        lo=0.0,
        lo_open=True,
        hi=100.0,
    )
    speedup: float = _key(
        1.0,
        "rates.speedup",
        "clock multiplier: only for simulators run faster than real time",
        lo=0.0,
        lo_open=True,
        hi=100.0,
    )
    heartbeat_timeout_s: float = _key(
        DEFAULT_HEARTBEAT_TIMEOUT_S,
        "failsafe.heartbeat_timeout_s",
        "no autopilot HEARTBEAT this long: stop streaming",
        lo=0.0,
        lo_open=True,
        hi=60.0,
    )
    position_timeout_s: float = _key(
        DEFAULT_POSITION_TIMEOUT_S,
        "failsafe.position_timeout_s",
        "no position report this long: stop streaming",
        lo=0.0,
        lo_open=True,
        hi=60.0,
    )
    mode_switch_timeout_s: float = _key(
        DEFAULT_MODE_SWITCH_TIMEOUT_S,
        "failsafe.mode_switch_timeout_s",
        "OFFBOARD/GUIDED not shown by the HEARTBEAT this long after asking: give up",
        lo=0.0,
        lo_open=True,
        hi=60.0,
    )
    stream_warmup_s: float = _key(
        DEFAULT_STREAM_WARMUP_S,
        "failsafe.stream_warmup_s",
        "stream this long before asking for OFFBOARD/GUIDED",
        lo=0.0,
        lo_open=True,
        hi=60.0,
    )
    geofence_radius_m: float = _key(
        DEFAULT_GEOFENCE_RADIUS_M,
        "failsafe.geofence_radius_m",
        "no setpoint or circle further than this from home",
        lo=0.0,
        lo_open=True,
    )
    altitude_min_m: float = _key(5.0, "failsafe.altitude_min_m", "lowest setpoint altitude above home", lo=0.0)
    altitude_max_m: float = _key(1000.0, "failsafe.altitude_max_m", "highest setpoint altitude above home", lo=0.0)
    cross_track_max_m: float = _key(
        DEFAULT_CROSS_TRACK_MAX_M,
        "failsafe.cross_track_max_m",
        "divergence failsafe: further than this from the streamed path ...",
        lo=0.0,
        lo_open=True,
    )
    altitude_error_max_m: float = _key(
        DEFAULT_ALTITUDE_ERROR_MAX_M,
        "failsafe.altitude_error_max_m",
        "... or this far above/below its altitude ...",
        lo=0.0,
        lo_open=True,
    )
    divergence_time_s: float = _key(
        DEFAULT_DIVERGENCE_TIME_S,
        "failsafe.divergence_time_s",
        "... for this long while in control: ask the autopilot to hold, go idle",
        lo=0.0,
        hi=600.0,
    )
    arrival_tolerance_m: float = _key(
        DEFAULT_ARRIVAL_TOLERANCE_M,
        "failsafe.arrival_tolerance_m",
        '"arrived on the circle" only when this close to it',
        lo=0.0,
        lo_open=True,
    )
    limits: VehicleLimits = _key(
        None, "limits.*", "the vehicle's limits (below)", kind="limits", factory=lambda: DEFAULT_THESIS_LIMITS
    )
    limits_source: Literal["config", "autopilot"] = _key(
        "config",
        "limits.source",
        "config: these limits, checked against the autopilot's "
        "caps; autopilot: read from its parameters at start, these as the fallback",
        kind="choice",
        choices=("config", "autopilot"),
    )
    autopilot_speed_margin: float = _key(
        0.1,
        "limits.autopilot_speed_margin",
        "with source = autopilot, a "
        "multicopter plans this fraction below its velocity cap (room for its "
        "position loop to catch up)",
        lo=0.0,
        hi=0.5,
    )
    default_speed_mps: float = _key(
        0.0, "orbit.default_speed_mps", "speed on the circle when a request gives none (0 = v_min)", lo=0.0
    )
    hold_accel_mps2: float = _key(
        0.5,
        "orbit.hold_accel_mps2",
        "along-track acceleration used to reach the asked speed on the circle",
        lo=0.0,
        lo_open=True,
    )
    replan_period_s: float = _key(
        DEFAULT_REPLAN_PERIOD_S, "replan.period_s", "replan this often while FOLLOW_TARGET moves the circle", lo=1.0
    )
    centre_moved_m: float = _key(
        DEFAULT_CENTRE_MOVED_M,
        "replan.centre_moved_m",
        "... or as soon as the centre moved this far",
        lo=0.0,
        lo_open=True,
    )
    latency_min_s: float = _key(
        2.0,
        "planning.latency_min_s",
        "a plan takes effect at least this long after it is asked for",
        lo=0.0,
        lo_open=True,
        hi=120.0,
    )
    latency_factor: float = _key(
        2.0, "planning.latency_factor", "... and at least factor * expected solve time (+ margin)", lo=1.0, hi=10.0
    )
    latency_margin_s: float = _key(0.5, "planning.latency_margin_s", "wall seconds", lo=0.0, hi=60.0)
    expected_solve_s: float = _key(
        1.0,
        "planning.expected_solve_s",
        "wall seconds, first guess; learnt from every solve",
        lo=0.0,
        lo_open=True,
        hi=60.0,
    )
    workers: int = _key(1, "planning.workers", "planner worker processes", kind="integer", lo=1, hi=8)
    recording_path: str = _key(
        "",
        "recording.path",
        '"" = no recording; {time} = UTC time stamp',
        kind="string",
        example="/var/lib/companion/flight-{time}.rrd",
    )
    recording_keep_count: int = _key(
        0,
        "recording.keep_count",
        "keep the newest N recordings of this path (0 = all)",
        kind="integer",
        lo=0,
        hi=1_000_000,
        example=50,
    )
    recording_keep_days: float = _key(
        0.0, "recording.keep_days", "delete recordings older than this, days (0 = never)", lo=0.0, example=30.0
    )
    signing_key_file: str = _key(
        "", "security.signing_key_file", '"" = no signing; else 64 hex characters, mode 0600 or stricter', kind="string"
    )
    require_signed: bool = _key(
        False, "security.require_signed", "the autopilot's own messages must be signed too", kind="bool"
    )
    timestamp_file: str = _key(
        DEFAULT_TIMESTAMP_FILE,
        "security.timestamp_file",
        "the last signing timestamp reserved, so a restart never reuses one",
        kind="string",
    )

    @property
    def setpoint_period_s(self) -> float:
        return 1.0 / self.setpoint_hz


#: ``[limits]``: the fields of :class:`VehicleLimits` (name, doc, kind).
LIMIT_KEYS: tuple[tuple[str, str, str], ...] = (
    ("v_min_mps", "slowest speed, m/s (0: the vehicle can hover)", "number"),
    ("v_max_mps", "fastest speed, m/s", "number"),
    ("accel_body_x_mps2", "along-track acceleration box [lo, hi], m/s^2", "box"),
    ("accel_body_y_mps2", "lateral acceleration box [left, right], m/s^2", "box"),
    ("r_min_m", "minimum turn radius, m (0: none)", "number"),
)


def keys() -> list[tuple[str, KeySpec]]:
    """(attribute, spec) for every declared key, in declaration order."""
    return [(f.name, f.metadata["key"]) for f in dataclasses.fields(ServiceConfig)]


# ------------------------------------------------------------------ validation


def _check(spec: KeySpec, value: Any) -> Any:
    name = spec.dotted
    if spec.kind in ("number", "integer"):
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or (spec.kind == "integer" and not isinstance(value, int))
        ):
            raise ConfigError(name, f"must be {'an integer' if spec.kind == 'integer' else 'a number'}, got {value!r}")
        x = float(value)
        if not math.isfinite(x):
            raise ConfigError(name, f"must be finite, got {value!r}")
        if spec.lo is not None and (x <= spec.lo if spec.lo_open else x < spec.lo):
            raise ConfigError(name, f"must be {'>' if spec.lo_open else '>='} {spec.lo:g}, got {value!r}")
        if spec.hi is not None and x > spec.hi:
            raise ConfigError(name, f"must be <= {spec.hi:g}, got {value!r}")
        return int(value) if spec.kind == "integer" else x
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(name, f"must be true or false, got {value!r}")
        return value
    if spec.kind == "choice":
        if value not in spec.choices:
            raise ConfigError(name, f"must be one of {', '.join(spec.choices)}, got {value!r}")
        return str(value)
    if spec.kind in ("string", "endpoint"):
        if not isinstance(value, str):
            raise ConfigError(name, f"must be a string, got {value!r}")
        if spec.kind == "endpoint":
            from companion.service._transport import parse_endpoint

            parse_endpoint(value, field=name)
        return value
    if spec.kind == "ids":
        if not isinstance(value, list) or not value:
            raise ConfigError(name, f"must be a non-empty list of ids, got {value!r}")
        for i in value:
            if isinstance(i, bool) or not isinstance(i, int) or not 1 <= i <= 255:
                raise ConfigError(name, f"must be a list of ids in [1, 255], got {value!r}")
        return tuple(value)
    raise AssertionError(spec.kind)  # pragma: no cover - every kind is handled above


def _limits(table: dict[str, Any]) -> VehicleLimits:
    merged = {**DEFAULT_THESIS_LIMITS.to_dict(), **table}
    for key, _doc, kind in LIMIT_KEYS:
        value = merged[key]
        spec = KeySpec("limits", key, "number", "")
        if kind == "box":
            if not isinstance(value, list) or len(value) != 2:
                raise ConfigError(spec.dotted, f"must be a list [lo, hi], got {value!r}")
            merged[key] = tuple(_check(spec, x) for x in value)
        else:
            merged[key] = _check(spec, value)
    limits = VehicleLimits(**merged)
    check_plannable(limits)
    return limits


def check_plannable(limits: VehicleLimits) -> None:
    """Raise ConfigError if the planner refuses these limits themselves. The check is the planner's own
    validation of a probe problem, so the configuration check and every request's check agree by construction
    (issue 10 row 2: ``v_min_mps = 0`` passed here and then failed every request)."""
    from companion.errors import ScenarioError
    from companion.planner import Scenario, StartState, TargetCircle
    from companion.planner._validate import validate_scenario

    r = max(limits.turn_radius_m, limits.bound_turn_radius_m, 1.0)
    speed = limits.v_min_mps if limits.v_min_mps > 0 else 0.0
    probe = Scenario(
        start=StartState(north_m=0.0, east_m=0.0, v_north_mps=speed, v_east_mps=0.0),
        circle=TargetCircle(north_m=0.0, east_m=10.0 * r, radius_m=r, direction="cw"),
        limits=limits,
        id="config-check",
    )
    try:
        validate_scenario(probe)
    except ScenarioError as exc:
        if exc.field.startswith("limits"):
            raise ConfigError(exc.field, exc.problem) from None


def _default_speed_in_limits(c: ServiceConfig) -> None:
    v, lim = c.default_speed_mps, c.limits
    if v and not lim.v_min_mps <= v <= lim.v_max_mps:
        raise ConfigError(
            "orbit.default_speed_mps", f"must be 0 (= v_min) or in [{lim.v_min_mps:g}, {lim.v_max_mps:g}], got {v:g}"
        )


def _hold_accel_in_box(c: ServiceConfig) -> None:
    if c.hold_accel_mps2 > c.limits.accel_body_x_mps2[1]:
        raise ConfigError(
            "orbit.hold_accel_mps2",
            f"must be <= {c.limits.accel_body_x_mps2[1]:g} (limits.accel_body_x_mps2), got {c.hold_accel_mps2:g}",
        )


def _altitudes_ordered(c: ServiceConfig) -> None:
    if c.altitude_max_m <= c.altitude_min_m:
        raise ConfigError("failsafe.altitude_max_m", "must be > failsafe.altitude_min_m")


def _arrival_inside_divergence(c: ServiceConfig) -> None:
    if c.arrival_tolerance_m > c.cross_track_max_m:
        raise ConfigError("failsafe.arrival_tolerance_m", "must be <= failsafe.cross_track_max_m")


def _signed_needs_a_key(c: ServiceConfig) -> None:
    if c.require_signed and not c.signing_key_file:
        raise ConfigError("security.require_signed", "needs security.signing_key_file")


#: Checks that involve more than one key, run on the assembled configuration.
_CROSS_CHECKS: tuple[Callable[[ServiceConfig], None], ...] = (
    _altitudes_ordered,
    _arrival_inside_divergence,
    _default_speed_in_limits,
    _hold_accel_in_box,
    _signed_needs_a_key,
)


def config_from_dict(data: dict[str, Any]) -> ServiceConfig:
    """Validate a parsed TOML document into a :class:`ServiceConfig`; raise ConfigError naming the key."""
    if not isinstance(data, dict):
        raise ConfigError("config", "must be a TOML table")
    by_key = {(spec.section, spec.name): (attr, spec) for attr, spec in keys() if spec.kind != "limits"}
    known: dict[str, list[str]] = {s: [] for s in SECTIONS}
    for section, name in by_key:
        known[section].append(name)
    known["limits"] += [k for k, _d, _kind in LIMIT_KEYS]
    kw: dict[str, Any] = {}
    for section, table in data.items():
        if section not in SECTIONS:
            raise ConfigError(section, f"unknown section (known: {', '.join(SECTIONS)})")
        if not isinstance(table, dict):
            raise ConfigError(section, "must be a table")
        limit_values = {}
        for name, value in table.items():
            if name not in known[section]:
                raise ConfigError(f"{section}.{name}", f"unknown key (known: {', '.join(known[section])})")
            if (section, name) in by_key:
                attr, spec = by_key[(section, name)]
                kw[attr] = _check(spec, value)
            else:
                limit_values[name] = value
        if section == "limits" and limit_values:
            kw["limits"] = _limits(limit_values)
    cfg = ServiceConfig(**kw)
    for check in _CROSS_CHECKS:
        check(cfg)
    return cfg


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


# ------------------------------------------------------------------ the docs table and the example file


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _rows() -> list[tuple[str, str, Any, str, str]]:
    """(section, key, default, limits, doc) for every key, limits expanded, in file order."""
    rows: list[tuple[str, str, Any, str, str]] = []
    specs = keys()
    default = ServiceConfig()
    for section in SECTIONS:
        for attr, spec in specs:
            if spec.section != section:
                continue
            if spec.kind == "limits":
                lim = default.limits.to_dict()
                rows += [("limits", name, lim[name], "", doc) for name, doc, _kind in LIMIT_KEYS]
                continue
            example = getattr(default, attr) if spec.example is None else spec.example
            rows.append((section, spec.name, example, spec.limit_text(), spec.doc))
    return rows


def example_toml() -> str:
    """The example configuration file (``deploy/companion.toml``), generated from the declaration."""
    lines = [
        "# companion service configuration (validated at start: a bad value exits 2 naming the key).",
        '# All times are seconds of the vehicle\'s clock unless they say "wall". Generated from',
        "# companion/service/_config.py (the one declaration of every key); docs/service.md has the table.",
    ]
    current = None
    for section, name, value, _limit, doc in _rows():
        if section != current:
            current = section
            head = f"[{section}]"
            lines += ["", f"{head:<37}# {SECTIONS[section]}" if SECTIONS[section] else head]
        text = f"{name} = {_toml_value(value)}"
        lines.append(f"{text:<37}# {doc}" if len(text) < 37 else f"{text}   # {doc}")
    return "\n".join(lines) + "\n"


def markdown_table() -> str:
    """The configuration table of ``docs/service.md``, generated from the declaration."""
    out = ["| key | default | limits | meaning |", "|---|---|---|---|"]
    default = ServiceConfig()
    for section, name, value, limit, doc in _rows():
        shown = value
        for attr, spec in keys():  # the table shows the default, the example file an example
            if spec.section == section and spec.name == name:
                shown = getattr(default, attr)
        out.append(f"| `{section}.{name}` | `{_toml_value(shown)}` | {limit} | {doc.replace('|', '/')} |")
    return "\n".join(out) + "\n"
