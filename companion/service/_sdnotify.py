"""sd_notify by hand: one AF_UNIX datagram per message to ``$NOTIFY_SOCKET`` (no dependency).

``SdNotifier.from_env()`` is a no-op when the service is not run by systemd (no ``NOTIFY_SOCKET``). Sends never
block and never raise: a notification that cannot be delivered is counted in ``errors`` and dropped. The
watchdog interval comes from ``$WATCHDOG_USEC`` (wall time); the shell sends ``WATCHDOG=1`` from its event
loop at half of it, so a stalled loop is what systemd restarts.
"""

from __future__ import annotations

import os
import socket

__all__ = ["SdNotifier"]


class SdNotifier:
    def __init__(self, address: str | None, watchdog_usec: int | None = None) -> None:
        self.address = address
        self.watchdog_s = watchdog_usec / 1e6 if watchdog_usec else None
        self.errors = 0
        self.sent: list[str] = []
        self._sock: socket.socket | None = None
        if address:
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            self._sock.setblocking(False)

    @classmethod
    def from_env(cls) -> SdNotifier:
        wd = os.environ.get("WATCHDOG_USEC", "")
        pid = os.environ.get("WATCHDOG_PID", "")
        usec = int(wd) if wd.isdigit() and (not pid or pid == str(os.getpid())) else None
        return cls(os.environ.get("NOTIFY_SOCKET") or None, usec)

    @property
    def enabled(self) -> bool:
        return self._sock is not None

    def notify(self, text: str) -> None:
        if self._sock is None or not self.address:
            return
        addr = "\0" + self.address[1:] if self.address.startswith("@") else self.address
        try:
            self._sock.sendto(text.encode("utf-8", "replace"), addr)
            self.sent.append(text)
            del self.sent[:-32]
        except OSError:
            self.errors += 1

    def ready(self, status: str) -> None:
        self.notify(f"READY=1\nSTATUS={status}")

    def status(self, status: str) -> None:
        self.notify(f"STATUS={status}")

    def watchdog(self) -> None:
        self.notify("WATCHDOG=1")

    def stopping(self) -> None:
        self.notify("STOPPING=1")

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
