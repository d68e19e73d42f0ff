"""`solve` and `velocity_ik`: check the input once, run the compiled loop (or the reference loop),
return an `IKResult`.

How a solve ends (`Status`; the rules are in `armik.ik.rules`):
- converged:    the endpoint error is ≤ tol (and the orientation error ≤ orientation_tol).
- unreachable:  the endpoint is at a local closest point of a target it cannot reach: beyond
                `arm.max_reach`, within `closest_tolerance` of the least error any posture can have
                (the arm points at the target), or within tol of it at a stall or at the end of the
                step budget (`rules.out_of_budget`); or, after every
                restart, stalled where no feasible joint motion reduces the error (the arm pinned at its
                joint limits, not at a singularity; for a pose, the position and weighted rotation error:
                an orientation the hand cannot take at that point).
- singular:     stalled at a (near-)singular posture, σ_min/σ_max < `singular_tol` (0.02), away from
                any closest point, after the restarts that can help.
- max_iter:     the step budget ran out while still making progress, or the solve could make no
                progress away from any closest point with no singularity to blame.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from armik import constraints
from armik.arm import Arm
from armik.errors import ArmikError
from armik.ik import compiled, options, reference
from armik.ik.methods import METHOD_INFO
from armik.ik.result import STATUSES, History, IKResult, Status, make_result

_F64 = np.dtype(np.float64)

METHODS: tuple[str, ...] = (*METHOD_INFO, "mink")
"""Every method `solve` takes: the armik inverses, then "mink" (the reference solver)."""


def _floats(value: Any) -> list[float] | None:
    """The numbers of a 1-D float array, list or tuple as Python floats, or None for anything else."""
    if type(value) is np.ndarray:
        return value.tolist() if value.ndim == 1 and value.dtype == np.float64 else None
    if type(value) in (list, tuple) and all(type(v) in (float, int) for v in value):
        return [float(v) for v in value]
    return None


def checked_target(arm: Arm, target: Any) -> np.ndarray:
    """`arm.check_target(target)` (a new (3,) array, m), with a cheap path for a valid target."""
    if type(target) is np.ndarray and target.shape == (3,) and target.dtype is _F64 and arm.task_dims == 3:
        x, y, z = target.tolist()
        b = 1e3 * max(arm.length_scale, 1e-9)  # (finite: an unbounded reach counts 1 m)
        if -b <= x <= b and -b <= y <= b and -b <= z <= b:  # (false for NaN and inf: they take the checks below)
            return target.copy()
    t = _floats(target)
    if t is not None and t and all(map(math.isfinite, t)) and max(map(abs, t)) <= 1e3 * max(arm.length_scale, 1e-9):
        if arm.task_dims == 2 and len(t) == 2:
            return np.array([t[0], t[1], arm.plane_z])
        if len(t) == 3 and (arm.task_dims == 3 or abs(t[2] - arm.plane_z) <= 1e-9):
            return np.array(t)
    return np.array(arm.check_target(target), dtype=np.float64)  # the general case (a contiguous copy), and the errors


def checked_q0(arm: Arm, q0: Any, limits: bool) -> np.ndarray:
    """`arm.check_q(q0, "q0", within_limits=limits)` (a new array, rad), with a cheap path."""
    if q0 is None:
        return arm.q_home.copy()
    q = _floats(q0)
    if q is not None and len(q) == arm.n and all(map(math.isfinite, q)):
        if not limits or all(a <= v <= b for v, a, b in zip(q, arm.lower.tolist(), arm.upper.tolist(), strict=True)):
            return np.array(q)
    return np.array(arm.check_q(q0, "q0", within_limits=limits), dtype=np.float64)  # a contiguous copy


def solve(arm: Arm, target: Any, q0: Any = None, method: str = "dls", tol: float = 1e-4, max_iter: int | None = None,
          *, limits: bool = True, restarts: int | None = None, seed: int = 0, step_cap: float | None = None,
          clamp: float | None = None, line_search: bool = True, orientation: Any = None,
          orientation_weight: float = options.ORIENTATION_WEIGHT, orientation_tol: float = 1e-3,
          secondary: str | None = None, secondary_weight: float = 0.1, secondary_iters: int = 50, posture: Any = None,
          singular_tol: float | None = None, stall_window: int = options.STALL_WINDOW,
          stall_rtol: float = options.STALL_RTOL, stall_qtol: float = options.STALL_QTOL, fast: bool = True,
          time_limit: float | None = None, **method_options: Any) -> IKResult:
    """Solve the inverse kinematics: joint angles that bring `arm`'s endpoint to `target`.

    Args (angles in radians, lengths in metres):
        target: (3,) position, or (x, y) for a planar arm.
        q0: start posture (default `arm.q_home`); must lie within the ranges.
        method: one of `armik.METHODS`; its options (e.g. `damping` for "dls") go in **method_options,
            see `armik.METHOD_INFO`.
        tol: endpoint distance (m) that counts as converged (> 0).
        max_iter: step budget across all attempts (default 500; 2000 with an orientation; at most 1e15:
            the history grows with the steps taken, so an unused budget costs no memory).
        limits: keep q within the joint ranges (clip and clamp).
        restarts, seed: seeded random restarts allowed after a stall (each costs a unit of max_iter;
            default 10, 100 with an orientation: `options.POSE_RESTARTS`).
        step_cap: largest joint step per iteration (rad); default per method (Buss: transpose 30°,
            pseudo-inverses 5°, DLS and SDLS 45°).
        clamp: largest task error handed to the inverse per step (m); default max_reach / 4.
        line_search: Armijo backtracking (default on); off shows each method's raw iteration.
        orientation: target orientation of the site, 3×3 rotation or quaternion (w, x, y, z); adds the
            rotation rows of `mj_jacSite` weighted by `orientation_weight` (m/rad); converged also needs
            the rotation error ≤ `orientation_tol` (rad).
        secondary: null-space objective "posture" (toward `posture`, default q_home), "limits" or
            "manipulability", weight `secondary_weight`; after convergence up to `secondary_iters`
            null-space steps (within tol) let it settle.
        singular_tol: σ_min/σ_max below which a stall counts as singular (default 0.02).
        stall_window, stall_rtol, stall_qtol: the stall test (`armik.ik.rules.stalled`).
        fast: the compiled loop (default); False runs the numpy reference loop (equal to rounding).
        time_limit: wall-clock seconds the solve may take (> 0; default None, no limit); when they run
            out, it stops with status "time_limit" at the best posture found (checked once per step).
    Returns:
        An `IKResult`. Raises `ArmikError` for bad input, before any work is done, and when another thread
        is using the same `arm` (an Arm is single-threaded: `Arm.claim`).
    """
    if type(method) is not str:
        options.method_options(method, {})  # raises: the method is a name
    if method == "mink":
        return _solve_mink(arm, target, q0, tol, max_iter, limits, restarts, seed, step_cap, clamp, line_search,
                           orientation, orientation_weight, orientation_tol, secondary, posture, singular_tol,
                           time_limit, method_options)
    opts = options.check(method, tol, max_iter, limits, restarts, seed, step_cap, clamp, line_search, orientation,
                         orientation_weight, orientation_tol, secondary, secondary_weight, secondary_iters, posture,
                         singular_tol, stall_window, stall_rtol, stall_qtol, fast, method_options,
                         time_limit=time_limit)
    quat = None if orientation is None else options.as_quat(orientation)
    target = checked_target(arm, target)
    q0 = checked_q0(arm, q0, opts.limits)
    busy = arm.claim()  # the input is checked: only the solve itself works in arm.data
    try:
        meta, rows = run(arm, opts, target, q0, quat)
        return result(arm, opts, meta[0], rows, target, q0, quat)
    finally:
        busy.release()


def _solve_mink(arm: Arm, target: Any, q0: Any, tol: Any, max_iter: Any, limits: Any, restarts: Any, seed: Any,
                step_cap: Any, clamp: Any, line_search: Any, orientation: Any, orientation_weight: Any,
                orientation_tol: Any, secondary: Any, posture: Any, singular_tol: Any, time_limit: Any,
                method_options: dict[str, Any]) -> IKResult:
    """`solve` with method="mink", the arm claimed (mink loads only when asked for)."""
    from armik.ik import mink as mink_adapter

    busy = arm.claim()
    try:
        return mink_adapter.solve_mink(arm, target, q0=q0, tol=tol, max_iter=max_iter, orientation=orientation,
                                       orientation_tol=orientation_tol, singular_tol=singular_tol,
                                       _ignored=_not_for_mink(limits, restarts, seed, step_cap, clamp, line_search,
                                                              orientation_weight, secondary, posture,
                                                              time_limit),
                                       **method_options)
    finally:
        busy.release()


def run(arm: Arm, opts: options.Options, target: np.ndarray, q0: np.ndarray, quat: np.ndarray | None = None
        ) -> tuple[np.ndarray, np.ndarray]:
    """(meta, rows) of one checked solve, on the compiled loop where it applies, else the reference."""
    if opts.fast and METHOD_INFO[opts.method].code is not None:
        return compiled.run(arm, opts, target.reshape(1, 3), q0.reshape(1, -1), quat=quat)
    lo, hi = compiled.bounds(arm, opts)
    table = compiled.restart_table(arm, opts.seed, compiled.restarts_of(opts))
    return reference.solve(arm, target, q0, opts, lo, hi, compiled.posture_of(arm, opts), table,
                           compiled.clamp_of(arm, opts), quat)


def result(arm: Arm, opts: options.Options, meta: np.ndarray, rows: np.ndarray, target: np.ndarray,
           q0: np.ndarray, quat: np.ndarray | None = None) -> IKResult:
    """The IKResult of one solve from its meta row and its history rows (its history built on first use);
    `results` builds a batch's the same way (a test holds them equal). quat: a pose's target orientation."""
    n, pose = arm.n, opts.pose
    code, iters, restarts, a, k, err, rot = meta.tolist()  # (Python numbers: cheaper than numpy scalars)
    block = rows[int(a):int(a + k)]
    return make_result(STATUSES[int(code)], block[-1, :n].copy(), err, int(iters), opts.method,
                       (History.from_rows, block, n, arm.task_dims, pose), target, q0, opts.tol, int(restarts),
                       rot if pose else None, arm.joint_names, arm.name,
                       body_note(arm, opts, int(code), block[-1, :n]), arm.slides, quat)


def body_note(arm: Arm, opts: options.Options, code: int, q: np.ndarray) -> str:
    """What to say about a solve that did not converge with the arm pressed against its body (within
    twice `constraints.BODY_BUFFER_M` of the margin the IK keeps, `armik.constraints`): the only postures
    that reach the target may be inside the body. "" otherwise.

    Args:
        arm, opts: the arm and the solve's options; code: the status code; q: the returned posture, rad.
    Returns:
        The note, or "".
    """
    c = arm.constraints
    if code == Status.CONVERGED.code or not opts.limits or not c.has_body:
        return ""
    if arm.admissible(q, c.margin + 2 * constraints.BODY_BUFFER_M)[0]:  # keep_clear aims BODY_BUFFER_M out
        return ""
    return (f"stopped against the body: the arm is within {1e3 * c.margin:.0f} mm (the margin kept) of the "
            "torso or head; the target may be reachable only from inside the body")


def results(arm: Arm, opts: options.Options, meta: np.ndarray, rows: np.ndarray, T: np.ndarray, Q0: np.ndarray,
            quat: np.ndarray | None = None) -> list[IKResult]:
    """The IKResults of N solves from their meta rows (N, 7) and the history block they index.

    Args:
        arm, opts: the arm and the solves' options; rows: the history block (`compiled.solve_chunk`);
        T: (N, 3) targets, m; Q0: (N or 1, n) starts, rad (each result gets its own row of a copy); quat:
            a pose's target orientation (w, x, y, z), the same for all (4,) or one per target (N, 4).
    Returns:
        The results, their histories built on first use (views of `rows`).
    """
    n, td, pose = arm.n, arm.task_dims, opts.pose
    first, count = meta[:, 3].astype(np.intp), meta[:, 4].astype(np.intp)
    Q = rows[first + count - 1, :n]  # (fancy indexing: a copy) the returned postures
    starts = np.repeat(Q0, len(meta), axis=0) if len(Q0) == 1 else Q0.copy()
    notes = body_notes(arm, opts, meta[:, 0], Q)
    names, arm_name, slides, method, tol = arm.joint_names, arm.name, arm.slides, opts.method, opts.tol
    out = []
    quats = [None] * len(meta) if quat is None else quat if quat.ndim == 2 else [quat] * len(meta)  # rows copied below
    # (rows of Q, T and starts by iteration, the arm's fields looked up once: a batch builds thousands)
    for (code, iters, restarts, err, rot), q, t, q0, a, b, note, qt in zip(
            meta[:, [0, 1, 2, 5, 6]].tolist(), Q, T, starts, first.tolist(), (first + count).tolist(), notes,
            quats, strict=True):
        out.append(make_result(STATUSES[int(code)], q, err, int(iters), method,
                               (History.from_rows, rows[a:b], n, td, pose), t, q0, tol, int(restarts),
                               rot if pose else None, names, arm_name, note, slides,
                               None if qt is None else qt.copy()))
    return out


def body_notes(arm: Arm, opts: options.Options, codes: np.ndarray, Q: np.ndarray) -> list[str]:
    """`body_note` of each of a batch's solves (only those that can have one are looked at).

    Args:
        arm, opts: the arm and the solves' options; codes: (N,) status codes; Q: (N, n) returned postures, rad.
    Returns:
        N notes ("" for most).
    """
    notes = [""] * len(codes)
    if opts.limits and arm.constraints.has_body:
        for i in np.flatnonzero(codes != Status.CONVERGED.code).tolist():
            notes[i] = body_note(arm, opts, int(codes[i]), Q[i])
    return notes


def _not_for_mink(limits: Any, restarts: Any, seed: Any, step_cap: Any, clamp: Any, line_search: Any,
                  orientation_weight: Any, secondary: Any, posture: Any, time_limit: Any) -> list[str]:
    """The options given that apply to armik's methods only."""
    return [name for name, given in (
        ("limits", limits is not True), ("restarts", restarts is not None), ("seed", seed != 0),
        ("step_cap", step_cap is not None), ("clamp", clamp is not None), ("line_search", line_search is not True),
        ("orientation_weight", orientation_weight != 0.2), ("secondary", secondary is not None),
        ("posture", posture is not None), ("time_limit", time_limit is not None)) if given]


