"""The fault matrix as Markdown and JSON (``companion soak --out DIR``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["markdown_table", "write_report"]


def _num(x: Any, fmt: str) -> str:
    return "n/a" if x is None else format(x, fmt)


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """One line per cell: outcome, radius error, longest setpoint gap at the vehicle, failsafe, next request."""
    head = (
        "| cell | outcome | radius error (m) | flown vs plan (%) | longest setpoint gap at the vehicle (s) "
        "| failsafe | next request |\n|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        fs = str(r.get("failsafe") or "none").replace("|", "/")
        lines.append(
            f"| {r['cell']} | {r['outcome']} | {_num(r.get('radius_error_m'), '.2f')} | "
            f"{_num(r.get('length_error_pct'), '+.1f')} | {_num(r.get('longest_setpoint_gap_s'), '.2f')} | "
            f"{fs} | {'ok' if r.get('next_request_ok') else 'FAILED'} |"
        )
    return head + "\n".join(lines) + "\n"


def write_report(out_dir: str | Path, rows: list[dict[str, Any]], extra: dict[str, Any] | None = None) -> Path:
    """``soak.md`` and ``soak.json`` in ``out_dir``; returns the Markdown file."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = out / "soak.md"
    md.write_text("# Fault matrix\n\n" + markdown_table(rows))
    (out / "soak.json").write_text(json.dumps({"cells": rows, **(extra or {})}, indent=2, default=str) + "\n")
    return md
