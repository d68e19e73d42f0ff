"""Joint couplings (MuJoCo joint equalities) and loading models as users hold them.

The model: a 4-joint arm with three coupled joints: d1 follows j2 by a quadratic (nonzero refs), d2
follows d1 by a cubic (a chain), `lock` is locked at a constant. Every property is checked against
MuJoCo itself (the equality residual in efc_pos, physics) or finite differences, not against numbers.
"""

import mujoco
import numpy as np
import pytest

import armik
from armik import Arm
from armik.arm import RANGE_SLACK_RAD
from armik.cli import main
from armik.errors import ArmikError

MODEL = """
<mujoco model="coupled">
  <compiler angle="radian"/>
  <option gravity="0 0 0"/>
  <worldbody>
    <body name="upper" pos="0 0 1">
      <joint name="j1" axis="0 0 1" range="-2 2"/>
      <joint name="j2" axis="0 1 0" range="-1.5 1.5" ref="0.1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
      <body name="link" pos="0.3 0 0">
        <joint name="d1" axis="1 0 0" range="-1 1.2" ref="-0.2"/>
        <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.03"/>
        <body name="fore" pos="0.1 0 0">
          <joint name="j3" axis="0 1 0" range="0 2.5"/>
          <joint name="d2" axis="0 0 1" range="-3 3"/>
          <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.025"/>
          <body name="hand" pos="0.25 0 0">
            <joint name="lock" axis="1 0 0" range="-1 1"/>
            <joint name="j4" axis="0 0 1" range="-1 1"/>
            <geom type="box" size="0.04 0.02 0.01" pos="0.04 0 0"/>
            <site name="hand" pos="0.08 0.01 0.02"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint name="quad" joint1="d1" joint2="j2" polycoef="0.05 0.5 0.4 0 0"/>
    <joint name="chain" joint1="d2" joint2="d1" polycoef="0 -0.7 0 0.1 0"/>
    <joint name="locked" joint1="lock" polycoef="0.3 0 0 0 0"/>
    EXTRA
  </equality>
  <keyframe><key name="home" qpos="0.2 0.4 0 1.2 0 0 0.1"/></keyframe>
</mujoco>
"""


def model_text(extra: str = "") -> str:
    return MODEL.replace("EXTRA", extra)


@pytest.fixture(scope="module")
def arm(tmp_path_factory) -> Arm:
    path = tmp_path_factory.mktemp("coupled") / "coupled.xml"
    path.write_text(model_text())
    return Arm.load(path)


def qpos_of(arm: Arm, name: str) -> float:
    return float(arm.data.qpos[arm.model.joint(name).qposadr[0]])


def equality_residual(arm: Arm) -> float:
    """MuJoCo's own residual of the equality constraints at arm.data's posture (rad)."""
    mujoco.mj_forward(arm.model, arm.data)
    rows = arm.data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    return float(np.max(np.abs(arm.data.efc_pos[rows]))) if np.any(rows) else 0.0


def test_default_joints_leave_out_dependent_and_locked_joints(arm):
    assert arm.joint_names == ("j1", "j2", "j3", "j4")
    assert len(arm.couplings) == 3


def test_postures_meet_the_models_equalities(arm):
    """After set_q the dependents sit on their polynomials: MuJoCo's equality residual is ~0."""
    for q in arm.random_q(np.random.default_rng(0), 20):
        arm.set_q(q)
        assert equality_residual(arm) < 1e-12
        assert abs(qpos_of(arm, "lock") - 0.3) < 1e-15  # ref 0 + c0


def test_home_key_gets_its_dependents(arm):
    arm.set_q(arm.q_home)
    assert equality_residual(arm) < 1e-12


def test_coupled_jacobian_equals_central_differences(arm):
    """The chain rule (quadratic, then a cubic on top) against differences of the coupled FK."""
    h = 1e-5
    for q in arm.random_q(np.random.default_rng(1), 20):
        J = arm.jacobian(q)
        fd = np.column_stack([(arm.forward(q + h * e) - arm.forward(q - h * e)) / (2 * h) for e in np.eye(arm.n)])
        np.testing.assert_allclose(J, fd, atol=1e-7, rtol=0)


