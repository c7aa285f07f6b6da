"""companion: optimal transfer-to-orbit guidance for PX4 and ArduPilot on a companion computer."""

from companion.dynamics import DEFAULT_THESIS_LIMITS, VehicleLimits
from companion.errors import CompanionError, ConfigError, InfeasibleError, PlanningError, ScenarioError

__all__ = [
    "DEFAULT_THESIS_LIMITS",
    "CompanionError",
    "ConfigError",
    "InfeasibleError",
    "PlanningError",
    "ScenarioError",
    "VehicleLimits",
]
__version__ = "0.1.0"
