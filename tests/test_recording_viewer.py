"""The viewer's blueprint and the map's drawing, read back from the files (``.rbl`` and ``.rrd``).

Expected values are worked by hand from the synthetic flight (``companion.recording._synthetic``: plans start
where the vehicle is on the straight north at 25 m/s and end at (2000, 0) m at t 80 s; the circles are
(0, -700) r 700 and (2000, 800) r 800) and the thesis' limits (v 20-30 m/s, box ±3 m/s², r_min 500 m).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion.dynamics import DEFAULT_THESIS_LIMITS
from companion.recording import FlightRecorder, read_recording
from companion.recording._blueprint import save_blueprint
from companion.recording._synthetic import fly_synthetic


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("viewer") / "flight.rrd"
    rec = FlightRecorder(path)
    fly_synthetic(rec)
    rec.close(timeout_s=20.0)
    return path


def _blueprint_entities(path: Path) -> dict[str, dict[str, Any]]:
    """The blueprint store of ``path``: entity path -> {component: value}, batches of one unwrapped."""
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    (store,) = reader.blueprints()
    out: dict[str, dict[str, Any]] = {}
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        row = out.setdefault(str(chunk.entity_path).lstrip("/"), {})
        for name in batch.schema.names:
            if ":" not in name:
                continue
            value = batch.column(name).to_pylist()[-1]
            row[name] = value[0] if isinstance(value, list) and len(value) == 1 else value
    return out


def _views(bp: dict[str, dict[str, Any]]) -> dict[str, tuple[str, dict[str, Any]]]:
    """display name -> (view id, its components)."""
    return {
        row["ViewBlueprint:display_name"]: (path, row)
        for path, row in bp.items()
        if "ViewBlueprint:display_name" in row
    }


def test_blueprint_views_have_units_legends_and_a_large_map(tmp_path: Path) -> None:
    rbl = tmp_path / "b.rbl"
    save_blueprint(
        str(rbl),
        app_id="companion",
        bounds_ned_m=((0.0, 1000.0), (0.0, 1000.0)),
        down_m=-100.0,
        limits=DEFAULT_THESIS_LIMITS.to_dict(),
        grid_m=200.0,
    )
    bp = _blueprint_entities(rbl)
    views = _views(bp)
    series = {name: v for name, v in views.items() if v[1]["ViewBlueprint:class_identifier"] == "TimeSeries"}
    # every plot names its unit, and shows a legend of its series
    for name, (view_id, _) in series.items():
        assert name.endswith(")") and "(" in name, name
        assert bp[f"{view_id}/PlotLegend"]["PlotLegend:visible"] is True, name
    origins = {row["ViewBlueprint:space_origin"]: name for name, (_, row) in views.items()}
    assert "(m/s)" in origins["metrics/speed"]
    assert "(1/m" in origins["metrics/curvature"]
    assert "(m/s²" in origins["metrics/accel_body_x"] and "(m/s²" in origins["metrics/accel_body_y"]
    assert "(m)" in origins["metrics/cross_track_error"] and "(ms)" in origins["metrics/solve_time"]

    # the limit plots open on their limits with a 25 % margin: speed 20..30 -> 17.5..32.5, box ±3 -> ±4.5,
    # curvature ±1/500 -> ±0.003
    def y_range(entity: str) -> list[float]:
        return bp[f"{views[origins[entity]][0]}/ScalarAxis"]["ScalarAxis:range"]

    assert y_range("metrics/speed") == pytest.approx([17.5, 32.5])
    assert y_range("metrics/accel_body_x") == pytest.approx([-4.5, 4.5])
    assert y_range("metrics/curvature") == pytest.approx([-0.003, 0.003])
    # the map: named with its grid, a 200 m grid on the plane beneath the flight (z = down > -100)
    (map_name,) = [n for n, (_, row) in views.items() if row["ViewBlueprint:class_identifier"] == "3D"]
    map_id = views[map_name][0]
    assert "grid 200 m" in map_name and "north up" in map_name
    grid = bp[f"{map_id}/LineGrid3D"]
    assert grid["LineGrid3D:visible"] is True and grid["LineGrid3D:spacing"] == pytest.approx(200.0)
    normal_and_d = grid["LineGrid3D:plane"]
    assert normal_and_d[:3] == pytest.approx([0.0, 0.0, 1.0]) and -100.0 < normal_and_d[3] <= -90.0
    # layout: the map is the root's first column and the larger one; the four limit plots share a 2 x 2 grid
    root = next(row for row in bp.values() if map_id in row.get("ContainerBlueprint:contents", []))
    assert root["ContainerBlueprint:contents"][0] == map_id
    shares = root["ContainerBlueprint:col_shares"]
    assert shares[0] > shares[1]
    grid_box = next(row for row in bp.values() if row.get("ContainerBlueprint:display_name") == "against the limits")
    assert grid_box["ContainerBlueprint:grid_columns"] == 2
    assert {c.split("/", 1)[1] for c in grid_box["ContainerBlueprint:contents"]} == {
        views[origins[e]][0].split("/", 1)[1]
        for e in ("metrics/speed", "metrics/curvature", "metrics/accel_body_x", "metrics/accel_body_y")
    }
    # the blueprint and selection panels start collapsed, so the views get the window
    assert bp["blueprint_panel"]["PanelBlueprint:state"] == bp["selection_panel"]["PanelBlueprint:state"]


def test_review_blueprint_takes_the_grid_from_the_scale_bar_and_the_ranges_from_the_limits(
    recorded: Path, tmp_path: Path
) -> None:
    rbl = tmp_path / "review.rbl"
    done = subprocess.run(
        [sys.executable, "-m", "companion", "review", str(recorded), "--dry-run", "--blueprint-out", str(rbl)],
        capture_output=True,
        text=True,
        timeout=120,
        env=os.environ.copy(),
    )
    assert done.returncode == 0, done.stderr
    bp = _blueprint_entities(rbl)
    views = _views(bp)
    # circles span north -700..2800, east -1400..1600: 3500 m; a fifth is 700 m, the round length below is 500
    (map_name,) = [n for n in views if n.startswith("map")]
    assert "grid 500 m" in map_name
    assert bp[f"{views[map_name][0]}/LineGrid3D"]["LineGrid3D:spacing"] == pytest.approx(500.0)
    speed_id = next(vid for _, (vid, row) in views.items() if row["ViewBlueprint:space_origin"] == "metrics/speed")
    assert bp[f"{speed_id}/ScalarAxis"]["ScalarAxis:range"] == pytest.approx([17.5, 32.5])
    # framed on everything drawn: the scale bar's south edge (north -700 - 3500/12 = -991.7, its west end east
    # -1400), the initial circle and the target circle (north up to 2800, east up to 1600), looking straight down
    eye = bp[f"{views[map_name][0]}/EyeControls3D"]
    assert eye["EyeControls3D:look_target"][:2] == pytest.approx([(-700.0 - 3500.0 / 12.0 + 2800.0) / 2.0, 100.0])
    assert eye["EyeControls3D:position"][:2] == pytest.approx(eye["EyeControls3D:look_target"][:2])
    assert eye["EyeControls3D:eye_up"] == pytest.approx([1.0, 0.0, 0.0])  # north up on the screen


def test_markers_scale_bar_and_layers_read_back_from_the_recording(recorded: Path) -> None:
    rec = read_recording(recorded)
    # start and arrival of the active plan (plan 2: from t 60 s, 25 m/s north from the origin -> (1500, 0);
    # arrival where the straight meets the circle, (2000, 0) at t 80 s), labelled
    start = rec["world/markers/start"].temporal()
    arrival = rec["world/markers/arrival"].temporal()
    assert start.array("Points3D:positions")[-1] == pytest.approx([1500.0, 0.0, -100.0])
    assert arrival.array("Points3D:positions")[-1] == pytest.approx([2000.0, 0.0, -100.0])
    assert "transfer start" in start.last("Points3D:labels") and "t 60.0 s" in start.last("Points3D:labels")
    assert "arrival" in arrival.last("Points3D:labels") and "t 80.0 s" in arrival.last("Points3D:labels")
    assert start.last("plan_index") == 2 and arrival.last("t_vehicle_s") == pytest.approx(80.0)
    # the scale bar: 500 m (see above), labelled so, running east
    scale = rec["world/scale"]
    assert scale.last("length_m") == pytest.approx(500.0)
    assert scale.last("LineStrips3D:labels") == "500 m"
    bar = np.asarray(scale.last("LineStrips3D:strips"), dtype=float)
    assert bar[2, 1] - bar[1, 1] == pytest.approx(500.0) and bar[2, 0] == pytest.approx(bar[1, 0])
    # drawing order seen from above: the flown path on top, the active plan, then the circles (NED down grows)
    path_down = np.asarray(rec["world/vehicle/path"].last("LineStrips3D:strips"), dtype=float)[:, 2].max()
    active_down = np.asarray(rec["world/plans/active"].last("LineStrips3D:strips"), dtype=float)[:, 2].min()
    circle_down = np.asarray(rec["world/circles/target"].last("LineStrips3D:strips"), dtype=float)[:, 2].min()
    assert path_down < active_down < circle_down
    # and wider beneath: the plan's line is wider than the flown path's (radii in UI points are negative)
    assert abs(rec["world/plans/active"].last("LineStrips3D:radii")) > abs(
        rec["world/vehicle/path"].last("LineStrips3D:radii")
    )
    # the plan's numbers stay at its altitude: the samples are untouched
    plan = rec["world/plans/2"]
    assert plan.last("samples_north_m")[0] == pytest.approx(1500.0)


def test_one_colour_per_quantity_in_every_plot(recorded: Path) -> None:
    rec = read_recording(recorded)

    def colours(entity: str) -> dict[str, int]:
        names = rec[entity].last("SeriesLines:names")
        cols = rec[entity].last("SeriesLines:colors")
        names, cols = (x if isinstance(x, list) else [x] for x in (names, cols))  # a batch of one comes unwrapped
        return {n.split(" ")[0]: c for n, c in zip(names, cols, strict=True)}

    speed, ax, ay, curv = (
        colours(e) for e in ("metrics/speed", "metrics/accel_body_x", "metrics/accel_body_y", "metrics/curvature")
    )
    # the speed plot lists vehicle first, the others setpoint first: the colour follows the name, not the place
    for other in (ax, ay, curv):
        assert other["vehicle"] == speed["vehicle"] and other["setpoint"] == speed["setpoint"]
    assert speed["vehicle"] != speed["setpoint"]
    assert speed["v_min"] == speed["v_max"] == ax["box"] == curv["+1/r_min"]
    assert colours("metrics/cross_track_error")["vehicle"] == speed["vehicle"]
    # every legend name carries a unit or names a limit
    assert rec["metrics/speed"].last("SeriesLines:names")[:2] == ["vehicle (m/s)", "setpoint (m/s)"]
