"""The compiled loop: every armik method, every task (position, pose, either with a secondary
objective), restarts and statuses, in one numba call per chunk of targets (GIL released).

It is the reference loop (`armik.ik.reference`) step for step, calling the same rules
(`armik.ik.rules`) and the methods' compiled steps (`armik.ik.methods.dispatch`). MuJoCo's functions
(`mj_kinematics`, `mj_comPos`, `mj_jacSite`, `mju_*` quaternion helpers) are linked by symbol name
from the libmujoco that the `mujoco` package loaded, and called on the model and data addresses
(`MjModel._address`, `MjData._address`). The kernel reads its parameters from two arrays by named
slot (`armik.ik.options.F`, `I`): numba's dispatcher costs about 0.4 µs per argument, so there are
four. The history grows as the solve runs (no budget-sized allocation up front).

Developing it: numba's on-disk cache checks only the source file of each function, not of the
functions it calls, so after changing a helper in another file delete `armik/ik/__pycache__` and
`armik/ik/methods/__pycache__` (an installed package never changes, so users are not affected).
Arrays passed between the helpers are views without reference counts (`_f64`): their owner must stay
alive while they are used, which numba does not see (it frees an array after its last use).
"""

from __future__ import annotations

import ctypes
import glob
import hashlib
import math
import os
import pickle
import sys
import weakref
from typing import Any

import llvmlite.binding
import mujoco
import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from armik.arm import Arm
from armik.constraints import (
    BODY_ZONE_M,
    certainly_nearer,
    clear_enough,
    clear_limit,
    clip_posture,
    distance_bound,
    distance_gradient,
    keep_clear,
    next_near,
    pair_normal,
    range_bounds,
    reduced_gradient,
)
from armik.ik import rules
from armik.ik.methods import METHOD_INFO, dispatch
from armik.ik.methods.linalg import svd
from armik.ik.options import F, I, Options
from armik.ik.redundancy import FD_STEP, limits_direction, null_step_compiled
from armik.ik.rules import inline, leaf, njit


def _libmujoco_path() -> str:
    """The libmujoco shared library next to the mujoco package (loaded by it already)."""
    folder = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(glob.glob(os.path.join(folder, pattern)))
        if found:
            return found[0]
    raise ImportError(f"libmujoco not found next to the mujoco package in {folder}")


LIBMUJOCO = _libmujoco_path()
ctypes.CDLL(LIBMUJOCO)
llvmlite.binding.load_library_permanently(LIBMUJOCO)  # its symbols, for the compiled code to link to
_ptr = types.intp  # pointers as integers: the same registers on x86-64 and arm64
_kin: Any = types.ExternalFunction("mj_kinematics", types.void(_ptr, _ptr))
_com: Any = types.ExternalFunction("mj_comPos", types.void(_ptr, _ptr))
_jac: Any = types.ExternalFunction("mj_jacSite", types.void(_ptr, _ptr, _ptr, _ptr, types.int32))
_mat2quat: Any = types.ExternalFunction("mju_mat2Quat", types.void(_ptr, _ptr))
_negquat: Any = types.ExternalFunction("mju_negQuat", types.void(_ptr, _ptr))
_mulquat: Any = types.ExternalFunction("mju_mulQuat", types.void(_ptr, _ptr, _ptr))
_quat2vel: Any = types.ExternalFunction("mju_quat2Vel", types.void(_ptr, _ptr, types.float64))
_geomdist: Any = types.ExternalFunction("mj_geomDistance", types.float64(_ptr, _ptr, types.int32, types.int32,
                                                                         types.float64, _ptr))
_jacpoint: Any = types.ExternalFunction("mj_jac", types.void(_ptr, _ptr, _ptr, _ptr, _ptr, types.int32))


def _voidptr_typing(typingctx: Any, addr: Any) -> Any:
    """An integer address as a void pointer (for numba.carray)."""
    if not isinstance(addr, types.Integer):
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(addr), codegen


_voidptr: Any = intrinsic(_voidptr_typing)


@njit
def _f64(addr, n):
    """A float64 view of n values at an address (no reference count: the owner outlives the call)."""
    return numba.carray(_voidptr(addr), (n,), np.float64)


@njit
def _f64_2d(addr, m, n):
    """A C-ordered (m, n) float64 view at an address (as `_f64`)."""
    return numba.carray(_voidptr(addr), (m, n), np.float64)


@njit
def _i64(addr, n):
    """An int64 view of n values at an address (as `_f64`)."""
    return numba.carray(_voidptr(addr), (n,), np.int64)


@njit
def _context(W, Iv):
    """The context every kernel function takes: (W, Iv) as views without a reference count (numba counts
    references atomically). Two arrays, not the views of all the arrays they hold: numba passes an array
    as seven words, and the 24 views, passed to every helper, cost more pushes than the helper's work
    (`_views` rebuilds, in each function, the ones it reads). W and Iv outlive the call."""
    return _f64(W.ctypes.data, W.size), _i64(Iv.ctypes.data, Iv.size)


@inline
def _views(c):
    """The arrays a kernel function reads, from the context c = (W, Iv) (see `Workspace`): (W, Iv, qpos,
    site_xpos, site_xmat, qadr, dofs, jacp, jacr, lo, hi, range_lo, range_hi, posture, table, scratch,
    the couplings' int and float tables (`armik.couplings.Couplings.int_table`, `float_table`), the
    coupled ranges, the body pairs (`armik.constraints`), geom_xpos, geom_xmat, geom_aabb, geom shapes).
    Compiled into each caller, where the views it does not use cost nothing."""
    W, Iv = c
    n, nv, a, nc = Iv[I.N], Iv[I.NV], F.ARRAYS, Iv[I.COUPLINGS]
    nsite = Iv[I.SITE] + 1
    w, iv = W.ctypes.data, Iv.ctypes.data
    qpos = _f64(Iv[I.QPOS], Iv[I.NQ])
    xpos, xmat = _f64(Iv[I.XPOS], 3 * nsite), _f64(Iv[I.XMAT], 9 * nsite)
    nr = Iv[I.RANGES]
    end = W.size - 6 * nv - 16 - 7 * nc - nr  # the couplings' floats, the coupled ranges, jacp, jacr, scratch
    b, t = I.ARRAYS * 8, (end - a - 5 * n)
    return (W, Iv, qpos, xpos, xmat, _i64(iv + b, n), _i64(iv + b + 8 * n, n),
            _f64(w + 8 * (W.size - 6 * nv - 16), 3 * nv), _f64(w + 8 * (W.size - 3 * nv - 16), 3 * nv),
            _f64(w + 8 * a, n), _f64(w + 8 * (a + n), n), _f64(w + 8 * (a + 2 * n), n),
            _f64(w + 8 * (a + 3 * n), n), _f64(w + 8 * (a + 4 * n), n), _f64(w + 8 * (a + 5 * n), t),
            _f64(w + 8 * (W.size - 16), 16), _i64(iv + b + 16 * n, 4 * nc), _f64(w + 8 * end, 7 * nc),
            _f64(w + 8 * (end + 7 * nc), nr), _i64(iv + b + 16 * n + 32 * nc, 3 * Iv[I.ALL_PAIRS]),
            _f64(Iv[I.GEOM_XPOS], 3 * Iv[I.NGEOM]), _f64(Iv[I.GEOM_XMAT], 9 * Iv[I.NGEOM]),
            _f64(Iv[I.GEOM_AABB], 6 * Iv[I.NGEOM]), _f64(Iv[I.GEOM_SHAPE], 5 * Iv[I.NGEOM]))


