"""The GCS client over real loopback UDP: issue 10 rows 8 (bind address, send errors) and 9 (a lost ACK)."""

from __future__ import annotations

import asyncio

import pytest

from companion._cli.orbit import send_to_companion
from companion.service import client as client_mod
from companion.service.client import local_bind_address


def test_bind_is_loopback_only_when_every_peer_is_loopback() -> None:
    assert local_bind_address([("127.0.0.1", 14540)]) == ("127.0.0.1", 0)
    assert local_bind_address([("localhost", 14540), ("127.0.0.2", 1)]) == ("127.0.0.1", 0)
    # a socket bound to 127.0.0.1 cannot reach another host (EINVAL): bind every interface instead
    assert local_bind_address([("192.168.1.10", 14540)]) == ("0.0.0.0", 0)
    assert local_bind_address([("127.0.0.1", 1), ("10.0.0.2", 2)]) == ("0.0.0.0", 0)


async def test_a_send_error_is_reported_not_hidden(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # reproduce the old bind (loopback) towards another host: the kernel refuses the send (EINVAL) locally,
    # so nothing leaves this machine; the user must see why instead of "no answer"
    monkeypatch.setattr(client_mod, "local_bind_address", lambda peers: ("127.0.0.1", 0))
    rc = await send_to_companion(
        ("10.255.255.1", 14540), 193, (0.0,), frame=None, x=0, y=0, sysid=1, timeout_s=0.3, what="stop"
    )
    err = capsys.readouterr().err
    assert rc == 1 and "cannot send to 10.255.255.1:14540" in err and "no answer" not in err


async def test_client_reports_the_result_it_got_when_the_first_ack_is_lost(capsys: pytest.CaptureFixture[str]) -> None:
    """A relay between `companion stop` and the real service drops the first COMMAND_ACK: the client resends,
    the service answers the resend with the same result (and says so), the client prints it."""
    from pymavlink.dialects.v20 import common as mavlink

    from companion.service import CompanionService, ServiceConfig
    from companion.service._sdnotify import SdNotifier

    svc = CompanionService(
        ServiceConfig(endpoint="udpin:127.0.0.1:0"),
        planner="companion.baselines:plan_dubins",
        notifier=SdNotifier(None),
    )
    await svc.start()
    loop = asyncio.get_running_loop()
    parser = mavlink.MAVLink(None)
    state = {"client": None, "dropped": 0}

    class Relay(asyncio.DatagramProtocol):
        def connection_made(self, transport) -> None:  # type: ignore[no-untyped-def]
            self.tr = transport

        def datagram_received(self, data: bytes, addr) -> None:  # type: ignore[no-untyped-def]
            if addr[1] == svc.transport.local_port:  # type: ignore[attr-defined]
                msgs = parser.parse_buffer(data) or []
                if any(m.get_type() == "COMMAND_ACK" for m in msgs) and not state["dropped"]:
                    state["dropped"] = 1
                    return
                if state["client"] is not None:
                    self.tr.sendto(data, state["client"])
            else:
                state["client"] = addr
                self.tr.sendto(data, ("127.0.0.1", svc.transport.local_port))  # type: ignore[attr-defined]

    relay_tr, _ = await loop.create_datagram_endpoint(Relay, local_addr=("127.0.0.1", 0))
    try:
        rc = await send_to_companion(
            ("127.0.0.1", relay_tr.get_extra_info("sockname")[1]),
            193,
            (0.0,),
            frame=None,
            x=0,
            y=0,
            sysid=1,
            timeout_s=3.0,
            what="stop",
        )
    finally:
        relay_tr.close()
        await svc.shutdown("test over")
    out = capsys.readouterr().out
    assert state["dropped"] == 1
    assert rc == 0 and "companion stop: ACCEPTED" in out
    assert any("resent by 255: answered 0 again" in e.text for e in svc.events)
