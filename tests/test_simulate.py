"""Reaching in physics: planned paths, simulated reaches on both arms, holding, torques, bad input."""

import copy
import warnings

import mujoco
import numpy as np
import pytest

import armik
from armik import ArmikError, Status
from armik import simulate as sim
from armik.control import ComputedTorque, JointPD, Motors
from armik.path import PEAK_OVER_MEAN_SPEED, as_path, plan_path
from armik.simulate import inverse_dynamics, line_deviation, simulate_reach

DT = 0.002


@pytest.fixture(scope="module")
def human() -> armik.Arm:
    return armik.Arm.load("human")


def home_hand(arm):
    return arm.forward(arm.q_home)


# --- 1. the planned path -------------------------------------------------------------------

@pytest.mark.parametrize("D, T", [((0.1, 0.0, 0.0), 0.5), ((0.2, -0.1, 0.05), 0.6), ((-0.3, 0.25, 0.1), 1.0)])
def test_min_jerk_path(D, T):
    x0 = np.array([0.1, 0.2, 1.1])
    p = plan_path(x0, x0 + D, T, DT)
    dist = np.linalg.norm(D)
    assert p.time[0] == 0 and p.time[-1] == pytest.approx(T) and len(p) == round(T / DT) + 1
    assert p.speed.max() / (dist / T) == pytest.approx(PEAK_OVER_MEAN_SPEED, rel=0.01)
    assert p.speed.max() / (dist / T) == pytest.approx(1.875, rel=0.01)
    assert line_deviation(p.position, x0, x0 + D).max() < 1e-9
    np.testing.assert_allclose(p.position[[0, -1]], [x0, x0 + D], atol=1e-12)
    np.testing.assert_allclose(p.velocity[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(p.acceleration[[0, -1]], 0.0, atol=1e-12)
    # the velocity and acceleration are those of the positions: central differences agree to
    # their truncation error dt²/6 · (next derivative), jerk ≤ 60 D/T³ and snap ≤ 360 D/T⁴
    fd_v = np.gradient(p.position, DT, axis=0)[1:-1]
    fd_a = np.gradient(p.velocity, DT, axis=0)[1:-1]
    assert np.abs(fd_v - p.velocity[1:-1]).max() < 1.1 * DT**2 / 6 * 60 * dist / T**3
    assert np.abs(fd_a - p.acceleration[1:-1]).max() < 1.1 * DT**2 / 6 * 360 * dist / T**4
    # peak acceleration 5.774 D/T² (arm_data.md §5)
    assert np.linalg.norm(p.acceleration, axis=1).max() == pytest.approx(5.774 * dist / T**2, rel=1e-3)


def test_via_path_is_one_smooth_movement():
    x0, xf, via = np.zeros(3), np.array([0.3, 0.0, 0.0]), np.array([[0.15, 0.1, 0.0]])
    p = plan_path(x0, xf, 1.0, DT, via=via, via_times=[0.5])
    k = round(0.5 / DT)
    np.testing.assert_allclose(p.position[k], via[0], atol=1e-12)
    assert p.speed[k] > 0.1  # it does not stop at the via point
    np.testing.assert_allclose(p.velocity[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(p.acceleration[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(p.position[[0, -1]], [x0, xf], atol=1e-12)
    # continuous velocity and acceleration everywhere, consistent with the positions
    assert np.abs(np.diff(p.acceleration, axis=0)).max() < 0.1
    assert np.abs(np.gradient(p.position, DT, axis=0)[1:-1] - p.velocity[1:-1]).max() < 1e-4
    # by symmetry (mirror image about x = 0.15) the speed profile is symmetric in time
    np.testing.assert_allclose(p.speed, p.speed[::-1], atol=1e-9)


def test_user_paths_array_and_function():
    def circle(t):
        return np.array([0.1 * np.cos(t), 0.1 * np.sin(t), 0.0])

    p = as_path(circle, 1.0, DT)
    t = p.time
    np.testing.assert_allclose(p.velocity, np.column_stack([-0.1 * np.sin(t), 0.1 * np.cos(t), 0 * t]), atol=1e-6)
    np.testing.assert_allclose(p.acceleration[1:-1, :2], -p.position[1:-1, :2], atol=1e-4)
    np.testing.assert_allclose(p.acceleration[:, :2], -p.position[:, :2], atol=1e-3)  # one-sided at the ends
    q = as_path(p.position, 1.0, DT)
    np.testing.assert_array_equal(q.position, p.position)
    coarse = as_path(p.position[::10], 1.0, DT)  # 51 samples resampled onto the 501-step grid
    assert len(coarse) == len(p) and np.abs(coarse.position - p.position).max() < 1e-4


@pytest.mark.parametrize("duration, dt", [(0.0, DT), (-1.0, DT), (np.nan, DT), (1.0, 0.003), (1.0, 0.0), (1.0, 2.0)])
def test_path_bad_timing(duration, dt):
    with pytest.raises(ArmikError, match="duration|dt"):
        plan_path([0, 0, 0], [0.1, 0, 0], duration, dt)


# --- 2. simulated reaches on both arms -----------------------------------------------------

PLANAR_MOVES = [(0.15, 0.10, 0.0), (-0.20, 0.05, 0.0), (0.05, -0.20, 0.0)]
HUMAN_MOVES = [(0.10, 0.10, 0.10), (0.05, -0.15, -0.05), (-0.10, 0.05, 0.20)]


def check_reach(arm, r, target, duration):
    assert r.status is Status.CONVERGED
    assert r.time[-1] == pytest.approx(duration + sim.HOLD_S) and r.dt == DT
    n = len(r.time)
    for a in (r.q, r.qvel, r.q_desired, r.qvel_desired, r.torque):
        assert a.shape == (n, arm.n) and np.all(np.isfinite(a))
    assert r.endpoint.shape == r.endpoint_desired.shape == (n, 3) and r.distance.shape == (n,)
    np.testing.assert_array_equal(r.q[0], arm.q_home)
    np.testing.assert_array_equal(r.qvel[0], 0.0)
    # the hand, measured independently: forward kinematics of the simulated joints
    hand = np.array([arm.forward(q) for q in r.q])
    np.testing.assert_allclose(hand, r.endpoint, atol=1e-12)
    speed = np.linalg.norm(np.gradient(hand, DT, axis=0), axis=1)
    mean = np.linalg.norm(hand[-1] - hand[0]) / duration
    assert 1.75 <= speed.max() / mean <= 2.0
    assert line_deviation(hand, hand[0], np.asarray(target)).max() < 5e-3
    assert np.linalg.norm(hand[-1] - target) < 2e-3
    # torques within the motors' limits as the model states them (ctrlrange, gear 1)
    lo, hi = arm.model.actuator_ctrlrange.T
    assert np.all(r.applied_torque >= lo - 1e-9) and np.all(r.applied_torque <= hi + 1e-9)
    assert np.abs(r.applied_torque).max() > 0.01  # the motors did the work


@pytest.mark.parametrize("move", PLANAR_MOVES)
@pytest.mark.parametrize("duration", [0.8, 1.0])
def test_planar_reach(planar, move, duration):
    target = home_hand(planar) + move
    r = simulate_reach(planar, target[:2], duration=duration)
    check_reach(planar, r, target, duration)


@pytest.mark.parametrize("move", HUMAN_MOVES)
def test_human_reach(human, move):
    target = home_hand(human) + move
    r = simulate_reach(human, target, duration=0.8)
    check_reach(human, r, target, 0.8)


def test_lecture_target_reach(planar):
    target = np.array([0.5, 0.5, planar.plane_z])
    r = simulate_reach(planar, target[:2], duration=1.0)
    check_reach(planar, r, target, 1.0)


def test_pd_reach(planar, human):
    for arm, move in ((planar, PLANAR_MOVES[0]), (human, HUMAN_MOVES[0])):
        target = home_hand(arm) + move
        r = simulate_reach(arm, target, duration=1.0, controller="pd")
        assert r.status is Status.CONVERGED and r.controller == "pd"
        assert r.final_distance < 2e-3 and r.path_deviation < 2e-2
        assert np.all(np.isfinite(r.torque)) and np.all(r.peak_torque <= r.torque_high + 1e-9)


def test_via_and_user_path_reach(planar):
    x0 = home_hand(planar)
    via = x0 + [0.1, 0.12, 0.0]
    target = x0 + [0.2, 0.0, 0.0]
    r = simulate_reach(planar, target[:2], duration=1.0, via=[via[:2]])
    assert r.status is Status.CONVERGED
    assert np.linalg.norm(r.endpoint - via, axis=1).min() < 2e-3
    # a user path as a function of time: a quarter circle, tracked to 2 mm
    c = x0 - [0.1, 0.0, 0.0]
    s = lambda t: (np.pi / 2) * (10 * t**3 - 15 * t**4 + 6 * t**5)  # noqa: E731  (min-jerk timing, T = 1)
    arc = lambda t: c + 0.1 * np.array([np.cos(s(t)), np.sin(s(t)), 0.0])  # noqa: E731
    r = simulate_reach(planar, None, duration=1.0, path=arc)
    assert r.status is Status.CONVERGED
    np.testing.assert_allclose(r.target, arc(1.0), atol=1e-12)
    assert np.linalg.norm(r.endpoint - r.endpoint_desired, axis=1).max() < 2e-3


def test_other_dt_and_determinism(planar):
    target = (home_hand(planar) + PLANAR_MOVES[1])[:2]
    r1 = simulate_reach(planar, target, duration=0.8, dt=0.001, hold=0.2)
    assert planar.model.opt.timestep == 0.002  # the arm's model is not changed
    assert r1.status is Status.CONVERGED and len(r1.time) == 1001 and r1.time[-1] == pytest.approx(1.0)
    r2 = simulate_reach(planar, target, duration=0.8, dt=0.001, hold=0.2)
    np.testing.assert_array_equal(r1.q, r2.q)


# --- 3. holding still, and falling without control -------------------------------------

def test_human_holds_still_and_falls_without_control(human):
    x0 = home_hand(human)
    held = simulate_reach(human, x0, duration=2.0, hold=0.0)
    assert np.linalg.norm(held.endpoint - x0, axis=1).max() < 1e-4
    assert np.abs(held.torque).max() > 1.0  # it took real torque to hold against gravity
    off = simulate_reach(human, x0, duration=2.0, hold=0.0, controller="off")
    k = round(0.5 / DT)
    assert x0[2] - off.endpoint[k, 2] > 0.05  # fell more than 5 cm in 0.5 s
    np.testing.assert_array_equal(off.applied_torque, 0.0)


def test_computed_torque_gives_the_commanded_acceleration(human):
    """One step: with exact feedback terms the velocity change over dt is the commanded a."""
    rng = np.random.default_rng(1)
    model, data = human.model, mujoco.MjData(human.model)
    ct = ComputedTorque()
    law = ct.bind(human, model, data, human.q_home)
    for _ in range(5):
        q = human.q_home + rng.uniform(-0.2, 0.2, human.n)
        v = rng.uniform(-0.5, 0.5, human.n)
        q_d, v_d, a_d = q + rng.uniform(-0.01, 0.01, human.n), v + rng.uniform(-0.1, 0.1, human.n), rng.uniform(-3, 3, human.n)
        data.qpos[:], data.qvel[:] = q, v
        mujoco.mj_step1(model, data)
        tau = law(q, v, q_d, v_d, a_d)
        data.ctrl[:] = tau
        mujoco.mj_step2(model, data)
        a = a_d + ct.kp * (q_d - q) + ct.kd * (v_d - v)
        np.testing.assert_allclose((data.qvel - v) / model.opt.timestep, a, atol=1e-8)


# --- 4. inverse dynamics vs gravity from masses and centres of mass ------------------------

def gravity_from_masses(arm, q):
    """Σ over bodies below each joint of ((r_com − r_joint) × m g)·axis, negated: the holding torque."""
    m, d = arm.model, arm.data
    arm.set_q(q)
    tau = np.zeros(arm.n)
    for i, j in enumerate(arm.joint_ids):
        for b in range(1, m.nbody):
            p = b
            while p > 0 and p != m.jnt_bodyid[j]:
                p = m.body_parentid[p]
            if p == m.jnt_bodyid[j]:
                tau[i] -= np.cross(d.xipos[b] - d.xanchor[j], m.body_mass[b] * m.opt.gravity) @ d.xaxis[j]
    return tau


def vertical_planar() -> armik.Arm:
    model = armik.models.build_planar().compile()
    model.opt.gravity[:] = (0.0, -9.81, 0.0)  # gravity in the arm's plane: a vertical arm
    return armik.Arm(model, name="planar_vertical")


@pytest.mark.parametrize("which", ["vertical_planar", "human"])
def test_static_torque_is_gravity(which, human):
    arm = vertical_planar() if which == "vertical_planar" else human
    rng = np.random.default_rng(2)
    postures = np.vstack([arm.q_home, arm.random_q(rng, 5)])
    idd = inverse_dynamics(arm, postures)
    for k, q in enumerate(postures):
        expected = gravity_from_masses(arm, q)
        assert np.abs(expected).max() > 0.1  # a real load
        np.testing.assert_allclose(idd.total[k], expected, atol=1e-6)
        np.testing.assert_allclose(idd.gravity[k], expected, atol=1e-6)
    np.testing.assert_allclose(idd.dynamic, 0.0, atol=1e-12)


def test_planar_arm_gravity_does_no_work(planar):
    rng = np.random.default_rng(3)
    idd = inverse_dynamics(planar, planar.random_q(rng, 5))
    np.testing.assert_allclose(idd.gravity, 0.0, atol=1e-12)


def test_inverse_dynamics_of_a_movement_drives_forward_dynamics(human):
    """The torque split: applying total reproduces q̈ in forward dynamics; dynamic = total − gravity."""
    rng = np.random.default_rng(4)
    q = human.q_home + rng.uniform(-0.3, 0.3, (4, human.n))
    v, a = rng.uniform(-1, 1, (4, human.n)), rng.uniform(-5, 5, (4, human.n))
    idd = inverse_dynamics(human, q, v, a)
    np.testing.assert_allclose(idd.total, idd.gravity + idd.dynamic, atol=1e-12)
    data = mujoco.MjData(human.model)
    for k in range(4):
        data.qpos[:], data.qvel[:] = q[k], v[k]
        data.qfrc_applied[:] = idd.actuated[k]  # the rigid body's torque and the model's aids
        mujoco.mj_forward(human.model, data)
        np.testing.assert_allclose(data.qacc, a[k], atol=1e-8)


# --- 5. out of reach ---------------------------------------------------------------------

@pytest.mark.parametrize("which, direction", [("planar", (1, 1, 0)), ("planar", (0, 1, 0)),
                                              ("human", (1, -0.3, 0.2)), ("human", (1, 0, 0))])
def test_out_of_reach(which, direction, planar, human):
    arm = planar if which == "planar" else human
    u = np.array(direction, float) / np.linalg.norm(direction)
    target = arm.base + 1.3 * arm.max_reach * u
    r = simulate_reach(arm, target[: arm.task_dims], duration=1.0)
    assert r.status is Status.UNREACHABLE
    assert np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.qvel)) and np.all(np.isfinite(r.torque))
    assert np.all(r.q >= arm.lower - np.radians(1)) and np.all(r.q <= arm.upper + np.radians(1))
    hand = r.endpoint[-1]
    assert np.linalg.norm(hand - arm.base) > 0.99 * arm.max_reach  # stretched ...
    assert np.linalg.norm(hand - r.reach_point) < 2e-3  # ... at the planned closest point ...
    assert r.final_distance == pytest.approx(0.3 * arm.max_reach, abs=0.01 * arm.max_reach)  # ... toward the target
    assert np.all(r.peak_torque <= r.torque_high + 1e-9)


# --- 6. bad input ------------------------------------------------------------------------

@pytest.fixture
def no_simulation(monkeypatch):
    def fail(*a, **k):
        raise AssertionError("simulated despite bad input")
    for name in ("solve", "joint_trajectory", "track"):
        monkeypatch.setattr(sim, name, fail)


@pytest.mark.parametrize("kwargs, message", [
    ({"duration": 0.0}, "duration"),
    ({"duration": -1.0}, "duration"),
    ({"duration": float("nan")}, "duration"),
    ({"duration": 1.0, "dt": 0.003}, "divide"),
    ({"duration": 1.0, "dt": 0.25}, "control steps"),
    ({"dt": -0.002}, "dt"),
    ({"hold": 0.0031}, "hold"),
    ({"hold": -1.0}, "hold"),
    ({"controller": "lqr"}, "computed_torque, muscles, pd, off"),
    ({"method": "nope"}, "dls"),
    ({"velocity_method": "mink"}, "velocity_method"),
    ({"target": (np.nan, 0.5)}, "finite"),
    ({"target": (np.inf, 0.5)}, "finite"),
    ({"target": (0.5, 0.5, 0.5, 0.5)}, "target"),
    ({"damping": -1.0}, "damping"),
    ({"settle_tol": 0.0}, "settle_tol"),
    ({"q0": [0.0, 3.0, 0.0]}, "q0"),
    ({"target": None}, "target"),
    ({"path": np.zeros((50, 2))}, "start"),
    ({"path": lambda t: (0.0,)}, "coordinates"),
    ({"substeps": 0}, "substeps"),
    ({"substeps": 2.5}, "substeps"),
    ({"substeps": True}, "substeps"),
    ({"orientation": np.eye(3)}, "orientation is for solve"),  # the hand snapped to it in the first steps
    ({"secondary": "posture"}, "secondary is for solve"),  # the velocity IK would not follow it
    ({"secondary": "posture", "posture": [0.1, 0.2, 0.3]}, "secondary, posture are for solve"),
])
def test_bad_input(planar, no_simulation, kwargs, message):
    args = {"target": (0.5, 0.5), **kwargs}
    with pytest.raises(ArmikError, match=message):
        simulate_reach(planar, **args)


def test_needs_torque_motors():
    spec = armik.models.build_planar()
    spec.delete(spec.actuator("wrist"))
    arm = armik.Arm(spec.compile(), name="no_wrist_motor")
    with pytest.raises(ArmikError, match="wrist"):
        simulate_reach(arm, (0.5, 0.5))


def test_motor_limits(planar):
    """Motors read the limits the model states (asymmetric: the subject's strength, tests/test_strength.py)."""
    m = Motors(planar, planar.model)
    lo, hi = planar.model.actuator_ctrlrange.T
    np.testing.assert_allclose(m.limit_high, hi)
    np.testing.assert_allclose(m.limit_low, lo)
    np.testing.assert_allclose(m.limit_low[2], -7.1)  # wrist extension, Delp et al. 1996 (men)
    np.testing.assert_allclose(m.limit_high[2], 12.2)  # wrist flexion
    data = mujoco.MjData(planar.model)
    np.testing.assert_allclose(m.apply(data, np.array([500.0, -500.0, 1.0])), [hi[0], lo[1], 1])
    np.testing.assert_allclose(m.apply(data, np.array([-500.0, 500.0, -100.0])), [lo[0], hi[1], lo[2]])
    np.testing.assert_allclose(data.ctrl, [lo[0], hi[1], lo[2]])


def test_pd_default_gains_scale_with_inertia(human):
    data = mujoco.MjData(human.model)
    law = JointPD(gravity_compensation=False).bind(human, human.model, data, human.q_home)
    e = np.full(human.n, 0.01)
    tau = law(human.q_home, np.zeros(human.n), human.q_home + e, np.zeros(human.n), np.zeros(human.n))
    inertia = armik.control.joint_inertia(human, human.model, human.q_home)
    np.testing.assert_allclose(tau, 20.0**2 * inertia * e)


def test_ik_at_every_step_reaches_the_path(planar, human, monkeypatch):
    """Every desired posture puts the hand on the planned path (within the per-step tol); skipping
    the solves whose warm start already converged changes nothing."""
    for arm, move in ((planar, PLANAR_MOVES[2]), (human, HUMAN_MOVES[1])):
        target = home_hand(arm) + move
        r = simulate_reach(arm, target, duration=0.8, hold=0.0)
        fk = np.array([arm.forward(q) for q in r.q_desired])
        assert np.linalg.norm(fk - r.endpoint_desired, axis=1).max() <= sim.STEP_IK_DEFAULTS["tol"]
        assert np.all(r.q_desired >= arm.lower) and np.all(r.q_desired <= arm.upper)
        monkeypatch.setattr(sim, "_SKIP_CONVERGED_SOLVES", False)
        r_all = simulate_reach(arm, target, duration=0.8, hold=0.0)
        monkeypatch.setattr(sim, "_SKIP_CONVERGED_SOLVES", True)
        np.testing.assert_array_equal(r.q_desired, r_all.q_desired)
        np.testing.assert_array_equal(r.q, r_all.q)


def rigid_copy(model):
    """A copy of the model without joint armature and damping, constraints off, continuous-time inverse."""
    m = copy.copy(model)
    m.dof_armature[:] = 0.0
    m.dof_damping[:] = 0.0
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    m.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_INVDISCRETE)
    return m


@pytest.mark.parametrize("move", HUMAN_MOVES[:2])
def test_reported_torque_is_the_rigid_body_inverse_of_the_motion(human, move):
    """SimResult.torque = mj_inverse of the simulated (q, q̇, q̈) on the model without armature and damping."""
    r = simulate_reach(human, home_hand(human) + move, duration=0.6, hold=0.1)
    assert np.abs(r.constraint_torque).max() == 0.0  # no limit or contact acts in these reaches
    # q̈ is the simulated motion: the velocities of the next rows
    np.testing.assert_allclose(r.qacc[:-1], np.diff(r.qvel, axis=0) / DT, atol=1e-9)
    m = rigid_copy(human.model)
    d = mujoco.MjData(m)
    expected = np.empty_like(r.torque)
    for k in range(len(r.time)):
        d.qpos[:], d.qvel[:], d.qacc[:] = r.q[k], r.qvel[k], r.qacc[k]
        mujoco.mj_inverse(m, d)
        expected[k] = d.qfrc_inverse
    np.testing.assert_allclose(r.torque, expected, rtol=0, atol=1e-9)
    # the aids' share, from the model's own armature and damping: applied = rigid + A q̈ + B q̇ + h B q̈
    A, B = human.model.dof_armature, human.model.dof_damping
    np.testing.assert_allclose(r.armature_torque, A * r.qacc, atol=1e-12)
    np.testing.assert_allclose(r.damping_torque, B * (r.qvel + DT * r.qacc), atol=1e-12)
    np.testing.assert_allclose(r.applied_torque, r.torque + r.armature_torque + r.damping_torque, atol=1e-9)
    assert np.abs(r.armature_torque).max() > 1e-3  # the aids are not nothing: they had to come out
    # inverse_dynamics of the same motion gives the same rigid-body torque, and the aids apart
    idd = inverse_dynamics(human, r.q, r.qvel, r.qacc)
    np.testing.assert_allclose(idd.total, expected, atol=1e-9)
    np.testing.assert_allclose(idd.armature, A * r.qacc, atol=1e-12)
    np.testing.assert_allclose(idd.damping, B * r.qvel, atol=1e-12)


def test_substeps_hold_the_torques_between_control_steps(human):
    """substeps=4: the control law once per 8 ms, MuJoCo at 2 ms with the torques held; the same physics run by
    hand from the applied torques gives the same motion, and the reported torque is still mj_inverse's (of each
    control step's first physics step)."""
    r = simulate_reach(human, home_hand(human) + HUMAN_MOVES[0], duration=0.4, hold=0.08, substeps=4)
    assert r.dt == pytest.approx(4 * DT) and r.substeps == 4 and len(r.time) == 61
    assert r.final_distance < 5e-3 and r.path_deviation < 10e-3
    model = copy.deepcopy(human.model)
    d = mujoco.MjData(model)
    d.qpos[human.qpos_adr] = r.q[0]
    motors = Motors(human, model)
    for k in range(len(r.time) - 1):
        d.ctrl[motors.ids] = r.applied_torque[k] / motors.scale
        for _ in range(4):
            mujoco.mj_step(model, d)
        np.testing.assert_allclose(d.qpos[human.qpos_adr], r.q[k + 1], atol=1e-9)
        np.testing.assert_allclose(d.qvel[human.dof_adr], r.qvel[k + 1], atol=1e-7)
    assert np.abs(r.constraint_torque).max() == 0.0  # no limit or contact acts in this reach
    m = rigid_copy(human.model)
    d = mujoco.MjData(m)
    for k in range(len(r.time)):
        d.qpos[:], d.qvel[:], d.qacc[:] = r.q[k], r.qvel[k], r.qacc[k]
        mujoco.mj_inverse(m, d)
        np.testing.assert_allclose(r.torque[k], d.qfrc_inverse, atol=1e-9)
    # control at every step with the same physics step tracks at least as closely
    assert simulate_reach(human, home_hand(human) + HUMAN_MOVES[0], duration=0.4, hold=0.08).path_deviation <= (
        r.path_deviation + 1e-4)


def test_applied_torque_is_the_inverse_dynamics_of_the_plan(human):
    """Computed torque tracking well applies what the planned movement needs: mostly gravity."""
    r = simulate_reach(human, home_hand(human) + HUMAN_MOVES[0], duration=0.8)
    idd = inverse_dynamics(human, r.q_desired, r.qvel_desired, r.qacc_desired)
    assert np.abs(r.torque - idd.total).max() < 0.05
    assert np.abs(r.applied_torque - idd.actuated).max() < 0.05
    assert np.abs(idd.gravity).max() > 5 * np.abs(idd.dynamic).max()  # a slow reach: gravity dominates


# --- 7. the arm against the body -------------------------------------------------------------
LIMB = {"forearm", "forearm_muscle", "palm", "finger2", "finger3", "finger4", "finger5", "thumb"}
TORSO = {"chest", "abdomen", "shoulders", "neck", "head", "nose"}


def test_forearm_and_hand_collide_with_the_torso_only(human):
    m, d = human.model, mujoco.MjData(human.model)
    name = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)  # noqa: E731
    touching = 0
    # uniform in the box ranges (random_q keeps out of the body: it draws only postures the IK may return)
    for q in np.random.default_rng(11).uniform(*human.sample_bounds(), size=(300, human.n)):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        for c in d.contact[: d.ncon]:
            assert {name(c.geom1), name(c.geom2)} & LIMB and {name(c.geom1), name(c.geom2)} & TORSO
        touching += d.ncon > 0
    assert touching > 0  # some postures put the hand or forearm into the body
    d.qpos[:] = human.q_home
    mujoco.mj_forward(m, d)
    assert d.ncon == 0  # home is clear of the body


def test_a_reach_into_the_chest_is_stopped_by_it(human):
    """The IK plans through the body (it does not know it); in physics the hand stops at the chest."""
    chest = human.model.geom("chest")
    centre = human.model.geom_pos[chest.id] + [0.0, 0.0, 0.05]
    r = simulate_reach(human, centre, duration=0.8, hold=0.1)
    assert r.status is not Status.CONVERGED and r.final_distance > 0.05
    assert np.abs(r.constraint_torque).max() > 0.1  # the body pushed back
    # what the motors gave and the body pushed balance the rigid body and the aids, as without contact
    np.testing.assert_allclose(r.applied_torque + r.constraint_torque,
                               r.torque + r.armature_torque + r.damping_torque, atol=1e-9)


def test_a_joint_s_actuatorfrcrange_limits_its_motor():
    """MuJoCo clamps the total actuator force on a joint to its actuatorfrcrange (robot models state their
    torque limits there, e.g. Franka's ±87 N·m): the motor's limits are that range, the torque the
    simulation reports as applied equals the force MuJoCo applied (qfrc_actuator), and a reach that needs
    more says so."""
    xml = """<mujoco><worldbody><body name="l1"><joint name="j1" axis="0 0 1" actuatorfrcrange="-0.4 0.3"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>
      <body name="l2" pos="0.3 0 0"><joint name="j2" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/><site name="hand" pos="0.3 0 0"/>
      </body></body></worldbody><actuator><motor joint="j1"/><motor joint="j2" ctrlrange="-5 5"/></actuator></mujoco>"""
    arm = armik.Arm.load(mujoco.MjModel.from_xml_string(xml))
    m = Motors(arm, arm.model)
    np.testing.assert_allclose(m.limit_low, [-0.4, -5.0])
    np.testing.assert_allclose(m.limit_high, [0.3, 5.0])
    reach = armik.simulate_reach(arm, (0.1, 0.5), duration=0.3)
    assert reach.saturated[0] and "j1" in reach.note
    assert reach.applied_torque[:, 0].min() >= -0.4 - 1e-12 and reach.applied_torque[:, 0].max() <= 0.3 + 1e-12
    data = mujoco.MjData(arm.model)  # what MuJoCo applies for those controls: the same torques
    data.ctrl[:] = 0.0
    np.testing.assert_allclose(m.apply(data, np.array([2.0, -9.0])), [0.3, -5.0])
    mujoco.mj_forward(arm.model, data)
    np.testing.assert_allclose(data.qfrc_actuator[arm.dof_adr], [0.3, -5.0], atol=1e-12)


def test_motors_without_limits_never_count_as_saturated():
    """Unlimited motors (no ctrlrange: limits ±inf) saturate nowhere, and saying so warns of nothing."""
    xml = """<mujoco><worldbody><body name="l1"><joint name="j1" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>
      <body name="l2" pos="0.3 0 0"><joint name="j2" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/><site name="hand" pos="0.3 0 0"/>
      </body></body></worldbody><actuator><motor joint="j1"/><motor joint="j2"/></actuator></mujoco>"""
    arm = armik.Arm.load(mujoco.MjModel.from_xml_string(xml))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reach = armik.simulate_reach(arm, (0.35, 0.3), duration=0.3)
        assert not reach.saturated.any() and reach.note == ""
    assert np.all(np.isinf(reach.torque_high)) and reach.final_distance < 5e-3


def test_a_robot_with_position_servos_is_simulated_with_motors_in_their_place():
    """Position actuators (robot models have them) are refused with the way out named; `with_motors` gives
    the arm with torque motors (their forcerange kept) and the reach runs; the arm given is unchanged."""
    xml = """<mujoco><worldbody><body name="l1"><joint name="j1" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>
      <body name="l2" pos="0.3 0 0"><joint name="j2" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/><site name="hand" pos="0.3 0 0"/>
      </body></body></worldbody><actuator><position joint="j1" kp="100" forcerange="-20 20"/>
      <position joint="j2" kp="50"/></actuator></mujoco>"""
    arm = armik.Arm.load(mujoco.MjModel.from_xml_string(xml))
    with pytest.raises(ArmikError, match=r"not a plain torque motor.*armik.with_motors\(arm\)"):
        simulate_reach(arm, (0.35, 0.3), duration=0.3)
    motored = armik.with_motors(arm)
    m = Motors(motored, motored.model)
    np.testing.assert_allclose(m.limit_low, [-20.0, -np.inf])
    np.testing.assert_allclose(m.limit_high, [20.0, np.inf])
    reach = simulate_reach(motored, (0.35, 0.3), duration=0.3)
    assert reach.status is Status.CONVERGED and reach.final_distance < 5e-3
    assert arm.model.actuator_biastype[0] == mujoco.mjtBias.mjBIAS_AFFINE  # the original keeps its servos
    mixed = armik.Arm.load(mujoco.MjModel.from_xml_string(xml.replace('<position joint="j2" kp="50"/>',
                                                                      '<motor joint="j2" ctrlrange="-3 3"/>')))
    m2 = armik.with_motors(mixed)
    np.testing.assert_allclose(Motors(m2, m2.model).limit_high, [20.0, 3.0])  # a motor stays as it was
    with pytest.raises(ArmikError, match="takes an armik.Arm"):
        armik.with_motors("planar")
    lagged = armik.Arm.load(mujoco.MjModel.from_xml_string(xml.replace('kp="50"', 'kp="50" timeconst="0.05"')))
    with pytest.raises(ArmikError, match="'j2' has activation dynamics"):
        armik.with_motors(lagged)
    from armik.control import servo_driven  # what the CLI's --simulate turns into motors by itself

    bare = armik.Arm.load(mujoco.MjModel.from_xml_string(xml.split("<actuator>")[0] + "</mujoco>"))
    with pytest.raises(ArmikError, match=r"'j1' needs exactly one .* found 0; add a <motor joint=\"j1\"/>"):
        simulate_reach(bare, (0.35, 0.3), duration=0.3)  # MyoSuite's finger: with_motors would add none
    assert not servo_driven(bare)

    assert servo_driven(arm) and servo_driven(mixed) and not servo_driven(motored) and not servo_driven(lagged)
    assert not servo_driven(armik.Arm.load("planar")) and not servo_driven(armik.Arm.load("planar", muscles=True))
    by_class = simulate_reach(motored, (0.35, 0.3), duration=0.3, controller=ComputedTorque)  # the class: defaults
    assert by_class.controller == "computed_torque" and by_class.final_distance == pytest.approx(reach.final_distance)


def test_cli_motors_flag_simulates_a_robot_with_position_servos(tmp_path):
    """`armik reach --simulate` on a position-servo model works without flags: torque motors take the servos'
    place and stderr says so (naming --motors); with --motors the same reach, silently; a model whose servos
    have activation dynamics is refused in one line; --motors without --simulate is a usage error."""
    import subprocess
    import sys

    xml = tmp_path / "servo_arm.xml"
    xml.write_text("""<mujoco><worldbody><body name="l1"><joint name="j1" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>
      <body name="l2" pos="0.3 0 0"><joint name="j2" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/><site name="hand" pos="0.3 0 0"/>
      </body></body></worldbody><actuator><position joint="j1" kp="100"/><position joint="j2" kp="50"/></actuator>
      </mujoco>""")

    def run(*extra: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "armik.cli", "reach", "--arm", str(xml), "--target", "0.35", "0.3",
                               "--no-record", "--duration", "0.3", *extra], capture_output=True, text=True, timeout=300)

    plain = run("--simulate")
    assert plain.returncode == 0, plain.stderr
    assert "position servos" in plain.stderr and "--motors" in plain.stderr and "converged" in plain.stdout
    ok = run("--simulate", "--motors")
    assert ok.returncode == 0, ok.stderr
    assert "position servos" not in ok.stderr and ok.stdout == plain.stdout  # the same reach
    assert run("--motors").returncode == 2
    xml.write_text(xml.read_text().replace('kp="50"', 'kp="50" timeconst="0.05"'))
    lagged = run("--simulate")
    assert lagged.returncode == 2 and "Traceback" not in lagged.stderr and "torque motor" in lagged.stderr


def test_a_reach_is_judged_where_its_hand_was_sent(planar):
    """The plan goes where the IK got (the target if it converged, else its best posture's hand), and the
    status says whether the hand got there: pinv stuck short of the lecture's far target is planned to
    where it stuck and ends singular there; with no control the hand never gets to the closest point
    and the reach is max_iter, not unreachable; a path given with a target elsewhere is refused."""
    q0 = np.radians([10, 20, 30])
    stuck = simulate_reach(planar, (0.7, 0.7), q0=q0, method="pinv", duration=0.5)
    assert stuck.ik.status is Status.SINGULAR
    np.testing.assert_allclose(stuck.reach_point, stuck.ik.endpoint)
    assert stuck.status is Status.SINGULAR and np.linalg.norm(stuck.endpoint[-1] - stuck.reach_point) < 1e-3
    limp = simulate_reach(planar, (0.7, 0.7), q0=q0, controller="off", duration=0.5)
    assert limp.ik.status is Status.UNREACHABLE and limp.status is Status.MAX_ITER
    start = planar.forward(q0)
    line = np.linspace(start[:2], [0.45, 0.45], 251)
    with pytest.raises(ArmikError, match="the path ends at .* not at the target"):
        simulate_reach(planar, (0.5, 0.5), q0=q0, path=line, duration=0.5)
    assert simulate_reach(planar, (0.45, 0.45), q0=q0, path=line, duration=0.5).status is Status.CONVERGED


@pytest.mark.parametrize("arm_name, velocity_method", [("human", "dls"), ("planar", "sdls"), ("planar", "pinv")])
def test_trajectory_velocities_are_velocity_iks(arm_name, velocity_method):
    """joint_trajectory checks the velocity IK's options once and calls its core per step: each row's q̇ is
    exactly what `armik.velocity_ik` gives at that row's q and the path's ẋ (rows where no joint is pinned)."""
    arm = armik.Arm.load(arm_name)
    x0 = arm.forward(arm.q_home)
    path = plan_path(x0, x0 + np.array([0.1, 0.08, 0.05 if arm.task_dims == 3 else 0.0]), 0.5, 0.01)
    traj = sim.joint_trajectory(arm, path, arm.q_home, velocity_method=velocity_method)
    for k in range(0, len(path), 7):
        expected = armik.velocity_ik(arm, traj.q[k], path.velocity[k][: arm.task_dims], method=velocity_method)
        inside = np.all((traj.q[k] > arm.lower) & (traj.q[k] < arm.upper))
        if inside:
            np.testing.assert_array_equal(traj.qvel[k], expected)
    with pytest.raises(ArmikError):
        sim.joint_trajectory(arm, path, arm.q_home, velocity_method="mink")


def test_a_floating_base_stays_put_in_the_simulation_as_in_the_ik():
    """An arm on a free joint (a floating base, as a humanoid's arm hangs off its torso): the IK holds the
    free joint fixed, so does the simulation, with either controller. Without that the 5 kg base falls
    under gravity and the hand ends metres from the target (it did: 5.98 m, max_iter)."""
    from pathlib import Path

    arm = armik.Arm.load(Path(__file__).parent / "fixtures" / "free_base_arm.xml")
    target = arm.forward(arm.q_home + np.array([0.3, -0.2, 0.3]))
    base = arm.base.copy()
    for controller in ("computed_torque", "pd"):
        r = simulate_reach(arm, target, duration=0.8, controller=controller)
        np.testing.assert_allclose(r.endpoint[0], arm.forward(arm.q_home), atol=1e-9)
        assert r.final_distance < (1e-4 if controller == "computed_torque" else 5e-3), (controller, r)
        assert r.path_deviation < 5e-3, (controller, r)
    np.testing.assert_array_equal(arm.base, base)


def test_dry_joint_friction_that_holds_the_hand_short_is_named():
    """A robot model's `frictionloss` (MuJoCo solves it as a constraint) stops a computed-torque reach short,
    since the law has no integral action: the reach says so, naming the joints with the torques that held
    them, each within its friction bound; without friction the same reach converges and says nothing."""
    xml = """<mujoco><worldbody><body name="l1"><joint name="j1" axis="0 0 1" frictionloss="FL"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>
      <body name="l2" pos="0.3 0 0"><joint name="j2" axis="0 0 1" frictionloss="FL"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/><site name="hand" pos="0.3 0 0"/>
      </body></body></worldbody><actuator><motor joint="j1"/><motor joint="j2"/></actuator></mujoco>"""
    free = simulate_reach(armik.Arm.load(mujoco.MjModel.from_xml_string(xml.replace("FL", "0"))), (0.35, 0.3),
                          duration=0.5)
    assert free.status is Status.CONVERGED and free.stopped_short == ""
    held = simulate_reach(armik.Arm.load(mujoco.MjModel.from_xml_string(xml.replace("FL", "2"))), (0.35, 0.3),
                          duration=0.5)
    assert held.status is Status.MAX_ITER and held.final_distance > 1e-3
    assert f"stopped {held.final_distance * 1e3:.1f} mm" in held.stopped_short and "frictionloss" in held.stopped_short
    tail = np.abs(held.constraint_torque[-len(held.time) // 10:])
    assert np.all(tail <= 2.0 + 1e-6) and tail.max() > 0.1  # friction's bound, and it is what held the hand
    assert "j2" in held.stopped_short
