"""Computed torque's control law (`armik.control.ComputedTorque`) in compiled code: one numba call per
step instead of a dozen numpy operations (about a microsecond each from Python, against 3 µs for the
planar arm's whole physics step).

The same arithmetic as the numpy law: a = q̈_d + Kp (q_d − q) + Kd (q̇_d − q̇) at the arm's dofs, the
coupled joints' accelerations by the chain rule (`armik.couplings`' tables), f = M a (MuJoCo's `mj_mulM`)
+ qfrc_bias − qfrc_passive + h B a, and f folded onto the arm's joints. tests/test_simulate.py holds it
equal to the numpy law.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numba import types

from armik.arm import Arm
from armik.couplings import _fold, _motion
from armik.ik.compiled import _f64, _ptr
from armik.ik.rules import njit

_mulM: Any = types.ExternalFunction("mj_mulM", types.void(_ptr, _ptr, _ptr, _ptr))

# int slots: sizes, MuJoCo's model and data, the data's arrays; then the dofs (n) and the couplings' ints
N, NV, NC, NQ, MP, DP, QPOS, QVEL, BIAS, PASSIVE = range(10)
HEAD = 10
# floats: kp, kd (n each), hB (nv), a_full, f, v_full (nv each), the couplings' floats (7 per coupling)


def tables(arm: Arm, model: mujoco.MjModel, data: mujoco.MjData, kp: np.ndarray, kd: np.ndarray,
           hB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The law's int and float tables for one simulation's model and data.

    Args:
        arm: the arm.
        model, data: the simulated model and data (they must outlive the tables' use).
        kp (1/s²), kd (1/s): the gains (n,); hB: the integrator's implicit damping (nv,).

    Returns:
        (Iv, W): int64 and float64 arrays for `computed_torque`.
    """
    ti, tf = arm.couplings._ti, arm.couplings._tf
    head = [arm.n, model.nv, len(ti) // 4, model.nq, model._address, data._address, data.qpos.ctypes.data,
            data.qvel.ctypes.data, data.qfrc_bias.ctypes.data, data.qfrc_passive.ctypes.data]
    Iv = np.array(head + list(arm.dof_adr) + list(ti), dtype=np.int64)
    W = np.concatenate([kp, kd, hB, np.zeros(3 * model.nv), tf]).astype(float)
    return Iv, W


@njit
def computed_torque(Iv, W, q, qvel, q_d, qvel_d, qacc_d, out):
    """out = the joint torques (n,) N·m of computed torque at the state after `mj_step1`."""
    n, nv, nc = Iv[N], Iv[NV], Iv[NC]
    dof, ti = Iv[HEAD:HEAD + n], Iv[HEAD + n:HEAD + n + 4 * nc]
    kp, kd, hB = W[:n], W[n:2 * n], W[2 * n:2 * n + nv]
    a_full, f, v_full = W[2 * n + nv:2 * n + 2 * nv], W[2 * n + 2 * nv:2 * n + 3 * nv], W[2 * n + 3 * nv:2 * n + 4 * nv]
    tf = W[2 * n + 4 * nv:]
    qpos, vel = _f64(Iv[QPOS], Iv[NQ]), _f64(Iv[QVEL], nv)
    bias, passive = _f64(Iv[BIAS], nv), _f64(Iv[PASSIVE], nv)
    a_full[:] = 0.0
    for i in range(n):
        a_full[dof[i]] = qacc_d[i] + kp[i] * (q_d[i] - q[i]) + kd[i] * (qvel_d[i] - qvel[i])
    if nc > 0:  # the joints the arm drives accelerate with it (chain rule)
        v_full[:] = vel
        _motion(qpos, v_full, a_full, ti, tf)
    _mulM(Iv[MP], Iv[DP], f.ctypes.data, a_full.ctypes.data)  # f = M a
    for k in range(nv):
        f[k] += bias[k] - passive[k] + hB[k] * a_full[k]
    if nc > 0:
        _fold(qpos, ti, tf, f.reshape(1, nv))
    for i in range(n):
        out[i] = f[dof[i]]
