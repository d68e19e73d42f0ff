"""Joint controllers: desired joint state (q_d, q̇_d, q̈_d) -> joint torques (N·m) for torque motors.

A controller is bound once to an arm, its MuJoCo model and the `MjData` the physics runs on
(`bind`), which returns a control law `law(q, qvel, q_d, qvel_d, qacc_d) -> τ` (n,) N·m,
evaluated after `mj_step1` has computed the position- and velocity-dependent quantities (mass
matrix, `qfrc_bias`, `qfrc_passive`) at the current state in that data. Joint angles in rad,
velocities rad/s, accelerations rad/s².

- `ComputedTorque` (default): inverse dynamics of the commanded acceleration
      a = q̈_d + Kp (q_d − q) + Kd (q̇_d − q̇)
      τ = (M(q) + h B) a + c(q, q̇) + g(q) − τ_passive(q, q̇)
  with M from `mj_mulM`, c + g = `qfrc_bias`, τ_passive = `qfrc_passive` (joint damping −B q̇),
  and h B the joint damping that MuJoCo's Euler integrator applies implicitly (the step solves
  (M + h B) q̈ = f, see `mj_EulerSkip`): with it the arm's acceleration is exactly a, and the
  error obeys ë + Kd ė + Kp e = 0 per joint. Kp in 1/s², Kd in 1/s (the model's inertia
  supplies the N·m): default ω = 30 rad/s, critically damped: Kp = ω² = 900, Kd = 2ω = 60.
- `JointPD`: τ = Kp (q_d − q) + Kd (q̇_d − q̇) + g(q) (gravity compensation, optional), a
  position servo per joint with no model of the arm's inertia; Kp in N·m/rad, Kd in N·m·s/rad.
  Default gains from the inertia the joint sees at the start posture: Kp_i = ω² M_ii(q0),
  Kd_i = 2ζω M_ii(q0), ω = 20 rad/s, ζ = 1.
- `NoControl` ("off"): zero torque; the arm moves only under gravity and its passive damping.

- `Muscles` ("muscles", the default for a muscle-driven arm): the torques of `ComputedTorque`,
  produced by the muscles (`armik.muscles.MuscleDrive`: static optimization, then the
  excitations that reach the activations through MuJoCo's activation dynamics).

With a model's couplings (joint equalities), the dependent joints accelerate with their drivers
and their torques count at the drivers (`set_motion`, `reduce`). Torques are clipped to the
motors' limits by `Motors`.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from armik.arm import Arm, muscle_actuators
from armik.errors import ArmikError

Law = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


class Motors:
    """The torque motor on each of the arm's joints: torque -> `ctrl`, clipped to the limits.

    Each arm joint needs exactly one actuator with a joint transmission, fixed gain and no bias
    or activation dynamics (a `<motor>`). `limit_low`, `limit_high` (n,) N·m: the joint torques
    the motors can give (ctrlrange and forcerange times gear, within the joint's actuatorfrcrange;
    ±inf when unlimited).
    """

    def __init__(self, arm: Arm, model: mujoco.MjModel) -> None:
        """Find each arm joint's motor.

        Args:
            arm: the arm.
            model: the model to simulate (the arm's, or a copy of it).

        Raises:
            ArmikError: unless each joint has exactly one plain torque motor with a nonzero gain and gear.
        """
        ids = []
        for name, j in zip(arm.joint_names, arm.joint_ids, strict=True):
            acts = [a for a in range(model.nu)
                    if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and model.actuator_trnid[a, 0] == j]
            if len(acts) != 1:
                hint = ("; a muscle-driven arm uses controller='muscles'" if muscle_actuators(model).size else
                        f"; add a <motor joint=\"{name}\"/> to the MJCF (armik.with_motors replaces actuators, it "
                        "adds none)" if not acts else "")
                raise ArmikError(f"joint {name!r} needs exactly one torque motor (an actuator on the joint) to be "
                                 f"simulated with this controller, found {len(acts)}{hint}")
            a = acts[0]
            if not _plain_motor(model, a):
                raise ArmikError(f"the actuator on joint {name!r} is not a plain torque motor (fixed gain, no bias, "
                                 "no activation dynamics); the controllers here compute torques: "
                                 "armik.with_motors(arm) gives the arm with torque motors in their place "
                                 "(armik reach: --motors)")
            ids.append(a)
        self.ids = np.array(ids)
        gain = model.actuator_gainprm[self.ids, 0]
        gear = model.actuator_gear[self.ids, 0]
        if np.any(gain * gear == 0):
            raise ArmikError("a motor with zero gain or gear cannot apply torque")
        self.scale = gain * gear  # joint torque per unit ctrl (N·m)
        lo, hi = np.full(arm.n, -np.inf), np.full(arm.n, np.inf)
        for lim, rng in ((model.actuator_ctrllimited[self.ids], model.actuator_ctrlrange[self.ids] * gain[:, None]),
                         (model.actuator_forcelimited[self.ids], model.actuator_forcerange[self.ids])):
            on = lim.astype(bool)
            lo[on] = np.maximum(lo[on], rng[on, 0])
            hi[on] = np.minimum(hi[on], rng[on, 1])
        # actuator force in [lo, hi] times gear; a negative gear swaps the ends
        low, high = np.minimum(lo * gear, hi * gear), np.maximum(lo * gear, hi * gear)
        # and the joint's own actuatorfrcrange, where MuJoCo clamps the total actuator force on it
        joint = model.jnt_actfrclimited[arm.joint_ids].astype(bool)
        self.limit_low = np.where(joint, np.maximum(low, model.jnt_actfrcrange[arm.joint_ids, 0]), low)
        self.limit_high = np.where(joint, np.minimum(high, model.jnt_actfrcrange[arm.joint_ids, 1]), high)
        self._slice = _as_slice(self.ids)

    def apply(self, data: mujoco.MjData, tau: np.ndarray) -> np.ndarray:
        """Clip joint torques to the motors' limits and write the controls into `data.ctrl`.

        Args:
            data: the simulation's data.
            tau: the wanted joint torques (n,) N·m.

        Returns:
            The joint torques applied (n,) N·m.
        """
        tau = np.minimum(np.maximum(tau, self.limit_low), self.limit_high)  # np.clip, cheaper
        data.ctrl[self._slice] = tau / self.scale
        return tau

    def hold_controls(self, data: mujoco.MjData) -> None:
        """Keep this control step's torques for another physics step (a zero-order hold: `ctrl` stays).

        Args:
            data: the simulation's data.
        """


def with_motors(arm: Arm) -> Arm:
    """The arm on a copy of its model whose actuators on the arm's joints are torque motors: a robot
    model's position servos (`<position>`, `<general>` with an affine bias) become what armik's
    controllers drive. Each keeps its joint and gear; its force is then gain 1 × ctrl, no bias, no
    activation dynamics, within the force range it had (`forcerange` where limited; the joint's
    `actuatorfrcrange` still applies). Joints without an actuator get none. The arm given is unchanged.

    Args:
        arm: an `armik.Arm`.

    Returns:
        A new Arm (same site and joints) for `simulate_reach`; its `source` is None (a model in memory).
    """
    if not isinstance(arm, Arm):
        raise ArmikError(f"with_motors takes an armik.Arm (armik.Arm.load(...)), got {arm!r}")
    model = copy.copy(arm.model)
    for a in range(model.nu):
        if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or model.actuator_trnid[a, 0] not in arm.joint_ids:
            continue
        if _plain_motor(model, a):
            continue  # already a torque motor: its ctrlrange stays its limit
        if model.actuator_actadr[a] >= 0:  # a state of its own (timeconst): MuJoCo would take it for the force
            raise ArmikError(f"the actuator on joint {_joint_name(model, int(model.actuator_trnid[a, 0]))!r} has "
                             "activation dynamics (e.g. a <position> with timeconst); with_motors cannot turn "
                             "it into a torque motor: put a <motor joint=... gear=1> in its place in the MJCF")
        model.actuator_gaintype[a], model.actuator_biastype[a] = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_NONE
        model.actuator_dyntype[a] = mujoco.mjtDyn.mjDYN_NONE
        model.actuator_gainprm[a] = 0.0
        model.actuator_gainprm[a, 0] = 1.0
        model.actuator_biasprm[a] = 0.0
        limited = bool(model.actuator_forcelimited[a])
        model.actuator_ctrllimited[a] = limited
        model.actuator_ctrlrange[a] = model.actuator_forcerange[a] if limited else 0.0
    out = Arm(model, site=arm.site, joints=list(arm.joint_names), name=arm.name)
    out.data.qpos[:] = arm.data.qpos  # the joints outside the IK where the arm holds them
    return out


def _joint_name(model: mujoco.MjModel, j: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"


def servo_driven(arm: Arm) -> bool:
    """Whether `with_motors` would make the arm simulable by the torque controllers: each joint has exactly one
    actuator on it, without activation dynamics, and at least one of them is not a torque motor (a robot's
    position servos). False for an arm that already has torque motors, for muscles and for missing actuators.

    Args:
        arm: an `armik.Arm`.
    Returns:
        True when the arm's joint actuators are servos that `with_motors` can replace.
    """
    model, servo = arm.model, False
    for j in arm.joint_ids:
        acts = [a for a in range(model.nu)
                if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and model.actuator_trnid[a, 0] == j]
        if len(acts) != 1 or model.actuator_actadr[acts[0]] >= 0:
            return False
        servo = servo or not _plain_motor(model, acts[0])
    return servo


def _plain_motor(model: mujoco.MjModel, a: int) -> bool:
    """Whether actuator a is a plain torque motor: fixed gain, no bias, no activation dynamics."""
    return (model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
            and model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
            and model.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE)


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """A slice when the indices are contiguous (assignment through a slice is faster)."""
    if idx.size and np.all(np.diff(idx) == 1):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


@contextmanager
def inverse_flags(model: mujoco.MjModel) -> Iterator[mujoco.MjModel]:
    """The model set up for inverse dynamics while the block runs: constraints off (the torque the
    joints need, not what a joint limit, contact or equality would carry) and continuous time
    (MuJoCo's discrete-time correction off); its flags are restored after. (Not a copy: copying a
    model with meshes takes tens of ms, and a copy would miss later changes to the model, e.g. its
    gravity. Like the rest of an `Arm`, not for concurrent use.)

    Args:
        model: the model.

    Yields:
        The same model.
    """
    saved = (model.opt.disableflags, model.opt.enableflags)
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    model.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_INVDISCRETE)
    try:
        yield model
    finally:
        model.opt.disableflags, model.opt.enableflags = saved


def set_motion(arm: Arm, data: mujoco.MjData, q: np.ndarray, qvel: np.ndarray, qacc: np.ndarray) -> None:
    """Write a joint state of the arm into `data`: q with the joints it drives (couplings), and the
    velocities and accelerations of the arm's joints and of those dependents (chain rule); every other
    joint keeps its position in `data`, at rest.

    Args:
        arm: the arm.
        data: data of `arm.model` or of a copy of it (changed in place).
        q: joint angles (n,) rad; qvel (n,) rad/s; qacc (n,) rad/s².
    """
    arm.write_q(data.qpos, q)
    data.qvel[:] = 0.0
    data.qacc[:] = 0.0
    data.qvel[arm.dof_adr] = qvel
    data.qacc[arm.dof_adr] = qacc
    if len(arm.couplings):
        arm.couplings.motion(data.qpos, data.qvel, data.qacc)


def reduce(arm: Arm, qpos: np.ndarray, force: np.ndarray) -> np.ndarray:
    """A generalized force (nv,) as torques on the arm's joints: each dependent joint's share moved to
    its driver by the chain rule (τ = Cᵀ f, C = ∂q/∂q_arm), which also drops the equality constraint
    forces, which do no work along the couplings.

    Args:
        arm: the arm.
        qpos: the posture (couplings applied).
        force: a generalized force of the model (nv,) (N·m for hinges).

    Returns:
        The torques on the arm's joints (n,) N·m.
    """
    if not len(arm.couplings):
        return force[arm.dof_adr].copy()
    row = force[None, :].copy()
    arm.couplings.chain_rule(qpos, row)
    return row[0, arm.dof_adr]


def check_torques(tau: np.ndarray, qvel: np.ndarray, qacc: np.ndarray) -> None:
    """Refuse the inverse dynamics of a motion whose torques are not finite: finite velocities or
    accelerations so large that M q̈ + c(q, q̇) overflows (a mistake of units or scale, not a motion).

    Args:
        tau: the torques (N·m); qvel, qacc: the motion's velocities (rad/s) and accelerations (rad/s²).
    Raises:
        ArmikError: naming how large they were.
    """
    if not np.all(np.isfinite(tau)):
        raise ArmikError(f"the torques of this motion overflow: |qvel| up to {np.max(np.abs(qvel)):.3g} rad/s and "
                         f"|qacc| up to {np.max(np.abs(qacc)):.3g} rad/s²; give a moving arm's velocities and "
                         "accelerations (rad/s, rad/s²)")


def implicit_damping(model: mujoco.MjModel) -> np.ndarray:
    """h·B: the joint damping the integrator treats implicitly in one step.

    Euler (and RK4, which `mj_step2` runs as Euler) solves (M + h·diag(B)) q̈ = f unless the
    eulerdamp or damper flag is off; implicitfast/implicit put −h·∂f/∂q̇ = h B there too.

    Args:
        model: the model (its timestep h in s, dof damping B in N·m·s/rad, integrator and flags).

    Returns:
        h·B (nv,) in N·m·s/rad × s = kg·m² for hinges (zero when the integrator adds none).
    """
    opt = model.opt
    euler_like = opt.integrator in (mujoco.mjtIntegrator.mjINT_EULER, mujoco.mjtIntegrator.mjINT_RK4)
    if (opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_DAMPER)
            or (euler_like and opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP))):
        return np.zeros(model.nv)
    return opt.timestep * model.dof_damping.copy()


def gravity_torque_law(model: mujoco.MjModel, data: mujoco.MjData, dof: np.ndarray) -> Callable[[], np.ndarray]:
    """g(q): the joint torques (N·m) that hold the current posture against gravity.

    τ_g = −(Σ_b m_b J_b)ᵀ g_vec = −M_total J_comᵀ g_vec, with J_com the Jacobian of the centre of
    mass of the whole model (`mj_jacSubtreeCom` of the world body); needs `mj_comPos` (done by
    `mj_step1`).

    Args:
        model: the model.
        data: the data whose current posture the law reads.
        dof: the dof indices of the joints to give torques for.

    Returns:
        A function of no arguments returning those joints' gravity torques (len(dof),) N·m now.
    """
    jac = np.zeros((3, model.nv))
    weight = -float(model.body_subtreemass[0]) * model.opt.gravity  # −M_total g_vec (N)

    def g() -> np.ndarray:
        mujoco.mj_jacSubtreeCom(model, data, jac, 0)
        return weight @ jac[:, dof]

    return g


@dataclass(frozen=True)
class ComputedTorque:
    """Computed-torque control: τ = (M + hB)(q̈_d + Kp e + Kd ė) + qfrc_bias − qfrc_passive.

    kp (1/s²) and kd (1/s): scalars or one per joint; the closed loop per joint is
    ë + Kd ė + Kp e = 0 (default ω = 30 rad/s, ζ = 1: Kp = 900, Kd = 60).
    """

    kp: float | Sequence[float] = 900.0
    kd: float | Sequence[float] = 60.0
    name: str = "computed_torque"

    def bind(self, arm: Arm, model: mujoco.MjModel, data: mujoco.MjData, q0: np.ndarray) -> Law:
        """The control law for one simulation.

        Args:
            arm: the arm.
            model: the simulated model.
            data: the simulation's data, which `mj_step1` updates before each call of the law.
            q0: the start posture (n,) rad.

        Returns:
            law(q, qvel, q_d, qvel_d, qacc_d) -> τ: the joint torques (n,) N·m from the state (rad,
            rad/s) and the desired state (rad, rad/s, rad/s²).
        """
        kp, kd = _gains("kp", self.kp, arm.n), _gains("kd", self.kd, arm.n)
        hB = implicit_damping(model)
        if COMPILED_LAW:
            return _compiled_law(arm, model, data, kp, kd, hB)
        dof = _as_slice(arm.dof_adr)
        a_full, f, v_full = np.zeros(model.nv), np.zeros(model.nv), np.zeros(model.nv)
        bias, passive = data.qfrc_bias, data.qfrc_passive  # views, updated by mj_step1
        mulM, add, sub = mujoco.mj_mulM, np.add, np.subtract
        coupled = len(arm.couplings) > 0

        def law(q: np.ndarray, qvel: np.ndarray, q_d: np.ndarray, qvel_d: np.ndarray,
                qacc_d: np.ndarray) -> np.ndarray:
            a = qacc_d + kp * (q_d - q) + kd * (qvel_d - qvel)
            a_full[dof] = a
            if coupled:  # the joints the arm drives accelerate with it (chain rule)
                v_full[:] = data.qvel
                arm.couplings.motion(data.qpos, v_full, a_full)
            mulM(model, data, f, a_full)  # f = M a
            add(f, bias, out=f)
            sub(f, passive, out=f)
            add(f, hB * a_full, out=f)
            return reduce(arm, data.qpos, f) if coupled else f[dof].copy()

        return law


COMPILED_LAW = True
"""Computed torque's law in compiled code (`_compiled_law`, the same arithmetic in one numba call); False:
the numpy law above (the oracle of tests/test_simulate.py)."""


def _compiled_law(arm: Arm, model: mujoco.MjModel, data: mujoco.MjData, kp: np.ndarray, kd: np.ndarray,
                  hB: np.ndarray) -> Law:
    """ComputedTorque's law as one numba call (`armik.control_compiled.computed_torque`), on MuJoCo's
    arrays by address."""
    from armik.control_compiled import computed_torque, tables

    Iv, W = tables(arm, model, data, kp, kd, hB)
    out = np.zeros(arm.n)

    def law(q: np.ndarray, qvel: np.ndarray, q_d: np.ndarray, qvel_d: np.ndarray,
            qacc_d: np.ndarray) -> np.ndarray:
        computed_torque(Iv, W, q, qvel, q_d, qvel_d, qacc_d, out)
        return out.copy()

    law.tables = (Iv, W, model, data)  # type: ignore[attr-defined]  # alive as long as the law
    return law


@dataclass(frozen=True)
class Muscles(ComputedTorque):
    """Computed-torque control through the muscles: the torques τ of `ComputedTorque` (same gains),
    then static optimization (`armik.muscles`) for the activations that produce them, one step
    of activation dynamics ahead, and the excitations that reach those activations
    (`MuscleDrive`). exponent: p in Σ aᵖ; reserve_weight: cost per (N·m)² of reserve torque.
    """

    exponent: float = 2.0
    reserve_weight: float | None = None  # None: armik.muscles.RESERVE_WEIGHT
    name: str = "muscles"


@dataclass(frozen=True)
class JointPD:
    """Joint-space PD servo: τ = Kp (q_d − q) + Kd (q̇_d − q̇) [+ g(q)].

    kp (N·m/rad), kd (N·m·s/rad): scalars or one per joint; None: Kp_i = ω² M_ii(q0),
    Kd_i = 2ζω M_ii(q0) from the joint-space inertia at the start posture (ω rad/s, ζ).
    gravity_compensation adds g(q), the torque that holds the current posture.
    """

    kp: float | Sequence[float] | None = None
    kd: float | Sequence[float] | None = None
    omega: float = 20.0
    zeta: float = 1.0
    gravity_compensation: bool = True
    name: str = "pd"

    def bind(self, arm: Arm, model: mujoco.MjModel, data: mujoco.MjData, q0: np.ndarray) -> Law:
        """The control law for one simulation.

        Args:
            arm: the arm.
            model: the simulated model.
            data: the simulation's data, which `mj_step1` updates before each call of the law.
            q0: the start posture (n,) rad.

        Returns:
            law(q, qvel, q_d, qvel_d, qacc_d) -> τ: the joint torques (n,) N·m from the state (rad,
            rad/s) and the desired state (rad, rad/s, rad/s²).
        """
        dof = arm.dof_adr
        if self.kp is None or self.kd is None:
            inertia = joint_inertia(arm, model, q0)
        kp = _gains("kp", self.kp, arm.n) if self.kp is not None else self.omega**2 * inertia
        kd = _gains("kd", self.kd, arm.n) if self.kd is not None else 2 * self.zeta * self.omega * inertia
        gravity = gravity_torque_law(model, data, dof) if self.gravity_compensation else None

        def law(q: np.ndarray, qvel: np.ndarray, q_d: np.ndarray, qvel_d: np.ndarray,
                qacc_d: np.ndarray) -> np.ndarray:
            tau = kp * (q_d - q) + kd * (qvel_d - qvel)
            return tau + gravity() if gravity is not None else tau

        return law


@dataclass(frozen=True)
class NoControl:
    """No control: zero torque (the arm falls under gravity, slowed only by joint damping)."""

    name: str = "off"

    def bind(self, arm: Arm, model: mujoco.MjModel, data: mujoco.MjData, q0: np.ndarray) -> Law:
        """The control law for one simulation.

        Args:
            arm: the arm.
            model: the simulated model.
            data: the simulation's data, which `mj_step1` updates before each call of the law.
            q0: the start posture (n,) rad.

        Returns:
            law(q, qvel, q_d, qvel_d, qacc_d) -> τ: the joint torques (n,) N·m from the state (rad,
            rad/s) and the desired state (rad, rad/s, rad/s²).
        """
        zero = np.zeros(arm.n)
        return lambda q, qvel, q_d, qvel_d, qacc_d: zero


Controller = ComputedTorque | Muscles | JointPD | NoControl
CONTROLLERS: dict[str, type] = {"computed_torque": ComputedTorque, "muscles": Muscles, "pd": JointPD,
                                "off": NoControl}


def make_controller(controller: str | Controller) -> Controller:
    """A controller from its name, or as given.

    Args:
        controller: a name in `CONTROLLERS` or a controller object (with `bind` and `name`).

    Returns:
        The controller, with its default gains when given by name.

    Raises:
        ArmikError: for an unknown name or an object that is not a controller.
    """
    if isinstance(controller, str):
        if controller not in CONTROLLERS:
            raise ArmikError(f"unknown controller {controller!r}; choose one of: {', '.join(CONTROLLERS)}")
        return CONTROLLERS[controller]()
    if isinstance(controller, type) and controller in CONTROLLERS.values():
        return controller()  # the class given for an instance: its default gains
    if hasattr(controller, "bind") and hasattr(controller, "name") and not isinstance(controller, type):
        return controller
    raise ArmikError(f"controller must be one of {', '.join(CONTROLLERS)} or a controller object, got {controller!r}")


def joint_inertia(arm: Arm, model: mujoco.MjModel, q: np.ndarray) -> np.ndarray:
    """Diagonal of the joint-space inertia M_ii(q) at a posture, on data of its own.

    Args:
        arm: the arm (joints outside it at their values in `arm.data`).
        model: the model.
        q: the posture (n,) rad.

    Returns:
        M_ii (n,) kg·m² for hinges (kg for slides), armature included.
    """
    data = mujoco.MjData(model)
    data.qpos[:] = arm.data.qpos
    arm.write_q(data.qpos, q)  # with the joints it drives
    mujoco.mj_fwdPosition(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return np.diag(M)[arm.dof_adr].copy()


def _gains(name: str, value: ArrayLike, n: int) -> np.ndarray:
    try:
        g = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise ArmikError(f"{name} must be a number or {n} numbers, got {value!r}") from None
    if not np.all(np.isfinite(g)) or np.any(g < 0):
        raise ArmikError(f"{name} must be non-negative and finite, got {value!r}")
    return g
