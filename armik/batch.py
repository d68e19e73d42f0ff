"""Batches of IK solves: `solve_many`, in this process or on several cores.

    results = armik.solve_many(arm, targets)                    # in-process
    results = armik.solve_many(arm, grid, workers=-1)           # every core
    results = armik.solve_many(arm, targets, method="sdls", workers=2, tol=1e-5)

Every target is solved by `armik.solve` with the same options, independently of the others
(each solve seeds its own restarts with `seed`), so the results do not depend on the order, the
chunking or the number of workers: a parallel run gives exactly the results of the serial one.

Workers: `workers=k` means k processes at work, this one and k - 1 worker processes; all take
chunks of the batch (guided: large while much is left, small at the end) from one shared
counter. Each worker rebuilds the arm from its compiled model (`arm.model`, which pickles
exactly), its site, joints and name, the values of the joints the IK does not move, and its
`lower`, `upper` and `q_home`. This process stores its own results directly; a worker returns a
chunk's results packed into a few arrays (a pickled `IKResult` costs about as much as a solve),
unpacked here between this process's own chunks. On the compiled path the kernel writes a
chunk's history rows straight into those arrays (`armik.jit.Rows`), and they cross the socket as
raw bytes into the arrays the results here keep: one copy of each row. The workers are kept for
the next batch (`shutdown()` ends them; so does the end of this process, an interrupted batch or
a failed one); `LAST_BATCH` says who solved what. On Linux the workers are forked; elsewhere
spawned.

Interruption (Ctrl-C): `SolveManyInterrupted`, a KeyboardInterrupt, carries the results that
finished (`.results`, None where not solved); `on_result` sees each result as it arrives.
"""

from __future__ import annotations

import atexit
import gc
import math
import multiprocessing
import multiprocessing.util  # registers its exit handler now, so that shutdown (registered later) runs first
import os
import pickle
import signal
import sys
from collections.abc import Callable, Sequence
from multiprocessing.connection import wait as _ready
from typing import Any

import mujoco
import numpy as np

from armik.arm import Arm
from armik.errors import ArmikError
from armik.solve import History, IKResult, Status, method_options, solve

PROGRESS_MIN = 1000
"""With progress=None a bar is shown for batches of at least this many targets (on a terminal)."""

_STATUSES: tuple[Status, ...] = tuple(Status)
_CODE = {s.value: i for i, s in enumerate(_STATUSES)}  # an Outcome's status string -> its code here


class SolveManyInterrupted(KeyboardInterrupt):
    """Ctrl-C during `solve_many`; `results` (input order) holds what finished, None elsewhere."""

    def __init__(self, results: list[IKResult | None]):
        self.results = results
        super().__init__(f"solve_many interrupted: {self.completed} of {len(results)} targets solved")

    @property
    def completed(self) -> int:
        return sum(r is not None for r in self.results)


def solve_many(arm: Arm, targets, q0=None, method: str = "dls", workers: int | None = None,
               progress: bool | None = None, on_result: Callable[[int, IKResult], None] | None = None,
               chunksize: int | None = None, **options) -> list[IKResult]:
    """Solve the IK for every target; a list of `IKResult` in input order.

    arm       an `armik.Arm`.
    targets   (N, 3) positions in m, or (N, 2) for a planar arm.
    q0        start posture (n,) rad for all targets, or (N, n), one per target; default q_home.
    method    any of `armik.METHODS`; **options go to `armik.solve` (tol, max_iter, damping, ...).
    workers   None or 1: in this process; k > 1: k processes, this one and k - 1 workers; -1: one
              per core.
    progress  a tqdm bar on stderr: True, False, or None = for batches of >= PROGRESS_MIN targets
              when stderr is a terminal.
    on_result called as on_result(index, result) as each result arrives (in chunk order when parallel).
    chunksize targets a process takes at a time when parallel (default: guided, from at most 500 down
              to 8 as the batch runs out, so that all processes finish together).
    Raises ArmikError for bad input before any solve; `SolveManyInterrupted` on Ctrl-C.
    """
    T, Q0 = _check_batch(arm, targets, q0)
    if method != "mink":
        method_options(method, {k: v for k, v in options.items() if k not in _SOLVE_KEYWORDS})
    k = _workers(workers)
    if chunksize is not None and (isinstance(chunksize, bool) or not isinstance(chunksize, (int, np.integer))
                                  or chunksize < 1):
        raise ArmikError(f"chunksize must be None or a whole number >= 1, got {chunksize!r}")
    n = len(T)
    results: list[IKResult | None] = [None] * n
    bar = _bar(n, progress)
    frozen = _freeze_heap()
    try:
        if k == 1 or n <= 1:
            for i in range(n):
                results[i] = r = solve(arm, T[i], q0=Q0[i], method=method, **options)
                if on_result is not None:
                    on_result(i, r)
                if bar is not None:
                    bar.update(1)
        else:
            _parallel(arm, T, Q0, method, options, k, chunksize, results, on_result, bar)
    except KeyboardInterrupt as exc:
        raise SolveManyInterrupted(results) from exc
    finally:
        if frozen:
            gc.unfreeze()
        if bar is not None:
            bar.close()
    return results  # type: ignore[return-value]


