"""The fuzz frames (pure, seeded): hostile MAVLink made from pymavlink's own message definitions.

Why a seeded generator and not atheris or hypothesis: the targets are two *running processes* reached over
loopback UDP (the service flying a transfer, the simulator serving it), and the brief is a million frames each.
atheris mutates bytes coverage-guided *in-process* (it needs libFuzzer/clang, and its coverage cannot see into
another process); hypothesis draws structured values well but costs about a millisecond an example and its
shrinking has nothing to shrink across a socket. A ``random.Random(seed)`` walking pymavlink's dialect tables
(every message's field types, array lengths, enums and CRC extra byte, ``pymavlink.dialects.v20.common``)
makes a valid-CRC frame in about 15 us, reaches every message id the parsers know, and is reproducible from
``--seed``. hypothesis is used where it fits: the pure core is checked with it in the test suite.

Each item is one of these kinds (:data:`KINDS`); a datagram carries several items back to back:

- ``random``: random bytes, 1-280 of them, half starting with a MAVLink magic byte (0xFD or 0xFE);
- ``truncated``: a valid frame cut short;
- ``oversized``: a MAVLink 2 frame whose length byte claims more than the message holds with all its extension
  fields (up to 255; CRC made over the claimed length, so only the length check can refuse it), or 1-4 KiB of
  junk in one piece;
- ``bad_crc``: a valid frame with one byte flipped;
- ``valid``: a frame of a random message id with random field values (:func:`hostile_value`: NaN, +-inf,
  float32 extremes, denormals, integer extremes, out-of-range enums, random text), MAVLink 2 or 1;
- ``command``: the commands the companion answers (DO_ORBIT, DO_PAUSE_CONTINUE, DO_SET_MODE, FOLLOW_TARGET)
  from systems it does not accept commands from, plausible and hostile values alike;
- ``gcs_hostile``: DO_ORBIT from the allowed ground station (255) with a radius no planner can fly (+-inf,
  +-3.4e38, +-1e12 m): must be refused;
- ``spoof``: the autopilot's state (HEARTBEAT in LOITER, LOCAL_POSITION_NED, HOME_POSITION, COMMAND_ACK,
  EXTENDED_SYS_STATE) claiming the autopilot's system and component, from another address;
- ``sim_command``: to the simulator's system, from systems it never heard of: COMMAND_LONG/COMMAND_INT of ids
  it does not implement with hostile parameters (must be answered UNSUPPORTED), or of ids it does implement
  addressed to another system;
- ``pinned``: from the autopilot's own address (through the relay): the autopilot's state with values no
  autopilot sends (a non-finite position or velocity, a home beyond the poles, a landed state out of range,
  an ACK of a command never sent, a TIMESYNC answering nothing, a non-finite parameter), and other messages
  with random values.

What is never generated: the lockstep coupling of simulated flights (HIL_SENSOR ticks, HIL_ACTUATOR_CONTROLS
acks; :mod:`sitl_bridge._lockstep`) at the simulator or from its address, which is the simulation's own
channel, not radio traffic (the service gets them from other ports: it must not take them as ticks), and valid
commands from the allowed ground station (without signing anyone claiming 255 is obeyed: ``docs/security.md``). For the simulator, frames
addressed to its own system carry only non-finite floats (the simulator, as PX4, obeys a valid command or
setpoint from anyone; it must refuse these), SET_MODE and SET_POSITION_TARGET_GLOBAL_INT (obeyed from anyone when
their integers are in range) go to other systems, and an addressed command has an id the simulator does not
implement; the commands it implements get hostile values in a pure test of its core instead
(``tests/test_fuzz.py``).
"""

from __future__ import annotations

import random
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["KINDS", "FrameMaker", "Item", "hostile_float", "hostile_value"]

