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

from companion.link import connect


def _drain(link, want, count) -> float:
    start = time.perf_counter()
    deadline = start + 30.0
    while count() < want and time.perf_counter() < deadline:
        link.poll(max_messages=512, timeout_s=0.01)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=20000)
    args = parser.parse_args(argv)
    link = connect("udpin:127.0.0.1:0")
    port = link.local_address[1]
    fake = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                      source_component=1)
    try:
        fake.mav.heartbeat_send(12, 3, 1, 19, 3)
        _drain(link, 1, lambda: int(link.identified))
        batch = 200
        decode_s = 0.0
        for start in range(0, args.frames, batch):
            for k in range(start, start + batch, 2):
                fake.mav.attitude_send(k, 0.0, 0.1, 0.5, 0.0, 0.0, 0.0)
                fake.mav.local_position_ned_send(k, 1.0, 2.0, 3.0, 0.5, 0.0, 0.0)
            n = start + batch
            decode_s += _drain(link, n, lambda: link.stats().decoder.decoded - 1)
        print(f"telemetry: {args.frames} frames decoded in {decode_s:.3f} s "
              f"= {args.frames / decode_s:,.0f} frames/s (sent in batches of {batch})")
        rng = np.random.default_rng(1)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as garbage:
            total = 0.0
            for _ in range(50):
                for _ in range(200):
                    garbage.sendto(rng.bytes(int(rng.integers(1, 300))), link.local_address)
                before = link.stats()
                want = before.bad_data + before.unknown_messages + 200
                total += _drain(link, want, lambda: (link.stats().bad_data
                                                     + link.stats().unknown_messages))
        print(f"garbage: 10000 datagrams handled in {total:.3f} s "
              f"= {10000 / total:,.0f} datagrams/s; bad_data={link.stats().bad_data}")
    finally:
        fake.close()
        link.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
