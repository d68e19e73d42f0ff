"""The Jacobian inverses: each maps a task-space error Δe (m) to a joint step Δθ (rad).

Every method is a short pure function `method(J, e, **options) -> Δθ` that reads like its
formula. J is the task Jacobian (rows = task dimensions, columns = joints, m/rad), with SVD
J = U S Vᵀ, singular values σᵢ and singular vectors uᵢ, vᵢ. Sources:

- Buss, S. R. (2004). Introduction to inverse kinematics with Jacobian transpose, pseudoinverse
  and damped least squares methods. (transpose step length, truncation, target clamping)
- Wampler, C. W. (1986), IEEE Trans. SMC 16:93; Nakamura, Y. & Hanafusa, H. (1986), J. Dyn. Syst.
  Meas. Control 108:163. (damped least squares)
- Chiaverini, S., Egeland, O. & Kanestrom, R. K. (1991); Chiaverini, S. (1997), IEEE Trans. Robot.
  Autom. 13:398. (damping that adapts to the smallest singular value)
- Buss, S. R. & Kim, J.-S. (2005). Selectively damped least squares for inverse kinematics.
  J. Graphics Tools 10(3):37-49.
- Laczkó, J. & Tibold, R., lecture "Solving inverse kinematics for neuromorphic movement
  control": the pseudo-inverse iteration with Δe halving. Two of its formulas are misprinted;
  the corrected forms are used here and marked where they occur.

These functions are the definitions. For speed, `armik.solve` and `armik.velocity_ik` run each
through a twin that computes the same step without numpy's per-call overhead: `armik.fast` (Python
floats, closed-form 2×2/3×3 solves) and, when numba is installed, `armik._jit_kernel` (compiled);
`tests/test_fast.py` holds the twins equal to these functions. A method added to METHOD_INFO runs
in the reference loop as it is. If you change one of these functions, change its twins too (the
test fails until you do), or solve with `fast=False` to try it out.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

Inverse = Callable[..., np.ndarray]


def transpose(J: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Jacobian transpose: Δθ = α Jᵀe with α = ⟨e, JJᵀe⟩ / ‖JJᵀe‖² (Buss 2004, eq. 5).

    α is the step length that minimises the linearised error ‖e − J Δθ‖ along Jᵀe.
    """
    g = J.T @ e
    Jg = J @ g
    denom = Jg @ Jg
    if denom == 0.0:  # Jᵀe = 0: e is orthogonal to everything the arm can do here.
        return np.zeros(J.shape[1])
    return (e @ Jg) / denom * g


def svd(J: np.ndarray, e: np.ndarray, rcond: float = 1e-12) -> np.ndarray:
    """SVD pseudo-inverse: Δθ = V S⁺ Uᵀ e = Σ_{σᵢ > rcond·σ_max} σᵢ⁻¹ vᵢ uᵢᵀ e.

    The general Moore-Penrose inverse, valid for any rank. At a singularity the smallest σᵢ
    that passes `rcond` makes the step huge: the behaviour the lecture warns about.
    """
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    keep = s > rcond * (s[0] if s.size else 0.0)
    return Vt[keep].T @ ((U[:, keep].T @ e) / s[keep])


def truncated(J: np.ndarray, e: np.ndarray, threshold: float = 0.01) -> np.ndarray:
    """Truncated pseudo-inverse: Δθ = Σ_{σᵢ ≥ threshold·σ_max, σᵢ > 0} σᵢ⁻¹ vᵢ uᵢᵀ e.

    Directions with small singular values are dropped instead of inverted (Buss 2004 uses
    threshold = 0.01). threshold = 0 gives the Moore-Penrose pseudo-inverse.
    """
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    smax = s[0] if s.size else 0.0
    keep = (s >= threshold * smax) & (s > _RANK_EPS * smax)
    return Vt[keep].T @ ((U[:, keep].T @ e) / s[keep])


