"""Per-experiment statistics of a campaign's rows.

For each metric: the count of finite values, mean, standard deviation (sample, ``ddof=1``;
0 for a single value), median, min and max. ``metrics`` takes each metric over its population
(:data:`POPULATIONS`): the plan's shape (flight time, path length, average speed, terminal
RMSD) over the feasible plans, since an infeasible plan's time means nothing; the violation
percentage and the plan time over every run that was planned (has a trajectory), since a
feasible plan has no violation by definition; the flight's metrics over the flown runs, and
the figures of the crossing (mouth offset, approach angle, entry speed) over the flights
that crossed the mouth plane (docked, missed or collided: a timeout's "offset" is only
where the vehicle was when time ran out, hundreds of metres off on a lost flight).
``metrics_all`` takes every run that has a finite value. Besides: success rate, redraws,
failures counted by cause and the mean violation percentage per constraint (planned runs).
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np

from companion.montecarlo.draws import EXPERIMENTS
from companion.montecarlo.metrics import PLAN_METRICS
from companion.planner import CONSTRAINTS

CLOSED_LOOP_METRICS = ("mouth_offset_m", "approach_angle_deg", "entry_speed_mps", "replans",
                       "flown_rmsd_m", "flown_time_s")
CROSSING_METRICS = ("mouth_offset_m", "approach_angle_deg", "entry_speed_mps")
CROSSED = frozenset({"docked", "missed", "collision"})
ROUNDING = 1e-9  # a std below this share of the mean is the rounding of equal values
POPULATIONS = {"violation_pct": "planned", "plan_time_s": "planned",
               **{m: "crossed" if m in CROSSING_METRICS else "flown"
                  for m in CLOSED_LOOP_METRICS}}  # the rest: "feasible"


def in_population(row: dict[str, Any], metric: str) -> bool:
    """Whether ``row`` counts for ``metric`` (see :data:`POPULATIONS`)."""
    pop = POPULATIONS.get(metric, "feasible")
    if pop == "feasible":
        return bool(row["feasible"])
    if pop == "flown":
        return row.get("outcome", "not_flown") != "not_flown"
    if pop == "crossed":
        return row.get("outcome") in CROSSED
    v = row.get("path_length_m")
    return isinstance(v, float) and math.isfinite(v)


def stats(values: list[float]) -> dict[str, float | int | None]:
    """n, mean, std (ddof=1), median, min, max of the finite values (None when there are
    none)."""
    a = np.array([v for v in values if isinstance(v, int | float) and math.isfinite(v)],
                 dtype=float)
    if a.size == 0:
        return {"n": 0, "mean": None, "std": None, "median": None, "min": None, "max": None}
    return {"n": int(a.size), "mean": float(a.mean()),
            "std": float(a.std(ddof=1)) if a.size > 1 else 0.0,
            "median": float(np.median(a)), "min": float(a.min()), "max": float(a.max())}


def _metric_names(rows: list[dict[str, Any]]) -> tuple[str, ...]:
    extra = tuple(m for m in CLOSED_LOOP_METRICS if rows and m in rows[0])
    return PLAN_METRICS + extra


def summarise(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The summary per experiment present in ``rows``, in the experiments' order."""
    out: dict[str, dict[str, Any]] = {}
    names = _metric_names(rows)
    for exp in EXPERIMENTS:
        group = [r for r in rows if r["experiment"] == exp]
        if not group:
            continue
        ok = [r for r in group if r["success"]]
        fails = Counter(r["failure"] or r["status"] for r in group if not r["success"])
        out[exp] = {
            "runs": len(group),
            "successes": len(ok),
            "success_rate": len(ok) / len(group),
            "feasible_plans": sum(1 for r in group if r["feasible"]),
            "redraws": int(sum(r["redraws"] for r in group)),
            "failures": dict(sorted(fails.items(), key=lambda kv: (-kv[1], kv[0]))),
            "metrics": {m: stats([r[m] for r in group if in_population(r, m)])
                        for m in names},
            "metrics_all": {m: stats([r[m] for r in group]) for m in names},
            "violation_pct_per_constraint": {
                k: stats([r[f"viol_{k}_pct"] for r in group])["mean"] for k in CONSTRAINTS},
        }
    return out


