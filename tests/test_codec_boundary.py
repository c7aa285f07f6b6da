"""The codec maps every foreign exception at its boundary (issue 17: the old tests looped over the codec's own
tuple of exceptions, so an exception it forgot was never tried).

Here the inputs are what a hostile peer or a buggy caller produces, and the expected exceptions are ours alone:
decoding any bytes raises nothing, or only :class:`RemoteProtocolError`; encoding any values of our commands'
fields (NaN, infinities, ids and enums out of range, huge integers, odd strings) raises nothing, or only
:class:`LocalProtocolError`. Any other exception, whichever pymavlink or ``struct`` raises, fails these tests.
"""

from __future__ import annotations

import contextlib
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from companion.errors import LocalProtocolError, RemoteProtocolError
from companion.service._codec import MavlinkCodec
from companion.service._events import (
    SendCommand,
    SendCommandAck,
    SendCommandInt,
    SendHeartbeat,
    SendSetpoint,
    SendStatusText,
    SendTimesync,
)

floats = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([1e39, -1e39, 3.4e38, 0.0])
ints = st.integers(-(2**70), 2**70) | st.sampled_from([-1, 0, 255, 256, 65535, 65536, 2**31, 2**32, 2**64])
vec3 = st.tuples(floats, floats, floats)


def _valid_frames() -> list[bytes]:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    msgs = [
        mav.heartbeat_encode(1, 12, 129, 0, 4),
        mav.local_position_ned_encode(1000, 1.0, 2.0, -3.0, 4.0, 5.0, 0.0),
        mav.command_long_encode(1, 191, 34, 0, 500.0, 20.0, 0.0, 0.0, 0.0, 0.0, -100.0),
        mav.statustext_encode(6, b"hello"),
    ]
    return [bytes(m.pack(mav)) for m in msgs]


FRAMES = _valid_frames()
chunks = st.lists(
    st.binary(max_size=300)
    | st.sampled_from(FRAMES)
    | st.sampled_from(FRAMES).flatmap(lambda f: st.integers(1, len(f) - 1).map(lambda n: f[:n]))
    | st.sampled_from(FRAMES).flatmap(
        lambda f: st.binary(min_size=1, max_size=4).map(lambda junk: f[:10] + junk + f[10:])
    ),
    max_size=12,
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(chunks)
def test_decoding_any_bytes_raises_only_our_remote_error(parts: list[bytes]) -> None:
    codec = MavlinkCodec(system_id=1, component_id=191)
    parser = codec.new_parser()
    for data in parts:
        with contextlib.suppress(RemoteProtocolError):
            codec.decode(data)
        with contextlib.suppress(RemoteProtocolError):
            codec.decode_from(parser, data)


commands = st.one_of(
    st.builds(SendHeartbeat, ints),
    st.builds(SendSetpoint, ints, ints, ints, ints, vec3, vec3, vec3),
    st.builds(SendCommand, ints, ints, ints, st.tuples(*[floats] * 7)),
    st.builds(SendCommandInt, ints, ints, ints, ints, st.tuples(*[floats] * 4), ints, ints, floats),
    st.builds(SendCommandAck, ints, ints, ints, ints),
    st.builds(SendStatusText, ints, st.text(max_size=300)),
    st.builds(SendTimesync, ints, ints),
)


@settings(max_examples=400, deadline=None)
@given(commands)
def test_encoding_any_field_values_raises_only_our_local_error(cmd: object) -> None:
    codec = MavlinkCodec(system_id=1, component_id=191)
    try:
        out = codec.encode(cmd)  # type: ignore[arg-type]
    except LocalProtocolError:
        return
    assert isinstance(out, bytes) and out[:1] == b"\xfd"


def test_an_id_that_does_not_fit_is_ours_not_structs() -> None:
    codec = MavlinkCodec(system_id=1, component_id=191)
    with pytest.raises(LocalProtocolError):
        codec.encode(SendCommandAck(34, 0, 300, 1))  # target_system does not fit a uint8
    with pytest.raises(struct.error):  # (what pymavlink raises underneath, unmapped)
        struct.pack("<B", 300)
