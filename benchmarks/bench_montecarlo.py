"""Monte Carlo campaign speed.

1. Planner only: all four experiments (standard, 1, 2, 3) of ``--runs`` runs (default 100)
   on the local cores, the wall time against the 30 s goal, and per experiment the success
   rate and the plan time.
2. Closed loop (if this build has it): ``--closed-runs`` runs (default 100) of experiment 1
   flown in lockstep, against the 5 minute goal.

    python benchmarks/bench_montecarlo.py [--runs 100] [--workers N] [--closed-runs 100]
                                          [--seed 0] [--out DIR]

With ``--out`` it also writes the campaign's files and figure there (as the CLI does).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from companion.config import load_scenario  # noqa: E402
from companion.montecarlo import EXPERIMENTS, CampaignSpec, run_campaign, summarise  # noqa: E402
from companion.montecarlo.cli import closed_loop_unavailable  # noqa: E402
from companion.montecarlo.output import FIGURE_PNG, write_campaign  # noqa: E402
from companion.montecarlo.progress import ProgressBar  # noqa: E402
from companion.montecarlo.summary import render_table  # noqa: E402

PLANNER_GOAL_S = 30.0
CLOSED_GOAL_S = 300.0


def campaign(sc, spec: CampaignSpec, workers: int, out: Path | None, tag: str) -> float:
    bar = ProgressBar(sys.stderr)
    t0 = time.perf_counter()
    rows = run_campaign(sc, spec, workers=workers, progress=bar)
    wall = time.perf_counter() - t0
    bar.close()
    summary = summarise(rows)
    print(render_table(summary))
    for exp, s in summary.items():
        if s["failures"]:
            print(f"  failures {exp}: " + ", ".join(f"{k} x{v}" for k, v in
                                                    s["failures"].items()))
    if out is not None:
        d = out / tag
        d.mkdir(parents=True, exist_ok=True)
        write_campaign(d, rows, spec.columns, summary, {"runs": spec.runs, "seed": spec.seed,
                                                        "wall_time_s": wall})
        from companion.montecarlo.plots import save_fig6  # noqa: PLC0415

        save_fig6(rows, d / FIGURE_PNG, title=f"{sc.name}: {spec.runs} runs per experiment")
    return wall


def run(quick: bool = False) -> dict[str, float | str]:
    """Wall times for ``benchmarks.run_all``: all four experiments planner-only, and
    experiment 1 flown in lockstep (quick: 10 runs each instead of 100)."""
    sc = load_scenario(ROOT / "configs" / "paper.toml")
    runs = 10 if quick else 100
    workers = os.cpu_count() or 1
    planner = campaign(sc, CampaignSpec(EXPERIMENTS, runs, 0), workers, None, "planner")
    out: dict[str, float | str] = {
        f"4 x {runs} runs planner-only (s, target 30 for 4 x 100)": planner}
    if not closed_loop_unavailable(udp=False):
        closed = campaign(sc, CampaignSpec(("1",), runs, 0, closed_loop=True), workers, None,
                          "closed_loop")
        out[f"{runs} closed-loop runs (s, target 300 for 100)"] = closed
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "paper.toml"))
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--closed-runs", type=int, default=100)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path)
    ns = ap.parse_args()
    sc = load_scenario(ns.config)
    n = ns.runs * len(EXPERIMENTS)
    print(f"planner only: {len(EXPERIMENTS)} experiments x {ns.runs} runs on {ns.workers} "
          f"workers ({os.cpu_count()} cores)")
    wall = campaign(sc, CampaignSpec(EXPERIMENTS, ns.runs, ns.seed), ns.workers, ns.out,
                    "planner")
    print(f"planner only: {n} runs in {wall:.1f} s ({n / wall:.1f} runs/s); goal "
          f"<= {PLANNER_GOAL_S:.0f} s: {'met' if wall <= PLANNER_GOAL_S else 'NOT met'}")
    why = closed_loop_unavailable(udp=False)
    if why:
        print(f"closed loop: skipped: {why}")
        return 0
    if ns.closed_runs > 0:
        spec = CampaignSpec(("1",), ns.closed_runs, ns.seed, closed_loop=True)
        wall = campaign(sc, spec, ns.workers, ns.out, "closed_loop")
        print(f"closed loop: {ns.closed_runs} runs in {wall:.1f} s; goal "
              f"<= {CLOSED_GOAL_S:.0f} s: {'met' if wall <= CLOSED_GOAL_S else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
