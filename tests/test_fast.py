"""The fast paths equal the reference: each inverse's twin (armik.fast) and whole solves (armik.fast
on Python floats, armik.jit compiled when numba is installed) against solve(..., fast=False)."""

import dataclasses
import pickle

import numpy as np
import pytest

import armik
from armik import fast, inverses, jit
from conftest import random_reachable

METHODS = list(inverses.METHOD_INFO)
# Methods whose solves take few, well-conditioned steps: the same status on every target, the same
# iterations on all but at most 1 % of them, and q to 1e-11 where the iterations agree. (A solve
# that creeps along a joint limit, its error falling by 1e-12 a step, meets the stall test at an
# iteration that one rounding can move: there the reference's own count depends on the BLAS build.)
STEADY = ["dls", "adaptive_dls", "sdls", "truncated", "svd"]
# transpose and pinv run long (tens to hundreds of steps), some along nearly singular paths, where
# the same holds more often; most solves still agree to the last digits.
LONG = ["transpose", "pinv"]


@pytest.fixture(scope="module")
def human() -> armik.Arm:
    return armik.Arm.load("human")


# --- the twins of the inverses -------------------------------------------------------------

def jacobians(seed=0):
    """Random wide, square and tall Jacobians, rank-deficient ones, and nearly singular ones."""
    rng = np.random.default_rng(seed)
    out = [rng.normal(size=s) for s in [(2, 3), (3, 7), (2, 2), (3, 3), (2, 7), (3, 4)]]
    out.append(rng.normal(size=(3, 1)) @ rng.normal(size=(1, 7)))  # rank 1
    out.append(rng.normal(size=(3, 2)) @ rng.normal(size=(2, 7)))  # rank 2
    out.append(np.array([[0.0, 0.0, 0.0], [1.0, 0.6, 0.2]]))  # a stretched planar arm
    U, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    V, _ = np.linalg.qr(rng.normal(size=(7, 7)))
    for smin in (1e-2, 1e-4, 1e-9):
        out.append(U @ np.diag([0.8, 0.3, smin]) @ V[:, :3].T)
    out.append(np.zeros((2, 3)))
    return out


OPTIONS = {
    "transpose": [{}],
    "pinv": [{}, {"halving_tol": None}, {"halving_tol": 1e-12}],
    "svd": [{}, {"rcond": 0.1}],
    "truncated": [{}, {"threshold": 0.0}, {"threshold": 0.5}],
    "dls": [{}, {"damping": 0.0}, {"damping": 1e-6}, {"damping": 1.0}],
    "adaptive_dls": [{}, {"damping_max": 0.0}, {"epsilon": 0.5}],
    "sdls": [{}, {"gamma_max": 0.1}],
}


def test_every_method_has_a_twin():
    assert set(fast.INVERSES) == {info.inverse for info in inverses.METHOD_INFO.values()}
    assert set(OPTIONS) == set(METHODS)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("k", range(len(jacobians())))
def test_twin_equals_reference(method, k):
    J = jacobians()[k]
    ref = inverses.METHOD_INFO[method].inverse
    twin = fast.INVERSES[ref]
    rng = np.random.default_rng(k)
    for options in OPTIONS[method]:
        for scale in (1e-3, 0.3):
            e = scale * rng.normal(size=J.shape[0])
            want = ref(J, e, **options)
            got = np.array(twin(J, J.tolist(), e.tolist(), **options))
            assert got.shape == want.shape
            tol = 1e-10 * max(1.0, float(np.max(np.abs(want))))
            np.testing.assert_allclose(got, want, rtol=0, atol=tol, err_msg=f"{method} {options} J#{k}")


def test_twin_defers_to_reference_when_ill_conditioned():
    """dls with λ = 0 at a singularity: the twin returns exactly the reference's (filter-form) step."""
    J = np.array([[0.0, 0.0, 0.0], [1.0, 0.6, 0.2]])
    e = np.array([0.3, 0.1])
    assert fast.sym_solve(fast.gram(J), e.tolist()) is None
    np.testing.assert_array_equal(fast.dls(J, J.tolist(), e.tolist(), damping=0.0), inverses.dls(J, e, damping=0.0))


@pytest.mark.parametrize("m", [2, 3])
def test_closed_forms(m):
    rng = np.random.default_rng(m)
    for _ in range(200):
        J = rng.normal(size=(m, 7))
        A = J @ J.T
        e = rng.normal(size=m)
        for shift in (0.0, 0.01):
            y = fast.sym_solve(A.tolist(), e.tolist(), shift)
            np.testing.assert_allclose(y, np.linalg.solve(A + shift * np.eye(m), e), rtol=1e-11, atol=1e-13)
        assert fast.sym_eig_min(A.tolist()) == pytest.approx(np.linalg.eigvalsh(A)[0], rel=1e-9, abs=1e-14)
    A = np.diag([1.0, 1e-12, 1.0][:m])
    assert fast.sym_solve(A.tolist(), [1.0] * m) is None  # condition bound exceeded


