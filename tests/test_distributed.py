"""armik.distributed: batches on a Dask cluster and on a process pool give, bit for bit, the results
of a serial loop of armik.solve; the arm is rebuilt once per worker process; the caller's changed
bounds, home and fixed joints reach the workers; a failing chunk is named; Ctrl-C keeps what finished."""

import logging
import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import armik
from armik import ArmikError
from armik import distributed as dist

try:
    from dask.distributed import Client, LocalCluster
except ImportError:
    Client = LocalCluster = None
needs_dask = pytest.mark.skipif(Client is None, reason="dask.distributed is not installed "
                                "(pip install 'armik[dask]'), so there is no cluster to test on")

FIXTURES = Path(__file__).parent / "fixtures"


def _arm(kind: str) -> armik.Arm:
    if kind == "planar":
        return armik.Arm.load("planar")
    if kind == "human":
        return armik.Arm.load("human")
    if kind == "human_female":
        return armik.Arm.load("human", height=1.6, mass=60, sex="female")
    if kind == "scene_file":
        return armik.Arm.load(FIXTURES / "scene_arm.xml", site="fingertip")
    raise ValueError(kind)


ARMS = ["planar", "human", "human_female", "scene_file"]


def _batch(arm: armik.Arm, n: int, seed: int = 0) -> tuple[np.ndarray, list]:
    """n targets: mostly reached postures' endpoints, some beyond reach; one start per target
    (None, q_home's neighbourhood or a random posture) so that the starts travel too."""
    rng = np.random.default_rng(seed)
    T = np.array([arm.forward(q) for q in arm.random_q(rng, n)])
    far = rng.random(n) < 0.15
    d = T[far] - arm.base
    if arm.task_dims == 2:
        d[:, 2] = 0.0  # beyond reach in the plane
    T[far] += 0.6 * d
    q0 = [None if i % 3 == 0 else arm.random_q(rng) for i in range(n)]
    return T, q0


def _serial(arm, T, q0, method="dls", **options):
    return [armik.solve(arm, t, q0=q, method=method, **options) for t, q in zip(T, q0)]


def _same(got, want):
    assert len(got) == len(want)
    for i, (g, w) in enumerate(zip(got, want)):
        assert g.status == w.status, i
        assert g.iterations == w.iterations, i
        assert g.error == w.error, i
        assert g.q.tobytes() == w.q.tobytes(), i  # bit for bit
        assert g.restarts == w.restarts, i


@pytest.fixture(scope="module")
def client():
    if Client is None:
        pytest.skip("dask.distributed is not installed (pip install 'armik[dask]')")
    cluster = LocalCluster(processes=True, n_workers=2, threads_per_worker=1, dashboard_address=":0",
                           silence_logs=logging.ERROR)
    c = Client(cluster)
    c.wait_for_workers(2)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def pool():
    # spawned, not forked: the worker rebuilds everything from the payload (and no fork of a
    # process with the cluster's threads in it)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        yield ex


# --- the payload, in this process --------------------------------------------------------

def test_payload_sources_are_exact():
    planar, female = _arm("planar"), _arm("human_female")
    assert dist.arm_payload(planar)["model"][0] == "mjcf"
    assert dist.arm_payload(female)["model"][0] == "builder"
    assert dist.arm_payload(_arm("scene_file"))["model"][0] == "mjcf"
    bare = armik.Arm(planar.model)  # no source: the pickled model
    assert dist.arm_payload(bare)["model"][0] == "mjmodel"
    changed = _arm("human")
    changed.model.body_mass[2] *= 1.5  # the file's text no longer gives this model
    assert dist.arm_payload(changed)["model"][0] == "mjmodel"
    for arm in (planar, female, bare, changed):
        p = dist.arm_payload(arm)
        assert p["key"] == dist.arm_payload(arm)["key"]  # stable from one batch to the next
        rebuilt = dist._build(pickle.loads(pickle.dumps(p)))
        assert pickle.dumps(rebuilt.model) == pickle.dumps(arm.model)
        assert rebuilt.joint_names == arm.joint_names and rebuilt.site == arm.site and rebuilt.name == arm.name
    key = dist.arm_payload(planar)["key"]
    planar.q_home = planar.q_home + 0.01
    assert dist.arm_payload(planar)["key"] != key


# --- the same results as a serial loop ---------------------------------------------------

@needs_dask
@pytest.mark.parametrize("kind", ARMS)
def test_dask_matches_serial(client, kind):
    arm = _arm(kind)
    T, q0 = _batch(arm, 60, seed=1)
    want = _serial(arm, T, q0)
    assert {r.status for r in want} >= {armik.Status.CONVERGED}
    got = dist.solve_on_executor(client.get_executor(), arm, T, q0, "dls", {}, chunk=8)
    _same(got, want)


