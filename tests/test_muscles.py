"""Muscles: static optimization against MuJoCo's own physics and an independent solver, published
patterns on MyoElbow, activation dynamics, and muscle-driven reaches.

The checks that need MyoSuite's models (myo-sim, the `myo` extra, MuJoCo 3.x) skip without it; the
bundled planar muscle arm runs everywhere.
"""

import mujoco
import numpy as np
import pytest
from scipy.optimize import minimize

import armik
from armik import Arm, ArmikError, anthropometry, control, muscles, myo
from armik.muscle_drive import MuscleDrive
from armik.muscles import MuscleSet, muscle_activations
from armik.simulate import simulation_settings

needs_myo = pytest.mark.skipif(not myo.installed(), reason='needs myo-sim: pip install "armik[myo]"')
TORQUE_TOL = 1e-6  # N·m
POSTURES = 50


@pytest.fixture(scope="module")
def planar() -> Arm:
    return Arm.load("planar", muscles=True)


@pytest.fixture(scope="module")
def myoelbow() -> Arm:
    return Arm.load("myoelbow")


@pytest.fixture(scope="module")
def myoarm() -> Arm:
    return Arm.load("myoarm")


def muscle_torque(arm: Arm, q, qvel, activation) -> np.ndarray:
    """The muscles' joint torques in MuJoCo's own forward dynamics with `activation` written into act
    (and ctrl), on a fresh MjData: what the solution claims, measured independently of the solver."""
    m = arm.model
    d = mujoco.MjData(m)
    d.qpos[:] = arm.data.qpos
    control.set_motion(arm, d, q, qvel, np.zeros(arm.n))
    ids = np.flatnonzero(np.isin(np.arange(m.nu), [m.actuator(n).id for n in arm.muscles]))
    d.act[m.actuator_actadr[ids]] = activation
    d.ctrl[ids] = activation
    mujoco.mj_forward(m, d)
    return control.reduce(arm, d.qpos, d.qfrc_actuator)


def scipy_objective(sol, p: float = 2.0) -> float:
    """The same QP by SLSQP (scipy), from the moment arms and MuJoCo's force terms: an independent solver."""
    A = sol.moment_arm * sol._gain
    rhs = sol.required - sol.moment_arm @ sol._bias
    m = A.shape[1]
    res = minimize(lambda a: np.sum(a ** p), np.full(m, 0.05), jac=lambda a: p * a ** (p - 1), method="SLSQP",
                   bounds=[(0.0, 1.0)] * m, constraints=[{"type": "eq", "fun": lambda a: A @ a - rhs,
                                                          "jac": lambda a: A}],
                   options={"ftol": 1e-14, "maxiter": 2000})
    # status 8: no descent left at this precision; accept it where the answer is feasible
    assert res.success or res.status == 8, res.message
    assert np.abs(A @ res.x - rhs).max() < 1e-7 and res.x.min() > -1e-9 and res.x.max() < 1 + 1e-9
    return float(res.fun)


def solve_with_terms(arm: Arm, q, qvel, qacc, exponent: float = 2.0):
    """muscle_activations, with the force terms it used kept for the oracle."""
    sol = muscle_activations(arm, q, qvel, qacc, exponent=exponent)
    d = mujoco.MjData(arm.model)
    d.qpos[:] = arm.data.qpos
    control.set_motion(arm, d, q, qvel, qacc)
    mujoco.mj_fwdPosition(arm.model, d)
    mujoco.mj_fwdVelocity(arm.model, d)
    gain, bias = MuscleSet(arm, arm.model).force_terms(d)
    object.__setattr__(sol, "_gain", gain)
    object.__setattr__(sol, "_bias", bias)
    return sol


def states(arm: Arm, seed: int, moving: bool):
    """POSTURES random in-range postures (with random velocities and accelerations when moving)."""
    rng = np.random.default_rng(seed)
    for _ in range(POSTURES):
        q = arm.random_q(rng)
        v = rng.normal(0, 0.5, arm.n) if moving else np.zeros(arm.n)
        a = rng.normal(0, 2.0, arm.n) if moving else np.zeros(arm.n)
        yield q, v, a


