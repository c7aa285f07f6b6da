"""The thesis' transfer scenario (Chapters 3-4) and its published numbers, in our frame.

Thesis frame: x east, y north, angles counter-clockwise from +x towards +y. Ours: local NED, 2-vectors
``(north, east)``. So a thesis point ``(x, y)`` is our ``(north=y, east=x)``; ``ccw`` (seen from above) means
the same in both. The vehicle starts on the initial circle (centre 0, radius 500 m, flown ccw) at exit angle
``theta``: thesis position ``r (cos theta, sin theta)``, velocity ``v_min (-sin theta, cos theta)``; the target
circle is centred at thesis ``(1500, 0)`` = our ``(north 0, east 1500)``, radius 500 m, either direction.

The tables are read from the thesis data shipped with the package (``companion/data/thesis_scenario.json``,
via :func:`companion.planner.scenarios.thesis_reference`): Tables 4.1-4.3 and the continuous lower bound
computed from the analytic Dubins-to-circle path.
"""

from __future__ import annotations

from companion.planner import Scenario, TargetCircle
from companion.planner.scenarios import THESIS_EXIT_ANGLES_DEG, thesis_reference
from companion.planner.scenarios import thesis_scenario as _planner_thesis_scenario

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

EXIT_ANGLES_DEG: tuple[int, ...] = THESIS_EXIT_ANGLES_DEG

_REF = thesis_reference()


def _by_angle(table: dict[str, object]) -> dict[int, float]:
    return {int(k): float(v) for k, v in table.items()}  # type: ignore[arg-type]


TABLE_4_1_DUBINS_M: dict[int, float] = _by_angle(_REF["table_4_1_dubins_thesis_style_m"])
TABLE_4_1_SHOOTING_M: dict[int, float] = _by_angle(_REF["table_4_1_shooting_cost_m"])
TABLE_4_2_RH_AVERAGE_M: dict[int, float] = _by_angle(_REF["table_4_2_receding_horizon_average_cost_m"])
TABLE_4_3_RH_MIN_M: dict[int, float] = _by_angle(_REF["table_4_3_receding_horizon_min_cost_m"])
TABLE_4_3_RH_BEST_T_DT_S: dict[int, tuple[float, float]] = {
    int(k): (float(v[0]), float(v[1])) for k, v in _REF["table_4_3_receding_horizon_best_T_s_and_dt_s"].items()
}
#: Shortest curvature-bounded path from the start pose to any tangent pose on the target circle (either direction).
LOWER_BOUND_M: dict[int, float] = _by_angle(_REF["continuous_lower_bound_m"]["values"])

#: The initial circle (local NED): centre at the origin, 500 m, flown counter-clockwise.
INITIAL_CIRCLE = TargetCircle(north_m=0.0, east_m=0.0, radius_m=500.0, direction="ccw")
#: The target circle (local NED): thesis (x=1500, y=0) = north 0, east 1500; 500 m; either direction.
TARGET_CIRCLE = TargetCircle(north_m=0.0, east_m=1500.0, radius_m=500.0, direction="either")


def thesis_scenario(exit_angle_deg: float) -> Scenario:
    """The thesis scenario leaving the initial circle at ``exit_angle_deg`` (thesis angle, ccw from east)."""
    return _planner_thesis_scenario(exit_angle_deg)
