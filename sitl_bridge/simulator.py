"""The thin asyncio shell around :class:`~sitl_bridge.autopilot.Autopilot`: UDP endpoints and the clock.

Endpoints use pymavlink's spelling: ``udpout:HOST:PORT`` sends to a client that listens there (as PX4 SITL does to
14540), from a socket bound to an ephemeral port that also takes the client's replies; ``udpin:HOST:PORT``
listens (port 0 picks a free one) and learns each client from its first datagram. Every frame the autopilot
sends goes to every known client on every endpoint, as through a real autopilot's MAVLink router.

Two things are routed rather than broadcast, as the real autopilots do:

- **COMMAND_ACK goes only to the command's sender** with the PX4 flavour, as real PX4 was seen to do (issue 10
  row 10: a companion beside MAVSDK and MAVProxy never saw their DO_SET_MODE acks). In PX4-Autopilot the ack is
  addressed to the sender (``MavlinkReceiver::acknowledge()``, ``src/modules/mavlink/mavlink_receiver.cpp:91-102``
  @00113a3, fills ``target_system``/``target_component`` with the command's source, ``:98-99``; commander and
  navigator do the same in ``publish_vehicle_command_ack``) and each MAVLink instance's "send command ACK" block
  in ``mavlink_main.cpp`` writes it to its own channel, whose UDP remote is the address that instance last heard
  from: the sender. ArduPilot answers on the channel the command came in on
  (``mavlink_msg_command_ack_send(chan, ...)`` in ``GCS_MAVLINK::handle_command_long_packet``,
  ``libraries/GCS_MAVLink/GCS_Common.cpp``) and every peer of that channel (a MAVProxy or mavlink-router output)
  may see it; the ArduPilot flavour keeps broadcasting.
- Each remote address is its own **link**: its own parser and receive statistics (:class:`RxStats` in
  :mod:`sitl_bridge.protocol`, PX4's loss counting); :meth:`Simulator.link_stats` reads them.

Nothing here decides anything: time comes from one :class:`~sitl_bridge.clock.Clock` (scaled real time, or a
:class:`~sitl_bridge.clock.ManualClock` in tests), and all behaviour lives in the pure core.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

from companion.errors import ConfigError
from sitl_bridge.autopilot import Autopilot, AutopilotConfig
from sitl_bridge.clock import Clock, ScaledClock
from sitl_bridge.protocol import RxStats, SimSigning
from sitl_bridge.vehicle import VehicleState

__all__ = ["MAX_PEERS_PER_ENDPOINT", "Endpoint", "Simulator", "frame_msgid"]

#: A udpin endpoint remembers at most this many clients (the oldest is forgotten first).
MAX_PEERS_PER_ENDPOINT = 16
MSG_ID_COMMAND_ACK = 77


def frame_msgid(frame: bytes) -> int:
    """The message id in a MAVLink 2 (0xFD) or 1 (0xFE) frame's header, -1 if it is neither."""
    if len(frame) >= 10 and frame[0] == 0xFD:
        return frame[7] | frame[8] << 8 | frame[9] << 16
    if len(frame) >= 6 and frame[0] == 0xFE:
        return frame[5]
    return -1


