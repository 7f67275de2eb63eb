"""Run every benchmark and print one markdown table with the machine's description.

    python -m benchmarks.run_all [--quick] [--out FILE.md] [--only NAMES] [--check-repeat]

``--only`` takes a comma-separated subset of ``BENCHMARKS``. ``--check-repeat`` runs the
selection twice and compares the medians: a figure agrees when the two medians differ by
less than the machine's noise, taken as the larger relative spread (max - min over the
median) of the two runs' repetitions, and at least ``MIN_NOISE``.

The planner and the optimality reference run pinned to one core (``os.sched_setaffinity``)
where the platform allows it; the affinity is restored afterwards, so the emulator, link
and log benchmarks (which run a second process or a writer thread) keep every core.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy

BENCHMARKS = ("planner", "optimality", "emulator", "physics", "link", "log", "daemon",
              "montecarlo")
PINNED = ("planner", "optimality", "physics")
MIN_NOISE = 0.10


@dataclass(frozen=True, slots=True)
class Figure:
    """One row of the table. ``median`` (in ``unit``) and ``spread`` are what a repeat
    check compares; ``text`` is what the table shows."""

    benchmark: str
    name: str
    text: str
    reps: str
    median: float = float("nan")
    spread: float = float("nan")


def _cpu_model() -> str:
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def _blas() -> str:
    try:
        from threadpoolctl import threadpool_info  # noqa: PLC0415

        libs = [f"{i.get('internal_api')} {i.get('version')} ({i.get('num_threads')} threads)"
                for i in threadpool_info() if i.get("user_api") == "blas"]
        if libs:
            return ", ".join(libs)
    except ImportError:
        pass
    try:
        cfg = np.show_config(mode="dicts")
        blas = cfg["Build Dependencies"]["blas"]
        return f"{blas.get('name')} {blas.get('version', '')}".strip()
    except (TypeError, KeyError, AttributeError):
        return "unknown"


def machine() -> dict[str, str]:
    """The machine and software the figures were measured on."""
    out = {"CPU": _cpu_model(), "cores": str(os.cpu_count()),
           "Python": platform.python_version(), "numpy": np.__version__,
           "scipy": scipy.__version__, "BLAS": _blas(), "OS": platform.platform()}
    spec = importlib.util.find_spec("casadi")
    if spec is not None:
        out["casadi"] = importlib.import_module("casadi").__version__
    with contextlib.suppress(OSError):
        out["load average (1 min) at start"] = f"{os.getloadavg()[0]:.2f}"
    return out


@contextlib.contextmanager
def pinned(enabled: bool = True) -> Iterator[str]:
    """Pin this process to one core while inside; yields a description of what was done."""
    if not enabled or not hasattr(os, "sched_setaffinity"):
        yield "not pinned (no sched_setaffinity)"
        return
    before = os.sched_getaffinity(0)
    core = max(before)
    try:
        os.sched_setaffinity(0, {core})
    except OSError as exc:
        yield f"not pinned ({exc})"
        return
    try:
        yield f"pinned to core {core}"
    finally:
        os.sched_setaffinity(0, before)


def _ms(x: float) -> str:
    return f"{1e3 * x:.1f} ms" if x < 10 else f"{x:.1f} s"


def _stat(s: dict) -> str:
    return f"median {_ms(s['median'])}, p90 {_ms(s['p90'])}, max {_ms(s['max'])}"


def planner_figures(r: dict) -> list[Figure]:
    p, s, reps = r["paper"], r["suite"], r["reps"]
    rep = f"{r.get('paper_reps', reps)}"
    out = [Figure("planner", "paper, cold",
                  _stat(p["cold"]) + f" (flight {p['cold_flight_s']:.2f} s)",
                  rep, p["cold"]["median"], p["cold"]["spread"])]
    if "warm" in p:
        used = "warm start kept" if p.get("warm_used") else "warm start fell back to cold"
        out.append(Figure("planner", f"paper, warm replan at +{r['warm_offset_s']} s",
                          _stat(p["warm"]) + f" ({used})", rep, p["warm"]["median"],
                          p["warm"]["spread"]))
    nm = p["nm"]
    out.append(Figure("planner", "paper, nelder-mead baseline",
                      f"{_ms(nm['median'])}: {nm['median'] / p['cold']['median']:.1f}x the "
                      f"default's time; flight {p['nm_flight_s']:.2f} s vs default "
                      f"{p['cold_flight_s']:.2f} s", f"{nm['n']}", nm["median"], nm["spread"]))
    if "nm_match" in p:
        match = p["nm_match"]
        text = ("never as short as the default's plan" if match is None else
                f"{_ms(match['time_s'])} ({match['evaluations']} evaluations) to a feasible "
                f"plan as short as the default's ({match['flight_s']:.2f} s): "
                f"{match['time_s'] / p['cold']['median']:.1f}x the default's time")
        out.append(Figure("planner", "paper, nelder-mead to the default's flight time", text,
                          "1"))
    off = p["off_axis"]
    oc = off["cold"]
    out.append(Figure("planner", "paper, off-axis cone entry, cold",
                      _stat(oc) + f" (flight {off['flight_s']:.2f} s vs nelder-mead "
                      f"{p['nm_flight_s']:.2f} s): nelder-mead takes "
                      f"{nm['median'] / oc['median']:.1f}x its time", rep, oc["median"],
                      oc["spread"]))
    n = s["count"]
    out.append(Figure("planner", f"suite of {n} (seed {r['suite_seed']}), cold",
                      _stat(s["cold"]) + f"; feasible {s['cold_feasible']}/{n}",
                      f"{reps} per scenario", s["cold"]["median"], s["cold_spread"]))
    if s.get("warm"):
        out.append(Figure("planner", f"suite, warm replan at +{r['warm_offset_s']} s",
                          _stat(s["warm"]) + f"; feasible {s['warm_feasible']}, warm start "
                          f"kept on {s['warm_used']}", f"{reps} per scenario",
                          s["warm"]["median"], s["warm_spread"]))
    if "nm_ratio" in s:
        fd = s.get("flight_diff_s")
        diff = (f"; default minus nelder-mead flight: median {fd['median']:+.2f} s, "
                f"max {fd['max']:+.2f} s" if fd else "")
        out.append(Figure("planner", f"suite, nelder-mead on the first {s['nm_count']}",
                          f"time ratio median {s['nm_ratio']['median']:.1f}x, least "
                          f"{s['nm_ratio']['min']:.1f}x; nelder-mead feasible "
                          f"{s['nm_feasible']}/{s['nm_count']}{diff}", "1"))
        so = s["off_axis"]
        od = so["flight_diff_s"]
        diff = (f"; off-axis minus nelder-mead flight: median {od['median']:+.2f} s, "
                f"max {od['max']:+.2f} s" if od else "")
        out.append(Figure("planner", f"suite, off-axis cone entry on the first {s['nm_count']}",
                          f"nelder-mead's time over its time: median "
                          f"{so['nm_ratio']['median']:.1f}x, least {so['nm_ratio']['min']:.1f}x; "
                          f"feasible {so['feasible']}/{s['nm_count']}{diff}",
                          f"{reps} per scenario"))
    return out


def optimality_figures(r: dict) -> list[Figure]:
    from benchmarks.bench_optimality import markdown  # noqa: PLC0415
    from benchmarks.collocation import VARIANTS  # noqa: PLC0415

    rows = []
    p = r["paper"]
    for variant in VARIANTS:
        v = p.get(variant)
        if v is None:
            continue
        gap = v.get("gap", float("nan"))
        rows.append(Figure(
            "optimality", f"paper, {variant}",
            f"IDVD {p['idvd_flight_s']:.2f} s vs optimum {v['ref_flight_s']:.2f} s: gap "
            f"{100 * gap:+.1f} %; solve {_ms(p['idvd_solve_s'])} vs {_ms(v['ref_solve_s'])} "
            f"({v.get('speed_ratio', float('nan')):.1f}x)",
            f"1 (reference), {p.get('idvd_reps', 1)} (IDVD)", gap))
    for s in r["suites"].values():
        rows.append(Figure(
            "optimality", f"suite of {s['count']}, {s['variant']}",
            f"gap median {100 * s['gap']['median']:+.1f} %, worst {100 * s['gap']['max']:+.1f} %"
            f" ({s['compared']} compared, <= 5 % on {s['within_5pct']}); reference / IDVD time"
            f" median {s['speed_ratio']['median']:.1f}x",
            f"1 (reference), {r.get('suite_reps', 1)} per scenario (IDVD)", s["gap"]["median"]))
    rows.append(Figure("optimality", "_table", markdown(r), ""))
    return rows


def emulator_figures(r: dict) -> list[Figure]:
    pace = r["paced"]
    return [Figure("emulator", "paced at 20x", f"achieved {pace['achieved_speedup']:.2f}x "
                   f"({pace['error_percent']:+.2f} %) over {pace['wall_s']:.0f} wall s", "1"),
            Figure("emulator", "free-running real-time factor",
                   f"{r['real_time_factor']:.0f}x (sim {r['free_run']['sim_s']:.0f} s, "
                   "process start-up included)", f"{r['free_reps']}", r["real_time_factor"],
                   r["spread"])]


def physics_figures(r: dict) -> list[Figure]:
    return [Figure("physics", "VehicleSim.step", f"{r['us_per_step']:.1f} us/step, real-time "
                   f"factor {r['real_time_factor']:.0f}x ({r['sim_s']:.0f} sim s)",
                   f"{r['reps']}", r["wall_s"], r["spread"])]


def link_figures(r: dict) -> list[Figure]:
    return [Figure("link", "telemetry decode", f"{r['frames_per_s']:,.0f} frames/s; garbage "
                   f"{r['garbage_per_s']:,.0f} datagrams/s", f"{r['reps']}",
                   r["frames_per_s"], r["spread"])]


def log_figures(r: dict) -> list[Figure]:
    c, v = r["cpu"], r["review"]
    return [Figure("log", "logging CPU at 50 Hz", f"{c['logging_pct']:.2f} % of one core "
                   f"({c['us_per_message']:.1f} us/message)", "1", c["logging_pct"]),
            Figure("log", f"review of a {60 * v['hours']:.0f} min session",
                   f"{v['total_s']:.2f} s ({v['messages']} messages, {v['size_mb']:.1f} MB)",
                   "1", v["total_s"]),
            Figure("log", f"review --csv of the {60 * v['hours']:.0f} min session",
                   f"{v['csv_s']:.2f} s, peak memory {v['csv_peak_mb']:.0f} MB (exit "
                   f"{v['csv_exit']})", "1", v["csv_s"])]


def _generic_figures(name: str, r: dict) -> list[Figure]:
    """One row a figure of the daemon's and the campaigns' benchmarks: a value measured
    once, or a :func:`benchmarks.stats.summary` of several runs (its median and spread);
    the median is what a repeat check compares."""
    out = []
    for k, v in r.items():
        if isinstance(v, dict) and "median" in v:
            text = f"median {v['median']:.4g} (min {v['min']:.4g}, max {v['max']:.4g})" if (
                v["n"] > 1) else f"{v['median']:.4g}"
            out.append(Figure(name, k, text, str(v["n"]), median=v["median"],
                              spread=v["spread"] if v["n"] > 1 else float("nan")))
        elif not isinstance(v, dict | list):
            out.append(Figure(name, k, f"{v:.4g}" if isinstance(v, float) else str(v), "1",
                              median=float(v) if isinstance(v, float) else float("nan")))
    return out


def _optional(name: str) -> Callable[[bool], dict] | None:
    mod = f"benchmarks.bench_{name}"
    if importlib.util.find_spec(mod) is None:
        return None
    m = importlib.import_module(mod)
    return getattr(m, "run", None)


def run_benchmark(name: str, quick: bool) -> list[Figure]:
    """One benchmark's figures; failures and missing modules become a row, never a crash."""
    t0 = time.perf_counter()
    try:
        if name == "optimality" and importlib.util.find_spec("casadi") is None:
            return [Figure(name, "-", "not available (pip install '.[bench]' for casadi)", "")]
        if name in ("daemon", "montecarlo"):
            fn = _optional(name)
            if fn is None:
                return [Figure(name, "-", "not available", "")]
            return _generic_figures(name, fn(quick))
        mod = importlib.import_module(f"benchmarks.bench_{name}")
        with pinned(name in PINNED) as how:
            res = mod.run(quick)
        figs = {"planner": planner_figures, "optimality": optimality_figures,
                "emulator": emulator_figures, "physics": physics_figures,
                "link": link_figures, "log": log_figures}[name](res)
        if name in PINNED:
            figs.append(Figure(name, "_note", how, ""))
        return figs
    except Exception as exc:  # a benchmark that breaks is reported, the others still run
        return [Figure(name, "-", f"failed: {type(exc).__name__}: {exc}", "")]
    finally:
        sys.stderr.write(f"[run_all] {name}: {time.perf_counter() - t0:.1f} s\n")


