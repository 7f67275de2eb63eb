"""Child process of the kill test: logs with the real writer until it is killed.

    python kill_writer_child.py LOG_DIR

Writes a vehicle state and a raw frame every ~5 ms (``t_boot_s`` = index * 0.005, so the
parent can check that what survives is a gap-free prefix) and prints ``elapsed <s>`` about
every 0.25 s so the parent knows how long it has been writing.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from companion.session_log import SessionLog  # noqa: E402


def main() -> None:
    log = SessionLog.open(sys.argv[1], "kill", "name = 'kill'", "test", {"vehicle": "1:1"})
    start = time.monotonic()
    next_report = start
    i = 0
    while True:
        log.vehicle_state(i * 0.005, [i * 0.01, 0.0, 5.0], [1.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0,
                          "GUIDED", True)
        log.mavlink_in(i.to_bytes(4, "little"))
        i += 1
        now = time.monotonic()
        if now >= next_report:
            sys.stdout.write(f"elapsed {now - start:.3f} {log.path}\n")
            sys.stdout.flush()
            next_report += 0.25
        time.sleep(0.005)


if __name__ == "__main__":
    main()
