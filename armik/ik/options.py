"""Every keyword of `solve` checked once into one typed record (`Options`), and the compiled loop's
parameter arrays built from it in one place, with named slots (`F`, `I`).

Checking is cached: a solve with the same keywords as an earlier one reuses its checked record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import mujoco
import numpy as np

from armik.errors import ArmikError, real_number
from armik.ik import redundancy
from armik.ik.methods import METHOD_INFO
from armik.ik.rules import SINGULAR_TOL

DEFAULT_MAX_ITER = 500
"""The step budget of a position solve; four times that with an orientation (6 rows converge slower)."""
DEFAULT_RESTARTS, POSE_RESTARTS = 10, 100
"""Restarts after a stall: for a position target, and for a pose. A 6-D pose has a few isolated
solutions (a 6-joint robot up to 16), and the joint ranges cut the basins that lead to them, so a pose
needs more starts: on 1,000 FK targets each of nine robot arms of the Robotics Toolbox (LBR iiwa,
Sawyer, LWR4, a generic 7-joint arm; Jaco, Puma 560, IRB 140, UR5, KR5) lm converged on 92.0-100 % with
10 restarts and on 99.8-100 % with 100, at the same median and mean time (the Robotics Toolbox's
`ik_LM` searches up to 100 times too). On position targets more restarts bought nothing (the human
arm's targets inside the body stay out of reach) and cost 2.4× the time of the solves that fail."""
STALL_WINDOW, STALL_RTOL, STALL_QTOL = 5, 1e-6, 1e-4
"""The stall test's defaults: steps, relative decrease, joint motion (rad); see `rules.stalled`."""
ORIENTATION_WEIGHT = 0.2
"""Weight of the rotation rows (m/rad) in a pose task: 1 rad of rotation error counts as 0.2 m."""
MAX_ITER_CEILING = 10**15
"""The largest step budget taken (the history grows with the steps taken, so a large budget costs nothing
until it is spent; the loops count steps in float64, exact to 2**53). To bound a solve's time, use
`time_limit`."""


class F(IntEnum):
    """Slots of the float parameter block the compiled loop reads (`kernel_floats`)."""

    P0 = 0
    P1 = 1
    KAPPA = 2
    TOL = 3
    CAP = 4
    CLAMP = 5
    BOOST_FLOOR = 6
    RTOL = 7
    QTOL = 8
    OTOL = 9
    OWEIGHT = 10
    SWEIGHT = 11
    SINGULAR_TOL = 12
    MAX_REACH = 13
    CLOSEST_TOL = 14
    QUAT = 15  # 4 slots (w, x, y, z)
    BASE = 19  # 3 slots
    TIME_LIMIT = 22  # s of wall clock per solve (inf: none)
    MARGIN = 23  # m: the clearance kept from the arm's body (`armik.constraints`)
    ARRAYS = 24  # then the clip bounds lo, hi (n each), the arm's ranges (n each), posture (n), restart table


class I(IntEnum):  # noqa: E742 (the kernel's int slots, beside F)
    """Slots of the int parameter block the compiled loop reads (`kernel_ints`, then the workspace)."""

    MP = 0  # MjModel*, MjData*, and the addresses of data.qpos, site_xpos, site_xmat
    DP = 1
    QPOS = 2
    XPOS = 3
    XMAT = 4
    N = 5
    NV = 6
    TASK_DIMS = 7
    SITE = 8
    METHOD = 9
    MAX_ITER = 10
    LINE_SEARCH = 11
    STALL_WINDOW = 12
    BOOSTABLE = 13
    RESTARTS = 14
    HAS_QUAT = 15
    SECONDARY = 16
    SECONDARY_ITERS = 17
    NQ = 18
    VELOCITY = 19  # 1: solve_chunk computes joint velocities (velocity IK)
    COUPLINGS = 20  # joint couplings (`armik.couplings`): their int table follows the arrays, floats end W
    RANGES = 21  # floats of the coupled-range table (`armik.constraints`), after the couplings' floats in W
    PAIRS = 22  # arm-body geom pairs enforced (0 without limits); their table (3 each) follows the couplings'
    ALL_PAIRS = 23  # the arm's pairs
    GEOM_XPOS = 24  # addresses of data.geom_xpos, data.geom_xmat and model.geom_aabb; and ngeom
    GEOM_XMAT = 25
    GEOM_AABB = 26
    NGEOM = 27
    GEOM_SHAPE = 28  # address of the arm's `constraints.geom_shapes`
    ARRAYS = 29  # then qpos addresses (n), dof addresses (n), the couplings' table (COUPLINGS × 4), the pairs'
    # table (ALL_PAIRS × 3: arm geom, body geom, the arm geom's body)


@dataclass(frozen=True)
class Options:
    """A solve's keywords, checked (angles rad, lengths m); see `armik.ik.solve.solve` for each."""

    method: str
    params: dict[str, Any]
    tol: float
    max_iter: int
    limits: bool
    restarts: int
    seed: int
    step_cap: float | None
    clamp: float | None
    line_search: bool
    pose: bool  # an orientation target too (its quaternion travels beside the options)
    orientation_weight: float
    orientation_tol: float
    secondary: str | None
    secondary_weight: float
    secondary_iters: int
    posture: Any
    singular_tol: float
    stall_window: int
    stall_rtol: float
    stall_qtol: float
    fast: bool
    time_limit: float | None = None  # s of wall clock per solve, or None

    @property
    def cap(self) -> float:
        """The joint step cap (rad): the option, or the method's default."""
        if self.step_cap is not None:
            return self.step_cap
        return math.radians(METHOD_INFO[self.method].step_cap_deg)

    @property
    def secondary_code(self) -> int:
        """0 without a secondary objective (or with weight 0), else its index in OBJECTIVES + 1."""
        if self.secondary is None or self.secondary_weight == 0:
            return 0
        return redundancy.OBJECTIVES.index(self.secondary) + 1


def nonneg(name: str, value: Any, positive: bool = False) -> float:
    """value as a finite float ≥ 0 (> 0 when positive), or ArmikError naming `name`."""
    if type(value) is float and (value > 0.0 if positive else value >= 0.0) and value != math.inf:
        return value  # the common case, checked cheaply
    v = real_number(name, value)
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        raise ArmikError(f"{name} must be {'positive' if positive else 'non-negative'} and finite, got {value!r}")
    return v


def whole(name: str, value: Any, least: int, most: int | None = None) -> int:
    """value as an int ≥ least (and ≤ most), or ArmikError naming `name`."""
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)) or value < least:
        raise ArmikError(f"{name} must be a whole number >= {least}, got {value!r}")
    if most is not None and value > most:
        raise ArmikError(f"{name} must be at most {most:.0e}, got {value!r}")
    return int(value)


