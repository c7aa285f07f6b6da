"""`companion fuzz`: hostile frames at the service's and the simulator's sockets while they fly (the shell).

The flight is the fault matrix's (:mod:`companion.soak._cells`), in lockstep: a PX4 copter in ``sitl-bridge
sim`` (a subprocess), the companion service in this process, ``sitl-bridge relay`` between them (in this
process), a scripted ground station. The copter takes off to 30 m and the ground station asks the companion
for a 50 m circle 150 m east; once the companion streams setpoints, :data:`BASELINE_S` of vehicle time are
measured with nobody fuzzing, then the fuzz frames (:mod:`companion.fuzz._frames`) are sent, spread over
about ``window_s`` of vehicle time, then :data:`TAIL_S` more are flown.

Where the frames go, over loopback UDP:

- **the service's socket**, from :data:`SERVICE_PEERS` source ports: :data:`SERVICE_AUTH_PEERS` of them first
  send a ground station's HEARTBEAT (so, with signing off, they count as authenticated: 500 datagrams/s), the
  others do not (50 datagrams/s, ``docs/security.md``); each port is paced below its budget in vehicle time, so
  its frames reach the parser, and several frames go in one datagram to reach a million within the window;
- **the autopilot's own address**: through the relay's socket that the companion pinned (``Relay.inject``),
  frames that pass pinning (``pinned`` kind);
- **the simulator's socket**, from :data:`SIM_PEERS` source ports (fewer than the simulator's 16 remembered
  clients, so that it keeps the companion's relay among them).

Lockstep is used for the rate check: the fuzzer's load slows vehicle time down instead of bending it, so the
setpoint intervals at the simulator compare with the no-fuzz baseline whatever the machine does.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import os
import re
import socket
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from companion.fuzz._checks import (
    PLAN_TOLERANCE_M,
    DeliveredSetpoint,
    interval_stats_ms,
    memory_bounded,
    off_plan_m,
    rate_kept,
    setpoint_problem,
)
from companion.fuzz._frames import FrameMaker

__all__ = ["FuzzConfig", "run_fuzz"]

SERVICE_MIX: tuple[tuple[str, int], ...] = (
    ("random", 14),
    ("truncated", 10),
    ("oversized", 6),
    ("bad_crc", 10),
    ("valid", 32),
    ("command", 12),
    ("gcs_hostile", 4),
    ("spoof", 12),
)
SIM_MIX: tuple[tuple[str, int], ...] = (
    ("random", 14),
    ("truncated", 10),
    ("oversized", 6),
    ("bad_crc", 10),
    ("valid", 46),
    ("sim_command", 14),
)
SERVICE_PEERS = 12
SERVICE_AUTH_PEERS = 9
SIM_PEERS = 6
#: datagrams per second of vehicle time from each port: below the service's budgets (50/s, 500/s)
UNAUTH_RATE_PER_S = 40.0
AUTH_RATE_PER_S = 400.0
PINNED_RATE_PER_S = 300.0
SIM_RATE_PER_S = 400.0
#: share of the service's frames sent from the autopilot's own address
PINNED_SHARE = 0.10
BASELINE_S = 5.0
TAIL_S = 2.0
MAX_DATAGRAM_BYTES = 65000
RSS_EVERY_S = 0.25  # vehicle s
CIRCLE_NE_M = (0.0, 150.0)
RADIUS_M = 50.0
SPEED_MPS = 5.0
ALTITUDE_M = 30.0
MSG_SET_POSITION_TARGET_LOCAL_NED = 84
SETPOINT_PERIOD_S = 0.05  # the service's default stream (20 Hz)
_LINK_LINE = re.compile(r"^sitl-bridge: link 127\.0\.0\.1:(\d+): frames (\d+), parse errors (\d+)")


@dataclass(frozen=True, slots=True)
class FuzzConfig:
    """``frames`` for each target; ``target`` ``service``, ``sim`` or ``both``; ``window_s`` the vehicle time
    the frames are spread over; ``max_wall_s`` a bound on the whole run (None: from ``frames``)."""

    frames: int = 1_000_000
    target: str = "both"
    seed: int = 1
    window_s: float = 10.0
    max_wall_s: float | None = None


@dataclass
class _Stream:
    name: str
    target: str
    send: Callable[[bytes], Any]
    rate_per_s: float
    per_datagram: int
    n_items: int
    maker: FrameMaker
    mix: tuple[tuple[str, int], ...]
    address: tuple[str, int] | None = None
    items: int = 0
    datagrams: int = 0
    send_errors: int = 0
    hello_datagrams: int = 0  # (a ground station's HEARTBEAT sent first: not a fuzz frame)
    kinds: Counter[str] = field(default_factory=Counter)

    @property
    def done(self) -> bool:
        return self.items >= self.n_items

    def send_one(self) -> None:
        k = min(self.per_datagram, self.n_items - self.items)
        kinds = self.maker.rng.choices([m[0] for m in self.mix], [m[1] for m in self.mix], k=k)
        data = b"".join(self.maker.item(kind).data for kind in kinds)[:MAX_DATAGRAM_BYTES]
        self.kinds.update(kinds)
        self.items += k
        self.datagrams += 1
        try:
            if self.send(data) is False:
                self.send_errors += 1
        except OSError:
            self.send_errors += 1


def _rss_kib(pid: int | str = "self") -> int:
    with contextlib.suppress(OSError):
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return -1


class _ErrorLog(logging.Handler):
    """Counts ERROR records of the companion's loggers (``log.exception`` of a handler or a timer that failed)."""

    def __init__(self) -> None:
        super().__init__(logging.ERROR)
        self.records: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(f"{record.name}: {record.getMessage()}")


