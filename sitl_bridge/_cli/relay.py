"""``sitl-bridge relay``: forward MAVLink both ways between two endpoints, injecting seeded faults.

Prints ``sitl-bridge: ready relay a=... b=... seed=S`` on stdout once both sockets are up (a listener's port 0
replaced by the port bound), the counters (one line per direction) on SIGUSR1 and at exit, and exits 0 on
SIGTERM or Ctrl-C. Exit codes: 0 stopped by a signal, 1 a socket could not be opened, 2 bad input (one line
naming the flag). See docs/relay.md.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import signal
import sys

from companion.errors import ConfigError, LinkError
from sitl_bridge._relay_core import FaultConfig, Outage
from sitl_bridge.relay import Endpoint, Relay, format_stats, parse_endpoint

HELP = "forward MAVLink between two endpoints with seeded loss, delay, jitter, duplication, reordering, corruption"

_PROG = "sitl-bridge relay"


def configure(parser: argparse.ArgumentParser) -> None:
    # Every value is read as a string and checked in run(), so that a bad value gives one line naming the flag.
    parser.add_argument("--a", metavar="ENDPOINT", help="side A: udpin:HOST:PORT, udpout:HOST:PORT, tcp:, tcpin:")
    parser.add_argument("--b", metavar="ENDPOINT", help="side B (same spellings)")
    parser.add_argument("--loss", metavar="P", default="0", help="probability a frame is dropped (default 0)")
    parser.add_argument("--delay-ms", metavar="D", default="0", help="one-way delay in ms (default 0)")
    parser.add_argument(
        "--jitter-ms", metavar="J", default="0", help="extra delay drawn uniformly from [0, J) ms per frame"
    )
    parser.add_argument("--dup", metavar="P", default="0", help="probability a frame is delivered twice")
    parser.add_argument(
        "--reorder", metavar="P", default="0", help="probability a frame is held back behind the next one"
    )
    parser.add_argument(
        "--corrupt", metavar="P", default="0", help="probability one payload/checksum byte of a frame is flipped"
    )
    parser.add_argument(
        "--outage",
        metavar="START_S:LEN_S",
        action="append",
        default=[],
        help="drop everything from START_S for LEN_S seconds after start (repeatable)",
    )
    parser.add_argument("--seed", metavar="S", default="0", help="random seed (integer, default 0)")
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="a lockstep simulator on one side: delays and outages in simulation time; its ticks and "
        "acks pass untouched",
    )


def _number(flag: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(flag, f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ConfigError(flag, f"must be finite, got {text!r}")
    return value


def _probability(flag: str, text: str) -> float:
    value = _number(flag, text)
    if not 0.0 <= value <= 1.0:
        raise ConfigError(flag, f"must be a probability in [0, 1], got {text}")
    return value


def _duration_ms(flag: str, text: str) -> float:
    value = _number(flag, text)
    if value < 0.0:
        raise ConfigError(flag, f"must be >= 0 ms, got {text}")
    return value


def _outage(text: str) -> Outage:
    start_text, sep, length_text = text.partition(":")
    if not sep:
        raise ConfigError("--outage", f"expected START_S:LEN_S (e.g. 5:2), got {text!r}")
    start_s = _number("--outage", start_text)
    length_s = _number("--outage", length_text)
    if start_s < 0.0:
        raise ConfigError("--outage", f"START_S must be >= 0, got {start_text}")
    if length_s <= 0.0:
        raise ConfigError("--outage", f"LEN_S must be > 0, got {length_text}")
    return Outage(start_s, length_s)


def _parse(args: argparse.Namespace) -> tuple[Endpoint, Endpoint, FaultConfig]:
    endpoints = []
    for flag, text in (("--a", args.a), ("--b", args.b)):
        if text is None:
            raise ConfigError(flag, "is required (e.g. udpin:127.0.0.1:14550)")
        endpoints.append(parse_endpoint(text, flag))
    try:
        seed = int(args.seed)
    except ValueError:
        raise ConfigError("--seed", f"expected an integer, got {args.seed!r}") from None
    config = FaultConfig(
        loss_p=_probability("--loss", args.loss),
        delay_ms=_duration_ms("--delay-ms", args.delay_ms),
        jitter_ms=_duration_ms("--jitter-ms", args.jitter_ms),
        dup_p=_probability("--dup", args.dup),
        reorder_p=_probability("--reorder", args.reorder),
        corrupt_p=_probability("--corrupt", args.corrupt),
        outages=tuple(_outage(text) for text in args.outage),
        seed=seed,
    )
    return endpoints[0], endpoints[1], config


def run(args: argparse.Namespace) -> int:
    try:
        a, b, config = _parse(args)
    except ConfigError as exc:
        print(f"{_PROG}: error: {exc}", file=sys.stderr)
        return 2
    return asyncio.run(_serve(a, b, config, lockstep=bool(getattr(args, "lockstep", False))))


async def _serve(a: Endpoint, b: Endpoint, config: FaultConfig, *, lockstep: bool = False) -> int:
    relay = Relay(a, b, config, lockstep=lockstep)
    try:
        await relay.start()
    except LinkError as exc:
        print(f"{_PROG}: error: {exc}", file=sys.stderr)
        return 1

    def print_stats() -> None:
        for line in format_stats(relay.stats):
            print(f"{_PROG}: {line}", flush=True)

    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    loop.add_signal_handler(signal.SIGTERM, stop.set)
    loop.add_signal_handler(signal.SIGINT, stop.set)
    loop.add_signal_handler(signal.SIGUSR1, print_stats)
    print(
        f"sitl-bridge: ready relay a={relay.endpoint_text('a')} b={relay.endpoint_text('b')} seed={config.seed}"
        + (" lockstep=1" if lockstep else ""),
        flush=True,
    )
    try:
        await stop.wait()
    finally:
        for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGUSR1):
            loop.remove_signal_handler(sig)
        await relay.stop()
    print_stats()
    return 0
