"""``sitl-bridge relay`` as a real subprocess: ready line, relays both ways, counters, clean exit, bad input."""

from __future__ import annotations

import re
import select
import signal
import socket
import subprocess
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2

LOOPBACK = "127.0.0.1"


def heartbeat(index: int) -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    return mav.heartbeat_encode(2, 12, 0x81, index, 4).pack(mav)


def relay_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "sitl_bridge", "relay", *args]


def read_line(proc: subprocess.Popen[str], timeout_s: float) -> str:
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    assert ready, "no output from the relay in time"
    return proc.stdout.readline()


def udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((LOOPBACK, 0))
    s.settimeout(5)
    return s


def custom_mode(datagram: bytes) -> int:
    parser = mavlink2.MAVLink(None)
    (msg,) = parser.parse_buffer(datagram)
    return msg.custom_mode


def test_cli_relays_both_ways_prints_counters_and_exits_0_on_sigterm():
    vehicle, client = udp_socket(), udp_socket()
    vehicle_port = vehicle.getsockname()[1]
    proc = subprocess.Popen(
        relay_cmd("--a", f"udpin:{LOOPBACK}:0", "--b", f"udpout:{LOOPBACK}:{vehicle_port}", "--seed", "3"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        ready = read_line(proc, 20)
        m = re.fullmatch(rf"sitl-bridge: ready relay a=udpin:{LOOPBACK}:(\d+) b=udpout:\S+ seed=3\n", ready)
        assert m, ready
        relay_a = (LOOPBACK, int(m.group(1)))

        client.sendto(heartbeat(41), relay_a)
        data, relay_b = vehicle.recvfrom(4096)
        assert custom_mode(data) == 41
        vehicle.sendto(heartbeat(42), relay_b)
        data, _ = client.recvfrom(4096)
        assert custom_mode(data) == 42

        proc.send_signal(signal.SIGUSR1)
        usr1 = read_line(proc, 5)
        assert usr1.startswith("sitl-bridge relay: a->b received=1 ")

        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        vehicle.close()
        client.close()
    assert proc.returncode == 0, err
    assert err == ""
    lines = out.splitlines()
    final = dict(re.findall(r"(\w+)=(\d+)", lines[-2]))
    assert lines[-2].startswith("sitl-bridge relay: a->b ")
    assert lines[-1].startswith("sitl-bridge relay: b->a ")
    assert final["received"] == "1" and final["sent"] == "1" and final["dropped_loss"] == "0"
    assert " sent=1 " in lines[-1] + " "


def test_cli_exits_0_on_ctrl_c():
    proc = subprocess.Popen(
        relay_cmd("--a", f"udpin:{LOOPBACK}:0", "--b", f"udpout:{LOOPBACK}:9"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert read_line(proc, 20).startswith("sitl-bridge: ready relay ")
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "a->b received=0 " in out


@pytest.mark.parametrize(
    ("args", "flag"),
    [
        (["--loss", "1.5"], "--loss"),
        (["--loss", "-0.1"], "--loss"),
        (["--dup", "nan"], "--dup"),
        (["--reorder", "x"], "--reorder"),
        (["--corrupt", "2"], "--corrupt"),
        (["--delay-ms", "-5"], "--delay-ms"),
        (["--jitter-ms", "inf"], "--jitter-ms"),
        (["--outage", "5"], "--outage"),
        (["--outage", "5:0"], "--outage"),
        (["--outage=-1:2"], "--outage"),
        (["--outage", "a:b"], "--outage"),
        (["--seed", "1.5"], "--seed"),
        (["--a", "udpin:127.0.0.1"], "--a"),
        (["--b", "serial:/dev/ttyS0:57600"], "--b"),
        (["--b", "udpout:127.0.0.1:0"], "--b"),
    ],
)
def test_bad_values_give_one_line_naming_the_flag_and_exit_2(args, flag):
    base = {"--a": f"udpin:{LOOPBACK}:0", "--b": f"udpout:{LOOPBACK}:9"}
    for key in ("--a", "--b"):
        if key in args:
            del base[key]  # the case replaces it
    argv = [x for kv in base.items() for x in kv] + args
    proc = subprocess.run(relay_cmd(*argv), capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"sitl-bridge relay: error: {flag}: ")


def test_a_missing_endpoint_is_one_line_too():
    proc = subprocess.run(relay_cmd("--a", f"udpin:{LOOPBACK}:0"), capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == ["sitl-bridge relay: error: --b: is required (e.g. udpin:127.0.0.1:14550)"]


def test_a_port_in_use_is_one_line_and_exit_1():
    taken = udp_socket()
    try:
        port = taken.getsockname()[1]
        proc = subprocess.run(
            relay_cmd("--a", f"udpin:{LOOPBACK}:{port}", "--b", f"udpout:{LOOPBACK}:9"),
            capture_output=True,
            text=True,
            timeout=30,
        )
    finally:
        taken.close()
    assert proc.returncode == 1
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("sitl-bridge relay: error: cannot open relay endpoint"), lines


def test_cli_between_two_pymavlink_mavutil_endpoints_with_faults():
    """Two stock pymavlink connections (MAVLink 1, as mavutil speaks by default) talk through the relay."""
    from pymavlink import mavutil

    proc = subprocess.Popen(
        relay_cmd(
            "--a", f"udpin:{LOOPBACK}:0", "--b", f"udpin:{LOOPBACK}:0",
            "--loss", "0.2", "--corrupt", "0.1", "--dup", "0.05", "--seed", "9",
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    vehicle = gcs = None
    got: dict[str, list] = {"vehicle": [], "gcs": []}
    try:
        m = re.fullmatch(
            r"sitl-bridge: ready relay a=udpin:[\d.]+:(\d+) b=udpin:[\d.]+:(\d+) seed=9\n", read_line(proc, 20)
        )
        assert m
        vehicle = mavutil.mavlink_connection(f"udpout:{LOOPBACK}:{m.group(1)}", source_system=1, source_component=1)
        gcs = mavutil.mavlink_connection(f"udpout:{LOOPBACK}:{m.group(2)}", source_system=255, source_component=190)

        def drain() -> None:
            for name, conn in (("vehicle", vehicle), ("gcs", gcs)):
                while (msg := conn.recv_msg()) is not None:
                    got[name].append(msg)

        gcs.mav.heartbeat_send(6, 8, 0, 0, 4)  # the relay's side b learns the GCS (side a is not known yet)
        time.sleep(0.05)
        for i in range(400):
            vehicle.mav.heartbeat_send(2, 12, 0x81, i, 4)
            gcs.mav.heartbeat_send(6, 8, 0, 1000 + i, 4)
            drain()
            time.sleep(0.0005)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
        time.sleep(0.05)
        drain()  # the relay has exited: all it sent is in our sockets' buffers
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        for conn in (vehicle, gcs):
            if conn is not None:
                conn.close()
    assert proc.returncode == 0, err
    a_to_b, b_to_a = ({k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", line)} for line in out.splitlines()[-2:])
    at_gcs, at_vehicle = got["gcs"], got["vehicle"]
    # what arrived is what the relay sent: valid frames plus the corrupted ones, which pymavlink rejects by CRC
    assert len(at_gcs) == a_to_b["sent"]
    bad_at_gcs = [msg for msg in at_gcs if msg.get_type() == "BAD_DATA"]
    assert len(bad_at_gcs) == a_to_b["corrupted"] > 0
    assert all("invalid MAVLink CRC" in msg.reason for msg in bad_at_gcs)
    good_at_gcs = [msg for msg in at_gcs if msg.get_type() == "HEARTBEAT"]
    assert len(good_at_gcs) == len(at_gcs) - len(bad_at_gcs)
    assert {msg.get_srcSystem() for msg in good_at_gcs} == {1}
    assert all(0 <= msg.custom_mode < 400 for msg in good_at_gcs)
    assert a_to_b["received"] == 400 and a_to_b["undeliverable"] == 0
    # the other way: the GCS's first heartbeat came before side a had a peer
    assert b_to_a["received"] == 401 and b_to_a["undeliverable"] == 1
    assert len(at_vehicle) == b_to_a["sent"]
    bad_at_vehicle = sum(msg.get_type() == "BAD_DATA" for msg in at_vehicle)
    assert bad_at_vehicle <= b_to_a["corrupted"] <= bad_at_vehicle + 1
    assert {msg.get_srcSystem() for msg in at_vehicle if msg.get_type() == "HEARTBEAT"} == {255}
