"""The `armik` command line. Angles are degrees here (radians in the Python API).

    armik                      # = armik reach: the lecture's 2D example on the planar arm
    armik reach --target 0.3 0.4 --method sdls
    armik reach --arm human --simulate
    armik compare --n 100
    armik bench --quick
    armik models
    armik view reach.rrd

Exit codes: 0 success (a reach that converged), 1 a solve that ended with another status,
2 a usage error (one line on stderr, no traceback; --verbose shows the details).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import mujoco
import numpy as np

from armik import tables
from armik.arm import Arm
from armik.errors import ArmikError, SimulationInterrupted, positive
from armik.files import exclusive
from armik.ik.options import as_quat
from armik.ik.result import IKResult
from armik.ik.solve import METHODS, solve

if TYPE_CHECKING:
    from armik.simulate import SimResult

# The lecture's 2D example (Laczkó & Tibold): start shoulder 10°, elbow 20°, wrist 30°; reach (0.5, 0.5) m.
LECTURE_Q0_DEG = (10.0, 20.0, 30.0)
LECTURE_TARGET = (0.5, 0.5)
HUMAN_TARGET_DIRECTION = (0.8, 0.0, 0.1)  # × max_reach from the shoulder: forward (x) and up (z)


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line and exit code 2; `subcommands`: the parsers of the
    top level's sub-commands, by name."""

    subcommands: dict[str, _Parser]

    def error(self, message: str) -> NoReturn:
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


def _count(text: str) -> int:
    """A whole number, also written as 1e15 (as --max-iter's help gives its ceiling)."""
    try:
        return int(text)
    except ValueError:
        pass
    v = _floats(text)
    if v != int(v) or abs(v) > 2.0**63:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}")
    return int(v)


def build_parser() -> _Parser:
    """The `armik` argument parser.

    Returns:
        The parser of the command line: its sub-commands set `func`, the function that runs them.
    """
    p = _Parser(prog="armik", description="Human reaching in MuJoCo with readable Jacobian IK.")
    p.add_argument("--verbose", action="store_true", help="show details (tracebacks) on errors")
    p.add_argument("--version", action="version", version=f"armik {package_version()}",
                   help="print armik's version and exit")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    p.subcommands = sub.choices

    r = sub.add_parser("reach", help="solve one reach (default: the lecture's 2D example)",
                       description="Solve one reach and print the status, iterations, final joint angles "
                                   "(degrees) and the distance to the target.")
    r.add_argument("--arm", default="planar", help="planar, human, myoarm, myoelbow (MyoSuite's, the myo extra), "
                                                   "or the path of an MJCF file (default: planar)")
    r.add_argument("--muscles", action="store_true",
                   help="the planar arm driven by its eight muscles (MoBL's parameters) instead of torque motors")
    _add_subject_arguments(r)
    r.add_argument("--site", default=None, help="endpoint site, a MuJoCo site of the model (default: hand, the "
                                                "bundled arms' fingertip, or the model's one moving site off the "
                                                "tendon paths; a myo model's own)")
    r.add_argument("--target", type=_floats, nargs="+", metavar="M",
                   help="target x y [z] in metres (default: the lecture's (0.5, 0.5) on the planar arm, "
                        "a point in front of the body on the human arm, else the endpoint at the middle of "
                        "the joint ranges)")
    r.add_argument("--q0", type=_floats, nargs="+", metavar="DEG",
                   help="start posture in degrees, one per joint (default: the lecture's 10 20 30 on the "
                        "planar arm, the home posture otherwise)")
    r.add_argument("--method", default="dls", choices=METHODS, metavar="METHOD",
                   help=f"IK method: {', '.join(METHODS)} (default: dls)")
    r.add_argument("--tol", type=_floats, default=None, help="tolerance in metres (default: 1e-4)")
    r.add_argument("--max-iter", type=_count, default=None, help="step budget (default: 500; at most 1e15)")
    r.add_argument("--time-limit", type=_floats, default=None, metavar="S",
                   help="wall-clock seconds a solve may take (default: none); then it ends with status time_limit")
    r.add_argument("--orientation", type=_floats, nargs="+", metavar="DEG",
                   help="target orientation of the endpoint site (a 6-D pose target): 3 Euler angles in degrees, "
                        "as MJCF's euler (eulerseq xyz: about x, then the new y, then the new z), or 4 numbers, a "
                        "quaternion w x y z; converged then also needs the rotation within 1e-3 rad")
    r.add_argument("--secondary", choices=("posture", "limits", "manipulability"), default=None,
                   help="null-space objective for a redundant arm: posture, limits or manipulability")
    _add_simulation_arguments(r)
    r.add_argument("--out", default="reach.rrd", help="Rerun recording to write (default: reach.rrd)")
    r.add_argument("--no-record", action="store_true", help="do not write a recording")
    r.add_argument("--spawn", action="store_true", help="open the recording in the Rerun viewer")
    r.add_argument("--plot", default=None, metavar="PNG",
                   help="also save a figure of the joint angles and the distance (needs armik[plot])")
    r.add_argument("--csv", default=None, metavar="FILE",
                   help="also save the run as a CSV table, one row per iteration or time step (units in the column "
                        "names)")
    r.set_defaults(func=cmd_reach)

    m = sub.add_parser("models", help="list the bundled arms: joints, ranges (degrees), segment lengths, reach")
    m.set_defaults(func=cmd_models)

    v = _add_view_parser(sub)

    c = sub.add_parser("compare", help="armik's methods against mink on seeded task suites (table, CSV, JSON)",
                       description="Run every armik method and mink on the same seeded task suites and print a "
                                   "table, one row per (arm, suite, method); writes CSV and JSON.")
    from armik.compare import add_arguments as add_compare_arguments

    add_compare_arguments(c)
    c.add_argument("--plot", default=None, metavar="PNG", help="also save a figure of success rate and solve time")
    c.add_argument("--csv", default=None, metavar="FILE",
                   help="also save every solve as a CSV table, one row per (arm, suite, method, task)")
    c.set_defaults(func=cmd_compare)

    b = sub.add_parser("bench", help="speed: per-iteration cost against MuJoCo's floor, against mink, simulation, "
                                     "recording, solve_many")
    _add_bench_arguments(b)
    b.set_defaults(func=cmd_bench)

    for sp in (r, m, v, c, b):
        sp.add_argument("--verbose", action="store_true", default=argparse.SUPPRESS, help="show details on errors")
    return p


