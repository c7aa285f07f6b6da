"""The public names other code and users depend on (a rename must be deliberate)."""

from __future__ import annotations

import companion
import companion.planner


def test_planner_public_names() -> None:
    assert sorted(companion.planner.__all__) == sorted(
        [
            "DEFAULT_PLANNER_OPTIONS",
            "CheckOptions",
            "Direction",
            "MovingTarget",
            "OuterPoint",
            "Plan",
            "PlanSamples",
            "PlannerOptions",
            "Scenario",
            "StartState",
            "Status",
            "TargetCircle",
            "check_samples",
            "error_plan",
            "path_length_m",
            "plan_json_line",
            "plan_transfer",
            "plan_transfer_in_flight",
            "scenario_from_dict",
            "validate_scenario",
        ]
    )
    for name in companion.planner.__all__:
        assert hasattr(companion.planner, name), name


def test_no_other_package_imports_the_planners_private_types() -> None:
    # issue 15: Direction and Status are exported, so companion.planner._types is the planner's own business
    from pathlib import Path

    root = Path(companion.__file__).parent
    offenders = [
        str(p.relative_to(root))
        for p in root.rglob("*.py")
        if "planner" not in p.relative_to(root).parts[:1]
        and "companion.planner._types" in p.read_text(encoding="utf-8")
    ]
    assert offenders == []


def test_top_level_names() -> None:
    for name in companion.__all__:
        assert hasattr(companion, name), name
    assert issubclass(companion.ScenarioError, companion.ConfigError)
    assert issubclass(companion.InfeasibleError, companion.PlanningError)
    assert issubclass(companion.PlanningError, companion.CompanionError)


def test_plan_json_has_the_interface_keys() -> None:
    from companion.planner import plan_transfer
    from companion.planner.scenarios import thesis_scenario

    d = plan_transfer(thesis_scenario(-75)).to_json_dict()
    for key in (
        "id",
        "status",
        "cost",
        "cost_kind",
        "length_m",
        "duration_s",
        "lower_bound_m",
        "gap",
        "arrival_direction",
        "solve_time_ms",
        "message",
        "samples",
    ):
        assert key in d
    assert set(d["samples"]) == {"t_s", "north_m", "east_m", "v_north_mps", "v_east_mps", "a_north_mps2", "a_east_mps2"}
    n = len(d["samples"]["t_s"])
    assert all(len(v) == n for v in d["samples"].values())
