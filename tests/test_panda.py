"""The Franka Panda fixture and the Robotics Toolbox peer (armik.peers) of the 6-D pose benchmark."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import armik
from armik import ArmikError, peers

PANDA = Path(__file__).parent / "fixtures" / "panda.xml"
# Franka's published joint limits (rad), https://frankaemika.github.io/docs/control_parameters.html
Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
NO_RTB = ("roboticstoolbox-python is not installed (pip install roboticstoolbox-python), "
          "so there is no rtb model to compare with")


@pytest.fixture(scope="module")
def panda() -> armik.Arm:
    return armik.Arm.load(str(PANDA))


@pytest.fixture(scope="module")
def rtb():
    try:
        import roboticstoolbox
    except ImportError:
        pytest.skip(NO_RTB)
    return roboticstoolbox


@pytest.fixture(scope="module")
def ets(rtb):
    return peers.rtb_panda()


def configurations(panda, n=50, seed=11):
    rng = np.random.default_rng(seed)
    return np.vstack([rng.uniform(panda.lower, panda.upper, size=(n, panda.n)), READY, np.zeros(7),
                      Q_MIN, Q_MAX])


def test_mjcf_is_franka_panda(panda):
    assert panda.n == 7 and panda.site == "hand" and panda.task_dims == 3
    assert panda.joint_names == tuple(f"joint{i}" for i in range(1, 8))
    assert np.all(panda.model.jnt_type == 3)  # hinges
    np.testing.assert_array_equal(panda.lower, Q_MIN)
    np.testing.assert_array_equal(panda.upper, Q_MAX)
    np.testing.assert_allclose(panda.q_home, READY, rtol=0, atol=1e-15)
    if peers.PANDA_XML.is_file():  # peers finds the same file in a source tree
        assert peers.panda_arm().joint_names == panda.joint_names
    else:  # an installed armik has no tests/ beside it: the benchmark's peer says where the file lives
        with pytest.raises(ArmikError, match="tests/fixtures/panda.xml"):
            peers.panda_arm()
    assert peers.panda_arm(PANDA).joint_names == panda.joint_names


def test_flange_at_zero_posture(panda):
    # Franka's frame F at q = 0: x = a7 = 0.088, z = d1 + d3 + d5 - d_F = 0.333 + 0.316 + 0.384 - 0.107
    np.testing.assert_allclose(panda.forward(np.zeros(7)), [0.088, 0.0, 0.926], atol=1e-12)
    np.testing.assert_allclose(panda.site_rotation(np.zeros(7)), np.diag([1.0, -1.0, -1.0]), atol=1e-12)


def test_site_pose_equals_rtb_urdf_fk(panda, ets):
    Qs = configurations(panda)
    assert len(Qs) >= 20
    for q in Qs:
        T = ets.fkine(q).A
        np.testing.assert_allclose(panda.forward(q), T[:3, 3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(panda.site_rotation(q), T[:3, :3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(peers.site_pose(panda, q), T, rtol=0, atol=1e-9)


def test_site_pose_equals_rtb_dh_model_without_tool(panda, rtb):
    # A second, independent source: rtb's modified-DH Panda (its 0.1034 m gripper tool removed).
    from spatialmath import SE3

    dh = rtb.models.DH.Panda()
    dh.tool = SE3()
    for q in configurations(panda, n=25, seed=12):
        T = dh.fkine(q).A
        np.testing.assert_allclose(peers.site_pose(panda, q), T, rtol=0, atol=1e-9)


def test_rtb_model_has_the_same_joints_and_limits(ets):
    assert ets.n == 7
    np.testing.assert_array_equal(ets.qlim[0], Q_MIN)
    np.testing.assert_array_equal(ets.qlim[1], Q_MAX)


def test_pose_suite_is_seeded_in_range_and_reachable(panda):
    a, b = peers.rtb_pose_suite(30, seed=4, arm=panda), peers.rtb_pose_suite(30, seed=4, arm=panda)
    np.testing.assert_array_equal(a.T, b.T)
    assert a.q.shape == (30, 7) and a.T.shape == (30, 4, 4)
    assert np.all(a.q >= Q_MIN) and np.all(a.q <= Q_MAX)
    assert not np.array_equal(a.T, peers.rtb_pose_suite(30, seed=5, arm=panda).T)
    for q, T in zip(a.q, a.T):
        assert peers.pose_error(panda, q, T) == pytest.approx((0.0, 0.0), abs=1e-12)
        assert peers.pose_ok(panda, q, T)
    np.testing.assert_array_equal(a.positions, a.T[:, :3, 3])
    np.testing.assert_array_equal(a.rotations, a.T[:, :3, :3])


def test_pose_check_measures_position_rotation_and_ranges(panda):
    q = READY.copy()
    T = peers.site_pose(panda, q)
    off = T.copy()
    off[0, 3] += 2e-4
    assert peers.pose_error(panda, q, off)[0] == pytest.approx(2e-4, abs=1e-12)
    assert not peers.pose_ok(panda, q, off)
    c, s = np.cos(2e-3), np.sin(2e-3)
    turned = T.copy()
    turned[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ T[:3, :3]
    assert peers.pose_error(panda, q, turned)[1] == pytest.approx(2e-3, rel=1e-9)
    assert not peers.pose_ok(panda, q, turned)
    outside = q.copy()
    outside[3] = -0.05  # beyond joint4's upper limit (-0.0698)
    assert not peers.pose_ok(panda, outside, peers.site_pose(panda, outside))


def test_rtb_tol_guarantees_armik_criterion():
    # rtb stops at ½‖(p, θ)‖² < tol: this tol bounds both errors by 1e-4
    assert np.sqrt(2 * peers.RTB_TOL) <= peers.POSITION_TOL <= peers.ORIENTATION_TOL


def test_solve_rtb_meets_our_check_where_it_succeeds(panda, ets):
    suite = peers.rtb_pose_suite(20, seed=1, arm=panda)
    n_ok = 0
    for i, T in enumerate(suite.T):
        r = peers.solve_rtb(ets, T, panda.q_home, seed=i)
        assert r.q.shape == (7,) and r.seconds > 0 and r.iterations >= 1 and r.searches >= 1
        if r.success:
            assert r.residual < peers.RTB_TOL
            assert peers.pose_ok(panda, r.q, T)
            n_ok += 1
    assert n_ok >= 19
    again = [peers.solve_rtb(ets, suite.T[0], panda.q_home, seed=3).q for _ in range(2)]
    np.testing.assert_array_equal(*again)  # seeded restarts: the same answer


def test_default_tol_is_not_enough(panda, ets):
    # rtb's default tol (1e-6) stops up to ~1.4 mm away: on 40 targets, some miss 1e-4 m
    suite = peers.rtb_pose_suite(40, seed=0, arm=panda)
    misses = sum(not peers.pose_ok(panda, peers.solve_rtb(ets, T, panda.q_home, tol=1e-6, seed=i).q, T)
                 for i, T in enumerate(suite.T))
    assert misses >= 5


def test_bench_pose_peer_dict(ets):
    out = peers.bench_pose_peer(n=10, seed=0, repeats=1)
    assert out["n"] == 10 and out["tol"] == peers.RTB_TOL and out["rtb_version"] == peers.rtb_version()
    assert 0.9 <= out["success"] <= 1.0 and out["median_us"] > 0 and out["iterations_median"] >= 1
    assert out["worst_position_error"] <= 1e-4 and out["worst_rotation_error"] <= 1e-3


def test_missing_rtb_is_an_armik_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "roboticstoolbox", None)  # import roboticstoolbox -> ImportError
    with pytest.raises(armik.ArmikError, match="pip install roboticstoolbox-python"):
        peers.rtb_version()


def test_armik_does_not_import_peers_or_rtb():
    code = ("import sys, armik; armik.Arm.load('planar'); "
            "print('armik.peers' in sys.modules, 'roboticstoolbox' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