# --- whole solves --------------------------------------------------------------------------

def solve_all(arm, targets, method, mode, **kw):
    """Solve every target with the reference loop ("reference"), armik.fast ("python") or the default path."""
    if mode == "reference":
        return [armik.solve(arm, t, method=method, fast=False, **kw) for t in targets]
    saved = jit.ENABLED
    jit.ENABLED = mode != "python"
    try:
        return [armik.solve(arm, t, method=method, **kw) for t in targets]
    finally:
        jit.ENABLED = saved


def compare(ref, got, q_tol):
    """(targets whose solves took another course, largest |Δq| of the returned postures over the others).

    The same course: the same status, iterations, restarts and attempt per history row, and every
    history row within 1e-6 (q, distance, sigma_min, manipulability) of the reference's."""
    differ, dq = [], 0.0
    for i, (a, b) in enumerate(zip(ref, got)):
        same = (a.status == b.status and a.iterations == b.iterations and a.restarts == b.restarts
                and np.array_equal(a.history.attempt, b.history.attempt))
        if same:
            ha, hb = a.history, b.history
            same = all(np.allclose(getattr(hb, k), getattr(ha, k), rtol=0, atol=1e-6)
                       for k in ("q", "distance", "sigma_min", "manipulability"))
        if not same:
            differ.append(i)
            continue
        dq = max(dq, float(np.max(np.abs(a.q - b.q))))
        assert b.error == pytest.approx(a.error, rel=0, abs=1e-8)
    return differ, dq


MODES = ["python", pytest.param("compiled", marks=pytest.mark.skipif(not jit.available(),
                                                                      reason=f"no compiled path: {jit.unavailable_reason}"))]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("arm_name", ["planar", "human"])
@pytest.mark.parametrize("method", STEADY)
def test_steady_methods_unchanged(arm_name, method, mode, planar, human):
    arm = planar if arm_name == "planar" else human
    _, targets = random_reachable(arm, 200, seed=11)
    ref, got = solve_all(arm, targets, method, "reference"), solve_all(arm, targets, method, mode)
    assert [r.status for r in ref] == [r.status for r in got]
    differ, dq = compare(ref, got, 1e-11)
    assert len(differ) <= 2, f"{method} on {arm_name}: iterations differ on targets {differ}"
    assert dq <= 1e-11, f"{method} on {arm_name}: q differs by {dq:.2e} rad"


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("arm_name", ["planar", "human"])
@pytest.mark.parametrize("method", LONG)
def test_long_methods_unchanged(arm_name, method, mode, planar, human):
    arm = planar if arm_name == "planar" else human
    _, targets = random_reachable(arm, 200, seed=11)
    ref = solve_all(arm, targets, method, "reference")
    got = solve_all(arm, targets, method, mode)
    differ, _ = compare(ref, got, 1e-6)
    assert len(differ) <= 4, f"{method} on {arm_name}: status/iterations differ on {len(differ)} of 200: {differ}"
    assert sum(a.status == b.status for a, b in zip(ref, got)) >= 196
    close = [np.max(np.abs(a.q - b.q)) <= 1e-9 for a, b in zip(ref, got) if a.iterations == b.iterations]
    assert np.mean(close) >= 0.95


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("method", ["dls", "adaptive_dls", "sdls"])
def test_unreachable_and_options_unchanged(method, mode, planar):
    """Out-of-reach targets (line search, damping boost, stall test) and non-default options."""
    far = [planar.base[:2] + 1.2 * planar.max_reach * np.array([np.cos(a), np.sin(a)])
           for a in np.linspace(0.2, 2.0, 8)]
    ref = solve_all(planar, far, method, "reference")
    got = solve_all(planar, far, method, mode)
    assert [r.status for r in ref] == [r.status for r in got]
    np.testing.assert_allclose([r.error for r in got], [r.error for r in ref], atol=1e-9)
    _, targets = random_reachable(planar, 40, seed=5)
    kw = dict(tol=1e-6, step_cap=0.2, clamp=0.05, restarts=3, seed=7, limits=False)
    differ, dq = compare(solve_all(planar, targets, method, "reference", **kw),
                         solve_all(planar, targets, method, mode, **kw), 1e-11)
    assert differ == [] and dq <= 1e-11


def test_compiled_equals_python_path(human):
    if not jit.available():
        pytest.skip(f"no compiled path: {jit.unavailable_reason}")
    _, targets = random_reachable(human, 100, seed=3)
    for method in jit.COMPILED:
        differ, dq = compare(solve_all(human, targets, method, "python"), solve_all(human, targets, method, "compiled"),
                             1e-11)
        assert len(differ) <= 2 and (dq <= 1e-11 or method in LONG), (method, differ, dq)


