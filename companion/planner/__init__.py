"""The transfer planner: scenario in, :class:`Plan` out (pure; no I/O).

``plan_transfer(scenario)`` solves the thesis' discrete shooting problem with the split optimiser (inner solve
over the controls at fixed final time, outer search over the final time), warm-started from and certified by
the analytic shortest curvature-bounded path to the circle (:mod:`companion.planner.dubins`).
"""

from companion.planner._types import (
    MovingTarget,
    OuterPoint,
    Plan,
    PlanSamples,
    Scenario,
    StartState,
    TargetCircle,
)

__all__ = [
    "MovingTarget",
    "OuterPoint",
    "Plan",
    "PlanSamples",
    "Scenario",
    "StartState",
    "TargetCircle",
    "plan_transfer",
]


def plan_transfer(scenario: Scenario, **kwargs: object) -> Plan:
    """Plan the transfer of ``scenario``. See :func:`companion.planner._shooting.plan_transfer`."""
    from companion.planner._shooting import plan_transfer as _plan

    return _plan(scenario, **kwargs)  # type: ignore[arg-type]
