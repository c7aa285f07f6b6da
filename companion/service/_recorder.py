"""The recorder the shell calls: :class:`companion.recording.FlightRecorder` when it is installed, else a
stand-in with the same methods that records nothing (so the service never depends on the recorder's health)."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

__all__ = ["NoOpRecorder", "open_recorder"]


class NoOpRecorder:
    """Same methods as :class:`companion.recording.FlightRecorder`; every call is accepted and dropped."""

    def __init__(self, reason: str = "off") -> None:
        self.status = reason

    def __getattr__(self, name: str) -> Callable[..., None]:
        if name.startswith("log_"):
            return lambda *a, **k: None
        raise AttributeError(name)

    def close(self, timeout_s: float = 2.0) -> None:
        return None


def open_recorder(
    path: str | os.PathLike[str] | None,
    *,
    connect_addr: str | None = None,
    on_status: Callable[[str], None] | None = None,
) -> Any:
    """A FlightRecorder writing ``path`` (None: off) and, with ``connect_addr`` (HOST:PORT), streaming live to a
    Rerun viewer; or a NoOpRecorder saying why there is none."""
    try:
        from companion.recording import FlightRecorder
    except ImportError:
        return NoOpRecorder("off: companion.recording not available")
    try:
        return FlightRecorder(path, connect_addr=connect_addr, on_status=on_status)
    except Exception as exc:
        return NoOpRecorder(f"stopped: {type(exc).__name__}: {exc}")
