"""The reference loop: the lecture's algorithm in numpy, for every task and method (`solve(...,
fast=False)`), and the oracle the compiled loop (`armik.ik.compiled`) is tested against.

One iteration (Laczkó & Tibold; Buss 2004): J = the task Jacobian at θ (MuJoCo's `mj_jacSite`);
Δe = target − endpoint (and the weighted rotation error), clamped; Δθ = inverse(J) Δe for the chosen
method, with joints pinned at a limit dropped from J; plus, with a secondary objective, its null-space
step; capped at the step bound; θ ← clip(θ + Δθ) if the line search accepts it; forward kinematics;
repeat. Every decision is a rule of `armik.ik.rules`, the same functions the compiled loop calls.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from armik import constraints
from armik.arm import Arm
from armik.ik import redundancy, rules
from armik.ik.methods import METHOD_INFO
from armik.ik.options import Options

Meta = tuple[int, int, int, float, float]  # status code, iterations, restarts, error m, rotation error rad


class Task:
    """Error and Jacobian of the task at the arm's current posture: position rows, then the rotation
    rows weighted by `weight` (m/rad) when there is a target orientation `quat` (w, x, y, z)."""

    def __init__(self, arm: Arm, target: np.ndarray, quat: np.ndarray | None, weight: float):
        self.arm, self.target, self.quat, self.weight = arm, target, quat, weight
        self.rows = arm.task_dims + (0 if quat is None else 3)
        self._cur, self._neg, self._dq, self._rot = np.empty(4), np.empty(4), np.empty(4), np.empty(3)

    def error(self) -> tuple[np.ndarray, float, float, float]:
        """(e, merit = ‖e‖, position error m, rotation error rad) at the posture last set."""
        td = self.arm.task_dims
        e = self.target[:td] - self.arm.endpoint()[:td]
        pos = float(np.linalg.norm(e))
        if self.quat is None:
            return e, pos, pos, 0.0
        # The rotation error as a world-frame rotation vector: q_err = q_target · q_current⁻¹.
        mujoco.mju_mat2Quat(self._cur, self.arm.data.site_xmat[self.arm.site_id])
        mujoco.mju_negQuat(self._neg, self._cur)
        mujoco.mju_mulQuat(self._dq, self.quat, self._neg)
        mujoco.mju_quat2Vel(self._rot, self._dq, 1.0)
        e = np.concatenate([e, self.weight * self._rot])
        return e, float(np.linalg.norm(e)), pos, float(np.linalg.norm(self._rot))

    def jacobian(self) -> np.ndarray:
        """The task J (rows, n) m/rad at the posture last set (the position rows first)."""
        jp, jr = self.arm.jacobian_full()
        jp = jp[: self.arm.task_dims]
        return jp.copy() if self.quat is None else np.vstack([jp, self.weight * jr])


def clamped_step(inverse, J: np.ndarray, e: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The inverse's step with joints pinned at a limit (and pushed outward) dropped from J, one at a
    time (`rules.pushed_hardest`): clipping alone leaves the other joints solving for a motion the
    pinned joint cannot make (Baerlocher & Boulic 2004). lo, hi: the bounds at q (rad, coupled ranges
    included). Returns (Δθ rad, free-joint mask)."""
    free = np.ones(q.size, dtype=bool)
    dq = inverse(J, e)
    for _ in range(q.size if np.any((q <= lo) | (q >= hi)) else 0):
        worst = rules.pushed_hardest(free, q, lo, hi, dq)
        if worst < 0:
            break
        free[worst] = False
        dq = inverse(J * free, e)
    return np.where(free, dq, 0.0), free


