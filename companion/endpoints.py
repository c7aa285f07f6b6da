"""One parser for every MAVLink endpoint the project takes (service, orbit/stop, demo, sim, relay). Pure.

Accepted spellings, pymavlink/MAVProxy's and MAVSDK's, all mapped to one :class:`Endpoint`:

=========================================  ===========================================================
typed                                       means
=========================================  ===========================================================
``udpin:HOST:PORT``, ``udpin://HOST:PORT``  listen on HOST:PORT; peers are learnt from what they send
``udp:HOST:PORT``, ``udp://[HOST]:PORT``    the same (pymavlink's ``udp:`` and MAVSDK's deprecated
                                            ``udp://`` both listen; ``udp://:14540`` is 0.0.0.0:14540)
``udpout:HOST:PORT``, ``udpout://HOST:PORT``  send to HOST:PORT (from an ephemeral local port)
``tcp:HOST:PORT``, ``tcp://HOST:PORT``,     connect to a TCP server (ArduPilot SITL's 5760)
``tcpout:HOST:PORT``, ``tcpout://HOST:PORT``
``tcpin:HOST:PORT``, ``tcpin://HOST:PORT``  listen for TCP clients
``/dev/X:BAUD``, ``/dev/X,BAUD``,           a serial port at BAUD (MAVProxy writes ``/dev/ttyAMA0,921600``)
``serial:///dev/X:BAUD``
``memory:``                                 an in-process pair (tests)
=========================================  ===========================================================

An empty HOST means every interface (``0.0.0.0``) for a listener and is refused for a sender. IPv6 hosts are
written in brackets (``udpin://[::1]:14540``). :data:`FORMS` is the one-line list every error quotes. Each
consumer states the kinds it supports with ``allow=``; a kind outside them gets an error naming the kinds it
does support, so an endpoint is never accepted by the parser and then refused late by the socket layer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from companion.errors import ConfigError

__all__ = ["FORMS", "KINDS", "STANDARD_BAUDS", "Endpoint", "EndpointKind", "parse_endpoint"]

EndpointKind = Literal["udpin", "udpout", "tcp", "tcpin", "serial", "memory"]
KINDS: tuple[EndpointKind, ...] = ("udpin", "udpout", "tcp", "tcpin", "serial", "memory")

FORMS = (
    "udpin:HOST:PORT, udpout:HOST:PORT, udp:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, /dev/X:BAUD or /dev/X,BAUD "
    "(pymavlink/MAVProxy), or udpin://HOST:PORT, udpout://HOST:PORT, udp://:PORT, tcp://HOST:PORT, "
    "tcpin://HOST:PORT, serial:///dev/X:BAUD (MAVSDK)"
)

#: Rates a POSIX tty can be set to (termios ``B*`` constants on Linux).
STANDARD_BAUDS = frozenset(
    {
        1200,
        2400,
        4800,
        9600,
        19200,
        38400,
        57600,
        115200,
        230400,
        460800,
        500000,
        576000,
        921600,
        1000000,
        1152000,
        1500000,
        2000000,
        2500000,
        3000000,
        3500000,
        4000000,
    }
)

_SCHEMES: dict[str, EndpointKind] = {
    "udpin": "udpin",
    "udp": "udpin",
    "udpout": "udpout",
    "tcp": "tcp",
    "tcpout": "tcp",
    "tcpin": "tcpin",
}
_LISTENERS = frozenset({"udpin", "tcpin"})


@dataclass(frozen=True, slots=True)
class Endpoint:
    """A parsed endpoint; ``str()`` gives pymavlink's spelling back (``udpin:0.0.0.0:14540``)."""

    kind: EndpointKind
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @property
    def listens(self) -> bool:
        """True for the kinds that wait for peers (``udpin``, ``tcpin``)."""
        return self.kind in _LISTENERS

    def __str__(self) -> str:
        if self.kind == "memory":
            return "memory:"
        if self.kind == "serial":
            return f"{self.device}:{self.baud}"
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.kind}:{host}:{self.port}"


def _error(field: str, text: str, problem: str = "") -> ConfigError:
    return ConfigError(field, f"{problem + '; ' if problem else ''}expected one of {FORMS}; got {text!r}")


def _serial(text: str, field: str) -> Endpoint:
    sep = "," if "," in text else ":"
    device, _, baud_text = text.rpartition(sep)
    if not device.startswith("/dev/") or len(device) <= len("/dev/") or not baud_text.isdigit():
        raise _error(field, text, "a serial port is /dev/NAME:BAUD or /dev/NAME,BAUD")
    baud = int(baud_text)
    if baud not in STANDARD_BAUDS:
        raise ConfigError(field, f"baud {baud} is not a standard rate (e.g. 57600, 115200, 921600), got {text!r}")
    return Endpoint("serial", device=device, baud=baud)


def _host_port(rest: str, text: str, field: str) -> tuple[str, int]:
    if rest.startswith("["):
        host, bracket, tail = rest[1:].partition("]")
        if not bracket or not tail.startswith(":"):
            raise _error(field, text, "an IPv6 host is written [HOST]:PORT")
        port_text = tail[1:]
    else:
        host, sep, port_text = rest.rpartition(":")
        if not sep:
            raise _error(field, text, "HOST:PORT missing")
    if not port_text.isdigit():
        raise _error(field, text, f"port {port_text!r} is not a number")
    port = int(port_text)
    if not 0 <= port <= 65535:
        raise ConfigError(field, f"port must be in [0, 65535], got {port} in {text!r}")
    if any(c.isspace() for c in host) or "/" in host:
        raise _error(field, text, f"host {host!r} is not a host name or address")
    return host, port


def parse_endpoint(
    text: str, *, field: str = "endpoint", allow: tuple[EndpointKind, ...] | frozenset[EndpointKind] | None = None
) -> Endpoint:
    """Parse any accepted spelling (see the module header) into an :class:`Endpoint`.

    Parameters
    ----------
    text : the endpoint as typed.
    field : the option or key it came from, named in every error (``--endpoint``, ``link.endpoint``).
    allow : the kinds this consumer supports (default: all).

    Raises
    ------
    ConfigError
        naming ``field``, the accepted forms and what was typed.
    """
    if not isinstance(text, str) or not text.strip():
        raise _error(field, str(text), "empty")
    text = text.strip()
    if text == "memory:":
        ep = Endpoint("memory")
    elif text.startswith("/dev/"):
        ep = _serial(text, field)
    elif text.startswith("serial://"):
        ep = _serial(text[len("serial://") :], field)
    else:
        scheme, sep, rest = text.partition(":")
        kind = _SCHEMES.get(scheme.lower())
        if not sep or kind is None:
            raise _error(field, text)
        if rest.startswith("//"):
            rest = rest[2:]
        host, port = _host_port(rest, text, field)
        if kind in _LISTENERS:
            host = host or "0.0.0.0"
        elif not host:
            raise _error(field, text, f"{kind} needs the HOST to send to")
        elif port == 0:
            raise ConfigError(field, f"port 0 is only valid for a listener (udpin, tcpin), got {text!r}")
        ep = Endpoint(kind, host=host, port=port)
    if allow is not None and ep.kind not in allow:
        raise ConfigError(
            field, f"{ep.kind} endpoints are not supported here (supported: {', '.join(allow)}); got {text!r}"
        )
    return ep
