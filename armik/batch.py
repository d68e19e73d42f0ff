"""Batches of IK solves: `solve_many`, on threads in this process, or on any executor.

    results = armik.solve_many(arm, targets)                    # one thread
    results = armik.solve_many(arm, grid, workers=-1)           # a thread per core
    results = armik.solve_many(arm, targets, executor=client.get_executor())   # a Dask cluster

Every target is solved as `armik.solve` solves it, with the same options, independently of the
others (each solve seeds its own restarts with `seed`), so the results do not depend on the order,
the chunking or the number of threads: they equal a loop of `armik.solve`, bit for bit.

Threads: the batch is cut into chunks of consecutive targets; each chunk is one call of the
compiled loop (`armik.ik.compiled.solve_chunk`, which releases the GIL), on a `MjData` of its own
(MuJoCo allows threads to share one `MjModel`, each with its own `MjData`). All state is per call:
concurrent batches, from any threads and on the same arm, do not meet. Every row is checked before
any work. Ctrl-C between chunks keeps what finished (`SolveManyInterrupted`); a chunk that fails
is reported with the index range it held (`SolveManyFailed`, which keeps the finished results).
Methods without a compiled step (mink, registered methods, `fast=False`) run in a loop here.

Executor: `executor=` takes any `concurrent.futures.Executor` (a process pool, a Dask client's
executor); the arm travels once per worker (`armik.distributed`).
"""

from __future__ import annotations

import functools
import math
import os
import queue
import sys
import threading
import weakref
from collections.abc import Callable
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from typing import Any

import mujoco
import numpy as np

from armik.arm import MAX_TARGET_REACHES, Arm
from armik.errors import ArmikError, SolveManyFailed, SolveManyInterrupted, real_array
from armik.ik import compiled, options
from armik.ik.methods import METHOD_INFO
from armik.ik.result import IKResult
from armik.ik.solve import results as results_of
from armik.ik.solve import solve

PROGRESS_MIN = 1000
"""With progress=None a bar is shown for batches of at least this many targets (on a terminal)."""

def solve_many(arm: Arm, targets: Any, q0: Any = None, method: str = "dls", workers: int | None = None,
               progress: bool | None = None, on_result: Callable[[int, IKResult], None] | None = None,
               chunksize: int | None = None, executor: Executor | None = None, **solve_options: Any
               ) -> list[IKResult]:
    """Solve the IK for every target; a list of `IKResult` in input order.

    Args:
        arm: an `armik.Arm`.
        targets: (N, 3) positions in m, or (N, 2) for a planar arm.
        q0: start posture (n,) rad for all targets, or (N, n), one per target; default q_home.
        method: any of `armik.METHODS`; **solve_options go to `armik.solve` (tol, max_iter, damping, ...).
        workers: threads: None or 1, one (the calling thread); k > 1, k; -1, one per core.
        progress: a tqdm bar on stderr: True, False, or None = for batches of >= PROGRESS_MIN targets
            when stderr is a terminal.
        on_result: called as on_result(index, result) as each result arrives (chunk by chunk).
        chunksize: targets per chunk (default: guided, each chunk a quarter of what is left per thread, 8
            to 512 targets, so that the threads finish together).
        executor: a `concurrent.futures.Executor` to solve the chunks on instead (e.g. a Dask client's).
        orientation (in **solve_options): one target orientation for all (3×3 or a quaternion w, x, y, z),
            or one per target: (N, 3, 3) rotation matrices or (N, 4) quaternions.
    Returns:
        The results in input order. Raises ArmikError for bad input (naming the row) before any solve;
        `SolveManyInterrupted` on Ctrl-C; `SolveManyFailed` when a chunk fails.
    """
    if type(method) is not str:
        options.method_options(method, {})  # raises: the method is a name
    quats = _per_target_quats(solve_options.get("orientation"))
    opts = options.check_keywords(method, solve_options if quats is None else
                                  {**solve_options, "orientation": quats[0] if len(quats) else None})
    T, Q0 = check_batch(arm, targets, q0, opts is None or opts.limits)
    if quats is not None and len(quats) != len(T):
        raise ArmikError(f"orientation: one rotation for every target, or one per target ({len(T)}); got {len(quats)}")
    # the loops of `solve` get each target's orientation as given: converted twice, a quaternion's last bits move
    given = None if quats is None else np.asarray(solve_options["orientation"], dtype=float)
    k = _workers(workers)
    if executor is not None and workers is not None:
        raise ArmikError("workers= sets solve_many's own threads; with executor= the executor's workers solve: "
                         "give one of them")
    if chunksize is not None:
        chunksize = options.whole("chunksize", chunksize, 1)
    n = len(T)
    if n == 0:
        return []
    if executor is not None:
        from armik.distributed import solve_on_executor

        return solve_on_executor(executor, arm, T, None if Q0 is None else list(Q0), method, solve_options,
                                 chunksize, on_result, interrupted=SolveManyInterrupted, orientations=given)
    results: list[IKResult | None] = [None] * n
    bar = _bar(n, progress)
    try:
        if opts is None or not opts.fast or METHOD_INFO[method].code is None:
            _serial(arm, T, Q0, method, solve_options, given, results, on_result, bar)
        else:
            orientation = solve_options.get("orientation")
            quat = quats if quats is not None else None if orientation is None else options.as_quat(orientation)
            _threads(arm, opts, quat, T, Q0, k, _spans(n, k, chunksize), results, on_result, bar)
    except KeyboardInterrupt as exc:
        raise SolveManyInterrupted(results) from exc
    finally:
        if bar is not None:
            bar.close()
    return results  # type: ignore[return-value]


