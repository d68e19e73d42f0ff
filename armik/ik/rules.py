"""The rules of the IK loop, each written once: both loops (`armik.ik.reference`, the numpy statement
of the algorithm, and `armik.ik.compiled`) call these functions, compiled with numba (Python calls
them too). Changing a rule here changes it for every method and both loops.

The decisions, in the order a step meets them:
1. Target clamping (Buss 2004): the error handed to the inverse is at most `clamp` m long.
2. Clamping of pinned joints (Baerlocher & Boulic 2004): a joint at a limit that the step pushes
   further out is dropped from J, one at a time, the one pushed hardest first (`pushed_hardest`).
3. Step acceptance (Armijo): a step must achieve a fraction ARMIJO of the decrease of ½‖e‖² that its
   linearisation eᵀJΔθ promises; else it is halved, up to HALVINGS times (`accepts`).
4. Reversal guard: a step that turns back on the previous one (cosine below REVERSAL_COS) starts a
   2-cycle; methods with a damping get it raised BOOST-fold (Levenberg–Marquardt style), the others
   a halved step bound; both relax while the steps agree (`guard`).
5. Stall test (`stalled`), on the error's excess over the least possible error (`floor`).
6. After a stall (`after_stall`): as close as it gets beyond reach (unreachable), a restart, or an end
   decided from the best posture (`final_status`).
7. Out of steps beyond reach within tol of the least possible error: unreachable (`out_of_budget`);
   an error more than tol below that least error proves the reach short, and it ends nothing (`at_floor`).
8. A singular stall, or one no rule could judge, beyond reach: a closest-point probe (`probe_applies`).
"""

from __future__ import annotations

import ctypes.util
import math
import sys
from typing import Any

import llvmlite.binding
import numba
import numpy as np
from numba import types

from armik import jitcache  # noqa: F401  (first: numba's caches checked against armik's sources)
from armik.ik.result import Status

njit = numba.njit(cache=True, nogil=True, error_model="numpy")
"""The compiled functions: cached on disk, GIL released, and float division as numpy's (x/0 is ±inf or
nan, as in the reference loop, not an exception)."""
inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
"""For the kernel's small helpers: numba then compiles them into their callers (a call that passes
the kernel's arrays costs more than the helper's own work)."""
_NO_RUNTIME: dict[str, Any] = {"_nrt": False}  # numba's option (its type stubs leave it out)
leaf = numba.njit(cache=True, nogil=True, error_model="numpy", **_NO_RUNTIME)
"""For compiled functions that allocate no array, return none and call only such functions: compiled
without numba's runtime, they count no references. A function that passes arrays on to another one
otherwise increments and decrements the count of each of its own on every call: a small helper taking
four arrays measured twice as slow (tens of such calls per iteration: the body's broad phase, the
coupled ranges, the stall test)."""

ARMIJO = 0.1
"""Fraction of the linearly predicted decrease of ½‖e‖² a step must achieve."""
HALVINGS = 10
"""Halvings of a step the line search tries before it calls the step stalled."""
REVERSAL_COS = -0.5
"""A step whose cosine with the previous one is below this (> 120°) turns back."""
BOOST = 4.0
"""Factor on the damping after a reversal (methods with a damping option)."""
RANK_EPS = 1e-13
"""Relative size below which a singular value counts as exactly zero (numpy.linalg.pinv's default rcond
is 1e-15; a few ulps more absorbs the rounding of a zero singular value)."""
KAPPA_MAX = 1e4
"""Largest condition number of JJᵀ for which a compiled step uses the closed-form solve (else the SVD)."""
STATIONARY_RTOL = 1e-3
"""A posture is a local closest point when ‖projected Jᵀe‖ ≤ STATIONARY_RTOL·‖J‖‖e‖ (`stationary`)."""
SINGULAR_TOL = 0.02
"""A posture counts as (near-)singular when σ_min/σ_max of its position Jacobian is below this (a
condition number above 50): where the pseudo-inverses' steps blow up and truncation cuts."""
SETTLED = 1e-5
"""A null-space step (rad, largest joint) below which the secondary objective counts as settled."""

