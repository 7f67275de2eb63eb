"""A text progress bar (runs done, rate, ETA) for a stream such as stderr; no dependency.

The CLI owns the stream; the campaign only calls ``bar(done, total)``.
"""

from __future__ import annotations

import time
from typing import TextIO

WIDTH = 30
MIN_INTERVAL_S = 0.2


def _clock(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else \
        f"{s // 60:d}:{s % 60:02d}"


class ProgressBar:
    """``bar(done, total)`` redraws one line (carriage return); :meth:`close` ends it."""

    def __init__(self, stream: TextIO, label: str = "runs") -> None:
        self.stream = stream
        self.label = label
        self._t0 = time.monotonic()
        self._last = -MIN_INTERVAL_S
        self._drawn = False

    def line(self, done: int, total: int, elapsed_s: float) -> str:
        frac = done / total if total else 1.0
        fill = round(WIDTH * frac)
        eta = elapsed_s / done * (total - done) if done else float("nan")
        eta_txt = _clock(eta) if done else "?"
        return (f"[{'#' * fill}{'.' * (WIDTH - fill)}] {done}/{total} {self.label} "
                f"{100 * frac:5.1f}% elapsed {_clock(elapsed_s)} ETA {eta_txt}")

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        if done < total and now - self._last < MIN_INTERVAL_S:
            return
        self._last = now
        self.stream.write("\r" + self.line(done, total, now - self._t0))
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
