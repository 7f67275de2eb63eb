"""A session log decoded into numpy arrays on the vehicle clock (for summary, plots, exports).

Events on ``/log`` carry host-clock times only; they are placed on the vehicle clock by
interpolating the (log time, ``t_boot_s``) pairs of ``/vehicle/state``. The autopilot's mode
changes and arming come from the ``mode`` and ``armed`` fields of ``/vehicle/state``.
"""

from __future__ import annotations

import logging
import tomllib
from dataclasses import dataclass
from typing import Any

import numpy as np

from companion.config import Scenario, parse_scenario
from companion.errors import CompanionError
from companion.review.events import INFO_LEVEL, Event, vehicle_events
from companion.review.reader import Recording

_LOG = logging.getLogger(__name__)

SESSION_TOPICS = {"/vehicle/state", "/plan", "/setpoint", "/guidance/state", "/log",
                  "/link/stats", "/dock/estimate"}
TRUTH_TOPICS = {"/truth/state", "/truth/outcome", "/truth/dock", "/truth/current"}


def _floats(rows: list[dict[str, Any]], key: str) -> np.ndarray:
    """Shape (N,), NaN where null."""
    return np.array([np.nan if r.get(key) is None else r[key] for r in rows], dtype=float)


def _vectors(rows: list[dict[str, Any]], key: str) -> np.ndarray:
    """Shape (N, 3), NaN where null."""
    out = np.full((len(rows), 3), np.nan)
    for i, r in enumerate(rows):
        v = r.get(key)
        if v is not None:
            out[i] = [np.nan if x is None else x for x in v]
    return out


@dataclass(frozen=True, slots=True)
class States:
    """Vehicle telemetry, N samples: ``t_boot_s`` (N,), ``position_ned_m`` (N, 3) ...

    A row is logged on every new position or attitude sample; its ``t_boot_s`` is the newer
    of the two sample times and ``position_t_boot_s`` the position's own (the same in logs
    written before it was logged)."""

    log_time_ns: np.ndarray
    t_boot_s: np.ndarray
    position_t_boot_s: np.ndarray
    position_ned_m: np.ndarray
    velocity_ned_mps: np.ndarray
    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    yaw_rad: np.ndarray
    yaw_rate_rad_s: np.ndarray
    mode: list[str]
    armed: np.ndarray

    def track(self) -> States:
        """The rows that brought a new position, each at its position's time: the flown
        path on one clock (a row after an attitude sample repeats the position it had)."""
        p_t = self.position_t_boot_s
        keep = np.flatnonzero(np.concatenate([[True], p_t[1:] != p_t[:-1]])) if len(
            p_t) else np.zeros(0, int)
        return States(log_time_ns=self.log_time_ns[keep], t_boot_s=p_t[keep],
                      position_t_boot_s=p_t[keep], position_ned_m=self.position_ned_m[keep],
                      velocity_ned_mps=self.velocity_ned_mps[keep],
                      roll_rad=self.roll_rad[keep], pitch_rad=self.pitch_rad[keep],
                      yaw_rad=self.yaw_rad[keep], yaw_rate_rad_s=self.yaw_rate_rad_s[keep],
                      mode=[self.mode[i] for i in keep.tolist()], armed=self.armed[keep])


@dataclass(frozen=True, slots=True)
class Setpoints:
    """Setpoints sent, M samples."""

    t_boot_s: np.ndarray
    position_ned_m: np.ndarray
    velocity_ned_mps: np.ndarray
    yaw_rad: np.ndarray


@dataclass(frozen=True, slots=True)
class SessionData:
    """What the review needs from a session log (and an optional truth log)."""

    recording: Recording
    scenario: Scenario | None
    scenario_error: str
    states: States
    track: States  # ``states.track()``: the flown path
    setpoints: Setpoints
    plans: list[dict[str, Any]]
    guidance: list[dict[str, Any]]
    events: list[Event]
    link_stats: list[dict[str, Any]]
    truth: Recording | None

    def state_intervals(self) -> list[tuple[float, float, str]]:
        """Guidance states as (start, end, name) on the vehicle clock."""
        if not self.guidance:
            return []
        end = float(np.nanmax(self.states.t_boot_s)) if len(self.states.t_boot_s) else 0.0
        out = []
        for i, g in enumerate(self.guidance):
            t1 = self.guidance[i + 1]["t_boot_s"] if i + 1 < len(self.guidance) else end
            out.append((float(g["t_boot_s"]), float(max(t1, g["t_boot_s"])), str(g["state"])))
        return out


