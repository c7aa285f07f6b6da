"""`companion report` and `companion review` on recordings (real subprocesses for the CLIs)."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from companion.recording import FlightRecorder, read_recording, write_report
from companion.recording._synthetic import fly_synthetic

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _companion(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "companion", *args], capture_output=True, text=True, timeout=120, env=os.environ.copy()
    )


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("report") / "flight.rrd"
    rec = FlightRecorder(path)
    flight = fly_synthetic(rec)
    rec.close(timeout_s=20.0)
    return path, flight


def test_report_cli_writes_pngs_and_a_summary_matching_the_stored_one(recorded, tmp_path: Path) -> None:
    path, flight = recorded
    out = tmp_path / "out"
    done = _companion("report", str(path), "--out", str(out), "--strict")
    assert done.returncode == 0, done.stderr
    for name in ("map.png", "limits.png", "solve_times.png"):
        data = (out / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000, name
    md = (out / "summary.md").read_text()
    computed = json.loads((out / "summary.json").read_text())
    stored = flight.summary
    for key in ("planned_length_m", "flown_length_m", "arrival_radius_error_m", "time_on_circle_s", "lap_s"):
        assert computed[key] == pytest.approx(stored[key], rel=1e-3, abs=1e-3), key
    assert computed["setpoint_interval_ms"] == pytest.approx(stored["setpoint_interval_ms"])
    assert computed["replans"] == 2 and computed["failsafes"] == 1
    # the numbers are right, not just equal to each other: the synthetic flight is known in closed form
    assert computed["first_plan_length_m"] == pytest.approx(2000.0)
    assert computed["planned_length_m"] == pytest.approx(500.0)  # the active plan: from t = 60 s to 80 s
    assert computed["flown_length_m"] == pytest.approx(500.0, abs=0.5)
    assert computed["arrival_radius_error_m"] == pytest.approx(0.5, abs=0.01)
    assert computed["time_on_circle_s"] == pytest.approx(60.0, abs=0.2)
    # the 1.2 s pause of the stream is between sessions, so not an interval
    assert computed["setpoint_interval_ms"] == pytest.approx({"p50": 50.0, "p99": 50.0, "max": 50.0, "n": 2774})
    assert "| transfer length flown | 500" in md
    assert "| plans / replans | 3 / 2 |" in md and "| failsafes | 1 |" in md
    assert "shared numbers match" in md and "Mismatches" not in md


def test_report_flags_a_stored_summary_that_disagrees(tmp_path: Path) -> None:
    path = tmp_path / "lying.rrd"
    rec = FlightRecorder(path)
    flight = fly_synthetic(rec, duration_s=90.0)  # arrives at 80 s
    rec.log_summary({**flight.summary, "flown_length_m": flight.summary["flown_length_m"] + 100.0})
    rec.close(timeout_s=20.0)
    report = write_report(path, tmp_path / "out")
    assert report.mismatches == ["flown_length_m"]
    assert "**Mismatches: flown_length_m**" in (tmp_path / "out" / "summary.md").read_text()
    done = _companion("report", str(path), "--out", str(tmp_path / "out2"), "--strict")
    assert done.returncode == 1 and "flown_length_m" in done.stderr


def test_report_on_a_recording_without_summary_or_plans(tmp_path: Path) -> None:
    path = tmp_path / "bare.rrd"
    rec = FlightRecorder(path)
    rec.log_vehicle(t_vehicle_s=0.0, position_ned_m=(0, 0, -10), velocity_ned_mps=(0, 0, 0), mode="HOLD", armed=False)
    rec.close(timeout_s=10.0)
    report = write_report(path, tmp_path / "out")
    assert report.stored is None and report.summary["plans"] == 0
    assert report.summary["flown_length_m"] is None
    assert "holds no stored summary" in (tmp_path / "out" / "summary.md").read_text()


@pytest.mark.parametrize("content", [None, b"not an rrd at all"])
def test_report_bad_file_is_one_line_exit_2(tmp_path: Path, content: bytes | None) -> None:
    path = tmp_path / "bad.rrd"
    if content is not None:
        path.write_bytes(content)
    done = _companion("report", str(path), "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "recording:" in done.stderr and "Traceback" not in done.stderr


def test_review_dry_run_prints_rerun_with_the_file_and_a_blueprint(recorded, tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    path, _ = recorded
    rbl = tmp_path / "layout.rbl"
    done = _companion("review", str(path), "--dry-run", "--blueprint-out", str(rbl))
    assert done.returncode == 0, done.stderr
    cmd = shlex.split(done.stdout.strip())
    assert os.path.basename(cmd[0]) == "rerun" and os.access(cmd[0], os.X_OK)
    assert cmd[1:] == ["--bind", "127.0.0.1", str(path), str(rbl)]
    blueprints = RrdReader(rbl).blueprints()
    assert [b.application_id for b in blueprints] == [read_recording(path).application_id]


def test_review_web_dry_run_binds_loopback(recorded) -> None:
    path, _ = recorded
    done = _companion("review", str(path), "--dry-run", "--web", "--web-viewer-port", "9191")
    cmd = shlex.split(done.stdout.strip())
    assert cmd[1:6] == ["--bind", "127.0.0.1", "--serve-web", "--web-viewer-port", "9191"]


def test_review_keeps_rerun_servers_on_loopback_unless_asked(recorded) -> None:
    path, _ = recorded
    done = _companion("review", str(path), "--dry-run", "--bind", "0.0.0.0")
    assert shlex.split(done.stdout.strip())[1:3] == ["--bind", "0.0.0.0"]


def test_review_on_a_headless_machine_says_to_use_web(recorded) -> None:
    path, _ = recorded
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")}
    done = subprocess.run(
        [sys.executable, "-m", "companion", "review", str(path)], capture_output=True, text=True, timeout=120, env=env
    )
    assert done.returncode == 2
    assert "no display" in done.stderr and "--web" in done.stderr
    assert "winit" not in done.stderr and "Traceback" not in done.stderr