@inline
def _rotation_error(c):
    """The site's orientation error as a world-frame rotation vector (rad): q_target · q_site⁻¹, in the
    context's scratch s[12:15] (the quaternions on the way in s[0:12])."""
    v = _views(c)
    W, Iv, xmat, s = v[0], v[1], v[4], v[15]
    site = Iv[I.SITE]
    p = s.ctypes.data
    _mat2quat(p, xmat[9 * site:].ctypes.data)  # s[0:4] current
    _negquat(p + 32, p)  # s[4:8] its inverse
    _mulquat(p + 64, W[F.QUAT:].ctypes.data, p + 32)  # s[8:12] the difference
    _quat2vel(p + 96, p + 64, 1.0)  # s[12:15] the rotation vector


@inline
def _evaluate(c, tgt, q, x, e):
    """Forward kinematics at q: x = the site (m), e = the task error (weighted rotation rows after the
    position rows); returns (merit = ‖e‖, position error m, rotation error rad)."""
    v = _views(c)
    W, Iv, qpos, xpos, qadr = v[0], v[1], v[2], v[3], v[5]
    for i in range(q.size):
        qpos[qadr[i]] = q[i]
    if Iv[I.COUPLINGS] > 0:
        _couple(c)
    _kin(Iv[I.MP], Iv[I.DP])
    td, site = Iv[I.TASK_DIMS], Iv[I.SITE]
    for k in range(3):
        x[k] = xpos[3 * site + k]
    s = 0.0
    for k in range(td):
        e[k] = tgt[k] - x[k]
        s += e[k] * e[k]
    pos = math.sqrt(s)
    if Iv[I.HAS_QUAT] == 0:
        return pos, pos, 0.0
    _rotation_error(c)
    rot, w, r2 = v[15][12:15], W[F.OWEIGHT], 0.0
    for k in range(3):
        e[td + k] = w * rot[k]
        r2 += rot[k] * rot[k]
    return math.sqrt(s + w * w * r2), pos, math.sqrt(r2)


