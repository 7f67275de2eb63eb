"""Replans along the plans of a seeded suite, as the daemon makes them.

    python -m benchmarks.replans [--count 100] [--seed 7] [--at 5 15 30]

Each scenario is planned cold; then, ``at`` seconds along its plan (while at least
``MIN_LEFT_S`` of it is left), the vehicle's start is the plan's sample there (position,
ground velocity, heading, pitch, yaw rate, acceleration) and the problem is planned again
with the plan as its warm start. Printed: how many replans are feasible and how many kept
their warm start; the jump in heading rate where the replan takes over (its first sample
against the plan's at that time: what the vehicle is asked to change at once); and each
replan's arrival time (``at`` plus its flight time) against the plan it replaces.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.bench_planner import warm_problem
from companion.config import load_scenario
from companion.planner import plan, problem_from_scenario
from companion.scenarios import suite

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper.toml"
MIN_LEFT_S = 15.0


def run(count: int, seed: int, at_s: tuple[float, ...] = (5.0, 15.0, 30.0)) -> dict[str, object]:
    base = load_scenario(PAPER)
    replans = feasible = kept = 0
    jumps, late, times = [], [], []
    for sc in suite(base, count, seed):
        problem = problem_from_scenario(sc)
        first = plan(problem)
        if not first.feasible or first.trajectory is None:
            continue
        tr = first.trajectory
        for t in at_s:
            if t > tr.duration_s - MIN_LEFT_S:
                continue
            p2 = warm_problem(problem, first, t)
            t0 = time.perf_counter()
            again = plan(p2, warm_start=first)
            times.append(time.perf_counter() - t0)
            replans += 1
            kept += again.warm_started
            if not again.feasible or again.trajectory is None:
                continue
            feasible += 1
            before = float(np.interp(t, tr.t_s, tr.yaw_rate_rad_s))
            jumps.append(abs(float(again.trajectory.yaw_rate_rad_s[0]) - before))
            late.append((t + again.flight_time_s) / first.flight_time_s - 1.0)
    j, d, ms = _spread(np.degrees(jumps)), _spread(100.0 * np.array(late)), _spread(
        1e3 * np.array(times))
    return {
        "count": count, "seed": seed, "replans": replans, "feasible": feasible,
        "warm_kept": kept,
        "jump_deg_s_median": j[0], "jump_deg_s_p90": j[1], "jump_deg_s_max": j[2],
        "arrival_pct_median": d[0], "arrival_pct_p90": d[1], "arrival_pct_max": d[2],
        "arrival_over_5pct": int((100.0 * np.array(late) > 5.0).sum()),
        "plan_ms_median": ms[0], "plan_ms_p90": ms[1],
    }


def _spread(x: np.ndarray) -> tuple[float, float, float]:
    """Median, p90 and max (NaN for no values)."""
    if x.size == 0:
        return math.nan, math.nan, math.nan
    return float(np.median(x)), float(np.percentile(x, 90)), float(x.max())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=100)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--at", type=float, nargs="+", default=[5.0, 15.0, 30.0])
    ns = ap.parse_args(argv)
    if ns.count < 1 or any(not math.isfinite(t) or t < 0.0 for t in ns.at):
        ap.error("--count must be >= 1 and every --at a time >= 0 s")
    out = run(ns.count, ns.seed, tuple(ns.at))
    if not out["replans"]:
        print("no replans: every plan is shorter than the times asked for")
        return 0
    print(f"replans {out['replans']}: feasible {out['feasible']}, warm start kept on "
          f"{out['warm_kept']}")
    print(f"heading-rate jump at the switch, deg/s: median {out['jump_deg_s_median']:.2f}, "
          f"p90 {out['jump_deg_s_p90']:.2f}, max {out['jump_deg_s_max']:.2f}")
    print(f"arrival against the plan replaced, %: median {out['arrival_pct_median']:+.2f}, "
          f"p90 {out['arrival_pct_p90']:+.2f}, max {out['arrival_pct_max']:+.1f}; later by "
          f"more than 5 %: {out['arrival_over_5pct']}")
    print(f"replan time ms: median {out['plan_ms_median']:.1f}, p90 {out['plan_ms_p90']:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
