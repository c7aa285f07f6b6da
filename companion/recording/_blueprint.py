"""The Rerun blueprint a recording opens with: a top-down map of the NED world, the metrics, the events.

``build_blueprint()`` is what the recorder stores in every ``.rrd`` (no scene bounds known yet: the viewer
frames the scene itself). ``companion review`` passes the scene's bounds so the map looks straight down with
north up on the screen.
"""

from __future__ import annotations

from typing import Any

__all__ = ["build_blueprint", "save_blueprint"]


def _map_view(bounds_ned_m: tuple[tuple[float, float], tuple[float, float]] | None, down_m: float) -> Any:
    import rerun.blueprint as rrb

    eye = None
    if bounds_ned_m is not None:
        (n_lo, n_hi), (e_lo, e_hi) = bounds_ned_m
        centre = ((n_lo + n_hi) / 2.0, (e_lo + e_hi) / 2.0)
        span = max(n_hi - n_lo, e_hi - e_lo, 50.0)
        # NED: up is -z. Look straight down from above the centre, north (+x) up on the screen.
        eye = rrb.EyeControls3D(
            position=(centre[0], centre[1], down_m - 1.6 * span),
            look_target=(centre[0], centre[1], down_m),
            eye_up=(1, 0, 0),
        )
    return rrb.Spatial3DView(
        name="map (local NED, top-down)",
        origin="world",
        contents=["world/**"],
        eye_controls=eye,
    )


def build_blueprint(
    bounds_ned_m: tuple[tuple[float, float], tuple[float, float]] | None = None, *, down_m: float = 0.0
) -> Any:
    """The layout: map on the left; limits-vs-values plots, other metrics and events on the right.

    ``bounds_ned_m`` is ``((north_min, north_max), (east_min, east_max))`` in metres, if known, and ``down_m``
    the height of the scene (NED down, m). The time panel follows the newest data, so a finished flight opens
    at its end with the whole path drawn.
    """
    import rerun as rr
    import rerun.blueprint as rrb

    whole_flight = rrb.TimeAxis(
        view_range=rr.TimeRange(start=rr.TimeRangeBoundary.infinite(), end=rr.TimeRangeBoundary.infinite())
    )

    def series(entity: str, name: str, *, legend: bool = True) -> Any:
        # the whole flight on the x axis; small plots without a legend (hover shows the series names)
        return rrb.TimeSeriesView(
            name=name, origin=entity, axis_x=whole_flight, plot_legend=rrb.PlotLegend(visible=legend)
        )

    return rrb.Blueprint(
        rrb.Horizontal(
            _map_view(bounds_ned_m, down_m),
            rrb.Vertical(
                rrb.Grid(
                    series("metrics/speed", "speed vs v_min/v_max (m/s)", legend=False),
                    series("metrics/curvature", "curvature vs ±1/r_min (1/m)", legend=False),
                    series("metrics/accel_body_x", "body x accel vs box (m/s²)", legend=False),
                    series("metrics/accel_body_y", "body y accel vs box (m/s²)", legend=False),
                ),
                rrb.Tabs(
                    series("metrics/target_circle_distance", "distance to target circle (m)"),
                    series("metrics/cross_track_error", "cross-track error: distance to the path (m)"),
                    series("metrics/along_track_lag", "along-track lag behind the timed setpoint (s)"),
                    series("metrics/along_track_lag_distance", "along-track lag (m)"),
                    series("metrics/tracking_error", "distance to the timed setpoint (m)"),
                    series("metrics/setpoint_interval", "setpoint interval (ms)"),
                    series("metrics/solve_time", "solve time (ms)"),
                    series("metrics/gap", "optimality gap"),
                ),
                rrb.TextLogView(name="events", origin="events"),
                row_shares=[3, 2, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="vehicle_time", play_state="following"),
        collapse_panels=False,
    )


def save_blueprint(path: str, *, app_id: str, bounds_ned_m: Any = None, down_m: float = 0.0) -> None:
    """Write the blueprint to ``path`` (``.rbl``) for ``app_id`` (the recording's application id)."""
    build_blueprint(bounds_ned_m, down_m=down_m).save(app_id, path)
