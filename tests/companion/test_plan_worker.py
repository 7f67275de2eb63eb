"""The daemon's planning worker: answers every request, even when the plan raises or the
worker process dies, and ends with the daemon."""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path
from typing import Any, cast

import pytest

from companion.config import load_scenario
from companion.guidance_types import RequestPlan
from companion.plan_worker import PlanWorker
from companion.planner import DockingProblem, PlanResult, PlanStatus, problem_from_scenario

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.toml"
WAIT_S = 120.0  # a plan's answer on a slow, busy machine


@pytest.fixture(scope="module")
def paper_problem() -> DockingProblem:
    return problem_from_scenario(load_scenario(PAPER))


@pytest.fixture
def worker() -> Any:
    w = PlanWorker()
    yield w
    w.close()


def request(problem: Any, rid: int = 1) -> RequestPlan:
    return RequestPlan(rid, cast(DockingProblem, problem), None, "test", 0.0)


def answer(w: PlanWorker) -> list[tuple[RequestPlan, PlanResult]]:
    deadline = time.monotonic() + WAIT_S
    while True:
        got = w.done()
        if got:
            return got
        assert time.monotonic() < deadline, "no answer from the planning worker"
        time.sleep(0.02)


def worker_pids(w: PlanWorker) -> list[int]:
    return [p.pid for p in w._pool._processes.values()]  # type: ignore[attr-defined]


def slow(problem: DockingProblem) -> DockingProblem:
    """The paper problem under Nelder-Mead: seconds of planning."""
    return problem.with_options(dataclasses.replace(problem.options, solver="nelder-mead"))


def test_a_plan_that_raises_is_answered_infeasible_and_the_next_one_plans(
        worker: PlanWorker, paper_problem: DockingProblem) -> None:
    worker.submit(request("not a problem", 1))
    worker.submit(request(paper_problem, 2))  # waits behind the first
    ((req, res),) = answer(worker)
    assert req.request_id == 1
    assert res.status is PlanStatus.INFEASIBLE and res.trajectory is None
    assert res.message.startswith("planner failed: AttributeError")
    ((req, res),) = answer(worker)
    assert req.request_id == 2 and res.feasible


def test_a_worker_that_dies_mid_plan_is_answered_and_replaced(
        worker: PlanWorker, paper_problem: DockingProblem) -> None:
    worker.submit(request(slow(paper_problem), 1))
    (pid,) = worker_pids(worker)
    os.kill(pid, 9)
    ((req, res),) = answer(worker)
    assert req.request_id == 1 and res.status is PlanStatus.INFEASIBLE
    assert res.message.startswith("planner failed: BrokenProcessPool")
    worker.submit(request(paper_problem, 2))
    ((req, res),) = answer(worker)
    assert req.request_id == 2 and res.feasible
    assert worker_pids(worker) != [pid]


def test_close_ends_a_plan_in_progress(paper_problem: DockingProblem) -> None:
    w = PlanWorker()
    try:
        w.submit(request(slow(paper_problem), 1))
        (pid,) = worker_pids(w)
    finally:
        w.close()
    # close() terminates and joins the worker (no waiting for the plan): reaped, not a
    # zombie, so no such process remains
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_preflight_blocks_for_the_plan(worker: PlanWorker,
                                       paper_problem: DockingProblem) -> None:
    res = worker.preflight(paper_problem)
    assert res.feasible and res.trajectory is not None
    bad = worker.preflight(cast(DockingProblem, "not a problem"))
    assert bad.status is PlanStatus.INFEASIBLE and "planner failed" in bad.message
