"""How a simulated autopilot answers its guidance: one module per autopilot, one small pure interface.

A *response* is what an autopilot's position/navigation controller does between "the mode wants this" and "the
airframe is asked for this acceleration". Each autopilot is one module, so a new autopilot is a new file:

============================ ============================================================ ======================
module                       models                                                       key
============================ ============================================================ ======================
``sitl_bridge._ideal``       the perfect point-mass tracker (cascaded P/P + feed-forward,  ``ideal`` (any vehicle)
                             no autopilot caps): for the planner's own tests
``sitl_bridge._mc_px4``      PX4 multicopter position control (mc_pos_control)             ``px4-copter``
``sitl_bridge._mc_arducopter`` ArduCopter GUIDED (AC_PosControl with kinematic shaping)     ``ardupilot-copter``
``sitl_bridge._fw_px4``      PX4 fixed-wing offboard (simfw)                               ``px4-plane``
``sitl_bridge._fw_arduplane`` ArduPlane GUIDED (simfw)                                      ``ardupilot-plane``
============================ ============================================================ ======================

The interface, all pure (no I/O, no clock; time is ``dt_s``)::

    respond(inp: ResponseInput, ctrl: C | None) -> ResponseOutput

- ``inp.guidance``: what the current mode asks for, a :data:`sitl_bridge.vehicle.Guidance` value
  (``Track(setpoint)`` with any of position/velocity/acceleration in local NED, ``Circle``, ``Launch``, ``Idle``);
- ``inp.state``: the truth :class:`~sitl_bridge.vehicle.VehicleState` (local NED, velocity air-relative, plus wind);
- ``inp.cfg``: the :class:`~sitl_bridge.vehicle.VehicleConfig` (kind, the airframe's physical limits, gains);
- ``inp.params``: the autopilot's parameter table as a client reads it (PARAM_VALUE), in the autopilot's own units
  (PX4 ``MPC_XY_VEL_MAX`` m/s; ArduCopter ``WPNAV_SPEED`` cm/s): a PARAM_SET changes the response at once;
- ``inp.dt_s``: the physics step, s (the response is called once per step, before the step);
- ``inp.mode``: the autopilot's mode name, for paths that differ by mode;
- ``ctrl``: the module's own controller state (a frozen dataclass it defines: shaped targets, integrators ...)
  returned by the previous call, or ``None`` at boot and after every mode change (the module then starts from the
  vehicle's current position/velocity, as the real controllers' ``init``/``reset`` functions do).

It returns a :class:`ResponseOutput`: ``accel_ned_mps2`` (local NED, m/s^2, what the controller commands; the
airframe's :func:`companion.dynamics.saturate_accel` and the vertical bounds are applied after it by
:func:`sitl_bridge.vehicle.step`) and ``ctrl`` (the new controller state, passed back next call).

Each module also exports ``PARAMS``: a tuple of :class:`ParamDef` (name, default in the autopilot's units, what
it is, where it is defined): the autopilot serves them over the parameter protocol and the module reads them from
``inp.params``, so setting one changes what the simulated vehicle does.

:func:`response_for` picks the module for a flavour/vehicle (``response="autopilot"``) or the ideal tracker
(``response="ideal"``). A module not written yet falls back to the ideal tracker (planes until simfw's land).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any, Literal, Protocol

if TYPE_CHECKING:
    from companion.modes import Flavor, VehicleKind
    from sitl_bridge.vehicle import Guidance, VehicleConfig, VehicleState

__all__ = [
    "RESPONSES",
    "ParamDef",
    "Respond",
    "ResponseInput",
    "ResponseKind",
    "ResponseOutput",
    "response_for",
]

Vec3 = tuple[float, float, float]
ResponseKind = Literal["autopilot", "ideal"]


@dataclass(frozen=True, slots=True, kw_only=True)
class ResponseInput:
    guidance: Guidance
    state: VehicleState
    cfg: VehicleConfig
    params: Mapping[str, float]
    dt_s: float
    #: The autopilot's current mode name (``"OFFBOARD"``, ``"GUIDED"``, ``"AUTO.LOITER"`` ...): the same guidance
    #: can go through a different path in the real autopilot (PX4 offboard skips the auto-mode smoothing).
    mode: str = ""


@dataclass(frozen=True, slots=True, kw_only=True)
class ResponseOutput:
    #: Commanded acceleration, local NED, m/s^2 (before the airframe's saturation).
    accel_ned_mps2: Vec3
    #: The module's new controller state (opaque to the caller).
    ctrl: Any = None


@dataclass(frozen=True, slots=True, kw_only=True)
class ParamDef:
    """One autopilot parameter a response reads: served as REAL32 by the simulated autopilot."""

    name: str
    default: float
    #: Unit as the autopilot defines it ("m/s", "cm/s", "m/s^2", "cm/s/s", "1/s", "deg", "cdeg", ...).
    unit: str
    lo: float
    hi: float
    #: Where the real default comes from (file:line in PX4-Autopilot or ArduPilot).
    source: str


class Respond(Protocol):
    def __call__(self, inp: ResponseInput, ctrl: Any | None, /) -> ResponseOutput: ...


#: (flavour, vehicle) -> module implementing its autopilot's response.
RESPONSES: dict[tuple[str, str], str] = {
    ("px4", "copter"): "sitl_bridge._mc_px4",
    ("ardupilot", "copter"): "sitl_bridge._mc_arducopter",
    ("px4", "plane"): "sitl_bridge._fw_px4",
    ("ardupilot", "plane"): "sitl_bridge._fw_arduplane",
}
IDEAL_MODULE = "sitl_bridge._ideal"


def response_for(flavor: Flavor, kind: VehicleKind, response: ResponseKind = "autopilot") -> ModuleType:
    """The response module (with ``respond`` and ``PARAMS``) for a flavour/vehicle, or the ideal tracker."""
    if response == "ideal":
        return importlib.import_module(IDEAL_MODULE)
    name = RESPONSES.get((flavor, kind), IDEAL_MODULE)
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name != name:
            raise
        return importlib.import_module(IDEAL_MODULE)
