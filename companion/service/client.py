"""A small asyncio MAVLink ground-station client (pymavlink codec, one UDP socket, several peers).

Used by ``companion orbit`` / ``companion stop`` and by the demo: it sends commands to any peer address (the
companion, the autopilot) and keeps the latest telemetry it hears. Not part of the service's hot path.
Positions are local NED; mode names come from :mod:`companion.modes`.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from companion._statustext import Reassembler
from companion.errors import CommandRejected, LinkError, LinkTimeout
from companion.modes import MAV_MODE_FLAG_SAFETY_ARMED, flavor_from_autopilot, mode_name
from companion.service._signing import Signing

__all__ = ["GcsClient", "Telemetry"]

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190


@dataclass
class Telemetry:
    mode: str = "UNKNOWN"
    armed: bool = False
    flavor: str | None = None
    landed_state: int = 0
    position_ned_m: tuple[float, float, float] | None = None
    velocity_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    time_boot_ms: int = 0
    home_alt_m: float | None = None
    home_lat_lon_deg: tuple[float, float] | None = None
    statustexts: list[tuple[int, int, str]] = field(default_factory=list)  # (system, component, text)
    companion_heartbeat: bool = False
    params: dict[str, float] = field(default_factory=dict)


class _Proto(asyncio.DatagramProtocol):
    def __init__(self, owner: GcsClient) -> None:
        self.owner = owner

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:  # type: ignore[override]
        self.owner._on_bytes(data)

    def error_received(self, exc: Exception) -> None:  # a failed sendto (EINVAL, ENETUNREACH): say it, never hide it
        self.owner.send_errors += 1
        self.owner.last_send_error = exc


def local_bind_address(peers: list[tuple[str, int]]) -> tuple[str, int]:
    """Where the client's socket binds: loopback only if every peer is on loopback, else every interface (a
    socket bound to 127.0.0.1 cannot send to another host: sendto fails with EINVAL, issue 10 row 8)."""
    loopback = all(h == "localhost" or h.startswith("127.") for h, _ in peers)
    return ("127.0.0.1", 0) if peers and loopback else ("0.0.0.0", 0)


class GcsClient:
    def __init__(
        self,
        *,
        system_id: int = GCS_SYSTEM_ID,
        component_id: int = GCS_COMPONENT_ID,
        vehicle: str = "plane",
        signing: Signing | None = None,
    ) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        if signing is not None:
            signing.attach(self.mav)  # everything we send is signed
        self.signing = signing
        self._texts: dict[tuple[int, int], Reassembler] = {}
        self._seq: dict[tuple[str, int], int] = {}
        self.send_errors = 0
        self.last_send_error: Exception | None = None
        self.vehicle = vehicle
        self.tm = Telemetry()
        self.peers: list[tuple[str, int]] = []
        self._tr: asyncio.DatagramTransport | None = None
        self._acks: dict[tuple[int, int], asyncio.Future[int]] = {}
        self.on_position: Callable[[Telemetry], None] | None = None
        self._hb_task: asyncio.Task[None] | None = None

    async def start(self, peers: list[tuple[str, int]], *, heartbeat_period_s: float = 1.0) -> None:
        self.peers = list(peers)
        loop = asyncio.get_running_loop()
        try:
            self._tr, _ = await loop.create_datagram_endpoint(
                lambda: _Proto(self), local_addr=local_bind_address(self.peers)
            )
        except OSError as exc:
            raise LinkError(f"cannot open a UDP socket: {exc.strerror or exc}") from None
        self._hb_task = asyncio.create_task(self._heartbeats(heartbeat_period_s))

    async def _heartbeats(self, period_s: float) -> None:
        while True:
            self.send(self.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4))
            await asyncio.sleep(period_s)

    async def close(self) -> None:
        if self._hb_task is not None:
            self._hb_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._hb_task
        if self._tr is not None:
            self._tr.close()

    def send(self, msg: mavlink.MAVLink_message, peers: list[tuple[str, int]] | None = None) -> None:
        """Pack ``msg`` for each peer with that peer's next sequence number (``msg.pack()`` does not advance it,
        issue 10 row 1; one sequence per peer, so a command to one peer leaves no gap in another's count)."""
        for p in peers or self.peers or [("", 0)]:
            self.mav.seq = self._seq.get(p, 0)
            data = msg.pack(self.mav)
            self._seq[p] = (self.mav.seq + 1) % 256
            if self._tr is None:
                continue
            try:
                self._tr.sendto(data, p)
            except OSError as exc:
                self.send_errors += 1
                self.last_send_error = exc

    def _on_bytes(self, data: bytes) -> None:
        try:
            msgs = self.mav.parse_buffer(data) or []
        except (mavlink.MAVError, ValueError, TypeError, IndexError):
            return
        for m in msgs:
            name = m.get_type()
            tm = self.tm
            if name == "HEARTBEAT":
                if m.get_srcComponent() == 1 and m.type not in (6, 18):
                    tm.flavor = flavor_from_autopilot(m.autopilot)
                    tm.armed = bool(m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
                    if tm.flavor:
                        tm.mode = mode_name(tm.flavor, self.vehicle, m.custom_mode)  # type: ignore[arg-type]
                elif m.get_srcComponent() == 191:
                    tm.companion_heartbeat = True
            elif name == "LOCAL_POSITION_NED":
                tm.position_ned_m = (m.x, m.y, m.z)
                tm.velocity_ned_mps = (m.vx, m.vy, m.vz)
                tm.time_boot_ms = m.time_boot_ms
                if self.on_position is not None:
                    self.on_position(tm)
            elif name == "EXTENDED_SYS_STATE":
                tm.landed_state = m.landed_state
            elif name == "HOME_POSITION":
                tm.home_alt_m = m.altitude * 1e-3
                tm.home_lat_lon_deg = (m.latitude * 1e-7, m.longitude * 1e-7)
            elif name == "STATUSTEXT":  # long texts come in MAVLink 2 chunks: reassembled as PX4 does
                src = (m.get_srcSystem(), m.get_srcComponent())
                asm = self._texts.setdefault(src, Reassembler())
                for _, text in asm.feed(m.severity, m.text, int(getattr(m, "id", 0)), int(getattr(m, "chunk_seq", 0))):
                    tm.statustexts.append((*src, text))
            elif name == "PARAM_VALUE":
                tm.params[m.param_id] = float(m.param_value)
            elif name == "COMMAND_ACK":
                fut = self._acks.get((m.get_srcComponent(), m.command))
                if fut is not None and not fut.done():
                    fut.set_result(int(m.result))

    async def command(
        self,
        target_component: int,
        command: int,
        params: tuple[float, ...],
        *,
        frame: int | None = None,
        x: int = 0,
        y: int = 0,
        target_system: int = 1,
        timeout_s: float = 3.0,
        peers: list[tuple[str, int]] | None = None,
        retries: int = 2,
    ) -> int:
        """Send COMMAND_LONG (or COMMAND_INT with ``frame``) and wait for the ACK; returns the MAV_RESULT."""
        p = tuple(float(v) for v in params) + (0.0,) * (7 - len(params))
        fut: asyncio.Future[int] = asyncio.get_running_loop().create_future()
        self._acks[(target_component, command)] = fut
        try:
            for attempt in range(retries + 1):
                if frame is None:  # a resend says so: confirmation counts up (MAVLink command protocol)
                    msg = self.mav.command_long_encode(target_system, target_component, command, attempt, *p)
                else:
                    msg = self.mav.command_int_encode(
                        target_system, target_component, frame, command, 0, 0, p[0], p[1], p[2], p[3], x, y, p[6]
                    )
                self.send(msg, peers)
                try:
                    return await asyncio.wait_for(asyncio.shield(fut), timeout_s / (retries + 1))
                except TimeoutError:
                    continue
            raise LinkTimeout(f"no COMMAND_ACK for command {command} from component {target_component}")
        finally:
            self._acks.pop((target_component, command), None)

    async def command_ok(self, target_component: int, command: int, params: tuple[float, ...], **kw: object) -> None:
        result = await self.command(target_component, command, params, **kw)  # type: ignore[arg-type]
        if result != mavlink.MAV_RESULT_ACCEPTED:
            texts = [t for s, c, t in self.tm.statustexts[-3:] if c == target_component]
            raise CommandRejected(command, result, texts[-1] if texts else "")

    def follow_target(
        self,
        north_m: float,
        east_m: float,
        v_north_mps: float,
        v_east_mps: float,
        *,
        timestamp_ms: int,
        peers: list[tuple[str, int]] | None = None,
    ) -> None:
        """FOLLOW_TARGET at a local NED point (converted with the vehicle's home; flat earth)."""
        assert self.tm.home_lat_lon_deg is not None and self.tm.home_alt_m is not None
        lat0, lon0 = self.tm.home_lat_lon_deg
        lat = lat0 + math.degrees(north_m / 6_378_137.0)
        lon = lon0 + math.degrees(east_m / (6_378_137.0 * math.cos(math.radians(lat0))))
        self.send(
            self.mav.follow_target_encode(
                timestamp_ms,
                1 | 2,
                round(lat * 1e7),
                round(lon * 1e7),
                self.tm.home_alt_m,
                [v_north_mps, v_east_mps, 0.0],
                [0, 0, 0],
                [1, 0, 0, 0],
                [0, 0, 0],
                [0, 0, 0],
                0,
            ),
            peers,
        )

    async def set_param(
        self, name: str, value: float, *, timeout_s: float = 3.0, peers: list[tuple[str, int]] | None = None
    ) -> None:
        """PARAM_SET on the autopilot and wait for the PARAM_VALUE echo."""
        self.tm.params.pop(name, None)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while loop.time() < deadline:
            self.send(
                self.mav.param_set_encode(1, 1, name.encode(), float(value), mavlink.MAV_PARAM_TYPE_REAL32), peers
            )
            for _ in range(20):
                await asyncio.sleep(0.01)
                if name in self.tm.params:
                    if abs(self.tm.params[name] - value) > 1e-6:
                        raise CommandRejected(0, 0, f"{name} stayed {self.tm.params[name]}")
                    return
        raise LinkTimeout(f"no PARAM_VALUE for {name}")

    def last_text_from(self, component: int) -> str:
        texts = [t for _, c, t in self.tm.statustexts if c == component]
        return texts[-1] if texts else ""


def phase_rad(position_ne: tuple[float, float], centre_ne: tuple[float, float]) -> float:
    """Angle of a point about a centre, from north towards east (radians)."""
    return math.atan2(position_ne[1] - centre_ne[1], position_ne[0] - centre_ne[0])
