"""Start ``sitl-bridge sim`` as a real subprocess on free loopback ports and wait for its ready line.

    from tests.sim_helpers import running_sim
    with running_sim(flavor="px4", vehicle="plane", speedup=10, limits=DEFAULT_THESIS_LIMITS) as sim:
        sim.port          # the udpin port the simulator listens on: connect a client with udpout:127.0.0.1:PORT
        sim.client_port   # (with client_listens=True) a free port the sim sends to (udpout): the client binds it

The simulator is stopped with SIGTERM on exit (and killed if it does not stop within 5 s).

:class:`Pair` wires a pymavlink client to the pure :class:`~sitl_bridge.autopilot.Autopilot` in memory (no
sockets, time advanced by hand) for protocol and behaviour tests.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion.dynamics import VehicleLimits
from sitl_bridge.autopilot import Autopilot, AutopilotConfig
from sitl_bridge.vehicle import VehicleConfig, default_limits

__all__ = ["NAN", "Pair", "RunningSim", "free_udp_port", "running_sim"]

NAN = math.nan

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
    lockstep: bool = False,
) -> Iterator[RunningSim]:
    """Run ``python -m sitl_bridge sim`` with a udpin endpoint on a free port (and/or a udpout to a client).

    ``client_listens=True`` adds ``--endpoint udpout:127.0.0.1:<client_port>`` (a free port unless given) for a
    client such as MAVSDK that listens (``udpin://127.0.0.1:<client_port>``).
    """
    args = [
        sys.executable,
        "-m",
        "sitl_bridge",
        "sim",
        "--flavor",
        flavor,
        "--vehicle",
        vehicle,
        "--speedup",
        repr(float(speedup)),
        "--seed",
        str(seed),
    ]
    if lockstep:  # the simulator waits for a lockstep follower (a companion) before time moves
        args += ["--lockstep"]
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
    proc = subprocess.Popen(
        args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    stderr_lines: list[str] = []
    pumps = [threading.Thread(target=_pump, args=(proc.stderr, stderr_lines), daemon=True)]
    pumps[0].start()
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
            raise RuntimeError(
                f"sitl-bridge sim did not get ready: rc={proc.returncode} "
                f"stdout={line!r} stderr={' | '.join(stderr_lines[-5:])}"
            )
        stdout_lines: list[str] = []
        pumps.append(threading.Thread(target=_pump, args=(proc.stdout, stdout_lines), daemon=True))
        pumps[-1].start()
        endpoints = m.group(1).split(",")
        port = next((int(e.rsplit(":", 1)[1]) for e in endpoints if e.startswith("udpin:")), None)
        yield RunningSim(
            proc=proc,
            ready_line=line.strip(),
            port=port,
            client_port=client_port,
            endpoints=endpoints,
            stderr_lines=stderr_lines,
            stdout_lines=stdout_lines,
        )
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for pump in pumps:
            pump.join(timeout=2.0)
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()
        tmpdir.cleanup()


class Pair:
    """``send`` frames to the autopilot (whole, byte by byte or with junk between), ``run`` time, read replies."""

    def __init__(
        self,
        flavor: str = "px4",
        vehicle: str = "copter",
        *,
        limits: VehicleLimits | None = None,
        sysid: int = 1,
        seed: int = 0,
        response: str = "autopilot",
        **vehicle_kwargs: object,
    ) -> None:
        vcfg = VehicleConfig(kind=vehicle, limits=limits or default_limits(vehicle), **vehicle_kwargs)  # type: ignore[arg-type]
        self.ap = Autopilot(
            AutopilotConfig(
                flavor=flavor,
                vehicle=vcfg,
                system_id=sysid,
                seed=seed,  # type: ignore[arg-type]
                response=response,
            )
        )  # type: ignore[arg-type]
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.parser = mavlink.MAVLink(None)
        self.t = 0.0
        self.received: list = []
        self.ap.advance(0.0)
        self.collect()

    def collect(self) -> list:
        new = []
        for frame in self.ap.data_to_send():
            new += self.parser.parse_buffer(frame) or []
        self.received += new
        return new

    def feed(self, data: bytes) -> list:
        self.ap.receive(data, self.t)
        return self.collect()

    def send(self, msg, *, how: str = "whole") -> list:
        data = msg.pack(self.mav)
        if how == "whole":
            return self.feed(data)
        if how == "bytes":
            out = []
            for b in data:
                out += self.feed(bytes([b]))
            return out
        if how == "junk":
            return self.feed(b"\x00\x01junk\x55\xaa" + data + b"\x13\x37")
        raise ValueError(how)

    def run(self, duration_s: float, *, every_s: float = 0.05, each: Callable[[float], None] | None = None) -> None:
        """Advance time by ``duration_s``, calling ``each(t)`` every ``every_s`` (e.g. to stream setpoints)."""
        end = self.t + duration_s
        while self.t < end - 1e-9:
            self.t = min(end, self.t + every_s)
            if each is not None:
                each(self.t)
            self.ap.advance(self.t)
            self.collect()

    def since(self, start: int, kind: str) -> list:
        return [m for m in self.received[start:] if m.get_type() == kind]

    def command(self, command: int, *params: float, how: str = "whole", target: int = 1) -> object | None:
        p = list(params) + [0.0] * (7 - len(params))
        new = self.send(mavlink.MAVLink_command_long_message(target, 1, command, 0, *p), how=how)
        acks = [m for m in new if m.get_type() == "COMMAND_ACK" and m.command == command]
        return acks[-1] if acks else None

    def result(self, command: int, *params: float, **kw) -> int | None:
        ack = self.command(command, *params, **kw)
        return None if ack is None else int(ack.result)  # type: ignore[attr-defined]

    def texts(self, start: int = 0) -> list[str]:
        """STATUSTEXT texts, PX4's chunks (same ``id``, ``chunk_seq`` 1, 2, ...) joined back into one."""
        out: list[str] = []
        last_id = None
        for m in self.since(start, "STATUSTEXT"):
            if m.chunk_seq > 0 and out and m.id == last_id:
                out[-1] += m.text
            else:
                out.append(m.text)
            last_id = m.id
        return out

    def setpoint(
        self,
        *,
        pos=None,
        vel=None,
        acc=None,
        frame: int = mavlink.MAV_FRAME_LOCAL_NED,
        yaw: float | None = None,
        target: int = 1,
        how: str = "whole",
    ) -> list:
        mask = 0
        if pos is None:
            mask |= 0b111
            pos = (0.0, 0.0, 0.0)
        if vel is None:
            mask |= 0b111000
            vel = (0.0, 0.0, 0.0)
        if acc is None:
            mask |= 0b111000000
            acc = (0.0, 0.0, 0.0)
        if yaw is None:
            mask |= 1024
            yaw = 0.0
        mask |= 2048
        msg = mavlink.MAVLink_set_position_target_local_ned_message(
            int(self.t * 1000), target, 1, frame, mask, *pos, *vel, *acc, yaw, 0.0
        )
        return self.send(msg, how=how)

    # common sequences
    def px4_airborne(self, alt_m: float = 50.0) -> None:
        assert self.result(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
        home_alt = self.ap.home.alt_m
        assert self.result(mavlink.MAV_CMD_NAV_TAKEOFF, NAN, 0, 0, NAN, NAN, NAN, home_alt + alt_m) == 0
        for _ in range(200):
            self.run(1.0)
            if self.ap.mode == "AUTO.LOITER":
                break
        assert self.ap.mode == "AUTO.LOITER"
        assert abs(self.ap.state.altitude_m - alt_m) < 1.5


async def loiter_round_home(fl: Any) -> None:
    """Ask the simulated autopilot itself (system 1) for its DO_ORBIT round home, ccw at the demo's radius and
    speed (centre and altitude local NED), and wait until the vehicle is on that circle: the set-up of the
    lockstep flights before the companion is asked for a transfer."""
    from companion.service.demo import ALTITUDE_M, R_M, SPEED, wait_on_circle

    await fl.gcs.command_ok(
        1,
        mavlink.MAV_CMD_DO_ORBIT,
        (-R_M, SPEED, 0, 0, 0, 0, -ALTITUDE_M),
        frame=mavlink.MAV_FRAME_LOCAL_NED,
        x=0,
        y=0,
        peers=fl.sim,
    )
    await wait_on_circle(fl, (0.0, 0.0), R_M, SPEED)