def _closed_loop(summary: dict[str, dict[str, Any]]) -> bool:
    """Whether the campaign flew its plans (its metrics have the flown ones)."""
    return bool(summary) and "flown_rmsd_m" in next(iter(summary.values()))["metrics"]


def render_table(summary: dict[str, dict[str, Any]]) -> str:
    """A plain-text table: one line per experiment, mean +- std of the main metrics."""
    cols = [("flight_time_s", "flight time s"), ("path_length_m", "path m"),
            ("avg_speed_mps", "speed m/s"), ("violation_pct", "viol %"), ("rmsd_m", "RMSD m"),
            ("plan_time_s", "plan s")]
    if _closed_loop(summary):  # what the vehicle flew, as in the markdown table
        cols += [("flown_rmsd_m", "flown RMSD m"), ("mouth_offset_m", "mouth off m")]
    head = f"{'experiment':<10} {'runs':>4} {'success':>8} {'redraws':>7} " + " ".join(
        f"{label:>15}" for _, label in cols)
    lines = [head]
    for exp, s in summary.items():
        cells = []
        for key, _ in cols:
            st = s["metrics"][key]
            cells.append(f"{'-':>15}" if st["mean"] is None
                         else f"{st['mean']:>7.3g} +-{_spread(st):<6.2g}")
        lines.append(f"{exp:<10} {s['runs']:>4} {100 * s['success_rate']:>7.1f}% "
                     f"{s['redraws']:>7} " + " ".join(cells))
    return "\n".join(lines)


def _spread(st: dict[str, Any]) -> float:
    """The std, 0 where it is rounding of equal values (the standard runs' 4.3e-14 m)."""
    return 0.0 if st["std"] <= ROUNDING * max(abs(st["mean"]), 1e-300) else st["std"]


def _cell(st: dict[str, Any], digits: int) -> str:
    if st["mean"] is None:
        return "-"
    return (f"{st['mean']:.{digits}f} ± {st['std']:.{digits}f}, median "
            f"{st['median']:.{digits}f} [{st['min']:.{digits}f}, {st['max']:.{digits}f}]")


def render_markdown(summary: dict[str, dict[str, Any]]) -> str:
    """A markdown table: per experiment, mean ± std, median [min, max] of each metric over
    its population, success rate and redraws; then the failures by cause and the mean
    violation per constraint (over the planned runs), one table each."""
    cols = [("flight_time_s", "flight time (s)", 1), ("path_length_m", "path length (m)", 1),
            ("avg_speed_mps", "avg speed (m/s)", 2), ("violation_pct", "violation (%)", 2),
            ("rmsd_m", "terminal RMSD (m)", 3), ("plan_time_s", "plan time (s)", 2)]
    if _closed_loop(summary):
        cols += [("flown_rmsd_m", "flown vs planned RMSD (m)", 2),
                 ("mouth_offset_m", "mouth offset (m)", 2)]
    head = ["experiment", "runs", "redraws", "feasible", "success", *(c[1] for c in cols)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for exp, s in summary.items():
        cells = [exp, str(s["runs"]), str(s["redraws"]), str(s["feasible_plans"]),
                 f"{100 * s['success_rate']:.0f} %",
                 *(_cell(s["metrics"][k], d) for k, _, d in cols)]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Failures by cause:", "", "| experiment | cause | runs |", "|---|---|---|"]
    for exp, s in summary.items():
        lines += [f"| {exp} | {cause} | {n} |" for cause, n in s["failures"].items()]
        if not s["failures"]:
            lines.append(f"| {exp} | none | 0 |")
    names = list(next(iter(summary.values()))["violation_pct_per_constraint"]) if summary else []
    lines += ["", "Mean violation per constraint, over the planned runs (%):", "",
              "| experiment | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for exp, s in summary.items():
        pct = s["violation_pct_per_constraint"]
        lines.append(f"| {exp} | " + " | ".join(
            "-" if pct[k] is None else f"{pct[k]:.2f}" for k in names) + " |")
    return "\n".join(lines)
