"""Baseline planners of the thesis' Chapter 4, on the same :class:`Scenario` and returning the same :class:`Plan`.

* :func:`plan_dubins_thesis` (``planner="dubins-thesis"``): Section 4.3, round the initial circle to a tangent
  line, then straight (reproduces Table 4.1).
* :func:`plan_dubins` (``planner="dubins"``): the true shortest curvature-bounded path to the circle.
* :func:`plan_receding_horizon` (``planner="receding-horizon"``): Sections 2.6.6 / 4.4, three primitives per
  node; :func:`sweep_receding_horizon` runs it over a grid of horizon lengths and steps (Table 4.3).

All fly at constant ``v_min`` with curvature at most ``1 / limits.turn_radius_m``. Frames: local NED.
"""

from companion.baselines._dubins import plan_dubins
from companion.baselines._dubins_thesis import initial_circle_of, plan_dubins_thesis
from companion.baselines._receding_horizon import (
    RecedingHorizonRun,
    RecedingHorizonSweep,
    plan_receding_horizon,
    sweep_receding_horizon,
)

__all__ = [
    "RecedingHorizonRun",
    "RecedingHorizonSweep",
    "initial_circle_of",
    "plan_dubins",
    "plan_dubins_thesis",
    "plan_receding_horizon",
    "sweep_receding_horizon",
]
