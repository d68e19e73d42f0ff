"""mink as the reference solver: `armik.solve(arm, target, method="mink")`.

One iteration: mink's `solve_ik` builds and solves the quadratic program

    min_Δq ½‖W_f (J_f Δq + e_f)‖² + ½‖w_p (Δq + (q − q_home))‖² + ½ (d + μ) ‖Δq‖²
    s.t.   0.95 (q_min − q) ≤ Δq ≤ 0.95 (q_max − q)   (ConfigurationLimit: a step closes ≤ 95 % of the gap)
           Δq_j = 0 for every dof not in `arm.joint_names` (DofFreezingTask as an equality constraint)

with daqp (primal tolerance `DAQP_SETTINGS`), and `integrate_inplace` applies Δq = v·dt. On a model
with joint couplings (`armik.couplings`) the coupled joints are free in the QP and mink's
`EqualityConstraintTask` on the coupling equalities is a QP equality (J_eq Δq = −r_eq), so mink moves
them with their drivers to first order; after each step armik puts them exactly on their polynomials,
as its own loops do, so both sides solve the same reduced problem. The
FrameTask on the endpoint site (e_f: the SE(3) error of the site, position cost W_f, orientation
cost only when an orientation is asked for) is the task; the PostureTask toward `q_home` (cost w_p,
small) resolves the redundancy; d is the global Levenberg-Marquardt `damping`, μ = `lm_damping`·
‖W_f e_f‖² the FrameTask's own.

Position-only targets: the FrameTask's target orientation is set to the site's current orientation
before every step, so that its error is exactly the position error (in the site frame) and the
SE(3) logarithm never wraps at a 180° orientation difference. On a planar arm the error and the
Jacobian have no z part, so the same task is the 2-D (x, y) task.

Defaults (measured with `armik.compare`, 500 random reachable targets per arm, from q_home):
- `damping` 1e-3 (the value mink's examples use in their convergence loops). With mink's own
  default 1e-12 the posture task makes a nearly full Gauss-Newton step toward q_home in the null
  space on every iteration (its curvature there is only w_p²), which 2-cycles: 91 % (planar) and
  76 % (human) converged, against 99.6 % and 94 % with 1e-3.
- `posture_cost` 1e-3: small enough not to bias the answer; 1e-2 pulls the endpoint ~3e-4 m off the
  target (beyond tol), so only 9 % (planar) and 1 % (human) converged. 1e-4 and 0 converge as
  often as 1e-3 on reachable targets, but 0 leaves a stretched start stuck (Jᵀe = 0: singular).
- `lm_damping` 0 (FrameTask's default). 1.0 stops mink's thrashing at unreachable targets (it then
  ends at the closest point: 100 % planar, 75 % human, against 0 % with 0), but it also damps the
  posture task's pull out of a stretched start, which then stays stuck (singular) more often.
- `dt` 1 s (Δq = v·dt: without velocity limits dt cancels), `position_cost` 1, `orientation_cost`
  1 (with `orientation` only).

The loop, its stall test and its statuses are armik's (see `armik.solve`): the same tolerance,
step budget, history rows (row 0 = q0, then one row per step; `sigma_min` and `manipulability` of
armik's position Jacobian), and the same rules: converged (error ≤ tol), unreachable (stalled with
the target beyond `max_reach`, or stalled within reach without a singularity: pinned at the joint
limits or in a local minimum), singular (stalled at σ_min/σ_max < `singular_tol`),
max_iter. mink has no restarts (`restarts` = 0, `attempt` = 0) and no line search: it returns its
last iterate, which for an unreachable target may be worse than the best one it passed.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any

import mink
import mujoco
import numpy as np

from armik import constraints, interrupts
from armik.arm import Arm
from armik.errors import ArmikError
from armik.ik import rules
from armik.ik.options import (
    DEFAULT_MAX_ITER,
    ORIENTATION_WEIGHT,
    STALL_QTOL,
    STALL_RTOL,
    STALL_WINDOW,
    as_quat,
    nonneg,
    whole,
)
from armik.ik.reference import Task, probe_gain
from armik.ik.result import STATUSES, History, IKResult, Status, make_result, row_width

SOLVER = "daqp"
# daqp's default primal tolerance (1e-6) let a step overshoot a joint limit by up to 2e-7 rad
# (measured from a start at the elbow's limit); 1e-12 keeps every iterate within the ranges.
DAQP_SETTINGS: dict[str, float] = {"primal_tol": 1e-12}
_HINGE_SLIDE = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))

MINK_OPTIONS: dict[str, float] = {
    "damping": 1e-3,          # global Levenberg-Marquardt damping d of solve_ik (m²/rad²·cost²)
    "lm_damping": 0.0,        # FrameTask's error-scaled damping μ/‖W_f e_f‖² (unitless)
    "dt": 1.0,                # integration step (s); Δq = v·dt
    "posture_cost": 1e-3,     # PostureTask cost w_p (1/rad)
    "position_cost": 1.0,     # FrameTask position cost (1/m)
    "orientation_cost": 1.0,  # FrameTask orientation cost (1/rad), used only with `orientation`
}
"""mink's options that `solve(..., method="mink", **options)` passes through, with their defaults."""


