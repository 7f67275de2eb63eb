"""``companion run CONFIG --connect URL [--log-dir DIR] [--auto-start] [--max-time S]``.

Exit codes: 0 docked (or stopped by SIGINT/SIGTERM), 1 the link cannot be opened, 2 bad
input (the config, an option, a malformed connection string, an unreadable signing key),
3 no feasible plan (the preflight's, nothing streamed, or the first plan's), 4 gave up
(retries spent, no plan after a return or at a retry, or max time).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from companion.arguments import positive_float
from companion.atomic_write import unusable_output_folder
from companion.daemon import Daemon, DaemonOptions, DaemonResult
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
    err.write(final_line(result, daemon.counts) + "\n")
    return result.exit_code


def final_line(result: DaemonResult, counts: dict[str, int]) -> str:
    """The run's last line on stderr: how it ended, why, what was sent, where the log is.
    "nothing streamed" only when nothing was (an infeasible first plan follows the coast
    line and its hold; a run back from a link loss had streamed hundreds)."""
    where = f" (log {result.log_path})" if result.log_path else ""
    if result.log_path and result.log_error:
        gone = "" if result.log_path.exists() else ", nothing of it kept"
        where = f" (log {result.log_path} not written whole: {result.log_error}{gone})"
    where += (f"; frames in {counts['/mavlink/in']}, out {counts['/mavlink/out']}, "
              f"setpoints {counts['setpoints']}")
    if result.exit_code == 3 and result.setpoints_sent == 0:
        return f"companion run: no feasible plan, nothing streamed: {result.reason}{where}"
    what = "no feasible plan" if result.exit_code == 3 else result.state.value
    return (f"companion run: {what}: {result.reason}; {result.setpoints_sent} setpoints "
            f"sent{where}")
