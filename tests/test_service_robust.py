"""`companion run` as a real process survives junk on its link and still answers requests (with a reason)."""

from __future__ import annotations

import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

COMPANION = Path(sys.executable).with_name("companion")


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_junk_and_bad_requests_do_not_crash_the_service() -> None:
    port = _free_udp_port()
    proc = subprocess.Popen(
        [str(COMPANION), "run", "--endpoint", f"udpin:127.0.0.1:{port}", "--recording", ""],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.2)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    rx = mavlink.MAVLink(None)
    rx.robust_parsing = True
    try:
        rng = random.Random(1)
        orbit_nan = gcs.command_long_encode(1, 191, 34, 0, float("nan"), 20, 0, 0, 47.0, 8.0, 100).pack(gcs)
        orbit_ok = gcs.command_int_encode(1, 191, 1, 34, 0, 0, 500, 20, 0, 0, 0, 15_000_000, -100).pack(gcs)
        acks: list[tuple[int, int]] = []
        texts: list[str] = []
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and len(acks) < 2:
            for _ in range(20):  # junk, truncated frames, a frame with a flipped byte
                sock.sendto(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))), ("127.0.0.1", port))
            sock.sendto(orbit_ok[:7], ("127.0.0.1", port))
            bad = bytearray(orbit_ok)
            bad[15] ^= 0x55
            sock.sendto(bytes(bad), ("127.0.0.1", port))
            sock.sendto(orbit_nan, ("127.0.0.1", port))
            sock.sendto(orbit_ok, ("127.0.0.1", port))
            try:
                while True:
                    for m in rx.parse_buffer(sock.recv(65536)) or []:
                        if m.get_type() == "COMMAND_ACK":
                            acks.append((m.command, m.result))
                        elif m.get_type() == "STATUSTEXT":
                            texts.append(m.text)
            except TimeoutError:
                pass
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        # the NaN radius is denied with its reason; the good one is not accepted either: no vehicle yet
        assert (34, 2) in acks and (34, 1) in acks, acks
        assert any("finite" in t for t in texts) and any("no autopilot heartbeat" in t for t in texts), texts
    finally:
        sock.close()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