def test_rotation_jacobian_follows_the_couplings(arm):
    """The rotation rows too: d(site rotation) along dq = Jr dq (to first order)."""
    rng = np.random.default_rng(2)
    for q in arm.random_q(rng, 10):
        dq = 1e-6 * rng.normal(size=arm.n)
        arm.set_q(q)
        Jr = arm.jacobian_full()[1]
        R0, R1 = arm.site_rotation(q), arm.site_rotation(q + dq)
        w = np.empty(3)
        quat0, quat1, neg, diff = np.empty(4), np.empty(4), np.empty(4), np.empty(4)
        mujoco.mju_mat2Quat(quat0, R0.reshape(-1))
        mujoco.mju_mat2Quat(quat1, R1.reshape(-1))
        mujoco.mju_negQuat(neg, quat0)
        mujoco.mju_mulQuat(diff, quat1, neg)
        mujoco.mju_quat2Vel(w, diff, 1.0)
        np.testing.assert_allclose(w, Jr @ dq, atol=1e-11)


def test_a_dependents_range_narrows_its_driver(arm):
    """d1's range (-1..1.2) cuts j2's upper limit below its own 1.5; the narrowed range keeps d1 within
    (to the fit's slack)."""
    m, slack = arm.model, RANGE_SLACK_RAD
    lo, hi = m.jnt_range[m.joint("d1").id]
    i = arm.joint_names.index("j2")
    assert arm.upper[i] < 1.5
    for q in arm.random_q(np.random.default_rng(3), 200):
        arm.set_q(q)
        assert lo - slack - 1e-9 <= qpos_of(arm, "d1") <= hi + slack + 1e-9
    q = arm.q_home.copy()
    q[i] = arm.upper[i]
    arm.set_q(q)
    assert abs(qpos_of(arm, "d1") - (hi + slack)) < 1e-9  # the narrowed limit is where d1 meets its own


@pytest.mark.parametrize("short, narrowed", [(0.5 * RANGE_SLACK_RAD, False), (2 * RANGE_SLACK_RAD, True)])
def test_a_polynomial_a_fraction_of_a_milliradian_past_a_range_keeps_its_driver_whole(tmp_path, short, narrowed):
    """A fitted polynomial overshoots the range it was fitted to by its fit error (MyoSuite's OSL knee:
    0.04-0.24 mrad, and the knee was cut from 0-120° to 1.1-42°): within the slack the driver keeps its
    range; beyond it the driver is narrowed. At j2 = 1.5 the quadratic puts d1 at 1.334 rad."""
    d1_top = -0.2 + 0.05 + 0.5 * 1.4 + 0.4 * 1.4 ** 2
    path = tmp_path / "fit.xml"
    path.write_text(model_text().replace('range="-1 1.2" ref="-0.2"', f'range="-1 {d1_top - short!r}" ref="-0.2"'))
    a = Arm.load(path)
    upper = a.upper[a.joint_names.index("j2")]
    assert (upper < 1.5 - 1e-6) == narrowed, upper


@pytest.mark.parametrize("method", ["dls", "sdls", "pinv", "lm"])
def test_reference_and_compiled_loops_agree_on_the_coupled_arm(arm, method):
    """Same status everywhere, same iterations on nearly all, q equal where the iterations are."""
    rng = np.random.default_rng(4)
    Q = arm.random_q(rng, 16)
    same_its, dq = 0, 0.0
    for q in Q:
        t = arm.forward(q)
        a, b = armik.solve(arm, t, method=method), armik.solve(arm, t, method=method, fast=False)
        assert a.status == b.status
        if a.iterations == b.iterations:
            same_its += 1
            dq = max(dq, float(np.max(np.abs(a.q - b.q))))
    assert same_its >= 0.9 * len(Q) and dq < 1e-8, (same_its, dq)


def test_converged_answers_hold_in_the_models_own_kinematics(arm):
    """Apply the polynomials to the returned posture on fresh data, run mj_kinematics: at the target
    (mink's converged answers too: it gets the same couplings)."""
    converged = {"dls": 0, "mink": 0}
    for q in arm.random_q(np.random.default_rng(5), 20):
        t = arm.forward(q)
        for method in converged:
            r = armik.solve(arm, t, method=method)
            if not r.converged:
                continue
            converged[method] += 1
            d = mujoco.MjData(arm.model)
            d.qpos[:] = arm.data.qpos
            arm.write_q(d.qpos, r.q)
            mujoco.mj_kinematics(arm.model, d)
            assert np.linalg.norm(d.site_xpos[arm.site_id] - t) <= r.tol
    assert converged["dls"] == 20 and converged["mink"] >= 10, converged


def test_pose_solves_agree_on_the_coupled_arm(arm):
    Q = arm.random_q(np.random.default_rng(6), 6)
    for q in Q:
        t, R = arm.forward(q), arm.site_rotation(q)
        a, b = armik.solve(arm, t, orientation=R), armik.solve(arm, t, orientation=R, fast=False)
        assert a.status == b.status
        if a.iterations == b.iterations:
            assert np.max(np.abs(a.q - b.q)) < 1e-8


