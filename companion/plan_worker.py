"""The daemon's planning worker: plans in a separate process (no GIL shared with the
setpoint stream), at a lower scheduling priority, ended with the daemon."""

from __future__ import annotations

import logging
import multiprocessing
import os
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor

from companion.guidance_types import RequestPlan
from companion.planner import DockingProblem, PlanResult, plan

log = logging.getLogger("companion.daemon")

PLANNER_NICE = 10  # the worker's niceness above the daemon's


class PlanWorker:
    """Plans in a separate process (no GIL shared with the stream); only the newest request
    waits while one is being computed."""

    def __init__(self) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._pool = ProcessPoolExecutor(max_workers=1, mp_context=ctx)
        self._busy: tuple[RequestPlan, Future[PlanResult]] | None = None
        self._next: RequestPlan | None = None
        self._pool.submit(_warm_up, os.getpid()).result(timeout=60.0)

    def preflight(self, problem: DockingProblem) -> PlanResult:
        """Plan from the configured start, before the link is up (blocking)."""
        return self._pool.submit(plan, problem).result()

    def submit(self, req: RequestPlan) -> None:
        if self._busy is None:
            self._busy = (req, self._pool.submit(plan, req.problem, req.warm_start))
        else:
            self._next = req

    def done(self) -> list[tuple[RequestPlan, PlanResult]]:
        if self._busy is None or not self._busy[1].done():
            return []
        req, fut = self._busy
        self._busy = None
        out = []
        try:
            out.append((req, fut.result()))
        except Exception:  # a planner bug must not kill the stream
            log.exception("planner failed")
        if self._next is not None:
            nxt, self._next = self._next, None
            self.submit(nxt)
        return out

    def close(self) -> None:
        workers = list(getattr(self._pool, "_processes", {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for proc in workers:  # a plan being computed is not waited for
            proc.terminate()
            proc.join(timeout=2.0)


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
