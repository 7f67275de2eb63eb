"""Session-log costs: CPU share of logging at 50 Hz telemetry, and review time of one hour.

    python benchmarks/bench_log.py [--seconds 60] [--hours 1] [--skip-cpu] [--skip-review]

1. Logging CPU: for ``--seconds`` of wall time, at real rate, a synthetic session's traffic
   (50 Hz: a vehicle state (+ pose, tf) and three raw MAVLink frames; 10 Hz: a setpoint and
   its frame; 1 Hz: two heartbeats and link stats). The same loop is run once without a log
   to subtract the cost of making the traffic; the figure is the process CPU time (all
   threads, so the writer thread too) over wall time, as % of one core.
2. Review: write a synthetic session of ``--hours`` at 50 Hz telemetry and 10 Hz setpoints
   (the golden generator), then time open + decode + summary (what ``companion review LOG``
   does without exports). Target: <= 10 s for one hour. Then ``companion review LOG --csv
   DIR`` in a process of its own: its wall time and peak resident memory.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import argparse
import contextlib
import io
import math
import subprocess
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


def measure_cpu(seconds: float) -> dict[str, float]:
    """Logging CPU share (% of one core) with the traffic's own cost subtracted."""
    base_cpu, base_wall, _ = _traffic(seconds, None)
    with tempfile.TemporaryDirectory() as d:
        log = SessionLog.open(d, "bench", "", "bench", {})
        cpu, wall, n = _traffic(seconds, log)
        size = log.path.stat().st_size
        dropped = log.dropped()
    extra = cpu - base_cpu * wall / base_wall
    return {"with_pct": 100 * cpu / wall, "without_pct": 100 * base_cpu / base_wall,
            "logging_pct": 100 * extra / wall, "messages": n, "wall_s": wall,
            "us_per_message": 1e6 * extra / n, "size_mb": size / 1e6,
            "kb_per_s": size / wall / 1e3, "dropped": dropped}


def bench_cpu(seconds: float) -> None:
    r = measure_cpu(seconds)
    n, wall = r["messages"], r["wall_s"]
    print(f"logging CPU: {r['with_pct']:.2f}% of one core with the log, "
          f"{r['without_pct']:.2f}% without -> logging costs "
          f"{r['logging_pct']:.2f}% of one core")
    print(f"  {n} messages in {wall:.1f} s ({n / wall:.0f}/s), {r['us_per_message']:.1f} us "
          f"CPU each, file {r['size_mb']:.2f} MB ({r['kb_per_s']:.1f} kB/s), dropped "
          f"{r['dropped']}")


def measure_review(hours: float) -> dict:
    """Write a synthetic session of ``hours``, then time open + decode + summary and the CLI."""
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
        csv_s, csv_mb, csv_exit = _csv_export(w.session, Path(d) / "csv")
    return {"hours": hours, "messages": total, "size_mb": size / 1e6, "write_s": t_write,
            "cli_s": t_cli, "cli_exit": code, "total_s": t_all, "open_s": t_open,
            "decode_s": t_decode, "summary_s": t_all - t_open - t_decode,
            "outcome": summary["outcome"]["outcome"], "csv_s": csv_s,
            "csv_peak_mb": csv_mb, "csv_exit": csv_exit}


_CSV_CHILD = """
import resource, sys
from companion.cli import main
code = main(sys.argv[1:])
print("peak_rss_kb", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)
sys.exit(code)
"""


def _csv_export(session: Path, out: Path) -> tuple[float, float, int]:
    """``companion review SESSION --csv OUT`` in a child process: wall s, its peak resident
    memory (MB, as the child reads its own), exit code."""
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-c", _CSV_CHILD, "review", str(session), "--csv",
                           str(out)], capture_output=True, text=True, check=False, cwd=ROOT)
    wall = time.monotonic() - t0
    # ru_maxrss: kB on Linux; none when the child died before printing it
    peaks = [line.split()[1] for line in done.stderr.splitlines()
             if line.startswith("peak_rss_kb ")]
    peak_kb = float(peaks[-1]) if peaks else math.nan
    return wall, peak_kb / 1e3, done.returncode


def bench_review(hours: float) -> None:
    r = measure_review(hours)
    print(f"companion review LOG (session topics only, exit {r['cli_exit']}): "
          f"{r['cli_s']:.2f} s")
    print(f"all topics kept, {hours:g} h synthetic session ({r['messages']} messages, "
          f"{r['size_mb']:.1f} MB; written in {r['write_s']:.1f} s): {r['total_s']:.2f} s "
          f"total (read {r['open_s']:.2f} s, decode {r['decode_s']:.2f} s, summary "
          f"{r['summary_s']:.2f} s); outcome {r['outcome']}")
    print(f"companion review LOG --csv DIR (exit {r['csv_exit']}): {r['csv_s']:.2f} s, peak "
          f"memory {r['csv_peak_mb']:.0f} MB")


def run(quick: bool = False) -> dict:
    """Logging CPU (5 or 20 wall s) and review time of a synthetic session (3 or 15 min)."""
    return {"cpu": measure_cpu(5.0 if quick else 20.0),
            "review": measure_review(0.05 if quick else 0.25)}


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
