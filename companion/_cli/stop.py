"""`companion stop`: tell a running companion to let go (it stops streaming and asks the autopilot to hold)."""

from __future__ import annotations

import argparse

HELP = "tell the companion to stop guiding (MAV_CMD_DO_PAUSE_CONTINUE 0 to component 191; autopilot holds)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--endpoint",
        default="udpout:127.0.0.1:14540",
        metavar="ENDPOINT",
        help="where the companion (or the router in front of it) listens: udpout:HOST:PORT or udpout://HOST:PORT",
    )
    parser.add_argument("--sysid", type=int, default=1, metavar="ID", help="the vehicle's system id")
    parser.add_argument("--timeout", type=float, default=3.0, metavar="S", help="seconds to wait for the COMMAND_ACK")
    from companion._cli.orbit import add_signing_argument

    add_signing_argument(parser)


def run(args: argparse.Namespace) -> int:
    import asyncio

    from companion._cli.orbit import send_to_companion, udpout_address

    addr = udpout_address(args.endpoint)
    return asyncio.run(
        send_to_companion(
            addr,
            193,
            (0.0,),
            frame=None,
            x=0,
            y=0,
            sysid=args.sysid,
            timeout_s=args.timeout,
            what="stop",
            signing_key_file=args.signing_key_file,
        )
    )
