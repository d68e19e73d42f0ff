"""Small dense linear algebra for the compiled steps (numba), written once for every method.

J is the task Jacobian (m rows, n joints); `free` marks the joints a step may move: the columns of
the others count as zero (the clamping of pinned joints), without copying J. The closed forms solve
the m×m system (J Jᵀ + shift·I) y = e for m = 2, 3 by the adjugate (cheaper than LAPACK by far at
this size) and by Cholesky for larger m; each refuses (returns False) when the matrix is not positive
definite or its condition exceeds `kappa`, and the method then takes its SVD form, as the reference
does (`armik.ik.methods.<name>.inverse`).
"""

from __future__ import annotations

import math

import numpy as np

from armik.ik.rules import RANK_EPS, inline, leaf, njit

NEGLIGIBLE = 1e-14
"""A row of the Jacobi sweeps this much shorter than the longest counts as zero (`jacobi_sweeps`): below
RANK_EPS, so every method already treats its singular value as zero."""


@leaf
def gram(J, m, free, A):
    """A[:m, :m] = J_f J_fᵀ with the columns outside `free` left out."""
    n = free.size
    for r in range(m):
        for c in range(r, m):
            s = 0.0
            for j in range(n):
                if free[j]:
                    s += J[r, j] * J[c, j]
            A[r, c] = s
            A[c, r] = s


@leaf
def jt(J, m, free, y, dq):
    """dq = J_fᵀ y (zero for the joints outside `free`)."""
    for j in range(free.size):
        s = 0.0
        if free[j]:
            for r in range(m):
                s += y[r] * J[r, j]
        dq[j] = s


@njit
def clamp_max_abs(x, bound):
    """Scale x in place so that its largest |component| is at most bound (Buss & Kim's ClampMaxAbs)."""
    peak = 0.0
    for j in range(x.size):
        peak = max(peak, abs(x[j]))
    if peak > bound:
        s = bound / peak
        for j in range(x.size):
            x[j] = x[j] * s


@leaf
def _solve2(A, e, shift, kappa, y):
    a, b, d = A[0, 0] + shift, A[0, 1], A[1, 1] + shift
    det = a * d - b * b
    nA = a * a + 2.0 * b * b + d * d
    if not det > 0.0 or nA > kappa * det:
        return False
    y0, y1 = (d * e[0] - b * e[1]) / det, (a * e[1] - b * e[0]) / det
    if nA > 100.0 * det:  # one step of iterative refinement
        r0, r1 = e[0] - (a * y0 + b * y1), e[1] - (b * y0 + d * y1)
        y0, y1 = y0 + (d * r0 - b * r1) / det, y1 + (a * r1 - b * r0) / det
    y[0], y[1] = y0, y1
    return True


@leaf
def _solve3(A, e, shift, kappa, y):
    a, b, c = A[0, 0] + shift, A[0, 1], A[0, 2]
    d, f, g = A[1, 1] + shift, A[1, 2], A[2, 2] + shift
    c00, c01, c02 = d * g - f * f, c * f - b * g, b * f - c * d  # the adjugate
    c11, c12, c22 = a * g - c * c, b * c - a * f, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    nA = a * a + d * d + g * g + 2.0 * (b * b + c * c + f * f)
    nC = c00 * c00 + c11 * c11 + c22 * c22 + 2.0 * (c01 * c01 + c02 * c02 + c12 * c12)
    if not det > 0.0 or det * det < 1e-18 * (nA * nA * nA) or nA * nC > (kappa * det) * (kappa * det):
        return False
    e0, e1, e2 = e[0], e[1], e[2]
    y0 = (c00 * e0 + c01 * e1 + c02 * e2) / det
    y1 = (c01 * e0 + c11 * e1 + c12 * e2) / det
    y2 = (c02 * e0 + c12 * e1 + c22 * e2) / det
    if nA * nC > 1e4 * det * det:  # one step of iterative refinement
        r0 = e0 - (a * y0 + b * y1 + c * y2)
        r1 = e1 - (b * y0 + d * y1 + f * y2)
        r2 = e2 - (c * y0 + f * y1 + g * y2)
        y0 += (c00 * r0 + c01 * r1 + c02 * r2) / det
        y1 += (c01 * r0 + c11 * r1 + c12 * r2) / det
        y2 += (c02 * r0 + c12 * r1 + c22 * r2) / det
    y[0], y[1], y[2] = y0, y1, y2
    return True