# Relative size below which a singular value counts as exactly zero (numpy.linalg.pinv's default
# rcond is 1e-15; a few ulps more absorbs the rounding of a zero singular value).
_RANK_EPS = 1e-13


def pinv(J: np.ndarray, e: np.ndarray, halving_tol: float | None = 1e-4) -> np.ndarray:
    """Moore-Penrose pseudo-inverse step Δθ = J⁺Δe, with the lecture's Δe-halving rule.

    J⁺ = Jᵀ(JJᵀ)⁻¹ when J has full row rank (e.g. a redundant arm; the right inverse), and the
    general J⁺ = V S⁺ Uᵀ otherwise. (The lecture writes (JᵀJ)⁻¹Jᵀ: that left inverse needs full
    column rank and is singular for any redundant arm: a misprint.)

    Halving (Laczkó & Tibold): the lecture halves Δe while ‖(I − J⁺J)Δe‖ > tol. As printed the
    dimensions do not match (I − J⁺J is joints × joints). We implement the consistent reading:
    halve Δe while the part of it that J cannot produce, ‖(I − JJ⁺)Δe‖, exceeds `halving_tol`
    (m), at most 30 times. At full row rank that part is 0 and nothing is halved; it acts only
    at (near-)singular configurations (not when fewer joints are free than the task has rows, as
    when joints are pinned at limits). `halving_tol=None` turns the rule off.
    """
    m = J.shape[0]
    JJt = J @ J.T
    if np.linalg.matrix_rank(JJt) == m:
        Jp = J.T @ np.linalg.inv(JJt)  # right inverse, full row rank
    else:
        Jp = np.linalg.pinv(J, rcond=_RANK_EPS)
    # The rule is for singular configurations: with fewer free joints (nonzero columns) than task
    # rows J is rank-deficient everywhere and halving would only slow every step, so it is skipped.
    if halving_tol is not None and np.count_nonzero(np.any(J != 0.0, axis=0)) >= m:
        unreachable = np.eye(m) - J @ Jp  # projector onto what J cannot produce
        for _ in range(30):
            if np.linalg.norm(unreachable @ e) <= halving_tol:
                break
            e = 0.5 * e
    return Jp @ e


def dls(J: np.ndarray, e: np.ndarray, damping: float = 0.05) -> np.ndarray:
    """Damped least squares: Δθ = Jᵀ(JJᵀ + λ²I)⁻¹Δe = Σ σᵢ/(σᵢ² + λ²) vᵢuᵢᵀΔe, λ = `damping` (m).

    Wampler 1986; Nakamura & Hanafusa 1986. The lecture prints the filter as σᵢ/(σᵢ + λ²): a
    misprint (it adds m/rad to m²); the factor is σᵢ/(σᵢ² + λ²). `dls_svd` is the filter form.
    """
    m = J.shape[0]
    try:
        return J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(m), e)
    except np.linalg.LinAlgError:  # λ = 0 at a singularity: JJᵀ is singular, the filter form is not
        return dls_svd(J, e, damping)