@needs_dask
def test_dask_options_method_and_client_itself(client):
    arm = _arm("human")
    T, _ = _batch(arm, 40, seed=2)
    opts = {"tol": 1e-5, "gamma_max": 0.5, "restarts": 3, "seed": 7}
    want = _serial(arm, T, [None] * len(T), method="sdls", **opts)
    seen = []
    got = dist.solve_on_executor(client, arm, T, None, "sdls", opts, on_result=lambda i, r: seen.append(i))
    _same(got, want)
    assert sorted(seen) == list(range(len(T)))


@needs_dask
def test_dask_one_orientation_per_target(client):
    """6-D pose targets each with its own orientation (the human arm, rotations from FK) through
    `solve_many(..., executor=)` on the cluster: the loop of `solve` with each target's own."""
    arm = _arm("human")
    Q = arm.random_q(np.random.default_rng(5), 12)
    T, R = np.array([arm.forward(q) for q in Q]), np.array([arm.site_rotation(q) for q in Q])
    want = [armik.solve(arm, t, orientation=r) for t, r in zip(T, R, strict=True)]
    _same(armik.solve_many(arm, T, orientation=R, executor=client.get_executor(), chunksize=4), want)


def test_process_pool_matches_serial(pool):
    for kind in ARMS:
        arm = _arm(kind)
        T, q0 = _batch(arm, 40, seed=3)
        _same(dist.solve_on_executor(pool, arm, T, q0, "dls", {}), _serial(arm, T, q0))


# --- rebuilt once per worker process -----------------------------------------------------

@needs_dask
def test_dask_rebuilds_once_per_worker(client):
    arm = _arm("planar")
    arm.q_home = arm.q_home + 0.02  # a payload no earlier test has shipped
    key = dist.arm_payload(arm)["key"]
    T, q0 = _batch(arm, 48, seed=4)
    ex = client.get_executor()
    for _ in range(2):  # 12 chunks a batch, two batches
        _same(dist.solve_on_executor(ex, arm, T, q0, "dls", {}, chunk=4), _serial(arm, T, q0))
    counts = client.run(dist.rebuilds, key)  # {worker address: arms built there for this payload}
    assert len(counts) == 2 and all(c <= 1 for c in counts.values()) and sum(counts.values()) >= 1, counts


def test_pool_rebuilds_once_per_worker(pool):
    arm = _arm("human")
    arm.q_home = arm.q_home + 0.02
    key = dist.arm_payload(arm)["key"]
    T, q0 = _batch(arm, 48, seed=5)
    for _ in range(2):
        _same(dist.solve_on_executor(pool, arm, T, q0, "dls", {}, chunk=4), _serial(arm, T, q0))
    counts = [f.result() for f in [pool.submit(dist.rebuilds, key) for _ in range(16)]]
    assert all(c <= 1 for c in counts) and max(counts) == 1, counts


# --- the caller's changes reach the workers ----------------------------------------------

@needs_dask
def test_changed_bounds_and_home_reach_workers(client):
    arm = _arm("human")
    T, _ = _batch(arm, 40, seed=6)
    before = _serial(arm, T, [None] * len(T))
    arm.lower = arm.lower.copy()
    arm.upper = arm.upper.copy()
    arm.lower[3], arm.upper[3] = np.radians(40), np.radians(70)  # the elbow, narrowed
    arm.upper[0] = np.radians(60)
    arm.q_home = np.clip(arm.q_home + np.radians(5), arm.lower, arm.upper)
    want = _serial(arm, T, [None] * len(T))
    assert any(w.q.tobytes() != b.q.tobytes() for w, b in zip(want, before))  # the change matters
    got = dist.solve_on_executor(client.get_executor(), arm, T, None, "dls", {})
    _same(got, want)
    for r in got:
        assert np.all(r.q >= arm.lower - 1e-12) and np.all(r.q <= arm.upper + 1e-12)
        assert np.array_equal(r.q0, arm.q_home)


@needs_dask
def test_fixed_joints_reach_workers(client):
    arm = armik.Arm.load(FIXTURES / "ball_arm.xml", joints=["elbow", "wrist"])
    T, _ = _batch(arm, 30, seed=7)
    ball = arm.model.jnt_qposadr[mujoco_id(arm, "shoulder")]
    arm.data.qpos[ball:ball + 4] = [np.cos(0.4), 0, 0, np.sin(0.4)]  # the shoulder turned 46 deg about z
    want = _serial(arm, T, [None] * len(T))
    got = dist.solve_on_executor(client.get_executor(), arm, T, None, "dls", {})
    _same(got, want)


