"""solve_many: the serial results of solve, in input order, the same with worker processes (kept
from batch to batch); bad input; interruption, a failing or a killed worker keep what finished."""

import os
import signal
import time
import warnings

import numpy as np
import pytest

import armik
from armik import ArmikError, batch
from armik.batch import SolveManyInterrupted, solve_many
from conftest import random_reachable


def parallel(arm, targets, **kw):
    """solve_many with 2 workers, the caller slowed (1 ms per result it stores) so that the worker
    process surely solves a share: a parallel test means nothing if the caller did everything."""
    user = kw.pop("on_result", None)
    # A batch of two first: it returns once the worker is up and has this arm (a new worker takes
    # longer to start than the caller takes over a short batch).
    warm = {k: v for k, v in kw.items() if k != "chunksize"}
    if np.ndim(warm.get("q0")) == 2:
        warm["q0"] = warm["q0"][:2]
    solve_many(arm, targets[:2], workers=2, chunksize=1, **warm)

    def slow(i, r):
        time.sleep(1e-3)
        if user is not None:
            user(i, r)

    results = solve_many(arm, targets, workers=2, on_result=slow, **kw)
    assert batch.LAST_BATCH["workers"] > 0 and batch.LAST_BATCH["processes"] == 1
    return results


def worker_pids():
    return [p.pid for p, _ in batch._WORKERS if p.is_alive()]


def same(a, b):
    """Equal results, byte for byte, history included."""
    ha, hb = a.history, b.history
    return (a.status == b.status and a.iterations == b.iterations and a.restarts == b.restarts
            and a.q.tobytes() == b.q.tobytes() and a.error == b.error and a.tol == b.tol
            and np.array_equal(a.target, b.target) and np.array_equal(a.q0, b.q0)
            and all(_bytes(getattr(ha, f)) == _bytes(getattr(hb, f)) for f in
                    ("q", "endpoint", "distance", "attempt", "sigma_min", "manipulability", "orientation_error",
                     "jacobians")))


def _bytes(a):
    return None if a is None else (a.dtype, a.shape, a.tobytes())


def test_serial_equals_solve(planar):
    _, targets = random_reachable(planar, 30, seed=1)
    results = solve_many(planar, targets, method="sdls", tol=1e-5)
    assert len(results) == 30
    for t, r in zip(targets, results):
        assert same(r, armik.solve(planar, t, method="sdls", tol=1e-5))


@pytest.mark.parametrize("method", ["dls", "pinv"])
def test_workers_give_the_serial_results(planar, method):
    _, targets = random_reachable(planar, 120, seed=2)
    targets = np.vstack([targets, [[2.0, 0.0, targets[0, 2]]]])  # one out of reach
    serial = solve_many(planar, targets, method=method)
    par = parallel(planar, targets, method=method, chunksize=7)
    assert all(same(a, b) for a, b in zip(serial, par))
    assert batch.LAST_BATCH["caller"] + batch.LAST_BATCH["workers"] == len(targets)
    assert par[-1].status in (armik.Status.UNREACHABLE, armik.Status.SINGULAR)  # pinv may dither there
    assert [r.arm for r in par] == [planar.name] * len(targets)
    assert par[0].joint_names == planar.joint_names


@pytest.mark.parametrize("options", [{"fast": False}, {"secondary": "posture"}, {"method": "mink"}])
def test_workers_give_the_serial_results_off_the_fast_path(options):
    """Results that the fast path does not make (the reference loop, a secondary objective, mink)
    travel from the workers as whole results; the fast path's travel as its outcomes."""
    arm = armik.Arm.load("human")
    _, targets = random_reachable(arm, 12, seed=14)
    serial = solve_many(arm, targets, **options)
    par = parallel(arm, targets, chunksize=2, **options)
    assert all(same(a, b) for a, b in zip(serial, par))
    assert all(a.method == b.method for a, b in zip(serial, par))
    assert par[0].history.q.flags.writeable  # as a serial result's arrays are


def test_spawned_workers_give_the_serial_results(planar, monkeypatch):
    """Where fork is not offered (macOS, Windows) the worker is spawned: a fresh interpreter that
    gets the arm, the counter and its pipe by pickling."""
    import multiprocessing

    _, targets = random_reachable(planar, 40, seed=15)
    serial = solve_many(planar, targets)
    batch.shutdown()
    monkeypatch.setattr(multiprocessing, "get_all_start_methods", lambda: ["spawn"])
    try:
        # The first batch starts the worker (about a second) and returns once it has said it is done.
        solve_many(planar, targets[:4], workers=2, chunksize=1)
        assert batch._POOL["ctx"].get_start_method() == "spawn"
        par = parallel(planar, targets, chunksize=2)
        assert all(same(a, b) for a, b in zip(serial, par))
    finally:
        batch.shutdown()


