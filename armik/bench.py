"""Speed: armik against MuJoCo's own floor and against mink, on the same work, in one run.

    python scripts/bench.py                       # or: armik bench
    python scripts/bench.py --quick --out bench.json
    figures = armik.bench.run(n=500, out="bench.json", progress=False)

Sections, per arm (planar and human), each written to the JSON as soon as it is finished:

- floor:      `mj_kinematics + mj_comPos + mj_jacSite` (position Jacobian) per call, µs: from Python
              (the loop of the three calls, median of repeats) and, when numba is installed, from
              compiled code (the kernel's own calls): no IK step can cost less.
- methods:    every armik method and mink on the same `n` random reachable targets (FK of seeded
              random postures within the ranges, from q_home: `armik.compare`'s "reachable" suite):
              success rate (converged), iterations per solve, µs per iteration = total solve time /
              total iterations (per-solve overheads count) and its ratio to the Python floor measured
              just before each pass (the median over passes of each pass's ratio), median and p95 solve
              time per target, and mink's median over the method's. Times are medians over `repeats`
              passes. `path`: the share of solves that ran compiled (`armik.ik.compiled`);
              `kernel_us_per_iter`: the time inside the compiled kernel per iteration.
- simulate:   a 1 s reach (dt = 2 ms, computed torque, IK at every control step: `simulate_reach`),
              × real time, median of repeats; with `solve` called at every step even where the warm
              start has already converged; and the two halves alone (IK: `joint_trajectory`;
              physics: `track`).
- constraints: the human arm's posture constraints (`armik.constraints`): dls and sdls µs per iteration
              on the "reachable" targets against the same arm without them, passes interleaved, through
              `solve()` and inside `solve_many` (one chunk, results built).
- record:     steps per second written to an .rrd (`armik.record` of a simulated reach).
- solve_many: on `batch` targets of each arm, a loop of `solve()`, `solve_many` on one thread and
              `solve_many` on every core, timed in rounds side by side (the order rotated each round;
              7 to 25 rounds, see PAIRS): µs per iteration of the loop and of one thread, one thread
              over the loop and every core over one thread (medians of the rounds' ratios, with their
              extremes, and the fastest round of each over the other's), whether every result of both
              batches equals the loop's byte for byte, and `capacity`: how many cores a CPU-bound loop
              got in parallel processes right after (the speedup's ceiling on a shared machine).

The tasks, constraints and record sections are the human arm's: without it in `arms` they are not
run, and the table says so.

Ratios are taken within the run; the machine may be shared, so compare figures of one run. Ctrl-C
keeps the finished sections (in the JSON and the printed table) and raises `BenchInterrupted`.
"""

from __future__ import annotations

import argparse
import datetime
import functools
import json
import math
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from armik import interrupts, myo
from armik.arm import Arm
from armik.compare import machine, versions  # one definition for both reports
from armik.errors import ArmikError
from armik.ik import compiled
from armik.ik.methods import METHOD_INFO
from armik.ik.solve import solve

ARMS: tuple[str, ...] = ("planar", "human")
"""The default arms."""
ARM_CHOICES: tuple[str, ...] = (*ARMS, *myo.MODELS)
"""Every arm `--arm` takes (MyoSuite's with the `myo` extra)."""
SECTIONS: tuple[str, ...] = ("floor", "methods", "tasks", "constraints", "pose_peer", "simulate", "muscles", "record",
                             "solve_many")
MOVES = {"planar": (0.15, 0.10, 0.0), "human": (0.10, 0.10, 0.10)}  # the simulated reach: hand at q_home + this (m)
DEFAULTS = {"n": 500, "seed": 0, "repeats": 3, "sim_repeats": 7, "record_steps": 10001, "batch": 10000}
QUICK = {"n": 50, "repeats": 1, "sim_repeats": 2, "record_steps": 2001, "batch": 1000}
SIM_DURATION_S, SIM_DT_S = 1.0, 0.002
CONTROL_100HZ_S = 0.01  # MyoSuite's environments: 100 Hz control over MyoArm's 2 ms physics (frame_skip 5)


class BenchInterrupted(KeyboardInterrupt):
    """Ctrl-C during `run`; `figures` holds the finished sections (also written to `out`)."""

    def __init__(self, figures: dict[str, Any]):
        self.figures = figures
        super().__init__("benchmark interrupted: " + ", ".join(figures["finished"]) + " finished")


# --- measurements ------------------------------------------------------------------------

def floor_us(arm: Arm, calls: int = 5000, repeats: int = 7, rotation: bool = False) -> float:
    """`mj_kinematics + mj_comPos + mj_jacSite` per call from Python, µs, median of repeats: the position
    Jacobian (what the IK uses), or with `rotation` the rotation Jacobian too."""
    m, d, sid = arm.model, arm.data, arm.site_id
    jac = np.empty((3, m.nv))
    jacr = np.empty((3, m.nv)) if rotation else None
    kin, com, jsite = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_jacSite
    arm.set_q(arm.q_home)
    for _ in range(calls):  # warm-up
        kin(m, d)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            kin(m, d)
            com(m, d)
            jsite(m, d, jac, jacr, sid)
        times.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(times)


