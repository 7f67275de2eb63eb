"""Small helpers shared by the benchmarks: repeated timing and robust summaries."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

MIN_REPS = 5


def timed(fn: Callable[[], object], reps: int = MIN_REPS) -> list[float]:
    """Wall seconds of ``reps`` calls of ``fn`` (``time.perf_counter``)."""
    out = []
    for _ in range(max(reps, 1)):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def summary(values: Sequence[float]) -> dict[str, float]:
    """Median, p90, max, min and spread (max - min over the median) of ``values``."""
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return {"n": 0, "median": float("nan"), "p90": float("nan"), "max": float("nan"),
                "min": float("nan"), "spread": float("nan")}
    med = float(np.median(a))
    return {"n": int(a.size), "median": med, "p90": float(np.percentile(a, 90)),
            "max": float(a.max()), "min": float(a.min()),
            "spread": float((a.max() - a.min()) / med) if med else float("nan")}
