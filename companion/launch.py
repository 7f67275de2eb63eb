"""The console scripts' entry points (``companion``, ``sitl-sim``).

They import the command's module only once Python is running this function, so a Ctrl-C
while numpy, scipy and pymavlink load (a second or two on a slow companion computer) ends
the command with "interrupted" and exit code 130, as one during the run does, instead of
a traceback from the middle of an import.
"""

from __future__ import annotations

import importlib
import sys

INTERRUPTED = 130


def _run(module: str) -> int:
    try:
        main = importlib.import_module(module).main
        return int(main())
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return INTERRUPTED


def companion() -> int:
    return _run("companion.cli")


def sitl_sim() -> int:
    return _run("sitl_sim.cli")
