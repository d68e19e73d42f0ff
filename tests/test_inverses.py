"""Each inverse against an independent form of its formula."""

import numpy as np
import pytest

from types import SimpleNamespace

from armik.ik.methods import adaptive_dls, dls, pinv, sdls, svd, transpose, truncated

# the inverses by name, as the formulas' files define them
inv = SimpleNamespace(transpose=transpose.inverse, pinv=pinv.inverse, svd=svd.inverse, truncated=truncated.inverse,
                      dls=dls.inverse, dls_svd=dls.inverse_svd, adaptive_dls=adaptive_dls.inverse, sdls=sdls.inverse,
                      chiaverini_damping=adaptive_dls.chiaverini_damping,
)


def _clamp_max_abs(x, bound):
    """The compiled ClampMaxAbs (in place), on a copy."""
    from armik.ik.methods.linalg import clamp_max_abs

    y = np.array(x, dtype=float)
    clamp_max_abs(y, bound)
    return y


inv.clamp_max_abs = _clamp_max_abs


def jacobians(seed=0):
    """Random wide (redundant), square and tall Jacobians, plus rank-deficient ones."""
    rng = np.random.default_rng(seed)
    out = [rng.normal(size=s) for s in [(2, 3), (3, 7), (2, 2), (3, 3), (6, 7)]]
    a = rng.normal(size=(3, 1))
    out.append(a @ rng.normal(size=(1, 7)))  # rank 1
    out.append(np.array([[0.0, 0.0, 0.0], [1.0, 0.6, 0.2]]))  # a stretched planar arm: rank 1
    return out


@pytest.mark.parametrize("J", jacobians())
@pytest.mark.parametrize("lam", [0.0, 0.01, 0.05, 1.0])
def test_dls_equals_svd_filter_form(J, lam):
    e = np.random.default_rng(1).normal(size=J.shape[0])
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    # Σ σᵢ/(σᵢ² + λ²) vᵢuᵢᵀΔe, written out term by term (σᵢ = 0 contributes nothing).
    expected = sum((si / (si**2 + lam**2) if si > 1e-13 * s[0] else 0.0) * Vt[i] * (U[:, i] @ e)
                   for i, si in enumerate(s))
    np.testing.assert_allclose(inv.dls(J, e, damping=lam), expected, atol=1e-9)
    np.testing.assert_allclose(inv.dls_svd(J, e, damping=lam), expected, atol=1e-9)


@pytest.mark.parametrize("J", jacobians())
def test_pinv_svd_truncated0_equal_numpy_pinv(J):
    e = np.random.default_rng(2).normal(size=J.shape[0])
    expected = np.linalg.pinv(J) @ e
    np.testing.assert_allclose(inv.svd(J, e), expected, atol=1e-9)
    np.testing.assert_allclose(inv.truncated(J, e, threshold=0.0), expected, atol=1e-9)
    if np.linalg.matrix_rank(J) == J.shape[0]:  # the halving rule acts only when J loses rank
        np.testing.assert_allclose(inv.pinv(J, e), expected, atol=1e-9)
    np.testing.assert_allclose(inv.pinv(J, e, halving_tol=None), expected, atol=1e-9)


def test_pinv_right_inverse_for_redundant_arm():
    J = np.random.default_rng(3).normal(size=(3, 7))
    e = np.array([0.1, -0.2, 0.05])
    np.testing.assert_allclose(J @ inv.pinv(J, e), e, atol=1e-12)  # J J⁺ = I at full row rank


def test_pinv_halving_only_at_singularity():
    J = np.array([[0.0, 0.0, 0.0], [1.0, 0.6, 0.2]])  # stretched along x: no motion in x possible
    e = np.array([0.3, 0.1])  # x part cannot be produced
    # (I − JJ⁺)e = (0.3, 0): halve until 0.3 / 2^k <= tol, i.e. k = 12 for tol = 1e-4
    k = int(np.ceil(np.log2(0.3 / 1e-4)))
    np.testing.assert_allclose(inv.pinv(J, e, halving_tol=1e-4), np.linalg.pinv(J) @ e / 2**k, atol=1e-15)