def test_without_raw_reads_the_pipes_framing_gives_the_serial_results(monkeypatch):
    """Where os.readv is missing (Windows) a message's arrays go with the pipe's own framing."""
    arm = armik.Arm.load("human")
    _, targets = random_reachable(arm, 60, seed=16)
    serial = solve_many(arm, targets)
    batch.shutdown()
    monkeypatch.setattr(batch, "_RAW", False)  # the worker forked below inherits it
    try:
        par = parallel(arm, targets, chunksize=5)
        assert all(same(a, b) for a, b in zip(serial, par))
    finally:
        batch.shutdown()


def test_workers_rebuild_arms_of_any_origin(tmp_path):
    """A bundled arm built with options and an arm from a user MJCF file, with q0 per target."""
    two = armik.Arm.load("planar", lengths=[1.0, 1.0])
    xml = tmp_path / "arm.xml"
    xml.write_text("""<mujoco><worldbody><body><joint name="a" type="hinge" axis="0 0 1" range="-90 90"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.02"/>
      <body pos="0.5 0 0"><joint name="b" type="hinge" axis="0 1 0" range="-90 90"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/><site name="tip" pos="0.4 0 0"/>
      </body></body></worldbody></mujoco>""")
    user = armik.Arm.load(xml, site="tip")
    for arm in (two, user):
        Q, targets = random_reachable(arm, 40, seed=4)
        q0 = np.clip(Q[::-1] * 0.5, arm.lower, arm.upper)
        serial = solve_many(arm, targets, q0=q0)
        par = parallel(arm, targets, q0=q0, chunksize=3)
        assert all(same(a, b) for a, b in zip(serial, par))
        np.testing.assert_array_equal(par[3].q0, q0[3])


def test_planar_xy_targets_and_one_q0(planar):
    xy = [(0.5, 0.5), (0.3, 0.4)]
    q0 = np.radians([10.0, 20.0, 30.0])
    r = solve_many(planar, xy, q0=q0)
    assert [x.converged for x in r] == [True, True]
    assert same(r[0], armik.solve(planar, (0.5, 0.5), q0=q0))


def test_on_result_and_progress(planar, capsys):
    _, targets = random_reachable(planar, 10, seed=3)
    seen = []
    solve_many(planar, targets, on_result=lambda i, r: seen.append(i), progress=True)
    assert seen == list(range(10))
    assert "solve_many" in capsys.readouterr().err
    seen.clear()
    solve_many(planar, targets, workers=2, chunksize=3, on_result=lambda i, r: seen.append(i), progress=False)
    assert sorted(seen) == list(range(10))


@pytest.mark.parametrize("workers", [None, 2])
def test_interruption_keeps_the_finished_results(planar, workers):
    _, targets = random_reachable(planar, 40, seed=6)

    def stop_after_5(i, r):
        if len([x for x in stop_after_5.seen if x]) >= 4:
            raise KeyboardInterrupt
        stop_after_5.seen.append(i)

    stop_after_5.seen = []
    with pytest.raises(SolveManyInterrupted) as info:
        solve_many(planar, targets, workers=workers, chunksize=5, on_result=stop_after_5)
    assert workers is None or worker_pids() == []  # an interrupted batch ends the workers
    exc = info.value
    assert isinstance(exc, KeyboardInterrupt)
    assert 5 <= exc.completed < 40 and len(exc.results) == 40
    for i, r in enumerate(exc.results):
        if r is not None:
            assert same(r, armik.solve(planar, targets[i]))


@pytest.mark.parametrize("kwargs,match", [
    ({"targets": [[0.5, np.nan]]}, "finite"),
    ({"targets": [[0.1, 0.2, 0.3, 0.4]]}, "targets must be"),
    ({"targets": "abc"}, "targets must be"),
    ({"q0": [0.1, 0.2]}, "q0 must be"),
    ({"workers": 0}, "workers"),
    ({"workers": 1.5}, "workers"),
    ({"method": "newton"}, "unknown method"),
    ({"damping": -1.0}, "damping"),
    ({"chunksize": 0}, "chunksize"),
    ({"chunksize": 2.5, "workers": 2}, "chunksize"),
])
def test_bad_input(planar, kwargs, match):
    args = {"targets": [(0.5, 0.5)], **kwargs}
    with pytest.raises(ArmikError, match=match):
        solve_many(planar, **args)


