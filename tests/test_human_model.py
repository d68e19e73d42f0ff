"""The 7-DoF human arm (issue 3): anthropometry, ranges, scaling, mirroring, Jacobians.

Expected values are written out here from de Leva (1996) Tables 1 and 4 and the AAOS ranges
(the numbers of arm_data.md §1b, §2, §3b), not read from `armik.anthropometry`, so a wrong
coefficient in the package makes these tests fail.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from armik import Arm, ArmikError, models

JOINTS = ("shoulder_elv_plane", "shoulder_elevation", "shoulder_rotation", "elbow_flexion",
          "forearm_pronation", "wrist_flexion", "wrist_deviation")
# The rotation's box spans what the twist bound (plane + rotation within AAOS's -90...70) needs at some plane.
RANGES_DEG = {"shoulder_elv_plane": (-90, 130), "shoulder_elevation": (0, 180), "shoulder_rotation": (-220, 160),
              "elbow_flexion": (0, 150), "forearm_pronation": (-80, 80), "wrist_flexion": (-70, 80),
              "wrist_deviation": (-20, 30)}
# de Leva (1996): Table 1 mean lengths (mm) / mean stature (mm); Table 4 mass / body mass, COM / L
# from the proximal joint, Rg / L (sagittal, transverse, longitudinal).
DELEVA = {
    "male": {"upper_arm": (281.7 / 1741, 0.0271, 0.5772, (0.285, 0.269, 0.158)),
             "forearm": (268.9 / 1741, 0.0162, 0.4574, (0.276, 0.265, 0.121)),
             # the fingertip row (WJC-DAC3); its length from the knuckle row's (86.2 mm, COM 0.7900),
             # whose COM lies at the same place: L = 0.7900 · 86.2 / 0.3624 = 187.9 mm
             "hand": (0.7900 * 86.2 / 0.3624 / 1741, 0.0061, 0.3624, (0.288, 0.235, 0.184))},
    "female": {"upper_arm": (275.1 / 1735, 0.0255, 0.5754, (0.278, 0.260, 0.148)),
               "forearm": (264.3 / 1735, 0.0138, 0.4559, (0.261, 0.257, 0.094)),
               "hand": (0.7474 * 78.0 / 0.3427 / 1735, 0.0056, 0.3427, (0.244, 0.208, 0.154))},
}
SEGMENTS = ("upper_arm", "forearm", "hand")
SUBJECTS = [(sex, h, m) for sex in ("male", "female") for h, m in ((1.55, 52.0), (1.75, 75.0), (1.95, 98.0))]


def anchors(arm: Arm, q=None) -> np.ndarray:
    """World anchors of the 7 joints, then the endpoint site (8, 3), at q (default 0)."""
    arm.set_q(np.zeros(arm.n) if q is None else q)
    return np.vstack([arm.data.xanchor[arm.joint_ids], arm.data.site_xpos[arm.site_id]])


def rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vector (axis × angle, rad) of a rotation matrix."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R.reshape(-1))
    vel = np.zeros(3)
    mujoco.mju_quat2Vel(vel, quat, 1.0)
    return vel


def body_id(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)


@pytest.fixture(scope="module")
def arm() -> Arm:
    return Arm.load("human")


# --- the bundled model -------------------------------------------------------------------
def test_bundled_model_joints_ranges_and_task(arm):
    assert arm.joint_names == JOINTS
    lo, hi = np.array([RANGES_DEG[j] for j in JOINTS], float).T
    np.testing.assert_allclose(arm.lower, np.radians(lo), atol=1e-12)
    np.testing.assert_allclose(arm.upper, np.radians(hi), atol=1e-12)
    assert arm.task_dims == 3
    assert arm.model.nu == 7
    names = [mujoco.mj_id2name(arm.model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(7)]
    assert tuple(names) == JOINTS
    # contacts: forearm and hand against the torso, nothing else (MuJoCo's rule: contype & conaffinity)
    m = arm.model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(m.ngeom)]
    limb = {"forearm", "forearm_muscle", "palm", "finger2", "finger3", "finger4", "finger5", "thumb"}
    torso = {"chest", "abdomen", "shoulders", "neck", "head", "nose"}
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            pair = bool(m.geom_contype[i] & m.geom_conaffinity[j]) or bool(m.geom_contype[j] & m.geom_conaffinity[i])
            assert pair == ((a in limb and b in torso) or (a in torso and b in limb)), (a, b)
    assert np.all(m.geom_group == 1)  # all still pictures (visual group 1)
    assert arm.model.opt.gravity[2] == pytest.approx(-9.81)


def test_joint_centres_are_shared(arm):
    """The three shoulder hinges meet at one point (the glenohumeral centre), and so on distally."""
    for q in [None, *arm.random_q(np.random.default_rng(1), 5)]:
        p = anchors(arm, q)
        np.testing.assert_allclose(p[1], p[0], atol=1e-12)
        np.testing.assert_allclose(p[2], p[0], atol=1e-12)
        np.testing.assert_allclose(p[4], p[3], atol=1e-12)
        np.testing.assert_allclose(p[6], p[5], atol=1e-12)


def test_home_is_comfortable_and_not_singular(arm):
    q = arm.q_home
    assert np.all(q >= arm.lower) and np.all(q <= arm.upper)
    assert np.degrees(q[1]) >= 30  # well away from the Y-X-Y gimbal lock at elevation 0
    hand = arm.forward(q)
    assert hand[0] - arm.base[0] > 0.2  # in front of the body
    assert abs(hand[1]) < 0.15  # near the midline
    assert arm.base[2] - 0.4 < hand[2] < arm.base[2]  # between shoulder and waist
    Jp, Jr = arm.jacobian_full()
    assert np.linalg.svd(Jp, compute_uv=False)[-1] > 0.05  # m/rad
    assert np.linalg.svd(Jr[:, :3], compute_uv=False)[-1] > 0.5  # the shoulder axes span 3D


# --- anthropometry and scaling -------------------------------------------------------------
@pytest.mark.parametrize("sex,height,mass", SUBJECTS)
def test_segment_lengths_masses_and_inertias(sex, height, mass):
    arm = Arm.load("human", height=height, mass=mass, sex=sex)
    m = arm.model
    rng = np.random.default_rng(2)
    for q in [None, *arm.random_q(rng, 3)]:  # joint-centre distances do not depend on q
        p = anchors(arm, q)
        lengths = np.linalg.norm([p[3] - p[0], p[5] - p[3], p[7] - p[5]], axis=1)
        expected = [DELEVA[sex][s][0] * height for s in SEGMENTS]
        np.testing.assert_allclose(lengths, expected, atol=1e-3)
    arm_mass = sum(m.body_mass[body_id(m, s)] for s in SEGMENTS)
    assert arm_mass == pytest.approx(sum(DELEVA[sex][s][1] for s in SEGMENTS) * mass, rel=0.01)
    for s in SEGMENTS:
        frac_L, frac_m, com, rg = DELEVA[sex][s]
        L, ms = frac_L * height, frac_m * mass
        b = body_id(m, s)
        assert m.body_mass[b] == pytest.approx(ms, rel=1e-9)
        # COM on the segment axis, com·L from the proximal joint toward the distal one.
        np.testing.assert_allclose(m.body_ipos[b], [0, 0, -com * L], atol=1e-9)
        expected_I = ms * (np.array(rg) * L) ** 2
        np.testing.assert_allclose(np.sort(m.body_inertia[b]), np.sort(expected_I), rtol=1e-6)
        assert m.body_inertia[b][2] == pytest.approx(expected_I[2], rel=1e-6)  # longitudinal: along z


def test_max_reach_scales_linearly_with_height():
    for sex in ("male", "female"):
        reach_per_m = sum(DELEVA[sex][s][0] for s in SEGMENTS)
        for h in (1.5, 1.75, 2.0):
            arm = Arm.load("human", height=h, sex=sex)
            assert arm.max_reach == pytest.approx(reach_per_m * h, abs=1e-9)
    assert Arm.load("human", height=2.0).max_reach / Arm.load("human", height=1.5).max_reach == pytest.approx(2.0 / 1.5)


def test_mass_does_not_change_geometry():
    light, heavy = Arm.load("human", mass=50.0), Arm.load("human", mass=100.0)
    q = light.random_q(np.random.default_rng(3))
    np.testing.assert_allclose(light.forward(q), heavy.forward(q), atol=1e-12)
    np.testing.assert_allclose(heavy.model.body_mass, 2 * light.model.body_mass, rtol=1e-12)


# --- the left arm --------------------------------------------------------------------------
@pytest.mark.parametrize("sex", ["male", "female"])
def test_left_arm_is_the_mirror_image(sex):
    right = Arm.load("human", sex=sex, side="right")
    left = Arm.load("human", sex=sex, side="left")
    assert left.joint_names == right.joint_names
    assert (right.name, left.name) == ("human", "human_left")  # results and their tables tell them apart
    np.testing.assert_array_equal(left.lower, right.lower)
    np.testing.assert_array_equal(left.upper, right.upper)
    M = np.diag([1.0, -1.0, 1.0])
    assert right.base[1] < 0 < left.base[1]
    for q in right.random_q(np.random.default_rng(4), 50):
        np.testing.assert_allclose(left.forward(q), M @ right.forward(q), atol=1e-12)
        # orientations too: R_left = M R_right M (a reflection of the whole frame)
        np.testing.assert_allclose(left.site_rotation(q), M @ right.site_rotation(q) @ M, atol=1e-12)


# --- the bundled file equals the builder ------------------------------------------------------
def test_xml_equals_build_human_defaults(arm):
    built = Arm(models.build_human().compile())
    a, b = arm.model, built.model
    assert arm.joint_names == built.joint_names
    for field in ("body_pos", "body_quat", "body_mass", "body_ipos", "body_iquat", "body_inertia", "jnt_axis",
                  "jnt_pos", "jnt_range", "jnt_limited", "dof_damping", "dof_armature", "geom_type", "geom_size",
                  "geom_contype", "geom_conaffinity", "geom_pos", "geom_quat", "site_pos", "actuator_trnid",
                  "actuator_gainprm", "actuator_biasprm",
                  "actuator_ctrlrange", "actuator_forcerange", "actuator_ctrllimited", "actuator_forcelimited",
                  "key_qpos", "numeric_adr", "numeric_size", "numeric_data", "text_size"):
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), atol=1e-6, err_msg=field)
    assert a.opt.timestep == b.opt.timestep
    for q in arm.random_q(np.random.default_rng(5), 100):
        np.testing.assert_allclose(arm.forward(q), built.forward(q), atol=1e-6)
        np.testing.assert_allclose(arm.site_rotation(q), built.site_rotation(q), atol=1e-9)


# --- sign conventions: positive angle = the named motion (right arm) ---------------------------
def deg(**angles) -> np.ndarray:
    return np.radians([angles.get(j, 0.0) for j in JOINTS])


def test_positive_angles_are_the_named_motions(arm):
    hanging = arm.forward(deg())
    assert hanging[2] < arm.base[2] - 0.6  # q = 0: arm straight down
    forward = arm.forward(deg(shoulder_elv_plane=90, shoulder_elevation=90)) - arm.base
    np.testing.assert_allclose(forward / np.linalg.norm(forward), [1, 0, 0], atol=1e-9)  # flexion plane
    sideways = arm.forward(deg(shoulder_elv_plane=0, shoulder_elevation=90)) - arm.base
    np.testing.assert_allclose(sideways / np.linalg.norm(sideways), [0, -1, 0], atol=1e-9)  # abduction, right
    backward = arm.forward(deg(shoulder_elv_plane=-90, shoulder_elevation=40)) - arm.base
    assert backward[0] < -0.3  # extension
    assert arm.forward(deg(elbow_flexion=90))[0] > 0.3  # elbow flexion brings the hand forward
    # internal rotation with the elbow bent swings the forearm across the body (toward +y)
    assert arm.forward(deg(elbow_flexion=90, shoulder_rotation=60))[1] > arm.base[1] + 0.25
    # neutral forearm: palm (hand body +y) faces the body; pronation turns it backward (-x)
    R0, Rp = arm.site_rotation(deg()), arm.site_rotation(deg(forearm_pronation=60))
    np.testing.assert_allclose(R0[:, 1], [0, 1, 0], atol=1e-12)
    assert Rp[0, 1] < -0.8
    # wrist flexion moves the hand toward the palm (+y); ulnar deviation toward the little finger (-x)
    assert arm.forward(deg(wrist_flexion=60))[1] - hanging[1] > 0.05
    assert arm.forward(deg(wrist_deviation=30))[0] - hanging[0] < -0.03


# --- Jacobians -------------------------------------------------------------------------------
@pytest.mark.parametrize("side,sex,height", [("right", "male", 1.75), ("left", "female", 1.62)])
def test_jacobians_match_central_differences(side, sex, height):
    arm = Arm.load("human", side=side, sex=sex, height=height)
    h = 1e-6
    for q in arm.random_q(np.random.default_rng(6), 20):
        arm.set_q(q)
        Jp, Jr = (J.copy() for J in arm.jacobian_full())
        Jp_fd, Jr_fd = np.zeros((3, 7)), np.zeros((3, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            Jp_fd[:, i] = (arm.forward(q + dq) - arm.forward(q - dq)) / (2 * h)
            # world-frame angular velocity: R(q+h) R(q-h)^T = exp([2h ω]x)
            Jr_fd[:, i] = rotvec(arm.site_rotation(q + dq) @ arm.site_rotation(q - dq).T) / (2 * h)
        np.testing.assert_allclose(Jp, Jp_fd, atol=1e-8)
        np.testing.assert_allclose(Jr, Jr_fd, atol=1e-7)
        np.testing.assert_allclose(arm.jacobian(q), Jp, atol=1e-15)


# --- physics: the motors can hold the arm ---------------------------------------------------
@pytest.mark.parametrize("sex,height,mass", [("male", 1.75, 75.0), ("female", 1.55, 52.0), ("male", 1.95, 98.0)])
def test_torque_limits_hold_the_arm_against_gravity(sex, height, mass):
    """The subject's strength (asymmetric limits) holds the arm still in any posture, with a margin."""
    arm = Arm.load("human", sex=sex, height=height, mass=mass)
    m, d = arm.model, mujoco.MjData(arm.model)
    lo, hi = m.actuator_forcerange.T
    assert np.all(m.actuator_ctrlrange == m.actuator_forcerange) and np.all(lo < 0) and np.all(hi > 0)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)  # gravity only, no contact with the body
    worst = np.zeros(7)
    for q in arm.random_q(np.random.default_rng(7), 2000):
        d.qpos[:] = q
        d.qvel[:] = 0
        d.qacc[:] = 0
        mujoco.mj_inverse(m, d)  # the joint torques that hold q still: gravity only
        tau = d.qfrc_inverse
        worst = np.maximum(worst, np.where(tau >= 0, tau / hi, tau / lo))  # share of the strength that way
    assert np.all(worst < 0.25), worst  # at least 4x margin everywhere
    assert worst[1] > 0.02  # and gravity is really there (elevation carries the whole arm)


