"""Jacobian transpose (Buss 2004, eq. 5): Δθ = α Jᵀe, with α = ⟨e, JJᵀe⟩ / ‖JJᵀe‖².

α is the step length that minimises the linearised error ‖e − J Δθ‖ along Jᵀe. No inverse is formed,
so nothing blows up at a singularity; the steps are short across ill-conditioned directions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from armik.ik.methods.linalg import jt
from armik.ik.rules import KAPPA_MAX, njit

OPTIONS: dict[str, Any] = {}
STEP_CAP_DEG = 30.0  # Buss's code
DAMPING_OPTION = None


def inverse(J: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Δθ (n,) rad = α Jᵀe for the task error e (m,) m and Jacobian J (m, n) m/rad."""
    g = J.T @ e
    Jg = J @ g
    denom = Jg @ Jg
    if denom == 0.0:  # Jᵀe = 0: e is orthogonal to everything the arm can do here
        return np.zeros(J.shape[1])
    return (e @ Jg) / denom * g


def kernel_params(options: dict[str, Any]) -> tuple[float, float, float]:
    """(p0, p1, kappa) for `step`."""
    return 0.0, 0.0, KAPPA_MAX


@njit
def step(J, m, free, e, p0, p1, kappa, A, y, dq):
    """Compiled Δθ on J_f (columns outside `free` zero); the reference's formula exactly when Jᵀe ≈ 0."""
    n = free.size
    jt(J, m, free, e, dq)  # g = J_fᵀ e
    gg, sj, se = 0.0, 0.0, 0.0
    for j in range(n):
        gg += dq[j] * dq[j]
        if free[j]:
            for r in range(m):
                sj += J[r, j] * J[r, j]
    for r in range(m):
        se += e[r] * e[r]
    if gg <= 1e-20 * (sj * se) and gg == 0.0:  # Jᵀe = 0 exactly: no step (the reference's zero)
        return
    num, den = 0.0, 0.0
    for r in range(m):
        s = 0.0
        for j in range(n):
            s += J[r, j] * dq[j]
        num += e[r] * s
        den += s * s
    if den == 0.0:  # ‖JJᵀe‖ = 0
        dq[:] = 0.0
        return
    alpha = num / den
    for j in range(n):
        dq[j] *= alpha