def check_solutions(arm: Arm, rows, exponent: float = 2.0) -> int:
    """Every point of the issue: torques in the physics, bounds, the objective against scipy. Returns how
    many were feasible."""
    feasible = 0
    for q, v, a in rows:
        sol = solve_with_terms(arm, q, v, a, exponent)
        assert np.all(sol.activation >= 0) and np.all(sol.activation <= 1)
        measured = muscle_torque(arm, q, v, sol.activation)
        np.testing.assert_allclose(measured, sol.torque, atol=TORQUE_TOL)
        np.testing.assert_allclose(sol.torque + sol.reserve, sol.required, atol=TORQUE_TOL)
        if sol.feasible:
            feasible += 1
            assert np.all(sol.reserve == 0)
            np.testing.assert_allclose(measured, sol.required, atol=TORQUE_TOL)
            assert sol.objective == pytest.approx(scipy_objective(sol, exponent), abs=1e-6)
    return feasible


def required_torque(arm: Arm, q, v, a) -> np.ndarray:
    return armik.inverse_dynamics(arm, q, v, a).actuated[0]  # what the model's muscles must give


# --- the bundled muscle arm ---------------------------------------------------------------------

def test_bundled_muscle_arm_has_the_published_muscles(planar):
    assert planar.muscles == tuple(m.name for m in anthropometry.PLANAR_MUSCLES)
    assert Arm.load("planar").muscles == ()
    m = planar.model
    d = mujoco.MjData(m)
    d.qpos[:] = planar.q_home
    mujoco.mj_forward(m, d)
    dense = np.zeros((m.nu, m.nv))
    mujoco.mju_sparse2dense(dense, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
    for i, muscle in enumerate(anthropometry.PLANAR_MUSCLES):
        np.testing.assert_allclose(-dense[i], muscle.moment_arm, atol=1e-12)  # MuJoCo's moment = -moment arm
        gp, lr = m.actuator_gainprm[i], m.actuator_lengthrange[i]
        assert gp[2] == muscle.force
        L0 = (lr[1] - lr[0]) / (gp[1] - gp[0])
        assert L0 == pytest.approx(muscle.optimal_length, rel=1e-12)
        assert gp[0] + (d.actuator_length[i] - lr[0]) / L0 == pytest.approx(muscle.reference_length, abs=1e-12)


def test_bundled_arm_static_optimization_moving(planar):
    # the planar arm moves in the horizontal plane: its torques are inertial, so the postures move
    assert check_solutions(planar, states(planar, 1, moving=True)) >= 0.9 * POSTURES  # the rest: too strong


def test_bundled_arm_other_exponent_matches_scipy(planar):
    rows = list(states(planar, 2, moving=True))[:10]
    assert check_solutions(planar, rows, exponent=3.0) == 10


def test_required_torque_is_inverse_dynamics(planar):
    rng = np.random.default_rng(3)
    for q, v, a in list(states(planar, 3, moving=True))[:5]:
        sol = muscle_activations(planar, q, v, a)
        np.testing.assert_allclose(sol.required, required_torque(planar, q, v, a), atol=1e-12)
    del rng


def test_out_of_strength_needs_reserves_and_says_so(planar):
    q = planar.q_home
    big = np.array([500.0, 0.0, 0.0])  # rad/s² at the shoulder: far beyond its muscles
    sol = muscle_activations(planar, q, np.zeros(3), big)
    assert not sol.feasible and abs(sol.reserve[0]) > 1.0
    np.testing.assert_allclose(sol.torque + sol.reserve, sol.required, atol=TORQUE_TOL)
    assert np.max(sol.activation) == pytest.approx(1.0, abs=1e-6)  # the flexors give all they have first


def test_bad_input_is_an_armik_error(planar):
    with pytest.raises(ArmikError, match="no muscle actuators"):
        muscle_activations(Arm.load("planar"), np.zeros(3))
    with pytest.raises(ArmikError, match="exponent"):
        muscle_activations(planar, planar.q_home, exponent=1.0)
    with pytest.raises(ArmikError, match="qvel"):
        muscle_activations(planar, planar.q_home, qvel=[1.0, 2.0])
    with pytest.raises(ArmikError):
        muscle_activations(planar, [np.nan, 0, 0])


def test_an_exponent_or_a_motion_past_what_the_criterion_and_the_physics_hold_is_refused(planar):
    """The fuzzer's cases (the long hypothesis profile): an exponent of 1.34e154 made the Newton model's
    p(p − 1)·a^(p−2) inf · 0 (a RuntimeWarning, then NaN), and a velocity of 1e200 rad/s torques that
    overflow; both are now named errors. At the largest exponent taken the solution is the one p = 30 and
    p = 10 give (the criterion is min-max there already), within the solver's tolerance."""
    with pytest.raises(ArmikError, match="from 2 to 100"):
        muscle_activations(planar, planar.q_home, exponent=1.3407807929942597e154)
    with pytest.raises(ArmikError, match="overflow"):
        muscle_activations(planar, planar.q_home, qvel=[0.0, 0.0, 1e200])
    with pytest.raises(ArmikError, match="overflow"):
        armik.inverse_dynamics(Arm.load("planar"), np.zeros(3), qvel=[1e200, 0.0, 0.0])
    top = muscle_activations(planar, planar.q_home, exponent=muscles.MAX_EXPONENT).activation
    for p in (10.0, 30.0):
        np.testing.assert_allclose(muscle_activations(planar, planar.q_home, exponent=p).activation, top, atol=1e-3)


def test_a_posture_far_outside_the_ranges_is_refused(planar):
    """Degrees given as radians (30, 90, 0) had every activation 0 and a reserve of 1,135 N·m, without a word:
    now an error that names the joints and the likely mistake; a posture a simulation's soft limits reach
    (a few mrad past a range) is still taken, as it is."""
    for fn in (muscle_activations, armik.muscle_strength):
        with pytest.raises(ArmikError, match="degrees given"):
            fn(planar, [30.0, 90.0, 0.0])
        with pytest.raises(ArmikError, match="elbow"):
            fn(planar, [0.3, planar.upper[1] + 0.3, 0.0])
    pressed = planar.q_home.copy()
    pressed[1] = planar.upper[1] + 0.003
    assert muscle_activations(planar, pressed).feasible


# --- activation dynamics --------------------------------------------------------------------------

def test_excitation_reaches_the_planned_activation_in_one_mujoco_step(planar):
    with simulation_settings(planar.model, 0.002, True, np.zeros(0, int)) as model:
        check_excitation(planar, model)
    assert not planar.model.actuator_actearly.any()  # restored


def test_held_controls_keep_the_activations_between_control_steps(planar):
    """With substeps, the physics steps after a control step's first hold its activations (and so its plan)."""
    with simulation_settings(planar.model, 0.002, True, np.zeros(0, int)) as model:
        d = mujoco.MjData(model)
        d.qpos[:] = planar.q_home + 0.2
        d.qvel[:] = (0.5, -0.3, 0.2)
        drive = MuscleDrive(planar, model)
        mujoco.mj_step1(model, d)
        drive.apply(d, np.array([1.5, -0.8, 0.3]))
        mujoco.mj_step2(model, d)
        planned = drive.log.activation[-1]
        np.testing.assert_allclose(d.act[drive.set.act_adr], planned, atol=1e-12)
        assert np.ptp(planned) > 0.01  # not all equal: holding is not trivially true
        for _ in range(4):
            drive.hold_controls(d)
            mujoco.mj_step(model, d)
            np.testing.assert_allclose(d.act[drive.set.act_adr], planned, atol=1e-15)
        d.ctrl[:] = 0.0  # without the hold, the activations would decay
        mujoco.mj_step(model, d)
        on = planned > 1e-3
        assert on.sum() >= 2 and np.all(d.act[drive.set.act_adr][on] < planned[on] - 1e-6)


def check_excitation(planar: Arm, model) -> None:
    s = MuscleSet(planar, model)
    rng = np.random.default_rng(4)
    for _ in range(20):
        d = mujoco.MjData(model)
        d.qpos[:] = planar.q_home
        act = rng.uniform(0, 1, s.m)
        d.act[s.act_adr] = act
        lo, hi = s.reachable(act, model.opt.timestep)
        assert np.all(lo <= act + 1e-15) and np.all(act <= hi + 1e-15)
        target = lo + rng.uniform(0, 1, s.m) * (hi - lo)
        u = s.excitation(act, target, model.opt.timestep)
        for i in range(s.m):  # the same step through MuJoCo's own muscle dynamics
            prm = model.actuator_dynprm[s.ids[i], :3]
            assert act[i] + model.opt.timestep * mujoco.mju_muscleDynamics(u[i], act[i], prm) == pytest.approx(
                target[i], abs=1e-12)
        d.ctrl[s.ids] = u
        mujoco.mj_step(model, d)
        np.testing.assert_allclose(d.act[s.act_adr], target, atol=1e-12)


def test_force_terms_are_mujocos_muscle_curves(planar):
    m = planar.model
    d = mujoco.MjData(m)
    d.qpos[:] = planar.q_home + 0.2
    d.qvel[:] = [0.5, -1.0, 2.0]
    mujoco.mj_forward(m, d)
    gain, bias = MuscleSet(planar, m).force_terms(d)
    for i in range(m.nu):
        args = (d.actuator_length[i], d.actuator_velocity[i], m.actuator_lengthrange[i], m.actuator_acc0[i])
        assert -mujoco.mju_muscleGain(*args, m.actuator_gainprm[i, :9]) == pytest.approx(gain[i], rel=1e-12)
        assert -mujoco.mju_muscleBias(args[0], args[2], args[3], m.actuator_biasprm[i, :9]) == pytest.approx(
            bias[i], rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name", ["planar", pytest.param("myoelbow", marks=needs_myo),
                                  pytest.param("myoarm", marks=needs_myo)])
