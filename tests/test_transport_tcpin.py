"""``tcpin:`` for the service (issue 16: it worked for the relay only): a TCP listener whose clients are peers."""

from __future__ import annotations

import asyncio

from companion.service._transport import TcpServerTransport, make_transport, parse_endpoint


async def test_tcpin_clients_are_peers_and_hear_what_is_sent() -> None:
    t = make_transport("tcpin://127.0.0.1:0")
    assert isinstance(t, TcpServerTransport)
    got: list[tuple[bytes, str]] = []
    await t.start(lambda data, peer: got.append((data, peer)), peer_aware=True)
    try:
        r1, w1 = await asyncio.open_connection("127.0.0.1", t.local_port)
        r2, w2 = await asyncio.open_connection("127.0.0.1", t.local_port)
        w1.write(b"one")
        w2.write(b"two")
        await w1.drain()
        await w2.drain()
        for _ in range(200):
            if len(got) == 2:
                break
            await asyncio.sleep(0.01)
        assert sorted(d for d, _ in got) == [b"one", b"two"]
        peers = {d: p for d, p in got}
        assert peers[b"one"] != peers[b"two"] and all(p.startswith("tcp:127.0.0.1:") for p in peers.values())
        t.send(b"all")
        assert await asyncio.wait_for(r1.readexactly(3), 5) == b"all"
        assert await asyncio.wait_for(r2.readexactly(3), 5) == b"all"
        t.send_to(b"you", peers[b"two"])
        assert await asyncio.wait_for(r2.readexactly(3), 5) == b"you"
        t.send_to(b"x", "tcp:10.9.9.9:1")  # unknown peer: counted, not raised
        assert t.send_errors == 1
        w1.close()
        w2.close()
    finally:
        await t.close()


async def test_tcpin_with_nobody_connected_counts_the_send() -> None:
    t = make_transport("tcpin:127.0.0.1:0")
    await t.start(lambda data: None)
    try:
        t.send(b"lost")
        assert t.send_errors == 1
    finally:
        await t.close()


def test_the_service_accepts_every_spelling_it_can_open() -> None:
    for text in (
        "udpin://0.0.0.0:14540",
        "udp://:14540",
        "udpout://127.0.0.1:14540",
        "tcp://127.0.0.1:5760",
        "tcpin://0.0.0.0:5760",
        "/dev/ttyAMA0,921600",
        "serial:///dev/ttyUSB0:57600",
    ):
        parse_endpoint(text, field="link.endpoint")
