"""One error tree for the whole product.

    CompanionError
    ├── ConfigError              bad configuration or bad input (names the field and the limit)
    │   └── ScenarioError        a planning scenario that is malformed or outside the limits
    ├── PlanningError            the planner could not produce a plan
    │   ├── InfeasibleError      no transfer satisfies the limits
    │   └── NotConvergedError    the solver stopped without a feasible plan
    ├── LinkError                the MAVLink link
    │   ├── LinkTimeout          nothing heard from the peer within the allowed time
    │   └── ProtocolError
    │       ├── LocalProtocolError   we were asked to send something invalid
    │       └── RemoteProtocolError  the peer sent something invalid
    └── CommandRejected          the autopilot answered a command with a MAV_RESULT other than ACCEPTED

Foreign exceptions are mapped into this tree at the boundary where they arise (codec, sockets, solver).
"""

from __future__ import annotations


class CompanionError(Exception):
    """Root of every error this package raises on purpose."""


class ConfigError(CompanionError, ValueError):
    """Bad configuration or input. ``field`` names the offending key, ``limit`` what it must satisfy."""

    def __init__(self, field: str, problem: str) -> None:
        self.field = field
        self.problem = problem
        super().__init__(f"{field}: {problem}")

    def __reduce__(self) -> tuple[object, ...]:  # survive pickling (planner workers run in other processes)
        return (type(self), (self.field, self.problem))


class ScenarioError(ConfigError):
    """A planning scenario that is malformed or outside the vehicle's limits."""


class PlanningError(CompanionError):
    """The planner could not produce a plan."""


class InfeasibleError(PlanningError):
    """No transfer satisfies the limits."""


class NotConvergedError(PlanningError):
    """The solver stopped without a feasible plan."""


class LinkError(CompanionError):
    """A problem with the MAVLink link."""


class LinkTimeout(LinkError):
    """Nothing was heard from the peer within the allowed time."""


class ProtocolError(LinkError):
    """A MAVLink protocol violation."""


class LocalProtocolError(ProtocolError):
    """We were asked to send something invalid."""


class RemoteProtocolError(ProtocolError):
    """The peer sent something invalid."""


class CommandRejected(CompanionError):
    """A command was answered with a MAV_RESULT other than ACCEPTED."""

    def __init__(self, command: int, result: int, text: str = "") -> None:
        self.command = command
        self.result = result
        self.text = text
        super().__init__(f"command {command} rejected with MAV_RESULT {result}" + (f": {text}" if text else ""))

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.command, self.result, self.text))
