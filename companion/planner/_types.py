"""Problem in, result out: the planner's value types.

Frame: local NED, horizontal plane; positions ``(north_m, east_m)`` relative to the local origin, velocities
``(v_north_mps, v_east_mps)``. Turn directions ``cw`` / ``ccw`` are as seen from above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from companion.dynamics import VehicleLimits

Direction = Literal["cw", "ccw"]
DirectionRequest = Literal["cw", "ccw", "either"]
CostKind = Literal["distance", "time", "speed"]
CostRequest = Literal["distance", "time", "speed", "switching"]
Status = Literal["optimal", "feasible", "infeasible", "error"]

COST_REQUESTS: tuple[str, ...] = ("distance", "time", "speed", "switching")
DIRECTION_REQUESTS: tuple[str, ...] = ("cw", "ccw", "either")


@dataclass(frozen=True, slots=True, kw_only=True)
class StartState:
    """The vehicle's state when the plan takes effect (local NED, horizontal)."""

    north_m: float
    east_m: float
    v_north_mps: float
    v_east_mps: float

    @property
    def position_ne(self) -> NDArray[np.float64]:
        return np.array([self.north_m, self.east_m])

    @property
    def velocity_ne(self) -> NDArray[np.float64]:
        return np.array([self.v_north_mps, self.v_east_mps])

    @property
    def speed_mps(self) -> float:
        return math.hypot(self.v_north_mps, self.v_east_mps)

    @property
    def heading_rad(self) -> float:
        """Direction of the velocity, rad from north towards east (NED)."""
        return math.atan2(self.v_east_mps, self.v_north_mps)


@dataclass(frozen=True, slots=True, kw_only=True)
class TargetCircle:
    """The circle to join: centre (local NED), radius, and direction of travel seen from above."""

    north_m: float
    east_m: float
    radius_m: float
    direction: DirectionRequest = "either"

    @property
    def centre_ne(self) -> NDArray[np.float64]:
        return np.array([self.north_m, self.east_m])


@dataclass(frozen=True, slots=True, kw_only=True)
class MovingTarget:
    """The tracked target (thesis Chapter 5), used by the ``switching`` cost."""

    north_m: float
    east_m: float
    v_north_mps: float = 0.0
    v_east_mps: float = 0.0


@dataclass(frozen=True, slots=True, kw_only=True)
class Scenario:
    """One transfer problem."""

    start: StartState
    circle: TargetCircle
    limits: VehicleLimits
    cost: CostRequest = "distance"
    target: MovingTarget | None = None
    id: str = ""


@dataclass(frozen=True, slots=True, kw_only=True)
class PlanSamples:
    """The planned trajectory: N+1 state samples at ``t_s`` (from 0).

    Control ``k`` (``a_*[k]``, NED) is held over ``[t_k, t_k+1)``; the last entry of ``a_*`` is the
    acceleration that keeps the vehicle on the circle at its arrival speed.
    """

    t_s: NDArray[np.float64]
    north_m: NDArray[np.float64]
    east_m: NDArray[np.float64]
    v_north_mps: NDArray[np.float64]
    v_east_mps: NDArray[np.float64]
    a_north_mps2: NDArray[np.float64]
    a_east_mps2: NDArray[np.float64]

    @classmethod
    def from_arrays(
        cls,
        t_s: NDArray[np.float64],
        pos_ne: NDArray[np.float64],
        vel_ne: NDArray[np.float64],
        acc_ne: NDArray[np.float64],
    ) -> PlanSamples:
        """From (N+1,) times and (N+1, 2) NED positions, velocities and accelerations."""
        return cls(
            t_s=np.asarray(t_s, dtype=float).copy(),
            north_m=pos_ne[:, 0].copy(),
            east_m=pos_ne[:, 1].copy(),
            v_north_mps=vel_ne[:, 0].copy(),
            v_east_mps=vel_ne[:, 1].copy(),
            a_north_mps2=acc_ne[:, 0].copy(),
            a_east_mps2=acc_ne[:, 1].copy(),
        )

    @property
    def n_steps(self) -> int:
        return len(self.t_s) - 1

    @property
    def position_ne(self) -> NDArray[np.float64]:
        return np.stack([self.north_m, self.east_m], axis=-1)

    @property
    def velocity_ne(self) -> NDArray[np.float64]:
        return np.stack([self.v_north_mps, self.v_east_mps], axis=-1)

    @property
    def accel_ne(self) -> NDArray[np.float64]:
        return np.stack([self.a_north_mps2, self.a_east_mps2], axis=-1)

    def to_dict(self) -> dict[str, list[float]]:
        return {
            name: [float(x) for x in getattr(self, name)]
            for name in ("t_s", "north_m", "east_m", "v_north_mps", "v_east_mps", "a_north_mps2", "a_east_mps2")
        }


@dataclass(frozen=True, slots=True)
class OuterPoint:
    """One evaluation of the outer search: final time, inner cost, and whether the inner solve was feasible."""

    t_f_s: float
    cost: float
    feasible: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class Plan:
    """A planner's answer. ``status`` is never ``optimal``/``feasible`` without ``samples``."""

    id: str
    status: Status
    cost_kind: CostKind | None
    cost: float | None = None
    length_m: float | None = None
    duration_s: float | None = None
    lower_bound_m: float | None = None
    #: no feasible transfer is quicker than this, s (the length bound at the fastest speed profile)
    lower_bound_s: float | None = None
    #: ``length_m / lower_bound_m - 1``; for a ``time`` plan ``duration_s / lower_bound_s - 1``
    gap: float | None = None
    arrival_direction: Direction | None = None
    solve_time_ms: float = 0.0
    message: str = ""
    samples: PlanSamples | None = None
    planner: str = "shooting"
    outer_search: tuple[OuterPoint, ...] = field(default=())

    @property
    def ok(self) -> bool:
        return self.status in ("optimal", "feasible") and self.samples is not None

    def to_json_dict(self) -> dict[str, Any]:
        def num(x: float | None) -> float | None:
            return None if x is None or not math.isfinite(x) else float(x)

        return {
            "id": self.id,
            "status": self.status,
            "cost": num(self.cost),
            "cost_kind": self.cost_kind,
            "length_m": num(self.length_m),
            "duration_s": num(self.duration_s),
            "lower_bound_m": num(self.lower_bound_m),
            "lower_bound_s": num(self.lower_bound_s),
            "gap": num(self.gap),
            "arrival_direction": self.arrival_direction,
            "solve_time_ms": float(self.solve_time_ms),
            "message": self.message,
            "planner": self.planner,
            "samples": None if self.samples is None else self.samples.to_dict(),
        }
