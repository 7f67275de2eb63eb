"""Monte Carlo campaigns: the same rows on one worker, two, or a local Dask cluster; every
feasible row passes the dense check; no run is dropped."""

from __future__ import annotations

import ctypes
import importlib.util
import math
from dataclasses import replace
from pathlib import Path

import pytest

from companion.config import NoFlyZone, load_scenario
from companion.montecarlo import CampaignSpec, draw, run_campaign
from companion.montecarlo.blas import limit_blas_threads, loaded_openblas
from companion.montecarlo.campaign import WALL_CLOCK_COLUMNS
from companion.planner import dense_check, plan, problem_from_scenario

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.toml"


@pytest.fixture(scope="module")
def fast():
    """The paper scenario with a small evaluation budget: quick plans, same code paths."""
    sc = load_scenario(PAPER)
    return replace(sc, planner=replace(sc.planner, max_evaluations=400))


def _comparable(rows):
    out = []
    for r in rows:
        out.append({k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
                    for k, v in r.items() if k not in WALL_CLOCK_COLUMNS})
    return out


@pytest.fixture(scope="module")
def spec():
    return CampaignSpec(experiments=("1", "3"), runs=3, seed=11)


@pytest.fixture(scope="module")
def one_worker(fast, spec):
    return run_campaign(fast, spec, workers=1)


def test_rows_ordered_and_complete(one_worker, spec) -> None:
    assert [(r["experiment"], r["run"]) for r in one_worker] == spec.tasks()
    assert all(set(spec.columns) <= set(r) for r in one_worker)
    for r in one_worker:
        assert r["success"] == r["feasible"]
        assert (r["failure"] == "") == r["success"]


def test_same_rows_on_two_workers(fast, spec, one_worker) -> None:
    done = []
    two = run_campaign(fast, spec, workers=2, progress=lambda d, t: done.append((d, t)))
    assert _comparable(two) == _comparable(one_worker)
    assert done[-1] == (6, 6) and len(done) == 6


@pytest.mark.skipif(importlib.util.find_spec("distributed") is None,
                    reason="the optional dask extra is not installed")
def test_same_rows_on_a_local_dask_cluster(fast, spec, one_worker) -> None:
    from dask.distributed import LocalCluster  # noqa: PLC0415 (optional extra)

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                           protocol="tcp", host="127.0.0.1", dashboard_address=None)
    try:
        rows = run_campaign(fast, spec, dask_address=cluster.scheduler_address)
    finally:
        cluster.close()
    assert _comparable(rows) == _comparable(one_worker)


def test_every_feasible_row_passes_the_dense_check(fast, one_worker) -> None:
    feasible = [r for r in one_worker if r["feasible"]]
    assert feasible
    for r in feasible:
        d = draw(fast, r["experiment"], r["run"], r["seed"])
        problem = problem_from_scenario(d.scenario)
        result = plan(problem)
        violations, _ = dense_check(problem, result.params, profile=result.profile)
        assert max(violations.values()) == 0.0
        assert result.flight_time_s == pytest.approx(r["flight_time_s"], rel=1e-12)
        assert r["violation_pct"] == 0.0


def test_a_failing_planner_drops_no_run(fast) -> None:
    spec = CampaignSpec(experiments=("standard", "2"), runs=3, seed=0, solver="no-such")
    for workers in (1, 2):
        rows = run_campaign(fast, spec, workers=workers)
        assert len(rows) == 6
        assert not any(r["success"] for r in rows)
        assert all(r["failure"] for r in rows)  # classified, never blank
        # the standard case reaches the solver (a cross current may stop a draw before)
        errors = [r for r in rows if r["status"] == "error"]
        assert {r["run"] for r in errors if r["experiment"] == "standard"} == {0, 1, 2}
        assert all(r["failure"].startswith("error: ValueError: unknown solver")
                   for r in errors)


def test_an_impossible_draw_is_a_classified_row(fast) -> None:
    zone = NoFlyZone(center_ned_m=(100.0, 60.0, 5.0), radius_m=500.0)
    sc = replace(fast, no_fly=(zone,))
    rows = run_campaign(sc, CampaignSpec(experiments=("1",), runs=2, seed=0), workers=1)
    assert len(rows) == 2
    assert all(r["failure"].startswith("draw_error") for r in rows)


def test_spec_validation() -> None:
    with pytest.raises(ValueError, match="runs"):
        CampaignSpec(experiments=("1",), runs=0)
    with pytest.raises(ValueError, match="unknown experiment"):
        CampaignSpec(experiments=("9",), runs=1)


def _blas_threads() -> list[tuple[ctypes.CDLL, str]]:
    out = []
    for path in loaded_openblas():
        lib = ctypes.CDLL(path)
        for name in ("openblas_get_num_threads", "openblas_get_num_threads64_",
                     "scipy_openblas_get_num_threads", "scipy_openblas_get_num_threads64_"):
            if hasattr(lib, name):
                out.append((lib, name))
                break
    return out


def test_workers_limit_blas_to_one_thread() -> None:
    libs = _blas_threads()
    if not libs:
        pytest.skip("no OpenBLAS with a thread-count entry point in this process")
    before = [getattr(lib, name)() for lib, name in libs]
    try:
        assert limit_blas_threads(1) == len(libs)
        assert [getattr(lib, name)() for lib, name in libs] == [1] * len(libs)
    finally:
        for (lib, name), n in zip(libs, before, strict=True):
            getattr(lib, name.replace("get", "set"))(ctypes.c_int(n))


def _long_run(seconds: float) -> float:  # a worker's run that would outlast the test
    import time  # noqa: PLC0415

    time.sleep(seconds)
    return seconds


def test_stop_workers_ends_the_runs_in_flight_at_once() -> None:
    # a Ctrl-C to the campaign alone: its pool used to wait for the workers' runs (13 s
    # for a closed-loop campaign); stopped, the pool ends at once, every worker gone
    import multiprocessing  # noqa: PLC0415
    import time  # noqa: PLC0415
    from concurrent.futures import ProcessPoolExecutor  # noqa: PLC0415

    from companion.montecarlo.campaign import stop_workers  # noqa: PLC0415

    before = {c.pid for c in multiprocessing.active_children()}
    with ProcessPoolExecutor(max_workers=2) as pool:
        futures = [pool.submit(_long_run, 120.0) for _ in range(6)]
        deadline = time.monotonic() + 60.0
        while sum(f.running() for f in futures) < 2:  # both workers in a run
            assert time.monotonic() < deadline, "want two runs started within 60 s"
            time.sleep(0.05)
        workers = [c.pid for c in multiprocessing.active_children() if c.pid not in before]
        assert len(workers) == 2
        stopped_at = time.monotonic()
        stop_workers(pool)
    # out of the pool's block long before the 120 s runs could end, the workers ended
    # (gone, or a zombie until the pool's manager reaps it)
    assert time.monotonic() - stopped_at < 60.0
    for pid in workers:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            state = "gone"
        assert state in ("gone", "Z", "X"), (pid, state)
