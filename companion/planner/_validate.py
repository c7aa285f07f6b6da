"""Scenario validation and JSON decoding: a clear error naming the field and the limit, never a clamp.

The minimum speed: ``limits.v_min_mps > 0`` is a vehicle that must keep flying (a plane): its start speed must lie
in ``[v_min, v_max]``. ``limits.v_min_mps = 0`` declares a vehicle that can hover (a multicopter): any start speed
in ``[0, v_max]`` is accepted, a hover included; it turns as tightly as its lateral box allows (on the spot when
stopped) unless ``limits.r_min_m > 0`` is configured, which then holds whenever it moves. Its ``v_max_mps`` must be
at least twice :data:`companion.dynamics.HOVER_SPEED_MPS` (the planner keeps a moving copter above the hover speed,
below which it has no heading). A negative ``v_min_mps`` makes no sense and is refused.

Upper bounds (hostile input must get an answer, not a hang or a NaN deep in the solver). They come from what
the planner can represent and solve within its budget (:class:`~companion.planner._shooting.PlannerOptions`):

* ``MAX_TRANSFER_S`` = 0.9 x ``max_steps`` x ``max_step_s`` = 0.9 x 240 x 2 s = 432 s: the longest final time the
  shooting grid holds, less 10 % for the outer search to probe above the optimum. A transfer needs at least
  ``gap / v_max`` to cover the straight-line gap from the start to the circle plus, at most, one full turn
  ``2 pi r_turn / v_min`` to face it, so that sum must fit in 432 s. For the thesis' vehicle (20-30 m/s, r_turn
  500 m) that admits a gap of 8.25 km; measured: a 6 km gap plans in 6.3 s, 10 km in 5.5 s (both optimal, load
  average 3.5 on 2 cores) while 15 km needs 500 s at 30 m/s and so cannot fit the grid at all.
* ``MAX_COORD_M`` = 1e7 m for every position and radius: beyond the Earth's radius (6.4e6 m) a local NED frame
  means nothing, and below it float64 still resolves 2e-9 m.
* ``MAX_SPEED_MPS`` = 400 m/s and ``MAX_ACCEL_MPS2`` = 100 m/s^2 (about Mach 1.2 and 10 g, beyond any vehicle a
  PX4 or ArduPilot autopilot flies): the solver scales its rows by these; it was measured correct up to
  1000 m/s^2 and to fail (a math domain error) at 1e5 m/s^2, so 100 m/s^2 keeps a factor of 10 in hand.
* Unknown keys at any level are refused, as the TOML configuration does (a typo such as ``"cots"`` must not
  silently plan with the default cost).
"""

from __future__ import annotations

import math
from typing import Any

from companion.dynamics import HOVER_SPEED_MPS, VehicleLimits
from companion.errors import ConfigError, ScenarioError
from companion.planner._types import COST_REQUESTS, DIRECTION_REQUESTS, MovingTarget, Scenario, StartState, TargetCircle

__all__ = [
    "MAX_ACCEL_MPS2",
    "MAX_COORD_M",
    "MAX_SPEED_MPS",
    "MAX_TRANSFER_S",
    "START_SPEED_REL_TOL",
    "scenario_from_dict",
    "validate_scenario",
]

#: A start speed this close (relative) outside [v_min, v_max] is accepted: it is rounding or sensor noise of a
#: vehicle flying at its limit, and the plan brings the speed inside from the first step on.
START_SPEED_REL_TOL = 1e-3


#: Upper bounds of the scenario (see the module header for how they are derived).
MAX_TRANSFER_S = 0.9 * 240 * 2.0
MAX_COORD_M = 1e7
MAX_SPEED_MPS = 400.0
MAX_ACCEL_MPS2 = 100.0

#: The keys a scenario may have, per section (the TOML configuration refuses unknown keys the same way).
SCENARIO_KEYS: dict[str, tuple[str, ...]] = {
    "": ("id", "cost", "start", "circle", "limits", "target"),
    "start": ("north_m", "east_m", "v_north_mps", "v_east_mps"),
    "circle": ("north_m", "east_m", "radius_m", "direction"),
    "limits": ("v_min_mps", "v_max_mps", "accel_body_x_mps2", "accel_body_y_mps2", "r_min_m"),
    "target": ("north_m", "east_m", "v_north_mps", "v_east_mps"),
}


