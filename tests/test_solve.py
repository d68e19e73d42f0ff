"""The solve loop: the lecture's example, random targets, the hard cases, bad input, determinism."""

import numpy as np
import pytest

import armik
from armik import ArmikError, Status
from conftest import random_reachable

ARMIK_METHODS = [m for m in armik.METHODS if m != "mink"]
LECTURE_Q0 = np.radians([10.0, 20.0, 30.0])
LECTURE_TARGET = (0.5, 0.5)


def check_invariants(arm, r, q0):
    """Properties every result must have, whatever its status."""
    h = r.history
    assert r.status in set(Status)
    assert np.all(np.isfinite(h.q)) and np.all(np.isfinite(h.endpoint)) and np.all(np.isfinite(h.distance))
    assert np.all(np.isfinite(h.sigma_min)) and np.all(np.isfinite(h.manipulability))
    np.testing.assert_array_equal(h.q[0], q0)
    np.testing.assert_array_equal(h.q[-1], r.q)
    assert len(h.q) == len(h.endpoint) == len(h.distance) == len(h.sigma_min) == len(h.attempt)
    np.testing.assert_allclose(h.distance, np.linalg.norm((h.endpoint - r.target)[:, : arm.task_dims], axis=1),
                               atol=1e-12)
    np.testing.assert_allclose(h.endpoint[-1], arm.forward(r.q), atol=1e-12)
    assert r.error == pytest.approx(h.distance[-1])
    assert (r.status is Status.CONVERGED) == (r.error <= r.tol)
    assert np.all(r.q >= arm.lower) and np.all(r.q <= arm.upper)
    assert r.iterations <= len(h.q) - 1


@pytest.mark.parametrize("method", ARMIK_METHODS)
def test_lecture_example(planar, method):
    r = armik.solve(planar, LECTURE_TARGET, q0=LECTURE_Q0, method=method)
    check_invariants(planar, r, LECTURE_Q0)
    assert r.status is Status.CONVERGED and r.error < 1e-4
    assert r.iterations <= (armik.DEFAULT_MAX_ITER if method == "transpose" else 100)
    np.testing.assert_allclose(planar.forward(r.q)[:2], LECTURE_TARGET, atol=1e-4)


@pytest.mark.parametrize("method", ["dls", "adaptive_dls", "sdls"])
def test_random_reachable_targets(planar, method):
    _, targets = random_reachable(planar, 500, seed=0)
    results = [armik.solve(planar, t, method=method) for t in targets]
    rate = np.mean([r.converged for r in results])
    assert rate >= 0.99, f"{method}: {rate:.3f}"
    for r in results[:50]:
        check_invariants(planar, r, planar.q_home)
    assert all(np.all(r.q >= planar.lower) and np.all(r.q <= planar.upper) for r in results)


def unreachable_cases(arm, n=6):
    """Targets 1.2 × max_reach away in directions the stretched arm can point to (shoulder range),
    with the closest reachable point: the stretched arm's tip in that direction."""
    lo, hi = arm.sample_bounds()
    angles = np.linspace(lo[0], hi[0], n + 2)[1:-1]
    dirs = np.column_stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)])
    return [(arm.base + 1.2 * arm.max_reach * d, arm.base + arm.max_reach * d) for d in dirs]


def oscillating_steps(history, min_step_deg=1.0):
    """How many consecutive step pairs turn back on each other (> 120°) with both steps > min_step_deg."""
    dq = np.diff(history.q, axis=0)
    count = 0
    for a, b in zip(dq[:-1], dq[1:]):
        big = min(np.abs(a).max(), np.abs(b).max()) > np.radians(min_step_deg)
        if big and a @ b < -0.5 * np.linalg.norm(a) * np.linalg.norm(b):
            count += 1
    return count


@pytest.mark.parametrize("arm_kind", ["planar", "planar_unlimited", "two_link"])
@pytest.mark.parametrize("method", ARMIK_METHODS)
def test_unreachable_targets(method, arm_kind, planar, two_link):
    arm = two_link if arm_kind == "two_link" else planar
    limits = arm_kind != "planar_unlimited"
    q0 = LECTURE_Q0 if arm is planar else np.radians([10.0, 20.0])
    for target, closest in unreachable_cases(arm):
        r = armik.solve(arm, target, q0=q0, method=method, limits=limits)
        assert r.status in (Status.UNREACHABLE, Status.SINGULAR), r
        assert np.all(np.isfinite(r.history.q))
        assert oscillating_steps(r.history) <= 4, r
        assert r.iterations < armik.DEFAULT_MAX_ITER / 2, r
        if method in ("dls", "adaptive_dls", "sdls"):
            assert r.status is Status.UNREACHABLE
            assert np.linalg.norm(r.endpoint - closest) < 1e-3, (r, r.endpoint, closest)