@njit
def _cholesky_solve(A, m, e, shift, kappa, y):
    L = np.zeros((m, m))
    big, small = 0.0, math.inf
    for i in range(m):
        for k in range(i + 1):
            s = A[i, k] + (shift if i == k else 0.0)
            for p in range(k):
                s -= L[i, p] * L[k, p]
            if i == k:
                if not s > 0.0:
                    return False
                L[i, i] = math.sqrt(s)
                big, small = max(big, A[i, i] + shift), min(small, s)
            else:
                L[i, k] = s / L[k, k]
    if big > kappa * small:  # max Aᵢᵢ / min pivot: a lower bound of the condition number
        return False
    for i in range(m):  # L z = e, then Lᵀ y = z
        s = e[i]
        for p in range(i):
            s -= L[i, p] * y[p]
        y[i] = s / L[i, i]
    for i in range(m - 1, -1, -1):
        s = y[i]
        for p in range(i + 1, m):
            s -= L[p, i] * y[p]
        y[i] = s / L[i, i]
    return True


@njit
def sym_solve(A, m, e, shift, kappa, y):
    """y = (A + shift·I)⁻¹ e for the symmetric m×m A; False when not positive definite or the
    condition exceeds kappa (then y is undefined). The condition test is an upper bound of the 2-norm
    condition for m ≤ 3 (Frobenius norms of A and its adjugate), a lower bound above (max Aᵢᵢ over the
    least Cholesky pivot): a method whose closed form is exact only below a condition takes it for
    m ≤ 3 alone."""
    if m == 2:
        return _solve2(A, e, shift, kappa, y)
    if m == 3:
        return _solve3(A, e, shift, kappa, y)
    return _cholesky_solve(A, m, e, shift, kappa, y)


@njit
def eig_min(A, m):
    """The smallest eigenvalue of the symmetric positive semi-definite A[:m, :m] (closed forms for m = 2,
    3; above, σ_min² of its Cholesky-free square root is not needed: the SVD of J gives it directly,
    so callers with m > 3 take the SVD form)."""
    if m == 2:
        a, b, d = A[0, 0], A[0, 1], A[1, 1]
        return 0.5 * (a + d) - math.hypot(0.5 * (a - d), b)
    a, b, c, d, f, g = A[0, 0], A[0, 1], A[0, 2], A[1, 1], A[1, 2], A[2, 2]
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


@njit
def _columns(J, m, free, wide, k, length, Qt):
    """The rows the Jacobi sweeps turn, (k, length + k): first the columns of B = J_fᵀ Q (wide) or J_f Q
    (tall), Q = Qtᵀ the start rotation (k, k), then Qt's rows beside them, so that one loop turns both
    (contiguous: the sweeps run along them)."""
    X = np.zeros((k, length + k))
    for p in range(k):
        for i in range(length):  # wide: column i of J_f against Q's column p; tall: row i of J_f
            acc = 0.0
            if wide and free[i]:
                for r in range(m):
                    acc += Qt[p, r] * J[r, i]
            elif not wide:
                for j in range(free.size):
                    if free[j]:
                        acc += Qt[p, j] * J[i, j]
            X[p, i] = acc
        for i in range(k):
            X[p, length + i] = Qt[p, i]
    return X


@njit
def is_rotation(Qt, k):
    """Whether Qt[:k, :k] is orthogonal (to 1e-10): a valid start for `svd_from`."""
    for a in range(k):
        for b in range(a, k):
            d = 0.0
            for i in range(k):
                d += Qt[a, i] * Qt[b, i]
            if abs(d - (1.0 if a == b else 0.0)) > 1e-10:
                return False
    return True


def _partner(k2: int, r: int, i: int) -> tuple[int, int]:
    """Round r's i-th pair (a, b) of the round-robin order on k2 (even) rows: row 0 stays, the others
    turn one place per round (each pair of rows meets once in k2 − 1 rounds)."""
    a, b = (i - 1 + r) % (k2 - 1), (k2 - 2 - i + r) % (k2 - 1)
    return (0 if i == 0 else 1 + a), 1 + b