def test_truncated_drops_small_singular_values():
    U, _ = np.linalg.qr(np.random.default_rng(4).normal(size=(3, 3)))
    V, _ = np.linalg.qr(np.random.default_rng(5).normal(size=(7, 7)))
    s = np.array([1.0, 0.1, 1e-4])
    J = U @ np.diag(s) @ V[:, :3].T
    e = np.array([0.2, -0.1, 0.3])
    kept = sum(V[:, i] * (U[:, i] @ e) / s[i] for i in range(2))
    np.testing.assert_allclose(inv.truncated(J, e, threshold=0.01), kept, atol=1e-12)


def test_transpose_step_minimises_linear_error_along_gradient():
    rng = np.random.default_rng(6)
    J, e = rng.normal(size=(2, 3)), rng.normal(size=2)
    step = inv.transpose(J, e)
    g = J.T @ e
    alpha = np.dot(step, g) / np.dot(g, g)
    cost = lambda a: np.sum((e - a * J @ g) ** 2)
    assert cost(alpha) < cost(alpha * 1.01) and cost(alpha) < cost(alpha * 0.99)
    np.testing.assert_allclose(step / np.linalg.norm(step), g / np.linalg.norm(g), atol=1e-12)


def test_transpose_zero_when_error_unproducible():
    J = np.array([[0.0, 0.0, 0.0], [1.0, 0.6, 0.2]])
    assert not np.any(inv.transpose(J, np.array([0.5, 0.0])))


def test_adaptive_dls_is_undamped_far_from_singularity_and_dls_near_it():
    J = np.diag([1.0, 0.5]) @ np.eye(2, 3)
    e = np.array([0.1, 0.2])
    np.testing.assert_allclose(inv.adaptive_dls(J, e, damping_max=0.1, epsilon=0.05), np.linalg.pinv(J) @ e, atol=1e-12)
    Js = np.diag([1.0, 0.01]) @ np.eye(2, 3)
    lam = 0.1 * np.sqrt(1 - (0.01 / 0.05) ** 2)
    np.testing.assert_allclose(inv.adaptive_dls(Js, e, damping_max=0.1, epsilon=0.05), inv.dls(Js, e, damping=lam),
                               atol=1e-12)


def test_sdls_bounds_and_small_error_limit():
    rng = np.random.default_rng(7)
    for _ in range(20):
        J = rng.normal(size=(3, 7))
        e = rng.normal(size=3)
        step = inv.sdls(J, e)
        assert np.max(np.abs(step)) <= np.pi / 4 + 1e-12  # Δθ = ClampMaxAbs(Σφᵢ, γ_max)
    # For a tiny error no clamp is active and SDLS is the pseudo-inverse step.
    J = rng.normal(size=(2, 3))
    e = 1e-6 * rng.normal(size=2)
    np.testing.assert_allclose(inv.sdls(J, e), np.linalg.pinv(J) @ e, atol=1e-15)


def test_sdls_damps_a_near_singular_direction_more():
    # One direction with σ = 1e-3: the pseudo-inverse step is huge, SDLS limits it to γᵢ.
    J = np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 1e-3]])
    e = np.array([0.0, 0.01])
    assert np.max(np.abs(np.linalg.pinv(J) @ e)) > 5
    assert np.max(np.abs(inv.sdls(J, e))) <= np.pi / 4 + 1e-12


def test_clamp_max_abs():
    np.testing.assert_allclose(inv.clamp_max_abs(np.array([2.0, -4.0]), 1.0), [0.5, -1.0])
    np.testing.assert_allclose(inv.clamp_max_abs(np.array([0.2, -0.4]), 1.0), [0.2, -0.4])


def test_lm_is_dls_with_the_error_scaled_damping():
    """Levenberg–Marquardt (Chan & Lawrence): DLS with λ² = k·½‖e‖² + λ_min²; Gauss–Newton as e → 0."""
    from armik.ik.methods import lm

    rng = np.random.default_rng(11)
    for J in jacobians():
        for scale in (1e-6, 0.05, 0.5):
            e = scale * rng.normal(size=J.shape[0])
            lam = np.sqrt(2.0 * 0.5 * (e @ e) + 1e-3**2)
            np.testing.assert_allclose(lm.inverse(J, e, damping_gain=2.0), inv.dls(J, e, damping=lam), atol=1e-9)
    J = rng.normal(size=(3, 7))
    e = 1e-6 * rng.normal(size=3)
    np.testing.assert_allclose(lm.inverse(J, e, damping_min=0.0), np.linalg.pinv(J) @ e, atol=1e-15)
