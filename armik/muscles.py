"""Muscles: from joint torques to muscle activations (static optimization), and back to excitations.

The lecture's top-down problem ends at the motoneurons: given the movement, the body's inertia and
gravity, and the muscles' force-length-velocity relations, find the muscles' activity. armik solves
its last step the established way, by static optimization (Crowninshield & Brand 1981, J Biomech
14:793; Anderson & Pandy 2001, J Biomech 34:153; OpenSim's Static Optimization tool): at each instant

    minimise   Σᵢ aᵢᵖ                                   (p = 2: the sum of squared activations)
    subject to Σᵢ Rⱼᵢ(q) (Gᵢ(ℓ, v) aᵢ + bᵢ(ℓ, v)) = τⱼ   for the arm's joints j
               0 ≤ aᵢ ≤ 1

with τ the joint torques the model's own dynamics needs (`mj_inverse`, gravity and passive forces
included; `armik.control.set_motion` and `reduce` for coupled joints), R the moment arms (MuJoCo's
`actuator_moment`), and the tension of muscle i affine in its activation: MuJoCo's muscle force is
gain(ℓ, v)·act + bias(ℓ, v), gain carrying the active force-length and force-velocity curves, bias
the passive force-length curve; `MuscleSet.force_terms` reads both from `mj_fwdActuation`. With p = 2
it is a QP, solved with daqp; other p ≥ 2 by sequential QP with a line search. Where the muscles
cannot produce τ, reserve torques rⱼ (cost w·Σ rⱼ², w = `RESERVE_WEIGHT`) keep it solvable and are
reported: the problem is first solved without them, and `feasible` says whether it had a solution.

Static optimization is a model of how the nervous system shares a torque among muscles (the effort
criterion), not a measurement: no reflexes, no delays, no co-contraction beyond what the torques at
the balanced joints need. Joints outside the arm's IK set are held where they are and not balanced.

Activation dynamics (`MuscleSet.excitation`): MuJoCo's muscles follow act_dot = (u − act)/τ(u, act),
τ = τ_act (0.5 + 1.5 act) when u > act, τ_deact / (0.5 + 1.5 act) otherwise (Millard et al. 2013);
one Euler step reaches a chosen next activation exactly when u ∈ [0, 1] (`reachable`).
Units: activations and excitations 0-1, tensions N (positive pulling), moment arms m, torques N·m.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import daqp
import mujoco
import numpy as np
from numpy.typing import ArrayLike

from armik import control
from armik.arm import Arm, muscle_actuators
from armik.control import _as_slice
from armik.errors import ArmikError, real_number
from armik.ik.rules import njit

RESERVE_WEIGHT = 1e4
"""Cost of a reserve torque per (N·m)²: one N·m costs as much as 10⁴ fully active muscles."""

MAX_EXPONENT = 100.0
"""The largest p of the effort criterion Σ aᵖ taken. Published criteria use 2 or 3 (Crowninshield &
Brand 1981: cubed stresses); as p grows the criterion tends to min-max activation, which the
activations reach long before p = 100 (1.0 and 0.9 differ by 10⁴⁶ in aᵖ there). Far beyond it the
Newton model's p(p − 1)·a^(p−2) overflows."""

_DAQP_INF = 1e30  # daqp's "no bound"
_DAQP = {"primal_tol": 1e-10}  # N·m on the torque rows (daqp's default, 1e-6, shows in the torques)
_ZERO_ROW = 1e-12  # a joint no muscle crosses (its row of R·G), N·m per unit activation


@dataclass(frozen=True, eq=False)
class MuscleSolution:
    """Static optimization at one instant.

    activation (m,) 0-1; force (m,) N: the muscles' tensions at those activations (positive pulling;
    MuJoCo's `actuator_force` is the negative); torque (n,) N·m: the muscles' joint torques;
    reserve (n,) N·m (N for a slide joint): the reserve torques (zero when feasible); required (n,) N·m: the joint
    torques the movement needs (torque + reserve = required); moment_arm (n, m) m: joint torque
    per newton of tension (positive: the muscle flexes the joint); feasible: whether the muscles
    alone produce the required torques; objective: Σ aᵖ at the solution; muscles: the names.
    """

    activation: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    reserve: np.ndarray
    required: np.ndarray
    moment_arm: np.ndarray
    feasible: bool
    objective: float
    muscles: tuple[str, ...]