def test_plain_dls_two_cycle_is_handled():
    """The reference notes' case: lengths 0.30/0.25/0.10, target (0.5, 0.5), λ = 0.05 cycles without
    step control; with the line search and the shrinking step bound it stops at the optimum 0.0571 m."""
    arm = armik.Arm.load("planar", lengths=[0.30, 0.25, 0.10])
    r = armik.solve(arm, (0.5, 0.5), q0=LECTURE_Q0, method="dls", damping=0.05)
    assert r.status is Status.UNREACHABLE
    assert r.error == pytest.approx(np.hypot(0.5, 0.5) - 0.65, abs=1e-6)


def reachable_within_limits(arm, target, tol=1e-3, n=48):
    """Whether some posture on a grid over the ranges puts the (planar) endpoint within tol of target:
    an independent, brute-force check with the closed-form forward kinematics."""
    lengths = np.array(list({k: v for k, v in _segment_lengths(arm).items()}.values()))
    grids = np.meshgrid(*[np.linspace(lo, hi, n) for lo, hi in zip(*arm.sample_bounds())], indexing="ij")
    phi = np.cumsum(np.stack([g.ravel() for g in grids]), axis=0)
    xy = np.stack([lengths @ np.cos(phi), lengths @ np.sin(phi)], axis=1) + arm.base[:2]
    return bool(np.min(np.linalg.norm(xy - target, axis=1)) < tol)


def _segment_lengths(arm):
    arm.set_q(np.zeros(arm.n))
    pts = [arm.data.xanchor[j].copy() for j in arm.joint_ids] + [arm.endpoint().copy()]
    return {i: float(np.linalg.norm(b - a)) for i, (a, b) in enumerate(zip(pts[:-1], pts[1:]))}


@pytest.mark.parametrize("method", ["dls", "adaptive_dls", "sdls"])
@pytest.mark.parametrize("frac", [0.75, 0.85, 0.95])
def test_singular_start_escapes(planar, method, frac):
    q0 = np.zeros(3)  # stretched along +x: Jᵀe = 0 for a target on that line
    target = planar.base[:2] + np.array([frac * planar.max_reach, 0.0])
    assert reachable_within_limits(planar, target, tol=5e-3)
    J = planar.jacobian(q0)
    e = target - planar.forward(q0)[:2]
    assert np.allclose(J.T @ e, 0.0, atol=1e-15)
    r = armik.solve(planar, target, q0=q0, method=method)
    check_invariants(planar, r, q0)
    assert r.status is Status.CONVERGED


@pytest.mark.parametrize("method", ["dls", "adaptive_dls", "sdls"])
@pytest.mark.parametrize("frac", [0.2, 0.5, 0.9])
def test_singular_start_escapes_two_link(two_link, method, frac):
    q0 = np.zeros(2)
    r = armik.solve(two_link, (frac * two_link.max_reach, 0.0), q0=q0, method=method)
    check_invariants(two_link, r, q0)
    assert r.status is Status.CONVERGED
    # the closed-form two-link IK: cos θ₂ = (d² − l₁² − l₂²) / (2 l₁ l₂)
    d = frac * 2.0
    assert abs(r.q[1]) == pytest.approx(np.arccos((d**2 - 2.0) / 2.0), abs=1e-3)


def test_target_out_of_range_within_reach_is_unreachable(planar):
    """(0.3·reach, 0) lies within max_reach but no posture within the ranges reaches it."""
    target = (0.3 * planar.max_reach, 0.0)
    assert not reachable_within_limits(planar, target, tol=5e-3)
    r = armik.solve(planar, target, q0=np.zeros(3), method="dls")
    assert r.status is Status.UNREACHABLE and r.restarts == 10


@pytest.mark.parametrize("method", ["pinv", "svd", "truncated"])
def test_singular_start_pseudo_inverses_stay_finite(planar, method):
    q0 = np.zeros(3)
    r = armik.solve(planar, (0.5 * planar.max_reach, 0.0), q0=q0, method=method)
    check_invariants(planar, r, q0)
    steps = np.abs(np.diff(r.history.q, axis=0))
    jumps = np.diff(r.history.attempt) != 0  # a restart is not a step
    assert np.all(steps[~jumps] <= np.radians(5.0) + 1e-12)


