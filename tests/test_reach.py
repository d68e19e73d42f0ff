"""How far an arm reaches (`armik.reach`) and the out-of-reach statuses that rest on it.

The robot-like fixture has what real arms have and the bundled ones do not: a first link that rises along
the first joint's axis (KUKA iiwa: 0.2 m to the shoulder) and a shoulder offset sideways (UR5e). Its reach
has a closed form: from the shoulder c = (0, 0, 0.2) the hand is at 0.4·u(θ2) + 0.3·u(θ2 + θ3) in a
vertical plane, 0.1 m off it, so R = √(0.7² + 0.1²), and every direction from c can be reached at R.
"""

import numpy as np
import pytest

import armik
from armik import reach
from armik.ik import rules
from armik.ik.result import Status

OFFSET_ARM = """<mujoco model="offset_arm"><compiler angle="radian"/><worldbody><body name="base">
  <joint name="yaw" axis="0 0 1"/><geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.03" mass="1"/>
  <body name="upper" pos="0 0 0.2"><joint name="shoulder" axis="0 1 0"/>
    <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.03" mass="1"/>
    <body name="fore" pos="0 0.1 0.4"><joint name="elbow" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.03" mass="1"/><site name="hand" pos="0 0 0.3"/>
    </body></body></body></worldbody></mujoco>"""
R_OFFSET = float(np.hypot(0.7, 0.1))


@pytest.fixture(scope="module")
def offset_arm(tmp_path_factory):
    path = tmp_path_factory.mktemp("reach") / "offset_arm.xml"
    path.write_text(OFFSET_ARM)
    return armik.Arm.load(path)


def test_the_reach_is_measured_from_the_shoulder_and_found_exactly(offset_arm):
    """Centre on the first axis where the second crosses it; R to 1e-9 m (the anchor sum says 0.2 + √0.17 + 0.3)."""
    np.testing.assert_allclose(offset_arm.base, [0.0, 0.0, 0.2], atol=1e-12)
    assert offset_arm.max_reach == pytest.approx(R_OFFSET, abs=1e-9)
    assert offset_arm.reach(limits=False) == pytest.approx(R_OFFSET, abs=1e-9)
    rng = np.random.default_rng(0)
    dist = [np.linalg.norm(offset_arm.forward(q) - offset_arm.base) for q in offset_arm.random_q(rng, 2000)]
    assert max(dist) <= offset_arm.max_reach + 1e-12  # no posture beyond it


def test_the_reach_within_joint_ranges_is_less_when_they_forbid_the_stretched_arm(tmp_path):
    """An elbow that cannot straighten (range 0.5..2.5 rad): R within the range is the law of cosines at 0.5
    rad, without the ranges the straight arm's."""
    path = tmp_path / "bent.xml"
    path.write_text(OFFSET_ARM.replace('name="elbow" axis="0 1 0"', 'name="elbow" axis="0 1 0" range="0.5 2.5"'))
    arm = armik.Arm.load(path)
    planar = np.sqrt(0.4**2 + 0.3**2 + 2 * 0.4 * 0.3 * np.cos(0.5))
    assert arm.max_reach == pytest.approx(np.hypot(planar, 0.1), abs=1e-9)
    assert arm.reach(limits=False) == pytest.approx(R_OFFSET, abs=1e-9)


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize("method", ["dls", "sdls", "lm", "adaptive_dls"])
def test_far_targets_of_an_offset_arm_end_unreachable_at_the_closest_point(offset_arm, method, fast):
    """Every far target ends unreachable, at ‖t − c‖ − R within tol: the floor is exact here. (With the
    reach summed from the first anchor, 0.2 m below the shoulder, they all ended singular. mink is not
    asked: its posture task holds it short of the closest point, which its status says: max_iter.)"""
    rng = np.random.default_rng(1)
    for _ in range(12):
        u = rng.normal(size=3)
        t = offset_arm.base + rng.uniform(1.3, 3.0) * R_OFFSET * u / np.linalg.norm(u)
        r = armik.solve(offset_arm, t, method=method, fast=fast)
        least = np.linalg.norm(t - offset_arm.base) - R_OFFSET
        assert r.status is Status.UNREACHABLE, (t, r)
        assert least - 1e-9 <= r.error <= least + 1e-4


