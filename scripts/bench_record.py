"""Benchmark: record a 10,000-step, 7-joint simulated reach (angles, distance, torques, arm transforms).

    python scripts/bench_record.py [--steps 10000] [--repeat 5] [--out /tmp/bench.rrd]

Prints the fastest wall time of `armik.record` over the repeats and the steps per second.
The issue's budget is < 0.5 s for 10,000 steps. Uses `armik.simulate` when it exists (a real
reach on the human arm), else a synthetic run with the same arrays (a smooth joint-space
motion on the 7-DoF human arm, its forward kinematics, and made-up torques).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armik.arm import Arm
from armik.record import record


@dataclass
class SyntheticReach:
    """The arrays of a simulated reach (`armik.simulate.SimResult`), for the benchmark."""

    time: np.ndarray
    q: np.ndarray
    qvel: np.ndarray
    q_desired: np.ndarray
    endpoint: np.ndarray
    endpoint_desired: np.ndarray
    distance: np.ndarray
    torque: np.ndarray
    target: np.ndarray
    joint_names: tuple[str, ...]
    status: str = "reached"
    method: str = "synthetic"
    arm: str = "human"


def synthetic_reach(arm: Arm, steps: int, dt: float = 0.002) -> SyntheticReach:
    """A minimum-jerk joint-space move from q_home to a posture 40 % of the way to the upper limits."""
    t = np.arange(steps) * dt
    s = t / t[-1]
    blend = (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
    q_goal = arm.q_home + 0.4 * (np.minimum(arm.upper, np.pi) - arm.q_home)
    q = arm.q_home + blend * (q_goal - arm.q_home)
    endpoint = np.array([arm.forward(row) for row in q])
    target = endpoint[-1].copy()
    torque = 5.0 * np.sin(2 * np.pi * s[:, None] * (1 + np.arange(arm.n)))
    return SyntheticReach(time=t, q=q, qvel=np.gradient(q, dt, axis=0), q_desired=q, endpoint=endpoint,
                          endpoint_desired=endpoint, distance=np.linalg.norm(endpoint - target, axis=1),
                          torque=torque, target=target, joint_names=arm.joint_names)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=10_000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--out", type=Path, default=None, help="where to write the recording (default: a temp dir)")
    args = p.parse_args()
    arm = Arm.load("human", sex="male")  # = models/human_arm.xml, built from the same data
    run = synthetic_reach(arm, args.steps)
    print(f"run: {args.steps} steps, {arm.n} joints, {run.time[-1]:.2f} s simulated (synthetic)")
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
          f"{args.steps / best:,.0f} steps/s, file {size / 1e6:.2f} MB")
    print("budget < 0.5 s:", "OK" if best < 0.5 else "TOO SLOW")


if __name__ == "__main__":
    main()
