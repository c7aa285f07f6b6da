"""Byte transports behind one small interface (the shell owns them; the core never sees a socket).

``Transport`` is: ``await start(on_bytes)``, ``send(data)`` (never blocks, never raises: a send that fails is
counted in ``send_errors``), ``send_to(data, peer)``, ``await close()``, and ``peer`` for logging. With
``start(on_bytes, peer_aware=True)`` the callback is ``on_bytes(data, peer)`` (``peer`` the remote address, or
the endpoint's name for serial/TCP/memory) and a UDP transport no longer learns peers on its own: the shell's
peer table (:mod:`companion.service._peers`) decides who is a peer (``add_peer`` / ``forget_peer``), so junk
from many source ports can never push the autopilot out. Endpoints are parsed by :mod:`companion.endpoints`
(pymavlink's, MAVProxy's and MAVSDK's spellings); the kinds:

- ``udpin``   listen on HOST:PORT; peers are learnt from what they send
- ``udpout``  send to HOST:PORT (bound to an ephemeral local port the peer replies to)
- ``tcp``     connect to a TCP server (e.g. ArduPilot SITL's 5760)
- ``tcpin``   listen for TCP clients (each client a peer of its own, e.g. mavlink-router's TCP client)
- ``serial``  a POSIX tty set raw at BAUD with the standard library's termios (no pyserial)
- ``memory``  an in-process pair for tests (:func:`memory_pair`)

OS errors are mapped to :class:`companion.errors.LinkError` here, at the boundary.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import socket
import time
from collections.abc import Callable
from typing import Protocol

from companion.endpoints import Endpoint, EndpointKind
from companion.endpoints import parse_endpoint as _parse_endpoint
from companion.errors import LinkError

__all__ = [
    "SERVICE_KINDS",
    "Endpoint",
    "MemoryTransport",
    "SerialTransport",
    "TcpServerTransport",
    "TcpTransport",
    "Transport",
    "UdpTransport",
    "make_transport",
    "memory_pair",
    "parse_endpoint",
]

OnBytes = Callable[..., None]
#: Receive buffer asked for on UDP sockets, bytes (the kernel caps it at net.core.rmem_max): a burst of junk
#: queued in front of the autopilot's frames must not make the kernel drop the autopilot's.
UDP_RCVBUF_BYTES = 4 << 20


#: The endpoint kinds the service can open (``companion.endpoints`` parses every spelling of them).
SERVICE_KINDS: tuple[EndpointKind, ...] = ("udpin", "udpout", "tcp", "tcpin", "serial", "memory")


def parse_endpoint(text: str, *, field: str = "endpoint") -> Endpoint:
    """Parse an endpoint in any spelling :mod:`companion.endpoints` accepts; ConfigError naming ``field``."""
    return _parse_endpoint(text, field=field, allow=SERVICE_KINDS)


class Transport(Protocol):
    send_errors: int

    @property
    def peer(self) -> str: ...

    async def start(self, on_bytes: OnBytes, *, peer_aware: bool = False) -> None: ...
    def send(self, data: bytes) -> None: ...
    def send_to(self, data: bytes, peer: object) -> None: ...
    async def close(self) -> None: ...


_MAX_PEERS = 8
#: Datagrams read per wake-up of the event loop. asyncio's datagram transport reads one per loop iteration,
#: which a flood from another socket turns into a queue in the kernel that overflows and drops the autopilot's
#: frames too; reading the socket dry (up to this many) keeps the kernel's buffer empty (issue 11).
_READ_BATCH = 512
#: ... but never for longer than this per wake-up, wall s, so a timer is never held back by more.
_READ_BUDGET_S = 0.002


class UdpTransport:
    """UDP ``udpin`` (listen) or ``udpout`` (send to HOST:PORT). Either way every address that has spoken to
    us also gets every frame we send, as a MAVLink router does (a GCS talking to the companion directly).

    A non-blocking socket read in batches from the event loop (``add_reader``), so a flood of datagrams costs
    one wake-up per batch; with ``peer_aware`` the shell's peer table decides who the peers are."""

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint
        self.peers: dict[tuple[str, int], None] = {}
        self.fixed: tuple[str, int] | None = None
        self.send_errors = 0
        self.recv_errors = 0
        self.on_bytes: OnBytes = lambda data, *peer: None
        self.peer_aware = False
        self._sock: socket.socket | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    @property
    def peer(self) -> str:
        return f"{self.endpoint.kind}:{','.join(f'{h}:{p}' for h, p in self.peers) or '-'}"

    @property
    def local_port(self) -> int:
        assert self._sock is not None
        return int(self._sock.getsockname()[1])

    async def start(self, on_bytes: OnBytes, *, peer_aware: bool = False) -> None:
        self.on_bytes = on_bytes
        self.peer_aware = peer_aware
        loop = asyncio.get_running_loop()
        ep = self.endpoint
        if ep.kind == "udpin":
            local = (ep.host, ep.port)
        else:
            self.fixed = (ep.host, ep.port)
            self.peers = {self.fixed: None}
            local = ("127.0.0.1", 0) if ep.host in ("127.0.0.1", "localhost") else ("0.0.0.0", 0)
        sock: socket.socket | None = None
        try:
            info = await loop.getaddrinfo(local[0], local[1], type=socket.SOCK_DGRAM)
            sock = socket.socket(info[0][0], socket.SOCK_DGRAM)
            sock.setblocking(False)
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RCVBUF_BYTES)
            sock.bind(info[0][4])
        except OSError as exc:
            if sock is not None:
                sock.close()
            raise LinkError(f"cannot open {ep.kind}:{ep.host}:{ep.port}: {exc.strerror or exc}") from None
        self._sock, self._loop = sock, loop
        loop.add_reader(sock.fileno(), self._readable)

    def _readable(self) -> None:
        sock = self._sock
        if sock is None:
            return
        deadline = time.perf_counter() + _READ_BUDGET_S
        for i in range(_READ_BATCH):
            if i % 16 == 15 and time.perf_counter() > deadline:
                return  # the timers' turn (the setpoint stream): the rest waits for the next wake-up
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # an ICMP error of an earlier send (port unreachable while the peer is not up yet)
                self.recv_errors += 1
                continue
            self._deliver(data, (addr[0], addr[1]))

    def _deliver(self, data: bytes, addr: tuple[str, int]) -> None:
        if self.peer_aware:
            self.on_bytes(data, addr)
            return
        if addr not in self.peers:
            self.peers[addr] = None  # insertion-ordered set; every peer gets every frame (a tiny router)
            if len(self.peers) > _MAX_PEERS:  # forget the oldest learnt one, never the configured peer
                old = next(a for a in self.peers if a != self.fixed)
                del self.peers[old]
        self.on_bytes(data)

    def add_peer(self, addr: tuple[str, int]) -> None:
        self.peers[addr] = None

    def forget_peer(self, addr: tuple[str, int]) -> None:
        if addr != self.fixed:
            self.peers.pop(addr, None)

    def _sendto(self, data: bytes, addr: tuple[str, int]) -> None:
        assert self._sock is not None
        try:
            self._sock.sendto(data, addr)
        except OSError:  # a full buffer (EAGAIN) or an unreachable peer: counted, never raised
            self.send_errors += 1

    def send(self, data: bytes) -> None:
        if self._sock is None:
            return
        for addr in self.peers:
            self._sendto(data, addr)

    def send_to(self, data: bytes, peer: object) -> None:
        if self._sock is None or not isinstance(peer, tuple):
            return
        self._sendto(data, peer)

    async def close(self) -> None:
        if self._sock is not None:
            if self._loop is not None:
                self._loop.remove_reader(self._sock.fileno())
            self._sock.close()
            self._sock = None


