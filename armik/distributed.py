"""Batches of IK solves on any `concurrent.futures.Executor`: a Dask cluster, a process pool.

    from dask.distributed import Client
    client = Client("tcp://scheduler:8786")               # or Client(LocalCluster(...))
    results = solve_on_executor(client.get_executor(), arm, targets, None, "dls", {"tol": 1e-5})

    with ProcessPoolExecutor(4) as pool:
        results = solve_on_executor(pool, arm, targets, None, "sdls", {})

The batch is cut into chunks of consecutive targets; each chunk is one task,
`_solve_chunk(payload, targets, q0, method, options)`, which solves its targets one by one with
`armik.solve` on an arm rebuilt from the payload. Every solve is independent of the others (its
restarts are seeded by its own `seed`), so the results equal, bit for bit, those of a serial loop
of `armik.solve` in the caller, provided the workers run the same versions of armik, MuJoCo,
numpy (and numba, for the compiled path) as the caller.

The payload (`arm_payload`): what a worker needs to rebuild the arm exactly, and a content hash
(`payload["key"]`) of it. The model travels as the smallest exact description there is, checked
once in the caller by compiling it and comparing the result, byte for byte, with `arm.model`:
  ("mjcf", text)               the MJCF file the arm was loaded from (`Arm.source`), when its text
                               alone compiles to the same model (no includes or meshes beside it);
  ("builder", name, options)   a bundled model built with options (`Arm.load("human", height=1.6)`):
                               the worker runs the same builder. (The builder's `MjSpec.to_xml()`
                               is not exact: it writes numbers to 6 significant digits);
  ("mjmodel", bytes)           otherwise (an Arm made from an MjModel, a model changed after
                               loading, a file with assets): the pickled MjModel, which is exact.
Then the site, the joints, the name, the values of the joints the IK does not move
(`arm.data.qpos`; the IK's own are zeroed, as every solve sets them, so that the key stays the
same from one batch to the next), the arm's `lower`, `upper` and `q_home` (as the caller has them,
changed or not).

Shipping: with a Dask executor (`client.get_executor()`, or a `distributed.Client` itself) the
payload is scattered to every worker once per batch (`client.scatter(..., broadcast=True)`) and
the tasks carry only a reference to it. With any other executor the payload goes with every
chunk: it is small (pickled, 4 kB for the planar arm and 10 kB for the human one from their MJCF
text, under 1 kB from builder options; their pickled MjModels would be 8 and 19 kB), and the
worker looks its key up before building anything. Either way a worker process builds the arm once per thread that solves
(once per process with one thread per worker) and keeps it for the next chunks and batches
(`rebuild_arm`: the last _CACHE_SIZE arms). A model with large meshes, pickled, would cost its
size per chunk with a plain executor: use Dask, or larger chunks, for those.

Results come back as pickled `IKResult`s (about 3 kB and 0.15 ms each for the 7-joint arm, against
1-10 ms a solve) and are stored in input order. Ctrl-C while waiting cancels the chunks not
started and raises `armik.batch.SolveManyInterrupted` with the results that finished; a chunk
that raises becomes an ArmikError naming its targets' index range and the error.
"""

from __future__ import annotations

import hashlib
import math
import os
import pickle
import sys
import threading
import weakref
from collections import Counter, OrderedDict
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, CancelledError, Executor, Future, wait
from typing import Any

import mujoco
import numpy as np

from armik import models, myo
from armik.arm import Arm
from armik.errors import ArmikError, SolveManyInterrupted
from armik.ik.result import IKResult
from armik.ik.solve import solve

PAYLOAD_FORMAT = 1
"""The payload's layout; a worker refuses a payload of another format (a different armik)."""

CHUNK_LIMITS = (8, 500)
"""Smallest and largest default chunk (targets); see `default_chunk`."""

_CACHE_SIZE = 32  # arms a worker process keeps: (payload key, thread) pairs, least recently used dropped

__all__ = ["PAYLOAD_FORMAT", "arm_payload", "default_chunk", "rebuild_arm", "rebuilds", "solve_on_executor"]


