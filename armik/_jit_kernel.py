"""The numba kernel of `armik.jit` (imported only when numba is installed and the kernel is used).

Module-level functions, so that numba's on-disk cache (`cache=True`) finds them again in the next
process. MuJoCo's functions are linked by symbol name from the libmujoco that the `mujoco` package
loaded (`LIBMUJOCO`, set by `armik.jit` before importing this module).
"""

from __future__ import annotations

import ctypes
import math

import llvmlite.binding
import numba
import numpy as np
from numba import types

from armik import jit

CONVERGED, MAX_ITER, STALLED, ABORT, CLOSEST = jit.CONVERGED, jit.MAX_ITER, jit.STALLED, jit.ABORT, jit.CLOSEST
_ARMIJO = jit._ARMIJO
RANK_EPS = jit._RANK_EPS

ctypes.CDLL(jit.LIBMUJOCO)  # the same library the mujoco bindings loaded
llvmlite.binding.load_library_permanently(jit.LIBMUJOCO)  # its symbols, for the compiled code to link to
# Pointers are passed as integers (MjModel._address, array.ctypes.data): same registers on x86-64 and arm64.
ptr = types.intp
kin = types.ExternalFunction("mj_kinematics", types.void(ptr, ptr))
com = types.ExternalFunction("mj_comPos", types.void(ptr, ptr))
jsite = types.ExternalFunction("mj_jacSite", types.void(ptr, ptr, ptr, ptr, types.int32))
njit = numba.njit(cache=True, nogil=True)


@njit
def sym_solve(A, rows, e, shift, kappa, y):
    """armik.fast.sym_solve into y; False when not positive definite or above the condition bound."""
    if rows == 2:
        a = A[0, 0] + shift
        b = A[0, 1]
        dd = A[1, 1] + shift
        det = a * dd - b * b
        nA = a * a + 2.0 * b * b + dd * dd
        if not det > 0.0 or nA > kappa * det:
            return False
        e0, e1 = e[0], e[1]
        y0, y1 = (dd * e0 - b * e1) / det, (a * e1 - b * e0) / det
        if nA > 100.0 * det:  # one step of iterative refinement, as in armik.fast
            r0, r1 = e0 - (a * y0 + b * y1), e1 - (b * y0 + dd * y1)
            y0, y1 = y0 + (dd * r0 - b * r1) / det, y1 + (a * r1 - b * r0) / det
        y[0], y[1] = y0, y1
        return True
    a = A[0, 0] + shift
    b = A[0, 1]
    c = A[0, 2]
    dd = A[1, 1] + shift
    f = A[1, 2]
    g = A[2, 2] + shift
    c00, c01, c02 = dd * g - f * f, c * f - b * g, b * f - c * dd
    c11, c12, c22 = a * g - c * c, b * c - a * f, a * dd - b * b
    det = a * c00 + b * c01 + c * c02
    nA = a * a + dd * dd + g * g + 2.0 * (b * b + c * c + f * f)
    nC = c00 * c00 + c11 * c11 + c22 * c22 + 2.0 * (c01 * c01 + c02 * c02 + c12 * c12)
    if not det > 0.0 or det * det < 1e-18 * (nA * nA * nA) or nA * nC > (kappa * det) * (kappa * det):
        return False
    e0, e1, e2 = e[0], e[1], e[2]
    y0 = (c00 * e0 + c01 * e1 + c02 * e2) / det
    y1 = (c01 * e0 + c11 * e1 + c12 * e2) / det
    y2 = (c02 * e0 + c12 * e1 + c22 * e2) / det
    if nA * nC > 1e4 * det * det:
        r0 = e0 - (a * y0 + b * y1 + c * y2)
        r1 = e1 - (b * y0 + dd * y1 + f * y2)
        r2 = e2 - (c * y0 + f * y1 + g * y2)
        y0 += (c00 * r0 + c01 * r1 + c02 * r2) / det
        y1 += (c01 * r0 + c11 * r1 + c12 * r2) / det
        y2 += (c02 * r0 + c12 * r1 + c22 * r2) / det
    y[0], y[1], y[2] = y0, y1, y2
    return True


