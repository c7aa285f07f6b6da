"""`companion demo` as a real subprocess: bad arguments, and the copter demos of both flavours. The README's first
command (the PX4 plane's thesis transfer) is flown and judged once, in ``test_recording_demo.py``
(``test_demo_flies_the_thesis_transfer``), whose other tests read that flight's recording."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

COMPANION = Path(sys.executable).with_name("companion")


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
