import sys

from companion.launch import companion

sys.exit(companion())
