"""mink through armik.solve: it reaches, fills the same IKResult, and ends with the same statuses."""

import mujoco
import numpy as np
import pytest

import armik
from armik import ArmikError, Status
from armik.ik.mink import MINK_OPTIONS, mink_setup
from conftest import random_reachable
from test_solve import check_invariants  # the invariants every armik method's result has

LECTURE_Q0 = np.radians([10.0, 20.0, 30.0])
LECTURE_TARGET = (0.5, 0.5)


@pytest.fixture(scope="module")
def human() -> armik.Arm:
    return armik.Arm.load("human")


def check_mink_result(arm, r, q0):
    check_invariants(arm, r, q0)
    h = r.history
    assert r.method == "mink" and r.restarts == 0 and r.joint_names == arm.joint_names
    assert h.q.shape == (len(h), arm.n) and h.endpoint.shape == (len(h), 3)
    assert h.distance.shape == h.sigma_min.shape == h.manipulability.shape == h.attempt.shape == (len(h),)
    assert r.iterations == len(h) - 1  # no restarts, no extra "best" row: one row per step
    assert not h.attempt.any()
    for k in {0, len(h) // 2, len(h) - 1}:  # σ_min and manipulability from armik's position Jacobian
        s = np.linalg.svd(arm.jacobian(h.q[k]), compute_uv=False)
        assert h.sigma_min[k] == pytest.approx(s[-1], abs=1e-12)
        assert h.manipulability[k] == pytest.approx(np.prod(s), abs=1e-12)


def test_lecture_example(planar):
    r = armik.solve(planar, LECTURE_TARGET, q0=LECTURE_Q0, method="mink")
    check_mink_result(planar, r, LECTURE_Q0)
    assert r.status is Status.CONVERGED and r.error <= 1e-4
    np.testing.assert_allclose(planar.forward(r.q)[:2], LECTURE_TARGET, atol=1e-4)
    # The same answer as armik's DLS to a fraction of a degree (the arm is redundant: not exactly).
    dls = armik.solve(planar, LECTURE_TARGET, q0=LECTURE_Q0, method="dls")
    assert np.degrees(np.max(np.abs(r.q - dls.q))) < 1.0


@pytest.mark.parametrize("arm_name, n, rate", [("planar", 100, 0.99), ("human", 60, 0.9)])
def test_random_reachable_targets(planar, human, arm_name, n, rate):
    arm = planar if arm_name == "planar" else human
    _, targets = random_reachable(arm, n, seed=1)
    results = [armik.solve(arm, t, method="mink") for t in targets]
    got = np.mean([r.converged for r in results])
    assert got >= rate, f"mink on {arm_name}: {got:.3f}"
    for r in results[:20]:
        check_mink_result(arm, r, arm.q_home)
    for r in results:  # no hang: every solve that did not converge stopped on a status
        assert r.converged or r.status in (Status.UNREACHABLE, Status.SINGULAR, Status.MAX_ITER)


def test_unreachable_stops_on_a_stall(planar):
    target = planar.base + 1.2 * planar.max_reach * np.array([0.0, 1.0, 0.0])
    r = armik.solve(planar, target, method="mink", lm_damping=1.0)
    check_mink_result(planar, r, planar.q_home)
    assert r.status is Status.UNREACHABLE and r.iterations < 100
    assert r.error == pytest.approx(0.2 * planar.max_reach, abs=1e-3)  # the stretched arm, pointing at it
    # mink's own default (lm_damping 0) thrashes at an unreachable target, but still stops, and says
    # honestly that it did not end at a closest point (max_iter), or at the closest point (unreachable).
    r0 = armik.solve(planar, target, method="mink")
    check_mink_result(planar, r0, planar.q_home)
    assert r0.iterations < 100
    at_closest = abs(r0.error - 0.2 * planar.max_reach) < 1e-3
    assert r0.status is (Status.UNREACHABLE if at_closest else Status.MAX_ITER)


def test_stretched_start_without_posture_pull_is_singular(planar):
    """At q = 0 with the target on the arm's line Jᵀe = 0: with no posture task mink's step is exactly 0."""
    q0 = np.zeros(3)
    target = (0.5 * planar.max_reach, 0.0)
    planar.set_q(q0)
    J = planar.jacobian(q0)
    assert np.all(J.T @ (np.array(target) - planar.forward(q0)[:2]) == 0.0)
    r = armik.solve(planar, target, q0=q0, method="mink", posture_cost=0.0)
    check_mink_result(planar, r, q0)
    assert r.status is Status.SINGULAR and r.iterations == 0 and r.history.sigma_min[-1] < 1e-9
    # With the default posture task, its pull toward q_home bends the arm out of the singularity.
    r = armik.solve(planar, target, q0=q0, method="mink")
    assert r.status in set(Status) and r.history.sigma_min[-1] > 1e-3


def test_max_iter(planar):
    r = armik.solve(planar, LECTURE_TARGET, q0=LECTURE_Q0, method="mink", max_iter=2)
    check_mink_result(planar, r, LECTURE_Q0)
    assert r.status is Status.MAX_ITER and r.iterations == 2


def test_orientation_target(planar):
    q_goal = np.radians([40.0, 60.0, -20.0])
    R = planar.site_rotation(q_goal)
    r = armik.solve(planar, planar.forward(q_goal)[:2], method="mink", orientation=R)
    check_mink_result(planar, r, planar.q_home)
    assert r.converged and r.orientation_error <= 1e-3 and r.history.orientation_error.shape == (len(r.history),)
    np.testing.assert_allclose(r.q, q_goal, atol=1e-3)  # position and orientation fix all 3 joints


def test_deterministic(planar):
    a = armik.solve(planar, (0.3, 0.4), method="mink")
    b = armik.solve(planar, (0.3, 0.4), method="mink")
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.history.q, b.history.q)


