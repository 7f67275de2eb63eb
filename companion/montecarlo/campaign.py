"""A Monte Carlo campaign: draw, plan (and optionally fly) every run, in parallel.

Runs go to local processes by default (:class:`concurrent.futures.ProcessPoolExecutor`), or
to a Dask distributed cluster (the optional ``dask`` extra) given its scheduler address.
Every worker process runs its BLAS on one thread (:mod:`companion.montecarlo.blas`).
Each run is a pure function of the base scenario and ``(seed, experiment, run index)``, so
the rows do not depend on where or in which order they ran (only ``plan_time_s`` and the
other wall-clock columns do). A run that raises becomes a row with status ``error`` and its
cause: no run is dropped.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

from companion.config import Scenario
from companion.errors import CompanionError
from companion.montecarlo.blas import limit_blas_threads
from companion.montecarlo.draws import EXPERIMENTS, Draw, DrawError, check_experiment, draw
from companion.montecarlo.metrics import NAN, PLAN_METRICS, plan_metrics
from companion.planner import CONSTRAINTS, PlanResult, plan, problem_from_scenario

log = logging.getLogger(__name__)

Progress = Callable[[int, int], None]

INPUT_COLUMNS = ("start_x_m", "start_y_m", "start_z_m", "start_yaw_deg", "dock_x_m",
                 "dock_y_m", "dock_z_m", "dock_yaw_deg", "current_speed_mps",
                 "current_direction_deg")
CLOSED_LOOP_COLUMNS = ("outcome", "flight_reason", "docked", "mouth_offset_m", "approach_angle_deg",
                       "entry_speed_mps", "replans", "flown_rmsd_m", "flown_time_s",
                       "closed_loop_wall_s")
ROW_COLUMNS = ("experiment", "run", "seed", "redraws", "redraw_causes", *INPUT_COLUMNS,
               "status", "solver", "feasible", "success", "failure", "evaluations",
               *PLAN_METRICS, *(f"viol_{k}_pct" for k in CONSTRAINTS))
WALL_CLOCK_COLUMNS = ("plan_time_s", "closed_loop_wall_s")
CONNECT_TIMEOUT = "5s"  # to reach a Dask scheduler


class CampaignError(CompanionError, RuntimeError):
    """The campaign could not run (e.g. the cluster is unreachable)."""


@dataclass(frozen=True, slots=True)
class CampaignSpec:
    """What to run: experiments, runs per experiment, seed, solver and mode."""

    experiments: tuple[str, ...]
    runs: int
    seed: int = 0
    solver: str | None = None
    closed_loop: bool = False
    udp: bool = False

    def __post_init__(self) -> None:
        for e in self.experiments:
            check_experiment(e)
        if not self.experiments:
            raise ValueError("no experiment to run")
        if self.runs < 1:
            raise ValueError(f"runs must be >= 1, got {self.runs}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")

    @property
    def columns(self) -> tuple[str, ...]:
        return ROW_COLUMNS + CLOSED_LOOP_COLUMNS if self.closed_loop else ROW_COLUMNS

    def tasks(self) -> list[tuple[str, int]]:
        return [(e, i) for e in self.experiments for i in range(self.runs)]


def _blank(spec: CampaignSpec, experiment: str, run_index: int) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(spec.columns, NAN)
    row.update(experiment=experiment, run=run_index, seed=spec.seed, redraws=0,
               redraw_causes="", status="error", solver=spec.solver or "", feasible=False,
               success=False, failure="", evaluations=0)
    if spec.closed_loop:  # an infeasible plan is never flown
        row.update(outcome="not_flown", flight_reason="", docked=False, replans=0)
    return row


# the dock judge's reasons, shortened for the failure classes
JUDGE_REASONS = {"passed outside the mouth": "outside_mouth",
                 "hull struck the mouth rim": "rim",
                 "approach steeper than the funnel": "angle",
                 "hull yawed past the funnel wall": "hull_yaw",
                 "entry faster than the maximum": "too_fast",
                 "no crossing of the mouth plane in time": "no_crossing"}


def flight_failure(outcome: str, reason: str) -> str:
    """``flight:OUTCOME`` and, for a judge's verdict, ``:CAUSE`` (angle, too_fast, ...)."""
    code = JUDGE_REASONS.get(reason)
    return f"flight:{outcome}:{code}" if code else f"flight:{outcome}"


def _fly(d: Draw, spec: CampaignSpec, result: PlanResult) -> dict[str, Any]:
    from companion.montecarlo.closed_loop import fly  # noqa: PLC0415 (optional mode)

    return fly(d.scenario, solver=spec.solver, udp=spec.udp, preflight=result)