def _scenario(rec: Recording) -> tuple[Scenario | None, str]:
    text = rec.metadata.get("session", {}).get("config_text", "")
    if not text:
        return None, "no config text in the session metadata"
    try:
        return parse_scenario(tomllib.loads(text), "<session config>", text), ""
    except (tomllib.TOMLDecodeError, CompanionError, ValueError) as exc:
        _LOG.warning("session config unusable: %s", exc)
        return None, str(exc)


def vehicle_clock(states_log_time_ns: np.ndarray, t_boot_s: np.ndarray,
                  log_time_ns: np.ndarray) -> np.ndarray:
    """Host log times (K,) to vehicle time by interpolating the (log time, ``t_boot_s``)
    pairs of ``/vehicle/state`` (N,)."""
    if len(states_log_time_ns) < 1:
        return np.full(len(log_time_ns), np.nan)
    t_boot = t_boot_s
    x = states_log_time_ns.astype(float)
    if len(x) == 1:
        return t_boot[0] + (np.asarray(log_time_ns, float) - x[0]) * 1e-9
    return np.interp(np.asarray(log_time_ns, float), x, t_boot)


def load_session(rec: Recording, truth: Recording | None = None) -> SessionData:
    """Decode the topics of a session recording."""
    rows = rec.json("/vehicle/state")
    # one pass into an (N, 12) table; None (JSON null) becomes NaN
    table = np.array([(r["t_boot_s"], r.get("position_t_boot_s", r["t_boot_s"]),
                       *r["position_ned_m"], *r["velocity_ned_mps"], r["roll_rad"],
                       r["pitch_rad"], r["yaw_rad"], r["yaw_rate_rad_s"])
                      for r in rows], dtype=float).reshape(-1, 12)
    states = States(
        log_time_ns=rec.raw("/vehicle/state").log_time_ns, t_boot_s=table[:, 0],
        position_t_boot_s=table[:, 1], position_ned_m=table[:, 2:5],
        velocity_ned_mps=table[:, 5:8], roll_rad=table[:, 8], pitch_rad=table[:, 9],
        yaw_rad=table[:, 10], yaw_rate_rad_s=table[:, 11], mode=[str(r["mode"]) for r in rows],
        armed=np.array([bool(r["armed"]) for r in rows], dtype=bool))
    sp = rec.json("/setpoint")
    setpoints = Setpoints(t_boot_s=_floats(sp, "t_boot_s"),
                          position_ned_m=_vectors(sp, "position_ned_m"),
                          velocity_ned_mps=_vectors(sp, "velocity_ned_mps"),
                          yaw_rad=_floats(sp, "yaw_rad"))
    guidance = rec.json("/guidance/state")
    logs = rec.json("/log")
    log_t = vehicle_clock(states.log_time_ns, states.t_boot_s, rec.raw("/log").log_time_ns)
    events = [Event(float(t), "log", int(m["level"]), str(m["message"]))
              for t, m in zip(log_t, logs, strict=True)]
    events += [Event(float(g["t_boot_s"]), "state", INFO_LEVEL,
                     f"{g['previous']} -> {g['state']}: {g['reason']}") for g in guidance]
    events += vehicle_events(states.t_boot_s, states.mode, states.armed)
    events.sort(key=lambda e: (np.nan_to_num(e.t_boot_s), e.kind))
    scenario, error = _scenario(rec)
    return SessionData(recording=rec, scenario=scenario, scenario_error=error, states=states,
                       track=states.track(), setpoints=setpoints, plans=rec.json("/plan"),
                       guidance=guidance, events=events, link_stats=rec.json("/link/stats"),
                       truth=truth)