class TcpTransport:
    """TCP client; reconnects are the caller's business (a dropped link looks like a stale heartbeat)."""

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint
        self.send_errors = 0
        self._writer: asyncio.StreamWriter | None = None
        self._task: asyncio.Task[None] | None = None

    @property
    def peer(self) -> str:
        return f"tcp:{self.endpoint.host}:{self.endpoint.port}"

    async def start(self, on_bytes: OnBytes, *, peer_aware: bool = False) -> None:
        if peer_aware:
            on_bytes = _with_peer(on_bytes, self.peer)
        try:
            reader, writer = await asyncio.open_connection(self.endpoint.host, self.endpoint.port)
        except OSError as exc:
            raise LinkError(f"cannot connect to {self.peer}: {exc.strerror or exc}") from None
        self._writer = writer

        async def pump() -> None:
            with contextlib.suppress(OSError, asyncio.IncompleteReadError):
                while data := await reader.read(65536):
                    on_bytes(data)

        self._task = asyncio.create_task(pump())

    def send(self, data: bytes) -> None:
        if self._writer is None or self._writer.is_closing():
            self.send_errors += 1
            return
        try:
            self._writer.write(data)
        except OSError:
            self.send_errors += 1

    def send_to(self, data: bytes, peer: object) -> None:
        self.send(data)  # one peer

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        if self._writer is not None:
            self._writer.close()
            with contextlib.suppress(OSError):
                await self._writer.wait_closed()


