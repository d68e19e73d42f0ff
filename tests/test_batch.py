"""solve_many: the results of a loop of solve, bit for bit, on one thread or several, from concurrent
callers; every row checked before any work; interruption and a failing chunk keep what finished."""

import threading
from pathlib import Path

import numpy as np
import pytest

import armik
from armik import ArmikError
from armik.batch import SolveManyFailed, SolveManyInterrupted, solve_many
from armik.ik import compiled
from conftest import random_reachable


def same(a, b):
    """Equal results, byte for byte, history included."""
    ha, hb = a.history, b.history
    return (a.status == b.status and a.iterations == b.iterations and a.restarts == b.restarts
            and a.q.tobytes() == b.q.tobytes() and a.error == b.error and a.tol == b.tol
            and np.array_equal(a.target, b.target) and np.array_equal(a.q0, b.q0)
            and a.orientation_error == b.orientation_error and a.method == b.method
            and a.joint_names == b.joint_names and a.arm == b.arm and _bytes(a.target_orientation) == _bytes(
                b.target_orientation)
            and all(_bytes(getattr(ha, f)) == _bytes(getattr(hb, f)) for f in
                    ("q", "endpoint", "distance", "attempt", "sigma_min", "manipulability", "orientation_error",
                     "jacobians")))


def _bytes(a):
    return None if a is None else (a.shape, np.ascontiguousarray(a).tobytes())


@pytest.fixture(scope="module")
def human():
    return armik.Arm.load("human")


def loop(arm, targets, q0=None, **kw):
    Q = [None] * len(targets) if q0 is None else (list(q0) if np.ndim(q0) == 2 else [q0] * len(targets))
    return [armik.solve(arm, t, q0=q, **kw) for t, q in zip(targets, Q)]


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("method", ["dls", "sdls", "pinv", "transpose"])
def test_threads_give_the_loops_results(planar, workers, method):
    _, targets = random_reachable(planar, 60, seed=1)
    targets = np.vstack([targets, [[0.9, 0.9, 0.0], [-0.1, 0.0, 0.0]]])  # out of reach, at the shoulder
    results = solve_many(planar, targets, method=method, workers=workers, chunksize=7, tol=1e-5)
    assert all(same(r, s) for r, s in zip(results, loop(planar, targets, method=method, tol=1e-5), strict=True))


def test_one_orientation_per_target():
    """6-D pose batches where every target has its own orientation (the Panda, targets and rotations from
    FK of random postures): (N, 3, 3) matrices or (N, 4) quaternions, on one and two threads, on an
    executor and on the reference loop, each result equal to `solve` with that target's orientation;
    a count or shape that does not fit, or a row that is no rotation, is named."""
    from concurrent.futures import ThreadPoolExecutor

    arm = armik.Arm.load(str(Path(__file__).parent / "fixtures" / "panda.xml"))
    Q = arm.random_q(np.random.default_rng(3), 20)
    T, R = np.array([arm.forward(q) for q in Q]), np.array([arm.site_rotation(q) for q in Q])
    want = [armik.solve(arm, t, orientation=r) for t, r in zip(T, R, strict=True)]
    assert sum(r.converged for r in want) >= 18
    assert all(r.orientation_error <= 1e-3 for r in want if r.converged)
    runs = [solve_many(arm, T, orientation=R), solve_many(arm, T, orientation=R, workers=2, chunksize=3)]
    with ThreadPoolExecutor(2) as ex:
        runs.append(solve_many(arm, T, orientation=R, executor=ex, chunksize=6))
    assert all(same(r, s) for run in runs for r, s in zip(run, want, strict=True))
    quats = np.array([armik.ik.options.as_quat(r) for r in R[:6]])
    assert all(same(r, s) for r, s in zip(solve_many(arm, T[:6], orientation=quats, workers=2, chunksize=2),
                                          [armik.solve(arm, t, orientation=o) for t, o in zip(T, quats)], strict=True))
    slow = solve_many(arm, T[:4], orientation=R[:4], fast=False)
    assert all(same(r, s) for r, s in zip(slow, [armik.solve(arm, t, orientation=r, fast=False)
                                                 for t, r in zip(T, R[:4])], strict=True))
    bad = R.copy()
    bad[7] *= -1.0  # det −1: a reflection
    for orientation, match in [(R[:5], r"one per target \(20\); got 5"), (bad, "orientation row 7: .*det R"),
                               (R.reshape(20, 9), r"one per target: \(N, 3, 3\) or \(N, 4\); got shape \(20, 9\)")]:
        with pytest.raises(ArmikError, match=match):
            solve_many(arm, T, orientation=orientation)


