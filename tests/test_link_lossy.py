"""Issue 11, "DO_SET_MODE (OFFBOARD) lost once on a lossy link; the hold command on stop is single-shot too": the
real service and the simulator over loopback UDP, with a relay between them that drops the companion's first
DO_SET_MODE of each kind. The companion must resend it (every 0.5 s of vehicle time): it takes control, and on
`stop` the vehicle holds long before PX4's own offboard-loss failsafe (COM_OF_LOSS_T, 5 s here) would act.
"""

from __future__ import annotations

import asyncio

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.service import ControlState
from companion.service.demo import R_M, TARGET_EAST_M, _until, flight, request_orbit, takeoff

pytestmark = pytest.mark.slow
#: The simulator's pace once the service has left (teardown only: in lockstep the service sets the pace).
PACE = 20.0
#: Generous wall caps on waits for events (a lockstep flight on a busy machine is slow, never wrong).
WAIT_WALL_S = 120.0


class _DropFirstSetMode(asyncio.DatagramProtocol):
    """companion <-> relay <-> simulator; the first COMMAND_LONG DO_SET_MODE from the companion is lost."""

    def __init__(self, sim_port: int) -> None:
        self.sim = ("127.0.0.1", sim_port)
        self.companion: tuple[str, int] | None = None
        self.parser = mavlink.MAVLink(None)
        self.dropped: set[float] = set()  # the DO_SET_MODE main modes dropped once (6 OFFBOARD, 4 AUTO)
        self.set_modes = 0

    def connection_made(self, transport) -> None:  # type: ignore[no-untyped-def]
        self.tr = transport

    def datagram_received(self, data: bytes, addr) -> None:  # type: ignore[no-untyped-def]
        if addr[:2] == self.sim:
            if self.companion is not None:
                self.tr.sendto(data, self.companion)
            return
        self.companion = addr[:2]
        for m in self.parser.parse_buffer(data) or []:
            if m.get_type() == "COMMAND_LONG" and m.command == 176:
                self.set_modes += 1
                if m.param2 not in self.dropped:
                    self.dropped.add(m.param2)
                    return
        self.tr.sendto(data, self.sim)


async def test_a_lost_do_set_mode_is_resent_and_control_is_taken() -> None:
    """In lockstep (issue 13, like ``test_service_sim.py``): the simulator is the time master, so a busy host
    slows the flight down instead of bending it. (At a speed-up of 10 on the wall clock, a load of 13-20 on 2
    cores put the vehicle 214 m off the service's prediction and the mode change timed out.) The timeouts are
    the service's real defaults (mode switch 3 s, heartbeat 3 s), and the times below are vehicle seconds."""
    relays: list[_DropFirstSetMode] = []

    async def via(port: int) -> str:
        relay = _DropFirstSetMode(port)
        rtr, _ = await asyncio.get_running_loop().create_datagram_endpoint(lambda: relay, local_addr=("127.0.0.1", 0))
        relays.append(relay)
        transports.append(rtr)
        return f"udpout:127.0.0.1:{rtr.get_extra_info('sockname')[1]}"

    transports: list[asyncio.DatagramTransport] = []
    try:
        async with flight(
            flavor="px4",
            vehicle="plane",
            speedup=PACE,
            lockstep=True,
            via=via,
            planner="companion.baselines:plan_dubins",
            latency_min_s=3.0,
            latency_factor=1.0,
            latency_margin_s=0.5,
        ) as fl:
            svc, gcs, relay = fl.service, fl.gcs, relays[0]
            assert svc.clock.lockstep and svc.cfg.mode_switch_timeout_s == 3.0
            await gcs.set_param("COM_OF_LOSS_T", 5.0, peers=fl.sim)
            await takeoff(fl, altitude_m=40.0)
            assert await request_orbit(fl, (0.0, TARGET_EAST_M), R_M, direction="cw") == 0
            await _until(
                lambda: svc.core.state is not ControlState.PLANNING and svc.core.state is not ControlState.STARTING,
                WAIT_WALL_S,
                "the mode change",
            )
            assert svc.core.state is ControlState.ACTIVE, [e.text for e in svc.events[-8:]]
            t_stop = svc.now_s()
            assert await gcs.command(191, 193, (0.0,), peers=fl.comp) == 0  # companion stop
            await _until(lambda: fl.tm.mode == "AUTO.LOITER", WAIT_WALL_S, "the hold")
            t_hold = svc.now_s()

            def hold_confirmed() -> bool:  # the GCS may see the HEARTBEAT before the service (through the relay)
                return any("hold confirmed by HEARTBEAT (AUTO.LOITER)" in e.text for e in svc.events)

            await _until(hold_confirmed, WAIT_WALL_S, "the service's hold confirmation")
            events = [e.text for e in svc.events]
    finally:
        for rtr in transports:
            rtr.close()
    assert relay.dropped == {6.0, 4.0} and relay.set_modes >= 4, (relay.set_modes, events[-8:])
    assert "OFFBOARD confirmed by HEARTBEAT: streaming the plan" in events, events[-8:]
    assert not any("did not enter" in t for t in events)
    assert t_hold - t_stop < 3.0  # resent after 0.5 s; PX4's failsafe would have taken 5 s
    assert any("hold confirmed by HEARTBEAT (AUTO.LOITER)" in t for t in events), events[-8:]
