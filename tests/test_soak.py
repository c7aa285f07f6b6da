"""`companion soak`: the pieces of the fault matrix, and one real cell flown through the relay in lockstep."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
from pathlib import Path

import pytest

from companion.soak._cells import QUICK_MATRIX, Cell, fly_cell, longest_gap_s
from companion.soak._long import _flat, _target_ne
from companion.soak._report import markdown_table, write_report
from sitl_bridge.relay import FaultConfig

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
async def test_a_clean_and_a_delayed_cell_through_the_relay() -> None:
    """Clean: on the circle, setpoints reach the vehicle every 50 ms of simulation time (the service's period),
    and the next request takes control again. 100 ms one-way delay: still completed or safely held."""
    row = await fly_cell(QUICK_MATRIX[0])
    assert row["outcome"] == "completed", row
    assert row["longest_setpoint_gap_s"] == pytest.approx(0.05, abs=1e-3)
    assert row["next_request_ok"], row["detail"]
    row = await fly_cell(Cell("delay 100 ms", FaultConfig(delay_ms=100.0, seed=1)))
    assert row["outcome"] in ("completed", "safely held"), row
