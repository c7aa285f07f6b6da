"""MAVLink 2 signing (issue 11): keys, the spec's replay rules, restarts, and a signed flight end to end.

Expected values come from the MAVLink signing spec (https://mavlink.io/en/guide/message_signing.html): the
signature is SHA-256(key + frame without its last 6 bytes)[:6], timestamps in 10 us units since 2015-01-01,
strictly increasing per (link id, system, component), a new stream at most one minute behind ours.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.errors import ConfigError
from companion.service._codec import MavlinkCodec
from companion.service._events import CommandRequest
from companion.service._signing import (
    EPOCH_2015_UNIX_S,
    Signing,
    TimestampStore,
    generate_key_file,
    load_key,
    wall_timestamp,
)

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))


def _signed_frame(key: bytes, timestamp: int, *, sysid: int = 255, link_id: int = 0) -> bytes:
    m = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=190)
    m.signing.secret_key = key
    m.signing.sign_outgoing = True
    m.signing.link_id = link_id
    m.signing.timestamp = timestamp
    return bytes(mavlink.MAVLink_command_long_message(1, 191, 193, 0, 0, 0, 0, 0, 0, 0, 0).pack(m))


def _decode(codec: MavlinkCodec, parser: object, frame: bytes) -> list[tuple[object, object]]:
    return codec.decode_from(parser, frame)  # type: ignore[arg-type]


def test_wall_timestamp_counts_10us_since_2015() -> None:
    assert wall_timestamp(EPOCH_2015_UNIX_S) == 0
    assert wall_timestamp(EPOCH_2015_UNIX_S + 1.5) == 150_000


def test_signature_is_the_specs_sha256_and_checks_pass_for_a_good_frame() -> None:
    frame = _signed_frame(KEY, 10**12)
    assert frame[2] & 1  # MAVLINK_IFLAG_SIGNED
    assert hashlib.sha256(KEY + frame[:-6]).digest()[:6] == frame[-6:]
    codec = MavlinkCodec(system_id=1, component_id=191, signing=Signing(KEY, wall_ticks=10**12))
    ((ev, meta),) = _decode(codec, codec.new_parser(), frame)
    assert isinstance(ev, CommandRequest) and meta.signed  # type: ignore[attr-defined]


def test_unsigned_wrongly_signed_and_replayed_frames_are_not_signed_and_counted() -> None:
    t0 = 10**12
    signing = Signing(KEY, wall_ticks=t0)
    codec = MavlinkCodec(system_id=1, component_id=191, signing=signing)
    a, b = codec.new_parser(), codec.new_parser()  # two peers share one replay table
    unsigned = bytes(
        mavlink.MAVLink_command_long_message(1, 191, 193, 0, 0, 0, 0, 0, 0, 0, 0).pack(
            mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        )
    )
    good = _signed_frame(KEY, t0 + 5)
    results = [_decode(codec, a, f)[0][1].signed for f in (unsigned, _signed_frame(OTHER_KEY, t0 + 1), good)]  # type: ignore[attr-defined]
    assert results == [False, False, True]
    assert _decode(codec, a, good)[0][1].signed is False  # type: ignore[attr-defined]  # replayed
    assert _decode(codec, b, good)[0][1].signed is False  # type: ignore[attr-defined]  # replayed from elsewhere
    assert _decode(codec, b, _signed_frame(KEY, t0 + 4))[0][1].signed is False  # type: ignore[attr-defined]  # older
    assert _decode(codec, b, _signed_frame(KEY, t0 + 6))[0][1].signed is True  # type: ignore[attr-defined]
    # a new stream (another link id) more than a minute behind our timestamp is refused, within it accepted
    old = t0 - 61 * 100_000
    assert _decode(codec, a, _signed_frame(KEY, old, link_id=7))[0][1].signed is False  # type: ignore[attr-defined]
    assert _decode(codec, a, _signed_frame(KEY, t0 - 59 * 100_000, link_id=8))[0][1].signed is True  # type: ignore[attr-defined]
    c = signing.counters()
    assert (c.good, c.bad) == (3, 5)


def test_a_forged_far_future_frame_does_not_lock_out_the_genuine_stream() -> None:
    """pymavlink's own check records the timestamp before comparing signatures; ours must not."""
    t0 = 10**12
    codec = MavlinkCodec(system_id=1, component_id=191, signing=Signing(KEY, wall_ticks=t0))
    p = codec.new_parser()
    assert _decode(codec, p, _signed_frame(OTHER_KEY, 2**47))[0][1].signed is False  # type: ignore[attr-defined]
    assert _decode(codec, p, _signed_frame(KEY, t0 + 1))[0][1].signed is True  # type: ignore[attr-defined]


