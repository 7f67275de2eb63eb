"""Planner speed: cold and warm solve times on the paper scenario and a seeded suite, and the
default solver against the ``nelder-mead`` baseline.

- cold: ``plan(problem)`` from the scenario's start; the median of ``reps`` identical calls
  (``PAPER_REPS`` on the paper scenario), after one untimed call that pays the first-call
  costs;
- warm: the daemon's replan. The vehicle is ``WARM_OFFSET_S`` along the cold plan: its
  :class:`VehicleStart` is the plan's sample at that time (position, ground velocity, yaw,
  pitch, yaw rate, acceleration), ``problem.with_start(start)``, then
  ``plan(problem2, warm_start=cold)``;
- baseline: the same problems with ``solver="nelder-mead"`` (fewer repetitions: it is slow);
  on the paper scenario also the least budget with which it plans as short as the default
  (:func:`nelder_mead_to_match`), and that run's time;
- off-axis: the default solver with ``[planner].cone_entry = "off-axis"`` (:func:`off_axis`),
  the route into the approach cone that the paper's constraint allows and Nelder-Mead's
  plan flies, on the problems the baseline runs on: its cold time and flight.

Run from the repository root: ``python -m benchmarks.bench_planner [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from benchmarks.stats import summary, timed
from companion.config import Scenario, load_scenario
from companion.planner import PlanResult, VehicleStart, plan, problem_from_scenario
from companion.planner.problem import DockingProblem
from companion.scenarios import suite

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.toml"
WARM_OFFSET_S = 1.5
PAPER_REPS = 21  # the paper's plans take 6-25 ms: more calls make their medians repeat
SUITE_SEED = 7


def replan_start(result: PlanResult, t_s: float = WARM_OFFSET_S) -> VehicleStart:
    """Where the vehicle is ``t_s`` along ``result``: what the daemon would replan from."""
    traj = result.trajectory
    if traj is None:
        raise ValueError("no trajectory to replan from")
    s = traj.sample(t_s)
    pitch = float(np.interp(s.t_s, traj.t_s, traj.pitch_rad))
    return VehicleStart(s.position_ned_m, s.velocity_ned_mps, s.yaw_rad, pitch,
                        s.yaw_rate_rad_s, s.accel_ned_mps2)


def warm_problem(problem: DockingProblem, result: PlanResult,
                 t_s: float = WARM_OFFSET_S) -> DockingProblem:
    return problem.with_start(replan_start(result, t_s))


def off_axis(problem: DockingProblem) -> DockingProblem:
    """``problem`` planned with the route that may enter the approach cone off its axis."""
    return problem.with_options(dataclasses.replace(problem.options, cone_entry="off-axis"))


def measure_problem(problem: DockingProblem, reps: int, baseline_reps: int) -> dict:
    """Cold, warm and baseline figures of one problem (times in seconds); with a baseline,
    the off-axis entry's cold figures too (``reps`` calls)."""
    cold = plan(problem)  # untimed: first-call costs, and the plan the warm start uses
    cold_t = timed(lambda: plan(problem), reps)
    out: dict = {"cold_s": cold_t, "cold_feasible": cold.feasible,
                 "cold_flight_s": cold.flight_time_s}
    if cold.feasible:
        p2 = warm_problem(problem, cold)
        warm = plan(p2, warm_start=cold)
        out["warm_s"] = timed(lambda: plan(p2, warm_start=cold), reps)
        out["warm_feasible"] = warm.feasible
        out["warm_used"] = warm.warm_started
        out["warm_flight_s"] = warm.flight_time_s
    if baseline_reps > 0:
        nm_runs = []
        nm = None
        for _ in range(baseline_reps):
            t0 = time.perf_counter()
            nm = plan(problem, solver="nelder-mead")
            nm_runs.append(time.perf_counter() - t0)
        assert nm is not None
        out["nm_s"] = nm_runs
        out["nm_feasible"] = nm.feasible
        out["nm_flight_s"] = nm.flight_time_s
        off = off_axis(problem)
        entered = plan(off)  # untimed, as the cold plan
        out["off_axis"] = {"cold_s": timed(lambda: plan(off), reps),
                           "feasible": entered.feasible, "flight_s": entered.flight_time_s}
    return out


