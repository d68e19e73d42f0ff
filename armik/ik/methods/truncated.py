"""Truncated pseudo-inverse (Buss 2004): Δθ = Σ_{σᵢ ≥ threshold·σ_max, σᵢ > 0} σᵢ⁻¹ vᵢ uᵢᵀ e.

Directions with small singular values are dropped instead of inverted (Buss uses threshold = 0.01);
threshold = 0 gives the Moore–Penrose pseudo-inverse.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from armik.ik.methods.linalg import gram, jt, svd_filter_step, sym_solve
from armik.ik.rules import KAPPA_MAX, RANK_EPS, njit

OPTIONS: dict[str, Any] = {"threshold": 0.01}
STEP_CAP_DEG = 5.0
DAMPING_OPTION = None


def inverse(J: np.ndarray, e: np.ndarray, threshold: float = 0.01) -> np.ndarray:
    """Δθ (n,) rad for the task error e (m,) m, J (m, n) m/rad; threshold relative to σ_max, in [0, 1]."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    smax = s[0] if s.size else 0.0
    keep = (s >= threshold * smax) & (s > RANK_EPS * smax)
    return Vt[keep].T @ ((U[:, keep].T @ e) / s[keep])


def kernel_params(options: dict[str, Any]) -> tuple[float, float, float]:
    """(p0 = threshold, 0, kappa): with cond(JJᵀ) ≤ 0.5/threshold² no σᵢ is truncated, and the closed
    form equals the SVD form."""
    t = options["threshold"]
    return t, 0.0, (KAPPA_MAX if t == 0 else min(KAPPA_MAX, 0.5 / t**2))


@njit
def step(J, m, free, e, p0, p1, kappa, A, y, dq):
    """Compiled Δθ: the right inverse while nothing would be truncated, else the SVD form. Above three
    rows (a pose) always the SVD form: there the solve's condition test is a lower bound of cond(JJᵀ)
    (`linalg.sym_solve`), which let a σ_min at 0.9967 of the threshold through untruncated."""
    if m > 3 or m > free.size:  # A keeps the SVD's rotations from one step to the next (`linalg.warm_svd`)
        svd_filter_step(J, m, free, e, 1, p0, p1, dq, A)
        return
    gram(J, m, free, A)
    if not sym_solve(A, m, e, 0.0, kappa, y):
        svd_filter_step(J, m, free, e, 1, p0, p1, dq, A)
        return
    jt(J, m, free, y, dq)
