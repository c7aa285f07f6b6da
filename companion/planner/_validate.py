"""Scenario validation and JSON decoding: a clear error naming the field and the limit, never a clamp.

The minimum speed: ``limits.v_min_mps > 0`` is a vehicle that must keep flying (a plane): its start speed must lie
in ``[v_min, v_max]``. ``limits.v_min_mps = 0`` declares a vehicle that can hover (a multicopter): any start speed
in ``[0, v_max]`` is accepted, a hover included; it turns as tightly as its lateral box allows (on the spot when
stopped) unless ``limits.r_min_m > 0`` is configured, which then holds whenever it moves. Its ``v_max_mps`` must be
at least twice :data:`companion.dynamics.HOVER_SPEED_MPS` (the planner keeps a moving copter above the hover speed,
below which it has no heading). A negative ``v_min_mps`` makes no sense and is refused.
"""

from __future__ import annotations

import math
from typing import Any

from companion.dynamics import HOVER_SPEED_MPS, VehicleLimits
from companion.errors import ConfigError, ScenarioError
from companion.planner._types import COST_REQUESTS, DIRECTION_REQUESTS, MovingTarget, Scenario, StartState, TargetCircle

__all__ = ["START_SPEED_REL_TOL", "scenario_from_dict", "validate_scenario"]

#: A start speed this close (relative) outside [v_min, v_max] is accepted: it is rounding or sensor noise of a
#: vehicle flying at its limit, and the plan brings the speed inside from the first step on.
START_SPEED_REL_TOL = 1e-3


