"""The `armik` command line. Angles are degrees here (radians in the Python API).

    armik                      # = armik reach: the lecture's 2D example on the planar arm
    armik reach --target 0.3 0.4 --method sdls
    armik models

Exit codes: 0 success (a reach that converged), 1 a solve that ended with another status,
2 a usage error (one line on stderr, no traceback; --verbose shows the details).
"""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Sequence

import numpy as np

from armik.arm import Arm
from armik.errors import ArmikError
from armik.solve import METHODS, IKResult, solve

# The lecture's 2D example (Laczkó & Tibold): start shoulder 10°, elbow 20°, wrist 30°; reach (0.5, 0.5) m.
LECTURE_Q0_DEG = (10.0, 20.0, 30.0)
LECTURE_TARGET = (0.5, 0.5)


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line and exit code 2."""

    def error(self, message: str) -> None:  # noqa: D401
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        raise SystemExit(2)


def _floats(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not np.isfinite(v):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="armik", description="Human reaching in MuJoCo with readable Jacobian IK.")
    p.add_argument("--verbose", action="store_true", help="show details (tracebacks) on errors")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")

    r = sub.add_parser("reach", help="solve one reach (default: the lecture's 2D example)",
                       description="Solve one reach and print the status, iterations, final joint angles "
                                   "(degrees) and the distance to the target.")
    r.add_argument("--arm", default="planar", help="planar, human, or the path of an MJCF file (default: planar)")
    r.add_argument("--site", default="hand", help="endpoint site of an MJCF file (default: hand)")
    r.add_argument("--target", type=_floats, nargs="+", metavar="M",
                   help="target x y [z] in metres (default: the lecture's (0.5, 0.5) on the planar arm, "
                        "a point in front of the body on the human arm)")
    r.add_argument("--q0", type=_floats, nargs="+", metavar="DEG",
                   help="start posture in degrees, one per joint (default: the lecture's 10 20 30 on the "
                        "planar arm, the home posture otherwise)")
    r.add_argument("--method", default="dls", choices=METHODS, metavar="METHOD",
                   help=f"IK method: {', '.join(METHODS)} (default: dls)")
    r.add_argument("--tol", type=_floats, default=1e-4, help="tolerance in metres (default: 1e-4)")
    r.add_argument("--max-iter", type=int, default=None, help="step budget (default: 500)")
    r.add_argument("--verbose", action="store_true", default=argparse.SUPPRESS, help="show details on errors")
    r.set_defaults(func=cmd_reach)

    m = sub.add_parser("models", help="list the bundled arms: joints, ranges (degrees), segment lengths, reach")
    m.add_argument("--verbose", action="store_true", default=argparse.SUPPRESS, help="show details on errors")
    m.set_defaults(func=cmd_models)
    return p


def default_target(arm: Arm) -> np.ndarray:
    """The default reach target: the lecture's (0.5, 0.5) for a planar arm within reach of it, else a
    point 60 % of the reach in front of the home posture's endpoint direction."""
    if arm.task_dims == 2 and np.hypot(*np.subtract(LECTURE_TARGET, arm.base[:2])) < arm.max_reach:
        return np.array(LECTURE_TARGET, dtype=float)
    home = arm.forward(arm.q_home)
    d = home - arm.base
    d = d / (np.linalg.norm(d) or 1.0)
    t = arm.base + 0.6 * arm.max_reach * d
    return t[:2] if arm.task_dims == 2 else t


def default_q0(arm: Arm) -> np.ndarray:
    """The lecture's start (10°, 20°, 30°) on a 3-joint planar arm whose ranges allow it, else q_home."""
    q = np.radians(LECTURE_Q0_DEG)
    if arm.task_dims == 2 and arm.n == 3 and np.all((q >= arm.lower) & (q <= arm.upper)):
        return q
    return arm.q_home.copy()


def summary(result: IKResult) -> str:
    """A short human-readable table of a solve."""
    lines = [f"status      {result.status.value}",
             f"method      {result.method}",
             f"iterations  {result.iterations}" + (f" ({result.restarts} restarts)" if result.restarts else ""),
             f"distance    {result.error:.3g} m (tol {result.tol:g} m)",
             f"endpoint    ({', '.join(f'{v:.4f}' for v in result.endpoint)}) m",
             f"target      ({', '.join(f'{v:.4f}' for v in result.target)}) m",
             "joint angles (deg):"]
    width = max(len(n) for n in result.joint_names)
    for name, a0, a in zip(result.joint_names, np.degrees(result.q0), np.degrees(result.q)):
        lines.append(f"  {name:<{width}}  {a0:8.2f} -> {a:8.2f}")
    return "\n".join(lines)


def cmd_reach(args: argparse.Namespace) -> int:
    arm = Arm.load(args.arm, site=args.site) if args.arm not in ("planar", "human") else Arm.load(args.arm)
    target = np.array(args.target) if args.target else default_target(arm)
    q0 = np.radians(args.q0) if args.q0 else default_q0(arm)
    kw = {} if args.max_iter is None else {"max_iter": args.max_iter}
    result = solve(arm, target, q0=q0, method=args.method, tol=args.tol, **kw)
    print(summary(result))
    return 0 if result.converged else 1


def cmd_models(args: argparse.Namespace) -> int:
    from armik import models

    for name in models.BUNDLED:
        try:
            arm = Arm.load(name)
        except ArmikError as exc:
            print(f"{name}: not available ({exc})")
            continue
        print(f"{name}: {models.bundled_path(name).name}, {arm.n} joints, task {arm.task_dims}-D, "
              f"max reach {arm.max_reach:.3f} m")
        width = max(len(n) for n in arm.joint_names)
        for jn, lo, hi, h in zip(arm.joint_names, np.degrees(arm.lower), np.degrees(arm.upper), np.degrees(arm.q_home)):
            print(f"  {jn:<{width}}  range {lo:7.1f} .. {hi:6.1f} deg   home {h:6.1f} deg")
        lengths = segment_lengths(arm)
        print("  segments: " + ", ".join(f"{k} {v:.3f} m" for k, v in lengths.items()))
    return 0


def segment_lengths(arm: Arm) -> dict[str, float]:
    """Distances (m) between successive distinct joint centres and from the last to the endpoint site."""
    arm.set_q(np.zeros(arm.n))
    pts = [arm.data.xanchor[j].copy() for j in arm.joint_ids] + [arm.endpoint().copy()]
    names = [arm.joint_names[i] for i in range(arm.n)] + [arm.site]
    out, prev, prev_name = {}, pts[0], names[0]
    for p, nm in zip(pts[1:], names[1:]):
        d = float(np.linalg.norm(p - prev))
        if d > 1e-9:
            out[f"{prev_name}->{nm}"] = d
            prev, prev_name = p, nm
    arm.set_q(arm.q_home)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not argv or argv[0].startswith("-") and argv[0] not in ("-h", "--help", "--verbose"):
        argv = ["reach", *argv]
    elif argv == ["--verbose"]:
        argv = ["--verbose", "reach"]
    args = parser.parse_args(argv)
    if args.command is None:
        args = parser.parse_args([*argv, "reach"])
    try:
        return args.func(args)
    except ArmikError as exc:
        if args.verbose:
            traceback.print_exc()
        sys.stderr.write(f"armik: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("armik: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