KINDS = (
    "random",
    "truncated",
    "oversized",
    "bad_crc",
    "valid",
    "command",
    "gcs_hostile",
    "spoof",
    "pinned",
    "sim_command",
)
#: Lockstep coupling (simulated flights only): never fuzzed.
EXCLUDED_IDS = frozenset({mavlink.MAVLINK_MSG_ID_HIL_SENSOR, mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS})
GCS_SYSTEM_ID = 255
AUTOPILOT_SYSTEM_ID = 1
AUTOPILOT_COMPONENT_ID = 1
COMPANION_COMPONENT_ID = 191
F32_MAX = 3.4028234663852886e38
NON_FINITE = (float("nan"), float("inf"), float("-inf"))
_FLOATS = (*NON_FINITE, 0.0, -0.0, F32_MAX, -F32_MAX, 1e-45, -1e-45, 1e12, -1e12, 1.0, -1.0)
_INT_RANGES = {
    "int8_t": (-(1 << 7), (1 << 7) - 1),
    "uint8_t": (0, (1 << 8) - 1),
    "int16_t": (-(1 << 15), (1 << 15) - 1),
    "uint16_t": (0, (1 << 16) - 1),
    "int32_t": (-(1 << 31), (1 << 31) - 1),
    "uint32_t": (0, (1 << 32) - 1),
    "int64_t": (-(1 << 63), (1 << 63) - 1),
    "uint64_t": (0, (1 << 64) - 1),
}
_ENUM_VALUES = {name: tuple(entries) for name, entries in mavlink.enums.items() if entries}
_MAX_ENUM = {name: max(entries) for name, entries in _ENUM_VALUES.items()}
MESSAGE_IDS = tuple(sorted(mavlink.mavlink_map))
#: what goes to the simulator or comes from its address (the lockstep coupling left out)
NO_LOCKSTEP_IDS = tuple(i for i in MESSAGE_IDS if i not in EXCLUDED_IDS)
#: Commands the companion answers (``companion/service/_requests.py``) or the simulator acts on.
SERVICE_COMMANDS = (34, 193, 176)
#: Messages the simulator (as PX4) obeys from anyone when their integers are in range (a mode, a global
#: position): addressed to it only by ``sim_command`` with an unknown command id.
SIM_OBEYED_IDS = frozenset({mavlink.MAVLINK_MSG_ID_SET_MODE, mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT})


def hostile_value(rng: random.Random, ftype: str, enum: str | None, *, finite_floats: bool = True) -> object:
    """One field value of MAVLink type ``ftype``: a mix of the edge cases and random values.

    Floats: NaN, +-inf, float32 extremes, denormals, +-1e12, or uniform in +-1e4 (with ``finite_floats=False``
    only NaN and +-inf). Integers: 0, the type's extremes, a random value, and for an enum field a valid entry
    or the largest entry + 1 (out of range).
    """
    if ftype in ("float", "double"):
        if not finite_floats:
            return rng.choice(NON_FINITE)
        return hostile_float(rng)
    if ftype == "char":
        return bytes(rng.randrange(256) for _ in range(rng.randrange(4)))
    lo, hi = _INT_RANGES[ftype]
    r = rng.random()
    if enum is not None and enum in _ENUM_VALUES and r < 0.4:
        if r < 0.25:
            return min(hi, max(lo, rng.choice(_ENUM_VALUES[enum])))
        return min(hi, _MAX_ENUM.get(enum, 0) + 1)
    if r < 0.55:
        return rng.choice((lo, hi, 0, 1, hi - 1))
    return rng.randint(lo, hi)


_PRINTABLE = bytes(32 + i % 95 for i in range(256))
_FIELDS: dict[int, tuple[tuple[str, str, int, str | None], ...]] = {}


def _fields(cls: type[mavlink.MAVLink_message]) -> tuple[tuple[str, str, int, str | None], ...]:
    """(name, MAVLink type, array length or 0, enum name) of each constructor argument of ``cls``, in order.
    (pymavlink's ``array_lengths`` is in wire order, ``fieldnames`` and ``fieldtypes`` in declaration order.)"""
    spec = _FIELDS.get(cls.id)
    if spec is None:
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        spec = _FIELDS[cls.id] = tuple(
            (name, ftype, lengths[name], cls.fieldenums_by_name.get(name))
            for name, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True)
        )
    return spec


def hostile_float(rng: random.Random) -> float:
    """A float :func:`hostile_value` (edge cases half the time, else uniform in +-1e4)."""
    return rng.choice(_FLOATS) if rng.random() < 0.5 else rng.uniform(-1e4, 1e4)


@dataclass(frozen=True, slots=True)
class Item:
    """One fuzz item: ``data`` (a frame, part of one or junk) of kind ``kind``."""

    kind: str
    data: bytes


