"""The flight recorder: a synthetic flight through the public API, read back with Rerun's own RrdReader."""

from __future__ import annotations

import inspect
import json
import math
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import companion.recording as recording
from companion.recording import METRICS, FlightRecorder, NullRecorder, read_recording
from companion.recording._synthetic import CENTRE_NE_M, RADIUS_M, fly_synthetic


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("rec") / "flight.rrd"
    statuses: list[str] = []
    rec = FlightRecorder(path, on_status=statuses.append)
    assert rec.status == f"recording {path}"
    flight = fly_synthetic(rec)
    # wait for the writer however long it takes: the synthetic flight queues ~4300 entries in 0.3 s and the
    # writer needs ~1.4 CPU s for them, which a load of 20 on 2 cores stretches past any wall bar (20 s was
    # passed with 2423 still queued); the verdict is the file's (closed, nothing failed, read back below), and
    # the timed-out close is tested on its own (test_a_close_that_times_out_still_finishes_the_file...)
    rec.close(timeout_s=None)
    assert rec.status.startswith("stopped: closed"), rec.status
    assert statuses == []  # on_status is for failures only
    assert rec.item_errors == 0, rec.last_item_error
    return path, flight, read_recording(path)


def test_public_names() -> None:
    assert sorted(recording.__all__) == sorted(
        [
            "METRICS",
            "EntityData",
            "FlightRecorder",
            "NullRecorder",
            "Recording",
            "Report",
            "read_recording",
            "write_report",
        ]
    )


def test_null_recorder_has_the_whole_interface() -> None:
    public = {n for n, _ in inspect.getmembers(FlightRecorder) if n.startswith("log_") or n in ("close", "status")}
    assert public <= set(dir(NullRecorder))
    null = NullRecorder()
    null.log_vehicle(t_vehicle_s=0.0, position_ned_m=(0, 0, 0), velocity_ned_mps=(0, 0, 0), mode="x", armed=True)
    null.close()
    assert null.status == "off"
    assert FlightRecorder(None).status == "off"


def test_file_is_a_finalised_recording_with_timelines_and_blueprint(flown) -> None:
    _, _, rec = flown
    assert rec.application_id == "companion"
    assert rec.has_footer and rec.has_blueprint
    assert rec.timelines == {"vehicle_time", "wall_time"}


def test_world_uses_ned_view_coordinates(flown) -> None:
    import rerun as rr

    _, _, rec = flown
    stored = rec["world"].last("ViewCoordinates:xyz")
    assert list(stored) == [d.value for d in rr.ViewCoordinates.FRD.coordinates]  # x north, y east, z down


def test_entities_present(flown) -> None:
    _, _, rec = flown
    expected = {
        "world/vehicle",
        "world/vehicle/velocity",
        "world/vehicle/path",
        "world/plans/0",
        "world/plans/1",
        "world/plans/2",
        "world/plans/active",
        "world/setpoints",
        "world/circles/initial",
        "world/circles/target",
        "world/target",
        "events",
        "limits",
        "summary",
        *METRICS,
    }
    assert expected <= set(rec.entities), expected - set(rec.entities)


def test_one_plan_entity_per_plan_and_the_newest_is_active(flown) -> None:
    _, flight, rec = flown
    assert rec.plan_indices() == [0, 1, 2]
    for i, (t0, reason) in enumerate(zip(flight.plan_starts_s, flight.plan_reasons, strict=True)):
        e = rec[f"world/plans/{i}"].rows_with("plan_index")
        assert len(e) == 1
        assert e.last("reason") == reason
        assert e.last("t_start_vehicle_s") == pytest.approx(t0)
        assert e.t_vehicle_s[0] == pytest.approx(t0)
        assert len(e.last("samples_t_s")) == 41
    active = rec["world/plans/active"]
    assert [v[0] for v in active.columns["plan_index"]] == [0, 1, 2]
    # superseded plans are re-styled (one extra row each, dimmed), the active one is not
    assert len(rec["world/plans/0"]) == 2 and len(rec["world/plans/1"]) == 2 and len(rec["world/plans/2"]) == 1


