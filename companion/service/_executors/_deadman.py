"""The companion-side watchdog for ArduPlane's heading mode, which has no timeout of its own.

ArduPlane holds a GUIDED_CHANGE_HEADING course until DO_REPOSITION, heading type 2 or a mode change
(``ArduPlane/mode_guided.cpp`` @04d54d3, ``ModeGuided::update`` :30: nothing ages ``target_heading_type``). A
companion that dies mid-transfer would leave the aircraft flying its last course for ever. So while the service streams heading
commands, a separate small process (this module, ``python -m companion.service._executors._deadman``) holds the
bytes of the release (heading type 2, so GUIDED falls back to loitering round the safe point the executor's
DO_REPOSITION set) and the addresses of the autopilot, and sends them when the service stops kicking it: its
stdin closes (the service process died, was killed, or systemd's watchdog killed a stalled loop) or no ``kick``
line came for ``timeout_s`` wall seconds (a live but stalled event loop).

Protocol on its stdin, one line each: ``arm HEX HOST:PORT[,HOST:PORT...]`` (the frames to send, hex, and where),
``kick``, ``disarm``, ``quit``. It sends the frames three times, 0.1 s apart, then exits. UDP links only (a
serial port or a TCP connection is held by the service process itself; for those the systemd unit's
``ExecStopPost`` is the place, see docs/service.md).

:class:`DeadmanCore` is the pure decision (lines and time in, "fire" out); :class:`Deadman` is the service's
handle (spawns the process, arms, kicks, disarms); :func:`main` is the process.
"""

from __future__ import annotations

import argparse
import contextlib
import select
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, replace
from typing import IO, Any

__all__ = ["Deadman", "DeadmanCore", "main"]

DEFAULT_TIMEOUT_S = 1.5
_KICK_EVERY_S = 0.2
_REPEATS = 3


@dataclass(frozen=True, slots=True)
class DeadmanCore:
    """Armed with frames and peers, it fires when kicks stop (wall seconds) or the parent goes away."""

    timeout_s: float = DEFAULT_TIMEOUT_S
    frames: bytes = b""
    peers: tuple[tuple[str, int], ...] = ()
    last_kick_s: float = 0.0
    armed: bool = False

    def on_line(self, line: str, now_s: float) -> DeadmanCore:
        word, _, rest = line.strip().partition(" ")
        if word == "arm":
            hexdata, _, peers = rest.partition(" ")
            addrs = tuple(_addr(p) for p in peers.split(",") if p)
            return replace(self, frames=bytes.fromhex(hexdata), peers=addrs, armed=bool(addrs), last_kick_s=now_s)
        if word == "kick":
            return replace(self, last_kick_s=now_s)
        if word == "disarm":
            return replace(self, armed=False)
        return self

    def should_fire(self, now_s: float, *, parent_gone: bool) -> bool:
        return self.armed and (parent_gone or now_s - self.last_kick_s > self.timeout_s)


def _addr(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host, int(port)


def _fire(core: DeadmanCore) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for i in range(_REPEATS):
            for addr in core.peers:
                with contextlib.suppress(OSError):
                    s.sendto(core.frames, addr)
            if i + 1 < _REPEATS:
                time.sleep(0.1)


def run(stdin: IO[str], timeout_s: float) -> bool:
    """The process loop; returns True if it fired."""
    core = DeadmanCore(timeout_s=timeout_s)
    while True:
        now = time.monotonic()
        ready, _, _ = select.select([stdin], [], [], 0.05)
        gone = False
        if ready:
            line = stdin.readline()
            if not line:
                gone = True
            elif line.strip() == "quit":
                return False
            else:
                core = core.on_line(line, now)
        if core.should_fire(time.monotonic(), parent_gone=gone):
            _fire(core)
            return True
        if gone:
            return False


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m companion.service._executors._deadman")
    ap.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S, help="wall seconds without a kick")
    args = ap.parse_args(argv)
    fired = run(sys.stdin, args.timeout)
    if fired:
        print("companion deadman: service gone, released the autopilot's heading mode", file=sys.stderr)
    return 0


class Deadman:
    """The service's handle on the watchdog process (started on first need; one per service)."""

    def __init__(self, *, timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        self.timeout_s = timeout_s
        self.proc: subprocess.Popen[str] | None = None
        self.armed = False
        self._last_kick = -1e9
        self.unsupported_reason = ""

    def _send(self, line: str) -> bool:
        if self.proc is None or self.proc.poll() is not None or self.proc.stdin is None:
            self.proc = subprocess.Popen(
                # -c, not -m: the package imports this module, and runpy warns when a module runs as __main__
                # after its package already imported it
                [
                    sys.executable,
                    "-c",
                    "import sys; from companion.service._executors._deadman import main; sys.exit(main(sys.argv[1:]))",
                    "--timeout",
                    repr(self.timeout_s),
                ],
                stdin=subprocess.PIPE,
                stdout=subprocess.DEVNULL,
                stderr=None,
                text=True,
            )
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.write(line + "\n")
            self.proc.stdin.flush()
            return True
        except (BrokenPipeError, OSError):
            return False

    def update(self, *, wanted: bool, frames: Any = None, peers: tuple[tuple[str, int], ...] = ()) -> None:
        """Call every setpoint tick: ``wanted`` while heading commands are streamed; ``frames`` (bytes) are the
        release to send if the service dies, ``peers`` the autopilot's UDP addresses."""
        if wanted and not self.armed:
            if not peers:
                self.unsupported_reason = "no UDP peer to release the autopilot from a separate process"
                return
            self.armed = self._send(f"arm {bytes(frames).hex()} {','.join(f'{h}:{p}' for h, p in peers)}")
            self._last_kick = time.monotonic()
        elif wanted:
            now = time.monotonic()
            if now - self._last_kick >= _KICK_EVERY_S:
                self._last_kick = now
                self.armed = self._send("kick")
        elif self.armed:
            self._send("disarm")
            self.armed = False

    def close(self) -> None:
        """A clean exit: the service released the autopilot itself; the watchdog leaves quietly."""
        if self.proc is None:
            return
        with contextlib.suppress(BrokenPipeError, OSError):
            if self.proc.stdin is not None:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.close()
        try:
            self.proc.wait(1.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.proc = None
        self.armed = False


if __name__ == "__main__":
    raise SystemExit(main())