def mujoco_id(arm, joint):
    import mujoco

    return mujoco.mj_name2id(arm.model, mujoco.mjtObj.mjOBJ_JOINT, joint)


# --- failures and interruption -----------------------------------------------------------

@needs_dask
def test_failing_chunk_on_a_worker_is_named(client):
    arm = _arm("human")
    T, _ = _batch(arm, 60, seed=8)
    T[45] = arm.base + [1e8, 0, 0]  # armik.solve refuses it in the worker
    with pytest.raises(ArmikError, match=r"targets\[40:60\] \(indices 40 to 59\) failed: ArmikError: target is") as e:
        dist.solve_on_executor(client.get_executor(), arm, T, None, "dls", {}, chunk=20)
    assert isinstance(e.value.__cause__, ArmikError)


def test_failing_chunk_is_named(monkeypatch):
    arm = _arm("planar")
    T, _ = _batch(arm, 30, seed=9)
    real = dist.solve

    def flaky(a, t, **kw):
        if np.array_equal(t, T[17]):
            raise RuntimeError("worker fell over")
        return real(a, t, **kw)

    monkeypatch.setattr(dist, "solve", flaky)
    with ThreadPoolExecutor(2) as ex:
        with pytest.raises(ArmikError, match=r"targets\[16:24\] \(indices 16 to 23\) failed: RuntimeError: "
                                             r"worker fell over") as e:
            dist.solve_on_executor(ex, arm, T, None, "dls", {}, chunk=8)
    assert isinstance(e.value.__cause__, RuntimeError)


def test_interrupt_keeps_what_finished():
    from armik.batch import SolveManyInterrupted

    arm = _arm("planar")
    T, _ = _batch(arm, 40, seed=10)
    calls = []

    def ctrl_c(i, r):
        calls.append(i)
        if len(calls) == 5:
            raise KeyboardInterrupt

    with ThreadPoolExecutor(1) as ex:
        with pytest.raises(SolveManyInterrupted) as e:
            dist.solve_on_executor(ex, arm, T, None, "dls", {}, chunk=5, on_result=ctrl_c)
    rs = e.value.results
    assert len(rs) == 40 and all(r is not None for r in rs[:5])
    assert any(r is None for r in rs)  # the chunks not started were cancelled
    want = _serial(arm, T[:5], [None] * 5)
    _same(rs[:5], want)


def test_bad_input():
    arm = _arm("planar")
    with ThreadPoolExecutor(1) as ex:
        with pytest.raises(ArmikError, match="chunk"):
            dist.solve_on_executor(ex, arm, np.zeros((3, 3)), chunk=0)
        with pytest.raises(ArmikError, match="q0"):
            dist.solve_on_executor(ex, arm, np.zeros((3, 3)), q0=[None])
        assert dist.solve_on_executor(ex, arm, np.zeros((0, 3))) == []
    with pytest.raises(ArmikError, match="executor"):
        dist.solve_on_executor(object(), arm, np.zeros((3, 3)))


def test_sigint_while_waiting(monkeypatch):
    """A real Ctrl-C (SIGINT) while this thread waits on the executor: the chunks not started are
    cancelled, and SolveManyInterrupted carries the finished ones."""
    import os
    import signal
    import threading
    import time

    from armik.batch import SolveManyInterrupted

    arm = _arm("planar")
    T, _ = _batch(arm, 24, seed=11)
    real = dist.solve
    monkeypatch.setattr(dist, "solve", lambda *a, **kw: (time.sleep(0.02), real(*a, **kw))[1])
    seen = []
    timer = threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT))

    def arrived(i, r):
        seen.append(i)
        if len(seen) == 1:
            timer.start()  # Ctrl-C 0.1 s after the first result, with about 0.4 s of chunks to go

    with ThreadPoolExecutor(1) as ex:
        try:
            with pytest.raises(SolveManyInterrupted) as e:
                dist.solve_on_executor(ex, arm, T, None, "dls", {}, chunk=2, on_result=arrived)
        finally:
            timer.cancel()
    rs = e.value.results
    assert 0 < e.value.completed < len(T) and [i for i, r in enumerate(rs) if r is not None] == sorted(seen)


def test_workers_with_an_executor_is_refused():
    """workers= sizes solve_many's own threads: with executor= it would be ignored, so it is an error."""
    arm = armik.Arm.load("planar")
    with ThreadPoolExecutor(2) as pool, pytest.raises(ArmikError, match="give one of them"):
        armik.solve_many(arm, [[0.5, 0.5], [0.4, 0.3]], executor=pool, workers=2)
