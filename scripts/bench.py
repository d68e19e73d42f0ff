"""Speed of armik against MuJoCo's own floor and against mink, on the same targets, in one run.

    python scripts/bench.py [--n 500] [--seed 0] [--out bench.json] [--quick] [--arm human] ...

See `armik.bench` for what is measured. Exit code 0 when every section finished, 130 when
interrupted (the finished sections are printed and kept in --out), 2 for bad arguments.
"""

from armik.bench import main

if __name__ == "__main__":
    raise SystemExit(main())