def test_everything_we_send_is_signed_with_increasing_timestamps() -> None:
    from companion.service._events import SendHeartbeat

    codec = MavlinkCodec(system_id=1, component_id=191, signing=Signing(KEY, wall_ticks=10**12))
    frames = [codec.encode(SendHeartbeat(3)) for _ in range(3)]
    stamps = [int.from_bytes(f[-12:-6], "little") for f in frames]
    assert all(f[2] & 1 for f in frames) and stamps == [10**12, 10**12 + 1, 10**12 + 2]


def test_a_restart_never_reuses_a_timestamp(tmp_path: Path) -> None:
    path = str(tmp_path / "signing-timestamp")
    first = Signing(KEY, store=TimestampStore(path, reserve_ticks=1000), wall_ticks=5_000)
    codec = MavlinkCodec(system_id=1, component_id=191, signing=first)
    from companion.service._events import SendHeartbeat

    for _ in range(600):  # more than half the reservation: it is renewed on the next tick
        codec.encode(SendHeartbeat(3))
    first.tick(unix_s=EPOCH_2015_UNIX_S)  # the wall clock is far behind: no change but the reservation
    last_used = first.timestamp - 1
    # the process dies; the wall clock even went backwards
    second = Signing(KEY, store=TimestampStore(path, reserve_ticks=1000), wall_ticks=1_000)
    assert second.timestamp > last_used
    assert int(Path(path).read_text()) >= second.timestamp


def test_key_file_rules(tmp_path: Path) -> None:
    path = tmp_path / "k"
    generate_key_file(str(path))
    assert os.stat(path).st_mode & 0o777 == 0o600
    assert len(load_key(str(path))) == 32
    with pytest.raises(ConfigError, match="refusing to overwrite"):
        generate_key_file(str(path))
    os.chmod(path, 0o640)
    with pytest.raises(ConfigError, match="0600 or stricter"):
        load_key(str(path))
    bad = tmp_path / "bad"
    bad.write_text("abc\n")
    os.chmod(bad, 0o600)
    with pytest.raises(ConfigError, match="64 hex characters"):
        load_key(str(bad))


