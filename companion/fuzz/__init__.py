"""Fuzzing the service and the simulator over loopback UDP while they fly (``companion fuzz``, issue 13).

:mod:`companion.fuzz._frames` makes the hostile frames (pure, seeded), :mod:`companion.fuzz._run` flies and
sends them, :mod:`companion.fuzz._checks` judges what the simulator received (pure).
"""

from companion.fuzz._frames import KINDS, FrameMaker
from companion.fuzz._run import FuzzConfig, run_fuzz

__all__ = ["KINDS", "FrameMaker", "FuzzConfig", "run_fuzz"]
