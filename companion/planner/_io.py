"""JSON in and out for ``companion plan``: one scenario in, one plan out, errors as ``"error"`` plans."""

from __future__ import annotations

import json
from typing import Any

from companion.errors import ScenarioError
from companion.planner._types import Plan
from companion.planner._validate import scenario_from_dict

__all__ = ["error_plan", "plan_from_json_text", "plan_json_line"]


def error_plan(ident: str, message: str) -> Plan:
    return Plan(id=ident, status="error", cost_kind=None, message=message)


def plan_json_line(plan: Plan) -> str:
    """One line of JSON (no NaN or Infinity: non-finite numbers become null)."""
    return json.dumps(plan.to_json_dict(), allow_nan=False, separators=(",", ":"))


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not valid JSON")


def plan_from_json_text(text: str, *, where: str = "") -> tuple[Plan, str | None]:
    """Plan the scenario in ``text``. Returns the plan and, for bad input, the one-line error."""
    from companion.planner._shooting import plan_transfer

    prefix = f"{where}: " if where else ""
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:
        msg = f"{prefix}malformed JSON: {exc}"
        return error_plan("", msg), msg
    ident = data.get("id", "") if isinstance(data, dict) else ""
    ident = ident if isinstance(ident, str) else str(ident)
    try:
        scenario = scenario_from_dict(data)
        return plan_transfer(scenario), None
    except ScenarioError as exc:
        msg = f"{prefix}{exc}"
        return error_plan(ident, msg), msg

