"""How a recording is drawn in the viewer: one colour per quantity, series names with units, the map's layers.

Pure data and geometry (no rerun import), shared by the recorder and the report so that a quantity has the
same colour everywhere: the vehicle orange, the setpoints blue, the plan green, the limits grey.

The map is a 3D view looked at from straight above, where the drawing order is the depth order. Lines at one
altitude fight (the flown path hid the plan and the circles). So the plans and circles are *drawn* a few
metres beneath their altitude (``BENEATH_M``; their numbers in the recording are untouched), wider than the
flown path, which lies on top as a thin line: where the vehicle flew the plan, a thin orange line runs down
the middle of a green band.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

__all__ = [
    "BENEATH_M",
    "COLOURS",
    "RADII_UI",
    "SERIES_LABELS",
    "nice_scale_m",
    "scale_bar_ned_m",
    "series_colours",
]

#: RGB(A) per quantity; the report uses the same (as matplotlib colours, ``/ 255``).
COLOURS: dict[str, tuple[int, ...]] = {
    "vehicle": (255, 140, 0),
    "path": (255, 140, 0),
    "setpoint": (30, 144, 255),
    "plan_active": (60, 200, 90),
    "plan_old": (140, 140, 140, 150),
    "initial": (150, 150, 255),
    "target": (225, 30, 70),  # crimson: apart from the flown path's orange where it orbits
    "target_obj": (255, 0, 200),
    "limit": (150, 150, 150),
    "start": (255, 255, 255),
    "arrival": (255, 230, 0),
    "scale": (235, 235, 235),
    "wall": (190, 110, 255),
}
#: Line and point sizes on the map, in UI points (constant on the screen at any zoom).
RADII_UI: dict[str, float] = {
    "path": 1.25,
    "plan_active": 4.0,
    "plan": 2.5,
    "plan_old": 0.75,  # thinner than the flown path: where the vehicle flew it, the path covers it
    "circle": 2.0,
    "vehicle": 6.0,
    "setpoint": 2.5,
    "marker": 7.0,
    "scale": 1.5,
}
#: How far beneath its altitude each layer is drawn (NED down, m): the flown path (0) is on top.
BENEATH_M: dict[str, float] = {
    "plan_active": 2.0,
    "plan": 3.0,
    "circle": 4.0,
    "scale": 4.0,
}

#: metrics entity -> the legend's series names (with units), in the order of ``METRICS``' values.
SERIES_LABELS: dict[str, tuple[str, ...]] = {
    "metrics/speed": ("vehicle (m/s)", "setpoint (m/s)", "v_min", "v_max"),
    "metrics/accel_body_x": ("setpoint (m/s²)", "vehicle (m/s²)", "box lo", "box hi"),
    "metrics/accel_body_y": ("setpoint (m/s²)", "vehicle (m/s²)", "box lo", "box hi"),
    "metrics/curvature": ("setpoint (1/m)", "vehicle (1/m)", "-1/r_min", "+1/r_min"),
    "metrics/target_circle_distance": ("vehicle (m, > 0 outside)",),
    "metrics/tracking_error": ("vehicle (m)",),
    "metrics/cross_track_error": ("vehicle (m)",),
    "metrics/along_track_lag": ("vehicle (s, > 0 behind)",),
    "metrics/along_track_lag_distance": ("vehicle (m, > 0 behind)",),
    "metrics/setpoint_interval": ("wall clock (ms)", "vehicle clock (ms)"),
    "metrics/solve_time": ("plan (ms)",),
    "metrics/gap": ("plan (length / bound - 1)",),
}


def _role(entity: str, label: str) -> str:
    if label.startswith("vehicle clock"):
        return "setpoint"
    if label.startswith("wall"):
        return "wall"
    if label.startswith("vehicle"):
        return "vehicle"
    if label.startswith("setpoint"):
        return "setpoint"
    if label.startswith("plan"):
        return "plan_active"
    return "limit"


def series_colours(entity: str, labels: Iterable[str]) -> list[tuple[int, ...]]:
    """One colour per series of ``entity``, by what it is (vehicle, setpoint, plan, limit), not by position."""
    return [COLOURS[_role(entity, label)] for label in labels]


def nice_scale_m(span_m: float) -> float:
    """The largest round length (1, 2 or 5 x 10^k m) of at most a fifth of ``span_m``: the map's scale bar."""
    if not math.isfinite(span_m) or span_m <= 0.0:
        return 100.0
    target = span_m / 5.0
    unit = 10.0 ** math.floor(math.log10(target))
    return max(m * unit for m in (1.0, 2.0, 5.0) if m * unit <= target * (1.0 + 1e-9))


def scale_bar_ned_m(
    circles: Iterable[tuple[tuple[float, float], float]], down_m: float
) -> tuple[float, list[list[float]]] | None:
    """The scale bar beneath the circles' south-west corner: (length, points NED); None without circles.

    ``circles`` are ``((centre_north_m, centre_east_m), radius_m)``. The bar runs east from the west edge, an
    eighth of the scene's span south of the southernmost circle, with end ticks; it is drawn
    ``BENEATH_M["scale"]`` beneath ``down_m``.
    """
    cs = list(circles)
    if not cs:
        return None
    n_lo = min(c[0] - r for c, r in cs)
    n_hi = max(c[0] + r for c, r in cs)
    e_lo = min(c[1] - r for c, r in cs)
    e_hi = max(c[1] + r for c, r in cs)
    span = max(n_hi - n_lo, e_hi - e_lo, 1.0)
    length = nice_scale_m(span)
    n = n_lo - span / 12.0
    tick = length / 10.0
    z = down_m + BENEATH_M["scale"]
    pts = [
        [n + tick, e_lo, z],
        [n, e_lo, z],
        [n, e_lo + length, z],
        [n + tick, e_lo + length, z],
    ]
    return length, pts