def test_setpoints_at_the_logged_rate(flown) -> None:
    _, flight, rec = flown
    sp = rec["world/setpoints"].temporal().rows_with("Points3D:positions")
    assert len(sp) == len(flight.setpoint_t_s) == 2800 - 24  # 20 Hz for 140 s, less a 1.2 s pause
    np.testing.assert_allclose(sp.t_vehicle_s, flight.setpoint_t_s, atol=1e-9)
    assert np.median(np.diff(sp.t_vehicle_s)) == pytest.approx(0.05)
    assert sp.array("velocity_ned_mps").shape == (2776, 3)
    assert sp.array("accel_ned_mps2").shape == (2776, 3)
    sessions = np.array([v[0] for v in sp.columns["session"]])
    assert set(sessions[sp.t_vehicle_s < 100.0]) == {0} and set(sessions[sp.t_vehicle_s > 100.0]) == {1}
    # wall time comes from the caller's thread, in order
    assert np.all(np.diff(sp.t_wall_s) >= 0.0)
    assert abs(sp.t_wall_s[0] - time.time()) < 600.0


def test_vehicle_positions_round_trip(flown) -> None:
    _, flight, rec = flown
    v = rec["world/vehicle"].temporal().rows_with("Points3D:positions")
    assert len(v) == len(flight.vehicle_t_s)
    np.testing.assert_allclose(v.array("Points3D:positions"), flight.vehicle_pos_ned_m, atol=1e-3)  # float32
    assert set(x[0] for x in v.columns["mode"]) == {"OFFBOARD"}
    path = rec["world/vehicle/path"].temporal()
    strip = np.array(path.columns["LineStrips3D:strips"][-1][0])
    assert np.hypot(*(strip[-1, :2] - flight.vehicle_pos_ned_m[-1, :2])) < 1e-2  # the path reaches the vehicle


def test_events_with_levels_and_kinds(flown) -> None:
    _, flight, rec = flown
    ev = rec["events"].temporal()
    assert len(ev) == len(flight.events)
    kinds = [k[0] for k in ev.columns["kind"]]
    levels = [lv[0] for lv in ev.columns["TextLog:level"]]
    assert kinds.count("replan") == 3 and kinds.count("failsafe") == 1
    assert levels[kinds.index("failsafe")] == "WARN"
    np.testing.assert_allclose(ev.t_vehicle_s, sorted(e[0] for e in flight.events))


def test_metrics_against_their_limits(flown) -> None:
    _, _, rec = flown

    def series(name: str) -> np.ndarray:
        return rec[name].temporal().rows_with("Scalars:scalars").array("Scalars:scalars")

    speed = series("metrics/speed")
    np.testing.assert_allclose(speed[:, 0], 25.0, atol=1e-6)
    np.testing.assert_allclose(speed[:, 2:], [[20.0, 30.0]] * len(speed))
    curv = series("metrics/curvature")
    sp_curv = curv[np.isfinite(curv[:, 0]), 0]
    # straight, then cw (right turn, positive) on the 800 m circle; limit 1/r_min = 1/500
    assert sp_curv.min() == pytest.approx(0.0, abs=1e-9) and sp_curv.max() == pytest.approx(1.0 / RADIUS_M)
    np.testing.assert_allclose(curv[:, 3], 1.0 / 500.0)
    accel_y = series("metrics/accel_body_y")
    assert np.nanmax(accel_y[:, 0]) == pytest.approx(25.0**2 / RADIUS_M)
    np.testing.assert_allclose(accel_y[:, 2:], [[-3.0, 3.0]] * len(accel_y))
    track = series("metrics/tracking_error")
    np.testing.assert_allclose(track, 0.5, atol=0.05)  # the synthetic vehicle flies 0.5 m right of its setpoint
    interval = series("metrics/setpoint_interval")
    np.testing.assert_allclose(interval[:, 1], 50.0, atol=1e-6)  # vehicle clock; the pause is between sessions
    assert len(interval) == 2776 - 2
    dist = series("metrics/target_circle_distance")
    assert dist[0] == pytest.approx(math.hypot(*CENTRE_NE_M) - RADIUS_M, abs=1.0)
    assert abs(dist[-1]) == pytest.approx(0.5, abs=0.01)
    assert list(series("metrics/solve_time")) == [100.0, 140.0, 180.0]
    assert len(series("metrics/gap")) == 3


def test_summary_stored(flown) -> None:
    from companion.recording._summary import stored_summary

    _, flight, rec = flown
    assert stored_summary(rec) == json.loads(json.dumps(flight.summary))
    assert flight.summary["setpoints"] == 2776


# -- failures: the flight goes on, the status says why ----------------------------------------------------------


def _fly_after_failure(rec: FlightRecorder) -> None:
    for k in range(2000):
        rec.log_setpoint(
            t_vehicle_s=k * 0.05, position_ned_m=(k, 0, -100), velocity_ned_mps=(25, 0, 0), accel_ned_mps2=(0, 0, 0)
        )
        rec.log_event(t_vehicle_s=k * 0.05, level="info", kind="k", text="t")


