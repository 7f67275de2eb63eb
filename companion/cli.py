"""The ``companion`` command: a thin shell that parses, calls pure code and renders.

Subcommands live in their own modules, each with ``add_arguments(parser)`` and
``run(namespace) -> int``. Exit codes: 0 success, 2 bad input (one line on stderr, no
traceback), 3 no feasible plan.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from companion import __version__, demo, plan_cli, run_cli
from companion.montecarlo import cli as montecarlo_cli
from companion.review import cli_review

DESCRIPTION = ("Onboard docking guidance for an AUV: plan a docking trajectory, fly it over "
               "MAVLink, review the session log, run Monte Carlo campaigns.")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: {message}\n")


SUBCOMMANDS: tuple[tuple[str, str, Callable[[argparse.ArgumentParser], None],
                         Callable[[argparse.Namespace], int]], ...] = (
    ("plan", "plan a docking trajectory offline from a scenario", plan_cli.add_arguments,
     plan_cli.run),
    ("run", "the onboard daemon: plan, stream setpoints, dock", run_cli.add_arguments,
     run_cli.run),
    ("demo", "emulator and daemon on loopback, then the review", demo.add_arguments, demo.run),
    ("review", "summarise, plot and export a session log", cli_review.add_review_arguments,
     cli_review.run_review),
    ("montecarlo", "Monte Carlo campaigns of the paper's experiments",
     montecarlo_cli.add_arguments, montecarlo_cli.run),
)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="companion", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"companion {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, text, add_arguments, run in SUBCOMMANDS:
        p = sub.add_parser(name, help=text)
        add_arguments(p)
        p.set_defaults(run=run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    ns = build_parser().parse_args(argv)
    try:
        return int(ns.run(ns))
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