def time_method(arm: Arm, targets: np.ndarray, method: str, repeats: int, tick: Callable[[], None] = lambda: None,
                floor: Callable[[], float] | None = None, **options) -> dict[str, Any]:
    """Solve every target `repeats` times; success, iterations and times (see the module docstring).
    floor: measured just before each pass (µs), so that `x_floor`, the median over passes of each pass's
    µs per iteration over its own floor, sees the load that pass saw."""
    per_target = np.zeros((repeats, len(targets)))
    totals, floors, iterations, converged = [], [], 0, 0
    interrupts.install()
    start = interrupts.mark()
    for rep in range(repeats):
        if floor is not None:
            floors.append(floor())
        its = 0
        for i, t in enumerate(targets):
            t0 = time.perf_counter()
            r = solve(arm, t, method=method, **options)
            per_target[rep, i] = time.perf_counter() - t0
            its += r.iterations
            if rep == 0:
                converged += r.converged
            interrupts.check(start)  # a Ctrl-C swallowed during the solve (armik.interrupts) stops the run
            tick()
        totals.append(per_target[rep].sum())
        iterations = its
    compiled_method = method in METHOD_INFO and METHOD_INFO[method].code is not None and options.get("fast", True)
    times = np.median(per_target, axis=0) * 1e6
    return {
        "method": method, "n": len(targets), "success_rate": converged / len(targets),
        "iterations_per_solve": iterations / len(targets),
        "us_per_iter": statistics.median(totals) / max(iterations, 1) * 1e6,
        "median_us": float(np.median(times)), "p95_us": float(np.percentile(times, 95)),
        "compiled_share": 1.0 if compiled_method else 0.0,
        **({"floor_us": statistics.median(floors), "x_floor": statistics.median(
            t / max(iterations, 1) * 1e6 / f for t, f in zip(totals, floors, strict=True))} if floors else {}),
    }


def kernel_us_per_iter(arm: Arm, targets: np.ndarray, method: str) -> float | None:
    """µs per iteration inside `solve_many` on one thread (the compiled loop over all targets in one
    call, results built), one pass; None for a method without a compiled step."""
    if method not in METHOD_INFO or METHOD_INFO[method].code is None:
        return None
    from armik.batch import solve_many

    solve_many(arm, targets[:4], method=method)  # warm-up
    t0 = time.perf_counter()
    results = solve_many(arm, targets, method=method, chunksize=len(targets))
    return (time.perf_counter() - t0) / max(sum(r.iterations for r in results), 1) * 1e6


