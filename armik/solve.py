"""The iterative Jacobian IK loop and its result.

One iteration (Laczkó & Tibold; Buss 2004): J = Jacobian at θ (MuJoCo's `mj_jacSite`); Δe =
target − endpoint, clamped to `clamp` metres; Δθ = inverse(J) Δe for the chosen method (see
`armik.inverses`), with joints pinned at a limit dropped from J (clamping) and the step capped
at `step_cap` rad per joint; θ ← clip(θ + Δθ) if that reduces the error (otherwise the step is
halved, a backtracking line search); forward kinematics; repeat.

How a solve ends (`Status`):
- converged:    the endpoint error is ≤ tol (and the orientation error ≤ orientation_tol).
- unreachable:  the endpoint is at a local closest point of a target it cannot reach: beyond
                `arm.max_reach`, with the error within `closest_tolerance` of the least any
                posture can have (`reach_floor`: the arm points at the target), or within tol of it
                at a stall; or, after every restart, stalled where no feasible joint motion reduces
                the error (`stationary`: the arm pinned at its joint limits, not at a singularity).
- singular:     stalled at a (near-)singular posture, σ_min/σ_max < `singular_tol` (0.02),
                away from any closest point (e.g. a pseudo-inverse dithering at the stretched arm,
                or a saddle where Jᵀe = 0), after the restarts that can help.
- max_iter:     the step budget ran out while still making progress, or the solve could make no
                progress away from any closest point with no singularity to blame (e.g. steps
                capped to nothing). See `final_status`.

A stall is an attempt that makes no meaningful progress, measured on the error's excess over the
least possible error (`reach_floor`): the line search finds no step that reduces the error, the
step is zero (e.g. Jᵀe = 0 at a stretched arm), or over the last `stall_window` steps the excess
fell by less than a fraction `stall_rtol` while the joints moved less than `stall_qtol` rad (a
slow but real approach to the closest point is not a stall), or, over 4 × `stall_window` steps,
it fell by less than 100 × `stall_rtol`, or by less than 1 % while the steps kept turning back
(moving, but going nowhere). See `_stalled`. A stall within reach starts a seeded random restart
(`restarts`, `seed`; deterministic for a given seed; each costs one unit of `max_iter`); beyond
reach only a stall at a stationary posture that is not the best (pinned at the limits, or the arm
stretched away from the target) restarts. `iterations` counts every step taken, across restarts.

Speed: the loop below, numpy throughout, is the reference. Position targets without a secondary
objective run the same loop on a fast path (`fast=True`, the default): compiled with numba when
it is installed (`armik.jit`), else on Python floats (`armik.fast`). Both take the same steps to
rounding (tests/test_fast.py), at 2-5× the cost of MuJoCo's own kinematics and Jacobian per
iteration compiled, 10-20× on Python floats, against about 100× for this loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import mujoco
import numpy as np

from armik import fast as _fast
from armik import jit as _jit
from armik import inverses, redundancy
from armik.arm import Arm
from armik.errors import ArmikError

METHODS: tuple[str, ...] = (*inverses.METHOD_INFO, "mink")
"""Every method `solve` takes: the armik inverses, then "mink" (the reference solver)."""

DEFAULT_MAX_ITER = 500
_ARMIJO = 0.1  # fraction of the linearly predicted decrease a step must achieve


class Status(StrEnum):
    """How a solve ended; see the module docstring for the rules."""

    CONVERGED = "converged"
    UNREACHABLE = "unreachable"
    SINGULAR = "singular"
    MAX_ITER = "max_iter"


_STATUS = {s.value: s for s in Status}


@dataclass(frozen=True, eq=False)
class History:
    """Per-row arrays of a solve; row 0 is the start, then one row per step taken.

    q (rows, n) rad; endpoint (rows, 3) m; distance (rows,) m, from the endpoint to the target
    (in the task plane for a planar arm); sigma_min (rows,) m/rad and manipulability (rows,) of
    the position Jacobian; attempt (rows,) int: 0 for the first attempt, k after the k-th restart;
    orientation_error (rows,) rad, only when an orientation was asked for. When a solve ends on a
    worse attempt than its best, a last row repeats the best posture, so that the history always
    ends at the returned q.

    jacobians (rows, task_dims, n) m/rad: the position Jacobian of each row, kept by the fast
    path, which passes sigma_min = manipulability = None: they are then computed from it on
    first access (one batched SVD, the same values as a per-row SVD).
    """

    q: np.ndarray
    endpoint: np.ndarray
    distance: np.ndarray
    sigma_min: np.ndarray | None
    manipulability: np.ndarray | None
    attempt: np.ndarray
    orientation_error: np.ndarray | None = None
    jacobians: np.ndarray | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return len(self.distance)


def _lazy_singular_values(name: str) -> property:
    """A History field computed from `jacobians` on first access when it was given as None."""
    key = "_" + name

    def get(self: History) -> np.ndarray:
        value = self.__dict__.get(key)
        if value is None and self.jacobians is not None:
            sigma, manip = singular_values(self.jacobians)
            self.__dict__["_sigma_min"], self.__dict__["_manipulability"] = sigma, manip
            value = self.__dict__[key]
        return value

    def set_(self: History, value: np.ndarray | None) -> None:  # the dataclass __init__ (frozen: once)
        self.__dict__[key] = value

    return property(get, set_)


History.sigma_min = _lazy_singular_values("sigma_min")
History.manipulability = _lazy_singular_values("manipulability")


def singular_values(jacobians: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(σ_min, manipulability = Π σᵢ) per row of a (rows, m, n) stack of Jacobians; zeros when m > n."""
    if len(jacobians) == 0 or jacobians.shape[1] > jacobians.shape[2]:
        return np.zeros(len(jacobians)), np.zeros(len(jacobians))
    s = np.linalg.svd(jacobians, compute_uv=False)
    return s[:, -1], np.prod(s, axis=1)


