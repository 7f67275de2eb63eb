"""The solvers: ``route-refine`` (the default) and ``nelder-mead`` (the paper's method).

Both minimise the same cost (eq. 17: flight time plus weighted squared-hinge violations,
with the limits tightened by a small margin) over the same decision vector, so their plans
compare directly. They differ only in how they search:

- ``nelder-mead`` starts from the naive guess (free jerks and harmonics zero, ``tau_f`` the
  straight distance over the mean boundary speed) and restarts from its best point until it
  is feasible or the evaluation budget is spent, as fminsearch would be used;
- ``route-refine`` fits the reference functions to a route around the no-fly zones over a
  grid of ``tau_f`` (one batched evaluation), then refines the best fits with L-BFGS-B on
  gradients from one batched forward-difference evaluation per iteration, raising the
  penalty weight when the refined plan still violates a constraint.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from companion.planner.constraints import OPTIMISE, hinges, penalty, turn_slack
from companion.planner.fit import fit_to_points
from companion.planner.kinematics import evaluate, n_params
from companion.planner.problem import DockingProblem
from companion.planner.reference import ReferenceBasis, uniform_basis
from companion.planner.route import initial_route, resample_polyline

TAU_GRID = np.array([0.45, 0.6, 0.75, 0.9, 1.05, 1.25, 1.5])
FIT_POINTS = 40
FD_STEP = 1e-6
OPT_REPAIR_PASSES = 0
TRUST = 0.3  # SLSQP polishes within this box (in units of each variable's scale)
MAX_CANDIDATES = 3
PENALTY_ITER = 40


@dataclass
class Search:
    """The running search of one solve: evaluation counters and the best point seen."""

    problem: DockingProblem
    basis: ReferenceBasis
    weight: float
    evaluations: int = 0
    iterations: int = 0

    def costs(self, theta: np.ndarray) -> np.ndarray:
        """Cost (B,) of a batch of decision vectors (B, P)."""
        kin = evaluate(self.problem, self.basis, theta, OPT_REPAIR_PASSES)
        self.evaluations += theta.shape[0]
        h = hinges(self.problem, kin, OPTIMISE)
        h["turn"] = np.maximum(-turn_slack(self.problem, kin), 0.0)
        pen = penalty(h)
        cost = kin.flight_time_s + self.weight * pen
        bad = (theta[:, 0] <= 0.0) | ~np.isfinite(cost)
        return np.where(bad, 1e9, cost)


def nominal_tau(problem: DockingProblem, length_m: float) -> float:
    v0 = max(float(np.linalg.norm(problem.start_velocity)), 0.1)
    vf = max(float(np.linalg.norm(problem.end_velocity)), 0.1)
    return length_m / np.sqrt(v0 * vf)


def scale_vector(problem: DockingProblem, tau0: float) -> np.ndarray:
    """Typical size of each decision variable, to condition the search."""
    length = max(problem.straight_distance_m, 1.0)
    h = problem.options.harmonics
    return np.concatenate([[tau0], np.full(6, length), np.full(3 * h, 0.1 * length)])


def refine(search: Search, theta0: np.ndarray, max_iter: int) -> np.ndarray:
    """L-BFGS-B from ``theta0`` (P,), on batched forward-difference gradients."""
    scale = scale_vector(search.problem, float(theta0[0]))
    x0 = theta0 / scale
    n = x0.size
    eye = np.eye(n) * FD_STEP

    def fun(x: np.ndarray) -> tuple[float, np.ndarray]:
        pts = np.vstack([x, x + eye]) * scale
        c = search.costs(pts)
        return float(c[0]), (c[1:] - c[0]) / FD_STEP

    lower = np.full(n, -np.inf)
    lower[0] = 0.05
    bounds = list(zip(lower, np.full(n, np.inf), strict=True))
    res = minimize(fun, x0, jac=True, method="L-BFGS-B", bounds=bounds,
                   options={"maxiter": max_iter, "maxcor": 20, "ftol": 1e-9, "gtol": 1e-7})
    search.iterations += int(res.nit)
    return np.asarray(res.x) * scale


def cold_candidates(problem: DockingProblem) -> np.ndarray:
    """Fits of the reference functions to the initial route over a grid of tau_f, (T, P)."""
    route = initial_route(problem)
    pts, s = resample_polyline(route, FIT_POINTS)
    length = float(np.sum(np.linalg.norm(np.diff(route, axis=0), axis=1)))
    taus = TAU_GRID * nominal_tau(problem, length)
    return fit_to_points(problem, pts, s, taus)


def naive_start(problem: DockingProblem) -> np.ndarray:
    theta = np.zeros(n_params(problem.options.harmonics))
    theta[0] = nominal_tau(problem, problem.straight_distance_m)
    return theta


FeasibleCheck = Callable[[np.ndarray], bool]


def solve_route_refine(problem: DockingProblem, is_feasible: FeasibleCheck,
                       warm: np.ndarray | None = None) -> tuple[np.ndarray, Search]:
    """The default solver. ``warm`` (T, P) replaces the cold candidates when given.

    Each candidate, best first: penalty descent (L-BFGS-B), the weight raised while the
    dense check fails. The first feasible plan ends the search; otherwise the least-cost
    plan is returned.
    """
    basis = uniform_basis(problem.options.nodes, problem.options.harmonics)
    search = Search(problem, basis, problem.options.penalty_weight)
    candidates = warm if warm is not None else cold_candidates(problem)
    order = np.argsort(search.costs(candidates))
    best, best_cost = candidates[order[0]], np.inf
    for idx in order[:MAX_CANDIDATES]:
        theta = refine(search, candidates[idx], max_iter=PENALTY_ITER)
        for _ in range(3):  # raise the weight while the plan still breaks a limit
            if is_feasible(theta):
                break
            search.weight *= 10.0
            theta = refine(search, theta, max_iter=PENALTY_ITER)
        search.weight = problem.options.penalty_weight
        if is_feasible(theta):
            return theta, search
        cost = float(search.costs(theta[None])[0])
        if cost < best_cost:
            best, best_cost = theta, cost
        if search.evaluations > problem.options.max_evaluations:
            break
    return best, search


def solve_nelder_mead(problem: DockingProblem, is_feasible: FeasibleCheck,
                      warm: np.ndarray | None = None, seed: int = 0
                      ) -> tuple[np.ndarray, Search]:
    """The paper's method: Nelder-Mead on eq. 17 with restarts, from the naive start."""
    basis = uniform_basis(problem.options.nodes, problem.options.harmonics)
    search = Search(problem, basis, problem.options.penalty_weight)
    rng = np.random.default_rng(seed)
    theta = warm[0] if warm is not None else naive_start(problem)
    scale = scale_vector(problem, float(theta[0]))
    best, best_cost = theta, float(search.costs(theta[None])[0])
    n = theta.size
    budget = problem.options.max_evaluations
    x = theta / scale
    for restart in range(10):
        res = minimize(lambda y: float(search.costs((y * scale)[None])[0]), x,
                       method="Nelder-Mead",
                       options={"maxfev": min(200 * n, max(budget - search.evaluations, 1)),
                                "xatol": 1e-4, "fatol": 1e-4, "adaptive": True})
        search.iterations += int(res.nit)
        if res.fun < best_cost:
            best, best_cost = np.asarray(res.x) * scale, float(res.fun)
        if (restart >= 1 and is_feasible(best)) or search.evaluations >= budget:
            break
        x = best / scale + rng.normal(0.0, 0.05, n)
    return best, search