def test_simulation_is_calm():
    arm = Arm.load("human")
    m, d = arm.model, mujoco.MjData(arm.model)
    d.qpos[:] = arm.q_home
    for _ in range(2500):  # 5 s, no control: the arm falls and comes to rest
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos)) and np.abs(d.qvel).max() < 1e-3
    d.qpos[:], d.qvel[:] = arm.q_home, 0
    for _ in range(500):  # gravity compensation holds home
        mujoco.mj_forward(m, d)
        d.ctrl[:] = d.qfrc_bias
        mujoco.mj_step(m, d)
    np.testing.assert_allclose(d.qpos, arm.q_home, atol=1e-6)


# --- input checking ----------------------------------------------------------------------------
@pytest.mark.parametrize("options", [dict(height=0), dict(height=-1.7), dict(height=float("nan")),
                                     dict(mass=float("inf")), dict(mass=-5), dict(height="1.75"),
                                     dict(sex="other"), dict(side="both"), dict(side="Right")])
def test_bad_options_raise(options):
    with pytest.raises(ValueError):
        models.build_human(**options)
    with pytest.raises(ArmikError):
        Arm.load("human", **options)


@pytest.mark.parametrize("name", ["human", "planar"])
def test_a_height_or_mass_no_person_has_is_refused(name):
    """A height in centimetres (175) would build a 130 m arm without a word: both subject arms refuse
    heights and masses outside people's, and say what 175 would be in metres; the ends of the range build."""
    with pytest.raises(ArmikError, match="1.75 for 175 cm"):
        Arm.load(name, height=175)
    for options in (dict(height=0.3), dict(height=3.0), dict(mass=1.0), dict(mass=700.0)):
        with pytest.raises(ArmikError, match="a person's"):
            Arm.load(name, **options)
    short, tall = Arm.load(name, height=0.5), Arm.load(name, height=2.8, mass=650.0)
    assert tall.max_reach / short.max_reach == pytest.approx(2.8 / 0.5)


def test_a_left_arm_s_results_say_so_and_record_without_arm(tmp_path):
    """A left arm's results carry its name (they said "human", as the right arm's, and a sweep over both
    sides could not tell them apart), which is also a bundled name: `record` finds its geometry by itself."""
    import armik

    left = Arm.load("human_left")
    r = armik.solve(left, left.forward(left.random_q(np.random.default_rng(1))))
    assert r.arm == "human_left" and set(r.to_frame()["arm"]) == {"human_left"}
    assert Arm.load("human", side="left").forward(r.q) == pytest.approx(left.forward(r.q), abs=1e-12)
    assert armik.record([r], tmp_path / "left.rrd").stat().st_size > 0  # it asked for arm= (a 'human' not the default)
