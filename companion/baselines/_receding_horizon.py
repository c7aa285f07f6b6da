"""Receding-horizon baseline (thesis Sections 2.6.6 and 4.4).

At each node the vehicle may fly one of three primitives for one step ``dt``: straight, a left turn at maximum
curvature or a right turn at maximum curvature (``1 / limits.turn_radius_m``), at constant speed ``v_min``. A
horizon of length ``T`` holds ``N = floor(T / dt)`` steps, so ``3 + 9 + ... + 3^N`` nodes (thesis eq. 2.67: 363
for ``T = 10, dt = 2``). Every node is costed ``J = g + h``: ``g`` the path length flown to reach it (from the
start of the whole transfer), ``h`` a cost-to-go. The best node's branch is flown (``fly="branch"``, as the thesis
did: "the node with the lowest cost ... is in turn the start point of the next horizon"; or ``fly="first"``, the
usual model-predictive choice of one step), and the process repeats.

Cost-to-go (the thesis does not say which it used). Three are implemented; the default was chosen by measurement:

* ``"completion"`` (default): the length of the shortest *turn-then-tangent* completion from the node, an arc
  at maximum curvature (either way) and then the straight tangent line onto the circle in an allowed direction
  (closed form, vectorised over all nodes; :func:`companion.baselines._cost_to_go.completion_cost_to_go`). It is
  the cost of a completion the primitives can fly (but for a fraction of a step), which is the textbook terminal
  cost of a receding-horizon controller: the plan's total can only improve from one horizon to the next. It is
  *not* admissible: where the shortest path ends with a turn that kisses the circle (most nodes here, since the
  target radius equals the turn radius) it overestimates, by up to a few hundred metres.
* ``"dubins"``: the exact length of the shortest curvature-bounded path to a tangent pose on the circle (the
  continuous lower bound, tabulated over distance and relative heading by
  :mod:`companion.baselines._cost_to_go`). Admissible and as tight as an admissible cost-to-go can be, and for
  exactly that reason a poor guide for a three-primitive search: every deeper node only adds the loss of
  following the continuous optimum with whole steps, so the depth-1 node always wins, the horizon buys nothing,
  and near the circle the search misses the precise final turn and creeps or loops. Measured on five thesis
  angles over a 3 x 3 grid of ``(T, dt)``: best runs 53% above the lower bound on average, against 1.7% for
  ``"completion"``.
* ``"euclidean"``: ``| |p - c| - R_circle |``, the distance to the circle. Admissible but blind to heading, so
  the search arrives crossing the circle and must loop round; costs then run to many kilometres, the magnitude
  of the thesis' *average* costs (Table 4.2).

Node selection: the best node of the whole horizon (``select="any"``, as the thesis: every node is costed) or
the best leaf (``select="leaves"``).

Arrival: after every flown step (and at the start) the vehicle has *arrived* when the exact shortest path to a
tangent pose on the circle (from :mod:`companion.planner.dubins`) is no longer than one step, ``v_min dt``. That
remainder is then flown exactly (arcs at maximum curvature and a straight, i.e. the same primitives for a
fraction of a step), so the plan ends *on* the circle, tangent to it, with no position or heading error. The
exact check is only made when the node is within one step of the circle (a necessary condition). If the
vehicle has not arrived after ``max_flight_s`` (default: 20 times the lower bound's flight time, at least 600 s)
the result is ``status="infeasible"``.

Frames: local NED (see :mod:`companion.baselines._path`). Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from companion.baselines._cost_to_go import completion_cost_to_go, dubins_table
from companion.baselines._dubins import dubins_to_circle, pieces_of
from companion.baselines._path import (
    Piece,
    PiecewisePath,
    advance,
    check_baseline_scenario,
    directions_of,
    heading_of,
    infeasible_plan,
    plan_from_path,
)
from companion.errors import ScenarioError
from companion.planner import Direction, Plan, Scenario
from companion.planner.dubins import shortest_path_to_circle

PLANNER = "receding-horizon"
CostToGo = Literal["completion", "dubins", "euclidean"]
Select = Literal["any", "leaves"]
FlyMode = Literal["branch", "first"]
FloatArray = NDArray[np.float64]

#: Most nodes a horizon may hold (3 + 9 + ... + 3^N); N = 9 gives 29523.
MAX_NODES = 29523

__all__ = [
    "MAX_NODES",
    "RecedingHorizonRun",
    "RecedingHorizonSweep",
    "plan_receding_horizon",
    "run_receding_horizon",
    "sweep_receding_horizon",
]


@dataclass(frozen=True, slots=True)
class _Tree:
    """All nodes of one horizon, relative to a start pose at the origin heading north (NED)."""

    rel_ne: FloatArray  # (M, 2)
    rel_psi: FloatArray  # (M,)
    depth: NDArray[np.int64]  # (M,) 1..N
    moves: NDArray[np.int64]  # (M, N) primitive index per step, -1 past the node's depth


def _build_tree(n_steps: int, step_m: float, turn_radius_m: float) -> _Tree:
    curvatures = np.array([0.0, -1.0 / turn_radius_m, 1.0 / turn_radius_m])  # straight, left (ccw), right (cw)
    pos = np.zeros((1, 2))
    psi = np.zeros(1)
    moves = np.full((1, n_steps), -1, dtype=np.int64)
    all_pos, all_psi, all_depth, all_moves = [], [], [], []
    for k in range(1, n_steps + 1):
        m = pos.shape[0]
        pos_r = np.repeat(pos, 3, axis=0)
        psi_r = np.repeat(psi, 3)
        prim = np.tile(np.arange(3), m)
        pos, psi = advance(pos_r, psi_r, curvatures[prim], step_m)
        moves = np.repeat(moves, 3, axis=0)
        moves[:, k - 1] = prim
        all_pos.append(pos)
        all_psi.append(psi)
        all_depth.append(np.full(pos.shape[0], k, dtype=np.int64))
        all_moves.append(moves)
    return _Tree(np.concatenate(all_pos), np.concatenate(all_psi), np.concatenate(all_depth), np.concatenate(all_moves))


@dataclass(frozen=True, slots=True)
class RecedingHorizonRun:
    """One receding-horizon run: its settings, its plan, and how much searching it took."""

    horizon_s: float
    step_s: float
    n_steps: int
    plan: Plan
    n_horizons: int
    n_nodes_costed: int
    n_steps_flown: int  #: whole primitive steps flown before the exact remainder onto the circle

    @property
    def length_m(self) -> float:
        return self.plan.length_m if self.plan.ok and self.plan.length_m is not None else math.inf


@dataclass(frozen=True, slots=True)
class RecedingHorizonSweep:
    """Runs over a grid of (horizon length, step). ``runs`` in grid order; ``best`` the shortest arrived run."""

    runs: tuple[RecedingHorizonRun, ...]
    best: RecedingHorizonRun | None = field(default=None)

    def lengths_m(self) -> FloatArray:
        return np.array([r.length_m for r in self.runs])


def run_receding_horizon(
    scenario: Scenario,
    *,
    horizon_s: float,
    step_s: float,
    cost_to_go: CostToGo = "completion",
    fly: FlyMode = "branch",
    select: Select = "any",
    max_flight_s: float | None = None,
    sample_dt_s: float = 1.0,
    max_nodes: int = MAX_NODES,
) -> RecedingHorizonRun:
    """Run the receding-horizon planner; see the module docstring for the method. Returns the run's record."""
    check_baseline_scenario(scenario)
    if not (math.isfinite(step_s) and step_s > 0.0):
        raise ScenarioError("step_s", f"must be > 0, got {step_s}")
    if not (math.isfinite(horizon_s) and horizon_s >= step_s):
        raise ScenarioError("horizon_s", f"must be >= step_s ({step_s}), got {horizon_s}")
    if cost_to_go not in ("completion", "dubins", "euclidean"):
        raise ScenarioError("cost_to_go", f"must be 'completion', 'dubins' or 'euclidean', got {cost_to_go!r}")
    if select not in ("any", "leaves"):
        raise ScenarioError("select", f"must be 'any' or 'leaves', got {select!r}")
    if fly not in ("branch", "first"):
        raise ScenarioError("fly", f"must be 'branch' or 'first', got {fly!r}")
    n_steps = math.floor(horizon_s / step_s + 1e-9)
    n_nodes = (3 ** (n_steps + 1) - 3) // 2
    if n_nodes > max_nodes:
        raise ScenarioError(
            "horizon_s", f"{n_steps} steps per horizon means {n_nodes} nodes, more than the limit {max_nodes}"
        )

    lim = scenario.limits
    v = lim.v_min_mps
    r_turn = lim.turn_radius_m
    step_m = v * step_s
    circle = scenario.circle
    centre = circle.centre_ne
    directions = directions_of(scenario)
    tree = _build_tree(n_steps, step_m, r_turn)
    table = None
    if cost_to_go == "dubins":
        d_start = float(np.hypot(*(scenario.start.position_ne - centre)))
        d_max = float(np.ceil(max(circle.radius_m + 3.0 * r_turn + 3000.0, 1.5 * d_start) / 2500.0) * 2500.0)
        table = dubins_table(float(r_turn), float(circle.radius_m), tuple(sorted(directions)), d_max)
    curvatures = (0.0, -1.0 / r_turn, 1.0 / r_turn)

    start_p = scenario.start.position_ne
    start_psi = heading_of(scenario.start.velocity_ne)
    lower = dubins_to_circle(scenario)
    if max_flight_s is None:
        max_flight_s = max(600.0, 20.0 * lower.length_m / v)
    max_steps = math.ceil(max_flight_s / step_s)

    def arrived(p: FloatArray, psi: float) -> tuple[list[Piece], Direction] | None:
        """The exact remainder to the circle if it is at most one step long (the arrival test)."""
        if abs(float(np.hypot(*(p - centre))) - circle.radius_m) > step_m + 1e-9:
            return None
        rest = shortest_path_to_circle(p, psi, centre, circle.radius_m, circle.direction, r_turn)
        if rest.length_m > step_m + 1e-9:
            return None
        return list(pieces_of(rest.path)), rest.arrival_direction

    pieces: list[Piece] = []
    p, psi = start_p.copy(), start_psi
    steps = 0
    horizons = 0
    costed = 0
    tail = arrived(p, psi)
    while tail is None and steps < max_steps:
        c, s = math.cos(psi), math.sin(psi)
        nodes_p = p + np.stack(
            [c * tree.rel_ne[:, 0] - s * tree.rel_ne[:, 1], s * tree.rel_ne[:, 0] + c * tree.rel_ne[:, 1]], axis=-1
        )
        nodes_psi = psi + tree.rel_psi
        if table is not None:
            h = table.lookup(nodes_p, nodes_psi, centre)
        elif cost_to_go == "completion":
            h = completion_cost_to_go(nodes_p, nodes_psi, centre, circle.radius_m, tuple(directions), r_turn)
            if not np.isfinite(h).any():  # no tangent completion from anywhere in the horizon: distance instead
                h = np.abs(np.hypot(nodes_p[:, 0] - centre[0], nodes_p[:, 1] - centre[1]) - circle.radius_m)
        else:
            h = np.abs(np.hypot(nodes_p[:, 0] - centre[0], nodes_p[:, 1] - centre[1]) - circle.radius_m)
        cost = tree.depth * step_m + h
        if select == "leaves":
            cost = np.where(tree.depth == n_steps, cost, np.inf)
        j_min = float(np.min(cost))
        ties = np.flatnonzero(cost <= j_min + 1e-6)
        best = int(ties[np.argmax(tree.depth[ties])])  # among equal costs, the deepest node
        horizons += 1
        costed += len(cost)
        n_fly = int(tree.depth[best]) if fly == "branch" else 1
        for move in tree.moves[best, :n_fly]:
            kappa = curvatures[int(move)]
            p_new, psi_new = advance(p, psi, kappa, step_m)
            p, psi = p_new, float(psi_new)
            pieces.append(Piece(kappa, step_m))
            steps += 1
            tail = arrived(p, psi)
            if tail is not None or steps >= max_steps:
                break

    if tail is None:
        plan = infeasible_plan(
            scenario,
            planner=PLANNER,
            message=f"did not arrive on the circle within {max_flight_s:.0f} s (T={horizon_s:g} s, dt={step_s:g} s)",
        )
    else:
        rest, arrival = tail
        path = PiecewisePath((float(start_p[0]), float(start_p[1])), start_psi, tuple(_merge(pieces + rest)))
        plan = plan_from_path(
            scenario,
            path,
            planner=PLANNER,
            arrival_direction=arrival,
            lower_bound_m=lower.length_m,
            message=f"T={horizon_s:g} s, dt={step_s:g} s, {n_steps} steps/horizon, cost-to-go {cost_to_go}, select {select}, fly {fly}: {steps} steps in {horizons} horizons",
            sample_dt_s=sample_dt_s,
        )
    return RecedingHorizonRun(horizon_s, step_s, n_steps, plan, horizons, costed, steps)


