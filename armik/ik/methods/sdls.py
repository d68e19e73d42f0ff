"""Selectively damped least squares (Buss & Kim 2005, J. Graphics Tools 10(3):37-49).

For each singular triple (σᵢ, uᵢ, vᵢ) of J: αᵢ = uᵢᵀe; Nᵢ = Σ_k ‖uᵢ^(k)‖ over the end effectors' row
blocks k; Mᵢ = σᵢ⁻¹ Σₗ |v_{l,i}| ρₗ with ρₗ = Σ_k ‖∂s_k/∂θₗ‖; γᵢ = min(1, Nᵢ/Mᵢ)·γ_max;
φᵢ = ClampMaxAbs(σᵢ⁻¹ αᵢ vᵢ, γᵢ). Then Δθ = ClampMaxAbs(Σᵢ φᵢ, γ_max), γ_max in rad.

A pose task has two "end effectors": the position rows and the last three (rotation) rows.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from armik.ik.methods.linalg import clamp_max_abs, warm_svd
from armik.ik.rules import KAPPA_MAX, RANK_EPS, njit

OPTIONS: dict[str, Any] = {"gamma_max": float(np.pi / 4)}
STEP_CAP_DEG = 45.0
DAMPING_OPTION = None


def inverse(J: np.ndarray, e: np.ndarray, gamma_max: float = np.pi / 4, effectors: int = 1) -> np.ndarray:
    """Δθ (n,) rad for the task error e (m,) m, J (m, n) m/rad; effectors 1, or 2 (the last 3 rows apart)."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    m = J.shape[0]
    blocks = [np.arange(m)] if effectors == 1 else [np.arange(m - 3), np.arange(m - 3, m)]
    rho = sum(np.linalg.norm(J[b], axis=0) for b in blocks)  # ρₗ, per joint
    step = np.zeros(J.shape[1])
    for i, sigma in enumerate(s):
        if sigma <= RANK_EPS * s[0]:
            continue
        u, v = U[:, i], Vt[i]
        N = sum(np.linalg.norm(u[b]) for b in blocks)
        M = (np.abs(v) @ rho) / sigma
        gamma = min(1.0, N / M) * gamma_max
        phi = (u @ e) / sigma * v
        peak = np.max(np.abs(phi))
        step += phi * (gamma / peak) if peak > gamma else phi
    peak = np.max(np.abs(step)) if step.size else 0.0
    return step * (gamma_max / peak) if peak > gamma_max else step


def kernel_params(options: dict[str, Any]) -> tuple[float, float, float]:
    """(p0 = γ_max, p1 = effectors, kappa)."""
    return options["gamma_max"], float(options.get("effectors", 1)), KAPPA_MAX


@njit
def _block_norm(X, j, lo, hi):
    """‖X[lo:hi, j]‖: one end effector's rows of column j."""
    s = 0.0
    for r in range(lo, hi):
        s += X[r, j] * X[r, j]
    return math.sqrt(s)


@njit
def step(J, m, free, e, p0, p1, kappa, A, y, dq):
    """Compiled Δθ on J_f; p0 = γ_max, p1 = effectors. A carries the SVD's rotations from the last
    step to the next (`linalg.warm_svd`)."""
    n = free.size
    U, s, Vt = warm_svd(J, m, free, A)
    split = m if p1 == 1.0 else m - 3
    rho = np.zeros(n)
    for j in range(n):
        if free[j]:
            rho[j] = _block_norm(J, j, 0, split) + (_block_norm(J, j, split, m) if split < m else 0.0)
    dq[:] = 0.0
    for i in range(s.size):
        sigma = s[i]
        if sigma <= RANK_EPS * s[0]:
            continue
        alpha = 0.0
        for r in range(m):
            alpha += U[r, i] * e[r]
        N = _block_norm(U, i, 0, split) + (_block_norm(U, i, split, m) if split < m else 0.0)
        M = 0.0
        for j in range(n):
            M += abs(Vt[i, j]) * rho[j]
        gamma = (min(1.0, N / (M / sigma)) if M > 0.0 else 1.0) * p0  # N/M = inf when M = 0
        f, peak = alpha / sigma, 0.0  # φᵢ = f·vᵢ, then ClampMaxAbs(φᵢ, γᵢ) (`clamp_max_abs`, in place)
        for j in range(n):
            peak = max(peak, abs(f * Vt[i, j]))
        scale = gamma / peak if peak > gamma else 1.0
        for j in range(n):
            dq[j] += f * Vt[i, j] * scale if peak > gamma else f * Vt[i, j]
    clamp_max_abs(dq, p0)
