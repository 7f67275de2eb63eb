"""Session-log costs: CPU share of logging at 50 Hz telemetry, and review time of one hour.

    python benchmarks/bench_log.py [--seconds 60] [--hours 1] [--skip-cpu] [--skip-review]

1. Logging CPU: for ``--seconds`` of wall time, at real rate, a synthetic session's traffic
   (50 Hz: a vehicle state (+ pose, tf) and three raw MAVLink frames; 10 Hz: a setpoint and
   its frame; 1 Hz: two heartbeats and link stats). The same loop is run once without a log
   to subtract the cost of making the traffic; the figure is the process CPU time (all
   threads, so the writer thread too) over wall time, as % of one core.
2. Review: write a synthetic session of ``--hours`` at 50 Hz telemetry and 10 Hz setpoints
   (the golden generator), then time open + decode + summary (what ``companion review LOG``
   does without exports). Target: <= 10 s for one hour.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import argparse
import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from companion.review.cli_review import review_main  # noqa: E402
from companion.review.reader import open_recording  # noqa: E402
from companion.review.session_data import load_session  # noqa: E402
from companion.review.summary import summarize  # noqa: E402
from companion.session_log import SessionLog  # noqa: E402
from tests.golden.make_golden import write_synthetic_session  # noqa: E402


def _traffic(seconds: float, log: SessionLog | None) -> tuple[float, float, int]:
    """Run the 50 Hz loop; returns (cpu s, wall s, messages logged)."""
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    period = 1.0 / 50.0
    traj = {"t_s": [0.0], "position_ned_m": [[0, 0, 5]], "velocity_ned_mps": [[1, 0, 0]],
            "yaw_rad": [0.0], "pitch_rad": [0.0], "yaw_rate_rad_s": [0.0],
            "body_velocity_mps": [[1, 0, 0]]}
    n = 0
    cpu0, wall0 = time.process_time(), time.monotonic()
    k = 0
    while True:
        target = wall0 + k * period
        now = time.monotonic()
        if now - wall0 >= seconds:
            break
        if target > now:
            time.sleep(target - now)
        t = k * period
        ms = round(t * 1000)
        frames = [mav.local_position_ned_encode(ms, t, 0.0, 5.0, 1.0, 0.0, 0.0).pack(mav),
                  mav.attitude_encode(ms, 0.0, 0.01, 0.2, 0.0, 0.0, 0.01).pack(mav),
                  mav.scaled_pressure_encode(ms, 1013.0, 0.0, 2000).pack(mav)]
        if log is not None:
            for f in frames:
                log.mavlink_in(f)
            log.vehicle_state(t, [t, 0.0, 5.0], [1.0, 0.0, 0.0], 0.0, 0.01, 0.2, 0.01,
                              "GUIDED", True)
            n += 3 + 3
        if k % 5 == 0:
            sp = mav.set_position_target_local_ned_encode(
                ms, 1, 1, 1, 2496, t, 0.0, 5.0, 1.0, 0.0, 0.0, 0, 0, 0, 0.2, 0).pack(mav)
            if log is not None:
                log.setpoint(t, [t, 0.0, 5.0], [1.0, 0.0, 0.0], None, 0.2, None, 2496, 1)
                log.mavlink_out(sp)
                n += 2
        if k % 50 == 0:
            hb = mav.heartbeat_encode(18, 8, 0, 0, 4).pack(mav)
            if log is not None:
                log.mavlink_in(hb)
                log.mavlink_out(hb)
                log.link_stats(t, 6 * k, 0, 0, 0)
                n += 3
        if log is not None and k % 1500 == 0:
            log.plan(t, "bench", "feasible", "route-refine", 100.0, 100.0, 100.0, 1, 1, 0.1,
                     {}, traj)
            n += 2
        k += 1
    if log is not None:
        log.close()
    return time.process_time() - cpu0, time.monotonic() - wall0, n


def bench_cpu(seconds: float) -> None:
    base_cpu, base_wall, _ = _traffic(seconds, None)
    with tempfile.TemporaryDirectory() as d:
        log = SessionLog.open(d, "bench", "", "bench", {})
        cpu, wall, n = _traffic(seconds, log)
        size = log.path.stat().st_size
        dropped = log.dropped()
    extra = cpu - base_cpu * wall / base_wall
    print(f"logging CPU: {100 * cpu / wall:.2f}% of one core with the log, "
          f"{100 * base_cpu / base_wall:.2f}% without -> logging costs "
          f"{100 * extra / wall:.2f}% of one core")
    print(f"  {n} messages in {wall:.1f} s ({n / wall:.0f}/s), {1e6 * extra / n:.1f} us CPU "
          f"each, file {size / 1e6:.2f} MB ({size / wall / 1e3:.1f} kB/s), dropped {dropped}")


def bench_review(hours: float) -> None:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.monotonic()
        w = write_synthetic_session(d, flight_s=hours * 3600.0, telemetry_hz=50.0,
                                    setpoint_hz=10.0, deterministic=False)
        t_write = time.monotonic() - t0
        size = w.session.stat().st_size
        total = sum(w.counters.values())
        t0 = time.monotonic()
        rec = open_recording(w.session)
        t_open = time.monotonic() - t0
        data = load_session(rec)
        t_decode = time.monotonic() - t0 - t_open
        summary = summarize(data)
        t_all = time.monotonic() - t0
        t0 = time.monotonic()
        with contextlib.redirect_stdout(io.StringIO()):
            code = review_main([str(w.session)])
        t_cli = time.monotonic() - t0
    print(f"companion review LOG (session topics only, exit {code}): {t_cli:.2f} s")
    print(f"all topics kept, {hours:g} h synthetic session ({total} messages, {size / 1e6:.1f} MB; "
          f"written in {t_write:.1f} s): {t_all:.2f} s total (read {t_open:.2f} s, decode "
          f"{t_decode:.2f} s, summary {t_all - t_open - t_decode:.2f} s); outcome "
          f"{summary['outcome']['outcome']}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--hours", type=float, default=1.0)
    p.add_argument("--skip-cpu", action="store_true")
    p.add_argument("--skip-review", action="store_true")
    a = p.parse_args()
    if not a.skip_review:
        bench_review(a.hours)
    if not a.skip_cpu:
        bench_cpu(a.seconds)


if __name__ == "__main__":
    main()
