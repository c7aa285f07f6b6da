"""The relay's pure fault model: MAVLink framing, seeded per-frame faults, and the delivery queue.

No sockets and no clock live here (the thin shell is :mod:`sitl_bridge.relay`). Time comes in as ``now_s``,
seconds since the relay started (outage windows are measured on the same axis), and goes out as each
delivery's ``deliver_at_s``.

How one unit (a MAVLink frame, or a run of bytes that is not one) travels through a lane::

    push(lane, chunk, now_s)
      │  draw the frame's random numbers (always the same count, so that with one seed, raising one
      │  probability changes only that fault: common random numbers)
      ├─ now_s inside an outage window ............................... dropped_outage
      ├─ loss draw < loss_p ............................................ dropped_loss
      ├─ deliver_at_s = now_s + delay + jitter·U[0,1)
      ├─ an outage overlaps [now_s, deliver_at_s] ..................... dropped_outage
      ├─ corrupt draw < corrupt_p: XOR one byte of payload/checksum .... corrupted (per copy delivered)
      ├─ dup draw < dup_p: a second transmission with its own jitter
      │  and its own corruption draw ................................... duplicated (its own outage check)
      └─ reorder draw < reorder_p and nothing held: hold the frame until the lane's next frame is
         scheduled, then deliver it right after that frame .............. reordered
         (a held frame with no follower is released ``reorder_hold_ms`` later, not counted as reordered)

Corruption flips exactly one byte (XOR with a nonzero mask) inside the payload or the checksum of a frame.
An error confined to one byte always changes the MAVLink CRC-16 (MCRF4XX), and a flipped checksum byte no
longer matches, so every corrupted frame fails the receiver's CRC check; the header (start byte, length, flags,
message id) is never touched, so the receiver's parser stays in step and consumes the bad frame whole. Bytes
that are not a frame are corrupted anywhere.

Framing is by the header only (start byte 0xFE for v1, 0xFD for v2, the length byte, the v2 signed flag); the
relay checks no CRC, so it needs no dialect and forwards messages it does not know. In a datagram, bytes
before a start byte, and a frame cut short by the datagram's end, travel as one non-frame chunk.

Invariant, per lane, at every moment: ``delivered + dropped + held == received + duplicated`` (``held`` counts
the copies of the one frame a lane may hold back: 0, 1, or 2 with its duplicate).
"""

from __future__ import annotations

import heapq
import math
import random
from dataclasses import dataclass, field
from typing import Literal

from companion.errors import ConfigError

MAVLINK_V1_STX = 0xFE
MAVLINK_V2_STX = 0xFD
V1_HEADER_LEN = 6
V2_HEADER_LEN = 10
CHECKSUM_LEN = 2
SIGNATURE_LEN = 13
V2_IFLAG_SIGNED = 0x01

DEFAULT_REORDER_HOLD_MS = 50.0
DEFAULT_SEED = 0

Lane = Literal["a_to_b", "b_to_a"]
LANES: tuple[Lane, Lane] = ("a_to_b", "b_to_a")


# ---------------------------------------------------------------------------------------------------------
# configuration


@dataclass(frozen=True, slots=True)
class Outage:
    """The link is down for ``[start_s, start_s + length_s)``, seconds since the relay started."""

    start_s: float
    length_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            raise ConfigError("outage.start_s", f"must be a finite number >= 0, got {self.start_s!r}")
        if not (math.isfinite(self.length_s) and self.length_s > 0.0):
            raise ConfigError("outage.length_s", f"must be a finite number > 0, got {self.length_s!r}")

    @property
    def end_s(self) -> float:
        return self.start_s + self.length_s

    def overlaps(self, t0_s: float, t1_s: float) -> bool:
        """True when the closed interval ``[t0_s, t1_s]`` meets the outage window."""
        return t0_s < self.end_s and t1_s >= self.start_s


def _check_probability(name: str, value: float) -> None:
    if not (math.isfinite(value) and 0.0 <= value <= 1.0):
        raise ConfigError(name, f"must be a probability in [0, 1], got {value!r}")


