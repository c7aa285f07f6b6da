"""Who is on the link (pure): a parser per peer, the pinned autopilot, and what is accepted from whom.

The link is hostile (issue 11): any socket that can reach our port can send anything at any rate. Three rules:

1. **A parser per peer.** Every remote address has its own MAVLink parser state (:class:`Peer.parser`), so the
   bytes of one sender (a truncated header, junk) can never corrupt or delay another's frames.
2. **A pinned autopilot.** The vehicle is the autopilot whose HEARTBEAT is heard first (or the configured
   system id) *at the address it was first heard from*: :class:`Pin` (address, system id, component id).
   Vehicle state -- HEARTBEAT, LOCAL_POSITION_NED, EXTENDED_SYS_STATE, HOME_POSITION, COMMAND_ACK, TIMESYNC --
   is accepted only from exactly that system, component and address (:meth:`LinkGuard.check`); with
   ``require_signed`` only when signed too. The pinned peer is never evicted and is never rate limited.
   Setpoints and mode commands go only to it (the shell routes them).
3. **Everyone else** lives in a bounded table (:class:`PeerTable`, ``max_peers``); a new address takes the
   place of the least recently heard *unauthenticated, idle* peer, or is refused (counted) if there is none.
   A peer is authenticated once it sent a validly signed frame (signing on) or a well-formed HEARTBEAT
   (signing off). Each unpinned peer has an input budget (datagrams/s; 50/s, or 500/s once authenticated):
   beyond it its datagrams are dropped unparsed and counted, so a flood costs a dictionary look-up, not a parse.

Commands to the companion (DO_ORBIT, FOLLOW_TARGET, stop, mode changes) are accepted only signed when a key is
set (:mod:`companion.service._signing` checks the signature and the replay rules); the guard drops and counts
unsigned ones. Times are the service clock, seconds.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any

from companion.service._events import (
    CommandAckIn,
    CommandRequest,
    ExtendedSysState,
    FollowTarget,
    Heartbeat,
    HomePosition,
    InEvent,
    LocalPosition,
    ParamValue,
    TimesyncIn,
)
from companion.service._ratelimit import TokenBucket

__all__ = ["DEFAULT_MAX_PEERS", "Counters", "LinkGuard", "Meta", "Peer", "PeerTable", "Pin", "is_autopilot_heartbeat"]

Addr = Hashable
DEFAULT_MAX_PEERS = 16
#: A peer not heard from this long (service s) may be evicted if it is not authenticated.
DEFAULT_IDLE_S = 2.0
#: Input budget of an unpinned peer: datagrams per second and burst (a GCS sends a HEARTBEAT a second, a
#: FOLLOW_TARGET at up to 10-20 Hz and a command now and then; a parse costs about 0.1 ms).
DEFAULT_INPUT_RATE_PER_S = 50.0
DEFAULT_INPUT_BURST = 100.0
#: ... and of an authenticated one (a ground station streaming FOLLOW_TARGET fast, a simulation at speed-up).
AUTH_INPUT_RATE_PER_S = 500.0
AUTH_INPUT_BURST = 1000.0
_NOT_AUTOPILOT_TYPES = frozenset({6, 18, 26, 27, 30})  # GCS, onboard controller, gimbal, ADS-B, camera
MAV_AUTOPILOT_INVALID = 8
VEHICLE_STATE = (Heartbeat, LocalPosition, ExtendedSysState, HomePosition, CommandAckIn, TimesyncIn, ParamValue)
COMMANDS = (CommandRequest, FollowTarget)


@dataclass(frozen=True, slots=True)
class Meta:
    """What the frame's header said: its source system and component, and whether its signature verified."""

    system_id: int
    component_id: int
    signed: bool = False


@dataclass(frozen=True, slots=True)
class Pin:
    address: Addr
    system_id: int
    component_id: int


@dataclass(slots=True)
class Peer:
    address: Addr
    parser: Any
    last_heard_s: float
    budget: TokenBucket
    authenticated: bool = False
    datagrams: int = 0


@dataclass(slots=True)
class Counters:
    """What was refused, for the status line and the log (all since start)."""

    peers_refused: int = 0  # datagrams from a new address while the table was full
    peers_evicted: int = 0
    input_dropped: int = 0  # datagrams over a peer's input budget, dropped unparsed
    spoofed_state: int = 0  # vehicle state from anyone but the pinned autopilot
    unpinned_state: int = 0  # vehicle state before an autopilot was pinned
    unsigned_dropped: int = 0  # commands (or, with require_signed, vehicle state) without a valid signature
    junk_datagrams: int = 0  # UDP datagrams that held no complete frame
    extra: dict[str, int] = field(default_factory=dict)

    def total(self) -> int:
        return (
            self.peers_refused
            + self.input_dropped
            + self.spoofed_state
            + self.unsigned_dropped
            + self.junk_datagrams
            + sum(self.extra.values())
        )