def _udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # (what the targets send back is not read)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    return s


def _sender(sock: socket.socket, address: tuple[str, int]) -> Callable[[bytes], Any]:
    return lambda data: sock.sendto(data, address)


def _per_datagram(n: int, rate_per_s: float, window_s: float) -> int:
    return max(1, math.ceil(n / max(1.0, rate_per_s * window_s)))


def _decode_setpoint(data: bytes, t_s: float) -> DeliveredSetpoint | None:
    from pymavlink.dialects.v20 import common as mavlink

    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    for m in parser.parse_buffer(data) or []:
        if m.get_msgId() == MSG_SET_POSITION_TARGET_LOCAL_NED:
            return DeliveredSetpoint(
                t_s, (m.x, m.y, m.z), (float(m.vx), float(m.vy), float(m.vz)), (m.afx, m.afy, m.afz)
            )
    return None


async def run_fuzz(cfg: FuzzConfig, *, log: Callable[[str], None] = lambda text: None) -> dict[str, Any]:
    """Fly, fuzz, check; returns the report (``ok`` False when a check failed, ``checks`` says which)."""
    from companion.service import ControlState
    from companion.service.demo import (
        COPTER_AIRFRAME,
        COPTER_LIMITS,
        DemoFailed,
        _until,
        flight,
        request_orbit,
        takeoff,
    )
    from sitl_bridge.autopilot import _COMMANDS
    from sitl_bridge.relay import Relay

    fuzz_service = cfg.target in ("service", "both")
    fuzz_sim = cfg.target in ("sim", "both")
    max_wall_s = cfg.max_wall_s if cfg.max_wall_s is not None else 600.0 + cfg.frames * 1e-3
    report: dict[str, Any] = {
        "frames_per_target": cfg.frames,
        "target": cfg.target,
        "seed": cfg.seed,
        "clock": "lockstep (simulation time)",
        "ok": False,
        "failure": None,
    }
    wall0 = time.monotonic()
    load0 = os.getloadavg()
    errors = _ErrorLog()
    logging.getLogger("companion").addHandler(errors)
    loop = asyncio.get_running_loop()
    loop_errors: list[str] = []
    old_handler = loop.get_exception_handler()
    loop.set_exception_handler(lambda lp, ctx: loop_errors.append(str(ctx.get("exception") or ctx.get("message"))))
    relays: list[Relay] = []
    setpoints: list[DeliveredSetpoint] = []
    schedules: list[Any] = []
    sockets: list[socket.socket] = []
    streams: list[_Stream] = []
    sim_proc: Any = None
    checks: dict[str, bool] = {}
    try:
        async with contextlib.AsyncExitStack() as stack:

            async def via(port: int) -> str:
                relay = Relay("udpin:127.0.0.1:0", f"udpout:127.0.0.1:{port}", lockstep=True)
                relay.watch_msgids = frozenset({MSG_SET_POSITION_TARGET_LOCAL_NED})
                await stack.enter_async_context(relay)
                relays.append(relay)
                return f"udpout:127.0.0.1:{relay.local_address('a')[1]}"

            async with flight(
                flavor="px4",
                vehicle="copter",
                speedup=20.0,
                lockstep=True,
                via=via,
                limits=COPTER_AIRFRAME,
                service_limits=COPTER_LIMITS,
                default_speed_mps=SPEED_MPS,
            ) as fl:
                relay, svc, core = relays[0], fl.service, fl.core
                sim_proc = fl.proc

                def remember(sched: Any) -> None:
                    if not schedules or schedules[-1] is not sched:
                        schedules.append(sched)

                def delivered(lane: str, data: bytes, now_s: float) -> None:
                    if lane != "a_to_b":
                        return
                    remember(core.schedule)
                    sp = _decode_setpoint(data, svc.now_s())
                    if sp is not None:
                        setpoints.append(sp)

                relay.on_delivered = delivered
                await takeoff(fl, ALTITUDE_M)
                log(f"airborne at t {svc.now_s():.1f} s; asking the companion for the circle")
                if await request_orbit(fl, CIRCLE_NE_M, RADIUS_M, speed_mps=SPEED_MPS) != 0:
                    raise DemoFailed(f"orbit refused: {core.last_refusal}")
                await _until(lambda: core.streaming, 120.0, "the companion's setpoint stream")
                request0 = core.request
                pin0 = svc.guard.pin
                t_base0 = svc.now_s() + 1.0
                samples: list[dict[str, Any]] = []

                async def poll() -> None:
                    next_rss = 0.0
                    while True:
                        remember(core.schedule)
                        now = svc.now_s()
                        if now >= next_rss:
                            samples.append(
                                {
                                    "t_s": now,
                                    "items": sum(s.items for s in streams),
                                    "rss_kib": _rss_kib(),
                                    "sim_rss_kib": _rss_kib(fl.proc.pid),
                                }
                            )
                            next_rss = now + RSS_EVERY_S
                        await asyncio.sleep(0.002)

                poller = asyncio.create_task(poll())
                stack.callback(poller.cancel)
                await _until(lambda: svc.now_s() >= t_base0 + BASELINE_S, 120.0, "the baseline")
                counters0 = {**svc.link_counters(), "frames_in": svc.codec.frames_in}
                # the streams
                n_pinned = round(cfg.frames * PINNED_SHARE) if fuzz_service else 0
                n_peers = cfg.frames - n_pinned
                svc_addr = ("127.0.0.1", int(fl.comp[0][1]))
                sim_addr = ("127.0.0.1", int(fl.port))
                rates = [AUTH_RATE_PER_S] * SERVICE_AUTH_PEERS + [UNAUTH_RATE_PER_S] * (
                    SERVICE_PEERS - SERVICE_AUTH_PEERS
                )
                per_dgram = _per_datagram(n_peers, sum(rates), cfg.window_s)
                seed = cfg.seed * 1000
                if fuzz_service:
                    total_rate = sum(rates)
                    left = n_peers
                    for i, rate in enumerate(rates):
                        s = _udp_socket()
                        sockets.append(s)
                        n = left if i == len(rates) - 1 else round(n_peers * rate / total_rate)
                        left -= n
                        streams.append(
                            _Stream(
                                f"service:port{i}",
                                "service",
                                _sender(s, svc_addr),
                                rate,
                                per_dgram,
                                n,
                                FrameMaker(seed + i),
                                SERVICE_MIX,
                                address=s.getsockname()[:2],
                            )
                        )
                    streams.append(
                        _Stream(
                            "service:pinned",
                            "service",
                            lambda d: relay.inject("a", d),
                            PINNED_RATE_PER_S,
                            _per_datagram(n_pinned, PINNED_RATE_PER_S, cfg.window_s),
                            n_pinned,
                            FrameMaker(seed + 100),
                            (("pinned", 1),),
                        )
                    )
                if fuzz_sim:
                    left = cfg.frames
                    for i in range(SIM_PEERS):
                        s = _udp_socket()
                        sockets.append(s)
                        n = left if i == SIM_PEERS - 1 else cfg.frames // SIM_PEERS
                        left -= n
                        streams.append(
                            _Stream(
                                f"sim:port{i}",
                                "sim",
                                _sender(s, sim_addr),
                                SIM_RATE_PER_S,
                                _per_datagram(cfg.frames, SIM_RATE_PER_S * SIM_PEERS, cfg.window_s),
                                n,
                                FrameMaker(seed + 200 + i, for_sim=True, sim_commands=frozenset(_COMMANDS)),
                                SIM_MIX,
                                address=s.getsockname()[:2],
                            )
                        )
                # ground-station HEARTBEATs first from the ports that are to be authenticated
                from pymavlink.dialects.v20 import common as mavlink

                for i, st in enumerate(streams[:SERVICE_AUTH_PEERS] if fuzz_service else []):
                    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
                    st.send(st.maker.pack(hb, 200 + i, 190))
                    st.hello_datagrams += 1
                t_hb = svc.now_s()
                await _until(lambda: svc.now_s() >= t_hb + 0.2, 60.0, "the HEARTBEATs")
                log(
                    f"fuzzing from t {svc.now_s():.1f} s: {cfg.frames} frames at "
                    f"{'the service and the simulator' if cfg.target == 'both' else 'the ' + cfg.target}"
                    f" ({per_dgram} a datagram at the service)"
                )
                t_f0 = svc.now_s()
                wall_f0 = time.monotonic()
                next_log = wall_f0 + 30.0
                while not all(s.done for s in streams):
                    now = svc.now_s()
                    sent = 0
                    for st in streams:
                        if st.done:
                            continue
                        due = int(st.rate_per_s * (now - t_f0)) + 1
                        for _ in range(min(due - st.datagrams, 16)):
                            st.send_one()
                            sent += 1
                    if time.monotonic() > next_log:
                        next_log += 30.0
                        done = sum(s.items for s in streams)
                        log(f"t {now:.1f} s: {done} frames sent, rss {_rss_kib()} KiB, sim rss {_rss_kib(fl.proc.pid)}")
                    if time.monotonic() - wall0 > max_wall_s:
                        raise DemoFailed(f"the run took over {max_wall_s:.0f} s wall")
                    await asyncio.sleep(0 if sent else 0.001)
                t_f1 = svc.now_s()
                wall_fuzz_s = time.monotonic() - wall_f0
                await _until(lambda: svc.now_s() >= t_f1 + TAIL_S, 120.0, "the tail")
                t_end = svc.now_s()
                poller.cancel()
                # -------------------------------------------------------------- checks while it still flies
                counters1 = {**svc.link_counters(), "frames_in": svc.codec.frames_in}
                peers = svc.peer_table.peers
                admitted = {
                    st.name: (peers[st.address].datagrams if st.address in peers else None)
                    for st in streams
                    if st.target == "service" and st.address is not None
                }
                checks["simulator alive"] = fl.proc.returncode is None
                checks["service alive"] = all(not t.done() for t in svc._tasks) and not loop_errors
                checks["companion still in control"] = core.state is ControlState.ACTIVE and core.streaming
                checks["request unchanged"] = core.request == request0
                checks["autopilot pin unchanged"] = svc.guard.pin == pin0 and pin0 is not None
                vt = fl.tm
                checks["simulator state finite"] = all(
                    math.isfinite(v) for v in (*vt.position_ned_m, *vt.velocity_ned_mps)
                )
                report["control"] = {
                    "state": core.state.value,
                    "mode": vt.mode,
                    "plans": core.plan_index,
                    "setpoints_refused_by_core": core.stats.setpoints_refused,
                    "request": str(core.request),
                }
                report["service_counters"] = {k: counters1[k] - counters0.get(k, 0) for k in counters1}
                report["service_counters"]["foreign_ticks"] = getattr(svc.clock, "foreign_ticks", 0)
                report["service_admitted_datagrams"] = admitted
                report["service_events"] = {
                    "errors": [e.text for e in svc.events if e.level == "error"][:10],
                    "n_errors": sum(1 for e in svc.events if e.level == "error"),
                    # what the companion said about control, the vehicle and the plan (not the refusals)
                    "control": [
                        f"{e.level} {e.kind}: {e.text}" for e in svc.events if e.kind not in ("link", "request")
                    ][-15:],
                }
                report["samples"] = samples
                report["times"] = {
                    "baseline_s": [t_base0, t_base0 + BASELINE_S],
                    "fuzz_s": [t_f0, t_f1],
                    "end_s": t_end,
                }
                report["wall_fuzz_s"] = round(wall_fuzz_s, 1)
            # the simulator has been stopped (SIGTERM): its receive counters and anything it said
            err = (await sim_proc.stderr.read()).decode(errors="replace") if sim_proc.stderr else ""
            report["simulator_exit"] = sim_proc.returncode
            report["simulator_stderr_problems"] = [
                line for line in err.splitlines() if "internal error" in line or "Traceback" in line
            ][:10]
            ports = {st.address[1]: st.name for st in streams if st.target == "sim" and st.address is not None}
            received = parse_errors = 0
            for line in err.splitlines():
                m = _LINK_LINE.match(line)
                if m and int(m.group(1)) in ports:
                    received += int(m.group(2))
                    parse_errors += int(m.group(3))
            report["simulator_frames_decoded"] = received
            report["simulator_parse_errors"] = parse_errors
    except (DemoFailed, OSError) as exc:
        report["failure"] = f"{type(exc).__name__}: {exc}"
    finally:
        loop.set_exception_handler(old_handler)
        logging.getLogger("companion").removeHandler(errors)
        for s in sockets:
            s.close()
    if report["failure"] is None:
        _judge(report, checks, streams, setpoints, schedules, errors.records, loop_errors)
    report["wall_s"] = round(time.monotonic() - wall0, 1)
    report["load_average"] = [round(x, 2) for x in (*load0, *os.getloadavg())]
    report["ok"] = report["failure"] is None and all(checks.values())
    report["checks"] = checks
    return report


