"""A hostile neighbour on the link (issue 11's table), run as its own process so that it does not share our loop.

    python tests/_attacker.py KIND HOST PORT SECONDS

KIND: ``none`` (nothing: the baseline), ``ff`` (a truncated MAVLink 2 header, 20/s), ``junk`` (random and
truncated frames, about 900/s), ``ports16`` (one-byte datagrams from 16 source ports in turn, 2000/s), ``orbit``
(unauthorised DO_ORBIT, 20,000/s), ``spoof`` (HEARTBEAT in LOITER, COMMAND_ACK and HOME_POSITION claiming to be
the autopilot, 20/s each), ``claim255`` (DO_ORBIT, FOLLOW_TARGET and stop claiming system id 255, 20/s). Prints what it sent
and how many datagrams came back, as ``sent=N received=M``. SIGTERM ends the attack early (the test that
stops it once it has seen enough setpoints go out under attack), with the same report.
"""

from __future__ import annotations

import contextlib
import random
import signal
import socket
import sys
import time

from pymavlink.dialects.v20 import common as mavlink


def _frames(kind: str) -> list[bytes]:
    if kind == "orbit":
        m = mavlink.MAVLink(None, srcSystem=42, srcComponent=190)
        return [mavlink.MAVLink_command_long_message(1, 191, 34, 0, 500, 20, 0, 0, 47.4, 8.6, 100).pack(m)]
    if kind == "claim255":
        m = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        out = []
        for i in range(3):
            m.seq = i
            out.append(
                mavlink.MAVLink_command_int_message(1, 191, 1, 34, 0, 0, 500, 20, 0, 0, 30_000_000, 0, -100).pack(m)
            )
        out.append(
            mavlink.MAVLink_follow_target_message(
                0, 3, 474_000_000, 86_000_000, 500, [0, 0, 0], [0, 0, 0], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0], 0
            ).pack(m)
        )
        out.append(mavlink.MAVLink_command_long_message(1, 191, 193, 0, 0, 0, 0, 0, 0, 0, 0).pack(m))
        return out
    if kind == "spoof":
        m = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        loiter = (4 << 16) | (3 << 24)
        return [
            mavlink.MAVLink_heartbeat_message(1, 12, 0x9D, loiter, 4, 3).pack(m),
            mavlink.MAVLink_command_ack_message(176, 0, 0, 0, 42, 190).pack(m),
            mavlink.MAVLink_home_position_message(100_000_000, 100_000_000, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0).pack(m),
        ]
    return []


def main() -> int:
    kind, host, port, seconds = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
    dest = (host, port)
    rng = random.Random(11)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(16 if kind == "ports16" else 1)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
    frames = _frames(kind)
    rate = (
        {"ff": 20.0, "junk": 900.0, "ports16": 2000.0, "orbit": 20_000.0, "spoof": 60.0, "claim255": 100.0}[kind]
        if kind != "none"
        else 0.0
    )
    sent = received = 0
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds and not stop:
        if kind == "none":  # the baseline: the same measurement with nobody attacking
            time.sleep(0.05)
            continue
        behind = rate * (time.monotonic() - t0) - sent  # datagrams owed to keep the rate
        if behind < 1.0:
            time.sleep(min(0.005, (1.0 - behind) / rate))
            continue
        if kind == "ff":
            data = b"\xfd\xff"
        elif kind == "junk":
            if rng.random() < 0.5:
                data = rng.randbytes(rng.randint(1, 280))
            else:
                good = mavlink.MAVLink_heartbeat_message(1, 12, 0, 0, 4, 3).pack(mavlink.MAVLink(None, 1, 1))
                data = good[: rng.randint(1, len(good) - 1)]
        elif kind == "ports16":
            data = b"\x00"
        else:
            data = frames[sent % len(frames)]
        with contextlib.suppress(BlockingIOError, OSError):
            socks[sent % len(socks)].sendto(data, dest)
        sent += 1
        if sent % 16 == 0:
            for s in socks:
                try:
                    while s.recv(4096):
                        received += 1
                except (BlockingIOError, OSError):
                    pass
    time.sleep(0.3)
    for s in socks:
        try:
            while s.recv(4096):
                received += 1
        except (BlockingIOError, OSError):
            pass
    print(f"sent={sent} received={received} seconds={time.monotonic() - t0:.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