def flag(name: str, value: Any) -> bool:
    """value as a bool, or ArmikError."""
    if not isinstance(value, (bool, np.bool_)):
        raise ArmikError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def method_options(method: str, options: dict[str, Any]) -> dict[str, Any]:
    """The method's options with defaults filled in; raises ArmikError for unknown ones or bad values.

    Args:
        method: a name in METHOD_INFO; options: the options given.
    Returns:
        Every option of the method, checked.
    """
    if not isinstance(method, str) or method not in METHOD_INFO:
        raise ArmikError(f"unknown method {method!r}; choose one of: {', '.join((*METHOD_INFO, 'mink'))}")
    defaults = METHOD_INFO[method].options
    unknown = sorted(set(options) - set(defaults) - {"effectors"})
    if unknown:
        valid = ", ".join(defaults) or "none"
        raise ArmikError(f"unknown option(s) {', '.join(unknown)} for method {method!r}; its options: {valid}")
    params = {**defaults, **options}
    for k, v in params.items():
        if not (v is None and k == "halving_tol"):
            params[k] = nonneg(k, v)
    if method == "truncated" and params["threshold"] > 1:
        raise ArmikError(f"threshold is a fraction of the largest singular value, in [0, 1]; got {params['threshold']}")
    if method == "adaptive_dls" and params["epsilon"] == 0:
        raise ArmikError("epsilon must be positive")
    return params