def test_setup_is_built_once_per_arm(planar):
    setup = mink_setup(planar)
    armik.solve(planar, (0.3, 0.4), method="mink")
    assert mink_setup(planar) is setup and mink_setup(planar).limit is setup.limit
    other = armik.Arm.load("planar")
    assert mink_setup(other) is not setup


def scene_arm() -> armik.Arm:
    """The planar arm mounted in a larger scene: a free box and a hinged door come first in qpos
    (so the arm's qpos and dof addresses differ), and the wrist is held (joints= shoulder, elbow)."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    world = spec.worldbody
    box = world.add_body(name="box", pos=[1.0, 1.0, 0.5])
    box.add_freejoint(name="box_free")
    box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.05, 0.05])
    door = world.add_body(name="door", pos=[-1.0, 0.0, 0.0])
    door.add_joint(name="door_hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], range=[-1.0, 1.0])
    door.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.02, 0.5])
    planar = armik.models.build_planar()
    for key in list(planar.keys):
        planar.delete(key)
    world.add_frame(pos=[0.0, 0.0, 0.8]).attach_body(planar.body("upper_arm"), "arm_", "")
    arm = armik.Arm(spec.compile(), site="arm_hand", joints=["arm_shoulder", "arm_elbow"], name="scene")
    m, qpos = arm.model, arm.data.qpos
    qpos[m.joint("arm_wrist").qposadr[0]] = np.radians(20.0)
    qpos[m.joint("door_hinge").qposadr[0]] = 0.5
    qpos[3:7] = [np.cos(0.2), 0.0, np.sin(0.2), 0.0]  # the box's orientation
    return arm


def test_joints_outside_the_arm_stay_fixed():
    arm = scene_arm()
    assert arm.model.nq == 11 and arm.model.nv == 10 and arm.joint_names == ("arm_shoulder", "arm_elbow")
    assert list(arm.qpos_adr) != list(arm.dof_adr)
    before = arm.data.qpos.copy()
    q_goal, q0 = np.radians([50.0, 70.0]), np.radians([20.0, 40.0])
    target = arm.forward(q_goal)[:2]
    r = armik.solve(arm, target, q0=q0, method="mink")
    check_mink_result(arm, r, q0)
    assert r.converged
    others = np.setdiff1d(np.arange(arm.model.nq), arm.qpos_adr)
    np.testing.assert_array_equal(mink_setup(arm).configuration.data.qpos[others], before[others])
    np.testing.assert_array_equal(arm.data.qpos[others], before[others])
    np.testing.assert_allclose(r.q, q_goal, atol=1e-3)  # two joints, a 2-D task: one answer


def test_bad_input(planar):
    with pytest.raises(ArmikError, match="unknown option.*damping, lm_damping, dt, posture_cost"):
        armik.solve(planar, (0.3, 0.4), method="mink", lamda=0.1)
    for bad in ({"damping": -1.0}, {"dt": 0.0}, {"posture_cost": float("nan")}, {"position_cost": 0.0}):
        with pytest.raises(ArmikError):
            armik.solve(planar, (0.3, 0.4), method="mink", **bad)
    with pytest.raises(ArmikError, match="orientation"):
        armik.solve(planar, (0.3, 0.4), method="mink", orientation_cost=1.0)
    with pytest.raises(ArmikError, match="outside the joint ranges"):
        armik.solve(planar, (0.3, 0.4), q0=np.radians([-90.0, 0.0, 0.0]), method="mink")
    for kw in ({"tol": 0.0}, {"max_iter": 0}, {"q0": [0.0, 0.0]}):
        with pytest.raises(ArmikError):
            armik.solve(planar, (0.3, 0.4), method="mink", **kw)
    with pytest.raises(ArmikError):
        armik.solve(planar, (np.nan, 0.4), method="mink")
    assert set(MINK_OPTIONS) == {"damping", "lm_damping", "dt", "posture_cost", "position_cost", "orientation_cost"}


def test_a_ctrl_c_that_daqp_turns_into_a_value_error_is_an_interrupt(planar, monkeypatch):
    """daqp turns a SIGINT that lands inside its solve into a ValueError (about 1 in 150 Ctrl-C):
    armik raises it as the KeyboardInterrupt it was; a ValueError with no SIGINT stays one."""
    import os
    import signal

    from armik.ik import mink as reference

    real = reference.mink.solve_ik

    def interrupted_inside_daqp(*args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)  # the handler runs at the next bytecode: here
            for _ in range(1000):
                pass
        except KeyboardInterrupt:
            raise ValueError("Buffer dtype mismatch, expected 'int' but got Python object") from None
        return real(*args, **kwargs)

    def genuinely_failing(*args, **kwargs):
        raise ValueError("a real problem")

    saved = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        monkeypatch.setattr(reference.mink, "solve_ik", interrupted_inside_daqp)
        with pytest.raises(KeyboardInterrupt) as info:
            armik.solve(planar, (0.4, 0.3), method="mink")
        assert isinstance(info.value.__cause__, ValueError)
        monkeypatch.setattr(reference.mink, "solve_ik", genuinely_failing)
        with pytest.raises(ValueError, match="a real problem"):
            armik.solve(planar, (0.4, 0.3), method="mink")
    finally:
        signal.signal(signal.SIGINT, saved)