def _round_robin(k_max: int) -> np.ndarray:
    """ROUND_ROBIN: row k (2 ≤ k ≤ k_max) holds the k(k − 1)/2 pairs (p, q), p < q, of one sweep over k
    rows, flat, a round's pairs (sharing no row) one after another; an odd k leaves out the pairs of the
    row it does not have."""
    table = np.zeros((k_max + 1, k_max * (k_max - 1)), dtype=np.int64)
    for k in range(2, k_max + 1):
        k2 = k + k % 2
        pairs = [sorted(_partner(k2, r, i)) for r in range(k2 - 1) for i in range(k2 // 2)]
        flat = [x for p, q in pairs if q < k for x in (p, q)]
        table[k, :len(flat)] = flat
    return table


ROUND_ROBIN = _round_robin(12)
"""The pair order of `jacobi_sweeps` for k ≤ 12 rows (a task has at most 6)."""


@njit
def jacobi_sweeps(X, k, length):
    """One-sided Jacobi: rotate the k rows of X[:, :length] (and the rest of each row with them: the
    rotation so far, `_columns`) until they are orthogonal to 1e-15.
    The squared norms are recomputed each sweep and updated in between (α − tγ, β + tγ: Hestenes's
    identities), so a pair costs one dot product, not three. The pairs go in round-robin order: the k/2
    pairs of a round share no row, so the processor overlaps their chains of square roots and divisions
    (each pair waits on the last in the cyclic order), and the sweeps are as many or fewer. Convergence is
    quadratic: a sweep whose largest cosine was below 1e-8 leaves them below about 1e-16, so no sweep
    follows it to confirm. A row shorter than NEGLIGIBLE × the longest is rounding (a rank-deficient J:
    pinned joints, a stretched arm): the angles between such rows never settle, and turning one against a
    long row moves that by less than NEGLIGIBLE, so those pairs are left alone. Returns the number of
    sweeps."""
    if k >= ROUND_ROBIN.shape[0]:
        raise ValueError("jacobi_sweeps: more rows than linalg.ROUND_ROBIN orders")
    width, order = X.shape[1], ROUND_ROBIN[k]
    norm2 = np.empty(k)
    for sweep in range(60):
        big = 0.0
        for p in range(k):
            acc = 0.0
            for i in range(length):
                acc += X[p, i] * X[p, i]
            norm2[p] = acc
            big = max(big, acc)
        tiny = NEGLIGIBLE * NEGLIGIBLE * big
        off2 = 0.0  # the largest squared cosine met in this sweep
        for pair in range(k * (k - 1) // 2):
            p, q = order[2 * pair], order[2 * pair + 1]
            alpha, beta, gamma = norm2[p], norm2[q], 0.0
            if alpha <= tiny or beta <= tiny:
                continue
            for j in range(length):
                gamma += X[p, j] * X[q, j]
            if gamma == 0.0 or gamma * gamma <= 1e-30 * (alpha * beta):
                continue
            off2 = max(off2, gamma * gamma / (alpha * beta))
            # the rotation that zeroes γ: tan θ = t = sign(ζ)/(|ζ| + √(1 + ζ²)), ζ = (β − α)/2γ, taken as
            # cos θ = w/h, sin θ = sign(β − α)·2γ/h with w = |β − α| + √((β − α)² + 4γ²), h = √(w² + 4γ²)
            # (the same angle with two divisions fewer in the chain each pair waits on)
            d, g = beta - alpha, 2.0 * gamma
            w = abs(d) + math.sqrt(d * d + g * g)
            h = math.sqrt(w * w + g * g)
            c, sn = w / h, math.copysign(1.0, d) * g / h
            for j in range(width):
                xp, xq = X[p, j], X[q, j]
                X[p, j] = c * xp - sn * xq
                X[q, j] = sn * xp + c * xq
            t = sn / c
            norm2[p], norm2[q] = max(alpha - t * gamma, 0.0), max(beta + t * gamma, 0.0)
        if off2 < 1e-16:
            return sweep + 1
    return 60


@njit
def svd(J, m, free):
    """The thin SVD of J_f (m, n; the columns outside `free` zero): (U (m, k), s (k,), Vt (k, n)),
    k = min(m, n), s descending. One-sided Jacobi (Hestenes 1958; Demmel & Veselić 1992): the columns
    of Jᵀ (or of J when it is tall) are rotated until orthogonal; accurate to the last digits for
    these small matrices, and plain loops, which numba compiles in a fraction of LAPACK's time."""
    k = min(m, free.size)
    return svd_from(J, m, free, np.eye(k))


@inline
def _descending(s):
    """The indices that sort s (k ≤ 6 values) in descending order, by insertion (numba's argsort is a
    general quicksort: several times the cost at this size)."""
    order = np.arange(s.size)
    for i in range(1, s.size):
        o, j = order[i], i
        while j > 0 and s[order[j - 1]] < s[o]:
            order[j] = order[j - 1]
            j -= 1
        order[j] = o
    return order


@njit
def svd_from(J, m, free, Qt):
    """`svd` with the Jacobi rotations started from the orthogonal Qt (k, k) and the final ones written
    back to it: a loop whose J changes a little per step passes the last ones (fewer sweeps; the SVD
    is the same to rounding)."""
    n = free.size
    wide = m <= n
    length, k = (n, m) if wide else (m, n)
    X = _columns(J, m, free, wide, k, length, Qt)
    jacobi_sweeps(X, k, length)
    Qt[:, :] = X[:, length:]
    s = np.zeros(k)
    for p in range(k):
        acc = 0.0
        for i in range(length):
            acc += X[p, i] * X[p, i]
        s[p] = math.sqrt(acc)
    order = _descending(s)
    U, Vt, ss = np.zeros((m, k)), np.zeros((k, n)), np.zeros(k)
    for o in range(k):
        p = order[o]
        ss[o] = s[p]
        inv = 1.0 / s[p] if s[p] > 0.0 else 0.0
        for i in range(length):  # the normalised column: V's (wide) or U's (tall)
            if wide:
                Vt[o, i] = X[p, i] * inv
            else:
                U[i, o] = X[p, i] * inv
        for i in range(k):  # Qt's row: U's column (wide) or V's (tall)
            if wide:
                U[i, o] = Qt[p, i]
            else:
                Vt[o, i] = Qt[p, i]
    return U, ss, Vt


@njit
def warm_svd(J, m, free, A):
    """`svd_from` started from the rotations A[:k, :k] holds (the last SVD's, kept there: a loop's J
    changes a little per step), written back there; a cold start when A holds no rotation (a new attempt's
    zeros, or a Gram matrix)."""
    k = min(m, free.size)
    Qt = A[:k, :k]
    if not is_rotation(Qt, k):
        Qt[:, :] = np.eye(k)
    return svd_from(J, m, free, Qt)


@njit
def filtered(U, f, Vt, e, m, dq):
    """dq = V diag(f) Uᵀ e (rad) for the thin SVD of J."""
    k = f.size
    dq[:] = 0.0
    for o in range(k):
        if f[o] == 0.0:
            continue
        c = 0.0
        for r in range(m):
            c += U[r, o] * e[r]
        c *= f[o]
        for j in range(dq.size):
            dq[j] += c * Vt[o, j]


@njit
def svd_filter_step(J, m, free, e, filt_kind, p0, p1, dq, A):
    """dq = V diag(f(σ)) Uᵀ e on J_f: the SVD form that every pseudo-inverse and DLS falls back to; the
    SVD warm-started from A (`warm_svd`).

    filt_kind: 0 σ⁻¹ for σ > p0·σ_max (svd, p0 = rcond); 1 σ⁻¹ for σ ≥ p0·σ_max and σ > RANK_EPS·σ_max
    (truncated, p0 = threshold); 2 σ/(σ² + p0²) for σ > RANK_EPS·σ_max (dls, p0 = λ); 3 σ/(σ² + λ²)
    for σ > RANK_EPS·σ_max with Chiaverini's λ from σ_min (adaptive_dls, p0 = λ_max, p1 = ε).
    """
    U, s, Vt = warm_svd(J, m, free, A)
    smax = s[0] if s.size else 0.0
    lam = p0
    if filt_kind == 3:
        smin = s[s.size - 1] if m <= free.size else 0.0
        lam = 0.0 if smin >= p1 else p0 * math.sqrt(1.0 - (smin / p1) ** 2)
    f = np.zeros(s.size)
    for i in range(s.size):
        si = s[i]
        if filt_kind == 0 and si > p0 * smax:
            f[i] = 1.0 / si
        elif filt_kind == 1 and si >= p0 * smax and si > RANK_EPS * smax:
            f[i] = 1.0 / si
        elif filt_kind == 2 and si > RANK_EPS * smax:
            f[i] = si / (si * si + lam * lam)
        elif filt_kind == 3 and si > RANK_EPS * smax:
            f[i] = si / (si * si + lam * lam)
    filtered(U, f, Vt, e, m, dq)