ROTATION_TOL = 1e-6
"""How far (largest entry of RRᵀ − I) an orientation matrix may be from a rotation: matrices rounded to
about 7 digits pass; anything farther is a mistake (a transposed, scaled or reflected matrix)."""


def as_quat(orientation: Any) -> np.ndarray:
    """A unit quaternion (w, x, y, z) from a quaternion or a 3×3 rotation matrix; ArmikError otherwise."""
    try:
        a = np.asarray(orientation)
        if a.dtype.kind not in "fiu":
            raise TypeError
        a = a.astype(float)
    except (TypeError, ValueError):
        raise ArmikError("orientation must be a 3×3 rotation matrix or a quaternion (w, x, y, z)") from None
    if not np.all(np.isfinite(a)):
        raise ArmikError("orientation must be finite")
    if a.shape == (3, 3):
        r = a.tolist()  # RRᵀ = I and det R = 1, on Python floats (numpy's per-call cost dominates 3×3)
        gram_off = max(abs(sum(r[i][k] * r[j][k] for k in range(3)) - (i == j)) for i in range(3) for j in range(3))
        det = (r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1]) - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
               + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]))
        if gram_off > ROTATION_TOL or det < 0:
            raise ArmikError(f"orientation matrix is not a rotation: RRᵀ differs from I by {gram_off:.1e} (at most "
                             f"{ROTATION_TOL:g} allowed; re-orthonormalize it, e.g. by an SVD) and det R = {det:.6g} "
                             "(must be +1)")
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, a.reshape(-1))
        return quat
    if a.shape == (4,) and np.linalg.norm(a) > 1e-9:
        return a / np.linalg.norm(a)
    raise ArmikError("orientation must be a 3×3 rotation matrix or a quaternion (w, x, y, z)")


SOLVE_KEYWORDS = ("tol", "max_iter", "limits", "restarts", "seed", "step_cap", "clamp", "line_search",
                  "orientation", "orientation_weight", "orientation_tol", "secondary", "secondary_weight",
                  "secondary_iters", "posture", "singular_tol", "stall_window", "stall_rtol", "stall_qtol", "fast",
                  "time_limit")
"""solve's own keywords, in `options.check`'s order (everything else is a method option)."""


def check_keywords(method: str, solve_options: dict[str, Any]) -> Options | None:
    """`solve`'s keywords and method options given as one dict (a batch's, a simulation's) checked once.

    Args:
        method: the method's name; solve_options: `solve`'s keywords (`SOLVE_KEYWORDS`) and method options.
    Returns:
        The checked Options, or None for mink (which `solve` checks). Raises ArmikError naming the first bad one.
    """
    if method == "mink":
        return None
    unknown = {k: v for k, v in solve_options.items() if k not in SOLVE_KEYWORDS}
    defaults = {"tol": 1e-4, "max_iter": None, "limits": True, "restarts": None, "seed": 0, "step_cap": None,
                "clamp": None, "line_search": True, "orientation": None,
                "orientation_weight": ORIENTATION_WEIGHT, "orientation_tol": 1e-3, "secondary": None,
                "secondary_weight": 0.1, "secondary_iters": 50, "posture": None, "singular_tol": None,
                "stall_window": STALL_WINDOW, "stall_rtol": STALL_RTOL,
                "stall_qtol": STALL_QTOL, "fast": True, "time_limit": None}
    given = {**defaults, **{k: v for k, v in solve_options.items() if k in SOLVE_KEYWORDS}}
    return check(method, options=unknown, **given)


_CACHE: dict[tuple, Options] = {}


