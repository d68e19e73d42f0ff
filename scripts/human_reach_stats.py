"""Issue 3 measurement: how often each IK method reaches random reachable targets with the human arm.

    python scripts/human_reach_stats.py                     # 1000 targets, every method
    python scripts/human_reach_stats.py -n 200 --methods dls sdls --restarts 5 --seed 1

Targets are the forward kinematics of seeded uniform random postures within the joint ranges
(so every one is reachable); each solve starts from q_home. Per method it prints the success
rate at tol (default 1e-4 m), the median iterations of the successes, the restarts used, whether
any returned posture leaves the ranges, and, for the failures, what they look like: status,
distance left, the smallest singular value of the position Jacobian and the joints at a limit.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

import armik


def pinned(arm: armik.Arm, q: np.ndarray, tol: float = 1e-6) -> list[str]:
    """Names of the joints within `tol` rad of a limit (with - for lower, + for upper)."""
    low, high = q <= arm.lower + tol, q >= arm.upper - tol
    return [("-" if lo else "+") + name for name, lo, hi in zip(arm.joint_names, low, high, strict=True) if lo or hi]


def sigma_min(arm: armik.Arm, q: np.ndarray) -> float:
    return float(np.linalg.svd(arm.jacobian(q), compute_uv=False)[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", type=int, default=1000, help="number of targets")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random postures")
    parser.add_argument("--tol", type=float, default=1e-4)
    parser.add_argument("--restarts", type=int, default=10, help="restarts allowed (default: armik's, 10)")
    parser.add_argument("--methods", nargs="+", default=list(armik.METHODS))
    parser.add_argument("--show", type=int, default=5, help="failures to print per method")
    args = parser.parse_args()

    arm = armik.Arm.load("human")
    q_targets = arm.random_q(np.random.default_rng(args.seed), args.n)
    targets = np.array([arm.forward(q) for q in q_targets])
    print(f"{arm!r}\n{args.n} targets (seed {args.seed}), start q_home, tol {args.tol:g} m, "
          f"restarts {args.restarts}\n")
    print(f"{'method':>13} {'success':>8} {'median it':>9} {'restarts':>8} {'solves w/ restart':>17} "
          f"{'out of range':>12} {'time':>6}")
    failures: dict[str, list] = {}
    for method in args.methods:
        t0 = time.perf_counter()
        ok, iters, restarts, with_restart, out_of_range, fails = 0, [], 0, 0, 0, []
        for i, t in enumerate(targets):
            seeded = {} if method == "mink" else {"restarts": args.restarts, "seed": i}  # mink has no restarts
            r = armik.solve(arm, t, method=method, tol=args.tol, **seeded)
            restarts += r.restarts
            with_restart += r.restarts > 0
            out_of_range += bool(np.any(r.q < arm.lower - 1e-12) or np.any(r.q > arm.upper + 1e-12))
            if r.converged and r.error <= args.tol:
                ok += 1
                iters.append(r.iterations)
            else:
                fails.append((i, r))
        dt = time.perf_counter() - t0
        med = f"{np.median(iters):.0f}" if iters else "-"
        print(f"{method:>13} {100 * ok / args.n:7.1f}% {med:>9} {restarts:>8} {with_restart:>17} "
              f"{out_of_range:>12} {dt:5.1f}s")
        failures[method] = fails

    for method, fails in failures.items():
        if not fails:
            continue
        statuses = Counter(str(r.status) for _, r in fails)
        pins = Counter(p for _, r in fails for p in pinned(arm, r.q))
        errors = np.array([r.error for _, r in fails])
        sig = np.array([sigma_min(arm, r.q) for _, r in fails])
        print(f"\n{method}: {len(fails)} failures; status {dict(statuses)}; distance left median "
              f"{np.median(errors) * 1e3:.3g} mm (max {errors.max() * 1e3:.3g}); sigma_min median {np.median(sig):.3g} "
              f"m/rad (min {sig.min():.3g}); joints at a limit: {dict(pins.most_common(7))}")
        for i, r in fails[: args.show]:
            print(f"  target {i} {np.round(targets[i], 3)}: {r.status}, error {r.error * 1e3:.3g} mm, "
                  f"{r.iterations} it, {r.restarts} restarts, sigma_min {sigma_min(arm, r.q):.3g}, "
                  f"pinned {pinned(arm, r.q)}, target q {np.degrees(q_targets[i]).round(0)} deg")


if __name__ == "__main__":
    main()
