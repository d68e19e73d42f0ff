"""Redundancy resolution: secondary objectives moved through the null space of the task Jacobian.

Δθ = J⁺Δe + (I − J⁺J) k ∇H (Liégeois 1977): the second term changes the posture without moving
the endpoint, to first order, because J (I − J⁺J) = 0 for the exact Moore-Penrose J⁺. (The
"projector" built from a damped inverse is not exact: ‖J(I − J_λ⁺J)‖ ≈ 0.02 at λ = 0.05; we
always project with the exact pseudo-inverse.)

Objectives, each given as the joint-space direction that improves it (rad):
- "posture": pull toward a posture q_ref (default q_home): −(q − q_ref).
- "limits": stay away from the joint limits, cost H = Σ((qᵢ − q̄ᵢ)/(q_maxᵢ − q_minᵢ))², q̄ mid-range
  (Liégeois 1977): −∂H/∂qᵢ scaled by each joint's span, −2(qᵢ − q̄ᵢ)/spanᵢ, so that a joint at a
  limit is pulled by 1 rad and one at mid-range not at all.
- "manipulability": Yoshikawa's w = √det(JJᵀ) (Yoshikawa 1985): +∇ log w by central differences.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from armik.errors import ArmikError

OBJECTIVES = ("posture", "limits", "manipulability")


def null_space_projector(J: np.ndarray) -> np.ndarray:
    """I − J⁺J with the exact Moore-Penrose pseudo-inverse (n × n)."""
    return np.eye(J.shape[1]) - np.linalg.pinv(J, rcond=1e-13) @ J


def null_space_step(J: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(I − J⁺J)·direction: the part of a joint motion that leaves the task unchanged to first order."""
    return null_space_projector(J) @ direction


def manipulability(J: np.ndarray) -> float:
    """Yoshikawa's manipulability w = √det(JJᵀ) = Π σᵢ (m^k/rad^k for k task rows)."""
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


def objective_direction(name: str, q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                        q_ref: np.ndarray, jacobian: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """The joint-space direction (rad) that improves objective `name` at q."""
    if name == "posture":
        return q_ref - q
    if name == "limits":
        # Liégeois' gradient -2(q - mid)/span; a joint without a finite range contributes nothing
        # (its mid is taken as q, so no inf - inf is ever formed).
        finite = np.isfinite(lower) & np.isfinite(upper)
        span = np.where(finite, upper - lower, np.inf)
        mid = np.where(finite, 0.5 * (np.where(finite, lower, 0.0) + np.where(finite, upper, 0.0)), q)
        return -2.0 * (q - mid) / span
    if name == "manipulability":
        # ∇ log w = ∇w / w: the relative gain per radian, so the weight does not depend on the arm's size.
        h = 1e-6
        grad = np.empty_like(q)
        for i in range(q.size):
            dq = np.zeros_like(q)
            dq[i] = h
            grad[i] = (np.log(max(manipulability(jacobian(q + dq)), 1e-300))
                       - np.log(max(manipulability(jacobian(q - dq)), 1e-300))) / (2 * h)
        return grad
    raise ArmikError(f"unknown secondary objective {name!r}; choose one of: {', '.join(OBJECTIVES)}")
