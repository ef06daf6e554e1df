#!/usr/bin/env python3
"""Plot and summary table of a results folder (what offline.py and online.py
write at the end of a sweep), from the run CSVs present so far.

    python examples/policy/summarize.py results/reacher_offline "Reacher-v5, offline ratings"
"""

import sys
from pathlib import Path

from common import summarize

if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    print(summarize(Path(sys.argv[1]), sys.argv[2]))