@dataclass(frozen=True, eq=False)
class IKResult:
    """The outcome of `armik.solve`.

    status: a `Status`; q (n,) rad: the returned posture (within the joint ranges when limits
    are on); error: endpoint distance to the target (m); iterations: steps taken in all;
    restarts: restarts used; method; history: see `History`; target (3,) m; q0 (n,) rad: the
    start; tol (m); orientation_error (rad) or None; joint_names; arm: the arm's name.
    """

    status: Status
    q: np.ndarray
    error: float
    iterations: int
    method: str
    history: History
    target: np.ndarray
    q0: np.ndarray
    tol: float
    restarts: int = 0
    orientation_error: float | None = None
    joint_names: tuple[str, ...] = ()
    arm: str = ""

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED

    @property
    def endpoint(self) -> np.ndarray:
        """Final endpoint position (3,) in m."""
        return self.history.endpoint[-1]

    def __repr__(self) -> str:
        deg = ", ".join(f"{v:.1f}" for v in np.degrees(self.q))
        return (f"IKResult(status={self.status.value!r}, method={self.method!r}, error={self.error:.3g} m, "
                f"iterations={self.iterations}, restarts={self.restarts}, q=[{deg}] deg)")


def _deferred_history() -> property:
    """IKResult.history, which may be stored as (build, *args) and built on first access (`solve_many`
    rebuilds thousands of results from a worker's arrays; most are never asked for their history)."""

    def get(self: IKResult) -> History:
        h = self.__dict__["_history"]
        if type(h) is tuple:
            h = self.__dict__["_history"] = h[0](*h[1:])
        return h

    def set_(self: IKResult, value: Any) -> None:  # the dataclass __init__ (frozen: once)
        self.__dict__["_history"] = value

    return property(get, set_)


IKResult.history = _deferred_history()


# --- input checking ----------------------------------------------------------------------

def _check_nonneg(name: str, value: Any, positive: bool = False) -> float:
    if type(value) is float and (value > 0.0 if positive else value >= 0.0) and value != math.inf:
        return value  # the common case, checked cheaply
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ArmikError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        raise ArmikError(f"{name} must be {'positive' if positive else 'non-negative'} and finite, got {value!r}")
    return v


def method_options(method: str, options: dict[str, Any]) -> dict[str, Any]:
    """The method's options with defaults filled in; raises ArmikError for unknown ones or bad values."""
    cached = _DEFAULT_PARAMS.get(method) if not options else None
    if cached is not None and inverses.METHOD_INFO.get(method) is cached[0] and cached[0].options == cached[1]:
        return dict(cached[2])  # the defaults, checked once (unless METHOD_INFO changed since)
    params = _method_options(method, options)
    if not options:
        info = inverses.METHOD_INFO[method]
        _DEFAULT_PARAMS[method] = (info, dict(info.options), dict(params))
    return params


# method -> (its MethodInfo, its options then, the checked defaults)
_DEFAULT_PARAMS: dict[str, tuple[Any, dict[str, Any], dict[str, Any]]] = {}


def _method_options(method: str, options: dict[str, Any]) -> dict[str, Any]:
    if method not in inverses.METHOD_INFO:
        raise ArmikError(f"unknown method {method!r}; choose one of: {', '.join(METHODS)}")
    defaults = inverses.METHOD_INFO[method].options
    unknown = sorted(set(options) - set(defaults))
    if unknown:
        valid = ", ".join(defaults) or "none"
        raise ArmikError(f"unknown option(s) {', '.join(unknown)} for method {method!r}; its options: {valid}")
    params = {**defaults, **options}
    for k, v in params.items():
        if v is None and k == "halving_tol":
            continue
        params[k] = _check_nonneg(k, v)
    if method == "truncated" and params["threshold"] > 1:
        raise ArmikError(f"threshold is a fraction of the largest singular value, in [0, 1]; got {params['threshold']}")
    if method == "adaptive_dls" and params["epsilon"] == 0:
        raise ArmikError("epsilon must be positive")
    return params