def _finite(field: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(field, f"must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ScenarioError(field, f"must be finite, got {value!r}")
    return x


def validate_scenario(sc: Scenario) -> None:
    """Raise :class:`ScenarioError` for the first problem found in ``sc``."""
    try:
        sc.limits.check(prefix="limits", allow_hover=True)
    except ScenarioError:
        raise
    except ConfigError as exc:
        raise ScenarioError(exc.field, exc.problem) from None
    for obj, prefix in ((sc.start, "start"), (sc.circle, "circle")):
        for name in ("north_m", "east_m", "v_north_mps", "v_east_mps", "radius_m"):
            if hasattr(obj, name):
                _finite(f"{prefix}.{name}", getattr(obj, name))
    if sc.cost not in COST_REQUESTS:
        raise ScenarioError("cost", f"must be one of {', '.join(COST_REQUESTS)}, got {sc.cost!r}")
    if sc.circle.direction not in DIRECTION_REQUESTS:
        raise ScenarioError("circle.direction", f"must be cw, ccw or either, got {sc.circle.direction!r}")
    lim = sc.limits
    if lim.can_hover and lim.v_max_mps < 2.0 * HOVER_SPEED_MPS:
        raise ScenarioError(
            "limits.v_max_mps",
            f"{lim.v_max_mps:g} m/s is below {2.0 * HOVER_SPEED_MPS:g} m/s, twice the hover speed: a vehicle that can "
            "hover (v_min_mps = 0) must be able to fly above it",
        )
    speed = sc.start.speed_mps
    tol = START_SPEED_REL_TOL
    if speed > lim.v_max_mps * (1 + tol):
        raise ScenarioError(
            "start",
            f"speed {speed:.6g} m/s is outside the limits [v_min_mps={lim.v_min_mps:g}, v_max_mps={lim.v_max_mps:g}]",
        )
    if speed < lim.v_min_mps * (1 - tol):
        raise ScenarioError(
            "start",
            f"speed {speed:.6g} m/s is outside the limits [v_min_mps={lim.v_min_mps:g}, v_max_mps={lim.v_max_mps:g}]"
            " (a vehicle that can hover declares v_min_mps = 0)",
        )
    turn = lim.bound_turn_radius_m
    if not sc.circle.radius_m >= turn:
        raise ScenarioError(
            "circle.radius_m",
            f"{sc.circle.radius_m:g} m is tighter than the vehicle's turn radius {turn:g} m "
            "(max(r_min_m, v_min_mps^2 / max|accel_body_y_mps2|))",
        )
    if sc.target is not None:
        for name in ("north_m", "east_m", "v_north_mps", "v_east_mps"):
            _finite(f"target.{name}", getattr(sc.target, name))
    if sc.cost == "switching" and sc.target is None:
        raise ScenarioError("target", "required by cost 'switching'")


def _section(d: dict[str, Any], key: str) -> dict[str, Any]:
    if key not in d:
        raise ScenarioError(key, "missing")
    value = d[key]
    if not isinstance(value, dict):
        raise ScenarioError(key, f"must be an object, got {type(value).__name__}")
    return value


def _get(d: dict[str, Any], prefix: str, key: str) -> float:
    if key not in d:
        raise ScenarioError(f"{prefix}.{key}", "missing")
    return _finite(f"{prefix}.{key}", d[key])


def _box(d: dict[str, Any], key: str) -> tuple[float, float]:
    field = f"limits.{key}"
    if key not in d:
        raise ScenarioError(field, "missing")
    box = d[key]
    if not isinstance(box, list | tuple) or len(box) != 2:
        raise ScenarioError(field, f"must be [lo, hi], got {box!r}")
    lo, hi = (_finite(f"{field}[{i}]", x) for i, x in enumerate(box))
    if not lo < 0.0 < hi:
        raise ScenarioError(field, f"box [{lo:g}, {hi:g}] must contain 0 (lo < 0 < hi)")
    return lo, hi


def scenario_from_dict(d: object) -> Scenario:
    """Decode the scenario JSON of the ``companion plan`` interface; raise :class:`ScenarioError` on bad input."""
    if not isinstance(d, dict):
        raise ScenarioError("scenario", f"must be a JSON object, got {type(d).__name__}")
    ident = d.get("id", "")
    if not isinstance(ident, str):
        raise ScenarioError("id", f"must be a string, got {ident!r}")
    cost = d.get("cost", "distance")
    if cost not in COST_REQUESTS:
        raise ScenarioError("cost", f"must be one of {', '.join(COST_REQUESTS)}, got {cost!r}")
    st = _section(d, "start")
    ci = _section(d, "circle")
    li = _section(d, "limits")
    start = StartState(**{k: _get(st, "start", k) for k in ("north_m", "east_m", "v_north_mps", "v_east_mps")})
    direction = ci.get("direction", "either")
    if direction not in DIRECTION_REQUESTS:
        raise ScenarioError("circle.direction", f"must be cw, ccw or either, got {direction!r}")
    circle = TargetCircle(
        north_m=_get(ci, "circle", "north_m"),
        east_m=_get(ci, "circle", "east_m"),
        radius_m=_get(ci, "circle", "radius_m"),
        direction=direction,
    )
    if not circle.radius_m > 0:
        raise ScenarioError("circle.radius_m", f"must be > 0, got {circle.radius_m:g}")
    v_min = _get(li, "limits", "v_min_mps")
    v_max = _get(li, "limits", "v_max_mps")
    if v_min < 0:
        raise ScenarioError("limits.v_min_mps", f"must be >= 0 (0: a vehicle that can hover), got {v_min:g}")
    if v_min > v_max:
        raise ScenarioError("limits.v_min_mps", f"{v_min:g} must not exceed limits.v_max_mps {v_max:g}")
    if v_min == v_max:
        raise ScenarioError("limits.v_max_mps", f"must be > limits.v_min_mps {v_min:g}")
    r_min = _get(li, "limits", "r_min_m")
    if r_min < 0:
        raise ScenarioError("limits.r_min_m", f"must be >= 0, got {r_min:g}")
    limits = VehicleLimits(
        v_min_mps=v_min,
        v_max_mps=v_max,
        accel_body_x_mps2=_box(li, "accel_body_x_mps2"),
        accel_body_y_mps2=_box(li, "accel_body_y_mps2"),
        r_min_m=r_min,
    )
    target = None
    if d.get("target") is not None:
        tg = _section(d, "target")
        target = MovingTarget(
            north_m=_get(tg, "target", "north_m"),
            east_m=_get(tg, "target", "east_m"),
            v_north_mps=_finite("target.v_north_mps", tg.get("v_north_mps", 0.0)),
            v_east_mps=_finite("target.v_east_mps", tg.get("v_east_mps", 0.0)),
        )
    sc = Scenario(start=start, circle=circle, limits=limits, cost=cost, target=target, id=ident)
    validate_scenario(sc)
    return sc
