"""The daemon's planning worker: answers every request, even when the plan raises or the
worker process dies, and ends with the daemon."""

from __future__ import annotations

import dataclasses
import os
import signal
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
    """The paper problem under Nelder-Mead with 12 harmonics on 2000 nodes: more than a
    minute of planning here (its restarts are 8600 evaluations each)."""
    return problem.with_options(dataclasses.replace(
        problem.options, solver="nelder-mead", nodes=2000, harmonics=12,
        max_evaluations=1_000_000))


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


def wait_computing(pid: int) -> None:
    """Until the worker ``pid`` has run 0.2 s of CPU (a plan under way in it)."""
    start = cpu_ticks(pid)
    deadline = time.monotonic() + WAIT_S
    while cpu_ticks(pid) < start + 20:
        assert time.monotonic() < deadline, "the worker never started the plan"
        time.sleep(0.05)


def test_sigint_is_the_daemons_the_worker_ignores_it_idle_and_mid_plan(
        worker: PlanWorker, paper_problem: DockingProblem, capfd: pytest.CaptureFixture[str]
        ) -> None:
    # a terminal's Ctrl-C reaches the whole process group: the daemon stops the stream,
    # holds and ends the worker; the worker itself must neither die of it (a traceback on
    # the user's terminal) nor hand a KeyboardInterrupt back as a plan's answer
    (pid,) = worker_pids(worker)
    os.kill(pid, signal.SIGINT)  # idle, waiting for a request
    worker.submit(request(paper_problem, 1))
    ((req, res),) = answer(worker)
    assert req.request_id == 1 and res.feasible, res.message
    assert worker_pids(worker) == [pid], "the worker died of SIGINT and was replaced"
    worker.submit(request(slow(paper_problem), 2))
    wait_computing(pid)
    os.kill(pid, signal.SIGINT)  # mid-plan
    time.sleep(0.5)
    assert worker.done() == [], "the plan was cut short by SIGINT"
    assert worker_pids(worker) == [pid] and not _ended(pid)
    err = capfd.readouterr().err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err


def test_close_ends_a_plan_in_progress(paper_problem: DockingProblem) -> None:
    w = PlanWorker()
    try:
        w.submit(request(slow(paper_problem), 1))
        (pid,) = worker_pids(w)
        # the plan under way in the worker (a request still queued is cancelled instead)
        wait_computing(pid)
    finally:
        w.close()
    # close() terminates the worker without waiting for its plan: within a few seconds
    # (a busy machine) it no longer runs, gone or only a zombie waiting to be reaped
    deadline = time.monotonic() + 10.0
    while not _ended(pid):
        assert time.monotonic() < deadline, f"the worker {pid} still runs after close()"
        time.sleep(0.05)


def cpu_ticks(pid: int) -> int:
    """User plus system clock ticks ``pid`` has run."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])


def _ended(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")


def test_preflight_blocks_for_the_plan(worker: PlanWorker,
                                       paper_problem: DockingProblem) -> None:
    res = worker.preflight(paper_problem)
    assert res.feasible and res.trajectory is not None
    bad = worker.preflight(cast(DockingProblem, "not a problem"))
    assert bad.status is PlanStatus.INFEASIBLE and "planner failed" in bad.message
