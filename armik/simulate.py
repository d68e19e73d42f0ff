"""Reaching in physics: planned hand path -> IK at every control step -> torques -> `mj_step`.

`simulate_reach` runs the lecture's top-down chain in MuJoCo's forward dynamics:

1. Plan: a minimum-jerk straight hand path from the hand at `q0` to the target (`armik.path`),
   or a path you give. A target out of reach is first solved with `armik.solve`; when it is
   `unreachable` the path ends at the closest reachable point that solve found.
2. Joint targets (`joint_trajectory`): at every control step the joints must bring the hand to
   the path's point within tol: `armik.solve` does it, warm-started from the previous step's
   solution moved on by its velocity (second-order extrapolation, clipped to the ranges;
   restarts off, so the joints never jump); when that warm start is already within tol, solve
   would return it unchanged and is skipped. `armik.velocity_ik` gives the feed-forward joint
   velocity for the path's hand velocity, and the joint acceleration is the central difference
   of those velocities. The IK does not depend on the simulated state, so it runs for all
   steps before the physics.
3. Physics (`track`): on a separate `MjData`, at every step `mj_step1` (state-dependent terms),
   the controller's torque (`armik.control`) clipped to the motors' limits into `ctrl`,
   `mj_step2` (actuation, acceleration, integration). The reach starts at rest at `q0`.

After the movement (`duration`) the record goes on for a settling hold (`hold`, default
0.3 s) with the desired posture held at the path's end.

Gravity: the human arm moves under gravity (−z); the planar arm moves in the horizontal plane,
supported like a manipulandum, so gravity acts along its hinge axes and does no work on it: its
gravity torques are zero and its torques are all inertial, Coriolis and damping.
`inverse_dynamics` gives the torques a joint trajectory needs, split into the gravitational part
and the rest. Units: m, s, rad, N·m.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from armik import control
from armik.arm import Arm, muscle_actuators
from armik.budget import check_simulation
from armik.errors import ArmikError, SimulationInterrupted, positive, real_array
from armik.ik.methods import METHOD_INFO
from armik.ik.options import check_keywords, method_options, whole
from armik.ik.result import IKResult, Status
from armik.ik.solve import solve, velocity_at, velocity_ik, velocity_options
from armik.muscle_drive import MuscleDrive, MuscleLog
from armik.path import HandPath, PathLike, as_path, plan_path, time_grid

HOLD_S = 0.3
"""Default settling hold after the movement (s)."""

SETTLE_TOL_M = 1e-3
"""Default final hand distance (m) to a reachable target that counts as `converged`."""
PATH_END_TOL_M = 1e-6
"""A user path given with a target must end within this (m) of it (else: which one is the goal?)."""

STEP_IK_DEFAULTS: dict[str, Any] = {"tol": 1e-5, "max_iter": 20, "restarts": 0}
NOT_FOR_A_REACH = ("orientation", "secondary", "posture")
"""`solve` options that `simulate_reach` refuses (`_check_methods_and_budget` says why)."""
"""The per-step IK's tolerance (m), step budget and restarts, unless given in **ik_options."""

VELOCITY_METHOD = "adaptive_dls"
"""The feed-forward velocity IK: adaptive DLS (Chiaverini 1997) is the exact J⁺ẋ away from
singularities and damped near them. Plain DLS (λ = 0.05 m) delivers only σ²/(σ² + λ²) of the
hand velocity along each singular direction; as feed-forward that costs 1-2 mm of tracking
(measured: 1.6-2.0 mm largest tracking error with "dls", 0.1-0.25 mm with "adaptive_dls")."""

PROGRESS_STEPS = 50_000
"""Runs of this many steps or more (100 s at 2 ms) show a progress bar by default (on a terminal)."""
TICK = 1000
"""Steps between progress-bar updates."""

HELD_ARMATURE = 1e4
"""Armature (kg·m², kg for a slide) a simulation gives the dofs it holds still (`_held`: a floating base; for
the muscles controller also the joints outside the arm and its couplings)."""

MIN_STEPS = 10
"""A movement needs at least this many control steps."""

START_TOL_M = 1e-3
"""A user-given path must start this close to the hand at q0 (m)."""

_SKIP_CONVERGED_SOLVES = True  # see joint_trajectory; False calls solve at every step (same result)


def _empty() -> np.ndarray:
    return np.zeros((0, 0))  # the muscle arrays of a SimResult made without them


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """Desired joint states over time from the IK, one row per control step.

    time (N,) s; q (N, n) rad; qvel (N, n) rad/s; qacc (N, n) rad/s²; hand (N, 3) m: the hand
    path the IK followed (then held); ik_error (N,) m: the IK's distance to it at each step.
    """

    time: np.ndarray
    q: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    hand: np.ndarray
    ik_error: np.ndarray

    @property
    def dt(self) -> float:
        """The control step (s)."""
        return float(self.time[1] - self.time[0])


@dataclass(frozen=True, eq=False)
class Tracked:
    """What the simulated arm did, one row per step: q (N, n) rad, qvel (N, n) rad/s, qacc (N, n) rad/s²
    (the step's acceleration, (q̇ₖ₊₁ − q̇ₖ)/dt), endpoint (N, 3) m; applied (N, n) N·m: what the
    actuators and reserves applied in MuJoCo (motors: the controller's torques clipped to their limits);
    torque (N, n) N·m: the rigid-body joint torque of the motion, and the terms that make up the rest
    of what the actuators gave (`torque_terms`): armature, damping and constraint (N, n) N·m; muscles:
    the muscles' log with the muscles controller (else None)."""

    q: np.ndarray
    qvel: np.ndarray
    endpoint: np.ndarray
    applied: np.ndarray
    qacc: np.ndarray
    torque: np.ndarray
    armature: np.ndarray
    damping: np.ndarray
    constraint: np.ndarray
    muscles: MuscleLog | None = None


