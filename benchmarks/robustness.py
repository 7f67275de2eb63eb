"""Cold-start robustness of the default planner on a seeded suite of random scenarios.

    python -m benchmarks.robustness [--count 200] [--seed 7] [--solver route-refine]
        [--cone-entry axis]

Prints the share of scenarios with a feasible plan, the violated constraints of the rest,
plan times (median, p90, max) and the flight times against the straight-line distance over
the surge limit (a loose lower bound: no current, no detour, no acceleration).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import sys
from pathlib import Path

import numpy as np

from companion.config import CONE_ENTRIES, load_scenario
from companion.planner import plan, problem_from_scenario
from companion.scenarios import suite

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper.toml"


def run(count: int, seed: int, solver: str | None = None, cone_entry: str = "axis"
        ) -> dict[str, object]:
    base = load_scenario(PAPER)
    base = dataclasses.replace(base, planner=dataclasses.replace(base.planner,
                                                                 cone_entry=cone_entry))
    feasible = 0
    times, ratios = [], []
    failed: collections.Counter[str] = collections.Counter()
    for sc in suite(base, count, seed):
        problem = problem_from_scenario(sc)
        result = plan(problem, solver=solver)
        times.append(result.wall_time_s)
        if result.feasible:
            feasible += 1
            bound = problem.straight_distance_m / sc.vehicle.surge_max_mps
            ratios.append(result.flight_time_s / bound)
        else:
            failed.update(result.violated)
    t = np.array(times) * 1e3
    r = np.array(ratios)
    return {
        "count": count, "seed": seed, "feasible": feasible,
        "feasible_rate": feasible / count, "failed_constraints": dict(failed),
        "plan_ms_median": float(np.median(t)), "plan_ms_p90": float(np.percentile(t, 90)),
        "plan_ms_max": float(t.max()),
        "time_over_bound_median": float(np.median(r)),
        "time_over_bound_p90": float(np.percentile(r, 90)),
        "time_over_bound_max": float(r.max()),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--solver", default=None)
    ap.add_argument("--cone-entry", default="axis", choices=CONE_ENTRIES)
    ns = ap.parse_args(argv)
    if ns.count < 1:
        ap.error("--count must be at least 1")
    out = run(ns.count, ns.seed, ns.solver, ns.cone_entry)
    print(f"feasible {out['feasible']}/{out['count']} ({100 * out['feasible_rate']:.1f} %), "
          f"failed constraints {out['failed_constraints'] or 'none'}")
    print(f"plan time ms: median {out['plan_ms_median']:.0f}, p90 {out['plan_ms_p90']:.0f}, "
          f"max {out['plan_ms_max']:.0f}")
    print(f"flight time / (straight distance / surge_max): median "
          f"{out['time_over_bound_median']:.3f}, p90 {out['time_over_bound_p90']:.3f}, "
          f"max {out['time_over_bound_max']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
