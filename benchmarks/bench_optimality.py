"""How close to time-optimal the IDVD plans are, against a minimum-time reference.

The flight-time gap to the reference of :mod:`benchmarks.collocation` (CasADi + IPOPT), and
the solve times of both.

For each problem: the IDVD plan (default solver, cold; its time is the median of ``reps``
calls after the first, untimed one: 21 on the paper scenario and 5 on each suite scenario,
as the planner's own rows time it; 5 and 3 until 2026-12-17, when one run timed the same
paper plan at 6.6 ms in its planner rows and 9.9 ms here, a 5-call median caught in a slow
second of this shared machine), then the reference solved twice, from
the IDVD plan and from the planner's coarse route; the optimum is the better of the
successful solves (IPOPT finds local optima), and the reported reference solve time is that
of the faster of the solves that found it (within ``SAME_OPTIMUM``). Gap = IDVD flight time
/ optimum - 1.

Run from the repository root: ``python -m benchmarks.bench_optimality [--quick]``
(needs ``pip install '.[bench]'``).
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import statistics
import sys

import numpy as np

from benchmarks.bench_planner import PAPER, PAPER_REPS, SUITE_SEED
from benchmarks.collocation import (
    INTERVALS,
    VARIANTS,
    CollocationResult,
    check_solution,
    solve_min_time,
)
from benchmarks.stats import summary, timed
from companion.config import Scenario, load_scenario
from companion.planner import plan, problem_from_scenario
from companion.planner.problem import DockingProblem
from companion.planner.result import Trajectory
from companion.scenarios import suite


def _best(runs: list[CollocationResult]) -> CollocationResult | None:
    """The fastest converged solve. Between its nodes a solution may cut a sphere's surface
    by a little (reported as ``no_fly`` of its check, in metres): it is kept, which makes the
    reference a little less constrained, so still a lower bound."""
    ok = [r for r in runs if r.success]
    return min(ok, key=lambda r: r.flight_time_s) if ok else None


SAME_OPTIMUM = 1e-3  # relative: two solves this close in flight time found the same optimum


def _timing(runs: list[CollocationResult], best: CollocationResult | None
            ) -> CollocationResult | None:
    """The solve whose time is the reference's: the fastest of those that found the kept
    optimum. Started from the IDVD plan, IPOPT took 8-18 s on some suite problems that it
    solved in 0.2-0.3 s to the same optimum from the coarse route."""
    if best is None:
        return None
    same = [r for r in runs if r.success and
            r.flight_time_s <= best.flight_time_s * (1.0 + SAME_OPTIMUM)]
    return min(same, key=lambda r: r.solve_time_s)


def _reference(problem: DockingProblem, variant: str, idvd: Trajectory | None, intervals: int
               ) -> tuple[list[CollocationResult], CollocationResult | None, CollocationResult]:
    """The reference solved from the IDVD plan (when there is one) and from the coarse
    route: the solves, the kept optimum (None when neither converged) and the solve whose
    time is the reference's."""
    runs = [] if idvd is None else [solve_min_time(problem, variant, idvd, intervals=intervals)]
    runs.append(solve_min_time(problem, variant, None, intervals=intervals))
    best = _best(runs)
    return runs, best, _timing(runs, best) or runs[0]


def compare(problem: DockingProblem, variants: tuple[str, ...] = VARIANTS, reps: int = 1,
            intervals: int = INTERVALS) -> dict:
    """IDVD against the reference on one problem: one dict per variant."""
    idvd = plan(problem)
    t_idvd = statistics.median(timed(lambda: plan(problem), reps)) if reps > 1 else (
        idvd.wall_time_s)
    out: dict = {"idvd_feasible": idvd.feasible, "idvd_flight_s": idvd.flight_time_s,
                 "idvd_solve_s": t_idvd, "idvd_reps": max(reps, 1)}
    for variant in variants:
        runs, best, timing = _reference(problem, variant, idvd.trajectory, intervals)
        from_idvd = runs[0] if idvd.trajectory is not None else None
        row = {"ref_success": best is not None,
               "ref_flight_s": best.flight_time_s if best else float("nan"),
               "ref_solve_s": timing.solve_time_s, "ref_iterations": timing.iterations,
               "ref_from": ("idvd" if best is from_idvd else "route") if best else "",
               "ref_flights_s": [r.flight_time_s if r.success else float("nan")
                                 for r in runs]}
        if best is not None:
            row["ref_check"] = check_solution(problem, best)
            if idvd.feasible:
                row["gap"] = idvd.flight_time_s / best.flight_time_s - 1.0
                row["speed_ratio"] = timing.solve_time_s / t_idvd
        out[variant] = row
    return out


