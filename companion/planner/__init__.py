"""The transfer planner: scenario in, :class:`Plan` out (pure; no I/O).

``plan_transfer(scenario)`` solves the thesis' discrete shooting problem with the split optimiser (inner solve
over the controls at fixed final time, outer search over the final time), warm-started from and certified by
the analytic shortest curvature-bounded path to the circle (:mod:`companion.planner.dubins`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from companion.planner._io import error_plan, plan_json_line
from companion.planner._types import (
    Direction,
    MovingTarget,
    OuterPoint,
    Plan,
    PlanSamples,
    Scenario,
    StartState,
    Status,
    TargetCircle,
)
from companion.planner._validate import scenario_from_dict, validate_scenario
from companion.planner.check import CheckOptions, check_samples

if TYPE_CHECKING:
    from companion.planner._shooting import (
        DEFAULT_PLANNER_OPTIONS,
        PlannerOptions,
        path_length_m,
        plan_transfer,
        plan_transfer_in_flight,
    )

__all__ = [
    "DEFAULT_PLANNER_OPTIONS",
    "CheckOptions",
    "Direction",
    "MovingTarget",
    "OuterPoint",
    "Plan",
    "PlanSamples",
    "PlannerOptions",
    "Scenario",
    "StartState",
    "Status",
    "TargetCircle",
    "check_samples",
    "error_plan",
    "path_length_m",
    "plan_json_line",
    "plan_transfer",
    "plan_transfer_in_flight",
    "scenario_from_dict",
    "validate_scenario",
]


# The solver's names import scipy (~0.4 s); load them on first use so that code needing only the types (the
# service's core, the small CLIs) starts fast.
_SOLVER_NAMES = (
    "DEFAULT_PLANNER_OPTIONS",
    "PlannerOptions",
    "path_length_m",
    "plan_transfer",
    "plan_transfer_in_flight",
)


def __getattr__(name: str) -> object:
    if name in _SOLVER_NAMES:
        from companion.planner import _shooting

        return getattr(_shooting, name)
    raise AttributeError(f"module 'companion.planner' has no attribute {name!r}")