def velocity_ik(arm: Arm, q: Any, endpoint_velocity: Any, method: str = "dls", fast: bool = True,
                **method_options: Any) -> np.ndarray:
    """Joint velocities that give an endpoint velocity at posture q (the lecture's problem b).

    q̇ = J⁺ẋ with the method's inverse of the position Jacobian at q; e.g. "dls" gives
    Jᵀ(JJᵀ + λ²I)⁻¹ẋ. No step cap or limit handling: a velocity is not a step. Leaves `arm.data` at q.
    "sdls" is the one method whose inverse is not linear: its step is taken for Δe = ẋ·(1 s), so its
    clamps (γ_max, rad) cap each singular direction's rate at γ_max rad/s, and q̇ grows less than ẋ
    beyond them (Buss & Kim 2005); below them it is the pseudo-inverse's.

    Args:
        arm: the arm; q: (n,) rad; endpoint_velocity: (task_dims,) m/s (2 values for a planar arm);
        method: an armik method; fast: the compiled step (False: the reference inverse, equal to rounding).
    Returns:
        q̇ (n,) rad/s.
    """
    if type(method) is not str:
        options.method_options(method, {})  # raises: the method is a name
    if method not in METHOD_INFO:  # mink included: it has no velocity step
        raise ArmikError(f"velocity_ik takes the armik methods only ({', '.join(METHOD_INFO)}), got {method!r}")
    busy = arm.claim()
    try:
        return _velocity_ik(arm, q, endpoint_velocity, method, fast, method_options)
    finally:
        busy.release()


