"""Damped least squares (Wampler 1986; Nakamura & Hanafusa 1986):

    Δθ = Jᵀ(JJᵀ + λ²I)⁻¹Δe = Σ σᵢ/(σᵢ² + λ²) vᵢuᵢᵀΔe,   λ = `damping` (m).

The lecture (Laczkó & Tibold) prints the filter as σᵢ/(σᵢ + λ²): a misprint (it adds m/rad to m²);
the factor is σᵢ/(σᵢ² + λ²). `inverse_svd` is the filter form.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from armik.ik.methods.linalg import gram, jt, svd_filter_step, sym_solve
from armik.ik.rules import KAPPA_MAX, RANK_EPS, njit

OPTIONS: dict[str, Any] = {"damping": 0.05}
STEP_CAP_DEG = 45.0
DAMPING_OPTION = "damping"  # raised by the reversal guard


def inverse(J: np.ndarray, e: np.ndarray, damping: float = 0.05) -> np.ndarray:
    """Δθ (n,) rad for the task error e (m,) m, J (m, n) m/rad, damping λ m."""
    A = J @ J.T + damping**2 * np.eye(J.shape[0])
    if not np.linalg.cond(A) < 1e10:  # λ ≈ 0 at a singularity: JJᵀ is (nearly) singular, the filter form is not
        return inverse_svd(J, e, damping)
    return J.T @ np.linalg.solve(A, e)


def inverse_svd(J: np.ndarray, e: np.ndarray, damping: float = 0.05) -> np.ndarray:
    """DLS in its SVD filter form, Σ σᵢ/(σᵢ² + λ²) vᵢuᵢᵀΔe (a zero σᵢ contributes nothing)."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    nonzero = s > RANK_EPS * (s[0] if s.size else 0.0)
    filt = np.divide(s, s**2 + damping**2, out=np.zeros_like(s), where=nonzero)
    return Vt.T @ (filt * (U.T @ e))


def kernel_params(options: dict[str, Any]) -> tuple[float, float, float]:
    """(p0 = λ, 0, kappa)."""
    return options["damping"], 0.0, KAPPA_MAX


@njit
def step(J, m, free, e, p0, p1, kappa, A, y, dq):
    """Compiled Δθ: the closed-form solve of (J_f J_fᵀ + λ²I) y = e, else the filter form."""
    gram(J, m, free, A)
    if not sym_solve(A, m, e, p0 * p0, kappa, y):
        svd_filter_step(J, m, free, e, 2, p0, p1, dq, A)
        return
    jt(J, m, free, y, dq)
