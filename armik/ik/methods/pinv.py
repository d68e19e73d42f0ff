"""Moore–Penrose pseudo-inverse with the lecture's Δe-halving rule (Laczkó & Tibold):

    Δθ = J⁺Δe,   J⁺ = Jᵀ(JJᵀ)⁻¹ at full row rank (a redundant arm: the right inverse),  V S⁺ Uᵀ otherwise.

The lecture writes J⁺ = (JᵀJ)⁻¹Jᵀ: that left inverse needs full column rank and is singular for any
redundant arm (a misprint). Its halving rule, printed as ‖(I − J⁺J)Δe‖ > tol (joints × joints against
a task vector: the dimensions do not match), is implemented in its consistent reading: halve Δe while
the part of it that J cannot produce, ‖(I − JJ⁺)Δe‖, exceeds `halving_tol` (m), at most 30 times. At
full row rank that part is 0 and nothing is halved; it acts only at (near-)singular postures, not when
fewer joints are free than the task has rows. `halving_tol=None` turns the rule off.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from armik.ik.methods.linalg import gram, jt, masked, sym_solve
from armik.ik.rules import KAPPA_MAX, RANK_EPS, njit

OPTIONS: dict[str, Any] = {"halving_tol": 1e-4}
STEP_CAP_DEG = 5.0
DAMPING_OPTION = None


def inverse(J: np.ndarray, e: np.ndarray, halving_tol: float | None = 1e-4) -> np.ndarray:
    """Δθ (n,) rad for the task error e (m,) m, J (m, n) m/rad; halving_tol m or None."""
    m = J.shape[0]
    JJt = J @ J.T
    if np.linalg.matrix_rank(JJt) == m:
        Jp = J.T @ np.linalg.inv(JJt)  # right inverse, full row rank
    else:
        Jp = np.linalg.pinv(J, rcond=RANK_EPS)
    # The rule is for singular postures: with fewer free joints (nonzero columns) than task rows J is
    # rank-deficient everywhere and halving would only slow every step, so it is skipped.
    if halving_tol is not None and np.count_nonzero(np.any(J != 0.0, axis=0)) >= m:
        unreachable = np.eye(m) - J @ Jp  # projector onto what J cannot produce
        for _ in range(30):
            if np.linalg.norm(unreachable @ e) <= halving_tol:
                break
            e = 0.5 * e
    return Jp @ e


def kernel_params(options: dict[str, Any]) -> tuple[float, float, float]:
    """(p0 = halving_tol, < 0 for None; 0; kappa): the closed form only where halving cannot act."""
    tol = options["halving_tol"]
    return (-1.0 if tol is None else tol), 0.0, (KAPPA_MAX if tol is None or tol >= 1e-9 else 0.0)


@njit
def _svd_form(J, m, free, e, p0, dq):
    """`inverse` in numba: the same rank test, inverse and halving."""
    Jf = masked(J, m, free)
    ev = np.ascontiguousarray(e[:m])
    A = Jf @ Jf.T
    S = np.linalg.svd(A)[1]
    if np.sum(S > S.max() * m * np.finfo(np.float64).eps) == m:  # numpy.linalg.matrix_rank's rule
        Jp = Jf.T @ np.linalg.inv(A)
    else:
        u, sv, vt = np.linalg.svd(Jf, full_matrices=False)
        sinv = np.zeros(sv.size)
        for i in range(sv.size):
            if sv[i] > RANK_EPS * sv.max():
                sinv[i] = 1.0 / sv[i]
        Jp = vt.T @ (sinv.reshape(-1, 1) * u.T)
    nonzero = 0
    for j in range(free.size):
        for r in range(m):
            if Jf[r, j] != 0.0:
                nonzero += 1
                break
    if p0 >= 0.0 and nonzero >= m:
        P = np.eye(m) - Jf @ Jp
        for _ in range(30):
            if np.linalg.norm(P @ ev) <= p0:
                break
            ev = 0.5 * ev
    dq[:] = Jp @ ev


@njit
def step(J, m, free, e, p0, p1, kappa, A, y, dq):
    """Compiled Δθ: the right inverse at a well-conditioned full row rank, else `inverse`'s own steps."""
    gram(J, m, free, A)
    if m > free.size or not sym_solve(A, m, e, 0.0, kappa, y):
        _svd_form(J, m, free, e, p0, dq)
        return
    jt(J, m, free, y, dq)
