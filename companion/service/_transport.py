"""Byte transports behind one small interface (the shell owns them; the core never sees a socket).

``Transport`` is: ``await start(on_bytes)``, ``send(data)`` (never blocks, never raises: a send that fails is
counted in ``send_errors``), ``send_to(data, peer)``, ``await close()``, and ``peer`` for logging. With
``start(on_bytes, peer_aware=True)`` the callback is ``on_bytes(data, peer)`` (``peer`` the remote address, or
the endpoint's name for serial/TCP/memory) and a UDP transport no longer learns peers on its own: the shell's
peer table (:mod:`companion.service._peers`) decides who is a peer (``add_peer`` / ``forget_peer``), so junk
from many source ports can never push the autopilot out. Endpoints use pymavlink's spelling:

- ``udpin:HOST:PORT``  listen; the peer is learnt from the first datagram (as mavutil does)
- ``udpout:HOST:PORT`` send to HOST:PORT (bound to an ephemeral local port the peer replies to)
- ``tcp:HOST:PORT``    connect to a TCP server (e.g. ArduPilot SITL's 5760)
- ``/dev/ttyXXX:BAUD`` serial (a POSIX tty set raw at BAUD with the standard library's termios; no pyserial)
- ``memory:``          an in-process pair for tests (:func:`memory_pair`)

OS errors are mapped to :class:`companion.errors.LinkError` here, at the boundary.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from companion.errors import ConfigError, LinkError

__all__ = ["Endpoint", "MemoryTransport", "SerialTransport", "TcpTransport", "Transport", "UdpTransport",
           "make_transport", "memory_pair", "parse_endpoint"]

OnBytes = Callable[..., None]
#: Receive buffer asked for on UDP sockets, bytes (the kernel caps it at net.core.rmem_max): a burst of junk
#: queued in front of the autopilot's frames must not make the kernel drop the autopilot's.
UDP_RCVBUF_BYTES = 4 << 20


@dataclass(frozen=True, slots=True)
class Endpoint:
    kind: str  # "udpin" | "udpout" | "tcp" | "serial" | "memory"
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0


def parse_endpoint(text: str, *, field: str = "endpoint") -> Endpoint:
    """Parse an endpoint string; ConfigError naming ``field`` if it is malformed."""
    if text == "memory:":
        return Endpoint("memory")
    if text.startswith("/dev/"):
        dev, _, baud = text.rpartition(":")
        if not dev or not baud.isdigit() or int(baud) <= 0:
            raise ConfigError(field, f"serial endpoint must be /dev/NAME:BAUD, got {text!r}")
        if _baud_constant(int(baud)) is None:
            raise ConfigError(field, f"baud {baud} is not a standard rate (e.g. 57600, 115200, 921600), got {text!r}")
        return Endpoint("serial", device=dev, baud=int(baud))
    kind, sep, rest = text.partition(":")
    if not sep or kind not in ("udpin", "udpout", "tcp", "udp"):
        raise ConfigError(field, f"must be udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or /dev/X:BAUD, got {text!r}")
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ConfigError(field, f"needs HOST:PORT with a port in [0, 65535], got {text!r}")
    if kind == "udp":
        kind = "udpin"
    if kind != "udpin" and int(port) == 0:
        raise ConfigError(field, f"port 0 is only valid for udpin, got {text!r}")
    return Endpoint(kind, host=host, port=int(port))


class Transport(Protocol):
    send_errors: int

    @property
    def peer(self) -> str: ...

    async def start(self, on_bytes: OnBytes, *, peer_aware: bool = False) -> None: ...
    def send(self, data: bytes) -> None: ...
    def send_to(self, data: bytes, peer: object) -> None: ...
    async def close(self) -> None: ...


class _Datagram(asyncio.DatagramProtocol):
    def __init__(self, owner: UdpTransport) -> None:
        self.owner = owner

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:  # type: ignore[override]
        owner = self.owner
        if owner.peer_aware:
            owner.on_bytes(data, addr[:2])
            return
        if addr not in owner.peers:
            owner.peers[addr] = None  # insertion-ordered set; every peer gets every frame (a tiny router)
            if len(owner.peers) > _MAX_PEERS:  # forget the oldest learnt one, never the configured peer
                fixed = owner.fixed
                old = next(a for a in owner.peers if a != fixed)
                del owner.peers[old]
        owner.on_bytes(data)

    def error_received(self, exc: Exception) -> None:
        self.owner.send_errors += 1


_MAX_PEERS = 8


class UdpTransport:
    """UDP ``udpin`` (listen) or ``udpout`` (send to HOST:PORT). Either way every address that has spoken to
    us also gets every frame we send, as a MAVLink router does (a GCS talking to the companion directly)."""

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint
        self.peers: dict[tuple[str, int], None] = {}
        self.fixed: tuple[str, int] | None = None
        self.send_errors = 0
        self.on_bytes: OnBytes = lambda data, *peer: None
        self.peer_aware = False
        self._tr: asyncio.DatagramTransport | None = None

    @property
    def peer(self) -> str:
        return f"{self.endpoint.kind}:{','.join(f'{h}:{p}' for h, p in self.peers) or '-'}"

    @property
    def local_port(self) -> int:
        assert self._tr is not None
        return int(self._tr.get_extra_info("sockname")[1])

    async def start(self, on_bytes: OnBytes, *, peer_aware: bool = False) -> None:
        self.on_bytes = on_bytes
        self.peer_aware = peer_aware
        loop = asyncio.get_running_loop()
        ep = self.endpoint
        try:
            if ep.kind == "udpin":
                tr, _ = await loop.create_datagram_endpoint(lambda: _Datagram(self), local_addr=(ep.host, ep.port))
            else:
                self.fixed = (ep.host, ep.port)
                self.peers = {self.fixed: None}
                tr, _ = await loop.create_datagram_endpoint(lambda: _Datagram(self), local_addr=("127.0.0.1", 0)
                                                            if ep.host in ("127.0.0.1", "localhost") else ("0.0.0.0", 0))
        except OSError as exc:
            raise LinkError(f"cannot open {ep.kind}:{ep.host}:{ep.port}: {exc.strerror or exc}") from None
        sock = tr.get_extra_info("socket")
        if sock is not None:
            import socket

            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RCVBUF_BYTES)
        self._tr = tr

    def add_peer(self, addr: tuple[str, int]) -> None:
        self.peers[addr] = None

    def forget_peer(self, addr: tuple[str, int]) -> None:
        if addr != self.fixed:
            self.peers.pop(addr, None)

    def send(self, data: bytes) -> None:
        if self._tr is None:
            return
        for addr in self.peers:
            try:
                self._tr.sendto(data, addr)
            except OSError:
                self.send_errors += 1

    def send_to(self, data: bytes, peer: object) -> None:
        if self._tr is None or not isinstance(peer, tuple):
            return
        try:
            self._tr.sendto(data, peer)
        except OSError:
            self.send_errors += 1

    async def close(self) -> None:
        if self._tr is not None:
            self._tr.close()
            self._tr = None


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
    if ep.kind == "memory":
        return MemoryTransport()
    return SerialTransport(ep)
