"""The simulator's public names, pinned (a rename is a deliberate, visible change)."""

from __future__ import annotations

import importlib

import pytest

import sitl_bridge

PUBLIC = {
    "sitl_bridge.vehicle": {
        "COPTER_GAINS",
        "DEFAULT_COPTER_LIMITS",
        "GRAVITY_MPS2",
        "PLANE_GAINS",
        "SITL_COPTER_DRAG",
        "Circle",
        "ControllerGains",
        "Guidance",
        "Idle",
        "Launch",
        "Measurement",
        "Setpoint",
        "Track",
        "VehicleConfig",
        "VehicleState",
        "WindModel",
        "circle_setpoint",
        "command_accel",
        "default_limits",
        "hold_circle",
        "measure",
        "step",
    },
    "sitl_bridge.autopilot": {
        "DEFAULT_STREAM_INTERVALS_S",
        "OFFBOARD_STREAM_MIN_S",
        "Autopilot",
        "AutopilotConfig",
        "StatusText",
    },
    "sitl_bridge.simulator": {"MAX_PEERS_PER_ENDPOINT", "Endpoint", "Simulator", "frame_msgid"},
    "sitl_bridge.clock": {"Clock", "ManualClock", "ScaledClock"},
    "sitl_bridge._transitions": {
        "BOOT_MODE",
        "TABLES",
        "Conditions",
        "Event",
        "FlightState",
        "Row",
        "TransitionDenied",
        "initial_state",
        "selectable_modes",
        "transition",
    },
}


@pytest.mark.parametrize("module", sorted(PUBLIC))
def test_public_names_are_pinned(module):
    mod = importlib.import_module(module)
    assert set(mod.__all__) == PUBLIC[module]
    for name in mod.__all__:
        assert hasattr(mod, name)


def test_package_exports_resolve_lazily():
    assert set(sitl_bridge.__all__) >= {
        "Simulator",
        "Endpoint",
        "Autopilot",
        "AutopilotConfig",
        "VehicleConfig",
        "VehicleState",
        "WindModel",
        "Home",
        "ScaledClock",
        "ManualClock",
    }
    for name in sitl_bridge.__all__:
        assert getattr(sitl_bridge, name) is not None
    with pytest.raises(AttributeError):
        sitl_bridge.NoSuchThing  # noqa: B018