def test_muscle_strength_is_what_the_muscles_pulling_one_way_produce(name, request):
    """Each joint's strength each way equals MuJoCo's own joint torque with every muscle that pulls that
    way at full activation, less the passive torque (measured one muscle at a time, then all at once)."""
    arm = request.getfixturevalue(name)
    rng = np.random.default_rng(3)
    q = arm.random_q(rng)
    zero = np.zeros(arm.n)
    strength = armik.muscle_strength(arm, q)
    m = len(arm.muscles)
    passive = muscle_torque(arm, q, zero, np.zeros(m))
    alone = np.array([muscle_torque(arm, q, zero, np.eye(m)[i]) - passive for i in range(m)]).T  # (n, m)
    for j in range(arm.n):
        for side, sign in ((0, -1.0), (1, 1.0)):
            pulling = (sign * alone[j] > 0).astype(float)
            measured = sign * (muscle_torque(arm, q, zero, pulling) - passive)[j]
            assert strength[j, side] == pytest.approx(measured, rel=1e-9, abs=1e-9), (arm.joint_names[j], side)
    assert np.all(strength >= 0) and np.any(strength > 1.0)


def test_warm_started_simulation_path_equals_the_reference(planar):
    model = planar.model
    drive = MuscleDrive(planar, model)
    s = drive.set
    rng = np.random.default_rng(5)
    d = mujoco.MjData(model)
    for q, v, _ in list(states(planar, 5, moving=True))[:20]:
        control.set_motion(planar, d, q, v, np.zeros(3))
        mujoco.mj_fwdPosition(model, d)
        mujoco.mj_fwdVelocity(model, d)
        gain, bias = s.force_terms(d)
        R = s.moment_arms(d)
        tau = rng.normal(0, 1.0, 3)
        lo, hi = np.zeros(s.m), np.ones(s.m)
        warm = drive._activations(tau, R, gain, bias, lo, hi)
        cold = s.activations(tau, R, gain, bias, lo, hi)
        np.testing.assert_allclose(warm[0], cold[0], atol=1e-9)
        assert warm[2] == cold[2]


