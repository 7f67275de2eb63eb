"""``python -m sitl_sim``: the emulator's command line."""

import sys

from sitl_sim.cli import main

sys.exit(main())
