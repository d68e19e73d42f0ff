"""Robot arms: the PUMA 560 (tests/fixtures/puma560.xml) against its DH table, pose targets that need
the restarts a pose gets by default, the Robotics Toolbox peer built from any chain; and far targets
where the sphere of max_reach is not the workspace's bound (the Panda, a finger-like chain), whose
closest points are checked by oracles that know nothing of armik's rules."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

import armik
from armik import ArmikError, peers
from armik.ik import options

PUMA = Path(__file__).parent / "fixtures" / "puma560.xml"
# Corke & Armstrong-Hélouvry (1994), standard DH: d (m), a (m), alpha (rad), as in the fixture's header
DH = [(26.45 * 0.0254, 0.0, np.pi / 2), (0.0, 0.4318, 0.0), (0.15005, 0.0203, -np.pi / 2), (0.4318, 0.0, np.pi / 2),
      (0.0, 0.0, -np.pi / 2), (0.0, 0.0, 0.0)]
LIMITS_DEG = [(-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266)]


@pytest.fixture(scope="module")
def puma() -> armik.Arm:
    return armik.Arm.load(str(PUMA), site="flange")


def dh_pose(q: np.ndarray) -> np.ndarray:
    """The flange's 4×4 pose: the product of Rz(q) Tz(d) Tx(a) Rx(alpha) over the table."""
    T = np.eye(4)
    for qi, (d, a, alpha) in zip(q, DH, strict=True):
        c, s, ca, sa = np.cos(qi), np.sin(qi), np.cos(alpha), np.sin(alpha)
        T = T @ np.array([[c, -s * ca, s * sa, a * c], [s, c * ca, -c * sa, a * s], [0, sa, ca, d], [0, 0, 0, 1]])
    return T