def _per_target_quats(orientation: Any) -> np.ndarray | None:
    """(N, 4) unit quaternions (w, x, y, z) when `orientation` holds one per target, (N, 3, 3) rotation
    matrices or (N, 4) quaternions; None for one orientation (3×3 or (4,), checked with the options) or
    none. Raises ArmikError naming the first row that is not a rotation."""
    if orientation is None or isinstance(orientation, (str, bytes)):
        return None
    try:
        shape = np.shape(orientation)
    except ValueError:  # ragged
        raise ArmikError("orientation must be one rotation (3×3 or a quaternion) or one per target: "
                         "(N, 3, 3) or (N, 4)") from None
    if len(shape) < 2 or shape == (3, 3):
        return None  # one orientation (`options` checks it)
    if not ((len(shape) == 3 and shape[1:] == (3, 3)) or (len(shape) == 2 and shape[1] == 4)):
        raise ArmikError("orientation must be one rotation (3×3, or a quaternion w, x, y, z) or one per target: "
                         f"(N, 3, 3) or (N, 4); got shape {shape}")
    quats = np.empty((shape[0], 4))
    for i, o in enumerate(np.asarray(orientation)):
        try:
            quats[i] = options.as_quat(o)
        except ArmikError as exc:
            raise ArmikError(f"orientation row {i}: {exc}") from None
    return quats