@dataclass(frozen=True, eq=False)
class SimResult:
    """The outcome of `simulate_reach`: per-step arrays (row k at time k·dt) and a summary.

    time (N,) s, from 0 to duration + hold; q, qvel (N, n) rad, rad/s: the simulated joints;
    q_desired, qvel_desired, qacc_desired (N, n): what the IK asked for; endpoint (N, 3) m: the
    simulated hand; endpoint_desired (N, 3) m: the planned hand path (held after the movement);
    distance (N,) m: hand to target; qacc (N, n) rad/s²: the simulated acceleration from row k to
    row k+1. Torques (N, n) N·m, from row k to row k+1: torque, the rigid-body joint torque of the
    simulated motion, M(q) q̈ + c(q, q̇) + g(q) less what joint limits and contacts carried (the torque
    the muscles would make; `mj_inverse` of the motion on the model without armature and damping, when
    no constraint acts); applied_torque, what the motors applied (after clipping to their limits) =
    torque + armature_torque + damping_torque − constraint_torque: armature_torque, A q̈, and
    damping_torque, B q̇ + h B q̈, are the numerical aids' share (`torque_terms`), constraint_torque
    what joint limits, contacts (the arm against the body) and dry joint friction gave (MuJoCo solves a
    joint's `frictionloss` as a constraint: a robot model's friction appears here, and the computed-torque
    law does not compensate it).
    status: `converged` (final distance ≤ settle_tol), `unreachable` (the target is out of reach:
    the plan ended at the closest reachable point, `reach_point`, and the hand got there within
    settle_tol), `singular` (the solve for the target stalled at a singularity; the plan ended where it
    stalled, and the hand got there), `max_iter` (the hand was not within settle_tol of where it was
    sent at the end of the hold).
    method, controller (names); target (3,) m; reach_point (3,) m: the planned end; joint_names;
    arm (name); duration, hold, dt (s: the control step; the physics ran at dt / substeps, and a row's torques and
    qacc are those of its first physics step); path: the planned `HandPath`; torque_low, torque_high
    (n,) N·m: the motors' limits (the human arm's: the subject's strength); ik: the `IKResult` of
    solving for the target from q0 (it sets the planned end; a redundant arm that follows the path gets
    there in a posture of its own, `q[-1]`). `note`: what the reach needed beyond the subject's strength, if anything.
    With the muscles controller: muscles (names); activation, excitation (N, m) 0-1 and
    muscle_force (N, m) N (tension) per muscle; reserve (N, n) N·m (N for a slide joint), the reserve torques (included
    in `applied_torque`, zero where the muscles sufficed). A torque-driven reach has m = 0 and zero reserves.
    """

    time: np.ndarray
    q: np.ndarray
    qvel: np.ndarray
    q_desired: np.ndarray
    qvel_desired: np.ndarray
    qacc_desired: np.ndarray
    endpoint: np.ndarray
    endpoint_desired: np.ndarray
    distance: np.ndarray
    torque: np.ndarray
    status: Status
    method: str
    controller: str
    target: np.ndarray
    reach_point: np.ndarray
    joint_names: tuple[str, ...]
    arm: str
    duration: float
    hold: float
    dt: float
    path: HandPath
    torque_low: np.ndarray
    torque_high: np.ndarray
    ik: IKResult
    qacc: np.ndarray = field(default_factory=_empty)
    applied_torque: np.ndarray = field(default_factory=_empty)
    armature_torque: np.ndarray = field(default_factory=_empty)
    damping_torque: np.ndarray = field(default_factory=_empty)
    constraint_torque: np.ndarray = field(default_factory=_empty)
    muscles: tuple[str, ...] = ()
    activation: np.ndarray = field(default_factory=_empty)
    excitation: np.ndarray = field(default_factory=_empty)
    muscle_force: np.ndarray = field(default_factory=_empty)
    reserve: np.ndarray = field(default_factory=_empty)
    substeps: int = 1

    @property
    def moving(self) -> np.ndarray:
        """Boolean mask (N,) of the rows of the movement (t ≤ duration), without the hold."""
        return self.time <= self.duration + 1e-9

    @property
    def final_distance(self) -> float:
        """Hand to target at the end of the record (m)."""
        return float(self.distance[-1])

    @property
    def hand_velocity(self) -> np.ndarray:
        """Simulated hand velocity (N, 3) m/s (second-order finite differences of `endpoint`)."""
        return np.gradient(self.endpoint, self.dt, axis=0, edge_order=2)

    @property
    def hand_speed(self) -> np.ndarray:
        """Simulated hand speed (N,) m/s."""
        return np.linalg.norm(self.hand_velocity, axis=1)

    @property
    def peak_speed(self) -> float:
        """Largest simulated hand speed (m/s)."""
        return float(self.hand_speed.max())

    @property
    def mean_speed(self) -> float:
        """Straight-line distance the hand covered (start to end of the record) / duration (m/s)."""
        return float(np.linalg.norm(self.endpoint[-1] - self.endpoint[0]) / self.duration)

    @property
    def path_deviation(self) -> float:
        """Largest distance (m) of the simulated hand from the straight line start -> reach_point."""
        return float(line_deviation(self.endpoint, self.endpoint[0], self.reach_point).max())

    @property
    def slides(self) -> tuple[int, ...]:
        """The indices of the slide joints (their q is m, their torque N), as in the IK's result."""
        return self.ik.slides

    @property
    def peak_torque(self) -> np.ndarray:
        """Largest |torque| (rigid-body) per joint (n,) N·m."""
        return np.abs(self.torque).max(axis=0)

    @property
    def saturated(self) -> np.ndarray:
        """Per joint (n,) bool: the controller asked for more than the motor's limit (`torque_low`,
        `torque_high`) at some step, so the motor gave only its limit."""
        if not len(self.applied_torque):
            return np.zeros(len(self.joint_names), dtype=bool)
        return np.asarray(np.any(self._at_limit(), axis=0))

    def _at_limit(self) -> np.ndarray:
        """(N, n) bool: the steps at which each motor gave its limit (to 1e-9 relative; unlimited motors,
        ±inf, never)."""
        bounded = np.isfinite(self.torque_low), np.isfinite(self.torque_high)  # unlimited motors: ±inf
        low_at = np.where(bounded[0], self.torque_low, 0.0)
        high_at = np.where(bounded[1], self.torque_high, 0.0)
        low = bounded[0] & (self.applied_torque <= low_at + 1e-9 * np.maximum(1.0, np.abs(low_at)))
        high = bounded[1] & (self.applied_torque >= high_at - 1e-9 * np.maximum(1.0, np.abs(high_at)))
        return np.asarray(low | high)

    @property
    def note(self) -> str:
        """What the reach needed beyond the motors' limits (the human arm's: the subject's published
        strength, `anthropometry.STRENGTH_NM`), joint by joint, or "" when the motors sufficed."""
        if not self.saturated.any():
            return ""
        parts = []
        for j in np.flatnonzero(self.saturated):
            lo, hi = self.torque_low[j], self.torque_high[j]
            part = (f"{self.joint_names[j]} (limits {lo:.1f} … {hi:.1f} N·m, rigid-body torque "
                    f"{self.torque[:, j].min():.1f} … {self.torque[:, j].max():.1f} N·m")
            aids = self._aids_at_limit(int(j))
            parts.append(part + (f", and the joint's damping and armature (the model's `damping` and `armature`: "
                                 f"damping_torque, armature_torque) up to {aids:.1f} N·m more where the motor was "
                                 "at its limit)"
                                 if aids > 0.05 * max(abs(lo), abs(hi), 1e-9) else ")"))
        return "the reach needs more torque than the motors can give at " + "; ".join(parts)

    @property
    def stopped_short(self) -> str:
        """Why the hand ended short of where it was sent (status max_iter), when constraint torques held it
        over the last tenth of the rows: dry joint friction (`frictionloss`), joint limits or contacts, which
        the controllers do not compensate (a PD or computed-torque law without integral action stops where
        its feedback torque equals the friction); "" otherwise."""
        if self.status is not Status.MAX_ITER or not len(self.constraint_torque):
            return ""
        tail = np.abs(self.constraint_torque[-max(1, len(self.constraint_torque) // 10):]).max(axis=0)
        scale = max(float(np.abs(self.applied_torque).max()) if len(self.applied_torque) else 0.0, 1e-9)
        held = [j for j in np.argsort(-tail) if tail[j] > 1e-3 * scale]
        if not held:
            return ""
        short = float(np.linalg.norm(self.endpoint[-1] - self.reach_point))
        joints = ", ".join(f"{self.joint_names[j]} {tail[j]:.3g} N·m" for j in held[:3])
        return (f"the hand stopped {short * 1e3:.1f} mm from where it was sent, held by constraint torques (dry joint "
                f"friction `frictionloss`, joint limits or contacts, which the controller does not compensate): "
                f"{joints}")

    def _aids_at_limit(self, j: int) -> float:
        """The largest |damping + armature torque| (N·m) of joint j at the steps its motor was at a limit:
        what the motor spent beyond the rigid-body torque there (the reason when that torque is within limits)."""
        at = self._at_limit()[:, j]
        if not at.any() or not len(self.damping_torque) or not len(self.armature_torque):
            return 0.0
        return float(np.max(np.abs(self.damping_torque[at, j] + self.armature_torque[at, j])))

    def to_columns(self) -> dict[str, np.ndarray]:
        """The reach's columns, one array per column, one entry per time step: what `to_frame` tabulates.

        Columns: `arm`, `method`, `controller`, `status` (on every row); `time_s` (s); per joint
        `<joint>_deg` (simulated angle, degrees), `<joint>_desired_deg` (the IK's), `<joint>_deg_per_s`
        (simulated velocity, deg/s), `<joint>_torque_Nm` (the rigid-body torque, N·m, from this row to
        the next), `<joint>_applied_torque_Nm` (what the motor applied), `<joint>_armature_Nm`,
        `<joint>_damping_Nm` and `<joint>_constraint_Nm` (its terms, `SimResult`; a slide joint's in m,
        m/s and N: `tables.joint_columns`); `endpoint_x_m`/`_y_m`/
        `_z_m` (simulated hand, m), `endpoint_desired_x_m`... (the planned path, m), `distance_m`
        (hand to target, m), `hand_speed_m_per_s` (m/s) and `moving`
        (True during the movement, False in the hold); muscle-driven reaches add `<muscle>_activation`
        (0-1), `<muscle>_force_N` (tension) and `<joint>_reserve_Nm`.

        Returns:
            name -> (len(time),) array, in that order.
        """
        from armik import tables

        n, names, sl = self.q.shape[1], self.joint_names, self.slides
        columns: dict[Any, Any] = {
            "time_s": self.time,
            tuple(tables.joint_columns(names, n, "_deg", sl)): tables.readable(self.q, sl),
            tuple(tables.joint_columns(names, n, "_desired_deg", sl)): tables.readable(self.q_desired, sl),
            tuple(tables.joint_columns(names, n, "_deg_per_s", sl)): tables.readable(self.qvel, sl),
            tuple(tables.joint_columns(names, n, "_torque_Nm", sl)): self.torque,
            tuple(tables.joint_columns(names, n, "_applied_torque_Nm", sl)): self.applied_torque,
            tuple(tables.joint_columns(names, n, "_armature_Nm", sl)): self.armature_torque,
            tuple(tables.joint_columns(names, n, "_damping_Nm", sl)): self.damping_torque,
            tuple(tables.joint_columns(names, n, "_constraint_Nm", sl)): self.constraint_torque,
            tuple(tables.vector_columns("endpoint", "m")): self.endpoint,
            tuple(tables.vector_columns("endpoint_desired", "m")): self.endpoint_desired,
            "distance_m": self.distance, "hand_speed_m_per_s": self.hand_speed, "moving": self.moving}
        if self.muscles:  # muscle-driven: each muscle's activation and tension, each joint's reserve
            columns[tuple(f"{m}_activation" for m in self.muscles)] = self.activation
            columns[tuple(f"{m}_force_N" for m in self.muscles)] = self.muscle_force
            columns[tuple(tables.joint_columns(names, n, "_reserve_Nm", sl))] = self.reserve
        return tables.flat(columns, constants={"arm": self.arm, "method": self.method,
                                               "controller": self.controller, "status": self.status.value})

    def to_frame(self) -> Any:
        """The reach as a tidy pandas DataFrame, one row per time step (row k at time k·dt): `to_columns`.

        Needs pandas (`pip install "armik[analysis]"`).

        Returns:
            The DataFrame (len(time) rows).

        Raises:
            ArmikError: without pandas.
        """
        from armik import tables

        return tables.frame(self.to_columns())

    def __repr__(self) -> str:
        return (f"SimResult(status={self.status.value!r}, arm={self.arm!r}, controller={self.controller!r}, "
                f"final_distance={self.final_distance:.3g} m, peak_speed={self.peak_speed:.3g} m/s, "
                f"peak_torque=[{', '.join(f'{v:.2f}' for v in self.peak_torque)}] N·m)")


def line_deviation(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of each point from the straight line through a and b.

    Args:
        points: (N, 3) m.
        a, b: two points (3,) m on the line; when a = b, the distances are from a.

    Returns:
        (N,) m.
    """
    d = b - a
    rel = points - a
    L = float(np.linalg.norm(d))
    if L == 0:
        return np.linalg.norm(rel, axis=1)
    u = d / L
    return np.linalg.norm(rel - np.outer(rel @ u, u), axis=1)


# --- the steps ---------------------------------------------------------------------------

def joint_trajectory(arm: Arm, path: HandPath, q0: np.ndarray, method: str = "dls", hold_steps: int = 0,
                     velocity_method: str = VELOCITY_METHOD, tick: Callable[[int], Any] | None = None,
                     **ik_options: Any) -> JointTrajectory:
    """Desired joint states for a hand path (3-D positions): IK at every step, then `hold_steps` rows held.

    Each step: q = solve(arm, x(t), q0=guess, method, tol, max_iter,
    restarts=0).q with the warm start guess = clip(q_prev + (1.5 q̇_prev − 0.5 q̇_prev2)·dt), the
    previous solution moved on by its velocity (second-order Adams-Bashforth extrapolation);
    q̇ = velocity_ik(arm, q, ẋ(t), velocity_method) (a joint pinned at a limit
    gets no velocity pushing it outward); q̈ = central differences of q̇. `ik_options`: method
    options (e.g. damping) and `solve` options (defaults `STEP_IK_DEFAULTS`) for the position
    IK; the velocity IK gets the method options only when velocity_method == method.
    Leaves `arm.data` at the last posture.

    When the warm start already reaches the path point within `tol`, `solve` would return it
    unchanged after its first convergence check (0 iterations); that check is made here with
    one forward-kinematics call instead, and `solve` runs only when it fails: the same q, for
    a fraction of the cost (most steps, thanks to the velocity predictor). Not with an
    `orientation` task, whose test includes the rotation.

    Args:
        arm: the arm.
        path: the hand path, 3-D positions (m) on the control grid.
        q0: the start posture (n,) rad, the first warm start.
        method: the position IK's method.
        hold_steps: rows held at the end posture, at rest, after the path.
        velocity_method: the velocity IK's method.
        tick: called with `TICK` every `TICK` steps (a progress bar's update), or None.
        **ik_options: method and `solve` options (tol in m).

    Returns:
        The `JointTrajectory`: len(path) + hold_steps rows of time (s), q (rad), qvel (rad/s),
        qacc (rad/s²), hand (m) and the IK's error (m).
    """
    solve_opts = {**STEP_IK_DEFAULTS, **ik_options}
    vel_opts = ({k: v for k, v in ik_options.items() if k in METHOD_INFO[method].options}
                if velocity_method == method else {})
    dt = path.dt
    n_move, n = len(path), len(path) + hold_steps
    q, qvel = np.zeros((n, arm.n)), np.zeros((n, arm.n))
    err = np.zeros(n)
    q_prev, v_prev = np.asarray(q0, dtype=float), np.zeros(arm.n)
    v_prev2 = v_prev
    limits = solve_opts.get("limits", True)
    lower, upper = (arm.lower, arm.upper) if limits else (np.full(arm.n, -np.inf), np.full(arm.n, np.inf))
    tol, dims = float(solve_opts["tol"]), arm.task_dims
    shortcut = _SKIP_CONVERGED_SOLVES and solve_opts.get("orientation") is None
    velocity_ik(arm, q_prev, path.velocity[0][:dims], method=velocity_method, **vel_opts)  # checks them, once
    vopts = velocity_options(velocity_method, True, vel_opts)
    velocity = np.ascontiguousarray(path.velocity[:, :dims], dtype=np.float64)
    for k in range(n_move):
        guess = np.clip(q_prev + (1.5 * v_prev - 0.5 * v_prev2) * dt, lower, upper)
        gap = np.inf
        if shortcut:
            arm.set_q(guess)
            gap = float(np.linalg.norm(path.position[k, :dims] - arm.endpoint()[:dims]))
        if gap <= tol:
            qk, ek = guess, gap
        else:
            r = solve(arm, path.position[k], q0=guess, method=method, **solve_opts)
            qk, ek = r.q, r.error
        v = velocity_at(arm, vopts, np.ascontiguousarray(qk, dtype=np.float64), velocity[k])
        pinned = ((qk <= lower) & (v < 0)) | ((qk >= upper) & (v > 0))
        v[pinned] = 0.0
        q[k], qvel[k], err[k] = qk, v, ek
        q_prev, v_prev, v_prev2 = qk, v, v_prev
        if tick is not None and k % TICK == TICK - 1:
            tick(TICK)
    q[n_move:] = q[n_move - 1]
    qvel[n_move:] = 0.0  # the hold: at rest at the end posture
    err[n_move:] = err[n_move - 1]
    hand = np.vstack([path.position, np.repeat(path.position[-1:], hold_steps, axis=0)])
    qacc = np.asarray(np.gradient(qvel, dt, axis=0, edge_order=2)) if n >= 3 else np.zeros_like(qvel)
    time = np.arange(n) * dt
    return JointTrajectory(time, q, qvel, qacc, hand, err)


def track(arm: Arm, trajectory: JointTrajectory, controller: str | control.Controller = "computed_torque",
          q0: np.ndarray | None = None, tick: Callable[[int], Any] | None = None, substeps: int = 1) -> Tracked:
    """Simulate the arm following `trajectory` with `controller`, from rest at q0 (default its first row).

    The physics runs on its own `MjData`, the model set up by `simulation_settings` (the
    physics step, trajectory.dt / substeps; for muscles, actearly and the held joints) and restored after;
    `arm.data` is not touched. Per row (control step): `mj_step1` + control + `mj_step2`, then
    substeps − 1 more `mj_step` with the controls held (`hold_controls`); a row records the state and
    torque of its first physics step.

    Args:
        arm: the arm, with a torque motor on each joint.
        trajectory: the desired joint states, one row per control step (s, rad, rad/s, rad/s²).
        controller: a name from `armik.control.CONTROLLERS` or a controller object.
        q0: the start posture (n,) rad, at rest; default the trajectory's first row.
        tick: called with `TICK` every `TICK` steps (a progress bar's update), or None.
        substeps: physics steps per control step (an int ≥ 1).

    Returns:
        The `Tracked` states, one row per trajectory row: q (rad), qvel (rad/s), endpoint (m) and
        the applied torque (N·m).

    Raises:
        ArmikError: if the simulation goes unstable (MuJoCo's bad-state warnings or non-finite states).
    """
    ctrl = control.make_controller(controller)
    mus = ctrl if isinstance(ctrl, control.Muscles) else None
    hq, hv = _held(arm, arm.model, mus is not None)
    with simulation_settings(arm.model, trajectory.dt / substeps, mus is not None, hv) as model:
        drive = (MuscleDrive(arm, model, mus.exponent, mus.reserve_weight) if mus is not None
                 else control.Motors(arm, model))
        return _track(arm, model, trajectory, ctrl, drive, q0, hq, hv, tick, substeps)


@contextmanager
def simulation_settings(model: mujoco.MjModel, dt: float, muscles: bool, held: np.ndarray,
                        ) -> Iterator[mujoco.MjModel]:
    """The model set up for a simulation while the block runs, restored after (no copy: copying a
    model with meshes costs tens of ms per reach, and an `Arm` is not for concurrent use anyway):
    the timestep `dt`; with the muscles controller, MuJoCo's `actearly` on every muscle (a step's
    force uses the activation its excitation reaches: MuJoCo's remedy for the one-step delay between
    control and force; the activation dynamics are unchanged); and `HELD_ARMATURE` on the `held` dofs
    (a heavy flywheel: they do not accelerate, so they push nothing; they are also reset every step).

    Args:
        model: the arm's model.
        dt: the step (s).
        muscles: whether the muscles controller runs.
        held: dof addresses to hold still.

    Yields:
        The same model.
    """
    ids = muscle_actuators(model) if muscles else np.zeros(0, int)
    saved = (model.opt.timestep, model.actuator_actearly[ids].copy(), model.dof_armature[held].copy())
    model.opt.timestep = dt
    model.actuator_actearly[ids] = 1
    model.dof_armature[held] = HELD_ARMATURE
    try:
        yield model
    finally:
        model.opt.timestep = saved[0]
        model.actuator_actearly[ids] = saved[1]
        model.dof_armature[held] = saved[2]


def _track(arm: Arm, model: mujoco.MjModel, trajectory: JointTrajectory, ctrl: control.Controller,
           drive: control.Motors | MuscleDrive, q0: np.ndarray | None, hq: np.ndarray, hv: np.ndarray,
           tick: Callable[[int], Any] | None, substeps: int = 1) -> Tracked:
    """`track`'s loop, on the model as `simulation_settings` set it; hq, hv: the held joints' qpos and dof
    addresses. Ctrl-C raises `_PartialTrack` with the rows done."""
    N = len(trajectory.time)
    q0 = trajectory.q[0] if q0 is None else np.asarray(q0, dtype=float)
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    if key >= 0:
        data.qpos[:] = model.key_qpos[key]  # joints outside the arm start at the home key
    arm.write_q(data.qpos, q0)  # with the joints it drives (couplings)
    data.qvel[:] = 0.0
    law = ctrl.bind(arm, model, data, q0)
    qa, da = _index(arm.qpos_adr), _index(arm.dof_adr)
    held = data.qpos[hq].copy()
    hand = data.site_xpos[arm.site_id]  # a view: mj_step1 updates it
    Q, V, Vn = np.empty((N, arm.n)), np.empty((N, arm.n)), np.empty((N, arm.n))
    E = np.empty((N, 3))
    F = np.empty((N, 2, model.nv)) if len(arm.couplings) else np.empty((N, 2, arm.n))
    fsel = slice(None) if len(arm.couplings) else da
    qd, vd, ad = trajectory.q, trajectory.qvel, trajectory.qacc
    step1, step2, apply = mujoco.mj_step1, mujoco.mj_step2, drive.apply
    done = 0
    try:
        for k in range(N):
            step1(model, data)
            Q[k] = data.qpos[qa]
            V[k] = data.qvel[da]
            E[k] = hand
            apply(data, law(Q[k], V[k], qd[k], vd[k], ad[k]))
            step2(model, data)  # the last row too: its acceleration (the state after it is not kept)
            Vn[k] = data.qvel[da]
            np.add(data.qfrc_actuator[fsel], data.qfrc_applied[fsel], out=F[k, 0])  # with any reserve torques
            F[k, 1] = data.qfrc_constraint[fsel]
            done = k + 1
            _hold(data, hq, hv, held)
            for _ in range(substeps - 1):  # the rest of the control step: its controls held
                drive.hold_controls(data)
                mujoco.mj_step(model, data)
                _hold(data, hq, hv, held)
            if tick is not None and k % TICK == TICK - 1:
                tick(TICK)
    except KeyboardInterrupt:
        log = drive.log.rows(done) if isinstance(drive, MuscleDrive) else None
        raise _PartialTrack(_tracked(arm, model, Q[:done], V[:done], Vn[:done], E[:done], F[:done],
                                     log)) from None
    bad = [w for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                       mujoco.mjtWarning.mjWARN_BADQACC) if data.warning[w].number > 0]
    if bad or not (np.all(np.isfinite(Q)) and np.all(np.isfinite(V))):
        raise ArmikError(f"the simulation went unstable (MuJoCo warnings: {[str(w) for w in bad]}); "
                           "try a smaller dt or lower gains")
    return _tracked(arm, model, Q, V, Vn, E, F, drive.log if isinstance(drive, MuscleDrive) else None)


def _hold(data: mujoco.MjData, hq: np.ndarray, hv: np.ndarray, held: np.ndarray) -> None:
    """Joints outside the arm and its couplings stay where they are, as in the IK (after each physics step)."""
    if hq.size:
        data.qpos[hq] = held
        data.qvel[hv] = 0.0


def _tracked(arm: Arm, model: mujoco.MjModel, Q: np.ndarray, V: np.ndarray, Vn: np.ndarray, E: np.ndarray,
             F: np.ndarray, log: MuscleLog | None) -> Tracked:
    """The `Tracked` record of the rows simulated: accelerations from the velocities before (V) and after
    (Vn) each step, the actuator and constraint forces F (rows, 2, ·) of each step split by `torque_terms`."""
    qacc = (Vn - V) / model.opt.timestep
    act, con = F[:, 0], F[:, 1]
    if len(arm.couplings):
        qpos = arm.data.qpos.copy()
        act, con = np.empty_like(Q), np.empty_like(Q)
        for k in range(len(Q)):
            arm.write_q(qpos, Q[k])
            act[k], con[k] = control.reduce(arm, qpos, F[k, 0]), control.reduce(arm, qpos, F[k, 1])
    arm_t, damp_t = torque_terms(arm, model, Q, V, qacc)
    # applied: what MuJoCo applied (actuators, and reserves in qfrc_applied); for motors the controller's
    # clipped torques, for muscles their forces in the step (within about 1e-2 N·m of the planned ones)
    return Tracked(Q, V, E, act, qacc, act + con - arm_t - damp_t, arm_t, damp_t, con, log)


def torque_terms(arm: Arm, model: mujoco.MjModel, q: np.ndarray, qvel: np.ndarray,
                 qacc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The joint torques that the model's numerical aids take on a motion, besides the body's own dynamics.

    armature A q̈ (MuJoCo's `armature`, rotor inertia added to each dof's inertia) and damping
    B q̇ + h B q̈ (its joint `damping`; h B q̈ is the part the Euler step takes implicitly,
    `control.implicit_damping`). Under MuJoCo's Euler step the actuators and constraints give
    τ_act + τ_con = τ_rigid + A q̈ + B q̇ + h B q̈, with τ_rigid = M(q) q̈ + c(q, q̇) + g(q) the
    rigid-body torque; joints the arm drives through couplings count at their drivers (`control.reduce`).

    Args:
        arm: the arm.
        model: its model as simulated (timestep h in s, armature kg·m², damping N·m·s/rad).
        q: joint angles (N, n) rad; qvel (N, n) rad/s; qacc (N, n) rad/s².

    Returns:
        (armature, damping) torques, each (N, n) N·m.
    """
    A, B, hB = model.dof_armature, model.dof_damping, control.implicit_damping(model)
    if not len(arm.couplings):
        d = arm.dof_adr
        return A[d] * qacc, B[d] * qvel + hB[d] * qacc
    data = mujoco.MjData(model)
    data.qpos[:] = arm.data.qpos
    arm_t, damp_t = np.empty_like(q), np.empty_like(q)
    for k in range(len(q)):
        control.set_motion(arm, data, q[k], qvel[k], qacc[k])
        arm_t[k] = control.reduce(arm, data.qpos, A * data.qacc)
        damp_t[k] = control.reduce(arm, data.qpos, B * data.qvel + hB * data.qacc)
    return arm_t, damp_t


def _held(arm: Arm, model: mujoco.MjModel, muscles: bool) -> tuple[np.ndarray, np.ndarray]:
    """The qpos and dof addresses the simulation holds still: a free joint on the chain to the site (a
    floating base, held fixed as in the IK: without it a humanoid's arm would reach while its body
    falls), and, for the muscles controller, the hinge and slide joints that are neither the arm's nor
    driven by its couplings (e.g. MyoArm's fingers)."""
    qadr: list[int] = []
    dadr: list[int] = []
    for j in arm.chain_joints():
        if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE):
            qadr.extend(range(model.jnt_qposadr[j], model.jnt_qposadr[j] + 7))
            dadr.extend(range(model.jnt_dofadr[j], model.jnt_dofadr[j] + 6))
    if muscles:
        moving = {int(j) for j in arm.joint_ids} | set(arm.couplings.by_dependent)
        one_dof = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        others = [j for j in range(model.njnt) if j not in moving and int(model.jnt_type[j]) in one_dof]
        qadr.extend(int(model.jnt_qposadr[j]) for j in others)
        dadr.extend(int(model.jnt_dofadr[j]) for j in others)
    return np.array(qadr, dtype=int), np.array(dadr, dtype=int)


def _index(idx: np.ndarray) -> slice | np.ndarray:
    return control._as_slice(np.asarray(idx))


# --- the whole reach ---------------------------------------------------------------------

def simulate_reach(arm: Arm, target: ArrayLike | None = None, duration: float = 1.0, q0: ArrayLike | None = None,
                   method: str = "dls", controller: str | control.Controller | None = None,
                   dt: float | None = None, hold: float = HOLD_S, path: PathLike | None = None,
                   via: ArrayLike | None = None, settle_tol: float = SETTLE_TOL_M,
                   velocity_method: str = VELOCITY_METHOD, progress: bool | None = None, substeps: int = 1,
                   **ik_options: Any) -> SimResult:
    """Simulate a reach in MuJoCo: plan, IK at every control step, control, `mj_step`.

    The planar arm moves in a horizontal plane: gravity does no work on it. The human arm moves
    under gravity.

    Args:
        arm: an `armik.Arm` with a torque motor on each joint.
        target: (3,) m, or (x, y) m for a planar arm; may be None when `path` is given (then its end).
        duration: movement time of the planned path (s, > 0).
        q0: start posture (rad, default `arm.q_home`), at rest.
        method: IK method (`armik.METHOD_INFO`) for the target and the per-step position IK.
        controller: "computed_torque" (the default for torque motors), "muscles" (the default for
            a muscle-driven arm: computed torques made by the muscles, `armik.control.Muscles`),
            "pd", "off", or a controller object from `armik.control` (e.g.
            `ComputedTorque(kp=400, kd=40)`) for other gains.
        dt: control step (s: IK, control law, static optimization); default the model's timestep times
            `substeps`. Must divide `duration` and `hold` into whole steps, at least `MIN_STEPS` moving.
        hold: settling time recorded after the movement (s, default 0.3).
        path: a user hand path instead of the minimum-jerk line: an (N, d) array of positions (m)
            over [0, duration], a function of time t (s) -> position (m), or a `HandPath`; it
            must start at the hand's position at q0.
        via: via points (k, d) m for the planned path (`armik.path.plan_path`).
        settle_tol: final distance (m) to a reachable target that counts as converged.
        velocity_method: the method of the feed-forward velocity IK (default "adaptive_dls", see
            `VELOCITY_METHOD`).
        progress: a progress bar on stderr (IK steps, then physics steps); None: on runs of
            `PROGRESS_STEPS` steps or more when stderr is a terminal.
        substeps: physics steps per control step (int ≥ 1; physics at dt / substeps), the controls held
            between (`hold_controls`). MyoSuite's 100 Hz control on MyoArm's 2 ms physics: substeps=5.
        **ik_options: method options (e.g. damping=0.05 (m) for "dls") and `solve` options
            (limits, step_cap, ...) for all IK; tol (m), max_iter, restarts only for the per-step
            IK (defaults `STEP_IK_DEFAULTS`); not orientation, secondary or posture (`NOT_FOR_A_REACH`:
            the motion comes from the velocity IK, which they would not steer).

    Returns:
        The `SimResult`: per-step arrays (rad, m, N·m over time in s) and the reach's status.

    Raises:
        ArmikError: for bad input, before anything is simulated.
        SimulationInterrupted: on Ctrl-C, with the part simulated (`.result`).
    """
    # --- check everything first ---
    substeps = whole("substeps", substeps, 1)
    dt = float(arm.model.opt.timestep) * substeps if dt is None else dt
    _check_methods_and_budget(arm, method, velocity_method, duration, dt, hold, ik_options)
    ctrl = control.make_controller(controller if controller is not None else
                                   "muscles" if arm.muscles else "computed_torque")
    duration, dt = _movement_time(arm, duration, dt)
    hold_steps = _hold_steps(hold, dt)
    settle_tol = positive("settle_tol", settle_tol, "m")
    q0 = arm.check_q(q0, "q0", within_limits=ik_options.get("limits", True))
    method_opts = {k: v for k, v in ik_options.items() if k in METHOD_INFO[method].options}
    method_options(method, method_opts)  # validates them
    limits = _torque_limits(arm, ctrl)
    x_start = arm.forward(q0)
    user_path, target, via_points = _check_goal(arm, target, path, via, duration, dt, x_start)

    # --- plan: the target, or the closest reachable point ---
    target_opts = {k: v for k, v in ik_options.items() if k not in STEP_IK_DEFAULTS}
    ik = solve(arm, target, q0=q0, method=method, **target_opts)
    reach_point = target if ik.converged else ik.endpoint.copy()  # where the IK got: a posture the arm can take
    if user_path is None:
        hand_path = plan_path(x_start, reach_point, duration, dt, via=via_points)
    else:
        hand_path = user_path
        reach_point = hand_path.end.copy()

    # --- joint targets by IK at every step, then physics (a bar on long runs; Ctrl-C keeps the physics done) ---
    def result(traj: JointTrajectory, sim: Tracked) -> SimResult:
        return _result(arm, traj, sim, ik, target, reach_point, hand_path, settle_tol, ctrl.name, method,
                       duration, hold_steps * dt, dt, limits, substeps)

    return _ik_and_physics(arm, hand_path, q0, method, hold_steps, velocity_method, ctrl, progress, result,
                           ik_options, substeps)


def _ik_and_physics(arm: Arm, hand_path: HandPath, q0: np.ndarray, method: str, hold_steps: int,
                    velocity_method: str, ctrl: control.Controller, progress: bool | None,
                    result: Callable[[JointTrajectory, Tracked], SimResult], ik_options: dict[str, Any],
                    substeps: int = 1) -> SimResult:
    """`simulate_reach`'s two halves, `joint_trajectory` then `track`, under a progress bar on long runs;
    Ctrl-C raises `SimulationInterrupted` with the part simulated (`result` of the rows done)."""
    total = len(hand_path) + hold_steps
    bar = _progress(2 * total, progress)
    tick = bar.update if bar is not None else None
    try:
        traj = joint_trajectory(arm, hand_path, q0, method=method, hold_steps=hold_steps,
                                velocity_method=velocity_method, tick=tick, **ik_options)
        return result(traj, track(arm, traj, ctrl, q0=q0, tick=tick, substeps=substeps))
    except _PartialTrack as partial:  # Ctrl-C in the physics: the part simulated, as a SimResult of its own
        raise SimulationInterrupted(result(traj, partial.tracked), len(partial.tracked.q), total) from None
    except KeyboardInterrupt:  # in the IK, before any physics
        raise SimulationInterrupted(None, 0, total) from None
    finally:
        if bar is not None:
            bar.close()


def _result(arm: Arm, traj: JointTrajectory, sim: Tracked, ik: IKResult, target: np.ndarray, reach_point: Any,
            path: HandPath, settle_tol: float, controller: str, method: str, duration: float, hold: float,
            dt: float, limits: tuple[np.ndarray, np.ndarray], substeps: int = 1) -> SimResult:
    """The SimResult of a simulation (its first len(sim.q) rows of the trajectory: all, or the part done)."""
    k = len(sim.q)
    distance = np.linalg.norm(sim.endpoint - target, axis=1)
    final = float(distance[-1]) if k else math.inf
    return SimResult(
        time=traj.time[:k], q=sim.q, qvel=sim.qvel, q_desired=traj.q[:k], qvel_desired=traj.qvel[:k],
        qacc_desired=traj.qacc[:k], endpoint=sim.endpoint, endpoint_desired=traj.hand[:k], distance=distance,
        torque=sim.torque, qacc=sim.qacc, applied_torque=sim.applied, armature_torque=sim.armature,
        damping_torque=sim.damping, constraint_torque=sim.constraint,
        status=_reach_status(ik.status, final, _to(sim.endpoint, reach_point), settle_tol), method=method,
        controller=controller, target=target, reach_point=np.asarray(reach_point, dtype=float),
        joint_names=arm.joint_names, arm=arm.name, duration=duration, hold=hold, dt=dt, path=path,
        torque_low=limits[0], torque_high=limits[1], ik=ik, substeps=substeps, **_muscle_fields(sim, arm.n))


class _PartialTrack(KeyboardInterrupt):
    """Ctrl-C inside `track`'s loop: `tracked`, the rows simulated so far."""

    def __init__(self, tracked: Tracked):
        self.tracked = tracked
        super().__init__()


def _progress(steps: int, progress: bool | None) -> Any:
    """A tqdm bar of `steps` on stderr, or None (see `simulate_reach`'s `progress`)."""
    show = progress if progress is not None else (steps >= 2 * PROGRESS_STEPS and sys.stderr.isatty())
    if not show:
        return None
    from tqdm import tqdm

    return tqdm(total=steps, desc="simulate_reach", unit="step", file=sys.stderr, smoothing=0.1)


def _torque_limits(arm: Arm, ctrl: control.Controller) -> tuple[np.ndarray, np.ndarray]:
    """The joint torque limits (n,) N·m of the actuation `ctrl` drives (±inf for muscles); checks that the
    arm has it (a motor per joint, or muscles) before any work."""
    if isinstance(ctrl, control.Muscles):
        MuscleDrive(arm, arm.model, ctrl.exponent, ctrl.reserve_weight)  # checks the muscles and options
        return np.full(arm.n, -np.inf), np.full(arm.n, np.inf)
    motors = control.Motors(arm, arm.model)
    return motors.limit_low, motors.limit_high


def _muscle_fields(sim: Tracked, n: int) -> dict[str, Any]:
    """SimResult's muscle fields from a simulation (empty arrays, zero reserves without muscles)."""
    log, N = sim.muscles, len(sim.q)
    if log is None:
        none = np.zeros((N, 0))
        return {"muscles": (), "activation": none, "excitation": none, "muscle_force": none,
                "reserve": np.zeros((N, n))}
    return {"muscles": log.muscles, "activation": log.activation, "excitation": log.excitation,
            "muscle_force": log.force, "reserve": log.reserve}


def _check_methods_and_budget(arm: Arm, method: Any, velocity_method: Any, duration: Any, dt: Any, hold: Any,
                              ik_options: dict[str, Any]) -> None:
    """The methods, the IK options (as `solve` checks them) and the memory the reach will hold
    (`armik.budget`), before any array is made; ArmikError naming the first problem."""
    for name, m in (("method", method), ("velocity_method", velocity_method)):
        if not isinstance(m, str) or m not in METHOD_INFO:
            raise ArmikError(f"unknown {name} {m!r} for a simulated reach; choose one of: "
                             f"{', '.join(METHOD_INFO)}")
    given = [k for k in NOT_FOR_A_REACH if ik_options.get(k) is not None]
    if given:
        raise ArmikError(f"{', '.join(given)} {'is' if len(given) == 1 else 'are'} for solve(), not simulate_reach: "
                         "the reach follows a hand path of positions, its joint velocities from the velocity IK "
                         "(velocity_method), the IK at each step only correcting their drift; an orientation or a "
                         "null-space objective there would not shape the motion (an orientation snapped to at the "
                         "first steps, or a posture the feed-forward does not move toward)")
    check_keywords(method, {**STEP_IK_DEFAULTS, **ik_options})
    check_simulation(arm, duration, dt, hold)


def _movement_time(arm: Arm, duration: float, dt: float | None) -> tuple[float, float]:
    """(duration, dt) in s as floats, dt defaulting to the model's timestep; ArmikError unless dt
    divides the duration into at least `MIN_STEPS` steps."""
    dt = float(arm.model.opt.timestep) if dt is None else dt
    grid = time_grid(duration, dt)
    duration, dt = float(duration), float(dt)
    if len(grid) - 1 < MIN_STEPS:
        raise ArmikError(f"dt = {dt:g} s gives only {len(grid) - 1} control steps for a {duration:g} s movement; "
                         f"use dt <= {duration / MIN_STEPS:g} s")
    return duration, dt


def _check_goal(arm: Arm, target: ArrayLike | None, path: PathLike | None, via: ArrayLike | None,
                duration: float, dt: float, x_start: np.ndarray,
                ) -> tuple[HandPath | None, np.ndarray, list[np.ndarray] | None]:
    """The user's path in world coordinates (or None), the checked target (3,) m (the path's end
    when None) and the checked via points (m, or None). ArmikError for bad or conflicting input."""
    user_path = None
    if path is not None:
        if via is not None:
            raise ArmikError("give either a path or via points, not both")
        user_path = _arm_path(arm, as_path(path, duration, dt), x_start)
        if target is None:
            target = user_path.end
        elif np.linalg.norm(user_path.end - arm.check_target(target)) > PATH_END_TOL_M:
            raise ArmikError(f"the path ends at {np.round(user_path.end, 4).tolist()} m, not at the target "
                             f"{np.round(arm.check_target(target), 4).tolist()} m: give the path alone (its end is "
                             "the target) or one that ends at the target")
    via_points = None
    if via is not None:
        try:
            via_points = [arm.check_target(v) for v in np.atleast_2d(np.asarray(via, dtype=float))]
        except ValueError as exc:  # ArmikError is a ValueError too
            raise ArmikError(f"via points: {exc}") from None
    if target is None:
        raise ArmikError("simulate_reach needs a target (or a path)")
    return user_path, arm.check_target(target), via_points


def _reach_status(ik_status: Status, final_distance: float, to_reach_point: float, settle_tol: float) -> Status:
    """The reach's status (see `SimResult`) from the target's IK and the hand's final distances (m) to the
    target and to the planned end: converged at the target; else the IK's status when the hand got where
    the IK ended (the closest point of a target out of reach, or where a solve stalled); else max_iter."""
    if final_distance <= settle_tol:
        return Status.CONVERGED
    if ik_status is not Status.CONVERGED and to_reach_point <= settle_tol:
        return ik_status
    return Status.MAX_ITER


def _to(endpoint: np.ndarray, point: Any) -> float:
    """The final hand's distance (m) from a point: inf for a reach with no rows."""
    return float(np.linalg.norm(endpoint[-1] - np.asarray(point, dtype=float))) if len(endpoint) else math.inf


def _arm_path(arm: Arm, path: HandPath, x_start: np.ndarray) -> HandPath:
    """The path in 3-D world coordinates for this arm (a planar arm's (x, y) get z = plane height)."""
    pos, vel, acc = path.position, path.velocity, path.acceleration
    if arm.task_dims == 2 and pos.shape[1] == 2:
        z = np.full((len(pos), 1), arm.plane_z)
        pos = np.hstack([pos, z])
        vel, acc = np.hstack([vel, 0 * z]), np.hstack([acc, 0 * z])
    if pos.shape[1] != 3:
        planar = " (or 2 for this planar arm)" if arm.task_dims == 2 else ""
        raise ArmikError(f"the path must have 3 coordinates per point{planar}, got {pos.shape[1]}")
    if arm.task_dims == 2 and np.abs(pos[:, 2] - arm.plane_z).max() > 1e-9:
        raise ArmikError(f"this planar arm reaches in the plane z = {arm.plane_z:g} m; the path leaves it")
    gap = float(np.linalg.norm(pos[0] - x_start))
    if gap > START_TOL_M:
        raise ArmikError(f"the path must start at the hand's position at q0, {np.round(x_start, 4).tolist()} m; "
                         f"it starts {gap * 1000:.1f} mm away")
    return HandPath(path.time, pos, vel, acc, kind=path.kind, via=path.via)


def _hold_steps(hold: float, dt: float) -> int:
    try:
        h = float(hold)
    except (TypeError, ValueError):
        raise ArmikError(f"hold must be a number of seconds, got {hold!r}") from None
    if not np.isfinite(h) or h < 0:
        raise ArmikError(f"hold must be >= 0 and finite (s), got {hold!r}")
    steps = round(h / dt)
    if abs(h / dt - steps) > 1e-6 * max(1.0, h / dt):
        raise ArmikError(f"dt = {dt:g} s must divide the hold {h:g} s into a whole number of steps")
    return steps


# --- inverse dynamics ----------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class InverseDynamics:
    """Joint torques (N, n) N·m that a joint trajectory needs: the body's, split in two, and the model's aids.

    total = gravity + dynamic: the rigid-body torque M(q) q̈ + c(q, q̇) + g(q) (the segments' own
    inertia; what muscles would make). gravity: the torque that holds each posture still against
    gravity; dynamic: the rest, inertial (M q̈), Coriolis and centrifugal. armature (A q̈) and damping
    (B q̇): what the model's joint armature and damping (numerical aids, not the body) add;
    `actuated` = total + armature + damping is what the model's motors must give.
    """

    total: np.ndarray
    gravity: np.ndarray
    dynamic: np.ndarray
    armature: np.ndarray
    damping: np.ndarray

    @property
    def actuated(self) -> np.ndarray:
        """total + armature + damping (N, n) N·m: the torque the model's actuators must apply."""
        return self.total + self.armature + self.damping


@contextmanager
def rigid_body(model: mujoco.MjModel) -> Iterator[mujoco.MjModel]:
    """The model without joint armature and damping while the block runs (restored after; not a copy,
    as `control.inverse_flags`): its inverse dynamics is the rigid-body torque M(q) q̈ + c + g.

    Args:
        model: the model.

    Yields:
        The same model.
    """
    saved = model.dof_armature.copy(), model.dof_damping.copy()
    model.dof_armature[:] = 0.0
    model.dof_damping[:] = 0.0
    try:
        yield model
    finally:
        model.dof_armature[:], model.dof_damping[:] = saved


def inverse_dynamics(arm: Arm, q: ArrayLike, qvel: ArrayLike | None = None,
                     qacc: ArrayLike | None = None) -> InverseDynamics:
    """The joint torques that produce the motion (q, q̇, q̈): the rigid body's, and the model's aids apart.

    `mj_inverse` per row on the model without armature and damping (`rigid_body`): τ = M(q) q̈ +
    c(q, q̇) + g(q) (continuous time: MuJoCo's discrete-time correction stays off), with constraints
    disabled (the torque the joints need, not what a limit would carry; `control.inverse_flags`).
    The armature A q̈ and damping B q̇ come apart (`InverseDynamics.actuated` adds them back). Joints
    the arm drives through the model's couplings move with it (`control.set_motion`) and their torques
    count at their drivers (`control.reduce`). Other joints are held at their values in `arm.data`, at rest.

    Args:
        arm: the arm.
        q: joint angles (rad), rows over time (N, n) or one posture (n,).
        qvel: joint velocities (rad/s), shaped like q; default zero (a static posture).
        qacc: joint accelerations (rad/s²), shaped like q; default zero.

    Returns:
        The `InverseDynamics`: total (rigid-body), gravity, dynamic, armature and damping torques, each (N, n) N·m.

    Raises:
        ArmikError: for arrays of the wrong shape or non-finite values, or a motion whose torques overflow.
    """
    want = f"joint values, (N, {arm.n}) or ({arm.n},)"
    q = np.atleast_2d(real_array(q, "q", want))
    qvel = np.zeros_like(q) if qvel is None else np.atleast_2d(real_array(qvel, "qvel", want))
    qacc = np.zeros_like(q) if qacc is None else np.atleast_2d(real_array(qacc, "qacc", want))
    if q.ndim != 2 or q.shape[1] != arm.n or qvel.shape != q.shape or qacc.shape != q.shape:
        raise ArmikError(f"q, qvel and qacc must all be (N, {arm.n}) arrays (one column per joint), got "
                         f"{q.shape}, {qvel.shape}, {qacc.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qvel)) and np.all(np.isfinite(qacc))):
        raise ArmikError("q, qvel and qacc must be finite")
    model = arm.model
    data = mujoco.MjData(model)
    data.qpos[:] = arm.data.qpos
    total, gravity, armature, damping = (np.empty_like(q) for _ in range(4))
    A, B = model.dof_armature.copy(), model.dof_damping.copy()
    zero = np.zeros(arm.n)
    with control.inverse_flags(model), rigid_body(model):
        for k in range(len(q)):
            control.set_motion(arm, data, q[k], zero, zero)
            mujoco.mj_inverse(model, data)
            gravity[k] = control.reduce(arm, data.qpos, data.qfrc_inverse)
            control.set_motion(arm, data, q[k], qvel[k], qacc[k])
            mujoco.mj_inverse(model, data)
            total[k] = control.reduce(arm, data.qpos, data.qfrc_inverse)
            armature[k] = control.reduce(arm, data.qpos, A * data.qacc)
            damping[k] = control.reduce(arm, data.qpos, B * data.qvel)
    control.check_torques(np.concatenate([total, armature, damping]), qvel, qacc)
    return InverseDynamics(total, gravity, total - gravity, armature, damping)
