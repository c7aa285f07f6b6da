"""Flight recorder: every flight to a Rerun ``.rrd`` (and optionally a live viewer), off the hot path.

Shape
-----
The public methods (``log_*``) only append a tuple to a bounded deque: no rerun call, no I/O, no lock, no
exception on the caller's thread. One background thread (the shell) drains the deque, derives the metrics
and makes every rerun call on its own ``rr.RecordingStream`` objects (one for the file, one for the live
viewer if asked), so a slow disk or viewer never delays a setpoint.

Failure
-------
Opening the file, a failed flush (the file writer died, e.g. disk full: rerun reports "File-writer thread shut
down prematurely") or free space below ``min_free_bytes`` stops the recording: ``status`` becomes
``"stopped: <reason>"``, ``on_status(status)`` is called once (from the recorder thread) and every later call
is dropped at the cost of one attribute read. Stopping on low free space happens before the disk is full, so the
file is finalised and stays readable. A live viewer that cannot be reached is reported as an ``events`` warning
in the file and never stops the recording.

What is written (entity paths; frame local NED, view coordinates FRD = x north, y east, z down)
-----------------------------------------------------------------------------------------------
``world`` (view coordinates), ``world/vehicle`` (position + mode/armed/velocity), ``world/vehicle/velocity``
(arrow), ``world/vehicle/path`` (flown path, decimated, re-logged whole), ``world/plans/<i>`` (each plan: strip
plus its numbers and samples; dimmed when superseded), ``world/plans/active``, ``world/markers/start`` and
``/arrival`` (the active plan's ends, labelled), ``world/setpoints`` (+ velocity and acceleration),
``world/circles/initial`` and ``/target``, ``world/scale`` (a scale bar, ``length_m``), ``world/target``,
``metrics/*`` (see ``METRICS``; legends in ``_style.SERIES_LABELS``),
``events`` (``TextLog`` + ``kind``), ``limits`` and ``summary`` (static). Timelines: ``vehicle_time`` (duration,
the vehicle's clock) and ``wall_time`` (timestamp, taken on the caller's thread when the call was made).
"""

from __future__ import annotations

import atexit
import collections
import json
import math
import os
import shutil
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from companion.metrics import TRACK_WINDOW_BEHIND_S, tracking_errors
from companion.recording import _derive as d
from companion.recording._style import BENEATH_M, COLOURS, RADII_UI, SERIES_LABELS, scale_bar_ned_m, series_colours

if TYPE_CHECKING:
    from companion.dynamics import VehicleLimits
    from companion.planner import Plan

__all__ = [
    "DEFAULT_APP_ID",
    "DEFAULT_MIN_FREE_BYTES",
    "EVENT_LEVELS",
    "METRICS",
    "FlightRecorder",
    "NullRecorder",
    "grpc_url",
]

DEFAULT_APP_ID = "companion"
#: Stop (cleanly, with a readable file) when the file's disk has less than this left.
DEFAULT_MIN_FREE_BYTES = 16 * 1024 * 1024
DEFAULT_MAX_QUEUE = 200_000
DEFAULT_HEALTH_PERIOD_S = 0.5
#: How often the flown path (``world/vehicle/path``) is re-logged, on the vehicle clock.
PATH_PERIOD_S = 1.0
#: The vehicle's acceleration (body-frame metrics, curvature) is its velocity change over about this long.
ACCEL_WINDOW_S = 0.2

EVENT_LEVELS: dict[str, str] = {"debug": "DEBUG", "info": "INFO", "warn": "WARN", "error": "ERROR"}

#: metrics entity -> names of the series in its ``Scalars`` row (the order of the values).
METRICS: dict[str, tuple[str, ...]] = {
    "metrics/speed": ("vehicle_mps", "setpoint_mps", "v_min_mps", "v_max_mps"),
    "metrics/accel_body_x": ("setpoint_mps2", "vehicle_mps2", "lo_mps2", "hi_mps2"),
    "metrics/accel_body_y": ("setpoint_mps2", "vehicle_mps2", "lo_mps2", "hi_mps2"),
    "metrics/curvature": ("setpoint_per_m", "vehicle_per_m", "minus_inv_r_min_per_m", "inv_r_min_per_m"),
    "metrics/target_circle_distance": ("distance_m",),
    "metrics/tracking_error": ("horizontal_m",),
    "metrics/cross_track_error": ("cross_track_m",),
    "metrics/along_track_lag": ("lag_s",),
    "metrics/along_track_lag_distance": ("lag_m",),
    "metrics/setpoint_interval": ("wall_ms", "vehicle_ms"),
    "metrics/solve_time": ("solve_time_ms",),
    "metrics/gap": ("gap",),
}

_COLOURS = COLOURS


