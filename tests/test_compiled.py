"""The compiled core equals the reference loop: each method's compiled step against its numpy formula,
the compiled SVD against numpy's, whole solves (position, pose, secondary objectives) step for step,
velocity IK; and a method added by the documented route alone runs."""

from pathlib import Path

import numpy as np
import pytest

import armik
from armik import constraints
from armik.ik import compiled
from armik.ik.methods import METHOD_INFO, dispatch, linalg, register, unregister
from armik.ik.redundancy import null_space_step, null_step_compiled
from conftest import random_reachable

METHODS = [m for m in METHOD_INFO if METHOD_INFO[m].code is not None]
OPTIONS = {
    "transpose": [{}],
    "pinv": [{}, {"halving_tol": None}, {"halving_tol": 1e-12}],
    "svd": [{}, {"rcond": 0.1}],
    "truncated": [{}, {"threshold": 0.0}, {"threshold": 0.5}],
    "dls": [{}, {"damping": 0.0}, {"damping": 1e-6}, {"damping": 1.0}],
    "adaptive_dls": [{}, {"damping_max": 0.0}, {"epsilon": 0.5}],
    "sdls": [{}, {"gamma_max": 0.1}, {"effectors": 2}],
    "lm": [{}, {"damping_gain": 0.0, "damping_min": 0.0}, {"damping_gain": 10.0}],
}


def jacobians(seed=0):
    """Wide, square, tall, 6-row (pose), rank-deficient and nearly singular Jacobians."""
    rng = np.random.default_rng(seed)
    out = [rng.normal(size=s) for s in [(2, 3), (3, 7), (2, 2), (3, 3), (2, 7), (3, 4), (6, 7), (5, 3), (6, 9)]]
    out.append(rng.normal(size=(3, 1)) @ rng.normal(size=(1, 7)))  # rank 1
    out.append(rng.normal(size=(3, 2)) @ rng.normal(size=(2, 7)))  # rank 2
    out.append(np.array([[0.0, 0.0, 0.0], [1.0, 0.6, 0.2]]))  # a stretched planar arm
    U, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    V, _ = np.linalg.qr(rng.normal(size=(7, 7)))
    for smin in (1e-2, 1e-4, 1e-9):
        out.append(U @ np.diag([0.8, 0.3, smin]) @ V[:, :3].T)
    out.append(np.zeros((2, 3)))
    return out


def condition(Jf):
    """κ(J_f) = σ_max/σ_min over the nonzero singular values."""
    s = np.linalg.svd(Jf, compute_uv=False)
    s = s[s > 1e-13 * max(s[0], 1e-300)]
    return s[0] / s[-1] if s.size else 1.0


def tolerance(Jf, want):
    """Rounding of a step through JJᵀ: about eps·κ(J_f)² relative."""
    return max(1e-9, 1e-15 * condition(Jf) ** 2) * max(1.0, float(np.max(np.abs(want))))


def compiled_step(method, J, e, free, options):
    m, n = J.shape
    p0, p1, kappa = METHOD_INFO[method].kernel_params({**METHOD_INFO[method].options, **options})
    dq = np.empty(n)
    dispatch.step(METHOD_INFO[method].code, np.ascontiguousarray(J), m, free, e.copy(), p0, p1, kappa,
                  np.zeros((6, 6)), np.empty(6), dq)
    return dq


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("k", range(len(jacobians())))
def test_compiled_step_equals_the_formula(method, k):
    J = jacobians()[k]
    info = METHOD_INFO[method]
    rng = np.random.default_rng(k)
    for options in OPTIONS[method]:
        if options.get("effectors") == 2 and J.shape[0] < 4:
            continue
        if method == "pinv" and options.get("halving_tol") == 1e-12 and condition(J) > 1e3:
            continue  # ‖(I − JJ⁺)Δe‖ is rounding (≈ eps·κ) compared with 1e-12: how often to halve is noise
        for free in (np.ones(J.shape[1], dtype=bool), rng.random(J.shape[1]) > 0.3):
            for scale in (1e-3, 0.3):
                e = scale * rng.normal(size=J.shape[0])
                want = np.where(free, info.inverse(J * free, e, **{**info.options, **options}), 0.0)
                got = compiled_step(method, J, e, free, options)
                tol = tolerance(J * free, want)
                np.testing.assert_allclose(got, want, rtol=0, atol=tol, err_msg=f"{method} {options} J#{k}")


