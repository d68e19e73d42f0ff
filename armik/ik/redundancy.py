"""Redundancy resolution: secondary objectives moved through the null space of the task Jacobian.

Δθ = J⁺Δe + (I − J⁺J) k ∇H (Liégeois 1977): the second term changes the posture without moving the
endpoint, to first order, because J (I − J⁺J) = 0 for the exact Moore–Penrose J⁺. (The "projector"
built from a damped inverse is not exact: ‖J(I − J_λ⁺J)‖ ≈ 0.02 at λ = 0.05; we always project with
the exact pseudo-inverse.)

Objectives, each given as the joint-space direction that improves it (rad):
- "posture": pull toward a posture q_ref (default q_home): −(q − q_ref).
- "limits": stay away from the joint limits, cost H = Σ((qᵢ − q̄ᵢ)/(q_maxᵢ − q_minᵢ))², q̄ mid-range
  (Liégeois 1977): −∂H/∂qᵢ scaled by each joint's span, −2(qᵢ − q̄ᵢ)/spanᵢ, so that a joint at a
  limit is pulled by 1 rad and one at mid-range not at all.
- "manipulability": Yoshikawa's w = √det(JJᵀ) (Yoshikawa 1985): +∇ log w by central differences
  (step `FD_STEP` rad), of the position Jacobian.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from armik.errors import ArmikError
from armik.ik.methods.linalg import gram, jt, svd, sym_solve
from armik.ik.rules import KAPPA_MAX, njit

OBJECTIVES = ("posture", "limits", "manipulability")
"""The secondary objectives; code = index + 1 in the compiled loop (0: none)."""
FD_STEP = 1e-6
"""Central-difference step of the manipulability gradient (rad)."""
PINV_RCOND = 1e-13


def null_space_projector(J: np.ndarray) -> np.ndarray:
    """I − J⁺J (n × n) with the exact Moore–Penrose pseudo-inverse of J (m, n)."""
    return np.eye(J.shape[1]) - np.linalg.pinv(J, rcond=PINV_RCOND) @ J


def null_space_step(J: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(I − J⁺J)·direction (n,) rad: the part of a joint motion that leaves the task unchanged."""
    return null_space_projector(J) @ direction


def manipulability(J: np.ndarray) -> float:
    """Yoshikawa's manipulability w = √det(JJᵀ) = Π σᵢ of J (m, n) m/rad."""
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


def objective_direction(name: str, q: np.ndarray, lower: np.ndarray, upper: np.ndarray, q_ref: np.ndarray,
                        jacobian: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """The joint-space direction (n,) rad that improves objective `name` at q (rad).

    Args:
        name: one of OBJECTIVES; q, lower, upper, q_ref: (n,) rad; jacobian: q -> position J (m/rad).
    Returns:
        The direction (n,).
    """
    if name == "posture":
        return q_ref - q
    if name == "limits":
        return limits_direction(q, lower, upper)
    if name == "manipulability":
        grad = np.empty_like(q)
        for i in range(q.size):
            dq = np.zeros_like(q)
            dq[i] = FD_STEP
            grad[i] = (log_manipulability(jacobian(q + dq)) - log_manipulability(jacobian(q - dq))) / (2 * FD_STEP)
        return grad
    raise ArmikError(f"unknown secondary objective {name!r}; choose one of: {', '.join(OBJECTIVES)}")


def log_manipulability(J: np.ndarray) -> float:
    """log w of J (floored at 1e-300): ∇ log w = ∇w / w is the relative gain per radian, so the weight
    does not depend on the arm's size."""
    return math.log(max(manipulability(J), 1e-300))


@njit
def limits_direction(q, lower, upper):
    """Liégeois' gradient −2(q − mid)/span; a joint without a finite range contributes nothing."""
    out = np.zeros(q.size)
    for j in range(q.size):
        if np.isfinite(lower[j]) and np.isfinite(upper[j]):
            out[j] = -2.0 * (q[j] - 0.5 * (lower[j] + upper[j])) / (upper[j] - lower[j])
    return out


@njit
def null_step_compiled(J, m, free, d, A, y, out):
    """out = (I − J_f⁺J_f)(d·free) for the task J (m, n): d_f − J_fᵀ(J_fJ_fᵀ)⁻¹J_f d_f at a well-conditioned
    full row rank, else with numpy's pinv (rcond PINV_RCOND), as `null_space_step`."""
    n = free.size
    df = np.zeros(n)
    for j in range(n):
        if free[j]:
            df[j] = d[j]
    gram(J, m, free, A)
    Jd = np.zeros(m)
    for r in range(m):
        for j in range(n):
            Jd[r] += J[r, j] * df[j]
    if m <= n and sym_solve(A, m, Jd, 0.0, KAPPA_MAX, y):
        jt(J, m, free, y, out)
        for j in range(n):
            out[j] = df[j] - out[j]
        return
    _, s, Vt = svd(J, m, free)  # J_f⁺J_f = Σ_{σᵢ > rcond·σ_max} vᵢvᵢᵀ
    out[:] = df
    for i in range(s.size):
        if s[i] > PINV_RCOND * s[0]:
            c = 0.0
            for j in range(n):
                c += Vt[i, j] * df[j]
            for j in range(n):
                out[j] -= c * Vt[i, j]
