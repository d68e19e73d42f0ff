"""Arms that are not ours: user MJCF files loaded with `Arm.load(path, site=..., joints=...)`.

Fixtures (tests/fixtures/, written for these tests):
  scene_arm.xml      a 4-hinge arm in a scene: floor, table with a hinged door, free-floating
                     objects whose free joints come before and after the arm in qpos;
  two_arms.xml       two arms on a torso with a waist hinge: joints= picks one arm;
  slide_arm.xml      a gantry: two slide carriages, two hinges, a telescoping (slide) forearm;
  ball_arm.xml       a ball-joint shoulder: an error without joints=, handled with joints=;
  free_base_arm.xml  an arm on a free-floating base (a free joint at the chain's root: held fixed).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import armik
from armik import ArmikError, Status
from conftest_hypothesis import check_result

FIXTURES = Path(__file__).parent / "fixtures"


def load(name: str, **kw) -> armik.Arm:
    return armik.Arm.load(FIXTURES / f"{name}.xml", **kw)


def other_qpos(arm: armik.Arm) -> np.ndarray:
    """The qpos entries of every joint the IK does not move."""
    mask = np.ones(arm.model.nq, dtype=bool)
    mask[arm.qpos_adr] = False
    return arm.data.qpos[mask].copy()


def key_qpos(arm: armik.Arm) -> np.ndarray:
    """The model's "home" keyframe (or qpos0) restricted to the joints the IK does not move."""
    k = mujoco.mj_name2id(arm.model, mujoco.mjtObj.mjOBJ_KEY, "home")
    full = arm.model.key_qpos[k] if k >= 0 else arm.model.qpos0
    mask = np.ones(arm.model.nq, dtype=bool)
    mask[arm.qpos_adr] = False
    return full[mask].copy()