def _freeze_heap() -> bool:
    """gc.freeze() for the batch: the objects that exist before it are left out of the collector's
    full passes during it. A batch allocates results fast, and each full pass would otherwise walk
    the whole heap (about 30 ms with mink and Rerun loaded: a tenth of a 10,000-target batch). A
    worker forked meanwhile keeps them frozen, which also spares it copy-on-write page faults (the
    use gc.freeze is documented for). False, and nothing done, if the caller has frozen objects
    itself: gc.unfreeze would undo that."""
    if gc.get_freeze_count():
        return False
    gc.freeze()
    return True


# solve's own keywords (everything else in **options is a method option)
_SOLVE_KEYWORDS = frozenset({
    "tol", "max_iter", "limits", "restarts", "seed", "step_cap", "clamp", "line_search", "orientation",
    "orientation_weight", "orientation_tol", "secondary", "secondary_weight", "secondary_iters", "posture",
    "singular_tol", "stall_window", "stall_rtol", "stall_qtol", "fast"})


def _check_batch(arm: Arm, targets, q0) -> tuple[np.ndarray, list[np.ndarray | None]]:
    """Targets as an (N, d) float array and one start per target (None = q_home); ArmikError otherwise."""
    try:
        T = np.asarray(targets, dtype=float)
    except (TypeError, ValueError):
        raise ArmikError("targets must be an (N, 3) array of positions in m (or (N, 2) for a planar arm)") from None
    dims = (2, 3) if arm.task_dims == 2 else (3,)
    if T.ndim == 1 and T.size in dims:
        T = T[None, :]
    if T.ndim != 2 or T.shape[1] not in dims:
        raise ArmikError(f"targets must be an (N, {' or '.join(map(str, dims[::-1]))}) array in m, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(T), axis=1))[0])
        raise ArmikError(f"targets must be finite; row {bad} is {T[bad].tolist()}")
    if q0 is None:
        return T, [None] * len(T)
    try:
        Q = np.asarray(q0, dtype=float)
    except (TypeError, ValueError):
        raise ArmikError(f"q0 must be one posture ({arm.n} values, rad) or one per target (N, {arm.n})") from None
    if Q.shape == (arm.n,):
        return T, [Q] * len(T)
    if Q.shape != (len(T), arm.n):
        raise ArmikError(f"q0 must be one posture ({arm.n},) or one per target ({len(T)}, {arm.n}); got {Q.shape}")
    return T, list(Q)


def _workers(workers: int | None) -> int:
    if workers is None:
        return 1
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or not (workers >= 1 or workers == -1):
        raise ArmikError(f"workers must be None, a whole number >= 1, or -1 (one per core); got {workers!r}")
    return (os.cpu_count() or 1) if workers == -1 else int(workers)


def _bar(n: int, progress: bool | None):
    show = progress if progress is not None else (n >= PROGRESS_MIN and sys.stderr.isatty())
    if not show:
        return None
    from tqdm import tqdm

    return tqdm(total=n, desc="solve_many", unit="target", file=sys.stderr, smoothing=0.1)


# --- parallel ----------------------------------------------------------------------------
#
# The calling process works too: `workers=k` uses k - 1 worker processes, and all k take chunks
# of the batch from one shared counter until none is left. The caller stores its own results
# directly (nothing to pack or send); a worker sends each chunk's results back packed into a few
# arrays (`_pack`), which the caller unpacks between its own chunks. A chunk that a worker took
# but never returned (the worker died) is solved here at the end, with a warning; a worker that
# died inside the counter's lock (which then stays taken) ends the batch's use of the workers,
# and this process solves the rest.
#
# The workers are kept for the next batch. Forking anew for every batch costs more than starting
# the process: afterwards both processes take a page fault on the first write to every page they
# shared (about 15,000 in the caller for a 10,000-target batch, a tenth of its time). A kept
# worker pays that once. A batch that is interrupted or fails ends the workers (the next batch
# starts new ones); `shutdown()` ends them at any time, and they end with this process.

_WORKERS: list[tuple[Any, Any]] = []  # (process, this end of its duplex pipe)
_POOL: dict[str, Any] = {"owner": None, "counter": None, "ctx": None, "job": 0}

LAST_BATCH: dict[str, int] = {}
"""Who solved the last parallel batch: {"caller": targets solved in this process, "workers": by
the worker processes, "processes": the worker processes used, "recovered": targets a worker took
but never returned, solved here, "abandoned": 1 if a worker died holding the chunk counter's lock
and the rest of the batch was solved here}."""


def shutdown() -> None:
    """End the worker processes kept for the next `solve_many` (they end with this process anyway)."""
    workers, _WORKERS[:] = list(_WORKERS), []
    ours = _POOL["owner"] == os.getpid()  # else inherited through a fork: only our copies of the pipes to close
    _POOL.update(owner=None, counter=None, ctx=None)  # the next batch starts afresh
    for _, conn in workers:
        conn.close()  # the worker reads EOF and exits
    for p, _ in workers if ours else ():
        p.join(timeout=2.0)
        if p.is_alive():
            p.terminate()
            p.join()


atexit.register(shutdown)  # after multiprocessing's own exit handler (imported above), so it runs first


def _pool(count: int) -> list[tuple[Any, Any]]:
    """`count` live worker processes (started as needed) and the shared chunk counter, reset to 0."""
    if _POOL["owner"] != os.getpid():
        shutdown()  # a forked copy of another process's pool (or none yet)
        if multiprocessing.current_process().daemon:
            raise ArmikError("solve_many cannot start worker processes from a daemonic process (a "
                             "multiprocessing.Pool worker, say): use workers=None there")
        from armik import jit

        fork = "fork" in multiprocessing.get_all_start_methods()
        if fork:
            jit.available()  # load (or compile) the kernel once, before the workers inherit it
        ctx = multiprocessing.get_context("fork" if fork else "spawn")
        _POOL.update(owner=os.getpid(), ctx=ctx, counter=ctx.Value("q", 0))
    ctx = _POOL["ctx"]
    alive = [(p, c) for p, c in _WORKERS if p.is_alive()]
    for p, c in _WORKERS:
        if (p, c) not in alive:
            c.close()
            p.join()
    while len(alive) < count:
        mine, theirs = ctx.Pipe(duplex=True)
        _large_buffers(mine, theirs)
        p = ctx.Process(target=_serve, args=(theirs, _POOL["counter"]), name="armik-solve_many", daemon=True)
        p.start()
        theirs.close()  # the worker holds the only other end: its exit is EOF here
        alive.append((p, mine))
    _WORKERS[:] = alive
    _POOL["counter"].value = 0  # every kept worker is idle (it said so at the end of its last batch)
    return alive[:count]


def _large_buffers(*conns: Any, size: int = 4 << 20) -> None:
    """Ask for socket buffers that hold a whole chunk's results (the kernel caps the size at its
    own limit): the caller then reads a message in one go instead of waiting on the worker to
    refill a small buffer several times (it halves the caller's reading time on Linux). Nothing
    where the pipe is not a socket (Windows)."""
    import socket

    for conn in conns:
        try:
            with socket.socket(fileno=os.dup(conn.fileno())) as s:
                s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, size)
                s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size)
        except OSError:
            pass


