"""Helpers shared by the planner tests."""

from __future__ import annotations

import math

from hypothesis import strategies as st

from companion.dynamics import VehicleLimits
from companion.planner import Scenario, StartState, TargetCircle


@st.composite
def scenarios(draw: st.DrawFn, cost: str = "distance") -> Scenario:
    """Random vehicles, starts and circles, including starts inside the circle and headings away from it."""
    v_min = draw(st.floats(10.0, 25.0))
    v_max = v_min * draw(st.floats(1.2, 2.0))
    ax = (-draw(st.floats(1.5, 5.0)), draw(st.floats(1.5, 5.0)))
    ay = (-draw(st.floats(1.5, 5.0)), draw(st.floats(1.5, 5.0)))
    r_min = draw(st.floats(100.0, 600.0))
    limits = VehicleLimits(v_min_mps=v_min, v_max_mps=v_max, accel_body_x_mps2=ax, accel_body_y_mps2=ay, r_min_m=r_min)
    turn = limits.turn_radius_m  # radius >= it: holdable in both directions
    radius = turn * draw(st.floats(1.0, 2.0))
    dist = turn * draw(st.floats(0.0, 3.5))
    bearing = draw(st.floats(-math.pi, math.pi))
    speed = draw(st.floats(v_min, v_max))
    heading = draw(st.floats(-math.pi, math.pi))
    direction = draw(st.sampled_from(["cw", "ccw", "either"]))
    return Scenario(
        start=StartState(
            north_m=0.0, east_m=0.0, v_north_mps=speed * math.cos(heading), v_east_mps=speed * math.sin(heading)
        ),
        circle=TargetCircle(
            north_m=dist * math.cos(bearing), east_m=dist * math.sin(bearing), radius_m=radius, direction=direction
        ),
        limits=limits,
        cost=cost,  # type: ignore[arg-type]
        id="hypothesis",
    )


def scenario_dict(**overrides: object) -> dict[str, object]:
    """The thesis-like scenario as the CLI's JSON, with dotted-key overrides like ``limits.v_min_mps=-1``."""
    d: dict[str, object] = {
        "id": "t",
        "cost": "distance",
        "start": {"north_m": -250.0, "east_m": 433.0127, "v_north_mps": 17.3205, "v_east_mps": 10.0},
        "circle": {"north_m": 0.0, "east_m": 1500.0, "radius_m": 500.0, "direction": "either"},
        "limits": {
            "v_min_mps": 20.0,
            "v_max_mps": 30.0,
            "accel_body_x_mps2": [-3.0, 3.0],
            "accel_body_y_mps2": [-3.0, 3.0],
            "r_min_m": 500.0,
        },
    }
    for key, value in overrides.items():
        parts = key.split(".")
        node = d
        for p in parts[:-1]:
            node = node[p]  # type: ignore[assignment,index]
        node[parts[-1]] = value  # type: ignore[index]
    return d
