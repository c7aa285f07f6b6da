"""`companion compare`: the Chapter 4 report, run as a real subprocess, and its pure table logic."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from companion.baselines._compare import efficiency_pct, percentiles_ms, random_cases, rh_grid
from companion.baselines.thesis import LOWER_BOUND_M, TABLE_4_1_DUBINS_M, TABLE_4_1_SHOOTING_M

COMPANION = [sys.executable, "-m", "companion"]


def _run(args: list[str], tmp_path: Path, timeout_s: float = 240.0) -> subprocess.CompletedProcess[str]:
    env = dict(
        os.environ, MPLBACKEND="Agg", XDG_CACHE_HOME=str(tmp_path / "cache"), XDG_CONFIG_HOME=str(tmp_path / "config")
    )
    return subprocess.run(
        [*COMPANION, "compare", *args], capture_output=True, text=True, timeout=timeout_s, env=env, check=False
    )


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_compare_thesis_writes_the_table_figures_and_run_times(tmp_path):
    """One thesis angle, the quick sweep, with the shooting planner: every file, and the numbers that matter."""
    out = tmp_path / "out"
    proc = _run(["--thesis", "--angles=-45", "--quick", "--out", str(out)], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "compare: [1/1] thesis-45: receding horizon 6/6" in proc.stderr  # progress on stderr
    for name in ("compare.md", "compare.csv", "compare.json", "runtimes.csv"):
        assert (out / name).stat().st_size > 0, name
    for fig in ("summary", "paths_thesis-45", "histories_thesis-45", "outer_search_thesis-45", "rh_contours_thesis-45"):
        data = (out / "figures" / f"{fig}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, fig
    (row,) = _rows(out / "compare.csv")
    assert float(row["dubins_thesis_m"]) == pytest.approx(TABLE_4_1_DUBINS_M[-45], abs=0.1)
    assert float(row["thesis_dubins_m"]) == TABLE_4_1_DUBINS_M[-45]
    assert float(row["true_dubins_m"]) == pytest.approx(LOWER_BOUND_M[-45], abs=0.1)
    assert row["dubins_thesis_flyable"] == "False"
    assert float(row["thesis_eff_vs_dubins_pct"]) == pytest.approx(54.48, abs=0.01)  # Table 4.1's own column
    # the shooting core ran, sits within 1% of the thesis' shooting cost and just above the continuous bound
    assert row["ours_status"] in ("optimal", "feasible")
    ours = float(row["ours_m"])
    assert ours == pytest.approx(TABLE_4_1_SHOOTING_M[-45], rel=0.01)
    # receding horizon never better than the shooting core on the same scenario
    assert float(row["rh_m"]) >= ours
    assert row["rh_not_better_than_ours"] == "True"
    md = (out / "compare.md").read_text()
    assert "| -45° | 861.61 |" in md and "p50" in md and "p95" in md
    report = json.loads((out / "compare.json").read_text())
    assert {"shooting", "dubins-thesis", "dubins", "receding-horizon (one run)"} <= set(report["runtimes_ms"])
    assert len(report["rh_runs"]) == len(rh_grid(quick=True))
    assert report["notes"] == []


def test_compare_random_without_shooting(tmp_path):
    out = tmp_path / "out"
    proc = _run(["--random", "1", "--seed", "3", "--quick", "--no-shooting", "--out", str(out)], tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = _rows(out / "compare.csv")
    assert [r["case"] for r in rows] == ["random0"]
    for r in rows:
        assert r["ours_status"] == "not run" and r["ours_m"] == "" and r["thesis_shooting_m"] == ""
        assert float(r["rh_m"]) >= float(r["true_dubins_m"]) - 0.05
        assert float(r["dubins_forward_m"]) >= float(r["true_dubins_m"]) - 0.05
    assert (out / "figures" / "paths_random0.png").exists()
    assert not (out / "figures" / "outer_search_random0.png").exists()


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--random", "-1"], "--random"),
        (["--angles=7"], "--angles"),
        (["--angles=-45,x"], "--angles"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_compare_bad_input_is_one_line_and_exit_2(tmp_path, args, field):
    proc = _run([*args, "--out", str(tmp_path / "out")], tmp_path, timeout_s=60.0)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"companion compare: error: {field}:"), proc.stderr
    assert "Traceback" not in proc.stderr


def test_efficiency_is_the_thesis_formula():
    # Table 4.1, -90 deg: Dubins 1500, shooting 1234.78 -> 17.68 %
    assert efficiency_pct(1500.0, 1234.78) == pytest.approx(17.68, abs=0.005)
    # Table 4.3, 0 deg: RH 1540, shooting 1150.76 -> 25.28 %
    assert efficiency_pct(1540.0, 1150.76) == pytest.approx(25.28, abs=0.005)
    assert efficiency_pct(None, 1.0) is None and efficiency_pct(1.0, None) is None
    assert efficiency_pct(float("inf"), 1.0) is None


def test_rh_grid_covers_every_thesis_best_setting():
    from companion.baselines.thesis import TABLE_4_3_RH_BEST_T_DT_S

    grid = {(round(t, 6), dt) for t, dt in rh_grid(quick=False)}
    assert len(grid) == 64
    for t_s, dt_s in TABLE_4_3_RH_BEST_T_DT_S.values():
        assert (round(float(t_s), 6), float(dt_s)) in grid


def test_random_cases_start_on_their_initial_circle_and_do_not_overlap():
    import numpy as np

    for case in random_cases(20, seed=5):
        sc, init = case.scenario, case.initial_circle
        assert float(np.hypot(*(sc.start.position_ne - init.centre_ne))) == pytest.approx(init.radius_m)
        gap = float(np.hypot(*(sc.circle.centre_ne - init.centre_ne))) - init.radius_m - sc.circle.radius_m
        assert gap > 0.0


def test_percentiles():
    p = percentiles_ms([1.0, 2.0, 3.0, 4.0, 100.0])
    assert p["n"] == 5 and p["p50"] == 3.0 and p["max"] == 100.0 and 4.0 < p["p95"] < 100.0