def _wait_stopped(rec: FlightRecorder, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not rec.status.startswith("stopped") and time.monotonic() < deadline:
        time.sleep(0.01)


@pytest.mark.parametrize(
    ("where", "reason"),
    [
        ("under_a_file", "Not a directory|File exists"),  # fails as root too (unlike chmod)
        ("dev_full", "No space left on device"),  # a real ENOSPC, as root too
    ],
)
def test_unwritable_path_is_reported_and_survived(tmp_path: Path, where: str, reason: str) -> None:
    import re

    if where == "under_a_file":
        (tmp_path / "file.txt").write_text("x")
        path = tmp_path / "file.txt" / "rec.rrd"
    else:
        if not os.path.exists("/dev/full"):
            pytest.skip("no /dev/full on this system")
        path = Path("/dev/full")
    calls: list[str] = []
    rec = FlightRecorder(path, on_status=calls.append)
    _wait_stopped(rec)
    _fly_after_failure(rec)  # never raises, never blocks
    rec.close()
    assert rec.status.startswith("stopped: cannot open recording"), rec.status
    assert re.search(reason, rec.status), rec.status
    assert calls == [rec.status]  # exactly once
    assert rec.queued == 0


def test_low_free_space_stops_cleanly_and_keeps_a_readable_file(tmp_path: Path) -> None:
    path = tmp_path / "full.rrd"
    calls: list[str] = []
    rec = FlightRecorder(path, on_status=calls.append, min_free_bytes=1 << 62)
    _fly_after_failure(rec)
    _wait_stopped(rec)
    _fly_after_failure(rec)
    rec.close()
    assert rec.status.startswith("stopped: disk nearly full"), rec.status
    assert calls == [rec.status]
    back = read_recording(path)
    assert back.has_footer and "world" in back


def test_a_stalled_writer_never_blocks_the_caller_and_the_queue_is_bounded(tmp_path: Path, monkeypatch) -> None:
    from companion.recording import _recorder

    release = threading.Event()
    original = _recorder._Writer.on_event

    def stalled(self, t_wall_s, payload):  # the writer thread hangs as on a disk that stopped answering
        release.wait(30.0)
        original(self, t_wall_s, payload)

    monkeypatch.setattr(_recorder._Writer, "on_event", stalled)
    rec = FlightRecorder(tmp_path / "stall.rrd", max_queue=500)
    rec.log_event(t_vehicle_s=0.0, level="info", kind="first", text="stalls the writer")
    while rec.queued:  # the writer has taken the first event and is stuck in it
        time.sleep(0.01)
    _fly_after_failure(rec)  # 4000 calls return although nothing is being written
    assert rec.queued == 500 and rec.dropped == 4000 - 500
    release.set()
    rec.close(timeout_s=20.0)
    assert rec.status.startswith("stopped: closed"), rec.status
    back = read_recording(tmp_path / "stall.rrd")
    assert len(back["events"]) == 1 + 250  # the first event, then what fitted in the queue (half are events)


def test_bad_entries_are_counted_not_fatal(tmp_path: Path) -> None:
    rec = FlightRecorder(tmp_path / "bad.rrd")
    rec.log_event(t_vehicle_s=0.0, level="loud", kind="x", text="bad level")
    rec.log_vehicle(t_vehicle_s=0.0, position_ned_m=(1.0, 2.0), velocity_ned_mps=(0, 0, 0), mode="m", armed=True)
    rec.log_event(t_vehicle_s=1.0, level="info", kind="ok", text="still recording")
    rec.close(timeout_s=10.0)
    assert rec.item_errors == 2 and "position_ned_m" in rec.last_item_error
    assert rec.status.startswith("stopped: closed")
    assert [k[0] for k in read_recording(tmp_path / "bad.rrd")["events"].columns["kind"]] == ["ok"]


def test_enqueue_cost_benchmark(tmp_path: Path) -> None:
    """Prints the caller-side cost of one log call (a benchmark, not a timed assert)."""
    rec = FlightRecorder(tmp_path / "bench.rrd")
    costs_ns = []
    for k in range(10_000):
        t0 = time.perf_counter_ns()
        rec.log_setpoint(
            t_vehicle_s=k * 0.05, position_ned_m=(k, 0, -100), velocity_ned_mps=(25, 0, 0), accel_ned_mps2=(0, 1, 0)
        )
        costs_ns.append(time.perf_counter_ns() - t0)
    t0 = time.perf_counter()
    rec.close(timeout_s=30.0)
    drain_s = time.perf_counter() - t0
    p50, p99, p999 = np.percentile(costs_ns, [50, 99, 99.9]) / 1000.0
    print(
        f"\nlog_setpoint enqueue: p50 {p50:.2f} us, p99 {p99:.2f} us, p99.9 {p999:.2f} us; "
        f"close drained the rest in {drain_s:.2f} s"
    )
    assert rec.status.startswith("stopped: closed") and rec.dropped == 0
    assert len(read_recording(tmp_path / "bench.rrd")["world/setpoints"].rows_with("Points3D:positions")) == 10_000


def test_live_stream_to_a_viewer(tmp_path: Path) -> None:
    """--rerun-connect: stream to a real rerun gRPC server (the CLI saving what it receives)."""
    import socket
    import subprocess
    import sysconfig

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "received.rrd"
    rerun_bin = os.path.join(sysconfig.get_path("scripts"), "rerun")
    # the venv's `rerun` is a Python wrapper around the real binary: own session, so the whole group can be ended
    viewer = subprocess.Popen(
        [rerun_bin, "--bind", "127.0.0.1", "--port", str(port), "--save", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.05)
        rec = FlightRecorder(tmp_path / "local.rrd", connect_addr=f"127.0.0.1:{port}")
        flight = fly_synthetic(rec, duration_s=10.0)
        rec.close(timeout_s=20.0)
        assert rec.status.startswith("stopped: closed"), rec.status
        deadline = time.monotonic() + 20.0
        got = 0
        while time.monotonic() < deadline:
            if out.exists() and out.stat().st_size > 0:
                try:
                    got = len(read_recording(out)["world/setpoints"].rows_with("Points3D:positions"))
                except (KeyError, ValueError):
                    got = 0
                if got == len(flight.setpoint_t_s):
                    break
            time.sleep(0.2)
        assert got == len(flight.setpoint_t_s) == 200
    finally:
        os.killpg(viewer.pid, signal.SIGTERM)
        viewer.wait(10.0)


def test_a_close_that_times_out_still_finishes_the_file_before_the_process_exits(tmp_path: Path) -> None:
    """The service closes with a 1 s budget; a busy machine may need longer (rerun alone takes ~0.7 s to import)."""
    import subprocess
    import sys

    path = tmp_path / "late.rrd"
    script = (
        "import sys\n"
        "from companion.recording import FlightRecorder\n"
        "from companion.recording._synthetic import fly_synthetic\n"
        "rec = FlightRecorder(sys.argv[1])\n"
        "fly_synthetic(rec, duration_s=20.0)\n"
        "rec.close(timeout_s=0.0)\n"
        "print(rec.status)\n"
        "rec.log_event(t_vehicle_s=99.0, level='info', kind='late', text='after close: dropped')\n"
    )
    done = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "written in the background" in done.stdout
    back = read_recording(path)
    assert back.has_footer
    assert "summary" in back and len(back["world/setpoints"].rows_with("Points3D:positions")) == 400
    assert "late" not in [k[0] for k in back["events"].columns["kind"]]


def test_an_unreachable_live_viewer_is_a_warning_and_the_file_is_complete(tmp_path: Path) -> None:
    import socket

    with socket.socket() as s:  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rec = FlightRecorder(tmp_path / "f.rrd", connect_addr=f"127.0.0.1:{port}")
    flight = fly_synthetic(rec, duration_s=10.0)
    rec.close(timeout_s=30.0)
    assert rec.status.startswith("stopped: closed"), rec.status
    back = read_recording(tmp_path / "f.rrd")
    assert len(back["world/setpoints"].rows_with("Points3D:positions")) == len(flight.setpoint_t_s)
    texts = [t[0] for t in back["events"].columns["TextLog:text"]]
    assert any(f"live viewer 127.0.0.1:{port} unreachable" in t for t in texts), texts


def test_cross_track_and_lag_series(flown) -> None:  # type: ignore[no-untyped-def]
    # the synthetic vehicle flies 0.5 m to the right of the setpoint path, on time
    _, _flight, rec = flown
    xt = rec["metrics/cross_track_error"].temporal().array("Scalars:scalars").ravel()
    lag = rec["metrics/along_track_lag"].temporal().array("Scalars:scalars").ravel()
    lag_m = rec["metrics/along_track_lag_distance"].temporal().array("Scalars:scalars").ravel()
    assert xt.size > 1000 and lag.size == xt.size == lag_m.size
    assert np.median(xt) == pytest.approx(0.5, abs=0.05)
    assert np.median(np.abs(lag)) < 0.06 and np.median(np.abs(lag_m)) < 1.5  # 25 m/s, setpoints 50 ms apart
    assert METRICS["metrics/cross_track_error"] == ("cross_track_m",)
    assert METRICS["metrics/along_track_lag"] == ("lag_s",)