def _parallel(arm: Arm, T: np.ndarray, Q0: list, method: str, options: dict[str, Any], k: int,
              chunksize: int | None, results: list, on_result, bar) -> None:
    n = len(T)
    size = 0 if chunksize is None else int(chunksize)  # 0: guided
    from armik import jit

    qpos = arm.data.qpos.copy()
    qpos[arm.qpos_adr] = 0.0  # the IK's own joints, which every solve sets: the spec stays the same from one
    # batch to the next, and a kept worker keeps its arm (rebuilding it costs about 10 ms, a twentieth of a batch)
    spec = pickle.dumps((arm.model, arm.site, arm.joint_names, arm.name, qpos,
                         (arm.lower.copy(), arm.upper.copy(), arm.q_home.copy()), jit.ENABLED))
    ok = False
    try:
        workers = _pool(min(k, math.ceil(n / (size or GUIDED[0]))) - 1)
        counter = _POOL["counter"]
        _POOL["job"] += 1
        procs = len(workers) + 1
        job = pickle.dumps((_POOL["job"], spec, T, Q0, method, options, size, procs), pickle.HIGHEST_PROTOCOL)
        busy = []  # the workers at this batch, until each has said it is done
        for _, conn in workers:
            try:
                conn.send_bytes(job)
                busy.append(conn)
            except OSError:  # the worker is gone (its share falls to the others)
                pass

        LAST_BATCH.clear()
        LAST_BATCH.update(caller=0, workers=0, processes=len(workers), recovered=0, abandoned=0)

        def store(start: int, rs: list[IKResult], by: str = "caller") -> None:
            LAST_BATCH[by] += len(rs)
            for j, r in enumerate(rs):
                results[start + j] = r
                if on_result is not None:
                    on_result(start + j, r)
            if bar is not None:
                bar.update(len(rs))

        def receive(timeout: float | None) -> bool:
            """Store every chunk the workers have sent (waiting up to `timeout` s for the first);
            False if none came."""
            arrived = _ready(busy, timeout)
            for conn in arrived:
                while True:  # every message waiting on this pipe, not only the first
                    try:
                        message = _receive(conn)
                    except (EOFError, OSError):  # the worker is gone (closed, or reset mid-message)
                        busy.remove(conn)
                        break
                    if message is None:  # the worker has finished this batch
                        busy.remove(conn)
                        break
                    if isinstance(message, str):  # the worker failed: its traceback
                        raise ArmikError(f"a solve_many worker failed:\n{message}")
                    store(message[0], _unpack(message[1], arm, method), "workers")
                    if not conn.poll(0):
                        break
            return bool(arrived)

        def lock_lost() -> bool:
            """After the counter's lock could not be had for _STUCK_S: if a worker has died, it may
            have died holding it (killed mid-take), and no process can take a chunk again. Then the
            workers are ended, and what they did not return is solved here below."""
            if all(p.is_alive() for p, _ in workers):
                return False  # only slow: keep waiting
            for p, _ in workers:
                p.terminate()
            busy.clear()
            LAST_BATCH["abandoned"] = 1
            return True

        while True:
            try:
                chunk = _take(counter, n, size, procs, timeout=_STUCK_S)
            except TimeoutError:
                if lock_lost():
                    break
                continue
            if chunk is None:
                break
            store(chunk.start, [solve(arm, T[i], q0=Q0[i], method=method, **options) for i in chunk])
            if busy:
                receive(0)
        while busy:
            if not receive(_STUCK_S) and not _lock_free(counter):
                lock_lost()
        missing = [i for i, r in enumerate(results) if r is None]
        if missing:  # a worker died with a chunk in hand: solve it here
            import warnings

            warnings.warn(f"solve_many: a worker process ended early; solving its {len(missing)} targets in "
                          "this process", RuntimeWarning, stacklevel=3)
            for i in missing:
                store(i, [solve(arm, T[i], q0=Q0[i], method=method, **options)], "recovered")
        ok = not LAST_BATCH["abandoned"]  # an abandoned pool's lock is lost: the next batch starts afresh
    finally:
        if not ok:  # interrupted or failed: workers may still be at this batch; end them
            for p, _ in _WORKERS:
                if p.is_alive():
                    p.terminate()
            shutdown()