@pytest.mark.parametrize("method", METHODS)
def test_compiled_singular_steps(method, planar):
    """From the stretched start (Jᵀe = 0, JJᵀ singular) the kernel takes the reference's SVD forms itself."""
    if not jit.available():
        pytest.skip(f"no compiled path: {jit.unavailable_reason}")
    target = (0.5 * planar.max_reach, 0.0)
    before = dict(jit.STATS)
    a = armik.solve(planar, target, q0=np.zeros(3), method=method, fast=False)
    b = solve_all(planar, [target], method, "compiled", q0=np.zeros(3))[0]
    assert jit.STATS["compiled"] == before["compiled"] + 1 and jit.STATS["deferred"] == before["deferred"]
    assert a.status == b.status and np.all(np.isfinite(b.history.q))


@pytest.mark.parametrize("arm_name", ["planar", "human"])
def test_compiled_rows_hold_each_solves_history(arm_name, planar, human):
    """Solves written one after another into a jit.Rows (solve_many's workers) give exactly the
    outcomes of solves on their own, and the rows of all of them in order, also when the rows
    must grow mid-batch and when a history ends with the best posture repeated (out of reach)."""
    if not jit.available():
        pytest.skip(f"no compiled path: {jit.unavailable_reason}")
    arm = {"planar": planar, "human": human}[arm_name]
    _, targets = random_reachable(arm, 25, seed=11)
    box = arm.base + np.random.default_rng(12).uniform(-1, 1, (12, 3)) * arm.max_reach  # many out of reach: they
    if arm.task_dims == 2:
        box[:, 2] = targets[0, 2]  # in the arm's plane
    targets = np.vstack([targets, box, targets[:3]])  # stall, restart, end on their best
    rows = jit.Rows(arm, capacity=8)
    kw = dict(restarts=3)
    alone = [armik.solve(arm, t, _outcome=True, **kw)[0] for t in targets]
    into = [armik.solve(arm, t, _outcome=True, _rows=rows, **kw)[0] for t in targets]
    assert rows.solves == len(targets) and rows.capacity > 8  # it grew
    assert any(o.restarts for o in alone)
    assert any(o.q_rows[-1].tobytes() in {q.tobytes() for q in o.q_rows[:-1]}
               for o in alone if o.restarts)  # a history that ends by repeating its best posture
    for a, b in zip(alone, into):
        assert (a.status, a.error, a.iterations, a.restarts, a.q.tobytes()) == (b.status, b.error, b.iterations,
                                                                                b.restarts, b.q.tobytes())
        for x, y in zip(a[5:], b[5:]):
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes()
    for column, field in zip(rows.used_rows(), range(5, 10)):
        assert column.tobytes() == np.concatenate([o[field] for o in alone]).tobytes()


def test_fast_path_results_are_complete(planar):
    """Results of the fast path behave like any other: history fields, replace, pickle, determinism."""
    r = armik.solve(planar, (0.5, 0.5))
    h = r.history
    assert h.sigma_min.shape == h.manipulability.shape == (len(h),)
    assert h.jacobians.shape == (len(h), 2, 3)
    s = np.linalg.svd(h.jacobians[0], compute_uv=False)
    assert h.sigma_min[0] == s[-1] and h.manipulability[0] == np.prod(s)
    empty = dataclasses.replace(h, **{f.name: getattr(h, f.name)[:0] for f in dataclasses.fields(h)
                                      if getattr(h, f.name) is not None})
    assert len(empty) == 0 and empty.sigma_min.shape == (0,)
    r2 = pickle.loads(pickle.dumps(r))
    assert r2.q.tobytes() == r.q.tobytes() and np.array_equal(r2.history.sigma_min, h.sigma_min)
    assert armik.solve(planar, (0.5, 0.5)).q.tobytes() == r.q.tobytes()
    assert repr(r).startswith("IKResult(status='converged'")


def test_orientation_and_secondary_use_the_reference_loop(human):
    """Tasks the fast path does not cover give exactly the reference loop's result."""
    t = human.forward(human.q_home + 0.2)
    a = armik.solve(human, t, secondary="posture")
    b = armik.solve(human, t, secondary="posture", fast=False)
    assert a.q.tobytes() == b.q.tobytes()


@pytest.mark.parametrize("method", METHODS)
def test_velocity_ik_unchanged(method, planar, human):
    rng = np.random.default_rng(8)
    for arm in (planar, human):
        for q in arm.random_q(rng, 20):
            v = rng.normal(size=arm.task_dims) * 0.1
            want = armik.velocity_ik(arm, q, v, method=method, fast=False)
            got = armik.velocity_ik(arm, q, v, method=method)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * max(1.0, np.abs(want).max()))
