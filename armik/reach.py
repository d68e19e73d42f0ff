"""How far an arm reaches: the point reach is measured from and the farthest the endpoint gets from it.

The IK's out-of-reach statuses rest on one inequality: for any fixed point c and R = max over postures
of ‖x(q) − c‖, no posture brings the endpoint closer to a target t than ‖t − c‖ − R (the triangle
inequality). An endpoint within tolerance of that floor is at the closest point (`armik.ik.rules`).
The floor is exact for a far target only when c and R are the arm's own:
- c, the centre: a point on the first joint's axis (every joint leaves it in place), the one nearest
  the second joint's axis (the shoulder, where the two axes cross). A sum of link lengths from the
  first joint's anchor instead overstates the reach of a robot whose first link rises along its axis
  (KUKA iiwa) or whose shoulder is offset (UR5e, Franka), and every far target then ended "singular".
- R, by search: the farthest of `SAMPLES` seeded postures, the `CLIMBS` farthest of them and the
  farthest of each of `CLIMBS` groups then climbed to a local maximum of ‖x − c‖ by Levenberg–Marquardt
  ascent on ½‖x − c‖² (gradient Jᵀr, Hessian by finite differences of it), within the joint ranges or
  without them. Two searches from independent samples must agree (to 1e-9 relative); where they do not
  (MyoArm's coupled shoulder has many local maxima: without its ranges, with three climbs), R is the sum
  of the distances between consecutive joint anchors from c, an upper bound (those distances do not
  change): a floor from too small an R would call reachable targets out of reach, one from too large an
  R only leaves far targets ending singular.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

SAMPLES = 96
"""Seeded random postures the search starts from (plus q = 0 and the home posture)."""
CLIMBS = 6
"""How many of the farthest samples are climbed to a local maximum, and besides them the farthest of each
of as many groups of the samples (starts far apart). With the 3 farthest alone, the two searches agreed
on local maxima 45, 19 and 20 mm short of the reach of three chains whose last joint is held folded
(163-180°), the least-error floor was that much too high, and stalls that far from the closest point
ended unreachable; 6 of the farthest, or the groups alone, missed one of the three each. A load takes
5-12 ms more (the human arm 28 ms)."""
_STEPS = 60  # LM iterations per climb (a climb takes 5-15)
_FD = 1e-6  # rad (or m): the finite-difference step of the Hessian


def centre(anchors: np.ndarray, axes: np.ndarray, hinge: np.ndarray) -> np.ndarray:
    """The point reach is measured from: on the first joint's axis, nearest the second joint's axis.

    Args:
        anchors, axes: (k, 3) world anchors (m) and unit axes of the moving joints, root to tip, at q = 0.
        hinge: (k,) bool, which of them are hinges.

    Returns:
        (3,) m: the first anchor moved along the first axis to the common perpendicular with the second
        (the first anchor itself when the first joint slides, is alone, or the axes are parallel).
    """
    p0 = anchors[0].copy()
    if len(anchors) < 2 or not (hinge[0] and hinge[1]):
        return p0
    a, b, w = axes[0], axes[1], anchors[1] - anchors[0]
    ab = float(a @ b)
    denom = 1.0 - ab * ab  # unit axes: |a × b|²
    if denom < 1e-12:
        return p0
    s = (float(a @ w) - ab * float(b @ w)) / denom  # along a, to the point nearest the line (anchors[1], b)
    return p0 + s * a


def farthest(evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], lower: np.ndarray, upper: np.ndarray,
             starts: list[np.ndarray], bound: float) -> tuple[float, np.ndarray]:
    """The farthest ‖x(q) − c‖ over postures within [lower, upper] as two searches agree on it, and a
    posture there; else `bound`.

    Args:
        evaluate: q -> (x − c in the task's dimensions (d,) m, its Jacobian (d, n) m/rad), c the centre.
        lower, upper: (n,) bounds (rad, m for slides); ±inf allowed (hinges are then sampled over ±π).
        starts: postures to try besides the random ones (clipped into the bounds).
        bound: an upper bound on the answer (m).

    Returns:
        (R m, at most `bound`; a posture at R, the first of the starts there if one is: q = 0 for an arm
        stretched there). Where the searches disagree: (bound, the better search's posture).
    """
    (r0, q0), (r1, q1) = (_search(evaluate, lower, upper, starts, seed) for seed in (0, 1))
    if abs(r0 - r1) > 1e-9 * max(r0, r1):
        return bound, (q0 if r0 >= r1 else q1)
    return min(max(r0, r1), bound), (q0 if r0 >= r1 * (1 - 1e-12) else q1)


def _search(evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], lower: np.ndarray, upper: np.ndarray,
            starts: list[np.ndarray], seed: int) -> tuple[float, np.ndarray]:
    """One search: `SAMPLES` postures drawn with `seed` besides the starts, the `CLIMBS` farthest and the
    farthest of each of `CLIMBS` groups climbed; (the farthest distance m, the first posture within 1e-12
    of it: starts first, then the climbs)."""
    n = lower.size
    lo_s, hi_s = np.where(np.isfinite(lower), lower, -np.pi), np.where(np.isfinite(upper), upper, np.pi)
    Q = [np.clip(q, lower, upper) for q in starts]
    Q += list(np.random.default_rng(seed).uniform(lo_s, hi_s, (SAMPLES, n)))
    dist = [float(np.linalg.norm(evaluate(q)[0])) for q in Q]
    found = [(dist[i], Q[i]) for i in range(len(starts))]
    tops = [int(i) for i in np.argsort(dist)[::-1][:CLIMBS]]  # the farthest, and the farthest of each group
    for g in np.array_split(np.arange(len(starts), len(Q)), CLIMBS):
        top = int(g[np.argmax([dist[i] for i in g])])
        tops += [] if top in tops else [top]
    with np.errstate(over="ignore", invalid="ignore"):  # an unlimited slide climbs without end (to inf):
        found += [_climb(evaluate, Q[i], lower, upper) for i in tops]  # the searches disagree, the bound holds
    best = max(d for d, _ in found)
    return best, next(q for d, q in found if d >= best * (1 - 1e-12)).copy()


def _climb(evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], q: np.ndarray, lower: np.ndarray,
           upper: np.ndarray) -> tuple[float, np.ndarray]:
    """(‖x − c‖ m, q) at a local maximum near q: Levenberg–Marquardt ascent on f = ½‖r‖², r = x − c, over
    the joints not pressed against a bound."""
    r, J = evaluate(q)
    f, mu = 0.5 * float(r @ r), 1e-6
    for _ in range(_STEPS):
        g = J.T @ r
        free = ~(((q <= lower) & (g < 0)) | ((q >= upper) & (g > 0)))
        if not np.any(free) or np.linalg.norm(g[free]) <= 1e-14 * max(f, 1e-30):
            break
        H = _hessian(evaluate, q, g)[np.ix_(free, free)]
        while mu < 1e12:
            dq = np.zeros_like(q)
            dq[free] = np.linalg.solve(mu * np.eye(int(free.sum())) - H, g[free])
            q_try = np.clip(q + dq, lower, upper)
            r_try, J_try = evaluate(q_try)
            f_try = 0.5 * float(r_try @ r_try)
            if f_try > f:
                q, r, J, f, mu = q_try, r_try, J_try, f_try, max(mu / 10, 1e-9)
                break
            mu *= 10
        else:
            break
    return float(np.sqrt(2 * f)), q


def _hessian(evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], q: np.ndarray,
             g: np.ndarray) -> np.ndarray:
    """∇²f (n, n) at q by forward differences of the gradient Jᵀr, symmetrised."""
    n = q.size
    H = np.empty((n, n))
    for i in range(n):
        qi = q.copy()
        qi[i] += _FD
        r, J = evaluate(qi)
        H[:, i] = (J.T @ r - g) / _FD
    return 0.5 * (H + H.T)


def evaluator(arm: Any, c: np.ndarray) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """q -> (x − c, J) in the arm's task dimensions, on the arm's data (its posture is left changed).

    Args:
        arm: an `armik.Arm` (its kinematics and Jacobian, couplings included).
        c: (3,) m.

    Returns:
        The function `farthest` climbs.
    """
    d = arm.task_dims

    def evaluate(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        arm.set_q(q)
        x = arm.endpoint()[:d] - c[:d]
        return x, arm.jacobian_full()[0][:d]

    return evaluate
