"""The thin asyncio shell: owns the transport, the timers, the planning worker, sd_notify and the recorder.

Everything it decides is decided by :class:`companion.service._core.CompanionCore`; the shell only moves bytes
and time. Its clock (:mod:`companion.service._clock`) is ``(monotonic - t0) * speedup`` seconds, so at ``speedup``
K every rate and timeout of the core runs in the simulated vehicle's time; or, in simulated flights, the
simulator's own time in lockstep. The planner runs in a ``ProcessPoolExecutor`` (spawned workers) so
that a long solve never delays a setpoint.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import itertools
import logging
import multiprocessing
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from companion.errors import CompanionError, LinkError, LocalProtocolError, RemoteProtocolError
from companion.service import _worker
from companion.service._clock import Clock, MonotonicClock
from companion.service._codec import MavlinkCodec
from companion.service._config import ServiceConfig
from companion.service._core import CircleSet, CompanionCore, Log, Output, PlanStarted, StartPlanning
from companion.service._events import (
    CommandRequest,
    Heartbeat,
    LocalPosition,
    SendCommand,
    SendCommandAck,
    SendCommandInt,
    SendParamRequestRead,
    SendSetpoint,
    SendStatusText,
)
from companion.service._executors._deadman import Deadman
from companion.service._offboard import ControlState
from companion.service._peers import Counters, LinkGuard, PeerTable
from companion.service._ratelimit import PerSender
from companion.service._recorder import NoOpRecorder
from companion.service._sdnotify import SdNotifier
from companion.service._signing import Signing
from companion.service._transport import Transport, make_transport

__all__ = ["CompanionService"]


def _addr(peer: Any) -> str:
    return f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) and len(peer) == 2 else str(peer)


def _is_refusal(outs: list[Output]) -> bool:
    return any(isinstance(o, SendCommandAck) and o.result != 0 for o in outs)


log = logging.getLogger("companion.service")
#: Entries kept in each in-memory history (the vehicle's track, the times of the setpoints sent), 10 min at 20 Hz;
#: and plans started kept. The demo's and the tests' flight summaries read them (a plan and a lap fit well
#: within); ``companion run`` does not, and must not grow without end: unbounded, they grew the service by about
#: 360 KiB a minute of FOLLOW_TARGET flight (the 30 min soak, issue 13).
_HISTORY_MAX = 12_000
_PLANS_MAX = 100


class CompanionService:
    """Run with ``await service.run(stop_event)``; returns the exit code (0 on a clean stop)."""

    def __init__(
        self,
        config: ServiceConfig,
        *,
        transport: Transport | None = None,
        planner: str = _worker.DEFAULT_PLANNER,
        recorder: Any = None,
        notifier: SdNotifier | None = None,
        signing: Signing | None = None,
        clock: Clock | None = None,
    ) -> None:
        self.cfg = config
        self.core = CompanionCore(config)
        if signing is None and config.signing_key_file:
            signing = Signing.from_files(config.signing_key_file, config.timestamp_file)
        self.signing = signing
        self.codec = MavlinkCodec(system_id=config.system_id or 1, component_id=config.component_id, signing=signing)
        self.link_stats = Counters()
        self.peer_table = PeerTable(self.codec.new_parser, counters=self.link_stats, on_forget=self._forget_peer)
        self.guard = LinkGuard(
            system_id=config.system_id,
            signing=signing is not None,
            require_signed=signing is not None and config.require_signed,
            counters=self.link_stats,
        )
        self.refusals: PerSender[Any] = PerSender()
        self.log_limit: PerSender[Any] = PerSender()
        # the clock: monotonic on an aircraft; the simulator's, in lockstep, in simulated flights (_clock.py)
        self.clock: Clock = clock or MonotonicClock(config.speedup)
        self.transport = self.clock.wrap(transport or make_transport(config.endpoint))
        self.planner = planner
        self.recorder = recorder if recorder is not None else NoOpRecorder()
        self.notifier = notifier or SdNotifier.from_env()
        self.speedup = config.speedup
        self._executor: ProcessPoolExecutor | None = None
        self._futures: set[Future[Any]] = set()
        self._closing = False
        self._tasks: list[asyncio.Task[None]] = []
        self._landing: set[asyncio.Future[None]] = set()
        self._last_status = ""
        #: (stream session, service time) of the last setpoints sent; the service clock runs at the vehicle's rate
        self.setpoint_times_s: collections.deque[tuple[int, float]] = collections.deque(maxlen=_HISTORY_MAX)
        self.track: collections.deque[tuple[float, float, float, float]] = collections.deque(maxlen=_HISTORY_MAX)
        self.plans: collections.deque[PlanStarted] = collections.deque(maxlen=_PLANS_MAX)
        self.keep_setpoints = False  # the demo's --dump keeps every setpoint sent
        self.setpoint_log: list[tuple[float, float, float, float, float]] = []
        self.events: list[Log] = []
        self.ready = asyncio.Event()
        self.stop_reason = "SIGTERM"
        self.deadman = Deadman()  # ArduPlane's heading mode outlives us: a separate process releases it

    # ------------------------------------------------------------------ clock
    def now_s(self) -> float:
        return self.clock.now_s()

    # ------------------------------------------------------------------ I/O
    def _on_bytes(self, data: bytes, peer: Any = "link") -> None:
        """One datagram (or chunk of a stream) from ``peer``: its own parser, then the guard, then the core."""
        now = self.now_s()
        p = self.peer_table.admit(peer, now)
        if p is None:
            return  # table full of active unauthenticated peers, or over its input budget: counted, not parsed
        try:
            decoded = self.codec.decode_from(p.parser, data)
        except RemoteProtocolError as exc:
            self._log_from(peer, Log("warn", "link", str(exc)), now)
            return
        if not decoded and isinstance(peer, tuple):  # a UDP datagram carries whole frames: this one held none
            self.link_stats.junk_datagrams += 1
        for ev, meta in decoded:
            why = self.guard.check(ev, meta, peer)
            if why is not None:
                self._log_from(peer, Log("warn", "link", f"dropped from {_addr(peer)}: {why}"), now)
                continue
            if meta.signed or (isinstance(ev, Heartbeat) and self.codec.signing is None):
                self._authenticate(p)
            if self.guard.pin is not None and self.peer_table.pinned is None:
                self.peer_table.pin(self.guard.pin.address)
                self._authenticate(p)
                self._log(
                    Log(
                        "info",
                        "link",
                        f"autopilot {self.guard.pin.system_id}/{self.guard.pin.component_id} pinned at {_addr(peer)}",
                    ),
                    now,
                )
            try:
                outs = self.core.handle(ev, now)
            except CompanionError as exc:  # a bug in the core must not take the link down
                log.exception("core failed on %r", ev)
                outs = [Log("error", "core", f"{type(exc).__name__}: {exc}")]
            if isinstance(ev, CommandRequest) and _is_refusal(outs) and not self.refusals.allow(peer, now):
                outs = [o for o in outs if not isinstance(o, SendCommandAck | SendStatusText | Log)]
            self._apply(outs, now, reply_to=peer)
            v = self.core.vehicle
            if (
                isinstance(ev, LocalPosition)
                and ev.system_id == v.system_id
                and v.position_s == now
                and v.time_boot_ms == ev.time_boot_ms
            ):  # taken (older and repeated reports are dropped)
                t_v = ev.time_boot_ms * 1e-3  # the autopilot's own clock: the order it measured in
                self.track.append((t_v, *ev.position_ned_m[:2], ev.position_ned_m[2]))
                v = self.core.vehicle
                self.recorder.log_vehicle(
                    t_vehicle_s=t_v,
                    position_ned_m=ev.position_ned_m,
                    velocity_ned_mps=ev.velocity_ned_mps,
                    mode=v.mode,
                    armed=v.armed,
                )
        if self.core.vehicle.system_id is not None and self.codec.system_id != self.core.vehicle.system_id:
            self.codec.system_id = self.core.vehicle.system_id

    def _authenticate(self, p: Any) -> None:
        if self.peer_table.authenticate(p):
            add = getattr(self.transport, "add_peer", None)
            if add is not None and isinstance(p.address, tuple):
                add(p.address)

    def _forget_peer(self, addr: Any) -> None:
        forget = getattr(self.transport, "forget_peer", None)
        if forget is not None and isinstance(addr, tuple):
            forget(addr)

    def _log_from(self, peer: Any, entry: Log, now: float) -> None:
        """A log line caused by ``peer``: at most 5/s (burst 10) per sender; the rest are counted."""
        if self.log_limit.allow(peer, now):
            self._log(entry, now)

    def link_counters(self) -> dict[str, int]:
        """What the link refused since start (peer table, guard, rate limits, signatures)."""
        c = self.link_stats
        out = {
            "peers_refused": c.peers_refused,
            "peers_evicted": c.peers_evicted,
            "input_dropped": c.input_dropped,
            "spoofed_state": c.spoofed_state,
            "unpinned_state": c.unpinned_state,
            "unsigned_dropped": c.unsigned_dropped,
            "junk_datagrams": c.junk_datagrams,
            "refusals_dropped": self.refusals.dropped,
            "log_lines_dropped": self.log_limit.dropped,
            "bad_frames": self.codec.bad_frames,
        }
        if self.codec.signing is not None:
            sc = self.codec.signing.counters()
            out.update(signed_good=sc.good, signed_bad=sc.bad)
        return out

    def _apply(self, outs: list[Output], now: float, *, reply_to: Any = None) -> None:
        for o in outs:
            if isinstance(o, StartPlanning):
                self._submit(o)
            elif isinstance(o, Log):
                self._log(o, now)
            elif isinstance(o, PlanStarted):
                self.plans.append(o)
                self.recorder.log_plan(
                    t_vehicle_s=self.core.vehicle_time_s(now),
                    plan=o.plan,
                    plan_index=o.plan_index,
                    t_start_vehicle_s=self.core.vehicle_time_s(o.t_start_s),
                    reason=o.reason,
                    altitude_m=o.altitude_m,
                )
            elif isinstance(o, CircleSet):
                self.recorder.log_circle(
                    t_vehicle_s=self.core.vehicle_time_s(now),
                    name=o.name,
                    centre_ne_m=o.centre_ne_m,
                    radius_m=o.radius_m,
                    direction=o.direction,
                )
            else:
                try:
                    self._route(o, reply_to)
                except LocalProtocolError as exc:
                    self._log(Log("error", "codec", str(exc)), now)
                    continue
                if isinstance(o, SendSetpoint):
                    self.setpoint_times_s.append((self.core.stream_session, now))
                    if self.keep_setpoints:
                        self.setpoint_log.append(
                            (self.core.vehicle_time_s(now), *o.position_ned_m[:2], *o.velocity_ned_mps[:2])
                        )
                    self.recorder.log_setpoint(
                        t_vehicle_s=self.core.vehicle_time_s(now),
                        position_ned_m=o.position_ned_m,
                        velocity_ned_mps=o.velocity_ned_mps,
                        accel_ned_mps2=o.accel_ned_mps2,
                        session=self.core.stream_session,
                    )

    def _route(self, o: Any, reply_to: Any) -> None:
        """Setpoints and commands to the pinned autopilot only; an ACK to the command's sender; the rest to the
        autopilot and the authenticated peers. What goes to a ground station alone is numbered from the codec's
        side sequence, so the autopilot's sequence has no gaps."""
        pinned = self.peer_table.pinned
        if isinstance(o, SendSetpoint | SendCommand | SendCommandInt | SendParamRequestRead):
            data = self.codec.encode(o)
            if pinned is not None:
                self.transport.send_to(data, pinned)
            elif not isinstance(getattr(self.transport, "peers", None), dict):
                self.transport.send(data)  # serial / TCP / memory: the one peer
            return
        if isinstance(o, SendCommandAck) and reply_to is not None:
            self.transport.send_to(self.codec.encode(o, side=reply_to != pinned), reply_to)
            return
        self.transport.send(self.codec.encode(o))
        peers = getattr(self.transport, "peers", None)
        if isinstance(o, SendStatusText) and reply_to is not None and isinstance(peers, dict) and reply_to not in peers:
            self.transport.send_to(self.codec.encode(o, side=True), reply_to)

    def _log(self, entry: Log, now: float | None = None) -> None:
        self.events.append(entry)
        del self.events[:-1000]
        level = {"debug": logging.DEBUG, "info": logging.INFO, "warn": logging.WARNING}.get(entry.level, logging.ERROR)
        log.log(level, "%s: %s", entry.kind, entry.text)
        t = self.core.vehicle_time_s(self.now_s() if now is None else now)
        self.recorder.log_event(t_vehicle_s=t, level=entry.level, kind=entry.kind, text=entry.text)

    # ------------------------------------------------------------------ planning
    def _new_executor(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=self.cfg.workers, mp_context=multiprocessing.get_context("spawn"))

    def _submit(self, job: StartPlanning, *, resubmitted: bool = False) -> None:
        assert self._executor is not None
        try:
            fut = self._executor.submit(_worker.solve, self.planner, job.scenario, self.clock.lockstep)
        except RuntimeError as exc:  # BrokenProcessPool (or shut down)
            if not resubmitted and not self._closing:
                self._replace_executor(f"planner pool unusable ({exc})")
                self._submit(job, resubmitted=True)
                return
            self._apply(self.core.plan_error(job.plan_id, f"planner unavailable: {exc}", self.now_s()), self.now_s())
            return
        self._futures.add(fut)
        fut.add_done_callback(self._futures.discard)
        loop = asyncio.get_running_loop()
        # (lockstep: the solve takes its measured wall time in vehicle time too; the clock holds the simulator)
        solve = self.clock.solve_started()
        fut.add_done_callback(lambda f: loop.call_soon_threadsafe(self._plan_landed, job, f, resubmitted, solve))

    def _plan_landed(self, job: StartPlanning, fut: Future[tuple[Any, float]], resubmitted: bool, solve: Any) -> None:
        if not self.clock.lockstep:
            self._plan_finished(job, fut, resubmitted)
            return

        async def land() -> None:
            wall_s = fut.result()[1] if not fut.cancelled() and fut.exception() is None else None
            await self.clock.solve_finished(solve, wall_s)
            self._plan_finished(job, fut, resubmitted)

        task = asyncio.ensure_future(land())
        self._landing.add(task)
        task.add_done_callback(self._landing.discard)

    def _replace_executor(self, why: str) -> None:
        """A worker died (killed from outside, or the planner crashed the interpreter): start a fresh pool."""
        self._log(Log("warn", "plan", f"{why}: restarting the planning worker"))
        old = self._executor
        self._executor = self._new_executor()
        if old is not None:
            old.shutdown(wait=False, cancel_futures=True)

    def _plan_finished(self, job: StartPlanning, fut: Future[tuple[Any, float]], resubmitted: bool = False) -> None:
        now = self.now_s()
        if fut.cancelled() or self._closing:
            return
        exc = fut.exception()
        if isinstance(exc, BrokenProcessPool) and not resubmitted:
            self._replace_executor(f"planning worker died ({exc})")
            self._submit(job, resubmitted=True)  # the core treats it as late if it is
            return
        if exc is not None:
            outs = self.core.plan_error(job.plan_id, f"planner raised {type(exc).__name__}: {exc}", now)
        else:
            plan, wall_s = fut.result()
            if isinstance(plan, _worker.PlanFailure):
                outs = self.core.plan_error(job.plan_id, f"planner refused: {plan}", now)
            else:
                outs = self.core.plan_done(job.plan_id, plan, now, solve_wall_s=wall_s)
        self._apply(outs, now)

    # ------------------------------------------------------------------ timers
    async def _every(self, period_s: float, fn: Any) -> None:
        """Call ``fn(now)`` every ``period_s`` of service time, on absolute deadlines (no drift, no bursts)."""
        deadline = self.now_s()
        while True:
            now = self.now_s()
            try:
                self._apply(fn(now), now)
            except CompanionError as exc:
                log.exception("timer failed")
                self._log(Log("error", "core", f"{type(exc).__name__}: {exc}"), now)
            deadline += period_s
            if deadline < self.now_s() - period_s:  # fell behind (a stalled loop): skip, never burst
                deadline = self.now_s()
            await self.clock.sleep_until(deadline)

    def _setpoint_tick(self, now: float) -> list[Output]:
        outs = self.core.on_setpoint_timer(now)
        ex = self.core.executor
        ref = self.core.reference
        if (
            self.keep_setpoints
            and self.core.streaming
            and ref is not None
            and not any(isinstance(o, SendSetpoint) for o in outs)
        ):  # (ArduPlane: headings; log what they aim at)
            self.setpoint_log.append(
                (self.core.vehicle_time_s(now), *ref.position_ned_m[:2], *ref.velocity_ned_mps[:2])
            )
        wanted = self.core.streaming and getattr(ex, "needs_deadman", False)
        frames = (
            b"".join(self.codec.encode(c) for c in ex.release(self.core._exec_input(now)))
            if wanted and not self.deadman.armed
            else b""
        )
        pinned = self.peer_table.pinned  # the autopilot (UDP: its address)
        peers = (pinned,) if isinstance(pinned, tuple) else tuple(getattr(self.transport, "peers", {}) or ())
        self.deadman.update(wanted=wanted, frames=frames, peers=peers)
        return outs

    async def _housekeeping(self) -> None:
        wd = self.notifier.watchdog_s
        period_wall = min(wd / 2 if wd else 1.0, 1.0)
        while True:
            if wd:
                self.notifier.watchdog()
            if self.signing is not None:
                try:
                    self.signing.tick()  # follow the wall clock; keep the reserved timestamp on disk ahead
                except CompanionError as exc:
                    self._log(Log("error", "signing", str(exc)))
            status = self.status_line()
            if status != self._last_status:
                self._last_status = status
                self.notifier.status(status)
            await asyncio.sleep(period_wall)

    def status_line(self) -> str:
        v = self.core.vehicle
        s = f"{self.core.state.value}; vehicle {v.system_id or '-'} {v.flavor or '?'} {v.mode}"
        refused = self.link_stats.total() + self.refusals.dropped
        if refused:
            s += f"; link refused {refused}"
        if self.core.state is ControlState.ACTIVE and self.core.request is not None:
            r = self.core.request
            s += f"; orbit r {r.radius_m:.0f} m {r.direction}"
        return s

    # ------------------------------------------------------------------ lifecycle
    async def start(self) -> None:
        self._executor = self._new_executor()
        warm = self._executor.submit(_worker.warm, self.planner)
        self._futures.add(warm)
        warm.add_done_callback(self._futures.discard)
        try:
            await self.transport.start(self._on_bytes, peer_aware=True)
        except LinkError:
            self._kill_workers()
            raise
        self._tasks = [
            asyncio.create_task(self._every(self.cfg.setpoint_period_s, self._setpoint_tick)),
            asyncio.create_task(self._every(1.0 / self.cfg.heartbeat_hz, self.core.on_heartbeat_timer)),
            asyncio.create_task(self._housekeeping()),
        ]
        self.notifier.ready(self.status_line())
        self.ready.set()
        self._log(Log("info", "service", f"link {self.cfg.endpoint} open, speedup {self.speedup:g}"))

    async def calibrate(self, scenario: Any) -> float:
        """Solve a representative scenario on the worker once and take its time as the expected solve time
        (the core's planning-latency budget follows it). Returns the wall seconds."""
        assert self._executor is not None
        fut = self._executor.submit(_worker.solve, self.planner, scenario)
        self._futures.add(fut)
        fut.add_done_callback(self._futures.discard)
        result, wall_s = await asyncio.wrap_future(fut)
        if isinstance(result, _worker.PlanFailure):
            self._log(Log("warn", "plan", f"calibration solve failed: {result}"))
        self.core.set_expected_solve(wall_s)
        return float(wall_s)

    async def shutdown(self, reason: str = "SIGTERM") -> None:
        """Stop streaming, ask the autopilot to hold if we had control, flush, close. Bounded by ~1.5 s."""
        self.notifier.stopping()
        self._closing = True
        now = self.now_s()
        self._apply(self.core.stop(now, reason), now)
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await t
        self._tasks = []
        await asyncio.sleep(0.02)  # let the hold command leave the socket
        self.deadman.close()
        loop = asyncio.get_running_loop()
        deadline = loop.time() + 1.0
        while self.core.hold_pending and loop.time() < deadline:  # resent every 0.5 s until the HEARTBEAT shows it
            await asyncio.sleep(0.05)
            now = self.now_s()
            self._apply(self.core.resend_due(now), now)
        await self.clock.close()  # (lockstep: the simulator stops waiting for us)
        self._kill_workers()
        await asyncio.to_thread(self.recorder.close, 0.8)
        await self.transport.close()
        self.notifier.close()

    def _kill_workers(self) -> None:
        ex = self._executor
        if ex is None:
            return
        busy = any(not f.done() for f in self._futures)
        self._futures.clear()
        if not busy:
            ex.shutdown(wait=True, cancel_futures=True)
            self._executor = None
            return
        procs = list(getattr(ex, "_processes", {}).values())  # our own workers, in the middle of a solve
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            with contextlib.suppress(Exception):
                p.terminate()
        for p in procs:
            with contextlib.suppress(Exception):
                p.join(0.3)
        _forget_pool_thread(ex)
        self._executor = None

    def request_stop(self, sig: int, stop: asyncio.Event) -> None:
        """A signal handler: SIGTERM, SIGINT (Ctrl-C) and SIGHUP all stop gracefully (hold, flush, exit 0)."""
        import signal

        name = signal.Signals(sig).name
        self.stop_reason = "SIGINT (Ctrl-C)" if sig == signal.SIGINT else name
        self._log(Log("info", "service", f"{self.stop_reason}: stopping"))
        stop.set()

    async def run(self, stop: asyncio.Event) -> int:
        await self.start()
        try:
            await stop.wait()
        finally:
            await self.shutdown(self.stop_reason)
        return 0

    # ------------------------------------------------------------------ numbers
    def setpoint_intervals_ms(self) -> list[float]:
        """Intervals between successive setpoints of the same streaming session, ms of vehicle time."""
        t = self.setpoint_times_s
        return [1000.0 * (b[1] - a[1]) for a, b in itertools.pairwise(t) if a[0] == b[0]]


def _forget_pool_thread(ex: ProcessPoolExecutor) -> None:
    """After its workers were terminated, join the pool's manager thread and drop it from the interpreter's exit
    hook. CPython 3.11's ``concurrent.futures.process._python_exit`` writes to every pool's wake-up pipe at exit,
    and a pool whose workers died has already closed its pipe: the hook then prints an ``OSError: [Errno 9] Bad
    file descriptor`` traceback after a clean SIGTERM (seen in CI, now and then). Later CPythons check first."""
    import concurrent.futures.process as cfp

    thread = getattr(ex, "_executor_manager_thread", None)
    if thread is None:
        return
    thread.join(1.0)
    if not thread.is_alive():
        with contextlib.suppress(Exception):
            cfp._threads_wakeups.pop(thread, None)  # type: ignore[attr-defined]