def _as_quat(orientation: Any) -> np.ndarray:
    """A unit quaternion (w, x, y, z) from a quaternion or a 3×3 rotation matrix."""
    try:
        a = np.asarray(orientation, dtype=float)
    except (TypeError, ValueError):
        raise ArmikError("orientation must be a 3×3 rotation matrix or a quaternion (w, x, y, z)") from None
    if not np.all(np.isfinite(a)):
        raise ArmikError("orientation must be finite")
    if a.shape == (3, 3):
        if np.abs(a @ a.T - np.eye(3)).max() > 1e-6 or np.linalg.det(a) < 0:
            raise ArmikError("orientation matrix is not a rotation (RRᵀ = I, det R = 1)")
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, a.reshape(-1))
        return quat
    if a.shape == (4,) and np.linalg.norm(a) > 1e-9:
        return a / np.linalg.norm(a)
    raise ArmikError("orientation must be a 3×3 rotation matrix or a quaternion (w, x, y, z)")


def _floats(value: Any) -> list[float] | None:
    """The numbers of a 1-D float array, list or tuple as Python floats, or None for anything else."""
    if type(value) is np.ndarray:
        return value.tolist() if value.ndim == 1 and value.dtype == np.float64 else None
    if type(value) in (list, tuple) and all(type(v) in (float, int) for v in value):
        return [float(v) for v in value]
    return None


def _checked_target(arm: Arm, target: Any) -> np.ndarray:
    """`arm.check_target(target)`, with a cheap path for a valid target (the common case)."""
    t = _floats(target)
    if t is not None and all(map(math.isfinite, t)) and max(map(abs, t)) <= 1e3 * max(arm.max_reach, 1e-9):
        if arm.task_dims == 2 and len(t) == 2:
            return np.array([t[0], t[1], arm.plane_z])
        if len(t) == 3 and (arm.task_dims == 3 or abs(t[2] - arm.plane_z) <= 1e-9):
            return np.array(t)
    return arm.check_target(target)  # the general case, and the error messages


def _checked_q0(arm: Arm, q0: Any, limits: bool) -> np.ndarray:
    """`arm.check_q(q0, "q0", within_limits=limits)`, with a cheap path for a valid q0."""
    if q0 is None:
        return arm.q_home.copy()
    q = _floats(q0)
    if q is not None and len(q) == arm.n and all(map(math.isfinite, q)):
        if not limits or all(a <= v <= b for v, a, b in zip(q, *_fast.bounds(arm))):
            return q0 if type(q0) is np.ndarray else np.array(q)
    return arm.check_q(q0, "q0", within_limits=limits)


# --- the loop ----------------------------------------------------------------------------

class _Task:
    """Error and Jacobian of the task at the arm's current q: position rows, then weighted rotation rows."""

    def __init__(self, arm: Arm, target: np.ndarray, quat: np.ndarray | None, weight: float):
        self.arm, self.target, self.quat, self.weight = arm, target, quat, weight
        self.rows = arm.task_dims
        self._cur, self._neg, self._dq, self._rot = np.empty(4), np.empty(4), np.empty(4), np.empty(3)

    def error(self) -> tuple[np.ndarray, float, float]:
        """(e, position error m, rotation error rad); e is what the inverse sees."""
        e = self.target[: self.rows] - self.arm.endpoint()[: self.rows]
        pos = float(np.linalg.norm(e))
        if self.quat is None:
            return e, pos, 0.0
        # Rotation error as a world-frame rotation vector: q_err = q_target · q_current⁻¹.
        mujoco.mju_mat2Quat(self._cur, self.arm.data.site_xmat[self.arm.site_id])
        mujoco.mju_negQuat(self._neg, self._cur)
        mujoco.mju_mulQuat(self._dq, self.quat, self._neg)
        mujoco.mju_quat2Vel(self._rot, self._dq, 1.0)
        return np.concatenate([e, self.weight * self._rot]), pos, float(np.linalg.norm(self._rot))

    def jacobian(self) -> tuple[np.ndarray, np.ndarray]:
        """(task J, position J) at the current q."""
        jp, jr = self.arm.jacobian_full()
        jp = jp[: self.rows]
        if self.quat is None:
            return jp, jp
        return np.vstack([jp, self.weight * jr]), jp


