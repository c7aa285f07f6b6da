"""The inner solve: its derivatives are exact (checked against central differences), and the rows it leaves out are
implied by those it keeps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.planner._inner import InnerProblem, SolverLimits


@pytest.mark.parametrize("cost", ["distance", "speed"])
def test_jacobians_match_finite_differences(cost: str) -> None:
    rng = np.random.default_rng(3)
    lim = SolverLimits(20.0, 30.0, -3.0, 2.5, -2.0, 3.0, 500.0, 2.0)
    prob = InnerProblem(
        p0_ne=np.array([10.0, -20.0]),
        v0_ne=np.array([15.0, 15.0]),
        centre_ne=np.array([800.0, 900.0]),
        radius_m=500.0,
        dir_sign=-1.0,
        limits=lim,
        n_steps=12,
        t_f_s=20.0,
        cost=cost,
        length_ref_m=700.0,
    )
    x = 0.3 * rng.standard_normal(24)
    f, g = prob.fun(x)
    _, _, _, jeq, _, _ = prob._evaluate(x)
    jin = prob.jineq(x)
    eps = 1e-6
    for i in range(24):
        xp, xm = x.copy(), x.copy()
        xp[i] += eps
        xm[i] -= eps
        ep, em = prob._evaluate(xp), prob._evaluate(xm)
        assert (ep[0] - em[0]) / (2 * eps) == pytest.approx(g[i], abs=1e-7)
        assert np.allclose((ep[2] - em[2]) / (2 * eps), jeq[:, i], atol=1e-6)
        assert np.allclose((ep[4] - em[4]) / (2 * eps), jin[:, i], atol=1e-6)
    assert math.isfinite(f)


# ---- rows left out because the other family implies them (implied_rows) ----------------------------------------------
def _problem(lim: SolverLimits, v0_mps: float, n: int = 400) -> InnerProblem:
    return InnerProblem(
        p0_ne=np.zeros(2),
        v0_ne=np.array([v0_mps, 0.0]),
        centre_ne=np.array([5000.0, 0.0]),
        radius_m=1000.0,
        dir_sign=1.0,
        limits=lim,
        n_steps=n,
        t_f_s=0.5 * n,
        cost="distance",
        length_ref_m=1000.0,
    )


def _rows_by_step(prob: InnerProblem, x: np.ndarray) -> np.ndarray:
    """The per-step rows (families x N) of ``prob`` at ``x``, the arrival's two left out."""
    ineq = prob._evaluate(x)[4][:-2]
    return ineq.reshape(-1, prob.N)


@settings(max_examples=40)
@given(
    v_min=st.floats(8.0, 25.0),
    span=st.floats(1.1, 2.5),
    r_min=st.floats(20.0, 600.0),
    ay_right=st.floats(0.5, 6.0),
    ay_left=st.floats(0.5, 6.0),
    v0_at=st.floats(0.0, 1.0),
    seed=st.integers(0, 2**16),
)
def test_rows_left_out_are_implied_by_those_kept(
    v_min: float, span: float, r_min: float, ay_right: float, ay_left: float, v0_at: float, seed: int
) -> None:
    # Random controls, step by step: wherever a step keeps every row the reduced problem has, it keeps every row
    # of the full problem too (the rows left out follow from the others: implied_rows' docstring).
    v_max = v_min * span
    lim = SolverLimits(v_min, v_max, -3.0, 2.5, -ay_left, ay_right, r_min, 4.0)
    v0 = v_min + v0_at * (v_max - v_min)
    reduced = _problem(lim, v0)
    full = _problem(lim, v0)
    full.keep_lateral, full.keep_curvature = (True, True), (True, True)
    rng = np.random.default_rng(seed)
    # velocities step by step: a smooth random speed over the whole range and random turns up to 1.3 times the
    # tightest either family allows, so that steps come close to every limit (N 400, h 0.5 s)
    n, h = reduced.N, reduced.h
    phase = np.cumsum(rng.normal(0.0, 0.15, n + 1))
    speed = v_min + (v_max - v_min) * (0.5 + 0.5 * np.sin(phase + math.asin(2.0 * v0_at - 1.0)))
    speed[0] = v0
    k_max = max(1.0 / r_min, max(ay_left, ay_right) / v_min**2)
    turn = rng.uniform(-1.3, 1.3, n) * k_max * speed[:-1] * h
    heading = np.concatenate([[0.0], np.cumsum(turn)])
    vel = speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    x = reduced.variables(np.diff(vel, axis=0) / h)
    red, fll = _rows_by_step(reduced, x), _rows_by_step(full, x)
    kept = np.all(red >= 0.0, axis=0)
    assert np.all(fll[:, kept] >= -1e-9)
    dropped = reduced.keep_lateral + reduced.keep_curvature
    assert red.shape[0] == fll.shape[0] - 3 * dropped.count(False)