def nelder_mead_to_match(problem: DockingProblem, flight_s: float, tolerance: float = 0.02
                         ) -> dict | None:
    """The least evaluation budget with which ``nelder-mead`` plans ``problem`` feasible and
    no longer than ``flight_s``, and that run's wall time; None when its full budget does
    not. Bisection over the budget, to ``tolerance`` of it: a run with a smaller budget is
    the start of one with a larger (the same points, stopped sooner)."""
    full = problem.options.max_evaluations

    def run_with(budget: int) -> tuple[bool, float, float]:
        p = problem.with_options(dataclasses.replace(problem.options, max_evaluations=budget))
        t0 = time.perf_counter()
        r = plan(p, solver="nelder-mead")
        return r.feasible and r.flight_time_s <= flight_s, time.perf_counter() - t0, \
            r.flight_time_s

    ok, wall, flight = run_with(full)
    if not ok:
        return None
    lo, hi, best = 0, full, (full, wall, flight)
    while hi - lo > max(1, int(tolerance * hi)):
        mid = (lo + hi) // 2
        ok, wall, flight = run_with(max(mid, 1))
        if ok:
            hi, best = mid, (mid, wall, flight)
        else:
            lo = mid
    return {"evaluations": best[0], "time_s": best[1], "flight_s": best[2]}


def _suite_summary(rows: list[dict]) -> dict:
    med = [float(np.median(r["cold_s"])) for r in rows]
    warm = [float(np.median(r["warm_s"])) for r in rows if "warm_s" in r]
    out = {"count": len(rows), "cold": summary(med),
           "cold_feasible": sum(r["cold_feasible"] for r in rows),
           "warm": summary(warm) if warm else None,
           "warm_feasible": sum(bool(r.get("warm_feasible")) for r in rows),
           "warm_used": sum(bool(r.get("warm_used")) for r in rows),
           # the typical relative spread of one scenario's repetitions: the suite's noise
           "cold_spread": float(np.median([summary(r["cold_s"])["spread"] for r in rows])),
           "warm_spread": float(np.median([summary(r["warm_s"])["spread"] for r in rows
                                           if "warm_s" in r])) if warm else float("nan")}
    nm = [r for r in rows if "nm_s" in r]
    if nm:
        ratio = [float(np.median(r["nm_s"]) / np.median(r["cold_s"])) for r in nm]
        both = [r for r in nm if r["cold_feasible"] and r["nm_feasible"]]
        out["nm_ratio"] = summary(ratio)
        out["nm_feasible"] = sum(r["nm_feasible"] for r in nm)
        out["nm_count"] = len(nm)
        out["flight_diff_s"] = summary([r["cold_flight_s"] - r["nm_flight_s"] for r in both]
                                       ) if both else None
        off = [r for r in nm if r["off_axis"]["feasible"] and r["nm_feasible"]]
        out["off_axis"] = {
            "feasible": sum(r["off_axis"]["feasible"] for r in nm),
            "nm_ratio": summary([float(np.median(r["nm_s"]) / np.median(r["off_axis"]["cold_s"]))
                                 for r in nm]),
            "flight_diff_s": summary([r["off_axis"]["flight_s"] - r["nm_flight_s"]
                                      for r in off]) if off else None}
    return out


def run(quick: bool = False, reps: int = 5, suite_count: int | None = None,
        base: Scenario | None = None) -> dict:
    """Every planner figure, as a dict (see the module docstring)."""
    base = base or load_scenario(PAPER)
    count = suite_count if suite_count is not None else (4 if quick else 20)
    nm_reps = 1 if quick else 3
    paper_reps = reps if quick else max(reps, PAPER_REPS)
    paper = measure_problem(problem_from_scenario(base), paper_reps, nm_reps)
    paper["cold"] = summary(paper["cold_s"])
    if "warm_s" in paper:
        paper["warm"] = summary(paper["warm_s"])
    paper["nm"] = summary(paper["nm_s"])
    paper["off_axis"]["cold"] = summary(paper["off_axis"]["cold_s"])
    if not quick and paper["cold_feasible"]:
        # the baseline's time to a plan as short as the default's (the full run ends shorter)
        paper["nm_match"] = nelder_mead_to_match(problem_from_scenario(base),
                                                 paper["cold_flight_s"])
    rows = [measure_problem(problem_from_scenario(sc), reps, 1 if k < (2 if quick else 10)
                            else 0)
            for k, sc in enumerate(suite(base, count, SUITE_SEED))]
    return {"reps": reps, "paper_reps": paper_reps, "warm_offset_s": WARM_OFFSET_S,
            "suite_seed": SUITE_SEED,
            "paper": paper, "suite": _suite_summary(rows)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    a = p.parse_args(argv)
    print(json.dumps(run(a.quick), indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