# How an attempt ends (the compiled loop's codes).
CONVERGED, MAX_ITER, STALLED, CLOSEST, TIME_LIMIT = 0, 1, 2, 3, 4
# What follows a stall.
UNREACHABLE, RESTART, GIVE_UP = 0, 1, 2
# Status codes, from their one home (armik.ik.result.Status).
S_CONVERGED, S_UNREACHABLE, S_SINGULAR, S_MAX_ITER = (Status.CONVERGED.code, Status.UNREACHABLE.code,
                                                      Status.SINGULAR.code, Status.MAX_ITER.code)
S_TIME_LIMIT = Status.TIME_LIMIT.code

# The wall clock of `time_limit`: libc's clock_gettime on the clock Python's time.monotonic() reads
# (CLOCK_MONOTONIC), so that the host's deadline and the compiled loop's agree.
llvmlite.binding.load_library_permanently(ctypes.util.find_library("c"))
_clock_gettime: Any = types.ExternalFunction("clock_gettime", types.int32(types.int32, types.intp))
CLOCK_MONOTONIC = 6 if sys.platform == "darwin" else 1


@njit
def monotonic():
    """Seconds on the monotonic clock (time.monotonic()'s), from compiled code (GIL released)."""
    ts = np.zeros(2, dtype=np.int64)  # struct timespec: seconds, nanoseconds
    _clock_gettime(CLOCK_MONOTONIC, ts.ctypes.data)
    return ts[0] + 1e-9 * ts[1]


@njit
def out_of_time(deadline):
    """Whether a solve with this deadline (s on `monotonic`'s clock; inf: no time limit) has run out of time."""
    return deadline < math.inf and monotonic() > deadline


@leaf
def ring_size(stall_window):
    """Entries of the stall test's ring buffers: the last 4·w + 1 rows (`stalled` looks no further back)."""
    return 4 * stall_window + 1


@leaf
def clamp_error(e, m, merit, clamp, out):
    """Buss's target clamping: out[:m] = e scaled to length `clamp` (m) when ‖e‖ = merit exceeds it."""
    s = clamp / merit if merit > clamp else 1.0
    for r in range(m):
        out[r] = e[r] * s


PUSH_RTOL = 1e-9
"""A joint at a limit counts as pushed out of its range only by a component of the step above this fraction
of the step's largest: a joint the task cannot move (a wrist roll about the axis through the tracked point)
gets a rounding-sized component of either sign, and dropping it for that pinned it at its limit for good,
out of the secondary objective's reach, in whichever loop the rounding happened to point outward."""


@leaf
def pushed_hardest(free, q, lo, hi, dq):
    """The free joint at a limit that dq pushes out of its range the most (by more than `PUSH_RTOL` of
    dq's largest component), or -1 when there is none."""
    peak = 0.0
    for j in range(q.size):
        peak = max(peak, abs(dq[j])) if free[j] else peak
    tiny = PUSH_RTOL * peak
    worst, push = -1, -1.0
    for j in range(q.size):
        if free[j] and ((q[j] <= lo[j] and dq[j] < -tiny) or (q[j] >= hi[j] and dq[j] > tiny)):
            if abs(dq[j]) > push:
                worst, push = j, abs(dq[j])
    return worst


@leaf
def accepts(merit, merit_try, armijo, line_search):
    """Armijo's sufficient decrease on f = ½‖e‖²: the step from merit to merit_try (m) achieves
    `armijo` (= ARMIJO·max(eᵀJΔθ, 0), halved with the step). Always True without the line search."""
    return not line_search or (merit_try < merit and 0.5 * (merit * merit - merit_try * merit_try) >= armijo)


BEST_RTOL = 1e-12
"""A posture becomes the best so far (the one returned when a solve does not converge) only if its merit is
lower by more than this fraction: merits equal to rounding (the same stretched posture reached again by a
later attempt, or an unlimited joint's 2π turn of it) keep the first, so that both loops return the same
posture where rounding alone would pick which. Far above rounding (1e-16) and far below the progress the
stall test asks of a step (`options.STALL_RTOL`, 1e-6): any real improvement replaces the best."""


@leaf
def improves(merit, best):
    """Whether a posture of `merit` (m) replaces the best so far, of `best` (`BEST_RTOL`)."""
    return merit < best * (1.0 - BEST_RTOL)