def is_autopilot_heartbeat(hb: Heartbeat) -> bool:
    return hb.mav_type not in _NOT_AUTOPILOT_TYPES and hb.autopilot != MAV_AUTOPILOT_INVALID


class PeerTable:
    """The pinned autopilot plus at most ``max_peers`` other peers, each with its own parser."""

    def __init__(
        self,
        make_parser: Callable[[], Any],
        *,
        max_peers: int = DEFAULT_MAX_PEERS,
        idle_s: float = DEFAULT_IDLE_S,
        input_rate_per_s: float = DEFAULT_INPUT_RATE_PER_S,
        input_burst: float = DEFAULT_INPUT_BURST,
        counters: Counters | None = None,
        on_forget: Callable[[Addr], None] | None = None,
    ) -> None:
        self._make_parser = make_parser
        self.max_peers = max_peers
        self.idle_s = idle_s
        self.input_rate_per_s = input_rate_per_s
        self.input_burst = input_burst
        self.counters = counters or Counters()
        self.on_forget = on_forget
        self.peers: dict[Addr, Peer] = {}
        self.pinned: Addr | None = None

    def admit(self, address: Addr, now_s: float) -> Peer | None:
        """The peer for a datagram from ``address``, or None if it is to be dropped (table full, over budget)."""
        peer = self.peers.get(address)
        if peer is None:
            if len(self.peers) - (self.pinned is not None) >= self.max_peers and not self._evict_one(now_s):
                self.counters.peers_refused += 1
                return None
            peer = self.peers[address] = Peer(
                address, self._make_parser(), now_s, TokenBucket(self.input_rate_per_s, self.input_burst)
            )
        peer.last_heard_s = now_s
        if address != self.pinned and not peer.budget.take(now_s):
            self.counters.input_dropped += 1
            return None
        peer.datagrams += 1
        return peer

    def _evict_one(self, now_s: float) -> bool:
        idle = [
            p
            for a, p in self.peers.items()
            if a != self.pinned and not p.authenticated and now_s - p.last_heard_s >= self.idle_s
        ]
        if not idle:
            return False
        victim = min(idle, key=lambda p: p.last_heard_s)
        del self.peers[victim.address]
        self.counters.peers_evicted += 1
        if self.on_forget is not None:
            self.on_forget(victim.address)
        return True

    def pin(self, address: Addr) -> None:
        self.pinned = address

    def authenticate(self, peer: Peer) -> bool:
        """Mark ``peer`` authenticated (never evicted; a larger input budget). True if it was not yet."""
        if peer.authenticated:
            return False
        peer.authenticated = True
        peer.budget = TokenBucket(AUTH_INPUT_RATE_PER_S, AUTH_INPUT_BURST)
        return True

    def broadcast_addresses(self) -> list[Addr]:
        """Where HEARTBEAT and STATUSTEXT go: the autopilot and the authenticated peers."""
        return [a for a, p in self.peers.items() if a == self.pinned or p.authenticated]


class LinkGuard:
    """Decides, per decoded event, whether the core may see it (pure; counts what it refuses)."""

    def __init__(
        self,
        *,
        system_id: int = 0,
        signing: bool = False,
        require_signed: bool = False,
        counters: Counters | None = None,
    ) -> None:
        self.system_id = system_id
        self.signing = signing
        self.require_signed = require_signed
        self.counters = counters or Counters()
        self.pin: Pin | None = None

    def check(self, event: InEvent, meta: Meta, address: Addr) -> str | None:
        """None to accept ``event`` (from ``address``), else why it is dropped. May pin the autopilot."""
        if isinstance(event, COMMANDS):
            if self.signing and not meta.signed:
                self.counters.unsigned_dropped += 1
                return "unsigned command"
            return None
        if not isinstance(event, VEHICLE_STATE):
            return None
        pin = self.pin
        if pin is None:
            if isinstance(event, Heartbeat) and is_autopilot_heartbeat(event) and self.system_id in (0, meta.system_id):
                if self.require_signed and not meta.signed:
                    self.counters.unsigned_dropped += 1
                    return "unsigned autopilot heartbeat"
                self.pin = Pin(address, meta.system_id, meta.component_id)
                return None
            if isinstance(event, Heartbeat):
                return None  # a GCS or another companion: the core ignores it
            self.counters.unpinned_state += 1
            return "vehicle state before an autopilot was pinned"
        if meta.system_id != pin.system_id:
            return None if isinstance(event, Heartbeat) else "another system's state"
        if address != pin.address or meta.component_id != pin.component_id:
            if isinstance(event, Heartbeat) and not is_autopilot_heartbeat(event):
                return None  # another component of the vehicle's system (a camera, a GCS on the same id)
            self.counters.spoofed_state += 1
            return f"vehicle state claiming system {meta.system_id} from another address or component"
        if self.require_signed and not meta.signed:
            self.counters.unsigned_dropped += 1
            return "unsigned vehicle state"
        return None
