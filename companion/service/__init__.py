"""The companion service: MAVLink in, optimal transfers out.

A sans-I/O core (:class:`CompanionCore`: vehicle tracking, the control state machine in
:mod:`companion.service._offboard`, setpoint scheduling, failsafes, request validation) behind a MAVLink codec
(:class:`MavlinkCodec`) and a transport interface, driven by a thin asyncio shell (:class:`CompanionService`).
"""

from companion.service._codec import FOREIGN_DECODE_ERRORS, FOREIGN_ENCODE_ERRORS, MavlinkCodec
from companion.service._config import ServiceConfig, config_from_dict, load_config
from companion.service._core import TYPE_MASK_POS_VEL_ACC, CompanionCore
from companion.service._offboard import TRANSITIONS, ControlEvent, ControlState, TransitionError, next_state
from companion.service._schedule import ArcSegment, CircleHold, PlanSegment, Schedule, Setpoint, check_setpoint
from companion.service._sdnotify import SdNotifier
from companion.service._shell import CompanionService
from companion.service._transport import make_transport, memory_pair, parse_endpoint

__all__ = [
    "FOREIGN_DECODE_ERRORS",
    "FOREIGN_ENCODE_ERRORS",
    "TRANSITIONS",
    "TYPE_MASK_POS_VEL_ACC",
    "ArcSegment",
    "CircleHold",
    "CompanionCore",
    "CompanionService",
    "ControlEvent",
    "ControlState",
    "MavlinkCodec",
    "PlanSegment",
    "Schedule",
    "SdNotifier",
    "ServiceConfig",
    "Setpoint",
    "TransitionError",
    "check_setpoint",
    "config_from_dict",
    "load_config",
    "make_transport",
    "memory_pair",
    "next_state",
    "parse_endpoint",
]