@pytest.mark.parametrize("options", [{"secondary": "posture"}, {"secondary": "manipulability", "method": "sdls"},
                                     {"restarts": 0, "max_iter": 20}, {"fast": False}])
def test_threads_on_the_human_arm_and_other_tasks(human, options):
    Q, targets = random_reachable(human, 24, seed=2)
    results = solve_many(human, targets, workers=2, chunksize=5, **options)
    assert all(same(r, s) for r, s in zip(results, loop(human, targets, **options), strict=True))


def test_pose_targets(human):
    Q, targets = random_reachable(human, 10, seed=3)
    R = human.site_rotation(Q[0])
    results = solve_many(human, targets, orientation=R, workers=2, chunksize=3)
    assert all(same(r, s) for r, s in zip(results, loop(human, targets, orientation=R), strict=True))
    assert results[0].converged and results[0].orientation_error <= 1e-3 and results[0].target_orientation is not None


def test_planar_xy_targets_and_starts(planar):
    Q, targets = random_reachable(planar, 12, seed=4)
    xy = targets[:, :2]
    assert all(same(r, s) for r, s in zip(solve_many(planar, xy, q0=Q[0]), loop(planar, targets, q0=Q[0])))
    assert all(same(r, s) for r, s in zip(solve_many(planar, xy, q0=Q[::-1], workers=2, chunksize=4),
                                          loop(planar, targets, q0=Q[::-1])))


