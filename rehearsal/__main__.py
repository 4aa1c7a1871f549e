import sys

from rehearsal.cli import entry

sys.exit(entry())