def probe_gain(q: np.ndarray, evaluate: Callable[..., Any], jacobian: Callable[[], np.ndarray],
               gradient_at: Callable[..., Any], clip: Callable[[np.ndarray], np.ndarray],
               clearance: Callable[..., float], margin: float) -> float:
    """How much less error (m) than at q a closest-point probe finds: each free joint alone moved both ways
    by each of `rules.PROBE_STEPS`, and a projected gradient descent of up to `rules.PROBE_DESCENT` steps
    (`rules.probe_step`, `rules.probe_accepts`); within the ranges, a posture counted only where it keeps clear of
    the body as the line search's. The compiled twin is `armik.ik.compiled._probe_gain`.

    Args:
        q: the posture (n,) rad; evaluate(q) -> (e, merit m, ...) with the arm set there; jacobian() -> the
        task J there; gradient_at(J, e, q) -> (lo, hi, g); clip(q) -> q in the ranges; clearance(limit) -> the
        least arm-body distance (m) at the posture last set (`Loop.clearance`); margin: the body margin, m.
    Returns:
        The largest decrease of the error found, m (≥ 0); inf where q is too far from stationary to be a
        closest point (`rules.probe_from`).
    """
    e, merit = evaluate(q)[:2]
    J = jacobian()
    lo, hi, g = gradient_at(J, e, q)
    D = np.empty((1 + 2 * q.size, q.size))
    k = rules.probe_from(J, e, q, lo, hi, g, D)
    if k == 0:
        return math.inf
    clear, best = clearance(), merit
    limit = constraints.clear_limit(clear, margin)
    for d in D[1:k]:
        for step in rules.PROBE_STEPS:
            merit_try = evaluate(clip(q + step * d))[1]
            if merit_try < best and constraints.clear_enough(clearance(limit), clear, margin):
                best = merit_try
    p, merit_p = q, merit
    for _ in range(rules.PROBE_DESCENT):
        alpha = rules.probe_step(J, e, D[0])
        for _ in range(rules.PROBE_HALVINGS + 1):
            p_try = clip(p + alpha * D[0])
            e_try, merit_try = evaluate(p_try)[:2]
            if rules.probe_accepts(merit_p, merit_try, float(g @ (p_try - p))) \
                    and constraints.clear_enough(clearance(limit), clear, margin):
                break
            alpha *= 0.5
        else:
            break
        p, e, merit_p = p_try, e_try, merit_try
        J = jacobian()
        lo, hi, g = gradient_at(J, e, p)
        rules.probe_directions(g, p, lo, hi, D)
    return merit - min(best, merit_p)