def test_concurrent_callers_on_the_same_and_different_arms(planar, human):
    """Two threads at once (issue: a module-global pool mixed batches): each gets its own results."""
    _, tp = random_reachable(planar, 300, seed=5)
    _, th = random_reachable(human, 300, seed=6)
    want = {"planar": loop(planar, tp), "human": loop(human, th), "planar2": loop(planar, tp[::-1])}
    got: dict = {}

    def run(name, arm, targets):
        got[name] = solve_many(arm, targets, workers=2, chunksize=16)

    threads = [threading.Thread(target=run, args=a) for a in
               (("planar", planar, tp), ("human", human, th), ("planar2", planar, tp[::-1]))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for name in want:
        assert all(same(r, s) for r, s in zip(got[name], want[name], strict=True)), name


def test_on_result_and_progress(planar, capsys):
    _, targets = random_reachable(planar, 20, seed=7)
    seen = []
    results = solve_many(planar, targets, on_result=lambda i, r: seen.append(i), progress=True, chunksize=6,
                         workers=2)
    assert sorted(seen) == list(range(20)) and all(r is not None for r in results)
    assert "solve_many" in capsys.readouterr().err


@pytest.mark.parametrize("workers", [1, 2])
def test_interruption_keeps_the_finished_results(planar, workers):
    _, targets = random_reachable(planar, 200, seed=8)

    seen = []

    def stop(i, r):  # Ctrl-C once 100 results have arrived (in chunks, in the order they finish)
        seen.append(i)
        if len(seen) >= 100:
            raise KeyboardInterrupt

    with pytest.raises(SolveManyInterrupted) as info:
        solve_many(planar, targets, workers=workers, chunksize=10, on_result=stop)
    results = info.value.results
    assert 100 <= info.value.completed < 200
    for i, r in enumerate(results):
        if r is not None:
            assert same(r, armik.solve(planar, targets[i]))


def test_a_failing_chunk_is_reported_with_its_range(planar, monkeypatch):
    _, targets = random_reachable(planar, 40, seed=9)
    real = compiled.run

    def failing(arm, opts, T, Q0, data=None, quat=None):
        if np.array_equal(T[0], targets[20]):
            raise RuntimeError("boom")
        return real(arm, opts, T, Q0, data, quat)

    monkeypatch.setattr(compiled, "run", failing)
    with pytest.raises(SolveManyFailed, match="targets 20 to 29 failed: RuntimeError: boom") as info:
        solve_many(planar, targets, chunksize=10)
    assert info.value.span == (20, 30)
    assert all(r is not None for r in info.value.results[:20])


@pytest.mark.parametrize("kwargs,match", [
    ({"targets": [[0.5, 0.2], [0.5, np.nan]]}, "finite"),
    ({"targets": [[0.1, 0.2, 0.3, 0.4]]}, "targets must be"),
    ({"targets": "abc"}, "targets must be"),
    ({"targets": [[0.5 + 1j, 0.2]]}, "real numbers"),
    ({"targets": [[0.5, 0.2]] * 5 + [[0.5, 0.2, 0.3]]}, "targets must be"),
    ({"targets": [[0.5, 0.2], [0.5, 0.2, 0.3]]}, "targets must be"),
    ({"targets": [[0.5, 0.2], [1e12, 0.0]]}, "times the arm's reach"),
    ({"q0": [0.1, 0.2]}, "q0 must be"),
    ({"q0": [[0.1, 0.2, 0.3], [0.0, 9.0, 0.0]]}, "q0 row 1"),
    ({"workers": 0}, "workers"),
    ({"workers": 1.5}, "workers"),
    ({"method": "newton"}, "unknown method"),
    ({"damping": -1.0}, "damping"),
    ({"chunksize": 0}, "chunksize"),
    ({"chunksize": 2.5, "workers": 2}, "chunksize"),
    ({"max_iter": 0}, "max_iter"),
])
def test_bad_input_is_refused_before_any_work(planar, kwargs, match):
    kw = {"targets": [[0.5, 0.2], [0.3, 0.3]], **kwargs}
    seen = []
    with pytest.raises(ArmikError, match=match):
        solve_many(planar, kw.pop("targets"), on_result=lambda i, r: seen.append(i), **kw)
    assert seen == []


def test_empty_batch(planar):
    """No targets, as an empty (0, 2) array or a plain empty list (a sweep's filter that left none): no
    results, not an error; an empty array of the wrong width is still one."""
    assert solve_many(planar, np.zeros((0, 2))) == []
    assert solve_many(planar, []) == [] and solve_many(planar, [], q0=planar.q_home) == []
    with pytest.raises(armik.ArmikError, match="shape"):
        solve_many(planar, np.zeros((0, 5)))


def test_a_changed_range_and_held_joint_reach_the_threads():
    arm = armik.Arm.load("planar")
    arm.upper = arm.upper.copy()
    arm.upper[1] = np.radians(40)
    _, targets = random_reachable(armik.Arm.load("planar"), 30, seed=10)
    assert all(same(r, s) for r, s in zip(solve_many(arm, targets, workers=2, chunksize=4), loop(arm, targets)))
    assert all(np.all(r.q <= arm.upper + 1e-12) for r in solve_many(arm, targets, workers=2, chunksize=4))


@pytest.mark.parametrize("n, threads", [(1, 2), (7, 1), (10000, 2), (999, 3), (5000, 8)])
def test_the_default_chunks_cover_the_batch_and_shrink_toward_its_end(n, threads):
    """Guided chunks: every index once, in order, 8 to 512 targets a chunk (but a last remainder), never
    growing, and the last ones small (the threads finish together); a given chunksize is kept."""
    from armik.batch import _spans

    spans = _spans(n, threads, None)
    assert [a for a, _ in spans] == [0] + [b for _, b in spans[:-1]] and spans[-1][1] == n
    sizes = [b - a for a, b in spans]
    assert all(8 <= s <= 512 for s in sizes[:-1]) and 1 <= sizes[-1] <= 512
    assert sizes == sorted(sizes, reverse=True)
    assert sizes[0] == min(n, max(8, min(512, -(-n // (4 * threads)))))
    if n >= 4096:
        assert max(sizes[-threads:]) <= 8 < sizes[0]
    assert [b - a for a, b in _spans(n, threads, 5)][:-1] == [5] * (len(_spans(n, threads, 5)) - 1)
