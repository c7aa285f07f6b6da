"""End to end (issue 5, items 1-2): fly the demo through sitl_bridge, read the .rrd back with Rerun's own reader,
then `companion report` on it and compare its numbers with the demo's own --summary-json.

The demo is flown once for this file: ``companion demo --progress --record ... --summary-json ...``, the
README's first command (the PX4 plane's thesis transfer, in lockstep). ``test_demo_flies_the_thesis_transfer``
judges that flight (it was a flight of its own in ``test_demo.py``, and the PX4 case of
``test_exec_demo.py`` a third one: the same command without a recording or progress lines, so the same
simulated flight); the other tests read its recording."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from companion.recording import METRICS, read_recording

pytestmark = pytest.mark.slow


def _companion(*args: str, timeout_s: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "companion", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        env=os.environ.copy(),
    )


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory):
    tmp = tmp_path_factory.mktemp("demo")
    rrd, summary_json = tmp / "demo.rrd", tmp / "summary.json"
    # lockstep (the demo's default, not a wall-clock --speedup): faster when the machine is free, and the same
    # flight when it is not; progress lines on stderr
    done = _companion("demo", "--progress", "--record", str(rrd), "--summary-json", str(summary_json), timeout_s=400)
    # exit 1 is a transfer that flew but missed the demo's own bar (e.g. radius error >= 10 m): its recording
    # and summary are as good to check as a success's; anything else, or no plan flown, fails here
    assert done.returncode in (0, 1) and summary_json.exists(), f"the demo broke:\n{done.stdout}\n{done.stderr[-3000:]}"
    summary = json.loads(summary_json.read_text())
    assert summary.get("planned_length_m") and summary.get("flown_length_m"), f"no transfer flown:\n{done.stdout}"
    assert summary["recording"] == str(rrd) and summary["recording_status"].startswith("stopped: closed")
    return tmp, rrd, summary, read_recording(rrd), done


def test_demo_flies_the_thesis_transfer(demo) -> None:
    _, rrd, s, _, proc = demo
    print(proc.stdout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "companion demo: px4 plane" in proc.stdout and "companion demo: transfer OK" in proc.stdout
    assert "Traceback" not in proc.stderr
    progress = [line for line in proc.stderr.splitlines() if line.startswith("companion demo: t ")]
    assert progress and any("OFFBOARD" in line and "from the asked circle" in line for line in progress)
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
    assert s["cross_track_m"]["p95"] < 10.0  # against the path the executor aimed at (test_exec_demo.py's bar)
    assert s["recording"] == str(rrd) and rrd.exists() and rrd.stat().st_size > 0


def test_demo_recording_has_the_entities_and_timelines(demo) -> None:
    _, _, summary, rec, _ = demo
    assert rec.has_footer and rec.has_blueprint
    assert rec.timelines == {"vehicle_time", "wall_time"}
    expected = {
        "world",
        "world/vehicle",
        "world/vehicle/path",
        "world/plans/active",
        "world/setpoints",
        "world/circles/target",
        "events",
        "limits",
        "summary",
        *METRICS,
    }
    assert expected <= set(rec.entities), expected - set(rec.entities)
    assert len(rec.plan_indices()) == summary["plans"]  # one plan entity per plan


def test_demo_setpoints_are_recorded_at_the_streamed_rate(demo) -> None:
    _, _, summary, rec, _ = demo
    sp = rec["world/setpoints"].temporal().rows_with("Points3D:positions")
    iv = summary["setpoint_interval_ms"]
    assert len(sp) >= iv["n"] + 1  # every setpoint sent is in the file
    median_ms = float(np.median(np.diff(sp.t_vehicle_s))) * 1000.0
    assert median_ms == pytest.approx(iv["p50"], rel=0.05)


def test_demo_events_tell_the_story(demo) -> None:
    _, _, _, rec, _ = demo
    ev = rec["events"]
    kinds = {k[0] for k in ev.columns["kind"]}
    levels = {lv[0] for lv in ev.columns["TextLog:level"]}
    assert {"mode", "request", "plan"} <= kinds, kinds
    assert "INFO" in levels


def test_report_on_the_demo_recording_matches_the_demo_summary(demo) -> None:
    tmp, rrd, summary, _, _ = demo
    out = tmp / "report"
    done = _companion("report", str(rrd), "--out", str(out), timeout_s=300)
    assert done.returncode == 0, f"{done.stdout}\n{done.stderr}"
    for name in ("map.png", "limits.png", "solve_times.png", "summary.md"):
        assert (out / name).stat().st_size > 0
    got = json.loads((out / "summary.json").read_text())
    assert got["planned_length_m"] == pytest.approx(summary["planned_length_m"], rel=1e-9)
    assert got["solve_time_ms"] == pytest.approx(summary["solve_time_ms"], rel=1e-9)
    assert got["plans"] == summary["plans"]
    # the same positions and the same function; the plan's start time is taken a little differently (at plan time
    # in the recording, at the end in the demo) and the recording holds a few samples more at the end
    assert got["flown_length_m"] == pytest.approx(summary["flown_length_m"], rel=0.01)
    # both are taken over a window set by the lap time, which the extra samples nudge (see docs/recording.md)
    assert got["arrival_radius_error_m"] == pytest.approx(summary["arrival_radius_error_m"], rel=0.05, abs=0.2)
    assert got["radius_error_max_m"] == pytest.approx(summary["radius_error_max_m"], rel=0.05, abs=0.5)
    for key in ("p50", "p99", "max"):
        assert got["setpoint_interval_ms"][key] == pytest.approx(summary["setpoint_interval_ms"][key], rel=0.01), key
