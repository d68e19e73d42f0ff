#!/usr/bin/env python
"""Memory over many solves in one process: does the resident set stay flat?

    python scripts/memory_check.py                    # 100,000 solves, RSS every 10,000
    python scripts/memory_check.py --solves 20000 --every 2000 --methods dls sdls mink --reference

Planar arm (the bundled one), mixed targets from a fixed seed: reachable (FK of a random posture
within the ranges), out of reach (1.2 to 3 × max_reach), on the boundary, at the base, and singular
stretched starts; the methods take turns. Every result is dropped once its status is counted, so
what remains is the solver's own memory. RSS (psutil, or /proc/self/status) is sampled before the
first solve, after a warm-up (first compilations, caches) and every `--every` solves; the growth is
reported from the warm-up sample, in total and per 10,000 solves. Exit code 1 if the growth after
warm-up exceeds --max-growth-mb (default 20 MB), else 0.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time
from collections import Counter

import numpy as np

import armik


def rss_mb() -> float:
    """Resident set size of this process in MB (psutil, or VmRSS from /proc/self/status)."""
    try:
        import psutil

        return psutil.Process(os.getpid()).memory_info().rss / 2**20
    except ImportError:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    raise RuntimeError("cannot read the resident set size (no psutil, no /proc/self/status)")


def tasks(arm: armik.Arm, n: int, seed: int):
    """n (target, q0) pairs: reachable 50 %, out of reach 20 %, boundary 10 %, base 5 %, stretched start 15 %."""
    rng = np.random.default_rng(seed)
    lo, hi = arm.sample_bounds()
    kinds = rng.choice(5, size=n, p=[0.5, 0.2, 0.1, 0.05, 0.15])
    for k in kinds:
        if k == 0:
            yield arm.forward(rng.uniform(lo, hi))[:2], None
        elif k == 1:
            a = rng.uniform(lo[0], hi[0])
            yield arm.base[:2] + rng.uniform(1.2, 3.0) * arm.max_reach * np.array([np.cos(a), np.sin(a)]), None
        elif k == 2:
            q = np.clip(np.zeros(arm.n), lo, hi)
            q[0] = rng.uniform(lo[0], hi[0])
            yield arm.forward(q)[:2], None
        elif k == 3:
            yield arm.base[:2].copy(), None
        else:
            q0 = np.clip(np.zeros(arm.n), arm.lower, arm.upper)
            yield arm.base[:2] + rng.uniform(0.3, 0.9) * arm.max_reach * np.array([1.0, 0.0]), q0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--solves", type=int, default=100_000)
    p.add_argument("--every", type=int, default=10_000)
    p.add_argument("--warmup", type=int, default=2_000)
    p.add_argument("--methods", nargs="+", default=["dls", "sdls", "adaptive_dls", "transpose", "pinv", "svd",
                                                    "truncated"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--reference", action="store_true", help="solve(fast=False): the reference numpy loop")
    p.add_argument("--max-growth-mb", type=float, default=20.0)
    args = p.parse_args(argv)

    arm = armik.Arm.load("planar")
    samples = [(0, rss_mb())]
    print(f"armik {armik.__version__}, {len(args.methods)} methods ({', '.join(args.methods)}), "
          f"{args.solves:,} solves, planar arm, seed {args.seed}" + (", reference loop" if args.reference else ""))
    print(f"{'solves':>9}  {'RSS MB':>8}  {'since warm-up':>13}  {'s':>7}  statuses so far")
    print(f"{0:>9,}  {samples[0][1]:8.1f}  {'':>13}  {0.0:7.1f}")
    statuses: Counter[str] = Counter()
    warm = None
    t0 = time.perf_counter()
    for i, (target, q0) in enumerate(tasks(arm, args.solves, args.seed), start=1):
        method = args.methods[i % len(args.methods)]
        r = armik.solve(arm, target, q0=q0, method=method, **({"fast": False} if args.reference and method != "mink"
                                                               else {}))
        statuses[r.status.value] += 1
        del r
        if i == args.warmup:
            gc.collect()
            warm = (i, rss_mb())
            print(f"{i:>9,}  {warm[1]:8.1f}  {'(warm-up)':>13}  {time.perf_counter() - t0:7.1f}")
        if i % args.every == 0:
            gc.collect()
            samples.append((i, rss_mb()))
            since = "" if warm is None else f"{samples[-1][1] - warm[1]:+.1f}"
            print(f"{i:>9,}  {samples[-1][1]:8.1f}  {since:>13}  {time.perf_counter() - t0:7.1f}  "
                  + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())), flush=True)
    if warm is None:
        warm = samples[0]
    last = samples[-1]
    growth = last[1] - warm[1]
    span = max(last[0] - warm[0], 1)
    later = [s for s in samples if s[0] >= warm[0]]
    peak = max(s[1] for s in later)
    print(f"\nstart {samples[0][1]:.1f} MB, after {warm[0]:,} warm-up solves {warm[1]:.1f} MB, "
          f"after {last[0]:,} solves {last[1]:.1f} MB (peak {peak:.1f} MB)")
    print(f"growth after warm-up: {growth:+.1f} MB over {span:,} solves = {1e4 * growth / span:+.3f} MB per 10,000 "
          f"solves ({2**20 * growth / span:+.1f} bytes per solve)")
    ok = growth <= args.max_growth_mb
    print("flat" if ok else f"NOT flat: more than {args.max_growth_mb:g} MB")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
