"""Flight-mode numbers of PX4 and ArduPilot, shared by the service and the simulator (no I/O).

PX4 packs its mode into HEARTBEAT.custom_mode as ``main_mode << 16 | sub_mode << 24``; ArduPilot uses the plain
mode number of the vehicle type (ArduCopter and ArduPlane differ). ``base_mode`` always carries
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED; the armed bit is MAV_MODE_FLAG_SAFETY_ARMED.
"""

from __future__ import annotations

from typing import Literal

Flavor = Literal["px4", "ardupilot"]
VehicleKind = Literal["plane", "copter"]

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_SAFETY_ARMED = 128

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_FIXED_WING = 1
MAV_TYPE_QUADROTOR = 2
MAV_TYPE_GCS = 6
MAV_TYPE_ONBOARD_CONTROLLER = 18

# PX4 main modes and AUTO sub-modes (px4_custom_mode.h)
PX4_MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7}
PX4_AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}
PX4_POSCTL_SUB = {"POSCTL": 0, "ORBIT": 1}

ARDUCOPTER_MODES = {
    "STABILIZE": 0,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "LOITER": 5,
    "RTL": 6,
    "CIRCLE": 7,
    "LAND": 9,
    "BRAKE": 17,
}
ARDUPLANE_MODES = {
    "MANUAL": 0,
    "CIRCLE": 1,
    "FBWA": 5,
    "AUTO": 10,
    "RTL": 11,
    "LOITER": 12,
    "TAKEOFF": 13,
    "GUIDED": 15,
}

#: The mode in which a companion streams setpoints, per flavour.
OFFBOARD_MODE: dict[Flavor, str] = {"px4": "OFFBOARD", "ardupilot": "GUIDED"}
#: The mode to fall back to (hold / loiter), per flavour.
HOLD_MODE: dict[Flavor, str] = {"px4": "AUTO.LOITER", "ardupilot": "LOITER"}


def px4_custom_mode(name: str) -> int:
    """``custom_mode`` for a PX4 mode name such as ``"OFFBOARD"`` or ``"AUTO.LOITER"``."""
    main, _, sub = name.partition(".")
    if main not in PX4_MAIN:
        raise ValueError(f"unknown PX4 mode {name!r}")
    sub_id = 0
    if sub:
        table = PX4_AUTO_SUB if main == "AUTO" else PX4_POSCTL_SUB
        if sub not in table:
            raise ValueError(f"unknown PX4 sub-mode {name!r}")
        sub_id = table[sub]
    return (PX4_MAIN[main] << 16) | (sub_id << 24)


def px4_mode_name(custom_mode: int) -> str:
    """Inverse of :func:`px4_custom_mode`; ``"UNKNOWN(n)"`` for numbers it does not know."""
    main_id = (custom_mode >> 16) & 0xFF
    sub_id = (custom_mode >> 24) & 0xFF
    main = next((k for k, v in PX4_MAIN.items() if v == main_id), None)
    if main is None:
        return f"UNKNOWN({custom_mode})"
    if main == "AUTO":
        sub = next((k for k, v in PX4_AUTO_SUB.items() if v == sub_id), None)
        return f"AUTO.{sub}" if sub else f"AUTO.UNKNOWN({sub_id})"
    if main == "POSCTL" and sub_id:
        sub = next((k for k, v in PX4_POSCTL_SUB.items() if v == sub_id), None)
        return f"POSCTL.{sub}" if sub else f"POSCTL.UNKNOWN({sub_id})"
    return main


def ardupilot_modes(vehicle: VehicleKind) -> dict[str, int]:
    return ARDUPLANE_MODES if vehicle == "plane" else ARDUCOPTER_MODES


def custom_mode(flavor: Flavor, vehicle: VehicleKind, name: str) -> int:
    """``custom_mode`` for a mode name in the given flavour."""
    if flavor == "px4":
        return px4_custom_mode(name)
    table = ardupilot_modes(vehicle)
    if name not in table:
        raise ValueError(f"unknown ArduPilot {vehicle} mode {name!r}")
    return table[name]


def mode_name(flavor: Flavor, vehicle: VehicleKind, custom: int) -> str:
    """Mode name from a HEARTBEAT's ``custom_mode``."""
    if flavor == "px4":
        return px4_mode_name(custom)
    table = ardupilot_modes(vehicle)
    return next((k for k, v in table.items() if v == custom), f"UNKNOWN({custom})")


def flavor_from_autopilot(autopilot: int) -> Flavor | None:
    """Flavour from HEARTBEAT.autopilot, or None for one we do not fly."""
    if autopilot == MAV_AUTOPILOT_PX4:
        return "px4"
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return "ardupilot"
    return None
