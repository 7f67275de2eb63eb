"""Events of a session on the vehicle clock, and their listing (timeline figure, summary).

Kinds: ``log`` (a ``/log`` message), ``state`` (a guidance state change), ``mode`` and
``arming`` (the autopilot's mode and arming, from the ``mode`` and ``armed`` fields of
``/vehicle/state``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

INFO_LEVEL = 2  # foxglove.Log's info: the level of the events the review derives
COPIES_WITHIN_S = 1.0  # the same event again within this is listed as a copy


@dataclass(frozen=True, slots=True)
class Event:
    t_boot_s: float
    kind: str  # "log", "state", "mode" or "arming"
    level: int
    text: str

    @classmethod
    def from_json(cls, row: dict[str, Any]) -> Event:
        """An event of the summary's ``events`` list (``t_boot_s`` null: NaN)."""
        t = row["t_boot_s"]
        return cls(math.nan if t is None else float(t), str(row["kind"]), int(row["level"]),
                   str(row["text"]))


def _arming_text(armed: bool) -> str:
    return "armed" if armed else "disarmed"


def vehicle_events(t_boot_s: np.ndarray, mode: list[str], armed: np.ndarray) -> list[Event]:
    """The autopilot's mode and arming from the ``/vehicle/state`` rows, ``t_boot_s`` (N,),
    ``mode`` (N,), ``armed`` (N,), in log order: the state of the first row (kind ``mode``,
    both in one text), then one event at each row whose mode or arming differs from the
    row before it, at that row's time."""
    if len(t_boot_s) == 0:
        return []
    modes = np.asarray(mode, dtype=str)
    out = [Event(float(t_boot_s[0]), "mode", INFO_LEVEL,
                 f"mode {modes[0]}, {_arming_text(bool(armed[0]))} at the log's start")]
    for i in (np.flatnonzero(modes[1:] != modes[:-1]) + 1).tolist():
        out.append(Event(float(t_boot_s[i]), "mode", INFO_LEVEL,
                         f"mode {modes[i]} (was {modes[i - 1]})"))
    for i in (np.flatnonzero(armed[1:] != armed[:-1]) + 1).tolist():
        out.append(Event(float(t_boot_s[i]), "arming", INFO_LEVEL, _arming_text(bool(armed[i]))))
    return out


def _time_key(e: Event) -> float:
    return float(np.nan_to_num(e.t_boot_s))  # an event off the vehicle clock goes first


def collapse_copies(events: list[Event]) -> list[tuple[Event, int]]:
    """The events in time order, each with how many copies of it (the same kind and text)
    came in a row, each within ``COPIES_WITHIN_S`` of the first (the dock's verdict is sent
    three times): one row per run of copies."""
    rows: list[tuple[Event, int]] = []
    for e in sorted(events, key=_time_key):
        first = rows[-1][0] if rows else None
        if (first is not None and (first.kind, first.text) == (e.kind, e.text)
                and e.t_boot_s - first.t_boot_s < COPIES_WITHIN_S):
            rows[-1] = (first, rows[-1][1] + 1)
        else:
            rows.append((e, 1))
    return rows


def shortened(text: str, max_chars: int) -> str:
    """``text`` cut to ``max_chars`` characters, ending in '...' when cut."""
    return text if len(text) <= max_chars else text[:max_chars - 3] + "..."