class Loop:
    """One solve in numpy: attempts, restarts and the history rows (see `armik.ik.result.ROW_LAYOUT`)."""

    def __init__(self, arm: Arm, target: np.ndarray, opts: Options, lo: np.ndarray, hi: np.ndarray,
                 posture: np.ndarray, table: np.ndarray, clamp: float, quat: np.ndarray | None):
        self.arm, self.opts, self.lo, self.hi, self.posture, self.table = arm, opts, lo, hi, posture, table
        self.task = Task(arm, target, quat, opts.orientation_weight)
        self.target, self.clamp = target, clamp
        self.ranges = arm.constraints.table if opts.limits else np.zeros(0)  # as compiled.ranges_of
        self.pairs = arm.constraints.pairs if opts.limits else np.zeros((0, 2), dtype=np.int64)
        self.margin = arm.constraints.margin
        info = METHOD_INFO[opts.method]
        self.info = info
        self.inverse = (lambda J, e: info.inverse(J, e, **opts.params)) if opts.params else info.inverse
        self.beyond, self.floor = arm.reach_floor(target, opts.limits)
        self.deadline = math.inf  # s on time.monotonic()'s clock; `run` sets it from opts.time_limit
        self.rows: list[np.ndarray] = []
        self.iterations, self.attempt, self.best, self.best_row = 0, 0, math.inf, 0

    def clip(self, q: np.ndarray) -> np.ndarray:
        """q clipped into the joint ranges and the coupled ranges (`constraints.clip_posture`)."""
        out = np.empty(q.size)
        constraints.clip_posture(q, self.lo, self.hi, self.ranges, out)
        return out

    def bounds_at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The joints' bounds (rad) at q, coupled ranges included (`constraints.range_bounds`)."""
        if not self.ranges.size:
            return self.lo, self.hi
        lo, hi = np.empty(q.size), np.empty(q.size)
        constraints.range_bounds(q, self.lo, self.hi, self.ranges, lo, hi)
        return lo, hi

    def gradient_at(self, Jp: np.ndarray, e: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lo, hi, g) at q for the stationarity test: the bounds there and Jᵀe carried along the coupled
        ranges (`constraints.reduced_gradient`)."""
        lo, hi = self.bounds_at(q)
        g = np.empty(q.size)
        constraints.reduced_gradient(Jp, e, q, lo, hi, self.ranges, g)
        return lo, hi, g

    def task_at(self, q: np.ndarray, Jp: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(J, e) of the whole task at q for `rules.final_status`: the position rows' (Jp, e) or, for a
        pose, with the weighted rotation rows (evaluated again: the history keeps the position rows only)."""
        if self.task.quat is None:
            return Jp, e
        e = self.evaluate(q)[0]
        return self.task.jacobian(), e

    def clearance(self, limit: float = -math.inf) -> float:
        """The least arm-body distance (m) at the posture last set, looked for up to margin +
        `constraints.BODY_ZONE_M` (as far as `body_rows` looks: the compiled loop reuses these distances);
        a value below `limit` (m) as soon as a pair is found nearer (`constraints.clearance`)."""
        if not len(self.pairs):
            return math.inf
        return constraints.clearance(self.arm.model, self.arm.data, self.pairs,
                                     self.margin + constraints.BODY_ZONE_M, self.arm.constraints.shapes,
                                     limit=limit)[0]

    def body_rows(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(G (k, n) m/rad, d (k,) m, least m): the distance gradients and distances of the pairs within
        margin + `constraints.BODY_ZONE_M` at the posture last set (`constraints.keep_clear`), and the least
        distance (capped there): the clearance the line search starts from."""
        m, d = self.arm.model, self.arm.data
        reach, ft, normal, rows, dists = self.margin + constraints.BODY_ZONE_M, np.zeros(6), np.zeros(3), [], []
        least = reach
        jacp = np.zeros((3, m.nv))
        mujoco.mj_comPos(m, d)
        for a, b in self.pairs[constraints.overlapping(m, d, self.pairs, reach, self.arm.constraints.shapes)]:
            dist = mujoco.mj_geomDistance(m, d, int(a), int(b), reach, ft)
            least = min(least, dist)
            if dist >= reach or not constraints.pair_normal(ft, dist, normal):
                continue
            mujoco.mj_jac(m, d, jacp, None, ft[:3].copy(), int(m.geom_bodyid[a]))
            if len(self.arm.couplings):
                self.arm.couplings.chain_rule(d.qpos, jacp)
            rows.append(np.empty(self.arm.n))
            constraints.distance_gradient(normal, jacp.reshape(-1), m.nv, self.arm.dof_adr, rows[-1])
            dists.append(dist)
        return np.array(rows).reshape(-1, self.arm.n), np.array(dists), least

    def done(self, pos: float, rot: float) -> bool:
        return pos <= self.opts.tol and (not self.opts.pose or rot <= self.opts.orientation_tol)

    def evaluate(self, q: np.ndarray) -> tuple[np.ndarray, float, float, float]:
        self.arm.set_q(q)
        return self.task.error()

    def keep(self, q: np.ndarray, pos: float, rot: float, merit: float) -> np.ndarray:
        """Record the posture last evaluated as a history row; returns its task J."""
        J = self.task.jacobian()
        Jp = J[: self.arm.task_dims]
        self.rows.append(np.concatenate([q, self.arm.endpoint(), [pos, rot, self.attempt], Jp.reshape(-1)]))
        if rules.improves(merit, self.best):
            self.best, self.best_row = merit, len(self.rows) - 1
        return J

    def step_inverse(self, boost: float):
        """The method's inverse with its damping raised `boost`-fold by the reversal guard."""
        name = self.info.damping_option
        if boost == 1.0 or name is None:
            return self.inverse
        params = {**self.opts.params, name: max(self.opts.params[name], 1e-3 * self.arm.length_scale) * boost}
        return lambda J, e: self.info.inverse(J, e, **params)

    def direction(self, q: np.ndarray, e: np.ndarray, merit: float, J: np.ndarray, boost: float, trust: float,
                  polished: int) -> tuple[np.ndarray, bool, float]:
        """The step before the line search, capped at `trust` rad, whether the secondary objective has
        settled (its null-space step negligible), and the least arm-body distance at q (m; inf: no body)."""
        e_step = e * (self.clamp / merit) if merit > self.clamp else e  # Buss's target clamping
        G, dists, clear = self.body_rows() if len(self.pairs) else (np.zeros((0, q.size)), np.zeros(0), math.inf)
        dq, free = clamped_step(self.step_inverse(boost), J, e_step, q, *self.bounds_at(q))
        settled = False
        if self.opts.secondary_code:
            d = redundancy.objective_direction(self.opts.secondary or "", q, self.arm.lower, self.arm.upper,
                                               self.posture,
                                               lambda qq: self.arm.jacobian(np.clip(qq, self.lo, self.hi)))
            if self.opts.secondary == "manipulability":
                self.arm.set_q(q)  # the finite differences moved the arm
            # exactly 0 on the dropped joints, as in the compiled step: the SVD of J·free leaves ~1e-17 there,
            # which moves a joint pinned at its limit one rounding inside it, where it is no longer dropped
            dq_null = self.opts.secondary_weight * np.where(free, redundancy.null_space_step(J * free, d * free), 0.0)
            settled = polished > 0 and float(np.max(np.abs(dq_null))) < rules.SETTLED
            dq = dq + dq_null
        if len(dists):
            dq = dq.copy()
            constraints.keep_clear(dq, G, dists, len(dists), self.margin, J)
        peak = float(np.max(np.abs(dq)))
        return (dq * (trust / peak) if peak > trust else dq), settled, clear

    def line_search(self, q: np.ndarray, dq: np.ndarray, merit: float, e: np.ndarray, J: np.ndarray,
                    polished: int, clear: float = math.inf) -> tuple[np.ndarray, tuple | None]:
        """Halve dq until the step is accepted (with a body: `constraints.clear_enough` from the clearance
        `clear` m at q); returns (dq, (q, e, merit, pos, rot) there) or (dq, None)."""
        armijo = rules.ARMIJO * max(float(e @ (J @ dq)), 0.0)
        for _ in range(rules.HALVINGS + 1):
            q_try = self.clip(q + dq)
            e_try, merit_try, pos_try, rot_try = self.evaluate(q_try)
            ok = (self.done(pos_try, rot_try) if polished
                  else rules.accepts(merit, merit_try, armijo, self.opts.line_search))
            ok = ok and constraints.clear_enough(self.clearance(constraints.clear_limit(clear, self.margin)), clear,
                                                 self.margin)
            if ok:
                return dq, (q_try, e_try, merit_try, pos_try, rot_try)
            dq, armijo = 0.5 * dq, 0.5 * armijo
        self.arm.set_q(q)
        return dq, None

    def run_attempt(self, q: np.ndarray) -> int:
        """One attempt from q; returns its outcome code (`rules.CONVERGED` ...)."""
        opts, w = self.opts, self.opts.stall_window
        size = rules.ring_size(w)
        merits, steps, revs = np.empty(size), np.zeros(size), np.zeros(size, dtype=np.int64)
        q = self.clip(q) if self.ranges.size else q
        e, merit, pos, rot = self.evaluate(q)
        J = self.keep(q, pos, rot, merit)
        merits[0], k = merit, 1
        trust, boost, prev, polished, settled = opts.cap, 1.0, None, 0, False
        while True:
            done = self.done(pos, rot)
            closest = rules.closest_tolerance(opts.tol, self.arm.reach(opts.limits))
            if self.beyond and rules.at_floor(pos - self.floor, closest, opts.tol) and not done:
                return rules.CLOSEST
            if done:
                if not opts.secondary_code or polished >= opts.secondary_iters or settled \
                        or self.iterations >= opts.max_iter:
                    return rules.CONVERGED
                polished += 1
            if self.iterations >= opts.max_iter:
                return rules.MAX_ITER
            if self.deadline < math.inf and time.monotonic() > self.deadline:
                return rules.TIME_LIMIT
            dq, settled, clear = self.direction(q, e, merit, J, boost, trust, polished)
            trial = None
            if np.any(dq):
                dq, trial = self.line_search(q, dq, merit, e, J, polished, clear)
            if trial is not None:
                peak = float(np.max(np.abs(dq)))
                reversed_ = prev is not None and rules.is_reversal(float(dq @ prev), float(np.linalg.norm(dq)),
                                                                   float(np.linalg.norm(prev)), True)
                boost, trust = rules.guard(reversed_, self.info.damping_option is not None, boost, trust, peak,
                                           opts.cap)
                prev, (q, e, merit, pos, rot) = dq, trial
                self.iterations += 1
                J = self.keep(q, pos, rot, merit)
                merits[k % size], steps[k % size], revs[k % size] = merit, peak, int(reversed_)
                k += 1
            stalled = trial is None or rules.stalled(merits, steps, revs, k, w, opts.stall_rtol, opts.stall_qtol,
                                                     self.floor, opts.tol, opts.max_iter - self.iterations)
            if stalled and polished:
                return rules.CONVERGED
            if stalled and not self.done(pos, rot):
                return rules.STALLED

    def probe_gain(self, q: np.ndarray) -> float:
        """`probe_gain` at q with this loop's kinematics, ranges and body."""
        return probe_gain(q, self.evaluate, self.task.jacobian, self.gradient_at, self.clip, self.clearance,
                          self.margin)

    def run(self, q0: np.ndarray) -> int:
        """Every attempt (restarts from the table), then the status code at the returned posture."""
        opts, n, td = self.opts, self.arm.n, self.arm.task_dims
        q, status = q0, -1
        self.deadline = math.inf if opts.time_limit is None else time.monotonic() + opts.time_limit
        while True:
            code = self.run_attempt(q)
            if code != rules.STALLED:
                status = {rules.CONVERGED: rules.S_CONVERGED, rules.MAX_ITER: rules.S_MAX_ITER,
                          rules.TIME_LIMIT: rules.S_TIME_LIMIT}.get(code, rules.S_UNREACHABLE)
                break
            row = self.rows[-1]
            Jp, e = row[n + 6:].reshape(td, n), self.target[:td] - row[n:n + td]
            at_stationary = self.beyond and rules.stationary(Jp, e, row[:n], *self.gradient_at(Jp, e, row[:n]))
            singular = self.beyond and not at_stationary and rules.is_singular(
                np.linalg.svd(Jp, compute_uv=False), td, n, opts.singular_tol)
            extended = rules.extension_toward(row[n:n + 3], self.target, self.arm.base, self.arm.reach(opts.limits),
                                              td)
            decision = rules.after_stall(self.beyond, row[n + 3] - self.floor, opts.tol, at_stationary, singular,
                                         extended, self.attempt, len(self.table), self.iterations, opts.max_iter)
            if decision == rules.UNREACHABLE:
                status = rules.S_UNREACHABLE
                break
            if decision == rules.GIVE_UP:
                break
            self.attempt += 1
            q = self.clip(self.table[self.attempt - 1])
        stalled = status < 0  # every attempt stalled: the status is decided at the best posture
        best = rules.returns_best(self.best, self.best_row, len(self.rows) - 1)
        if status < 0 or (status != rules.S_CONVERGED and best):
            if best:  # return the best posture: the history's last row repeats it
                self.rows.append(self.rows[self.best_row].copy())
            if status < 0:
                row = self.rows[-1]
                Jp, e = row[n + 6:].reshape(td, n), self.target[:td] - row[n:n + td]
                s = np.linalg.svd(Jp, compute_uv=False)
                J, e = self.task_at(row[:n], Jp, e)
                faces = rules.facing(row[n:n + 3], self.target, self.arm.base, self.arm.reach(opts.limits), td)
                status = rules.final_status(J, s, e, row[:n], *self.gradient_at(J, e, row[:n]), self.beyond,
                                            row[n + 3] - self.floor, opts.tol, opts.singular_tol, faces)
        status = rules.out_of_budget(status, self.beyond, self.rows[-1][n + 3] - self.floor, opts.tol)
        if rules.probe_applies(status, stalled, self.beyond, self.rows[-1][n:n + 3], self.arm.base,
                               self.arm.reach(opts.limits), td):
            status = rules.probed_status(status, self.probe_gain(self.rows[-1][:n].copy()), opts.tol)
        self.arm.set_q(self.rows[-1][:n])  # leave the data at the returned posture
        return status


def solve(arm: Arm, target: np.ndarray, q0: np.ndarray, opts: Options, lo: np.ndarray, hi: np.ndarray,
          posture: np.ndarray, table: np.ndarray, clamp: float, quat: np.ndarray | None = None
          ) -> tuple[np.ndarray, np.ndarray]:
    """Solve one target with the reference loop.

    Args:
        arm; target (3,) m; q0 (n,) rad; opts: checked options; lo, hi: clip bounds (rad); posture: the
        secondary objective's reference (rad); table: restart postures (restarts, n) rad; clamp: m;
        quat: the target orientation (w, x, y, z) of a pose task.
    Returns:
        (meta (1, 7) as `armik.ik.compiled.run`'s, the history block (rows, width)).
    """
    loop = Loop(arm, target, opts, lo, hi, posture, table, clamp, quat)
    status = loop.run(np.array(q0, dtype=float))
    rows = np.array(loop.rows)
    n = arm.n
    meta = np.array([[status, loop.iterations, loop.attempt, 0, len(rows), rows[-1, n + 3], rows[-1, n + 4]]])
    return meta, rows