def test_coupled_motion_is_the_polynomials_derivative():
    spec = mujoco.MjSpec.from_string("""<mujoco><worldbody><body><joint name="a" axis="0 0 1"/>
      <geom size=".1" mass="1"/><body pos=".3 0 0"><joint name="b" axis="0 0 1"/><geom size=".1" mass="1"/>
      <site name="hand" pos=".3 0 0"/></body></body></worldbody>
      <equality><joint joint1="b" joint2="a" polycoef="0.1 0.5 0.3 -0.2 0.05"/></equality></mujoco>""")
    arm = Arm.load(spec)
    c = arm.couplings

    def q_dep(t: float) -> float:
        qpos = np.zeros(2)
        qpos[0] = 0.3 + 0.7 * t + 0.4 * t * t  # the driver's motion
        c.apply(qpos)
        return qpos[1]

    t, h = 0.35, 1e-4
    qpos = np.zeros(2)
    qpos[0] = 0.3 + 0.7 * t + 0.4 * t * t
    c.apply(qpos)
    qvel, qacc = np.array([0.7 + 0.8 * t, 0.0]), np.array([0.8, 0.0])
    c.motion(qpos, qvel, qacc)
    assert qvel[1] == pytest.approx((q_dep(t + h) - q_dep(t - h)) / (2 * h), rel=1e-7)
    assert qacc[1] == pytest.approx((q_dep(t + h) - 2 * q_dep(t) + q_dep(t - h)) / h ** 2, rel=1e-5)


