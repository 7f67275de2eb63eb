"""The daemon's planning worker: plans in a separate process (no GIL shared with the
setpoint stream), at a lower scheduling priority, ended with the daemon.

SIGINT is the daemon's, not the worker's: a terminal's Ctrl-C reaches the whole process
group, and the daemon answers it (stop the stream, hold, end the worker). The worker
ignores it from its first instruction on (it is spawned with SIGINT blocked, then ignores
it): it neither dies printing a traceback on the user's terminal nor hands a
KeyboardInterrupt back as a plan's answer, which the daemon would raise.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager

from companion.guidance_types import RequestPlan
from companion.planner import CONSTRAINTS, DockingProblem, PlanResult, PlanStatus, plan

log = logging.getLogger("companion.daemon")

PLANNER_NICE = 10  # the worker's niceness above the daemon's


def failed_plan(exc: BaseException) -> PlanResult:
    """The answer to a request whose plan raised or whose worker died: infeasible, so the
    guidance acts on it at once (keeps its plan, or fails safe) instead of waiting out
    ``plan_timeout_s``."""
    return PlanResult(PlanStatus.INFEASIBLE, "none", None, dict.fromkeys(CONSTRAINTS, 0.0),
                      float("inf"), 0, 0, 0.0,
                      message=f"planner failed: {type(exc).__name__}: {exc}")


class PlanWorker:
    """Plans in a separate process (no GIL shared with the stream); only the newest request
    waits while one is being computed. A plan that raises, or a worker that dies, is
    answered with :func:`failed_plan`; a dead worker is replaced for the next request."""

    def __init__(self) -> None:
        self._pool = self._start()
        self._busy: tuple[RequestPlan, Future[PlanResult]] | None = None
        self._next: RequestPlan | None = None
        with _sigint_blocked():  # the pool spawns its worker on the first submit
            warm = self._pool.submit(_warm_up, os.getpid())
        warm.result(timeout=60.0)

    @staticmethod
    def _start() -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_ignore_sigint)

    def _submit(self, problem: DockingProblem, warm: PlanResult | None) -> Future[PlanResult]:
        with _sigint_blocked():  # any submit may spawn the worker
            try:
                return self._pool.submit(plan, problem, warm)
            except BrokenProcessPool:
                # the worker died (killed, out of memory): a new one, warmed up in its
                # queue ahead of this plan rather than waited for here
                log.warning("planning worker died: starting another")
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = self._start()
                self._pool.submit(_warm_up, os.getpid())
                return self._pool.submit(plan, problem, warm)

    def preflight(self, problem: DockingProblem) -> PlanResult:
        """Plan from the configured start, before the link is up (blocking)."""
        try:
            return self._submit(problem, None).result()
        except Exception as exc:  # reported as the plan's failure: exit 3, nothing streamed
            log.exception("planner failed")
            return failed_plan(exc)

    def submit(self, req: RequestPlan) -> None:
        if self._busy is None:
            self._busy = (req, self._submit(req.problem, req.warm_start))
        else:
            self._next = req

    def done(self) -> list[tuple[RequestPlan, PlanResult]]:
        if self._busy is None or not self._busy[1].done():
            return []
        req, fut = self._busy
        self._busy = None
        try:
            result = fut.result()
        except Exception as exc:  # a planner bug must not kill the stream
            log.exception("planner failed")
            result = failed_plan(exc)
        if self._next is not None:
            nxt, self._next = self._next, None
            self.submit(nxt)
        return [(req, result)]

    def close(self) -> None:
        workers = list(getattr(self._pool, "_processes", {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for proc in workers:  # a plan being computed is not waited for
            proc.terminate()
            proc.join(timeout=2.0)


@contextmanager
def _sigint_blocked() -> Iterator[None]:
    """SIGINT blocked in this thread meanwhile: a worker spawned now inherits the mask, so
    a Ctrl-C cannot reach it while it starts (its imports take a second), before
    :func:`_ignore_sigint` runs. The daemon loses no SIGINT: one that comes meanwhile goes
    to another of its threads or waits for the mask to be restored (CPython's resource
    tracker is spawned the same way, bpo-33613)."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _ignore_sigint() -> None:
    """The worker's initializer: ignore SIGINT (a pending one is dropped), then unblock it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _warm_up(parent_pid: int) -> bool:
    """Import the planner in the worker, lower the worker's scheduling priority (a replan
    may keep a core busy for a while: the setpoint loop must not wait for a core behind it),
    and end the worker if the daemon dies."""
    import companion.planner  # noqa: F401, PLC0415

    os.nice(PLANNER_NICE)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(0)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    return True
