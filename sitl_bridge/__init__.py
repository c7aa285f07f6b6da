"""sitl_bridge: a loopback MAVLink point-mass vehicle (PX4 or ArduPilot flavour) and a fault-injecting relay."""

__version__ = "0.1.0"
