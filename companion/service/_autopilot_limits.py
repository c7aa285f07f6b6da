"""Vehicle limits from the autopilot's own parameters, and configured limits checked against them (pure).

Issue 16 ("limits from the autopilot, not typed twice") and issue 10 row 4 (with ``v_max 12`` ArduCopter,
whose WPNAV_SPEED is 10 m/s, fell 1.9 s and up to 20 m behind the setpoints; with limits matching it 0.37 s
and 6 m). The service asks for these parameters with PARAM_REQUEST_READ once it knows the autopilot and its
vehicle type; each answer (PARAM_VALUE) is converted to SI here. Where a parameter was renamed, the older
name is asked too and the first that answers is used.

=============  ==================================  ======  ==================================================
flavour/kind   parameter                           wire    limit
=============  ==================================  ======  ==================================================
PX4 plane      FW_AIRSPD_MIN / FW_AIRSPD_MAX       m/s     ``v_min_mps`` / ``v_max_mps``
               FW_R_LIM (roll limit)               deg     lateral accel ``g tan(roll)``: ``accel_body_y_mps2``
               NAV_LOITER_RAD                      m       read and logged (a default radius, not a turn limit)
ArduPlane      AIRSPEED_MIN / AIRSPEED_MAX         m/s     ``v_min_mps`` / ``v_max_mps`` (ARSPD_FBW_MIN/MAX before 4.5)
               ROLL_LIMIT_DEG                      deg     ``accel_body_y_mps2`` (LIM_ROLL_CD, cdeg, before 4.5)
               WP_LOITER_RAD                       m       read and logged
ArduCopter     WPNAV_SPEED                         cm/s    ``v_max_mps``
               WPNAV_ACCEL                         cm/s^2  ``accel_body_x_mps2`` and ``accel_body_y_mps2``
PX4 copter     MPC_XY_VEL_MAX                      m/s     ``v_max_mps``
               MPC_ACC_HOR                         m/s^2   ``accel_body_x_mps2`` and ``accel_body_y_mps2``
=============  ==================================  ======  ==================================================

Sources: PX4-Autopilot ``src/modules/fw_pos_control`` / ``fw_att_control`` parameter definitions (FW_AIRSPD_*,
FW_R_LIM in degrees), ``src/modules/navigator/navigator_params.c`` (NAV_LOITER_RAD, m),
``src/modules/mc_pos_control/multicopter_position_control_limits_params.c`` (MPC_XY_VEL_MAX m/s, MPC_ACC_HOR
m/s^2); ArduPilot ``ArduPlane/Parameters.cpp`` (AIRSPEED_MIN/MAX m/s, ROLL_LIMIT_DEG deg, WP_LOITER_RAD m),
``libraries/AC_WPNav/AC_WPNav.cpp`` (WPNAV_SPEED cm/s, WPNAV_ACCEL cm/s/s).

A multicopter's horizontal acceleration cap is a limit on the norm; the planner's model is a box in the
body frame, so the cap becomes the box ``(-a, a)`` on each axis (a corner of the box is ``a sqrt 2``: the
autopilot then simply takes a little longer on a diagonal demand; the tracking metrics show it).

A multicopter plan that flies *at* the velocity cap leaves the position loop nothing to catch up with: PX4's
``ControlMath::constrainXY`` (PositionControl.cpp ``_positionControl``) keeps the position correction first
and shortens the velocity feed-forward until the sum fits ``MPC_XY_VEL_MAX``, so at a feed-forward of the cap
the vehicle flies the cap whatever its error, and a lag picked up once (the take-over, the first acceleration,
a gust) stays until the plan slows down (the ~1 s, 13.5 m lag real PX4 showed, issue 10 row 5); ArduCopter's
guided target is shaped to ``WPNAV_SPEED`` the same way. So with ``limits.source = "autopilot"`` a multicopter
plans to ``(1 - limits.autopilot_speed_margin)`` of the cap (default 10 %: 10.8 of 12 m/s, which closes a 10 m
lag in about 8 s), and a configured ``v_max_mps`` inside that margin is warned about.

Configured limits are checked against the caps: a configured speed or acceleration beyond the autopilot's
cap is **refused** (the request is DENIED naming the parameter), never clamped: the operator asked for a
vehicle the autopilot will not fly, and a plan for it would run late by design (row 4). ``v_min_mps`` below
a fixed-wing's minimum airspeed is refused the same way (the plan would ask for a stall). Caps that did not
answer are not checked (said in the log).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from companion.dynamics import VehicleLimits

__all__ = [
    "G_MPS2",
    "PARAMETERS",
    "LimitSource",
    "cap_violations",
    "cap_warnings",
    "decode_param_value",
    "limits_from_params",
    "parameter_names",
]

G_MPS2 = 9.80665
MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9


@dataclass(frozen=True, slots=True)
class _Param:
    """One limit: the field it sets, the parameter names (newest first), the scale to SI of each."""

    field: str  # "v_min", "v_max", "accel", "accel_lat", "loiter_radius"
    names: tuple[tuple[str, float], ...]  # (name, factor): SI value = wire value * factor (roll: degrees)


PARAMETERS: dict[tuple[str, str], tuple[_Param, ...]] = {
    ("px4", "plane"): (
        _Param("v_min", (("FW_AIRSPD_MIN", 1.0),)),
        _Param("v_max", (("FW_AIRSPD_MAX", 1.0),)),
        _Param("roll_deg", (("FW_R_LIM", 1.0),)),
        _Param("loiter_radius", (("NAV_LOITER_RAD", 1.0),)),
    ),
    ("ardupilot", "plane"): (
        _Param("v_min", (("AIRSPEED_MIN", 1.0), ("ARSPD_FBW_MIN", 1.0))),
        _Param("v_max", (("AIRSPEED_MAX", 1.0), ("ARSPD_FBW_MAX", 1.0))),
        _Param("roll_deg", (("ROLL_LIMIT_DEG", 1.0), ("LIM_ROLL_CD", 0.01))),
        _Param("loiter_radius", (("WP_LOITER_RAD", 1.0),)),
    ),
    ("ardupilot", "copter"): (
        _Param("v_max", (("WPNAV_SPEED", 0.01),)),
        _Param("accel", (("WPNAV_ACCEL", 0.01),)),
    ),
    ("px4", "copter"): (
        _Param("v_max", (("MPC_XY_VEL_MAX", 1.0),)),
        _Param("accel", (("MPC_ACC_HOR", 1.0),)),
    ),
}


def parameter_names(flavor: str, kind: str) -> tuple[str, ...]:
    """Every parameter to ask this autopilot for (empty for an unknown pair)."""
    return tuple(name for p in PARAMETERS.get((flavor, kind), ()) for name, _ in p.names)


def decode_param_value(flavor: str, value: float, param_type: int) -> float:
    """PARAM_VALUE's float as the parameter's value: PX4 packs INT32 parameters bytewise into the float
    (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE); ArduPilot sends every value cast to float."""
    if flavor == "px4" and param_type == MAV_PARAM_TYPE_INT32:
        return float(struct.unpack("<i", struct.pack("<f", value))[0])
    return float(value)


@dataclass(frozen=True, slots=True)
class LimitSource:
    """Where one limit came from: ``field`` (VehicleLimits name), its value, and the parameter (or the TOML)."""

    field: str
    value: float
    source: str  # "WPNAV_SPEED = 1000 cm/s" or "config (no autopilot parameter)"


def _si(flavor: str, kind: str, values: dict[str, float]) -> dict[str, tuple[float, str]]:
    """field -> (SI value, "NAME = wire value") for every limit the answers give."""
    out: dict[str, tuple[float, str]] = {}
    for p in PARAMETERS.get((flavor, kind), ()):
        for name, factor in p.names:
            if name in values and math.isfinite(values[name]):
                out[p.field] = (values[name] * factor, f"{name} = {values[name]:g}")
                break
    return out


def _caps(flavor: str, kind: str, values: dict[str, float]) -> dict[str, tuple[float, str]]:
    """VehicleLimits-level caps: v_min_mps, v_max_mps, accel_mps2 (both axes), accel_lat_mps2, loiter_radius_m."""
    si = _si(flavor, kind, values)
    caps: dict[str, tuple[float, str]] = {}
    if "v_min" in si:
        caps["v_min_mps"] = si["v_min"]
    if "v_max" in si:
        caps["v_max_mps"] = si["v_max"]
    if "accel" in si:
        caps["accel_mps2"] = si["accel"]
    if "roll_deg" in si:
        roll, src = si["roll_deg"]
        if 0.0 < roll < 89.0:
            caps["accel_lat_mps2"] = (G_MPS2 * math.tan(math.radians(roll)), f"{src} (g tan {roll:g} deg)")
    if "loiter_radius" in si:
        caps["loiter_radius_m"] = si["loiter_radius"]
    return caps


def limits_from_params(
    flavor: str, kind: str, values: dict[str, float], fallback: VehicleLimits, *, speed_margin: float = 0.0
) -> tuple[VehicleLimits, list[LimitSource], list[str]]:
    """``limits.source = "autopilot"``: the limits the parameters give, the rest from ``fallback`` (the TOML).

    ``speed_margin`` (fraction): a multicopter's ``v_max_mps`` is the cap times ``1 - speed_margin``.

    Returns the limits, where each came from, and warnings (a missing parameter: the TOML value is used).
    Raises :class:`companion.errors.ConfigError` (from VehicleLimits) if the result is not a valid vehicle.
    """
    caps = _caps(flavor, kind, values)
    kw = fallback.to_dict()
    src: list[LimitSource] = []
    warnings: list[str] = []

    def take(field: str, cap: str, value_of: object = None, note: str = "") -> None:
        if cap in caps:
            value, how = caps[cap]
            kw[field] = value_of(value) if callable(value_of) else value
            src.append(LimitSource(field, value, how + note))
        else:
            names = [n for p in PARAMETERS.get((flavor, kind), ()) for n, _ in p.names if _cap_of(p.field) == cap]
            warnings.append(
                f"limits.{field}: autopilot parameter {'/'.join(names) or '?'} not read: "
                f"the configured {_show(kw[field])} is used"
            )
            src.append(LimitSource(field, float("nan"), "config (parameter missing)"))

    if kind == "plane":
        take("v_min_mps", "v_min_mps")
        take("v_max_mps", "v_max_mps")
        take("accel_body_y_mps2", "accel_lat_mps2", lambda a: [-a, a])
    else:
        take(
            "v_max_mps",
            "v_max_mps",
            lambda v: v * (1.0 - speed_margin),
            f" less {100 * speed_margin:g} % for the position loop to catch up" if speed_margin > 0 else "",
        )
        take("accel_body_x_mps2", "accel_mps2", lambda a: [-a, a])
        take("accel_body_y_mps2", "accel_mps2", lambda a: [-a, a])
    limits = VehicleLimits(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in kw.items()})  # type: ignore[arg-type]
    for f in ("v_min_mps", "v_max_mps", "accel_body_x_mps2", "accel_body_y_mps2", "r_min_m"):
        if not any(s.field == f for s in src):
            src.append(LimitSource(f, float("nan"), "config"))
    return limits, src, warnings


def cap_warnings(
    limits: VehicleLimits, flavor: str, kind: str, values: dict[str, float], *, speed_margin: float
) -> list[str]:
    """A multicopter ``v_max_mps`` within ``speed_margin`` of the velocity cap (allowed, but said)."""
    caps = _caps(flavor, kind, values)
    if kind == "plane" or "v_max_mps" not in caps or speed_margin <= 0.0:
        return []
    cap, how = caps["v_max_mps"]
    if cap * (1.0 - speed_margin) < limits.v_max_mps <= cap * (1 + 1e-6):
        return [
            f"limits.v_max_mps {limits.v_max_mps:g} m/s leaves the autopilot's {how} ({cap:g} m/s) less than "
            f"{100 * speed_margin:g} % to catch up with: a vehicle that falls behind stays behind"
        ]
    return []


def _cap_of(param_field: str) -> str:
    return {
        "v_min": "v_min_mps",
        "v_max": "v_max_mps",
        "accel": "accel_mps2",
        "roll_deg": "accel_lat_mps2",
        "loiter_radius": "loiter_radius_m",
    }[param_field]


def _show(x: object) -> str:
    return ", ".join(f"{v:g}" for v in x) if isinstance(x, list | tuple) else f"{x:g}"


def cap_violations(
    limits: VehicleLimits, flavor: str, kind: str, values: dict[str, float], *, tolerance: float = 1e-6
) -> list[str]:
    """Every configured limit beyond the autopilot's cap, as one line naming the key, the value and the
    parameter (empty when all are within, or nothing answered)."""
    caps = _caps(flavor, kind, values)
    out: list[str] = []
    if "v_max_mps" in caps:
        cap, how = caps["v_max_mps"]
        if limits.v_max_mps > cap * (1 + tolerance):
            out.append(f"limits.v_max_mps {limits.v_max_mps:g} m/s is above the autopilot's {how} ({cap:g} m/s)")
    if "v_min_mps" in caps and kind == "plane":
        cap, how = caps["v_min_mps"]
        if limits.v_min_mps < cap * (1 - tolerance):
            out.append(f"limits.v_min_mps {limits.v_min_mps:g} m/s is below the autopilot's {how} ({cap:g} m/s)")
    if "accel_mps2" in caps:
        cap, how = caps["accel_mps2"]
        for key in ("accel_body_x_mps2", "accel_body_y_mps2"):
            a = max(-getattr(limits, key)[0], getattr(limits, key)[1])
            if a > cap * (1 + tolerance):
                out.append(f"limits.{key} {a:g} m/s^2 is above the autopilot's {how} ({cap:g} m/s^2)")
    if "accel_lat_mps2" in caps:
        cap, how = caps["accel_lat_mps2"]
        a = max(-limits.accel_body_y_mps2[0], limits.accel_body_y_mps2[1])
        if a > cap * (1 + 1e-3):
            out.append(f"limits.accel_body_y_mps2 {a:g} m/s^2 is above the autopilot's {how} ({cap:.2f} m/s^2)")
    return out