def _add_subject_arguments(r: argparse.ArgumentParser) -> None:
    """`armik reach`'s subject of the bundled arms (`Arm.load`'s height, mass, sex, side)."""
    r.add_argument("--height", type=_floats, default=None, metavar="M",
                   help="the subject's height, m, for --arm planar or human (default: 1.75)")
    r.add_argument("--mass", type=_floats, default=None, metavar="KG",
                   help="the subject's mass, kg, for --arm planar or human (default: 75)")
    r.add_argument("--sex", choices=("male", "female"), default=None,
                   help="which of de Leva's (1996) columns, for --arm planar or human (default: male)")
    r.add_argument("--side", choices=("right", "left"), default=None,
                   help="which arm, for --arm human (default: right)")


def _add_simulation_arguments(r: argparse.ArgumentParser) -> None:
    """`armik reach`'s options of a simulated reach (--simulate and its settings)."""
    r.add_argument("--simulate", action="store_true",
                   help="simulate the reach in physics (minimum-jerk hand path, IK at every step, computed torque; "
                        "through the muscles by static optimization on a muscle-driven arm)")
    r.add_argument("--duration", type=_floats, default=None, help="movement time of a simulated reach, s (default: 1)")
    r.add_argument("--motors", action="store_true",
                   help="simulate with a torque motor in place of each joint's actuator (armik.with_motors; "
                        "--simulate does so by itself, and says so, when the joints have position servos)")
    r.add_argument("--controller", choices=("computed_torque", "muscles", "pd", "off"), default=None,
                   help="controller of a simulated reach (default: muscles on a muscle-driven arm, else "
                        "computed_torque; off: the arm falls)")
    r.add_argument("--hold", type=_floats, default=None, help="settling time recorded after a simulated reach, s "
                                                            "(default: 0.3)")
    r.add_argument("--dt", type=_floats, default=None, help="control step of a simulated reach, s (default: the "
                                                           "model's timestep times --substeps)")
    r.add_argument("--substeps", type=int, default=None, help="physics steps per control step, the controls held "
                                                         "between (default: 1; MyoSuite's 100 Hz on MyoArm: 5)")