def _known_keys(section: str, d: dict[str, Any]) -> None:
    known = SCENARIO_KEYS[section]
    for key in d:
        if key not in known:
            where = f"{section}.{key}" if section else str(key)
            raise ScenarioError(where, f"unknown key (known: {', '.join(known)})")


def _check_bounds(sc: Scenario) -> None:
    """Raise :class:`ScenarioError` for a magnitude above the planner's documented upper bounds."""
    objs: list[tuple[object, str, tuple[str, ...]]] = [
        (sc.start, "start", ("north_m", "east_m")),
        (sc.circle, "circle", ("north_m", "east_m", "radius_m")),
    ]
    if sc.target is not None:
        objs.append((sc.target, "target", ("north_m", "east_m")))
    for obj, prefix, names in objs:
        for name in names:
            if abs(getattr(obj, name)) > MAX_COORD_M:
                raise ScenarioError(
                    f"{prefix}.{name}", f"|{getattr(obj, name):g}| m exceeds {MAX_COORD_M:g} m (MAX_COORD_M)"
                )
    lim = sc.limits
    for name in ("v_min_mps", "v_max_mps"):
        if getattr(lim, name) > MAX_SPEED_MPS:
            raise ScenarioError(
                f"limits.{name}", f"{getattr(lim, name):g} m/s exceeds {MAX_SPEED_MPS:g} m/s (MAX_SPEED_MPS)"
            )
    if sc.target is not None:
        for name in ("v_north_mps", "v_east_mps"):
            if abs(getattr(sc.target, name)) > MAX_SPEED_MPS:
                raise ScenarioError(
                    f"target.{name}",
                    f"|{getattr(sc.target, name):g}| m/s exceeds {MAX_SPEED_MPS:g} m/s (MAX_SPEED_MPS)",
                )
    for name in ("accel_body_x_mps2", "accel_body_y_mps2"):
        if max(abs(x) for x in getattr(lim, name)) > MAX_ACCEL_MPS2:
            raise ScenarioError(
                f"limits.{name}", f"{list(getattr(lim, name))} exceeds +-{MAX_ACCEL_MPS2:g} m/s^2 (MAX_ACCEL_MPS2)"
            )
    gap_m = abs(
        math.hypot(sc.circle.north_m - sc.start.north_m, sc.circle.east_m - sc.start.east_m) - sc.circle.radius_m
    )
    turn_s = 2.0 * math.pi * lim.bound_turn_radius_m / lim.v_min_mps if lim.v_min_mps > 0 else 0.0
    need_s = gap_m / lim.v_max_mps + turn_s
    if need_s > MAX_TRANSFER_S:
        raise ScenarioError(
            "circle",
            f"the start is {gap_m:.6g} m from the circle: gap / v_max + one turn (2 pi r_turn / v_min) = {need_s:.4g} s "
            f"exceeds the planner's {MAX_TRANSFER_S:g} s (MAX_TRANSFER_S; at most "
            f"{max(0.0, (MAX_TRANSFER_S - turn_s) * lim.v_max_mps):.5g} m for these limits)",
        )


def _finite(field: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(field, f"must be a number, got {value!r}")
    try:
        x = float(value)
    except OverflowError:  # a JSON integer too large for a float (10**400)
        raise ScenarioError(field, "must be finite, got an integer too large for a float") from None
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
    _check_bounds(sc)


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
    _known_keys("", d)
    ident = d.get("id", "")
    if not isinstance(ident, str):
        raise ScenarioError("id", f"must be a string, got {ident!r}")
    cost = d.get("cost", "distance")
    if cost not in COST_REQUESTS:
        raise ScenarioError("cost", f"must be one of {', '.join(COST_REQUESTS)}, got {cost!r}")
    st = _section(d, "start")
    ci = _section(d, "circle")
    li = _section(d, "limits")
    for name, sec in (("start", st), ("circle", ci), ("limits", li)):
        _known_keys(name, sec)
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
        _known_keys("target", tg)
        target = MovingTarget(
            north_m=_get(tg, "target", "north_m"),
            east_m=_get(tg, "target", "east_m"),
            v_north_mps=_finite("target.v_north_mps", tg.get("v_north_mps", 0.0)),
            v_east_mps=_finite("target.v_east_mps", tg.get("v_east_mps", 0.0)),
        )
    sc = Scenario(start=start, circle=circle, limits=limits, cost=cost, target=target, id=ident)
    validate_scenario(sc)
    return sc
