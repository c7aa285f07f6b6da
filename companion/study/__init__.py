"""The thesis' Chapter 5 tracking mission as a reusable simulation (pure; the I/O lives in the CLI shells).

``run_pair(MissionConfig(), seed, run_index)`` flies one run's paired missions (distance and switching costs on
the same field, target path and circles) and returns both :class:`MissionResult` s with the visibility indices
of eqs. 5.14-5.15. The pieces: :func:`generate_field` / :func:`field_from_geojson` (buildings),
:func:`walk_target` (the ground target), :func:`choose_circle` (Section 2.5's tracking circle),
:func:`segments_blocked` (line of sight). ``companion study tracking`` runs many of them (``docs/study.md``).
"""

from companion.study._circle import CircleChoice, CircleConfig, choose_circle
from companion.study._field import Building, FieldConfig, UrbanField, field_from_geojson, generate_field
from companion.study._geometry import segments_blocked
from companion.study._mission import (
    METHODS,
    MissionConfig,
    MissionResult,
    PairResult,
    RunDraws,
    draw_run,
    fly_mission,
    run_pair,
)
from companion.study._target import TargetPath, TargetWalk, walk_target

__all__ = [
    "METHODS",
    "Building",
    "CircleChoice",
    "CircleConfig",
    "FieldConfig",
    "MissionConfig",
    "MissionResult",
    "PairResult",
    "RunDraws",
    "TargetPath",
    "TargetWalk",
    "UrbanField",
    "choose_circle",
    "draw_run",
    "field_from_geojson",
    "fly_mission",
    "generate_field",
    "run_pair",
    "segments_blocked",
    "walk_target",
]
