"""SVD pseudo-inverse (Moore–Penrose): Δθ = V S⁺ Uᵀ e = Σ_{σᵢ > rcond·σ_max} σᵢ⁻¹ vᵢ uᵢᵀ e.

The general pseudo-inverse, valid at any rank, with J = U S Vᵀ. At a singularity the smallest σᵢ that
passes `rcond` makes the step huge: the behaviour the lecture warns about.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from armik.ik.methods.linalg import gram, jt, svd_filter_step, sym_solve
from armik.ik.rules import KAPPA_MAX, njit

OPTIONS: dict[str, Any] = {"rcond": 1e-12}
STEP_CAP_DEG = 5.0  # Buss's code: pseudo-inverses 5°
DAMPING_OPTION = None


def inverse(J: np.ndarray, e: np.ndarray, rcond: float = 1e-12) -> np.ndarray:
    """Δθ (n,) rad for the task error e (m,) m, J (m, n) m/rad; rcond relative to σ_max."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    keep = s > rcond * (s[0] if s.size else 0.0)
    return Vt[keep].T @ ((U[:, keep].T @ e) / s[keep])


def kernel_params(options: dict[str, Any]) -> tuple[float, float, float]:
    """(p0 = rcond, 0, kappa): the closed form Jᵀ(JJᵀ)⁻¹e only where it equals the SVD form."""
    rcond = options["rcond"]
    return rcond, 0.0, (KAPPA_MAX if rcond <= 1e-3 else 0.0)


@njit
def step(J, m, free, e, p0, p1, kappa, A, y, dq):
    """Compiled Δθ: the right inverse at a well-conditioned full row rank, else the SVD form. Above three
    rows (a pose) always the SVD form: there the solve's condition test is a lower bound of cond(JJᵀ)
    (`linalg.sym_solve`), and a σᵢ under rcond·σ_max could pass uncut."""
    if m > 3 or m > free.size:  # A keeps the SVD's rotations from one step to the next (`linalg.warm_svd`)
        svd_filter_step(J, m, free, e, 0, p0, p1, dq, A)
        return
    gram(J, m, free, A)
    if not sym_solve(A, m, e, 0.0, kappa, y):
        svd_filter_step(J, m, free, e, 0, p0, p1, dq, A)
        return
    jt(J, m, free, y, dq)