# --- muscle-driven reaches ---------------------------------------------------------------------

def check_reach(arm: Arm, move, substeps: int = 1) -> armik.SimResult:
    """A 0.8 s simulated reach: the issue's three numbers, and 50 points along it solved again."""
    target = arm.forward(arm.q_home) + np.asarray(move)
    sim = armik.simulate_reach(arm, target[: arm.task_dims] if arm.task_dims == 2 else target, duration=0.8,
                               substeps=substeps)
    assert sim.substeps == substeps and sim.dt == pytest.approx(arm.model.opt.timestep * substeps)
    assert sim.controller == "muscles" and sim.activation.shape == (len(sim.time), len(arm.muscles))
    assert sim.final_distance < 5e-3
    assert np.linalg.norm(sim.endpoint - sim.endpoint_desired, axis=1).max() < 10e-3
    rms = np.sqrt(np.mean(sim.reserve ** 2)) / np.sqrt(np.mean(sim.torque ** 2))
    assert rms < 0.05
    assert np.all((sim.activation >= 0) & (sim.activation <= 1))
    assert np.all((sim.excitation >= 0) & (sim.excitation <= 1))
    return sim


def points_along(sim: armik.SimResult):
    rows = np.linspace(0, len(sim.time) - 1, POSTURES).astype(int)
    return [(sim.q[k], sim.qvel_desired[k], sim.qacc_desired[k]) for k in rows]


@pytest.mark.parametrize("substeps", [1, 5], ids=["control every physics step", "100 Hz control"])
def test_bundled_arm_reach(planar, substeps):
    sim = check_reach(planar, (0.15, 0.10, 0.0), substeps)
    assert check_solutions(planar, points_along(sim)) == POSTURES
    # the physics tracked the planned activations: MuJoCo's act after each step is the plan
    assert sim.reserve.max() == 0.0


def test_torque_controllers_refuse_a_muscle_arm_with_a_hint(planar):
    with pytest.raises(ArmikError, match="controller='muscles'"):
        armik.simulate_reach(planar, planar.forward(planar.q_home)[:2] + 0.05, controller="computed_torque")
    with pytest.raises(ArmikError, match="no muscle actuators"):
        armik.simulate_reach(Arm.load("planar"), (0.4, 0.3), controller="muscles")


