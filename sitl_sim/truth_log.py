"""The emulator's ground-truth log (MCAP, JSON channels), for ``companion review --truth``.

Topics: ``/truth/state`` (the true vehicle state and the water current at it),
``/truth/current``, ``/truth/dock`` (the true dock pose) and ``/truth/outcome`` (the judge's
result, the same dict as the result JSON). ``time_s`` is simulation time, which is the
autopilot's boot time the companion sees. Metadata record ``truth`` holds the scenario text.
Writes never block (see :mod:`companion.mcap_json`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from companion import log_schemas
from companion.mcap_json import JsonLogFile, McapJsonWriter

PROFILE = "idvd-emulator-truth"
TOPICS = {
    "/truth/state": ("idvd.TruthState", log_schemas.truth_state),
    "/truth/current": ("idvd.TruthCurrent", log_schemas.truth_current),
    "/truth/dock": ("idvd.TruthDock", log_schemas.truth_dock),
    "/truth/outcome": ("idvd.TruthOutcome", log_schemas.truth_outcome),
}


def _v3(v: Sequence[float]) -> list[float]:
    return [float(v[0]), float(v[1]), float(v[2])]


class TruthLog(JsonLogFile):
    """A truth log being written; create it with :meth:`open`."""

    def __init__(self, writer: McapJsonWriter) -> None:
        super().__init__(writer, TOPICS)

    @classmethod
    def open(cls, path: str | Path, scenario_text: str, **writer_options: Any) -> TruthLog:
        """Create the file (its directory must exist); raises ``LogError``."""
        log = cls(McapJsonWriter(path, profile=PROFILE, **writer_options))
        log._w.add_metadata("truth", {"scenario_text": scenario_text})
        return log

    def state(self, time_s: float, position_ned_m: Sequence[float],  # noqa: PLR0917
              velocity_ned_mps: Sequence[float], roll_rad: float, pitch_rad: float,
              yaw_rad: float, current_ned_mps: Sequence[float], *,
              log_time_ns: int | None = None, **extra: float) -> None:
        """The true state; ``extra`` adds named numbers (e.g. ``yaw_rate_rad_s``)."""
        msg: dict[str, Any] = {
            "time_s": float(time_s), "position_ned_m": _v3(position_ned_m),
            "velocity_ned_mps": _v3(velocity_ned_mps), "roll_rad": float(roll_rad),
            "pitch_rad": float(pitch_rad), "yaw_rad": float(yaw_rad),
            "current_ned_mps": _v3(current_ned_mps)}
        msg.update({k: float(v) for k, v in extra.items()})
        self._w.write_json(self._h["/truth/state"], msg, log_time_ns)

    def current(self, time_s: float, current_ned_mps: Sequence[float], *,
                log_time_ns: int | None = None) -> None:
        self._w.write_json(self._h["/truth/current"], {
            "time_s": float(time_s), "current_ned_mps": _v3(current_ned_mps)}, log_time_ns)

    def dock(self, time_s: float, position_ned_m: Sequence[float], yaw_rad: float,
             pitch_rad: float, *, log_time_ns: int | None = None, **extra: float) -> None:
        msg: dict[str, Any] = {"time_s": float(time_s), "position_ned_m": _v3(position_ned_m),
                               "yaw_rad": float(yaw_rad), "pitch_rad": float(pitch_rad)}
        msg.update({k: float(v) for k, v in extra.items()})
        self._w.write_json(self._h["/truth/dock"], msg, log_time_ns)

    def outcome(self, result: Mapping[str, Any], *, time_s: float | None = None,
                log_time_ns: int | None = None) -> None:
        """The judge's result (needs at least ``outcome``)."""
        if "outcome" not in result:
            raise ValueError("truth outcome needs an 'outcome' key")
        t = result.get("sim_time_s") if time_s is None else time_s
        self._w.write_json(self._h["/truth/outcome"], {
            "time_s": None if t is None else float(t), "result": dict(result)}, log_time_ns)