SUITE_VARIANTS = ("matched", "body-axis", "idvd-kinematics")
# timed calls per suite scenario; the first call of a scenario, which builds the bases of
# its dense check, is untimed (alone, it took 1-15 % longer, one 75 %)
SUITE_REPS = 5


def _suite_summary(rows: list[dict], variant: str, count: int) -> dict:
    got = [r[variant] for r in rows]
    gaps = [g["gap"] for g in got if "gap" in g]
    return {
        "variant": variant, "count": count, "seed": SUITE_SEED,
        "compared": len(gaps),
        "idvd_infeasible": sum(not r["idvd_feasible"] for r in rows),
        "ref_failed": sum(not g["ref_success"] for g in got),
        "gap": summary(gaps),
        "speed_ratio": summary([g["speed_ratio"] for g in got if "speed_ratio" in g]),
        "idvd_solve_s": summary([r["idvd_solve_s"] for r in rows]),
        "ref_solve_s": summary([g["ref_solve_s"] for g in got]),
        "within_5pct": sum(x <= 0.05 for x in gaps),
        "within_2pct": sum(x <= 0.02 for x in gaps),
        "worst_cut_m": max((g["ref_check"]["no_fly"] for g in got if "ref_check" in g),
                           default=float("nan")),
        "worst_cone_m": max((g["ref_check"].get("cone", 0.0) for g in got if "ref_check" in g),
                            default=float("nan")),
    }


def run(quick: bool = False, suite_count: int | None = None, base: Scenario | None = None,
        reps: int | None = None) -> dict:
    """The paper scenario against every variant (the IDVD plan timed ``reps`` times:
    ``PAPER_REPS``, 5 with ``quick``), the suite against ``SUITE_VARIANTS``: ``suite`` is the
    matched summary, ``suites`` has one per variant."""
    base = base or load_scenario(PAPER)
    count = suite_count if suite_count is not None else (3 if quick else 20)
    paper_reps = reps if reps is not None else (5 if quick else PAPER_REPS)
    paper = compare(problem_from_scenario(base), VARIANTS, paper_reps)
    rows = [compare(problem_from_scenario(sc), SUITE_VARIANTS, SUITE_REPS)
            for sc in suite(base, count, SUITE_SEED)]
    suites = {v: _suite_summary(rows, v, count) for v in SUITE_VARIANTS}
    return {"paper": paper, "suite": suites["matched"], "suites": suites,
            "suite_reps": SUITE_REPS}


MESH_VARIANTS = ("matched", "idvd-kinematics")


def mesh_study(problem: DockingProblem, intervals: tuple[int, ...],
               variants: tuple[str, ...] = MESH_VARIANTS) -> list[dict]:
    """The reference's optimum and solve time on ``problem`` at each number of shooting
    intervals: how far the table's figure (``INTERVALS``) is from another mesh's. With piecewise-
    constant controls a finer mesh has more freedom (the optimum falls towards the
    continuous one), and between nodes a path cuts the cone and the spheres less."""
    idvd = plan(problem)
    rows = []
    for variant in variants:
        for n in intervals:
            _, best, timing = _reference(problem, variant, idvd.trajectory, n)
            check = check_solution(problem, best) if best is not None else {}
            rows.append({"variant": variant, "intervals": n, "success": best is not None,
                         "optimum_s": best.flight_time_s if best else float("nan"),
                         "solve_s": timing.solve_time_s, "iterations": timing.iterations,
                         "idvd_flight_s": idvd.flight_time_s,
                         "cone_m": check.get("cone", float("nan")),
                         "no_fly_m": check.get("no_fly", float("nan"))})
    return rows


