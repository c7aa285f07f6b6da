"""The companion-side watchdog for ArduPlane's heading mode (which has no timeout): the pure decision, and the
real process releasing the autopilot over UDP when the service goes away."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

from companion.service._executors._deadman import Deadman, DeadmanCore


def test_fires_only_when_armed_and_the_kicks_stop_or_the_parent_goes() -> None:
    core = DeadmanCore(timeout_s=1.0)
    assert not core.should_fire(100.0, parent_gone=True)  # never armed: nothing to release
    armed = core.on_line("arm 0a0b 127.0.0.1:14550,10.0.0.2:5", 10.0)
    assert armed.frames == b"\x0a\x0b" and armed.peers == (("127.0.0.1", 14550), ("10.0.0.2", 5))
    assert not armed.should_fire(10.9, parent_gone=False)
    assert armed.should_fire(11.1, parent_gone=False)  # no kick for more than the timeout
    kicked = armed.on_line("kick", 10.8)
    assert not kicked.should_fire(11.7, parent_gone=False)
    assert kicked.should_fire(11.7, parent_gone=True)  # stdin closed: the service died
    assert not kicked.on_line("disarm", 11.0).should_fire(20.0, parent_gone=True)


def _listener() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(10.0)
    return s


def test_the_process_releases_the_autopilot_when_its_parent_dies() -> None:
    with _listener() as sock:
        port = sock.getsockname()[1]
        proc = subprocess.Popen(
            [sys.executable, "-m", "companion.service._executors._deadman", "--timeout", "30"],
            stdin=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert proc.stdin is not None
        proc.stdin.write(f"arm cafe 127.0.0.1:{port}\nkick\n")
        proc.stdin.flush()
        proc.stdin.close()  # what the kernel does to the pipe when the service is killed
        data, _ = sock.recvfrom(100)
        assert data == b"\xca\xfe"
        assert proc.stderr is not None
        with proc.stderr:
            err = proc.stderr.read()
        assert proc.wait(10.0) == 0 and "released" in err


def test_a_clean_exit_releases_nothing() -> None:
    dm = Deadman(timeout_s=30.0)
    with _listener() as sock:
        port = sock.getsockname()[1]
        dm.update(wanted=True, frames=b"\x01", peers=(("127.0.0.1", port),))
        assert dm.armed
        dm.update(wanted=False)
        assert not dm.armed
        dm.close()
        sock.settimeout(0.5)
        t0 = time.monotonic()
        try:
            sock.recvfrom(100)
            raise AssertionError("the watchdog sent a release after a clean stop")
        except TimeoutError:
            assert time.monotonic() - t0 >= 0.4
