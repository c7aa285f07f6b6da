"""`sitl-bridge sim`: run the simulated vehicle on UDP endpoints until Ctrl-C or SIGTERM (exit 0)."""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from companion.dynamics import VehicleLimits
from companion.errors import ConfigError

if TYPE_CHECKING:
    from sitl_bridge.simulator import Simulator

HELP = "run a simulated PX4/ArduPilot point-mass vehicle on MAVLink UDP endpoints"

_LIMIT_KEYS = ("v_min_mps", "v_max_mps", "accel_body_x_mps2", "accel_body_y_mps2", "r_min_m")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--flavor", choices=("px4", "ardupilot"), default="px4", help="autopilot to imitate")
    parser.add_argument("--vehicle", choices=("plane", "copter"), default="plane", help="vehicle kind")
    parser.add_argument(
        "--endpoint",
        action="append",
        default=[],
        metavar="udpout:HOST:PORT|udpin:HOST:PORT",
        help="MAVLink endpoint (repeatable); default udpout:127.0.0.1:14540",
    )
    parser.add_argument("--home", default=None, metavar="LAT,LON,ALT", help="home, degrees and metres AMSL")
    parser.add_argument("--limits", default=None, metavar="FILE.json", help="VehicleLimits as a JSON object")
    parser.add_argument("--wind", default=None, metavar="N,E", help="constant wind, m/s, local NED")
    parser.add_argument("--gust-std", type=float, default=0.0, metavar="MPS", help="gust standard deviation")
    parser.add_argument(
        "--position-noise", type=float, default=0.0, metavar="M", help="standard deviation of the reported position"
    )
    parser.add_argument("--speedup", type=float, default=1.0, metavar="K", help="run K times faster than real time")
    parser.add_argument("--seed", type=int, default=0, help="seed for wind gusts and sensor noise")
    parser.add_argument("--sysid", type=int, default=1, help="MAVLink system id (default 1)")
    parser.add_argument(
        "--signing-key-file",
        default=None,
        metavar="FILE",
        help="MAVLink 2 signing key (64 hex characters, mode 0600): sign everything sent",
    )
    parser.add_argument(
        "--require-signing",
        action="store_true",
        help="with --signing-key-file: refuse unsigned input, as an autopilot set up for signing",
    )
    parser.add_argument(
        "--response",
        choices=("autopilot", "ideal"),
        default="autopilot",
        help="autopilot: the flavour's own position control (default); ideal: a perfect tracker",
    )
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="be the time master: time moves only when every lockstep follower (the companion in a "
        "simulated flight) has caught up; --speedup K is the pace once they have left",
    )