@njit
def eig_min(A, rows):
    """armik.fast.sym_eig_min."""
    if rows == 2:
        a, b, dd = A[0, 0], A[0, 1], A[1, 1]
        return 0.5 * (a + dd) - math.hypot(0.5 * (a - dd), b)
    a, b, c, dd, f, g = A[0, 0], A[0, 1], A[0, 2], A[1, 1], A[1, 2], A[2, 2]
    p1 = b * b + c * c + f * f
    mean = (a + dd + g) / 3.0
    p2 = (a - mean) ** 2 + (dd - mean) ** 2 + (g - mean) ** 2 + 2.0 * p1
    if p2 == 0.0:
        return mean
    p = math.sqrt(p2 / 6.0)
    a_, d_, g_ = (a - mean) / p, (dd - mean) / p, (g - mean) / p
    b_, c_, f_ = b / p, c / p, f / p
    r = 0.5 * (a_ * (d_ * g_ - f_ * f_) - b_ * (b_ * g_ - f_ * c_) + c_ * (b_ * f_ - d_ * c_))
    phi = math.acos(min(1.0, max(-1.0, r))) / 3.0
    return mean + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


@njit
def jt(J, rows, n, free, y, dq):
    for j in range(n):
        if free[j]:
            if rows == 2:
                dq[j] = y[0] * J[0, j] + y[1] * J[1, j]
            else:
                dq[j] = y[0] * J[0, j] + y[1] * J[1, j] + y[2] * J[2, j]
        else:
            dq[j] = 0.0


@njit
def clamp_max_abs(x, bound):
    """armik.fast._clamp_max_abs, in place."""
    peak = 0.0
    for j in range(x.size):
        peak = max(peak, abs(x[j]))
    if peak > bound:
        s = bound / peak
        for j in range(x.size):
            x[j] = x[j] * s


@njit
def sdls(J, rows, n, free, e, gamma_max, dq):
    """armik.fast.sdls (one end effector) on J with its columns outside `free` zeroed."""
    Jf = np.zeros((rows, n))
    for r in range(rows):
        for j in range(n):
            if free[j]:
                Jf[r, j] = J[r, j]
    U, s, Vt = np.linalg.svd(Jf, full_matrices=False)
    rho = np.empty(n)
    for j in range(n):
        acc = 0.0
        for r in range(rows):
            acc += Jf[r, j] * Jf[r, j]
        rho[j] = math.sqrt(acc)
    phi = np.empty(n)
    for j in range(n):
        dq[j] = 0.0
    for i in range(s.size):
        sigma = s[i]
        if sigma <= RANK_EPS * s[0]:
            continue
        alpha = 0.0
        nn = 0.0
        for r in range(rows):
            alpha += U[r, i] * e[r]
            nn += U[r, i] * U[r, i]
        M = 0.0
        for j in range(n):
            M += abs(Vt[i, j]) * rho[j]
        M = M / sigma
        gamma = min(1.0, math.sqrt(nn) / M) * gamma_max
        c = alpha / sigma
        for j in range(n):
            phi[j] = c * Vt[i, j]
        clamp_max_abs(phi, gamma)
        for j in range(n):
            dq[j] = dq[j] + phi[j]
    clamp_max_abs(dq, gamma_max)


@njit
def masked(J, rows, n, free):
    """J with its columns outside `free` zeroed (a new array)."""
    Jf = np.zeros((rows, n))
    for r in range(rows):
        for j in range(n):
            if free[j]:
                Jf[r, j] = J[r, j]
    return Jf


