"""The inner problem's rows as laid out in preallocated arrays: a hover start's first step and keep flags set after
construction (the paths of ``InnerProblem._compute`` the random benchmark does not take)."""

from __future__ import annotations

import numpy as np
import pytest

from companion.planner._inner import InnerProblem, SolverLimits

# a copter: hover speed 0.5 m/s, first control limited to 2 m/s^2 in norm, r_min 30 m
COPTER = SolverLimits(0.5, 12.0, -3.0, 3.0, -3.0, 3.0, 30.0, 3.0, hover_accel_mps2=2.0)


def _hover_problem(n: int = 10) -> InnerProblem:
    return InnerProblem(
        p0_ne=np.zeros(2),
        v0_ne=np.array([0.1, 0.05]),
        centre_ne=np.array([300.0, 150.0]),
        radius_m=100.0,
        dir_sign=1.0,
        limits=COPTER,
        n_steps=n,
        t_f_s=30.0,
        cost="distance",
        length_ref_m=250.0,
    )


def test_a_hover_start_frees_its_first_step_and_its_jacobian_matches_finite_differences() -> None:
    prob = _hover_problem()
    assert prob.hover0
    rng = np.random.default_rng(4)
    x = 0.2 + 0.1 * rng.standard_normal(2 * prob.N)
    _, _, _, _, ineq, _ = prob._evaluate(x)
    rows = ineq[:-2].reshape(-1, prob.N)
    assert rows.shape[0] == prob.n_step_rows
    # the rows that do not apply at step 0 are 1 there, with zero derivatives
    assert np.all(rows[prob._held_rows, 0] == 1.0)
    jin = prob.jineq(x)
    held_step0 = prob._held_rows * prob.N
    assert np.all(jin[held_step0] == 0.0)
    eps = 1e-6
    for i in range(2 * prob.N):
        xp, xm = x.copy(), x.copy()
        xp[i] += eps
        xm[i] -= eps
        fd = (prob._evaluate(xp)[4] - prob._evaluate(xm)[4]) / (2 * eps)
        assert np.allclose(fd, jin[:, i], atol=1e-5)


@pytest.mark.parametrize("keep", [(True, True), (True, False), (False, True), (False, False)])
def test_keep_flags_set_after_construction_lay_out_the_rows_again(keep: tuple[bool, bool]) -> None:
    prob = _hover_problem()
    full = prob.n_step_rows
    prob.keep_lateral = keep
    prob.keep_curvature = keep
    x = np.full(2 * prob.N, 0.1)
    ineq = prob._evaluate(x)[4]
    assert ineq.size == prob.n_step_rows * prob.N + 2
    assert prob.n_step_rows == full - 3 * 2 * keep.count(False)
