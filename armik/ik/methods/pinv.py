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

import math
from typing import Any

import numpy as np

from armik.ik.methods.linalg import filtered, gram, jt, svd, sym_solve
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
    """`inverse` in numba: J⁺ from the SVD (the rank as numpy.linalg.matrix_rank counts it on JJᵀ, then
    σᵢ⁻¹ for σᵢ > RANK_EPS·σ_max below full rank), and the same halving of Δe."""
    U, s, Vt = svd(J, m, free)
    k = s.size
    full = k == m and s[k - 1] ** 2 > s[0] ** 2 * m * np.finfo(np.float64).eps  # matrix_rank(JJᵀ) == m
    f = np.zeros(k)
    for i in range(k):
        if full or s[i] > RANK_EPS * s[0]:
            f[i] = 1.0 / s[i]
    ev = np.empty(m)
    ev[:] = e[:m]
    nonzero = 0
    for j in range(free.size):
        col = False
        for r in range(m):
            col = col or (free[j] and J[r, j] != 0.0)
        nonzero += col
    if p0 >= 0.0 and nonzero >= m:
        for _ in range(30):  # ‖(I − JJ⁺)Δe‖ = the part of Δe outside the span of U's kept columns
            out = 0.0
            for r in range(m):
                proj = 0.0
                for i in range(k):
                    if f[i] != 0.0:
                        c = 0.0
                        for rr in range(m):
                            c += U[rr, i] * ev[rr]
                        proj += U[r, i] * c
                out += (ev[r] - proj) ** 2
            if math.sqrt(out) <= p0:
                break
            for r in range(m):
                ev[r] *= 0.5
    filtered(U, f, Vt, ev, m, dq)


@njit
def step(J, m, free, e, p0, p1, kappa, A, y, dq):
    """Compiled Δθ: the right inverse at a well-conditioned full row rank, else `inverse`'s own steps."""
    gram(J, m, free, A)
    if m > free.size or not sym_solve(A, m, e, 0.0, kappa, y):
        _svd_form(J, m, free, e, p0, dq)
        return
    jt(J, m, free, y, dq)