def test_keygen_cli_and_a_refused_key_file_exit_2(tmp_path: Path) -> None:
    path = tmp_path / "signing.key"
    r = subprocess.run(
        [sys.executable, "-m", "companion", "keygen", str(path)], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
    assert os.stat(path).st_mode & 0o777 == 0o600 and len(path.read_text().strip()) == 64
    os.chmod(path, 0o644)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "companion",
            "stop",
            "--endpoint",
            "udpout:127.0.0.1:9",
            "--signing-key-file",
            str(path),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "0600 or stricter" in r.stderr and "Traceback" not in r.stderr


def test_config_security_section(tmp_path: Path) -> None:
    from companion.service._config import config_from_dict

    cfg = config_from_dict({"security": {"signing_key_file": "/k", "require_signed": True}})
    assert cfg.signing_key_file == "/k" and cfg.require_signed
    with pytest.raises(ConfigError, match=r"security\.require_signed"):
        config_from_dict({"security": {"require_signed": True}})
    with pytest.raises(ConfigError, match=r"security\.require_signed"):
        config_from_dict({"security": {"signing_key_file": "/k", "require_signed": "yes"}})


@pytest.mark.slow
async def test_signed_orbit_end_to_end_against_a_simulator_that_requires_signing(tmp_path: Path) -> None:
    """The sim refuses unsigned input; the service signs everything and takes only signed commands; `companion
    orbit --signing-key-file` flies; unsigned, wrongly signed and replayed commands are dropped and counted."""
    from companion.service import ControlState
    from companion.service.demo import R_M, TARGET_EAST_M, _until, takeoff

    key = tmp_path / "signing.key"
    generate_key_file(str(key))
    wrong = tmp_path / "wrong.key"
    generate_key_file(str(wrong))
    async with _signed_flight(str(key), tmp_path) as fl:
        core, svc = fl.core, fl.service
        await takeoff(fl, altitude_m=40.0)
        before = svc.link_counters()
        # the attack of the table: DO_ORBIT, FOLLOW_TARGET and stop claiming system id 255, unsigned
        atk = await asyncio.create_subprocess_exec(
            sys.executable,
            str(Path(__file__).with_name("_attacker.py")),
            "claim255",
            "127.0.0.1",
            str(fl.comp[0][1]),
            "1.0",
            stdout=asyncio.subprocess.PIPE,
        )
        said, _ = await atk.communicate()
        assert b"received=0" in said  # never answered
        assert svc.link_counters()["unsigned_dropped"] >= before["unsigned_dropped"] + 50
        assert core.request is None
        cli = [
            sys.executable,
            "-m",
            "companion",
            "orbit",
            "--endpoint",
            f"udpout:127.0.0.1:{fl.comp[0][1]}",
            "--local",
            f"0,{TARGET_EAST_M}",
            "--radius",
            str(R_M),
            "--direction",
            "cw",
            "--timeout",
            "2",
        ]
        r = await asyncio.create_subprocess_exec(
            *cli, "--signing-key-file", str(wrong), stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE
        )
        _, err = await r.communicate()
        assert r.returncode == 1 and b"no answer" in err and core.request is None
        assert svc.link_counters()["signed_bad"] > before.get("signed_bad", 0)
        r = await asyncio.create_subprocess_exec(
            *cli, "--signing-key-file", str(key), stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE
        )
        out, err = await r.communicate()
        assert r.returncode == 0 and b"ACCEPTED" in out, (out, err)
        try:
            await _until(lambda: core.state is ControlState.ACTIVE, 30.0, "OFFBOARD on a signing-only autopilot")
        finally:
            print([e.text for e in svc.events if "unsigned" not in e.text][-25:])
        # a replay of a captured signed stop (same bytes, from another socket) is refused
        frame = _capture_signed_stop(key, fl)
        n = svc.link_counters()["unsigned_dropped"]
        import socket

        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(frame, fl.comp[0])
            await asyncio.sleep(0.3)
            s.sendto(frame, fl.comp[0])
        await asyncio.sleep(0.3)
        assert core.state is ControlState.IDLE  # the first (fresh) one stopped it
        assert svc.link_counters()["unsigned_dropped"] == n + 1  # its replay was dropped


@contextlib.asynccontextmanager
async def _signed_flight(key_file: str, tmp: Path):  # type: ignore[no-untyped-def]
    """demo.flight's set-up with a key everywhere: the sim requires signing, the service require_signed.

    In lockstep (issue 13), as demo.flight(lockstep=True): the service follows the simulator's clock with the
    real default timeouts. At a wall-clock --speedup 10 this flight failed under load ("autopilot did not enter
    OFFBOARD": the 10 s mode timeout was 1 s of wall time)."""
    import json
    import re

    from companion.dynamics import DEFAULT_THESIS_LIMITS
    from companion.service import CompanionService, ServiceConfig
    from companion.service._clock import LockstepFollower
    from companion.service._sdnotify import SdNotifier
    from companion.service.client import GcsClient
    from companion.service.demo import COMPANION, LOCKSTEP_WALL_RATE, SPEED, Flight, _stop_sim, _until

    k = 10.0
    lim = tmp / "limits.json"
    lim.write_text(json.dumps(DEFAULT_THESIS_LIMITS.to_dict()))
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "sitl_bridge",
        "sim",
        "--flavor",
        "px4",
        "--vehicle",
        "plane",
        "--speedup",
        str(k),
        "--limits",
        str(lim),
        "--endpoint",
        "udpin:127.0.0.1:0",
        "--signing-key-file",
        key_file,
        "--require-signing",
        "--lockstep",
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    assert proc.stdout is not None
    line = (await asyncio.wait_for(proc.stdout.readline(), 20.0)).decode()
    m = re.search(r"local_ports=(\d+)", line)
    assert m and "signing=required" in line, line
    port = int(m.group(1))
    cfg = ServiceConfig(
        endpoint=f"udpout:127.0.0.1:{port}",
        speedup=1.0,  # (lockstep: service seconds are vehicle seconds; k is the sim's pace after we leave)
        limits=DEFAULT_THESIS_LIMITS,
        default_speed_mps=SPEED,
        latency_min_s=3.0,
        latency_factor=1.5,
        latency_margin_s=1.0,
        signing_key_file=key_file,
        require_signed=True,
        timestamp_file=str(tmp / "ts"),
    )
    service = CompanionService(
        cfg,
        planner="companion.baselines:plan_dubins",
        notifier=SdNotifier(None),
        clock=LockstepFollower(system_id=1, component_id=COMPANION),
    )
    gcs = GcsClient(signing=Signing(load_key(key_file), link_id=1))
    try:
        await service.start()
        fl = Flight(proc, port, service, gcs, LOCKSTEP_WALL_RATE)
        await gcs.start(fl.sim + fl.comp, heartbeat_period_s=0.1)
        await _until(lambda: gcs.tm.flavor is not None and gcs.tm.position_ned_m is not None, 60.0, "heartbeat")
        await gcs.set_param("COM_OF_LOSS_T", 5.0, peers=fl.sim)
        yield fl
    finally:
        await service.shutdown("test over")
        await gcs.close()
        await _stop_sim(proc)
        if proc.stderr is not None:
            print((await proc.stderr.read()).decode()[-2000:])


def _capture_signed_stop(key: Path, fl) -> bytes:  # type: ignore[no-untyped-def]
    m = mavlink.MAVLink(None, srcSystem=255, srcComponent=191)
    Signing(load_key(str(key)), link_id=3).attach(m)
    return bytes(mavlink.MAVLink_command_long_message(1, 191, 193, 0, 0, 0, 0, 0, 0, 0, 0).pack(m))
