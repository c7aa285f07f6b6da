"""The inner solve's derivatives are exact (checked against central differences)."""

from __future__ import annotations

import math

import numpy as np
import pytest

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