class FrameMaker:
    """Makes :class:`Item` s from ``seed``. ``sim_system_id``: the simulator's system (addressed frames carry
    only non-finite floats when ``for_sim``)."""

    def __init__(
        self,
        seed: int,
        *,
        for_sim: bool = False,
        sim_system_id: int = AUTOPILOT_SYSTEM_ID,
        sim_commands: frozenset[int] = frozenset(),
    ) -> None:
        self.rng = random.Random(seed)
        self.for_sim = for_sim
        self.sim_system_id = sim_system_id
        self.sim_commands = sim_commands
        self._mav = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
        self._seq = 0

    # ------------------------------------------------------------------ frames
    def pack(self, msg: mavlink.MAVLink_message, sysid: int, compid: int, *, v1: bool = False) -> bytes:
        mav = self._mav
        mav.srcSystem, mav.srcComponent = sysid, compid
        mav.seq = self._seq
        self._seq = (self._seq + 1) % 256
        return bytes(msg.pack(mav, force_mavlink1=v1))

    def random_message(
        self, msgid: int | None = None, *, overrides: dict[str, object] | None = None, finite: bool | None = None
    ) -> mavlink.MAVLink_message:
        """A message of ``msgid`` (random if None) with :func:`hostile_value` fields (``overrides`` win)."""
        rng = self.rng
        ids = NO_LOCKSTEP_IDS if self.for_sim else MESSAGE_IDS
        cls = mavlink.mavlink_map[msgid if msgid is not None else rng.choice(ids)]
        addressed = False
        args: list[object] = []
        target = None
        if "target_system" in cls.fieldnames:
            if self.for_sim and rng.random() < 0.5:
                target, addressed = rng.choice((0, self.sim_system_id)), True
            else:
                target = rng.randint(2, 254) if self.for_sim else rng.randrange(256)
        if addressed and cls.id in SIM_OBEYED_IDS:  # obeyed from anyone when in range: to another system
            target, addressed = rng.randint(2, 254), False
        finite_floats = not addressed if finite is None else finite
        for name, ftype, n, enum in _fields(cls):
            if overrides and name in overrides:
                args.append(overrides[name])
                continue
            if name == "target_system":
                args.append(target)
                continue
            if addressed and name == "command":  # a command the simulator does not know
                args.append(self._unknown_command())
                continue
            if ftype == "char":
                args.append(rng.randbytes(rng.randrange((n or 1) + 1)).translate(_PRINTABLE))
            elif n and ftype == "uint8_t":  # (byte arrays: file transfer, RTCM, tunnels; up to 253 bytes)
                args.append(list(rng.randbytes(n)))
            elif n and ftype == "int8_t":
                args.append([b - 128 for b in rng.randbytes(n)])
            elif n:
                args.append([hostile_value(rng, ftype, enum, finite_floats=finite_floats) for _ in range(n)])
            else:
                args.append(hostile_value(rng, ftype, enum, finite_floats=finite_floats))
        return cls(*args)

    def _frame(self, msg: mavlink.MAVLink_message | None = None) -> bytes:
        rng = self.rng
        sysid = rng.choice((rng.randint(2, 254), 0, 254))
        msg = msg if msg is not None else self.random_message()
        v1 = msg.id < 256 and rng.random() < 0.2
        try:
            return self.pack(msg, sysid, rng.randrange(256), v1=v1)
        except (struct.error, OverflowError, ValueError):  # (a MAVLink 1 frame of a v2-only field width)
            return self.pack(msg, sysid, rng.randrange(256))

    # ------------------------------------------------------------------ kinds
    def random_bytes(self) -> bytes:
        rng = self.rng
        data = rng.randbytes(rng.randint(1, 280))
        if rng.random() < 0.5:
            data = bytes((rng.choice((0xFD, 0xFE)),)) + data[1:]
        return data

    def truncated(self) -> bytes:
        f = self._frame()
        return f[: self.rng.randint(1, len(f) - 1)]

    def oversized(self) -> bytes:
        rng = self.rng
        if rng.random() < 0.05:
            return rng.randbytes(rng.randint(1024, 4096))
        f = self._frame()
        if f[0] != 0xFD:
            f = self.pack(self.random_message(), 2, 1)
        msgid = f[7] | f[8] << 8 | f[9] << 16
        full = mavlink.mavlink_map[msgid].unpacker.size  # the payload with every extension field
        claimed = rng.randint(min(255, full + 1), 255)
        payload = f[10 : 10 + f[1]] + rng.randbytes(claimed - f[1])
        header = bytes((0xFD, claimed, 0, 0, f[4], f[5], f[6], f[7], f[8], f[9]))
        crc = mavlink.x25crc(header[1:] + payload)
        crc.accumulate(struct.pack("B", mavlink.mavlink_map[msgid].crc_extra))
        return header + payload + struct.pack("<H", crc.crc)

    def bad_crc(self) -> bytes:
        f = bytearray(self._frame())
        i = self.rng.randrange(1, len(f))
        f[i] ^= 1 << self.rng.randrange(8)
        return bytes(f)

    def command(self) -> bytes:
        """A command the companion answers, from a system it must not obey (never 255)."""
        rng = self.rng
        sysid = rng.choice((rng.randint(2, 254), 0, AUTOPILOT_SYSTEM_ID))
        if rng.random() < 0.2:
            msg = self.random_message(mavlink.MAVLINK_MSG_ID_FOLLOW_TARGET)
        else:
            plausible = rng.random() < 0.5
            params = (
                [rng.uniform(-800, 800), rng.uniform(0, 30), 0.0, 0.0, 47.4, 8.56, rng.uniform(-100, -10)]
                if plausible
                else [hostile_float(rng) for _ in range(7)]
            )
            cmd = rng.choice(SERVICE_COMMANDS)
            target = rng.choice((0, 1, AUTOPILOT_SYSTEM_ID))
            comp = rng.choice((0, COMPANION_COMPONENT_ID))
            if rng.random() < 0.5:
                msg = mavlink.MAVLink_command_long_message(target, comp, cmd, 0, *params)
            else:
                x, y = (int(params[4] * 1e7), int(params[5] * 1e7)) if plausible else (rng.getrandbits(31), -1)
                msg = mavlink.MAVLink_command_int_message(
                    target, comp, rng.choice((0, 1, 5, 6)), cmd, 0, 0, *params[:4], x, y, params[6]
                )
        return self.pack(msg, sysid, rng.randrange(256))

    def gcs_hostile(self) -> bytes:
        """DO_ORBIT from the allowed ground station with a radius nothing can fly: must be refused."""
        rng = self.rng
        radius = rng.choice((float("inf"), float("-inf"), F32_MAX, -F32_MAX, 1e12, -1e12))
        rest = [hostile_float(rng) for _ in range(6)]
        msg = mavlink.MAVLink_command_long_message(1, COMPANION_COMPONENT_ID, 34, 0, radius, *rest)
        return self.pack(msg, GCS_SYSTEM_ID, 190)

    def spoof(self) -> bytes:
        """The autopilot's state, claiming its system and component (sent from another address)."""
        rng = self.rng
        choice = rng.randrange(5)
        if choice == 0:  # HEARTBEAT: PX4 AUTO.LOITER, armed
            msg = mavlink.MAVLink_heartbeat_message(2, 12, 157, (4 << 16) | (3 << 24), 4, 3)
        elif choice == 1:
            msg = mavlink.MAVLink_local_position_ned_message(
                rng.getrandbits(32), *(rng.uniform(-2000, 2000) for _ in range(3)), 0.0, 0.0, 0.0
            )
        elif choice == 2:
            msg = mavlink.MAVLink_home_position_message(
                rng.randint(-900000000, 900000000),
                rng.randint(-1800000000, 1800000000),
                0,
                0,
                0,
                0,
                [1, 0, 0, 0],
                0,
                0,
                0,
            )
        elif choice == 3:
            msg = mavlink.MAVLink_command_ack_message(176, rng.choice((0, 4)), 0, 0, 1, COMPANION_COMPONENT_ID)
        else:
            msg = mavlink.MAVLink_extended_sys_state_message(0, 1)  # on the ground
        return self.pack(msg, AUTOPILOT_SYSTEM_ID, AUTOPILOT_COMPONENT_ID)

    def pinned(self) -> bytes:
        """From the autopilot's own address: its state with values no autopilot sends, or other messages."""
        rng = self.rng
        choice = rng.randrange(8)
        bad = rng.choice(NON_FINITE)
        if choice <= 1:
            vals = [rng.uniform(-500, 500) for _ in range(6)]
            for i in rng.sample(range(6), rng.randint(1, 6)):
                vals[i] = rng.choice(NON_FINITE)
            msg = mavlink.MAVLink_local_position_ned_message(rng.getrandbits(32), *vals)
        elif choice == 2:
            lat = rng.choice((rng.randint(900000001, (1 << 31) - 1), -(1 << 31)))
            msg = mavlink.MAVLink_home_position_message(
                lat, rng.randint(-(1 << 31), (1 << 31) - 1), rng.randint(-(1 << 31), (1 << 31) - 1), bad, bad, bad,
                [bad] * 4, bad, bad, bad,
            )  # fmt: skip
        elif choice == 3:
            msg = mavlink.MAVLink_extended_sys_state_message(rng.randrange(256), rng.randint(5, 255))
        elif choice == 4:
            cmd = rng.choice((rng.randint(1000, 65535), 0))
            msg = mavlink.MAVLink_command_ack_message(cmd, rng.randrange(256), 0, 0, rng.randrange(256), 0)
        elif choice == 5:
            msg = mavlink.MAVLink_timesync_message(rng.getrandbits(63) | 1, rng.getrandbits(63))
        elif choice == 6:
            name = rng.choice((b"MPC_XY_VEL_MAX", b"MPC_ACC_HOR", b"COM_OF_LOSS_T", b"FW_AIRSPD_TRIM", b"ZZZ"))
            msg = mavlink.MAVLink_param_value_message(name, bad, 9, 1000, rng.randrange(1000))
        else:
            return self.pack(self._pinned_other(), AUTOPILOT_SYSTEM_ID, AUTOPILOT_COMPONENT_ID)
        return self.pack(msg, AUTOPILOT_SYSTEM_ID, AUTOPILOT_COMPONENT_ID)

    def _pinned_other(self) -> mavlink.MAVLink_message:
        """A random message of an id the companion does not read as the autopilot's state."""
        state_ids = {0, 32, 242, 245, 77, 111, 22}
        while True:
            msgid = self.rng.choice(NO_LOCKSTEP_IDS)
            if msgid not in state_ids:
                return self.random_message(msgid)

    def valid(self) -> bytes:
        return self._frame()

    def _unknown_command(self) -> int:
        while True:
            cmd = self.rng.choice((self.rng.randrange(1 << 16), self.rng.randrange(600)))
            if cmd not in self.sim_commands:
                return cmd

    def sim_command(self) -> bytes:
        """A command to the simulator's system from a system it has never heard of: an id it does not know,
        hostile parameters (answered UNSUPPORTED); or a command it knows, addressed to another system."""
        rng = self.rng
        params = [hostile_float(rng) for _ in range(7)]
        if rng.random() < 0.7 or not self.sim_commands:
            target, cmd = rng.choice((0, self.sim_system_id)), self._unknown_command()
        else:
            target, cmd = rng.randint(2, 254), rng.choice(sorted(self.sim_commands))
        if rng.random() < 0.5:
            msg = mavlink.MAVLink_command_long_message(target, rng.choice((0, 1)), cmd, rng.randrange(256), *params)
        else:
            msg = mavlink.MAVLink_command_int_message(
                target, rng.choice((0, 1)), rng.randrange(256), cmd, 0, 0, *params[:4],
                rng.randint(-(1 << 31), (1 << 31) - 1), rng.randint(-(1 << 31), (1 << 31) - 1), params[6],
            )  # fmt: skip
        return self.pack(msg, rng.randint(2, 254), rng.randrange(256))

    def item(self, kind: str) -> Item:
        return Item(kind, self._makers[kind](self))

    _makers: ClassVar[dict[str, Callable[[FrameMaker], bytes]]] = {
        "random": random_bytes,
        "truncated": truncated,
        "oversized": oversized,
        "bad_crc": bad_crc,
        "valid": valid,
        "command": command,
        "gcs_hostile": gcs_hostile,
        "spoof": spoof,
        "pinned": pinned,
        "sim_command": sim_command,
    }
