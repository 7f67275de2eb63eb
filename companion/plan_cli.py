"""``companion plan CONFIG [--csv FILE] [--plot FILE.png] [--json] [--solver NAME]``."""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
from pathlib import Path
from typing import Any

from companion.atomic_write import same_file, unusable_output_file, write_all_atomic
from companion.config import SOLVERS
from companion.errors import CompanionError
from companion.planner import CSV_COLUMNS, PlanResult, PlanStatus, plan, problem_from_scenario
from companion.planner.constraints import VIOLATION_UNITS
from sitl_sim.sim_config import load_whole_scenario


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
        "violation_units": {k: VIOLATION_UNITS[k] for k in result.violations},
        "message": result.message,
        # the form of the problem the plan was found in (a retry may change it) and the
        # fractions of the limits its speed profile rides
        "form": None if result.options is None or result.dock is None else {
            "heading": result.options.heading,
            # Nelder-Mead starts from the naive guess: no route (it said "graph")
            "route": None if result.solver == "nelder-mead" else result.options.route,
            "cone_entry": (None if result.solver == "nelder-mead"
                           else result.options.cone_entry),
            "nodes": result.options.nodes,
            "harmonics": result.options.harmonics,
            "approach_speed_mps": num(result.dock.approach_speed_mps),
            "crab_deg": num(math.degrees(result.dock.crab_rad))},
        "profile": None if result.profile is None else {
            "speed": result.profile.speed, "rate": result.profile.rate,
            "accel": result.profile.accel},
    }


def plan_csv(result: PlanResult) -> str:
    """The plan CSV's text (header ``CSV_COLUMNS``), each value the shortest text that
    reads back as the same float64: with 9 significant digits, the surge acceleration
    differenced from the CSV passed its limit by up to 4e-5 on plans that keep to it."""
    if result.trajectory is None:
        raise CompanionError("no trajectory to write")
    buf = io.StringIO()
    buf.write(",".join(CSV_COLUMNS) + "\n")
    for row in result.trajectory.csv_rows().tolist():
        buf.write(",".join(map(repr, row)) + "\n")
    return buf.getvalue()


def _unusable_outputs(ns: argparse.Namespace) -> str:
    """Why ``--csv`` or ``--plot`` cannot be written, before any planning: '' if both can."""
    for opt in ("csv", "plot"):
        out = getattr(ns, opt)
        if out is None:
            continue
        why = unusable_output_file(out, ns.config)
        if not why and opt == "plot" and Path(out).suffix.lower() != ".png":
            why = "want a .png file"
        if why:
            return f"--{opt} {out}: {why}"
    if ns.csv and ns.plot and same_file(ns.csv, ns.plot):
        return f"--csv and --plot name the same file, {ns.plot}"
    return ""


def run(ns: argparse.Namespace) -> int:
    err = sys.stderr
    try:
        sc = load_whole_scenario(ns.config)
    except CompanionError as exc:
        err.write(f"companion plan: {exc}\n")
        return 2
    why = _unusable_outputs(ns)
    if why:
        err.write(f"companion plan: {why}\n")
        return 2
    result = plan(problem_from_scenario(sc), solver=ns.solver)
    if result.status is PlanStatus.BAD_PROBLEM:  # the scenario, not the search: bad input
        err.write(f"companion plan: {ns.config}: [start] and [dock]: {result.message}\n")
        return 2
    outputs: dict[str, tuple[str | Path, bytes]] = {}
    if ns.csv and result.trajectory is not None:
        outputs["--csv"] = (ns.csv, plan_csv(result).encode("utf-8"))
    if ns.plot and result.trajectory is not None:
        from companion.plan_plot import plan_figure_png  # noqa: PLC0415 (slow import)

        outputs["--plot"] = (ns.plot, plan_figure_png(sc, result))
    try:
        write_all_atomic(outputs)  # renamed into place only once both are written
    except OSError as exc:
        err.write(f"companion plan: {exc.strerror or exc}\n")
        return 2
    summary = result_summary(result)
    if ns.json:
        sys.stdout.write(json.dumps(summary, allow_nan=False) + "\n")
    else:
        sys.stdout.write(render(summary) + "\n")
    if not result.feasible:
        unwritten = [o for o, given in (("--csv", ns.csv), ("--plot", ns.plot))
                     if given and o not in outputs]
        note = f" (no trajectory: {' and '.join(unwritten)} not written)" if unwritten else ""
        slow = sc.start.speed_mps < sc.vehicle.surge_min_mps and result.violations.get(
            "surge", 0.0) > 0.0
        if slow:  # the cause, not only what the search could not mend
            note += (f" ([start].speed {sc.start.speed_mps:g} m/s is below [vehicle]."
                     f"surge_min {sc.vehicle.surge_min_mps:g}: no plan starts there)")
        err.write(f"companion plan: no feasible plan: {result.message}{note}\n")
        return 3
    return 0


def render(summary: dict[str, Any]) -> str:
    def figure(key: str, unit: str) -> str:
        return "n/a" if summary[key] is None else f"{summary[key]} {unit}"

    lines = [f"status        {summary['status']}",
             f"flight time   {figure('flight_time_s', 's')}",
             f"path length   {figure('path_length_m', 'm')}",
             f"plan time     {summary['plan_time_s']} s ({summary['solver']}, "
             f"{summary['evaluations']} evaluations)"]
    bad = {k: v for k, v in summary["violations"].items() if v}
    lines.append("violations    " + (", ".join(f"{k} {v:g} {summary['violation_units'][k]}"
                                                for k, v in bad.items()) or "none"))
    return "\n".join(lines)
