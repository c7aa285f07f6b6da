"""Ready-made scenarios: the thesis' eleven exit angles, and seeded random ones (pure).

The thesis' scenario (Chapters 3-4) is shipped as ``companion/data/thesis_scenario.json`` with its published
tables. The thesis' planar frame has x east and y north, counter-clockwise from +x towards +y; here everything
is local NED: ``north = y``, ``east = x``.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

from companion.dynamics import VehicleLimits
from companion.planner._types import CostRequest, MovingTarget, Scenario, StartState, TargetCircle

__all__ = ["THESIS_EXIT_ANGLES_DEG", "random_scenarios", "thesis_reference", "thesis_scenario", "thesis_scenarios"]


@lru_cache(maxsize=1)
def thesis_reference() -> dict[str, Any]:
    """The thesis' scenario, parameters and published tables (see the file's ``about`` fields)."""
    text = resources.files("companion").joinpath("data/thesis_scenario.json").read_text(encoding="utf-8")
    data: dict[str, Any] = json.loads(text)
    return data


THESIS_EXIT_ANGLES_DEG: tuple[int, ...] = (-90, -75, -60, -45, -30, -15, 0, 15, 30, 45, 60)


def thesis_limits() -> VehicleLimits:
    v = thesis_reference()["vehicle_limits"]
    return VehicleLimits(
        v_min_mps=v["v_min_mps"],
        v_max_mps=v["v_max_mps"],
        accel_body_x_mps2=tuple(v["accel_body_x_mps2"]),
        accel_body_y_mps2=tuple(v["accel_body_y_mps2"]),
        r_min_m=v["r_min_m"],
    )


def thesis_start(exit_angle_deg: float) -> StartState:
    """On the initial circle (centre 0, radius 500 m, ccw) at the exit angle, flying at v_min."""
    ref = thesis_reference()
    r = ref["initial_circle"]["radius_m"]
    v = ref["vehicle_limits"]["v_min_mps"]
    th = math.radians(exit_angle_deg)
    x, y = r * math.cos(th), r * math.sin(th)  # thesis frame
    vx, vy = -v * math.sin(th), v * math.cos(th)
    return StartState(north_m=y, east_m=x, v_north_mps=vy, v_east_mps=vx)


def thesis_scenario(exit_angle_deg: float, cost: CostRequest = "distance") -> Scenario:
    ref = thesis_reference()
    tc = ref["target_circle"]
    circle = TargetCircle(
        north_m=tc["centre_m"][1], east_m=tc["centre_m"][0], radius_m=tc["radius_m"], direction="either"
    )
    target = MovingTarget(north_m=circle.north_m, east_m=circle.east_m) if cost == "switching" else None
    return Scenario(
        start=thesis_start(exit_angle_deg),
        circle=circle,
        limits=thesis_limits(),
        cost=cost,
        target=target,
        id=f"thesis{exit_angle_deg:+g}",
    )


def thesis_scenarios(cost: CostRequest = "distance") -> list[Scenario]:
    return [thesis_scenario(a, cost) for a in THESIS_EXIT_ANGLES_DEG]


def random_scenarios(n: int, seed: int = 0, cost: CostRequest = "distance") -> list[Scenario]:
    """``n`` seeded random scenarios: random vehicles, start states and circles of every direction.

    Limits: v_min 12-25 m/s, v_max 1.3-2x v_min, body box +-(2-5) m/s^2 (asymmetric), r_min 150-700 m.
    Circle radius 1-2.5x the turn radius, centre 0.5-6 turn radii away in any direction; start speed uniform in
    the limits, heading uniform.
    """
    rng = np.random.default_rng(seed)
    out: list[Scenario] = []
    for i in range(n):
        v_min = float(rng.uniform(12.0, 25.0))
        v_max = float(v_min * rng.uniform(1.3, 2.0))
        ax = (-float(rng.uniform(2.0, 5.0)), float(rng.uniform(2.0, 5.0)))
        ay = (-float(rng.uniform(2.0, 5.0)), float(rng.uniform(2.0, 5.0)))
        r_min = float(rng.uniform(150.0, 700.0))
        limits = VehicleLimits(
            v_min_mps=v_min, v_max_mps=v_max, accel_body_x_mps2=ax, accel_body_y_mps2=ay, r_min_m=r_min
        )
        turn = limits.turn_radius_m
        radius = float(turn * rng.uniform(1.0, 2.5))
        dist = float(turn * rng.uniform(0.5, 6.0))
        bearing = float(rng.uniform(-math.pi, math.pi))
        speed = float(rng.uniform(v_min, v_max))
        heading = float(rng.uniform(-math.pi, math.pi))
        direction = str(rng.choice(["cw", "ccw", "either"]))
        target = None
        if cost == "switching":
            target = MovingTarget(
                north_m=dist * math.cos(bearing),
                east_m=dist * math.sin(bearing),
                v_north_mps=float(rng.uniform(-10, 10)),
                v_east_mps=float(rng.uniform(-10, 10)),
            )
        out.append(
            Scenario(
                start=StartState(
                    north_m=0.0, east_m=0.0, v_north_mps=speed * math.cos(heading), v_east_mps=speed * math.sin(heading)
                ),
                circle=TargetCircle(
                    north_m=dist * math.cos(bearing),
                    east_m=dist * math.sin(bearing),
                    radius_m=radius,
                    direction=direction,  # type: ignore[arg-type]
                ),
                limits=limits,
                cost=cost,
                target=target,
                id=f"random-{seed}-{i}",
            )
        )
    return out