_STALL_WINDOW, _STALL_RTOL, _STALL_QTOL = STALL_WINDOW, STALL_RTOL, STALL_QTOL
_ORIENTATION_WEIGHT = ORIENTATION_WEIGHT


@dataclass
class _MinkArm:
    """What mink needs per arm, built once: the Configuration, the joint limit and the frozen dofs."""

    configuration: mink.Configuration
    limit: mink.ConfigurationLimit
    posture: list[Any]  # armik's posture constraints (`PostureLimit`), when the arm has any
    freeze: list[Any]  # DofFreezingTask and the couplings' EqualityConstraintTask, as QP equalities
    frozen_limited: np.ndarray  # limited hinge and slide joints the IK must not move (joint ids)


_CACHE: weakref.WeakKeyDictionary[Arm, _MinkArm] = weakref.WeakKeyDictionary()


def mink_setup(arm: Arm) -> _MinkArm:
    """The arm's mink Configuration, ConfigurationLimit and DofFreezingTask (cached per Arm object)."""
    cached = _CACHE.get(arm)
    if cached is None:
        m = arm.model
        coupled = [c.dependent for c in arm.couplings.items]  # moved by the coupling equalities
        other = sorted(set(range(m.nv)) - {int(d) for d in arm.dof_adr} - {int(m.jnt_dofadr[j]) for j in coupled})
        arm_joints = {int(j) for j in arm.joint_ids} | set(coupled)
        frozen_limited = np.array([j for j in range(m.njnt) if j not in arm_joints and m.jnt_limited[j]
                                   and m.jnt_type[j] in _HINGE_SLIDE], dtype=int)
        freeze: list[Any] = [mink.DofFreezingTask(m, dof_indices=other)] if other else []
        if coupled:  # the same couplings as armik's: mink's own task for MuJoCo equalities, held exactly
            freeze.append(mink.EqualityConstraintTask(m, cost=1.0,
                                                      equalities=[c.eq for c in arm.couplings.items]))
        c = arm.constraints
        cached = _MinkArm(configuration=mink.Configuration(m), limit=mink.ConfigurationLimit(m),
                          posture=[PostureLimit(arm)] if c.coupled or c.has_body else [],
                          freeze=freeze, frozen_limited=frozen_limited)
        _CACHE[arm] = cached
    return cached


