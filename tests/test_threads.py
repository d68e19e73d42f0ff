"""Issue 19: batches from several threads at once equal serial calls; an Arm shared by threads in serial
solves refuses the second thread with a clear error rather than giving a wrong answer."""

from __future__ import annotations

import threading

import numpy as np

import armik
from armik import ArmikError
from conftest import random_reachable


def same(a: list[armik.IKResult], b: list[armik.IKResult]) -> bool:
    return all(x.status == y.status and x.iterations == y.iterations and np.array_equal(x.q, y.q)
               for x, y in zip(a, b, strict=True)) and len(a) == len(b)


def test_two_threads_running_solve_many_on_different_arms_equal_serial(planar):
    human = armik.Arm.load("human")
    _, Tp = random_reachable(planar, 1500, seed=1)
    _, Th = random_reachable(human, 400, seed=2)
    serial = {"planar": armik.solve_many(planar, Tp), "human": armik.solve_many(human, Th)}
    got: dict[str, list] = {}
    errors: list[BaseException] = []

    def batch(name: str, arm: armik.Arm, T: np.ndarray) -> None:
        try:
            got[name] = armik.solve_many(arm, T, workers=2, chunksize=16)
        except BaseException as exc:  # noqa: BLE001 (reported below)
            errors.append(exc)

    for _ in range(2):
        threads = [threading.Thread(target=batch, args=("planar", planar, Tp)),
                   threading.Thread(target=batch, args=("human", human, Th))]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert errors == []
        assert same(got["planar"], serial["planar"]) and same(got["human"], serial["human"])
        assert {r.arm for r in got["planar"]} == {"planar"} and {r.q.size for r in got["human"]} == {human.n}


def test_threads_on_the_same_arm_in_solve_many_equal_serial(planar):
    _, T = random_reachable(planar, 800, seed=3)
    serial = armik.solve_many(planar, T)
    got: list[list] = []
    threads = [threading.Thread(target=lambda: got.append(armik.solve_many(planar, T, workers=2)))
               for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(got) == 3 and all(same(g, serial) for g in got)


def test_threads_sharing_one_arm_in_serial_solves_are_right_or_refused():
    arm = armik.Arm.load("planar")
    _, T = random_reachable(arm, 300, seed=4)
    serial = [armik.solve(arm, t) for t in T]
    wrong, refused, right = [], [], []
    start = threading.Barrier(4)

    def work() -> None:
        start.wait()
        for i, t in enumerate(T):
            try:
                r = armik.solve(arm, t)
            except ArmikError as exc:
                assert "in use by another thread" in str(exc)
                refused.append(i)
                continue
            (right if same([r], [serial[i]]) else wrong).append(i)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert wrong == []
    assert len(right) + len(refused) == 4 * len(T) and len(right) > 0
    armik.solve(arm, T[0])  # released after every solve, also after a refusal
