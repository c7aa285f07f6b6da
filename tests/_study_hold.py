"""``companion`` with the study held after N rows: the interruption tests' hook, kept out of the product.

``python tests/_study_hold.py N study tracking ...`` runs the CLI, but once the study has written its Nth row it
waits (at most 600 s) before writing more, so that a signal sent when the test sees N rows always lands
mid-study however busy the machine is (under a load of 13-20 an 8-run study once finished before the signal
sent on seeing 2 rows arrived). Ctrl-C and SIGTERM raise KeyboardInterrupt in the wait, as anywhere else.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from typing import Any

import companion.study._pool as pool
from companion.cli import main

HOLD_S = 600.0


def _held(hold_after: int, results: Any) -> Any:
    def ordered_results(*args: Any, **kwargs: Any) -> Iterator[Any]:
        for i, item in enumerate(results(*args, **kwargs)):
            yield item  # the CLI writes this row before it asks for the next
            if i + 1 == hold_after:
                deadline = time.monotonic() + HOLD_S
                while time.monotonic() < deadline:
                    time.sleep(0.05)

    return ordered_results


if __name__ == "__main__":
    n = int(sys.argv.pop(1))
    pool.ordered_results = _held(n, pool.ordered_results)  # the CLI imports it from there when it runs
    sys.exit(main())