@njit
def reference_step(method, J, rows, n, free, e, p0, p1, dq):
    """The reference inverse of `armik.inverses` where the closed form does not apply (an ill-conditioned
    or rank-deficient JJᵀ, Jᵀe ≈ 0): the same SVD formulas, with numba's LAPACK."""
    Jf = masked(J, rows, n, free)
    ev = e[:rows].copy()
    if method == 0:  # transpose, exactly as the reference: zero step only when ‖JJᵀe‖ = 0
        g = Jf.T @ ev
        Jg = Jf @ g
        denom = Jg @ Jg
        if denom == 0.0:
            dq[:] = 0.0
        else:
            dq[:] = (ev @ Jg) / denom * g
        return
    if method == 1:  # pinv with the lecture's halving (p0 = halving_tol, < 0 for None)
        A = Jf @ Jf.T
        S = np.linalg.svd(A)[1]
        tol = S.max() * rows * np.finfo(np.float64).eps
        if np.sum(S > tol) == rows:
            Jp = Jf.T @ np.linalg.inv(A)
        else:
            u, sv, vt = np.linalg.svd(Jf, full_matrices=False)
            large = sv > 1e-13 * sv.max()
            sinv = np.zeros(sv.size)
            for i in range(sv.size):
                if large[i]:
                    sinv[i] = 1.0 / sv[i]
            Jp = vt.T @ (sinv.reshape(-1, 1) * u.T)
        nonzero = 0
        for j in range(n):
            if free[j]:
                for r in range(rows):
                    if Jf[r, j] != 0.0:
                        nonzero += 1
                        break
        if p0 >= 0.0 and nonzero >= rows:  # the rule is for singular configurations (armik.inverses.pinv)
            P = np.eye(rows) - Jf @ Jp
            for _ in range(30):
                if np.linalg.norm(P @ ev) <= p0:
                    break
                ev = 0.5 * ev
        dq[:] = Jp @ ev
        return
    U, sv, Vt = np.linalg.svd(Jf, full_matrices=False)
    smax = sv[0] if sv.size else 0.0
    filt = np.zeros(sv.size)
    for i in range(sv.size):
        si = sv[i]
        if method == 2:  # svd: every σᵢ > rcond·σ_max (p0 = rcond)
            if si > p0 * smax:
                filt[i] = 1.0 / si
        elif method == 3:  # truncated: σᵢ ≥ threshold·σ_max and > 0 (p0 = threshold)
            if si >= p0 * smax and si > RANK_EPS * smax:
                filt[i] = 1.0 / si
        elif method == 4:  # dls in its filter form (p0 = λ)
            if si > RANK_EPS * smax:
                filt[i] = si / (si * si + p0 * p0)
    if method == 5:  # adaptive_dls (p0 = λ_max, p1 = ε)
        smin = sv[sv.size - 1] if rows <= n else 0.0
        lam = 0.0 if smin >= p1 else p0 * math.sqrt(1.0 - (smin / p1) ** 2)
        for i in range(sv.size):
            d = sv[i] * sv[i] + lam * lam
            if d > 0:
                filt[i] = sv[i] / d
    dq[:] = Vt.T @ (filt * (U.T @ ev))


@njit
def step(method, J, rows, n, free, e, p0, p1, kappa, A, y, dq):
    """Δθ of `method` on J with its columns outside `free` zeroed (always True: kept for the ABORT path)."""
    if method == 6:
        sdls(J, rows, n, free, e, p0, dq)
        return True
    if method == 0:  # transpose: g = Jᵀe (in dq), α = ⟨e, Jg⟩ / ‖Jg‖²
        jt(J, rows, n, free, e, dq)
        gg = 0.0
        for j in range(n):
            gg += dq[j] * dq[j]
        sj = 0.0
        for r in range(rows):
            for j in range(n):
                if free[j]:
                    sj += J[r, j] * J[r, j]
        se = 0.0
        for r in range(rows):
            se += e[r] * e[r]
        if gg <= 1e-20 * (sj * se):
            reference_step(method, J, rows, n, free, e, p0, p1, dq)
            return True
        num = 0.0
        den = 0.0
        for r in range(rows):
            s = 0.0
            for j in range(n):
                if free[j]:
                    s += J[r, j] * dq[j]
            num += e[r] * s
            den += s * s
        alpha = num / den
        for j in range(n):
            dq[j] = alpha * dq[j]
        return True
    for r in range(rows):  # A = Jf Jfᵀ
        for c in range(rows):
            s = 0.0
            for j in range(n):
                if free[j]:
                    s += J[r, j] * J[c, j]
            A[r, c] = s
    shift = 0.0
    if method == 4:  # dls
        shift = p0 * p0
    elif method == 5:  # adaptive_dls
        lam = 0.0
        if rows <= n:
            smin = math.sqrt(max(eig_min(A, rows), 0.0))
            if smin < p1:
                lam = p0 * math.sqrt(1.0 - (smin / p1) ** 2)
        else:
            smin = 0.0
        shift = lam * lam
    if (rows > n and method != 4) or not sym_solve(A, rows, e, shift, kappa, y):
        reference_step(method, J, rows, n, free, e, p0, p1, dq)
        return True
    jt(J, rows, n, free, y, dq)
    return True


