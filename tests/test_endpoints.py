"""One endpoint parser for every spelling a drone engineer types (issue 16): pymavlink/MAVProxy's and MAVSDK's."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.endpoints import FORMS, Endpoint, parse_endpoint
from companion.errors import ConfigError


@pytest.mark.parametrize(
    ("typed", "expected"),
    [
        # pymavlink / MAVProxy
        ("udpin:0.0.0.0:14540", Endpoint("udpin", "0.0.0.0", 14540)),
        ("udpin:127.0.0.1:0", Endpoint("udpin", "127.0.0.1", 0)),
        ("udp:127.0.0.1:14550", Endpoint("udpin", "127.0.0.1", 14550)),
        ("udpout:127.0.0.1:14540", Endpoint("udpout", "127.0.0.1", 14540)),
        ("tcp:127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760)),
        ("tcpin:0.0.0.0:5760", Endpoint("tcpin", "0.0.0.0", 5760)),
        ("/dev/ttyAMA0,921600", Endpoint("serial", device="/dev/ttyAMA0", baud=921600)),
        ("/dev/ttyAMA0:921600", Endpoint("serial", device="/dev/ttyAMA0", baud=921600)),
        (
            "/dev/serial/by-id/usb-ArduPilot_fmuv3-if00:115200",
            Endpoint("serial", device="/dev/serial/by-id/usb-ArduPilot_fmuv3-if00", baud=115200),
        ),
        # MAVSDK
        ("udpin://0.0.0.0:14540", Endpoint("udpin", "0.0.0.0", 14540)),
        ("udp://:14540", Endpoint("udpin", "0.0.0.0", 14540)),
        ("udp://127.0.0.1:14540", Endpoint("udpin", "127.0.0.1", 14540)),
        ("udpout://127.0.0.1:14580", Endpoint("udpout", "127.0.0.1", 14580)),
        ("tcp://127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760)),
        ("tcpout://127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760)),
        ("tcpin://0.0.0.0:5760", Endpoint("tcpin", "0.0.0.0", 5760)),
        ("serial:///dev/ttyUSB0:57600", Endpoint("serial", device="/dev/ttyUSB0", baud=57600)),
        ("udpin://[::1]:14540", Endpoint("udpin", "::1", 14540)),
        ("memory:", Endpoint("memory")),
    ],
)
def test_every_spelling(typed: str, expected: Endpoint) -> None:
    assert parse_endpoint(typed) == expected


@pytest.mark.parametrize(
    ("typed", "says"),
    [
        ("udpin://0.0.0.0", "HOST:PORT missing"),
        ("udpout://:14540", "needs the HOST"),
        ("udpout:127.0.0.1:0", "port 0"),
        ("udpin:127.0.0.1:70000", "[0, 65535]"),
        ("udpin:127.0.0.1:abc", "not a number"),
        ("http://127.0.0.1:80", "expected one of"),
        ("/dev/ttyAMA0", "/dev/NAME:BAUD"),
        ("/dev/ttyAMA0:123", "not a standard rate"),
        ("", "empty"),
        ("14540", "expected one of"),
    ],
)
def test_bad_endpoints_name_the_field_and_the_forms(typed: str, says: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_endpoint(typed, field="link.endpoint")
    assert err.value.field == "link.endpoint"
    assert says in str(err.value)


def test_errors_list_both_families_of_spelling() -> None:
    assert "udpin:HOST:PORT" in FORMS and "udpin://HOST:PORT" in FORMS and "/dev/X,BAUD" in FORMS
    assert "serial:///dev/X:BAUD" in FORMS


def test_a_consumer_refuses_kinds_it_cannot_open_by_name() -> None:
    with pytest.raises(ConfigError, match=r"tcpin endpoints are not supported here \(supported: udpin, udpout\)"):
        parse_endpoint("tcpin://0.0.0.0:5760", field="--endpoint", allow=("udpin", "udpout"))


hosts = st.sampled_from(["127.0.0.1", "0.0.0.0", "localhost", "::1", "10.0.0.2"])


@given(st.sampled_from(["udpin", "udpout", "tcp", "tcpin"]), hosts, st.integers(1, 65535))
def test_printed_endpoints_parse_back_to_themselves(kind: str, host: str, port: int) -> None:
    ep = Endpoint(kind, host, port)  # type: ignore[arg-type]
    assert parse_endpoint(str(ep)) == ep


@given(st.text(max_size=40))
def test_any_text_parses_or_gets_a_config_error(text: str) -> None:
    try:
        parse_endpoint(text)
    except ConfigError as exc:
        assert exc.field == "endpoint"
