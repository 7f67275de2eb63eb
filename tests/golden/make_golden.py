"""Write the golden synthetic session (deterministic: fixed clock, fixed flight).

    python tests/golden/make_golden.py        # rewrites session.mcap, session.truth.mcap
                                               # and session.review.json next to this file

The flight: the paper scenario, a polyline around the three no-fly spheres into the dock at
1 m/s, flown with a decaying sinusoidal tracking error; one replan; real MAVLink frames
(pymavlink's encoder) on /mavlink/in and /mavlink/out. :func:`write_synthetic_session` is
also used by the tests and by ``benchmarks/bench_log.py`` (any duration and rates).
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import datetime as dt
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from companion.session_log import SessionLog  # noqa: E402
from sitl_sim.truth_log import TruthLog  # noqa: E402

START_UTC = dt.datetime(2026, 1, 2, 3, 4, 5, tzinfo=dt.UTC)
BOOT_AT_START_S = 100.0
WAYPOINTS_NED_M = np.array([[50.0, 50.0, 5.0], [70.0, 70.0, 6.0], [100.0, 80.0, 9.0],
                            [135.0, 75.0, 10.0], [150.0, 75.0, 10.0], [151.2, 75.0, 10.0]])
DETERMINISTIC = {"flush_period_s": 1e9, "fsync_period_s": 1e9}
MAV_FRAME_LOCAL_NED = 1
TYPE_MASK_POS_VEL_YAW = 0x9C0  # ignore acceleration (bits 6-8) and yaw rate (bit 11)


@dataclass(frozen=True, slots=True)
class Written:
    session: Path
    truth: Path
    counters: dict[str, int]
    frames_in: int
    frames_out: int


def _path_at(s: np.ndarray) -> np.ndarray:
    """Points at arc length ``s`` (K,) along the waypoints, shape (K, 3)."""
    seg = np.linalg.norm(np.diff(WAYPOINTS_NED_M, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.clip(s, 0.0, cum[-1])
    return np.stack([np.interp(s, cum, WAYPOINTS_NED_M[:, k]) for k in range(3)], axis=1)


def path_length_m() -> float:
    return float(np.sum(np.linalg.norm(np.diff(WAYPOINTS_NED_M, axis=0), axis=1)))


def write_synthetic_session(out_dir: str | Path, *, flight_s: float | None = None,
                            telemetry_hz: float = 10.0, setpoint_hz: float = 5.0,
                            deterministic: bool = True) -> Written:
    """Write ``session.mcap`` and ``session.truth.mcap`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    length = path_length_m()
    flight = length if flight_s is None else flight_s
    speed = length / flight
    t_fly = BOOT_AT_START_S + 3.0
    t_end = t_fly + flight
    scenario_text = (ROOT / "configs" / "paper.toml").read_text(encoding="utf-8")
    now = [0]
    epoch_ns = int(START_UTC.timestamp()) * 1_000_000_000

    def at(t_boot_s: float, offset_us: int = 0) -> int:
        return epoch_ns + round((t_boot_s - BOOT_AT_START_S) * 1e9) + offset_us * 1000

    opts: dict[str, float] = {"queue_limit": 10_000_000}  # generated faster than real time
    if deterministic:
        opts.update(DETERMINISTIC)
    log = SessionLog.open(out, "paper", scenario_text, "0.1.0-golden",
                          {"vehicle": "1:1", "companion": "1:191"}, now_utc=START_UTC,
                          clock_ns=lambda: now[0], **opts)
    truth = TruthLog.open(out / "session.truth.mcap", scenario_text, **opts)
    mav_in = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    mav_out = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
    frames = [0, 0]

    def frame_in(msg: object, t: float, off: int) -> None:
        log.mavlink_in(msg.pack(mav_in), at(t, off))  # type: ignore[attr-defined]
        frames[0] += 1

    def frame_out(msg: object, t: float, off: int) -> None:
        log.mavlink_out(msg.pack(mav_out), at(t, off))  # type: ignore[attr-defined]
        frames[1] += 1

    def flown(t: np.ndarray) -> np.ndarray:
        tf = np.clip(t - t_fly, 0.0, flight)
        base = _path_at(tf * speed)
        decay = np.clip(1.0 - tf / (0.8 * flight), 0.2, 1.0)
        wave = np.sin(2 * math.pi * tf / (flight / 6.0)) * decay
        return base + np.stack([0.0 * wave, 0.4 * wave, 0.2 * wave], axis=1)

    def planned(t: np.ndarray) -> np.ndarray:
        return _path_at(np.clip(t - t_fly, 0.0, flight) * speed)

    n_tel = round((t_end + 1.0 - BOOT_AT_START_S) * telemetry_hz) + 1
    t_tel = BOOT_AT_START_S + np.arange(n_tel) / telemetry_hz
    p_tel = flown(t_tel)
    v_tel = np.gradient(p_tel, t_tel, axis=0)
    yaw_tel = np.unwrap(np.arctan2(v_tel[:, 1], v_tel[:, 0]))
    yaw_tel[t_tel < t_fly] = yaw_tel[np.argmax(t_tel >= t_fly)]
    yaw_rate = np.gradient(yaw_tel, t_tel)
    yaw_tel = (yaw_tel + math.pi) % (2 * math.pi) - math.pi
    pitch_tel = -np.arctan2(v_tel[:, 2], np.hypot(v_tel[:, 0], v_tel[:, 1]) + 1e-9)

    n_sp = round((t_end - t_fly) * setpoint_hz) + 1
    t_sp = t_fly + np.arange(n_sp) / setpoint_hz
    p_sp = planned(t_sp)
    v_sp = np.gradient(p_sp, t_sp, axis=0) if n_sp > 1 else np.zeros((n_sp, 3))
    yaw_sp = np.arctan2(v_sp[:, 1], v_sp[:, 0])

    t_replan = t_fly + 0.5 * flight
    t_terminal = t_fly + (length - 15.0) / speed
    states = [(BOOT_AT_START_S, "waiting", "idle", "session start"),
              (BOOT_AT_START_S + 2.0, "planning", "waiting", "auto start"),
              (t_fly, "tracking", "planning", "plan feasible"),
              (t_replan, "replanning", "tracking", "tracking error 3.2 m > 3.0 m"),
              (t_replan + 1.0, "tracking", "replanning", "plan feasible"),
              (t_terminal, "terminal", "tracking", "inside the approach cone"),
              (t_end, "docked", "terminal", "dock judge: docked")]
    events = [(BOOT_AT_START_S + 0.5, "info", "armed"),
              (BOOT_AT_START_S + 1.0, "info", "mode GUIDED"),
              (t_fly + 0.3 * flight, "warning", "bad packet (CRC) from 1:1"),
              (t_fly + 0.4 * flight, "warning", "link blackout 1.2 s"),
              (t_end, "info", "outcome: docked")]
    plans = [(BOOT_AT_START_S + 2.0, "start", t_fly), (t_replan, "tracking error", t_replan)]

    now[0] = at(BOOT_AT_START_S)
    log.scene([150.0, 75.0, 10.0], 0.0, 0.0, 1.2, 0.6, 0.15,
              [([80.0, 55.0, 6.0], 8.0), ([105.0, 68.0, 9.0], 6.0),
               ([125.0, 62.0, 8.0], 7.0)])
    truth.dock(BOOT_AT_START_S, [150.0, 75.0, 10.0], 0.0, 0.0, log_time_ns=at(BOOT_AT_START_S))
    queue = sorted(
        [(t, 0, i) for i, t in enumerate(t_tel)] + [(t, 1, i) for i, t in enumerate(t_sp)]
        + [(t, 2, i) for i, (t, *_rest) in enumerate(states)]
        + [(t, 3, i) for i, (t, *_rest) in enumerate(events)]
        + [(t, 4, i) for i, (t, *_rest) in enumerate(plans)])
    next_hb, next_stats = BOOT_AT_START_S, BOOT_AT_START_S
    received = 0
    for t_raw, kind, i in queue:
        t = float(t_raw)
        if kind == 0:
            boot_ms = round(t * 1000)
            if t >= next_hb:
                frame_in(mav_in.heartbeat_encode(12, 3, 217, 4, 4), t, 0)
                frame_out(mav_out.heartbeat_encode(18, 8, 0, 0, 4), t, 1)
                next_hb += 1.0
            p, v = p_tel[i], v_tel[i]
            frame_in(mav_in.local_position_ned_encode(boot_ms, *p.tolist(), *v.tolist()), t, 2)
            frame_in(mav_in.attitude_encode(boot_ms, 0.0, float(pitch_tel[i]), float(yaw_tel[i]),
                                            0.0, 0.0, float(yaw_rate[i])), t, 3)
            received += 3
            now[0] = at(t, 10)
            log.vehicle_state(t, p, v, 0.0, pitch_tel[i], yaw_tel[i], yaw_rate[i],
                              "GUIDED" if t >= BOOT_AT_START_S + 1.0 else "MANUAL",
                              t >= BOOT_AT_START_S + 0.5)
            truth.state(t, p, v, 0.0, pitch_tel[i], yaw_tel[i], [0.2475, 0.2475, 0.0],
                        log_time_ns=at(t, 11), yaw_rate_rad_s=float(yaw_rate[i]))
            if t >= next_stats:
                now[0] = at(t, 12)
                log.link_stats(t, received, int(t > events[2][0]), 0, int(t > events[3][0]))
                next_stats += 10.0
        elif kind == 1:
            now[0] = at(t, 20)
            log.setpoint(t, p_sp[i], v_sp[i], None, yaw_sp[i], None, TYPE_MASK_POS_VEL_YAW,
                         MAV_FRAME_LOCAL_NED)
            frame_out(mav_out.set_position_target_local_ned_encode(
                round(t * 1000), 1, 1, MAV_FRAME_LOCAL_NED, TYPE_MASK_POS_VEL_YAW,
                *p_sp[i].tolist(), *v_sp[i].tolist(), 0.0, 0.0, 0.0, float(yaw_sp[i]), 0.0),
                t, 21)
        elif kind == 2:
            now[0] = at(t, 30)
            _t, state, previous, reason = states[i]
            log.guidance_state(t, state, previous, reason)
        elif kind == 3:
            now[0] = at(t, 40)
            log.event(t, events[i][1], events[i][2])
        else:
            now[0] = at(t, 50)
            _t, trigger, t0 = plans[i]
            ts = np.arange(t0, t_end + 1e-9, 0.5)
            pp = planned(ts)
            vv = np.gradient(pp, ts, axis=0) if len(ts) > 1 else np.zeros_like(pp)
            yy = np.arctan2(vv[:, 1], vv[:, 0])
            body = np.stack([np.linalg.norm(vv, axis=1), 0 * ts, 0 * ts], axis=1)
            log.plan(t, trigger, "feasible", "route-refine", t_end - t0,
                     float(np.sum(np.linalg.norm(np.diff(pp, axis=0), axis=1))), t_end - t0,
                     1200 + 100 * i, 40 + i, 0.25 + 0.05 * i, {"no_fly": 0.0, "surge": 0.0},
                     {"t_s": ts, "position_ned_m": pp, "velocity_ned_mps": vv, "yaw_rad": yy,
                      "pitch_rad": 0 * ts, "yaw_rate_rad_s": np.gradient(yy, ts),
                      "body_velocity_mps": body})
    k = int(np.argmin(np.abs(p_tel[:, 0] - 150.0)))
    truth.outcome({"outcome": "docked", "sim_time_s": t_end,
                   "mouth_offset_m": round(float(np.hypot(p_tel[k, 1] - 75.0,
                                                            p_tel[k, 2] - 10.0)), 4),
                   "approach_angle_deg": 0.0, "speed_mps": round(speed, 4)},
                  log_time_ns=at(t_end, 60))
    log.close()
    truth.close()
    final = out / "session.mcap"
    if log.path != final:
        log.path.replace(final)
    return Written(final, truth.path, log.counters(), frames[0], frames[1])


def review_json(session: Path, truth: Path) -> dict[str, object]:
    from companion.review.reader import open_recording  # noqa: PLC0415
    from companion.review.session_data import load_session  # noqa: PLC0415
    from companion.review.summary import summarize  # noqa: PLC0415

    return summarize(load_session(open_recording(session), open_recording(truth)))


def main() -> None:
    w = write_synthetic_session(HERE)
    summary = review_json(w.session, w.truth)
    (HERE / "session.review.json").write_text(json.dumps(summary, indent=2) + "\n",
                                              encoding="utf-8")
    print(f"wrote {w.session} {w.truth} session.review.json; counters {w.counters}")  # noqa: T201 (a script)


if __name__ == "__main__":
    main()
