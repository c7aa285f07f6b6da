"""The simulator's asyncio shell and CLI over real loopback UDP: several clients, the manual clock, malformed
input (issue 3 item 5) against the real subprocess, clean SIGTERM, and one-line errors for bad arguments."""

from __future__ import annotations

import asyncio
import os
import random
import signal
import socket
import subprocess
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink
from sim_helpers import free_udp_port, running_sim

from companion.errors import ConfigError
from sitl_bridge.autopilot import AutopilotConfig
from sitl_bridge.clock import ManualClock, ScaledClock
from sitl_bridge.simulator import Endpoint, Simulator
from sitl_bridge.vehicle import VehicleConfig, default_limits


class UdpClient(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.parser = mavlink.MAVLink(None)
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.msgs: list = []
        self.transport = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data, addr) -> None:
        self.msgs += self.parser.parse_buffer(data) or []

    def of(self, kind: str) -> list:
        return [m for m in self.msgs if m.get_type() == kind]


async def _client(local_port: int = 0) -> UdpClient:
    loop = asyncio.get_running_loop()
    _, proto = await loop.create_datagram_endpoint(UdpClient, local_addr=("127.0.0.1", local_port))
    return proto


def _config(flavor="px4", vehicle="copter"):
    return AutopilotConfig(flavor=flavor, vehicle=VehicleConfig(kind=vehicle, limits=default_limits(vehicle)))


async def test_every_client_gets_every_message_and_the_manual_clock_drives_all_timing():
    listen_port = free_udp_port()
    clock = ManualClock()
    listener = await _client(listen_port)  # the udpout client (like MAVSDK on 14540)
    sim = Simulator(_config(), ["udpin:127.0.0.1:0", f"udpout:127.0.0.1:{listen_port}"], clock=clock)
    async with sim:
        a, b = await _client(), await _client()
        for c in (a, b):
            hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
            c.transport.sendto(hb.pack(c.mav), ("127.0.0.1", sim.bound_ports[0]))
        await asyncio.sleep(0.05)
        for c in (a, b, listener):
            c.msgs.clear()
        await clock.advance(10.0, step_s=0.05)
        await asyncio.sleep(0.05)
        counts = [len(c.of("HEARTBEAT")) for c in (a, b, listener)]
        assert counts == [10, 10, 10]  # 1 Hz in simulation time, however long the wall clock took
        # a command from one client: the STATUSTEXT reaches all of them, as through a router, but PX4 sends the
        # COMMAND_ACK only to the command's sender (issue 10 row 10; see sitl_bridge/simulator.py)
        cmd = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        a.transport.sendto(cmd.pack(a.mav), ("127.0.0.1", sim.bound_ports[0]))
        await asyncio.sleep(0.1)
        assert [m.result for m in a.of("COMMAND_ACK")] == [0]
        assert b.of("COMMAND_ACK") == [] and listener.of("COMMAND_ACK") == []
        for c in (a, b, listener):
            assert "Armed" in [m.text for m in c.of("STATUSTEXT")]
        seqs = [[m.get_seq() for m in c.msgs if m.get_type() != "COMMAND_ACK"] for c in (a, b, listener)]
        assert seqs[0] == seqs[1] == seqs[2]  # the very same frames
        for c in (a, b, listener):
            c.transport.close()
    assert sim.internal_errors == 0


async def test_scaled_clock_runs_k_times_faster():
    clock = ScaledClock(20.0)
    t0, w0 = clock.now_s(), time.monotonic()
    await clock.sleep_until(t0 + 2.0)
    assert clock.now_s() >= t0 + 2.0
    assert time.monotonic() - w0 < 1.0
    with pytest.raises(ConfigError, match="speedup"):
        ScaledClock(0.0)


def test_endpoint_spelling():
    assert Endpoint.parse("udpout:127.0.0.1:14540") == Endpoint("udpout", "127.0.0.1", 14540)
    assert str(Endpoint.parse("udpin:127.0.0.1:0")) == "udpin:127.0.0.1:0"
    # pymavlink's udp: and MAVSDK's udp://:PORT listen (an empty host is every interface)
    assert Endpoint.parse("udp:127.0.0.1:1") == Endpoint("udpin", "127.0.0.1", 1)
    assert Endpoint.parse("udp://:14540") == Endpoint("udpin", "0.0.0.0", 14540)
    assert Endpoint.parse("udpout://127.0.0.1:14540") == Endpoint("udpout", "127.0.0.1", 14540)
    for bad in ("udpin:127.0.0.1", "udpout:127.0.0.1:0", "udpin:127.0.0.1:x", "udpout::5", "tcp:127.0.0.1:5760"):
        with pytest.raises(ConfigError) as info:
            Endpoint.parse(bad)
        assert info.value.field == "endpoint"


def _junk_frames(mav) -> list[bytes]:
    rng = random.Random(7)
    good = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav)
    unknown = bytes([0xFD, 3, 0, 0, 0, 255, 190, 0xEE, 0xEE, 0x0E, 1, 2, 3, 0, 0])
    nan_sp = mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, 1, 0b110111111000, float("nan"), 0.0, -10.0, 0, 0, 0, 0, 0, 0, 0, 0
    ).pack(mav)
    other_sys = mavlink.MAVLink_command_long_message(42, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav)
    flush = b"\x00" * 300  # ends whatever half-frame came before (the parser is a byte stream, like PX4's)
    frames = [bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 400))) for _ in range(200)]
    frames += [flush]
    for k in range(1, len(good)):  # truncated
        frames += [good[:k], flush]
    corrupted = bytearray(good)
    corrupted[12] ^= 0xFF
    frames += [unknown, nan_sp, other_sys, bytes(corrupted), b"", b"\xfd" * 300, b"\xfe" * 300]
    return frames