def run_one(base: Scenario, spec: CampaignSpec, experiment: str, run_index: int
            ) -> dict[str, Any]:
    """One row: the draw, the plan's metrics and (closed loop) the flight's. Never raises
    for a run's own trouble: the row says what went wrong."""
    row = _blank(spec, experiment, run_index)
    try:
        d = draw(base, experiment, run_index, spec.seed)
    except DrawError as exc:
        row["failure"] = f"draw_error: {exc}"
        return row
    row.update(redraws=d.redraws, redraw_causes="+".join(d.redraw_causes), **d.inputs())
    try:
        problem = problem_from_scenario(d.scenario)
        result = plan(problem, solver=spec.solver)
        row.update(plan_metrics(problem, result))
        row["success"] = bool(result.feasible)
        if spec.closed_loop and result.feasible:
            flown = _fly(d, spec, result)
            row.update(flown)
            row["success"] = bool(flown["docked"])
            if not row["success"]:
                row["failure"] = flight_failure(flown["outcome"], flown["flight_reason"])
    except Exception as exc:
        log.debug("run %s/%d failed: %s", experiment, run_index, traceback.format_exc())
        row.update(status="error", success=False,
                   failure=f"error: {type(exc).__name__}: {exc}".replace("\n", " "))
    return row


def _order(spec: CampaignSpec, rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    return sorted(rows, key=lambda r: (EXPERIMENTS.index(r["experiment"]), r["run"]))


def _run_local(base: Scenario, spec: CampaignSpec, workers: int,
               progress: Progress | None) -> list[dict[str, Any]]:
    tasks = spec.tasks()
    rows: list[dict[str, Any]] = []
    if workers == 1 or len(tasks) == 1:
        for e, i in tasks:
            rows.append(run_one(base, spec, e, i))
            if progress:
                progress(len(rows), len(tasks))
        return rows
    with ProcessPoolExecutor(max_workers=min(workers, len(tasks)),
                             initializer=limit_blas_threads, initargs=(1,)) as pool:
        # the most perturbed experiments first: their slow plans then do not come last,
        # with one core idle while another finishes them
        first = sorted(tasks, key=lambda t: -EXPERIMENTS.index(t[0]))
        futures = {pool.submit(run_one, base, spec, e, i): (e, i) for e, i in first}
        try:
            for fut in as_completed(futures):
                e, i = futures[fut]
                try:
                    rows.append(fut.result())
                except Exception as exc:
                    row = _blank(spec, e, i)
                    row["failure"] = f"error: worker: {type(exc).__name__}: {exc}"
                    rows.append(row)
                if progress:
                    progress(len(rows), len(tasks))
        except KeyboardInterrupt:
            stop_workers(pool)
            raise
    return rows


STOP_WAIT_S = 5.0  # for a terminated worker to end


def stop_workers(pool: ProcessPoolExecutor) -> None:
    """End a campaign's pool now (a Ctrl-C): the runs not started are cancelled and the
    workers' processes terminated. A SIGINT to the campaign's process alone left them
    flying their runs, and the command took 13 s to end."""
    pool.shutdown(wait=False, cancel_futures=True)
    workers = multiprocessing.active_children()  # the pool's
    for child in workers:
        child.terminate()
    for child in workers:
        child.join(timeout=STOP_WAIT_S)


def _run_dask(base: Scenario, spec: CampaignSpec, address: str,
              progress: Progress | None) -> list[dict[str, Any]]:
    try:
        from dask.distributed import Client  # noqa: PLC0415 (optional extra)
        from dask.distributed import as_completed as dask_completed  # noqa: PLC0415
    except ImportError as exc:
        raise CampaignError("--dask needs the optional extra: pip install "
                            "'idvd-companion[dask]'") from exc
    tasks = spec.tasks()
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise CampaignError(f"cannot reach the Dask scheduler at {address}: {exc}") from exc
    rows: list[dict[str, Any]] = []
    try:
        client.run(limit_blas_threads, 1)  # as locally: one BLAS thread per worker
        base_f = client.scatter(base, broadcast=True)
        futures = [client.submit(run_one, base_f, spec, e, i, pure=False) for e, i in tasks]
        where = {f.key: t for f, t in zip(futures, tasks, strict=True)}
        for fut in dask_completed(futures, loop=client.loop):
            try:
                rows.append(fut.result())
            except Exception as exc:
                row = _blank(spec, *where[fut.key])
                row["failure"] = f"error: worker: {type(exc).__name__}: {exc}"
                rows.append(row)
            if progress:
                progress(len(rows), len(tasks))
    finally:
        client.close()
    return rows


def run_campaign(base: Scenario, spec: CampaignSpec, *, workers: int | None = None,
                 dask_address: str | None = None,
                 progress: Progress | None = None) -> list[dict[str, Any]]:
    """Every run's row, ordered by experiment then run index; ``progress(done, total)`` is
    called after each run. ``workers`` defaults to the local core count."""
    if dask_address:
        rows = _run_dask(base, spec, dask_address, progress)
    else:
        n = workers if workers is not None else (os.cpu_count() or 1)
        if n < 1:
            raise ValueError(f"workers must be >= 1, got {n}")
        rows = _run_local(base, spec, n, progress)
    rows = _order(spec, rows)
    if len(rows) != len(spec.tasks()):  # cannot happen: every task yields a row
        raise CampaignError(f"{len(spec.tasks())} runs but {len(rows)} rows")
    return rows