@pytest.mark.parametrize("fast", [True, False])
def test_out_of_steps_within_tol_of_the_closest_point_is_unreachable(planar, fast):
    """The transpose method creeps to a stretched arm's closest point: out of steps within tol of the least
    error it is unreachable (`rules.out_of_budget`); out of steps farther than tol, still max_iter."""
    t = np.r_[planar.base[:2] + [1.5 * planar.max_reach, 0.3], 0.0]
    beyond, least = planar.reach_floor(t)
    assert beyond
    q0 = np.radians([10, 20, 30])
    near = armik.solve(planar, t[:2], method="transpose", max_iter=10, restarts=0, q0=q0, fast=fast)
    assert near.status is Status.UNREACHABLE and near.iterations == 10 and near.error - least <= 1e-4
    early = armik.solve(planar, t[:2], method="transpose", max_iter=5, restarts=0, q0=q0, fast=fast)
    assert early.status is Status.MAX_ITER and early.error - least > 1e-4


def test_out_of_budget_changes_only_a_max_iter_beyond_reach_within_tol():
    S = rules
    assert S.out_of_budget(S.S_MAX_ITER, True, 5e-5, 1e-4) == S.S_UNREACHABLE
    assert S.out_of_budget(S.S_MAX_ITER, True, 2e-4, 1e-4) == S.S_MAX_ITER
    assert S.out_of_budget(S.S_MAX_ITER, False, 0.0, 1e-4) == S.S_MAX_ITER  # within reach: no floor to be at
    assert S.out_of_budget(S.S_SINGULAR, True, 0.0, 1e-4) == S.S_SINGULAR
    assert S.out_of_budget(S.S_TIME_LIMIT, True, 0.0, 1e-4) == S.S_TIME_LIMIT


def test_centre_of_parallel_or_sliding_first_joints_is_the_first_anchor():
    anchors = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])
    z = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(reach.centre(anchors, z, np.array([True, True])), anchors[0])  # parallel (planar)
    np.testing.assert_allclose(reach.centre(anchors, z, np.array([False, True])), anchors[0])  # a slide first
    crossing = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    shoulder = np.array([[0.0, 0.0, 0.1], [0.05, 0.0, 0.4]])
    np.testing.assert_allclose(reach.centre(shoulder, crossing, np.array([True, True])), [0.0, 0.0, 0.4])


def test_a_stall_beyond_reach_at_a_folded_singular_posture_restarts(offset_arm):
    """Beyond reach, a stall at a singular posture gives up only when the arm is stretched (a pseudo-inverse
    dithering there: no restart mends it); folded (elbow at 180°, also singular) it restarts. The two
    targets and folded starts below ended singular with the arm folded when every such stall gave up (on
    UR5e dls gave up 0.7 m short that way); they now end unreachable at the closest point."""
    S = rules
    args = dict(beyond=True, excess=0.5, tol=1e-4, at_stationary=False, singular=True, attempt=0, restarts=10,
                iterations=20, max_iter=500)
    assert S.after_stall(extended=0.999, **args) == S.GIVE_UP
    assert S.after_stall(extended=0.3, **args) == S.RESTART
    for t, q0 in [([1.0677, -1.7636, 0.0006], [0.6232, 0.091, np.pi]), ([-0.2738, 1.2848, 0.015], [2.6444, -0.8891, np.pi])]:
        for fast in (True, False):
            r = armik.solve(offset_arm, t, method="truncated", q0=q0, fast=fast)
            least = np.linalg.norm(np.subtract(t, offset_arm.base)) - R_OFFSET
            assert r.status is Status.UNREACHABLE and r.error <= least + 1e-4


SPHERE_ARM = """<mujoco><compiler angle="radian"/><worldbody><body name="upper">
  <joint name="yaw" axis="0 0 1"/><joint name="pitch" axis="0 1 0" range="-1.4 1.4"/>
  <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.02" mass="1"/><site name="hand" pos="0.5 0 0"/>
  </body></worldbody></mujoco>"""