class _Counter:
    """A stand-in for the shared multiprocessing.Value that _take reads and advances."""

    def __init__(self):
        import threading

        self.value, self._lock = 0, threading.Lock()

    def get_lock(self):
        return self._lock


@pytest.mark.parametrize("n,size,procs", [(10000, 0, 2), (10000, 0, 4), (37, 0, 2), (1, 0, 2), (100, 7, 2)])
def test_chunks_cover_the_batch_once_and_shrink_toward_the_end(n, size, procs):
    counter, chunks = _Counter(), []
    while (chunk := batch._take(counter, n, size, procs)) is not None:
        chunks.append(chunk)
    assert [i for c in chunks for i in c] == list(range(n))  # every target once, in order
    lengths = [len(c) for c in chunks]
    if size:
        assert set(lengths[:-1]) <= {size}
    else:
        assert lengths == sorted(lengths, reverse=True)  # non-increasing
        assert max(lengths) <= batch.GUIDED[1] and min(lengths[:-1] or [batch.GUIDED[0]]) >= batch.GUIDED[0]
        if n >= 10 * batch.GUIDED[1]:  # a large batch: big chunks while much is left, small at the end
            assert lengths[0] == batch.GUIDED[1] and lengths[-2] == batch.GUIDED[0]


def test_empty_batch(planar):
    assert solve_many(planar, np.zeros((0, 2))) == []


def test_workers_see_the_callers_ranges():
    arm = armik.Arm.load("planar")
    arm.upper = arm.upper.copy()
    arm.upper[1] = np.radians(60.0)  # a narrower elbow range, set after loading
    _, targets = random_reachable(armik.Arm.load("planar"), 30, seed=9)
    serial = solve_many(arm, targets)
    par = parallel(arm, targets, chunksize=4)
    assert all(same(a, b) for a, b in zip(serial, par))
    assert max(r.q[1] for r in par) <= np.radians(60.0)


def test_workers_are_kept_and_follow_changes_to_the_arm():
    arm = armik.Arm.load("planar")
    _, targets = random_reachable(arm, 30, seed=10)
    first = parallel(arm, targets, chunksize=2)
    pids = worker_pids()
    assert pids and all(same(a, b) for a, b in zip(first, solve_many(arm, targets)))
    arm.upper = arm.upper.copy()
    arm.upper[1] = np.radians(50.0)  # changed between two batches: the kept worker must see it
    second = parallel(arm, targets, chunksize=2)
    assert worker_pids() == pids  # the same process, not a new one
    assert all(same(a, b) for a, b in zip(second, solve_many(arm, targets)))
    assert max(r.q[1] for r in second) <= np.radians(50.0) < max(r.q[1] for r in first)
    batch.shutdown()
    assert worker_pids() == [] and not any(p.is_alive() for p in _children(pids))


def _children(pids):
    import multiprocessing

    return [p for p in multiprocessing.active_children() if p.pid in pids]


