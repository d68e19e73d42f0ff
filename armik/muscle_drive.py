"""The muscles controller's actuation in a simulation (`MuscleDrive`), and its step in compiled code.

`MuscleDrive.apply` turns the controller's joint torques into excitations at every step with
`armik.muscles.MuscleSet` (the readable reference). `FastStep` is the same arithmetic in compiled code,
read straight from MuJoCo's arrays: a step's static optimization needs some 40 small array operations,
each of which costs about a microsecond from Python, against 3 µs for the planar arm's physics. Here
they are two numba calls, `_prepare` before daqp's QP and `_finish` after it. `tests/test_muscles.py`
holds the two paths equal.

- Force terms: MuJoCo's own `mju_muscleGain` and `mju_muscleBias` at each muscle's length and velocity
  (what `mj_fwdActuation` computes for a muscle: force = gain·act + bias, no force limit).
- Moment arms: the muscle's row of MuJoCo's sparse `actuator_moment`, its couplings folded into the
  drivers (`armik.couplings`'s tables and arithmetic), at the arm's dofs, sign flipped (tension pulls).
- The QP's arrays in daqp's form (`armik.muscles._qp_arrays`), the bounds from one step of activation
  dynamics (`armik.muscles._reachable`), and the excitations after it (`_excitation`).

Only for models whose muscles are all MuJoCo muscles (gain and bias "muscle", activation dynamics
"muscle" without tausmooth, no force limit); `eligible` says which.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import daqp
import mujoco
import numba
import numpy as np
from numba import types

from armik.arm import Arm
from armik.couplings import _fold
from armik.ik.compiled import _f64, _ptr, _voidptr
from armik.ik.rules import njit
from armik.muscles import _DAQP, RESERVE_WEIGHT, MuscleSet, _excitation, _qp_arrays, _qp_constants, _reachable, _zeros

_gain: Any = types.ExternalFunction("mju_muscleGain",
                                    types.float64(types.float64, types.float64, _ptr, types.float64, _ptr))
_bias: Any = types.ExternalFunction("mju_muscleBias", types.float64(types.float64, _ptr, types.float64, _ptr))

# int slots (Iv): sizes and strides, then the addresses of MuJoCo's arrays, then the tables from HEAD on:
# muscle ids (m), their act addresses (m), the arm's dofs (n), the couplings' int table (4 per coupling)
M, N, NV, NC, NQ, NU, NA, GSTRIDE, BSTRIDE = range(9)
LEN, VEL, MOM, NNZ, ADR, COL, QPOS, CTRL, ACT, LR, ACC0, GPRM, BPRM = range(9, 22)
HEAD = 22
# float workspace (W): dt; per muscle tau_act, tau_deact, gain, bias, a, u, force, act (8m); per joint
# tau, torque (2n); R, A (n × m each); upper, lower (m + n each); a dense moment row (nv); the couplings'
# float table (7 per coupling)


@dataclass(frozen=True, eq=False)
class MuscleLog:
    """What the muscles did in a simulation, one row per step: activation, excitation (T, m) 0-1,
    force (T, m) N (tension), reserve (T, n) N·m, feasible (T,) bool; muscles: the names."""

    activation: np.ndarray
    excitation: np.ndarray
    force: np.ndarray
    reserve: np.ndarray
    feasible: np.ndarray
    muscles: tuple[str, ...]

    def rows(self, k: int) -> MuscleLog:
        """The first k rows (a simulation interrupted after k steps)."""
        return MuscleLog(self.activation[:k], self.excitation[:k], self.force[:k], self.reserve[:k],
                         self.feasible[:k], self.muscles)


class MuscleDrive:
    """Joint torques -> muscle excitations in a simulation (the "muscles" controller's actuation).

    At each step, after `mj_step1`: the moment arms and force terms at the current state, the
    activations that produce the controller's torques (static optimization, bounded by what one
    step of activation dynamics reaches), the excitations that reach them (`MuscleSet.excitation`)
    into `ctrl`, and any reserve torque into `qfrc_applied`. The model must have `actearly` on its
    muscles (`armik.simulate.simulation_settings`), so that the force of this step uses the
    activation chosen now.
    """

    def __init__(self, arm: Arm, model: mujoco.MjModel, exponent: float = 2.0,
                 reserve_weight: float | None = None) -> None:
        """Bind to the simulated model.

        Args:
            arm: the arm.
            model: the simulated model (actearly on).
            exponent: p in Σ aᵖ.
            reserve_weight: cost per (N·m)² of reserve torque (None: `RESERVE_WEIGHT`).
        """
        self.set = MuscleSet(arm, model, exponent, RESERVE_WEIGHT if reserve_weight is None else reserve_weight)
        self.dt = float(model.opt.timestep)
        self.dof = arm.dof_adr
        self._rows: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]] = []  # one per step
        self._reserved = False  # whether qfrc_applied holds a reserve torque
        self._warm: daqp.Model | None = None
        self.arm = arm
        self._eligible = eligible(model, self.set)
        self._fast: FastStep | None = None

    def apply(self, data: mujoco.MjData, tau: np.ndarray) -> np.ndarray:
        """Choose the excitations for the torques `tau` and write them (and reserves) into data: the
        compiled step (`FastStep`) where the muscles allow it, else `apply_reference`.

        Args:
            data: the simulation's data, after `mj_step1`.
            tau: the controller's joint torques (n,) N·m.

        Returns:
            The joint torques the muscles and reserves apply in this step (n,) N·m.
        """
        if self._fast is None and self._eligible:
            self._fast = FastStep(self.arm, self.set.model, data, self.set, self.dt)
        f = self._fast
        if f is None or f._keep[1] is not data:
            return self.apply_reference(data, tau)
        f.prepare(tau)
        z = self._warm_solve(f.A, f.upper, f.lower)
        reserve, feasible = self.set._no_reserve, z is not None
        if z is None:  # no solution without reserves: the reference's second problem
            z, reserve, _ = self.set.activations(tau, f.R.copy(), f.gain.copy(), f.bias.copy(), f.lo.copy(),
                                                 f.hi.copy())
        f.finish(z)
        self._reserve(data, reserve, feasible)
        self._rows.append((f.a.copy(), f.u.copy(), f.force.copy(), reserve, feasible))
        return f.torque + reserve

    def apply_reference(self, data: mujoco.MjData, tau: np.ndarray) -> np.ndarray:
        """`apply` by `MuscleSet`'s readable steps (the compiled step's oracle).

        Args:
            data: the simulation's data, after `mj_step1`.
            tau: the controller's joint torques (n,) N·m.

        Returns:
            The joint torques the muscles and reserves apply in this step (n,) N·m.
        """
        s = self.set
        act = data.act[s._adr].copy()
        gain, bias = s.force_terms(data, restore=act)
        lo, hi = s.reachable(act, self.dt)
        R = s.moment_arms(data)
        a, reserve, feasible = self._activations(tau, R, gain, bias, lo, hi)
        u = s.excitation(act, a, self.dt)
        data.ctrl[s._ids] = u
        self._reserve(data, reserve, feasible)
        force = gain * a + bias
        self._rows.append((a, u, force, reserve, feasible))
        return R @ force + reserve

    def hold_controls(self, data: mujoco.MjData) -> None:
        """Keep this control step's activations for another physics step: the excitation equal to the
        activation (u = act, so MuJoCo's act_dot = (u − act)/τ is zero; the reserves stay in qfrc_applied).

        Args:
            data: the simulation's data.
        """
        s = self.set
        data.ctrl[s._ids] = data.act[s._adr]

    def _reserve(self, data: mujoco.MjData, reserve: np.ndarray, feasible: bool) -> None:
        """Reserve torques into qfrc_applied at the arm's dofs (and cleared after a step that had them)."""
        if not feasible or self._reserved:
            data.qfrc_applied[self.dof] = reserve
            self._reserved = not feasible

    @property
    def log(self) -> MuscleLog:
        """What the muscles did, one row per `apply` (T rows; T = 0 before the first)."""
        m, n = self.set.m, len(self.set._no_reserve)
        cols = list(zip(*self._rows, strict=True)) if self._rows else [np.zeros((0, m))] * 3 + [np.zeros((0, n)), []]
        return MuscleLog(np.array(cols[0]).reshape(-1, m), np.array(cols[1]).reshape(-1, m),
                         np.array(cols[2]).reshape(-1, m), np.array(cols[3]).reshape(-1, n),
                         np.array(cols[4], dtype=bool), self.set.names)

    def _activations(self, tau: np.ndarray, R: np.ndarray, gain: np.ndarray, bias: np.ndarray, lo: np.ndarray,
                     hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """`MuscleSet.activations`, for p = 2 warm-started (`_warm_solve`); the cold path when the warm
        one finds no solution without reserves, or for p ≠ 2."""
        s = self.set
        if s.exponent == 2:
            _, A, upper, lower, _ = _qp_arrays(R * gain, tau - R @ bias, lo, hi, None)
            z = self._warm_solve(A, upper, lower)
            if z is not None:
                return z, s._no_reserve, True
        return s.activations(tau, R, gain, bias, lo, hi)

    def _warm_solve(self, A: np.ndarray, upper: np.ndarray, lower: np.ndarray) -> np.ndarray | None:
        """The p = 2 problem without reserves (`armik.muscles._qp_arrays`' form), warm-started from the
        previous step's active set (a daqp workspace updated in place: a third of a cold solve on
        MyoArm); the activations onto their bounds, or None when it has no solution."""
        m = self.set.m
        H, sense, _ = _qp_constants(m, 0, A.shape[0], 0.0)
        if self._warm is None:
            self._warm = daqp.Model()
            ok = self._warm.setup(H, _zeros(m), A, upper, lower, sense)[0] >= 0
            self._warm.settings = dict(_DAQP)
        else:  # daqp refuses a problem it finds infeasible as it factors it (a joint no muscle crosses),
            ok = self._warm.update(A=A, bupper=upper, blower=lower) >= 0  # and would then solve the last one
        if not ok:
            self._warm = None
            return None
        z, _, flag, _ = self._warm.solve()
        if flag != 1:
            self._warm = None  # start afresh after a step that needed reserves
            return None
        return np.minimum(np.maximum(z, lower[:m]), upper[:m])


def eligible(model: mujoco.MjModel, s: MuscleSet) -> bool:
    """Whether every muscle is one `_prepare` computes exactly: MuJoCo's muscle gain and bias, muscle
    activation dynamics without tausmooth, no force limit."""
    ids = s.ids
    return bool(np.all(model.actuator_gaintype[ids] == mujoco.mjtGain.mjGAIN_MUSCLE)
                and np.all(model.actuator_biastype[ids] == mujoco.mjtBias.mjBIAS_MUSCLE)
                and np.all(model.actuator_dyntype[ids] == mujoco.mjtDyn.mjDYN_MUSCLE)
                and not np.any(model.actuator_forcelimited[ids]) and s._smoothed.size == 0
                and s.exponent == 2)


class FastStep:
    """The compiled step bound to one simulation's model and data (their arrays' addresses)."""

    def __init__(self, arm: Arm, model: mujoco.MjModel, data: mujoco.MjData, s: MuscleSet, dt: float) -> None:
        """Lay out the int and float tables.

        Args:
            arm: the arm.
            model: the simulated model.
            data: the simulation's data (it must outlive this object).
            s: the muscles.
            dt: the step (s).
        """
        m, n, nv = s.m, arm.n, model.nv
        ti, tf = arm.couplings._ti, arm.couplings._tf
        adrs = [data.actuator_length, data.actuator_velocity, data.actuator_moment, data.moment_rownnz,
                data.moment_rowadr, data.moment_colind, data.qpos, data.ctrl, data.act, model.actuator_lengthrange,
                model.actuator_acc0, model.actuator_gainprm, model.actuator_biasprm]
        if not all(a.flags.c_contiguous for a in adrs):
            raise ValueError("MuJoCo's arrays are not contiguous")
        self._keep = (model, data)  # the arrays' owners, alive as long as this object
        head = [m, n, nv, len(ti) // 4, model.nq, model.nu, model.na, model.actuator_gainprm.shape[1],
                model.actuator_biasprm.shape[1], *(a.ctypes.data for a in adrs)]
        self.Iv = np.array(head + list(s.ids) + list(s.act_adr) + list(arm.dof_adr) + list(ti), dtype=np.int64)
        self.W = np.zeros(1 + 8 * m + 2 * n + 2 * n * m + 2 * (m + n) + nv + len(tf))
        self.W[0] = dt
        self.W[1:1 + m], self.W[1 + m:1 + 2 * m] = s.tau_act, s.tau_deact
        self.W[len(self.W) - len(tf):] = tf
        o = 1 + 8 * m
        self.tau = self.W[o:o + n]
        self.torque = self.W[o + n:o + 2 * n]
        o += 2 * n
        self.R = self.W[o:o + n * m].reshape(n, m)
        self.A = self.W[o + n * m:o + 2 * n * m].reshape(n, m)
        o += 2 * n * m
        self.upper, self.lower = self.W[o:o + m + n], self.W[o + m + n:o + 2 * (m + n)]
        self.gain, self.bias = self.W[1 + 2 * m:1 + 3 * m], self.W[1 + 3 * m:1 + 4 * m]
        self.a, self.u, self.force = (self.W[1 + 4 * m:1 + 5 * m], self.W[1 + 5 * m:1 + 6 * m],
                                      self.W[1 + 6 * m:1 + 7 * m])
        self.act = self.W[1 + 7 * m:1 + 8 * m]
        self.lo, self.hi = self.lower[:m], self.upper[:m]

    def prepare(self, tau: np.ndarray) -> None:
        """The QP's arrays for the joint torques `tau` (n,) N·m at data's state (after `mj_step1`):
        `A`, `upper`, `lower`; also `R`, `gain`, `bias`, `act`, and the bounds `lo`, `hi`."""
        self.tau[:] = tau
        _prepare(self.Iv, self.W)

    def finish(self, z: np.ndarray) -> None:
        """From the QP's activations z (m,): `a` (onto the bounds), the excitations `u` (also written into
        data's ctrl), the tensions `force` (N) and the muscles' joint torques `torque` (N·m)."""
        self.a[:] = z
        _finish(self.Iv, self.W)


@njit
def _i32(addr, n):
    return numba.carray(_voidptr(addr), (n,), np.int32)


@njit
def _prepare(Iv, W):
    """Force terms, moment arms (couplings folded), the activation bounds and the QP's arrays, into W."""
    m, n, nv, nc, nu = Iv[M], Iv[N], Iv[NV], Iv[NC], Iv[NU]
    ids, act_adr, dofs = Iv[HEAD:HEAD + m], Iv[HEAD + m:HEAD + 2 * m], Iv[HEAD + 2 * m:HEAD + 2 * m + n]
    ti = Iv[HEAD + 2 * m + n:HEAD + 2 * m + n + 4 * nc]
    length, vel, acc0 = _f64(Iv[LEN], nu), _f64(Iv[VEL], nu), _f64(Iv[ACC0], nu)
    nnz, adr = _i32(Iv[NNZ], nu), _i32(Iv[ADR], nu)
    col, mom = _i32(Iv[COL], nu * nv), _f64(Iv[MOM], nu * nv)
    act, qpos = _f64(Iv[ACT], Iv[NA]), _f64(Iv[QPOS], Iv[NQ])
    gain, bias, a_now = W[1 + 2 * m:1 + 3 * m], W[1 + 3 * m:1 + 4 * m], W[1 + 7 * m:1 + 8 * m]
    o = 1 + 8 * m
    tau, R, A = W[o:o + n], W[o + 2 * n:o + 2 * n + n * m], W[o + 2 * n + n * m:o + 2 * n + 2 * n * m]
    o += 2 * n + 2 * n * m
    up, low, row = W[o:o + m + n], W[o + m + n:o + 2 * (m + n)], W[o + 2 * (m + n):o + 2 * (m + n) + nv]
    tf = W[W.size - 7 * nc:]
    J = row.reshape(1, nv)
    for i in range(m):
        k = ids[i]
        lr = Iv[LR] + 16 * k
        bias[i] = -_bias(length[k], lr, acc0[k], Iv[BPRM] + 8 * Iv[BSTRIDE] * k)
        gain[i] = -_gain(length[k], vel[k], lr, acc0[k], Iv[GPRM] + 8 * Iv[GSTRIDE] * k)
        a_now[i] = act[act_adr[i]]
        row[:] = 0.0
        for j in range(adr[k], adr[k] + nnz[k]):
            row[col[j]] = mom[j]
        if nc > 0:
            _fold(qpos, ti, tf, J)
        for r in range(n):
            R[r * m + i] = -row[dofs[r]]
    _reachable(a_now, W[0], W[1:1 + m], W[1 + m:1 + 2 * m], low[:m], up[:m])
    for r in range(n):  # A = R·diag(gain); rows' bounds rhs = τ − R·bias (an equality)
        rhs = tau[r]
        for i in range(m):
            A[r * m + i] = R[r * m + i] * gain[i]
            rhs -= R[r * m + i] * bias[i]
        up[m + r] = rhs
        low[m + r] = rhs


@njit
def _finish(Iv, W):
    """a onto its bounds, the excitations (into data's ctrl), tensions and the muscles' joint torques."""
    m, n = Iv[M], Iv[N]
    o = 1 + 8 * m
    up = W[o + 2 * n + 2 * n * m:o + 2 * n + 2 * n * m + m]
    low = W[o + 2 * n + 2 * n * m + m + n:o + 2 * n + 2 * n * m + 2 * m + n]
    gain, bias = W[1 + 2 * m:1 + 3 * m], W[1 + 3 * m:1 + 4 * m]
    a, u, force, a_now = W[1 + 4 * m:1 + 5 * m], W[1 + 5 * m:1 + 6 * m], W[1 + 6 * m:1 + 7 * m], W[1 + 7 * m:1 + 8 * m]
    torque, R = W[o + n:o + 2 * n], W[o + 2 * n:o + 2 * n + n * m]
    for i in range(m):
        a[i] = min(max(a[i], low[i]), up[i])
    _excitation(a_now, a, W[0], W[1:1 + m], W[1 + m:1 + 2 * m], u)
    ctrl, ids = _f64(Iv[CTRL], Iv[NU]), Iv[HEAD:HEAD + m]
    for i in range(m):
        ctrl[ids[i]] = u[i]
        force[i] = gain[i] * a[i] + bias[i]
    for r in range(n):
        t = 0.0
        for i in range(m):
            t += R[r * m + i] * force[i]
        torque[r] = t