_WORKER_SWITCH_S = 1e-4  # the GIL switch interval in a worker (see _serve)
_SPARE_ROWS = 1 << 16  # a worker keeps a sent jit.Rows for the next chunk if it holds no more rows than this
# (17 MB on the 7-joint arm; a chunk of long solves makes a larger one, freed once sent)

GUIDED = (8, 500)
"""Smallest and largest chunk (targets) of the default schedule."""


_STUCK_S = 1.0
"""Seconds without the counter's lock (or, at the end, without a message) after which the caller
looks for a worker that died holding the lock."""


def _take(counter, n: int, size: int, procs: int, timeout: float | None = None) -> range | None:
    """The next chunk of targets from the shared counter (the next target to take), or None when all
    are taken. size 0 is guided scheduling: a quarter of each process's share of what is left,
    within GUIDED, so that chunks are large while much is left and small at the end, where a
    process waiting for another's last chunk would idle. TimeoutError if the counter's lock is not
    had within `timeout` s (None: wait)."""
    lock = counter.get_lock()
    if not (lock.acquire() if timeout is None else lock.acquire(True, timeout)):
        raise TimeoutError("the chunk counter's lock")
    try:
        start = counter.value
        if start >= n:
            return None
        step = size or min(GUIDED[1], max(GUIDED[0], math.ceil((n - start) / (4 * procs))))
        counter.value = stop = min(n, start + step)
    finally:
        lock.release()
    return range(start, stop)