def check(method: str, tol: Any, max_iter: Any, limits: Any, restarts: Any, seed: Any, step_cap: Any, clamp: Any,
          line_search: Any, orientation: Any, orientation_weight: Any, orientation_tol: Any, secondary: Any,
          secondary_weight: Any, secondary_iters: Any, posture: Any, singular_tol: Any, stall_window: Any,
          stall_rtol: Any, stall_qtol: Any, fast: Any, options: dict[str, Any], time_limit: Any = None) -> Options:
    """`solve`'s keywords checked into an Options (cached for hashable keywords without a posture array;
    an orientation counts only as given or not: `as_quat` checks it). Raises ArmikError naming the first
    bad one."""
    key = None
    if posture is None:
        given: tuple[Any, ...] = (
            method, tol, max_iter, limits, restarts, seed, step_cap, clamp, line_search, orientation is None,
            orientation_weight, orientation_tol, secondary, secondary_weight, secondary_iters, singular_tol,
            stall_window, stall_rtol, stall_qtol, fast, time_limit)
        if options:
            given += (*sorted(options.items()), *(type(v) for v in options.values()))
        # with the types: equal values of other types (0.0 == False, True == 1, 1 + 0j == 1) must be checked anew
        key = (given, tuple(map(type, given)))
        try:
            hit = _CACHE.get(key)
        except TypeError:  # an unhashable value: checked below, not cached
            key, hit = None, None
        if hit is not None and METHOD_INFO.get(method) is not None:
            return hit
    opts = _check(method, tol, max_iter, limits, restarts, seed, step_cap, clamp, line_search, orientation,
                  orientation_weight, orientation_tol, secondary, secondary_weight, secondary_iters, posture,
                  singular_tol, stall_window, stall_rtol, stall_qtol, fast, options, time_limit)
    if key is not None and len(_CACHE) < 4096:
        _CACHE[key] = opts
    return opts


def _check(method: str, tol: Any, max_iter: Any, limits: Any, restarts: Any, seed: Any, step_cap: Any, clamp: Any,
           line_search: Any, orientation: Any, orientation_weight: Any, orientation_tol: Any, secondary: Any,
           secondary_weight: Any, secondary_iters: Any, posture: Any, singular_tol: Any, stall_window: Any,
           stall_rtol: Any, stall_qtol: Any, fast: Any, options: dict[str, Any], time_limit: Any) -> Options:
    params = method_options(method, options)
    pose = orientation is not None
    if max_iter is None:
        max_iter = DEFAULT_MAX_ITER * (4 if pose else 1)
    if restarts is None:
        restarts = POSE_RESTARTS if pose else DEFAULT_RESTARTS
    if secondary is not None and secondary not in redundancy.OBJECTIVES:
        raise ArmikError(f"unknown secondary objective {secondary!r}; choose one of: "
                         f"{', '.join(redundancy.OBJECTIVES)}")
    if posture is not None and secondary != "posture":
        raise ArmikError(f"posture= is the posture that secondary='posture' pulls toward; with secondary="
                         f"{secondary!r} it would do nothing: give secondary='posture' too")
    if pose and method == "sdls":
        params["effectors"] = 2  # position and rotation rows are two "end effectors" for SDLS
    return Options(
        method=method, params=params, tol=nonneg("tol", tol, positive=True),
        max_iter=whole("max_iter", max_iter, 1, MAX_ITER_CEILING), limits=flag("limits", limits),
        restarts=whole("restarts", restarts, 0), seed=whole("seed", seed, 0),
        step_cap=None if step_cap is None else nonneg("step_cap", step_cap, positive=True),
        clamp=None if clamp is None else nonneg("clamp", clamp, positive=True),
        line_search=flag("line_search", line_search), pose=pose,
        orientation_weight=nonneg("orientation_weight", orientation_weight, positive=True),
        orientation_tol=nonneg("orientation_tol", orientation_tol, positive=True), secondary=secondary,
        secondary_weight=nonneg("secondary_weight", secondary_weight),
        secondary_iters=whole("secondary_iters", secondary_iters, 0), posture=posture,
        singular_tol=SINGULAR_TOL if singular_tol is None else nonneg("singular_tol", singular_tol),
        stall_window=whole("stall_window", stall_window, 1, 10**6), stall_rtol=nonneg("stall_rtol", stall_rtol),
        stall_qtol=nonneg("stall_qtol", stall_qtol), fast=flag("fast", fast),
        time_limit=None if time_limit is None else nonneg("time_limit", time_limit, positive=True))
