"""Vehicle time (issue 11): position reports in the autopilot's time order; and SIGHUP/SIGINT stop gracefully."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.service._events import LocalPosition
from companion.service._vehicle import VehicleState, on_position


def _pos(ms: int, north: float) -> LocalPosition:
    return LocalPosition(1, ms, (north, 0.0, -50.0), (20.0, 0.0, 0.0))


def test_older_and_duplicate_reports_are_dropped_a_reboot_is_not() -> None:
    s = VehicleState(system_id=1)
    for t, (ms, n) in enumerate([(1000, 0.0), (1200, 4.0), (1100, 2.0), (1200, 4.0), (1300, 6.0)]):
        s = on_position(s, _pos(ms, n), float(t))
    assert (s.time_boot_ms, s.position_ned_m[0], s.reports_dropped) == (1300, 6.0, 2)  # type: ignore[index]
    s = on_position(s, _pos(61_300, 8.0), 5.0)
    s = on_position(s, _pos(200, 0.0), 10.0)  # 61 s back: the autopilot rebooted, its clock restarted
    assert s.time_boot_ms == 200 and s.reports_dropped == 2


def test_the_track_is_in_vehicle_time_and_order_whatever_the_arrival_order() -> None:
    from companion.service import CompanionService, ServiceConfig
    from companion.service._sdnotify import SdNotifier

    svc = CompanionService(ServiceConfig(endpoint="udpin:127.0.0.1:0"), notifier=SdNotifier(None))
    m = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    ap = ("127.0.0.1", 14580)

    def frame(msg: object) -> bytes:
        data = msg.pack(m)  # type: ignore[attr-defined]
        m.seq = (m.seq + 1) % 256
        return bytes(data)

    svc._on_bytes(frame(mavlink.MAVLink_heartbeat_message(1, 12, 0x9D, 4 << 16 | 3 << 24, 4, 3)), ap)
    for ms in (5000, 5200, 5100, 5200, 5300, 5250, 5400):  # reordered and duplicated by the link
        svc._on_bytes(frame(mavlink.MAVLink_local_position_ned_message(ms, ms / 100.0, 0, -50, 20, 0, 0)), ap)
    assert [t for t, *_ in svc.track] == [5.0, 5.2, 5.3, 5.4]
    assert [n for _, n, *_ in svc.track] == [50.0, 52.0, 53.0, 54.0]
    assert svc.core.vehicle.reports_dropped == 3


@pytest.mark.parametrize(
    ("sig", "said"), [(signal.SIGHUP, "SIGHUP: stopping"), (signal.SIGINT, "SIGINT (Ctrl-C): stopping")]
)
def test_sighup_and_sigint_take_the_graceful_path(sig: int, said: str) -> None:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "companion",
            "run",
            "--endpoint",
            "udpin:127.0.0.1:0",
            "--planner",
            "companion.baselines:plan_dubins",
            "--record",
            "",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stderr is not None
        deadline = time.monotonic() + 30.0
        lines: list[str] = []
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            lines.append(line)
            if "open, speedup" in line or not line:
                break
        assert any("open, speedup" in x for x in lines), lines
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert said in err and "Traceback" not in err
