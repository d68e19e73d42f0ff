"""The fast path of `armik.solve`: the same loop and the same inverses, on Python floats.

Why: the IK works on 2×3 and 3×7 matrices, where numpy's per-call overhead (about 1 µs a call,
9 µs for `numpy.linalg.solve`, 8 µs for an SVD) costs far more than the arithmetic. Here q, Δθ
and the errors are Python lists, the m×m systems (m = 2 or 3 task rows) are solved in closed
form, MuJoCo is called three times per step (`mj_kinematics` in the line search, `mj_comPos` +
`mj_jacSite` for the accepted posture, without the rotation Jacobian), and the history's σ_min
and manipulability come from one batched SVD of the stored Jacobians at the end (the same
LAPACK call per matrix as the reference's, so the same values).

What it must equal: the reference loop in `armik.solve` (`fast=False`) and the inverses in
`armik.inverses`, which stay the readable definitions. The twins here differ from them only in
rounding (about 1e-15 relative per step); `tests/test_fast.py` holds them equal: each inverse on
random Jacobians (rank-deficient ones included), and whole solves (status, iterations, q).

Where a closed form would lose accuracy, the twin calls its reference instead: an m×m system
whose condition bound ‖A‖_F‖A⁻¹‖_F exceeds `KAPPA_MAX` (e.g. a pseudo-inverse at a singularity,
or DLS with λ ≈ 0 there), a transpose step that is rounding noise (Jᵀe ≈ 0), and options outside
the range the closed form covers. At an exact singularity (a stretched start with the target on
the arm's line) the step of either path is rounding noise, so the two may take different, equally
valid paths there.

When it runs: position-only tasks (no `orientation`) without a `secondary` objective, with a
method whose reference inverse has a twin in `INVERSES` (all of `armik.METHOD_INFO` as shipped).
A method whose entry in `METHOD_INFO` points to another function runs in the reference loop. If
you change an inverse in `armik/inverses.py`, change its twin here (or solve with `fast=False`):
`tests/test_fast.py` fails until they agree.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable
from operator import add, ge, le, mul
from typing import Any, NamedTuple

import mujoco
import numpy as np

from armik import inverses
from armik.arm import Arm

KAPPA_MAX = 1e4
"""Largest Frobenius condition bound ‖A‖_F‖A⁻¹‖_F of an m×m system solved by cofactors (its
result is then within about KAPPA_MAX·ε ≈ 2e-12 relative of an LU solve); above it the twin
calls the reference inverse."""

_HALVING_MIN = 1e-9  # pinv's halving_tol below which the twin defers to the reference (see pinv)
_ARMIJO = 0.1  # as in armik.solve

FastInverse = Callable[..., list]


# --- closed-form pieces ------------------------------------------------------------------

def gram(J: np.ndarray) -> list[list[float]]:
    """JJᵀ (m × m, m/rad squared) as nested lists."""
    return (J @ J.T).tolist()


def sym_solve(A: list[list[float]], e: list[float], shift: float = 0.0,
              kappa: float = KAPPA_MAX) -> list[float] | None:
    """y = (A + shift·I)⁻¹ e for a symmetric 2×2 or 3×3 A, by cofactors; None when A + shift·I is
    not positive definite or its condition bound ‖A‖_F‖A⁻¹‖_F exceeds `kappa`."""
    if len(A) == 2:
        (a, b), (_, d) = A
        a += shift
        d += shift
        det = a * d - b * b
        nA = a * a + 2.0 * b * b + d * d  # ‖A‖_F² = ‖adj A‖_F² for 2×2
        if not det > 0.0 or nA > kappa * det:
            return None
        e0, e1 = e
        y0, y1 = (d * e0 - b * e1) / det, (a * e1 - b * e0) / det
        if nA > 100.0 * det:  # one step of iterative refinement, as accurate as an LU solve
            r0, r1 = e0 - (a * y0 + b * y1), e1 - (b * y0 + d * y1)
            y0, y1 = y0 + (d * r0 - b * r1) / det, y1 + (a * r1 - b * r0) / det
        return [y0, y1]
    (a, b, c), (_, d, f), (_, _, g) = A
    a += shift
    d += shift
    g += shift
    c00, c01, c02 = d * g - f * f, c * f - b * g, b * f - c * d
    c11, c12, c22 = a * g - c * c, b * c - a * f, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    nA = a * a + d * d + g * g + 2.0 * (b * b + c * c + f * f)
    nC = c00 * c00 + c11 * c11 + c22 * c22 + 2.0 * (c01 * c01 + c02 * c02 + c12 * c12)
    # det must stand above its own rounding (about ε‖A‖³: a rank-deficient A gives noise there)
    if not det > 0.0 or det * det < 1e-18 * (nA * nA * nA) or nA * nC > (kappa * det) * (kappa * det):
        return None
    e0, e1, e2 = e
    y0 = (c00 * e0 + c01 * e1 + c02 * e2) / det
    y1 = (c01 * e0 + c11 * e1 + c12 * e2) / det
    y2 = (c02 * e0 + c12 * e1 + c22 * e2) / det
    if nA * nC > 1e4 * det * det:  # one step of iterative refinement, as accurate as an LU solve
        r0 = e0 - (a * y0 + b * y1 + c * y2)
        r1 = e1 - (b * y0 + d * y1 + f * y2)
        r2 = e2 - (c * y0 + f * y1 + g * y2)
        y0 += (c00 * r0 + c01 * r1 + c02 * r2) / det
        y1 += (c01 * r0 + c11 * r1 + c12 * r2) / det
        y2 += (c02 * r0 + c12 * r1 + c22 * r2) / det
    return [y0, y1, y2]


def sym_eig_min(A: list[list[float]]) -> float:
    """Smallest eigenvalue of a symmetric 2×2 or 3×3 A (closed form; trigonometric for 3×3)."""
    if len(A) == 2:
        (a, b), (_, d) = A
        half = 0.5 * (a + d)
        return half - math.hypot(0.5 * (a - d), b)
    (a, b, c), (_, d, f), (_, _, g) = A
    p1 = b * b + c * c + f * f
    mean = (a + d + g) / 3.0
    p2 = (a - mean) ** 2 + (d - mean) ** 2 + (g - mean) ** 2 + 2.0 * p1
    if p2 == 0.0:
        return mean
    p = math.sqrt(p2 / 6.0)
    a_, d_, g_ = (a - mean) / p, (d - mean) / p, (g - mean) / p
    b_, c_, f_ = b / p, c / p, f / p
    r = 0.5 * (a_ * (d_ * g_ - f_ * f_) - b_ * (b_ * g_ - f_ * c_) + c_ * (b_ * f_ - d_ * c_))
    phi = math.acos(min(1.0, max(-1.0, r))) / 3.0
    return mean + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


def jt(Jl: list[list[float]], y: list[float]) -> list[float]:
    """Jᵀy for J given as m rows."""
    if len(Jl) == 2:
        y0, y1 = y
        return [y0 * a + y1 * b for a, b in zip(*Jl)]
    y0, y1, y2 = y
    return [y0 * a + y1 * b + y2 * c for a, b, c in zip(*Jl)]


def _ref(inverse: inverses.Inverse, J: np.ndarray, e: list[float], **options) -> list[float]:
    return inverse(J, np.array(e), **options).tolist()


# --- the twins: (J array, J rows, e list, **options) -> Δθ list -------------------------

def transpose(J: np.ndarray, Jl: list[list[float]], e: list[float]) -> list[float]:
    """Twin of `inverses.transpose`: α Jᵀe, α = ⟨e, JJᵀe⟩ / ‖JJᵀe‖²."""
    g = jt(Jl, e)
    gg = math.fsum(x * x for x in g)
    scale = math.fsum(x * x for row in Jl for x in row) * math.fsum(x * x for x in e)
    if gg <= 1e-20 * scale:  # Jᵀe is zero or rounding noise: the reference decides
        return _ref(inverses.transpose, J, e)
    Jg = [sum(map(mul, row, g)) for row in Jl]
    alpha = sum(map(mul, e, Jg)) / sum(map(mul, Jg, Jg))
    return [alpha * x for x in g]


def pinv(J: np.ndarray, Jl: list[list[float]], e: list[float], halving_tol: float | None = 1e-4) -> list[float]:
    """Twin of `inverses.pinv`: Jᵀ(JJᵀ)⁻¹Δe at full row rank, where the halving rule never acts."""
    y = None
    if len(Jl) <= len(Jl[0]) and (halving_tol is None or halving_tol >= _HALVING_MIN):
        y = sym_solve(gram(J), e)
    if y is None:
        return _ref(inverses.pinv, J, e, halving_tol=halving_tol)
    return jt(Jl, y)


def svd(J: np.ndarray, Jl: list[list[float]], e: list[float], rcond: float = 1e-12) -> list[float]:
    """Twin of `inverses.svd`: at full row rank with σ_min/σ_max ≥ 1e-2 > rcond every σᵢ is kept,
    and V S⁻¹ Uᵀ e = Jᵀ(JJᵀ)⁻¹e."""
    y = sym_solve(gram(J), e) if rcond <= 1e-3 and len(Jl) <= len(Jl[0]) else None
    if y is None:
        return _ref(inverses.svd, J, e, rcond=rcond)
    return jt(Jl, y)


def truncated(J: np.ndarray, Jl: list[list[float]], e: list[float], threshold: float = 0.01) -> list[float]:
    """Twin of `inverses.truncated`: when every σᵢ ≥ √2·threshold·σ_max (a condition bound of JJᵀ
    below 1/(2·threshold²)), nothing is truncated and the step is Jᵀ(JJᵀ)⁻¹e."""
    kappa = KAPPA_MAX if threshold == 0 else min(KAPPA_MAX, 0.5 / threshold**2)
    y = sym_solve(gram(J), e, kappa=kappa) if len(Jl) <= len(Jl[0]) else None
    if y is None:
        return _ref(inverses.truncated, J, e, threshold=threshold)
    return jt(Jl, y)


def dls(J: np.ndarray, Jl: list[list[float]], e: list[float], damping: float = 0.05) -> list[float]:
    """Twin of `inverses.dls`: Jᵀ(JJᵀ + λ²I)⁻¹Δe by cofactors."""
    y = sym_solve(gram(J), e, damping * damping)  # (** would raise OverflowError for a huge boosted λ)
    if y is None:
        return _ref(inverses.dls, J, e, damping=damping)
    return jt(Jl, y)


def adaptive_dls(J: np.ndarray, Jl: list[list[float]], e: list[float], damping_max: float = 0.1,
                 epsilon: float = 0.05) -> list[float]:
    """Twin of `inverses.adaptive_dls`: σ_min = √λ_min(JJᵀ), λ from `chiaverini_damping`, then
    Jᵀ(JJᵀ + λ²I)⁻¹Δe (the filter form Σ σᵢ/(σᵢ² + λ²) vᵢuᵢᵀΔe, by cofactors)."""
    A = gram(J)
    y = None
    if len(Jl) <= len(Jl[0]):
        sigma_min = math.sqrt(max(sym_eig_min(A), 0.0))
        lam = float(inverses.chiaverini_damping(sigma_min, damping_max, epsilon))
        y = sym_solve(A, e, lam * lam)
    if y is None:
        return _ref(inverses.adaptive_dls, J, e, damping_max=damping_max, epsilon=epsilon)
    return jt(Jl, y)


def sdls(J: np.ndarray, Jl: list[list[float]], e: list[float], gamma_max: float = math.pi / 4,
         effectors: int = 1) -> list[float]:
    """Twin of `inverses.sdls` for one end effector: the same SVD, then the per-triple damping on floats."""
    if effectors != 1:
        return _ref(inverses.sdls, J, e, gamma_max=gamma_max, effectors=effectors)
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    sl, Ucols, Vrows = s.tolist(), U.T.tolist(), Vt.tolist()
    rho = [math.sqrt(sum(x * x for x in col)) for col in zip(*Jl)]  # ρₗ = ‖∂s/∂θₗ‖
    step = [0.0] * len(rho)
    for sigma, u, v in zip(sl, Ucols, Vrows):
        if sigma <= inverses._RANK_EPS * sl[0]:
            continue
        alpha = sum(map(mul, u, e))
        N = math.sqrt(sum(x * x for x in u))
        M = sum(abs(vl) * r for vl, r in zip(v, rho)) / sigma
        gamma = min(1.0, N / M) * gamma_max
        phi = [alpha / sigma * x for x in v]
        step = list(map(float.__add__, step, _clamp_max_abs(phi, gamma)))
    return _clamp_max_abs(step, gamma_max)


def _clamp_max_abs(x: list[float], bound: float) -> list[float]:
    """Twin of `inverses.clamp_max_abs`."""
    peak = max(map(abs, x)) if x else 0.0
    if peak > bound:
        s = bound / peak
        return [v * s for v in x]
    return x


INVERSES: dict[inverses.Inverse, FastInverse] = {
    inverses.transpose: transpose, inverses.pinv: pinv, inverses.svd: svd, inverses.truncated: truncated,
    inverses.dls: dls, inverses.adaptive_dls: adaptive_dls, inverses.sdls: sdls,
}
"""Each reference inverse (the function in `armik.inverses`) -> its fast twin."""


# --- the loop ----------------------------------------------------------------------------

class Outcome(NamedTuple):
    """What `solve_position` found; `armik.solve` wraps it in an IKResult (σ_min from `jacobians`)."""

    status: str
    q: np.ndarray
    error: float
    iterations: int
    restarts: int
    q_rows: np.ndarray
    endpoint_rows: np.ndarray
    distance_rows: np.ndarray
    attempt_rows: np.ndarray
    jacobians: np.ndarray


class _ArmConstants(NamedTuple):
    all_dofs: bool  # the arm's dofs are all of the model's, in order: J is jac[:rows] as it stands
    base: list[float]
    jac: np.ndarray  # (3, nv) buffer for `jacobian`


_CONSTANTS: weakref.WeakKeyDictionary[Arm, _ArmConstants] = weakref.WeakKeyDictionary()


def _constants(arm: Arm) -> _ArmConstants:
    c = _CONSTANTS.get(arm)
    if c is None:
        nv = arm.model.nv
        c = _ArmConstants(arm.n == nv and bool(np.all(arm.dof_adr == np.arange(nv))), arm.base.tolist(),
                          np.empty((3, nv)))
        _CONSTANTS[arm] = c
    return c


def jacobian(arm: Arm) -> np.ndarray:
    """The position Jacobian (task_dims, n) m/rad at the q last set (`mj_comPos` + `mj_jacSite`); a view
    into a buffer that the next call overwrites."""
    c = _constants(arm)
    mujoco.mj_comPos(arm.model, arm.data)
    mujoco.mj_jacSite(arm.model, arm.data, c.jac, None, arm.site_id)
    return c.jac[: arm.task_dims] if c.all_dofs else c.jac[: arm.task_dims][:, arm.dof_adr]


def bounds(arm: Arm) -> tuple[list[float], list[float]]:
    """arm.lower and arm.upper as lists (read afresh: they may have been changed in place)."""
    return arm.lower.tolist(), arm.upper.tolist()


def solve_position(arm: Arm, target: np.ndarray, q0: np.ndarray, inverse: FastInverse, params: dict[str, Any],
                   damping_option: str | None, tol: float, max_iter: int, lower: np.ndarray, upper: np.ndarray,
                   restarts: int, seed: int, cap: float, clamp: float, line_search: bool,
                   singular_tol: float, stall_window: int, stall_rtol: float, stall_qtol: float,
                   within_reach: bool, floor: float, closest_tol: float) -> Outcome:
    """The loop of `armik.solve` for a position target, step for step (see its docstring).

    Arguments are `solve`'s, checked: target (3,) m, q0 (n,) rad, lower/upper (n,) rad (±inf
    without limits), cap and clamp as resolved by `solve` (rad, m). Leaves `arm.data` at the
    returned posture.
    """
    m, d, sid = arm.model, arm.data, arm.site_id
    rows, nv = arm.task_dims, m.nv
    qpos, xpos, qs = d.qpos, d.site_xpos[sid], arm._qpos_slice
    all_dofs, base = _constants(arm)[:2]
    dofs = arm.dof_adr
    kinematics, com_pos, jac_site, empty, sqrt = (mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_jacSite,
                                                  np.empty, math.sqrt)
    tgt = target.tolist()[:rows]
    lo, hi = lower.tolist(), upper.tolist()
    limited = any(map(math.isfinite, lo)) or any(map(math.isfinite, hi))
    boost_floor = 1e-3 * arm.max_reach
    w, w4 = stall_window, 4 * stall_window

    # history rows
    H_q: list[list[float]] = []
    H_x: list[list[float]] = []
    H_dist: list[float] = []
    H_att: list[int] = []
    H_J: list[np.ndarray] = []

    def evaluate(q: list[float]) -> tuple[list[float], list[float], float]:
        """Set q; (endpoint, task error e, ‖e‖)."""
        qpos[qs] = q
        kinematics(m, d)
        x = xpos.tolist()
        e = [t - xi for t, xi in zip(tgt, x)]
        return x, e, sqrt(sum([v * v for v in e]))

    def record(q: list[float], x: list[float], dist: float, att: int) -> tuple[np.ndarray, list[list[float]]]:
        """Append a history row for the posture last evaluated; returns its (J, J as rows)."""
        H_q.append(q)
        H_x.append(x)
        H_dist.append(dist)
        H_att.append(att)
        jac = empty((3, nv))
        com_pos(m, d)
        jac_site(m, d, jac, None, sid)
        J = jac[:rows] if all_dofs else jac[:rows][:, dofs]
        H_J.append(J)
        return J, J.tolist()

    q = q0.tolist()
    x, e, merit = evaluate(q)
    J, Jl = record(q, x, merit, 0)
    best_merit, best_q, best_att = merit, q, 0
    attempt = iterations = 0
    merits, steps, revs = [merit], [0.0], [False]
    trust, boost, prev, prev_norm = cap, 1.0, None, 0.0
    rng = None
    status = None
    while True:
        if not within_reach and merit - floor <= closest_tol and merit > tol:
            status = "unreachable"  # at the least error any posture can have (armik.solve)
            break
        if merit <= tol:
            status = "converged"
            break
        if iterations >= max_iter:
            status = "max_iter"
            break
        e_step = [v * (clamp / merit) for v in e] if merit > clamp else e
        opts = params if boost == 1.0 else {**params, damping_option: max(params[damping_option], boost_floor) * boost}
        dq = inverse(J, Jl, e_step, **opts)
        if limited and (any(map(le, q, lo)) or any(map(ge, q, hi))):
            pinned = [i for i, (v, a, b) in enumerate(zip(q, lo, hi)) if v <= a or v >= b]
            dq = _clamped(inverse, opts, J, e_step, q, lo, hi, pinned, dq)
        peak = max(map(abs, dq))  # the largest |Δθ|, kept through the cap and the halvings (exact)
        if peak > trust:
            s = trust / peak
            dq = [v * s for v in dq]
            peak = peak * s
        if not peak:  # Δθ = 0
            is_stalled = True
        else:
            is_stalled = False
            if rows == 3:
                r0, r1, r2 = Jl
                slope = (e[0] * sum(map(mul, r0, dq)) + e[1] * sum(map(mul, r1, dq))
                         + e[2] * sum(map(mul, r2, dq)))
            else:
                r0, r1 = Jl
                slope = e[0] * sum(map(mul, r0, dq)) + e[1] * sum(map(mul, r1, dq))
            armijo = _ARMIJO * max(slope, 0.0)
            for _ in range(11):  # the full step, then up to 10 halvings
                q_try = [a if v < a else (b if v > b else v) for v, a, b in zip(map(add, q, dq), lo, hi)]
                x_try, e_try, merit_try = evaluate(q_try)
                if not line_search or (merit_try < merit and 0.5 * (merit**2 - merit_try**2) >= armijo):
                    break
                dq = [0.5 * v for v in dq]
                peak *= 0.5
                armijo *= 0.5
            else:
                is_stalled = True
                qpos[qs] = q
                kinematics(m, d)
        if not is_stalled:
            norm = sqrt(sum([v * v for v in dq]))
            reversed_ = prev is not None and sum(map(mul, dq, prev)) < -0.5 * norm * prev_norm
            if reversed_:
                if damping_option:
                    boost *= 4.0
                else:
                    trust = 0.5 * peak
            else:
                boost, trust = max(1.0, 0.5 * boost), min(cap, 1.5 * trust)
            prev, prev_norm = dq, norm
            q, x, e, merit = q_try, x_try, e_try, merit_try
            iterations += 1
            J, Jl = record(q, x, merit, attempt)
            if merit < best_merit:
                best_merit, best_q, best_att = merit, q, attempt
            merits.append(merit)
            steps.append(peak)
            revs.append(reversed_)
            k = len(merits)
            if k > w:  # the stall test, `armik.solve._stalled`, on the window kept as three lists
                old = merits[-1 - w]
                if old - merit <= stall_rtol * (old - floor) and sum(steps[k - w:]) <= stall_qtol:
                    is_stalled = True
                elif k > w4:
                    old = merits[-1 - w4]
                    if (old - merit <= 100 * stall_rtol * (old - floor)
                            or (sum(revs[k - w4:]) >= 2 and old - merit <= 1e-2 * (old - floor))):
                        is_stalled = True
        if is_stalled and not merit <= tol:
            if not within_reach and merit - floor <= tol:
                status = "unreachable"  # within tol of the least possible error (armik.solve)
                break
            if not within_reach and not _stationary(J, e, q, lower, upper):
                break  # out of reach: no restart mends this stall (armik.solve); status from the best below
            if attempt < restarts and iterations + attempt < max_iter:  # a restart costs a unit of budget
                attempt += 1
                if rng is None:
                    rng = np.random.default_rng(seed)
                q = np.clip(arm.random_q(rng), lower, upper).tolist()
                x, e, merit = evaluate(q)
                J, Jl = record(q, x, merit, attempt)
                if merit < best_merit:
                    best_merit, best_q, best_att = merit, q, attempt
                merits, steps, revs = [merit], [0.0], [False]
                trust, boost, prev, prev_norm = cap, 1.0, None, 0.0
            else:
                break  # status decided from the best attempt below
    if status is None or (status != "converged" and best_merit < merit):
        if best_merit < merit:
            q = best_q
            x, e, merit = evaluate(q)
            merit = best_merit
            record(q, x, merit, best_att)
    Js = np.array(H_J)
    if status is None:
        from armik.jit import _classify

        status = _classify(arm, Js[-1], np.array(q), np.array(x), target, lower, upper, within_reach, singular_tol,
                           floor, tol)
    return Outcome(status, np.array(q), sqrt(sum([v * v for v in e])), iterations, attempt, np.array(H_q),
                   np.array(H_x), np.array(H_dist), np.array(H_att, dtype=int), Js)


def _stationary(J: np.ndarray, e: list[float], q: list[float], lower: np.ndarray, upper: np.ndarray) -> bool:
    from armik.solve import stationary

    return stationary(J, np.array(e), np.array(q), lower, upper)


def _clamped(inverse: FastInverse, opts: dict[str, Any], J: np.ndarray, e: list[float], q: list[float],
             lo: list[float], hi: list[float], pinned: list[int], dq: list[float]) -> list[float]:
    """`armik.solve._clamped_step`, given its first step dq: drop the joints pinned at a limit and
    pushed outward from J (zero their columns) and solve again, until none is pushed."""
    n = len(q)
    free = [True] * n
    for k in range(n):
        if k:
            Jf = J * np.array(free)
            dq = inverse(Jf, Jf.tolist(), e, **opts)
        push = [i for i in pinned if free[i] and ((q[i] <= lo[i] and dq[i] < 0) or (q[i] >= hi[i] and dq[i] > 0))]
        if not push:
            break
        free[max(push, key=lambda i: abs(dq[i]))] = False  # one at a time, the one pushed hardest
    return [v if f else 0.0 for v, f in zip(dq, free)]