def _lock_free(counter) -> bool:
    """Whether the counter's lock can be had within _STUCK_S (then it is released again)."""
    lock = counter.get_lock()
    if not lock.acquire(True, _STUCK_S):
        return False
    lock.release()
    return True


def _serve(conn, counter) -> None:
    """A worker process: for each batch sent, solve chunks from the shared counter and send each
    one's packed results, then None (or a traceback if it failed); exit when the caller closes."""
    import queue
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the caller's to handle
    for _, inherited in _WORKERS:  # a forked copy of the caller's ends of the other workers' pipes
        inherited.close()
    _WORKERS.clear()
    # A thread sends, so that solving goes on while a message waits for the caller to read it
    # (the caller reads between its own chunks; a full pipe would otherwise stall this process).
    outbox: queue.SimpleQueue[tuple[tuple[bytes, list[memoryview]], Any] | None] = queue.SimpleQueue()
    spare: queue.SimpleQueue[Any] = queue.SimpleQueue()  # jit.Rows already sent, to be written again

    def send() -> None:
        try:
            while (message := outbox.get()) is not None:
                (head, buffers), rows = message
                conn.send_bytes(head)
                _send_raw(conn, buffers)
                if rows is not None and rows.capacity <= _SPARE_ROWS:
                    spare.put(rows)
        except OSError:  # the caller is gone: nobody to send to
            pass

    # The sender needs the GIL only for a moment between two messages; without a short switch
    # interval it would wait up to 5 ms for the solving thread to yield it, and finished chunks
    # would pile up here while the caller sits idle at the end of the batch.
    sys.setswitchinterval(_WORKER_SWITCH_S)
    from armik import jit

    sender = threading.Thread(target=send, daemon=True)
    sender.start()
    seen, arm = None, None
    try:
        while True:
            try:
                job = conn.recv_bytes()
            except (EOFError, OSError):  # the caller closed the pipe (shutdown) or is gone
                break
            try:
                _, spec, T, Q0, method, options, size, procs = pickle.loads(job)
                if spec != seen:
                    arm, seen = _worker_arm(*pickle.loads(spec)), spec
                    while not spare.empty():  # rows of the previous arm's shape
                        spare.get()
                compiled = jit.available()  # as the caller chose (_worker_arm)
                while (chunk := _take(counter, len(T), size, procs)) is not None:
                    # The compiled path writes the chunk's history rows into one jit.Rows, sent as it is
                    rows = None if not compiled else jit.Rows(arm) if spare.empty() else spare.get()
                    if rows is not None:
                        rows.clear()
                    rs = [solve(arm, T[i], q0=Q0[i], method=method, _outcome=True, _rows=rows, **options)
                          for i in chunk]
                    outbox.put((_encode((chunk.start, _pack(rs, rows))), rows))
                outbox.put((_encode(None), None))
            except Exception:
                import traceback

                outbox.put((_encode(traceback.format_exc()), None))
    finally:
        outbox.put(None)
        sender.join()
        conn.close()