def mesh_markdown(rows: list[dict]) -> str:
    """The mesh study's table: each optimum also against the finest mesh's."""
    lines = ["| reference | intervals | optimum | against the finest | IDVD gap | solve "
             "| IPOPT iterations | cone cut between nodes | sphere cut |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        same = [x for x in rows if x["variant"] == r["variant"] and x["success"]]
        finest = max(same, key=lambda x: x["intervals"])["optimum_s"] if same else float("nan")
        lines.append(
            f"| {r['variant']} | {r['intervals']} | {r['optimum_s']:.3f} s "
            f"| {_pct(r['optimum_s'] / finest - 1.0, 2)} "
            f"| {_pct(r['idvd_flight_s'] / r['optimum_s'] - 1.0, 2)} | {r['solve_s']:.2f} s "
            f"| {r['iterations']} | {r['cone_m']:.3f} m | {100 * r['no_fly_m']:.1f} cm |")
    return "\n".join(lines)


def _pct(x: float, digits: int = 1) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:+.{digits}f} %"


def markdown(res: dict) -> str:
    """The optimality table (markdown)."""
    p = res["paper"]
    lines = ["| problem | IDVD flight | reference optimum | gap | IDVD solve | reference solve "
             "| reference / IDVD time |", "|---|---|---|---|---|---|---|"]
    for v in VARIANTS:
        row = p.get(v)
        if row is None:
            continue
        lines.append(
            f"| paper, {v} | {p['idvd_flight_s']:.2f} s | {row['ref_flight_s']:.2f} s "
            f"| {_pct(row.get('gap', float('nan')))} | {1e3 * p['idvd_solve_s']:.0f} ms "
            f"| {row['ref_solve_s']:.2f} s | {row.get('speed_ratio', float('nan')):.1f}x |")
    for s in res["suites"].values():
        g, r = s["gap"], s["speed_ratio"]
        lines.append(
            f"| suite of {s['count']} (seed {s['seed']}), {s['variant']}: median / worst "
            f"| | | {_pct(g['median'])} / {_pct(g['max'])} "
            f"| {1e3 * s['idvd_solve_s']['median']:.0f} ms median "
            f"| {s['ref_solve_s']['median']:.2f} s median "
            f"| {r['median']:.1f}x median, {r['min']:.1f}x least |")
    lines.append("")
    for s in res["suites"].values():
        lines.append(
            f"Suite, {s['variant']}: {s['compared']} compared; IDVD infeasible on "
            f"{s['idvd_infeasible']}, reference failed on {s['ref_failed']}; gap <= 5 % on "
            f"{s['within_5pct']}, <= 2 % on {s['within_2pct']}; between its nodes the "
            f"reference's paths cut a grown sphere by at most {100 * s['worst_cut_m']:.1f} cm "
            f"and the approach cone by at most {s['worst_cone_m']:.2f} m.")
    return "\n".join(lines)


def _intervals(ap: argparse.ArgumentParser, text: str) -> tuple[int, ...]:
    try:
        got = tuple(int(x) for x in text.split(","))
    except ValueError:
        ap.error(f"--mesh {text!r}: want whole numbers separated by commas, e.g. 40,80,160")
    if not got or min(got) < 2:
        ap.error(f"--mesh {text!r}: every number of intervals must be at least 2")
    return got


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--suite", type=int, default=None, help="suite size (default 20)")
    ap.add_argument("--mesh", metavar="N,N,...", default=None,
                    help="instead of the table: the paper scenario's reference at these "
                         "numbers of shooting intervals (e.g. 40,80,160,240)")
    a = ap.parse_args(argv)
    if a.suite is not None and a.suite < 0:
        ap.error("--suite must be >= 0")
    mesh = _intervals(ap, a.mesh) if a.mesh is not None else None
    if importlib.util.find_spec("casadi") is None:
        print("bench_optimality: the reference needs CasADi: pip install '.[bench]'",
              file=sys.stderr)
        return 2
    if mesh is not None:
        print(mesh_markdown(mesh_study(problem_from_scenario(load_scenario(PAPER)), mesh)))
        return 0
    res = run(a.quick, a.suite)
    print(markdown(res))
    worst = max((v for v in res["paper"]["matched"].get("ref_check", {}).values()),
                default=float("nan"))
    print(f"\npaper, matched: worst residual of the reference's own constraints "
          f"{worst:.2e} (dense re-integration); flights from each start "
          f"{np.round(res['paper']['matched']['ref_flights_s'], 2).tolist()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