def _judge(
    report: dict[str, Any],
    checks: dict[str, bool],
    streams: list[_Stream],
    setpoints: list[DeliveredSetpoint],
    schedules: list[Any],
    error_records: list[str],
    loop_errors: list[str],
) -> None:
    from companion.service.demo import COPTER_LIMITS

    times = report["times"]
    b0, b1 = times["baseline_s"]
    f0, f1 = times["fuzz_s"]
    sent: dict[str, Any] = {}
    for target in ("service", "sim"):
        ss = [s for s in streams if s.target == target]
        if not ss:
            continue
        kinds: Counter[str] = Counter()
        for s in ss:
            kinds.update(s.kinds)
        sent[target] = {
            "frames": sum(s.items for s in ss),
            "datagrams": sum(s.datagrams for s in ss),
            "send_errors": sum(s.send_errors for s in ss),
            "by_kind": dict(sorted(kinds.items())),
            "ports": len(ss),
        }
    report["sent"] = sent
    svc_streams = [s for s in streams if s.target == "service" and s.address is not None]
    admitted = report.get("service_admitted_datagrams", {})
    if svc_streams:
        # datagrams the peer table let through, each with the stream's frames (the first: its HEARTBEAT)
        reached = 0
        for s in svc_streams:
            n = admitted.get(s.name)
            if n is not None:
                reached += min(s.items, max(0, n - s.hello_datagrams) * s.per_datagram)
        pinned = next((s.items for s in streams if s.name == "service:pinned"), 0)
        sent["service"]["frames_reaching_parser"] = min(sent["service"]["frames"], reached + pinned)
    if "sim" in sent:
        sent["sim"]["frames_decoded_by_simulator"] = report.get("simulator_frames_decoded")
        sent["sim"]["parse_errors_at_simulator"] = report.get("simulator_parse_errors")
    # setpoints at the simulator
    window = [sp for sp in setpoints if b0 <= sp.t_s <= times["end_s"]]
    problems = [(sp, why) for sp in window if (why := setpoint_problem(sp, COPTER_LIMITS)) is not None]
    offs = [off_plan_m(sp, schedules) for sp in window]
    worst = max(offs) if offs else math.inf
    report["setpoints"] = {
        "checked": len(window),
        "invalid": len(problems),
        "first_invalid": [f"t {sp.t_s:.3f} s: {why}" for sp, why in problems[:5]],
        "off_plan_max_m": round(worst, 4) if math.isfinite(worst) else None,
        "schedules": len(schedules),
    }
    checks["setpoints finite and within limits"] = bool(window) and not problems
    checks["setpoints on the plan"] = bool(window) and worst <= PLAN_TOLERANCE_M
    base = interval_stats_ms([sp.t_s for sp in setpoints if b0 <= sp.t_s <= b1])
    fuzz = interval_stats_ms([sp.t_s for sp in setpoints if f0 <= sp.t_s <= f1])
    report["setpoint_intervals"] = {"baseline": base, "fuzz": fuzz}
    checks["setpoint rate kept"] = rate_kept(base, fuzz, period_ms=1000.0 * SETPOINT_PERIOD_S)
    samples = [s for s in report.get("samples", []) if f0 <= s["t_s"] <= f1]
    rss = [s["rss_kib"] for s in samples if s["rss_kib"] > 0]
    sim_rss = [s["sim_rss_kib"] for s in samples if s["sim_rss_kib"] > 0]
    report["memory_kib"] = {
        "service": {"start": rss[0] if rss else None, "peak": max(rss, default=None), "end": rss[-1] if rss else None},
        "simulator": {
            "start": sim_rss[0] if sim_rss else None,
            "peak": max(sim_rss, default=None),
            "end": sim_rss[-1] if sim_rss else None,
        },
        "samples": len(samples),
    }
    checks["memory bounded"] = memory_bounded(rss) and memory_bounded(sim_rss)
    checks["no handler or timer failed"] = not error_records and not loop_errors
    checks["simulator: no internal error"] = not report.get("simulator_stderr_problems")
    checks["simulator exited cleanly"] = report.get("simulator_exit") == 0
    report["error_records"] = error_records[:10]
    report["loop_errors"] = loop_errors[:10]
    del report["samples"]