def _encode(obj: Any) -> tuple[bytes, list[memoryview]]:
    """A message: its pickle with the arrays' memory left out (pickle protocol 5), and that memory.
    The arrays go to the socket as they are and arrive in buffers of their own, without the two
    copies an ordinary pickle makes of a chunk's megabyte or so of history rows."""
    buffers: list[pickle.PickleBuffer] = []
    body = pickle.dumps(obj, protocol=5, buffer_callback=buffers.append)
    raw = [b.raw() for b in buffers]
    return pickle.dumps((body, [r.nbytes for r in raw])), raw


def _receive(conn: Any) -> Any:
    """The object an `_encode` message sent on conn carries (EOFError if the worker is gone)."""
    body, sizes = pickle.loads(conn.recv_bytes())
    buffers = [np.empty(size, dtype=np.uint8) for size in sizes]  # writable, as a serial result's arrays are (and not zero-filled)
    _receive_raw(conn, buffers)
    return pickle.loads(body, buffers=buffers)


# A message's arrays go over the pipe as raw bytes where it is a socket (POSIX): the receiver
# reads them straight into their arrays, where Connection.recv_bytes_into would read each into a
# bytes object, copy that into a BytesIO and copy it again into the array (three copies of a
# chunk's megabyte or so of history rows, where one will do).
_RAW = hasattr(os, "readv")


def _send_raw(conn: Any, buffers: list[memoryview]) -> None:
    """Send the bytes of the buffers, one after another, for `_receive_raw` (which knows their sizes)."""
    if not _RAW:
        for b in buffers:
            conn.send_bytes(b)
        return
    views, fd = [memoryview(b).cast("B") for b in buffers if b.nbytes], conn.fileno()
    while views:
        _advance(views, os.writev(fd, views))


def _receive_raw(conn: Any, buffers: list[np.ndarray]) -> None:
    """Fill the buffers (uint8 arrays) with the bytes `_send_raw` sent; EOFError if the sender is gone."""
    if not _RAW:
        for b in buffers:
            conn.recv_bytes_into(b)
        return
    views, fd = [memoryview(b) for b in buffers if b.nbytes], conn.fileno()
    while views:
        n = os.readv(fd, views)
        if n == 0:
            raise EOFError("the worker closed its pipe mid-message")
        _advance(views, n)


def _advance(views: list[memoryview], n: int) -> None:
    """Drop the first n bytes of the views (a partial writev/readv): the views still to do."""
    while views and n >= len(views[0]):
        n -= len(views.pop(0))
    if views:
        views[0] = views[0][n:]


def _worker_arm(model: mujoco.MjModel, site: str, joints: Sequence[str], name: str, qpos: np.ndarray,
                bounds: tuple[np.ndarray, np.ndarray, np.ndarray], compiled: bool) -> Arm:
    """The caller's arm, rebuilt in a worker process."""
    from armik import jit

    jit.ENABLED = compiled  # the caller's choice of path (a spawned worker starts afresh)
    arm = Arm(model, site=site, joints=list(joints), name=name)
    arm.data.qpos[:] = qpos
    arm.lower, arm.upper, arm.q_home = bounds  # as the caller's arm has them (if changed after loading)
    return arm


