"""MAVLink 2 message signing: keys, the shared signing state, and timestamps that never repeat.

The wire format and the signing of outgoing frames are pymavlink's (``MAVLink.signing``: ``secret_key``,
``link_id``, ``timestamp``, ``sign_outgoing``; ``MAVLink_message.sign_packet``). A signature is the first 6
bytes of SHA-256(secret key + header + payload + CRC + link id + timestamp); the timestamp counts 10 us units
since 2015-01-01 00:00 UTC. Incoming frames are checked here, with the MAVLink spec's replay rules
(https://mavlink.io/en/guide/message_signing.html):

- a stream is (link id, system id, component id); each frame's timestamp must be greater than the stream's last;
- a new stream is accepted only if its timestamp is at most one minute behind our own timestamp;
- our timestamp never goes backwards: it follows the wall clock, every frame we sign adds one, and it is raised
  to any newer timestamp that verified.

pymavlink's own ``MAVLink.check_signature`` records a stream's timestamp *before* it compares the signature, so
one forged frame with a far-future timestamp (no key needed) would make every genuine frame after it "old": a
denial of service. :func:`check_signature` here verifies first and records only what verified. One
:class:`Signing` object is shared by the packer and every peer's parser, so a frame captured from one address
and replayed from another is a replay too.

**Restarts never reuse a timestamp** (:class:`TimestampStore`): the last timestamp reserved is written to the
state directory before it is used (``reserve_ahead`` ahead of the one in use, refreshed when half of it is
spent) and a restart starts above it, however the wall clock moved.
"""

from __future__ import annotations

import hashlib
import os
import secrets
import stat
import struct
import time
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion.errors import ConfigError

__all__ = [
    "EPOCH_2015_UNIX_S",
    "Signing",
    "TimestampStore",
    "check_signature",
    "generate_key_file",
    "load_key",
    "wall_timestamp",
]

EPOCH_2015_UNIX_S = 1_420_070_400
TICKS_PER_S = 100_000  # 10 us units
NEW_STREAM_WINDOW_TICKS = 60 * TICKS_PER_S
#: Timestamps reserved on disk ahead of the one in use (1 s of ticks; at one tick per frame, 100,000 frames).
DEFAULT_RESERVE_TICKS = TICKS_PER_S


def wall_timestamp(unix_s: float | None = None) -> int:
    """The signing timestamp (10 us since 2015-01-01 UTC) of a Unix time (default: now)."""
    t = time.time() if unix_s is None else unix_s
    return max(0, int((t - EPOCH_2015_UNIX_S) * TICKS_PER_S))


