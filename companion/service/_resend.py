"""Commands that survive loss (pure): resending mode commands, and answering a resent request the same way.

**Mode commands.** A lost DO_SET_MODE made a whole request fail ("autopilot did not enter OFFBOARD"), and a lost
hold command on stop left the vehicle in OFFBOARD until the autopilot's own offboard-loss failsafe (issue 11).
A :class:`Resend` repeats one command every ``period_s`` (0.5 s of vehicle time) until the HEARTBEAT shows
what it asked for (``done``), or ``timeout_s`` after the first send. The HEARTBEAT is the only judge: an ACK
can be lost too, and PX4 acknowledges only the sender.

**Resent requests.** A ground station resends a COMMAND_LONG/COMMAND_INT whose ACK it did not get (MAVLink's
command protocol; COMMAND_LONG counts ``confirmation`` up). :class:`RecentRequests` remembers the last accepted
request (sender, command, parameters) for ``window_s``: the same request again within it is answered with the
same result and not started again (issue 10 row 9: the service accepted one request three times). Any other
accepted request replaces it, and the core forgets it when control ends (plan failed, stopped, mode lost), so
"orbit, stop, the same orbit" starts the orbit again. A refusal is not
remembered: a resent refused request is judged again (it may have become acceptable; it starts nothing).
Times are the service clock (vehicle seconds).
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import dataclass, field

from companion.service._events import CommandRequest, OutCommand

__all__ = ["DEFAULT_RESEND_PERIOD_S", "RecentRequests", "Resend", "request_key"]

DEFAULT_RESEND_PERIOD_S = 0.5
DEFAULT_WINDOW_S = 5.0


@dataclass(slots=True)
class Resend:
    """One command being repeated until ``done`` or ``timeout_s`` after ``first_s``."""

    command: OutCommand  # a mode command (COMMAND_LONG), or an executor's own (ArduPlane: DO_REPOSITION)
    first_s: float
    timeout_s: float
    period_s: float = DEFAULT_RESEND_PERIOD_S
    last_s: float = -math.inf
    sent: int = 0

    def due(self, now_s: float) -> OutCommand | None:
        """The command if it is time to (re)send it, else None."""
        if now_s - self.last_s >= self.period_s - 1e-9:
            self.last_s = now_s
            self.sent += 1
            return self.command
        return None

    def expired(self, now_s: float) -> bool:
        return now_s - self.first_s > self.timeout_s


def request_key(cmd: CommandRequest) -> Hashable:
    """What makes two commands the same request (NaN parameters compare equal here)."""
    params = tuple("nan" if math.isnan(p) else p for p in cmd.params)
    return (
        cmd.source_system,
        cmd.source_component,
        cmd.target_system,
        cmd.target_component,
        cmd.command,
        params,
        cmd.frame,
        cmd.x,
        cmd.y,
    )


@dataclass(slots=True)
class RecentRequests:
    """The result given to the latest request, for ``window_s``."""

    window_s: float = DEFAULT_WINDOW_S
    results: dict[Hashable, tuple[int, float]] = field(default_factory=dict)
    repeats: int = 0

    def answered(self, cmd: CommandRequest, now_s: float) -> int | None:
        """The MAV_RESULT already given to this request if it is a resend within the window, else None."""
        hit = self.results.get(request_key(cmd))
        if hit is None or now_s - hit[1] > self.window_s or now_s < hit[1]:
            return None
        self.repeats += 1
        return hit[0]

    def remember(self, cmd: CommandRequest, result: int, now_s: float) -> None:
        """The answer to the latest request (it replaces every earlier one)."""
        self.results.clear()
        self.results[request_key(cmd)] = (result, now_s)

    def forget(self) -> None:
        self.results.clear()