@pytest.mark.parametrize("method, options", [("truncated", {}), ("svd", {"rcond": 1e-3})])
def test_a_pose_step_truncates_as_the_formula_just_under_the_threshold(method, options):
    """6-row Jacobians whose least σ is just under what the method cuts (σ_min/σ_max = 0.0099 for truncated's
    0.01, 0.00099 for rcond 1e-3): the compiled step cuts it as the formula does. The closed-form solve's
    condition test above three rows is a lower bound (max Aᵢᵢ over the least Cholesky pivot), which these
    JJᵀ pass (asserted), so the step must not trust it (a human-arm pose solve with truncated converged in 26
    iterations compiled and ran out of its budget in the reference)."""
    info = METHOD_INFO[method]
    cut = options.get("rcond", 0.01)
    rng = np.random.default_rng(31)
    passed = 0
    for _ in range(20):
        U, _r = np.linalg.qr(rng.normal(size=(6, 6)))
        V, _r = np.linalg.qr(rng.normal(size=(7, 7)))
        J = U @ np.diag([1.0, 0.7, 0.3, 0.14, 0.13, 0.99 * cut]) @ V[:, :6].T
        A = J @ J.T
        pivots = np.diag(np.linalg.cholesky(A)) ** 2
        passed += np.max(np.diag(A)) / np.min(pivots) <= info.kernel_params({**info.options, **options})[2]
        e = rng.normal(size=6)
        want = info.inverse(J, e, **{**info.options, **options})
        np.testing.assert_allclose(compiled_step(method, J, e, np.ones(7, dtype=bool), options), want, atol=1e-10)
    assert passed >= 5  # the lower bound would have let these through


@pytest.mark.parametrize("k", range(len(jacobians())))
def test_jacobi_svd_equals_numpy(k):
    J = jacobians()[k]
    free = np.ones(J.shape[1], dtype=bool)
    U, s, Vt = linalg.svd(np.ascontiguousarray(J), J.shape[0], free)
    want = np.linalg.svd(J, compute_uv=False)
    np.testing.assert_allclose(s, want, rtol=0, atol=1e-13 * max(1.0, want[0]))
    np.testing.assert_allclose((U * s) @ Vt, J, atol=1e-13 * max(1.0, want[0]))
    keep = s > 1e-10 * max(s[0], 1e-300)
    np.testing.assert_allclose(Vt[keep] @ Vt[keep].T, np.eye(keep.sum()), atol=1e-12)