def test_a_forked_process_starts_its_own_workers(planar):
    """A process forked after a batch (by the user's own multiprocessing, say) inherits the pool's
    bookkeeping but not its workers: its batches start their own, and the parent's stay usable."""
    _, targets = random_reachable(planar, 30, seed=16)
    serial = solve_many(planar, targets)
    parallel(planar, targets, chunksize=2)
    pids = worker_pids()
    child = os.fork()
    if child == 0:  # the forked process: exit code 0 only if all holds
        ok = False
        try:
            par = parallel(planar, targets, chunksize=2)
            ok = all(same(a, b) for a, b in zip(serial, par)) and not set(worker_pids()) & set(pids)
            batch.shutdown()
        finally:
            os._exit(0 if ok else 1)
    _, status = os.waitpid(child, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    assert worker_pids() == pids
    assert all(same(a, b) for a, b in zip(serial, parallel(planar, targets, chunksize=2)))


def test_a_worker_killed_between_batches_is_replaced(planar):
    _, targets = random_reachable(planar, 30, seed=11)
    serial = solve_many(planar, targets)
    parallel(planar, targets, chunksize=2)
    (pid,) = worker_pids()
    os.kill(pid, signal.SIGKILL)
    time.sleep(0.2)
    assert all(same(a, b) for a, b in zip(serial, parallel(planar, targets, chunksize=2)))
    assert worker_pids() and worker_pids() != [pid]


def test_a_worker_killed_mid_batch_loses_no_result(planar):
    _, targets = random_reachable(planar, 60, seed=12)
    serial = solve_many(planar, targets)
    parallel(planar, targets[:4], chunksize=1)  # the worker is running
    (pid,) = worker_pids()

    def kill_at_its_first_result(i, r):
        if batch.LAST_BATCH["workers"] and not kill_at_its_first_result.done:
            kill_at_its_first_result.done = True
            os.kill(pid, signal.SIGKILL)
            time.sleep(0.1)

    kill_at_its_first_result.done = False
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = parallel(planar, targets, chunksize=2, on_result=kill_at_its_first_result)
    assert kill_at_its_first_result.done
    assert all(same(a, b) for a, b in zip(serial, results))  # every target solved, in order
    recovered = batch.LAST_BATCH["recovered"]
    assert (recovered > 0) == any("ended early" in str(w.message) for w in caught)
    assert batch.LAST_BATCH["caller"] + batch.LAST_BATCH["workers"] + recovered == len(targets)


def test_a_worker_killed_holding_the_chunk_lock_loses_no_result(planar, monkeypatch):
    """The worst moment to die: inside the shared counter's lock, which is then never released.
    The caller notices (no lock for a second, a worker dead), ends the workers and solves the rest."""
    _, targets = random_reachable(planar, 60, seed=17)
    serial = solve_many(planar, targets)
    batch.shutdown()
    caller, real = os.getpid(), batch._take
    calls = []

    def dies_in_the_lock(counter, *args, **kwargs):
        if os.getpid() != caller:
            calls.append(1)
            if len(calls) == 3:  # its third chunk: take the lock and die with it
                counter.get_lock().acquire()
                os.kill(os.getpid(), signal.SIGKILL)
        return real(counter, *args, **kwargs)

    monkeypatch.setattr(batch, "_take", dies_in_the_lock)  # before the worker is forked: it inherits it

    def alarm(signum, frame):
        raise TimeoutError("solve_many hung on a lost lock")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(60)
    try:
        with pytest.warns(RuntimeWarning, match="ended early"):
            results = solve_many(planar, targets, workers=2, chunksize=2,
                                 on_result=lambda i, r: time.sleep(2e-3))
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert batch.LAST_BATCH["abandoned"] == 1 and batch.LAST_BATCH["recovered"] > 0
    assert all(same(a, b) for a, b in zip(serial, results))
    assert worker_pids() == []  # ended with the batch
    monkeypatch.undo()
    assert all(same(a, b) for a, b in zip(serial, parallel(planar, targets, chunksize=2)))  # and afresh after


def test_a_failing_worker_raises_and_is_ended(planar, monkeypatch):
    _, targets = random_reachable(planar, 40, seed=13)
    batch.shutdown()
    caller, real = os.getpid(), batch.solve

    def fails_in_a_worker(*args, **kwargs):
        if os.getpid() != caller:
            raise RuntimeError("boom in the worker")
        time.sleep(1e-3)  # so that the worker surely takes a chunk
        return real(*args, **kwargs)

    monkeypatch.setattr(batch, "solve", fails_in_a_worker)  # before the worker is forked: it inherits it
    with pytest.raises(ArmikError, match="boom in the worker"):
        solve_many(planar, targets, workers=2, chunksize=2)
    assert worker_pids() == []
    monkeypatch.undo()
    assert all(same(a, b) for a, b in zip(solve_many(planar, targets), parallel(planar, targets, chunksize=2)))


@pytest.mark.parametrize("raw", [True, False])
def test_raw_arrays_arrive_whole_through_partial_reads_and_writes(raw, monkeypatch):
    """Arrays larger than the socket's buffers (so that writev and readv stop part-way, also
    inside an array), and an empty one, arrive byte for byte."""
    import multiprocessing
    import threading

    monkeypatch.setattr(batch, "_RAW", raw)
    rng = np.random.default_rng(3)
    sent = [rng.integers(0, 256, size, dtype=np.uint8) for size in (3, 9 << 20, 0, 1, 5 << 20, 17)]
    a, b = multiprocessing.Pipe(duplex=True)
    writer = threading.Thread(target=batch._send_raw, args=(a, [memoryview(x) for x in sent]))
    writer.start()
    got = [np.empty(x.size, dtype=np.uint8) for x in sent]
    batch._receive_raw(b, got)
    writer.join()
    assert all(x.tobytes() == y.tobytes() for x, y in zip(sent, got))
    a.close()
    with pytest.raises(EOFError):
        batch._receive_raw(b, [np.empty(4, dtype=np.uint8)])


def test_advance_drops_whole_and_partial_views():
    views = [memoryview(b"abc"), memoryview(b"de"), memoryview(b"fgh")]
    batch._advance(views, 4)
    assert [v.tobytes() for v in views] == [b"e", b"fgh"]
    batch._advance(views, 1)
    assert [v.tobytes() for v in views] == [b"fgh"]
    batch._advance(views, 3)
    assert views == []
