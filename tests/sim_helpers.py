"""Start ``sitl-bridge sim`` as a real subprocess on free loopback ports and wait for its ready line.

    from tests.sim_helpers import running_sim
    with running_sim(flavor="px4", vehicle="plane", speedup=10, limits=DEFAULT_THESIS_LIMITS) as sim:
        sim.port          # the udpin port the simulator listens on: connect a client with udpout:127.0.0.1:PORT
        sim.client_port   # (with client_listens=True) a free port the sim sends to (udpout): the client binds it

The simulator is stopped with SIGTERM on exit (and killed if it does not stop within 5 s).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from companion.dynamics import VehicleLimits

__all__ = ["RunningSim", "free_udp_port", "running_sim"]

_READY = re.compile(r"^sitl-bridge: ready .*endpoints=(\S+) local_ports=(\S+)")


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (bind to 0 and read it back)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class RunningSim:
    proc: subprocess.Popen[str]
    ready_line: str
    port: int | None  # the udpin port (None if the sim has no udpin endpoint)
    client_port: int | None  # the udpout destination port (None if none)
    endpoints: list[str]
    stderr_lines: list[str] = field(default_factory=list)
    stdout_lines: list[str] = field(default_factory=list)

    @property
    def udpout_url(self) -> str:
        """pymavlink address to reach the sim's udpin endpoint."""
        return f"udpout:127.0.0.1:{self.port}"


def _pump(stream, sink: list[str]) -> None:  # type: ignore[no-untyped-def]
    for line in stream:
        sink.append(line.rstrip("\n"))


@contextlib.contextmanager
def running_sim(
    *,
    flavor: str = "px4",
    vehicle: str = "plane",
    speedup: float = 1.0,
    limits: VehicleLimits | dict[str, object] | None = None,
    udpin: bool = True,
    client_listens: bool = False,
    client_port: int | None = None,
    extra_args: Sequence[str] = (),
    seed: int = 0,
    ready_timeout_s: float = 15.0,
) -> Iterator[RunningSim]:
    """Run ``python -m sitl_bridge sim`` with a udpin endpoint on a free port (and/or a udpout to a client).

    ``client_listens=True`` adds ``--endpoint udpout:127.0.0.1:<client_port>`` (a free port unless given) for a
    client such as MAVSDK that listens (``udpin://127.0.0.1:<client_port>``).
    """
    args = [sys.executable, "-m", "sitl_bridge", "sim", "--flavor", flavor, "--vehicle", vehicle,
            "--speedup", repr(float(speedup)), "--seed", str(seed)]
    if udpin:
        args += ["--endpoint", "udpin:127.0.0.1:0"]
    if client_listens or client_port is not None:
        client_port = client_port or free_udp_port()
        args += ["--endpoint", f"udpout:127.0.0.1:{client_port}"]
    tmpdir = tempfile.TemporaryDirectory(prefix="sim-helpers-")
    if limits is not None:
        data = limits.to_dict() if isinstance(limits, VehicleLimits) else dict(limits)
        path = Path(tmpdir.name) / "limits.json"
        path.write_text(json.dumps(data))
        args += ["--limits", str(path)]
    args += list(extra_args)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    stderr_lines: list[str] = []
    threading.Thread(target=_pump, args=(proc.stderr, stderr_lines), daemon=True).start()
    try:
        deadline = time.monotonic() + ready_timeout_s
        assert proc.stdout is not None
        line = ""
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            if _READY.match(line):
                break
        m = _READY.match(line)
        if m is None:
            proc.kill()
            proc.wait()
            raise RuntimeError(f"sitl-bridge sim did not get ready: rc={proc.returncode} "
                               f"stdout={line!r} stderr={' | '.join(stderr_lines[-5:])}")
        stdout_lines: list[str] = []
        threading.Thread(target=_pump, args=(proc.stdout, stdout_lines), daemon=True).start()
        endpoints = m.group(1).split(",")
        port = next((int(e.rsplit(":", 1)[1]) for e in endpoints if e.startswith("udpin:")), None)
        yield RunningSim(proc=proc, ready_line=line.strip(), port=port, client_port=client_port,
                         endpoints=endpoints, stderr_lines=stderr_lines, stdout_lines=stdout_lines)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        tmpdir.cleanup()
