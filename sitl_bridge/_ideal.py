"""The ideal response: the perfect point-mass tracker, with no autopilot in between (``--response ideal``).

It is :func:`sitl_bridge.vehicle.command_accel` behind the :mod:`sitl_bridge._response` interface: a cascaded
P (position) / P (velocity) loop with the acceleration feed-forward added, no jerk or acceleration limit of its
own and no state. Only the airframe's limits (``saturate_accel``) bound it. The planner's own tests fly it, so
that what they measure is the plan, not an autopilot's lag; no real autopilot behaves like this.
"""

from __future__ import annotations

from typing import Any

from sitl_bridge._response import ParamDef, ResponseInput, ResponseOutput
from sitl_bridge.vehicle import command_accel

__all__ = ["PARAMS", "respond"]

#: The ideal tracker reads no autopilot parameter.
PARAMS: tuple[ParamDef, ...] = ()


def respond(inp: ResponseInput, ctrl: Any | None, /) -> ResponseOutput:
    return ResponseOutput(accel_ned_mps2=command_accel(inp.state, inp.guidance, inp.cfg), ctrl=None)