def grpc_url(addr: str) -> str:
    """``HOST:PORT`` (or a full ``rerun+http://.../proxy`` URL) -> the URL rerun's gRPC sink wants."""
    if "://" in addr:
        return addr
    return f"rerun+http://{addr}/proxy"


#: recorder threads still finishing after ``close`` timed out; joined (bounded) when the interpreter exits
_PENDING: set[threading.Thread] = set()
AT_EXIT_BUDGET_S = 15.0


def _finish_at_exit(thread: threading.Thread) -> None:
    if not _PENDING:
        atexit.register(_join_pending)
    _PENDING.add(thread)


def _join_pending() -> None:
    deadline = time.monotonic() + AT_EXIT_BUDGET_S
    for thread in list(_PENDING):
        thread.join(max(0.0, deadline - time.monotonic()))


class NullRecorder:
    """The recorder that records nothing (same interface as :class:`FlightRecorder`)."""

    status = "off"
    path: Path | None = None

    def log_limits(self, limits: VehicleLimits) -> None:
        pass

    def log_circle(self, **kwargs: Any) -> None:
        pass

    def log_vehicle(self, **kwargs: Any) -> None:
        pass

    def log_setpoint(self, **kwargs: Any) -> None:
        pass

    def log_plan(self, **kwargs: Any) -> None:
        pass

    def log_target(self, **kwargs: Any) -> None:
        pass

    def log_event(self, **kwargs: Any) -> None:
        pass

    def log_summary(self, summary: dict[str, Any]) -> None:
        pass

    def close(self, timeout_s: float | None = 2.0) -> None:
        pass