def _add_view_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """The `armik view` sub-command's parser."""
    v = sub.add_parser("view", help="open a recording (.rrd) in the Rerun viewer, or serve it to a browser (--web)",
                       description="Open a recording in the native Rerun viewer (needs a display), or with --web "
                                   "serve it to the Rerun web viewer on 127.0.0.1 and print the address to open "
                                   "(on a remote machine: ssh -L 9090:127.0.0.1:9090 -L 9876:127.0.0.1:9876 HOST).")
    v.add_argument("file", help="the .rrd file")
    v.add_argument("--web", action="store_true", help="serve to the web viewer on 127.0.0.1 instead; Ctrl-C stops it")
    v.add_argument("--port", type=int, default=9090, help="--web: the web viewer's HTTP port (default: 9090; 0: any "
                                                          "free port)")
    v.add_argument("--grpc-port", type=int, default=9876, help="--web: the port that serves the recording "
                                                               "(default: 9876; 0: any free port)")
    v.set_defaults(func=cmd_view)
    return v


def _add_bench_arguments(b: argparse.ArgumentParser) -> None:
    try:
        from armik import bench
    except ImportError:
        b.set_defaults(bench_missing=True)
        return
    bench.add_arguments(b)


def default_target(arm: Arm) -> np.ndarray:
    """The default reach target of `armik reach`.

    Args:
        arm: the arm to reach with.

    Returns:
        The target (m): the lecture's (0.5, 0.5) for a 3-joint planar arm (the lecture's) within reach
        of it; for the human arm a point ahead of the shoulder, (3,); else the endpoint at the middle of
        the joint ranges (q_home for a joint without a range), which the arm reaches whatever its
        ranges (a point at a fraction of the reach can lie where an elbow that cannot straighten or
        fold never gets), or, when that is within a tenth of the reach of the home endpoint, the
        endpoint at the first of 16 seeded random postures (`Arm.random_q`, seed 0) that is not (the
        farthest if none): a point some posture reaches, never one that only looks near; (2,) for a
        planar arm, (3,) otherwise.
    """
    if arm.task_dims == 2 and arm.n == 3 and np.hypot(*np.subtract(LECTURE_TARGET, arm.base[:2])) < arm.max_reach:
        return np.array(LECTURE_TARGET, dtype=float)
    if arm.name in ("human", "human_left"):  # straight ahead of the shoulder, a little above it: 0.8 of the reach
        return arm.base + arm.max_reach * np.array(HUMAN_TARGET_DIRECTION)
    home = arm.forward(arm.q_home)
    ranged = np.isfinite(arm.lower) & np.isfinite(arm.upper)
    middle = 0.5 * (np.where(ranged, arm.lower, 0.0) + np.where(ranged, arm.upper, 0.0))
    postures = [np.where(ranged, middle, arm.q_home), *arm.random_q(np.random.default_rng(0), size=16)]
    points = [arm.forward(q) for q in postures]  # (the middle is the start on an unlimited arm: it says little)
    far = [t for t in points if np.linalg.norm(t - home) >= 0.1 * arm.max_reach]
    t = far[0] if far else max(points, key=lambda p: float(np.linalg.norm(p - home)))
    arm.set_q(arm.q_home)
    return t[:2] if arm.task_dims == 2 else t


def default_q0(arm: Arm) -> np.ndarray:
    """The default start posture of `armik reach`.

    Args:
        arm: the arm to reach with.

    Returns:
        (n,) rad: the lecture's start (10°, 20°, 30°) on a 3-joint planar arm whose ranges allow
        it, else a copy of `arm.q_home`.
    """
    q = np.radians(LECTURE_Q0_DEG)
    if arm.task_dims == 2 and arm.n == 3 and np.all((q >= arm.lower) & (q <= arm.upper)):
        return q
    return arm.q_home.copy()