def fd_jacobian(arm: armik.Arm, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    J = np.zeros((3, arm.n))
    for i in range(arm.n):
        dq = np.zeros(arm.n)
        dq[i] = h
        J[:, i] = (arm.forward(q + dq) - arm.forward(q - dq)) / (2 * h)
    return J[: arm.task_dims]


def interior_q(arm: armik.Arm, rng: np.random.Generator) -> np.ndarray:
    """A random posture at least 1e-4 from every bound (so that ±h stays in range)."""
    lo, hi = arm.sample_bounds()
    return rng.uniform(lo + 1e-4, hi - 1e-4)


def reach_targets(arm: armik.Arm, n: int, seed: int, method: str = "dls"):
    """Solve n reachable targets (FK of random postures) from q_home; yields (target, result)."""
    rng = np.random.default_rng(seed)
    for q in arm.random_q(rng, n):
        target = arm.forward(q)
        yield target, armik.solve(arm, target, method=method)


ARMS = {  # name: (fixture, load options, expected joints)
    "scene": ("scene_arm", dict(site="fingertip"), ("sh_yaw", "sh_pitch", "elbow", "wrist")),
    "two_arms_default": ("two_arms", dict(site="r_hand"), ("waist", "r_shoulder_flex", "r_shoulder_abd", "r_elbow")),
    "two_arms_right": ("two_arms", dict(site="r_hand", joints=["r_elbow", "r_shoulder_abd", "r_shoulder_flex"]),
                       ("r_shoulder_flex", "r_shoulder_abd", "r_elbow")),
    "two_arms_left": ("two_arms", dict(site="l_hand", joints=["l_shoulder_flex", "l_shoulder_abd", "l_elbow"]),
                      ("l_shoulder_flex", "l_shoulder_abd", "l_elbow")),
    "slide": ("slide_arm", dict(site="tool"), ("rail_x", "rail_y", "yaw", "pitch", "extend")),
    "ball_with_joints": ("ball_arm", dict(joints=["elbow", "wrist"]), ("elbow", "wrist")),
    "free_base": ("free_base_arm", dict(), ("j1", "j2", "j3")),
}


@pytest.fixture(scope="module", params=list(ARMS))
def case(request):
    fixture, kw, joints = ARMS[request.param]
    return request.param, load(fixture, **kw), joints


# --- loading ---------------------------------------------------------------------------------

def test_load_picks_the_chain(case):
    name, arm, joints = case
    assert arm.joint_names == joints  # root-to-tip order, whatever order joints= gave
    assert arm.n == len(joints) and arm.task_dims == 3
    for jn, adr in zip(arm.joint_names, arm.qpos_adr):
        j = mujoco.mj_name2id(arm.model, mujoco.mjtObj.mjOBJ_JOINT, jn)
        assert arm.model.jnt_qposadr[j] == adr
        assert int(arm.model.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    assert np.all(arm.lower < arm.upper)
    assert np.all((arm.q_home >= arm.lower) & (arm.q_home <= arm.upper))
    np.testing.assert_array_equal(other_qpos(arm), key_qpos(arm))  # the other joints start at the key


def test_q_home_comes_from_the_keyframe():
    arm = load("scene_arm", site="fingertip")
    np.testing.assert_allclose(arm.q_home, [0.2, 0.3, -0.8, 0.1])
    arm = load("two_arms", site="r_hand", joints=["r_shoulder_flex", "r_shoulder_abd", "r_elbow"])
    np.testing.assert_allclose(arm.q_home, [-0.35, -0.17, -0.8])


def test_max_reach_bounds_the_endpoint(case):
    """max_reach is an upper bound on the endpoint's distance from base, over random postures."""
    name, arm, _ = case
    rng = np.random.default_rng(1)
    d = [np.linalg.norm(arm.forward(q) - arm.base) for q in arm.random_q(rng, 300)]
    assert max(d) <= arm.max_reach * (1 + 1e-12)
    assert max(d) > 0.3 * arm.max_reach  # and not a wild over-estimate


# --- kinematics ------------------------------------------------------------------------------

def test_jacobian_matches_finite_differences(case):
    name, arm, _ = case
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = interior_q(arm, rng)
        np.testing.assert_allclose(arm.jacobian(q), fd_jacobian(arm, q), atol=1e-7, rtol=0)


def test_slide_columns_are_the_slide_axes():
    arm = load("slide_arm", site="tool")
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = interior_q(arm, rng)
        J = arm.jacobian(q)
        np.testing.assert_allclose(J[:, 0], [1, 0, 0], atol=1e-12)  # rail_x moves the tool along world x
        np.testing.assert_allclose(J[:, 1], [0, 1, 0], atol=1e-12)
        arm.set_q(q)
        tele = arm.data.xmat[mujoco.mj_name2id(arm.model, mujoco.mjtObj.mjOBJ_BODY, "tele")].reshape(3, 3)
        np.testing.assert_allclose(J[:, 4], tele[:, 0], atol=1e-12)  # extend: along the forearm


def test_the_free_base_pose_moves_the_arm():
    """The arm hangs off the free base at its keyframe pose: base and endpoint follow that pose."""
    arm = load("free_base_arm")
    np.testing.assert_allclose(arm.base, [0.2, -0.1, 0.65], atol=1e-12)
    # q = 0: stretched along the base's x axis, which the key turns to world +y.
    np.testing.assert_allclose(arm.forward(np.zeros(3)), [0.2, -0.1 + 0.7, 0.65], atol=1e-9)


# --- solving ---------------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["dls", "adaptive_dls", "sdls"])
def test_reachable_targets_converge_and_other_joints_keep_their_values(case, method):
    """40 reachable targets from q_home: >= 95 % converge (measured: 97-100 %; the rest end max_iter, or
    singular where the returned posture is near-singular), every result keeps the invariants, and the
    other joints stay put."""
    name, arm, _ = case
    before = other_qpos(arm)
    results = []
    for target, r in reach_targets(arm, 40, seed=4, method=method):
        check_result(arm, r, target=target, q0=None, tol=r.tol, max_iter=armik.DEFAULT_MAX_ITER, closest=False)
        if r.converged:
            np.testing.assert_allclose(arm.forward(r.q), target, atol=r.tol)
        elif r.status is Status.SINGULAR:  # a crawl near a singularity that no restart mended: honestly so
            s = np.linalg.svd(arm.jacobian(r.q), compute_uv=False)
            assert s[-1] < 0.02 * s[0], (name, r, s)
        else:
            assert r.status is Status.MAX_ITER, (name, r)
        np.testing.assert_array_equal(other_qpos(arm), before)
        results.append(r.converged)
    assert np.mean(results) >= 0.95, (name, method, np.mean(results))
    np.testing.assert_array_equal(before, key_qpos(arm))


@pytest.mark.parametrize("fixture, kw", [("free_base_arm", {}), ("ball_arm", {"joints": ["elbow", "wrist"]})])
def test_pinv_reaches_reachable_targets(fixture, kw):
    arm = load(fixture, **kw)
    assert np.mean([armik.solve(arm, arm.forward(q), method="pinv", halving_tol=None).converged
                    for q in arm.random_q(np.random.default_rng(0), 40)]) >= 0.95
    rate = np.mean([r.converged for _, r in reach_targets(arm, 40, seed=0, method="pinv")])
    assert rate >= 0.9, rate


def test_mink_freezes_the_other_joints(case):
    """mink solves over the whole model: every dof but the arm's is frozen, the values stay."""
    name, arm, _ = case
    before = other_qpos(arm)
    converged = 0
    for target, r in reach_targets(arm, 5, seed=5, method="mink"):
        converged += r.converged
        np.testing.assert_allclose(arm.forward(r.q), r.endpoint, atol=1e-12)
        np.testing.assert_array_equal(other_qpos(arm), before)
    assert converged >= 3, name


def test_ball_joint_keeps_its_orientation():
    arm = load("ball_arm", joints=["elbow", "wrist"])
    quat = arm.data.qpos[:4].copy()
    np.testing.assert_allclose(quat, [0.9659258, 0, 0.2588190, 0])
    for _, r in reach_targets(arm, 10, seed=6):
        assert r.converged
    np.testing.assert_array_equal(arm.data.qpos[:4], quat)


def test_free_objects_in_the_scene_are_not_disturbed():
    """Solving moves only the arm: the crate's and ball's free-joint poses and the door stay exact."""
    arm = load("scene_arm", site="fingertip")
    m = arm.model
    adr = {n: m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in ("crate_free", "door_hinge", "ball_free")}
    before = {n: arm.data.qpos[a: a + (7 if "free" in n else 1)].copy() for n, a in adr.items()}
    for _, r in reach_targets(arm, 5, seed=7, method="sdls"):
        assert r.converged
    for n, a in adr.items():
        np.testing.assert_array_equal(arm.data.qpos[a: a + len(before[n])], before[n], err_msg=n)


def test_two_arm_choice_moves_only_that_arm():
    right = load("two_arms", site="r_hand", joints=["r_shoulder_flex", "r_shoulder_abd", "r_elbow"])
    target = right.forward([0.5, -0.6, -1.0])
    r = armik.solve(right, target)
    assert r.converged
    q = right.data.qpos
    np.testing.assert_allclose([q[0], q[4], q[5], q[6]], [0.17, 0.5, 0.26, -1.0])  # waist, left arm: key values


def test_waist_in_the_chain_extends_the_reach():
    """With the waist (default joints) a target the right arm alone cannot reach becomes reachable."""
    both = load("two_arms", site="r_hand")
    right = load("two_arms", site="r_hand", joints=["r_shoulder_flex", "r_shoulder_abd", "r_elbow"])
    rng = np.random.default_rng(8)
    far = [t for t in (both.forward(q) for q in both.random_q(rng, 200))
           if np.linalg.norm(t - right.base) > right.max_reach + 0.02]  # out of reach of the arm alone
    assert len(far) >= 3
    for target in far[:3]:
        assert armik.solve(both, target).converged
        r = armik.solve(right, target)
        assert r.status is Status.UNREACHABLE and r.error > 0.02


# --- clear errors ----------------------------------------------------------------------------

@pytest.mark.parametrize("fixture, kw, match", [
    ("ball_arm", dict(), r"'shoulder'.*ball joint.*joints="),
    ("ball_arm", dict(joints=["shoulder", "elbow"]), r"'shoulder' is not a hinge or slide"),
    ("two_arms", dict(site="r_hand", joints=["l_elbow"]), r"'l_elbow' is not on the chain .* 'r_hand'"),
    ("two_arms", dict(site="r_hand", joints=["r_knee"]), r"no joint 'r_knee'.*r_elbow"),
    ("two_arms", dict(site="r_foot"), r"no site 'r_foot'.*sites: r_hand, l_hand"),
    ("two_arms", dict(), r"none called 'hand'.*sites: r_hand, l_hand; pass site="),
    ("two_arms", dict(site="r_hand", joints=[]), r"no hinge or slide joint moves site 'r_hand'"),
    ("scene_arm", dict(site="crate_site"), r"no hinge or slide joint moves site 'crate_site'"),  # free joint only
    ("scene_arm", dict(site="fingertip", joints=["crate_free"]), r"'crate_free' is not a hinge or slide"),
    ("scene_arm", dict(site="fingertip", joints=["door_hinge"]), r"'door_hinge' is not on the chain"),
    ("scene_arm", dict(site="fingertip", lengths=[1.0]), r"apply to bundled models only"),
])
def test_clear_errors(fixture, kw, match):
    with pytest.raises(ArmikError, match=match):
        load(fixture, **kw)


SITES_XML = """<mujoco><worldbody><body name="link"><joint name="j1" axis="0 0 1"/>
  <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>{sites}</body></worldbody></mujoco>"""


def test_a_model_with_one_site_needs_no_site_named():
    arm = armik.Arm.load(mujoco.MjModel.from_xml_string(SITES_XML.format(sites='<site name="tip" pos="0.3 0 0"/>')))
    assert arm.site == "tip" and np.allclose(arm.endpoint()[:2], [0.3, 0.0])
    two = SITES_XML.format(sites='<site name="tip" pos="0.3 0 0"/><site name="mid" pos="0.15 0 0"/>')
    with pytest.raises(ArmikError, match=r"no endpoint site named.*none called 'hand'.*sites: tip, mid; pass site="):
        armik.Arm.load(mujoco.MjModel.from_xml_string(two))
    assert armik.Arm.load(mujoco.MjModel.from_xml_string(two), site="mid").site == "mid"
    with pytest.raises(ArmikError, match=r"sites: \(none\); add a <site>"):
        armik.Arm.load(mujoco.MjModel.from_xml_string(SITES_XML.format(sites="")))


def test_a_long_list_of_sites_is_cut_and_a_floating_body_offers_none():
    """MyoSuite's leg with a prosthesis has 83 sites on bodies that joints move: the message names the first
    12 and the count, on one short line; sites on a body that only a free joint moves (a floating pelvis:
    the IK moves no free joint) are not offered as endpoints, and the one hinged site is then taken."""
    many = "".join(f'<site name="s{i:02d}" pos="0.{i:02d} 0 0"/>' for i in range(30))
    with pytest.raises(ArmikError, match=r"sites: s00, s01, .*, s11, \.\.\. \(30 in all\); pass site=") as info:
        armik.Arm.load(mujoco.MjModel.from_xml_string(SITES_XML.format(sites=many)))
    assert len(str(info.value)) < 400
    floating = SITES_XML.format(sites='<site name="tip" pos="0.3 0 0"/>').replace(
        "</worldbody>", '<body name="pelvis" pos="1 0 0"><freejoint/><geom size="0.1"/><site name="RASI"/>'
                        '<site name="LASI"/></body></worldbody>')
    assert armik.Arm.load(mujoco.MjModel.from_xml_string(floating)).site == "tip"


MUSCLE_SITES_XML = """<mujoco><worldbody><site name="target" pos="0.3 0.1 0"/><site name="origin" pos="0 0.05 0"/>
  <body name="link"><joint name="j1" axis="0 0 1" range="-1 1"/>
    <geom name="cyl" type="cylinder" fromto="0 0 -0.01 0 0 0.01" size="0.02" mass="0.1"/>
    <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>
    <site name="insertion" pos="0.1 0.02 0"/><site name="side" pos="0 0.04 0"/>{tip}</body></worldbody>
  <tendon><spatial name="flexor"><site site="origin"/><geom geom="cyl" sidesite="side"/><site site="insertion"/>
  </spatial></tendon><actuator><muscle name="flexor" tendon="flexor"/></actuator></mujoco>"""


def test_a_muscle_model_s_endpoint_is_its_one_site_off_the_tendon_paths():
    """A muscle model's sites are mostly the tendons' via points and side sites (MyoSuite's are) and targets
    fixed in the world: the one site left is the endpoint; with two left, the error names those first."""
    arm = armik.Arm.load(mujoco.MjModel.from_xml_string(MUSCLE_SITES_XML.format(tip='<site name="tip" pos="0.3 0 0"/>')))
    assert arm.site == "tip" and arm.muscles == ("flexor",)
    two = MUSCLE_SITES_XML.format(tip='<site name="tip" pos="0.3 0 0"/><site name="mid" pos="0.15 0 0"/>')
    with pytest.raises(ArmikError, match=r"could be an endpoint: tip, mid; all sites: target, origin, insertion"):
        armik.Arm.load(mujoco.MjModel.from_xml_string(two))


def test_duplicate_joint_names_are_one_joint():
    arm = load("two_arms", site="r_hand", joints=["r_elbow", "r_elbow", "r_shoulder_flex"])
    assert arm.joint_names == ("r_shoulder_flex", "r_elbow")


def test_joint_the_ik_does_not_move_held_outside_its_range_is_an_error_for_mink(tmp_path):
    """mink's ConfigurationLimit cannot hold a limited joint outside its range: a clear error."""
    arm = load("scene_arm", site="fingertip")
    door = arm.model.jnt_qposadr[mujoco.mj_name2id(arm.model, mujoco.mjtObj.mjOBJ_JOINT, "door_hinge")]
    arm.data.qpos[door] = 3.0  # range is ±90 deg
    with pytest.raises(ArmikError, match="outside its range"):
        armik.solve(arm, arm.forward(arm.q_home), method="mink")
    assert armik.solve(arm, arm.forward(arm.q_home)).converged  # armik's own methods don't mind


def test_cli_on_a_user_file():
    """`armik reach --arm file --site ...` solves a user arm; a ball joint is one line on stderr, exit 2."""
    arm = load("scene_arm", site="fingertip")
    t = arm.forward([0.5, 0.2, -0.6, 0.3])
    ok = subprocess.run([sys.executable, "-m", "armik.cli", "reach", "--arm", str(FIXTURES / "scene_arm.xml"),
                         "--site", "fingertip", "--target", *map(str, t)], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert "converged" in ok.stdout
    bad = subprocess.run([sys.executable, "-m", "armik.cli", "reach", "--arm", str(FIXTURES / "ball_arm.xml")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "ball joint" in bad.stderr and "Traceback" not in bad.stderr


def test_slide_joints_read_in_metres_where_hinges_read_in_degrees():
    """A slide joint's value is a length: tables, the summary line, the CLI and errors show it in m (a
    hinge's in degrees), with `_m`, `_m_per_s` and `_force_N` columns."""
    from armik import tables
    from armik.cli import summary as reach_summary

    arm = load("slide_arm", site="tool")
    assert arm.slides == (0, 1, 4)
    q = arm.random_q(np.random.default_rng(2))
    r = armik.solve(arm, arm.forward(q))
    cols = r.to_columns()
    for j, name in enumerate(arm.joint_names):
        if j in arm.slides:
            assert f"{name}_deg" not in cols
            np.testing.assert_allclose(cols[f"{name}_m"][-1], r.q[j], rtol=0, atol=1e-15)
        else:
            np.testing.assert_allclose(cols[f"{name}_deg"][-1], np.degrees(r.q[j]), rtol=0, atol=1e-12)
    assert f"{r.q[0]:.3f} m" in repr(r)
    summary = reach_summary(r)
    assert "slide joints m" in summary and f"{r.q[4]:8.4f} m" in summary
    np.testing.assert_array_equal(tables.readable(r.history.q, arm.slides)[:, 4], r.history.q[:, 4])
    with pytest.raises(ArmikError, match=r"extend=0\.5000 m \(range 0\.000\.\.0\.250\)"):
        arm.check_q(np.r_[q[:4], 0.5], "q0", within_limits=True)
    rail = armik.Arm.load(mujoco.MjModel.from_xml_string(RAIL_XML))
    reach = armik.simulate_reach(rail, (0.2, 0.0, 0.4), duration=0.3)
    columns = reach.to_columns()
    assert {"rail_m", "rail_m_per_s", "rail_force_N", "rail_desired_m", "arm_deg", "arm_torque_Nm"} <= set(columns)
    np.testing.assert_array_equal(columns["rail_m"], reach.q[:, 0])
    np.testing.assert_allclose(columns["arm_deg"], np.degrees(reach.q[:, 1]), rtol=1e-15)


RAIL_XML = """<mujoco><worldbody><body name="carriage"><joint name="rail" type="slide" axis="1 0 0" range="-0.5 0.5"/>
  <geom type="box" size="0.05 0.05 0.05" mass="1"/><body name="link" pos="0 0 0.1">
  <joint name="arm" axis="0 1 0" range="-90 90"/><geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.03" mass="1"/>
  <site name="tip" pos="0 0 0.4"/></body></body></worldbody>
  <actuator><motor joint="rail"/><motor joint="arm"/></actuator></mujoco>"""


def test_one_joint_named_as_a_string_is_that_joint():
    """joints="r_elbow" is the joint r_elbow, not the letters r, _, e ... (a str is a Sequence too)."""
    arm = load("two_arms", site="r_hand", joints="r_elbow")
    assert arm.joint_names == ("r_elbow",)


def test_velocity_ik_names_only_the_methods_it_takes():
    arm = load("two_arms", site="r_hand")
    for bad in ("x", "mink"):
        with pytest.raises(ArmikError, match=r"armik methods only \(transpose.*\), got") as e:
            armik.velocity_ik(arm, arm.q_home, [0.1, 0.0, 0.0], method=bad)
        assert "mink" not in str(e.value).split("got")[0]


UNBOUNDED = """<mujoco><worldbody><body name="cart"><joint name="x" type="slide" axis="1 0 0"/>
  <joint name="z" type="slide" axis="0 0 1"/><geom type="box" size=".1 .1 .05"/>
  <body name="link" pos="0 0 .05"><joint name="pitch" axis="0 1 0" range="-90 90"/>
    <geom type="capsule" fromto="0 0 0 .3 0 0" size=".02"/><site name="tip" pos=".3 0 0"/></body>
</body></worldbody></mujoco>"""


def test_an_arm_on_slides_without_limits_has_an_unbounded_reach_and_honest_targets():
    """A cart on two slides without limits (dm_control's ball_in_cup and hopper are such): max_reach is inf,
    so every length taken from the reach (the reversal guard's least damping, how far a target may be) uses
    `length_scale`, 1 m; an infinite or absurd target is a clear error, as an array too (it slipped past
    the cheap check once, and the reference loop's SVD raised LinAlgError on it)."""
    arm = armik.Arm.load(mujoco.MjSpec.from_string(UNBOUNDED), site="tip")
    assert arm.max_reach == np.inf and arm.length_scale == 1.0
    for bad in (np.array([np.inf, np.inf, np.inf]), np.array([1e300, 0.0, 0.0]), [np.inf, 0.0, 0.0]):
        for fast in (True, False):
            with pytest.raises(ArmikError, match="finite|times the arm's reach"):
                armik.solve(arm, bad, fast=fast)
        with pytest.raises(ArmikError, match="finite|times the arm's reach"):
            armik.solve_many(arm, np.array([bad, [0.1, 0.0, 0.0]], dtype=float))
    from armik.ik import compiled, options
    from armik.ik.options import F
    W, _ = compiled.workspace(arm).blocks(arm, options.check_keywords("dls", {}))
    assert np.isfinite(W[F.BOOST_FLOOR]) and W[F.BOOST_FLOOR] == pytest.approx(1e-3)
    for target in ([2.0, 0.0, -1.0], [40.0, 0.0, 25.0], [0.1, 0.0, 0.4]):  # far along the rails: reachable
        a, b = armik.solve(arm, target), armik.solve(arm, target, fast=False)
        assert a.status == b.status == Status.CONVERGED, (a, b)
        assert a.iterations == b.iterations and np.allclose(a.q, b.q, atol=1e-8)
