"""Adaptive damped least squares (Chiaverini 1997): DLS whose damping grows only near a singularity,

    λ² = (1 − (σ_min/ε)²) λ_max²  if σ_min < ε,  else 0;   Δθ = Σ σᵢ/(σᵢ² + λ²) vᵢuᵢᵀΔe.

Far from singularities (σ_min ≥ ε, m/rad) the step is the undamped least-squares step and converges
like Gauss–Newton; as σ_min → 0 it becomes DLS with λ → λ_max (m).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from armik.ik.methods.linalg import eig_min, gram, jt, svd_filter_step, sym_solve
from armik.ik.rules import KAPPA_MAX, RANK_EPS, njit

OPTIONS: dict[str, Any] = {"damping_max": 0.1, "epsilon": 0.05}
STEP_CAP_DEG = 45.0
DAMPING_OPTION = "damping_max"


def chiaverini_damping(sigma_min: float, damping_max: float, epsilon: float) -> float:
    """λ (m) = λ_max √(1 − (σ_min/ε)²) if σ_min < ε, else 0 (Chiaverini 1997)."""
    if sigma_min >= epsilon:
        return 0.0
    return float(damping_max * np.sqrt(1.0 - (sigma_min / epsilon) ** 2))


def inverse(J: np.ndarray, e: np.ndarray, damping_max: float = 0.1, epsilon: float = 0.05) -> np.ndarray:
    """Δθ (n,) rad for the task error e (m,) m, J (m, n) m/rad; λ_max m, ε m/rad (> 0)."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    sigma_min = s[-1] if J.shape[0] <= J.shape[1] else 0.0
    lam = chiaverini_damping(sigma_min, damping_max, epsilon)
    # (a zero σᵢ contributes nothing, as in the DLS filter form, also at λ = 0)
    filt = np.divide(s, s**2 + lam**2, out=np.zeros_like(s), where=s > RANK_EPS * (s[0] if s.size else 0.0))
    return Vt.T @ (filt * (U.T @ e))


def kernel_params(options: dict[str, Any]) -> tuple[float, float, float]:
    """(p0 = λ_max, p1 = ε, kappa)."""
    return options["damping_max"], options["epsilon"], KAPPA_MAX


@njit
def step(J, m, free, e, p0, p1, kappa, A, y, dq):
    """Compiled Δθ: σ_min from the smallest eigenvalue of J_f J_fᵀ, then the closed-form damped solve."""
    if m > free.size or m > 3:  # no closed form of σ_min here: the SVD gives it (warm-started from A)
        svd_filter_step(J, m, free, e, 3, p0, p1, dq, A)
        return
    gram(J, m, free, A)
    smin = math.sqrt(max(eig_min(A, m), 0.0))
    lam = 0.0 if smin >= p1 else p0 * math.sqrt(1.0 - (smin / p1) ** 2)
    if not sym_solve(A, m, e, lam * lam, kappa, y):
        svd_filter_step(J, m, free, e, 3, p0, p1, dq, A)
        return
    jt(J, m, free, y, dq)