def load_key(path: str, *, field: str = "security.signing_key_file") -> bytes:
    """The 32-byte secret from a file of 64 hex characters; refused unless the file is mode 0600 or stricter."""
    try:
        st = os.stat(path)
        text = Path(path).read_text(encoding="ascii")
    except OSError as exc:
        raise ConfigError(field, f"cannot read {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(field, f"{path} must hold 64 hex characters") from None
    if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ConfigError(
            field, f"{path} is mode {stat.S_IMODE(st.st_mode):04o}: must be 0600 or stricter (chmod 600 {path})"
        )
    hexkey = text.strip()
    if len(hexkey) != 64:
        raise ConfigError(field, f"{path} must hold 64 hex characters (32 bytes), got {len(hexkey)} characters")
    try:
        return bytes.fromhex(hexkey)
    except ValueError:
        raise ConfigError(field, f"{path} must hold 64 hex characters, got non-hex characters") from None


def generate_key_file(path: str) -> None:
    """Write a new random key (64 hex characters) to a new file of mode 0600; never overwrite one."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise ConfigError("FILE", f"{path} exists: refusing to overwrite a key") from None
    except OSError as exc:
        raise ConfigError("FILE", f"cannot create {path}: {exc.strerror or exc}") from None
    with os.fdopen(fd, "w") as f:
        os.fchmod(f.fileno(), 0o600)  # whatever the umask
        f.write(secrets.token_hex(32) + "\n")


class TimestampStore:
    """The last reserved signing timestamp, in a small file of the state directory (``None`` path: memory)."""

    def __init__(self, path: str | None, *, reserve_ticks: int = DEFAULT_RESERVE_TICKS) -> None:
        self.path = path
        self.reserve_ticks = reserve_ticks
        self.reserved = self._read()

    def _read(self) -> int:
        if not self.path:
            return 0
        try:
            return int(Path(self.path).read_text().strip() or 0)
        except FileNotFoundError:
            return 0
        except (OSError, ValueError) as exc:
            raise ConfigError("security.timestamp_file", f"cannot read {self.path}: {exc}") from None

    def start(self, wall_ticks: int) -> int:
        """The first timestamp to use after a (re)start: above anything reserved before, and reserve ahead."""
        first = max(wall_ticks, self.reserved + 1)
        self.reserve(first)
        return first

    def reserve(self, in_use: int) -> None:
        """Write ``in_use + reserve_ticks`` ahead of use (atomically: a temp file renamed over the old one)."""
        self.reserved = in_use + self.reserve_ticks
        if not self.path:
            return
        tmp = f"{self.path}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(fd, "w") as f:
                f.write(f"{self.reserved}\n")
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except OSError as exc:
            raise ConfigError("security.timestamp_file", f"cannot write {self.path}: {exc.strerror or exc}") from None

    def maybe_reserve(self, in_use: int) -> bool:
        """Reserve again once half of the reservation is spent; True if it wrote."""
        if in_use + self.reserve_ticks // 2 >= self.reserved:
            self.reserve(in_use)
            return True
        return False


def check_signature(mav: Any, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """Verify a signed frame (signature first, then the replay rules); record its timestamp only if it passes.

    Installed as ``check_signature`` on every parser that :meth:`Signing.attach` sets up (pymavlink's decoder
    calls it for each frame with the signed flag)."""
    signing = mav.signing
    h = hashlib.sha256()
    h.update(signing.secret_key)
    h.update(msgbuf[:-6])
    if h.digest()[:6] != bytes(msgbuf[-6:]):
        return False
    link_id = msgbuf[-13]
    tlow, thigh = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
    timestamp = tlow + (thigh << 32)
    key = (link_id, src_system, src_component)
    last = signing.stream_timestamps.get(key)
    if last is not None:
        if timestamp <= last:
            return False  # a replay, or a stale frame
    elif timestamp + NEW_STREAM_WINDOW_TICKS < signing.timestamp:
        return False  # a new stream more than a minute in our past
    signing.stream_timestamps[key] = timestamp
    signing.timestamp = max(signing.timestamp, timestamp)
    return True


@dataclass(slots=True)
class SigningCounters:
    good: int = 0
    bad: int = 0
    unsigned: int = 0


class Signing:
    """The signing state shared by our packer and every parser: one secret, one timestamp, one stream table."""

    def __init__(
        self, key: bytes, *, link_id: int = 0, store: TimestampStore | None = None, wall_ticks: int | None = None
    ) -> None:
        from pymavlink.dialects.v20 import common as mavlink

        if len(key) != 32:
            raise ConfigError("security.signing_key_file", f"the key must be 32 bytes, got {len(key)}")
        self.store = store or TimestampStore(None)
        self.state = mavlink.MAVLinkSigning()
        self.state.secret_key = key
        self.state.link_id = link_id
        self.state.sign_outgoing = True
        self.state.allow_unsigned_callback = lambda mav, msg_id: True  # classified by msg._signed, see _peers
        self.state.timestamp = self.store.start(wall_timestamp() if wall_ticks is None else wall_ticks)

    @classmethod
    def from_files(cls, key_file: str, timestamp_file: str | None, *, link_id: int = 0) -> Signing:
        return cls(load_key(key_file), link_id=link_id, store=TimestampStore(timestamp_file or None))

    def attach(self, mav: Any) -> None:
        """Share this state with a pymavlink ``MAVLink`` object: what it packs is signed, what it parses checked."""
        mav.signing = self.state
        mav.check_signature = types.MethodType(check_signature, mav)

    @property
    def timestamp(self) -> int:
        return int(self.state.timestamp)

    def tick(self, unix_s: float | None = None) -> None:
        """Follow the wall clock (never backwards) and keep the on-disk reservation ahead (call about 1 Hz)."""
        self.state.timestamp = max(self.state.timestamp, wall_timestamp(unix_s))
        self.store.maybe_reserve(self.state.timestamp)

    def counters(self) -> SigningCounters:
        s = self.state
        # pymavlink counts a frame that failed its check in badsig_count and (accepted by our callback, to be
        # classified by msg._signed) in unsigned_count as well
        return SigningCounters(
            good=int(s.goodsig_count), bad=int(s.badsig_count), unsigned=int(s.unsigned_count) - int(s.badsig_count)
        )