@pytest.mark.parametrize("k2", [2, 4, 6, 8])
def test_round_robin_meets_every_pair_once_a_sweep(k2):
    pairs = [tuple(sorted(linalg._partner(k2, r, i))) for r in range(k2 - 1) for i in range(k2 // 2)]
    assert sorted(pairs) == [(a, b) for a in range(k2) for b in range(a + 1, k2)]
    for r in range(k2 - 1):  # a round's pairs share no row: the processor may overlap them
        rows = [x for i in range(k2 // 2) for x in linalg._partner(k2, r, i)]
        assert sorted(rows) == list(range(k2))


@pytest.mark.parametrize("k", range(2, 13))
def test_the_sweep_table_holds_every_pair_once(k):
    flat = linalg.ROUND_ROBIN[k, :k * (k - 1)]
    assert sorted(zip(flat[::2], flat[1::2], strict=True)) == [(a, b) for a in range(k) for b in range(a + 1, k)]


@pytest.mark.parametrize("m", range(1, 7))
def test_jacobi_svd_of_every_shape_equals_numpy(m):
    """Every k = min(m, n) the arms give (odd ones sit a row out each round), wide and tall."""
    rng = np.random.default_rng(m)
    for n in range(1, 8):
        J = rng.normal(size=(m, n)) * rng.uniform(0.01, 2.0, size=n)
        U, s, Vt = linalg.svd(J, m, np.ones(n, dtype=bool))
        want = np.linalg.svd(J, compute_uv=False)
        np.testing.assert_allclose(s, want, rtol=0, atol=1e-13 * want[0])
        np.testing.assert_allclose((U * s) @ Vt, J, atol=1e-13 * want[0])
        np.testing.assert_allclose(U.T @ U, np.eye(min(m, n)), atol=1e-13)
        np.testing.assert_allclose(Vt @ Vt.T, np.eye(min(m, n)), atol=1e-13)


@pytest.mark.parametrize("rank", [6, 5, 4, 2])
def test_jacobi_svd_of_a_rank_deficient_j_settles(rank):
    """Pinned joints or a stretched arm make J rank-deficient: the sweeps still stop within a few
    (rounding-sized rows left alone; they ran all 60 before) and the SVD still equals numpy's."""
    rng = np.random.default_rng(rank)
    J = rng.normal(size=(6, rank)) @ rng.normal(size=(rank, 7))  # 6×7 of rank `rank`
    for free in (np.ones(7, dtype=bool), np.arange(7) != 3, np.arange(7) < 5, np.arange(7) % 2 == 0):
        Jf = np.ascontiguousarray(J * free)
        X = np.hstack([Jf, np.eye(6)])  # the wide case: the rows of Jf, rotated, and the rotation beside them
        sweeps = linalg.jacobi_sweeps(X, 6, 7)
        assert sweeps <= 12, sweeps
        U, s, Vt = linalg.svd(Jf, 6, free)
        want = np.linalg.svd(Jf, compute_uv=False)
        np.testing.assert_allclose(s, want, rtol=0, atol=1e-13 * want[0])
        np.testing.assert_allclose((U * s) @ Vt, Jf, atol=1e-13 * want[0])


@pytest.mark.parametrize("k", range(len(jacobians())))
def test_null_space_step_equals_the_pinv_projector(k):
    J = jacobians()[k]
    rng = np.random.default_rng(k)
    free = rng.random(J.shape[1]) > 0.2
    d = rng.normal(size=J.shape[1])
    out = np.empty(J.shape[1])
    null_step_compiled(np.ascontiguousarray(J), J.shape[0], free, d, np.empty((6, 6)), np.empty(6), out)
    np.testing.assert_allclose(out, null_space_step(J * free, d * free), rtol=0, atol=tolerance(J * free, d))


def near_body(arm, result) -> bool:
    """Whether a solve's path came within the zone where the body shapes the step: there a decision at
    the margin (a trial accepted or halved) turns on the last rounding, so the two loops can part."""
    pairs, reach = arm.constraints.pairs, arm.constraints.margin + constraints.BODY_ZONE_M
    if not len(pairs):
        return False
    for q in result.history.q:
        arm.set_q(q)
        if constraints.clearance(arm.model, arm.data, pairs, reach, arm.constraints.shapes)[0] < reach:
            return True
    return False


def agreement(arm, targets, **kw):
    """(statuses equal on all, fraction with equal iterations, largest q difference where they agree).
    Solves that pass near the body (`near_body`) count for the statuses and, when both converge, must
    both keep the body margin; their iterations and postures are not compared."""
    same_status, same_its, dq, compared = True, 0, 0.0, 0
    for i, t in enumerate(targets):
        extra = {k: (v[i] if k == "orientation" else v) for k, v in kw.items()}
        a, b = armik.solve(arm, t, **extra), armik.solve(arm, t, fast=False, **extra)
        same_status &= a.status == b.status
        if near_body(arm, b) or near_body(arm, a):
            for r in (a, b):
                assert arm.admissible(r.q, arm.constraints.margin - 1e-9)[0]
            continue
        compared += 1
        if a.iterations == b.iterations:
            same_its += 1
            dq = max(dq, float(np.max(np.abs(a.q - b.q))))
    assert compared >= 0.5 * len(targets)  # most paths stay clear of the body
    return same_status, same_its / compared, dq


@pytest.fixture(scope="module")
def human():
    return armik.Arm.load("human")


def suite(arm, n, seed):
    Q, T = random_reachable(arm, n, seed)
    far = [arm.base + 1.3 * arm.max_reach * np.r_[np.cos(a), np.sin(a), 0.0] for a in np.linspace(0, 3, 4)]
    return Q, np.vstack([T, far])


@pytest.mark.parametrize("method", ["dls", "adaptive_dls", "sdls", "truncated", "svd", "pinv", "transpose"])
@pytest.mark.parametrize("arm_name", ["planar", "human"])
def test_position_solves_equal_the_reference(method, arm_name, planar, human):
    """The same status on every target; the same iterations on nearly all (a solve that meets the stall
    test, or the clamping of a joint exactly at its limit, at a step one rounding can move is the
    exception), and q to 1e-8 rad where they agree."""
    arm = planar if arm_name == "planar" else human
    _, T = suite(arm, 24, seed=1)
    ok, its, dq = agreement(arm, T, method=method)
    # transpose runs hundreds of short steps: on the 7-joint arm rounding drifts along the null space
    # (the endpoint does not notice), so its postures agree less closely
    # (2e-8: with the de Leva planar arm one svd solve's postures end 1.04e-8 rad apart, rounding over its steps)
    # (1e-7 for the plain pseudo-inverses: beyond reach they now restart from stalls that are not singular, and
    # their J⁺ near the stretched arm magnifies rounding by 1/σ_min: two far planar targets end 8.3e-8 rad apart)
    slack = 1e-3 if method == "transpose" else 1e-7 if method in ("pinv", "svd") else 2e-8
    assert ok and its >= (0.9 if method != "transpose" else 0.8) and dq < slack, (ok, its, dq)


@pytest.mark.parametrize("method", ["dls", "sdls", "pinv"])
def test_pose_solves_equal_the_reference(method, human):
    Q, T = random_reachable(human, 16, seed=2)
    R = [human.site_rotation(q) for q in Q]
    ok, its, dq = agreement(human, T, method=method, orientation=R)
    assert ok and its >= 0.85 and dq < 1e-8, (ok, its, dq)


@pytest.mark.parametrize("secondary", ["posture", "limits", "manipulability"])
@pytest.mark.parametrize("method", ["dls", "sdls"])
def test_secondary_solves_equal_the_reference(method, secondary, human):
    _, T = random_reachable(human, 10 if secondary == "manipulability" else 16, seed=3)
    ok, its, dq = agreement(human, T, method=method, secondary=secondary)
    # the manipulability gradient is a central difference (÷ 2·1e-6 rad): rounding grows to ~1e-7 rad
    assert ok and its >= 0.8 and dq < 1e-6, (ok, its, dq)


FIXTURES = Path(__file__).parent / "fixtures"


@pytest.mark.parametrize("fixture, site, method, secondary", [
    ("slide_arm.xml", "tool", "transpose", "posture"), ("slide_arm.xml", "tool", "dls", "posture"),
    ("free_base_arm.xml", None, "lm", None), ("free_base_arm.xml", None, "dls", "posture"),
    ("puma560.xml", "flange", "dls", None)])
def test_robot_fixtures_solve_as_the_reference(fixture, site, method, secondary):
    """Other chains than the bundled arms (slide joints, an unlimited hinge on a free base, the PUMA), six
    reachable targets and one beyond reach each: the same status, iterations and posture. Two forks this
    found: the reference's null-space step left ~1e-17 on a joint dropped at its limit, which moved it one
    rounding inside, where it was no longer dropped (the slide arm, transpose, posture: converged against
    max_iter); and two attempts 2π apart on the unlimited hinge reached the same closest point, whose
    merits rounding ordered differently in the two loops (free base, lm, beyond reach: q 2π apart)."""
    arm = armik.Arm.load(str(FIXTURES / fixture), **({"site": site} if site else {}))
    Q = arm.random_q(np.random.default_rng(7), 6)
    far = arm.base + 1.4 * arm.max_reach * np.array([1.0, 0.3, 0.2])
    for t in [*(arm.forward(q) for q in Q), far]:
        a = armik.solve(arm, t, method=method, secondary=secondary)
        b = armik.solve(arm, t, method=method, secondary=secondary, fast=False)
        assert (a.status, a.iterations) == (b.status, b.iterations), (t, a, b)
        assert np.max(np.abs(a.q - b.q)) < 1e-8, (t, a.q - b.q)


def test_a_rounding_sized_push_leaves_a_joint_at_its_limit_free():
    """`rules.pushed_hardest` drops a joint at a limit that the step pushes outward, not one whose component
    is rounding (a joint the task cannot move: the PUMA's forearm roll, for the flange on its axis). Before,
    the sign of that rounding decided whether the posture objective could pull the joint off its limit,
    and the two loops' rounding differed: on this start they parted at the second step."""
    from armik.ik import rules

    lo, hi, free = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0]), np.ones(3, dtype=bool)
    q = np.array([-1.0, 0.2, 1.0])
    assert rules.pushed_hardest(free, q, lo, hi, np.array([-1e-17, 0.3, 1e-3])) == 2
    assert rules.pushed_hardest(free, q, lo, hi, np.array([-1e-17, 0.3, 1e-17])) == -1
    assert rules.pushed_hardest(free, q, lo, hi, np.array([-0.2, 0.3, 1e-3])) == 0
    puma = armik.Arm.load(str(FIXTURES / "puma560.xml"), site="flange")
    q0 = np.array([0.7698231392612378, -0.09775858011966176, -0.30514896233221167, puma.lower[3],
                   0.1002569201067931, 2.3520850494585144])  # a sweep's start: the roll at its lower limit
    t = np.array([0.28647948265162015, -0.004825581178389465, 1.0021821605653327])
    a = armik.solve(puma, t, q0=q0, secondary="posture")
    b = armik.solve(puma, t, q0=q0, secondary="posture", fast=False)
    assert a.converged and b.converged
    rows = min(len(a.history), len(b.history)) - 1  # (the polishing may end a step apart: its settle test)
    np.testing.assert_allclose(a.history.q[:rows], b.history.q[:rows], atol=1e-8)
    assert min(a.q[3], b.q[3]) > puma.lower[3] + 1.0  # off its limit, toward q_home's 0


def test_the_history_rows_are_the_references(planar):
    a = armik.solve(planar, (0.5, 0.5), q0=np.radians([10, 20, 30]))
    b = armik.solve(planar, (0.5, 0.5), q0=np.radians([10, 20, 30]), fast=False)
    for f in ("q", "endpoint", "distance", "attempt", "jacobians", "sigma_min", "manipulability"):
        np.testing.assert_allclose(getattr(a.history, f), getattr(b.history, f), atol=1e-12, err_msg=f)
    assert a.history.orientation_error is None and len(a.history) == a.iterations + 1


@pytest.mark.parametrize("method", METHODS)
def test_velocity_ik_equals_the_reference(method, planar, human):
    for arm, v in ((planar, [0.1, -0.2]), (human, [0.1, 0.0, -0.05])):
        q = arm.random_q(np.random.default_rng(0))
        a = armik.velocity_ik(arm, q, v, method=method)
        b = armik.velocity_ik(arm, q, v, method=method, fast=False)
        np.testing.assert_allclose(a, b, atol=1e-10)
        if method in ("pinv", "svd"):  # the exact inverse: J q̇ = ẋ
            np.testing.assert_allclose(arm.jacobian(q) @ a, v, atol=1e-10)


def test_a_method_added_by_the_documented_route_runs(planar):
    """The README's route: an inverse(J, e, **options) registered by name, nothing else."""

    def gauss_newton(J, e, shrink=1.0):
        return shrink * np.linalg.lstsq(J, e, rcond=None)[0]

    register("toy_gn", gauss_newton, options={"shrink": 0.5}, step_cap_deg=20.0)
    try:
        r = armik.solve(planar, (0.5, 0.5), q0=np.radians([10, 20, 30]), method="toy_gn", shrink=0.8)
        assert r.converged and r.method == "toy_gn"
        assert np.all(np.abs(np.diff(r.history.q, axis=0)) <= np.radians(20) + 1e-12)
        assert "toy_gn" in armik.METHOD_INFO
        many = armik.solve_many(planar, [(0.5, 0.5), (0.3, 0.4)], method="toy_gn")
        assert all(m.converged for m in many)
    finally:
        unregister("toy_gn")
    with pytest.raises(armik.ArmikError, match="unknown method"):
        armik.solve(planar, (0.5, 0.5), method="toy_gn")


def test_compiled_solves_leave_the_data_at_the_returned_posture(planar):
    r = armik.solve(planar, (0.9, 0.9))  # out of reach: ends at the best posture
    np.testing.assert_allclose(planar.endpoint(), r.endpoint, atol=1e-15)
    assert compiled.LIBMUJOCO


def test_restart_tables_are_kept_per_arm_and_its_ranges(monkeypatch):
    """Drawing admissible restart postures costs more than a solve, so the table is kept: the same draws
    as `random_q` with the seed, drawn again only when the ranges change; a simulation that solves at
    every control step (alternating with velocity IK) draws it once, not at every step."""
    arm = armik.Arm.load("human")
    a = compiled.restart_table(arm, 0, 10)
    assert compiled.restart_table(arm, 0, 10) is a and not a.flags.writeable
    np.testing.assert_array_equal(a, arm.random_q(np.random.default_rng(0), size=10))
    assert compiled.restart_table(arm, 1, 10) is not a
    arm.upper[1] = arm.lower[1] + 0.5 * (arm.upper[1] - arm.lower[1])  # a narrower range: new draws
    narrow = compiled.restart_table(arm, 0, 10)
    assert narrow is not a and np.all(narrow[:, 1] <= arm.upper[1])

    from armik import simulate as sim
    human = armik.Arm.load("human")
    draws = []
    original = type(human).random_q

    def counted(self, *args, **kwargs):
        draws.append(1)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(sim, "_SKIP_CONVERGED_SOLVES", False)
    monkeypatch.setattr(type(human), "random_q", counted)
    r = sim.simulate_reach(human, human.forward(human.q_home) + np.array([0.1, 0.1, 0.1]), duration=0.2, hold=0.0)
    assert len(r.time) > 100 and len(draws) <= 1, len(draws)