# --- the payload (in the caller) ---------------------------------------------------------

def arm_payload(arm: Arm) -> dict[str, Any]:
    """What a worker needs to rebuild `arm` exactly (see the module docstring), as a dict:
    format, model (a source tuple), site, joint_names, name, qpos, lower, upper, q_home, key (a
    sha256 hex digest of all of those)."""
    model_bytes = pickle.dumps(arm.model)
    qpos = np.array(arm.data.qpos, dtype=float)  # a copy
    qpos[arm.qpos_adr] = 0.0  # the IK's own joints, which every solve sets
    payload: dict[str, Any] = {
        "format": PAYLOAD_FORMAT,
        "model": _model_source(arm, model_bytes),
        "site": str(arm.site),
        "joint_names": tuple(arm.joint_names),
        "name": str(arm.name),
        "qpos": qpos,
        "lower": np.array(arm.lower, dtype=float),
        "upper": np.array(arm.upper, dtype=float),
        "q_home": np.array(arm.q_home, dtype=float),
    }
    payload["key"] = _digest(payload)
    return payload


# arm -> (sha256 of its pickled model, the arm.source checked, the source chosen): a batch after
# the first pays for a pickle of the model (0.1 ms), not for another compile
_CHECKED: weakref.WeakKeyDictionary[Arm, tuple[bytes, Any, tuple]] = weakref.WeakKeyDictionary()


def _model_source(arm: Arm, model_bytes: bytes) -> tuple:
    """The smallest source that compiles to exactly arm.model (byte-identical pickles), else the pickle."""
    digest = hashlib.sha256(model_bytes).digest()
    source = getattr(arm, "source", None)
    checked = _CHECKED.get(arm)
    if checked is not None and checked[0] == digest and checked[1] is source:
        return checked[2]
    chosen: tuple = ("mjmodel", model_bytes)
    if source is not None:
        try:
            if pickle.dumps(_compile(source)) == model_bytes:
                chosen = source
        except Exception:  # a file whose includes or assets are not beside the text, say: the pickle
            pass
    _CHECKED[arm] = (digest, source, chosen)
    return chosen


def _compile(source: tuple) -> mujoco.MjModel:
    kind = source[0]
    if kind == "mjmodel":
        return pickle.loads(source[1])
    if kind == "mjcf":
        return mujoco.MjModel.from_xml_string(source[1])
    if kind == "builder":
        _, name, options = source
        spec = models.BUILDERS[name](**options)
        return myo.compile_spec(spec) if name in myo.MODELS else spec.compile()  # (myo-sim's prefix warning)
    raise ArmikError(f"unknown model source {kind!r} in an arm payload")


def _digest(payload: dict[str, Any]) -> str:
    return hashlib.sha256(pickle.dumps(sorted(payload.items()), protocol=4)).hexdigest()


# --- the arms (in a worker) --------------------------------------------------------------

_ARMS: OrderedDict[tuple[str, int], Arm] = OrderedDict()
_LOCK = threading.Lock()
REBUILDS: Counter[str] = Counter()
"""Arms built in this process, by payload key (what `rebuilds()` returns)."""


def rebuild_arm(payload: dict[str, Any]) -> Arm:
    """The arm of `payload`, built on the first call in this thread of this process and kept
    (keyed by `payload["key"]`, the content hash) for the next. Each thread gets an arm of its
    own, as an Arm's working data is not to be shared between threads at work."""
    if payload.get("format") != PAYLOAD_FORMAT:
        raise ArmikError(f"an arm payload of format {payload.get('format')!r}, this armik reads format "
                         f"{PAYLOAD_FORMAT}: run the same armik in the caller and the workers")
    slot = (payload["key"], threading.get_ident())
    with _LOCK:
        arm = _ARMS.get(slot)
        if arm is not None:
            _ARMS.move_to_end(slot)
            return arm
    arm = _build(payload)
    with _LOCK:
        _ARMS[slot] = arm
        REBUILDS[payload["key"]] += 1
        while len(_ARMS) > _CACHE_SIZE:
            _ARMS.popitem(last=False)
    return arm