@leaf
def _couple(c):
    """Set the dependent joints in qpos from their drivers, in the table's order (`Couplings.apply`)."""
    v = _views(c)
    qpos, ti, tf = v[2], v[16], v[17]
    for k in range(ti.size // 4):
        x = qpos[ti[4 * k + 1]] - tf[7 * k + 1] if ti[4 * k + 1] >= 0 else 0.0
        f = tf[7 * k:]
        qpos[ti[4 * k]] = f[0] + f[2] + x * (f[3] + x * (f[4] + x * (f[5] + x * f[6])))


@leaf
def _chain_rule(c, rows, pose):
    """Fold the dependents' Jacobian columns into their drivers', last coupling first
    (`Couplings.chain_rule`), in jacp (the first `rows` rows) and, for a pose, jacr."""
    v = _views(c)
    qpos, jacp, jacr, ti, tf, nv = v[2], v[7], v[8], v[16], v[17], v[1][I.NV]
    for k in range(ti.size // 4 - 1, -1, -1):
        drv = ti[4 * k + 3]
        if drv < 0:
            continue
        dep = ti[4 * k + 2]
        x = qpos[ti[4 * k + 1]] - tf[7 * k + 1]
        f = tf[7 * k:]
        slope = f[3] + x * (2 * f[4] + x * (3 * f[5] + x * 4 * f[6]))
        for r in range(rows):
            jacp[r * nv + drv] += slope * jacp[r * nv + dep]
        if pose:
            for r in range(3):
                jacr[r * nv + drv] += slope * jacr[r * nv + dep]


@leaf
def _jacobian(c, J):
    """J = the task Jacobian at the posture last evaluated (position rows, then weighted rotation rows)."""
    v = _views(c)
    W, Iv, dofs, jacp, jacr = v[0], v[1], v[6], v[7], v[8]
    _com(Iv[I.MP], Iv[I.DP])
    pose = Iv[I.HAS_QUAT] != 0
    _jac(Iv[I.MP], Iv[I.DP], jacp.ctypes.data, jacr.ctypes.data if pose else 0, Iv[I.SITE])
    if Iv[I.COUPLINGS] > 0:
        _chain_rule(c, Iv[I.TASK_DIMS], pose)
    td, nv, w = Iv[I.TASK_DIMS], Iv[I.NV], W[F.OWEIGHT]
    for j in range(dofs.size):
        for r in range(td):
            J[r, j] = jacp[r * nv + dofs[j]]
        if pose:
            for r in range(3):
                J[td + r, j] = w * jacr[r * nv + dofs[j]]


@inline
def _record(rows, k, q, x, pos, rot, attempt, J, td):
    """Write history row k (see `armik.ik.result.ROW_LAYOUT`), growing the block when full."""
    if k >= rows.shape[0]:
        grown = np.empty((2 * rows.shape[0], rows.shape[1]))
        grown[:k] = rows[:k]
        rows = grown
    n = q.size
    for j in range(n):  # (element by element: a view of rows would count a reference, atomically)
        rows[k, j] = q[j]
    for j in range(3):
        rows[k, n + j] = x[j]
    rows[k, n + 3], rows[k, n + 4], rows[k, n + 5] = pos, rot, attempt
    for r in range(td):
        for j in range(n):
            rows[k, n + 6 + r * n + j] = J[r, j]
    return rows


@njit
def _log_manipulability_at(c, q, J):
    """log w of the position Jacobian at q (leaves the kinematics there)."""
    x, e = np.empty(3), np.empty(J.shape[0])
    _evaluate(c, np.zeros(3), q, x, e)
    _jacobian(c, J)
    td = c[1][I.TASK_DIMS]
    s = svd(J, td, np.ones(q.size, dtype=np.bool_))[1]
    w = 1.0
    for k in range(s.size):
        w *= s[k]
    return math.log(max(w if td <= q.size else 0.0, 1e-300))


@njit
def _objective(c, q, d):
    """d = the direction (rad) that improves the secondary objective at q (`armik.ik.redundancy`)."""
    v = _views(c)
    Iv, lo, hi = v[1], v[9], v[10]
    code = Iv[I.SECONDARY]
    if code == 1:
        posture = v[13]
        for i in range(q.size):
            d[i] = posture[i] - q[i]
    elif code == 2:
        d[:] = limits_direction(q, v[11], v[12])
    else:
        Jt = np.empty((Iv[I.TASK_DIMS] + 3 * Iv[I.HAS_QUAT], q.size))
        qq = q.copy()
        for i in range(q.size):
            qq[i] = min(max(q[i] + FD_STEP, lo[i]), hi[i])
            plus = _log_manipulability_at(c, qq, Jt)
            qq[i] = min(max(q[i] - FD_STEP, lo[i]), hi[i])
            d[i] = (plus - _log_manipulability_at(c, qq, Jt)) / (2 * FD_STEP)
            qq[i] = q[i]
        x, e = np.empty(3), np.empty(Jt.shape[0])
        _evaluate(c, np.zeros(3), q, x, e)  # back at q (kinematics only, as the reference)


@leaf
def _clearance(c, near, limit):
    """The least arm-body distance (m) at the posture last evaluated, looked for up to margin +
    BODY_ZONE_M, stopping at a pair nearer than `limit` m as `armik.constraints.clearance` does (-inf: every
    pair). near (1 + 9·pairs,) out: [count, then (pair, distance m, nearest points (6,)) of each pair nearer
    than margin + BODY_ZONE_M], which `_body_rows` reuses at the same posture (left unset, -1, after a stop);
    its last `pairs` values hold the pairs the broad phase passes."""
    v = _views(c)
    W, Iv, pairs, gx, gm, box, shape = v[0], v[1], v[19], v[20], v[21], v[22], v[23]
    reach = W[F.MARGIN] + BODY_ZONE_M
    npairs, found = Iv[I.PAIRS], 0
    passed = near[1 + 8 * npairs:]
    p = next_near(pairs, 3, 0, npairs, gx, gm, box, shape, reach)
    while p < npairs:
        passed[found] = p
        found += 1
        p = next_near(pairs, 3, p + 1, npairs, gx, gm, box, shape, reach)
    near[0] = -1.0
    if limit > -math.inf:
        p = certainly_nearer(pairs, 3, passed, found, gx, gm, shape, limit)
        if p >= 0:
            return distance_bound(pairs[3 * p], pairs[3 * p + 1], gx, gm, shape)
    best, count = reach, 0
    for i in range(found):
        p = int(passed[i])
        k = 1 + 8 * count
        dist = _geomdist(Iv[I.MP], Iv[I.DP], pairs[3 * p], pairs[3 * p + 1], reach, near.ctypes.data + 8 * (k + 2))
        best = min(best, dist)
        if dist < limit:
            return best
        if dist < reach:
            near[k], near[k + 1] = p, dist
            count += 1
    near[0] = count
    return best


@leaf
def _body_rows(c, G, d, near, normal):
    """G[k] (m/rad) and d[k] (m): distance gradient and distance of each pair within margin +
    BODY_ZONE_M at the posture last evaluated (the reference's `Loop.body_rows`), from the distances the
    line search found there (near, `_clearance`; computed here if it holds none: near[0] < 0). Returns
    (their count, the least distance m, capped at margin + BODY_ZONE_M: the clearance the line search
    starts from); near is left empty (-1) for the next posture. normal (3,): scratch."""
    v = _views(c)
    W, Iv, dofs, jacp, pairs = v[0], v[1], v[6], v[7], v[19]
    reach, nv, count = W[F.MARGIN] + BODY_ZONE_M, Iv[I.NV], 0
    stale = near[0] < 0  # q's distances not known: q was not the last trial (a rejected step), nor its com
    least = _clearance(c, near, -math.inf) if stale else reach
    if near[0] > 0 and stale:  # else `_jacobian` has just computed the com at q, the accepted trial
        _com(Iv[I.MP], Iv[I.DP])
    for i in range(int(near[0])):
        k = 1 + 8 * i
        p, dist = int(near[k]), near[k + 1]
        least = min(least, dist)
        if not pair_normal(near[k + 2:k + 8], dist, normal):
            continue
        _jacpoint(Iv[I.MP], Iv[I.DP], jacp.ctypes.data, 0, near.ctypes.data + 8 * (k + 2), pairs[3 * p + 2])
        if Iv[I.COUPLINGS] > 0:
            _chain_rule(c, 3, False)
        distance_gradient(normal, jacp, nv, dofs, G[count])
        d[count] = dist
        count += 1
    near[0] = -1.0
    return count, least


@inline
def _direction(c, q, e, merit, J, boost, trust, polished, free, scratch, near, body):
    """The step before the line search: the method's step on the clamped error with pinned joints
    dropped, plus the null-space step of the secondary objective, capped at `trust` rad.
    Returns (dq, its largest |component| rad, settled: the null-space step has become negligible, the
    least arm-body distance m at q (inf without a body))."""
    v = _views(c)
    W, Iv, lo, hi = v[0], v[1], v[9], v[10]
    e_step, A, y, dq, low, high, d, dn, normal, A2, A3 = scratch
    m, n = J.shape
    rules.clamp_error(e, m, merit, W[F.CLAMP], e_step)
    (G, dists), rows, clear = body, 0, math.inf  # the body rows' gradients and distances
    if Iv[I.PAIRS] > 0:
        rows, clear = _body_rows(c, G, dists, near, normal)
    p0 = W[F.P0] if boost == 1.0 else max(W[F.P0], W[F.BOOST_FLOOR]) * boost
    code = Iv[I.METHOD]
    free[:] = True
    dispatch.step(code, J, m, free, e_step, p0, W[F.P1], W[F.KAPPA], A, y, dq)
    if Iv[I.RANGES] > 0:  # the bounds at q, coupled ranges included
        range_bounds(q, v[9], v[10], v[18], low, high)
        lo, hi = low, high
    pinned = False
    for j in range(n):
        pinned = pinned or q[j] <= lo[j] or q[j] >= hi[j]
    for it in range(n if pinned else 0):  # clamping: drop the joint pushed hardest, one at a time
        if it > 0:  # A2 here, A3 in the null step: each use of a scratch of its own, so `sdls`'s SVD in A and
            # in A2 starts from the rotations of the last iteration's (a warm start)
            dispatch.step(code, J, m, free, e_step, p0, W[F.P1], W[F.KAPPA], A2, y, dq)
        worst = rules.pushed_hardest(free, q, lo, hi, dq)
        if worst < 0:
            break
        free[worst] = False
    for j in range(n):
        if not free[j]:
            dq[j] = 0.0
    settled = False
    if Iv[I.SECONDARY] > 0:
        _objective(c, q, d)
        null_step_compiled(J, m, free, d, A3, y, dn)
        peak_null = 0.0
        for j in range(n):
            dn[j] *= W[F.SWEIGHT]
            peak_null = max(peak_null, abs(dn[j]))
            dq[j] += dn[j]
        settled = polished > 0 and peak_null < rules.SETTLED
    if rows > 0:
        keep_clear(dq, G, dists, rows, W[F.MARGIN], J)
    peak = 0.0
    for j in range(n):
        peak = max(peak, abs(dq[j]))
    if peak > trust:
        for j in range(n):
            dq[j] *= trust / peak
        peak = trust
    return dq, peak, settled, clear


@inline
def _done(pos, rot, W, Iv):
    return pos <= W[F.TOL] and (Iv[I.HAS_QUAT] == 0 or rot <= W[F.OTOL])


@leaf
def _line_search(c, tgt, q, dq, peak, merit, e, J, polished, trial, clear, near):
    """Halve dq until the step is accepted (`rules.accepts`; while polishing: the task stays converged; with
    a body: `clear_enough` from the clearance `clear` m at q). Returns (accepted, merit, position and
    rotation errors, peak) of the step; trial = (q, x, e) there. A `leaf`, not inlined: the loop's own
    code counts the references of each array it names (as views without a count, each count is a call
    that does nothing), and this part of it (half the iteration's calls) then counts none."""
    v = _views(c)
    W, Iv, lo, hi = v[0], v[1], v[9], v[10]
    q_try, x_try, e_try = trial
    m, n = J.shape
    slope = 0.0
    for r in range(m):
        s = 0.0
        for j in range(n):
            s += J[r, j] * dq[j]
        slope += e[r] * s
    armijo = rules.ARMIJO * max(slope, 0.0)
    for _ in range(rules.HALVINGS + 1):
        for j in range(n):
            q_try[j] = min(max(q[j] + dq[j], lo[j]), hi[j])
        if Iv[I.RANGES] > 0:
            clip_posture(q_try, lo, hi, v[18], q_try)
        merit_try, pos_try, rot_try = _evaluate(c, tgt, q_try, x_try, e_try)
        if polished > 0:
            ok = _done(pos_try, rot_try, W, Iv)
        else:
            ok = rules.accepts(merit, merit_try, armijo, Iv[I.LINE_SEARCH] != 0)
        if ok and Iv[I.PAIRS] > 0:
            ok = clear_enough(_clearance(c, near, clear_limit(clear, W[F.MARGIN])), clear, W[F.MARGIN])
        if ok:
            return True, merit_try, pos_try, rot_try, peak
        for j in range(n):
            dq[j] *= 0.5
        peak *= 0.5
        armijo *= 0.5
    near[0] = -1.0  # no trial kept: its distances are not q's
    return False, merit, 0.0, 0.0, peak


@njit
def _attempt(c, tgt, q0, rows, st):
    """One attempt from q0 until it converges, runs out of budget, reaches the closest point or stalls.

    st (float64): [0] iterations, [1] attempt, [2] next history row, [3] best merit, [4] best row,
    [5] floor (m, the least error any posture can have), [6] beyond reach (1/0), [7] unused,
    [8] the solve's deadline (s on `rules.monotonic`'s clock; inf without a time limit).
    Returns (outcome code of `rules`, the history block, possibly grown).

    One buffer owns the attempt's arrays; the views of it carry no reference count, so passing them
    to the helpers costs no atomic increments (numba counts references atomically). numba frees an
    array after its last use, so the buffers are touched once more after the loop: that keeps them
    alive while their views are in use."""
    n, td = q0.size, c[1][I.TASK_DIMS]
    m = td + 3 * c[1][I.HAS_QUAT]
    size = rules.ring_size(c[1][I.STALL_WINDOW])
    npairs = c[1][I.PAIRS]
    buf = np.zeros(8 * n + 9 + 5 * m + 3 * m * m + m * n + 2 * size + 1 + 9 * npairs + npairs * (n + 1))
    ints, flags = np.zeros(size, dtype=np.int64), np.ones(n, dtype=np.bool_)
    a = buf.ctypes.data
    b = a + 8 * (2 * n + 3 + m + m * n)
    s = b + 8 * (n + 3 + m)
    r = s + 8 * (2 * m + 3 * m * m + 5 * n + 3)
    g = r + 8 * (2 * size + 1 + 9 * npairs)
    views = (_f64(a, n), _f64(a + 8 * n, n), _f64(a + 16 * n, 3), _f64(a + 8 * (2 * n + 3), m),
             _f64_2d(a + 8 * (2 * n + 3 + m), m, n),
             (_f64(b, n), _f64(b + 8 * n, 3), _f64(b + 8 * (n + 3), m)),
             (_f64(s, m), _f64_2d(s + 8 * m, m, m), _f64(s + 8 * (m + m * m), m), _f64(s + 8 * (2 * m + m * m), n),
              _f64(s + 8 * (2 * m + m * m + n), n), _f64(s + 8 * (2 * m + m * m + 2 * n), n),
              _f64(s + 8 * (2 * m + m * m + 3 * n), n), _f64(s + 8 * (2 * m + m * m + 4 * n), n),
              _f64(s + 8 * (2 * m + m * m + 5 * n), 3), _f64_2d(s + 8 * (2 * m + m * m + 5 * n + 3), m, m),
              _f64_2d(s + 8 * (2 * m + 2 * m * m + 5 * n + 3), m, m)),
             _f64(r, size), _f64(r + 8 * size, size), numba.carray(_voidptr(ints.ctypes.data), (size,), np.int64),
             numba.carray(_voidptr(flags.ctypes.data), (n,), np.bool_), _f64(r + 16 * size, 1 + 9 * npairs),
             (_f64_2d(g, npairs, n), _f64(g + 8 * npairs * n, npairs)))
    code, rows = _iterate(c, tgt, q0, rows, st, views)
    buf[0], ints[0], flags[0] = 0.0, 0, True  # the buffers live until here
    return code, rows


@njit
def _iterate(c, tgt, q0, rows, st, views):
    """The loop of `_attempt` on its arrays (views: q, prev, x, e, J, trial, scratch, and the stall
    test's rings merits, steps, revs; the free-joint mask; the arm-body distances at q, `_clearance`; the
    body rows' gradients and distances, `_body_rows`)."""
    v = _views(c)
    W, Iv = v[0], v[1]
    n, td = q0.size, Iv[I.TASK_DIMS]
    q, prev, x, e, J, trial, scratch, merits, steps, revs, free, near, body = views
    near[0] = -1.0
    w = Iv[I.STALL_WINDOW]
    size = merits.size
    q[:] = q0
    if Iv[I.RANGES] > 0:
        clip_posture(q0, v[9], v[10], v[18], q)
    floor, beyond = st[5], st[6] != 0.0
    max_iter, cap = Iv[I.MAX_ITER], W[F.CAP]
    merit, pos, rot = _evaluate(c, tgt, q, x, e)
    _jacobian(c, J)
    rows = _keep(rows, st, q, x, pos, rot, merit, J, td)
    merits[0], k = merit, 1
    trust, boost, have_prev, prev_norm = cap, 1.0, False, 0.0
    polished, settled = 0, False
    while True:
        done = _done(pos, rot, W, Iv)
        if beyond and rules.at_floor(pos - floor, W[F.CLOSEST_TOL], W[F.TOL]) and not done:
            return rules.CLOSEST, rows
        if done:
            if Iv[I.SECONDARY] == 0 or polished >= Iv[I.SECONDARY_ITERS] or settled or st[0] >= max_iter:
                return rules.CONVERGED, rows
            polished += 1
        if st[0] >= max_iter:
            return rules.MAX_ITER, rows
        if rules.out_of_time(st[8]):
            return rules.TIME_LIMIT, rows
        dq, peak, settled, clear = _direction(c, q, e, merit, J, boost, trust, polished, free, scratch, near,
                                              body)
        accepted, merit_try, pos_try, rot_try = peak > 0.0, 0.0, 0.0, 0.0
        if accepted:
            accepted, merit_try, pos_try, rot_try, peak = _line_search(c, tgt, q, dq, peak, merit, e, J, polished,
                                                                       trial, clear, near)
            if not accepted:
                _evaluate(c, tgt, q, x, e)  # back at q
        stalled = not accepted
        if accepted:
            norm, dot = 0.0, 0.0
            for j in range(n):
                norm += dq[j] * dq[j]
                dot += dq[j] * prev[j]
            norm = math.sqrt(norm)
            reversed_ = rules.is_reversal(dot, norm, prev_norm, have_prev)
            boost, trust = rules.guard(reversed_, Iv[I.BOOSTABLE] != 0, boost, trust, peak, cap)
            prev[:] = dq
            have_prev, prev_norm = True, norm
            q[:] = trial[0]
            x[:] = trial[1]
            e[:] = trial[2]
            merit, pos, rot = merit_try, pos_try, rot_try
            st[0] += 1
            _jacobian(c, J)
            rows = _keep(rows, st, q, x, pos, rot, merit, J, td)
            merits[k % size], steps[k % size], revs[k % size] = merit, peak, 1 if reversed_ else 0
            k += 1
            stalled = rules.stalled(merits, steps, revs, k, w, W[F.RTOL], W[F.QTOL], floor, W[F.TOL],
                                    max_iter - st[0])
        if stalled and polished > 0:
            return rules.CONVERGED, rows
        if stalled and not _done(pos, rot, W, Iv):
            return rules.STALLED, rows


@inline
def _keep(rows, st, q, x, pos, rot, merit, J, td):
    """Record the current posture as the next history row; track the best one."""
    k = int(st[2])
    rows = _record(rows, k, q, x, pos, rot, st[1], J, td)
    if rules.improves(merit, st[3]):
        st[3], st[4] = merit, k
    st[2] = k + 1
    return rows


@inline
def _bounds_at(c, q):
    """The joints' bounds (rad) at q: the clip bounds narrowed by the coupled ranges."""
    v = _views(c)
    lo, hi = np.empty(q.size), np.empty(q.size)
    range_bounds(q, v[9], v[10], v[18], lo, hi)
    return lo, hi


@inline
def _gradient_at(c, Jp, e, q):
    """(lo, hi, g) at q for the stationarity test (the reference's `Loop.gradient_at`)."""
    v = _views(c)
    low, high = _bounds_at(c, q)
    g = np.empty(q.size)
    reduced_gradient(Jp, e, q, low, high, v[18], g)
    return low, high, g


@inline
def _task_at(c, tgt, q, Jp, e):
    """(J, e) of the whole task at q for `rules.final_status`: the position rows' (Jp, e, copied) or, for a
    pose, with the weighted rotation rows (evaluated again: the history keeps the position rows only)."""
    Iv, td, n = c[1], c[1][I.TASK_DIMS], q.size
    J, et = Jp.copy(), e.copy()
    if Iv[I.HAS_QUAT] != 0:
        J, et = np.empty((td + 3, n)), np.empty(td + 3)
        _evaluate(c, tgt, q.copy(), np.empty(3), et)
        _jacobian(c, J)
    return J, et


@inline
def _solve_one(c, tgt, q0, rows, st):
    """Every attempt of one solve (restarts from the table), then its status. Returns (status code,
    error m, rotation error rad, rows); st as in `_attempt` (st[2] moves past this solve's rows)."""
    v = _views(c)
    W, Iv = v[0], v[1]
    n, td, lo, hi, table = q0.size, Iv[I.TASK_DIMS], v[9], v[10], v[14]
    d = 0.0
    for k in range(td):
        d += (tgt[k] - W[F.BASE + k]) ** 2
    d = math.sqrt(d)
    st[0], st[1], st[3], st[5] = 0.0, 0.0, math.inf, max(0.0, d - W[F.MAX_REACH])
    st[6] = 1.0 if d > W[F.MAX_REACH] else 0.0
    st[8] = rules.monotonic() + W[F.TIME_LIMIT] if W[F.TIME_LIMIT] < math.inf else math.inf  # the deadline
    tol, status, q = W[F.TOL], -1, q0
    while True:
        code, rows = _attempt(c, tgt, q, rows, st)
        if code != rules.STALLED:
            status = rules.S_CONVERGED if code == rules.CONVERGED else (
                rules.S_MAX_ITER if code == rules.MAX_ITER else (
                    rules.S_TIME_LIMIT if code == rules.TIME_LIMIT else rules.S_UNREACHABLE))
            break
        r = int(st[2]) - 1
        Jp, e = rows[r, n + 6:].reshape(td, n), tgt[:td] - rows[r, n:n + td]
        low, high, g = _gradient_at(c, Jp, e, rows[r, :n])
        at_stationary = st[6] != 0.0 and rules.stationary(Jp, e, rows[r, :n], low, high, g)
        singular = st[6] != 0.0 and not at_stationary and rules.is_singular(
            svd(Jp, td, np.ones(n, dtype=np.bool_))[1], td, n, W[F.SINGULAR_TOL])
        extended = rules.extension_toward(rows[r, n:n + 3], tgt, W[F.BASE:F.BASE + 3], W[F.MAX_REACH], td)
        decision = rules.after_stall(st[6] != 0.0, rows[r, n + 3] - st[5], tol, at_stationary, singular, extended,
                                     int(st[1]), Iv[I.RESTARTS], int(st[0]), Iv[I.MAX_ITER])
        if decision == rules.UNREACHABLE:
            status = rules.S_UNREACHABLE
            break
        if decision == rules.GIVE_UP:
            break
        st[1] += 1
        q = np.empty(n)
        clip_posture(table[(int(st[1]) - 1) * n:int(st[1]) * n], lo, hi, v[18], q)
    stalled = status < 0  # every attempt stalled: the status is decided at the best posture
    best = rules.returns_best(st[3], int(st[4]), int(st[2]) - 1)
    if status < 0 or (status != rules.S_CONVERGED and best):
        if best:  # return the best posture: the history's last row repeats it
            k = int(st[2])
            rows = _record(rows, k, rows[int(st[4]), :n], rows[int(st[4]), n:n + 3], rows[int(st[4]), n + 3],
                           rows[int(st[4]), n + 4], rows[int(st[4]), n + 5], np.zeros((0, n)), 0)
            rows[k, n + 6:] = rows[int(st[4]), n + 6:]
            st[2] = k + 1
        r = int(st[2]) - 1
        if status < 0:
            Jp, e = rows[r, n + 6:].reshape(td, n), tgt[:td] - rows[r, n:n + td]
            s = svd(Jp, td, np.ones(n, dtype=np.bool_))[1]
            J, e = _task_at(c, tgt, rows[r, :n], Jp, e)
            low, high, g = _gradient_at(c, J, e, rows[r, :n])
            faces = rules.facing(rows[r, n:n + 3], tgt, W[F.BASE:F.BASE + 3], W[F.MAX_REACH], td)
            status = rules.final_status(J, s, e, rows[r, :n], low, high, g, st[6] != 0.0, rows[r, n + 3] - st[5],
                                        tol, W[F.SINGULAR_TOL], faces)
    r = int(st[2]) - 1
    status = rules.out_of_budget(status, st[6] != 0.0, rows[r, n + 3] - st[5], tol)
    if rules.probe_applies(status, stalled, st[6] != 0.0, rows[r, n:n + 3], W[F.BASE:F.BASE + 3], W[F.MAX_REACH], td):
        status = rules.probed_status(status, _probe_gain(c, tgt, rows[r, :n].copy()), tol)
    x, e = np.empty(3), np.empty(td + 3 * Iv[I.HAS_QUAT])
    _evaluate(c, tgt, rows[r, :n].copy(), x, e)  # leave the data at the returned posture
    return status, rows[r, n + 3], rows[r, n + 4], rows


@njit
def _probe_gain(c, tgt, q):
    """How much less error (m) than at q a closest-point probe finds (the reference's `probe_gain`, step
    for step): each free joint alone both ways at `rules.PROBE_STEPS`, then a projected gradient descent
    (`rules.probe_step`, `rules.probe_accepts`); inf where q is too far from stationary to be a closest
    point (`rules.probe_from`)."""
    Iv = c[1]
    n, m = q.size, Iv[I.TASK_DIMS] + 3 * Iv[I.HAS_QUAT]
    x, e, J = np.empty(3), np.empty(m), np.empty((m, n))
    merit = _evaluate(c, tgt, q, x, e)[0]
    _jacobian(c, J)
    low, high, g = _gradient_at(c, J, e, q)
    near = np.empty(1 + 9 * Iv[I.PAIRS])
    clear = _clearance(c, near, -math.inf) if Iv[I.PAIRS] > 0 else math.inf
    D = np.empty((1 + 2 * n, n))
    k = rules.probe_from(J, e, q, low, high, g, D)
    if k == 0:
        return math.inf
    best, p, p_try, e_try = merit, q.copy(), np.empty(n), np.empty(m)
    for d in range(1, k):
        for step in rules.PROBE_STEPS:
            merit_try = _probe_try(c, tgt, q, step, D[d], p_try, x, e_try, near, clear)
            best = min(best, merit_try)
    merit_p = merit
    for _ in range(rules.PROBE_DESCENT):
        alpha, taken = rules.probe_step(J, e, D[0]), False
        for _ in range(rules.PROBE_HALVINGS + 1):
            merit_try = _probe_try(c, tgt, p, alpha, D[0], p_try, x, e_try, near, clear)
            slope = 0.0
            for j in range(n):
                slope += g[j] * (p_try[j] - p[j])
            if rules.probe_accepts(merit_p, merit_try, slope):
                taken = True
                break
            alpha *= 0.5
        if not taken:
            break
        p[:] = p_try
        e[:] = e_try
        merit_p = merit_try
        _jacobian(c, J)
        low, high, g = _gradient_at(c, J, e, p)
        rules.probe_directions(g, p, low, high, D)
    return merit - min(best, merit_p)


@njit
def _probe_try(c, tgt, q, step, d, q_try, x, e, near, clear):
    """The error (m) at q + step·d clipped into the ranges (q_try, x, e there), inf where it does not keep
    clear of the body as the line search's (`clear_enough` from the clearance `clear` m at q)."""
    v = _views(c)
    W, Iv, lo, hi = v[0], v[1], v[9], v[10]
    for j in range(q.size):
        q_try[j] = min(max(q[j] + step * d[j], lo[j]), hi[j])
    if Iv[I.RANGES] > 0:
        clip_posture(q_try, lo, hi, v[18], q_try)
    merit = _evaluate(c, tgt, q_try, x, e)[0]
    if Iv[I.PAIRS] > 0 and not clear_enough(_clearance(c, near, clear_limit(clear, W[F.MARGIN])), clear, W[F.MARGIN]):
        return math.inf
    return merit


@njit
def solve_chunk(W, Iv, T, Q0):
    """Solve the targets T (N, 3) m from the starts Q0 (N or 1, n) rad with the parameters W, Iv; T (N, 7):
    a pose's target orientation (w, x, y, z) per target after its position (else the one in W).

    Returns (meta (N, 6): status code, iterations, restarts, first history row, rows, error m, ...;
    the history block (rows, width) of all N solves, one after another)."""
    c = _context(W, Iv)
    N, n, td = T.shape[0], Iv[I.N], Iv[I.TASK_DIMS]
    rows = np.empty((max(64, 16 * N), n + 6 + td * n))  # grown by doubling if a batch needs more
    meta = np.empty((N, 7))
    if Iv[I.VELOCITY] != 0:  # velocity IK: T holds endpoint velocities, rows[i, :n] the joint velocities
        for i in range(N):
            _velocity(c, Q0[i if Q0.shape[0] > 1 else 0].copy(), T[i], rows[i, :n])
        return meta, rows[:N].copy()
    st = np.zeros(9)
    for i in range(N):
        if T.shape[1] == 7:  # one orientation per target (w, x, y, z) beside its position: `armik.batch`
            W[F.QUAT:F.QUAT + 4] = T[i, 3:7]
        start = st[2]
        status, err, rot, rows = _solve_one(c, T[i], Q0[i if Q0.shape[0] > 1 else 0], rows, st)
        meta[i, 0], meta[i, 1], meta[i, 2] = status, st[0], st[1]
        meta[i, 3], meta[i, 4], meta[i, 5], meta[i, 6] = start, st[2] - start, err, rot
    return meta, rows  # rows past meta's last (first row + rows) are unused


# --- the host side: parameter blocks per arm and thread -------------------------------------------

class Workspace:
    """The compiled loop's parameter blocks for one arm and one MjData (one per thread): the int block
    with the model's and data's addresses, and the float block rebuilt when the options or the arm's
    ranges change. Not for two threads at once."""

    def __init__(self, arm: Arm, data: mujoco.MjData):
        self.data = data  # kept alive: the int block holds its addresses
        n, table, pairs = arm.n, arm.couplings.int_table(), arm.constraints.pairs
        geoms = np.column_stack([pairs, arm.model.geom_bodyid[pairs[:, 0]]]).reshape(-1)
        self.ints = np.zeros(I.ARRAYS + 2 * n + table.size + geoms.size, dtype=np.int64)
        iv = self.ints
        iv[I.MP], iv[I.DP] = arm.model._address, data._address
        iv[I.QPOS], iv[I.XPOS], iv[I.XMAT] = data.qpos.ctypes.data, data.site_xpos.ctypes.data, \
            data.site_xmat.ctypes.data
        iv[I.N], iv[I.NV], iv[I.TASK_DIMS], iv[I.SITE], iv[I.NQ] = n, arm.model.nv, arm.task_dims, arm.site_id, \
            arm.model.nq
        iv[I.ARRAYS:I.ARRAYS + n], iv[I.ARRAYS + n:I.ARRAYS + 2 * n] = arm.qpos_adr, arm.dof_adr
        iv[I.COUPLINGS], iv[I.ARRAYS + 2 * n:I.ARRAYS + 2 * n + table.size] = len(arm.couplings), table
        iv[I.ALL_PAIRS], iv[I.ARRAYS + 2 * n + table.size:] = len(pairs), geoms
        iv[I.GEOM_XPOS], iv[I.GEOM_XMAT] = data.geom_xpos.ctypes.data, data.geom_xmat.ctypes.data
        iv[I.GEOM_AABB], iv[I.NGEOM] = arm.model.geom_aabb.ctypes.data, arm.model.ngeom
        iv[I.GEOM_SHAPE] = arm.constraints.shapes.ctypes.data
        self.floats = np.zeros(0)
        self._key: tuple = ()
        self._opts: Options | None = None

    def blocks(self, arm: Arm, opts: Options) -> tuple[np.ndarray, np.ndarray]:
        """(float block, int block) for a solve with opts on arm as it is now."""
        key = (arm.lower.tobytes(), arm.upper.tobytes(),
               arm.q_home.tobytes() if opts.secondary_code == 1 and opts.posture is None else b"")
        if opts is not self._opts or key != self._key:
            self.floats = kernel_floats(arm, opts)
            kernel_ints(arm, opts, self.ints)
            self._opts, self._key = opts, key  # holding opts: its id cannot be reused meanwhile
        return self.floats, self.ints


MAX_RESTART_POSTURES = 100_000
"""Restart postures drawn at most (a restart costs a unit of the step budget, so min(restarts, max_iter)
are ever used; beyond this many the table would cost more memory than the solve)."""


_TABLES: weakref.WeakKeyDictionary[Arm, dict[tuple, np.ndarray]] = weakref.WeakKeyDictionary()
_TABLES_KEPT = 8  # tables kept per arm (seeds × restart counts × ranges in use)


def restart_table(arm: Arm, seed: int, restarts: int) -> np.ndarray:
    """The postures (restarts, n) rad that the seeded restarts start from, in order: the draws of
    `arm.random_q(np.random.default_rng(seed))`, one per restart (the same in both loops). Kept per
    arm, its ranges and its other joints' values: drawing admissible postures costs more than a solve
    (a simulation alternates solves and velocity IK, whose parameter blocks differ)."""
    if not restarts:
        return np.zeros((0, arm.n))
    key = (seed, restarts, arm.lower.tobytes(), arm.upper.tobytes(), np.delete(arm.data.qpos, arm.qpos_adr).tobytes())
    kept = _TABLES.setdefault(arm, {})
    table = kept.get(key)
    if table is None:
        if len(kept) >= _TABLES_KEPT:
            kept.clear()
        table = kept[key] = arm.random_q(np.random.default_rng(seed), size=restarts)
        table.setflags(write=False)
    return table


def restarts_of(opts: Options) -> int:
    """The restarts a solve can use: each costs a unit of max_iter, and at most MAX_RESTART_POSTURES."""
    return min(opts.restarts, opts.max_iter, MAX_RESTART_POSTURES)


def bounds(arm: Arm, opts: Options) -> tuple[np.ndarray, np.ndarray]:
    """The clip bounds (rad) of a solve: the joint ranges, or ±inf without limits."""
    if opts.limits:
        return arm.lower, arm.upper
    return np.full(arm.n, -np.inf), np.full(arm.n, np.inf)


def posture_of(arm: Arm, opts: Options) -> np.ndarray:
    """The secondary objective's reference posture (rad): `posture`, or q_home."""
    if opts.secondary == "posture" and opts.posture is not None:
        return arm.check_q(opts.posture, "posture")
    return arm.q_home


def kernel_floats(arm: Arm, opts: Options) -> np.ndarray:
    """The float parameter block of a solve (slots `F`, then the arrays)."""
    info = METHOD_INFO[opts.method]
    assert info.kernel_params is not None
    p0, p1, kappa = info.kernel_params(opts.params)
    n = arm.n
    lo, hi = bounds(arm, opts)
    table = restart_table(arm, opts.seed, restarts_of(opts))
    coupled = arm.couplings.float_table()
    ranges = ranges_of(arm, opts)
    W = np.zeros(F.ARRAYS + 5 * n + table.size + coupled.size + ranges.size + 6 * arm.model.nv + 16)  # then jacp,
    # jacr, scratch
    W[[F.P0, F.P1, F.KAPPA, F.TOL, F.CAP, F.CLAMP, F.BOOST_FLOOR, F.RTOL, F.QTOL, F.OTOL, F.OWEIGHT, F.SWEIGHT,
       F.SINGULAR_TOL, F.MAX_REACH, F.CLOSEST_TOL, F.TIME_LIMIT]] = (
        p0, p1, kappa, opts.tol, opts.cap, clamp_of(arm, opts), 1e-3 * arm.length_scale, opts.stall_rtol,
        opts.stall_qtol, opts.orientation_tol, opts.orientation_weight, opts.secondary_weight, opts.singular_tol,
        arm.reach(opts.limits), rules.closest_tolerance(opts.tol, arm.reach(opts.limits)),
        math.inf if opts.time_limit is None else opts.time_limit)
    W[F.QUAT:F.QUAT + 4] = (1.0, 0.0, 0.0, 0.0)  # `run` writes a pose target's own
    W[F.BASE:F.BASE + 3] = arm.base
    W[F.MARGIN] = arm.constraints.margin
    a = F.ARRAYS
    W[a:a + n], W[a + n:a + 2 * n], W[a + 2 * n:a + 3 * n], W[a + 3 * n:a + 4 * n] = lo, hi, arm.lower, arm.upper
    W[a + 4 * n:a + 5 * n] = posture_of(arm, opts)
    W[a + 5 * n:a + 5 * n + table.size] = table.reshape(-1)
    W[a + 5 * n + table.size:a + 5 * n + table.size + coupled.size] = coupled
    start = a + 5 * n + table.size + coupled.size
    W[start:start + ranges.size] = ranges
    return W


def ranges_of(arm: Arm, opts: Options) -> np.ndarray:
    """The coupled-range table a solve enforces (`armik.constraints`): the arm's, or none without limits."""
    return arm.constraints.table if opts.limits else np.zeros(0)


def clamp_of(arm: Arm, opts: Options) -> float:
    """Buss's target clamp (m): the option, or max_reach / 4."""
    return opts.clamp if opts.clamp is not None else arm.max_reach / 4


def kernel_ints(arm: Arm, opts: Options, iv: np.ndarray) -> None:
    """Write a solve's int parameters (slots `I`) into the int block iv."""
    info = METHOD_INFO[opts.method]
    iv[I.RANGES] = ranges_of(arm, opts).size
    iv[I.PAIRS] = iv[I.ALL_PAIRS] if opts.limits else 0
    iv[[I.METHOD, I.MAX_ITER, I.LINE_SEARCH, I.STALL_WINDOW, I.BOOSTABLE, I.RESTARTS, I.HAS_QUAT, I.SECONDARY,
        I.SECONDARY_ITERS]] = (info.code, opts.max_iter, opts.line_search, opts.stall_window,
                               info.damping_option is not None, restarts_of(opts), opts.pose,
                               opts.secondary_code, opts.secondary_iters)


_WORKSPACES: weakref.WeakKeyDictionary[Arm, dict[int, Workspace]] = weakref.WeakKeyDictionary()


def workspace(arm: Arm, data: mujoco.MjData | None = None) -> Workspace:
    """The Workspace of arm with data (default arm.data; that one is kept on the arm: the common case)."""
    if data is None:
        ws = arm.__dict__.get("_workspace")
        if ws is None or ws.data is not arm.data:
            ws = arm.__dict__["_workspace"] = Workspace(arm, arm.data)
        return ws
    per_arm = _WORKSPACES.get(arm)
    if per_arm is None:
        per_arm = _WORKSPACES[arm] = {}
    ws = per_arm.get(id(data))
    if ws is None or ws.data is not data:
        ws = per_arm[id(data)] = Workspace(arm, data)
    return ws


def run(arm: Arm, opts: Options, T: np.ndarray, Q0: np.ndarray, data: mujoco.MjData | None = None,
        quat: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Solve targets T (N, 3) m from Q0 (N or 1, n) rad with the compiled loop (T (N, 7): each target's
    orientation w, x, y, z after its position, in place of quat). T and Q0 must be C-contiguous float64
    arrays (other layouts would compile another specialisation of the kernel).

    Args:
        arm: the arm; opts: checked options of a compiled method; data: the MjData to work in
            (default arm.data; one per thread); quat: the target orientation (w, x, y, z) of a pose task.
    Returns:
        (meta (N, 7): status code, iterations, restarts, first row, rows, error m, rotation error rad;
        the history block of all N solves).
    """
    W, Iv = workspace(arm, data).blocks(arm, opts)
    if quat is not None:
        W[F.QUAT:F.QUAT + 4] = quat
    _say_when_compiling()
    try:
        return solve_chunk(W, Iv, T, Q0)
    except SystemError as exc:
        if _interrupted(exc):
            raise KeyboardInterrupt from exc
        raise


def _interrupted(exc: BaseException) -> bool:
    """A Ctrl-C that lands while numba boxes a result reaches Python as "SystemError: ... returned a
    result with an exception set", with the KeyboardInterrupt among its causes."""
    seen, depth = exc.__cause__ or exc.__context__, 0
    while seen is not None and depth < 20:
        if isinstance(seen, KeyboardInterrupt):
            return True
        seen, depth = seen.__cause__ or seen.__context__, depth + 1
    return False


_SAID: list[bool] = []


def _say_when_compiling() -> None:
    """Tell the user, once, on stderr, when the first solve is about to compile the loop."""
    if _SAID:
        return
    _SAID.append(True)
    if not solve_chunk.signatures and not _kernel_cached():
        print("armik: compiling the solver for this machine (once, 1-3 minutes; numba caches it)", file=sys.stderr,
              flush=True)


def _kernel_cached() -> bool:
    """Whether numba's disk cache holds the kernel for this source: an index of `solve_chunk` whose stamp
    is this file's (numba's own test: a SHA-256 of the source in numba 0.68, its mtime and size before);
    when an index cannot be read, one newer than the file counts."""
    here = os.path.dirname(os.path.abspath(__file__))
    source = os.path.join(here, "compiled.py")
    st = os.stat(source)
    with open(source, "rb") as f:
        digest = hashlib.sha256(f.read()).digest()
    cache_dir = getattr(getattr(solve_chunk, "_cache", None), "_cache_path", os.path.join(here, "__pycache__"))
    for index in glob.glob(os.path.join(cache_dir, "compiled.solve_chunk-*.nbi")):
        try:
            with open(index, "rb") as f:
                pickle.load(f)  # numba's version
                stamp = pickle.loads(f.read())[0]
        except Exception:  # another layout: fall back to the file times
            stamp = None
            if os.path.getmtime(index) >= st.st_mtime:
                return True
        if stamp == digest or stamp == (st.st_mtime, st.st_size):
            return True
    return False


@njit
def _velocity(c, q, v, dq):
    """dq (n,) rad/s = the method's inverse of the position Jacobian at q applied to the endpoint
    velocity v (task_dims,) m/s; no clamping, no step cap (a velocity is not a step)."""
    W, Iv = c[0], c[1]
    n, td = q.size, Iv[I.TASK_DIMS]
    x, e = np.empty(3), np.empty(td + 3)
    _evaluate(c, x, q, x, e)
    J = np.empty((td + 3 * Iv[I.HAS_QUAT], n))
    _jacobian(c, J)
    # A zeroed, not empty: a method that warm-starts from A (sdls's SVD rotations) starts cold, so that the
    # same q and v give the same q̇ to the last bit, whatever memory the allocator hands back
    dispatch.step(Iv[I.METHOD], J, td, np.ones(n, dtype=np.bool_), v, W[F.P0], W[F.P1], W[F.KAPPA],
                  np.zeros((td + 3, td + 3)), np.empty(td + 3), dq)


def velocity(arm: Arm, opts: Options, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Joint velocities (n,) rad/s for the endpoint velocity v (task_dims,) m/s at q (rad), from the same
    compiled call as the solves (`solve_chunk` with the velocity flag); leaves arm.data at q."""
    W, Iv = workspace(arm).blocks(arm, opts)
    Iv[I.VELOCITY] = 1
    try:
        rows = solve_chunk(W, Iv, np.concatenate([v, np.zeros(3 - v.size)]).reshape(1, 3), q.reshape(1, -1))[1]
        return rows[0, :arm.n].copy()
    finally:
        Iv[I.VELOCITY] = 0


@njit
def floor_loop(mp, dp, jac, site, calls):
    """`calls` times mj_kinematics + mj_comPos + mj_jacSite from compiled code (the benchmark's floor)."""
    for _ in range(calls):
        _kin(mp, dp)
        _com(mp, dp)
        _jac(mp, dp, jac.ctypes.data, 0, site)


def compiled_floor_us(arm: Arm, calls: int = 20000, repeats: int = 7) -> float:
    """mj_kinematics + mj_comPos + mj_jacSite per call (µs) from compiled code, median of repeats."""
    import statistics
    import time

    jac = np.empty((3, arm.model.nv))
    args = (arm.model._address, arm.data._address, jac, arm.site_id)
    floor_loop(*args, 10)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        floor_loop(*args, calls)
        times.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(times)