def _floats(text: str, n: int, field: str, what: str) -> tuple[float, ...]:
    parts = text.split(",")
    if len(parts) != n:
        raise ConfigError(field, f"must be {what}, got {text!r}")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise ConfigError(field, f"must be {what} (numbers), got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise ConfigError(field, f"must be finite numbers, got {text!r}")
    return values


def load_limits(path: str) -> VehicleLimits:
    """A VehicleLimits from a JSON object (or a scenario file's ``"limits"`` object)."""
    try:
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise ConfigError("limits", f"cannot read {path}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise ConfigError("limits", f"{path} is not valid JSON: {exc.msg} at line {exc.lineno}") from None
    if isinstance(data, dict) and isinstance(data.get("limits"), dict):
        data = data["limits"]
    if not isinstance(data, dict):
        raise ConfigError("limits", f"{path} must hold a JSON object")
    unknown = sorted(set(data) - set(_LIMIT_KEYS))
    if unknown:
        raise ConfigError(f"limits.{unknown[0]}", f"unknown key (expected {', '.join(_LIMIT_KEYS)})")
    missing = [k for k in _LIMIT_KEYS if k not in data]
    if missing:
        raise ConfigError(f"limits.{missing[0]}", "missing")
    try:
        return VehicleLimits(**data)
    except TypeError as exc:
        raise ConfigError("limits", str(exc)) from None


def build(args: argparse.Namespace) -> Simulator:
    """The Simulator the arguments describe (ConfigError for bad ones)."""
    from sitl_bridge.autopilot import AutopilotConfig
    from sitl_bridge.clock import ScaledClock
    from sitl_bridge.protocol import Home
    from sitl_bridge.simulator import Endpoint, Simulator
    from sitl_bridge.vehicle import VehicleConfig, WindModel, default_limits

    endpoints = [Endpoint.parse(e) for e in (args.endpoint or ["udpout:127.0.0.1:14540"])]
    home = Home()
    if args.home is not None:
        lat, lon, alt = _floats(args.home, 3, "home", "LAT,LON,ALT")
        if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0):
            raise ConfigError("home", f"latitude must be in (-90, 90) and longitude in [-180, 180], got {args.home}")
        home = Home(lat_deg=lat, lon_deg=lon, alt_m=alt)
    wind_n, wind_e = _floats(args.wind, 2, "wind", "N,E in m/s") if args.wind is not None else (0.0, 0.0)
    limits = load_limits(args.limits) if args.limits is not None else default_limits(args.vehicle)
    vcfg = VehicleConfig(
        kind=args.vehicle,
        limits=limits,
        wind=WindModel(north_mps=wind_n, east_mps=wind_e, gust_std_mps=args.gust_std),
        position_noise_std_m=args.position_noise,
    )
    config = AutopilotConfig(
        flavor=args.flavor, vehicle=vcfg, home=home, system_id=args.sysid, seed=args.seed, response=args.response
    )
    signing = None
    if args.signing_key_file is not None:
        from companion.service._signing import load_key
        from sitl_bridge.protocol import SimSigning

        signing = SimSigning(
            load_key(args.signing_key_file, field="--signing-key-file"),
            flavor=args.flavor,
            require=args.require_signing,
        )
    elif args.require_signing:
        raise ConfigError("--require-signing", "needs --signing-key-file")
    if getattr(args, "lockstep", False):
        from sitl_bridge._lockstep import LockstepClock

        return Simulator(config, endpoints, clock=LockstepClock(args.speedup, system_id=args.sysid), signing=signing)
    return Simulator(config, endpoints, clock=ScaledClock(args.speedup), signing=signing)


async def _serve(args: argparse.Namespace) -> int:
    sim = build(args)
    try:
        await sim.start()
    except OSError as exc:
        raise ConfigError("endpoint", f"cannot open socket: {exc.strerror or exc}") from None
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    shown = ",".join(
        f"{ep.kind}:{ep.host}:{ep.port if ep.kind == 'udpout' else port}"
        for ep, port in zip(sim.endpoints, sim.bound_ports, strict=True)
    )
    local = ",".join(str(p) for p in sim.bound_ports)
    print(
        f"sitl-bridge: ready flavor={args.flavor} vehicle={args.vehicle} endpoints={shown} local_ports={local} "
        f"speedup={args.speedup:g} sysid={args.sysid}"
        + (" lockstep=1" if args.lockstep else "")
        + (f" signing={'required' if args.require_signing else 'on'}" if args.signing_key_file else ""),
        flush=True,
    )
    try:
        await stop.wait()
    finally:
        await sim.stop()
        for (host, port), rx in sim.link_stats().items():  # as PX4's `mavlink status` shows them
            print(  # (the link's totals: what `companion fuzz` counts)
                f"sitl-bridge: link {host}:{port}: frames {rx.received}, parse errors {rx.parse_errors}",
                file=sys.stderr,
                flush=True,
            )
            for (sysid, compid), c in rx.components.items():
                print(
                    f"sitl-bridge: link {host}:{port} from {sysid}/{compid}: received {c.received}, lost {c.lost}",
                    file=sys.stderr,
                    flush=True,
                )
        if sim.autopilot.codec.signing is not None:
            print(
                f"sitl-bridge: unsigned frames refused: {sim.autopilot.codec.signing.rejected}",
                file=sys.stderr,
                flush=True,
            )
    return 0


def run(args: argparse.Namespace) -> int:
    try:
        return asyncio.run(_serve(args))
    except ConfigError as exc:
        print(f"sitl-bridge sim: error: {exc}", file=sys.stderr)
        return 2