def _build(payload: dict[str, Any]) -> Arm:
    source = payload["model"]
    arm = Arm(_compile(source), site=payload["site"], joints=list(payload["joint_names"]), name=payload["name"])
    arm.data.qpos[:] = payload["qpos"]
    # the caller's (possibly changed) bounds and home, copied: with a thread pool the payload is shared
    arm.lower, arm.upper, arm.q_home = (np.array(payload[k], dtype=float) for k in ("lower", "upper", "q_home"))
    if source[0] != "mjmodel":
        arm.source = source
    return arm


def rebuilds(key: str | None = None) -> int | dict[str, int]:
    """Arms built in this process: for one payload key, or all of them by key."""
    with _LOCK:
        return REBUILDS[key] if key is not None else dict(REBUILDS)


def _solve_chunk(payload: dict[str, Any], targets: np.ndarray, q0: Sequence | None, method: str,
                 options: dict[str, Any], orientations: np.ndarray | None = None) -> list[IKResult]:
    """The task: solve each target of the chunk on the payload's arm (in a worker); orientations: one
    per target, or None (then `options` hold the orientation, if any)."""
    arm = rebuild_arm(payload)
    starts = [None] * len(targets) if q0 is None else q0
    if orientations is None:
        return [solve(arm, t, q0=q, method=method, **options) for t, q in zip(targets, starts, strict=True)]
    return [solve(arm, t, q0=q, method=method, **{**options, "orientation": o})
            for t, q, o in zip(targets, starts, orientations, strict=True)]


# --- the batch (in the caller) -----------------------------------------------------------

def _interrupted(results: list[IKResult | None]) -> BaseException:
    return SolveManyInterrupted(results)


def solve_on_executor(executor: Executor, arm: Arm, targets, q0=None, method: str = "dls",
                      options: dict[str, Any] | None = None, chunk: int | None = None,
                      on_result: Callable[[int, IKResult], None] | None = None, *,
                      interrupted: Callable[[list[IKResult | None]], BaseException] | None = None,
                      orientations: np.ndarray | None = None) -> list[IKResult]:
    """Solve every target on `executor`; a list of `IKResult` in input order, equal to
    `[armik.solve(arm, t, q0=q, method=method, **options) for t, q in zip(targets, q0)]`.

    executor     any concurrent.futures.Executor: a Dask `client.get_executor()` (or the
                 `distributed.Client`), a ProcessPoolExecutor, a ThreadPoolExecutor, ...
    targets      (N, 3) positions in m ((N, 2) for a planar arm), as `armik.solve` takes them.
    q0           None (every solve starts at q_home), or one entry per target: None or a posture.
    options      keywords for `armik.solve` (tol, max_iter, damping, ...); not checked here.
    chunk        targets per task; default `default_chunk(N, executor)`.
    on_result    called as on_result(index, result) in this thread as each chunk's results
                 arrive (chunks in the order they finish, targets in order within one).
    interrupted  builds the exception raised on Ctrl-C from the results so far (None where not
                 solved); default `armik.batch.SolveManyInterrupted(results)`.
    orientations one orientation per target (N, 4) quaternions or (N, 3, 3), in place of the
                 options' one; None: as the options say.
    Ctrl-C while waiting cancels the chunks not yet started (those running finish, unseen) and
    raises interrupted(results) from the KeyboardInterrupt. A chunk that raises (or is cancelled
    elsewhere) cancels the rest and raises ArmikError naming its targets' index range and the
    error, chained to it. ArmikError for targets, q0 or chunk of the wrong shape.
    """
    T = np.asarray(targets, dtype=float)
    if T.ndim != 2:
        raise ArmikError(f"targets must be an (N, 3) array (or (N, 2) for a planar arm), got shape {T.shape}")
    n = len(T)
    if q0 is None:
        Q0 = None
    else:
        Q0 = list(q0)
        if len(Q0) != n:
            raise ArmikError(f"q0 must be None or one start (None or a posture) per target: {n}, got {len(Q0)}")
    if orientations is not None and len(orientations) != n:
        raise ArmikError(f"orientations must be one per target: {n}, got {len(orientations)}")
    if n == 0:
        return []
    executor = _executor(executor)
    size = default_chunk(n, executor) if chunk is None else _check_chunk(chunk)
    opts = dict(options or {})
    payload = arm_payload(arm)
    client = _dask_client(executor)
    ref: Any = client.scatter([payload], broadcast=True, hash=False)[0] if client is not None else payload

    results: list[IKResult | None] = [None] * n
    spans: dict[Future, tuple[int, int]] = {}
    try:
        for start in range(0, n, size):
            stop = min(n, start + size)
            f = executor.submit(_solve_chunk, ref, T[start:stop], None if Q0 is None else Q0[start:stop], method, opts,
                                None if orientations is None else orientations[start:stop])
            spans[f] = (start, stop)
        pending = set(spans)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in sorted(done, key=spans.__getitem__):
                start, stop = spans[f]
                rs = _chunk_results(f, start, stop)
                for j, r in enumerate(rs, start):
                    results[j] = r
                    if on_result is not None:
                        on_result(j, r)
    except KeyboardInterrupt as exc:
        _cancel(spans)
        raise (interrupted or _interrupted)(results) from exc
    except BaseException:
        _cancel(spans)
        raise
    return results  # type: ignore[return-value]