def mink_options(options: dict[str, Any], orientation: bool) -> dict[str, float]:
    """mink's options with defaults filled in; ArmikError for an unknown option or a bad value."""
    unknown = sorted(set(options) - set(MINK_OPTIONS))
    if unknown:
        raise ArmikError(f"unknown option(s) {', '.join(unknown)} for method 'mink'; its options: "
                         f"{', '.join(MINK_OPTIONS)}")
    if "orientation_cost" in options and not orientation:
        raise ArmikError("orientation_cost applies only with an orientation target (orientation=...)")
    params = {k: nonneg(k, v) for k, v in {**MINK_OPTIONS, **options}.items()}
    for k in ("dt", "position_cost"):
        if params[k] == 0:
            raise ArmikError(f"{k} must be positive, got {params[k]!r}")
    return params


def _qp_step(cfg: Any, tasks: list, dt: float, solve_kw: dict[str, Any]) -> np.ndarray:
    """mink.solve_ik with daqp: the velocity (rad/s per dof); a Ctrl-C that daqp turned into a
    ValueError, or into no solution (mink's NoSolutionFound, which `step` would take for a stall), is
    raised as the KeyboardInterrupt it was."""
    before = interrupts.mark()
    try:
        velocity = mink.solve_ik(cfg, tasks, dt, SOLVER, **solve_kw)
    except (ValueError, mink.exceptions.NoSolutionFound) as exc:
        if interrupts.since(before):
            raise KeyboardInterrupt("interrupted inside mink's QP solve") from exc
        raise
    interrupts.check(before)  # a Ctrl-C daqp swallowed whole
    return velocity


def solve_mink(arm: Arm, target: Any, q0: Any = None, tol: float = 1e-4, max_iter: int | None = None,
               orientation: Any = None, orientation_tol: float = 1e-3, singular_tol: float | None = None,
               _ignored: list[str] | None = None, **options: Any) -> IKResult:
    """Solve the IK with mink (see the module docstring); same arguments and result as `armik.solve`.

    Args:
        target: (3,) or (x, y) m; q0: (n,) rad within the ranges (default q_home); tol: m; max_iter: steps
        (default 500, 2000 with an orientation); orientation: a 3×3 rotation or quaternion (w, x, y, z),
        with orientation_tol rad; singular_tol: σ_min/σ_max (default 0.02); options: `MINK_OPTIONS`.
    Returns:
        An IKResult with method "mink" (no restarts).
    """
    if _ignored:
        raise ArmikError(f"option(s) {', '.join(_ignored)} apply to armik's methods, not to 'mink' (its options: "
                         f"{', '.join(MINK_OPTIONS)})")
    target = arm.check_target(target)
    q0 = arm.check_q(q0, "q0", within_limits=True)
    tol = nonneg("tol", tol, positive=True)
    quat = None if orientation is None else as_quat(orientation)
    max_iter = whole("max_iter", DEFAULT_MAX_ITER * (1 if quat is None else 4) if max_iter is None else max_iter, 1)
    singular_tol = rules.SINGULAR_TOL if singular_tol is None else nonneg("singular_tol", singular_tol)
    orientation_tol = nonneg("orientation_tol", orientation_tol, positive=True)
    params = mink_options(options, quat is not None)
    interrupts.install()
    run = _MinkRun(arm, target, quat, params)
    status, iterations, q = run.loop(q0, tol, orientation_tol, max_iter, singular_tol)
    rows = np.array(run.rows).reshape(-1, row_width(arm.n, arm.task_dims))
    n = arm.n
    depth = -arm.body_clearance(q, 1e-3)
    note = (f"ended {1e3 * depth:.1f} mm inside the body: mink's whole QP steps cross the body limit, which "
            "it meets only to first order" if depth > 0 else "")
    return make_result(status, q.copy(), float(rows[-1, n + 3]), iterations, "mink",
                       History.from_rows(rows, n, arm.task_dims, quat is not None), target, q0, tol, 0,
                       float(rows[-1, n + 4]) if quat is not None else None, arm.joint_names, arm.name, note,
                       arm.slides, quat)