def _median_wall(fn: Callable[[], Any], repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def simulate_speed(arm: Arm, repeats: int) -> list[dict[str, Any]]:
    """× real time of a 1 s reach: as `simulate_reach` runs it, with a solve at every step, and its halves."""
    from armik import simulate as sim

    target = arm.forward(arm.q_home) + np.array(MOVES.get(arm.name, (0.1, 0.1, 0.1)))[: 3]
    if arm.task_dims == 2:
        target = target[:2]

    def reach():
        return sim.simulate_reach(arm, target, duration=SIM_DURATION_S, dt=SIM_DT_S, hold=0.0)

    def reach_solving_every_step():
        saved: Any = getattr(sim, "_SKIP_CONVERGED_SOLVES", None)
        sim._SKIP_CONVERGED_SOLVES = False
        try:
            return reach()
        finally:
            sim._SKIP_CONVERGED_SOLVES = saved

    r = reach()
    simulated = float(r.time[-1])
    traj = sim.joint_trajectory(arm, r.path, arm.q_home)
    rows = []
    for mode, fn in (("simulate_reach", reach), ("solve at every step", reach_solving_every_step),
                     ("IK only (joint_trajectory)", lambda: sim.joint_trajectory(arm, r.path, arm.q_home)),
                     ("physics only (track)", lambda: sim.track(arm, traj, "computed_torque"))):
        wall = _median_wall(fn, repeats)
        rows.append({"arm": arm.name, "mode": mode, "steps": len(r.time), "simulated_s": simulated,
                     "wall_ms": wall * 1e3, "x_real_time": simulated / wall, "status": r.status.value})
    return rows


MUSCLE_MOVES = {"planar_muscles": (0.15, 0.10, 0.0), "myoarm": (0.05, 0.05, 0.05)}
"""The muscle-driven reaches the bench times: hand at q_home + this (m)."""


def muscles_speed(arm: Arm, repeats: int) -> list[dict[str, Any]]:
    """× real time of a muscle-driven 1 s reach (the muscles controller), beside physics alone.

    Modes: `simulate_reach` (plan, IK at every physics step, static optimization, `mj_step`); the
    same with 100 Hz control (IK, control law and static optimization every `CONTROL_100HZ_S`, the
    activations held over the physics steps between: `substeps`); the physics half with the muscles
    (`track`: control law, static optimization, activation dynamics, `mj_step1/2`, at every step); and
    physics alone: `mj_step` on the same model for as many physics steps. `x_physics`: each mode's wall
    time over physics alone's, from the same run.
    """
    from armik import simulate as sim

    target = arm.forward(arm.q_home) + np.array(MUSCLE_MOVES.get(arm.name, (0.05, 0.05, 0.05)))
    target = target[:2] if arm.task_dims == 2 else target
    substeps = max(1, round(CONTROL_100HZ_S / SIM_DT_S))

    def reach(k: int = 1) -> Any:
        return sim.simulate_reach(arm, target, duration=SIM_DURATION_S, dt=SIM_DT_S * k, hold=0.0, substeps=k)

    r = reach()
    traj = sim.joint_trajectory(arm, r.path, arm.q_home)
    model = arm.model
    data = mujoco.MjData(model)

    def physics() -> None:
        data.qpos[:] = arm.data.qpos
        for _ in range(len(r.time)):
            mujoco.mj_step(model, data)

    at_100hz = reach(substeps)
    modes = {"simulate_reach": (reach, r), f"simulate_reach, {1 / (SIM_DT_S * substeps):g} Hz control": (
        lambda: reach(substeps), at_100hz), "muscles + physics (track)": (lambda: sim.track(arm, traj, "muscles"), r),
        "physics alone (mj_step)": (physics, r)}
    walls = {mode: _median_wall(fn, repeats) for mode, (fn, _) in modes.items()}
    simulated = float(r.time[-1])
    return [{"arm": arm.name, "mode": mode, "muscles": len(arm.muscles), "steps": len(run.time),
             "simulated_s": simulated, "wall_ms": walls[mode] * 1e3, "x_real_time": simulated / walls[mode],
             "x_physics": walls[mode] / walls["physics alone (mj_step)"], "status": run.status.value,
             "final_distance_m": run.final_distance, "path_deviation_m": run.path_deviation,
             "reserve_rms_share": float(np.sqrt(np.mean(run.reserve ** 2))
                                        / max(np.sqrt(np.mean(run.applied_torque ** 2)), 1e-300))}
            for mode, (_, run) in modes.items()]


def record_speed(arm: Arm, steps: int, repeats: int) -> dict[str, Any]:
    """Steps per second written to an .rrd by `armik.record` (a simulated reach of `steps` steps)."""
    from armik import record
    from armik.simulate import simulate_reach

    hold = 0.3
    duration = round((steps - 1) * SIM_DT_S - hold, 9)
    target = arm.forward(arm.q_home) + np.array(MOVES.get(arm.name, (0.1, 0.1, 0.1)))
    run = simulate_reach(arm, target[: arm.task_dims], duration=duration, dt=SIM_DT_S, hold=hold)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.rrd"
        wall = _median_wall(lambda: record(run, out, arm=arm), repeats)
        size = out.stat().st_size
    return {"arm": arm.name, "steps": len(run.time), "joints": arm.n, "seconds": wall,
            "steps_per_s": len(run.time) / wall, "file_mb": size / 1e6}


def _spin(k: int) -> int:
    x = 0
    for i in range(k):
        x += i * i
    return x


def parallel_capacity(cores: int, seconds: float = 0.3) -> float:
    """How many cores a CPU-bound Python loop gets here: `cores` × the time of one loop alone over the
    time of `cores` loops in parallel processes (`cores` on an idle machine, less when others use it)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    k = 200_000
    t0 = time.perf_counter()
    _spin(k)
    k = max(k, int(k * seconds / max(time.perf_counter() - t0, 1e-6)))
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    with ProcessPoolExecutor(cores, mp_context=multiprocessing.get_context(method)) as pool:
        list(pool.map(_spin, [1000] * cores))  # started
        t0 = time.perf_counter()
        _spin(k)
        alone = time.perf_counter() - t0
        t0 = time.perf_counter()
        list(pool.map(_spin, [k] * cores))
        together = time.perf_counter() - t0
    return cores * alone / together


PAIRS = (7, 25)
"""The fewest and the most serial/parallel pairs `solve_many_speed` times; beyond the fewest, pairs
are added while its time budget (PAIRS_BUDGET_S s; none with --quick) lasts, as the compiled
path's pairs are quick: a shared machine's load moves single pairs by ±20 %, and the median of
more of them moves less."""
PAIRS_BUDGET_S = 15.0


def solve_many_speed(arm: Arm, n: int, seed: int, repeats: int, budget_s: float = PAIRS_BUDGET_S) -> dict[str, Any]:
    """A loop of `solve`, `solve_many` on one thread and on every core, on the same n targets.

    Timed in rounds, side by side (the order rotated every round so that a drifting load favours none);
    each speedup is the median of the rounds' ratios, steadier on a shared machine than a ratio of two
    separate medians. `identical`: every result of both batches equals the loop's, byte for byte.
    """
    from armik.batch import solve_many

    cores = os.cpu_count() or 1
    rng = np.random.default_rng([seed, 7])
    targets = np.array([arm.forward(q) for q in arm.random_q(rng, n)])
    runs = {"loop": lambda: [solve(arm, t) for t in targets], "one": lambda: solve_many(arm, targets),
            "all": lambda: solve_many(arm, targets, workers=cores)}
    results: dict[str, list] = {}

    def timed(name: str) -> float:
        results.pop(name, None)  # freeing the last run's results is not this run's time
        t0 = time.perf_counter()
        results[name] = runs[name]()
        return time.perf_counter() - t0

    solve_many(arm, targets[:20], workers=cores)  # warm-up
    rounds: list[dict[str, float]] = []
    start = time.perf_counter()
    while len(rounds) < max(repeats, PAIRS[0]) or (len(rounds) < PAIRS[1] and time.perf_counter() - start < budget_s):
        order = list(runs)[len(rounds) % 3:] + list(runs)[:len(rounds) % 3]
        rounds.append({name: timed(name) for name in order})
    same = [all(a.q.tobytes() == b.q.tobytes() and a.status == b.status and a.iterations == b.iterations
                for a, b in zip(results["loop"], results[k], strict=True)) for k in ("one", "all")]
    its = sum(r.iterations for r in results["loop"])
    return {"arm": arm.name, "n": n, "cores": cores, "rounds": len(rounds),
            "loop_us_per_iter": statistics.median(r["loop"] for r in rounds) / its * 1e6,
            "one_us_per_iter": statistics.median(r["one"] for r in rounds) / its * 1e6,
            "one_over_loop": statistics.median(r["loop"] / r["one"] for r in rounds),
            "all_over_one": statistics.median(r["one"] / r["all"] for r in rounds),
            "all_over_one_range": [min(r["one"] / r["all"] for r in rounds), max(r["one"] / r["all"] for r in rounds)],
            # the fastest round of each over the other's: load only ever slows a run down (timeit's min)
            "one_over_loop_best": min(r["loop"] for r in rounds) / min(r["one"] for r in rounds),
            "all_over_one_best": min(r["one"] for r in rounds) / min(r["all"] for r in rounds),
            "targets_per_s_all": n / statistics.median(r["all"] for r in rounds),
            "identical": all(same), "capacity": parallel_capacity(cores) if cores > 1 else 1.0}


TASKS: tuple[tuple[str, str], ...] = (("dls", "position"), ("dls", "pose"), ("sdls", "pose"), ("dls", "posture"),
                                      ("sdls", "posture"), ("mink", "position"), ("mink", "pose"),
                                      ("mink", "posture"))
"""The task table (human arm): method and task; mink's posture task is its default PostureTask toward
q_home, which armik's "posture" objective also pulls toward."""
TASKS_BLOCK = 25
"""Targets each entry of the task table solves in a row before the next takes its turn: enough to run
with warm caches, as a loop of one solver does (turns of one target put armik's solves 2x slower behind
mink's), few enough that the machine's speed changes fall on every entry."""


def tasks_speed(arm: Arm, n: int, seed: int, repeats: int, tick: Callable[[], None] = lambda: None
                ) -> list[dict[str, Any]]:
    """Median solve time and success of each (method, task) of TASKS on the same n targets (FK of seeded
    random postures; pose targets also take their orientation), and mink's median over armik's. The
    entries take turns, TASKS_BLOCK targets each (mink in the first pass only: it is 20-70x slower), so
    a change in the shared machine's speed during the run falls on all of them alike."""
    rng = np.random.default_rng([seed, 11])
    Q = arm.random_q(rng, n)
    T = np.array([arm.forward(q) for q in Q])
    R = [arm.site_rotation(q) for q in Q]
    per = {entry: np.full((repeats, n), np.nan) for entry in TASKS}
    ok = dict.fromkeys(TASKS, 0)
    for rep in range(repeats):
        for block in range(0, n, TASKS_BLOCK):
            for method, task in TASKS:
                if method == "mink" and rep > 0:
                    continue
                for i in range(block, min(block + TASKS_BLOCK, n)):
                    kw: dict[str, Any] = {"orientation": R[i]} if task == "pose" else {}
                    if task == "posture" and method != "mink":
                        kw["secondary"] = "posture"
                    t0 = time.perf_counter()
                    r = solve(arm, T[i], method=method, **kw)
                    per[method, task][rep, i] = time.perf_counter() - t0
                    ok[method, task] += rep == 0 and r.converged
                    tick()
    rows = [{"arm": arm.name, "method": method, "task": task, "n": n, "success_rate": ok[method, task] / n,
             "median_us": float(np.median(np.nanmedian(per[method, task], axis=0))) * 1e6}
            for method, task in TASKS]
    for row in rows:
        mink = next(r for r in rows if r["method"] == "mink" and r["task"] == row["task"])
        row["mink_over_armik"] = float(mink["median_us"]) / float(row["median_us"])
        row["success_vs_mink"] = float(row["success_rate"]) - float(mink["success_rate"])
    return rows


def constraints_cost(arm: Arm, targets: np.ndarray, repeats: int, methods: Sequence[str] = ("dls", "sdls")
                     ) -> list[dict[str, Any]]:
    """What the human arm's posture constraints (coupled shoulder ranges, keeping out of the body) cost:
    µs per iteration on the same targets against the same arm without them (`constraints.remove_from_spec`
    of its model), through `solve()` and inside `solve_many` (`kernel_us_per_iter`), and each over MuJoCo's
    Python floor (`floor_us`, the same kinematics on both arms). Each pass times all four and the floor
    side by side; a figure is the median over passes (`cost` = with / without, `x_floor` = over the floor
    of the same pass), so that the shared machine's changes of speed fall on both sides of each ratio."""
    from armik import constraints, models

    bare = Arm.load(constraints.remove_from_spec(models.build_human()))
    rows = []
    for method in methods:
        solves: list[tuple[dict[str, Any], dict[str, Any]]] = []
        per_iter: dict[str, list[float]] = {k: [] for k in ("us_per_iter", "bare_us_per_iter", "solve_many_us_per_iter",
                                                            "bare_solve_many_us_per_iter", "floor_us")}
        for _ in range(repeats):
            with_, without = time_method(arm, targets, method, 1), time_method(bare, targets, method, 1)
            many, bare_many = kernel_us_per_iter(arm, targets, method), kernel_us_per_iter(bare, targets, method)
            solves.append((with_, without))
            for key, value in zip(per_iter, (with_["us_per_iter"], without["us_per_iter"], many, bare_many,
                                             floor_us(bare, calls=2000, repeats=5)), strict=True):
                if value is not None:
                    per_iter[key].append(value)
        with_, without = solves[0]
        row: dict[str, Any] = {
            "arm": arm.name, "method": method, "n": len(targets),
            "cost": statistics.median(a / b for a, b in zip(per_iter["us_per_iter"], per_iter["bare_us_per_iter"],
                                                            strict=True)),
            "success_rate": with_["success_rate"], "bare_success_rate": without["success_rate"],
            "iterations_per_solve": with_["iterations_per_solve"],
            "bare_iterations_per_solve": without["iterations_per_solve"]}
        for key, values in per_iter.items():
            row[key] = statistics.median(values) if values else None
            if key != "floor_us":  # each pass's time over its own floor
                row[key.replace("us_per_iter", "x_floor")] = statistics.median(
                    a / b for a, b in zip(values, per_iter["floor_us"], strict=True)) if values else None
        rows.append(row)
    return rows


def pose_peer_speed(n: int, seed: int, robot: str | Path | None = None) -> list[dict[str, Any]]:
    """6-D pose on a robot arm: armik's methods against the Robotics Toolbox's C++ `ik_LM` (`armik.peers`;
    needs `pip install ".[bench]"`). robot: an MJCF path (its endpoint site picked as `armik reach` picks
    it; rtb gets the same chain, `peers.rtb_ets`), or None for the Franka Panda (tests/fixtures/panda.xml,
    against rtb's own Panda from Franka's URDF; a source checkout)."""
    from armik import peers

    arm = peers.panda_arm() if robot is None else Arm.load(str(robot))
    peer = peers.bench_pose_peer(n=n, seed=seed, arm=None if robot is None else arm)
    rows = [{"arm": arm.name, **peer, "peer": "rtb ik_LM", "peer_detail": peer["peer"]}]
    for method, res in peers.bench_pose_armik(n=n, seed=seed, methods=("dls", "sdls", "adaptive_dls", "lm"),
                                              arm=arm).items():
        rows.append({"arm": arm.name, "peer": f"armik {method}", **res})
    for row in rows:
        row["over_rtb"] = row["median_us"] / rows[0]["median_us"]
    return rows


def _write(path: Path | None, figures: dict[str, Any]) -> None:
    """The figures as JSON: at `path` once complete, at its partial path until then (an interrupted run
    never replaces an existing file)."""
    if path is None:
        return
    from armik.compare import _atomic_write, partial_path

    _atomic_write(path if figures.get("complete") else partial_path(path),
                  json.dumps(figures, indent=2, default=float) + "\n")
    if figures.get("complete"):
        partial_path(path).unlink(missing_ok=True)


def _settings(arms: Sequence[str], sections: Sequence[str], quick: bool, seed: int,
              robots: Sequence[str | Path] | None, given: dict[str, int | None]) -> dict[str, Any]:
    """The run's settings: the defaults (QUICK's with quick) overridden by what was given; checked."""
    base = {**DEFAULTS, **(QUICK if quick else {})}
    settings: dict[str, Any] = {**base, **{k: v for k, v in given.items() if v is not None}, "seed": seed,
                                "quick": quick, "arms": list(arms), "sections": list(sections),
                                "sim_duration_s": SIM_DURATION_S, "robots": [str(r) for r in robots or []],
                                "sim_dt_s": SIM_DT_S}
    unknown = sorted(set(sections) - set(SECTIONS))
    if unknown:
        raise ArmikError(f"unknown section(s) {', '.join(unknown)}; choose from: {', '.join(SECTIONS)}")
    if settings["n"] < 1 or settings["repeats"] < 1 or settings["batch"] < 1:
        raise ArmikError("n, repeats and batch must be >= 1")
    missing = [r for r in settings["robots"] if not Path(r).is_file()]
    if missing:  # before any work: a typo should not cost the other sections' minutes first
        raise ArmikError(f"--robot {missing[0]}: no such MJCF file")
    return settings


def run(arms: Sequence[str] = ARMS, n: int | None = None, seed: int = 0, repeats: int | None = None,
        out: str | Path | None = None, quick: bool = False, progress: bool = True,
        sections: Sequence[str] = SECTIONS, methods: Sequence[str] | None = None, batch: int | None = None,
        sim_repeats: int | None = None, record_steps: int | None = None,
        robots: Sequence[str | Path] | None = None) -> dict[str, Any]:
    """Run the benchmark; the figures as a dict (also written to `out` as JSON after every section).

    arms, methods (default: every armik method, then mink) and sections select the work; n targets
    (500; 50 with quick), seed, repeats (3; 1 with quick); batch targets for solve_many (10,000;
    1,000 with quick); progress: tqdm bars on stderr; robots: MJCF paths for the pose_peer section
    (default the Franka Panda). Raises BenchInterrupted on Ctrl-C.
    """
    settings = _settings(arms, sections, quick, seed, robots, {"n": n, "repeats": repeats, "batch": batch,
                                                             "sim_repeats": sim_repeats, "record_steps": record_steps})
    methods = list(methods) if methods is not None else [*METHOD_INFO, "mink"]
    bad = [mt for mt in methods if mt not in (*METHOD_INFO, "mink")]
    if bad:
        raise ArmikError(f"unknown method(s) {', '.join(bad)}; choose from: {', '.join([*METHOD_INFO, 'mink'])}")
    out_path = Path(out) if out is not None else None
    figures: dict[str, Any] = {
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine(), "versions": versions(), "settings": settings,
        "path": "compiled", "path_note": "",
        "finished": [], "complete": False, "interrupted": False,
        "floor": [], "methods": [], "tasks": [], "constraints": [], "pose_peer": [], "simulate": [], "muscles": [],
        "record": [], "solve_many": [],
    }
    loaded = {name: Arm.load(name) for name in arms}
    bar = _progress(progress)
    try:
        for name, arm in loaded.items():
            if "floor" in sections:
                figures["floor"].append({"arm": name, "python_us": floor_us(arm),
                                         "python_with_rotation_us": floor_us(arm, rotation=True),
                                         "compiled_us": compiled.compiled_floor_us(arm)})
                _done(figures, f"floor:{name}", out_path)
            if "methods" in sections:
                from armik.compare import make_tasks

                targets = np.array([t.target for t in make_tasks(arm, "reachable", settings["n"], seed)])
                rows = []
                for method in methods:
                    reps = 1 if method == "mink" else settings["repeats"]
                    with bar(total=reps * len(targets), desc=f"{name} {method}") as b:
                        row = time_method(arm, targets, method, reps, tick=lambda: b.update(1),
                                          floor=functools.partial(floor_us, arm, calls=2000, repeats=5))
                    row.update(arm=name, kernel_us_per_iter=kernel_us_per_iter(arm, targets, method))
                    rows.append(row)
                mink = next((r for r in rows if r["method"] == "mink"), None)
                for row in rows:
                    row["mink_over_armik"] = mink["median_us"] / row["median_us"] if mink else None
                    row["success_vs_mink"] = row["success_rate"] - mink["success_rate"] if mink else None
                figures["methods"].extend(rows)
                _done(figures, f"methods:{name}", out_path)
        if "simulate" in sections:
            _simulate_section(figures, loaded, settings, bar, out_path)
        if "muscles" in sections:
            _muscles_section(figures, settings, bar, out_path)
        if "record" in sections and "human" in loaded:
            with bar(total=1, desc="human record") as b:
                figures["record"].append(record_speed(loaded["human"], settings["record_steps"], 3))
                b.update(1)
            _done(figures, "record:human", out_path)
        _extra_sections(figures, loaded, sections, settings, seed, quick, bar, out_path)
        figures["complete"] = True
        _write(out_path, figures)
    except KeyboardInterrupt:
        figures["interrupted"] = True
        _write(out_path, figures)
        raise BenchInterrupted(figures) from None
    return figures


def _simulate_section(figures: dict[str, Any], loaded: dict[str, Arm], settings: dict[str, Any], bar: Any,
                      out_path: Path | None) -> None:
    """Simulated reaches on the torque-driven arms (the others get a note)."""
    for name, arm in loaded.items():
        if name not in MOVES:
            figures.setdefault("simulate_note", []).append(
                f"{name}: a muscle-driven model: see the muscles section")
            continue
        with bar(total=1, desc=f"{name} simulate") as b:
            figures["simulate"].extend(simulate_speed(arm, settings["sim_repeats"]))
            b.update(1)
        _done(figures, f"simulate:{name}", out_path)


def _muscles_section(figures: dict[str, Any], settings: dict[str, Any], bar: Any, out_path: Path | None) -> None:
    """Muscle-driven reaches: the bundled planar muscle arm, and MyoArm when myo-sim is installed."""
    names = ["planar_muscles", *(["myoarm"] if myo.installed() else [])]
    if not myo.installed():
        figures["muscles_note"] = f"MyoArm not run: it needs myo-sim ({myo.INSTALL})"
    for name in names:
        arm = Arm.load("planar", muscles=True) if name == "planar_muscles" else Arm.load(name)
        with bar(total=1, desc=f"{name} muscles") as b:
            figures["muscles"].extend(muscles_speed(arm, settings["sim_repeats"]))
            b.update(1)
        _done(figures, f"muscles:{name}", out_path)


def _extra_sections(figures: dict[str, Any], loaded: dict[str, Arm], sections: Sequence[str],
                    settings: dict[str, Any], seed: int, quick: bool, bar: Any, out_path: Path | None) -> None:
    """The human arm's task table and constraints, the robot arms' pose peer, and solve_many on every arm."""
    human = loaded.get("human")
    if "tasks" in sections and human is not None:
        solves = settings["n"] * sum(1 if method == "mink" else settings["repeats"] for method, _ in TASKS)
        with bar(total=solves, desc="human tasks") as b:
            figures["tasks"].extend(tasks_speed(human, settings["n"], seed, settings["repeats"],
                                                tick=lambda: b.update(1)))
        _done(figures, "tasks:human", out_path)
    if "constraints" in sections and human is not None:
        from armik.compare import make_tasks

        targets = np.array([t.target for t in make_tasks(human, "reachable", settings["n"], seed)])
        with bar(total=1, desc="human constraints") as b:
            figures["constraints"].extend(constraints_cost(human, targets, settings["repeats"]))
            b.update(1)
        _done(figures, "constraints:human", out_path)
    for robot in (settings["robots"] or [None]) if "pose_peer" in sections else []:
        try:
            figures["pose_peer"].extend(pose_peer_speed(settings["n"], seed, robot))
        except (ArmikError, ImportError, ValueError) as exc:  # ValueError: rtb refusing a chain
            figures["pose_peer_note"] = f"not run: {exc}"
        _done(figures, f"pose_peer:{robot or 'panda'}", out_path)
    for name, arm in loaded.items() if "solve_many" in sections else ():
        with bar(total=1, desc=f"{name} solve_many") as b:
            figures["solve_many"].append(solve_many_speed(arm, settings["batch"], seed, 1 if quick else 3,
                                                          0.0 if quick else PAIRS_BUDGET_S))
            b.update(1)
        _done(figures, f"solve_many:{name}", out_path)
    skipped = [x for x in ("tasks", "constraints", "record") if x in sections and human is None]
    if skipped:
        figures["notes"] = [f"{', '.join(skipped)}: the human arm's section(s), not run: add --arm human"]


def _done(figures: dict[str, Any], what: str, out: Path | None) -> None:
    figures["finished"].append(what)
    _write(out, figures)


def _progress(show: bool):
    """A context-manager factory for tqdm bars on stderr (or silent stand-ins)."""
    from tqdm import tqdm

    def bar(total: int, desc: str):
        return tqdm(total=total, desc=desc, file=sys.stderr, leave=False, disable=not show, smoothing=0.1)

    return bar


# --- the table ---------------------------------------------------------------------------

def _f(v: Any, fmt: str) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def format_table(f: dict[str, Any]) -> str:
    """The figures as readable tables (whatever sections are in them)."""
    s = f["settings"]
    m = f["machine"]
    v = f["versions"]
    lines = [f"armik bench: {s['n']} random reachable targets per arm (seed {s['seed']}), {s['repeats']} repeat(s); "
             f"solver path: {f['path']}" + (f" ({f['path_note']})" if f.get("path_note") else ""),
             f"machine: {m['platform']}, {m['cpu_count']} cores, load {m['load_average_at_start']}",
             "versions: " + ", ".join(f"{k} {x}" for k, x in v.items())]
    if f["floor"]:
        lines += ["", "Floor: mj_kinematics + mj_comPos + mj_jacSite per call (us; position Jacobian, as the IK "
                      "uses it; 'with rotation': jacr too)",
                  f"{'arm':<8}{'from Python':>12}{'with rotation':>14}{'compiled':>10}"]
        lines += [f"{r['arm']:<8}{r['python_us']:>12.2f}{_f(r.get('python_with_rotation_us'), '.2f'):>14}"
                  f"{_f(r['compiled_us'], '.2f'):>10}" for r in f["floor"]]
    if f["methods"]:
        lines += ["", "IK on the same targets (us/iter = total solve time / total iterations; x floor: each pass's "
                      "us/iter over the Python floor measured just before it, median over passes; mink/armik: mink's "
                      "median solve time over the method's)",
                  f"{'arm':<8}{'method':<14}{'success':>8}{'it/solve':>9}{'us/iter':>9}{'x floor':>8}"
                  f"{'median us':>10}{'p95 us':>9}{'mink/armik':>11}{'compiled':>9}{'kernel us/it':>13}"]
        for r in f["methods"]:
            lines.append(f"{r['arm']:<8}{r['method']:<14}{r['success_rate']:>8.3f}{r['iterations_per_solve']:>9.1f}"
                         f"{r['us_per_iter']:>9.2f}{r['x_floor']:>8.1f}{r['median_us']:>10.1f}{r['p95_us']:>9.1f}"
                         f"{_f(r['mink_over_armik'], '.1f'):>11}"
                         f"{(_f(100 * r['compiled_share'], '.0f') + '%') if r['method'] != 'mink' else '-':>9}"
                         f"{_f(r['kernel_us_per_iter'], '.2f'):>13}")
    if f["simulate"]:
        lines += ["", f"Simulated reach: {SIM_DURATION_S:g} s, dt = {SIM_DT_S * 1e3:g} ms, computed torque, IK at "
                      "every control step (median of repeats)",
                  f"{'arm':<8}{'mode':<28}{'steps':>6}{'wall ms':>9}{'x real time':>12}"]
        lines += [f"{r['arm']:<8}{r['mode']:<28}{r['steps']:>6}{r['wall_ms']:>9.1f}{r['x_real_time']:>12.1f}"
                  for r in f["simulate"]]
    if f.get("muscles"):
        lines += ["", f"Muscle-driven reach: {SIM_DURATION_S:g} s, dt = {SIM_DT_S * 1e3:g} ms, the muscles controller "
                      "(static optimization at every control step; physics at dt); x physics: wall time over "
                      "mj_step alone on the same model; steps: control steps",
                  f"{'arm':<16}{'mode':<34}{'muscles':>8}{'steps':>6}{'wall ms':>9}{'x real time':>12}{'x physics':>10}"
                  f"{'final mm':>9}{'path dev mm':>12}"]
        lines += [f"{r['arm']:<16}{r['mode']:<34}{r['muscles']:>8}{r['steps']:>6}{r['wall_ms']:>9.1f}"
                  f"{r['x_real_time']:>12.1f}{r['x_physics']:>10.1f}{r['final_distance_m'] * 1e3:>9.3f}"
                  f"{_f(r.get('path_deviation_m', math.nan) * 1e3, '.3f'):>12}" for r in f["muscles"]]
    if f.get("muscles_note"):
        lines.append(f["muscles_note"])
    if f["record"]:
        lines += ["", "Recording (armik.record of a simulated reach to .rrd)",
                  f"{'arm':<8}{'steps':>7}{'joints':>7}{'seconds':>9}{'steps/s':>11}{'MB':>7}"]
        lines += [f"{r['arm']:<8}{r['steps']:>7}{r['joints']:>7}{r['seconds']:>9.3f}{r['steps_per_s']:>11,.0f}"
                  f"{r['file_mb']:>7.2f}" for r in f["record"]]
    lines += _task_lines(f)
    if f["solve_many"]:
        lines += ["", "solve_many: a loop of solve() against solve_many on one thread and on every core",
                  f"{'arm':<8}{'targets':>8}{'cores':>6}{'loop us/it':>11}{'1 thread us/it':>15}{'1 thread/loop':>14}"
                  f"{'all/1 thread':>13}{'min/max':>12}{'best: 1/loop':>13}{'all/1':>6}{'rounds':>7}"
                  f"{'identical':>10}{'capacity':>9}"]
        lines += [f"{r['arm']:<8}{r['n']:>8}{r['cores']:>6}{r['loop_us_per_iter']:>11.2f}{r['one_us_per_iter']:>15.2f}"
                  f"{r['one_over_loop']:>14.2f}{r['all_over_one']:>13.2f}"
                  f"{'/'.join(format(x, '.2f') for x in r['all_over_one_range']):>12}"
                  f"{_f(r.get('one_over_loop_best'), '.2f'):>13}{_f(r.get('all_over_one_best'), '.2f'):>6}"
                  f"{r['rounds']:>7}{r['identical']!s:>10}{r['capacity']:>9.2f}" for r in f["solve_many"]]
        lines.append("(ratios: medians over rounds timed side by side; best: the fastest round of each over the "
                     "other's fastest; capacity: the cores a CPU-bound loop got in parallel processes just after, "
                     "the speedup's ceiling here)")
    lines += ["", *f["notes"]] if f.get("notes") else []
    if f["interrupted"]:
        lines += ["", "INTERRUPTED: finished sections: " + (", ".join(f["finished"]) or "none")]
    return "\n".join(lines)


def _task_lines(f: dict[str, Any]) -> list[str]:
    lines: list[str] = []
    if f.get("tasks"):
        lines += ["", "Tasks on the human arm (the same targets; mink/armik: mink's median solve time over armik's)",
                  f"{'method':<8}{'task':<10}{'success':>8}{'median us':>10}{'mink/armik':>11}{'vs mink':>8}"]
        lines += [f"{r['method']:<8}{r['task']:<10}{r['success_rate']:>8.3f}{r['median_us']:>10.1f}"
                  f"{r['mink_over_armik']:>11.1f}{r['success_vs_mink']:>+8.3f}" for r in f["tasks"]]
    if f.get("constraints"):
        lines += ["", "The human arm's posture constraints (coupled shoulder ranges, out of the body): us per "
                      "iteration with them and on the same arm without them, the same targets",
                  f"{'method':<8}{'success':>8}{'without':>8}{'it/solve':>9}{'without':>8}{'us/iter':>9}"
                  f"{'without':>8}{'cost':>6}{'solve_many us/it':>17}{'without':>8}"]
        lines += [f"{r['method']:<8}{r['success_rate']:>8.3f}{r['bare_success_rate']:>8.3f}"
                  f"{r['iterations_per_solve']:>9.1f}{r['bare_iterations_per_solve']:>8.1f}{r['us_per_iter']:>9.2f}"
                  f"{r['bare_us_per_iter']:>8.2f}{r['cost']:>5.2f}x{_f(r.get('solve_many_us_per_iter'), '.2f'):>17}"
                  f"{_f(r.get('bare_solve_many_us_per_iter'), '.2f'):>8}" for r in f["constraints"]]
        lines += ["The same over MuJoCo's Python floor (measured in each pass, on the arm without its constraints: "
                  "the same kinematics; medians over passes of each pass's ratio)",
                  f"{'method':<8}{'floor us':>9}{'solve() x floor':>16}{'without':>8}{'solve_many x floor':>19}"
                  f"{'without':>8}"]
        lines += [f"{r['method']:<8}{_f(r.get('floor_us'), '.2f'):>9}{_f(r.get('x_floor'), '.2f'):>16}"
                  f"{_f(r.get('bare_x_floor'), '.2f'):>8}{_f(r.get('solve_many_x_floor'), '.2f'):>19}"
                  f"{_f(r.get('bare_solve_many_x_floor'), '.2f'):>8}" for r in f["constraints"]]
    if f.get("pose_peer"):
        lines += ["", "6-D pose on robot arms (1e-4 m and 1e-3 rad by MuJoCo's FK; over rtb: median / rtb's)",
                  f"{'arm':<12}{'solver':<20}{'success':>8}{'median us':>10}{'over rtb':>9}"]
        lines += [f"{r.get('arm', 'panda'):<12}{r['peer']:<20}{r['success']:>8.3f}{r['median_us']:>10.1f}"
                  f"{r['over_rtb']:>9.2f}" for r in f["pose_peer"]]
    if f.get("pose_peer_note"):
        lines += ["", f"6-D pose peer: {f['pose_peer_note']}"]
    lines += [f"simulate: {note}" for note in f.get("simulate_note", [])]
    return lines


# --- command line ------------------------------------------------------------------------

def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--arm", action="append", choices=ARM_CHOICES,
                   help="arm (repeatable; default: planar and human; myoarm, myoelbow with armik[myo])")
    p.add_argument("--robot", action="append", type=Path, default=None, metavar="MJCF",
                   help="a robot arm's MJCF for the 6-D pose section against the Robotics Toolbox's ik_LM "
                        "(repeatable; default: the Franka Panda of tests/fixtures)")
    p.add_argument("--n", type=int, default=None, help=f"random reachable targets per arm (default {DEFAULTS['n']})")
    p.add_argument("--seed", type=int, default=0, help="seed of the targets (default 0)")
    p.add_argument("--repeats", type=int, default=None, help=f"timed passes per method (default {DEFAULTS['repeats']})")
    p.add_argument("--batch", type=int, default=None, help=f"solve_many targets (default {DEFAULTS['batch']})")
    p.add_argument("--methods", nargs="+", default=None, help="methods (default: all armik methods and mink)")
    p.add_argument("--sections", nargs="+", default=list(SECTIONS), choices=SECTIONS, help="sections to run")
    p.add_argument("--out", type=Path, default=None, help="write the figures as JSON here (after every section)")
    p.add_argument("--quick", action="store_true", help="a short run: 50 targets, 1 repeat, smaller batches")
    p.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")
    return p


def run_from_args(args: argparse.Namespace) -> int:
    """Run from parsed arguments, print the table; 0 when complete, 130 when interrupted (figures kept)."""
    try:
        figures = run(arms=args.arm or ARMS, n=args.n, seed=args.seed, repeats=args.repeats, out=args.out,
                      quick=args.quick, progress=not args.no_progress, sections=args.sections,
                      methods=args.methods, batch=args.batch, robots=args.robot)
    except BenchInterrupted as exc:
        print(format_table(exc.figures))
        if args.out:
            from armik.compare import partial_path

            where = f"; the finished sections are in {partial_path(args.out)} ({args.out} was left as it was)"
        else:
            where = ""
        sys.stderr.write(f"armik bench: interrupted{where}\n")
        return 130
    print(format_table(figures))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    p = add_arguments(argparse.ArgumentParser(prog="bench", description=__doc__.splitlines()[0]))
    args = p.parse_args(argv)
    try:
        return run_from_args(args)
    except ArmikError as exc:
        sys.stderr.write(f"bench: error: {exc}\n")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
