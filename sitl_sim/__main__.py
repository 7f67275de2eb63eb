"""``python -m sitl_sim``: the emulator's command line."""

import sys

from companion.launch import sitl_sim

sys.exit(sitl_sim())
