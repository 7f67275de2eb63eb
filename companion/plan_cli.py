"""``companion plan CONFIG [--csv FILE] [--plot FILE.png] [--json] [--solver NAME]``."""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from companion.atomic_write import unusable_output_file, write_text_atomic
from companion.config import SOLVERS, load_scenario
from companion.errors import CompanionError
from companion.planner import CSV_COLUMNS, PlanResult, PlanStatus, plan, problem_from_scenario


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", metavar="CONFIG", help="scenario TOML file")
    p.add_argument("--csv", metavar="FILE", help="write the sampled plan as CSV")
    p.add_argument("--plot", metavar="FILE.png", help="write the paper's Figs. 3-5 for the plan")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--solver", choices=SOLVERS, help="override the config's [planner].solver")


def result_summary(result: PlanResult) -> dict[str, Any]:
    """The JSON contract of ``companion plan --json`` (NaN written as null)."""

    def num(x: float) -> float | None:
        return None if not math.isfinite(x) else round(float(x), 6)

    return {
        "status": result.status.value,
        "flight_time_s": num(result.flight_time_s),
        "path_length_m": num(result.path_length_m),
        "plan_time_s": num(result.wall_time_s),
        "solver": result.solver,
        "evaluations": result.evaluations,
        "iterations": result.iterations,
        "cost": num(result.cost),
        "violations": {k: num(v) for k, v in result.violations.items()},
        "message": result.message,
    }


def write_csv_atomic(path: str | Path, result: PlanResult) -> None:
    """The plan CSV (header ``CSV_COLUMNS``), written whole or not at all."""
    if result.trajectory is None:
        raise CompanionError("no trajectory to write")
    buf = io.StringIO()
    buf.write(",".join(CSV_COLUMNS) + "\n")
    np.savetxt(buf, result.trajectory.csv_rows(), delimiter=",", fmt="%.9g")
    write_text_atomic(path, buf.getvalue())


def run(ns: argparse.Namespace) -> int:
    err = sys.stderr
    try:
        sc = load_scenario(ns.config)
    except CompanionError as exc:
        err.write(f"companion plan: {exc}\n")
        return 2
    for opt in ("csv", "plot"):
        out = getattr(ns, opt)
        why = "" if not out else unusable_output_file(out, ns.config)
        if not why and opt == "plot" and out and Path(out).suffix.lower() != ".png":
            why = "want a .png file"
        if why:
            err.write(f"companion plan: --{opt} {out}: {why}\n")
            return 2
    result = plan(problem_from_scenario(sc), solver=ns.solver)
    if result.status is PlanStatus.BAD_PROBLEM:  # the scenario, not the search: bad input
        err.write(f"companion plan: {ns.config}: [start] and [dock]: {result.message}\n")
        return 2
    try:
        if ns.csv and result.trajectory is not None:
            write_csv_atomic(ns.csv, result)
        if ns.plot and result.trajectory is not None:
            from companion.plan_plot import save_plan_figure  # noqa: PLC0415 (slow import)

            save_plan_figure(sc, result, ns.plot)
    except OSError as exc:
        err.write(f"companion plan: cannot write output: {exc}\n")
        return 2
    summary = result_summary(result)
    if ns.json:
        sys.stdout.write(json.dumps(summary, allow_nan=False) + "\n")
    else:
        sys.stdout.write(render(summary) + "\n")
    if not result.feasible:
        err.write(f"companion plan: no feasible plan: {result.message}\n")
        return 3
    return 0


def render(summary: dict[str, Any]) -> str:
    lines = [f"status        {summary['status']}",
             f"flight time   {summary['flight_time_s']} s",
             f"path length   {summary['path_length_m']} m",
             f"plan time     {summary['plan_time_s']} s ({summary['solver']}, "
             f"{summary['evaluations']} evaluations)"]
    bad = {k: v for k, v in summary["violations"].items() if v}
    lines.append("violations    " + (", ".join(f"{k} {v:g}" for k, v in bad.items()) or "none"))
    return "\n".join(lines)