@dataclass(frozen=True, slots=True)
class Endpoint:
    kind: Literal["udpout", "udpin"]
    host: str
    port: int

    @classmethod
    def parse(cls, text: str, *, field: str = "endpoint") -> Endpoint:
        """Any UDP spelling :mod:`companion.endpoints` accepts (``udpout:HOST:PORT``, ``udpin://HOST:PORT``,
        ``udp://:PORT``, ...); raises ConfigError naming ``field``."""
        from companion.endpoints import parse_endpoint

        ep = parse_endpoint(text, field=field, allow=("udpin", "udpout"))
        return cls(ep.kind, ep.host, ep.port)  # type: ignore[arg-type]

    def __str__(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"


class _Datagrams(asyncio.DatagramProtocol):
    def __init__(self, sim: Simulator, endpoint: Endpoint) -> None:
        self.sim = sim
        self.endpoint = endpoint
        self.transport: asyncio.DatagramTransport | None = None
        self.peers: dict[tuple[str, int], None] = {}
        if endpoint.kind == "udpout":
            self.peers[(endpoint.host, endpoint.port)] = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        addr = (addr[0], addr[1])
        if addr not in self.peers:
            self.peers[addr] = None
            while len(self.peers) > MAX_PEERS_PER_ENDPOINT:
                del self.peers[next(iter(self.peers))]
        lockstep = self.sim._lockstep  # (lockstep hook: ticks and acks never reach the autopilot)
        if lockstep is not None and lockstep.intercept(data, (self, addr)):
            return
        self.sim._on_datagram(data, self, addr)

    def error_received(self, exc: Exception) -> None:
        # ICMP "port unreachable" while a udpout client is not listening yet: keep sending, as PX4 does
        self.sim.send_errors += 1

    def send(self, frame: bytes, only: tuple[str, int] | None = None) -> None:
        if self.transport is None or self.transport.is_closing():
            return
        for peer in self.peers if only is None else (only,):
            try:
                self.transport.sendto(frame, peer)
            except OSError:
                self.sim.send_errors += 1


def _send_to(token: tuple[_Datagrams, tuple[str, int]], frame: bytes) -> None:
    """Send a lockstep tick to one follower (``token`` = the socket and address its ack came from)."""
    proto, addr = token
    if proto.transport is not None and not proto.transport.is_closing():
        try:
            proto.transport.sendto(frame, addr)
        except OSError:
            proto.sim.send_errors += 1


class Simulator:
    """The simulated vehicle on real UDP sockets.

    >>> async with Simulator(config, ["udpin:127.0.0.1:0"], clock=ScaledClock(10)) as sim:  # doctest: +SKIP
    ...     port = sim.bound_ports[0]
    """

    def __init__(
        self,
        config: AutopilotConfig,
        endpoints: Sequence[Endpoint | str],
        *,
        clock: Clock | None = None,
        signing: SimSigning | None = None,
    ) -> None:
        if not endpoints:
            raise ConfigError("endpoint", "at least one endpoint is needed")
        self.endpoints = [e if isinstance(e, Endpoint) else Endpoint.parse(e) for e in endpoints]
        self.autopilot = Autopilot(config)
        if signing is not None:  # sign everything we send; with require, refuse unsigned input
            self.autopilot.codec.signing = signing
            signing.attach(self.autopilot.codec.packer)
        self.clock: Clock = clock or ScaledClock(1.0)
        self.bound_ports: list[int] = []
        self.send_errors = 0
        self.internal_errors = 0
        self._protocols: list[_Datagrams] = []
        self._task: asyncio.Task[None] | None = None
        lockstep: Any = self.clock if getattr(self.clock, "lockstep", False) else None
        self._lockstep = lockstep
        if lockstep is not None:
            lockstep.send_to = _send_to

    @property
    def state(self) -> VehicleState:
        """The truth state of the vehicle."""
        return self.autopilot.state

    @property
    def mode(self) -> str:
        return self.autopilot.mode

    @property
    def armed(self) -> bool:
        return self.autopilot.armed

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        for ep in self.endpoints:
            # udpout: an ephemeral local port on loopback, which also takes the client's replies
            local = (ep.host, ep.port) if ep.kind == "udpin" else ("127.0.0.1", 0)
            transport, proto = await loop.create_datagram_endpoint(
                functools.partial(_Datagrams, self, ep), local_addr=local
            )
            self._protocols.append(proto)
            self.bound_ports.append(int(transport.get_extra_info("sockname")[1]))
        self._task = asyncio.create_task(self._run(), name="sitl-bridge-sim")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        for proto in self._protocols:
            if proto.transport is not None:
                proto.transport.close()
        self._protocols.clear()

    async def __aenter__(self) -> Simulator:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    async def _run(self) -> None:
        while True:
            await self.clock.sleep_until(self.autopilot.next_deadline_s())
            try:
                self.autopilot.advance(self.clock.now_s())
            except Exception as exc:  # never let a bug in the core stop the vehicle's streams
                self._internal_error(exc)
            self._flush()

    def link_stats(self) -> dict[tuple[str, int], RxStats]:
        """Receive statistics per remote address (PX4's ``mavlink status`` counters)."""
        return {
            link[1]: rx for link, rx in self.autopilot.codec.links.items() if isinstance(link, tuple) and len(link) == 2
        }

    def _on_datagram(self, data: bytes, proto: _Datagrams | None = None, addr: tuple[str, int] | None = None) -> None:
        now = self.clock.now_s()
        try:
            self.autopilot.advance(now)
        except Exception as exc:
            self._internal_error(exc)
        self._flush()  # what was due anyway goes to everyone
        try:
            self.autopilot.receive(data, now, (id(proto), addr) if addr is not None else None)
        except Exception as exc:  # malformed input must never kill the simulator (issue 3, item 5)
            self._internal_error(exc)
        if proto is not None and addr is not None and self.autopilot.flavor == "px4":
            self._flush(reply_to=(proto, addr))
        else:
            self._flush()

    def _internal_error(self, exc: Exception) -> None:
        self.internal_errors += 1
        if self.internal_errors <= 10:
            print(f"sitl-bridge: internal error ({type(exc).__name__}: {exc})", file=sys.stderr, flush=True)

    def _flush(self, reply_to: tuple[_Datagrams, tuple[str, int]] | None = None) -> None:
        for frame in self.autopilot.data_to_send():
            if reply_to is not None and frame_msgid(frame) == MSG_ID_COMMAND_ACK:
                reply_to[0].send(frame, only=reply_to[1])
                continue
            for proto in self._protocols:
                proto.send(frame)
