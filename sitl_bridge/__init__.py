"""sitl_bridge: a loopback MAVLink point-mass vehicle (PX4 or ArduPilot flavour) and a fault-injecting relay.

Simulator names are imported lazily so that ``import sitl_bridge`` stays cheap:

- :class:`Simulator`, :class:`Endpoint` (asyncio shell, :mod:`sitl_bridge.simulator`)
- :class:`Autopilot`, :class:`AutopilotConfig` (pure MAVLink autopilot core, :mod:`sitl_bridge.autopilot`)
- :class:`VehicleConfig`, :class:`VehicleState`, :class:`WindModel` (pure vehicle core, :mod:`sitl_bridge.vehicle`)
- :class:`Home` (:mod:`sitl_bridge.protocol`), :class:`ScaledClock`, :class:`ManualClock` (:mod:`sitl_bridge.clock`)
- :class:`Relay` (asyncio, :mod:`sitl_bridge.relay`), :class:`FaultConfig`, :class:`Outage` (pure fault model)
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "Simulator": "sitl_bridge.simulator",
    "Endpoint": "sitl_bridge.simulator",
    "Autopilot": "sitl_bridge.autopilot",
    "AutopilotConfig": "sitl_bridge.autopilot",
    "VehicleConfig": "sitl_bridge.vehicle",
    "VehicleState": "sitl_bridge.vehicle",
    "WindModel": "sitl_bridge.vehicle",
    "Home": "sitl_bridge.protocol",
    "ScaledClock": "sitl_bridge.clock",
    "ManualClock": "sitl_bridge.clock",
    "Relay": "sitl_bridge.relay",
    "FaultConfig": "sitl_bridge._relay_core",
    "Outage": "sitl_bridge._relay_core",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'sitl_bridge' has no attribute {name!r}")