def test_the_rows_of_a_side_are_left_out_only_where_the_other_family_binds_first() -> None:
    from companion.planner._inner import implied_rows

    # r_min 500 m, v_max 18.4 m/s: v_max^2 / r_min = 0.68 m/s^2, below both sides of the box: no lateral rows
    lim = SolverLimits(13.2, 18.4, -4.8, 4.4, -2.6, 2.0, 500.0, 2.0)
    assert implied_rows(lim, 15.0) == ((False, False), (True, True))
    # v_min 20 m/s, box 2 m/s^2 right: the turn at v_min is 200 m wide, so r_min 50 m never binds on the right;
    # 10 m/s^2 left: 40 m at v_min, so r_min binds there; v_max 40 m/s needs 32 m/s^2 for r_min: lateral rows stay
    lim = SolverLimits(20.0, 40.0, -3.0, 2.5, -10.0, 2.0, 50.0, 2.0)
    assert implied_rows(lim, 30.0) == ((True, True), (False, True))
    # a start below v_min (a hover vehicle's) keeps every row
    assert implied_rows(lim, 0.5) == ((True, True), (True, True))


def test_a_long_transfer_starts_from_fewer_rows_and_solves_the_same(monkeypatch: pytest.MonkeyPatch) -> None:
    # random-3-190 (95 steps): the cruise warm start's working set within 0.2 of the bounds instead of 0.4 is some
    # 40 % smaller, and the solve ends at the same plan in the same iterations
    import companion.planner._inner as inner
    from companion.planner._bound import lower_bound_m
    from companion.planner._budget import Budget
    from companion.planner._options import DEFAULT_PLANNER_OPTIONS
    from companion.planner._search import DirectionSearch
    from companion.planner._stages import PlanContext, holdable_directions, warm_paths
    from companion.planner.scenarios import random_scenarios

    sc = random_scenarios(191, 3, "distance")[190]
    directions, _ = holdable_directions(sc)
    ctx = PlanContext(sc, DEFAULT_PLANNER_OPTIONS, "distance", directions, lower_bound_m(sc, directions), Budget(800))
    db = warm_paths(ctx, ctx.turn_radius_m)[0]
    search = DirectionSearch(sc, db, "distance", DEFAULT_PLANNER_OPTIONS, lower_bound_m=ctx.lower_bound_m)
    prob = search._problem(search.cruise.duration_s)
    assert prob.N > inner.LONG_STEPS
    x0 = search.warm_x(prob, "cruise")
    rows: list[int] = []
    real = inner._minimize_or_stopped

    def counted(last: dict[str, object], *args: object, **kwargs: object) -> object:
        rows.append(len(kwargs["constraints"][1]["fun"](args[1])))  # type: ignore[index]
        return real(last, *args, **kwargs)

    monkeypatch.setattr(inner, "_minimize_or_stopped", counted)
    small = prob.solve(x0, max_iter=40, ftol=1e-4)
    monkeypatch.setattr(inner, "LONG_SCREEN", 0.4)
    wide = prob.solve(x0, max_iter=40, ftol=1e-4)
    assert rows[0] < 0.7 * rows[-1]
    assert prob.max_violation(small.x) <= 1e-4 and prob.max_violation(wide.x) <= 1e-4
    assert small.cost == pytest.approx(wide.cost, rel=1e-5)
