"""`companion orbit`: ask a running companion (component 191) to join a circle, over MAVLink."""

from __future__ import annotations

import argparse
import math
import sys

HELP = "ask the companion to transfer to a circle and orbit it (MAV_CMD_DO_ORBIT to component 191)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--endpoint",
        default="udpout:127.0.0.1:14540",
        metavar="ENDPOINT",
        help="where the companion (or the router in front of it) listens: udpout:HOST:PORT or udpout://HOST:PORT",
    )
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--local", metavar="NORTH,EAST", help="centre in local NED metres from home")
    where.add_argument("--global", dest="glob", metavar="LAT,LON", help="centre in degrees")
    parser.add_argument("--radius", type=float, required=True, metavar="M", help="radius, m (> 0)")
    parser.add_argument(
        "--direction",
        choices=("cw", "ccw", "either"),
        default="either",
        help="direction of travel seen from above (default: either, the planner picks)",
    )
    parser.add_argument(
        "--speed", type=float, default=math.nan, metavar="MPS", help="speed on the circle, m/s (default: v_min)"
    )
    parser.add_argument("--sysid", type=int, default=1, metavar="ID", help="the vehicle's system id")
    parser.add_argument("--timeout", type=float, default=3.0, metavar="S", help="seconds to wait for the COMMAND_ACK")
    add_signing_argument(parser)


def add_signing_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--signing-key-file",
        default=None,
        metavar="FILE",
        help="sign the command with this MAVLink 2 key (64 hex characters, mode 0600; see "
        "`companion keygen`), as a companion with [security] signing_key_file requires",
    )


def _pair(text: str, field: str) -> tuple[float, float]:
    from companion.errors import ConfigError

    parts = text.split(",")
    try:
        a, b = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(field, f"must be two numbers A,B, got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ConfigError(field, f"must be finite, got {text!r}")
    return a, b


def udpout_address(endpoint: str) -> tuple[str, int]:
    from companion.errors import ConfigError
    from companion.service._transport import parse_endpoint

    ep = parse_endpoint(endpoint, field="--endpoint")
    if ep.kind != "udpout":
        raise ConfigError("--endpoint", f"the command-line clients speak udpout:HOST:PORT only, got {endpoint!r}")
    return ep.host, ep.port


def run(args: argparse.Namespace) -> int:
    import asyncio

    from companion.errors import ConfigError

    addr = udpout_address(args.endpoint)
    if not math.isfinite(args.radius) or args.radius <= 0:
        raise ConfigError("--radius", f"must be a finite number > 0, got {args.radius}")
    if not math.isnan(args.speed) and (not math.isfinite(args.speed) or args.speed <= 0):
        raise ConfigError("--speed", f"must be a finite number > 0, got {args.speed}")
    radius = -args.radius if args.direction == "ccw" else args.radius
    either = -1.0 if args.direction == "either" else 0.0
    if args.local:
        n, e = _pair(args.local, "--local")
        frame, x, y = 1, round(n * 1e4), round(e * 1e4)
    else:
        lat, lon = _pair(args.glob, "--global")
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise ConfigError("--global", f"latitude/longitude out of range: {args.glob}")
        frame, x, y = 6, round(lat * 1e7), round(lon * 1e7)  # MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    params = (radius, args.speed, 0.0, either, 0.0, 0.0, math.nan)
    return asyncio.run(
        send_to_companion(
            addr,
            34,
            params,
            frame=frame,
            x=x,
            y=y,
            sysid=args.sysid,
            timeout_s=args.timeout,
            what="orbit",
            signing_key_file=args.signing_key_file,
        )
    )


async def send_to_companion(
    addr: tuple[str, int],
    command: int,
    params: tuple[float, ...],
    *,
    frame: int | None,
    x: int,
    y: int,
    sysid: int,
    timeout_s: float,
    what: str,
    signing_key_file: str | None = None,
) -> int:
    import asyncio

    from companion.errors import LinkTimeout
    from companion.service._signing import Signing, load_key
    from companion.service.client import GcsClient

    signing = Signing(load_key(signing_key_file, field="--signing-key-file")) if signing_key_file else None
    gcs = GcsClient(signing=signing)
    await gcs.start([addr])
    try:
        result = await gcs.command(
            191, command, params, frame=frame, x=x, y=y, target_system=sysid, timeout_s=timeout_s
        )
        await asyncio.sleep(0.05)  # the STATUSTEXT that explains a refusal follows the ACK
    except LinkTimeout:
        err = gcs.last_send_error
        if err is not None:  # never hidden: a socket that cannot reach the host says why (issue 10 row 8)
            why = getattr(err, "strerror", None) or str(err)
            print(f"companion {what}: error: cannot send to {addr[0]}:{addr[1]}: {why}", file=sys.stderr)
        else:
            print(
                f"companion {what}: error: no answer from the companion at {addr[0]}:{addr[1]}"
                + (" (is it set up for signing with the same key?)" if signing is None else ""),
                file=sys.stderr,
            )
        return 1
    finally:
        await gcs.close()
    text = gcs.last_text_from(191)
    names = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED"}
    print(f"companion {what}: {names.get(result, result)}" + (f" ({text})" if text and result else ""))
    return 0 if result == 0 else 1
