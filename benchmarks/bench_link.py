"""Throughput of Link.poll over UDP on 127.0.0.1: telemetry frames and garbage datagrams.

Run from the repository root: python -m benchmarks.bench_link [--frames N]
"""

from __future__ import annotations

import argparse
import os
import socket
import time

os.environ["MAVLINK20"] = "1"

import numpy as np
from pymavlink import mavutil

from companion.connection import connect


def _drain(link, want, count) -> float:
    start = time.perf_counter()
    deadline = start + 30.0
    while count() < want and time.perf_counter() < deadline:
        link.poll(max_messages=512, timeout_s=0.01)
    return time.perf_counter() - start


def measure(frames: int = 20000, garbage_batches: int = 50) -> dict[str, float]:
    """Telemetry frames/s and garbage datagrams/s through ``Link.poll``."""
    link = connect("udpin:127.0.0.1:0")
    port = link.local_address[1]
    fake = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                      source_component=1)
    try:
        fake.mav.heartbeat_send(12, 3, 1, 19, 3)
        _drain(link, 1, lambda: int(link.identified))
        batch = 200
        decode_s = 0.0
        for start in range(0, frames, batch):
            for k in range(start, start + batch, 2):
                fake.mav.attitude_send(k, 0.0, 0.1, 0.5, 0.0, 0.0, 0.0)
                fake.mav.local_position_ned_send(k, 1.0, 2.0, 3.0, 0.5, 0.0, 0.0)
            n = start + batch
            decode_s += _drain(link, n, lambda: link.stats().decoder.decoded - 1)
        rng = np.random.default_rng(1)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as garbage:
            total = 0.0
            for _ in range(garbage_batches):
                for _ in range(200):
                    garbage.sendto(rng.bytes(int(rng.integers(1, 300))), link.local_address)
                before = link.stats()
                want = before.bad_data + before.unknown_messages + 200
                total += _drain(link, want, lambda: (link.stats().bad_data
                                                     + link.stats().unknown_messages))
        return {"frames": frames, "batch": batch, "decode_s": decode_s,
                "frames_per_s": frames / decode_s, "garbage": 200 * garbage_batches,
                "garbage_s": total, "garbage_per_s": 200 * garbage_batches / total,
                "bad_data": link.stats().bad_data}
    finally:
        fake.close()
        link.close()


def run(quick: bool = False) -> dict:
    """Median of 5 measurements (2000 or 20000 frames each) and their spread."""
    import statistics  # noqa: PLC0415

    runs = [measure(2000 if quick else 20000, 5 if quick else 50) for _ in range(5)]
    rates = [r["frames_per_s"] for r in runs]
    med = statistics.median(rates)
    return {"reps": len(runs), "frames": runs[0]["frames"], "frames_per_s": med,
            "spread": (max(rates) - min(rates)) / med,
            "garbage_per_s": statistics.median(r["garbage_per_s"] for r in runs)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=20000)
    args = parser.parse_args(argv)
    r = measure(args.frames)
    print(f"telemetry: {r['frames']} frames decoded in {r['decode_s']:.3f} s "
          f"= {r['frames_per_s']:,.0f} frames/s (sent in batches of {r['batch']})")
    print(f"garbage: 10000 datagrams handled in {r['garbage_s']:.3f} s "
          f"= {r['garbage_per_s']:,.0f} datagrams/s; bad_data={r['bad_data']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
