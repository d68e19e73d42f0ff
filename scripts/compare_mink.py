#!/usr/bin/env python
"""armik's IK methods against mink on the same seeded task suites; writes CSV + JSON, prints the table.

    python scripts/compare_mink.py                          # both arms, all suites, n = 500
    python scripts/compare_mink.py --arm planar --suite reachable stretched --methods dls sdls mink --n 50
    python scripts/compare_mink.py --out results/cmp.csv --record results/cmp.rrd

The logic lives in `armik.compare` (also `armik compare`); see its docstring for the suites and columns.
"""

from armik.compare import main

if __name__ == "__main__":
    raise SystemExit(main())