class TcpServerTransport:
    """TCP listener (``tcpin:HOST:PORT``): every client that connects is a peer of its own, as every UDP address is
    for ``udpin`` (mavlink-router, MAVProxy or a GCS connect here). ``send`` goes to every client; a client whose
    socket cannot take more (``MAX_CLIENT_BUFFER_BYTES`` queued) is dropped rather than let it hold up the rest."""

    MAX_CLIENT_BUFFER_BYTES = 1 << 20
    MAX_CLIENTS = 8

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint
        self.send_errors = 0
        self._server: asyncio.Server | None = None
        self._clients: dict[str, asyncio.StreamWriter] = {}
        self._tasks: set[asyncio.Task[None]] = set()

    @property
    def peer(self) -> str:
        return f"tcpin:{self.endpoint.host}:{self.local_port}"

    @property
    def local_port(self) -> int:
        if self._server is not None and self._server.sockets:
            return int(self._server.sockets[0].getsockname()[1])
        return self.endpoint.port

    async def start(self, on_bytes: OnBytes, *, peer_aware: bool = False) -> None:
        async def client(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            addr = writer.get_extra_info("peername")
            name = f"tcp:{addr[0]}:{addr[1]}" if isinstance(addr, tuple) else f"tcp:{id(writer)}"
            if len(self._clients) >= self.MAX_CLIENTS:
                writer.close()
                return
            self._clients[name] = writer
            try:
                with contextlib.suppress(OSError, asyncio.IncompleteReadError):
                    while data := await reader.read(65536):
                        if peer_aware:
                            on_bytes(data, name)  # type: ignore[call-arg]
                        else:
                            on_bytes(data)
            finally:
                self._clients.pop(name, None)
                writer.close()

        def spawn(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            task = asyncio.ensure_future(client(reader, writer))
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)

        try:
            self._server = await asyncio.start_server(spawn, self.endpoint.host, self.endpoint.port)
        except OSError as exc:
            raise LinkError(
                f"cannot listen on tcpin:{self.endpoint.host}:{self.endpoint.port}: {exc.strerror or exc}"
            ) from None

    def _write(self, name: str, writer: asyncio.StreamWriter, data: bytes) -> None:
        transport = writer.transport
        if writer.is_closing() or transport.get_write_buffer_size() > self.MAX_CLIENT_BUFFER_BYTES:
            self.send_errors += 1
            writer.close()
            self._clients.pop(name, None)
            return
        try:
            writer.write(data)
        except OSError:
            self.send_errors += 1

    def send(self, data: bytes) -> None:
        if not self._clients:
            self.send_errors += 1
            return
        for name, writer in list(self._clients.items()):
            self._write(name, writer, data)

    def send_to(self, data: bytes, peer: object) -> None:
        writer = self._clients.get(str(peer))
        if writer is None:
            self.send_errors += 1
            return
        self._write(str(peer), writer, data)

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
        for writer in list(self._clients.values()):
            writer.close()
        for task in list(self._tasks):
            task.cancel()
        for task in list(self._tasks):
            with contextlib.suppress(asyncio.CancelledError, OSError):
                await task
        if self._server is not None:
            with contextlib.suppress(OSError):
                await self._server.wait_closed()


class MemoryTransport:
    """One end of an in-process pair: ``send`` delivers to the other end's callback on the next loop turn."""

    def __init__(self) -> None:
        self.other: MemoryTransport | None = None
        self.send_errors = 0
        self.peer = "memory"
        self.on_bytes: OnBytes | None = None
        self.sent: list[bytes] = []

    async def start(self, on_bytes: OnBytes, *, peer_aware: bool = False) -> None:
        self.on_bytes = _with_peer(on_bytes, self.peer) if peer_aware else on_bytes

    def send_to(self, data: bytes, peer: object) -> None:
        self.send(data)

    def send(self, data: bytes) -> None:
        self.sent.append(data)
        other = self.other
        if other is not None and other.on_bytes is not None:
            asyncio.get_running_loop().call_soon(other.on_bytes, data)

    async def close(self) -> None:
        self.on_bytes = None


def _with_peer(on_bytes: OnBytes, peer: str) -> Callable[[bytes], None]:
    def deliver(data: bytes) -> None:
        on_bytes(data, peer)

    return deliver


def _baud_constant(baud: int) -> int | None:
    import termios

    value = getattr(termios, f"B{baud}", None)
    return value if isinstance(value, int) else None


class SerialTransport:
    """A serial port (e.g. ``/dev/ttyAMA0:921600`` to a flight controller's TELEM port), 8N1, raw, no flow control.

    Opened non-blocking and read from the event loop (``add_reader``); writes that the tty cannot take at once
    are queued and flushed by ``add_writer``, so ``send`` never blocks the loop.
    """

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint
        self.send_errors = 0
        self._fd: int | None = None
        self._pending = bytearray()
        self._loop: asyncio.AbstractEventLoop | None = None

    @property
    def peer(self) -> str:
        return f"{self.endpoint.device}:{self.endpoint.baud}"

    async def start(self, on_bytes: OnBytes, *, peer_aware: bool = False) -> None:
        import termios
        import tty

        if peer_aware:
            on_bytes = _with_peer(on_bytes, self.peer)
        try:
            fd = os.open(self.endpoint.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise LinkError(f"cannot open {self.peer}: {exc.strerror or exc}") from None
        try:
            tty.setraw(fd)
            attrs = termios.tcgetattr(fd)
            speed = _baud_constant(self.endpoint.baud)
            assert speed is not None  # parse_endpoint checked it
            attrs[4] = attrs[5] = speed
            attrs[2] = (attrs[2] | termios.CLOCAL | termios.CREAD) & ~termios.CRTSCTS
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
        except (OSError, termios.error) as exc:
            os.close(fd)
            raise LinkError(f"cannot configure {self.peer}: {exc}") from None
        self._fd = fd
        self._loop = asyncio.get_running_loop()

        def readable() -> None:
            try:
                data = os.read(fd, 65536)
            except BlockingIOError:
                return
            except OSError:
                self.send_errors += 1
                return
            if data:
                on_bytes(data)

        self._loop.add_reader(fd, readable)

    def _flush(self) -> None:
        if self._fd is None:
            return
        try:
            n = os.write(self._fd, self._pending)
            del self._pending[:n]
        except BlockingIOError:
            pass
        except OSError:
            self.send_errors += 1
            self._pending.clear()
        if not self._pending and self._loop is not None:
            self._loop.remove_writer(self._fd)

    def send(self, data: bytes) -> None:
        if self._fd is None or self._loop is None:
            self.send_errors += 1
            return
        if len(self._pending) > 1 << 20:  # a dead port: drop rather than grow without bound
            self.send_errors += 1
            return
        was_empty = not self._pending
        self._pending += data
        if was_empty:
            self._flush()
            if self._pending:
                self._loop.add_writer(self._fd, self._flush)

    def send_to(self, data: bytes, peer: object) -> None:
        self.send(data)  # a serial link has one peer

    async def close(self) -> None:
        if self._fd is not None and self._loop is not None:
            self._loop.remove_reader(self._fd)
            self._loop.remove_writer(self._fd)
            with contextlib.suppress(OSError):
                os.close(self._fd)
        self._fd = None


def memory_pair() -> tuple[MemoryTransport, MemoryTransport]:
    a, b = MemoryTransport(), MemoryTransport()
    a.other, b.other = b, a
    return a, b


def make_transport(text: str) -> Transport:
    ep = parse_endpoint(text)
    if ep.kind in ("udpin", "udpout"):
        return UdpTransport(ep)
    if ep.kind == "tcp":
        return TcpTransport(ep)
    if ep.kind == "tcpin":
        return TcpServerTransport(ep)
    if ep.kind == "memory":
        return MemoryTransport()
    return SerialTransport(ep)
