"""The Rerun blueprint a recording opens with: a large top-down map of the NED world, the plots, the events.

``build_blueprint()`` is what the recorder stores in every ``.rrd`` (no scene bounds or limits known yet: the
viewer frames the scene and scales the plots itself). ``companion review`` passes the scene's bounds, the
vehicle's limits and the map's scale, so the map looks straight down with north up on the screen, its grid has
the spacing of the scale bar the recorder drew, and the limit plots open on the range of their limits (a
take-off spike does not squash them; zoom out to see it).

Layout (Rerun 0.41's blueprint API): the map takes the left 55 %; on the right a 2 x 2 grid of the plots
against the vehicle's limits (each named with its unit, with a legend of its series), the tracking and planner
metrics in tabs, and the event log. The blueprint and selection panels start collapsed, so the views get the
whole window; the time panel is collapsed to its playback bar.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = [
    "LIMIT_VIEWS",
    "MAP_GRID_BENEATH_M",
    "METRIC_VIEWS",
    "build_blueprint",
    "map_view_name",
    "save_blueprint",
]

#: The limit plots (the 2 x 2 grid): entity -> view name, with the unit.
LIMIT_VIEWS: dict[str, str] = {
    "metrics/speed": "speed vs v_min, v_max (m/s)",
    "metrics/curvature": "curvature vs ±1/r_min (1/m, right +)",
    "metrics/accel_body_x": "body x accel vs box (m/s²)",
    "metrics/accel_body_y": "body y accel vs box (m/s², right +)",
}
#: The other metrics (tabs): entity -> view name, with the unit.
METRIC_VIEWS: dict[str, str] = {
    "metrics/cross_track_error": "cross-track error (m)",
    "metrics/target_circle_distance": "distance to target circle (m)",
    "metrics/along_track_lag": "along-track lag (s)",
    "metrics/along_track_lag_distance": "along-track lag (m)",
    "metrics/tracking_error": "distance to timed setpoint (m)",
    "metrics/setpoint_interval": "setpoint interval (ms)",
    "metrics/solve_time": "solve time per plan (ms)",
    "metrics/gap": "optimality gap (fraction of the bound)",
}
#: The map's grid lies this far beneath the flight's altitude (NED down, m), under everything drawn.
MAP_GRID_BENEATH_M = 8.0
#: The grid's spacing when the map's scale is not known (the recorder's own blueprint), m.
DEFAULT_GRID_M = 100.0


def map_view_name(grid_m: float) -> str:
    """The map view's name: frame, orientation and the grid's spacing (the map's metre scale)."""
    return f"map: local NED, top-down, north up (grid {grid_m:g} m)"


def _map_view(
    bounds_ned_m: tuple[tuple[float, float], tuple[float, float]] | None, down_m: float, grid_m: float
) -> Any:
    import rerun as rr
    import rerun.blueprint as rrb

    eye = None
    if bounds_ned_m is not None:
        (n_lo, n_hi), (e_lo, e_hi) = bounds_ned_m
        centre = ((n_lo + n_hi) / 2.0, (e_lo + e_hi) / 2.0)
        span = max(n_hi - n_lo, e_hi - e_lo, 50.0)
        # NED: up is -z. Look straight down from above the centre, north (+x) up on the screen.
        eye = rrb.EyeControls3D(
            position=(centre[0], centre[1], down_m - 1.5 * span),
            look_target=(centre[0], centre[1], down_m),
            eye_up=(1, 0, 0),
        )
    # the grid: a horizontal plane (z = down) just beneath the flight, one line every grid_m metres
    grid = rrb.LineGrid3D(
        visible=True,
        spacing=grid_m,
        plane=rr.components.Plane3D(normal=(0.0, 0.0, 1.0), distance=down_m + MAP_GRID_BENEATH_M),
        stroke_width=1.0,
        color=(128, 128, 128, 90),
    )
    return rrb.Spatial3DView(
        name=map_view_name(grid_m),
        origin="world",
        contents=["world/**"],
        eye_controls=eye,
        line_grid=grid,
        background=rrb.Background(kind="SolidColor", color=(24, 26, 30)),
    )


def _y_axis(limits: Mapping[str, Any] | None, entity: str) -> Any:
    """The plot's initial y range from the vehicle's limits, a margin either side (None: autoscale)."""
    import rerun.blueprint as rrb

    if not limits:
        return None
    lo_hi: tuple[float, float] | None = None
    if entity == "metrics/speed" and "v_max_mps" in limits:
        lo_hi = (float(limits.get("v_min_mps", 0.0)), float(limits["v_max_mps"]))
    elif entity in ("metrics/accel_body_x", "metrics/accel_body_y"):
        box = limits.get(f"accel_body_{entity[-1]}_mps2")
        if box is not None and len(box) == 2:
            lo_hi = (float(box[0]), float(box[1]))
    elif entity == "metrics/curvature" and float(limits.get("r_min_m", 0.0)) > 0.0:
        k = 1.0 / float(limits["r_min_m"])
        lo_hi = (-k, k)
    if lo_hi is None or not lo_hi[1] > lo_hi[0]:
        return None
    margin = 0.25 * (lo_hi[1] - lo_hi[0])
    return rrb.ScalarAxis(range=(lo_hi[0] - margin, lo_hi[1] + margin))


def build_blueprint(
    bounds_ned_m: tuple[tuple[float, float], tuple[float, float]] | None = None,
    *,
    down_m: float = 0.0,
    limits: Mapping[str, Any] | None = None,
    grid_m: float | None = None,
) -> Any:
    """The layout: a large map on the left; the limit plots in a 2 x 2 grid, other metrics and events on the right.

    Parameters
    ----------
    bounds_ned_m
        ``((north_min, north_max), (east_min, east_max))`` in metres, if known: the map then looks straight
        down on them, north up.
    down_m
        The height of the scene (NED down, m): where the camera looks and the grid lies (just beneath it).
    limits
        The vehicle's limits as the recording stores them (``VehicleLimits.to_dict()``: ``v_min_mps``,
        ``v_max_mps``, ``r_min_m``, ``accel_body_x_mps2`` and ``accel_body_y_mps2`` as ``[lo, hi]``), if known: each limit
        plot opens on its limits' range with a 25 % margin.
    grid_m
        The map grid's spacing, m (the scale bar's length in the recording); ``DEFAULT_GRID_M`` if not given.

    The time panel follows the newest data, so a finished flight opens at its end with the whole path drawn.
    """
    import rerun as rr
    import rerun.blueprint as rrb

    whole_flight = rrb.TimeAxis(
        view_range=rr.TimeRange(start=rr.TimeRangeBoundary.infinite(), end=rr.TimeRangeBoundary.infinite())
    )

    def series(entity: str, name: str, *, with_limits: bool) -> Any:
        # the whole flight on the x axis; the legend in the top-left corner, where a plot that starts with
        # the take-off is mostly empty
        return rrb.TimeSeriesView(
            name=name,
            origin=entity,
            axis_x=whole_flight,
            axis_y=_y_axis(limits, entity) if with_limits else None,
            plot_legend=rrb.PlotLegend(corner="LeftTop", visible=True),
        )

    return rrb.Blueprint(
        rrb.Horizontal(
            _map_view(bounds_ned_m, down_m, grid_m if grid_m else DEFAULT_GRID_M),
            rrb.Vertical(
                rrb.Grid(
                    *(series(e, n, with_limits=True) for e, n in LIMIT_VIEWS.items()),
                    grid_columns=2,
                    name="against the limits",
                ),
                rrb.Tabs(
                    *(series(e, n, with_limits=False) for e, n in METRIC_VIEWS.items()),
                    name="tracking and planner",
                ),
                rrb.TextLogView(name="events", origin="events"),
                row_shares=[5, 3, 2],
            ),
            column_shares=[11, 9],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline="vehicle_time", play_state="following", state="collapsed"),
    )


def save_blueprint(
    path: str,
    *,
    app_id: str,
    bounds_ned_m: Any = None,
    down_m: float = 0.0,
    limits: Mapping[str, Any] | None = None,
    grid_m: float | None = None,
) -> None:
    """Write the blueprint to ``path`` (``.rbl``) for ``app_id`` (the recording's application id)."""
    build_blueprint(bounds_ned_m, down_m=down_m, limits=limits, grid_m=grid_m).save(app_id, path)