def table(figs: list[Figure], info: dict[str, str], quick: bool) -> str:
    lines = ["## Benchmark results", "", "Machine: " + "; ".join(f"{k} {v}" for k, v in
                                                               info.items()), ""]
    lines.append(f"Mode: {'quick' if quick else 'full'}; generated "
                 f"{time.strftime('%Y-%m-%d %H:%M')}.")
    notes = [f"{f.benchmark}: {f.text}" for f in figs if f.name == "_note"]
    if notes:
        lines.append("Core pinning: " + "; ".join(notes) + ".")
    lines += ["", "| benchmark | figure | result | repetitions | spread |",
              "|---|---|---|---|---|"]
    for f in figs:
        if f.name.startswith("_"):
            continue
        spread = f"{100 * f.spread:.0f} %" if math.isfinite(f.spread) else ""
        lines.append(f"| {f.benchmark} | {f.name} | {f.text} | {f.reps} | {spread} |")
    extra = [f.text for f in figs if f.name == "_table"]
    if extra:
        lines += ["", "### Optimality", "", *extra]
    return "\n".join(lines) + "\n"


def compare_runs(a: list[Figure], b: list[Figure]) -> tuple[str, bool]:
    """Markdown comparison of two runs' medians; True when every figure agrees."""
    lines = ["| benchmark | figure | run 1 | run 2 | difference | noise | agree |",
             "|---|---|---|---|---|---|---|"]
    ok = True
    second = {(f.benchmark, f.name): f for f in b}
    for f in a:
        g = second.get((f.benchmark, f.name))
        if g is None or not (math.isfinite(f.median) and math.isfinite(g.median)):
            continue
        diff = abs(g.median - f.median) / max(abs(f.median), 1e-12)
        spreads = [s for s in (f.spread, g.spread) if math.isfinite(s)]
        noise = max([MIN_NOISE, *spreads])
        agree = diff <= noise
        ok &= agree
        lines.append(f"| {f.benchmark} | {f.name} | {f.median:.4g} | {g.median:.4g} "
                     f"| {100 * diff:.1f} % | {100 * noise:.0f} % | {'yes' if agree else 'NO'} |")
    return "\n".join(lines) + "\n", ok


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small inputs, minutes not tens")
    ap.add_argument("--out", type=Path, help="also write the markdown to this file")
    ap.add_argument("--only", default="", help="comma-separated subset of: "
                    + ",".join(BENCHMARKS))
    ap.add_argument("--check-repeat", action="store_true",
                    help="run twice and compare the medians")
    a = ap.parse_args(argv)
    names = [n.strip() for n in a.only.split(",") if n.strip()] or list(BENCHMARKS)
    bad = [n for n in names if n not in BENCHMARKS]
    if bad:
        ap.error(f"--only: unknown benchmark {bad[0]!r} (choose from {', '.join(BENCHMARKS)})")
    if a.out is not None and not a.out.parent.is_dir():
        ap.error(f"--out: directory {a.out.parent} does not exist")
    info = machine()
    figs = [f for n in names for f in run_benchmark(n, a.quick)]
    text = table(figs, info, a.quick)
    ok = True
    if a.check_repeat:
        figs2 = [f for n in names for f in run_benchmark(n, a.quick)]
        cmp_text, ok = compare_runs(figs, figs2)
        text += ("\n### Repeatability (two runs)\n\n" + cmp_text
                 + f"\nAll medians agree within the noise: {'yes' if ok else 'no'}.\n")
    print(text)
    if a.out is not None:
        a.out.write_text(text)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
