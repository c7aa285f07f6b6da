"""The thesis' transfer scenario (Chapters 3-4) and its published numbers, in our frame.

Thesis frame: x east, y north, angles counter-clockwise from +x towards +y. Ours: local NED, 2-vectors
``(north, east)``. So a thesis point ``(x, y)`` is our ``(north=y, east=x)``; ``ccw`` (seen from above) means
the same in both. The vehicle starts on the initial circle (centre 0, radius 500 m, flown ccw) at exit angle
``theta``: thesis position ``r (cos theta, sin theta)``, velocity ``v_min (-sin theta, cos theta)``; the target
circle is centred at thesis ``(1500, 0)`` = our ``(north 0, east 1500)``, radius 500 m, either direction.

The tables are copied from ``shared/reference/thesis_scenario.json`` (Tables 4.1-4.3 and the continuous lower
bound computed from the analytic Dubins-to-circle path).
"""

from __future__ import annotations

import math

from companion.dynamics import DEFAULT_THESIS_LIMITS
from companion.planner._types import Scenario, StartState, TargetCircle

__all__ = [
    "EXIT_ANGLES_DEG",
    "INITIAL_CIRCLE",
    "LOWER_BOUND_M",
    "TABLE_4_1_DUBINS_M",
    "TABLE_4_1_SHOOTING_M",
    "TABLE_4_2_RH_AVERAGE_M",
    "TABLE_4_3_RH_BEST_T_DT_S",
    "TABLE_4_3_RH_MIN_M",
    "TARGET_CIRCLE",
    "thesis_scenario",
]

EXIT_ANGLES_DEG: tuple[int, ...] = (-90, -75, -60, -45, -30, -15, 0, 15, 30, 45, 60)

TABLE_4_1_DUBINS_M: dict[int, float] = {-90: 1500.00, -75: 1352.00, -60: 1221.10, -45: 1892.70, -30: 2023.60, -15: 2154.50, 0: 2285.40, 15: 2416.30, 30: 2547.20, 45: 2678.10, 60: 2809.00}
TABLE_4_1_SHOOTING_M: dict[int, float] = {-90: 1234.78, -75: 1103.87, -60: 974.12, -45: 861.61, -30: 806.13, -15: 872.90, 0: 1150.76, 15: 1571.87, 30: 1992.87, 45: 2356.50, 60: 2706.29}
TABLE_4_2_RH_AVERAGE_M: dict[int, float] = {-90: 14672.70, -75: 18013.81, -60: 9677.30, -45: 12505.56, -30: 9617.94, -15: 9754.44, 0: 10477.14, 15: 9386.67, 30: 10588.73, 45: 10104.60, 60: 10735.56}
TABLE_4_3_RH_MIN_M: dict[int, float] = {-90: 1470, -75: 1240, -60: 1150, -45: 1000, -30: 900, -15: 1280, 0: 1540, 15: 1750, 30: 2100, 45: 2430, 60: 2820}
TABLE_4_3_RH_BEST_T_DT_S: dict[int, tuple[float, float]] = {-90: (14, 3.5), -75: (10, 2), -60: (10, 2.5), -45: (15, 2.5), -30: (17.5, 2.5), -15: (14, 2), 0: (14, 3.5), 15: (15, 2.5), 30: (17.5, 2.5), 45: (31.5, 4.5), 60: (12, 3)}
#: Shortest curvature-bounded path from the start pose to any tangent pose on the target circle (either direction).
LOWER_BOUND_M: dict[int, float] = {-90: 1241.7, -75: 1110.8, -60: 981.1, -45: 868.5, -30: 813.1, -15: 880.8, 0: 1164.4, 15: 1593.8, 30: 2004.4, 45: 2382.2, 60: 2742.0}

#: The initial circle (local NED): centre at the origin, 500 m, flown counter-clockwise.
INITIAL_CIRCLE = TargetCircle(north_m=0.0, east_m=0.0, radius_m=500.0, direction="ccw")
#: The target circle (local NED): thesis (x=1500, y=0) = north 0, east 1500; 500 m; either direction.
TARGET_CIRCLE = TargetCircle(north_m=0.0, east_m=1500.0, radius_m=500.0, direction="either")


def thesis_scenario(exit_angle_deg: float) -> Scenario:
    """The thesis scenario leaving the initial circle at ``exit_angle_deg`` (thesis angle, ccw from east)."""
    th = math.radians(exit_angle_deg)
    r = INITIAL_CIRCLE.radius_m
    v = DEFAULT_THESIS_LIMITS.v_min_mps
    # thesis (x, y) = r (cos, sin) -> NED (north=y, east=x); velocity v (-sin, cos) -> (north=v cos, east=-v sin)
    start = StartState(north_m=r * math.sin(th), east_m=r * math.cos(th), v_north_mps=v * math.cos(th), v_east_mps=-v * math.sin(th))
    return Scenario(start=start, circle=TARGET_CIRCLE, limits=DEFAULT_THESIS_LIMITS, cost="distance", id=f"thesis{exit_angle_deg:+g}")
