"""The fault-injecting MAVLink relay: a thin asyncio shell around :mod:`sitl_bridge._relay_core`.

The shell owns the two endpoints' sockets and one timer; every decision (loss, delay, jitter, duplication,
reordering, corruption, outages) and every counter of it lives in the pure core. Time for the core is
``loop.time() - started_at_s``, so outage windows count from :meth:`Relay.start`; with ``lockstep=True`` (a
simulator in lockstep on one side) it is the simulation time of the last lockstep tick that passed, and the
ticks and acks themselves pass untouched (they are the simulation's coupling, not radio traffic).

Endpoints use pymavlink's spelling:

``udpin:HOST:PORT`` (alias ``udp:``)
    bind and listen; the peer is whoever sent the latest datagram (nothing can go out before it spoke).
    PORT 0 picks a free port: read it back with :meth:`Relay.local_address` or :meth:`Relay.endpoint_text`.
``udpout:HOST:PORT``
    send to a listener at HOST:PORT (from an ephemeral port) and accept its replies.
``tcp:HOST:PORT``
    connect to a TCP server (ArduPilot SITL serves 5760), retrying every ``DEFAULT_TCP_RETRY_S`` while down.
``tcpin:HOST:PORT``
    listen for one TCP client; a new client replaces the previous one.

Frames that come due while the other side has no peer (udpin before its first datagram, TCP not connected)
are counted as ``undeliverable``. Frames still queued at :meth:`Relay.stop` are discarded.

Example::

    async with Relay("udpin:127.0.0.1:0", "udpout:127.0.0.1:14540", FaultConfig(loss_p=0.1, seed=3)) as relay:
        port = relay.local_address("a")[1]
        ...
        print(relay.stats.a_to_b.dropped_loss)
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import ipaddress
import socket
from collections.abc import Callable, Coroutine
from dataclasses import dataclass
from typing import Any, Literal

from companion.errors import LinkError
from sitl_bridge._lockstep import TICK_MSG_ID, decode_lockstep, lockstep_msgid
from sitl_bridge._relay_core import (
    Chunk,
    FaultConfig,
    FrameSplitter,
    Lane,
    LaneStats,
    Outage,
    RelayCore,
    split_datagram,
)

__all__ = [
    "DEFAULT_TCP_RETRY_S",
    "Endpoint",
    "FaultConfig",
    "LaneStats",
    "Outage",
    "Relay",
    "RelayStats",
    "format_stats",
    "parse_endpoint",
]

DEFAULT_TCP_RETRY_S = 0.5
MAX_WATCHED_TIMES = 200_000
MAX_TCP_WRITE_BUFFER_BYTES = 1 << 20

EndpointKind = Literal["udpin", "udpout", "tcp", "tcpin"]
Side = Literal["a", "b"]
_KIND_ALIASES: dict[str, EndpointKind] = {
    "udpin": "udpin",
    "udp": "udpin",
    "udpout": "udpout",
    "tcp": "tcp",
    "tcpin": "tcpin",
}


@dataclass(frozen=True, slots=True)
class Endpoint:
    """One side of the relay, e.g. ``Endpoint("udpin", "127.0.0.1", 14550)``."""

    kind: EndpointKind
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"

    @property
    def listens(self) -> bool:
        return self.kind in ("udpin", "tcpin")


def parse_endpoint(text: str, field: str = "endpoint") -> Endpoint:
    """Any spelling :mod:`companion.endpoints` accepts, of the kinds a relay opens (udpin, udpout, tcp, tcpin);
    raises :class:`ConfigError` naming ``field`` when it is malformed."""
    from companion.endpoints import parse_endpoint as parse_any

    ep = parse_any(text, field=field, allow=("udpin", "udpout", "tcp", "tcpin"))
    return Endpoint(ep.kind, ep.host, ep.port)  # type: ignore[arg-type]


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True, slots=True)
class RelayStats:
    """Counters of both directions. ``sent`` and ``undeliverable`` are the shell's, the rest the core's."""

    a_to_b: LaneStats
    b_to_a: LaneStats


def format_stats(stats: RelayStats) -> list[str]:
    """One line per direction: ``a->b received=... delivered=... ...``."""
    lines = []
    for label, lane in (("a->b", stats.a_to_b), ("b->a", stats.b_to_a)):
        values = " ".join(f"{f.name}={getattr(lane, f.name)}" for f in dataclasses.fields(lane))
        lines.append(f"{label} {values}")
    return lines


# ---------------------------------------------------------------------------------------------------------
# transports: each turns bytes from the wire into Chunks and sends bytes to its current peer


ChunkSink = Callable[[list[Chunk]], None]


class _Transport:
    endpoint: Endpoint

    async def open(self) -> None:
        raise NotImplementedError

    def send(self, data: bytes) -> bool:
        raise NotImplementedError

    def local_address(self) -> tuple[str, int]:
        raise NotImplementedError

    async def close(self) -> None:
        raise NotImplementedError


class _UdpTransport(_Transport, asyncio.DatagramProtocol):
    def __init__(self, endpoint: Endpoint, sink: ChunkSink) -> None:
        self.endpoint = endpoint
        self._sink = sink
        self._transport: asyncio.DatagramTransport | None = None
        self._peer: tuple[str, int] | None = None
        if endpoint.kind == "udpout":
            self._peer = (endpoint.host, endpoint.port)

    async def open(self) -> None:
        loop = asyncio.get_running_loop()
        ep = self.endpoint
        ephemeral = ("127.0.0.1" if _is_loopback(ep.host) else "0.0.0.0", 0)
        local = (ep.host, ep.port) if ep.kind == "udpin" else ephemeral
        transport, _ = await loop.create_datagram_endpoint(lambda: self, local_addr=local, family=socket.AF_INET)
        self._transport = transport

    # DatagramProtocol
    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        if self.endpoint.kind == "udpin":
            self._peer = addr
        self._sink(split_datagram(data))

    def error_received(self, exc: Exception) -> None:
        pass  # e.g. ICMP port unreachable from a udpout target that is not up yet

    def send(self, data: bytes) -> bool:
        if self._transport is None or self._peer is None or self._transport.is_closing():
            return False
        self._transport.sendto(data, self._peer)
        return True

    def local_address(self) -> tuple[str, int]:
        assert self._transport is not None
        host, port = self._transport.get_extra_info("sockname")[:2]
        return host, port

    async def close(self) -> None:
        if self._transport is not None:
            self._transport.close()


class _TcpTransport(_Transport):
    def __init__(self, endpoint: Endpoint, sink: ChunkSink, retry_s: float) -> None:
        self.endpoint = endpoint
        self._sink = sink
        self._retry_s = retry_s
        self._writer: asyncio.StreamWriter | None = None
        self._server: asyncio.Server | None = None
        self._tasks: set[asyncio.Task[None]] = set()
        self._closing = False

    async def open(self) -> None:
        ep = self.endpoint
        if ep.kind == "tcpin":
            self._server = await asyncio.start_server(self._on_client, ep.host, ep.port, family=socket.AF_INET)
        else:
            self._spawn(self._connect_loop())

    def _spawn(self, coro: Coroutine[Any, Any, None]) -> None:
        task = asyncio.create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _connect_loop(self) -> None:
        ep = self.endpoint
        while not self._closing:
            try:
                reader, writer = await asyncio.open_connection(ep.host, ep.port)
            except OSError:
                await asyncio.sleep(self._retry_s)
                continue
            await self._serve(reader, writer)
            await asyncio.sleep(self._retry_s)  # the server hung up: do not spin on connect/close

    async def _on_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:  # tracked so that close() can wait for it
            self._tasks.add(task)  # type: ignore[arg-type]
            task.add_done_callback(self._tasks.discard)  # type: ignore[arg-type]
        if self._closing:
            writer.close()
            return
        await self._serve(reader, writer)

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        old, self._writer = self._writer, writer
        if old is not None:
            old.close()
        sock = writer.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        splitter = FrameSplitter()
        try:
            while data := await reader.read(65536):
                self._sink(splitter.feed(data))
        except OSError:
            pass
        finally:
            self._sink(splitter.flush())
            if self._writer is writer:
                self._writer = None
            writer.close()

    def send(self, data: bytes) -> bool:
        w = self._writer
        if w is None or w.is_closing() or w.transport.get_write_buffer_size() > MAX_TCP_WRITE_BUFFER_BYTES:
            return False
        w.write(data)
        return True

    def local_address(self) -> tuple[str, int]:
        if self._server is not None:
            host, port = self._server.sockets[0].getsockname()[:2]
            return host, port
        if self._writer is not None:
            host, port = self._writer.get_extra_info("sockname")[:2]
            return host, port
        return ("", 0)

    async def close(self) -> None:
        self._closing = True
        if self._server is not None:
            self._server.close()
        if self._writer is not None:
            self._writer.close()
        for task in list(self._tasks):
            task.cancel()
        for task in list(self._tasks):
            with contextlib.suppress(asyncio.CancelledError):
                await task
        if self._server is not None:
            await self._server.wait_closed()


# ---------------------------------------------------------------------------------------------------------
# the relay


class Relay:
    """Forward MAVLink frames both ways between endpoints ``a`` and ``b`` through a seeded fault model."""

    def __init__(
        self,
        a: str | Endpoint,
        b: str | Endpoint,
        faults: FaultConfig | None = None,
        *,
        tcp_retry_s: float = DEFAULT_TCP_RETRY_S,
        lockstep: bool = False,
    ) -> None:
        self._endpoints: dict[Side, Endpoint] = {
            "a": a if isinstance(a, Endpoint) else parse_endpoint(a, "a"),
            "b": b if isinstance(b, Endpoint) else parse_endpoint(b, "b"),
        }
        self.faults = faults if faults is not None else FaultConfig()
        self._core = RelayCore(self.faults)
        self._tcp_retry_s = tcp_retry_s
        #: Lockstep (a ``sitl-bridge sim --lockstep`` on one side): the relay's clock is the simulation time of
        #: the last tick that passed, so delays, jitter, reordering holds and outages are in simulation time.
        self.lockstep = lockstep
        self._sim_t_s = 0.0
        self.lockstep_frames = 0
        #: message ids whose delivery times (relay clock, s) are kept per lane, e.g. {84} for the setpoint gaps a
        #: vehicle sees (SET_POSITION_TARGET_LOCAL_NED); at most ``MAX_WATCHED_TIMES`` each, oldest dropped
        self.watch_msgids: frozenset[int] = frozenset()
        self.delivered_times: dict[tuple[Lane, int], list[float]] = {}
        #: called with (lane, frame, relay clock s) for every delivered frame of a watched id (``companion fuzz``
        #: reads the setpoints the vehicle got)
        self.on_delivered: Callable[[Lane, bytes, float], None] | None = None
        self._transports: dict[Side, _Transport] = {}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._t0 = 0.0
        self._timer: asyncio.TimerHandle | None = None
        self._timer_due_s: float | None = None
        self._shell_counts: dict[Lane, dict[str, int]] = {
            "a_to_b": {"sent": 0, "undeliverable": 0},
            "b_to_a": {"sent": 0, "undeliverable": 0},
        }

    # -- lifecycle -----------------------------------------------------------------------------------------

    async def start(self) -> None:
        """Open both endpoints; raises :class:`LinkError` when a socket cannot be opened."""
        self._loop = asyncio.get_running_loop()
        self._t0 = self._loop.time()
        sides: tuple[tuple[Side, Lane], ...] = (("a", "a_to_b"), ("b", "b_to_a"))
        try:
            for side, lane in sides:
                transport = self._make_transport(side, lane)
                self._transports[side] = transport
                await transport.open()
        except OSError as exc:
            await self.stop()
            raise LinkError(f"cannot open relay endpoint: {exc}") from exc

    async def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        for transport in self._transports.values():
            await transport.close()

    async def __aenter__(self) -> Relay:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    # -- introspection -------------------------------------------------------------------------------------

    @property
    def started_at_s(self) -> float:
        """``loop.time()`` at :meth:`start`: the origin of outage windows."""
        return self._t0

    def endpoint(self, side: Side) -> Endpoint:
        return self._endpoints[side]

    def local_address(self, side: Side) -> tuple[str, int]:
        """The local (host, port) of ``side``'s socket (for listeners, the port actually bound)."""
        return self._transports[side].local_address()

    def endpoint_text(self, side: Side) -> str:
        """The endpoint as given, with a listener's port 0 replaced by the port actually bound."""
        ep = self._endpoints[side]
        if ep.listens:
            return str(Endpoint(ep.kind, ep.host, self.local_address(side)[1]))
        return str(ep)

    @property
    def stats(self) -> RelayStats:
        def lane(name: Lane) -> LaneStats:
            return dataclasses.replace(self._core.stats(name), **self._shell_counts[name])

        return RelayStats(a_to_b=lane("a_to_b"), b_to_a=lane("b_to_a"))

    # -- the pump ------------------------------------------------------------------------------------------

    def _make_transport(self, side: Side, lane: Lane) -> _Transport:
        ep = self._endpoints[side]

        def sink(chunks: list[Chunk]) -> None:
            self._on_chunks(lane, chunks)

        if ep.kind in ("udpin", "udpout"):
            return _UdpTransport(ep, sink)
        return _TcpTransport(ep, sink, self._tcp_retry_s)

    def _now_s(self) -> float:
        if self.lockstep:
            return self._sim_t_s
        assert self._loop is not None
        return self._loop.time() - self._t0

    def _on_chunks(self, lane: Lane, chunks: list[Chunk]) -> None:
        if not chunks:
            return
        now_s = self._now_s()
        for chunk in chunks:
            if self.lockstep and chunk.is_frame and self._lockstep_frame(lane, chunk):
                now_s = self._now_s()
                continue
            self._core.push(lane, chunk, now_s)
        self._pump(now_s)

    def _lockstep_frame(self, lane: Lane, chunk: Chunk) -> bool:
        """A tick or ack is the simulation's own coupling, not radio traffic: it passes untouched and in order.

        A tick first moves the relay's clock and delivers everything due by then (both ways), then goes on; so
        a frame delayed by D reaches the other side with the first tick at or after its send time + D.
        """
        msgid = lockstep_msgid(chunk.data)
        if msgid is None:
            return False
        if msgid == TICK_MSG_ID:
            msg = decode_lockstep(chunk.data)
            if msg is not None:
                self._sim_t_s = max(self._sim_t_s, int(msg.time_usec) * 1e-6)
                self._pump(self._sim_t_s)
        self.lockstep_frames += 1
        target = self._transports["b" if lane == "a_to_b" else "a"]
        target.send(chunk.data)
        return True

    def _pump(self, now_s: float) -> None:
        for d in self._core.pop_due(now_s):
            target = self._transports["b" if d.lane == "a_to_b" else "a"]
            ok = target.send(d.data)
            self._shell_counts[d.lane]["sent" if ok else "undeliverable"] += 1
            if ok and self.watch_msgids:
                self._watch(d.lane, d.data, now_s)
        self._arm()

    def _watch(self, lane: Lane, data: bytes, now_s: float) -> None:
        msgid = (
            data[7] | (data[8] << 8) | (data[9] << 16)
            if len(data) > 10 and data[0] == 0xFD
            else (data[5] if len(data) > 6 and data[0] == 0xFE else -1)
        )
        if msgid in self.watch_msgids:
            times = self.delivered_times.setdefault((lane, msgid), [])
            times.append(now_s)
            if len(times) > MAX_WATCHED_TIMES:
                del times[: len(times) - MAX_WATCHED_TIMES]
            if self.on_delivered is not None:
                self.on_delivered(lane, data, now_s)

    def inject(self, side: Side, data: bytes) -> bool:
        """Send ``data`` out of ``side``'s socket as it is, past the fault model (``companion fuzz``: frames
        that reach the companion from the autopilot's own address). False if that side has no peer yet."""
        return self._transports[side].send(data)

    def add_outage(self, start_s: float, length_s: float) -> None:
        """Take the link down from ``start_s`` (relay clock) for ``length_s`` as well (e.g. mid-transfer)."""
        cfg = self._core.config
        self._core.config = dataclasses.replace(cfg, outages=(*cfg.outages, Outage(start_s, length_s)))
        self.faults = self._core.config

    @property
    def now_s(self) -> float:
        """The relay's clock: seconds since start, or the simulation time in lockstep."""
        return self._now_s()

    def _arm(self) -> None:
        if self.lockstep:  # due times are simulation times: the ticks pump the queue
            return
        due_s = self._core.next_due_s()
        if due_s == self._timer_due_s and self._timer is not None:
            return
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        self._timer_due_s = due_s
        if due_s is not None:
            assert self._loop is not None
            self._timer = self._loop.call_at(self._t0 + due_s, self._on_timer, due_s)

    def _on_timer(self, due_s: float) -> None:
        self._timer = None
        self._timer_due_s = None
        self._pump(max(self._now_s(), due_s))