@leaf
def returns_best(best, best_row, last_row):
    """Whether a solve that did not converge returns its best posture (row `best_row`, merit `best` m) rather
    than its last (row `last_row`): whenever they differ, since a later posture that is not better by
    `improves` does not replace the first (a merit of nan or inf leaves no best)."""
    return best < math.inf and best_row != last_row


@leaf
def is_reversal(dot, norm, prev_norm, have_prev):
    """Whether a step (norm, and dot with the previous step) turns back on the previous one."""
    return have_prev and dot < REVERSAL_COS * norm * prev_norm


@leaf
def guard(reversed_, boostable, boost, trust, peak, cap):
    """The reversal guard's new (damping boost, step bound rad) after an accepted step of largest joint
    motion `peak` rad: a reversal raises the damping (or halves the bound); agreement relaxes both."""
    if reversed_:
        if boostable:
            return boost * BOOST, trust
        return boost, 0.5 * peak
    return max(1.0, 0.5 * boost), min(cap, 1.5 * trust)


@leaf
def stalled(merits, steps, revs, k, w, rtol, qtol, floor, tol, budget):
    """The stall test on an attempt's k rows so far (ring buffers of `ring_size(w)` entries: error m,
    largest joint step rad, 1 if the step turned back), row i at index i % size.

    Progress is measured on the error's excess over `floor`, the least error any posture can have.
    Stalled: over the last w steps the excess fell by less than rtol (relative) and the joints moved
    less than qtol rad in all; or over the last 4w steps by less than 100·rtol; or by less than 1 %
    while the steps kept turning back (two reversals or more): moving, but going nowhere; or crawling:
    at the pace of the last 4w steps, the `budget` of steps left would not bring the excess down to
    `tol` (m) even if the pace held (a first-order method slows down as it closes in, so the real need
    is larger): a restart does better than spending the budget there (inf: no budget rule).
    """
    size = merits.size
    merit = merits[(k - 1) % size]
    if k > w:
        old = merits[(k - 1 - w) % size]
        moved, i = 0.0, (k - w) % size
        for _ in range(w):  # (walking the ring: a % per entry costs an integer division)
            moved += steps[i]
            i = i + 1 if i + 1 < size else 0
        if old - merit <= rtol * (old - floor) and moved <= qtol:
            return True
    if k > 4 * w:
        old = merits[(k - 1 - 4 * w) % size]
        nrev, i = 0, (k - 4 * w) % size
        for _ in range(4 * w):
            nrev += revs[i]
            i = i + 1 if i + 1 < size else 0
        if old - merit <= 100 * rtol * (old - floor) or (nrev >= 2 and old - merit <= 1e-2 * (old - floor)):
            return True
        excess = merit - floor - tol
        if excess > 0.0 and (old - merit) * budget < excess * (4 * w):
            return True
    return False


@njit
def stationary(J, e, q, lo, hi, g):
    """Whether q is a local closest point to the target: the error's gradient g (Jᵀe on the position
    rows, carried along the coupled ranges: `armik.constraints.reduced_gradient`), less the components
    a pinned joint cannot follow out of its range (lo, hi: the bounds at q), is small against ‖J‖‖e‖."""
    return gradient_share(J, e, q, lo, hi, g) <= STATIONARY_RTOL


@njit
def gradient_share(J, e, q, lo, hi, g):
    """‖g‖ over the joints free to follow it (not pinned at a bound of lo, hi that g pushes them out of),
    over ‖J‖‖e‖ (0 where that is 0): how far from stationary q is, to first order."""
    m, n = J.shape
    gg, jj, ee = 0.0, 0.0, 0.0
    for j in range(n):
        for r in range(m):
            jj += J[r, j] * J[r, j]
        if not ((q[j] <= lo[j] and g[j] < 0) or (q[j] >= hi[j] and g[j] > 0)):
            gg += g[j] * g[j]
    for r in range(m):
        ee += e[r] * e[r]
    scale = math.sqrt(jj) * math.sqrt(ee)
    return math.sqrt(gg) / scale if scale > 0.0 else 0.0


@njit
def is_singular(s, m, n, singular_tol):
    """Whether σ_min/σ_max of an (m, n) position Jacobian with singular values s (descending, m/rad) is
    below singular_tol. With fewer joints than task rows (m > n: MyoElbow's two joints in 3-D) the
    min(m, n) = n values of s say whether the joints still move the hand independently: the hand
    cannot leave its reachable surface, which is no singularity, and a stationary posture there is a
    closest point (before, every such arm counted as singular everywhere, and a target off its
    surface ended singular after every restart)."""
    return not s[0] > 0 or s[s.size - 1] < singular_tol * s[0]