@needs_myo
@pytest.mark.parametrize("substeps", [1, 5], ids=["control every physics step", "100 Hz control"])
def test_myoarm_reach(myoarm, substeps):
    sim = check_reach(myoarm, (0.05, 0.05, 0.05), substeps)
    check_solutions(myoarm, points_along(sim))


@needs_myo
def test_myoelbow_and_myoarm_static_optimization_with_gravity(myoelbow, myoarm):
    for arm, seed in ((myoelbow, 6), (myoarm, 7)):
        feasible = check_solutions(arm, states(arm, seed, moving=False))
        assert feasible > 0, arm.name


@needs_myo
def test_myoelbow_points_along_a_reach():
    elbow = Arm.load("myoelbow", joints=["r_elbow_flex"])
    target = elbow.forward(elbow.q_home - [0.4])
    sim = armik.simulate_reach(elbow, target, duration=0.8)
    assert sim.final_distance < 5e-3
    assert check_solutions(elbow, points_along(sim)) == POSTURES


@needs_myo
def test_bundled_muscles_are_myoarms(myoarm):
    """The planar arm's table, measured again in MyoSuite's MoBL model at its home posture."""
    m = myoarm.model
    d = mujoco.MjData(m)
    d.qpos[:] = m.key_qpos[m.key("home").id]
    mujoco.mj_forward(m, d)
    s = MuscleSet(myoarm, m)
    R = s.moment_arms(d)
    joints = {"shoulder": "elv_angle_r", "elbow": "elbow_flexion_r", "wrist": "flexion_r"}
    for muscle in anthropometry.PLANAR_MUSCLES:
        i = m.actuator(muscle.name).id
        gp, lr = m.actuator_gainprm[i], m.actuator_lengthrange[i]
        assert gp[2] == pytest.approx(muscle.force, abs=0.005)
        L0 = (lr[1] - lr[0]) / (gp[1] - gp[0])
        assert L0 == pytest.approx(muscle.optimal_length, abs=5e-6)
        assert gp[0] + (d.actuator_length[i] - lr[0]) / L0 == pytest.approx(muscle.reference_length, abs=5e-5)
        col = s.names.index(muscle.name)
        for k, joint in enumerate(joints.values()):
            if muscle.moment_arm[k]:
                r = R[myoarm.joint_names.index(joint), col]
                assert r == pytest.approx(muscle.moment_arm[k], abs=5e-6), (muscle.name, joint)


# --- published patterns (MyoElbow) ---------------------------------------------------------------

def flexors_and_extensors(sol):
    names = sol.muscles
    flex = [sol.activation[names.index(n)] for n in ("BIClong", "BICshort", "BRA")]
    ext = [sol.activation[names.index(n)] for n in ("TRIlong", "TRIlat", "TRImed")]
    return np.array(flex), np.array(ext)


@needs_myo
def test_forearm_held_horizontal_by_the_flexors():
    elbow = Arm.load("myoelbow", joints=["r_elbow_flex"])
    elbow.data.qpos[elbow.model.joint("r_shoulder_elev").qposadr] = 0.0  # upper arm hanging, held there
    sol = muscle_activations(elbow, [np.pi / 2])
    flex, ext = flexors_and_extensors(sol)
    assert sol.feasible and np.all(flex > 0.02) and np.all(ext < 0.01)
    # more load (a heavier forearm: 1.5 g) -> more flexor activation
    g = elbow.model.opt.gravity.copy()
    elbow.model.opt.gravity[:] = 1.5 * g
    try:
        heavier, _ = flexors_and_extensors(muscle_activations(elbow, [np.pi / 2]))
    finally:
        elbow.model.opt.gravity[:] = g
    assert np.all(heavier > flex)
    # gravity reversed at 60° of flexion: the extensors take over
    elbow.model.opt.gravity[:] = -g
    try:
        flex_r, ext_r = flexors_and_extensors(muscle_activations(elbow, [np.radians(60)]))
    finally:
        elbow.model.opt.gravity[:] = g
    assert ext_r.max() > 0.01 and flex_r.max() < 0.01


