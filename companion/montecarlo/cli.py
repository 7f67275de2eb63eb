"""``companion montecarlo CONFIG --experiment {standard,1,2,3,all} --runs N [--seed S]
[--workers N] [--closed-loop [--udp]] [--solver NAME] [--dask ADDRESS] [--out DIR]``.

Writes ``rows.csv``, ``rows.json``, ``summary.json``, ``summary.md`` and ``fig6.png`` into
``--out`` and prints the summary table. Exit codes: 0 the campaign ran (whatever its success rate),
2 bad input (the emulator's ``[sim]`` included) or an unavailable mode (one line on
stderr).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from collections.abc import Callable
from contextlib import suppress
from pathlib import Path
from typing import Any

from companion.config import SOLVERS
from companion.daemon import check_companion_files
from companion.errors import CompanionError
from companion.montecarlo.campaign import CampaignSpec, run_campaign
from companion.montecarlo.draws import EXPERIMENTS
from companion.montecarlo.output import (
    FIGURE_PNG,
    CampaignWriteError,
    unusable_campaign_folder,
    write_campaign,
)
from companion.montecarlo.progress import ProgressBar
from companion.montecarlo.summary import render_markdown, render_table, summarise
from sitl_sim.parts import check_emulator_files
from sitl_sim.sim_config import load_whole_scenario, sim_config_of

PROG = "companion montecarlo"


def _count(low: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {value}")
        return value

    return parse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", metavar="CONFIG", help="scenario TOML file (the nominal case)")
    p.add_argument("--experiment", choices=(*EXPERIMENTS, "all"), default="all",
                   help="which experiment (planner.md, Monte Carlo); default all")
    p.add_argument("--runs", type=_count(1), default=100, help="runs per experiment (100)")
    p.add_argument("--seed", type=_count(0), default=0, help="campaign seed (0)")
    p.add_argument("--workers", type=_count(1), default=None,
                   help="local worker processes (default: the core count; 1 with --udp)")
    p.add_argument("--closed-loop", action="store_true",
                   help="fly every plan: emulator and guidance in lockstep in one process")
    p.add_argument("--udp", action="store_true",
                   help="with --closed-loop: the real two-process loop over 127.0.0.1")
    p.add_argument("--solver", choices=SOLVERS, help="override the config's [planner].solver")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="run on a Dask distributed scheduler (needs the 'dask' extra)")
    p.add_argument("--out", metavar="DIR", default="montecarlo-out",
                   help="output folder (created if missing; default montecarlo-out)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def closed_loop_unavailable(udp: bool) -> str:
    """Why the closed loop cannot run in this build ('' when it can)."""
    if importlib.util.find_spec("companion.guidance") is None or importlib.util.find_spec(
            "companion.montecarlo.closed_loop") is None:
        return "--closed-loop is not available yet (the companion's guidance is not built)"
    if udp:
        from companion.montecarlo.closed_loop import udp_unavailable  # noqa: PLC0415

        return udp_unavailable()
    return ""


def _check(ns: argparse.Namespace) -> str:
    if ns.udp and not ns.closed_loop:
        return "--udp needs --closed-loop"
    if ns.closed_loop:
        why = closed_loop_unavailable(ns.udp)
        if why:
            return why
    if ns.dask is not None and not ns.dask.strip():  # it ran locally, as if not given
        return "--dask '': is empty, want a scheduler address (HOST:PORT)"
    if ns.dask and importlib.util.find_spec("distributed") is None:
        return "--dask needs the optional extra: pip install 'idvd-companion[dask]'"
    why = unusable_campaign_folder(ns.out, ns.config)
    return f"--out {ns.out}: {why}" if why else ""


def _runs(n: int) -> str:
    return f"{n} run{'' if n == 1 else 's'}"


def _workers(ns: argparse.Namespace) -> int | None:
    """The local workers: as given; else one for ``--udp`` (each run is two processes paced
    in real time, and two runs at once on 2 cores struck the funnel once under load), else
    the core count (None)."""
    if ns.workers is not None:
        return int(ns.workers)
    return 1 if ns.udp else None


def run(ns: argparse.Namespace) -> int:
    err = sys.stderr
    try:
        sc = load_whole_scenario(ns.config)
    except CompanionError as exc:
        err.write(f"{PROG}: {exc}\n")
        return 2
    why = _check(ns)
    if why:
        err.write(f"{PROG}: {why}\n")
        return 2
    if ns.closed_loop:  # the files [sim] names, before the first run reads them
        try:
            check_emulator_files(sc, sim_config_of(sc))
            if ns.udp:  # each run starts the daemon too, which reads the companion's key
                check_companion_files(sc)
        except CompanionError as exc:
            err.write(f"{PROG}: {exc}\n")
            return 2
    experiments = EXPERIMENTS if ns.experiment == "all" else (ns.experiment,)
    spec = CampaignSpec(experiments=experiments, runs=ns.runs, seed=ns.seed,
                        solver=ns.solver, closed_loop=ns.closed_loop, udp=ns.udp)
    bar = None if ns.no_progress else ProgressBar(err)
    out = Path(ns.out)
    made = [q for q in (out, *out.parents) if not q.exists()]  # the folders mkdir makes
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        err.write(f"{PROG}: --out {ns.out}: cannot create the folder ({exc.strerror})\n")
        return 2
    t0 = time.perf_counter()
    try:
        rows = run_campaign(sc, spec, workers=_workers(ns), dask_address=ns.dask, progress=bar)
    except (CompanionError, KeyboardInterrupt) as exc:
        if bar:
            bar.close()
        with suppress(OSError):  # nothing was written: leave no folder it made behind
            for q in made:  # the leaf first
                q.rmdir()
        if isinstance(exc, KeyboardInterrupt):
            raise  # companion.cli's: "interrupted", 130
        err.write(f"{PROG}: {exc}\n")
        return 2
    if bar:
        bar.close()
    wall = time.perf_counter() - t0
    summary = summarise(rows)
    meta = {"scenario": sc.name, "config": os.fspath(ns.config), "experiments": experiments,
            "runs": ns.runs, "seed": ns.seed, "solver": ns.solver or sc.planner.solver,
            "closed_loop": ns.closed_loop, "udp": ns.udp,
            "workers": _workers(ns) or os.cpu_count(), "dask": ns.dask, "wall_time_s": wall}
    written: list[Path] = []
    try:
        return _write(ns, out, written, name=sc.name, rows=rows, spec=spec, summary=summary,
                      meta=meta, wall=wall)
    except KeyboardInterrupt:
        # the runs are done: the files written are kept, each whole (hours of runs are not
        # thrown away), and the line says which; none written, the folder made goes too
        if bar:
            bar.close()
        kept = ", ".join(str(p) for p in written)
        err.write(f"{PROG}: interrupted while writing the campaign's files: "
                  + (f"kept {kept} (each whole)\n" if written else "none written\n"))
        if not written:
            with suppress(OSError):
                for q in made:
                    q.rmdir()
        raise


def _write(ns: argparse.Namespace, out: Path, written: list[Path], *, name: str,
           rows: list[dict[str, Any]], spec: CampaignSpec, summary: dict[str, Any],
           meta: dict[str, Any], wall: float) -> int:
    """The campaign's files, its table and its last line; each file written is appended to
    ``written``."""
    err = sys.stderr
    try:
        paths = write_campaign(out, rows, spec.columns, summary, meta,
                               markdown=render_markdown(summary), written=written)
    except CampaignWriteError as exc:
        err.write(f"{PROG}: --out {ns.out}: {exc}\n")
        return 2
    from companion.montecarlo.plots import save_fig6  # noqa: PLC0415 (slow import)

    try:
        save_fig6(rows, out / FIGURE_PNG, title=f"{name}: {_runs(ns.runs)} per experiment"
                  f"{' (closed loop)' if ns.closed_loop else ''}")
    except OSError as exc:
        lost = CampaignWriteError(out / FIGURE_PNG, exc, list(paths.values()))
        err.write(f"{PROG}: --out {ns.out}: {lost}\n")
        return 2
    written.append(out / FIGURE_PNG)
    sys.stdout.write(render_table(summary) + "\n")
    for exp, s in summary.items():
        if s["failures"]:
            causes = ", ".join(f"{k} x{v}" for k, v in s["failures"].items())
            sys.stdout.write(f"failures {exp}: {causes}\n")
    wrote = ", ".join(str(p) for p in [*paths.values(), out / FIGURE_PNG])
    sys.stdout.write(f"{_runs(len(rows))} in {wall:.1f} s; wrote {wrote}\n")
    return 0