def test_velocity_ik_uses_the_coupled_jacobian(arm):
    """J q̇ = v with the coupled J (pinv), in both loops; and moving along q̇ moves the site by v dt."""
    q = arm.random_q(np.random.default_rng(7))
    v = np.array([0.05, -0.02, 0.03])
    a = armik.velocity_ik(arm, q, v, method="pinv")
    b = armik.velocity_ik(arm, q, v, method="pinv", fast=False)
    np.testing.assert_allclose(a, b, atol=1e-10)
    dt = 1e-6
    moved = (arm.forward(q + a * dt) - arm.forward(q - a * dt)) / (2 * dt)
    np.testing.assert_allclose(moved, v, atol=1e-7)


def test_naming_a_dependent_joint_names_its_driver(arm):
    with pytest.raises(ArmikError, match=r"'d1' follows joint 'j2'.*'quad'"):
        Arm(arm.model, joints=["j1", "d1"])
    with pytest.raises(ArmikError, match=r"'d2' follows joint 'd1' \(itself driven by 'j2'\).*name 'j2'"):
        Arm(arm.model, joints=["d2"])
    with pytest.raises(ArmikError, match=r"'lock' is locked at a constant by joint equality 'locked'"):
        Arm(arm.model, joints=["j1", "lock"])


def test_a_cycle_of_couplings_is_an_error():
    text = model_text('<joint name="back" joint1="j2" joint2="d2" polycoef="0 1 0 0 0"/>')
    with pytest.raises(ArmikError, match=r"cycle: .*j2.*d1.*d2|cycle"):
        Arm(mujoco.MjModel.from_xml_string(text))


def test_two_drivers_for_one_joint_is_an_error():
    text = model_text('<joint name="again" joint1="d1" joint2="j1" polycoef="0 1 0 0 0"/>')
    with pytest.raises(ArmikError, match="'d1' is driven by two joint equalities"):
        Arm(mujoco.MjModel.from_xml_string(text))


@pytest.mark.parametrize("extra, kind", [
    ('<weld name="w" body1="hand"/>', "weld"),
    ('<connect name="c" body1="fore" anchor="0 0 0"/>', "connect"),
])
def test_other_equalities_on_the_chain_are_errors(extra, kind):
    with pytest.raises(ArmikError, match=f"{kind} equality '{extra.split(chr(34))[1]}' constrains"):
        Arm(mujoco.MjModel.from_xml_string(model_text(extra)))


def test_a_tendon_equality_over_an_ik_joint_is_an_error():
    text = model_text('<tendon name="teq" tendon1="t1" polycoef="0 0 0 0 0"/>').replace(
        "<equality>", '<tendon><fixed name="t1"><joint joint="j3" coef="1"/><joint joint="j4" coef="-1"/></fixed>'
        "</tendon>\n  <equality>")
    with pytest.raises(ArmikError, match="tendon equality 'teq' constrains"):
        Arm(mujoco.MjModel.from_xml_string(text))


def test_inactive_or_unrelated_equalities_are_ignored():
    text = model_text('<weld name="off" body1="hand" active="false"/>')
    assert Arm(mujoco.MjModel.from_xml_string(text)).n == 4
    other = model_text("").replace(
        "</worldbody>", '<body name="box" pos="2 0 0"><freejoint/><geom size="0.1"/></body></worldbody>').replace(
        "</equality>", '<weld name="elsewhere" body1="box"/></equality>').replace(
        'qpos="0.2 0.4 0 1.2 0 0 0.1"', 'qpos="0.2 0.4 0 1.2 0 0 0.1 2 0 0 1 0 0 0"')
    assert Arm(mujoco.MjModel.from_xml_string(other)).n == 4


GRIPPER = """<body name="finger_a" pos="0.06 0.02 0"><joint name="fa" axis="0 0 1" range="-0.5 0.5"/>
  <geom type="capsule" fromto="0 0 0 0.04 0 0" size="0.005"/></body>
<body name="finger_b" pos="0.06 -0.02 0"><joint name="fb" axis="0 0 1" range="-0.5 0.5"/>
  <geom type="capsule" fromto="0 0 0 0.04 0 0" size="0.005"/></body>"""


def gripper_model(extra: str) -> mujoco.MjModel:
    """The coupled arm with two fingers on the hand, free to turn (not IK joints), and `extra` equalities."""
    text = model_text(extra).replace('<site name="hand"', GRIPPER + '<site name="hand"').replace(
        'qpos="0.2 0.4 0 1.2 0 0 0.1"', 'qpos="0.2 0.4 0 1.2 0 0 0.1 0 0"')
    return mujoco.MjModel.from_xml_string(text)