@needs_myo
def test_both_myoelbow_joints_balanced_co_contract(myoelbow):
    # only the biarticular BIClong and TRIlong cross its shoulder: holding the shoulder makes them
    # pull against each other's elbow torque, which the monoarticular elbow muscles then balance
    sol = muscle_activations(myoelbow, [0.5, np.pi / 2])
    flex, ext = flexors_and_extensors(sol)
    assert flex.max() > 0.05 and ext.max() > 0.05


USER_MUSCLE_ARM = """<mujoco model="two_link_muscles">
  <compiler angle="radian"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="upper" pos="0 0 1">
      <joint name="shoulder" axis="0 1 0" range="-1 2" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1.8"/>
      <body name="fore" pos="0.3 0 0">
        <joint name="elbow" axis="0 1 0" range="-2.3 0" damping="0.05"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.025" mass="1.2"/>
        <site name="hand" pos="0.3 0 0"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="t_flex"><joint joint="elbow" coef="0.03"/></fixed>
    <fixed name="t_ext"><joint joint="elbow" coef="-0.025"/></fixed>
    <fixed name="t_bi_up"><joint joint="shoulder" coef="0.03"/><joint joint="elbow" coef="0.02"/></fixed>
  </tendon>
  <actuator>
    <muscle name="sh_up" joint="shoulder" gear="-0.04" force="600"/>
    <muscle name="sh_down" joint="shoulder" gear="0.04" force="400"/>
    <muscle name="el_flex" tendon="t_flex" force="500"/>
    <muscle name="el_ext" tendon="t_ext" force="500"/>
    <muscle name="bi" tendon="t_bi_up" force="300"/>
  </actuator>
  <keyframe><key name="home" qpos="0.3 -1.2"/></keyframe>
</mujoco>
"""


def test_a_users_muscle_model(tmp_path):
    """An MJCF of the user's with MuJoCo muscles on joints and fixed tendons, under gravity: loads, shares
    torque among its muscles, and reaches."""
    path = tmp_path / "arm.xml"
    path.write_text(USER_MUSCLE_ARM)
    arm = Arm.load(str(path), site="hand")
    assert arm.muscles == ("sh_up", "sh_down", "el_flex", "el_ext", "bi")
    rows = list(states(arm, 8, moving=False))[:20]
    assert check_solutions(arm, rows) >= 10
    start = arm.forward(arm.q_home)
    sim = armik.simulate_reach(arm, start + [0.05, 0.0, 0.05], duration=0.8)
    assert sim.controller == "muscles" and sim.final_distance < 5e-3


def compiled_against_numpy(arm: Arm, move, controller: str, monkeypatch) -> None:
    """The compiled law (`armik.control_compiled`) and step (`armik.muscle_drive.FastStep`) against the
    numpy law and `MuscleDrive.apply_reference`: the same simulation to rounding."""
    from armik import simulate as S

    target = arm.forward(arm.q_home) + np.asarray(move)
    sim = S.simulate_reach(arm, target[: arm.task_dims] if arm.task_dims == 2 else target, duration=0.5,
                           hold=0.0, controller=controller)
    traj = S.joint_trajectory(arm, sim.path, arm.q_home)
    fast = S.track(arm, traj, controller)
    monkeypatch.setattr(control, "COMPILED_LAW", False)
    monkeypatch.setattr(MuscleDrive, "apply", MuscleDrive.apply_reference)
    slow = S.track(arm, traj, controller)
    np.testing.assert_allclose(fast.q, slow.q, atol=1e-12)
    np.testing.assert_allclose(fast.torque, slow.torque, atol=1e-10)
    if fast.muscles is not None:
        np.testing.assert_allclose(fast.muscles.activation, slow.muscles.activation, atol=1e-12)
        np.testing.assert_allclose(fast.muscles.excitation, slow.muscles.excitation, atol=1e-12)