def _merge(pieces: list[Piece]) -> list[Piece]:
    out: list[Piece] = []
    for piece in pieces:
        if piece.length_m <= 0.0:
            continue
        if out and out[-1].curvature_per_m == piece.curvature_per_m:
            out[-1] = Piece(piece.curvature_per_m, out[-1].length_m + piece.length_m)
        else:
            out.append(piece)
    return out


def plan_receding_horizon(
    scenario: Scenario,
    *,
    horizon_s: float = 14.0,
    step_s: float = 2.0,
    cost_to_go: CostToGo = "completion",
    fly: FlyMode = "branch",
    select: Select = "any",
    max_flight_s: float | None = None,
    sample_dt_s: float = 1.0,
) -> Plan:
    """Receding-horizon transfer with three primitives per node (thesis Section 2.6.6).

    Parameters
    ----------
    scenario : the transfer (local NED).
    horizon_s : horizon length ``T``, s (``N = floor(T / dt)`` steps; at most 9).
    step_s : step ``dt``, s; each primitive is flown for ``dt`` at ``v_min``.
    cost_to_go : ``"completion"`` (turn-then-tangent completion length, the default), ``"dubins"`` (exact
        shortest length to the circle, tabulated) or ``"euclidean"`` (distance to the circle).
    fly : ``"branch"`` (fly to the best node, as the thesis) or ``"first"`` (fly one step and re-plan).
    select : ``"any"`` (best node of the horizon, as the thesis) or ``"leaves"`` (best node at full depth).
    max_flight_s : give up (``status="infeasible"``) after this much flight time, s.
    sample_dt_s : nominal time step of the returned samples, s.

    Returns
    -------
    Plan with ``planner="receding-horizon"``; its path ends exactly on the circle (see the module docstring).
    """
    return run_receding_horizon(
        scenario,
        horizon_s=horizon_s,
        step_s=step_s,
        cost_to_go=cost_to_go,
        fly=fly,
        select=select,
        max_flight_s=max_flight_s,
        sample_dt_s=sample_dt_s,
    ).plan


def sweep_receding_horizon(
    scenario: Scenario,
    grid: Sequence[tuple[float, float]],
    *,
    cost_to_go: CostToGo = "completion",
    fly: FlyMode = "branch",
    select: Select = "any",
    sample_dt_s: float = 1.0,
) -> RecedingHorizonSweep:
    """Run :func:`run_receding_horizon` for every ``(horizon_s, step_s)`` in ``grid``; the best is the shortest arrival."""
    runs = tuple(
        run_receding_horizon(
            scenario, horizon_s=t, step_s=dt, cost_to_go=cost_to_go, fly=fly, select=select, sample_dt_s=sample_dt_s
        )
        for t, dt in grid
    )
    arrived = [r for r in runs if r.plan.ok]
    best = min(arrived, key=lambda r: r.length_m) if arrived else None
    return RecedingHorizonSweep(runs, best)