def summary(result: IKResult) -> str:
    """A short human-readable table of a solve.

    Args:
        result: the solve.

    Returns:
        Lines of text: status, method, iterations, distance (m), endpoint and target (m), and each
        joint's start and final angle (deg).
    """
    lines = [f"status      {result.status.value}",
             f"method      {result.method}",
             f"iterations  {result.iterations}" + (f" ({result.restarts} restarts)" if result.restarts else ""),
             f"distance    {result.error:.3g} m (tol {result.tol:g} m)",
             *([f"orientation {math.degrees(result.orientation_error):.3g} deg off the target orientation"]
               if result.orientation_error is not None else []),
             f"endpoint    ({', '.join(f'{v:.4f}' for v in result.endpoint)}) m",
             f"target      ({', '.join(f'{v:.4f}' for v in result.target)}) m",
             *([f"note        {result.note}"] if result.note else []),
             "joint angles (deg" + ("; slide joints m" if result.slides else "") + "):"]
    width = max(len(n) for n in result.joint_names)
    start, end = tables.readable(result.q0, result.slides), tables.readable(result.q, result.slides)
    for j, name in enumerate(result.joint_names):
        digits = 4 if j in result.slides else 2
        lines.append(f"  {name:<{width}}  {start[j]:8.{digits}f} -> {end[j]:8.{digits}f}"
                     + (" m" if j in result.slides else ""))
    return "\n".join(lines)


_WITHIN_STRENGTH = "within the motors' limits (on the bundled arms: the subject's strength)"
_MUSCLES_STRENGTH = "the muscles' (no motors): what they could not produce is the reserve, below"


def sim_summary(sim: SimResult) -> str:
    """A short table of a simulated reach.

    Args:
        sim: the simulated reach.

    Returns:
        Lines of text: status, timing (s, ms), final distance (m), hand speeds (m/s), the largest
        deviation from the straight line (mm), and each joint's start and end angle (deg) and peak
        torque (N·m, rigid-body) and the motor's limits ("(muscles)" where muscles, not motors, drive it),
        and what the reach needed beyond them.
    """
    lines = [f"status        {sim.status.value}",
             f"method        {sim.method} ({sim.controller} control)",
             f"duration      {sim.duration:g} s + {sim.hold:g} s hold, dt {sim.dt * 1e3:g} ms",
             f"distance      {sim.final_distance:.3g} m at the end",
             f"peak speed    {sim.peak_speed:.3f} m/s (mean {sim.mean_speed:.3f} m/s, ratio "
             f"{sim.peak_speed / max(sim.mean_speed, 1e-12):.2f})",
             f"path error    {sim.path_deviation * 1e3:.2f} mm largest deviation from the straight line",
             f"strength      {sim.note or (_MUSCLES_STRENGTH if sim.muscles else _WITHIN_STRENGTH)}",
             *([f"stopped       {sim.stopped_short}"] if sim.stopped_short else []),
             "joint          start (deg)   end (deg)   peak torque (N·m)   limits (N·m)"]
    width = max(len(n) for n in sim.joint_names)
    q = tables.readable(sim.q[[0, -1]], sim.slides)
    for j, name in enumerate(sim.joint_names):
        unit, digits = (" (m, N)", 4) if j in sim.slides else ("", 2)
        limits = "   (muscles)" if sim.muscles and not np.isfinite([sim.torque_low[j], sim.torque_high[j]]).any() \
            else f"   {sim.torque_low[j]:7.1f} .. {sim.torque_high[j]:.1f}"
        lines.append(f"  {name:<{width}}  {q[0, j]:10.{digits}f}  {q[1, j]:10.{digits}f}"
                     f"  {sim.peak_torque[j]:10.2f}{limits}{unit}")
    if sim.muscles:
        lines += _muscle_lines(sim)
    return "\n".join(lines)


def _muscle_lines(sim: SimResult) -> list[str]:
    """The muscles of a muscle-driven reach: the most active (peak activation), and the reserves."""
    peak = sim.activation.max(axis=0)
    top = np.argsort(-peak)[:5]
    used = np.abs(sim.reserve).max(axis=1) > 0
    rms = float(np.sqrt(np.mean(sim.reserve ** 2)) / max(np.sqrt(np.mean(sim.applied_torque ** 2)), 1e-300))
    return [f"muscles       {len(sim.muscles)}; most active (peak activation): "
            + ", ".join(f"{sim.muscles[i]} {peak[i]:.2f}" for i in top),
            f"reserve       {used.mean() * 100:.1f} % of steps, largest {np.abs(sim.reserve).max():.3g} N·m, "
            f"{rms * 100:.2f} % of the torque (RMS)"]


