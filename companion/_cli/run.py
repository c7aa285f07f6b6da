"""`companion run`: the service itself (what deploy/companion.service starts)."""

from __future__ import annotations

import argparse
import asyncio
import logging
import os
import signal
import sys
from typing import Any

HELP = "run the companion service: watch the vehicle, take orbit requests, stream optimal transfers"
DEFAULT_LOG_LEVEL = "info"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", help="TOML configuration (see deploy/companion.toml)")
    parser.add_argument("--endpoint", help="override link.endpoint (udpin:HOST:PORT, udpout:, tcp:, /dev/X:BAUD)")
    parser.add_argument("--speedup", type=float, help="override rates.speedup (for simulators only)")
    parser.add_argument("--record", "--recording", dest="recording", metavar="FILE.rrd", help="override recording.path")
    parser.add_argument(
        "--rerun-connect", metavar="ADDR", help="also stream the recording live to a Rerun viewer at HOST:PORT"
    )
    parser.add_argument("--planner", default=None, help=argparse.SUPPRESS)  # module:function, for tests


def build_config(args: argparse.Namespace):  # -> ServiceConfig
    import dataclasses

    from companion.errors import ConfigError
    from companion.service._config import ServiceConfig, load_config
    from companion.service._transport import parse_endpoint

    cfg = load_config(args.config) if args.config else ServiceConfig()
    changes: dict[str, Any] = {}
    if args.endpoint is not None:
        parse_endpoint(args.endpoint, field="--endpoint")
        changes["endpoint"] = args.endpoint
    if args.speedup is not None:
        if not 0.0 < args.speedup <= 100.0:
            raise ConfigError("--speedup", f"must be in (0, 100], got {args.speedup}")
        changes["speedup"] = args.speedup
    if args.recording is not None:
        changes["recording_path"] = args.recording
    return dataclasses.replace(cfg, **changes) if changes else cfg


def recording_path(template: str) -> str | None:
    if not template:
        return None
    import datetime

    return template.replace("{time}", datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ"))


def _prune_recordings(cfg: Any, path: str, log: logging.Logger) -> None:
    """[recording] keep_count / keep_days: old recordings of this path's pattern go before a new one starts."""
    import time

    from companion.service._retention import prune

    res = prune(
        cfg.recording_path,
        keep_count=cfg.recording_keep_count,
        keep_days=cfg.recording_keep_days,
        now_s=time.time(),
        exclude=path,
    )
    if res.deleted:
        log.info(
            "recording retention: deleted %d old recording(s), %.1f MB (keep_count %d, keep_days %g)",
            len(res.deleted),
            res.freed_bytes / 1e6,
            cfg.recording_keep_count,
            cfg.recording_keep_days,
        )
    for err in res.errors:
        log.warning("recording retention: %s", err)


async def _main(args: argparse.Namespace, cfg, path: str | None) -> int:
    from companion.service._recorder import open_recorder
    from companion.service._shell import CompanionService
    from companion.service._worker import DEFAULT_PLANNER

    log = logging.getLogger("companion.service")
    rec = open_recorder(path, connect_addr=args.rerun_connect, on_status=lambda s: log.warning("recorder: %s", s))
    service = CompanionService(cfg, planner=args.planner or DEFAULT_PLANNER, recorder=rec)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    # SIGHUP (the terminal went away) and SIGINT (Ctrl-C) take SIGTERM's graceful path: hold if in control, flush
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        loop.add_signal_handler(sig, service.request_stop, sig, stop)
    return await service.run(stop)


def run(args: argparse.Namespace) -> int:
    from companion.errors import LinkError

    cfg = build_config(args)
    log = logging.getLogger("companion.service")
    path = recording_path(cfg.recording_path)
    if path:
        log.info("recording to %s", os.path.abspath(path))
        _prune_recordings(cfg, path, log)
    else:
        log.info("recording off (recording.path is empty)")
    log.info("waiting for the autopilot's HEARTBEAT on %s", cfg.endpoint)
    try:
        return asyncio.run(_main(args, cfg, path))
    except LinkError as exc:
        print(f"companion run: error: {exc}", file=sys.stderr)
        return 1