def _velocity_ik(arm: Arm, q: Any, endpoint_velocity: Any, method: str, fast: Any,
                 method_options: dict[str, Any]) -> np.ndarray:
    """`velocity_ik`'s work, with the arm claimed."""
    opts = velocity_options(method, fast, method_options)
    qf = np.array(arm.check_q(q, "q"), dtype=np.float64)
    v = _floats(endpoint_velocity)
    if v is None or len(v) != arm.task_dims or not all(map(math.isfinite, v)):
        v = _checked_velocity(arm, endpoint_velocity)
    return velocity_at(arm, opts, qf, np.array(v))


def velocity_options(method: str, fast: Any, method_options: dict[str, Any]) -> options.Options:
    """The checked options of `velocity_ik` (its method's options; the rest as `solve`'s defaults).

    Args:
        method: an armik method's name; fast: the compiled step or the reference inverse; method_options:
            the method's options (e.g. damping).
    Returns:
        The Options `velocity_at` takes. Raises ArmikError for a bad option.
    """
    return options.check(method, 1e-4, None, True, 10, 0, None, None, True, None, 0.2, 1e-3, None, 0.1, 50, None,
                         None, 5, 1e-6, 1e-4, fast, method_options)


def velocity_at(arm: Arm, opts: options.Options, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """`velocity_ik` on checked input, for a caller that checked it once (`armik.simulate.joint_trajectory`).

    Args:
        arm: the arm (claimed by the caller or used by one thread); opts: `velocity_options`'s; q: (n,) float64
            rad, finite (any posture); v: (task_dims,) float64 m/s, finite.
    Returns:
        q̇ (n,) rad/s; leaves `arm.data` at q.
    """
    if opts.fast and METHOD_INFO[opts.method].code is not None:
        return compiled.velocity(arm, opts, q, v)
    arm.set_q(q)
    J = arm.jacobian_full()[0][: arm.task_dims].copy()
    return METHOD_INFO[opts.method].inverse(J, v, **opts.params)


def _checked_velocity(arm: Arm, value: Any) -> list[float]:
    try:
        a = np.asarray(value)
        if a.dtype.kind not in "fiu":
            raise TypeError
        v = a.astype(float).reshape(-1)
    except (TypeError, ValueError):
        raise ArmikError(f"endpoint_velocity must be real numbers (m/s), got {value!r}") from None
    if v.shape != (arm.task_dims,) or not np.all(np.isfinite(v)):
        raise ArmikError(f"endpoint_velocity must be {arm.task_dims} finite numbers (m/s) for this "
                         f"{'planar' if arm.task_dims == 2 else 'spatial'} arm, got {value!r}")
    return v.tolist()