STRETCHED = 0.98
"""Share of the reach beyond which the endpoint counts as the stretched arm's (`after_stall`)."""


@njit
def extension(x, base, reach, td):
    """The endpoint's distance from the shoulder as a share of the reach (1 for a reach of 0): x, base
    (3,) m, the first td coordinates counted."""
    d = 0.0
    for k in range(td):
        d += (x[k] - base[k]) ** 2
    return math.sqrt(d) / reach if reach > 0.0 else 1.0


@njit
def extension_toward(x, t, base, reach, td):
    """`extension` when the target lies ahead of the hand ((x − base)·(t − x) > 0: the arm turned toward it
    rather than away), else 0: the stretched-arm rule of `after_stall` is for an arm pointing at its target.
    Stretched away from it (a saddle), a restart finds the way round: MyoSuite's finger, straight at its
    limits with the target behind it, gave up 250 mm short of the closest point that a restart reaches."""
    return extension(x, base, reach, td) if turned_toward(x, t, base, td) > 0.0 else 0.0


@njit
def turned_toward(x, t, base, td):
    """The cosine of the angle between the shoulder-to-hand and the hand-to-target directions (x, t, base
    (3,) m, the first td coordinates counted): 1 with the arm pointing at the target, −1 turned away from
    it, 0 when either direction is undefined. The one measure `extension_toward` and `facing` read."""
    dot, dd, ee = 0.0, 0.0, 0.0
    for k in range(td):
        dk, ek = x[k] - base[k], t[k] - x[k]
        dot, dd, ee = dot + dk * ek, dd + dk * dk, ee + ek * ek
    return dot / math.sqrt(dd * ee) if dd * ee > 0.0 else 0.0


@leaf
def at_floor(excess, limit, tol):
    """Whether an error excess (m) over the least possible error (the floor, from the arm's reach) says the
    hand is as close as it gets: at most `limit` m above it, and not more than tol below it. An error
    below the floor by more than tol proves the reach found too short (a search that missed the farthest
    posture: a chain with a folded last joint got within 0.45 mm of a floor 5 mm too high), and then the
    floor says nothing: the other rules decide."""
    return -tol <= excess <= limit


@njit
def after_stall(beyond, excess, tol, at_stationary, singular, extended, attempt, restarts, iterations, max_iter):
    """What follows a stall away from convergence: UNREACHABLE (beyond reach, within tol of the least
    possible error: as close as it gets), RESTART (while restarts and budget remain: a restart costs a
    unit of it), or GIVE_UP (the status is then decided from the best posture). Beyond reach, a stall at
    a singular posture of the stretched arm (extended: `extension_toward` ≥ STRETCHED) away from any closest
    point (a pseudo-inverse dithering there) is the method's failure: no restart mends it. A stall that
    is neither (a folded arm, the step cannot follow a coupled range's slope, or the body is in the way)
    restarts: on the human arm's 500 out-of-reach comparison targets dls then ends at the closest point on
    99.4 %, against 96.8 % when such stalls gave up; on UR5e a folded elbow (180°) gave up 0.7 m short."""
    if beyond and at_floor(excess, tol, tol):
        return UNREACHABLE
    if beyond and not at_stationary and singular and extended >= STRETCHED:
        return GIVE_UP
    if attempt < restarts and iterations + attempt < max_iter:
        return RESTART
    return GIVE_UP


FACING_COS, FACING_EXTENSION = math.cos(math.radians(60.0)), 0.9
"""`facing`: within 60° of the hand-to-target line, with the hand at 90 % of the reach or more (a folded
arm, a saddle where Jᵀe = 0 too, has its hand near the shoulder; the arm stretched away from the target,
the other saddle, is 180° off). A stationary posture off the line is one with joints pinned at their
limits: MyoSuite's finger, straight, its abduction free, stopped 43-52° off at its closest points."""