def _check_output(path: str, what: str) -> Path:
    """Fail before the work if `path` cannot be written (`armik.files.output_path`: never creates a directory)."""
    from armik import files

    return files.output_path(path, what)


SIMULATION_ONLY = ("duration", "motors", "controller", "hold", "dt", "substeps")
"""`armik reach`'s options that only a simulated reach reads."""
SOLVE_ONLY = ("tol", "max_iter", "time_limit", "orientation", "secondary")
"""`armik reach`'s options that only a single IK solve reads (a simulated reach solves at every step)."""


def _simulation_only(args: argparse.Namespace) -> None:
    """ArmikError when options are given that this reach would not read: a simulated reach's without
    --simulate, a single solve's with it."""
    names = SOLVE_ONLY if args.simulate else SIMULATION_ONLY
    given = [f"--{name.replace('_', '-')}" for name in names if getattr(args, name, None) not in (None, False)]
    if given:
        what = "a single IK solve (without --simulate)" if args.simulate else "a simulated reach (--simulate)"
        raise ArmikError(f"{', '.join(given)} {'is' if len(given) == 1 else 'are'} for {what}")


def orientation_quat(values: Sequence[float]) -> np.ndarray:
    """`--orientation`'s numbers as a unit quaternion (w, x, y, z).

    Args:
        values: 3 Euler angles in degrees, MJCF's convention with eulerseq "xyz" (intrinsic: about x, then
            the new y, then the new z; MuJoCo's `mju_euler2Quat`), or a quaternion w x y z (`options.as_quat`
            normalises and checks it, as for `solve`).
    Returns:
        (4,) quaternion. Raises ArmikError for another count or a zero quaternion.
    """
    v = np.asarray(values, dtype=float)
    if v.size == 3:
        quat = np.empty(4)
        mujoco.mju_euler2Quat(quat, np.radians(v), "xyz")
        return quat
    if v.size == 4:
        return as_quat(v)  # (a zero quaternion: its error)
    raise ArmikError(f"--orientation takes 3 Euler angles (deg) or a quaternion w x y z, got "
                     f"{' '.join(f'{x:g}' for x in v)}")


def _given(value: Any, default: Any) -> Any:
    """An option's value, or its default where it was not given (None)."""
    return default if value is None else value


def cmd_reach(args: argparse.Namespace) -> int:
    """`armik reach`: solve (or simulate) one reach, print its summary, record and plot it.

    Args:
        args: the parsed command line (angles in degrees, lengths in metres, times in seconds).

    Returns:
        The exit code: 0 if the reach converged, else 1.
    """
    if args.muscles and args.arm != "planar":
        raise ArmikError("--muscles is for the bundled planar arm (--arm planar); myoarm and myoelbow have their "
                         "muscles already")
    arm = Arm.load(args.arm, site=args.site, **_arm_options(args))
    _simulation_only(args)
    arm = _with_motors(args, arm)
    target = np.array(args.target) if args.target else default_target(arm)
    q0 = np.radians(args.q0) if args.q0 else default_q0(arm)
    out = None if args.no_record else _check_output(args.out, "the recording")
    _check_extras(args)  # a missing matplotlib or an unwritable file is a usage error before the work
    kw = {} if args.max_iter is None else {"max_iter": args.max_iter}
    if args.time_limit is not None:
        kw["time_limit"] = args.time_limit
    run: IKResult | SimResult
    interrupted = False
    if args.simulate:
        sim, interrupted = _simulate(args, arm, target, q0)
        print(sim_summary(sim))
        ok, run = sim.status.value == "converged", sim
    else:
        if args.orientation is not None:
            kw["orientation"] = orientation_quat(args.orientation)
        ik = solve(arm, target, q0=q0, method=args.method, tol=_given(args.tol, 1e-4), secondary=args.secondary, **kw)
        print(summary(ik))
        ok, run = ik.converged, ik
    if out is not None or args.spawn:
        from armik.recording import record

        written = record([run], out, arm=arm, spawn=args.spawn)
        print(f"\nrecording   {written}  (open it with: armik view {written})")
    if args.plot:
        from armik.plot import plot_runs

        print(f"plot        {plot_runs([run], args.plot)}")
    if args.csv:
        from armik.tables import write_columns

        columns = run.to_columns()
        print(f"table       {write_columns(columns, args.csv)}  ({len(columns['status'])} rows)")
    return 130 if interrupted else 0 if ok else 1