class _MinkRun:
    """One mink solve: its tasks, the QP steps and armik's history rows and stall rules."""

    def __init__(self, arm: Arm, target: np.ndarray, quat: np.ndarray | None, params: dict[str, float]):
        self.arm, self.target, self.quat = arm, target, quat
        setup = mink_setup(arm)
        m = arm.model
        qpos = arm.data.qpos.copy()  # joints the IK does not move keep their values
        rng = m.jnt_range[setup.frozen_limited]
        held = qpos[m.jnt_qposadr[setup.frozen_limited]]
        if np.any((held < rng[:, 0]) | (held > rng[:, 1])):
            raise ArmikError("a joint the IK holds fixed is outside its range in arm.data.qpos; mink's "
                             "ConfigurationLimit cannot hold it there")
        arm.write_q(qpos, arm.q_home)
        self.posture = mink.PostureTask(m, cost=params["posture_cost"])
        self.posture.set_target(qpos)
        self.frame = mink.FrameTask(arm.site, "site", position_cost=params["position_cost"],
                                    orientation_cost=params["orientation_cost"] if quat is not None else 0.0,
                                    lm_damping=params["lm_damping"])
        if quat is not None:
            self.frame.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(wxyz=quat), target))
        self.qpos, self.cfg = qpos, setup.configuration
        self.dt = params["dt"]
        self.solve_kw = dict(damping=params["damping"], limits=[setup.limit, *setup.posture],
                             constraints=setup.freeze or None, **DAQP_SETTINGS)
        self.task = Task(arm, target, quat, _ORIENTATION_WEIGHT)
        self.rows: list[np.ndarray] = []

    def record(self, q: np.ndarray) -> tuple[float, float, float]:
        """Append a history row for q; returns (merit, position error m, rotation error rad)."""
        self.arm.set_q(q)
        _, merit, pos, rot = self.task.error()
        Jp = self.task.jacobian()[: self.arm.task_dims]
        self.rows.append(np.concatenate([q, self.arm.endpoint(), [pos, rot, 0.0], Jp.reshape(-1)]))
        return merit, pos, rot

    def step(self, q: np.ndarray) -> np.ndarray:
        """mink's next posture from q (clipped into the ranges: daqp meets them to its tolerance)."""
        if self.quat is None:  # the target orientation follows the site: the error is the position error
            site_xmat = self.cfg.data.site_xmat[self.arm.site_id]
            self.frame.set_target(mink.SE3.from_rotation_and_translation(
                mink.SO3.from_matrix(site_xmat.reshape(3, 3)), self.target))
        try:
            v = _qp_step(self.cfg, [self.frame, self.posture], self.dt, self.solve_kw)
        except mink.exceptions.NoSolutionFound:  # its limits leave no step (e.g. pressed into the body): a stall
            return q
        self.cfg.integrate_inplace(v, self.dt)
        q = np.empty(self.arm.n)  # into the ranges, coupled ones too (a linearised bound is met to first order)
        constraints.clip_posture(self.cfg.data.qpos[self.arm.qpos_adr], self.arm.lower, self.arm.upper,
                                 self.arm.constraints.table, q)
        if len(self.arm.couplings):  # the QP meets the couplings to first order: put the dependents on them
            self.qpos[:] = self.cfg.data.qpos
            self.arm.write_q(self.qpos, q)
            self.cfg.update(self.qpos)
        return q

    def probe_gain(self, q: np.ndarray) -> float:
        """`armik.ik.reference.probe_gain` at q, with mink's ranges (its joint ranges and the coupled
        ones) and the arm's body, as its loop's stall rules see them."""
        arm, table, last = self.arm, self.arm.constraints.table, [q]

        def evaluate(p: np.ndarray) -> tuple[np.ndarray, float, float, float]:
            arm.set_q(p)
            last[0] = p
            return self.task.error()

        def clip(p: np.ndarray) -> np.ndarray:
            out = np.empty(p.size)
            constraints.clip_posture(p, arm.lower, arm.upper, table, out)
            return out

        def gradient_at(J: np.ndarray, e: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return arm.lower, arm.upper, J.T @ e

        def clearance(limit: float = -math.inf) -> float:  # the least distance: below any limit it is under
            return arm.body_clearance(last[0], arm.constraints.margin + constraints.BODY_ZONE_M)

        gain = probe_gain(q, evaluate, self.task.jacobian, gradient_at, clip, clearance, arm.constraints.margin)
        arm.set_q(q)  # the data back at the returned posture
        return gain

    def loop(self, q0: np.ndarray, tol: float, orientation_tol: float, max_iter: int, singular_tol: float
             ) -> tuple[Status, int, np.ndarray]:
        """Steps until converged, out of budget or stalled (armik's rules); (status, iterations, q)."""
        arm = self.arm
        arm.write_q(self.qpos, q0)
        self.cfg.update(self.qpos)
        beyond, floor = arm.reach_floor(self.target)  # mink keeps the joint ranges
        size = rules.ring_size(_STALL_WINDOW)
        merits, steps, revs = np.empty(size), np.zeros(size), np.zeros(size, dtype=np.int64)
        q = q0.copy()
        merit, pos, rot = self.record(q)
        merits[0], k, iterations, prev = merit, 1, 0, None

        def done() -> bool:
            return pos <= tol and (self.quat is None or rot <= orientation_tol)

        while not done():
            if iterations >= max_iter:
                return STATUSES[rules.out_of_budget(rules.S_MAX_ITER, beyond, pos - floor, tol)], iterations, q
            q_new = self.step(q)
            dq = q_new - q
            stalled = not np.any(dq)  # e.g. Jᵀe = 0 at a stretched arm with nothing else pulling
            if not stalled:
                reversed_ = prev is not None and rules.is_reversal(float(dq @ prev), float(np.linalg.norm(dq)),
                                                                   float(np.linalg.norm(prev)), True)
                q, prev = q_new, dq
                iterations += 1
                merit, pos, rot = self.record(q)
                merits[k % size], steps[k % size], revs[k % size] = merit, float(np.max(np.abs(dq))), int(reversed_)
                k += 1
                stalled = rules.stalled(merits, steps, revs, k, _STALL_WINDOW, _STALL_RTOL, _STALL_QTOL, 0.0, tol,
                                        math.inf) \
                    and not done()
            if stalled:  # armik's rules, on the last iterate
                if beyond and rules.at_floor(pos - floor, tol, tol):
                    return Status.UNREACHABLE, iterations, q
                arm.set_q(q)  # the whole task's J and e (with the rotation rows of a pose), as armik's loops
                J, e = self.task.jacobian(), self.task.error()[0]
                s = np.linalg.svd(J[: arm.task_dims], compute_uv=False)
                faces = rules.facing(arm.endpoint(), self.target, arm.base, arm.max_reach, arm.task_dims)
                code = rules.final_status(J, s, e, q, arm.lower, arm.upper, J.T @ e, beyond, pos - floor, tol,
                                          singular_tol, faces)
                if rules.probe_applies(code, True, beyond, arm.endpoint(), arm.base, arm.max_reach, arm.task_dims):
                    code = rules.probed_status(code, self.probe_gain(q), tol)
                return STATUSES[code], iterations, q
        return Status.CONVERGED, iterations, q


__all__ = ["MINK_OPTIONS", "SOLVER", "mink_options", "mink_setup", "solve_mink"]


class PostureLimit(mink.Limit):
    """armik's posture constraints as one mink limit (`armik.constraints`), so the comparison is fair:
    the coupled ranges, linearised at q (q_j + Δq_j ≤ hi_j(q_d) + hi_j'(q_d) Δq_d and the same below,
    closing at most `gain` of the gap per step, as mink's ConfigurationLimit), and each near arm-body
    pair kept the margin away (d + ∇d·Δq ≥ margin, with mink's CollisionAvoidanceLimit's gain; armik's
    own pairs: mink's limit skips a body's geoms against its parent's, the upper arm against the torso).

    Args:
        arm: the arm whose constraints to enforce; gain: the share of each gap a step may close.
    """

    def __init__(self, arm: Arm, gain: float = 0.95):
        self.arm, self.gain = arm, gain
        self.rules = _range_rules(arm.constraints.table)

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        """G Δq ≤ h over the model's dofs at the configuration (`mink.Limit`)."""
        del dt
        arm, nv = self.arm, self.arm.model.nv
        q = configuration.q[arm.qpos_adr]
        G_rows, h = [], []
        for j, d, xs, lows, highs in self.rules:
            for ys, sign in ((highs, 1.0), (lows, -1.0)):
                bound, slope = float(np.interp(q[d], xs, ys)), _slope(q[d], xs, ys)
                row = np.zeros(nv)
                row[arm.dof_adr[j]] += sign
                row[arm.dof_adr[d]] -= sign * slope
                G_rows.append(row)
                h.append(self.gain * sign * (bound - q[j]))
        G_body, h_body = self._body(configuration)
        if not G_rows and not len(h_body):
            return mink.Constraint()
        G = np.vstack([*G_rows, G_body]) if G_rows else G_body
        return mink.Constraint(G=G, h=np.concatenate([h, h_body]))

    def _body(self, configuration: mink.Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Rows −∇d Δq ≤ gain (d − margin) for the pairs within margin + BODY_ZONE_M (≤ 0 inside the margin:
        no deeper, as mink's CollisionAvoidanceLimit with bound_relaxation 0)."""
        arm, m, data = self.arm, self.arm.model, configuration.data
        c, nv = arm.constraints, m.nv
        reach, ft, normal = c.margin + MINK_BODY_ZONE_M, np.zeros(6), np.zeros(3)
        rows, h, jacp, grad = [], [], np.zeros((3, nv)), np.empty(arm.n)
        for a, b in c.pairs[constraints.overlapping(m, data, c.pairs, reach, c.shapes)]:  # a broad phase, as mink's
            dist = mujoco.mj_geomDistance(m, data, int(a), int(b), reach, ft)
            if dist >= reach or not constraints.pair_normal(ft, dist, normal):
                continue
            mujoco.mj_jac(m, data, jacp, None, ft[:3].copy(), int(m.geom_bodyid[a]))
            constraints.distance_gradient(normal, jacp.reshape(-1), nv, arm.dof_adr, grad)
            row = np.zeros(nv)
            row[arm.dof_adr] = -grad
            rows.append(row)
            h.append(_BODY_GAIN * (dist - c.margin) if dist > c.margin else 0.0)  # inside: no deeper (as mink's)
        return np.array(rows).reshape(-1, nv), np.array(h)


_BODY_GAIN = 0.85
"""mink's CollisionAvoidanceLimit default gain."""
MINK_BODY_ZONE_M = 0.1
"""How far beyond the margin (m) a pair enters mink's QP. mink takes whole QP steps (no line search), a
few centimetres at a time near the body: with armik's 2 cm zone it stepped through the forearm's
clearance into the chest."""


def _range_rules(table: np.ndarray) -> list[tuple[int, int, np.ndarray, np.ndarray, np.ndarray]]:
    """The coupled-range table (`armik.constraints`) as (joint, driver, x, low, high) rows."""
    out, k = [], 0
    while k < table.size:
        j, d, K = int(table[k]), int(table[k + 1]), int(table[k + 2])
        out.append((j, d, table[k + 3:k + 3 + K], table[k + 3 + K:k + 3 + 2 * K], table[k + 3 + 2 * K:k + 3 + 3 * K]))
        k += 3 + 3 * K
    return out


def _slope(x: float, xs: np.ndarray, ys: np.ndarray) -> float:
    """The slope of the piecewise-linear ys(xs) at x (0 outside the breakpoints, where it is held)."""
    if x <= xs[0] or x >= xs[-1]:
        return 0.0
    i = int(np.searchsorted(xs, x))
    return float((ys[i] - ys[i - 1]) / (xs[i] - xs[i - 1]))
