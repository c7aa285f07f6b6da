"""Pieces both multicopter responses share: guidance as a setpoint, the vertical axis, the attitude lag.

- :func:`target_of`: the setpoint a guidance value amounts to (a ``Circle`` becomes the nearest point with its
  tangent velocity and centripetal acceleration, as an orbit's flight task feeds the position controller).
- :func:`vertical_accel_mps2`: the vertical axis is not what the issue is about; both responses use the simulator's
  simple altitude loop (:func:`sitl_bridge.vehicle.command_accel`'s third component).
- :func:`tilt_lag`: a real multicopter reaches a commanded horizontal acceleration only by tilting, which its
  attitude loop does with a first-order response; ``tau_s`` comes from the autopilot's own attitude parameter.
"""

from __future__ import annotations

import math

from sitl_bridge.vehicle import Circle, Guidance, Launch, Setpoint, Track, VehicleState, circle_setpoint, command_accel

Vec2 = tuple[float, float]


def target_of(guidance: Guidance, state: VehicleState) -> Setpoint | None:
    """The setpoint ``guidance`` asks the position controller for, or ``None`` (Idle, Launch)."""
    if isinstance(guidance, Track):
        return guidance.setpoint
    if isinstance(guidance, Circle):
        return circle_setpoint(state.position_ned_m, guidance)
    return None


def vertical_accel_mps2(guidance: Guidance, inp_state: VehicleState, cfg: object) -> float:
    if isinstance(guidance, Launch):
        return 0.0
    return command_accel(inp_state, guidance, cfg)[2]  # type: ignore[arg-type]


def tilt_lag(a_actual: Vec2, a_cmd: Vec2, tau_s: float, dt_s: float) -> Vec2:
    """One step of a first-order lag from ``a_actual`` towards ``a_cmd`` (exact discretisation)."""
    k = 1.0 - math.exp(-dt_s / tau_s) if tau_s > 0.0 else 1.0
    return (a_actual[0] + k * (a_cmd[0] - a_actual[0]), a_actual[1] + k * (a_cmd[1] - a_actual[1]))


def limit_norm(x: float, y: float, limit: float) -> Vec2:
    n = math.hypot(x, y)
    if n <= limit or n == 0.0:
        return x, y
    return x * limit / n, y * limit / n