def _chunk_results(f: Future, start: int, stop: int) -> list[IKResult]:
    where = f"targets[{start}:{stop}] (indices {start} to {stop - 1})"
    try:
        rs = f.result()
    except CancelledError:
        raise ArmikError(f"the chunk of {where} was cancelled on the executor") from None
    except Exception as exc:
        raise ArmikError(f"the chunk of {where} failed: {type(exc).__name__}: {exc}") from exc
    if not isinstance(rs, list) or len(rs) != stop - start:
        raise ArmikError(f"the chunk of {where} returned {type(rs).__name__} "
                         f"{'of ' + str(len(rs)) + ' ' if isinstance(rs, list) else ''}instead of "
                         f"{stop - start} results")
    return rs


def _cancel(spans: dict[Future, tuple[int, int]]) -> None:
    for f in spans:
        f.cancel()  # (no-op for one running or done)


def default_chunk(n: int, executor: Executor) -> int:
    """Targets per task by default: about four tasks per worker slot, so that the slots finish
    close together, within CHUNK_LIMITS (a task costs the executor of the order of a millisecond,
    a solve 1-10 ms)."""
    slots = _slots(executor)
    return max(1, min(CHUNK_LIMITS[1], max(min(CHUNK_LIMITS[0], n), math.ceil(n / (4 * slots)))))


def _slots(executor: Executor) -> int:
    client = _dask_client(executor)
    if client is not None:
        try:
            return max(1, sum(client.nthreads().values()))
        except Exception:
            return os.cpu_count() or 1
    workers = getattr(executor, "_max_workers", None)  # ProcessPoolExecutor, ThreadPoolExecutor
    return workers if isinstance(workers, int) and workers > 0 else (os.cpu_count() or 1)


def _check_chunk(chunk) -> int:
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ArmikError(f"chunk must be None or a whole number >= 1, got {chunk!r}")
    return int(chunk)


def _executor(executor: Any) -> Executor:
    """A `distributed.Client` as its concurrent.futures executor; any other executor as it is."""
    client_mod = sys.modules.get("distributed.client")  # (not imported here: only if the caller has)
    if client_mod is not None and isinstance(executor, client_mod.Client):
        return executor.get_executor()
    if not (hasattr(executor, "submit") and callable(executor.submit)):
        raise ArmikError(f"executor must be a concurrent.futures.Executor (or a dask.distributed Client), "
                         f"got {type(executor).__name__}")
    return executor


def _dask_client(executor: Any) -> Any:
    """The Dask client behind a `client.get_executor()` executor, else None."""
    cf = sys.modules.get("distributed.cfexecutor")
    if cf is not None and isinstance(executor, cf.ClientExecutor):
        return getattr(executor, "_client", None)
    return None
