"""The report's and the comparison's figures: legends off the data, limits not squashed, labels inside.

Geometry is checked on the drawn figure (matplotlib's Agg canvas, window extents in pixels). Expected numbers
are worked by hand: the synthetic flight's plans (``companion.recording._synthetic``: gap 0.001 = 0.1 %, solve
times 100/140/180 ms), the thesis' limits (box ±3 m/s²) and a take-off worked out below.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Annotation, Text

from companion.dynamics import DEFAULT_THESIS_LIMITS
from companion.recording import FlightRecorder, read_recording
from companion.recording._figures import (
    limits_figure,
    map_figure,
    planner_figure,
    transfer_window_s,
    value_range,
)
from companion.recording._summary import arrays_from_recording
from companion.recording._synthetic import _plan, fly_synthetic


def _drawn(fig: Any) -> Any:
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def _overlaps(a: Any, b: Any) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def _inside(inner: Any, outer: Any, tol_px: float = 0.5) -> bool:
    return (
        inner.x0 >= outer.x0 - tol_px
        and inner.x1 <= outer.x1 + tol_px
        and inner.y0 >= outer.y0 - tol_px
        and inner.y1 <= outer.y1 + tol_px
    )


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Any]:
    path = tmp_path_factory.mktemp("figs") / "flight.rrd"
    rec = FlightRecorder(path)
    fly_synthetic(rec)
    rec.close(timeout_s=20.0)
    r = read_recording(path)
    return r, arrays_from_recording(r)


@pytest.fixture(scope="module")
def take_off(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Any]:
    """From rest to 25 m/s north within 0.1 s (250 m/s² over the recorder's 0.2 s window, at most), then
    cruise; one plan from t 10 s (the synthetic plan: the straight to (2000, 0), 70 s)."""
    path = tmp_path_factory.mktemp("figs") / "takeoff.rrd"
    rec = FlightRecorder(path)
    rec.log_limits(DEFAULT_THESIS_LIMITS)
    for k in range(301):
        t = 0.1 * k
        v = 0.0 if k == 0 else 25.0
        rec.log_vehicle(
            t_vehicle_s=t,
            position_ned_m=(max(0.0, 25.0 * (t - 0.1)), 0.0, -100.0),
            velocity_ned_mps=(v, 0.0, 0.0),
            mode="OFFBOARD",
            armed=True,
        )
        if k == 100:
            rec.log_plan(
                t_vehicle_s=t, plan=_plan(0, 10.0, 50.0), plan_index=0, t_start_vehicle_s=10.0, reason="request",
                altitude_m=100.0,
            )  # fmt: skip
    rec.close(timeout_s=20.0)
    r = read_recording(path)
    return r, arrays_from_recording(r)


def test_value_range_clips_only_the_spikes_before_the_transfer() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    # a take-off spike of 100 before the transfer (t < 2) is clipped; 5 before it (within one limit span, 6,
    # of the ±3 box) is kept, and so is a spike of 50 during it
    lo, hi = value_range(t, np.array([100.0, 5.0, 0.0, 50.0]), [-3.0, 3.0], 2.0)
    assert (lo, hi) == pytest.approx((-3.0 - 0.08 * 53.0, 50.0 + 0.08 * 53.0))
    lo, hi = value_range(t, np.array([100.0, 5.0, 0.0, 1.0]), [-3.0, 3.0], 2.0)
    assert (lo, hi) == pytest.approx((-3.0 - 0.08 * 8.0, 5.0 + 0.08 * 8.0))
    # no transfer known: nothing is clipped
    assert value_range(t, np.array([100.0, 5.0, 0.0, 1.0]), [-3.0, 3.0], None)[1] > 100.0


def test_limit_axes_are_not_squashed_by_the_take_off(take_off: tuple[Any, Any]) -> None:
    rec, arrays = take_off
    assert transfer_window_s(arrays.plans) == pytest.approx((10.0, 80.0))
    fig = limits_figure(rec, arrays)
    _drawn(fig)
    speed_ax, ax_x = fig.axes[0], fig.axes[1]
    ys = next(line for line in ax_x.lines if line.get_label() == "vehicle").get_ydata()
    assert np.nanmax(ys) > 100.0  # the take-off's acceleration is in the data...
    lo, hi = ax_x.get_ylim()
    assert -4.0 < lo < -3.0 and 3.0 < hi < 4.0  # ...but the axis shows the ±3 m/s² box, padded 8 %
    assert "clipped before the transfer" in ax_x.get_title(loc="right") and "at t 0." in ax_x.get_title(loc="right")
    # the speed axis: from rest (0 m/s at t 0) is farther than one limit span (10) below v_min: clipped too
    assert speed_ax.get_ylim()[0] > 10.0
    # the transfer is marked: its start and arrival as vertical lines
    xs = {round(float(line.get_xdata()[0]), 6) for line in ax_x.lines if len(set(line.get_xdata())) == 1}
    assert {10.0, 80.0} <= xs


@pytest.mark.parametrize("which", ["map", "limits", "planner"])
def test_legends_are_off_the_data(synthetic: tuple[Any, Any], which: str) -> None:
    rec, arrays = synthetic
    fig = {"map": map_figure, "limits": limits_figure, "planner": planner_figure}[which](rec, arrays)
    renderer = _drawn(fig)
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    if which != "planner":
        assert legends, "a legend is drawn"
    fig_box = fig.bbox
    for legend in legends:
        box = legend.get_window_extent(renderer)
        assert _inside(box, fig_box), "the legend is inside the figure"
        for ax in fig.axes:
            assert not _overlaps(box, ax.get_window_extent(renderer)), "the legend covers a plot"


def test_map_marks_take_off_transfer_start_and_arrival(synthetic: tuple[Any, Any]) -> None:
    rec, arrays = synthetic
    fig = map_figure(rec, arrays)
    ax = fig.axes[0]
    by_label = {line.get_label().split(" (")[0]: line for line in ax.lines}
    # the active plan (2) starts at (north 1500, east 0) and arrives at (2000, 0): plot x = east, y = north
    assert (by_label["transfer start"].get_xdata()[0], by_label["transfer start"].get_ydata()[0]) == pytest.approx(
        (0.0, 1500.0)
    )
    assert (by_label["arrival"].get_xdata()[0], by_label["arrival"].get_ydata()[0]) == pytest.approx((0.0, 2000.0))
    assert "t 60.0 s" in by_label["transfer start"].get_label() and "t 80.0 s" in by_label["arrival"].get_label()
    # the plan wide beneath the flown path
    plan = next(line for line in ax.lines if "active" in line.get_label())
    flown = by_label["flown"]
    assert plan.get_linewidth() > flown.get_linewidth() and plan.get_zorder() < flown.get_zorder()


def test_planner_figure_gives_the_gap_in_percent(synthetic: tuple[Any, Any]) -> None:
    rec, arrays = synthetic
    fig = planner_figure(rec, arrays)
    ax_solve, ax_gap = fig.axes
    assert "(%)" in ax_gap.get_ylabel() and "(ms)" in ax_solve.get_ylabel()
    assert [t.get_text() for t in ax_gap.texts] == ["0.100 %"] * 3  # gap 0.001 of each synthetic plan
    assert [t.get_text() for t in ax_solve.texts] == ["100 ms", "140 ms", "180 ms"]
    assert [p.get_height() for p in ax_gap.patches] == pytest.approx([0.1, 0.1, 0.1])


def test_one_plan_is_a_card_of_numbers_not_a_one_bar_chart(take_off: tuple[Any, Any]) -> None:
    rec, arrays = take_off
    fig = planner_figure(rec, arrays)
    (ax,) = fig.axes
    assert not ax.patches and not ax.axison
    text = "\n".join(t.get_text() for t in ax.texts)
    # the synthetic plan from t 10 s: 2000 - 25 * 10 = 1750 m, bound 0.999 of it, gap 0.1 %, 50 ms, 70 s
    assert "solve time  50 ms" in text
    assert "length  1750.0 m" in text and "lower bound 1748.2 m" in text and "gap 0.100 %" in text
    assert "duration  70.0 s" in text


# -- companion compare's figures -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def thesis_45() -> tuple[Any, Any]:
    from companion.baselines import plan_dubins
    from companion.baselines._compare import thesis_cases

    (case,) = thesis_cases((-45,))
    return case, plan_dubins(case.scenario)


def _texts(fig: Any) -> list[Text]:
    return [t for ax in fig.axes for t in ax.texts if t.get_text().strip()] + [
        t for t in fig.texts if t.get_text().strip()
    ]


def test_histories_limit_labels_lie_inside_their_axes(thesis_45: tuple[Any, Any]) -> None:
    from companion.baselines._figures import histories_figure

    case, dubins = thesis_45
    fig = histories_figure(case, {"dubins": dubins})
    renderer = _drawn(fig)
    labels = {t.get_text() for t in _texts(fig)}
    assert {"v_min", "v_max"} <= labels
    for ax in fig.axes:
        for t in ax.texts:
            assert isinstance(t, Annotation)
            box = t.get_window_extent(renderer)
            assert _inside(box, ax.get_window_extent(renderer)), f"{t.get_text()!r} is clipped by its axes"
        legend = ax.get_legend()
        if legend is not None:
            box = legend.get_window_extent(renderer)
            assert _inside(box, fig.bbox)
            assert not any(_overlaps(box, other.get_window_extent(renderer)) for other in fig.axes)


def test_outer_search_star_is_explained(thesis_45: tuple[Any, Any]) -> None:
    from companion.baselines._figures import outer_search_figure
    from companion.planner import OuterPoint

    case, dubins = thesis_45
    # a shooting plan's record, as the -45 degree case gives it: two feasible inner solves, the quicker returned
    shooting = dataclasses.replace(
        dubins,
        cost_kind="distance",
        cost=868.67,
        duration_s=33.74,
        outer_search=(OuterPoint(t_f_s=33.74, cost=868.67, feasible=True), OuterPoint(34.78, 868.46, True)),
    )
    fig = outer_search_figure(case, shooting, 868.52)
    renderer = _drawn(fig)
    (legend,) = fig.legends
    entries = [t.get_text() for t in legend.get_texts()]
    assert any(e.startswith("returned plan: t_f 33.7 s, J* 868.67") for e in entries)
    (caption,) = [t for t in fig.texts if "★" in t.get_text()]
    assert "returned" in caption.get_text() and "lowest dot" in caption.get_text()
    ax_box = fig.axes[0].get_window_extent(renderer)
    for box in (caption.get_window_extent(renderer), legend.get_window_extent(renderer)):
        assert _inside(box, fig.bbox) and not _overlaps(box, ax_box)


def test_rh_contour_markers_on_the_sweep_edge_stay_inside(thesis_45: tuple[Any, Any], tmp_path: Path) -> None:
    from companion.baselines._figures import rh_contour_figure
    from companion.baselines._receding_horizon import run_receding_horizon

    case, _ = thesis_45
    runs = [run_receding_horizon(case.scenario, horizon_s=t, step_s=dt) for t, dt in ((8.0, 2.0), (14.0, 3.5))]
    fig = rh_contour_figure(case, runs, (14.0, 3.5))
    _drawn(fig)
    ax = fig.axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    # the thesis' best (14 s, 3.5 s) is on the sweep's corner; the axes reach past it
    assert x0 < 8.0 and x1 > 14.0 and y0 < 2.0 and y1 > 3.5


def test_paths_legend_is_off_the_map(thesis_45: tuple[Any, Any]) -> None:
    from companion.baselines._figures import paths_figure

    case, dubins = thesis_45
    fig = paths_figure(case, {"dubins": dubins})
    renderer = _drawn(fig)
    (legend,) = fig.legends
    box = legend.get_window_extent(renderer)
    assert _inside(box, fig.bbox) and not _overlaps(box, fig.axes[0].get_window_extent(renderer))
