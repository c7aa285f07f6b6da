"""`companion fuzz`: hostile MAVLink at the service's and the simulator's sockets during a lockstep flight.

``companion fuzz --frames N --target service|sim|both --seed S --out DIR`` flies the PX4 copter of the fault
matrix, sends N frames at each target while the companion streams setpoints (:mod:`companion.fuzz._run`), and
checks that both processes lived, that every setpoint the simulator received was finite, within the limits and
on the plan, that memory stayed bounded and that the setpoint intervals matched the no-fuzz baseline. Writes
``DIR/fuzz.json`` and ``DIR/fuzz.md``; exit 0 when every check passed, 1 otherwise, 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import sys

HELP = "send hostile MAVLink frames at the service and the simulator while they fly (lockstep), and check them"
EXAMPLES = """examples:
  companion fuzz --frames 10000 --out fuzz/                 # both targets, about half a minute
  companion fuzz --frames 1000000 --seed 1 --out fuzz/      # the full run of docs/reliability.md
  companion fuzz --frames 100000 --target sim --out fuzz/"""

MAX_FRAMES = 100_000_000
#: the service's own warnings about every refused frame (rate limited, still thousands) would bury the report
DEFAULT_LOG_LEVEL = "error"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=10_000, metavar="N", help="frames sent at each target")
    parser.add_argument("--target", choices=("service", "sim", "both"), default="both", help="which sockets")
    parser.add_argument("--seed", type=int, default=1, help="seed of the frame generator")
    parser.add_argument("--out", required=True, metavar="DIR", help="where fuzz.json and fuzz.md go")
    parser.add_argument(
        "--window",
        type=float,
        default=10.0,
        metavar="S",
        help="vehicle seconds the frames are spread over (more frames per datagram when shorter)",
    )


def run(args: argparse.Namespace) -> int:
    import asyncio
    import math

    from companion.errors import ConfigError
    from companion.fuzz._run import FuzzConfig, markdown, run_fuzz, write_report

    if not 1 <= args.frames <= MAX_FRAMES:
        raise ConfigError("--frames", f"must be in [1, {MAX_FRAMES}], got {args.frames}")
    if not (math.isfinite(args.window) and 1.0 <= args.window <= 3600.0):
        raise ConfigError("--window", f"must be in [1, 3600] s, got {args.window}")

    def progress(text: str) -> None:
        print(f"companion fuzz: {text}", file=sys.stderr, flush=True)

    cfg = FuzzConfig(frames=args.frames, target=args.target, seed=args.seed, window_s=args.window)
    report = asyncio.run(run_fuzz(cfg, log=progress))
    write_report(args.out, report)
    print(markdown(report), end="")
    return 0 if report["ok"] else 1
