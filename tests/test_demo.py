"""`companion demo --speedup 10` as a real subprocess: the README's first command."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

COMPANION = Path(sys.executable).with_name("companion")


@pytest.mark.slow
def test_demo_flies_the_thesis_transfer(tmp_path: Path) -> None:
    summary = tmp_path / "summary.json"
    rrd = tmp_path / "demo.rrd"
    # lockstep (the default): the verdict cannot depend on how busy the machine is; progress lines on stderr
    proc = subprocess.run(
        [str(COMPANION), "demo", "--progress", "--summary-json", str(summary), "--record", str(rrd)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    print(proc.stdout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "companion demo: transfer OK" in proc.stdout
    assert "Traceback" not in proc.stderr
    progress = [line for line in proc.stderr.splitlines() if line.startswith("companion demo: t ")]
    assert progress and any("OFFBOARD" in line and "from the asked circle" in line for line in progress)
    s = json.loads(summary.read_text())
    for key in (
        "planned_length_m",
        "flown_length_m",
        "arrival_radius_error_m",
        "solve_time_ms",
        "setpoint_interval_ms",
        "recording",
    ):
        assert s[key] is not None, key
    assert set(s["setpoint_interval_ms"]) >= {"p50", "p99", "max"}
    assert s["arrival_radius_error_m"] < 10.0
    assert abs(s["flown_length_m"] / s["planned_length_m"] - 1.0) < 0.03
    assert s["actual_exit_angle_deg"] == pytest.approx(-30.0, abs=5.0)
    assert s["setpoint_interval_ms"]["p50"] == pytest.approx(50.0, rel=0.1)  # 20 Hz in vehicle time
    assert s["recording"] == str(rrd) and rrd.exists() and rrd.stat().st_size > 0


@pytest.mark.parametrize(
    ("args", "key"), [(["--speedup", "0"], "--speedup"), (["--exit-angle", "nan"], "--exit-angle")]
)
def test_demo_refuses_bad_arguments_in_one_line(args: list[str], key: str) -> None:
    proc = subprocess.run([str(COMPANION), "demo", *args], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and key in proc.stderr


@pytest.mark.slow
@pytest.mark.parametrize("flavor", ["px4", "ardupilot"])
def test_copter_demo_is_judged_by_tracking(tmp_path: Path, flavor: str) -> None:
    """`companion demo --vehicle copter`: limits read from the autopilot, the transfer judged by cross-track error
    and lag (issue 10 rows 2, 4, 5), taken from a hover (the planner plans from rest). In lockstep (the demo's
    default; it was ``--speedup 4``, wall-clock): the verdict cannot depend on the machine's load."""
    summary = tmp_path / "summary.json"
    proc = subprocess.run(
        [
            str(COMPANION),
            "demo",
            "--vehicle",
            "copter",
            "--flavor",
            flavor,
            "--summary-json",
            str(summary),
            "--record",
            "",
        ],
        capture_output=True,
        text=True,
        timeout=400,
        cwd=tmp_path,
    )
    print(proc.stdout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    s = json.loads(summary.read_text())
    # half the autopilots' documented caps (the demo's margin): PX4 MPC_XY_VEL_MAX 12 m/s, ArduCopter WPNAV_SPEED
    # 10 m/s
    assert s["limits"]["v_max_mps"] == pytest.approx(6.0 if flavor == "px4" else 5.0)
    assert s["limits"]["accel_body_x_mps2"] == pytest.approx([-3.0, 3.0] if flavor == "px4" else [-2.5, 2.5])
    assert s["cross_track_m"]["p95"] < 10.0 and s["along_track_lag_s"]["mean"] is not None
    assert abs(s["length_error_path_pct"]) < 3.0 and s["lap_completed"]
    assert "cross-track error" in proc.stdout and "along-track lag" in proc.stdout
