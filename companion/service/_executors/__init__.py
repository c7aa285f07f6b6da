"""Executors: how a plan becomes what an autopilot is sent, one module per autopilot (see :mod:`._base`).

=====================  ===========================  ==================================================
flavour / vehicle      executor                     what is sent
=====================  ===========================  ==================================================
any multicopter        :class:`TimeExecutor`        the plan's setpoint at the clock (pos + vel + acc)
PX4 plane              :class:`Px4FixedWingExecutor`  the aircraft's projection on the plan + tangent
                                                    + curvature (PX4 path mode), by arc length
ArduPilot plane        :class:`ArduPlaneHeadingExecutor`  GUIDED course commands from a path-following
                                                    law, CHANGE_SPEED, DO_REPOSITION to a safe loiter
=====================  ===========================  ==================================================

:func:`planning_limits` is the one place that says at what speed a plan for a fixed-wing is made: a PX4 plane in
offboard flies its trim airspeed whatever it is told, so its plans are made at that speed (FW_AIRSPD_TRIM when
the autopilot's parameters are known, else the configured cruise speed, else v_min).
"""

from __future__ import annotations

import math

from companion.dynamics import VehicleLimits
from companion.service._executors._arduplane import ArduPlaneHeadingExecutor
from companion.service._executors._base import ExecInput, ExecStep, Executor, LinkTarget, Progress, plan_parts
from companion.service._executors._px4_fw import Px4FixedWingExecutor
from companion.service._executors._time import TimeExecutor

__all__ = [
    "ArduPlaneHeadingExecutor",
    "ExecInput",
    "ExecStep",
    "Executor",
    "LinkTarget",
    "Progress",
    "Px4FixedWingExecutor",
    "TimeExecutor",
    "cruise_param",
    "executor_for",
    "plan_parts",
    "planning_limits",
]

#: half-width of the speed band a fixed-wing plan is made in around the speed it will fly, m/s
PLANNING_SPEED_BAND_MPS = 0.5


def executor_for(flavor: str | None, kind: str | None, *, limits: VehicleLimits, strategy: str = "project") -> Executor:
    """The executor for an autopilot flavour (``px4`` / ``ardupilot``) and vehicle kind (``plane`` / ``copter``).

    ``strategy`` picks the PX4 fixed-wing variant (``project`` or ``lookahead``); ``limits`` give ArduPlane's
    CHANGE_HEADING acceleration (bank) limit: the largest lateral acceleration the planner may use.
    """
    if kind == "plane" and flavor == "ardupilot":
        a_lat = max(-limits.accel_body_y_mps2[0], limits.accel_body_y_mps2[1])
        return ArduPlaneHeadingExecutor(accel_limit_mps2=a_lat)
    if kind == "plane" and flavor == "px4":
        return Px4FixedWingExecutor(strategy=strategy)
    return TimeExecutor()


def cruise_param(flavor: str | None, kind: str | None) -> str | None:
    """The autopilot parameter holding the airspeed a fixed-wing flies whatever it is told, or None.

    PX4: ``FW_AIRSPD_TRIM`` (in offboard, ``cruising_speed`` is NAN and TECS flies the trim airspeed). ArduPlane
    flies what GUIDED_CHANGE_SPEED asks, so its plans keep the configured speed (None). Multicopters: None.
    """
    return "FW_AIRSPD_TRIM" if flavor == "px4" and kind == "plane" else None


def planning_limits(
    limits: VehicleLimits, *, flavor: str | None, kind: str | None, cruise_mps: float | None
) -> tuple[VehicleLimits, float | None]:
    """The limits to plan with, and the speed assumed (None: the limits as they are).

    For a fixed-wing the plan is made in a narrow band (+- :data:`PLANNING_SPEED_BAND_MPS`) around the speed the
    aircraft will fly: ``cruise_mps`` (PX4's FW_AIRSPD_TRIM read from the autopilot, or the configured cruise
    speed), clamped into ``[v_min, v_max]``; v_min when ``cruise_mps`` is None or not finite. The turn radius and
    the acceleration box are kept. Multicopters fly the speed they are told: their limits are returned unchanged.
    """
    if kind != "plane":
        return limits, None
    v = limits.v_min_mps if cruise_mps is None or not math.isfinite(cruise_mps) or cruise_mps <= 0 else cruise_mps
    v = min(max(v, limits.v_min_mps), limits.v_max_mps)
    lo = max(limits.v_min_mps, v - PLANNING_SPEED_BAND_MPS)
    hi = min(limits.v_max_mps, v + PLANNING_SPEED_BAND_MPS)
    if hi <= lo:  # (v_max - v_min below the band: nothing to narrow)
        return limits, v
    lim = VehicleLimits(
        v_min_mps=lo,
        v_max_mps=hi,
        accel_body_x_mps2=limits.accel_body_x_mps2,
        accel_body_y_mps2=limits.accel_body_y_mps2,
        r_min_m=limits.r_min_m,
    )
    return lim, v