@pytest.mark.parametrize("fast", [True, False])
def test_a_target_off_the_surface_of_an_arm_with_fewer_joints_than_task_rows_is_unreachable(fast):
    """Two joints moving a hand in 3-D (MyoElbow's case) reach a sphere of radius 0.5 m. A target inside it is
    off that surface: the solve ends at the closest point, 0.5 − ‖t‖ away, a stationary posture with both
    joints moving the hand independently: unreachable. (When every arm with m > n counted as singular, it
    ended singular after ten restarts.)"""
    import mujoco

    arm = armik.Arm.load(mujoco.MjModel.from_xml_string(SPHERE_ARM))
    rng = np.random.default_rng(2)
    for _ in range(10):
        u = rng.normal(size=3)
        u[2] = 0.5 * u[2]  # away from the poles, where the yaw axis lines up with the arm
        t = rng.uniform(0.40, 0.48) * u / np.linalg.norm(u)  # within the target clamp (max_reach / 4) of the surface
        r = armik.solve(arm, t, method="dls", fast=fast)
        assert r.status is Status.UNREACHABLE, r
        assert r.error == pytest.approx(0.5 - np.linalg.norm(t), abs=1e-4)


def folded_chain(ranges: tuple, tip: float) -> armik.Arm:
    """A 6-joint chain in a plane (all axes vertical, links 0.5 m × 4 and 0.25 m, tip `tip` m) with the
    joint ranges `ranges` (rad; None: unlimited), its last joint held folded by them."""
    from conftest_hypothesis import build_chain3d

    spec = build_chain3d(((0.0, 0.0, 0.1), (0.5, 0.0, 0.0), (0.5, 0.0, 0.0), (0.5, 0.0, 0.0), (0.5, 0.0, 0.0),
                          (0.25, 0.0, 0.0)), ((0.0, 0.0, 1.0),) * 6, ranges, (tip, 0.0, 0.0))
    return armik.Arm(spec.compile(), site="tip")


def lbfgs_reach(arm: armik.Arm, starts: int) -> float:
    """The oracle of an arm's reach: scipy's L-BFGS-B over the joint ranges from `starts` random postures."""
    from scipy.optimize import minimize

    def far(q):
        return -float(np.linalg.norm(arm.forward(q) - arm.base))
    bounds = list(zip(arm.lower, arm.upper, strict=True))
    return max(-minimize(far, q, method="L-BFGS-B", bounds=bounds).fun
               for q in arm.random_q(np.random.default_rng(0), starts))


def test_the_reach_search_finds_a_folded_last_joints_farthest_posture():
    """A 6-joint chain in a plane whose last joint is held folded at 163-180°: its farthest posture bends
    the joint before it to 113° the other way. Three climbs per search found a local maximum 45 mm short
    (2.050 m) in both searches, so they agreed; the least-error floor was then too high and sdls ended
    unreachable 34 mm short of the closest point. The oracle: scipy's L-BFGS-B over the joint ranges from
    50 random postures, and a descent from the answer of a far target."""
    from conftest_hypothesis import closest_slack, local_closest_point_violation

    arm = folded_chain((None, None, None, None, (-np.pi, np.radians(1.0)), (np.radians(163.0), np.pi)), 0.3)
    oracle = lbfgs_reach(arm, 50)
    assert arm.max_reach >= oracle - 1e-9 and arm.max_reach > 2.09, (arm.max_reach, oracle)
    target = np.array([20.5, 0.0, 0.1])
    r = armik.solve(arm, target, method="sdls")
    assert r.status is Status.UNREACHABLE
    assert local_closest_point_violation(arm, r.q, target, slack=closest_slack(arm, 1e-4)) is None


def test_an_error_below_the_floor_proves_the_reach_short_and_the_solve_goes_on():
    """A chain with its last joint folded (170-180°) whose reach the search finds 5.5 mm short (2.0914 m
    against 2.0970 by L-BFGS-B from 200 starts): a solve that gets closer than the floor this implies has
    shown the reach wrong, and the floor no longer ends it (`rules.at_floor`). Before, sdls stopped there,
    0.45 mm below the floor and 5 mm short of the closest point, and said unreachable."""
    arm = folded_chain((None, None, None, (np.radians(15.0), np.radians(16.0)), None, (np.radians(170.0), np.pi)),
                       0.15)
    target = np.array([4.182889722747622, 0.0, 0.1])
    least = float(np.linalg.norm(target - arm.base)) - lbfgs_reach(arm, 200)
    for fast in (True, False):
        r = armik.solve(arm, target, method="sdls", fast=fast)
        assert r.status is Status.UNREACHABLE and r.error <= least + 1e-4, (fast, r, least, arm.max_reach)