def test_a_linkage_inside_the_gripper_is_allowed():
    """A connect between two fingers below the arm's last joint: the IK moves both as one piece, so its
    residual (MuJoCo's own, efc_pos) is the same at every posture the IK takes; one from a finger to the
    forearm, or to the world, changes with the IK's joints and is refused."""
    link = '<connect name="linkage" body1="finger_a" body2="finger_b" anchor="0.04 0 0"/>'
    arm = Arm(gripper_model(link), joints=["j1", "j2", "j3", "j4"], site="hand")
    assert arm.joint_names == ("j1", "j2", "j3", "j4")
    residuals = []
    for q in arm.random_q(np.random.default_rng(9), 5):
        r = armik.solve(arm, arm.forward(q))
        assert r.converged
        arm.set_q(r.q)
        mujoco.mj_forward(arm.model, arm.data)
        residuals.append(arm.data.efc_pos[arm.data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY].copy())
    assert np.ptp(np.array([np.linalg.norm(r) for r in residuals])) < 1e-12
    for extra in ('<connect name="across" body1="finger_a" body2="fore" anchor="0 0 0"/>',
                  '<weld name="to_world" body1="finger_b"/>'):
        with pytest.raises(ArmikError, match=f"equality '{extra.split(chr(34))[1]}' constrains"):
            Arm(gripper_model(extra), joints=["j1", "j2", "j3", "j4"], site="hand")


def test_load_from_mjspec_and_mjmodel(arm):
    spec = mujoco.MjSpec.from_string(model_text())
    from_spec = Arm.load(spec, joints=["j1", "j2", "j3"])
    from_model = Arm.load(mujoco.MjModel.from_xml_string(model_text()))
    assert from_spec.joint_names == ("j1", "j2", "j3") and from_model.joint_names == arm.joint_names
    q = arm.random_q(np.random.default_rng(8))
    np.testing.assert_allclose(from_model.forward(q), arm.forward(q), atol=1e-15)
    assert from_model.source is None  # armik.distributed ships the pickled MjModel
    with pytest.raises(ArmikError, match="no site 'tip'"):
        Arm.load(spec, site="tip")
    with pytest.raises(ArmikError, match="apply to bundled models only"):
        Arm.load(spec, height=1.7)


def test_distributed_rebuild_keeps_the_couplings(arm):
    from armik.distributed import arm_payload, rebuild_arm

    copy = rebuild_arm(arm_payload(arm))
    q = arm.random_q(np.random.default_rng(9))
    np.testing.assert_allclose(copy.forward(q), arm.forward(q), atol=1e-15)
    np.testing.assert_array_equal(copy.upper, arm.upper)


@pytest.mark.parametrize("joint, rng, word", [("j3", "1 1", "empty"), ("j4", "1 -1", "reversed")])
def test_empty_or_reversed_ranges_are_errors(tmp_path, joint, rng, word):
    text = model_text().replace(f'<joint name="{joint}" axis="0 ', f'<joint name="{joint}" XX axis="0 ')
    text = text.replace('XX axis="0 1 0" range="0 2.5"', f'axis="0 1 0" range="{rng}"').replace(
        'XX axis="0 0 1" range="-1 1"', f'axis="0 0 1" range="{rng}"')
    path = tmp_path / "bad.xml"
    path.write_text(text)
    with pytest.raises(ArmikError, match=f"joint '{joint}' has an {word} range"):
        Arm.load(path)


def test_a_keyframe_of_the_wrong_length_is_an_error(tmp_path):
    path = tmp_path / "key.xml"
    path.write_text(model_text().replace('qpos="0.2 0.4 0 1.2 0 0 0.1"', 'qpos="0.2 0.4"'))
    with pytest.raises(ArmikError, match=r"keyframe 'home' .* has 2 qpos values; the model has nq = 7"):
        Arm.load(path)
    with pytest.raises(ArmikError, match="keyframe 'home'"):
        Arm.load(mujoco.MjSpec.from_file(str(path)))


def test_myo_models_without_myo_sim_say_how_to_install(monkeypatch, capsys):
    from armik import myo

    monkeypatch.setattr(myo, "installed", lambda: False)
    for name in ("myoarm", "myoelbow"):
        with pytest.raises(ArmikError, match=r'pip install "armik\[myo\]"'):
            Arm.load(name)
    assert main(["reach", "--arm", "myoarm", "--no-record"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'pip install "armik[myo]"' in err[0] and "Traceback" not in err[0]
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    assert "myoarm:" in out and "not installed" in out
