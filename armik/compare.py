"""armik's methods against mink: the same arms, targets, tolerance and step budget, one table.

    python scripts/compare_mink.py --arm planar --n 500          # or: armik compare ...
    rows = armik.compare.compare(["planar"], n=50, out="cmp.csv", progress=False)

Task suites (seeded: the same `seed` gives the same targets, so the same rows apart from times):
- reachable:   n targets from forward kinematics of uniform random postures within the ranges;
               start q_home. Success: converged.
- unreachable: n targets 1.2 × max_reach from the shoulder, in directions the arm at full reach can
               point to (`arm.q_farthest`, its bending joints held); start q_home. Success: status
               unreachable with the endpoint within 1 mm of the closest reachable point (the arm at
               full reach, 0.2 × max_reach from the target).
- stretched:   n singular starts: a stretched posture (the joints that bend the arm as in
               `arm.q_farthest`, 0 for the bundled arms; the others random within range) with a
               reachable target on the arm's line, 0.3–0.9 × max_reach from the shoulder, where Jᵀe = 0
               (to rounding). A target is kept only if armik's dls reaches it from q_home (so it is
               reachable within the ranges). Success: converged.
- lecture:     the lecture's 2D example (planar 3-joint arm only): start (10°, 20°, 30°), target
               (0.5, 0.5) m. Success: converged.
- pose:        n 6-D pose targets: the site's position and orientation from forward kinematics of
               uniform random postures within the ranges (reachable by construction); start q_home.
               Success: converged, the orientation within 1e-3 rad too.
In every suite a posture inside the arm's body (the human arm's torso and head) is no success.

Columns of a row (one per arm, suite and method): see `COLUMNS`. Times are wall-clock per
`armik.solve` call, on a shared machine: compare them within one run.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import importlib.metadata
import importlib.util
import json
import os
import platform
import re
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from armik import interrupts
from armik.arm import Arm
from armik.errors import ArmikError
from armik.ik.options import DEFAULT_MAX_ITER, method_options
from armik.ik.result import IKResult, Status
from armik.ik.solve import METHODS, solve

SUITES: tuple[str, ...] = ("reachable", "unreachable", "stretched", "lecture", "pose")
ARMS: tuple[str, ...] = ("planar", "human")
DEFAULT_N = 500
LECTURE_Q0_DEG = (10.0, 20.0, 30.0)
LECTURE_TARGET = (0.5, 0.5)
UNREACHABLE_FACTOR = 1.2
UNREACHABLE_SLACK_M = 1e-3
RANGE_TOL_RAD = 1e-9

COLUMNS: dict[str, str] = {
    "arm": "arm name",
    "suite": "task suite",
    "method": "IK method",
    "n": "number of tasks",
    "success_rate": "fraction of tasks solved as the suite asks (see the suite), in [0, 1]",
    **{s.value: f"tasks that ended {s.value}" for s in Status},  # (every status: its one home)
    "iter_median": "steps taken (IKResult.iterations), median",
    "iter_p95": "steps taken, 95th percentile",
    "time_ms_median": "wall-clock time of one solve (ms), median",
    "time_ms_p95": "wall-clock time of one solve (ms), 95th percentile",
    "error_median_m": "final endpoint distance to the target (m), median",
    "error_max_m": "final endpoint distance to the target (m), largest",
    "range_violations": f"tasks with a history posture outside the joint ranges by more than {RANGE_TOL_RAD:g} rad "
                        "(m for a slide joint)",
    "max_violation_deg": "largest excursion of any history posture beyond a hinge's range (deg), 0 if none",
    "posture_diff_deg_median": "largest hinge-angle difference from mink's solution (deg), median over the "
                               "tasks where both converged (empty for the mink reference row or without mink)",
    "posture_diff_n": "tasks where both this method and mink converged",
}
TIME_COLUMNS = ("time_ms_median", "time_ms_p95")


@dataclass(frozen=True)
class ReachTask:
    """One task: reach `target` (3,) m from posture `q0` (n,) rad; for a pose, with the site's orientation
    `orientation` (3, 3) rotation matrix."""

    target: np.ndarray
    q0: np.ndarray
    orientation: np.ndarray | None = None


@dataclass(frozen=True)
class Run:
    """One solve of a task: the result and its wall-clock time (s)."""

    result: IKResult
    seconds: float


@dataclass(frozen=True)
class Solve:
    """One solve of a comparison: where it belongs (arm, suite, method, task index) and its Run."""

    arm: Arm
    suite: str
    method: str
    task: int
    run: Run


# --- task suites -------------------------------------------------------------------------

def suite_rng(seed: int, suite: str) -> np.random.Generator:
    """The generator of one suite: independent of the other suites and of the order they run in.

    Args:
        seed: the comparison's seed.
        suite: a name in `SUITES`.

    Returns:
        A new generator seeded by (seed, the suite's index).
    """
    return np.random.default_rng([seed, SUITES.index(suite)])


def bending_joints(arm: Arm) -> np.ndarray:
    """The joints whose motion from the farthest posture (`arm.q_farthest`: q = 0 for the bundled arms)
    shortens the arm (elbow, wrist); the others (shoulder rotations, pronation) keep it at full reach.

    Args:
        arm: an arm.

    Returns:
        A boolean mask (n,): True for a joint that bends the arm (tested ±0.1 rad from there).
    """
    lo, hi = arm.sample_bounds()
    far = arm.q_farthest
    bend = np.zeros(arm.n, dtype=bool)
    for i in range(arm.n):
        for d in (0.1, -0.1):
            q = far.copy()
            q[i] = np.clip(far[i] + d, lo[i], hi[i])
            if q[i] != far[i] and np.linalg.norm(arm.forward(q) - arm.base) < arm.max_reach * (1 - 1e-6):
                bend[i] = True
    return bend


def stretched_postures(arm: Arm, rng: np.random.Generator, n: int) -> np.ndarray:
    """Random postures at full reach: the bending joints as in `arm.q_farthest`, the others uniform within
    range (drawn n at a time; any that fall short of max_reach are drawn again, up to 50 rounds).

    Args:
        arm: the arm.
        rng: the random generator.
        n: how many.

    Returns:
        (k ≤ n, arm.n) rad (k < n only for an arm whose other joints rarely keep it at full reach).
    """
    bend, kept = bending_joints(arm), np.zeros((0, arm.n))
    for _ in range(50):
        q = arm.random_q(rng, n)
        q[:, bend] = arm.q_farthest[bend]
        full = [np.linalg.norm(arm.forward(p) - arm.base) >= arm.max_reach * (1 - 1e-9) for p in q]
        kept = np.vstack([kept, q[np.array(full, dtype=bool)]])
        if len(kept) >= n:
            break
    return kept[:n]


def _direction(arm: Arm, q: np.ndarray) -> np.ndarray:
    d = arm.forward(q) - arm.base
    return d / np.linalg.norm(d)


def _in_plane(arm: Arm, p: np.ndarray) -> np.ndarray:
    if arm.task_dims == 2:
        p = p.copy()
        p[2] = arm.plane_z
    return p


def make_tasks(arm: Arm, suite: str, n: int = DEFAULT_N, seed: int = 0) -> list[ReachTask]:
    """The tasks of one suite on `arm` (see the module docstring).

    Args:
        arm: the arm.
        suite: a name in `SUITES`.
        n: tasks per suite (the lecture suite has 1; the stretched one may find fewer).
        seed: the seed: the same seed gives the same tasks.

    Returns:
        The tasks (targets m, starts rad); [] for `lecture` on an arm other than the 3-joint planar one.

    Raises:
        ArmikError: for an unknown suite.
    """
    if suite not in SUITES:
        raise ArmikError(f"unknown suite {suite!r}; choose from: {', '.join(SUITES)}")
    rng = suite_rng(seed, suite)
    if suite == "reachable":
        return [ReachTask(arm.forward(q), arm.q_home.copy()) for q in arm.random_q(rng, n)]
    if suite == "pose":
        return [ReachTask(arm.forward(q), arm.q_home.copy(), arm.site_rotation(q)) for q in arm.random_q(rng, n)]
    if suite == "unreachable":
        return [ReachTask(_in_plane(arm, arm.base + UNREACHABLE_FACTOR * arm.max_reach * _direction(arm, q)),
                          arm.q_home.copy()) for q in stretched_postures(arm, rng, n)]
    if suite == "stretched":
        tasks: list[ReachTask] = []
        for _ in range(50 * n):
            if len(tasks) == n:
                break
            found = stretched_postures(arm, rng, 1)
            if not len(found):
                break
            q0 = found[0]
            r = rng.uniform(0.3, 0.9) * arm.max_reach
            target = _in_plane(arm, arm.base + r * _direction(arm, q0))
            if solve(arm, target, method="dls").converged:  # reachable within the ranges
                tasks.append(ReachTask(target, q0))
        return tasks
    q0 = np.radians(LECTURE_Q0_DEG)
    target = np.array([*LECTURE_TARGET, arm.plane_z])
    if (arm.task_dims != 2 or arm.n != 3 or np.any((q0 < arm.lower) | (q0 > arm.upper))
            or np.linalg.norm(target[:2] - arm.base[:2]) > arm.max_reach):
        return []
    return [ReachTask(target, q0)]


def success(suite: str, arm: Arm, result: IKResult) -> bool:
    """Whether a solve did what its suite asks (see the module docstring).

    Args:
        suite: the task's suite.
        arm: the arm it was solved on.
        result: the solve.

    Returns:
        True for success: converged (or for `unreachable`, unreachable within `UNREACHABLE_SLACK_M` (m)
        of the closest reachable point), at a posture not inside the arm's body.
    """
    if suite == "unreachable":
        closest = (UNREACHABLE_FACTOR - 1.0) * arm.max_reach
        done = result.status is Status.UNREACHABLE and result.error <= closest + UNREACHABLE_SLACK_M
    else:
        done = result.converged
    return done and arm.body_clearance(result.q, 1e-3) >= 0.0


# --- running and summarising -------------------------------------------------------------

def run_method(arm: Arm, tasks: Sequence[ReachTask], method: str, tol: float = 1e-4,
               max_iter: int = DEFAULT_MAX_ITER, tick: Callable[[], None] | None = None) -> list[Run]:
    """Solve every task with one method, timing each `armik.solve` call.

    Args:
        arm: the arm.
        tasks: the tasks.
        method: a method spec (see `parse_method`; mink's orientation_cost applies to pose tasks only).
        tol: the tolerance (m).
        max_iter: the step budget.
        tick: called after each solve (a progress bar's update).

    Returns:
        A `Run` per task: the result and its wall-clock time (s).

    Raises:
        ArmikError: for a bad method spec.
    """
    name, numbers = parse_method(method)
    options: dict[str, Any] = dict(numbers)  # method options, passed on through solve's **options
    for_position = {k: v for k, v in options.items() if k != "orientation_cost"}  # mink's, for a pose only
    runs = []
    interrupts.install()
    start = interrupts.mark()
    for task in tasks:
        t0 = time.perf_counter()
        result = solve(arm, task.target, q0=task.q0, method=name, tol=tol, max_iter=max_iter,
                       orientation=task.orientation, **(for_position if task.orientation is None else options))
        runs.append(Run(result, time.perf_counter() - t0))
        interrupts.check(start)  # a Ctrl-C swallowed during the solve (armik.interrupts) stops the run here
        if tick is not None:
            tick()
    return runs


def _hinges(arm: Arm) -> list[int]:
    """The indices of the arm's hinge joints (the others are slides: lengths, not angles)."""
    return [j for j in range(arm.n) if j not in arm.slides]


def _excursion(arm: Arm, q: np.ndarray, hinges_only: bool = False) -> float:
    """Largest distance (rad; m for a slide joint) of the postures q (rows, n) beyond the joint ranges, 0
    inside; with hinges_only, over the hinges alone (a figure in degrees)."""
    keep = _hinges(arm) if hinges_only else list(range(arm.n))
    if not keep:
        return 0.0
    q = np.asarray(q)[:, keep]
    return float(max(0.0, np.max(arm.lower[keep] - q), np.max(q - arm.upper[keep])))


def summarize(arm: Arm, suite: str, method: str, runs: Sequence[Run],
              reference: Sequence[Run] | None = None) -> dict[str, Any]:
    """One table row from a method's runs.

    Args:
        arm: the arm.
        suite: the suite.
        method: the method spec, for the row.
        runs: the method's runs of the suite's tasks.
        reference: mink's runs of the same tasks, for the posture difference (deg); `runs` itself
            for the reference row; None without mink.

    Returns:
        The row: the values of `COLUMNS` (times in ms, errors in m, angles in deg).
    """
    res = [r.result for r in runs]
    its = np.array([r.iterations for r in res], dtype=float)
    ms = np.array([1e3 * r.seconds for r in runs])
    err = np.array([r.error for r in res])
    statuses = [r.status for r in res]
    diff = []
    is_reference = reference is not None and runs is reference
    hinges = _hinges(arm)
    if reference is not None and not is_reference:
        for mine, ref in zip(res, (r.result for r in reference), strict=True):
            if mine.converged and ref.converged and hinges:
                diff.append(float(np.degrees(np.max(np.abs(mine.q - ref.q)[hinges]))))
    return {
        "arm": arm.name, "suite": suite, "method": method, "n": len(res),
        "success_rate": float(np.mean([success(suite, arm, r) for r in res])),
        **{s.value: statuses.count(s) for s in Status},
        "iter_median": float(np.median(its)), "iter_p95": float(np.percentile(its, 95)),
        "time_ms_median": float(np.median(ms)), "time_ms_p95": float(np.percentile(ms, 95)),
        "error_median_m": float(np.median(err)), "error_max_m": float(np.max(err)),
        "range_violations": sum(_excursion(arm, r.history.q) > RANGE_TOL_RAD for r in res),
        "max_violation_deg": float(np.degrees(max(_excursion(arm, r.history.q, hinges_only=True) for r in res))),
        "posture_diff_deg_median": float(np.median(diff)) if diff else None,
        "posture_diff_n": len(diff) if reference is not None and not is_reference else None,
    }


# --- output ------------------------------------------------------------------------------

def versions() -> dict[str, str]:
    """Versions of Python and the packages the numbers depend on.

    Returns:
        {"python": version, package: version or "not installed", ...}.
    """
    out = {"python": platform.python_version()}
    for pkg in ("armik", "mujoco", "numpy", "numba", "llvmlite", "mink", "daqp", "qpsolvers", "rerun-sdk", "tqdm"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def machine() -> dict[str, Any]:
    """The machine the times were measured on.

    Returns:
        Platform, machine, processor, CPU count and the load averages (1, 5, 15 min) now.
    """
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"platform": platform.platform(), "machine": platform.machine(),
            "processor": platform.processor() or "unknown", "cpu_count": os.cpu_count(),
            "load_average_at_start": load}


def _atomic_write(path: Path, text: str) -> None:
    """Write to a temporary file beside `path`, then move it into place (`armik.files`: never a half-written
    file, never a device or directory replaced, no directory created)."""
    from armik import files

    files.write_text(files.output_path(path, "the output"), text)


def csv_text(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as CSV.

    Args:
        rows: `summarize`'s rows.

    Returns:
        CSV text with a header and every column of `COLUMNS` (an undefined value is empty, floats
        to 12 significant digits).
    """
    import io

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(COLUMNS), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: "" if row[k] is None else (f"{row[k]:.12g}" if isinstance(row[k], float) else row[k])
                         for k in COLUMNS})
    return buf.getvalue()


def partial_path(path: str | Path) -> Path:
    """Where an unfinished run keeps its results, so that an interrupted or failed run never
    replaces an existing complete file.

    Args:
        path: the complete file's path.

    Returns:
        `<stem>.partial<suffix>` beside `path`.
    """
    path = Path(path)
    return path.with_name(f"{path.stem}.partial{path.suffix}")


def json_path(out: str | Path) -> Path:
    """The JSON written beside the CSV `out`: its suffix replaced by .json, or .json added (no suffix).

    Args:
        out: the CSV's path.
    Returns:
        The JSON's path. Raises ArmikError when it would be `out` itself (an --out ending in .json).
    """
    p = Path(out)
    js = p.with_suffix(".json") if p.suffix else p.with_name(p.name + ".json")
    if js == p:
        raise ArmikError(f"--out {p} is the CSV table; the JSON goes beside it: give a .csv name")
    return js


def write_outputs(rows: Sequence[dict[str, Any]], out: str | Path, settings: dict[str, Any],
                  complete: bool) -> tuple[Path, Path]:
    """Write the CSV and the JSON (settings, versions, machine, rows) beside it, atomically.

    Args:
        rows: the rows so far.
        out: the CSV's path.
        settings: the comparison's settings, for the JSON.
        complete: True to write at `out` (removing the partial files), False at `partial_path(out)`.

    Returns:
        (CSV path, JSON path) written.
    """
    final, final_json = Path(out), json_path(out)
    csv_path = final if complete else partial_path(final)
    js = final_json if complete else partial_path(final_json)  # (not from csv_path: "x.partial" -> "x.json")
    _atomic_write(csv_path, csv_text(rows))
    doc = {"complete": complete, "written": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
           "settings": settings, "versions": versions(), "machine": machine(), "columns": COLUMNS,
           "suites": {s: _SUITE_DOC[s] for s in settings["suites"]}, "rows": list(rows)}
    _atomic_write(js, json.dumps(doc, indent=1) + "\n")
    if complete:
        for p in (partial_path(final), partial_path(final_json)):
            p.unlink(missing_ok=True)
    return csv_path, js


_SUITE_DOC = {
    "reachable": "FK of uniform random postures within the ranges; start q_home; success = converged",
    "unreachable": f"{UNREACHABLE_FACTOR} x max_reach in directions the stretched arm can point to; start "
                   f"q_home; success = unreachable within {UNREACHABLE_SLACK_M * 1e3:g} mm of the closest point",
    "stretched": "stretched start, reachable target on the arm's line (0.3-0.9 x max_reach, J^T e = 0); "
                 "success = converged",
    "lecture": "lecture 2D example: q0 = (10, 20, 30) deg, target (0.5, 0.5) m; success = converged",
    "pose": "6-D pose: site position and orientation from FK of uniform random postures within the ranges; start "
            "q_home; success = converged (orientation within 1e-3 rad)",
}


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """A fixed-width text table of the rows, for the terminal.

    Args:
        rows: `summarize`'s rows.

    Returns:
        The table: a header, a rule and one line per row (times in ms, errors in m, angles in deg).
    """
    head = ["arm", "suite", "method", "n", "success", "conv/unr/sing/maxit", "iter med/p95", "ms med/p95",
            "err med/max (m)", "viol", "dq° vs mink"]
    lines = []
    for r in rows:
        pd = ("" if r["posture_diff_deg_median"] is None
              else f"{r['posture_diff_deg_median']:.2f} (n={r['posture_diff_n']})")
        lines.append([r["arm"], r["suite"], r["method"], str(r["n"]), f"{r['success_rate']:.3f}",
                      f"{r['converged']}/{r['unreachable']}/{r['singular']}/{r['max_iter']}",
                      f"{r['iter_median']:g}/{r['iter_p95']:g}",
                      f"{r['time_ms_median']:.2f}/{r['time_ms_p95']:.2f}",
                      f"{r['error_median_m']:.2g}/{r['error_max_m']:.2g}",
                      f"{r['range_violations']} ({r['max_violation_deg']:.1g}°)" if r["range_violations"] else "0", pd])
    widths = [max(len(h), *(len(line[i]) for line in lines)) if lines else len(h) for i, h in enumerate(head)]
    fmt = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip()  # noqa: E731
    return "\n".join([fmt(head), fmt(["-" * w for w in widths]), *map(fmt, lines)])


# --- the comparison ----------------------------------------------------------------------

def load_arms(names: Sequence[str] | None, site: str | None = None) -> list[Arm]:
    """Load the arms to compare.

    Args:
        names: bundled names or MJCF paths; None for every bundled arm that loads (a missing one is
            skipped with a note on stderr).
        site: the endpoint site of each (default: its own, as `Arm.load` picks it).

    Returns:
        The arms.

    Raises:
        ArmikError: for a named arm that does not load.
    """
    if names is not None:
        return [Arm.load(name, site=site) for name in names]
    arms = []
    for name in ARMS:
        try:
            arms.append(Arm.load(name, site=site))
        except ArmikError as exc:
            sys.stderr.write(f"compare: skipping arm {name!r}: {exc}\n")
    return arms


def parse_method(spec: str) -> tuple[str, dict[str, float]]:
    """Parse a method spec.

    Args:
        spec: "name" or "name:option=value,option=value" (e.g. "mink:lm_damping=1").

    Returns:
        (name, options): the method and its options (numbers in the options' units).

    Raises:
        ArmikError: for an unknown method, option or value.
    """
    name, _, rest = spec.partition(":")
    if name not in METHODS:
        raise ArmikError(f"unknown method {name!r}; choose from: {', '.join(METHODS)}")
    options: dict[str, float] = {}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        try:
            options[key] = float(value)
        except ValueError:
            raise ArmikError(f"method spec {spec!r}: write options as option=number, got {item!r}") from None
        if not eq:
            raise ArmikError(f"method spec {spec!r}: write options as option=number, got {item!r}")
    if name == "mink":
        from armik.ik.mink import mink_options

        mink_options(options, orientation=True)  # orientation_cost: for the pose suite (`run_method`)
    else:
        method_options(name, options)
    return name, options


def _order_methods(specs: Sequence[str]) -> list[str]:
    """Unique specs, checked, mink's first, plain "mink" leading: the reference of the posture difference."""
    specs = list(dict.fromkeys(specs))
    for spec in specs:
        parse_method(spec)
    minks = sorted((s for s in specs if parse_method(s)[0] == "mink"), key=lambda s: s != "mink")
    return minks + [s for s in specs if s not in minks]


def compare(arms: Sequence[str] | None = None, suites: Sequence[str] = SUITES, methods: Sequence[str] = METHODS,
            n: int = DEFAULT_N, seed: int = 0, out: str | Path | None = None, tol: float = 1e-4,
            max_iter: int = DEFAULT_MAX_ITER, progress: bool = True, record: str | Path | None = None,
            examples: int = 1, solves: list[Solve] | None = None, site: str | None = None) -> list[dict[str, Any]]:
    """Run every method on every suite of every arm; one row per (arm, suite, method).

    mink runs first in each suite so that the others' posture difference can be taken. With `out`
    the finished rows are written after every row to `<stem>.partial.csv` (and .json) beside it, and
    to `out` itself only when the run completes, so that an interrupted run never replaces an
    existing table; on Ctrl-C the finished rows stay in the partial files (marked incomplete) and
    KeyboardInterrupt is raised again.

    Args:
        arms, site: bundled names or MJCF paths (default: every bundled arm that loads), and the endpoint site
            of each (default: its own, as `Arm.load` picks it).
        suites: names in `SUITES`.
        methods: method specs (see `parse_method`).
        n: tasks per suite.
        seed: the suites' seed.
        out: the CSV to write (the JSON beside it), or None.
        tol: the tolerance (m).
        max_iter: the step budget.
        progress: show a progress bar on stderr.
        record, examples: a Rerun recording to write of the first `examples` tasks of each suite (all
            methods overlaid), or None.
        solves: a list to append every solve to (a `Solve`; `solves_frame` makes a table of them).

    Returns:
        The rows (see `COLUMNS`).

    Raises:
        ArmikError: for an unknown suite, method or arm, or n < 1, before the work.
    """
    from tqdm import tqdm

    suites, methods = _check_choices(suites, methods, n, record)
    if out is not None:
        json_path(out)  # an --out whose JSON would overwrite it: before the work
    arm_objs = load_arms(arms, site)
    if not arm_objs:
        raise ArmikError("no arm to compare")
    settings = {"arms": [a.name for a in arm_objs], "site": site, "suites": suites, "methods": methods, "n": int(n),
                "seed": int(seed), "tol": tol, "max_iter": max_iter,
                "mink_options": _mink_defaults() if "mink" in methods else None}

    pairs = [(arm, suite) for arm in arm_objs for suite in suites]
    skipped: list[str] = []
    planned = [(arm, suite, _tasks_or_none(arm, suite, n, seed, skipped))
               for arm, suite in tqdm(pairs, desc="task suites", file=sys.stderr, disable=not progress, leave=False)]
    plan = [(arm, suite, tasks) for arm, suite, tasks in planned if tasks]
    if skipped:
        settings["skipped"] = skipped
    if not plan:
        raise ArmikError("no task suite applies: " + "; ".join(skipped))
    rows: list[dict[str, Any]] = []
    examples_runs: dict[str, list[tuple[str, IKResult]]] = {}
    bar = tqdm(total=sum(len(t) for _, _, t in plan) * len(methods), file=sys.stderr, disable=not progress,
               unit="solve", dynamic_ncols=True)
    try:
        for arm, suite, tasks in plan:
            reference = None
            for method in methods:
                bar.set_description(f"{arm.name}/{suite}/{method}")
                runs = run_method(arm, tasks, method, tol, max_iter, tick=bar.update)
                if method == "mink" or (reference is None and parse_method(method)[0] == "mink"):
                    reference = runs
                rows.append(summarize(arm, suite, method, runs, reference))
                _keep(examples_runs, solves, arm, suite, method, runs, examples)
                if out is not None:
                    write_outputs(rows, out, settings, complete=False)
    except KeyboardInterrupt:
        bar.close()
        _keep_finished(rows, out, settings)
        raise
    bar.close()
    if out is not None:
        write_outputs(rows, out, settings, complete=True)
    if record is not None:
        write_recording(record, examples_runs, {a.name: a for a in arm_objs})
    return rows


def _tasks_or_none(arm: Arm, suite: str, n: int, seed: int, skipped: list[str]) -> list[ReachTask] | None:
    """The suite's tasks, or None (said on stderr, noted in `skipped`) for a suite built on the stretched
    arm, on an arm that has no stretched posture at q = 0 (e.g. MyoArm: its shoulder's ranges exclude it)."""
    try:
        return make_tasks(arm, suite, n, seed)
    except ArmikError as exc:
        if not suite.startswith(("unreachable", "stretched")):
            raise
        skipped.append(f"{arm.name}/{suite}: {exc}")
        sys.stderr.write(f"armik compare: skipping {arm.name}/{suite}: {exc}\n")
        return None


def _keep(examples_runs: dict[str, list[tuple[str, IKResult]]], solves: list[Solve] | None, arm: Arm, suite: str,
          method: str, runs: Sequence[Run], examples: int) -> None:
    """Keep the first `examples` runs for the recording (labelled) and, with `solves`, every run."""
    for i, run in enumerate(runs[:examples]):
        label = re.sub(r"[^A-Za-z0-9_.\-]", "_", f"{suite}{i}.{method}")
        examples_runs.setdefault(arm.name, []).append((label, run.result))
    if solves is not None:
        solves.extend(Solve(arm, suite, method, i, run) for i, run in enumerate(runs))


def solves_rows(solves: Sequence[Solve]) -> list[dict[str, Any]]:
    """Every solve of a comparison as a row (a dict), one per (arm, suite, method, task).

    Columns: `arm`, `suite`, `method`, `task` (its index in the suite), `status`, `success` (as the
    suite counts it), `iterations`, `restarts`, `error_m` (final distance, m), `orientation_error_rad`
    (rad, a pose's; else empty), `time_ms` (wall-clock, ms), `target_x_m`/`_y_m`/`_z_m` (m), then
    `<joint>_start_deg` and `<joint>_deg` (the start and the returned posture, degrees; missing for the
    joints of another arm).

    Args:
        solves: what `compare(..., solves=[])` collected.

    Returns:
        The rows, in the order of `solves`.
    """
    from armik import tables

    records = []
    for s in solves:
        r = s.run.result
        row: dict[str, Any] = {"arm": s.arm.name, "suite": s.suite, "method": s.method, "task": s.task,
                               "status": r.status.value, "success": success(s.suite, s.arm, r),
                               "iterations": r.iterations, "restarts": r.restarts, "error_m": r.error,
                               "orientation_error_rad": r.orientation_error, "time_ms": 1e3 * s.run.seconds}
        row.update({f"target_{a}_m": float(v) for a, v in zip("xyz", r.target, strict=False)})
        row.update(zip(tables.joint_columns(r.joint_names, len(r.q), "_start_deg", r.slides),
                       tables.readable(r.q0, r.slides), strict=True))
        row.update(zip(tables.joint_columns(r.joint_names, len(r.q), "_deg", r.slides), tables.readable(r.q, r.slides),
                       strict=True))
        records.append(row)
    return records


def solves_frame(solves: Sequence[Solve]) -> Any:
    """`solves_rows` as a tidy pandas DataFrame (NaN for the joints of another arm). Needs pandas.

    Args:
        solves: what `compare(..., solves=[])` collected.

    Returns:
        The DataFrame (len(solves) rows).

    Raises:
        ArmikError: without pandas.
    """
    from armik import tables

    return tables.pandas().DataFrame.from_records(solves_rows(solves))


def _check_choices(suites: Sequence[str], methods: Sequence[str], n: int,
                   record: str | Path | None) -> tuple[list[str], list[str]]:
    """The suites and methods, unique and checked (mink's first), after checking n and the recorder."""
    suites = list(dict.fromkeys(suites))
    for s in suites:
        if s not in SUITES:
            raise ArmikError(f"unknown suite {s!r}; choose from: {', '.join(SUITES)}")
    ordered = _order_methods(methods)
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ArmikError(f"n must be a whole number >= 1, got {n!r}")
    if record is not None:
        _recorder()  # fail before the work, not after it
    return suites, ordered


def _keep_finished(rows: list[dict[str, Any]], out: str | Path | None, settings: dict[str, Any]) -> None:
    """On an interrupt: the finished rows into the partial files (with `out`), and a note on stderr."""
    if out is not None:
        csv_path, _ = write_outputs(rows, out, settings, complete=False)
        sys.stderr.write(f"compare: interrupted; {len(rows)} finished row(s) written to {csv_path} "
                         f"(and .json, marked incomplete); {Path(out).name} was left as it was\n")
    else:
        sys.stderr.write(f"compare: interrupted after {len(rows)} finished row(s)\n")


def _mink_defaults() -> dict[str, float]:
    from armik.ik.mink import MINK_OPTIONS

    return dict(MINK_OPTIONS)


def _recorder() -> Callable[..., Path]:
    """armik.recording's `record` function, or ArmikError if this checkout does not have it yet."""
    if importlib.util.find_spec("armik.recording") is None:
        raise ArmikError("--record needs the Rerun recording module armik.recording, which this armik does not "
                         "have yet; run without --record")
    from armik.recording import record

    return record


def write_recording(path: str | Path, runs: dict[str, list[tuple[str, IKResult]]], arms: dict[str, Arm]) -> list[Path]:
    """One Rerun recording per arm overlaying the example runs.

    Args:
        path: the recording (`<stem>_<arm>.rrd` beside it for each of several arms).
        runs: (label, result) pairs by arm name.
        arms: the arms by name.

    Returns:
        The paths written.
    """
    record = _recorder()
    path = Path(path)
    written = []
    for name, labelled in runs.items():
        p = path if len(runs) == 1 else path.with_name(f"{path.stem}_{name}{path.suffix or '.rrd'}")
        record([r for _, r in labelled], p, labels=[label for label, _ in labelled], arm=arms[name])
        written.append(p)
    return written


# --- command line ------------------------------------------------------------------------

def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the comparison's options (shared by scripts/compare_mink.py and `armik compare`).

    Args:
        p: the parser to add them to.

    Returns:
        `p`.
    """
    p.add_argument("--arm", nargs="+", default=None, metavar="ARM",
                   help=f"arms to compare: bundled names or MJCF paths (default: {' '.join(ARMS)}, those available)")
    p.add_argument("--site", default=None, help="endpoint site of the arms, a MuJoCo site of the model (default: "
                                                "each arm's own, as armik reach picks it)")
    p.add_argument("--suite", nargs="+", default=list(SUITES), choices=SUITES, metavar="SUITE",
                   help=f"task suites: {', '.join(SUITES)} (default: all)")
    p.add_argument("--methods", nargs="+", default=list(METHODS), metavar="METHOD",
                   help=f"methods (default: all): {', '.join(METHODS)}; a method may carry options, "
                        "e.g. mink:lm_damping=1 or dls:damping=0.1")
    p.add_argument("--n", type=int, default=DEFAULT_N, help=f"tasks per suite (default: {DEFAULT_N}; lecture has 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the task suites (default: 0)")
    p.add_argument("--tol", type=float, default=1e-4, help="tolerance in metres (default: 1e-4)")
    p.add_argument("--max-iter", type=int, default=DEFAULT_MAX_ITER, help=f"step budget (default: {DEFAULT_MAX_ITER})")
    p.add_argument("--out", default="compare_mink.csv",
                   help="CSV file to write; the JSON goes beside it (default: compare_mink.csv)")
    p.add_argument("--record", default=None, metavar="PATH",
                   help="also write a Rerun recording (.rrd) of a few example targets, all methods overlaid")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def run_from_args(args: argparse.Namespace) -> int:
    """Run the comparison from parsed `add_arguments` options and print the table.

    Args:
        args: the parsed options.

    Returns:
        The exit code, 0.
    """
    rows = compare(arms=args.arm, suites=args.suite, methods=args.methods, n=args.n, seed=args.seed, out=args.out,
                   tol=args.tol, max_iter=args.max_iter, progress=not args.no_progress, record=args.record,
                   site=args.site)
    print(format_table(rows))
    print(f"\nwrote {args.out} and {json_path(args.out)}"
          + (f" and {args.record}" if args.record else ""))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """scripts/compare_mink.py.

    Args:
        argv: the arguments (default `sys.argv[1:]`).

    Returns:
        The exit code: 0 when done, 2 for a usage error, 130 when interrupted.
    """
    parser = add_arguments(argparse.ArgumentParser(prog="compare_mink", description=__doc__.split("\n")[0]))
    args = parser.parse_args(argv)
    try:
        return run_from_args(args)
    except ArmikError as exc:
        sys.stderr.write(f"compare_mink: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        return 130