def _arm_options(args: argparse.Namespace) -> dict[str, Any]:
    """`Arm.load`'s options from --muscles and the subject's --height, --mass, --sex, --side (`Arm.load` says
    which arms take which)."""
    subject = {k: getattr(args, k) for k in ("height", "mass", "sex", "side") if getattr(args, k) is not None}
    return {**subject, **({"muscles": True} if args.muscles else {})}


def _with_motors(args: argparse.Namespace, arm: Arm) -> Arm:
    """The arm to reach with: with torque motors in place of its joints' actuators for --motors, and for
    --simulate with a torque controller on a robot whose joints have position servos (said on stderr:
    the controllers compute torques, and a reach without flags should run)."""
    from armik.control import servo_driven, with_motors

    if args.motors:
        return with_motors(arm)
    if args.simulate and args.controller in (None, "computed_torque", "pd") and servo_driven(arm):
        print(f"armik: {arm.name}'s joints are driven by position servos; simulating with torque motors in their "
              "place (their force ranges kept; armik.with_motors, --motors)", file=sys.stderr)
        return with_motors(arm)
    return arm


def _simulate(args: argparse.Namespace, arm: Arm, target: np.ndarray, q0: np.ndarray) -> tuple[SimResult, bool]:
    """`armik reach --simulate`'s reach, and whether Ctrl-C stopped it (then the part simulated, which
    is reported and recorded as a whole reach would be, before exit 130)."""
    from armik.simulate import simulate_reach

    try:
        sim = simulate_reach(arm, target, duration=_given(args.duration, 1.0), q0=q0, method=args.method,
                             controller=args.controller, hold=_given(args.hold, 0.3), dt=args.dt,
                             substeps=_given(args.substeps, 1))
    except SimulationInterrupted as stop:
        if stop.result is None or len(stop.result.time) < 3:
            raise KeyboardInterrupt from None
        print(f"interrupted after {stop.steps} of {stop.total} steps; the part simulated:")
        return stop.result, True
    return sim, False


def _check_extras(args: argparse.Namespace) -> None:
    """Fail before the work when --plot or --csv cannot be written, or --plot has no matplotlib."""
    if getattr(args, "plot", None):
        from armik.plot import _check_out, _pyplot

        _check_out(args.plot)
        _pyplot()
    if getattr(args, "csv", None):
        _check_output(args.csv, "the table")


def _check_run_args(args: argparse.Namespace) -> None:
    """compare's and bench's --seed, --out and --record checked before the work (ArmikError: exit 2).

    Args:
        args: the parsed command line.
    Returns:
        None.
    """
    from armik.ik.options import MAX_ITER_CEILING, whole

    if getattr(args, "seed", None) is not None:
        whole("--seed", args.seed, 0)
    if getattr(args, "tol", None) is not None:
        positive("--tol", args.tol, "m")
    if getattr(args, "max_iter", None) is not None:
        whole("--max-iter", args.max_iter, 1, MAX_ITER_CEILING)
    from armik import files

    for flag, what in (("out", "the output"), ("record", "the recording")):
        if getattr(args, flag, None) is not None:
            path = _check_output(getattr(args, flag), what)
            if flag == "out" and files.is_device(path):  # its partial files and JSON would land beside it
                raise ArmikError(f"--out {path} is a device: {args.command} writes partial files (and compare a JSON) "
                                 "beside its output; give a file in a writable directory")


def package_version() -> str:
    """armik's version: the installed distribution's, else the package's `__version__`.

    Returns:
        The version string, e.g. "0.1.0".
    """
    import importlib.metadata

    import armik

    try:
        return importlib.metadata.version("armik")
    except importlib.metadata.PackageNotFoundError:
        return armik.__version__


