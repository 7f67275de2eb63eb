"""The solvers: ``route-refine`` (the default) and ``nelder-mead`` (the paper's method).

Both minimise the same cost (eq. 17: flight time plus weighted squared-hinge violations,
with the limits tightened by a small margin) over the same decision vector, so their plans
compare directly. They differ only in how they search:

- ``nelder-mead`` starts from the naive guess (free jerks and harmonics zero, ``tau_f`` the
  straight distance over the mean boundary speed) and restarts from its best point until it
  is feasible or the evaluation budget is spent, as fminsearch would be used;
- ``route-refine`` fits the reference functions to a route around the no-fly zones over a
  grid of ``tau_f`` (one batched evaluation), then refines the best fits by
  Levenberg-Marquardt on batched forward differences (L-BFGS-B as the fallback), raising
  the penalty weight while the refined plan still violates a constraint.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from companion.planner.constraints import (
    Margins,
    hinges,
    optimise_margins,
    residuals,
    turn_slack,
)
from companion.planner.fit import fit_to_points
from companion.planner.kinematics import evaluate, n_params
from companion.planner.problem import DockingProblem
from companion.planner.reference import ReferenceBasis, uniform_basis
from companion.planner.route import bounded_turn_route, initial_route, resample_polyline

TAU_GRID = np.array([0.45, 0.6, 0.75, 0.9, 1.05, 1.25, 1.5])
# A cold solve refines first the least-cost fit among the shorter tau_f of the grid. The
# longer ones fit with a lower cost but lead to longer plans: over two seeded suites of 200
# scenarios (seeds 7 and 11), refining each fit alone, the best plan came from tau_f
# <= 0.9 nominal in 190 and 188 of the 200, and this rule against the least-cost fit of the
# whole grid gave flight times 0.96 and 0.39 % shorter on average (1 and 5 plans longer by
# more than 1 %, 22 and 23 shorter), as many scenarios feasible.
FIRST_TAU_MAX = 0.9
FIT_POINTS = 40
FD_STEP = 1e-6
OPT_REPAIR_PASSES = 0
LM_STEP = 1e-6
LM_DAMPING_START = 1e-2
LM_FACTORS = (0.01, 0.1, 1.0, 10.0, 100.0)
FACTORS = np.array(LM_FACTORS)
# After a rejected iteration the damping grows by LM_REJECT_GROWTH and the point has not
# moved: the next iteration keeps the model (no new Jacobian) and tries only the factors
# whose damping is new (10 and 100: the others were just rejected). The search stops when
# the damping passes LM_DAMPING_MAX. The sequence of points is the one the search took
# when it recomputed the Jacobian and all five steps after every rejection, which cost
# the paper plan 7 of its 11 Jacobians (19.7 -> 10.6 ms, the same plan). Growing by 1e5
# instead, past every factor tried, was about 1 ms faster still but took other paths on
# some hard problems, not always better: a Monte Carlo draw's plan went from 110 to 222 s.
# Those rounds of growing damping, up to LM_DAMPING_MAX, are evaluated together in one
# batch, and the first round with a cheaper point is taken: the same points again, in
# fewer calls. A step just after an accepted one is often far too long (the damping has
# shrunk): the paper plan grew it 6 rounds in a row, 6 of its 16 batched calls; in one
# batch, 10 calls and 10.8 -> 9.1 ms, the same plan. The evaluation count (which the
# budget of max_evaluations sees) includes the rounds evaluated past the one taken: 1-6 %
# more on the plans compared, so a search that ends on its budget can end sooner.
LM_REJECT_GROWTH = 100.0
LM_DAMPING_MAX = 1e12
FRESH_FACTORS = np.array([f for f in LM_FACTORS if f * LM_REJECT_GROWTH > max(LM_FACTORS)])
# The LM search ends after two iterations in a row that each lower the cost by less than
# LM_TOL of it: 1e-4 is 10 ms of a 100 s flight, where the search's last iterations creep.
# Against 1e-6, on the two robustness suites of 200 (seeds 7 and 11): median plan time
# 39 -> 16-18 and 36 -> 18-19 ms, 200 and 199 -> 200 feasible, flight over the straight-line
# bound median 1.157 -> 1.158 and 1.173 -> 1.177, plan for plan the median 0.002 % longer;
# the hard plans that take several attempts land elsewhere (14 and 20 moved by more than
# 1 %, 12 and 16 of them longer). 3e-5 moved 9 and 14 and took 20 and 24 ms.
LM_TOL = 1e-4
MAX_CANDIDATES = 3
PENALTY_ITER = 40
WARM_ITER = 1  # a replan starts near its optimum: measured (120 suite replans), a second
# iteration changed the flight time by +0.18 % on average and cost 0.7 ms


@dataclass
class Search:
    """The running search of one solve: its penalty weight, evaluation counters and the
    last batch it evaluated."""

    problem: DockingProblem
    basis: ReferenceBasis
    weight: float
    evaluations: int = 0
    iterations: int = 0
    margins: Margins = field(init=False)
    last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(default=None, init=False,
                                                                   repr=False)

    def __post_init__(self) -> None:
        self.margins = optimise_margins(self.problem, self.basis.s.size)

    def terms(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flight time (B,) and penalty residuals (B, M) of a batch of decision vectors
        (B, P); the cost is ``time + weight * sum(residuals**2)``."""
        kin = evaluate(self.problem, self.basis, theta, OPT_REPAIR_PASSES)
        self.evaluations += theta.shape[0]
        h = hinges(self.problem, kin, self.margins)
        h["turn"] = np.maximum(-turn_slack(self.problem, kin), 0.0)
        r = residuals(h)
        t = kin.flight_time_s
        # a sum is finite only when every term is: one reduction instead of a mask
        bad = (theta[:, 0] <= 0.0) | ~np.isfinite(t) | ~np.isfinite(r.sum(axis=1))
        t = np.where(bad, 1e9, t)
        r[bad] = 0.0
        self.last = (theta, t, r)
        return t, r

    def terms_of(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        """Flight time and residuals (M,) of one decision vector (P,): read from the last
        batch when it holds that vector (a refined result is a row of its last batch of
        trial steps), evaluated otherwise."""
        if self.last is not None:
            rows = np.flatnonzero((self.last[0] == theta).all(axis=1))
            if rows.size:
                return float(self.last[1][rows[0]]), self.last[2][rows[0]]
        t, r = self.terms(theta[None])
        return float(t[0]), r[0]

    def cost_of(self, theta: np.ndarray) -> float:
        """Cost of one decision vector (P,), as :meth:`terms_of` finds its terms."""
        t, r = self.terms_of(theta)
        return t + self.weight * float(r @ r)

    def costs(self, theta: np.ndarray) -> np.ndarray:
        """Cost (B,) of a batch of decision vectors (B, P)."""
        t, r = self.terms(theta)
        return t + self.weight * np.einsum("bm,bm->b", r, r)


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


def refine_lm(search: Search, theta0: np.ndarray, max_iter: int) -> np.ndarray:
    """Levenberg-Marquardt on ``time + weight * |r|^2`` from ``theta0`` (P,).

    The flight time enters through its gradient, the penalty as a least-squares residual
    with its Jacobian: both come from one batched forward-difference evaluation, and each
    iteration tries several damping factors in a second batched evaluation, keeping the
    best. No line search; after a rejection the later rounds of growing damping, each only
    the factors new to it, are tried in one more batched evaluation (:func:`_ladder`).
    """
    scale = scale_vector(search.problem, float(theta0[0]))
    x = theta0 / scale
    n = x.size
    eye = np.eye(n) * LM_STEP
    damping = LM_DAMPING_START
    small = 0
    done = 0
    while done < max_iter:
        w = search.weight
        t, r = search.terms(np.vstack([x, x + eye]) * scale)
        cost = t[0] + w * float(r[0] @ r[0])
        g_t = (t[1:] - t[0]) / LM_STEP
        jac = (r[1:] - r[0]).T / LM_STEP  # (M, P)
        a = w * (jac.T @ jac)
        b = -(w * (jac.T @ r[0]) + 0.5 * g_t)
        diag = np.maximum(np.diag(a), 1e-9 * (1.0 + np.abs(b)).max())
        model = _Model(cost, a, b, np.diag(diag), x, scale)
        tried = model.try_steps(search, damping * FACTORS)
        done += 1
        search.iterations += 1
        if tried is None:
            break
        if tried[1] >= cost:  # rejected: more damping, the same model
            count = 1 + int(np.log(LM_DAMPING_MAX / damping) / np.log(LM_REJECT_GROWTH))
            # grown by repeated products, as round by round (a power differs in the last bit)
            rounds = np.multiply.accumulate(np.r_[damping, np.full(count, LM_REJECT_GROWTH)])[1:]
            rounds = rounds[rounds <= LM_DAMPING_MAX][: max_iter - done]
            tried, used = _ladder(search, model, rounds)
            done += used
            search.iterations += used
            if tried is None:
                break
            damping = float(rounds[used - 1])
            factor = float(FRESH_FACTORS[tried[2]])
        else:
            factor = float(FACTORS[tried[2]])
        x, better = tried[0], tried[1]
        damping = max(damping * factor * 0.3, 1e-9)
        small = small + 1 if cost - better < LM_TOL * max(cost, 1.0) else 0
        if small >= 2:
            break
    return x * scale


@dataclass(frozen=True)
class _Model:
    """The linearisation of one LM iteration at ``x`` (scaled): its cost, normal matrix
    ``a``, right-hand side ``b`` and damping matrix."""

    cost: float
    a: np.ndarray
    b: np.ndarray
    dmat: np.ndarray
    x: np.ndarray
    scale: np.ndarray  # of the decision vector (P,)

    def steps(self, dampings: np.ndarray) -> np.ndarray | None:
        """The points (D, P) of the damped steps, one batched solve; None if singular."""
        n = self.x.size
        systems = self.a + np.multiply.outer(dampings, self.dmat) + 1e-12 * np.eye(n)
        try:
            steps = np.linalg.solve(systems, np.broadcast_to(self.b[:, None],
                                                             (dampings.size, n, 1)))
        except np.linalg.LinAlgError:
            return None
        cand = self.x + steps[..., 0]
        cand[:, 0] = np.maximum(cand[:, 0], 0.05 / self.scale[0])
        return cand

    def costs(self, search: Search, cand: np.ndarray) -> np.ndarray:
        tc, rc = search.terms(cand * self.scale)
        return tc + search.weight * np.einsum("bm,bm->b", rc, rc)

    def try_steps(self, search: Search, dampings: np.ndarray
                  ) -> tuple[np.ndarray, float, int] | None:
        """The best of the steps at ``dampings``: (point, cost, index), None if singular."""
        cand = self.steps(dampings)
        if cand is None:
            return None
        cc = self.costs(search, cand)
        k = int(np.argmin(cc))
        return cand[k], float(cc[k]), k


def _ladder(search: Search, model: _Model, rounds: np.ndarray
            ) -> tuple[tuple[np.ndarray, float, int] | None, int]:
    """The rounds of growing damping after a rejection, evaluated in one batch: the best
    step (point, cost, factor index) of the first round with a step cheaper than the
    model's point, and how many rounds that took (all of them, with None, when none;
    (None, 1) when a system is singular, which ends the search as a singular step does)."""
    if rounds.size == 0:
        return None, 0
    cand = model.steps(np.outer(rounds, FRESH_FACTORS).ravel())
    if cand is None:
        return None, 1
    cc = model.costs(search, cand).reshape(rounds.size, FRESH_FACTORS.size)
    better = np.flatnonzero((cc < model.cost).any(axis=1))
    if better.size == 0:
        return None, rounds.size
    j = int(better[0])
    k = int(np.argmin(cc[j]))
    return (cand[j * FRESH_FACTORS.size + k], float(cc[j, k]), k), j + 1


def cold_candidates(problem: DockingProblem) -> np.ndarray:
    """Fits of the reference functions to the initial route over a grid of tau_f, (T, P):
    the graph's route, or with ``[planner].route = "turns"`` the bounded turns from the
    start's pose onto the corridor (:func:`bounded_turn_route`; the planner sets the route
    to the graph's when there are none to fly, so the result says which was flown)."""
    turns = bounded_turn_route(problem) if problem.options.route == "turns" else None
    route = turns if turns is not None else initial_route(problem)
    pts, _ = resample_polyline(route, FIT_POINTS)
    length = float(np.sum(np.linalg.norm(np.diff(route, axis=0), axis=1)))
    taus = TAU_GRID * nominal_tau(problem, length)
    return fit_to_points(problem, pts, taus)


def naive_start(problem: DockingProblem) -> np.ndarray:
    theta = np.zeros(n_params(problem.options.harmonics))
    theta[0] = nominal_tau(problem, problem.straight_distance_m)
    return theta


FeasibleCheck = Callable[[np.ndarray], bool]
Refiner = Callable[["Search", np.ndarray, int], np.ndarray]


def _descend(search: Search, refiner: Refiner, theta: np.ndarray, first_iter: int,
             is_feasible: FeasibleCheck, *, raises: int = 3) -> np.ndarray:
    """Refine, raising the penalty weight (``raises`` times at most) while the dense check
    still fails."""
    theta = refiner(search, theta, first_iter)
    for _ in range(raises):
        if is_feasible(theta):
            break
        search.weight *= 10.0
        theta = refiner(search, theta, PENALTY_ITER)
    search.weight = search.problem.options.penalty_weight
    return theta


def solve_route_refine(problem: DockingProblem, is_feasible: FeasibleCheck,
                       warm: np.ndarray | None = None, max_evaluations: int | None = None
                       ) -> tuple[np.ndarray, Search]:
    """The default solver. ``warm`` (T, P) replaces the cold candidates when given; no new
    attempt starts past ``max_evaluations`` (default: the planner option).

    The best candidate (the best fit to the route around the no-fly zones among the
    shorter ``tau_f``, see ``FIRST_TAU_MAX``, or the best warm candidate) is refined by
    Levenberg-Marquardt on the penalised cost, the weight raised while the dense check
    fails. If that plan is not feasible: the least-cost fit of the whole grid (when it was
    not the first), the straight naive start (another basin: over a sphere rather than
    round it), then the other candidates, then L-BFGS-B (slower, but it escapes where LM
    stalls); failing all, the least-cost plan.
    """
    basis = uniform_basis(problem.options.nodes, problem.options.harmonics)
    search = Search(problem, basis, problem.options.penalty_weight)
    pool = warm if warm is not None else cold_candidates(problem)
    costs = search.costs(pool)
    order = np.argsort(costs)
    cheapest = order[0]
    if warm is None:
        short = np.flatnonzero(TAU_GRID <= FIRST_TAU_MAX)
        first = short[np.argmin(costs[short])]
        if costs[first] >= 1e9:  # no usable short fit: the least-cost one, as before
            first = cheapest
        order = np.concatenate([[first], order[order != first]])
    first_iter = WARM_ITER if warm is not None else PENALTY_ITER
    theta = _descend(search, refine_lm, pool[order[0]], first_iter, is_feasible)
    if is_feasible(theta):
        return theta, search
    best, best_cost = theta, search.cost_of(theta)
    naive = [(refine_lm, naive_start(problem))]
    others = [(refine_lm, pool[i]) for i in order[1:MAX_CANDIDATES]]
    # when the first was not the least-cost fit, that one (order[1]) comes next
    attempts = others[:1] + naive + others[1:] if order[0] != cheapest else naive + others
    attempts += [(refine, pool[i]) for i in order[:2]]
    for refiner, start in attempts:
        theta = _descend(search, refiner, start, PENALTY_ITER, is_feasible)
        if is_feasible(theta):
            return theta, search
        cost = search.cost_of(theta)
        if cost < best_cost:
            best, best_cost = theta, cost
        if search.evaluations > (max_evaluations or problem.options.max_evaluations):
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
    best, best_cost = theta, search.cost_of(theta)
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
