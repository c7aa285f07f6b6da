"""JSON in and out for ``companion plan``: one scenario in, one plan out, errors as ``"error"`` plans.

Input is treated as hostile: before the JSON decoder sees it, a scenario must be at most
``MAX_SCENARIO_BYTES`` long (a scenario is under 1 KiB; 64 KiB leaves room for long ids and indentation),
valid UTF-8, and nested at most ``MAX_JSON_DEPTH`` deep (a scenario needs 3: object, section, box), so that
``"[" * 100000`` cannot reach Python's recursion limit. Each problem is one line naming the field and the limit.
A foreign exception from the solver (a bug, not bad input) is mapped here too: the plan is an ``"error"`` with
the exception's type and text, and the batch goes on.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from typing import Any, BinaryIO

from companion.errors import ScenarioError
from companion.planner._types import Plan
from companion.planner._validate import scenario_from_dict

__all__ = [
    "MAX_JSON_DEPTH",
    "MAX_SCENARIO_BYTES",
    "LineResult",
    "error_plan",
    "iter_lines",
    "plan_from_json_text",
    "plan_json_line",
    "plan_line",
    "plan_line_job",
]

MAX_SCENARIO_BYTES = 64 * 1024
MAX_JSON_DEPTH = 8


def error_plan(ident: str, message: str) -> Plan:
    return Plan(id=ident, status="error", cost_kind=None, message=message)


def plan_json_line(plan: Plan) -> str:
    """One line of JSON (no NaN or Infinity: non-finite numbers become null)."""
    return json.dumps(plan.to_json_dict(), allow_nan=False, separators=(",", ":"))


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not valid JSON")


def _json_depth(text: str) -> int:
    """Deepest nesting of ``[`` / ``{`` outside string literals (a linear scan; no recursion)."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


@dataclass(frozen=True, slots=True)
class LineResult:
    """One scenario's answer: the plan, the one-line error (None when planned) and whether the input was bad
    (``bad_input``, exit code 2) or the planner failed on good input (exit code 1)."""

    plan: Plan
    error: str | None = None
    bad_input: bool = False


def plan_line(data: bytes | str, *, where: str = "") -> LineResult:
    """Decode and plan one scenario (JSON text or its UTF-8 bytes); never raises for bad input."""
    from companion.planner._shooting import plan_transfer

    prefix = f"{where}: " if where else ""

    def bad(msg: str, ident: str = "") -> LineResult:
        return LineResult(error_plan(ident, prefix + msg), prefix + msg, True)

    size = len(data) if isinstance(data, bytes) else len(data.encode("utf-8", "surrogatepass"))
    if size > MAX_SCENARIO_BYTES:
        return bad(f"scenario: longer than {MAX_SCENARIO_BYTES} bytes (MAX_SCENARIO_BYTES)")
    if isinstance(data, bytes):
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            return bad(f"scenario: not UTF-8 (byte 0x{data[exc.start]:02x} at offset {exc.start})")
    else:
        text = data
    depth = _json_depth(text)
    if depth > MAX_JSON_DEPTH:
        return bad(f"scenario: JSON nested {depth} deep exceeds {MAX_JSON_DEPTH} (MAX_JSON_DEPTH)")
    try:
        obj = json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:  # JSONDecodeError and the NaN/Infinity refusal
        return bad(f"malformed JSON: {exc}")
    ident = obj.get("id", "") if isinstance(obj, dict) else ""
    ident = ident if isinstance(ident, str) else str(ident)[:100]
    try:
        scenario = scenario_from_dict(obj)
    except ScenarioError as exc:
        return bad(str(exc), ident)
    try:
        return LineResult(plan_transfer(scenario))
    except ScenarioError as exc:
        return bad(str(exc), ident)
    except Exception as exc:  # foreign error from the solver on valid input: a bug, mapped here, never a traceback
        msg = f"{prefix}planner failed: {type(exc).__name__}: {exc}"
        return LineResult(error_plan(ident, msg), msg, False)


def plan_from_json_text(text: str, *, where: str = "") -> tuple[Plan, str | None]:
    """Plan the scenario in ``text``. Returns the plan and, for bad input, the one-line error."""
    r = plan_line(text, where=where)
    return r.plan, r.error


def plan_line_job(lineno: int, data: bytes, no_samples: bool) -> tuple[int, str, str | None, bool, str, str]:
    """Executor job for ``companion plan --batch``: plan one line, return what the parent writes.

    Returns ``(lineno, plan JSON line, error or None, bad_input, status, progress text)``; module-level and
    returning only strings so that it pickles to a process pool or a Dask worker.
    """
    r = plan_line(data, where=f"line {lineno}")
    plan = replace(r.plan, samples=None) if no_samples else r.plan
    length = "" if plan.length_m is None else f" {plan.length_m:.1f} m"
    gap = "" if plan.gap is None else f" gap {100 * plan.gap:.2f}%"
    note = f"{plan.id or f'line {lineno}'} {plan.status}{length}{gap} {plan.solve_time_ms:.0f} ms"
    return lineno, plan_json_line(plan), r.error, r.bad_input, plan.status, note


def iter_lines(f: BinaryIO) -> Any:
    """Yield ``(lineno, bytes)`` for each non-blank line of ``f``, reading at most ``MAX_SCENARIO_BYTES + 1``
    bytes of a line into memory (a longer line is yielded truncated to that, and so refused by its size)."""
    lineno = 0
    while True:
        chunk = f.readline(MAX_SCENARIO_BYTES + 1)
        if not chunk:
            return
        lineno += 1
        if len(chunk) > MAX_SCENARIO_BYTES and not chunk.endswith(b"\n"):
            rest = chunk
            while rest and not rest.endswith(b"\n"):  # skip the rest of the over-long line
                rest = f.readline(1 << 20)
        if chunk.strip():
            yield lineno, chunk.rstrip(b"\r\n")
