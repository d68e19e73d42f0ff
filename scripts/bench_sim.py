"""How many times faster than real time a simulated 1 s reach runs (dt = 2 ms), planar and human arm.

    python scripts/bench_sim.py [--repeats 7]

Rows per arm (computed-torque control, no hold, so 1 s of simulated time = 501 control steps):
  simulate_reach         the whole reach: target solve, IK at every step, physics
  ... solve every step   the same with `armik.solve` called at every step even when the warm
                         start has already converged (the result is identical)
  physics only (no IK)   `track` of a joint trajectory computed beforehand: control + mj_step
The figure is the median over the repeats of (simulated time / wall time).
"""

from __future__ import annotations

import argparse

import armik
from armik import simulate as sim

DURATION, DT = 1.0, 0.002
MOVES = {"planar": (0.15, 0.10, 0.0), "human": (0.10, 0.10, 0.10)}


def median_time(fn, repeats: int) -> float:
    """Median wall time (s) of fn over repeats, after a warm-up call."""
    from armik.bench import _median_wall

    return _median_wall(fn, repeats)


def count_solves(fn) -> int:
    calls = 0
    orig = sim.solve

    def counting(*a, **k):
        nonlocal calls
        calls += 1
        return orig(*a, **k)

    sim.solve = counting
    try:
        fn()
    finally:
        sim.solve = orig
    return calls - 1  # minus the solve for the target itself


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="timed repeats per row (median; default 7)")
    args = ap.parse_args()
    rows = []
    for name, move in MOVES.items():
        arm = armik.Arm.load(name)
        target = arm.forward(arm.q_home) + move

        def reach(arm=arm, target=target):
            return sim.simulate_reach(arm, target, duration=DURATION, dt=DT, hold=0.0)

        def reach_solve_every_step():
            sim._SKIP_CONVERGED_SOLVES = False
            try:
                return reach()
            finally:
                sim._SKIP_CONVERGED_SOLVES = True

        r = reach()
        traj = sim.joint_trajectory(arm, r.path, arm.q_home)
        n_steps = len(r.time)

        def physics_only(arm=arm, traj=traj):
            return sim.track(arm, traj, "computed_torque")

        for label, fn, solves in (
            ("simulate_reach", reach, count_solves(reach)),
            ("  ... solve every step", reach_solve_every_step, n_steps),
            ("physics only (no IK)", physics_only, 0),
        ):
            wall = median_time(fn, args.repeats)
            rows.append((name, label, n_steps, solves, wall, r.time[-1] / wall))
    print(f"1 s reach, dt = {DT * 1000:g} ms, computed torque, median of {args.repeats} runs\n")
    print(f"{'arm':<8}{'mode':<26}{'steps':>6}{'solves':>8}{'wall (ms)':>11}{'x real time':>13}")
    for name, label, steps, solves, wall, speed in rows:
        print(f"{name:<8}{label:<26}{steps:>6}{solves:>8}{wall * 1000:>11.1f}{speed:>13.1f}")


if __name__ == "__main__":
    main()
