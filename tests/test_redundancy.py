"""The 7-DoF human arm's redundancy: null-space objectives, orientation tasks, random targets."""

import numpy as np
import pytest

import armik
from armik.ik import redundancy
from conftest import random_reachable


@pytest.fixture(scope="module")
def human():
    return armik.Arm.load("human")


@pytest.mark.parametrize("method", ["dls", "adaptive_dls", "sdls"])
def test_random_reachable_targets_human(human, method):
    _, targets = random_reachable(human, 1000, seed=0)
    results = [armik.solve(human, t, method=method) for t in targets]
    rate = np.mean([r.converged for r in results])
    assert rate >= 0.995, f"{method}: {rate:.4f}"
    assert all(np.all(r.q >= human.lower) and np.all(r.q <= human.upper) for r in results)
    for r, t in zip(results[:100], targets[:100]):
        if r.converged:  # the error is real: recompute it from the forward kinematics
            assert np.linalg.norm(human.forward(r.q) - t) <= 1e-4


def test_null_space_step_leaves_endpoint_unchanged(human):
    rng = np.random.default_rng(1)
    for q in human.random_q(rng, 20):
        J = human.jacobian(q)
        g = rng.normal(size=human.n)
        step = redundancy.null_space_step(J, g)
        assert np.linalg.norm(J @ step) < 1e-9 * np.linalg.norm(g)
        assert np.linalg.norm(step) > 0.1 * np.linalg.norm(g)  # 4-D null space: most of g survives
        # to first order: moving a tiny bit along it leaves the endpoint where it was
        h = 1e-6
        moved = human.forward(q + h * step) - human.forward(q)
        assert np.linalg.norm(moved) < 1e-9


def _min_normalised_limit_distance(arm, q):
    return float(np.min(np.minimum(q - arm.lower, arm.upper - q) / (arm.upper - arm.lower)))


def test_posture_and_limits_objectives(human):
    _, targets = random_reachable(human, 40, seed=2)
    plain = [armik.solve(human, t, method="dls") for t in targets]
    posture = [armik.solve(human, t, method="dls", secondary="posture") for t in targets]
    limits = [armik.solve(human, t, method="dls", secondary="limits") for t in targets]
    for runs in (plain, posture, limits):  # the primary task does not degrade
        assert np.mean([r.converged for r in runs]) >= 0.975
    both = [i for i in range(len(targets)) if plain[i].converged and posture[i].converged and limits[i].converged]
    d_plain = np.mean([np.linalg.norm(plain[i].q - human.q_home) for i in both])
    d_post = np.mean([np.linalg.norm(posture[i].q - human.q_home) for i in both])
    assert d_post < d_plain - 0.02, (d_post, d_plain)
    m_plain = np.mean([_min_normalised_limit_distance(human, plain[i].q) for i in both])
    m_lim = np.mean([_min_normalised_limit_distance(human, limits[i].q) for i in both])
    assert m_lim > m_plain + 0.01, (m_lim, m_plain)


def test_posture_objective_toward_a_given_posture(human):
    t = human.forward(human.q_home + 0.2)
    goal = np.clip(human.q_home + 0.25, human.lower, human.upper)
    a = armik.solve(human, t, method="dls")
    b = armik.solve(human, t, method="dls", secondary="posture", posture=goal)
    assert a.converged and b.converged
    assert np.linalg.norm(b.q - goal) < np.linalg.norm(a.q - goal)


def test_manipulability_objective_increases_manipulability(human):
    _, targets = random_reachable(human, 30, seed=3)
    w = lambda q: redundancy.manipulability(human.jacobian(q))
    gain = [w(armik.solve(human, t, secondary="manipulability").q) - w(armik.solve(human, t).q) for t in targets]
    assert np.mean(gain) > 0


def _rotation_angle(Ra, Rb):
    return float(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1)))


@pytest.mark.parametrize("method", ["dls", "sdls"])
def test_orientation_task(human, method):
    rng = np.random.default_rng(4)
    Q = human.random_q(rng, 100)
    ok = 0
    for q in Q:
        t, R = human.forward(q), human.site_rotation(q)
        r = armik.solve(human, t, method=method, orientation=R)
        if r.converged:
            assert np.linalg.norm(human.forward(r.q) - t) <= 1e-4
            assert _rotation_angle(human.site_rotation(r.q), R) <= 1e-3
            ok += 1
    assert ok >= 99