def _clamped_step(inverse, J: np.ndarray, e: np.ndarray, q: np.ndarray, lower: np.ndarray,
                  upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The inverse's step with joints pinned at a limit (and pushed outward) dropped from J.

    Clipping alone leaves the other joints solving for a motion the pinned joint cannot make;
    zeroing its column lets them solve for the whole task (Baerlocher & Boulic 2004, "clamping").
    Returns (Δθ, free-joint mask).
    """
    free = np.ones(q.size, dtype=bool)
    at_low, at_high = q <= lower, q >= upper
    Jf = J
    for _ in range(q.size):
        dq = inverse(Jf, e)
        push = free & ((at_low & (dq < 0)) | (at_high & (dq > 0)))
        if not push.any():
            break
        # Drop one joint at a time, the one pushed hardest: once it is out, the others' steps change
        # and may point back into their ranges (dropping all at once can leave no joint free).
        free[np.argmax(np.where(push, np.abs(dq), -1.0))] = False
        Jf = J * free
    return np.where(free, dq, 0.0), free


def solve(arm: Arm, target, q0=None, method: str = "dls", tol: float = 1e-4, max_iter: int | None = None, *,
          limits: bool = True, restarts: int = 10, seed: int = 0, step_cap: float | None = None,
          clamp: float | None = None, line_search: bool = True, orientation=None,
          orientation_weight: float = 0.2, orientation_tol: float = 1e-3, secondary: str | None = None,
          secondary_weight: float = 0.1, secondary_iters: int = 50, posture=None, singular_tol: float | None = None,
          stall_window: int = 5, stall_rtol: float = 1e-6, stall_qtol: float = 1e-4, fast: bool = True,
          _outcome: bool = False, _rows: _jit.Rows | None = None, **options) -> IKResult:
    """Solve the inverse kinematics: joint angles that bring `arm`'s endpoint to `target`.

    Parameters (angles in radians, lengths in metres):
      target      (3,) position, or (x, y) for a planar arm.
      q0          start posture (default `arm.q_home`); must lie within the ranges.
      method      one of `armik.METHODS`; method options (e.g. `damping` for "dls") go in **options,
                  see `armik.inverses.METHOD_INFO` for each method's options and defaults.
      tol         endpoint distance (m) that counts as converged (> 0).
      max_iter    step budget across all attempts (>= 1); default DEFAULT_MAX_ITER (500), four
                  times that with an orientation (the 6-row task converges more slowly).
      limits      keep q within the joint ranges (clip and clamp); on by default.
      restarts    seeded random restarts allowed after a stall (see above); `seed` (>= 0) fixes them;
                  each restart costs one unit of max_iter.
      step_cap    largest joint step per iteration (rad); default per method (Buss: transpose
                  30°, pseudo-inverses 5°, DLS and SDLS 45°).
      clamp       largest task error handed to the inverse per step (m; Buss's target clamping);
                  default max_reach / 4.
      line_search halve a step that does not reduce the error (default on); off shows each
                  method's raw iteration, still capped and finite.
      orientation target orientation of the site, 3×3 rotation or quaternion (w, x, y, z); adds
                  the rotation rows of `mj_jacSite` weighted by `orientation_weight` (m/rad);
                  converged also needs the rotation error ≤ `orientation_tol` (rad).
      secondary   null-space objective: "posture" (toward `posture`, default q_home), "limits"
                  or "manipulability" (see `armik.redundancy`), weight `secondary_weight`; after
                  the task has converged, up to `secondary_iters` more null-space steps (within
                  tol) let the objective settle.
      singular_tol  σ_min/σ_max below which a stall counts as singular (default SINGULAR_TOL, 0.02).
      stall_window, stall_rtol, stall_qtol  the stall test: over the last stall_window steps
                  the error fell by less than stall_rtol (relative) and the joints moved less than
                  stall_qtol (rad, summed largest step).
      fast        run the fast path where it applies (position targets without a secondary
                  objective): the loop compiled with numba when it is installed (`armik.jit`),
                  else the same loop on Python floats (`armik.fast`); both equal the reference
                  loop to rounding. False runs the reference loop below, numpy throughout.
    Returns an `IKResult`. Raises `ArmikError` for bad input, before any work is done.
    (`_outcome=True`, for `solve_many`'s worker processes: where the fast path runs, its
    `armik.fast.Outcome` with the checked target, q0 and tol instead, which the worker sends
    without building the IKResult that the caller builds anyway; with `_rows`, an `armik.jit.Rows`,
    the compiled path writes the history into it.)
    """
    if max_iter is None:
        max_iter = DEFAULT_MAX_ITER * (1 if orientation is None else 4)
    if method == "mink":
        from armik import reference  # optional import: mink loads only when asked for

        ignored = [name for name, given in (
            ("limits", limits is not True), ("restarts", restarts != 10), ("seed", seed != 0),
            ("step_cap", step_cap is not None), ("clamp", clamp is not None), ("line_search", line_search is not True),
            ("orientation_weight", orientation_weight != 0.2), ("secondary", secondary is not None),
            ("posture", posture is not None)) if given]
        if ignored:
            raise ArmikError(f"option(s) {', '.join(ignored)} apply to armik's methods, not to 'mink' (its options: "
                             f"{', '.join(reference.MINK_OPTIONS)})")
        return reference.solve_mink(arm, target, q0=q0, tol=tol, max_iter=max_iter, orientation=orientation,
                                    orientation_tol=orientation_tol, singular_tol=singular_tol, **options)
    params = method_options(method, options)
    info = inverses.METHOD_INFO[method]
    target = _checked_target(arm, target)
    q0 = _checked_q0(arm, q0, limits)
    tol = _check_nonneg("tol", tol, positive=True)
    if not isinstance(max_iter, (int, np.integer)) or isinstance(max_iter, bool) or max_iter < 1:
        raise ArmikError(f"max_iter must be a whole number >= 1, got {max_iter!r}")
    if not isinstance(restarts, (int, np.integer)) or isinstance(restarts, bool) or restarts < 0:
        raise ArmikError(f"restarts must be a whole number >= 0, got {restarts!r}")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ArmikError(f"seed must be a whole number >= 0, got {seed!r}")
    for flag, value in (("limits", limits), ("line_search", line_search), ("fast", fast)):
        if not isinstance(value, (bool, np.bool_)):
            raise ArmikError(f"{flag} must be True or False, got {value!r}")
    if not isinstance(stall_window, (int, np.integer)) or stall_window < 1:
        raise ArmikError(f"stall_window must be a whole number >= 1, got {stall_window!r}")
    stall_rtol = _check_nonneg("stall_rtol", stall_rtol)
    stall_qtol = _check_nonneg("stall_qtol", stall_qtol)
    cap = math.radians(info.step_cap_deg) if step_cap is None else _check_nonneg("step_cap", step_cap, positive=True)
    clamp = arm.max_reach / 4 if clamp is None else _check_nonneg("clamp", clamp, positive=True)
    singular_tol = SINGULAR_TOL if singular_tol is None else _check_nonneg("singular_tol", singular_tol)
    quat = None if orientation is None else _as_quat(orientation)
    orientation_weight = _check_nonneg("orientation_weight", orientation_weight, positive=True)
    orientation_tol = _check_nonneg("orientation_tol", orientation_tol, positive=True)
    secondary_weight = _check_nonneg("secondary_weight", secondary_weight)
    if not isinstance(secondary_iters, (int, np.integer)) or secondary_iters < 0:
        raise ArmikError(f"secondary_iters must be a whole number >= 0, got {secondary_iters!r}")
    if secondary is not None and secondary not in redundancy.OBJECTIVES:
        raise ArmikError(f"unknown secondary objective {secondary!r}; choose one of: {', '.join(redundancy.OBJECTIVES)}")
    q_ref = arm.check_q(posture, "posture") if secondary == "posture" else arm.q_home
    if quat is not None and method == "sdls":
        params["effectors"] = 2  # position and rotation rows are two "end effectors" for SDLS
    inverse = _bind(info.inverse, params)
    lower, upper = (arm.lower, arm.upper) if limits else (np.full(arm.n, -np.inf), np.full(arm.n, np.inf))
    twin = _fast.INVERSES.get(info.inverse) if fast and quat is None and secondary is None else None
    if twin is not None:
        args = (params, info.damping_option, tol, max_iter, lower, upper, restarts, seed, cap, clamp, line_search,
                singular_tol, stall_window, stall_rtol, stall_qtol, *reach_floor(arm, target),
                closest_tolerance(tol, arm))
        out = _jit.solve_position(arm, target, q0, info.inverse.__name__, *args, _rows) if _jit.ENABLED else None
        if out is None:  # no compiled kernel here, or a step that needs the reference inverse
            out = _fast.solve_position(arm, target, q0, twin, *args)
        if _outcome:
            return out, target, q0, tol  # type: ignore[return-value]
        # The dataclasses' __init__ only stores the fields; filling __dict__ does the same, cheaper.
        history = object.__new__(History)
        history.__dict__.update(q=out.q_rows, endpoint=out.endpoint_rows, distance=out.distance_rows,
                                _sigma_min=None, _manipulability=None, attempt=out.attempt_rows,
                                orientation_error=None, jacobians=out.jacobians)
        result = object.__new__(IKResult)
        result.__dict__.update(status=_STATUS[out.status], q=out.q, error=out.error, iterations=out.iterations,
                               method=method, _history=history, target=target, q0=q0, tol=tol, restarts=out.restarts,
                               orientation_error=None, joint_names=arm.joint_names, arm=arm.name)
        return result

    task = _Task(arm, target, quat, orientation_weight)
    rng = np.random.default_rng(seed)
    within_reach, floor = reach_floor(arm, target)

    rows: dict[str, list] = {k: [] for k in ("q", "endpoint", "distance", "rot", "sigma", "manip", "attempt")}

    def record(q: np.ndarray, pos_err: float, rot_err: float, attempt: int) -> tuple[np.ndarray, np.ndarray]:
        """Append a history row for the arm's current posture q; returns its (task J, position J)."""
        rows["q"].append(q.copy())
        rows["endpoint"].append(arm.endpoint().copy())
        rows["distance"].append(pos_err)
        rows["rot"].append(rot_err)
        rows["attempt"].append(attempt)
        J, Jp = task.jacobian()
        s = np.linalg.svd(Jp, compute_uv=False)
        full_rank_possible = Jp.shape[0] <= Jp.shape[1]
        rows["sigma"].append(float(s[-1]) if full_rank_possible else 0.0)
        rows["manip"].append(float(np.prod(s)) if full_rank_possible else 0.0)
        return J, Jp

    def done(qd: np.ndarray, pos_err: float, rot_err: float) -> bool:
        return pos_err <= tol and (quat is None or rot_err <= orientation_tol)

    q = q0.copy()
    arm.set_q(q)
    e, pos_err, rot_err = task.error()
    merit = float(np.linalg.norm(e))
    J, Jp = record(q, pos_err, rot_err, 0)
    best = (merit, q.copy(), 0, len(rows["q"]) - 1)
    attempt, iterations, window = 0, 0, [(merit, 0.0, False)]
    trust, boost, prev_dq = cap, 1.0, None
    polished, settled = 0, False
    status = None
    closest_tol = closest_tolerance(tol, arm)
    while status is None:
        if not within_reach and pos_err - floor <= closest_tol and not done(q, pos_err, rot_err):
            status = Status.UNREACHABLE  # at the least error any posture can have: the arm points at the target
            break
        if done(q, pos_err, rot_err):
            # With a secondary objective, keep moving in the null space (the task staying within
            # tolerance) until the objective settles, `secondary_iters` steps or the budget are spent.
            if (secondary is None or secondary_weight == 0 or polished >= secondary_iters or settled
                    or iterations >= max_iter):
                status = Status.CONVERGED
                break
            polished += 1
        if iterations >= max_iter:
            status = Status.MAX_ITER
            break
        norm_e = float(np.linalg.norm(e))
        e_step = e * (clamp / norm_e) if norm_e > clamp else e
        step_inverse = inverse if boost == 1.0 else _bind(info.inverse, _boosted(params, info.damping_option, boost,
                                                                               1e-3 * arm.max_reach))
        dq, free = _clamped_step(step_inverse, J, e_step, q, lower, upper)
        if secondary is not None and secondary_weight > 0:
            direction = redundancy.objective_direction(secondary, q, arm.lower, arm.upper, q_ref,
                                                       lambda qq: arm.jacobian(np.clip(qq, lower, upper)))
            if secondary == "manipulability":
                arm.set_q(q)  # the finite differences moved the arm
            dq_null = secondary_weight * redundancy.null_space_step(J * free, direction * free)
            settled = polished > 0 and float(np.max(np.abs(dq_null))) < 1e-5
            dq = dq + dq_null
        dq = inverses.clamp_max_abs(dq, trust)
        stalled = not np.any(dq)
        if not stalled:
            # Armijo's sufficient decrease on f = ½‖e‖²: accept a step only if it achieves a fraction
            # ARMIJO of the decrease its linearisation promises, eᵀJΔθ. A Gauss-Newton step that
            # overshoots (the 2-cycle of DLS with small λ at an out-of-reach target) is halved instead.
            slope = float(e @ (J @ dq))
            for _ in range(11):  # the full step, then up to 10 halvings
                q_try = np.clip(q + dq, lower, upper)
                arm.set_q(q_try)
                e_try, pos_try, rot_try = task.error()
                merit_try = float(np.linalg.norm(e_try))
                if polished:  # null-space polishing: any step that keeps the task converged
                    if done(q_try, pos_try, rot_try):
                        break
                elif not line_search or (merit_try < merit and
                                         0.5 * (merit**2 - merit_try**2) >= _ARMIJO * max(slope, 0.0)):
                    break
                dq, slope = 0.5 * dq, 0.5 * slope
            else:
                stalled = True
                arm.set_q(q)
        if not stalled:
            # A step that turns back on the previous one (> 120°) starts a 2-cycle: Gauss-Newton
            # ignores the residual's curvature at an out-of-reach target, so DLS with small λ and the
            # pseudo-inverses overshoot (see ik_methods notes). Methods with a damping λ get it raised
            # (x4, Levenberg-Marquardt style), the others a smaller step bound (x0.5); both relax
            # back while steps agree.
            reversed_ = prev_dq is not None and dq @ prev_dq < -0.5 * np.linalg.norm(dq) * np.linalg.norm(prev_dq)
            if reversed_:
                if info.damping_option:
                    boost *= 4.0
                else:
                    trust = 0.5 * float(np.max(np.abs(dq)))
            else:
                boost, trust = max(1.0, 0.5 * boost), min(cap, 1.5 * trust)
            prev_dq = dq
            q, e, pos_err, rot_err, merit = q_try, e_try, pos_try, rot_try, merit_try
            iterations += 1
            J, Jp = record(q, pos_err, rot_err, attempt)
            if merit < best[0]:
                best = (merit, q.copy(), attempt, len(rows["q"]) - 1)
            window.append((merit, float(np.max(np.abs(dq))), reversed_))
            stalled = _stalled(window, stall_window, stall_rtol, stall_qtol, floor)
        if stalled and polished:
            status = Status.CONVERGED  # polishing could not move further without leaving the tolerance
        elif stalled and not done(q, pos_err, rot_err):
            if not within_reach and pos_err - floor <= tol:
                status = Status.UNREACHABLE  # within tol of the least possible error: as close as it gets
            elif not within_reach and not stationary(Jp, e[: arm.task_dims], q, lower, upper):
                # Out of reach, stalled away from any closest point (a pseudo-inverse dithering at the
                # stretched arm): the method's failure, which a restart does not mend. Only a stall at a
                # local closest point that is not the best (pinned at the limits, the arm stretched away
                # from the target) restarts.
                status = None
                break
            elif attempt < restarts and iterations + attempt < max_iter:  # a restart costs a unit of budget
                attempt += 1
                q = arm.random_q(rng) if limits else arm.random_q(rng)
                q = np.clip(q, lower, upper)
                arm.set_q(q)
                e, pos_err, rot_err = task.error()
                merit = float(np.linalg.norm(e))
                J, Jp = record(q, pos_err, rot_err, attempt)
                if merit < best[0]:
                    best = (merit, q.copy(), attempt, len(rows["q"]) - 1)
                window = [(merit, 0.0, False)]
                trust, boost, prev_dq = cap, 1.0, None
            else:
                status = None  # decided from the best attempt below
                break
    if status is None or (status is not Status.CONVERGED and best[0] < merit):
        # Return the best posture found; the history's last row repeats it.
        if best[0] < merit:
            q = best[1]
            arm.set_q(q)
            e, pos_err, rot_err = task.error()
            merit = best[0]
            record(q, pos_err, rot_err, best[2])
        if status is None:
            J, Jp = task.jacobian()
            e_pos = (target - arm.endpoint())[: arm.task_dims]
            status = final_status(Jp, e_pos, q, lower, upper, within_reach, pos_err - floor, tol, singular_tol)
    history = History(
        q=np.array(rows["q"]), endpoint=np.array(rows["endpoint"]), distance=np.array(rows["distance"]),
        sigma_min=np.array(rows["sigma"]), manipulability=np.array(rows["manip"]),
        attempt=np.array(rows["attempt"], dtype=int),
        orientation_error=np.array(rows["rot"]) if quat is not None else None)
    return IKResult(status=status, q=q.copy(), error=pos_err, iterations=iterations, method=method, history=history,
                    target=target, q0=q0, tol=tol, restarts=attempt,
                    orientation_error=rot_err if quat is not None else None, joint_names=arm.joint_names,
                    arm=arm.name)


def _stalled(window: list[tuple[float, float, bool]], w: int, rtol: float, qtol: float, floor: float = 0.0) -> bool:
    """The stall test on an attempt's (error, largest joint step, step reversed) rows.

    Progress is measured on the error's excess over `floor`, the least error any posture can have
    (the target's distance beyond max_reach; 0 within reach), so that a far target's large error
    does not hide real progress. Stalled: over the last w steps the excess fell by less than rtol
    (relative) and the joints moved less than qtol rad in all; or over the last 4w steps it fell by
    less than 100·rtol; or by less than 1 % while the steps kept turning back (at least two
    reversals): moving, but going nowhere (e.g. a pseudo-inverse dithering at a stretched arm).
    """
    merit = window[-1][0]
    if len(window) > w:
        old = window[-1 - w][0]
        if old - merit <= rtol * (old - floor) and sum(step for _, step, _ in window[-w:]) <= qtol:
            return True
    if len(window) > 4 * w:
        old = window[-1 - 4 * w][0]
        reversals = sum(rev for _, _, rev in window[-4 * w:])
        if old - merit <= 100 * rtol * (old - floor) or (reversals >= 2 and old - merit <= 1e-2 * (old - floor)):
            return True
    return False


STATIONARY_RTOL = 1e-3
"""A posture is a local closest point when ‖projected Jᵀe‖ ≤ STATIONARY_RTOL·‖J‖‖e‖ (see `stationary`)."""


def closest_tolerance(tol: float, arm: Arm) -> float:
    """How close (m) to the least possible error (`reach_floor`) an out-of-reach solve must get to end
    there: 10·tol²/max_reach. Then the arm is stretched to within that of its reach, and the endpoint
    lies within about √(2·max_reach·that) ≈ 0.5 mm of the closest point for tol = 1e-4 m."""
    return 10.0 * tol * tol / max(arm.max_reach, tol)


def reach_floor(arm: Arm, target: np.ndarray) -> tuple[bool, float]:
    """(target within max_reach of the base, the least endpoint error any posture can have, m)."""
    d = float(np.linalg.norm((target - arm.base)[: arm.task_dims]))
    return d <= arm.max_reach, max(0.0, d - arm.max_reach)


def stationary(J: np.ndarray, e: np.ndarray, q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
               rtol: float = STATIONARY_RTOL) -> bool:
    """Whether q is a local closest point to the target: the error's gradient Jᵀe (position rows),
    less the components a pinned joint cannot follow out of its range, is small against ‖J‖‖e‖."""
    g = J.T @ e  # the joint motion that reduces ½‖e‖² fastest
    g = np.where(((q <= lower) & (g < 0)) | ((q >= upper) & (g > 0)), 0.0, g)
    scale = float(np.linalg.norm(J) * np.linalg.norm(e))
    return scale == 0.0 or float(np.linalg.norm(g)) <= rtol * scale


SINGULAR_TOL = 0.02
"""A posture counts as (near-)singular when σ_min/σ_max of its position Jacobian is below this
(a condition number above 50): where the pseudo-inverses' steps blow up and truncation cuts."""


def is_singular(J: np.ndarray, singular_tol: float = SINGULAR_TOL) -> bool:
    """Whether σ_min/σ_max of J (rows ≤ columns; else always) is below singular_tol."""
    if J.shape[0] > J.shape[1]:
        return True
    s = np.linalg.svd(J, compute_uv=False)
    return not s[0] > 0 or s[-1] < singular_tol * s[0]


def classify(at_closest_point: bool, singular: bool) -> Status:
    """The status of a solve whose every attempt stalled, from its best posture (see `final_status`):
    unreachable at a local closest point; else singular where σ_min/σ_max < singular_tol; else
    max_iter (it stopped away from any closest point with no singularity to blame)."""
    if at_closest_point:
        return Status.UNREACHABLE
    return Status.SINGULAR if singular else Status.MAX_ITER


def final_status(J: np.ndarray, e: np.ndarray, q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 within_reach: bool, excess: float, tol: float, singular_tol: float) -> Status:
    """The status of a solve whose every attempt stalled, at its returned posture q.

    J, e: position Jacobian and error there; excess: the error above the least possible (m). A
    stationary posture (`stationary`) is a local closest point unless it is singular: at a singular
    posture Jᵀe = 0 also at saddles (the arm stretched away from the target, or folded), so there it
    counts only beyond reach within tol of the least possible error (the arm pointing at the target).
    """
    singular = is_singular(J, singular_tol)
    at_closest = stationary(J, e, q, lower, upper) and (not singular or (not within_reach and excess <= tol))
    return classify(at_closest, singular)


def _boosted(params: dict[str, Any], option: str, boost: float, floor: float) -> dict[str, Any]:
    """params with the damping option multiplied by boost (from at least `floor`, m, when it is 0)."""
    return {**params, option: max(params[option], floor) * boost}


def _bind(inverse, params: dict[str, Any]):
    if not params:
        return inverse
    return lambda J, e: inverse(J, e, **params)


def velocity_ik(arm: Arm, q, endpoint_velocity, method: str = "dls", fast: bool = True, **options) -> np.ndarray:
    """Joint velocities (n,) rad/s that give the endpoint velocity (task_dims or 3,) m/s at posture q (rad).

    q̇ = J⁺ẋ with the method's inverse of the task Jacobian at q (the lecture's problem b);
    e.g. "dls" gives Jᵀ(JJᵀ + λ²I)⁻¹ẋ. No step cap or limit handling: a velocity is not a step.
    fast: use the inverse's twin in `armik.fast` (equal to rounding); False: the reference inverse.
    Leaves `arm.data` at q.
    """
    if method == "mink":
        raise ArmikError("velocity_ik takes the armik methods only: " + ", ".join(inverses.METHOD_INFO))
    params = method_options(method, options)
    qf = _floats(q)
    if qf is None or len(qf) != arm.n or not all(map(math.isfinite, qf)):
        q = arm.check_q(q, "q")
    v = _floats(endpoint_velocity)
    if v is not None and len(v) == 3 and arm.task_dims == 2:
        v = v[:2]
    if v is None or len(v) != arm.task_dims or not all(map(math.isfinite, v)):
        try:
            v = np.asarray(endpoint_velocity, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ArmikError(f"endpoint_velocity must be numbers (m/s), got {endpoint_velocity!r}") from None
        if v.shape == (3,) and arm.task_dims == 2:
            v = v[:2]
        if v.shape != (arm.task_dims,) or not np.all(np.isfinite(v)):
            raise ArmikError(f"endpoint_velocity must be {arm.task_dims} finite numbers (m/s), got "
                             f"{endpoint_velocity!r}")
        v = v.tolist()
    inverse = inverses.METHOD_INFO[method].inverse
    twin = _fast.INVERSES.get(inverse) if fast else None
    arm.set_q(q)
    J = _fast.jacobian(arm)
    if twin is None:
        return inverse(J.copy(), np.array(v), **params)
    return np.array(twin(J, J.tolist(), v, **params))
