"""Levenberg–Marquardt with error-scaled damping (Chan & Lawrence 1988; Sugihara 2011):

    Δθ = Jᵀ(JJᵀ + λ²I)⁻¹Δe,   λ² = k·½‖Δe‖² + λ_min²   (k = `damping_gain`, λ_min = `damping_min` m).

DLS whose damping shrinks with the error: far from the target it is damped like DLS, near it the step
becomes Gauss–Newton and converges quadratically, where DLS with a fixed λ creeps (its rate is about
λ²/(σ_min² + λ²) per step). This is the damping of the Robotics Toolbox's `ik_LM` ("Chan"), written in
task space (the push-through identity: (JᵀJ + λ²I)⁻¹Jᵀ = Jᵀ(JJᵀ + λ²I)⁻¹). In the filter form,
Σ σᵢ/(σᵢ² + λ²) vᵢuᵢᵀΔe.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from armik.ik.methods.dls import inverse_svd
from armik.ik.methods.linalg import gram, jt, svd_filter_step, sym_solve
from armik.ik.rules import KAPPA_MAX, njit

OPTIONS: dict[str, Any] = {"damping_gain": 1.0, "damping_min": 1e-3}
STEP_CAP_DEG = 45.0
DAMPING_OPTION = "damping_gain"  # raised by the reversal guard


def inverse(J: np.ndarray, e: np.ndarray, damping_gain: float = 1.0, damping_min: float = 1e-3) -> np.ndarray:
    """Δθ (n,) rad for the task error e (m,) m, J (m, n) m/rad; k (1/m²) and λ_min (m)."""
    lam2 = damping_gain * 0.5 * float(e @ e) + damping_min**2
    A = J @ J.T + lam2 * np.eye(J.shape[0])
    if not np.linalg.cond(A) < 1e10:  # (nearly) singular: the filter form
        return inverse_svd(J, e, math.sqrt(lam2))
    return J.T @ np.linalg.solve(A, e)


def kernel_params(options: dict[str, Any]) -> tuple[float, float, float]:
    """(p0 = k, p1 = λ_min, kappa)."""
    return options["damping_gain"], options["damping_min"], KAPPA_MAX


@njit
def step(J, m, free, e, p0, p1, kappa, A, y, dq):
    """Compiled Δθ: the closed-form solve of (J_f J_fᵀ + λ²I) y = e, else the filter form."""
    energy = 0.0
    for r in range(m):
        energy += e[r] * e[r]
    lam2 = p0 * 0.5 * energy + p1 * p1
    gram(J, m, free, A)
    if not sym_solve(A, m, e, lam2, kappa, y):
        svd_filter_step(J, m, free, e, 2, math.sqrt(lam2), 0.0, dq, A)
        return
    jt(J, m, free, y, dq)
