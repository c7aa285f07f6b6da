"""The limit parameters each autopilot really has, tied to the simulated airframe (PARAM_REQUEST_READ / PARAM_SET).

The service reads these to check its configured limits against the autopilot's caps (issue 16). The simulator
serves them under the real names and units, and *obeys* them: a PARAM_SET changes the simulated vehicle (its
airspeed bounds, bank limit, loiter radius, cruise speed), and a value that would make the vehicle invalid is
refused (STATUSTEXT, old value echoed), as the ``SIM_*`` limit parameters are.

The value served is the simulated airframe's, as an airframe file sets them on a real vehicle (PX4
``ROMFS/.../airframes``, ArduPilot ``Tools/Frame_params``); the autopilot's shipped default is recorded in
``default`` with where it is defined:

=================== ======= ========= ===================================================================
parameter           unit    default   defined in (PX4/PX4-Autopilot, ArduPilot/ardupilot)
=================== ======= ========= ===================================================================
PX4 plane
``FW_AIRSPD_MIN``   m/s     10        ``src/lib/fw_performance_model/performance_model_params.yaml:145-157`` @0f10e56
``FW_AIRSPD_MAX``   m/s     20        same file, ``:162-167``
``FW_AIRSPD_TRIM``  m/s     15        same file, ``:119-127``
``FW_R_LIM``        deg     50        ``src/modules/fw_mode_manager/fw_mode_manager_params.yaml:364-369`` @02a11ab
``NAV_LOITER_RAD``  m       80        ``src/modules/navigator/navigator_params.yaml:5-14`` @0148665
ArduPlane
``AIRSPEED_MIN``    m/s     9         ``ArduPlane/config.h`` ``AIRSPEED_FBW_MIN``
``AIRSPEED_MAX``    m/s     22        ``ArduPlane/config.h`` ``AIRSPEED_FBW_MAX``
``AIRSPEED_CRUISE`` m/s     12        ``ArduPlane/config.h`` ``AIRSPEED_CRUISE`` (4.5+; ``TRIM_ARSPD_CM`` cm/s before)
``ROLL_LIMIT_DEG``  deg     45        ``ArduPlane/Parameters.cpp`` ``ROLL_LIMIT_DEG`` (``roll_limit``)
``WP_LOITER_RAD``   m       60        ``ArduPlane/Parameters.cpp`` ``WP_LOITER_RAD`` (``loiter_radius``)
=================== ======= ========= ===================================================================

PX4 lines are counted in the stored versions named by commit. The ArduPlane rows name the macro or parameter
but no line: the stored ``ArduPlane/config.h`` (01df18b) is a 2012 version (``AIRSPEED_FBW_MIN`` 6 there, not
ArduPlane 4.x's 9), so the 4.x lines could not be checked here.

The multicopter caps (PX4 ``MPC_XY_VEL_MAX`` 12 m/s, ``MPC_ACC_HOR`` 3 m/s^2; ArduCopter ``WPNAV_SPEED``
1000 cm/s, ``WPNAV_ACCEL`` 250 cm/s/s) are the position controllers' own, not the airframe's: they are served
by the response modules (:mod:`sitl_bridge._mc_px4`, :mod:`sitl_bridge._mc_arducopter`) that obey them.
A name a response module defines itself (simfw's fixed-wing models own ``FW_AIRSPD_TRIM`` and ``FW_R_LIM``) is
left to that module.

The bank limit maps to the lateral acceleration ``g tan(roll)`` (the airframe's ``accel_body_y_mps2`` box).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

from companion.dynamics import VehicleLimits
from companion.errors import ConfigError
from sitl_bridge.vehicle import GRAVITY_MPS2, VehicleConfig

__all__ = ["LIMIT_PARAMS", "LimitParam", "limit_params_for"]


@dataclass(frozen=True, slots=True, kw_only=True)
class LimitParam:
    name: str
    unit: str
    #: The autopilot's shipped default, in ``unit`` (documentation; the served value is the airframe's).
    default: float
    source: str
    #: The value the simulated airframe implies, in ``unit``.
    get: Callable[[VehicleConfig], float]
    #: The airframe with the parameter set to a value (raises ConfigError when that makes it invalid).
    set: Callable[[VehicleConfig, float], VehicleConfig]


def _limits(cfg: VehicleConfig, **changes: object) -> VehicleConfig:
    data = cfg.limits.to_dict() | changes
    return replace(cfg, limits=VehicleLimits(**data))  # type: ignore[arg-type]


def _set_v_min(cfg: VehicleConfig, v: float) -> VehicleConfig:
    return _limits(cfg, v_min_mps=float(v))


def _set_v_max(cfg: VehicleConfig, v: float) -> VehicleConfig:
    return _limits(cfg, v_max_mps=float(v))


def _bank_deg(cfg: VehicleConfig) -> float:
    return math.degrees(math.atan(cfg.limits.accel_lat_max_mps2 / GRAVITY_MPS2))


def _set_bank_deg(cfg: VehicleConfig, deg: float) -> VehicleConfig:
    if not 0.0 < deg < 89.0:
        raise ConfigError("bank limit", f"must be in (0, 89) deg, got {deg}")
    a = GRAVITY_MPS2 * math.tan(math.radians(deg))
    return _limits(cfg, accel_body_y_mps2=[-a, a])


def _cruise(cfg: VehicleConfig) -> float:
    return cfg.cruise_speed_mps


def _set_cruise(cfg: VehicleConfig, v: float) -> VehicleConfig:
    return replace(cfg, cruise_speed_set_mps=float(v))


def _loiter(cfg: VehicleConfig) -> float:
    return cfg.loiter_radius_m


def _set_loiter(cfg: VehicleConfig, r: float) -> VehicleConfig:
    return replace(cfg, loiter_radius_set_m=abs(float(r)))


_PX4_PERF = "src/lib/fw_performance_model/performance_model_params.yaml"
_APM_CFG = "ArduPlane/config.h"
LIMIT_PARAMS: dict[tuple[str, str], tuple[LimitParam, ...]] = {
    ("px4", "plane"): (
        LimitParam(
            name="FW_AIRSPD_MIN",
            unit="m/s",
            default=10.0,
            source=f"{_PX4_PERF}:145-157",
            get=lambda c: c.limits.v_min_mps,
            set=_set_v_min,
        ),
        LimitParam(
            name="FW_AIRSPD_MAX",
            unit="m/s",
            default=20.0,
            source=f"{_PX4_PERF}:162-167",
            get=lambda c: c.limits.v_max_mps,
            set=_set_v_max,
        ),
        LimitParam(
            name="FW_AIRSPD_TRIM", unit="m/s", default=15.0, source=f"{_PX4_PERF}:119-127", get=_cruise, set=_set_cruise
        ),
        LimitParam(
            name="FW_R_LIM",
            unit="deg",
            default=50.0,
            source="src/modules/fw_mode_manager/fw_mode_manager_params.yaml:364-369",
            get=_bank_deg,
            set=_set_bank_deg,
        ),
        LimitParam(
            name="NAV_LOITER_RAD",
            unit="m",
            default=80.0,
            source="src/modules/navigator/navigator_params.yaml:5-14",
            get=_loiter,
            set=_set_loiter,
        ),
    ),
    ("ardupilot", "plane"): (
        LimitParam(
            name="AIRSPEED_MIN",
            unit="m/s",
            default=9.0,
            source=f"{_APM_CFG} AIRSPEED_FBW_MIN",
            get=lambda c: c.limits.v_min_mps,
            set=_set_v_min,
        ),
        LimitParam(
            name="AIRSPEED_MAX",
            unit="m/s",
            default=22.0,
            source=f"{_APM_CFG} AIRSPEED_FBW_MAX",
            get=lambda c: c.limits.v_max_mps,
            set=_set_v_max,
        ),
        LimitParam(
            name="AIRSPEED_CRUISE",
            unit="m/s",
            default=12.0,
            source=f"{_APM_CFG} AIRSPEED_CRUISE",
            get=_cruise,
            set=_set_cruise,
        ),
        LimitParam(
            name="ROLL_LIMIT_DEG",
            unit="deg",
            default=45.0,
            source="ArduPlane/Parameters.cpp ROLL_LIMIT_DEG",
            get=_bank_deg,
            set=_set_bank_deg,
        ),
        LimitParam(
            name="WP_LOITER_RAD",
            unit="m",
            default=60.0,
            source="ArduPlane/Parameters.cpp WP_LOITER_RAD",
            get=_loiter,
            set=_set_loiter,
        ),
    ),
    ("px4", "copter"): (),
    ("ardupilot", "copter"): (),
}


def limit_params_for(flavor: str, kind: str, *, owned_elsewhere: frozenset[str] = frozenset()) -> dict[str, LimitParam]:
    """The limit parameters of a flavour/vehicle, minus the names a response module defines itself."""
    return {p.name: p for p in LIMIT_PARAMS[(flavor, kind)] if p.name not in owned_elsewhere}