def test_compiled_step_equals_the_reference(planar, monkeypatch):
    from armik.muscle_drive import eligible

    assert eligible(planar.model, MuscleSet(planar, planar.model))
    compiled_against_numpy(planar, (0.15, 0.10, 0.0), "muscles", monkeypatch)


def test_compiled_law_equals_numpy_on_torque_arms(monkeypatch):
    for name in ("planar", "human"):
        compiled_against_numpy(Arm.load(name), (0.05, 0.05, 0.05), "computed_torque", monkeypatch)


@needs_myo
def test_compiled_step_equals_the_reference_on_myoarm(myoarm, monkeypatch):
    compiled_against_numpy(myoarm, (0.05, 0.05, 0.05), "muscles", monkeypatch)


def test_a_muscle_reach_tabulates_its_muscles(planar):
    sim = armik.simulate_reach(planar, planar.forward(planar.q_home)[:2] + [0.1, 0.05], duration=0.3, hold=0.0)
    cols = sim.to_columns()
    for i, name in enumerate(sim.muscles):
        np.testing.assert_array_equal(cols[f"{name}_activation"], sim.activation[:, i])
        np.testing.assert_array_equal(cols[f"{name}_force_N"], sim.muscle_force[:, i])
    np.testing.assert_array_equal(cols["elbow_reserve_Nm"], sim.reserve[:, 1])
    assert "DELT1_activation" not in armik.simulate_reach(armik.Arm.load("planar"), (0.4, 0.3),
                                                          duration=0.3, hold=0.0).to_columns()


@needs_myo
def test_a_muscle_reach_with_reserves_counts_them_in_its_torques():
    """MyoElbow's shoulder needs reserves (only BIClong and TRIlong cross it): the reported rigid-body torque
    is still `inverse_dynamics` of the motion (the reserves in qfrc_applied counted), and applied_torque =
    torque + armature + damping − constraint holds to rounding."""
    arm = armik.Arm.load("myoelbow")
    x0 = arm.forward(arm.q_home)
    u = np.linalg.svd(arm.jacobian(arm.q_home)[:3])[0][:, 0]
    s = armik.simulate_reach(arm, x0 + 0.05 * u, duration=0.4)
    assert np.abs(s.reserve).max() > 1.0  # the case: reserves at work
    idy = armik.inverse_dynamics(arm, s.q[:-1], s.qvel[:-1], s.qacc[:-1])
    np.testing.assert_allclose(s.torque[:-1], idy.total, atol=1e-9)
    parts = s.torque + s.armature_torque + s.damping_torque - s.constraint_torque
    np.testing.assert_allclose(s.applied_torque, parts, atol=1e-9)


def test_a_joint_no_muscle_crosses_is_driven_by_its_reserve():
    """The bundled arm without its wrist muscles (as MyoSuite's leg with a prosthetic knee: joints that no
    muscle crosses): the warm-started QP is infeasible at every step, daqp refuses it as it sets it up
    (the reach raised "Model has not been set up" from daqp), and the step falls back to reserves, which
    carry the wrist alone; the muscles still carry the shoulder and elbow, and the hand gets there."""
    from armik import models

    spec = models.build_planar(muscles=True)
    for a in [a for a in spec.actuators if a.name in ("FCR", "ECRB")]:
        spec.delete(a)
    arm = armik.Arm.load(spec.compile(), site="hand")
    assert arm.muscles == ("DELT1", "DELT3", "BRA", "TRIlat", "BICshort", "TRIlong")
    s = armik.simulate_reach(arm, arm.forward(arm.q_home)[:2] + np.array([0.05, 0.05]), duration=0.5)
    assert s.status is armik.Status.CONVERGED and s.final_distance < 5e-3
    wrist = arm.joint_names.index("wrist")
    assert np.abs(s.reserve[:, wrist]).max() > 1e-3
    assert np.abs(np.delete(s.reserve, wrist, axis=1)).max() < 1e-3 * np.abs(s.reserve[:, wrist]).max()