@njit
def facing(x, t, base, reach, td):
    """Whether the stretched arm faces the target: extension ≥ FACING_EXTENSION, and the shoulder-to-hand
    direction within 60° (FACING_COS) of the hand-to-target one. x, t, base (3,) m, the first td
    coordinates counted; reach m. A stationary posture there is on the workspace's outer side, turned to
    the target: a closest point even where the sphere of `max_reach` is not the workspace's bound in
    that direction (joint limits, offsets: Menagerie's Sawyer stopped 0.5 mm inside the sphere, 0.5° off
    the line, and, above its shoulder, where its limits keep the hand within 92-97 % of the reach, 4-11°
    off; all ended singular before)."""
    return extension(x, base, reach, td) >= FACING_EXTENSION and turned_toward(x, t, base, td) >= FACING_COS


@njit
def all_pinned(q, lo, hi, g):
    """Whether every joint is at a bound with the error's gradient g pushing it out (lo, hi: the bounds at
    q): a corner of the ranges where no feasible motion reduces the error to first order, a local closest
    point whatever the Jacobian's rank (a finger straight at its limits: Jᵀe = 0 cannot mean a saddle)."""
    for j in range(q.size):
        if not ((q[j] <= lo[j] and g[j] < 0) or (q[j] >= hi[j] and g[j] > 0)):
            return False
    return True


@njit
def final_status(J, s, e, q, lo, hi, g, beyond, excess, tol, singular_tol, faces):
    """The status code of a solve whose every attempt stalled, at its returned posture q.

    J, e: the task's Jacobian and error there (for a pose, with the weighted rotation rows: an orientation
    the arm cannot take there stalls where the whole gradient vanishes, not the position rows'); s: the
    position Jacobian's singular values; g: the gradient `stationary` tests; excess: the position error
    above the least possible (m); faces: `facing` at q. A stationary posture is a local closest point
    (unreachable) unless it is singular: at a singular posture Jᵀe = 0 also at saddles (the arm stretched
    away from the target, or folded), so there it counts only with every joint pinned (`all_pinned`) or
    beyond reach with the arm pointing at the target: within tol of the least possible error, or
    stretched and facing it. Else singular where
    σ_min/σ_max < singular_tol, else max_iter (no progress, no singularity to blame).
    """
    singular = is_singular(s, J.shape[0], J.shape[1], singular_tol)
    if stationary(J, e, q, lo, hi, g) and (not singular or all_pinned(q, lo, hi, g)
                                           or (beyond and (at_floor(excess, tol, tol) or faces))):
        return S_UNREACHABLE
    return S_SINGULAR if singular else S_MAX_ITER


PROBE_STEPS = (0.3, 0.1, 0.03, 0.01, 0.003, 0.001)
"""The largest joint motions (rad) a closest-point probe tries along each of its directions (`probe_directions`)."""
PROBE_DESCENT, PROBE_CAP, PROBE_HALVINGS, PROBE_ARMIJO = 300, 0.05, 40, 1e-4
"""The probe's descent: up to PROBE_DESCENT steps of projected gradient descent on ½‖e‖², each the Cauchy
step along the free gradient (`probe_step`), no joint moving more than PROBE_CAP rad, halved up to
PROBE_HALVINGS times until it gains PROBE_ARMIJO of its first-order promise. Rays alone miss a curved way
down: from a 3-joint chain's stall no ray found 0.1 mm of the 0.56 mm such a descent finds."""
PROBE_RTOL = 0.02
"""A probe runs only where the posture is this near stationary (`gradient_share`; `stationary` asks
STATIONARY_RTOL): the finger's stalls were at 0.002-0.010; from 0.05, the transpose method's crawl along a
stretched arm's closest points, neither the probe's rays nor its descent found the 6 mm that 300
steps of descent do."""


@njit
def probe_applies(status, stalled, beyond, x, base, reach, td):
    """Whether a solve's status is to be checked by a closest-point probe: singular, or max_iter decided at
    a stall (stalled: every attempt stalled, `final_status`; not a budget spent: a crawl along a stretched
    arm can still be 6 mm from a closest point where neither the probe's rays nor its descent find 0.1 mm),
    beyond reach, with the hand at FACING_EXTENSION of the reach or more (x, base (3,) m; reach m). There
    first order cannot judge whether the posture is a closest point: MyoSuite's straight finger, its
    abduction pinned, stalled 1-62 µm from its closest points, 43-88° off the line, with ‖Jᵀe‖ still above
    STATIONARY_RTOL of ‖J‖‖e‖, and ended singular; a single hinge whose plane a far target lies well out
    of (MyoElbow's elbow) stalls 0.4-10 µm short of its closest point, where the hand-to-target line is
    nearly square to the forearm, and ended max_iter (a saddle, the arm stretched away from the target,
    is left as it was: the probe's rays find the way down)."""
    return ((status == S_SINGULAR or (status == S_MAX_ITER and stalled)) and beyond
            and extension(x, base, reach, td) >= FACING_EXTENSION)