def check_batch(arm: Arm, targets: Any, q0: Any, limits: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Every row checked before any work: targets as (N, 3) m, starts as (N or 1, n) rad or None (q_home).

    Args:
        arm; targets: (N, 3) or, planar, (N, 2) m; q0: None, (n,) or (N, n) rad; limits: starts within ranges.
    Returns:
        (T, Q0). Raises ArmikError naming the first bad row.
    """
    T = real_array(targets, "targets", "an (N, 3) array of positions in m (or (N, 2) for a planar arm)")
    dims = (2, 3) if arm.task_dims == 2 else (3,)
    if T.ndim == 1 and T.size in dims:
        T = T[None, :]
    if T.shape == (0,):  # no targets (a sweep's filter that left none): no results
        T = np.zeros((0, dims[-1]))
    if T.ndim != 2 or T.shape[1] not in dims:
        raise ArmikError(f"targets must be an (N, {' or '.join(map(str, dims[::-1]))}) array in m, got shape {T.shape}")
    bad = ~np.all(np.isfinite(T), axis=1)
    if not bad.any():
        far = np.max(np.abs(T - arm.base[: T.shape[1]]), axis=1) > MAX_TARGET_REACHES * max(arm.length_scale, 1.0)
        off = np.abs(T[:, 2] - arm.plane_z) > 1e-9 if arm.task_dims == 2 and T.shape[1] == 3 else far & False
        bad = far | off
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        try:
            arm.check_target(T[i])  # raises with the message of a single solve
        except ArmikError as exc:
            raise ArmikError(f"target row {i}: {exc}") from None
        raise ArmikError(f"target row {i} is not valid: {T[i].tolist()}")
    if T.shape[1] == 2:
        T = np.column_stack([T, np.full(len(T), arm.plane_z)])
    return np.ascontiguousarray(T), _check_starts(arm, q0, len(T), limits)


def _check_starts(arm: Arm, q0: Any, n: int, limits: bool) -> np.ndarray | None:
    if q0 is None:
        return None
    Q = real_array(q0, "q0", f"one posture ({arm.n} values, rad) or one per target (N, {arm.n})")
    if Q.shape == (arm.n,):
        Q = Q[None, :]
    if Q.ndim != 2 or Q.shape[1] != arm.n or len(Q) not in (1, n):
        raise ArmikError(f"q0 must be one posture ({arm.n},) or one per target ({n}, {arm.n}); got {Q.shape}")
    out = ~np.all(np.isfinite(Q), axis=1)
    if limits:
        out |= np.any((Q < arm.lower - 1e-9) | (Q > arm.upper + 1e-9), axis=1)
    if out.any():
        i = int(np.flatnonzero(out)[0])
        try:
            arm.check_q(Q[i], "q0", within_limits=limits)
        except ArmikError as exc:
            raise ArmikError(f"q0 row {i}: {exc}") from None
    return np.ascontiguousarray(np.clip(Q, arm.lower, arm.upper) if limits else Q)


def _workers(workers: int | None) -> int:
    if workers is None:
        return 1
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or not (workers >= 1 or workers == -1):
        raise ArmikError(f"workers must be None, a whole number >= 1, or -1 (one per core); got {workers!r}")
    return (os.cpu_count() or 1) if workers == -1 else int(workers)


def _spans(n: int, threads: int, size: int | None) -> list[tuple[int, int]]:
    """The chunks' index ranges [a, b): `size` targets each when given; else guided self-scheduling
    (Polychronopoulos & Kuck 1987): each chunk a quarter of what is left per thread, 8 to 512 targets,
    so that the last chunks are small and the threads finish together (equal chunks left one thread
    idle for up to a whole chunk at the end)."""
    spans, a = [], 0
    while a < n:
        b = min(n, a + (size or max(8, min(512, math.ceil((n - a) / (4 * threads))))))
        spans.append((a, b))
        a = b
    return spans


def _bar(n: int, progress: bool | None) -> Any:
    show = progress if progress is not None else (n >= PROGRESS_MIN and sys.stderr.isatty())
    if not show:
        return None
    from tqdm import tqdm

    return tqdm(total=n, desc="solve_many", unit="target", file=sys.stderr, smoothing=0.1)


def _serial(arm: Arm, T: np.ndarray, Q0: np.ndarray | None, method: str, solve_options: dict[str, Any],
            orientations: np.ndarray | None, results: list[IKResult | None],
            on_result: Callable[[int, IKResult], None] | None, bar: Any) -> None:
    """A loop of `solve` (methods without a compiled step); orientations: one per target, or None."""
    for i in range(len(T)):
        q = None if Q0 is None else Q0[i if len(Q0) > 1 else 0]
        kw = solve_options if orientations is None else {**solve_options, "orientation": orientations[i]}
        results[i] = r = solve(arm, T[i], q0=q, method=method, **kw)
        if on_result is not None:
            on_result(i, r)
        if bar is not None:
            bar.update(1)


# --- threads -------------------------------------------------------------------------------------

_DATAS: weakref.WeakKeyDictionary[Arm, list[mujoco.MjData]] = weakref.WeakKeyDictionary()
_DATAS_LOCK = threading.Lock()


def _take_data(arm: Arm) -> mujoco.MjData:
    """A spare MjData of arm (kept from earlier batches), with the values of arm.data's other joints."""
    with _DATAS_LOCK:
        spare = _DATAS.setdefault(arm, [])
        d = spare.pop() if spare else mujoco.MjData(arm.model)
    d.qpos[:] = arm.data.qpos
    d.mocap_pos[:], d.mocap_quat[:] = arm.data.mocap_pos, arm.data.mocap_quat
    return d


def _give_data(arm: Arm, d: mujoco.MjData) -> None:
    with _DATAS_LOCK:
        _DATAS.setdefault(arm, []).append(d)


def _solve_chunk(arm: Arm, opts: options.Options, T: np.ndarray, Q0: np.ndarray, quat: np.ndarray | None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """One chunk on a data of its own (the compiled loop releases the GIL). quat: (4,) the orientation of
    every target, or (N, 4) one per target (they travel in T's columns 3 to 6)."""
    d = _take_data(arm)
    try:
        if quat is not None and quat.ndim == 2:
            return compiled.run(arm, opts, np.ascontiguousarray(np.column_stack([T, quat])), Q0, data=d)
        return compiled.run(arm, opts, T, Q0, data=d, quat=quat)
    finally:
        _give_data(arm, d)


def _threads(arm: Arm, opts: options.Options, quat: np.ndarray | None, T: np.ndarray, Q0: np.ndarray | None,
             k: int, spans: list[tuple[int, int]],
             results: list[IKResult | None], on_result: Callable[[int, IKResult], None] | None, bar: Any) -> None:
    """The chunks (index ranges `spans`) on k threads (k = 1: in this thread); results built here as
    chunks finish."""
    home = arm.q_home[None, :].copy()
    starts = [home if Q0 is None else Q0 if len(Q0) == 1 else Q0[a:b] for a, b in spans]
    if k == 1 or len(spans) == 1:
        for (a, b), Q in zip(spans, starts, strict=True):
            _collect(arm, opts, quat, T, Q0, home, a, _run_span(arm, opts, quat, T, Q, a, b, results), results,
                     on_result, bar)
        return
    pool = ThreadPoolExecutor(max_workers=k, thread_name_prefix="armik")
    # Finished chunks arrive through a queue the workers only ever put into: Ctrl-C in this thread
    # then cannot leave a lock behind that a worker needs (concurrent.futures.wait, interrupted
    # while it takes every future's lock, can), so the running chunks finish and shutdown returns.
    finished: queue.SimpleQueue[int] = queue.SimpleQueue()
    futures: list[Future] = []
    try:
        for i, ((a, b), Q) in enumerate(zip(spans, starts, strict=True)):
            futures.append(pool.submit(_solve_chunk, arm, opts, T[a:b], Q, _span_of(quat, a, b)))
            futures[-1].add_done_callback(functools.partial(_announce, finished, i))
        for _ in range(len(futures)):
            i = finished.get()
            a, b = spans[i]
            _collect(arm, opts, quat, T, Q0, home, a, _outcome(futures[i], a, b, results), results, on_result, bar)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _span_of(quat: np.ndarray | None, a: int, b: int) -> np.ndarray | None:
    """The orientations of targets a to b - 1: per-target rows (N, 4) sliced, one (4,) for all kept."""
    return quat[a:b] if quat is not None and quat.ndim == 2 else quat


def _announce(finished: queue.SimpleQueue[int], i: int, _: Future) -> None:
    finished.put(i)


def _run_span(arm: Arm, opts: options.Options, quat: np.ndarray | None, T: np.ndarray, Q: np.ndarray, a: int,
              b: int, results: list[IKResult | None]) -> tuple[np.ndarray, np.ndarray]:
    try:
        return _solve_chunk(arm, opts, T[a:b], Q, _span_of(quat, a, b))
    except Exception as exc:
        raise SolveManyFailed(f"the chunk of targets {a} to {b - 1} failed: {type(exc).__name__}: {exc}", results,
                              (a, b)) from exc


def _outcome(f: Future, a: int, b: int, results: list[IKResult | None]) -> tuple[np.ndarray, np.ndarray]:
    try:
        return f.result()
    except Exception as exc:
        raise SolveManyFailed(f"the chunk of targets {a} to {b - 1} failed: {type(exc).__name__}: {exc}", results,
                              (a, b)) from exc


def _collect(arm: Arm, opts: options.Options, quat: np.ndarray | None, T: np.ndarray, Q0: np.ndarray | None,
             home: np.ndarray, a: int, out: tuple[np.ndarray, np.ndarray], results: list[IKResult | None],
             on_result: Callable[[int, IKResult], None] | None, bar: Any) -> None:
    """The IKResults of one chunk (starting at index a) into results."""
    meta, rows = out
    b = a + len(meta)
    starts = home if Q0 is None else Q0 if len(Q0) == 1 else Q0[a:b]
    for j, r in enumerate(results_of(arm, opts, meta, rows, T[a:b], starts, _span_of(quat, a, b))):
        results[a + j] = r
        if on_result is not None:
            on_result(a + j, r)
    if bar is not None:
        bar.update(len(meta))