def cmd_view(args: argparse.Namespace) -> int:
    """`armik view FILE`: open a recording in the Rerun viewer and wait for it to close; with --web, serve
    it to the web viewer on 127.0.0.1 until Ctrl-C (or SIGTERM), then stop the server.

    Args:
        args: the parsed command line (`file`: the .rrd; `web`, `port`, `grpc_port`).

    Returns:
        The exit code, 0 (errors, e.g. no display or a viewer that fails, raise ArmikError: exit 2).
    """
    from armik.recording import check_recording, stop, view, view_web

    path = check_recording(args.file)
    if not args.web:
        view(path, wait=True)
        return 0
    web = view_web(path, web_port=args.port, grpc_port=args.grpc_port)
    proc = web.proc
    signal.signal(signal.SIGTERM, _interrupt)  # a plain kill stops the server too
    print(f"serving {path} to the Rerun web viewer on 127.0.0.1 only; open:\n{web.url}\n"
          f"(from another machine, first: ssh -L {web.web_port}:127.0.0.1:{web.web_port} "
          f"-L {web.grpc_port}:127.0.0.1:{web.grpc_port} HOST; Ctrl-C stops the server)", flush=True)
    try:
        proc.wait()
    except KeyboardInterrupt:
        print("stopped the web viewer")
        return 0
    finally:
        stop(proc)
    raise ArmikError(f"the Rerun web viewer stopped by itself (exit code {proc.returncode})")


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def cmd_compare(args: argparse.Namespace) -> int:
    """`armik compare`: run the methods and mink on the task suites; print and write the table.

    Args:
        args: the parsed command line (see `armik.compare.add_arguments`).

    Returns:
        The exit code, 0.
    """
    import armik.compare as compare

    _check_run_args(args)
    _check_extras(args)
    solves: list[compare.Solve] | None = [] if args.csv else None
    with exclusive(args.out):  # the CSV and the JSON come from one run
        rows = compare.compare(arms=args.arm, suites=args.suite, methods=args.methods, n=args.n, seed=args.seed,
                               out=args.out, tol=args.tol, max_iter=args.max_iter, progress=not args.no_progress,
                               record=args.record, solves=solves, site=args.site)
    print(compare.format_table(rows))
    also = f" and {args.record}" if args.record else ""
    print(f"\nwrote {args.out} and {compare.json_path(args.out)}{also}")
    if args.plot:
        from armik.plot import plot_comparison

        print(f"plot: {plot_comparison(rows, args.plot)}")
    if solves is not None:
        from armik.tables import write_rows

        print(f"every solve: {write_rows(compare.solves_rows(solves), args.csv)} ({len(solves)} rows)")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """`armik bench`: the speed measurements of `armik.bench`.

    Args:
        args: the parsed command line.

    Returns:
        The exit code of the benchmark run.
    """
    if getattr(args, "bench_missing", False):
        raise ArmikError("this armik has no benchmark module yet")
    from armik import bench

    _check_run_args(args)
    if args.out is None:
        return bench.run_from_args(args)
    with exclusive(args.out):
        return bench.run_from_args(args)


def cmd_models(args: argparse.Namespace) -> int:
    """`armik models`: list the bundled arms (and MyoSuite's, installed or not), their joints, ranges and
    home (deg), motor limits (N·m) where there are motors, segments (m), reach (m), and where the
    bundled arms' numbers come from.

    Args:
        args: the parsed command line (no options).

    Returns:
        The exit code, 0.
    """
    from armik import constraints, models, myo

    for name in (*models.BUNDLED, *myo.MODELS):
        if name in myo.MODELS and not myo.installed():
            print(f"{name}: {myo.MODELS[name].about}; not installed ({myo.INSTALL})")
            continue
        try:
            arm = Arm.load(name)
        except ArmikError as exc:
            print(f"{name}: not available ({exc})")
            continue
        origin = models.bundled_path(name).name if name in models.BUNDLED else "myo-sim, installed"
        print(f"{name}: {origin}, {arm.n} joints, task {arm.task_dims}-D, max reach {arm.max_reach:.3f} m"
              + (f", {len(arm.couplings)} coupled joints" if len(arm.couplings) else "")
              + (f", {len(arm.muscles)} muscles" if arm.muscles else "")
              + (" (muscles=True / --muscles: 8 muscles, docs/muscles.md)" if name == "planar" else ""))
        width = max(len(n) for n in arm.joint_names)
        columns = (arm.joint_names, np.degrees(arm.lower), np.degrees(arm.upper), np.degrees(arm.q_home))
        torque = _motor_limits(arm)
        for jn, lo, hi, h in zip(*columns, strict=True):
            print(f"  {jn:<{width}}  range {lo:7.1f} .. {hi:6.1f} deg   home {h:6.1f} deg" + torque.get(jn, ""))
        for line in constraints.describe(arm.model):
            print(f"  {line}")
        lengths = segment_lengths(arm)
        print("  segments: " + ", ".join(f"{k} {v:.3f} m" for k, v in lengths.items()))
        if name in models.BUNDLED:
            print(f"  data: {models.DATA_SOURCES}")
    return 0