def test_orientation_as_quaternion_equals_matrix(human):
    import mujoco

    q = human.random_q(np.random.default_rng(5))
    t, R = human.forward(q), human.site_rotation(q)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, R.reshape(-1))
    a = armik.solve(human, t, orientation=R)
    b = armik.solve(human, t, orientation=quat)
    np.testing.assert_allclose(a.q, b.q, atol=1e-9)


def test_bad_orientation(human):
    with pytest.raises(armik.ArmikError, match="rotation"):
        armik.solve(human, human.forward(human.q_home), orientation=np.ones((3, 3)))
    with pytest.raises(armik.ArmikError, match="secondary"):
        armik.solve(human, human.forward(human.q_home), secondary="comfort")


def test_restarts_seeded_and_counted(human):
    _, targets = random_reachable(human, 200, seed=0)
    runs = [armik.solve(human, t, method="dls") for t in targets]
    needing = [t for t, r in zip(targets, runs) if r.restarts > 0]
    assert needing, "some targets need restarts"
    for t in needing[:3]:
        a, b = armik.solve(human, t, seed=7), armik.solve(human, t, seed=7)
        assert a.q.tobytes() == b.q.tobytes()
        assert a.restarts == b.restarts == int(a.history.attempt.max())


def test_a_posture_without_its_objective_is_refused(human):
    """posture= is what secondary="posture" pulls toward; alone (or with another objective) it would be ignored."""
    target = human.forward(human.q_home) + np.array([0.05, 0.05, 0.0])
    for secondary in (None, "limits"):
        with pytest.raises(armik.ArmikError, match="give secondary='posture' too"):
            armik.solve(human, target, posture=human.q_home, secondary=secondary)
    assert armik.solve(human, target, posture=human.q_home, secondary="posture").converged


def test_an_orientation_matrix_off_a_rotation_says_by_how_much(human):
    """A matrix rounded to 7 digits is taken; one scaled by 1 % or reflected is refused, with the deviation and
    the tolerance in the message."""
    R = human.site_rotation(human.q_home)
    target = human.forward(human.q_home)
    assert armik.solve(human, target, orientation=np.round(R, 7)).converged
    with pytest.raises(armik.ArmikError, match=r"differs from I by 2\.0e-02 \(at most 1e-06 allowed"):
        armik.solve(human, target, orientation=1.01 * R)
    with pytest.raises(armik.ArmikError, match=r"det R = -1 \(must be \+1\)"):
        armik.solve(human, target, orientation=-R)


def _pose_merit(arm, q, t, R, w):
    """½‖e‖² of the weighted pose error: position (m) and w·rotation angle (w m/rad), from the arm's FK."""
    return 0.5 * (np.sum((t - arm.forward(q)) ** 2) + (w * _rotation_angle(arm.site_rotation(q), R)) ** 2)


@pytest.mark.parametrize("method", ["dls", "sdls"])
def test_an_orientation_the_hand_cannot_take_there_ends_unreachable(human, method):
    """A pose whose orientation the arm cannot take at that point: every restart stalls at a local closest
    pose, and the status says so (unreachable, as for a position out of reach), not max_iter. Checked by
    finite differences of the weighted pose error at the returned posture: no joint motion within the
    ranges lowers it by more than 1 % of the rate ‖e‖ per radian (a posture the error still falls from, at
    about ‖J‖‖e‖, fails that)."""
    from armik.ik.options import ORIENTATION_WEIGHT as w

    t = human.forward(human.random_q(np.random.default_rng(1)))
    R = np.eye(3)  # the hand held level, fingers along x: not at this point
    r = armik.solve(human, t, method=method, orientation=R)
    assert r.status == "unreachable" and r.error > 0.1, r
    assert armik.solve(human, t, method=method, orientation=R, fast=False).status == r.status
    m0, h, scale = _pose_merit(human, r.q, t, R, w), 1e-5, np.sqrt(2 * _pose_merit(human, r.q, t, R, w))
    for j in range(human.n):
        for sign in (-1.0, 1.0):
            q = r.q.copy()
            q[j] += sign * h
            if human.lower[j] <= q[j] <= human.upper[j] and human.admissible(q)[0]:
                assert m0 - _pose_merit(human, q, t, R, w) <= 1e-2 * scale * h, (j, sign)