def test_the_fixture_is_the_published_chain(puma):
    np.testing.assert_allclose(np.degrees(np.column_stack([puma.lower, puma.upper])), LIMITS_DEG, atol=1e-9)
    rng = np.random.default_rng(4)
    for q in [*puma.random_q(rng, size=50), puma.lower, puma.upper, puma.q_home]:
        T = dh_pose(q)
        np.testing.assert_allclose(puma.forward(q), T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(puma.site_rotation(q), T[:3, :3], atol=1e-12)


def test_a_pose_gets_the_restarts_of_a_pose():
    """restarts=None: 10 for a position, POSE_RESTARTS for a pose; a number given is kept."""
    check = options.check_keywords
    assert check("dls", {}).restarts == options.DEFAULT_RESTARTS == 10
    assert check("dls", {"orientation": np.eye(3)}).restarts == options.POSE_RESTARTS == 100
    assert check("dls", {"orientation": np.eye(3), "restarts": 3}).restarts == 3


@pytest.mark.parametrize("method", ["dls", "sdls", "lm"])
def test_pose_targets_of_a_six_joint_robot_converge(puma, method):
    """Targets from FK of uniform in-range postures are all reachable. A 6-joint arm has a few isolated
    solutions per pose, and its ranges cut the basins that lead to them: with 10 restarts 96.5-97.3 % of
    these 400 converged (measured), with the default for a pose (100) 99.75-100 %. Each answer is
    checked by the DH product, not by armik."""
    Q = puma.random_q(np.random.default_rng(0), size=400)
    converged = 0
    for q in Q:
        T = dh_pose(q)
        r = armik.solve(puma, T[:3, 3], orientation=T[:3, :3], method=method)
        assert np.all(r.q >= puma.lower) and np.all(r.q <= puma.upper)
        if r.converged:
            got = dh_pose(r.q)
            assert np.linalg.norm(got[:3, 3] - T[:3, 3]) <= 1e-4
            cos = np.clip((np.trace(got[:3, :3].T @ T[:3, :3]) - 1) / 2, -1.0, 1.0)
            assert np.arccos(cos) <= 1e-3 + 1e-9
            converged += 1
        else:  # never a false alarm about reach: these targets are reachable by construction
            assert r.restarts == options.POSE_RESTARTS or r.iterations + r.restarts >= 4 * options.DEFAULT_MAX_ITER
    assert converged / len(Q) >= 0.995, converged


def test_the_toolbox_peer_gets_the_same_chain(puma):
    """`peers.rtb_ets` (the Robotics Toolbox peer of any MJCF arm) evaluates to the DH product; its
    ik_LM's answer passes armik's own check; a chain with a free joint is refused, not misread."""
    pytest.importorskip("roboticstoolbox", reason="roboticstoolbox-python (the bench extra) is not installed")
    ets = peers.rtb_ets(puma)
    assert ets.n == 6 and np.allclose(ets.qlim, [puma.lower, puma.upper])
    for q in puma.random_q(np.random.default_rng(5), size=20):
        np.testing.assert_allclose(ets.eval(q), dh_pose(q), atol=1e-12)
    T = dh_pose(puma.random_q(np.random.default_rng(6)))
    answer = peers.solve_rtb(ets, T, puma.q_home, seed=1)
    assert answer.success and peers.pose_ok(puma, answer.q, T)
    with pytest.raises(ArmikError, match="chain"):
        peers.rtb_ets(armik.Arm.load(str(PUMA.parent / "free_base_arm.xml")))


def test_far_targets_end_at_a_closest_point_where_the_sphere_is_not_the_bound():
    """On the Panda, in some directions the joint limits keep the stretched hand inside the sphere of
    `max_reach`, so the least error there is more than ‖t − base‖ − max_reach. A solve that stops
    stationary, stretched and facing such a target is at a closest point (`rules.facing`): unreachable,
    not singular (before, 4 of these 100 ended singular). Each such answer is checked as a local minimum
    by an oracle that knows nothing of the rules: 2,000 random in-range perturbations (up to 0.05 rad)
    find no posture closer."""
    arm = peers.panda_arm(PUMA.parent / "panda.xml")  # the fixture (peers' default needs a source tree)
    rng, checked = np.random.default_rng(0), 0
    for _ in range(100):
        u = rng.normal(size=3)
        t = arm.base + 3 * arm.max_reach * u / np.linalg.norm(u)
        r = armik.solve(arm, t)
        assert r.status in (armik.Status.UNREACHABLE, armik.Status.MAX_ITER), r.status
        if r.status is armik.Status.UNREACHABLE and r.error - (np.linalg.norm(t - arm.base) - arm.max_reach) > r.tol:
            near = np.clip(r.q + rng.uniform(-0.05, 0.05, size=(2000, arm.n)), arm.lower, arm.upper)
            errors = [np.linalg.norm(arm.forward(q) - t) for q in near]
            assert min(errors) >= r.error - 1e-7, (min(errors), r.error)
            checked += 1
    assert checked >= 2, checked


def test_an_unlimited_hinge_gets_finite_bounds_for_the_peer(tmp_path):
    """Kinova's Gen3 has continuous joints: the pose suite draws them within ±π (uniform draws over an
    infinite range overflowed) and the toolbox's chain gets ±π as its limits (its restarts need finite
    ones); both stay the arm's own kinematics."""
    xml = tmp_path / "continuous.xml"
    xml.write_text("""<mujoco><compiler angle="radian"/><worldbody><body name="a"><joint name="j1" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.02"/>
      <body name="b" pos="0 0 0.3"><joint name="j2" axis="0 1 0" range="-2 2"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
      <body name="c" pos="0.3 0 0"><joint name="j3" axis="1 0 0"/><geom type="sphere" size="0.02"/>
      <site name="hand" pos="0.1 0 0"/></body></body></body></worldbody></mujoco>""")
    arm = armik.Arm.load(str(xml))
    assert np.isinf(arm.lower[0]) and np.isinf(arm.upper[2])
    suite = peers.rtb_pose_suite(50, 0, arm)
    assert np.all(np.isfinite(suite.q)) and np.all(np.abs(suite.q[:, [0, 2]]) <= np.pi)
    np.testing.assert_allclose(suite.T[7, :3, 3], arm.forward(suite.q[7]), atol=1e-12)
    pytest.importorskip("roboticstoolbox", reason="roboticstoolbox-python (the bench extra) is not installed")
    ets = peers.rtb_ets(arm)
    np.testing.assert_allclose(ets.qlim, [[-np.pi, -2.0, -np.pi], [np.pi, 2.0, np.pi]])
    for k in range(10):
        np.testing.assert_allclose(ets.eval(suite.q[k]), suite.T[k], atol=1e-12)


FINGER = """<mujoco><compiler angle="degree"/><worldbody>
<body name="a"><joint name="j1" axis="0 0 1" range="-25 25"/><geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.01"/>
<body name="b" pos="0.1 0 0"><joint name="j2" axis="0 0 1" range="0 100"/><geom type="capsule" fromto="0 0 0 0.1 0 0"
 size="0.01"/><body name="c" pos="0.1 0 0"><joint name="j3" axis="0 0 1" range="0 90"/>
<geom type="capsule" fromto="0 0 0 0.08 0 0" size="0.01"/><site name="hand" pos="0.08 0 0"/></body></body></body>
</worldbody></mujoco>"""


@pytest.mark.parametrize("method", ["dls", "pinv", "sdls"])
def test_a_straight_finger_ends_at_its_closest_point(method):
    """A finger-like planar chain, straight at its joints' lower limits, its base turning ±25° only, and
    targets at 3× its reach all round behind it: each solve ends unreachable within 0.1 mm of the least
    distance over a 20,000-posture sample (the oracle). Before, the targets that leave it in a corner of
    its ranges (every joint pinned, the gradient pushing out: `rules.all_pinned`) ended singular."""
    arm = armik.Arm.load(mujoco.MjModel.from_xml_string(FINGER))
    sample = np.array([arm.forward(q)[:2] for q in arm.random_q(np.random.default_rng(5), size=20000)])
    for angle in np.radians(np.arange(90, 271, 15)):
        t = arm.base[:2] + 3 * arm.max_reach * np.array([np.cos(angle), np.sin(angle)])
        r = armik.solve(arm, t, q0=np.zeros(3), method=method)
        assert r.status is armik.Status.UNREACHABLE, (np.degrees(angle), r.status)
        assert r.error <= np.min(np.linalg.norm(sample - t, axis=1)) + 1e-4


FINGER3D = """<mujoco><compiler angle="degree"/><worldbody>
<body name="a"><joint name="adb" axis="0 0 1" range="-25 25"/><geom type="sphere" size="0.01"/>
<body name="p"><joint name="mcp" axis="0 1 0" range="-25 60"/><geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.01"/>
<body name="m" pos="0.1 0 0"><joint name="pip" axis="0 1 0" range="0 60"/>
<geom type="capsule" fromto="0 0 0 0.06 0 0" size="0.01"/>
<body name="d" pos="0.06 0 0"><joint name="dip" axis="0 1 0" range="0 60"/>
<geom type="capsule" fromto="0 0 0 0.04 0 0" size="0.01"/><site name="hand" pos="0.04 0 0"/>
</body></body></body></body></worldbody></mujoco>"""


@pytest.mark.parametrize("method", ["dls", "sdls", "lm"])
def test_a_finger_held_off_the_line_says_unreachable_at_its_closest_point_only(method):
    """A 3-D finger in the shape of MyoSuite's finger_v0 (abduction ±25°, three flexion joints straight at
    their lower limits), targets at 3× its reach in 40 random directions. The oracle knows nothing of the
    rules: scipy's L-BFGS-B over the joint ranges, from the answer (a local closest point) and from 30
    random starts (the closest). An answer within 0.1 mm of the closest must say unreachable, and one that
    says unreachable must be within 0.1 mm of the local one. Before the closest-point probe
    (`rules.probe_applies`), 5 of the 40 per method ended singular or max_iter at the closest point (34-35
    unreachable; 39-40 now), the finger up to 88° off the line to the target with its abduction pinned. (pinv crawls: it ends max_iter
    where its budget runs out, once 5e-9 m from the closest point; a budget spent is not probed.)"""
    from scipy.optimize import minimize

    arm = armik.Arm.load(mujoco.MjModel.from_xml_string(FINGER3D))
    d = np.random.default_rng(1).normal(size=(40, 3))
    starts = arm.random_q(np.random.default_rng(2), 30)
    bounds = list(zip(arm.lower, arm.upper, strict=True))
    for t in arm.base + 3 * arm.max_reach * d / np.linalg.norm(d, axis=1)[:, None]:
        r = armik.solve(arm, t, method=method)
        def half_square(q, t=t):  # ½‖x(q) − t‖² and its gradient Jᵀ(x − t): the same minimizers as the distance
            e = arm.forward(q) - t
            return 0.5 * float(e @ e), arm.jacobian_full()[0].T @ e
        def least(q0):
            return math.sqrt(2 * minimize(half_square, q0, jac=True, method="L-BFGS-B", bounds=bounds).fun)
        local = least(r.q)
        closest = min(local, *map(least, starts))
        assert np.isfinite(r.error) and r.status is not armik.Status.CONVERGED
        if r.error <= closest + 1e-4:
            assert r.status is armik.Status.UNREACHABLE, (t, r.status, r.error - closest)
        if r.status is armik.Status.UNREACHABLE:
            assert r.error <= local + 1e-4, (t, r.error - local)



def test_the_closest_point_probe_is_the_same_in_both_loops():
    """The finger's far targets with dls through the compiled loop and the numpy reference: the same
    status and posture on each (the probe has a twin in each loop, `compiled._probe_gain` and
    `reference.probe_gain`), the probe having turned some of them from singular to unreachable."""
    arm = armik.Arm.load(mujoco.MjModel.from_xml_string(FINGER3D))
    d = np.random.default_rng(1).normal(size=(40, 3))
    statuses = []
    for t in arm.base + 3 * arm.max_reach * d / np.linalg.norm(d, axis=1)[:, None]:
        fast, ref = armik.solve(arm, t, method="dls"), armik.solve(arm, t, method="dls", fast=False)
        assert fast.status is ref.status and np.allclose(fast.q, ref.q, atol=1e-9), (t, fast, ref)
        statuses.append(fast.status)
    assert statuses.count(armik.Status.UNREACHABLE) >= 38, statuses


HINGE = """<mujoco><compiler angle="degree"/><worldbody><body name="fore" pos="0 0 1">
<joint name="elbow" axis="0.3 0.2 1" range="0 130"/><geom type="capsule" fromto="0 0 0 0.27 0 0" size="0.02"/>
<site name="hand" pos="0.27 0 0"/></body></worldbody></mujoco>"""


def _hinge_closest(arm, t, samples=200_001):
    """The least distance (m) from t to the hand's arc, by a fine sweep of the one joint (an oracle that
    knows nothing of the rules: 11 µrad apart, 3 µm along the arc)."""
    grid = np.linspace(arm.lower[0], arm.upper[0], samples)
    axis = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    r0 = np.array([0.27, 0.0, 0.0])  # the hand at q = 0, from the joint: turned about the axis (Rodrigues)
    c, s = np.cos(grid)[:, None], np.sin(grid)[:, None]
    hand = arm.base + r0 * c + np.cross(axis, r0) * s + axis * (axis @ r0) * (1 - c)
    return float(np.min(np.linalg.norm(hand - t, axis=1)))


@pytest.mark.parametrize("method", ["dls", "sdls", "lm", "transpose"])
def test_a_single_hinge_ends_unreachable_at_its_closest_point(method):
    """One hinge, tilted, as MyoElbow's elbow: targets at 3× its reach in 60 random directions, most far out
    of the hand's plane. Each attempt stalls a little short of the closest point, where the line to the
    target is nearly square to the forearm (the target ahead of the hand by no rule), and 8-9 of 100 ended
    max_iter 0.4-10 µm from it before the probe took a status decided at a stall too (`rules.probe_applies`).
    An answer within 0.1 mm of the closest point (a sweep of the joint) must say unreachable, and one that says
    so must be within 0.1 mm of it; both loops agree."""
    arm = armik.Arm.load(mujoco.MjModel.from_xml_string(HINGE))
    assert arm.n == 1 and arm.task_dims == 3
    d = np.random.default_rng(1).normal(size=(60, 3))
    for t in arm.base + 3 * arm.max_reach * d / np.linalg.norm(d, axis=1)[:, None]:
        r = armik.solve(arm, t, method=method)
        closest = _hinge_closest(arm, t)
        assert r.error >= closest - 1e-9
        if r.error <= closest + 1e-4:
            assert r.status is armik.Status.UNREACHABLE, (t, r.status, r.error - closest)
        if r.status is armik.Status.UNREACHABLE:
            assert r.error <= closest + 1e-4, (t, r.error - closest)
        if method == "dls":
            ref = armik.solve(arm, t, method=method, fast=False)
            assert ref.status is r.status and ref.iterations == r.iterations and np.allclose(ref.q, r.q, atol=1e-9)
