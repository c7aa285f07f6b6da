"""`companion soak`: the pieces of the fault matrix, and one real cell flown through the relay in lockstep."""

from __future__ import annotations

import itertools
import logging
import math
import subprocess
import sys
from pathlib import Path

import pytest

from companion.planner import Scenario, StartState, TargetCircle, plan_transfer_in_flight
from companion.service.demo import COPTER_LIMITS
from companion.soak._cells import QUICK_MATRIX, fly_cell, longest_gap_s
from companion.soak._long import _figures, _flat, _tally, _target_ne
from companion.soak._report import markdown_table, write_report

COMPANION = Path(sys.executable).with_name("companion")


def test_longest_gap_counts_the_window_edges() -> None:
    assert longest_gap_s([1.0, 1.05, 1.1, 2.0], 1.0, 2.5) == pytest.approx(0.9)
    assert longest_gap_s([0.0, 10.0], 1.0, 3.0) is None  # nothing inside: no stream at all
    assert longest_gap_s([1.5], 1.0, 3.0) == pytest.approx(1.5)  # the silence after the last one counts


def test_the_moving_target_walks_a_closed_square_at_1_mps() -> None:
    pts = [_target_ne(t) for t in range(0, 801)]
    assert pts[0][:2] == pytest.approx(pts[800][:2])  # 800 m of perimeter at 1 m/s
    for (n0, e0, vn, ve), (n1, e1, _, _) in itertools.pairwise(pts):
        assert math.hypot(n1 - n0, e1 - e0) == pytest.approx(1.0, abs=1e-9)
        assert math.hypot(vn, ve) == pytest.approx(1.0)


def test_flat_means_the_last_third_is_not_above_the_first() -> None:
    assert _flat([100, 101, 99, 100, 102, 100], 0.1)
    assert not _flat([100, 100, 120, 140, 160, 180], 0.1)
    assert _flat([7, 7, 8, 7, 9, 8], 0.0, 2.0) and not _flat([7, 7, 8, 12, 13, 14], 0.0, 2.0)


def test_flat_memory_allows_ten_percent_by_default() -> None:
    """The stated rule: the last third's median at most 10 % above the first third's (50000 KiB -> 55000)."""
    assert _flat([50000, 50000, 50000, 51000, 55000, 55000])
    assert not _flat([50000, 50000, 50000, 51000, 55001, 55001])


def test_figures_give_start_end_max_and_the_last_thirds_rate_per_hour() -> None:
    samples = [{"t_s": 30.0 * i, "rss_kib": v} for i, v in enumerate([100, 100, 100, 100, 110, 120])]
    f = _figures(samples, "rss_kib")
    assert (f["start"], f["end"], f["max"]) == (100, 120, 120)
    assert f["last_third_per_h"] == pytest.approx(10 / 30 * 3600)  # 110 -> 120 KiB in 30 s


def test_errors_are_counted_as_they_are_logged_not_from_the_last_1000_events() -> None:
    logger = logging.getLogger("companion.service.soak_test")
    with _tally() as tally:
        logger.error("plan infeasible: first")
        for _ in range(1500):
            logger.info("plan n: fine")
        logger.warning("plan arrived late")
    logger.error("after the soak: not counted")
    assert tally.counts["error"] == 1 and tally.texts["error"] == ["plan infeasible: first"]
    assert tally.counts["warning"] == 1


def test_a_replan_from_on_the_new_circle_plans_with_the_copters_own_limits() -> None:
    """The soak plans with the copter's own limits, r_min 0 (companion/soak/_long.py). One of its replans that
    failed so ("the shooting solve found no feasible final time", docs/reliability.md): 0.41 m outside the new
    circle, 5 m/s, 11 deg into it, moving ccw (east, south of the centre). The copter can fly it; it must plan
    with the service's in-flight planner and join the circle the way it already flies."""
    assert COPTER_LIMITS.r_min_m == 0.0 and COPTER_LIMITS.v_min_mps == 0.0
    scenario = Scenario(
        start=StartState(
            north_m=-149.93008955747177,
            east_m=100.48402084307487,
            v_north_mps=0.26107948548638504,
            v_east_mps=4.993179097755073,
        ),
        circle=TargetCircle(north_m=-99.99829857992104, east_m=107.39844320923343, radius_m=50.0, direction="either"),
        limits=COPTER_LIMITS,
    )
    plan = plan_transfer_in_flight(scenario)
    assert plan.ok, plan.message
    assert plan.arrival_direction == "ccw"
    assert plan.length_m is not None and plan.length_m >= 0.41  # no path is shorter than the gap to the circle


def test_report_writes_markdown_and_json(tmp_path: Path) -> None:
    rows = [
        {
            "cell": "clean",
            "outcome": "completed",
            "radius_error_m": 0.07,
            "length_error_pct": -2.0,
            "longest_setpoint_gap_s": 0.05,
            "failsafe": "none",
            "next_request_ok": True,
        }
    ]
    md = write_report(tmp_path, rows)
    assert "| clean | completed | 0.07 | -2.0 | 0.05 | none | ok |" in md.read_text()
    assert (tmp_path / "soak.json").exists()
    assert markdown_table(rows).count("\n") == 3


def test_a_bad_duration_is_one_line_and_exit_2() -> None:
    p = subprocess.run(
        [str(COMPANION), "soak", "--duration", "soon", "--out", "x"], capture_output=True, text=True, timeout=60
    )
    assert p.returncode == 2
    assert "--duration" in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_quick_matrix_has_the_clean_a_loss_and_an_outage_cell() -> None:
    names = [c.name for c in QUICK_MATRIX]
    assert names[0] == "clean" and any("loss" in n for n in names) and any("outage" in n for n in names)


@pytest.mark.slow
async def test_a_clean_cell_through_the_relay() -> None:
    """Clean: on the circle, setpoints reach the vehicle every 50 ms of simulation time (the service's period),
    and the next request takes control again. (The delayed cell is flown in ``test_soak_delay.py``, so that the
    two flights can run on two workers.)"""
    row = await fly_cell(QUICK_MATRIX[0])
    assert row["outcome"] == "completed", row
    assert row["longest_setpoint_gap_s"] == pytest.approx(0.05, abs=1e-3)
    assert row["next_request_ok"], row["detail"]