@njit
def probe_directions(g, q, lo, hi, D):
    """D[:k] = the directions a closest-point probe tries from q: the error's gradient g over the free
    joints, then each free joint alone, both ways; each with a largest entry of 1 (rad). A joint is free
    unless pinned at a bound (lo, hi: the bounds at q) that g pushes it out of. Returns k."""
    n, k, peak = q.size, 1, 0.0
    for j in range(n):
        pinned = (q[j] <= lo[j] and g[j] < 0) or (q[j] >= hi[j] and g[j] > 0)
        D[0, j] = 0.0 if pinned else g[j]
        peak = max(peak, abs(D[0, j]))
        if not pinned:
            for sign in (1.0, -1.0):
                D[k, :] = 0.0
                D[k, j] = sign
                k += 1
    if peak > 0.0:
        D[0, :] /= peak
    return k


@njit
def probed_status(status, gain, tol):
    """The status after a closest-point probe found that no posture it tried has less error than the solve's
    by more than gain (m): within tol, the posture is as close as it gets (unreachable), else as it was
    (the probe found a way closer: the singular posture is the method's failure, the lecture's pinv)."""
    return S_UNREACHABLE if gain <= tol else status


@njit
def probe_step(J, e, d):
    """The probe descent's first trial length along the direction d (n,) from a posture with task Jacobian
    J and error e: the Cauchy step (eᵀJd)/‖Jd‖² that minimises the linearised error, capped so that no joint
    moves more than PROBE_CAP rad; 0 where Jd vanishes (no descent to try)."""
    m, n = J.shape
    num, den, peak = 0.0, 0.0, 0.0
    for r in range(m):
        s = 0.0
        for j in range(n):
            s += J[r, j] * d[j]
        num, den = num + e[r] * s, den + s * s
    for j in range(n):
        peak = max(peak, abs(d[j]))
    if not (den > 0.0 and peak > 0.0):
        return 0.0
    return min(num / den, PROBE_CAP / peak)


@njit
def probe_accepts(merit, merit_try, slope):
    """Whether the probe's descent takes a trial: its error merit_try below merit (m), gaining PROBE_ARMIJO of
    the first-order promise slope = gᵀΔq (m²) in ½‖e‖²."""
    return merit_try < merit and 0.5 * (merit * merit - merit_try * merit_try) >= PROBE_ARMIJO * slope


@njit
def probe_from(J, e, q, lo, hi, g, D):
    """The directions of a closest-point probe from q into D (`probe_directions`): their count, or 0 where q
    is too far from stationary to be a closest point (`gradient_share` above PROBE_RTOL)."""
    return probe_directions(g, q, lo, hi, D) if gradient_share(J, e, q, lo, hi, g) <= PROBE_RTOL else 0


@njit
def out_of_budget(status, beyond, excess, tol):
    """The status of a solve that ran out of steps (S_MAX_ITER) at its returned posture: unreachable when,
    beyond reach, its error is within tol of the least possible (excess m): as close as it gets, to the
    accuracy a converged solve has (the last millimetres to a stretched arm's closest point can take a
    Jacobian method hundreds of steps). Any other status is returned as it is."""
    if status == S_MAX_ITER and beyond and at_floor(excess, tol, tol):
        return S_UNREACHABLE
    return status


def closest_tolerance(tol: float, max_reach: float) -> float:
    """How close (m) to the least possible error an out-of-reach solve must get to end there.

    Args:
        tol: the convergence tolerance, m; max_reach: the arm's reach bound, m.
    Returns:
        10·tol²/max_reach, m: the arm is then stretched to within that of its reach, and the endpoint
        lies within about √(2·max_reach·that) ≈ 0.5 mm of the closest point for tol = 1e-4 m.
    """
    return 10.0 * tol * tol / max(max_reach, tol)