def test_malformed_input_never_kills_the_simulator_subprocess():
    with running_sim(flavor="px4", vehicle="copter", speedup=5.0) as sim:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.2)
        mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        parser = mavlink.MAVLink(None)
        dest = ("127.0.0.1", sim.port)
        for frame in _junk_frames(mav):
            sock.sendto(frame, dest)
            time.sleep(0.001)  # paced, or the kernel drops datagrams from the simulator's full socket buffer
        sock.sendto(b"\x00" * 300, dest)  # flush any half-frame the junk left in the parser
        time.sleep(0.3)
        msgs: list = []

        def drain(duration_s: float) -> None:
            end = time.monotonic() + duration_s
            while time.monotonic() < end:
                try:
                    data = sock.recv(65536)
                except TimeoutError:
                    continue
                msgs.extend(parser.parse_buffer(data) or [])

        drain(0.5)
        texts = [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
        acks = [m for m in msgs if m.get_type() == "COMMAND_ACK"]
        assert any("non-finite" in t for t in texts), texts  # the NaN setpoint was refused with a STATUSTEXT
        assert acks == []  # the command for system 42 was not answered (and the corrupt one not accepted)
        # still alive and answering
        msgs.clear()
        sock.sendto(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav), dest)
        drain(1.0)
        assert [m.result for m in msgs if m.get_type() == "COMMAND_ACK"] == [0]
        assert any(m.get_type() == "HEARTBEAT" for m in msgs)
        assert sim.proc.poll() is None
        sock.close()
    assert sim.proc.returncode == 0  # and it still stops cleanly on SIGTERM
    assert not any("internal error" in line or "Traceback" in line for line in sim.stderr_lines), sim.stderr_lines


def test_sigint_stops_it_cleanly_too():
    with running_sim(flavor="ardupilot", vehicle="plane", speedup=1.0) as sim:
        sim.proc.send_signal(signal.SIGINT)
        assert sim.proc.wait(timeout=5) == 0


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--endpoint", "tcp:127.0.0.1:5760"], "endpoint"),
        (["--speedup", "0"], "speedup"),
        (["--home", "91,0,0"], "home"),
        (["--wind", "1,x"], "wind"),
        (["--limits", "/nonexistent/limits.json"], "limits"),
        (["--vehicle", "plane", "--limits", "LIMITS_ZERO_VMIN"], "limits.v_min_mps"),
        (["--limits", "LIMITS_BAD_KEY"], "limits.top_speed"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(args, field, tmp_path):
    zero = tmp_path / "zero.json"
    zero.write_text(
        '{"v_min_mps": 0, "v_max_mps": 30, "accel_body_x_mps2": [-3, 3], "accel_body_y_mps2": [-3, 3], "r_min_m": 500}'
    )
    badkey = tmp_path / "bad.json"
    badkey.write_text('{"top_speed": 3}')
    args = [str(zero) if a == "LIMITS_ZERO_VMIN" else str(badkey) if a == "LIMITS_BAD_KEY" else a for a in args]
    proc = subprocess.run(
        [sys.executable, "-m", "sitl_bridge", "sim", *args],
        capture_output=True,
        text=True,
        timeout=20,
        env=dict(os.environ),
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0].startswith(f"sitl-bridge sim: error: {field}:"), lines


def test_limits_file_is_used_and_exposed_as_parameters(tmp_path):
    limits = {
        "v_min_mps": 18.0,
        "v_max_mps": 28.0,
        "accel_body_x_mps2": [-2.0, 2.5],
        "accel_body_y_mps2": [-3.0, 3.0],
        "r_min_m": 300.0,
    }
    with running_sim(flavor="px4", vehicle="plane", speedup=5.0, limits=limits) as sim:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.settimeout(0.5)
        mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        parser = mavlink.MAVLink(None)
        sock.sendto(mavlink.MAVLink_param_request_list_message(1, 1).pack(mav), ("127.0.0.1", sim.port))
        values = {}
        end = time.monotonic() + 3.0
        while time.monotonic() < end and not {"SIM_V_MIN", "SIM_R_MIN", "SIM_AX_LO"} <= values.keys():
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            for m in parser.parse_buffer(data) or []:
                if m.get_type() == "PARAM_VALUE":
                    values[m.param_id] = m.param_value
        sock.close()
        assert values["SIM_V_MIN"] == 18.0 and values["SIM_R_MIN"] == 300.0 and values["SIM_AX_LO"] == -2.0


async def test_ardupilot_flavour_acks_reach_every_client_of_the_channel():
    clock = ManualClock()
    sim = Simulator(_config(flavor="ardupilot"), ["udpin:127.0.0.1:0"], clock=clock)
    async with sim:
        a, b = await _client(), await _client()
        for c in (a, b):
            c.transport.sendto(
                mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(c.mav), ("127.0.0.1", sim.bound_ports[0])
            )
        await asyncio.sleep(0.05)
        cmd = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 242, 0, 0, 0, 0, 0, 0)
        a.transport.sendto(cmd.pack(a.mav), ("127.0.0.1", sim.bound_ports[0]))
        await asyncio.sleep(0.1)
        assert [m.result for m in a.of("COMMAND_ACK")] == [0]
        assert [m.result for m in b.of("COMMAND_ACK")] == [0]
        for c in (a, b):
            c.transport.close()