class FlightRecorder:
    """Record a flight to ``path`` (an ``.rrd``) and/or stream it live to a viewer at ``connect_addr``.

    Every ``log_*`` method only enqueues; see the module docstring. Times are the vehicle's clock in seconds;
    vectors are local NED (north, east, down). ``status`` is ``"off"`` (nothing asked), ``"recording <path>"``
    or ``"stopped: <reason>"``. ``on_status`` is called once, from the recorder's thread, if the recording stops
    because of an error (use ``loop.call_soon_threadsafe`` to get back onto an event loop).

    ``close(timeout_s)`` stops accepting entries, writes what is queued and finalises the file. If that takes
    longer than ``timeout_s`` (a slow disk, a long backlog, rerun still importing on a busy machine) it returns
    anyway; the recorder thread keeps going and is given up to ``AT_EXIT_BUDGET_S`` more at interpreter exit.
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | None,
        *,
        connect_addr: str | None = None,
        app_id: str = DEFAULT_APP_ID,
        on_status: Callable[[str], None] | None = None,
        min_free_bytes: int = DEFAULT_MIN_FREE_BYTES,
        max_queue: int = DEFAULT_MAX_QUEUE,
        health_period_s: float = DEFAULT_HEALTH_PERIOD_S,
        send_blueprint: bool = True,
    ) -> None:
        self.path = None if path is None else Path(path)
        self.connect_addr = connect_addr
        self.app_id = app_id
        self.recording_id = str(uuid.uuid4())
        self._on_status = on_status
        self._min_free_bytes = min_free_bytes
        self._max_queue = max_queue
        self._health_period_s = health_period_s
        self._send_blueprint = send_blueprint
        self._queue: collections.deque[tuple[str, float, Any]] = collections.deque()
        self._stopped = False
        self._failed = False
        self._closing = False
        self.dropped = 0
        self.enqueued = 0
        self.written = 0
        self.item_errors = 0
        self.last_item_error = ""
        if self.path is None and connect_addr is None:
            self._status = "off"
            self._stopped = True
            self._thread: threading.Thread | None = None
            return
        self._status = f"recording {self.path if self.path is not None else grpc_url(connect_addr or '')}"
        self._writer = _Writer(self)
        self._thread = threading.Thread(target=self._writer.run, name="companion-recorder", daemon=True)
        self._thread.start()

    # -- the hot path: enqueue only ------------------------------------------------------------------------
    def _put(self, kind: str, payload: Any) -> None:
        if self._stopped or self._closing:
            return
        if len(self._queue) >= self._max_queue:
            self.dropped += 1
            return
        self._queue.append((kind, time.time(), payload))
        self.enqueued += 1

    def log_limits(self, limits: VehicleLimits) -> None:
        self._put("limits", limits)

    def log_circle(
        self, *, t_vehicle_s: float, name: str, centre_ne_m: tuple[float, float], radius_m: float, direction: str
    ) -> None:
        self._put("circle", (t_vehicle_s, name, centre_ne_m, radius_m, direction))

    def log_vehicle(
        self,
        *,
        t_vehicle_s: float,
        position_ned_m: Sequence[float],
        velocity_ned_mps: Sequence[float],
        mode: str,
        armed: bool,
    ) -> None:
        self._put("vehicle", (t_vehicle_s, position_ned_m, velocity_ned_mps, mode, armed))

    def log_setpoint(
        self,
        *,
        t_vehicle_s: float,
        position_ned_m: Sequence[float],
        velocity_ned_mps: Sequence[float],
        accel_ned_mps2: Sequence[float],
        session: int | None = None,
    ) -> None:
        """``session`` (optional): which continuous stream this setpoint belongs to; the setpoint-interval
        percentiles are taken within a session only (a pause in streaming is not a late setpoint)."""
        self._put("setpoint", (t_vehicle_s, position_ned_m, velocity_ned_mps, accel_ned_mps2, session))

    def log_plan(
        self,
        *,
        t_vehicle_s: float,
        plan: Plan,
        plan_index: int,
        t_start_vehicle_s: float,
        reason: str,
        altitude_m: float,
    ) -> None:
        self._put("plan", (t_vehicle_s, plan, plan_index, t_start_vehicle_s, reason, altitude_m))

    def log_target(
        self, *, t_vehicle_s: float, north_m: float, east_m: float, v_north_mps: float, v_east_mps: float
    ) -> None:
        self._put("target", (t_vehicle_s, north_m, east_m, v_north_mps, v_east_mps))

    def log_event(self, *, t_vehicle_s: float, level: str, kind: str, text: str) -> None:
        self._put("event", (t_vehicle_s, level, kind, text))

    def log_summary(self, summary: dict[str, Any]) -> None:
        self._put("summary", dict(summary))

    # -- state ---------------------------------------------------------------------------------------------
    @property
    def status(self) -> str:
        return self._status

    @property
    def queued(self) -> int:
        return len(self._queue)

    def _fail(self, reason: str) -> None:
        """Called on the recorder thread: stop for good, tell the owner once."""
        if self._failed:
            return
        self._failed = True
        self._stopped = True
        self._status = f"stopped: {reason}"
        self._queue.clear()
        if self._on_status is not None:
            try:
                self._on_status(self._status)
            except Exception as exc:  # the owner's callback must not kill the recorder thread
                self.last_item_error = f"on_status raised {exc!r}"

    def close(self, timeout_s: float | None = 2.0) -> None:
        """Write what is queued, finalise the file, and wait at most ``timeout_s`` for it.

        ``timeout_s=None`` waits until the writer has finished, however long a loaded machine makes that (it
        always finishes: the queue is bounded and every flush has its own timeout); tests use it so that their
        verdict is the file's, not the scheduler's."""
        if self._thread is None:
            return
        self._closing = True
        self._thread.join(timeout_s)
        if self._thread.is_alive() and not self._failed:
            # not abandoned: the thread goes on, and an atexit hook gives it a last chance to finalise the file
            self._status = (
                f"stopped: closing took longer than {timeout_s:g} s ({len(self._queue)} entries queued); "
                "the rest is written in the background before the process exits"
            )
            _finish_at_exit(self._thread)

    def __enter__(self) -> FlightRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Writer:
    """The recorder thread's state: the rerun streams and what the metrics need to remember."""

    def __init__(self, owner: FlightRecorder) -> None:
        self.o = owner
        self.streams: list[Any] = []
        self.file_stream: Any = None
        self.live_stream: Any = None
        self.live_warned = False
        self.limits: VehicleLimits | None = None
        self.circles: dict[str, tuple[tuple[float, float], float, str]] = {}
        self.down_m: float | None = None
        self.last_vehicle: tuple[float, d.Vec3, d.Vec3] | None = None
        self.last_setpoint_wall_s: float | None = None
        self.last_setpoint_t_s: float | None = None
        self.last_setpoint_speed: float = math.nan
        self.velocity_history: collections.deque[tuple[float, d.Vec3]] = collections.deque()
        #: the setpoints of the last TRACK_WINDOW_BEHIND_S (t, north, east, v_north, v_east): the path the
        #: cross-track error is measured to
        self.recent_setpoints: collections.deque[tuple[float, float, float, float, float]] = collections.deque()
        self.session = -1
        self.active_plan: int | None = None
        self.path = d.PathDecimator()
        self.path_logged_t_s = -math.inf
        self.rr: Any = None
        #: high-rate entities are buffered here and sent as columns (``send_columns``) every health period:
        #: entity -> (vehicle times, wall times, rows)
        self.rows: dict[str, tuple[list[float], list[float], list[tuple[Any, ...]]]] = {}

    # -- lifecycle -----------------------------------------------------------------------------------------
    def run(self) -> None:
        try:
            self.open()
        except Exception as exc:  # rerun raises RuntimeError/ValueError/OSError; all mean "cannot record"
            self.o._fail(f"cannot open recording {self.o.path}: {exc}")
            return
        next_health = time.monotonic() + self.o._health_period_s
        while True:
            closing = self.o._closing
            busy = self.drain()
            if self.o._stopped:
                break
            now = time.monotonic()
            if now >= next_health:
                next_health = now + self.o._health_period_s
                self.check_health()
            if closing and not self.o._queue:
                break
            if not busy:
                time.sleep(0.02)
        self.finish()
        if not self.o._failed:
            self.o._status = f"stopped: closed ({self.o.written} entries written)"

    def open(self) -> None:
        import rerun as rr

        from companion.recording._blueprint import build_blueprint

        self.rr = rr
        blueprint = build_blueprint() if self.o._send_blueprint else None
        if self.o.path is not None:
            self.o.path.parent.mkdir(parents=True, exist_ok=True)
            self.file_stream = rr.RecordingStream(self.o.app_id, recording_id=self.o.recording_id)
            self.file_stream.save(self.o.path, default_blueprint=blueprint)
            self.streams.append(self.file_stream)
            self.check_free_space()
        if self.o.connect_addr is not None:
            self.live_stream = rr.RecordingStream(self.o.app_id, recording_id=self.o.recording_id)
            self.live_stream.connect_grpc(grpc_url(self.o.connect_addr), default_blueprint=blueprint)
            self.streams.append(self.live_stream)
        self.log_static("world", rr.ViewCoordinates.FRD)  # NED: x north (forward), y east (right), z down
        for entity in METRICS:
            # one colour per quantity (vehicle, setpoint, plan, limit) in every plot; limits drawn thinner
            labels = SERIES_LABELS[entity]
            colours = series_colours(entity, labels)
            widths = [1.0 if c == _COLOURS["limit"] else 2.0 for c in colours]
            self.log_static(entity, rr.SeriesLines(names=list(labels), colors=colours, widths=widths))
        # styles are static; the high-rate rows carry only data
        self.log_static(
            "world/vehicle", rr.Points3D.from_fields(colors=[_COLOURS["vehicle"]], radii=[_ui(RADII_UI["vehicle"])])
        )
        self.log_static("world/vehicle/velocity", rr.Arrows3D.from_fields(colors=[_COLOURS["vehicle"]]))
        self.log_static(
            "world/setpoints",
            rr.Points3D.from_fields(colors=[_COLOURS["setpoint"]], radii=[_ui(RADII_UI["setpoint"])]),
        )
        self.log_static(
            "recorder", rr.AnyValues(app_id=self.o.app_id, format="companion-recording/1", metrics=json.dumps(METRICS))
        )

    def finish(self) -> None:
        try:
            if not self.o._stopped:
                self.send_rows()
                self.check_live()
                if self.last_vehicle is not None:
                    self.log_path()
            if self.file_stream is not None:
                self.file_stream.flush(timeout_sec=1.0)
        except Exception as exc:
            if not self.o._stopped:
                self.o._fail(f"final flush of {self.o.path} failed: {exc}")
        try:
            if self.file_stream is not None:
                self.file_stream.disconnect()  # writes the footer
            if self.live_stream is not None and not self.live_warned:
                # say goodbye to a viewer that is there; never wait the 5 s gRPC timeout for one that is not
                self.live_stream.flush(timeout_sec=1.0)
                self.live_stream.disconnect()
        except Exception as exc:
            self.o.last_item_error = f"disconnect: {exc}"
        self.streams.clear()

    def check_health(self) -> None:
        self.send_rows()
        if self.file_stream is not None:
            try:
                self.file_stream.flush(timeout_sec=2.0)
            except Exception as exc:
                self.o._fail(f"writing {self.o.path} failed: {exc}{self.free_space_note()}")
                return
            self.check_free_space()
        self.check_live()

    def check_live(self) -> None:
        if self.live_stream is not None and not self.live_warned:
            try:
                self.live_stream.flush(timeout_sec=0.2)
            except Exception as exc:  # unreachable or too slow: say so once, in the file, and carry on
                self.live_warned = True
                self.log_event_now(
                    math.nan, "warn", "recording", f"live viewer {self.o.connect_addr} unreachable or slow: {exc}"
                )

    def free_space_note(self) -> str:
        try:
            free = shutil.disk_usage(self.o.path.parent if self.o.path else ".").free
        except OSError:
            return ""
        return f" ({free} bytes free)"

    def check_free_space(self) -> None:
        assert self.o.path is not None
        try:
            free = shutil.disk_usage(self.o.path.parent).free
        except OSError as exc:
            self.o._fail(f"cannot check free space for {self.o.path}: {exc}")
            return
        if free < self.o._min_free_bytes:
            self.o._fail(
                f"disk nearly full: {free / 2**20:.1f} MiB free on {self.o.path.parent} "
                f"(min_free_bytes {self.o._min_free_bytes / 2**20:.1f} MiB); the file so far is kept"
            )

    def drain(self) -> bool:
        q = self.o._queue
        handled = 0
        while q and not self.o._stopped and handled < 5000:
            kind, t_wall_s, payload = q.popleft()
            handled += 1
            try:
                getattr(self, f"on_{kind}")(t_wall_s, payload)
                self.o.written += 1
            except Exception as exc:  # one bad entry must not end the recording
                self.o.item_errors += 1
                self.o.last_item_error = f"{kind}: {exc!r}"
        return handled > 0

    # -- rerun calls -----------------------------------------------------------------------------------------
    def set_time(self, t_vehicle_s: float, t_wall_s: float) -> None:
        for s in self.streams:
            if math.isfinite(t_vehicle_s):
                s.set_time("vehicle_time", duration=t_vehicle_s)
            s.set_time("wall_time", timestamp=t_wall_s)

    def log(self, entity: str, *archetypes: Any) -> None:
        for s in self.streams:
            s.log(entity, *archetypes)

    def log_static(self, entity: str, *archetypes: Any) -> None:
        for s in self.streams:
            s.log(entity, *archetypes, static=True)

    def row(self, entity: str, t_vehicle_s: float, t_wall_s: float, values: tuple[Any, ...]) -> None:
        buf = self.rows.get(entity)
        if buf is None:
            buf = self.rows[entity] = ([], [], [])
        buf[0].append(t_vehicle_s)
        buf[1].append(t_wall_s)
        buf[2].append(values)

    def send_rows(self) -> None:
        """Send every buffered row, one ``send_columns`` per entity (about 10x cheaper than a ``log`` per row)."""
        import numpy as np

        rr = self.rr
        rows, self.rows = self.rows, {}
        for entity, (t_v, t_w, values) in rows.items():
            n = len(values)
            index = [rr.TimeColumn("vehicle_time", duration=t_v), rr.TimeColumn("wall_time", timestamp=t_w)]
            if entity.startswith("metrics/"):
                columns: dict[str, Any] = {entity: rr.Scalars.columns(scalars=np.array(values, dtype=float))}
            elif entity == "world/vehicle":
                pos = np.array([v[0] for v in values], dtype=float)
                vel = np.array([v[1] for v in values], dtype=float)
                columns = {
                    entity: [
                        *rr.Points3D.columns(positions=pos),
                        *rr.AnyValues.columns(velocity_ned_mps=vel.ravel()).partition([3] * n),
                        *rr.AnyValues.columns(mode=[v[2] for v in values], armed=[v[3] for v in values]),
                    ],
                    "world/vehicle/velocity": rr.Arrows3D.columns(origins=pos, vectors=vel),
                }
            elif entity == "world/setpoints":
                pos = np.array([v[0] for v in values], dtype=float)
                vel = np.array([v[1] for v in values], dtype=float)
                acc = np.array([v[2] for v in values], dtype=float)
                columns = {
                    entity: [
                        *rr.Points3D.columns(positions=pos),
                        *rr.AnyValues.columns(velocity_ned_mps=vel.ravel()).partition([3] * n),
                        *rr.AnyValues.columns(accel_ned_mps2=acc.ravel()).partition([3] * n),
                        *rr.AnyValues.columns(session=np.array([v[3] for v in values], dtype=np.int64)),
                    ]
                }
            else:
                raise AssertionError(f"no column builder for {entity}")
            for path, cols in columns.items():
                for stream in self.streams:
                    stream.send_columns(path, index, cols)

    def scalars(self, entity: str, t_vehicle_s: float, t_wall_s: float, *values: float) -> None:
        self.row(entity, t_vehicle_s, t_wall_s, values)

    def limit_pair(self, box: tuple[float, float] | None) -> tuple[float, float]:
        return box if box is not None else (math.nan, math.nan)

    # -- handlers (recorder thread) ----------------------------------------------------------------------------
    def on_limits(self, t_wall_s: float, limits: VehicleLimits) -> None:
        self.limits = limits
        self.log_static("limits", self.rr.AnyValues(**{k: v for k, v in limits.to_dict().items()}))

    def on_circle(self, t_wall_s: float, p: tuple[Any, ...]) -> None:
        t_s, name, centre, radius_m, direction = p
        if name not in ("initial", "target"):
            raise ValueError(f"circle name must be 'initial' or 'target', got {name!r}")
        centre = (float(centre[0]), float(centre[1]))
        self.circles[name] = (centre, float(radius_m), str(direction))
        self.set_time(float(t_s), t_wall_s)
        self.log_circle(name)

    def log_circle(self, name: str) -> None:
        rr = self.rr
        centre, radius_m, direction = self.circles[name]
        down_m = self.down_m if self.down_m is not None else 0.0
        pts = d.circle_points_ned_m(centre, radius_m, down_m + BENEATH_M["circle"])  # drawn beneath the path
        self.log(
            f"world/circles/{name}",
            rr.LineStrips3D(
                [pts], colors=[_COLOURS[name]], radii=[_ui(RADII_UI["circle"])], labels=[f"{name} circle ({direction})"]
            ),
            rr.AnyValues(centre_north_m=centre[0], centre_east_m=centre[1], radius_m=radius_m, direction=direction),
        )
        self.log_scale_bar()

    def log_scale_bar(self) -> None:
        """The map's metre scale: a bar of a round length south-west of the circles, labelled with it."""
        down_m = self.down_m if self.down_m is not None else 0.0
        bar = scale_bar_ned_m(((c, r) for c, r, _ in self.circles.values()), down_m)
        if bar is None:
            return
        length_m, pts = bar
        self.log(
            "world/scale",
            self.rr.LineStrips3D(
                [pts], colors=[_COLOURS["scale"]], radii=[_ui(RADII_UI["scale"])], labels=[f"{length_m:g} m"]
            ),
            self.rr.AnyValues(length_m=length_m),
        )

    def set_down(self, down_m: float) -> None:
        """The altitude the circles are drawn at follows the plans (or the first vehicle sample)."""
        if self.down_m is not None and abs(down_m - self.down_m) < 1.0:
            return
        self.down_m = down_m
        for name in self.circles:
            self.log_circle(name)

    def on_vehicle(self, t_wall_s: float, p: tuple[Any, ...]) -> None:
        t_s, pos, vel, mode, armed = p
        t_s = float(t_s)
        pos = d.vec3(pos, name="position_ned_m")
        vel = d.vec3(vel, name="velocity_ned_mps")
        if self.down_m is None:
            self.set_time(t_s, t_wall_s)
            self.set_down(pos[2])
        self.row("world/vehicle", t_s, t_wall_s, (pos, vel, str(mode), bool(armed)))
        # the vehicle's acceleration from its velocity ACCEL_WINDOW_S ago: position messages can arrive in bursts
        # (stamps 1 ms apart), where a sample-to-sample difference is mostly noise
        hist = self.velocity_history
        hist.append((t_s, vel))
        while len(hist) > 2 and t_s - hist[1][0] >= ACCEL_WINDOW_S:
            hist.popleft()
        accel: d.Vec3 | None = None
        if t_s - hist[0][0] >= 0.5 * ACCEL_WINDOW_S:
            accel = d.finite_difference_accel_mps2(hist[0][1], vel, t_s - hist[0][0])
        self.last_vehicle = (t_s, pos, vel)
        lim = self.limits
        self.scalars(
            "metrics/speed",
            t_s,
            t_wall_s,
            d.horizontal_speed_mps(vel),
            self.last_setpoint_speed,
            lim.v_min_mps if lim else math.nan,
            lim.v_max_mps if lim else math.nan,
        )
        if accel is not None:
            along, right = d.body_accel_mps2(vel, accel)
            bx = self.limit_pair(lim.accel_body_x_mps2 if lim else None)
            by = self.limit_pair(lim.accel_body_y_mps2 if lim else None)
            self.scalars("metrics/accel_body_x", t_s, t_wall_s, math.nan, along, *bx)
            self.scalars("metrics/accel_body_y", t_s, t_wall_s, math.nan, right, *by)
            curv = d.signed_curvature_per_m(vel, accel)
            self.scalars("metrics/curvature", t_s, t_wall_s, math.nan, curv, *self.inv_r_min())
        if "target" in self.circles:
            centre, radius_m, _ = self.circles["target"]
            self.scalars("metrics/target_circle_distance", t_s, t_wall_s, d.circle_distance_m(pos, centre, radius_m))
        self.log_tracking(t_s, t_wall_s, pos)
        self.path.add(pos)
        if t_s - self.path_logged_t_s >= PATH_PERIOD_S:
            self.set_time(t_s, t_wall_s)
            self.log_path()

    def log_tracking(self, t_s: float, t_wall_s: float, pos: d.Vec3) -> None:
        """Cross-track error (to the path the setpoints drew) and along-track lag (behind the timed setpoint),
        while setpoints flow. Live, so only the setpoints already sent count: a vehicle ahead reads lag 0."""
        sp = self.recent_setpoints
        if len(sp) < 2 or not sp[0][0] <= t_s <= sp[-1][0] + 0.5:
            return
        ref = np.asarray(sp)
        # the newest setpoint carried on at its velocity for 1 s: a vehicle sample can be newer than it
        t1, n1, e1, vn1, ve1 = sp[-1]
        ref = np.vstack([ref, [t1 + 1.0, n1 + vn1, e1 + ve1, vn1, ve1]])
        tr = tracking_errors([t_s], [pos[0]], [pos[1]], ref[:, 0], ref[:, 1], ref[:, 2], ahead_s=1.0)
        xt, lag_s, lag_m = float(tr["cross_track_m"][0]), float(tr["lag_s"][0]), float(tr["lag_m"][0])
        if math.isfinite(xt):
            self.scalars("metrics/cross_track_error", t_s, t_wall_s, xt)
            self.scalars("metrics/along_track_lag", t_s, t_wall_s, lag_s)
            self.scalars("metrics/along_track_lag_distance", t_s, t_wall_s, lag_m)

    def inv_r_min(self) -> tuple[float, float]:
        if self.limits is None or self.limits.r_min_m <= 0.0:
            return (math.nan, math.nan)
        k = 1.0 / self.limits.r_min_m
        return (-k, k)

    def log_path(self) -> None:
        assert self.last_vehicle is not None
        t_s, pos, _ = self.last_vehicle
        self.path_logged_t_s = t_s
        pts = self.path.points(pos)
        if len(pts) >= 2:
            self.log(
                "world/vehicle/path",
                self.rr.LineStrips3D(
                    [pts], colors=[_COLOURS["path"]], radii=[_ui(RADII_UI["path"])], labels=["flown"], show_labels=False
                ),
            )

    def on_setpoint(self, t_wall_s: float, p: tuple[Any, ...]) -> None:
        t_s, pos, vel, acc, session = p
        t_s = float(t_s)
        pos = d.vec3(pos, name="position_ned_m")
        vel = d.vec3(vel, name="velocity_ned_mps")
        acc = d.vec3(acc, name="accel_ned_mps2")
        session = -1 if session is None else int(session)
        self.row("world/setpoints", t_s, t_wall_s, (pos, vel, acc, session))
        rs = self.recent_setpoints
        if rs and (session != self.session or t_s < rs[-1][0]):
            rs.clear()  # a new stream: the old path is not this one's
        rs.append((t_s, pos[0], pos[1], vel[0], vel[1]))
        while rs and rs[0][0] < t_s - TRACK_WINDOW_BEHIND_S:
            rs.popleft()
        self.last_setpoint_speed = d.horizontal_speed_mps(vel)
        lim = self.limits
        along, right = d.body_accel_mps2(vel, acc)
        bx = self.limit_pair(lim.accel_body_x_mps2 if lim else None)
        by = self.limit_pair(lim.accel_body_y_mps2 if lim else None)
        self.scalars("metrics/accel_body_x", t_s, t_wall_s, along, math.nan, *bx)
        self.scalars("metrics/accel_body_y", t_s, t_wall_s, right, math.nan, *by)
        curv = d.signed_curvature_per_m(vel, acc)
        self.scalars("metrics/curvature", t_s, t_wall_s, curv, math.nan, *self.inv_r_min())
        if self.last_setpoint_t_s is not None and self.last_setpoint_wall_s is not None and session == self.session:
            self.scalars(
                "metrics/setpoint_interval",
                t_s,
                t_wall_s,
                (t_wall_s - self.last_setpoint_wall_s) * 1000.0,
                (t_s - self.last_setpoint_t_s) * 1000.0,
            )
        self.last_setpoint_wall_s = t_wall_s
        self.last_setpoint_t_s = t_s
        self.session = session
        if self.last_vehicle is not None:
            t_v, p_v, v_v = self.last_vehicle
            err = d.horizontal_error_m(pos, d.extrapolate_m(p_v, v_v, t_s - t_v))
            self.scalars("metrics/tracking_error", t_s, t_wall_s, err)

    def on_plan(self, t_wall_s: float, p: tuple[Any, ...]) -> None:
        rr = self.rr
        t_s, plan, index, t_start_s, reason, altitude_m = p
        index = int(index)
        down_m = -float(altitude_m)
        self.set_time(float(t_s), t_wall_s)
        self.set_down(down_m)
        info = {
            "plan_index": index,
            "plan_id": str(plan.id),
            "status": str(plan.status),
            "reason": str(reason),
            "t_start_vehicle_s": float(t_start_s),
            "altitude_m": float(altitude_m),
            "length_m": _num(plan.length_m),
            "duration_s": _num(plan.duration_s),
            "lower_bound_m": _num(plan.lower_bound_m),
            "gap": _num(plan.gap),
            "solve_time_ms": _num(plan.solve_time_ms),
            "cost_kind": str(plan.cost_kind),
            "arrival_direction": str(plan.arrival_direction),
            "message": str(plan.message),
        }
        entity = f"world/plans/{index}"
        s = plan.samples
        if s is not None and len(s.t_s) >= 2:
            # drawn beneath the flown path (its numbers, in samples_*, are at the plan's altitude)
            pts = [[float(n), float(e), down_m + BENEATH_M["plan"]] for n, e in zip(s.north_m, s.east_m, strict=True)]
            samples = {f"samples_{k}": [float(x) for x in v] for k, v in s.to_dict().items()}
            self.log(
                entity,
                rr.LineStrips3D(
                    [pts],
                    colors=[_COLOURS["plan_active"]],
                    radii=[_ui(RADII_UI["plan"])],
                    labels=[f"plan {index}"],
                    show_labels=False,  # the active plan's strip carries the label
                ),
                rr.AnyValues(**info, **samples),
            )
            if self.active_plan is not None and self.active_plan != index:
                old = f"world/plans/{self.active_plan}"
                self.log(
                    old, rr.LineStrips3D.from_fields(colors=[_COLOURS["plan_old"]], radii=[_ui(RADII_UI["plan_old"])])
                )
            self.active_plan = index
            active = [[p[0], p[1], down_m + BENEATH_M["plan_active"]] for p in pts]
            self.log(
                "world/plans/active",
                rr.LineStrips3D(
                    [active],
                    colors=[_COLOURS["plan_active"]],
                    radii=[_ui(RADII_UI["plan_active"])],
                    labels=[f"plan {index} (active)"],
                ),
                rr.AnyValues(plan_index=index),
            )
            self.log_markers(index, float(t_start_s), s, down_m)
        else:
            self.log(entity, rr.AnyValues(**info))
        self.scalars("metrics/solve_time", float(t_s), t_wall_s, float(plan.solve_time_ms))
        if plan.gap is not None and math.isfinite(plan.gap):
            self.scalars("metrics/gap", float(t_s), t_wall_s, float(plan.gap))

    def log_markers(self, index: int, t_start_s: float, s: Any, down_m: float) -> None:
        """The active plan's start and arrival as labelled points (at its altitude, over the lines)."""
        rr = self.rr
        t_end_s = t_start_s + float(s.t_s[-1] - s.t_s[0])
        for name, i, text in (
            ("start", 0, f"transfer start (plan {index}, t {t_start_s:.1f} s)"),
            ("arrival", -1, f"arrival (plan {index}, t {t_end_s:.1f} s)"),
        ):
            north, east = float(s.north_m[i]), float(s.east_m[i])
            self.log(
                f"world/markers/{name}",
                rr.Points3D(
                    [[north, east, down_m]],
                    colors=[_COLOURS[name]],
                    radii=[_ui(RADII_UI["marker"])],
                    labels=[text],
                    show_labels=True,
                ),
                rr.AnyValues(
                    plan_index=index, north_m=north, east_m=east, t_vehicle_s=t_start_s if i == 0 else t_end_s
                ),
            )

    def on_target(self, t_wall_s: float, p: tuple[Any, ...]) -> None:
        rr = self.rr
        t_s, n, e, vn, ve = (float(x) for x in p)
        self.set_time(t_s, t_wall_s)
        down_m = self.down_m if self.down_m is not None else 0.0
        self.log(
            "world/target",
            rr.Points3D([[n, e, down_m]], colors=[_COLOURS["target_obj"]], radii=[_ui(8.0)], labels=["target"]),
            rr.AnyValues(north_m=n, east_m=e, v_north_mps=vn, v_east_mps=ve),
        )
        self.log(
            "world/target/velocity",
            rr.Arrows3D(origins=[[n, e, down_m]], vectors=[[vn, ve, 0.0]], colors=[_COLOURS["target_obj"]]),
        )

    def on_event(self, t_wall_s: float, p: tuple[Any, ...]) -> None:
        t_s, level, kind, text = p
        self.set_time(float(t_s), t_wall_s)
        self.log_event_now(float(t_s), str(level), str(kind), str(text))

    def log_event_now(self, t_s: float, level: str, kind: str, text: str) -> None:
        rr = self.rr
        rr_level = EVENT_LEVELS.get(level)
        if rr_level is None:
            raise ValueError(f"event level must be one of {sorted(EVENT_LEVELS)}, got {level!r}")
        self.log("events", rr.TextLog(f"{kind}: {text}", level=rr_level), rr.AnyValues(kind=kind))

    def on_summary(self, t_wall_s: float, summary: dict[str, Any]) -> None:
        text = json.dumps(summary, indent=2, sort_keys=True, default=_json_default)
        self.log_static("summary", self.rr.TextDocument(text, media_type="text/plain"))


def _ui(points: float) -> float:
    """A radius in UI points, so lines stay visible on a map kilometres wide (rerun: negative = UI points)."""
    return -points


def _num(x: float | None) -> float:
    return math.nan if x is None else float(x)


def _json_default(obj: object) -> object:
    try:
        return float(obj)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return str(obj)