@njit
def evaluate(mp, dp, qpos, xpos, qadr, sid, rows, tgt, q, x, e):
    for i in range(q.size):
        qpos[qadr[i]] = q[i]
    kin(mp, dp)
    for k in range(3):
        x[k] = xpos[sid, k]
    s = 0.0
    for k in range(rows):
        e[k] = tgt[k] - x[k]
        s += e[k] * e[k]
    return math.sqrt(s)


@njit
def record(mp, dp, jac, dofs, sid, rows, n, q, x, dist, att, H_q, H_x, H_d, H_a, H_J, row, J):
    for i in range(n):
        H_q[row, i] = q[i]
    for k in range(3):
        H_x[row, k] = x[k]
    H_d[row] = dist
    H_a[row] = att
    com(mp, dp)
    jsite(mp, dp, jac.ctypes.data, 0, sid)
    for r in range(rows):
        for j in range(n):
            J[r, j] = jac[r, dofs[j]]
            H_J[row, r, j] = J[r, j]


@njit
def kernel(mp, dp, qpos, xpos, jac, qadr, dofs, tgt, q_start, lo, hi, P, ints, best, H_q, H_x, H_d, H_a, H_J):
    """One attempt from q_start; the outcome code in ints[11] (see CONVERGED ...)."""
    p0, p1, kappa, tol, cap, clamp, boost_floor, rtol, qtol = P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8]
    fl = max(P[9], 0.0)  # the least error any posture can have (armik.solve.reach_floor)
    beyond, ctol = P[9] >= 0.0, P[10]  # the target is out of reach (P[9] < 0 within reach)
    max_iter, line_search, w, boostable, method = ints[0], ints[1] != 0, ints[2], ints[3] != 0, ints[4]
    rows, sid, attempt, iterations, row, best_row = ints[5], ints[6], ints[7], ints[8], ints[9], ints[10]
    n = q_start.size
    q = q_start.copy()
    q_try, dq, prev = np.empty(n), np.empty(n), np.empty(n)
    free = np.ones(n, dtype=np.bool_)
    x, e, x_try, e_try, e_step = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    J, A, y = np.empty((rows, n)), np.empty((3, 3)), np.empty(3)
    budget = max_iter - iterations + 1
    merits, steps, revs = np.empty(budget + 1), np.empty(budget + 1), np.zeros(budget + 1, dtype=np.int64)
    merit = evaluate(mp, dp, qpos, xpos, qadr, sid, rows, tgt, q, x, e)
    record(mp, dp, jac, dofs, sid, rows, n, q, x, merit, attempt, H_q, H_x, H_d, H_a, H_J, row, J)
    if merit < best[0]:
        best[0], best_row = merit, row
    row += 1
    merits[0], steps[0], revs[0] = merit, 0.0, 0
    k = 1
    trust, boost, have_prev, prev_norm = cap, 1.0, False, 0.0
    code = STALLED
    while True:
        if beyond and merit - fl <= ctol and merit > tol:
            code = CLOSEST
            break
        if merit <= tol:
            code = CONVERGED
            break
        if iterations >= max_iter:
            code = MAX_ITER
            break
        if merit > clamp:
            for r in range(rows):
                e_step[r] = e[r] * (clamp / merit)
        else:
            for r in range(rows):
                e_step[r] = e[r]
        a0, a1 = p0, p1
        if boost != 1.0:  # the damping option (p0 of dls and adaptive_dls), raised
            a0 = max(p0, boost_floor) * boost
        for j in range(n):
            free[j] = True
        if not step(method, J, rows, n, free, e_step, a0, a1, kappa, A, y, dq):
            code = ABORT
            break
        pinned = False
        for j in range(n):
            if q[j] <= lo[j] or q[j] >= hi[j]:
                pinned = True
        if pinned:  # armik.fast._clamped
            for it in range(n):
                if it > 0:
                    if not step(method, J, rows, n, free, e_step, a0, a1, kappa, A, y, dq):
                        code = ABORT
                        break
                worst, push = -1, -1.0  # drop one joint at a time, the one pushed hardest
                for j in range(n):
                    if free[j] and ((q[j] <= lo[j] and dq[j] < 0) or (q[j] >= hi[j] and dq[j] > 0)):
                        if abs(dq[j]) > push:
                            worst, push = j, abs(dq[j])
                if worst < 0:
                    break
                free[worst] = False
            if code == ABORT:
                break
            for j in range(n):
                if not free[j]:
                    dq[j] = 0.0
        peak = 0.0
        for j in range(n):
            peak = max(peak, abs(dq[j]))
        if peak > trust:
            s = trust / peak
            for j in range(n):
                dq[j] = dq[j] * s
            peak = peak * s
        is_stalled = False
        merit_try = 0.0
        if not peak:
            is_stalled = True
        else:
            slope = 0.0
            for r in range(rows):
                s = 0.0
                for j in range(n):
                    s += J[r, j] * dq[j]
                slope += e[r] * s
            armijo = _ARMIJO * max(slope, 0.0)
            accepted = False
            for _ in range(11):
                for j in range(n):
                    v = q[j] + dq[j]
                    q_try[j] = lo[j] if v < lo[j] else (hi[j] if v > hi[j] else v)
                merit_try = evaluate(mp, dp, qpos, xpos, qadr, sid, rows, tgt, q_try, x_try, e_try)
                if not line_search or (merit_try < merit and 0.5 * (merit**2 - merit_try**2) >= armijo):
                    accepted = True
                    break
                for j in range(n):
                    dq[j] = 0.5 * dq[j]
                peak *= 0.5
                armijo *= 0.5
            if not accepted:
                is_stalled = True
                for i in range(n):
                    qpos[qadr[i]] = q[i]
                kin(mp, dp)
        if not is_stalled:
            s = 0.0
            dot = 0.0
            for j in range(n):
                s += dq[j] * dq[j]
                dot += dq[j] * prev[j]
            norm = math.sqrt(s)
            reversed_ = have_prev and dot < -0.5 * norm * prev_norm
            if reversed_:
                if boostable:
                    boost *= 4.0
                else:
                    trust = 0.5 * peak
            else:
                boost, trust = max(1.0, 0.5 * boost), min(cap, 1.5 * trust)
            for j in range(n):
                prev[j] = dq[j]
                q[j] = q_try[j]
            have_prev, prev_norm = True, norm
            for r in range(3):
                x[r] = x_try[r]
                e[r] = e_try[r]
            merit = merit_try
            iterations += 1
            record(mp, dp, jac, dofs, sid, rows, n, q, x, merit, attempt, H_q, H_x, H_d, H_a, H_J, row, J)
            if merit < best[0]:
                best[0], best_row = merit, row
            row += 1
            merits[k], steps[k], revs[k] = merit, peak, 1 if reversed_ else 0
            k += 1
            if k > w:  # the stall test, as in armik.fast
                old = merits[k - 1 - w]
                sw = 0.0
                for i in range(k - w, k):
                    sw += steps[i]
                if old - merit <= rtol * (old - fl) and sw <= qtol:
                    is_stalled = True
                elif k > 4 * w:
                    old = merits[k - 1 - 4 * w]
                    nrev = 0
                    for i in range(k - 4 * w, k):
                        nrev += revs[i]
                    if old - merit <= 100 * rtol * (old - fl) or (nrev >= 2 and old - merit <= 1e-2 * (old - fl)):
                        is_stalled = True
        if is_stalled and not merit <= tol:
            code = STALLED
            break
    ints[8], ints[9], ints[10], ints[11] = iterations, row, best_row, code


@njit
def floor_loop(mp, dp, jac, sid, calls):
    """`calls` times mj_kinematics + mj_comPos + mj_jacSite from compiled code (the benchmark's floor)."""
    for _ in range(calls):
        kin(mp, dp)
        com(mp, dp)
        jsite(mp, dp, jac.ctypes.data, 0, sid)
