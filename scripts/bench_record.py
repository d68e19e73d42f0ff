"""Benchmark: record a 10,000-step, 7-joint simulated reach (angles, distance, torques, arm transforms).

    python scripts/bench_record.py [--repeat 5] [--out reach.rrd]

Simulates a 20 s reach of the 7-DoF human arm (`armik.simulate.simulate_reach`, 19.7 s movement
+ 0.3 s hold at dt = 2 ms: 10,001 steps), then times `armik.record` on it and prints the fastest
wall time over the repeats and the steps per second. The issue's budget is < 0.5 s.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from armik.arm import Arm
from armik.cli import default_target
from armik.recording import record
from armik.simulate import simulate_reach


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--out", type=Path, default=None, help="keep the recording here (default: a temp dir)")
    args = p.parse_args()
    arm = Arm.load("human")
    t0 = time.perf_counter()
    run = simulate_reach(arm, default_target(arm), duration=19.7, hold=0.3)
    steps = len(run.time)
    print(f"run: {steps} steps, {arm.n} joints, {run.time[-1]:.2f} s simulated, status {run.status.value} "
          f"(simulated in {time.perf_counter() - t0:.1f} s)")
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / "bench.rrd"
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            record(run, out, arm=arm)
            times.append(time.perf_counter() - t0)
        size = out.stat().st_size
    best = min(times)
    print(f"record: {best:.3f} s (fastest of {args.repeat}; all: {', '.join(f'{x:.3f}' for x in times)}), "
          f"{steps / best:,.0f} steps/s, file {size / 1e6:.2f} MB")
    print("budget < 0.5 s:", "OK" if best < 0.5 else "TOO SLOW")


if __name__ == "__main__":
    main()