def _motor_limits(arm: Arm) -> dict[str, str]:
    """Each joint's torque-motor limits as text ("   torque -7.1 .. 12.2 N·m"), for the joints with a motor."""
    from armik.control import Motors

    try:
        motors = Motors(arm, arm.model)
    except ArmikError:
        return {}
    return {jn: f"   torque {lo:6.1f} .. {hi:5.1f} N·m"
            for jn, lo, hi in zip(arm.joint_names, motors.limit_low, motors.limit_high, strict=True)}


def segment_lengths(arm: Arm) -> dict[str, float]:
    """The arm's segment lengths at q = 0. Leaves the arm at `q_home`.

    Args:
        arm: the arm.

    Returns:
        Distances (m) between successive distinct joint centres and from the last to the endpoint
        site, keyed "joint->joint" and "joint->site".
    """
    arm.set_q(np.zeros(arm.n))
    pts = [arm.data.xanchor[j].copy() for j in arm.joint_ids] + [arm.endpoint().copy()]
    names = [arm.joint_names[i] for i in range(arm.n)] + [arm.site]
    out, prev, prev_name = {}, pts[0], names[0]
    for p, nm in zip(pts[1:], names[1:], strict=True):
        d = float(np.linalg.norm(p - prev))
        if d > 1e-9:
            out[f"{prev_name}->{nm}"] = d
            prev, prev_name = p, nm
    arm.set_q(arm.q_home)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Args:
        argv: the arguments (default `sys.argv[1:]`); none, or options only, mean `reach`.

    Returns:
        The exit code: 0 success, 1 a reach that ended unconverged, 2 a usage error (one line on
        stderr), 130 interrupted.
    """
    signal.signal(signal.SIGINT, signal.default_int_handler)  # from here on Ctrl-C is a KeyboardInterrupt
    _stdout_may_close()
    try:
        return _main(argv)
    except KeyboardInterrupt:  # also during start-up (parsing, imports) and while reporting
        sys.stderr.write("armik: interrupted (finished results, if any, were kept as reported above)\n")
        return 130


def _stdout_may_close() -> None:
    """A reader that stops early (`armik reach | head -1`) ends nothing: the rest of the printout goes to
    /dev/null, and the files asked for (recording, CSV, plot) are still written, the exit code the same."""
    stream = sys.stdout
    write, flush = stream.write, stream.flush

    def to_devnull() -> None:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, stream.fileno())
        os.close(null)

    def safe_write(text: str) -> int:
        try:
            return write(text)
        except BrokenPipeError:
            to_devnull()
            return len(text)

    def safe_flush() -> None:
        try:
            flush()
        except BrokenPipeError:
            to_devnull()

    try:
        stream.fileno()
    except (AttributeError, OSError, ValueError):  # not a real file (a test's capture): nothing to guard
        return
    stream.write, stream.flush = safe_write, safe_flush  # type: ignore[method-assign]


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help", "--verbose", "--version")):
        argv = ["reach", *argv]
    elif argv == ["--verbose"]:
        argv = ["--verbose", "reach"]
    args, extra = parser.parse_known_args(argv)
    if args.command is None:
        args, extra = parser.parse_known_args([*argv, "reach"])
    if extra:  # named by the subcommand's parser, so that the help it points to is the one that lists its options
        parser.subcommands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        return args.func(args)
    except ArmikError as exc:
        if args.verbose:
            traceback.print_exc()
        sys.stderr.write(f"armik: error: {exc}\n")
        return 2
    except BrokenPipeError:  # e.g. `armik models | head`
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
