"""``companion run CONFIG --connect URL [--log-dir DIR] [--auto-start] [--max-time S]``.

Exit codes: 0 docked (or stopped by SIGINT/SIGTERM), 1 the link cannot be opened, 2 bad
input (the config, an option, a malformed connection string, an unreadable signing key),
3 no feasible plan (nothing streamed), 4 gave up (retries spent or max time).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from companion.arguments import positive_float
from companion.atomic_write import unusable_output_folder
from companion.daemon import Daemon, DaemonOptions
from companion.errors import CompanionError, ConfigError, LinkError, LinkSettingError, LogError
from sitl_sim.sim_config import load_whole_scenario

# every session is logged: without --log-dir, into this folder of the current one (as
# ArduPilot's SITL writes its logs beside where it runs)
DEFAULT_LOG_DIR = "logs"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", metavar="CONFIG", help="scenario TOML file")
    p.add_argument("--connect", required=True, metavar="URL",
                   help="pymavlink connection string (udpin:0.0.0.0:14550, udpout:HOST:PORT, "
                        "tcp:HOST:PORT, a serial device /dev/ttyACM0 or /dev/ttyACM0,BAUD; "
                        "115200 baud when not given)")
    p.add_argument("--log-dir", metavar="DIR", default=DEFAULT_LOG_DIR,
                   help=f"write the session log here (default ./{DEFAULT_LOG_DIR})")
    p.add_argument("--auto-start", action="store_true",
                   help="switch the vehicle to GUIDED and arm it (else wait for the operator)")
    p.add_argument("--max-time", type=positive_float, metavar="S",
                   help="give up S seconds into the run (exit 4): vehicle time from the first "
                        "telemetry, the wall clock before it")
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing key file (overrides [companion].signing_key_file)")
    p.add_argument("--verbose", "-v", action="store_true", help="log state changes and events")


def run(ns: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO if ns.verbose else logging.WARNING,
                        format="companion %(levelname)s %(name)s: %(message)s")
    err = sys.stderr
    try:
        sc = load_whole_scenario(ns.config)
    except ConfigError as exc:
        err.write(f"companion run: {exc}\n")
        return 2
    why = unusable_output_folder(ns.log_dir)
    if why:  # an empty name is not the current folder, which is what Path makes of it
        err.write(f"companion run: --log-dir {ns.log_dir}: {why}\n")
        return 2
    opts = DaemonOptions(url=ns.connect, log_dir=Path(ns.log_dir), auto_start=ns.auto_start,
                         max_time_s=ns.max_time, signing_key_file=ns.signing_key or "")
    daemon = Daemon(sc, opts)
    daemon.install_signal_handlers()
    try:
        result = daemon.run()
    except LinkSettingError as exc:  # the URL or key as written: the user's mistake
        err.write(f"companion run: {exc}\n")
        return 2
    except LinkError as exc:
        err.write(f"companion run: {exc}\n")
        return 1
    except LogError as exc:
        err.write(f"companion run: {exc}\n")
        return 2
    except CompanionError as exc:
        err.write(f"companion run: {exc}\n")
        return 1
    where = f" (log {result.log_path})" if result.log_path else ""
    c = daemon.counts
    where += (f"; frames in {c['/mavlink/in']}, out {c['/mavlink/out']}, "
              f"setpoints {c['setpoints']}")
    if result.exit_code == 3:
        err.write(f"companion run: no feasible plan, nothing streamed: {result.reason}{where}\n")
    else:
        err.write(f"companion run: {result.state.value}: {result.reason}; "
                  f"{result.setpoints_sent} setpoints sent{where}\n")
    return result.exit_code
