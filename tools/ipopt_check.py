"""Independent optimality check of distance plans: IPOPT (CasADi) on the same zero-order-hold problem.

    pip install casadi          # not a dependency of the product
    python tools/ipopt_check.py SEED INDEX [INDEX ...]

For each random scenario ``random_scenarios(n, SEED)[INDEX]`` it plans with ``plan_transfer`` and then solves the
same problem with IPOPT: the same N steps, free t_f (steps of at most 2 s), the limits held at each step's
start, middle and end (no wider between samples than the planner allows itself), arrival on the circle tangent
in the plan's direction (and, for ``either``, the other one too). IPOPT starts from our plan and from four random
control sequences. It prints our length, the bound, each IPOPT result (nan: did not converge) and how much
shorter than ours IPOPT's best is (negative: IPOPT found a shorter path).

Frames: local NED (north, east); body y to the right of the velocity.
"""

from __future__ import annotations

import sys

import casadi as ca
import numpy as np

from companion.planner import plan_transfer
from companion.planner.scenarios import random_scenarios


def solve(scenario, direction_sign: float, n_steps: int, t_f0_s: float, accel0_ne: np.ndarray) -> float | None:
    """IPOPT's shortest length (m) from the given start, or None if it does not converge."""
    lim = scenario.limits
    opti = ca.Opti()
    accel = opti.variable(2, n_steps)
    t_f = opti.variable()
    h = t_f / n_steps
    p = ca.DM([scenario.start.north_m, scenario.start.east_m])
    v = ca.DM([scenario.start.v_north_mps, scenario.start.v_east_mps])

    def hold(v, a, speed: bool = True) -> None:
        sp2 = ca.sumsqr(v)
        if speed:
            opti.subject_to(opti.bounded(lim.v_min_mps**2, sp2, lim.v_max_mps**2))
        spd = ca.sqrt(sp2)
        a_x = (v[0] * a[0] + v[1] * a[1]) / spd  # along the velocity
        a_y = (-v[1] * a[0] + v[0] * a[1]) / spd  # to its right
        opti.subject_to(opti.bounded(lim.accel_body_x_mps2[0], a_x, lim.accel_body_x_mps2[1]))
        opti.subject_to(opti.bounded(lim.accel_body_y_mps2[0], a_y, lim.accel_body_y_mps2[1]))
        opti.subject_to(opti.bounded(-1.0 / lim.r_min_m, a_y / sp2, 1.0 / lim.r_min_m))

    length = 0
    for k in range(n_steps):
        a = accel[:, k]
        v_mid, v_end = v + 0.5 * h * a, v + h * a
        hold(v, a, speed=k > 0)  # the start speed is given
        hold(v_mid, a)
        hold(v_end, a)
        length += h / 6 * (ca.norm_2(v) + 4 * ca.norm_2(v_mid) + ca.norm_2(v_end))  # Simpson, as path_length_m
        p = p + h * v + 0.5 * h * h * a
        v = v_end
    d = p - ca.DM([scenario.circle.north_m, scenario.circle.east_m])
    opti.subject_to(ca.sumsqr(d) == scenario.circle.radius_m**2)
    opti.subject_to(d[0] * v[0] + d[1] * v[1] == 0)  # tangent
    opti.subject_to(direction_sign * (d[0] * v[1] - d[1] * v[0]) >= 0)  # > 0: cw seen from above (NED)
    opti.subject_to(opti.bounded(1.0, t_f, 2.0 * n_steps))
    opti.minimize(length)
    opti.set_initial(accel, accel0_ne)
    opti.set_initial(t_f, t_f0_s)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "max_iter": 3000, "tol": 1e-9, "sb": "yes"})
    try:
        return float(opti.solve().value(length))
    except RuntimeError:
        return None


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    seed, indices = int(argv[0]), [int(x) for x in argv[1:]]
    scenarios = random_scenarios(max(indices) + 1, seed)
    rng = np.random.default_rng(0)
    for i in indices:
        sc = scenarios[i]
        plan = plan_transfer(sc)
        smp = plan.samples
        if smp is None or plan.length_m is None:
            print(sc.id, plan.status, plan.message)
            continue
        n = smp.n_steps
        ours = np.vstack([smp.a_north_mps2[:n], smp.a_east_mps2[:n]])
        d_n, d_e = smp.north_m[-1] - sc.circle.north_m, smp.east_m[-1] - sc.circle.east_m
        sign = 1.0 if d_n * smp.v_east_mps[-1] - d_e * smp.v_north_mps[-1] > 0 else -1.0
        runs = [("from-plan", solve(sc, sign, n, plan.duration_s, ours))]
        for trial in range(4):
            s = -sign if (trial % 2 and sc.circle.direction == "either") else sign
            name = "random" if s == sign else "random-other-way"
            runs.append(
                (name, solve(sc, s, n, plan.duration_s * rng.uniform(0.7, 2.0), rng.normal(0, 1.0, size=(2, n))))
            )
        found = [length for _, length in runs if length is not None]
        best = f"{min(found) / plan.length_m - 1:+.4%}" if found else "none converged"
        shown = " ".join(f"{name}:{'nan' if length is None else f'{length:.2f}'}" for name, length in runs)
        print(
            f"{sc.id} ours={plan.length_m:.2f} N={n} bound={plan.lower_bound_m:.2f} {shown} best_vs_ours={best}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