def test_deterministic(planar):
    _, targets = random_reachable(planar, 20, seed=3)
    for method in ARMIK_METHODS:
        for t in targets[:5]:
            a = armik.solve(planar, t, method=method)
            b = armik.solve(planar, t, method=method)
            assert a.q.tobytes() == b.q.tobytes() and a.status == b.status and a.iterations == b.iterations


def test_restarts_are_seeded(planar):
    target = (0.5302, -0.5099)  # a target that needs restarts (local minimum against the shoulder limit)
    a = armik.solve(planar, target, method="dls", seed=2)
    b = armik.solve(planar, target, method="dls", seed=2)
    assert a.restarts > 0 and a.q.tobytes() == b.q.tobytes()
    assert a.converged


def test_no_restarts_ends_honestly(planar):
    r = armik.solve(planar, (0.5302, -0.5099), method="dls", restarts=0)
    assert r.status in (Status.UNREACHABLE, Status.SINGULAR, Status.CONVERGED)
    if not r.converged:
        assert r.restarts == 0


def test_max_iter_status(planar):
    r = armik.solve(planar, LECTURE_TARGET, q0=LECTURE_Q0, method="transpose", max_iter=2)
    assert r.status is Status.MAX_ITER and r.iterations == 2


def test_limits_clamping_keeps_q_in_range(planar):
    _, targets = random_reachable(planar, 100, seed=5)
    for t in targets:
        r = armik.solve(planar, t, method="dls")
        assert np.all(r.history.q >= planar.lower) and np.all(r.history.q <= planar.upper)


# --- bad input ---------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs,match", [
    ({"target": (np.nan, 0.5)}, "finite"),
    ({"target": (0.5, 0.5, 0.1, 0.2)}, "target must have"),
    ({"target": "abc"}, "target"),
    ({"q0": [0.1, 0.2]}, "3 values"),
    ({"q0": [np.inf, 0, 0]}, "finite"),
    ({"q0": np.radians([10, -20, 30])}, "outside the joint ranges"),
    ({"method": "newton"}, "dls"),
    ({"damping": -0.1}, "damping"),
    ({"tol": -1e-4}, "tol"),
    ({"tol": 0}, "tol"),
    ({"max_iter": 0}, "max_iter"),
    ({"method": "transpose", "damping": 0.1}, "unknown option"),
])
def test_bad_input(planar, kwargs, match):
    args = {"target": LECTURE_TARGET, "q0": LECTURE_Q0, **kwargs}
    before = planar.data.qpos.copy()
    with pytest.raises(ArmikError, match=match):
        armik.solve(planar, **args)
    np.testing.assert_array_equal(planar.data.qpos, before)  # no partial state


def test_bad_model_names(tmp_path):
    with pytest.raises(ArmikError, match="planar"):
        armik.Arm.load("octopus")
    with pytest.raises(ArmikError, match="no MJCF file"):
        armik.Arm.load(tmp_path / "missing.xml")
    with pytest.raises(ArmikError, match="sites: hand"):
        armik.Arm.load("planar", site="finger")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body>")
    with pytest.raises(ArmikError, match="could not load"):
        armik.Arm.load(bad)


# --- velocity IK -------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["pinv", "svd", "truncated", "dls", "adaptive_dls", "sdls"])
def test_velocity_ik_reproduces_endpoint_velocity(planar, method):
    q = np.radians([20.0, 60.0, 10.0])
    v = np.array([0.05, -0.02])  # m/s
    qdot = armik.velocity_ik(planar, q, v, method=method, **({"damping": 1e-6} if method == "dls" else {}))
    tol = 1e-4 if method in ("dls",) else 1e-9
    np.testing.assert_allclose(planar.jacobian(q) @ qdot, v, atol=tol)
    # and by finite differences of the forward kinematics along qdot
    h = 1e-6
    fd = (planar.forward(q + h * qdot) - planar.forward(q - h * qdot))[:2] / (2 * h)
    np.testing.assert_allclose(fd, v, atol=max(tol, 1e-8))


def test_velocity_ik_bad_input(planar):
    with pytest.raises(ArmikError):
        armik.velocity_ik(planar, np.zeros(3), [np.nan, 0.0])