def dls_svd(J: np.ndarray, e: np.ndarray, damping: float = 0.05) -> np.ndarray:
    """DLS in its SVD filter form, Σ σᵢ/(σᵢ² + λ²) vᵢuᵢᵀΔe (a zero σᵢ contributes nothing)."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    nonzero = s > _RANK_EPS * (s[0] if s.size else 0.0)
    filt = np.divide(s, s**2 + damping**2, out=np.zeros_like(s), where=nonzero)
    return Vt.T @ (filt * (U.T @ e))


def chiaverini_damping(sigma_min: float, damping_max: float, epsilon: float) -> float:
    """λ² = (1 − (σ_min/ε)²) λ_max² if σ_min < ε, else 0 (Chiaverini 1997). Returns λ (m)."""
    if sigma_min >= epsilon:
        return 0.0
    return damping_max * np.sqrt(1.0 - (sigma_min / epsilon) ** 2)


def adaptive_dls(J: np.ndarray, e: np.ndarray, damping_max: float = 0.1, epsilon: float = 0.05) -> np.ndarray:
    """DLS whose damping grows only near a singularity (Chiaverini 1997).

    λ = chiaverini_damping(σ_min, λ_max, ε); far from singularities (σ_min ≥ ε, m/rad) the step is
    the undamped least-squares step and converges like Gauss-Newton; as σ_min → 0 it becomes DLS
    with λ → λ_max (m).
    """
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    sigma_min = s[-1] if J.shape[0] <= J.shape[1] else 0.0
    lam = chiaverini_damping(sigma_min, damping_max, epsilon)
    filt = np.divide(s, s**2 + lam**2, out=np.zeros_like(s), where=(s**2 + lam**2) > 0)
    return Vt.T @ (filt * (U.T @ e))


def clamp_max_abs(x: np.ndarray, bound: float) -> np.ndarray:
    """Scale x so that its largest |component| is at most `bound` (Buss & Kim's ClampMaxAbs)."""
    peak = np.max(np.abs(x)) if x.size else 0.0
    return x * (bound / peak) if peak > bound else x


def sdls(J: np.ndarray, e: np.ndarray, gamma_max: float = np.pi / 4, effectors: int = 1) -> np.ndarray:
    """Selectively damped least squares (Buss & Kim 2005), one end effector (or `effectors` stacked).

    For each singular triple (σᵢ, uᵢ, vᵢ): αᵢ = uᵢᵀe; Nᵢ = Σ_k ‖uᵢ^(k)‖ over the effectors' row
    blocks; Mᵢ = σᵢ⁻¹ Σₗ |v_{l,i}| ρₗ with ρₗ = Σ_k ‖∂s_k/∂θₗ‖; γᵢ = min(1, Nᵢ/Mᵢ)·γ_max;
    φᵢ = ClampMaxAbs(σᵢ⁻¹ αᵢ vᵢ, γᵢ). Then Δθ = ClampMaxAbs(Σ φᵢ, γ_max). γ_max in rad.
    """
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    blocks = np.split(np.arange(J.shape[0]), effectors)
    rho = sum(np.linalg.norm(J[b], axis=0) for b in blocks)  # ρₗ, per joint
    step = np.zeros(J.shape[1])
    for i, sigma in enumerate(s):
        if sigma <= _RANK_EPS * s[0]:
            continue
        u, v = U[:, i], Vt[i]
        alpha = u @ e
        N = sum(np.linalg.norm(u[b]) for b in blocks)
        M = (np.abs(v) @ rho) / sigma
        gamma = min(1.0, N / M) * gamma_max
        step += clamp_max_abs(alpha / sigma * v, gamma)
    return clamp_max_abs(step, gamma_max)


@dataclass(frozen=True)
class MethodInfo:
    """A method's inverse, its options with defaults, and the per-step joint cap (Buss's code)."""

    inverse: Inverse
    options: dict[str, float | None] = field(default_factory=dict)
    step_cap_deg: float = 45.0
    damping_option: str | None = None  # the option the solve loop may raise when steps oscillate


# Step caps from Buss's code: transpose 30 deg, pseudo-inverses 5 deg, DLS and SDLS 45 deg.
METHOD_INFO: dict[str, MethodInfo] = {
    "transpose": MethodInfo(transpose, {}, 30.0),
    "pinv": MethodInfo(pinv, {"halving_tol": 1e-4}, 5.0),
    "svd": MethodInfo(svd, {"rcond": 1e-12}, 5.0),
    "truncated": MethodInfo(truncated, {"threshold": 0.01}, 5.0),
    "dls": MethodInfo(dls, {"damping": 0.05}, 45.0, "damping"),
    "adaptive_dls": MethodInfo(adaptive_dls, {"damping_max": 0.1, "epsilon": 0.05}, 45.0, "damping_max"),
    "sdls": MethodInfo(sdls, {"gamma_max": float(np.pi / 4)}, 45.0),
}
