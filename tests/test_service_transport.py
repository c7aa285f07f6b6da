"""Transports: UDP (udpin learns every peer, udpout keeps its peer), TCP, in-memory; endpoint parsing."""

from __future__ import annotations

import asyncio
import contextlib

import pytest

from companion.errors import ConfigError, LinkError
from companion.service import make_transport, memory_pair, parse_endpoint
from companion.service._transport import TcpTransport, UdpTransport


@pytest.mark.parametrize(
    "text", ["udp:1.2.3.4", "udpin:host:99999", "tcp::5760", "serial:/dev/x", "/dev/ttyS0:abc", "udpout:127.0.0.1:0"]
)
def test_bad_endpoints_are_config_errors(text: str) -> None:
    with pytest.raises(ConfigError):
        parse_endpoint(text)


def test_good_endpoints() -> None:
    assert parse_endpoint("udpin:0.0.0.0:14540").kind == "udpin"
    assert parse_endpoint("udpout:127.0.0.1:14550").port == 14550
    assert parse_endpoint("tcp:127.0.0.1:5760").kind == "tcp"
    assert isinstance(make_transport("udpin:127.0.0.1:0"), UdpTransport)


async def test_udpin_sends_to_every_peer_that_spoke() -> None:
    server = UdpTransport(parse_endpoint("udpin:127.0.0.1:0"))
    got: list[bytes] = []
    await server.start(got.append)
    loop = asyncio.get_running_loop()
    inbox: dict[str, list[bytes]] = {"a": [], "b": []}

    class P(asyncio.DatagramProtocol):
        def __init__(self, name: str) -> None:
            self.name = name

        def datagram_received(self, data: bytes, addr: object) -> None:
            inbox[self.name].append(data)

    ta, _ = await loop.create_datagram_endpoint(lambda: P("a"), remote_addr=("127.0.0.1", server.local_port))
    tb, _ = await loop.create_datagram_endpoint(lambda: P("b"), remote_addr=("127.0.0.1", server.local_port))
    ta.sendto(b"hello from a")
    tb.sendto(b"hello from b")
    for _ in range(100):
        if len(got) == 2:
            break
        await asyncio.sleep(0.01)
    server.send(b"to all")
    for _ in range(100):
        if inbox["a"] and inbox["b"]:
            break
        await asyncio.sleep(0.01)
    assert sorted(got) == [b"hello from a", b"hello from b"]
    assert inbox == {"a": [b"to all"], "b": [b"to all"]}
    ta.close()
    tb.close()
    await server.close()


async def test_udp_port_in_use_is_a_link_error() -> None:
    a = UdpTransport(parse_endpoint("udpin:127.0.0.1:0"))
    await a.start(lambda d: None)
    b = UdpTransport(parse_endpoint(f"udpin:127.0.0.1:{a.local_port}"))
    with pytest.raises(LinkError):
        await b.start(lambda d: None)
    await a.close()


async def test_tcp_roundtrip() -> None:
    received: list[bytes] = []

    async def handle(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        received.append(await reader.read(100))
        writer.write(b"pong")
        await writer.drain()
        writer.close()

    srv = await asyncio.start_server(handle, "127.0.0.1", 0)
    port = srv.sockets[0].getsockname()[1]
    t = TcpTransport(parse_endpoint(f"tcp:127.0.0.1:{port}"))
    got: list[bytes] = []
    await t.start(got.append)
    t.send(b"ping")
    for _ in range(100):
        if got:
            break
        await asyncio.sleep(0.01)
    assert received == [b"ping"] and got == [b"pong"]
    await t.close()
    srv.close()
    await srv.wait_closed()


async def test_tcp_refused_is_a_link_error() -> None:
    srv = await asyncio.start_server(lambda r, w: None, "127.0.0.1", 0)
    port = srv.sockets[0].getsockname()[1]
    srv.close()
    await srv.wait_closed()
    with pytest.raises(LinkError):
        await TcpTransport(parse_endpoint(f"tcp:127.0.0.1:{port}")).start(lambda d: None)


async def test_memory_pair() -> None:
    a, b = memory_pair()
    got: list[bytes] = []
    await a.start(lambda d: None)
    await b.start(got.append)
    a.send(b"x")
    await asyncio.sleep(0)
    assert got == [b"x"] and a.sent == [b"x"]


async def test_serial_over_a_pty_carries_mavlink_both_ways() -> None:
    """A pseudo-terminal stands in for the flight controller's serial port: frames written at the far end
    arrive through the transport, and what the transport sends arrives there, whole."""
    import os

    from pymavlink.dialects.v20 import common as mavlink2

    from companion.service._transport import SerialTransport

    master, slave = os.openpty()
    os.set_blocking(master, False)
    try:
        t = make_transport(f"{os.ttyname(slave)}:921600")
        assert isinstance(t, SerialTransport)
        got = bytearray()
        await t.start(got.extend)
        mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        hb = mav.heartbeat_encode(2, 12, 0, 0, 0).pack(mav)
        os.write(master, hb * 3)
        for _ in range(100):
            if len(got) >= 3 * len(hb):
                break
            await asyncio.sleep(0.01)
        assert bytes(got) == hb * 3
        parser = mavlink2.MAVLink(None)
        t.send(hb)
        back = b""
        for _ in range(100):
            with contextlib.suppress(BlockingIOError):
                back += os.read(master, 4096)
            if len(back) >= len(hb):
                break
            await asyncio.sleep(0.01)
        msgs = parser.parse_buffer(back) or []
        assert [m.get_type() for m in msgs] == ["HEARTBEAT"]
        assert t.send_errors == 0
        await t.close()
    finally:
        os.close(master)
        os.close(slave)


async def test_serial_device_that_does_not_exist_is_a_link_error() -> None:
    with pytest.raises(LinkError, match="cannot open"):
        await make_transport("/dev/companion-no-such-tty:57600").start(lambda b: None)