def _pack(results: list, rows: Any = None) -> dict[str, Any]:
    """A chunk's results as a few arrays (cheap to send between processes). The results are
    IKResults, or `solve(..., _outcome=True)`'s (Outcome, target, q0, tol) where the fast path ran:
    the same fields, without the objects the caller would only take apart here. `rows`, a
    `jit.Rows`, holds the histories of all of them, in order, if the compiled path ran each one:
    its arrays are sent as they are."""
    (status, q, q0, target, error, iterations, restarts, tol, orientation, h_q, h_endpoint, h_distance, h_attempt,
     h_orientation, h_jacobians) = zip(*map(_fields, results))
    counts = np.array([len(d) for d in h_distance])
    if rows is not None and rows.solves == len(results):
        h_q, h_endpoint, h_distance, h_attempt, h_jacobians = rows.used_rows()
    else:  # one array per result (as views into rows, where some are; or the reference loop's)
        h_q, h_endpoint, h_distance, h_attempt = map(np.concatenate, (h_q, h_endpoint, h_distance, h_attempt))
        h_jacobians = None if any(j is None for j in h_jacobians) else np.concatenate(h_jacobians)
    out: dict[str, Any] = {
        "status": np.array(status, dtype=np.int8), "q": np.array(q), "q0": np.array(q0), "target": np.array(target),
        "error": np.array(error), "iterations": np.array(iterations), "restarts": np.array(restarts),
        "tol": np.array(tol), "orientation_error": list(orientation), "rows": counts,
        "h_q": h_q, "h_endpoint": h_endpoint, "h_distance": h_distance, "h_attempt": h_attempt,
        "h_orientation": None if any(o is None for o in h_orientation) else np.concatenate(h_orientation),
    }
    if h_jacobians is not None:  # σ_min and manipulability are computed from them when asked
        out["h_jacobians"] = h_jacobians
    else:  # the reference loop's histories carry σ_min and manipulability themselves (only IKResults)
        out["h_sigma"] = np.concatenate([r.history.sigma_min for r in results])
        out["h_manip"] = np.concatenate([r.history.manipulability for r in results])
    return out


def _fields(r) -> tuple:
    """One result's fields in `_pack`'s order, from an IKResult or a fast-path (Outcome, target, q0, tol)."""
    if isinstance(r, tuple):
        o, target, q0, tol = r
        return (_CODE[o.status], o.q, q0, target, o.error, o.iterations, o.restarts, tol, None, o.q_rows,
                o.endpoint_rows, o.distance_rows, o.attempt_rows, None, o.jacobians)
    h = r.history
    lazy = h.jacobians is not None and h.__dict__.get("_sigma_min") is None
    return (_STATUSES.index(r.status), r.q, r.q0, r.target, r.error, r.iterations, r.restarts, r.tol,
            r.orientation_error, h.q, h.endpoint, h.distance, h.attempt, h.orientation_error,
            h.jacobians if lazy else None)


def _unpack(p: dict[str, Any], arm: Arm, method: str) -> list[IKResult]:
    """The IKResults of a packed chunk, their arrays views into the chunk's. Built without the
    dataclasses' __init__ (which only stores the fields), and each history on first access: this
    runs in the parent for every result."""
    ends = np.cumsum(p["rows"]).tolist()
    out = []
    new, names, arm_name = object.__new__, arm.joint_names, arm.name
    columns = zip([_STATUSES[c] for c in p["status"].tolist()], p["q"], p["error"].tolist(),
                  p["iterations"].tolist(), p["target"], p["q0"], p["tol"].tolist(), p["restarts"].tolist(),
                  p["orientation_error"], [0, *ends[:-1]], ends)
    for status, q, error, its, target, q0, tol, restarts, oe, a, b in columns:
        r = new(IKResult)
        r.__dict__.update(status=status, q=q, error=error, iterations=its, method=method, _history=(_history, p, a, b),
                          target=target, q0=q0, tol=tol, restarts=restarts, orientation_error=oe, joint_names=names,
                          arm=arm_name)
        out.append(r)
    return out


def _history(p: dict[str, Any], a: int, b: int) -> History:
    """History rows a:b of a packed chunk."""
    h = object.__new__(History)
    jac, oe = p.get("h_jacobians"), p["h_orientation"]
    h.__dict__.update(q=p["h_q"][a:b], endpoint=p["h_endpoint"][a:b], distance=p["h_distance"][a:b],
                      _sigma_min=None if jac is not None else p["h_sigma"][a:b],
                      _manipulability=None if jac is not None else p["h_manip"][a:b], attempt=p["h_attempt"][a:b],
                      orientation_error=None if oe is None else oe[a:b], jacobians=None if jac is None else jac[a:b])
    return h