class MuscleSet:
    """An arm's muscle actuators in one model: moment arms, force terms, the QP, activation dynamics."""

    def __init__(self, arm: Arm, model: mujoco.MjModel, exponent: float = 2.0,
                 reserve_weight: float = RESERVE_WEIGHT) -> None:
        """Find the muscles.

        Args:
            arm: the arm (its joints are the ones balanced).
            model: the arm's model, or a copy of it.
            exponent: p in Σ aᵖ, from 2 to `MAX_EXPONENT`.
            reserve_weight: cost per (N·m)² of reserve torque, > 0.

        Raises:
            ArmikError: for a model without muscle actuators, or bad options.
        """
        self.ids = muscle_actuators(model)
        if not self.ids.size:
            raise ArmikError(f"arm {arm.name!r} has no muscle actuators (it is driven by torque motors); "
                             "load a muscle model, e.g. Arm.load('planar', muscles=True) or 'myoarm'")
        if np.any(model.actuator_actnum[self.ids] != 1):
            raise ArmikError("each muscle needs one activation state (MuJoCo's muscle dynamics)")
        p, w = real_number("exponent", exponent), real_number("reserve_weight", reserve_weight, "per (N·m)²")
        if not (np.isfinite(p) and 2 <= p <= MAX_EXPONENT):
            raise ArmikError(f"exponent must be a number from 2 to {MAX_EXPONENT:g} (the effort criterion Σ a^p), "
                             f"got {exponent!r}")
        if not (np.isfinite(w) and w > 0):
            raise ArmikError(f"reserve_weight must be positive and finite (per (N·m)²), got {reserve_weight!r}")
        self.arm, self.model, self.exponent, self.reserve_weight = arm, model, p, w
        self.names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, int(a)) or f"actuator{a}"
                           for a in self.ids)
        self.m = len(self.ids)
        self.act_adr = model.actuator_actadr[self.ids].copy()
        self._ids, self._adr = _as_slice(self.ids), _as_slice(self.act_adr)  # slices assign faster
        self._moment = np.zeros((model.nu, model.nv))
        self._dof = _as_slice(arm.dof_adr)
        self._zeros, self._ones, self._no_reserve = np.zeros(len(self.ids)), np.ones(len(self.ids)), np.zeros(arm.n)
        prm = model.actuator_dynprm[self.ids]
        self.tau_act, self.tau_deact = prm[:, 0].copy(), prm[:, 1].copy()
        self._smoothed = np.flatnonzero(prm[:, 2] > 0)  # MuJoCo's tausmooth: excitation by bisection

    def moment_arms(self, data: mujoco.MjData) -> np.ndarray:
        """The muscles' moment arms about the arm's joints at data's posture (after `mj_fwdPosition`).

        Args:
            data: the model's data.

        Returns:
            (n, m) m: joint torque per newton of tension; a dependent joint's share counts at its driver.
        """
        mujoco.mju_sparse2dense(self._moment, data.actuator_moment, data.moment_rownnz, data.moment_rowadr,
                                data.moment_colind)
        rows = self._moment[self._ids]
        if len(self.arm.couplings):
            rows = rows.copy()
            self.arm.couplings.chain_rule(data.qpos, rows)
        return -rows[:, self._dof].T  # tension pulls: MuJoCo's muscle force is negative

    def force_terms(self, data: mujoco.MjData, restore: bool | np.ndarray = True) -> tuple[np.ndarray, np.ndarray]:
        """Tension = gain·a + bias for each muscle at data's lengths and velocities (after
        `mj_fwdVelocity`), from MuJoCo's own force (`mj_fwdActuation` at a = 0 and a = 1, with
        ctrl = act so that `actearly` sees the same activation). data's act and ctrl are restored.

        Args:
            data: the model's data.
            restore: True: restore data's act, ctrl and actuation outputs (actuator_force,
                qfrc_actuator, act_dot); the simulation passes the muscles' activations instead, and
                only they are restored (it writes the muscles' ctrl next, and `mj_step2` computes
                the outputs again).

        Returns:
            gain (m,) N per unit activation and bias (m,) N (the passive tension).
        """
        full = restore is True
        act, ctrl = (data.act.copy(), data.ctrl.copy()) if full else (None, None)
        out = (data.actuator_force.copy(), data.qfrc_actuator.copy(), data.act_dot.copy()) if full else None
        ids, adr = self._ids, self._adr
        data.act[adr] = 0.0
        data.ctrl[ids] = 0.0
        mujoco.mj_fwdActuation(self.model, data)
        bias = -data.actuator_force[ids]
        data.act[adr] = 1.0
        data.ctrl[ids] = 1.0
        mujoco.mj_fwdActuation(self.model, data)
        gain = -data.actuator_force[ids] - bias
        if out is not None:
            data.act[:], data.ctrl[:] = act, ctrl
            data.actuator_force[:], data.qfrc_actuator[:], data.act_dot[:] = out
        else:
            data.act[adr] = restore
        return gain, bias

    def solve(self, required: np.ndarray, moment_arm: np.ndarray, gain: np.ndarray, bias: np.ndarray,
              lower: np.ndarray | None = None, upper: np.ndarray | None = None) -> MuscleSolution:
        """The activations that produce `required` at least effort, reserves only if they must.

        Args:
            required: joint torques (n,) N·m.
            moment_arm: (n, m) m, from `moment_arms`.
            gain, bias: (m,) N, from `force_terms`.
            lower, upper: activation bounds (m,), default 0 and 1 (the simulation passes what one
                step of activation dynamics can reach).

        Returns:
            The `MuscleSolution`.
        """
        act, reserve, feasible = self.activations(required, moment_arm, gain, bias, lower, upper)
        force = gain * act + bias
        return MuscleSolution(act, force, moment_arm @ force, reserve, np.asarray(required, float).copy(),
                              moment_arm, feasible, float(np.sum(act ** self.exponent)), self.names)

    def activations(self, required: np.ndarray, moment_arm: np.ndarray, gain: np.ndarray, bias: np.ndarray,
                    lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """`solve`'s arithmetic alone (the simulation's per-step call): the problem without reserves,
        and only if it has no solution, with them.

        Returns:
            activation (m,), reserve (n,) N·m, feasible.
        """
        lo = self._zeros if lower is None else lower
        hi = self._ones if upper is None else upper
        A = moment_arm * gain  # (n, m): joint torque per unit activation
        rhs = required - moment_arm @ bias
        a = _effort_qp(A, rhs, lo, hi, self.exponent, None)
        if a is not None:
            return a, self._no_reserve, True
        a = _effort_qp(A, rhs, lo, hi, self.exponent, self.reserve_weight)
        if a is None:
            raise ArmikError("static optimization failed even with reserve torques (daqp); check the model's muscles")
        return a[: self.m], a[self.m:], False

    def reachable(self, act: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The activations one Euler step of MuJoCo's muscle dynamics can reach from `act`.

        Args:
            act: the activations now (m,), in [0, 1].
            dt: the step (s).

        Returns:
            (lowest, highest) next activations (m,), with excitation 0 and 1.
        """
        lo, hi = np.empty(self.m), np.empty(self.m)
        _reachable(act, dt, self.tau_act, self.tau_deact, lo, hi)
        return lo, hi

    def excitation(self, act: np.ndarray, target: np.ndarray, dt: float) -> np.ndarray:
        """The excitation u that takes the activation from `act` to `target` in one step of `dt`
        (`_excitation`; by bisection on `mju_muscleDynamics` for a muscle with MuJoCo's tausmooth).

        Args:
            act: the activations now (m,), in [0, 1].
            target: the next activations (m,), within `reachable`.
            dt: the step (s).

        Returns:
            u (m,) in [0, 1].
        """
        u = np.empty(self.m)
        _excitation(act, target, dt, self.tau_act, self.tau_deact, u)
        for i in self._smoothed:
            u[i] = _bisect_excitation(self.model.actuator_dynprm[self.ids[i], :3], act[i], target[i], dt)
        return u


@njit
def _reachable(act: np.ndarray, dt: float, tau_act: np.ndarray, tau_deact: np.ndarray, lo: np.ndarray,
               hi: np.ndarray) -> None:
    """MuJoCo's muscle dynamics, act_dot = (u − act)/τ, τ = τ_act (0.5 + 1.5 act) for u > act, else
    τ_deact / (0.5 + 1.5 act), one Euler step from act with u = 0 (lo) and u = 1 (hi)."""
    for i in range(act.size):
        a = act[i]
        s = 0.5 + 1.5 * a
        lo[i] = max(a - dt * a * s / tau_deact[i], 0.0)
        hi[i] = min(a + dt * (1.0 - a) / (tau_act[i] * s), 1.0)


@njit
def _excitation(act: np.ndarray, target: np.ndarray, dt: float, tau_act: np.ndarray, tau_deact: np.ndarray,
                u: np.ndarray) -> None:
    """The same step solved for u: act + dt (u − act)/τ = target, τ as in `_reachable` (u > act
    exactly when target > act), u clipped to [0, 1]."""
    for i in range(act.size):
        a = act[i]
        s = 0.5 + 1.5 * a
        tau = tau_act[i] * s if target[i] > a else tau_deact[i] / s
        u[i] = min(max(a + (target[i] - a) * tau / dt, 0.0), 1.0)


def _effort_qp(A: np.ndarray, rhs: np.ndarray, lo: np.ndarray, hi: np.ndarray, p: float,
               reserve_weight: float | None) -> np.ndarray | None:
    """min Σ aᵖ (+ w Σ r²) s.t. A a (+ r) = rhs, lo ≤ a ≤ hi, by daqp: one QP for p = 2, else
    sequential QP (Newton's quadratic model of Σ aᵖ, then a backtracking line search: the
    constraints are linear, so every point between two feasible ones is feasible).

    Returns:
        [a; r] (or a without reserves), or None when the constraints have no solution.
    """
    m = A.shape[1]
    nr = 0 if reserve_weight is None else A.shape[0]
    H, A, upper, lower, sense = _qp_arrays(A, rhs, lo, hi, reserve_weight)
    if p == 2:
        z, _, flag, _ = daqp.solve(H, _zeros(m + nr), A, upper, lower, sense, **_DAQP)
        if flag != 1:
            return _without_idle_joints(A, rhs, lo, hi, p, reserve_weight) if nr == 0 else None
        x = np.asarray(z, float)
    else:
        sqp = _sequential_qp(A, lower, upper, sense, m, nr, p, reserve_weight or 0.0)
        if sqp is None:
            return _without_idle_joints(A, rhs, lo, hi, p, reserve_weight) if nr == 0 else None
        x = sqp
    x[:m] = np.minimum(np.maximum(x[:m], lo), hi)  # daqp's tolerance, onto the bounds
    return x


def _qp_arrays(A: np.ndarray, rhs: np.ndarray, lo: np.ndarray, hi: np.ndarray, reserve_weight: float | None,
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The p = 2 problem in daqp's form: variables [a; r] (r only with a reserve weight), Hessian
    diag(2, ..., 2w, ...), rows A a (+ r) = rhs after the simple bounds lo ≤ a ≤ hi.

    Returns:
        H, A (with the reserves' identity), upper, lower (bounds, then rows), sense.
    """
    n, m = A.shape
    nr = 0 if reserve_weight is None else n
    if nr:
        A = np.hstack([A, np.eye(n)])
    H, sense, free = _qp_constants(m, nr, n, 2.0 * (reserve_weight or 0.0))
    lower = np.concatenate([lo, free, rhs]) if nr else np.concatenate([lo, rhs])
    upper = np.concatenate([hi, -free, rhs]) if nr else np.concatenate([hi, rhs])
    return H, np.ascontiguousarray(A), upper, lower, sense


def _without_idle_joints(A: np.ndarray, rhs: np.ndarray, lo: np.ndarray, hi: np.ndarray, p: float,
                         reserve_weight: float | None) -> np.ndarray | None:
    """Retry without the rows of joints that no muscle crosses and that need no torque (a zero row is
    a degenerate equality for daqp); None if such a joint needs a torque, or nothing to drop."""
    idle = np.abs(A).max(axis=1, initial=0.0) <= _ZERO_ROW
    if not idle.any() or np.any(np.abs(rhs[idle]) > 1e-9):
        return None
    return _effort_qp(A[~idle], rhs[~idle], lo, hi, p, reserve_weight) if (~idle).any() else lo.copy()


def _sequential_qp(A: np.ndarray, lower: np.ndarray, upper: np.ndarray, sense: np.ndarray, m: int, nr: int,
                   p: float, reserve_weight: float) -> np.ndarray | None:
    """Σ aᵖ (+ w Σ r²) by sequential QP from a = 0: each QP minimises Newton's quadratic model at the
    iterate (curvature floored at a = 1e-3), then a backtracking line search on the true cost."""
    def cost(z: np.ndarray) -> float:
        return float(np.sum(np.abs(z[:m]) ** p) + reserve_weight * np.sum(z[m:] ** 2))

    x: np.ndarray | None = None
    for _ in range(50):
        a_k = np.zeros(m) if x is None else x[:m]
        h = p * (p - 1) * np.maximum(a_k, 1e-3) ** (p - 2)
        H = np.diag(np.concatenate([h, np.full(nr, 2.0 * reserve_weight)]))
        f = np.concatenate([p * np.abs(a_k) ** (p - 1) - h * a_k, np.zeros(nr)])
        z, _, flag, _ = daqp.solve(H, f, A, upper, lower, sense, **_DAQP)
        if flag != 1:
            return x
        if x is None:
            x = np.asarray(z, float)
            continue
        step, t, c0 = np.asarray(z, float) - x, 1.0, cost(x)
        while cost(x + t * step) > c0 and t > 1e-6:
            t *= 0.5
        if np.max(np.abs(t * step)) < 1e-12:
            break
        x = x + t * step
    return x


@functools.lru_cache(maxsize=32)
def _qp_constants(m: int, nr: int, n: int, reserve_cost: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The p = 2 Hessian (2 per activation, 2w per reserve), daqp's senses (bounds, then equalities)
    and the reserves' "no bound", cached per problem size (they are read only)."""
    H = np.diag(np.concatenate([np.full(m, 2.0), np.full(nr, reserve_cost)]))
    sense = np.concatenate([np.zeros(m + nr), np.full(n, 5)]).astype(np.int32)
    return H, sense, np.full(nr, -_DAQP_INF)


@functools.lru_cache(maxsize=32)
def _zeros(k: int) -> np.ndarray:
    return np.zeros(k)


def _bisect_excitation(prm: np.ndarray, act: float, target: float, dt: float) -> float:
    """u in [0, 1] with act + dt·mju_muscleDynamics(u, act, prm) = target (monotone in u)."""
    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if act + dt * mujoco.mju_muscleDynamics(mid, act, prm) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


POSTURE_SLACK = 0.2
"""How far past its joint ranges (rad, or m) `muscle_activations` and `muscle_strength` take a posture: a
simulated arm presses into its soft limits by milliradians, a posture in degrees given as radians is tens of
radians out (it had all activations 0 and a reserve of 1,135 N·m, without a word)."""


def muscle_activations(arm: Arm, q: ArrayLike, qvel: ArrayLike | None = None, qacc: ArrayLike | None = None,
                       exponent: float = 2.0, reserve_weight: float = RESERVE_WEIGHT) -> MuscleSolution:
    """Static optimization: the muscle activations that produce the joint torques of a motion.

    τ = `mj_inverse` of the model at (q, q̇, q̈) (gravity, passive forces and the joints' coupled
    motion included; constraints off), at the arm's joints; the muscles' tensions are MuJoCo's own
    at the muscles' lengths and velocities. See the module's docstring for the problem.

    Args:
        arm: an arm with muscle actuators (`arm.muscles`).
        q: joint angles (n,) rad, within the joint ranges to `POSTURE_SLACK`.
        qvel: joint velocities (n,) rad/s, default zero.
        qacc: joint accelerations (n,) rad/s², default zero.
        exponent: p in Σ aᵖ (2 to `MAX_EXPONENT`; default 2).
        reserve_weight: cost per (N·m)² of reserve torque.

    Returns:
        The `MuscleSolution`; write `activation` into `data.act` (and `ctrl`), `mj_forward`, and the
        muscles' joint torques are `torque`.

    Raises:
        ArmikError: for an arm without muscles, or bad input.
    """
    muscles = MuscleSet(arm, arm.model, exponent, reserve_weight)
    q = arm.check_q(q, "q", within_limits=True, slack=POSTURE_SLACK)
    v = np.zeros(arm.n) if qvel is None else arm.check_q(qvel, "qvel")
    acc = np.zeros(arm.n) if qacc is None else arm.check_q(qacc, "qacc")
    model = arm.model
    data = _data_at(arm, q, v, acc)
    with control.inverse_flags(model):
        mujoco.mj_inverse(model, data)
    required = control.reduce(arm, data.qpos, data.qfrc_inverse)
    control.check_torques(required, v, acc)
    mujoco.mj_fwdPosition(model, data)
    mujoco.mj_fwdVelocity(model, data)
    gain, bias = muscles.force_terms(data)
    return muscles.solve(required, muscles.moment_arms(data), gain, bias)


def _data_at(arm: Arm, q: np.ndarray, v: np.ndarray, acc: np.ndarray) -> mujoco.MjData:
    """A fresh MjData of the arm's model with its other joints as in arm.data and the arm's joints at
    (q rad, v rad/s, acc rad/s²), dependents from their couplings (`control.set_motion`)."""
    data = mujoco.MjData(arm.model)
    data.qpos[:] = arm.data.qpos
    control.set_motion(arm, data, q, v, acc)
    return data


def muscle_strength(arm: Arm, q: ArrayLike) -> np.ndarray:
    """The largest isometric torque the muscles can produce about each joint at q, each way: every
    muscle that pulls that way fully active, the others off (each joint on its own, so not at once for
    all joints), active tension only (the passive part depends on where the others are held), at rest.

    Args:
        arm: an arm with muscle actuators.
        q: joint angles (n,) rad, within the ranges to `POSTURE_SLACK`; the arm's other joints stay where
            arm.data has them.

    Returns:
        (n, 2) N·m: the magnitudes toward the joint's negative and its positive direction (a dependent
        joint's share counted at its driver, as in `MuscleSet.moment_arms`).

    Raises:
        ArmikError: for an arm without muscles, or bad input.
    """
    muscles = MuscleSet(arm, arm.model)
    data = _data_at(arm, arm.check_q(q, "q", within_limits=True, slack=POSTURE_SLACK), np.zeros(arm.n), np.zeros(arm.n))
    mujoco.mj_fwdPosition(arm.model, data)
    mujoco.mj_fwdVelocity(arm.model, data)
    gain = muscles.force_terms(data)[0]
    torque = muscles.moment_arms(data) * gain  # (n, m): joint torque of each muscle fully active
    return np.column_stack([-np.minimum(torque, 0.0).sum(axis=1), np.maximum(torque, 0.0).sum(axis=1)])


__all__ = ["MAX_EXPONENT", "RESERVE_WEIGHT", "MuscleSet", "MuscleSolution", "muscle_activations", "muscle_strength"]
