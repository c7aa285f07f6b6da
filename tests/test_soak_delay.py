"""`companion soak`: a delayed cell flown through the relay in lockstep (the clean cell is in ``test_soak.py``;
one flight a file, so that two xdist workers fly them side by side)."""

from __future__ import annotations

import pytest

from companion.soak._cells import Cell, fly_cell
from sitl_bridge.relay import FaultConfig


@pytest.mark.slow
async def test_a_delayed_cell_through_the_relay() -> None:
    """100 ms one-way delay: still completed or safely held."""
    row = await fly_cell(Cell("delay 100 ms", FaultConfig(delay_ms=100.0, seed=1)))
    assert row["outcome"] in ("completed", "safely held"), row