def _check_duration(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ConfigError(name, f"must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True, slots=True, kw_only=True)
class FaultConfig:
    """What the relay does to each frame. All probabilities are per frame and per direction."""

    loss_p: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    dup_p: float = 0.0
    reorder_p: float = 0.0
    corrupt_p: float = 0.0
    outages: tuple[Outage, ...] = ()
    seed: int = DEFAULT_SEED
    reorder_hold_ms: float = DEFAULT_REORDER_HOLD_MS

    def __post_init__(self) -> None:
        for name in ("loss_p", "dup_p", "reorder_p", "corrupt_p"):
            _check_probability(name, getattr(self, name))
        for name in ("delay_ms", "jitter_ms"):
            _check_duration(name, getattr(self, name))
        if not (math.isfinite(self.reorder_hold_ms) and self.reorder_hold_ms > 0.0):
            raise ConfigError("reorder_hold_ms", f"must be a finite number > 0, got {self.reorder_hold_ms!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ConfigError("seed", f"must be an integer, got {self.seed!r}")
        if not all(isinstance(o, Outage) for o in self.outages):
            raise ConfigError("outages", "must be a tuple of Outage")

    def in_outage(self, t0_s: float, t1_s: float) -> bool:
        return any(o.overlaps(t0_s, t1_s) for o in self.outages)


# ---------------------------------------------------------------------------------------------------------
# framing


@dataclass(frozen=True, slots=True)
class Chunk:
    """One unit the relay forwards: a whole MAVLink frame (``is_frame``) or a run of other bytes."""

    data: bytes
    is_frame: bool


def frame_length(buf: bytes | bytearray, start: int = 0) -> int | None:
    """Total length of the frame beginning at ``buf[start]`` (a start byte), or None if the header is cut."""
    stx = buf[start]
    if stx == MAVLINK_V1_STX:
        if len(buf) - start < 2:
            return None
        return V1_HEADER_LEN + buf[start + 1] + CHECKSUM_LEN
    if len(buf) - start < 3:
        return None
    signed = buf[start + 2] & V2_IFLAG_SIGNED
    return V2_HEADER_LEN + buf[start + 1] + CHECKSUM_LEN + (SIGNATURE_LEN if signed else 0)


def _next_stx(buf: bytearray, start: int) -> int:
    i1 = buf.find(MAVLINK_V1_STX, start)
    i2 = buf.find(MAVLINK_V2_STX, start)
    if i1 < 0:
        return i2
    if i2 < 0:
        return i1
    return min(i1, i2)


class FrameSplitter:
    """Split a byte stream into :class:`Chunk` s. ``feed`` keeps an incomplete frame for the next call."""

    __slots__ = ("_buf",)

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[Chunk]:
        buf = self._buf
        buf.extend(data)
        out: list[Chunk] = []
        pos = 0
        while pos < len(buf):
            stx = _next_stx(buf, pos)
            if stx < 0:
                out.append(Chunk(bytes(buf[pos:]), False))
                pos = len(buf)
                break
            if stx > pos:
                out.append(Chunk(bytes(buf[pos:stx]), False))
                pos = stx
            n = frame_length(buf, pos)
            if n is None or len(buf) - pos < n:
                break
            out.append(Chunk(bytes(buf[pos : pos + n]), True))
            pos += n
        del buf[:pos]
        return out

    def flush(self) -> list[Chunk]:
        """Whatever is left (a frame cut short) as one non-frame chunk."""
        if not self._buf:
            return []
        rest = Chunk(bytes(self._buf), False)
        self._buf.clear()
        return [rest]

    @property
    def pending(self) -> int:
        return len(self._buf)


def split_datagram(data: bytes) -> list[Chunk]:
    """Split one datagram; nothing is carried over to the next one."""
    splitter = FrameSplitter()
    return splitter.feed(data) + splitter.flush()


def corruptible_span(chunk: Chunk) -> tuple[int, int]:
    """``[lo, hi)`` byte range that corruption may flip: payload + checksum of a frame, else everything."""
    data = chunk.data
    if not chunk.is_frame:
        return 0, len(data)
    if data[0] == MAVLINK_V1_STX:
        return V1_HEADER_LEN, len(data)
    signed = data[2] & V2_IFLAG_SIGNED
    return V2_HEADER_LEN, len(data) - (SIGNATURE_LEN if signed else 0)


def corrupt(chunk: Chunk, position_u: float, mask: int) -> bytes:
    """XOR one byte (chosen by ``position_u`` in [0, 1)) of the corruptible span with ``mask`` (1..255)."""
    lo, hi = corruptible_span(chunk)
    if hi <= lo:
        return chunk.data
    i = min(hi - 1, lo + int(position_u * (hi - lo)))
    out = bytearray(chunk.data)
    out[i] ^= mask
    return bytes(out)


# ---------------------------------------------------------------------------------------------------------
# the per-frame decision (pure)


@dataclass(frozen=True, slots=True)
class Draws:
    """The random numbers one frame consumes, all in [0, 1) except the masks (1..255).

    The duplicate is a second transmission: its own jitter and its own chance of corruption.
    """

    loss_u: float
    jitter_u: float
    corrupt_u: float
    corrupt_position_u: float
    corrupt_mask: int
    dup_u: float
    dup_jitter_u: float
    dup_corrupt_u: float
    dup_corrupt_position_u: float
    dup_corrupt_mask: int
    reorder_u: float

    @classmethod
    def from_rng(cls, rng: random.Random) -> Draws:
        r = rng.random
        return cls(r(), r(), r(), r(), rng.randrange(1, 256), r(), r(), r(), r(), rng.randrange(1, 256), r())


Fate = Literal["deliver", "loss", "outage"]


@dataclass(frozen=True, slots=True)
class Copy:
    """One transmission of a frame: its bytes (maybe corrupted) and when it is due."""

    deliver_at_s: float
    data: bytes
    corrupted: bool = False


@dataclass(frozen=True, slots=True)
class Decision:
    fate: Fate
    copies: tuple[Copy, ...] = ()  # the frame, then its duplicate if one was drawn
    reorder: bool = False


def decide(config: FaultConfig, chunk: Chunk, now_s: float, draws: Draws) -> Decision:
    """What happens to ``chunk`` received at ``now_s``. Pure: the same inputs give the same decision."""
    if config.in_outage(now_s, now_s):
        return Decision("outage")
    if draws.loss_u < config.loss_p:
        return Decision("loss")
    delay_s = config.delay_ms / 1000.0
    jitter_s = config.jitter_ms / 1000.0
    deliver_at_s = now_s + delay_s + jitter_s * draws.jitter_u
    if config.in_outage(now_s, deliver_at_s):
        return Decision("outage")

    def copy(at_s: float, corrupt_u: float, position_u: float, mask: int) -> Copy:
        if corrupt_u < config.corrupt_p:
            return Copy(at_s, corrupt(chunk, position_u, mask), True)
        return Copy(at_s, chunk.data)

    copies = [copy(deliver_at_s, draws.corrupt_u, draws.corrupt_position_u, draws.corrupt_mask)]
    if draws.dup_u < config.dup_p:
        dup_at_s = max(deliver_at_s, now_s + delay_s + jitter_s * draws.dup_jitter_u)
        copies.append(copy(dup_at_s, draws.dup_corrupt_u, draws.dup_corrupt_position_u, draws.dup_corrupt_mask))
    return Decision("deliver", copies=tuple(copies), reorder=draws.reorder_u < config.reorder_p)


# ---------------------------------------------------------------------------------------------------------
# counters and the queue


@dataclass(frozen=True, slots=True)
class LaneStats:
    """Counters of one direction. Units (frames or non-frame chunks) unless the name says bytes."""

    received: int = 0
    received_bytes: int = 0
    junk: int = 0  # of ``received``, how many were not MAVLink frames
    dropped_loss: int = 0
    dropped_outage: int = 0
    corrupted: int = 0  # delivered copies that were corrupted (a duplicate is corrupted on its own draw)
    duplicated: int = 0
    reordered: int = 0
    delivered: int = 0  # scheduled for delivery, duplicates included
    delivered_bytes: int = 0
    held: int = 0  # copies held back to be reordered (0, 1, or 2 with a duplicate)
    sent: int = 0  # the shell's: handed to the socket
    undeliverable: int = 0  # the shell's: came due while the other side had no peer (or was not connected)

    @property
    def dropped(self) -> int:
        return self.dropped_loss + self.dropped_outage


@dataclass(frozen=True, slots=True)
class Delivery:
    """Send ``data`` on ``lane`` at ``deliver_at_s``. ``seq`` orders deliveries due at the same time."""

    deliver_at_s: float
    seq: int
    lane: Lane
    data: bytes


@dataclass(slots=True)
class _Held:
    received_at_s: float
    copies: tuple[Copy, ...]
    release_at_s: float


@dataclass(slots=True)
class _LaneState:
    rng: random.Random
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(LaneStats.__slots__, 0))
    held: _Held | None = None


class RelayCore:
    """Seeded fault model and delivery queue for both directions. No I/O, no clock.

    Each lane has its own random stream derived from ``config.seed`` and the lane's name, so that what happens
    on one direction does not depend on the traffic on the other.
    """

    def __init__(self, config: FaultConfig) -> None:
        self.config = config
        self._lanes: dict[str, _LaneState] = {
            lane: _LaneState(rng=random.Random(f"{config.seed}:{lane}")) for lane in LANES
        }
        self._queue: list[tuple[float, int, Lane, bytes]] = []
        self._seq = 0

    # -- input ---------------------------------------------------------------------------------------------

    def push_datagram(self, lane: Lane, data: bytes, now_s: float) -> None:
        for chunk in split_datagram(data):
            self.push(lane, chunk, now_s)

    def push(self, lane: Lane, chunk: Chunk, now_s: float) -> None:
        state = self._lanes[lane]
        c = state.counts
        c["received"] += 1
        c["received_bytes"] += len(chunk.data)
        if not chunk.is_frame:
            c["junk"] += 1
        decision = decide(self.config, chunk, now_s, Draws.from_rng(state.rng))
        if decision.fate == "loss":
            c["dropped_loss"] += 1
            return
        if decision.fate == "outage":
            c["dropped_outage"] += 1
            return
        if len(decision.copies) > 1:
            c["duplicated"] += 1
        if decision.reorder and state.held is None:
            state.held = _Held(now_s, decision.copies, release_at_s=now_s + self.config.reorder_hold_ms / 1000.0)
            c["held"] = len(decision.copies)
            return
        for item in decision.copies:
            self._schedule(lane, item, now_s, item.deliver_at_s)
        if state.held is not None:
            self._release(lane, after_s=decision.copies[0].deliver_at_s, reordered=True)

    # -- output --------------------------------------------------------------------------------------------

    def pop_due(self, now_s: float) -> list[Delivery]:
        """Every delivery due at or before ``now_s``, in delivery order (releases expired reorder holds)."""
        for lane in LANES:
            held = self._lanes[lane].held
            if held is not None and held.release_at_s <= now_s:
                self._release(lane, after_s=held.release_at_s, reordered=False)
        out: list[Delivery] = []
        while self._queue and self._queue[0][0] <= now_s:
            t_s, seq, lane, data = heapq.heappop(self._queue)
            out.append(Delivery(t_s, seq, lane, data))
        return out

    def next_due_s(self) -> float | None:
        """When :meth:`pop_due` next has something to do, or None when nothing is queued or held."""
        times = [self._queue[0][0]] if self._queue else []
        times += [s.held.release_at_s for s in self._lanes.values() if s.held is not None]
        return min(times) if times else None

    def stats(self, lane: Lane) -> LaneStats:
        return LaneStats(**self._lanes[lane].counts)

    # -- internals -----------------------------------------------------------------------------------------

    def _schedule(self, lane: Lane, item: Copy, received_at_s: float, deliver_at_s: float) -> bool:
        c = self._lanes[lane].counts
        if self.config.in_outage(received_at_s, deliver_at_s):
            c["dropped_outage"] += 1
            return False
        c["delivered"] += 1
        c["delivered_bytes"] += len(item.data)
        c["corrupted"] += item.corrupted
        heapq.heappush(self._queue, (deliver_at_s, self._seq, lane, item.data))
        self._seq += 1
        return True

    def _release(self, lane: Lane, *, after_s: float, reordered: bool) -> None:
        """Schedule the held frame (and its duplicate) no earlier than ``after_s``."""
        state = self._lanes[lane]
        held = state.held
        assert held is not None
        state.held = None
        state.counts["held"] = 0
        first, *rest = held.copies
        t_s = max(first.deliver_at_s, after_s)
        if self._schedule(lane, first, held.received_at_s, t_s) and reordered:
            state.counts["reordered"] += 1
        for item in rest:
            self._schedule(lane, item, held.received_at_s, max(item.deliver_at_s, t_s))