def write_report(out: str, report: dict[str, Any]) -> None:
    path = Path(out)
    path.mkdir(parents=True, exist_ok=True)
    (path / "fuzz.json").write_text(json.dumps(report, indent=2, default=str) + "\n")
    (path / "fuzz.md").write_text(markdown(report))


def markdown(report: dict[str, Any]) -> str:
    """The run as the Markdown `docs/reliability.md` quotes."""
    lines = [
        f"`companion fuzz --frames {report['frames_per_target']} --target {report['target']} --seed {report['seed']}`"
        f" ({report['clock']}): {'OK' if report['ok'] else 'FAILED'}; {report.get('wall_s')} s wall, load average "
        f"{report.get('load_average')}",
        "",
        "| check | result |",
        "|---|---|",
    ]
    lines += [f"| {name} | {'pass' if ok else 'FAIL'} |" for name, ok in report.get("checks", {}).items()]
    if report.get("failure"):
        lines.append(f"| run | {report['failure']} |")
    lines.append("")
    for target, s in report.get("sent", {}).items():
        kinds = ", ".join(f"{k} {v}" for k, v in s["by_kind"].items())
        extra = (
            f", reaching the parser {s.get('frames_reaching_parser')}"
            if target == "service"
            else f", decoded by the simulator (valid CRC) {s.get('frames_decoded_by_simulator')}"
        )
        lines.append(
            f"- {target}: {s['frames']} frames in {s['datagrams']} datagrams from {s['ports']} ports{extra} ({kinds})"
        )
    if "service_counters" in report:
        lines.append(f"- service counted: {report['service_counters']}")
    if "setpoints" in report:
        lines.append(f"- setpoints at the simulator: {report['setpoints']}")
        lines.append(f"- setpoint intervals (ms of vehicle time): {report['setpoint_intervals']}")
        lines.append(f"- memory (KiB RSS): {report['memory_kib']}")
    return "\n".join(lines) + "\n"
