"""The dense check after a solve: the plan resampled finely enough that a limit broken
between the search's nodes is seen, and the worst violation of every constraint there.
"""

from __future__ import annotations

import math

import numpy as np

from companion.planner.constraints import EXACT, hinges, worst
from companion.planner.kinematics import Kinematics, ProfileMargins, evaluate
from companion.planner.problem import DockingProblem
from companion.planner.reference import uniform_basis

MIN_DENSE = 200
MAX_DENSE = 100_000  # a 1 km path needs about 25,000: uniform in s is not uniform in arc
DENSE_RUNG = 1.1  # of the ladder of dense sample counts: at most 10 % more samples
DENSE_SLACK = 1.05  # the coarse steps bound the dense ones only roughly
TOLERANCE = 1e-7  # below this a violation is rounding (metres, m/s, rad): counted as met
# The heading's change between two samples, over their time step, may pass the yaw-rate
# limit by this factor: the rate between samples is not the rate at them. Over the paper
# plan and 200 suite plans the worst was 1.0027; a cusp (the path turning back on itself,
# which the rate at the samples does not see) is thousands of times the limit.
HEADING_STEP_SLACK = 1.05


def _dense_count(needed: float) -> int:
    """The sample count of a dense check: ``needed`` rounded up to a rung of a geometric
    ladder (``MIN_DENSE * DENSE_RUNG ** k``, at most ``MAX_DENSE``), so that the replans of
    one mission, whose paths shorten a little each time, share a few cached bases instead
    of building one for every count."""
    if needed <= MIN_DENSE:
        return MIN_DENSE
    k = math.ceil(math.log(needed / MIN_DENSE) / math.log(DENSE_RUNG) - 1e-9)
    return min(math.ceil(MIN_DENSE * DENSE_RUNG**k - 1e-9), MAX_DENSE)


def _dense(problem: DockingProblem, theta: np.ndarray, profile: ProfileMargins) -> Kinematics:
    """The plan at ``dense_per_m`` samples per metre and 10 per second at the least.

    Uniform in s is not uniform in arc length or time: the sample count is scaled by the
    widest step of a coarser evaluation, and raised once more if a step still exceeds
    either bound (the steps shrink in proportion to the count). The coarse evaluation
    skips the speed profile's repair passes: its arc steps do not depend on the speed, and
    a time step it underestimates is caught by that check."""
    kin = evaluate(problem, uniform_basis(problem.options.nodes, problem.options.harmonics),
                   theta[None], 0, profile=profile)
    n = 0
    for _ in range(3):
        darc, dt = np.diff(kin.arc_m[0]), np.diff(kin.t_s[0])
        over = max(float(darc.max()) * problem.options.dense_per_m, float(dt.max()) * 10.0)
        if n and over <= 1.0:
            break
        n = _dense_count((n or darc.size) * over * DENSE_SLACK)
        kin = evaluate(problem, uniform_basis(n, problem.options.harmonics), theta[None],
                       profile=profile)
    return kin


def heading_step_excess(problem: DockingProblem, kin: Kinematics) -> np.ndarray:
    """How far the heading's change between consecutive samples, over their time step,
    passes ``HEADING_STEP_SLACK`` times the yaw-rate limit (rad/s, (B,), 0 when it does
    not). The yaw rate at the samples misses a cusp: where the path turns back on itself
    the heading flips by half a turn between two samples while the rate on either side is
    zero (a start on the dock axis heading away from the dock, in still water, was planned
    "feasible" that way, reversing at 1.3 m/s)."""
    step = np.abs(np.remainder(np.diff(kin.yaw, axis=1) + np.pi, 2.0 * np.pi) - np.pi)
    rate = step / np.maximum(np.diff(kin.t_s, axis=1), 1e-12)
    limit = HEADING_STEP_SLACK * problem.limits.yaw_rate_max_rad_s
    return np.maximum(rate.max(axis=1) - limit, 0.0)


def dense_check(problem: DockingProblem, theta: np.ndarray, *, profile: ProfileMargins
                ) -> tuple[dict[str, float], Kinematics]:
    """Worst violation of every constraint on the dense resampling, and the samples, with
    the speed profile ``profile``: a result's trajectory is ``result.params`` timed with
    ``result.profile``, the search's candidates are timed with ``SEARCH_PROFILE``."""
    kin = _dense(problem, theta, profile)
    w = worst(hinges(problem, kin, EXACT))
    w["yaw_rate"] = np.maximum(w["yaw_rate"], heading_step_excess(problem, kin))
    return {k: (float(v[0]) if v[0] > TOLERANCE else 0.0) for k, v in w.items()}, kin
