"""Builders for the messages the simulated autopilot sends: SI units and local NED in, MAVLink scalings out."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from companion.modes import (
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_AUTOPILOT_PX4,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_GUIDED_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_MODE_FLAG_STABILIZE_ENABLED,
    MAV_TYPE_FIXED_WING,
    MAV_TYPE_QUADROTOR,
    Flavor,
    VehicleKind,
    custom_mode,
)
from sitl_bridge.protocol import Home, Message, global_from_local
from sitl_bridge.vehicle import Measurement, VehicleState

#: SYS_STATUS sensors we claim present, enabled and healthy (gyro, accel, mag, baro, GPS, pre-arm checks).
SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)

CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)


def _ms(t_s: float) -> int:
    return int(t_s * 1000.0) & 0xFFFFFFFF


def heartbeat(flavor: Flavor, kind: VehicleKind, mode: str, armed: bool) -> Message:
    base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_STABILIZE_ENABLED
    if mode in ("OFFBOARD", "GUIDED") or mode.startswith("AUTO"):
        base |= MAV_MODE_FLAG_GUIDED_ENABLED
    if armed:
        base |= MAV_MODE_FLAG_SAFETY_ARMED
    return mavlink.MAVLink_heartbeat_message(
        type=MAV_TYPE_FIXED_WING if kind == "plane" else MAV_TYPE_QUADROTOR,
        autopilot=MAV_AUTOPILOT_PX4 if flavor == "px4" else MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode=base,
        custom_mode=custom_mode(flavor, kind, mode),
        system_status=mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY,
        mavlink_version=3,
    )


def sys_status() -> Message:
    # the geofence is reported "healthy" (not breached) though there is no fence: MAVProxy announces
    # "fence breach" whenever that health bit is clear
    health = SENSORS | mavlink.MAV_SYS_STATUS_GEOFENCE
    return mavlink.MAVLink_sys_status_message(
        onboard_control_sensors_present=SENSORS,
        onboard_control_sensors_enabled=SENSORS,
        onboard_control_sensors_health=health,
        load=100,
        voltage_battery=12600,
        current_battery=-1,
        battery_remaining=100,
        drop_rate_comm=0,
        errors_comm=0,
        errors_count1=0,
        errors_count2=0,
        errors_count3=0,
        errors_count4=0,
    )


def landed_state(state: VehicleState, flavor: Flavor, kind: VehicleKind, *, taking_off: bool, landing: bool) -> int:
    """EXTENDED_SYS_STATE.landed_state as each autopilot reports it.

    - PX4 (``src/modules/mavlink/streams/EXTENDED_SYS_STATE.hpp`` @1a778af, ``send()``): the land detector's
      ``landed`` gives ON_GROUND; in the air, an auto mode whose current setpoint is a take-off gives TAKEOFF
      (so a plane or copter climbing out in AUTO.TAKEOFF, at any height), a landing one LANDING, else IN_AIR.
    - ArduCopter (``ArduCopter/GCS_Mavlink.cpp`` ``GCS_MAVLINK_Copter::landed_state``): ``land_complete`` gives
      ON_GROUND, else LANDING / TAKEOFF while the flight mode is landing / taking off, else IN_AIR;
      ``land_complete`` clears as the take-off starts, so TAKEOFF is reported from the moment it is commanded.
    - ArduPlane (``ArduPlane/GCS_Mavlink.cpp`` ``GCS_MAVLINK_Plane::landed_state``): not ``is_flying()`` gives
      ON_GROUND; flying, ``is_taking_off()`` (the TAKEOFF mode's climb) gives TAKEOFF, ``is_landing()`` LANDING.
    """
    on_ground = state.landed and not (flavor == "ardupilot" and kind == "copter" and taking_off)
    if on_ground:
        return int(mavlink.MAV_LANDED_STATE_ON_GROUND)
    if landing:
        return int(mavlink.MAV_LANDED_STATE_LANDING)
    if taking_off:
        return int(mavlink.MAV_LANDED_STATE_TAKEOFF)
    return int(mavlink.MAV_LANDED_STATE_IN_AIR)


def extended_sys_state(
    state: VehicleState, flavor: Flavor, kind: VehicleKind, *, taking_off: bool, landing: bool
) -> Message:
    return mavlink.MAVLink_extended_sys_state_message(
        vtol_state=0, landed_state=landed_state(state, flavor, kind, taking_off=taking_off, landing=landing)
    )


def attitude(t_s: float, meas: Measurement) -> Message:
    return mavlink.MAVLink_attitude_message(
        time_boot_ms=_ms(t_s),
        roll=meas.roll_rad,
        pitch=meas.pitch_rad,
        yaw=math.remainder(meas.yaw_rad, 2.0 * math.pi),
        rollspeed=0.0,
        pitchspeed=0.0,
        yawspeed=0.0,
    )


def local_position_ned(t_s: float, meas: Measurement) -> Message:
    p, v = meas.position_ned_m, meas.velocity_ned_mps
    return mavlink.MAVLink_local_position_ned_message(
        time_boot_ms=_ms(t_s), x=p[0], y=p[1], z=p[2], vx=v[0], vy=v[1], vz=v[2]
    )


def _cm(x: float) -> int:
    return max(-32768, min(32767, round(x * 100.0)))


def global_position_int(t_s: float, meas: Measurement, home: Home) -> Message:
    p, v = meas.position_ned_m, meas.velocity_ned_mps
    lat, lon, alt = global_from_local(home, *p)
    hdg = round(math.degrees(meas.yaw_rad) % 360.0 * 100.0) % 36000
    return mavlink.MAVLink_global_position_int_message(
        time_boot_ms=_ms(t_s),
        lat=round(lat * 1e7),
        lon=round(lon * 1e7),
        alt=round(alt * 1000.0),
        relative_alt=round(-p[2] * 1000.0),
        vx=_cm(v[0]),
        vy=_cm(v[1]),
        vz=_cm(v[2]),
        hdg=hdg,
    )


def gps_raw_int(t_s: float, meas: Measurement, home: Home) -> Message:
    p, v = meas.position_ned_m, meas.velocity_ned_mps
    lat, lon, alt = global_from_local(home, *p)
    vel = round(math.hypot(v[0], v[1]) * 100.0)
    cog = round(math.degrees(math.atan2(v[1], v[0])) % 360.0 * 100.0) % 36000
    return mavlink.MAVLink_gps_raw_int_message(
        time_usec=int(t_s * 1e6),
        fix_type=mavlink.GPS_FIX_TYPE_3D_FIX,
        lat=round(lat * 1e7),
        lon=round(lon * 1e7),
        alt=round(alt * 1000.0),
        eph=80,
        epv=120,
        vel=min(vel, 65534),
        cog=cog,
        satellites_visible=14,
    )


def home_position(t_s: float, home: Home) -> Message:
    return mavlink.MAVLink_home_position_message(
        latitude=round(home.lat_deg * 1e7),
        longitude=round(home.lon_deg * 1e7),
        altitude=round(home.alt_m * 1000.0),
        x=0.0,
        y=0.0,
        z=0.0,
        q=[1.0, 0.0, 0.0, 0.0],
        approach_x=0.0,
        approach_y=0.0,
        approach_z=0.0,
        time_usec=int(t_s * 1e6),
    )


def autopilot_version(flavor: Flavor) -> Message:
    version = (1 << 24 | 15 << 16 | 0 << 8 | 255) if flavor == "px4" else (4 << 24 | 5 << 16 | 0 << 8 | 255)
    return mavlink.MAVLink_autopilot_version_message(
        capabilities=CAPABILITIES,
        flight_sw_version=version,
        middleware_sw_version=0,
        os_sw_version=0,
        board_version=0,
        flight_custom_version=b"sitlbrdg",
        middleware_custom_version=b"\0" * 8,
        os_custom_version=b"\0" * 8,
        vendor_id=0,
        product_id=0,
        uid=0x5171_B41D_6E00_0001,
    )


def command_ack(command: int, result: int, source: tuple[int, int], *, result_param2: int = 0) -> Message:
    return mavlink.MAVLink_command_ack_message(
        command=command,
        result=result,
        progress=0,
        result_param2=result_param2,
        target_system=source[0],
        target_component=source[1],
    )


#: Characters of one STATUSTEXT's text field (MAVLink ``STATUSTEXT.text``, char[50]).
STATUSTEXT_CHUNK = 50
#: PX4's longest text: ``mavlink_log_s.text`` is char[127], NUL included.
PX4_STATUSTEXT_MAX = 126


def statustext(severity: int, text: str) -> Message:
    """One STATUSTEXT, the text cut to the 50-character field (``id`` 0: a single chunk)."""
    return mavlink.MAVLink_statustext_message(severity=severity, text=text.encode("ascii", "replace")[:50])


def statustext_chunks(flavor: Flavor, severity: int, text: str, msg_id: int) -> list[Message]:
    """The STATUSTEXT frame(s) each autopilot sends for ``text``.

    - PX4 (``src/modules/mavlink/streams/STATUSTEXT.hpp`` @020a481, ``send()``): the text (up to 126 characters,
      ``mavlink_log_s.text[127]``) goes out in 50-character chunks sharing ``id`` (``_id++`` per message, from 0,
      wrapping at 2^16) with ``chunk_seq`` 0, 1, ...; the last chunk is zero-padded, and a text of exactly 50 k
      characters ends with a full chunk (no empty terminator).
    - ArduPilot (``GCS_MAVLINK::send_textv`` formats into the 50-character field): one frame, cut at 50.
    """
    data = text.encode("ascii", "replace")
    if flavor != "px4":
        return [mavlink.MAVLink_statustext_message(severity=severity, text=data[:STATUSTEXT_CHUNK])]
    data = data[:PX4_STATUSTEXT_MAX]
    chunks = [data[i : i + STATUSTEXT_CHUNK] for i in range(0, len(data), STATUSTEXT_CHUNK)] or [b""]
    return [
        mavlink.MAVLink_statustext_message(severity=severity, text=c, id=msg_id & 0xFFFF, chunk_seq=k)
        for k, c in enumerate(chunks)
    ]


def param_value(name: str, value: float, index: int, count: int) -> Message:
    return mavlink.MAVLink_param_value_message(
        param_id=name.encode("ascii")[:16],
        param_value=float(value),
        param_type=mavlink.MAV_PARAM_TYPE_REAL32,
        param_count=count,
        param_index=index,
    )


def timesync_reply(t_s: float, ts1: int) -> Message:
    return mavlink.MAVLink_timesync_message(tc1=int(t_s * 1e9), ts1=ts1)
