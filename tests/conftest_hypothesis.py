"""Hypothesis profiles and the arm/target/start generators and invariant checks of the robustness tests.

Profiles (select with the environment variable HYPOTHESIS_PROFILE, default "ci"):
  ci    derandomized (a fixed seed: the same examples on every run), no deadline, no shrinking,
        a few hundred examples in all across tests/test_properties.py; well under a minute on 2 cores.
  long  thousands of examples, random seed (a developer's soak run; failures are saved in the
        example database and replayed first on the next run).

    HYPOTHESIS_PROFILE=long python -m pytest tests/test_properties.py -q

Imported by the test files (not a pytest conftest, so tests/conftest.py stays untouched).
Every helper builds its arm from plain parameters, so a failing example prints the exact call.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import mujoco
import numpy as np
from hypothesis import HealthCheck, Phase, settings

import armik
from armik.ik.rules import SINGULAR_TOL
from armik import Status



def is_singular(J: np.ndarray, singular_tol: float) -> bool:
    """σ_min/σ_max of J below singular_tol (numpy's SVD: independent of the compiled rule); with fewer
    joints than task rows, of its min(m, n) = n singular values (the joints moving the hand independently)."""
    s = np.linalg.svd(J, compute_uv=False)
    return not s[0] > 0 or s[-1] < singular_tol * s[0]


# --- profiles ------------------------------------------------------------------------------

_COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                     HealthCheck.filter_too_much], print_blob=True)
# ci does not shrink a failure (that can take minutes per test on 2 cores, also under xfail); every
# example notes the exact code to reproduce it, and the long profile shrinks.
settings.register_profile("ci", derandomize=True, database=None,
                          phases=[Phase.explicit, Phase.reuse, Phase.generate], **_COMMON)
settings.register_profile("long", max_examples=2000, **_COMMON)
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
if PROFILE not in ("ci", "long"):
    raise RuntimeError(f"HYPOTHESIS_PROFILE must be 'ci' or 'long', got {PROFILE!r}")
settings.load_profile(PROFILE)


def examples(ci: int, long: int | None = None) -> settings:
    """A per-test example budget: `ci` in the ci profile, `long` (default 10 × ci) in the long one."""
    return settings(max_examples=ci if PROFILE == "ci" else (long or 10 * ci))


# --- arms ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PlanarSpec:
    """A planar chain: `armik.Arm.load("planar", lengths=..., ranges=...)` (ranges in degrees or None)."""

    lengths: tuple[float, ...]
    ranges: tuple[tuple[float, float], ...] | None

    def build(self) -> armik.Arm:
        kw = {} if self.ranges is None else {"ranges": [list(r) for r in self.ranges]}
        return armik.Arm.load("planar", lengths=list(self.lengths), **kw)

    def code(self) -> str:
        kw = "" if self.ranges is None else f", ranges={[list(r) for r in self.ranges]!r}"
        return f"arm = armik.Arm.load('planar', lengths={list(self.lengths)!r}{kw})"


@dataclass(frozen=True)
class Chain3DSpec:
    """A 3D hinge chain built with mujoco.MjSpec (see `build_chain3d`)."""

    offsets: tuple[tuple[float, float, float], ...]   # body i's position in body i-1 (the first: in the world)
    axes: tuple[tuple[float, float, float], ...]      # hinge axis of body i, in body i's frame
    ranges: tuple[tuple[float, float] | None, ...]    # radians, None = unlimited
    tip: tuple[float, float, float]                   # the site "tip" in the last body

    def build(self) -> armik.Arm:
        return armik.Arm(build_chain3d(self.offsets, self.axes, self.ranges, self.tip).compile(), site="tip")

    def code(self) -> str:
        return (f"arm = armik.Arm(build_chain3d({self.offsets!r}, {self.axes!r}, {self.ranges!r}, {self.tip!r})"
                ".compile(), site='tip')  # build_chain3d from tests/conftest_hypothesis.py")


def build_chain3d(offsets, axes, ranges, tip) -> mujoco.MjSpec:
    """A serial chain of hinge joints j0, j1, ... with the site "tip" on the last body, as an MjSpec."""
    spec = mujoco.MjSpec()
    spec.modelname = f"chain3d_{len(axes)}"
    spec.compiler.degree = False
    parent = spec.worldbody
    for i, (off, ax, rg) in enumerate(zip(offsets, axes, ranges)):
        body = parent.add_body(name=f"b{i}", pos=list(off))
        kw = dict(limited=mujoco.mjtLimited.mjLIMITED_FALSE) if rg is None else dict(
            limited=mujoco.mjtLimited.mjLIMITED_TRUE, range=list(rg))
        body.add_joint(name=f"j{i}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(ax), **kw)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.02, 0, 0], contype=0, conaffinity=0)
        parent = body
    parent.add_site(name="tip", pos=list(tip))
    return spec


# --- targets and starts --------------------------------------------------------------------

TARGET_KINDS = ("reachable", "boundary", "outside", "far", "behind", "base")
START_KINDS = ("home", "random", "stretched", "folded", "limits")


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    return v / n if n > 0 else np.array([1.0, 0.0, 0.0])


def make_target(arm: armik.Arm, kind: str, u: np.ndarray, direction: np.ndarray, factor: float) -> np.ndarray:
    """A target of one kind: `u` (n,) in [0, 1] picks a posture, `direction` a direction, `factor` a scale.

    reachable: FK of the posture u maps to within the ranges. boundary: FK of the stretched arm (every
    joint but the first at 0, clipped into its range; the first from u): on the edge of the workspace
    (exactly at max_reach for a planar chain whose ranges hold 0). outside: base + factor·max_reach·
    direction with factor in (1, 3]; far: the same with factor in [10, 1e4]. behind: base − factor·
    max_reach·(the stretched arm's direction): straight behind the "stretched" start, where Jᵀe = 0.
    base: the first joint's position. A planar arm's targets lie in its plane.
    """
    lo, hi = arm.sample_bounds()
    if kind == "reachable":
        t = arm.forward(lo + u * (hi - lo))
    elif kind == "boundary":
        q = np.clip(np.zeros(arm.n), lo, hi)
        q[0] = lo[0] + u[0] * (hi[0] - lo[0])
        t = arm.forward(q)
    elif kind in ("outside", "far"):
        d = unit(direction)
        if arm.task_dims == 2:
            d = unit([d[0], d[1], 0.0]) if abs(d[0]) + abs(d[1]) > 0 else np.array([1.0, 0.0, 0.0])
        t = arm.base + factor * arm.max_reach * d
    elif kind == "behind":
        t = arm.base - factor * arm.max_reach * unit(arm.forward(np.clip(np.zeros(arm.n), arm.lower, arm.upper))
                                                      - arm.base)
    elif kind == "base":
        t = arm.base.copy()
    else:
        raise ValueError(kind)
    t = np.asarray(t, dtype=float)
    if arm.task_dims == 2:
        t[2] = arm.plane_z
    return t


def make_start(arm: armik.Arm, kind: str, u: np.ndarray) -> np.ndarray | None:
    """A start posture within the ranges. home: None (q_home). random: u mapped into the ranges.
    stretched: q = 0 clipped into the ranges (exactly q = 0 when the ranges hold it). folded: the
    first joint from u, every other at π clipped into its range (exactly folded back when the
    range reaches π). limits: every joint exactly at a bound (the lower where u < 0.5)."""
    lo, hi = arm.sample_bounds()
    if kind == "home":
        return None
    if kind == "random":  # clipped: lo + 1·(hi − lo) can round to an ulp above hi
        return np.clip(lo + u * (hi - lo), arm.lower, arm.upper)
    if kind == "stretched":
        return np.clip(np.zeros(arm.n), arm.lower, arm.upper)
    if kind == "folded":
        q = np.clip(np.full(arm.n, math.pi), arm.lower, arm.upper)
        q[0] = lo[0] + u[0] * (hi[0] - lo[0])
        return q
    if kind == "limits":
        return np.where(u < 0.5, lo, hi)
    raise ValueError(kind)


# --- invariants ----------------------------------------------------------------------------

RANGE_SLACK = 1e-9   # rad: the tolerance armik's own range check allows


def free_gradient(arm: armik.Arm, q: np.ndarray, target: np.ndarray, limits: bool = True):
    """(g, free, J, e) at q: g = Jᵀe, the descent direction of ½‖e‖², and the mask of joints that
    may move along it (not pinned at a limit with g pushing outward)."""
    J = arm.jacobian(q)
    e = (target - arm.forward(q))[: arm.task_dims]
    g = J.T @ e
    if limits:
        at_lo = q <= arm.lower + RANGE_SLACK
        at_hi = q >= arm.upper - RANGE_SLACK
        free = ~((at_lo & (g < 0)) | (at_hi & (g > 0)))
    else:
        free = np.ones(arm.n, dtype=bool)
    return g, free, J, e


def reduced_hessian_min_eig(arm: armik.Arm, q: np.ndarray, target: np.ndarray, free: np.ndarray,
                            h: float = 1e-5) -> tuple[float, np.ndarray]:
    """Smallest eigenvalue of the Hessian of ½‖e(q)‖² over the free joints (central differences of
    −Jᵀe, within the ranges where possible) and its eigenvector (n,), zero on the other joints."""
    idx = np.flatnonzero(free)
    if idx.size == 0:
        return 0.0, np.zeros(arm.n)
    H = np.zeros((idx.size, idx.size))
    for k, j in enumerate(idx):
        qp, qm = q.copy(), q.copy()
        qp[j] += h
        qm[j] -= h
        gp = -free_gradient(arm, qp, target, limits=False)[0]
        gm = -free_gradient(arm, qm, target, limits=False)[0]
        H[:, k] = (gp - gm)[idx] / (2 * h)
    H = 0.5 * (H + H.T)
    w, V = np.linalg.eigh(H)
    v = np.zeros(arm.n)
    v[idx] = V[:, 0]
    return float(w[0]), v


def descend(arm: armik.Arm, q: np.ndarray, target: np.ndarray, iters: int = 300,
            max_step: float = 0.05) -> tuple[np.ndarray, float]:
    """Projected gradient descent on ½‖e‖² within the ranges from q (Armijo backtracking, the
    transpose method's step length as the first trial, no joint moving more than `max_step` rad
    per step, so that it follows a descent path from q and cannot jump to another basin, which
    the transpose step length alone would at a far target): an independent local optimiser.
    Returns (q, distance) where it ends; the distance never increases along the way."""
    q = np.asarray(q, dtype=float).copy()
    dist = float(np.linalg.norm((target - arm.forward(q))[: arm.task_dims]))
    for _ in range(iters):
        g, free, J, e = free_gradient(arm, q, target)
        g = np.where(free, g, 0.0)
        Jg = J @ g
        if not np.any(g) or not float(Jg @ Jg) > 0.0:  # (also when it underflows)
            break
        alpha = float(e @ Jg) / float(Jg @ Jg)
        alpha = min(alpha, max_step / float(np.max(np.abs(g))))
        for _ in range(40):
            q_try = np.clip(q + alpha * g, arm.lower, arm.upper)
            d_try = float(np.linalg.norm((target - arm.forward(q_try))[: arm.task_dims]))
            if 0.5 * (dist**2 - d_try**2) >= 1e-4 * float(g @ (q_try - q)) and d_try < dist:
                break
            alpha *= 0.5
        else:
            break
        q, dist = q_try, d_try
    return q, dist


def local_closest_point_violation(arm: armik.Arm, q: np.ndarray, target: np.ndarray,
                                  slack: float) -> str | None:
    """Why q is not a local closest point of the endpoint to `target` within the ranges, or None.

    Two independent checks: (1) a projected gradient descent from q (`descend`) must not bring the
    endpoint more than `slack` metres closer; (2) where Jᵀe = 0 but the distance has negative
    curvature over the free joints (a maximum or saddle: e.g. a stretched arm pointing away from
    the target), the same descent started a small step along that direction must not either.
    """
    g, free, J, e = free_gradient(arm, q, target)
    ne = float(np.linalg.norm(e))
    if ne == 0:
        return None
    nJ = np.linalg.norm(J, 2)
    ratio = np.linalg.norm(g[free]) / (nJ * ne) if nJ > 0 else 0.0
    q1, d1 = descend(arm, q, target)
    if d1 < ne - slack:
        return (f"a projected gradient descent within the ranges from the returned q brings the distance "
                f"from {ne:.9g} to {d1:.9g} m ({1e3 * (ne - d1):.3g} mm closer; ‖Jᵀe‖/(‖J‖‖e‖) = {ratio:.2g}) "
                f"at q = {np.round(q1, 6).tolist()}")
    lam, v = reduced_hessian_min_eig(arm, q, target, free)
    if lam < -1e-6 * max(nJ**2, 1e-12):
        for s in (1, -1):
            q2, d2 = descend(arm, np.clip(q + s * 1e-3 * v, arm.lower, arm.upper), target)
            if d2 < ne - slack:
                return (f"not a minimum: the distance has negative curvature ({lam:.3g}) at the returned q "
                        f"(‖Jᵀe‖/(‖J‖‖e‖) = {ratio:.2g}); a descent from a 1e-3 rad step along it brings the "
                        f"distance from {ne:.9g} to {d2:.9g} m at q = {np.round(q2, 6).tolist()}")
    return None


def closest_slack(arm: armik.Arm, tol: float) -> float:
    """How much closer (m) a local descent may get than an `unreachable` result: 1e-3·max_reach
    (1 mm on a 1 m arm, issue 2's bound for 1.2 × max_reach targets), at least tol."""
    return max(tol, 1e-3 * arm.max_reach)


def check_result(arm: armik.Arm, r: armik.IKResult, *, target: np.ndarray, q0: np.ndarray | None, tol: float,
                 max_iter: int, limits: bool = True, restarts: int | None = 10, singular_tol: float | None = None,
                 closest: bool = True, orientation_tol: float | None = None) -> None:
    """Assert every invariant of a result (see tests/test_properties.py)."""
    h = r.history
    q0 = arm.q_home if q0 is None else np.asarray(q0, float)
    if limits:  # a q0 within the ranges' rounding slack starts clipped onto them (`Arm.check_q`)
        q0 = np.clip(q0, arm.lower, arm.upper)
    # No NaN or inf anywhere.
    assert math.isfinite(r.error), r.error
    for name in ("q", "endpoint", "distance", "sigma_min", "manipulability"):
        a = getattr(h, name)
        assert np.all(np.isfinite(a)), f"history.{name} has non-finite values"
    if h.orientation_error is not None:
        assert np.all(np.isfinite(h.orientation_error))
    assert np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.endpoint))
    # Shapes and the history's first and last rows.
    rows = len(h)
    assert rows >= 1 and h.q.shape == (rows, arm.n) and h.endpoint.shape == (rows, 3)
    assert h.sigma_min.shape == h.manipulability.shape == h.attempt.shape == (rows,)
    np.testing.assert_array_equal(h.q[0], q0, err_msg="history row 0 is not q0")
    np.testing.assert_array_equal(h.q[-1], r.q, err_msg="history's last row is not the returned q")
    np.testing.assert_array_equal(r.q0, q0)
    # distance = ‖endpoint − target‖ in the task dims; endpoint = FK(q) (checked on a few rows).
    np.testing.assert_allclose(h.distance, np.linalg.norm((h.endpoint - target)[:, : arm.task_dims], axis=1),
                               rtol=1e-12, atol=1e-12, err_msg="history.distance != ‖endpoint − target‖")
    for i in sorted({0, rows // 2, rows - 1}):
        np.testing.assert_allclose(h.endpoint[i], arm.forward(h.q[i]), rtol=1e-12, atol=1e-12,
                                   err_msg=f"history.endpoint[{i}] != forward(history.q[{i}])")
    assert r.error == h.distance[-1], (r.error, h.distance[-1])
    np.testing.assert_array_equal(r.target, target)
    # Within the ranges: the returned q and every row of the history.
    if limits:
        assert np.all(h.q >= arm.lower) and np.all(h.q <= arm.upper), "a posture outside the joint ranges"
    # Iterations and statuses.
    assert 0 <= r.iterations <= max_iter and r.iterations <= rows - 1
    assert r.status in set(Status)
    if orientation_tol is None:
        assert r.orientation_error is None and h.orientation_error is None
        assert (r.status is Status.CONVERGED) == (r.error <= tol), (r.status, r.error, tol)
    else:
        assert math.isfinite(r.orientation_error) and r.orientation_error == h.orientation_error[-1]
        ok = r.error <= tol and r.orientation_error <= orientation_tol
        assert (r.status is Status.CONVERGED) == ok, (r.status, r.error, tol, r.orientation_error)
    within = np.linalg.norm((target - arm.base)[: arm.task_dims]) <= arm.max_reach
    J_end = arm.jacobian(r.q)
    if r.status is Status.MAX_ITER:  # the budget ran out, or no step could make progress away from a
        # closest point without a singularity to blame (e.g. steps capped to nothing)
        assert r.iterations == max_iter or not is_singular(J_end, singular_tol or SINGULAR_TOL)
    if r.status is Status.SINGULAR:
        assert is_singular(J_end, singular_tol or SINGULAR_TOL), "singular, but σ_min/σ_max is not small"
    if r.status is Status.UNREACHABLE:
        if within and restarts is not None:  # every restart was tried, or the budget ran out (a restart costs 1)
            assert r.restarts == restarts or r.iterations + r.restarts >= max_iter, (
                f"unreachable within reach after {r.restarts} of {restarts} restarts")
        if closest and limits:
            why = local_closest_point_violation(arm, r.q, target, slack=closest_slack(arm, tol))
            assert why is None, f"unreachable, but the endpoint is not at a local closest point: {why}"


def results_identical(a: armik.IKResult, b: armik.IKResult) -> bool:
    """Bit-identical: every array and number of two results (bytes compared, so −0.0 ≠ 0.0, NaN = NaN)."""
    if (a.status, a.iterations, a.restarts, a.method, a.joint_names) != (b.status, b.iterations, b.restarts,
                                                                        b.method, b.joint_names):
        return False
    if np.float64(a.error).tobytes() != np.float64(b.error).tobytes():
        return False
    arrays = [(a.q, b.q), (a.target, b.target), (a.q0, b.q0)]
    arrays += [(getattr(a.history, k), getattr(b.history, k))
               for k in ("q", "endpoint", "distance", "sigma_min", "manipulability", "attempt")]
    return all(x.shape == y.shape and x.tobytes() == y.tobytes() for x, y in arrays)
