"""``sitl-sim CONFIG --mavlink URL [--mavlink URL ...] [--speedup K] [--result FILE.json]
[--exit-on-dock] [--max-time S] [--log FILE.mcap] [--free-run] [--seed N] [--verbose]``

Exit codes: 0 after a clean stop (signal, ``--max-time``, ``--exit-on-dock``), 2 for bad
input (one line on stderr naming the option, file or key), 1 for a link that cannot be used.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path
from typing import NoReturn

from companion.arguments import positive_float
from companion.atomic_write import same_file, unusable_output_file
from companion.config import load_scenario
from companion.errors import CompanionError, ConfigError, LinkError
from sitl_sim import __version__
from sitl_sim.app import Emulator, RunOptions, install_signal_handlers
from sitl_sim.divergence import DivergedError
from sitl_sim.links import check_url
from sitl_sim.sim_config import sim_config_of


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"sitl-sim: error: {message}\n")


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def _url(text: str) -> str:
    try:
        return check_url(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix(f"--mavlink {text!r}: ")
                                         ) from None


def _path(text: str | None) -> Path | None:
    return None if text is None else Path(text)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="sitl-sim", description="ArduSub-compatible AUV emulator over MAVLink.")
    p.add_argument("config", help="scenario TOML file ([sim] table optional)")
    p.add_argument("--mavlink", action="append", required=True, type=_url, metavar="URL",
                   help="pymavlink URL, e.g. udpin:127.0.0.1:14550 or udpout:HOST:PORT; "
                        "repeat for more links")
    pace = p.add_mutually_exclusive_group()
    pace.add_argument("--speedup", type=positive_float, default=1.0, metavar="K",
                      help="simulated seconds per wall second (default 1)")
    pace.add_argument("--free-run", action="store_true",
                      help="run as fast as possible (instead of --speedup)")
    p.add_argument("--result", metavar="FILE.json",
                   help="write the dock outcome here (atomically) when it is decided")
    p.add_argument("--log", metavar="FILE.mcap",
                   help="record the ground truth (state, current, dock, outcome) to MCAP")
    p.add_argument("--exit-on-dock", action="store_true",
                   help="exit once the dock outcome is decided")
    p.add_argument("--max-time", type=positive_float, metavar="S",
                   help="stop after S simulated seconds (outcome timeout if undecided)")
    p.add_argument("--seed", type=_seed, help="override [sim].seed")
    p.add_argument("--verbose", "-v", action="store_true", help="log at INFO level")
    p.add_argument("--version", action="version", version=f"sitl-sim {__version__}")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="sitl-sim %(levelname)s %(name)s: %(message)s")
    try:
        scenario = load_scenario(args.config)
        sim = sim_config_of(scenario)
        if args.seed is not None:
            sim = dataclasses.replace(sim, seed=args.seed)
        for option, path in (("--result", args.result), ("--log", args.log)):
            why = "" if path is None else unusable_output_file(path, args.config)
            if why:  # refused before the run: nothing is written
                raise ConfigError(path or "''", option, why)
        if args.result is not None and args.log is not None and same_file(args.result,
                                                                          args.log):
            raise ConfigError(str(args.log), "--log", "is the --result file too: want two files")
        options = RunOptions(speedup=None if args.free_run else args.speedup,
                             max_time_s=args.max_time, exit_on_dock=args.exit_on_dock,
                             result_path=_path(args.result), truth_log_path=_path(args.log))
        emulator = Emulator(scenario, sim, args.mavlink, options)
    except ConfigError as exc:
        print(f"sitl-sim: error: {exc}", file=sys.stderr)
        return 2
    except (LinkError, CompanionError) as exc:
        print(f"sitl-sim: error: {exc}", file=sys.stderr)
        return 1
    install_signal_handlers(emulator)
    try:
        result = emulator.run()
    except DivergedError as exc:
        print(f"sitl-sim: error: {exc}", file=sys.stderr)
        return 1
    if result is not None:
        print(f"sitl-sim: {result.outcome} at {result.sim_time_s:.1f} s "
              f"({result.reason})", file=sys.stderr)
    for why in emulator.write_errors:
        print(f"sitl-sim: error: {why}", file=sys.stderr)
    return 1 if emulator.write_errors else 0
