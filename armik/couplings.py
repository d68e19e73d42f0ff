"""Joint couplings: MuJoCo's active joint equalities, read once, in the order they resolve.

A joint equality (`<equality><joint joint1="a" joint2="b" polycoef="c0 c1 c2 c3 c4"/>`, type
`mjEQ_JOINT`) holds

    q_a − ref_a = c0 + c1 x + c2 x² + c3 x³ + c4 x⁴,   x = q_b − ref_b,

with the refs the joints' `qpos0` and the coefficients `eq_data[:5]` (MuJoCo's documentation,
"equality/joint"); without joint2 it locks q_a at ref_a + c0. The dependent joint a follows its
driver b everywhere armik writes a posture (`apply`), and its Jacobian column reaches the driver's by
the chain rule (`chain_rule`: column_b += column_a · dq_a/dq_b). A driver may itself be a dependent:
the couplings are ordered so that each driver is set before the joints it drives; a cycle, or a joint
with two drivers, is an ArmikError. Inactive equalities (`eq_active0` = 0) are left out: MuJoCo does
not enforce them either.

The compiled loop (`armik.ik.compiled`) applies the same table (`int_table`, `float_table`) with the
same arithmetic; `armik.arm.Arm` narrows a driver's range to the values that keep its dependents
within theirs (`driver_interval`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.polynomial import Polynomial

from armik.errors import ArmikError
from armik.ik.rules import njit

_EQ_JOINT = int(mujoco.mjtEq.mjEQ_JOINT)
_OBJ_JOINT, _OBJ_EQ = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_EQUALITY
FLOATS, INTS = 7, 4
"""Values per coupling in the compiled loop's tables: ref_a, ref_b, c0..c4; qpos address of a, of b
(−1: none), dof address of a, of b (−1: none)."""


@dataclass(frozen=True)
class Coupling:
    """One joint equality: `dependent` follows `driver` (joint ids; driver −1: a constant)."""

    eq: int
    dependent: int
    driver: int
    ref_dependent: float
    ref_driver: float
    coef: tuple[float, float, float, float, float]

    def polynomial(self) -> Polynomial:
        """q_dependent as a polynomial of q_driver (rad or m), refs included."""
        shift = Polynomial([-self.ref_driver, 1.0])
        return self.ref_dependent + Polynomial(self.coef)(shift)


class Couplings:
    """A model's active joint couplings, drivers before the joints they drive.

    Attributes:
      items: the couplings, in evaluation order;
      by_dependent: joint id of a dependent -> its coupling.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        """Read and order the model's active joint equalities.

        Args:
            model: the compiled MuJoCo model.

        Raises:
            ArmikError: for a joint driven by two equalities, or a cycle of couplings.
        """
        self.model = model
        found: dict[int, Coupling] = {}
        for eq in range(model.neq):
            if model.eq_type[eq] != _EQ_JOINT or not model.eq_active0[eq]:
                continue
            a, b = int(model.eq_obj1id[eq]), int(model.eq_obj2id[eq])
            if a in found:
                raise ArmikError(f"joint {joint_name(model, a)!r} is driven by two joint equalities "
                                 f"({eq_name(model, found[a].eq)!r} and {eq_name(model, eq)!r}); keep one")
            ref_b = float(model.qpos0[model.jnt_qposadr[b]]) if b >= 0 else 0.0
            coef = tuple(float(c) for c in model.eq_data[eq, :5])
            found[a] = Coupling(eq, a, b, float(model.qpos0[model.jnt_qposadr[a]]), ref_b,
                                coef)  # type: ignore[arg-type]
        self.by_dependent = found
        self.items: tuple[Coupling, ...] = tuple(_ordered(model, found))
        self._dep_q = np.array([model.jnt_qposadr[c.dependent] for c in self.items], dtype=np.int64)
        self._drv_q = np.array([model.jnt_qposadr[c.driver] if c.driver >= 0 else -1 for c in self.items],
                               dtype=np.int64)
        self._dep_v = np.array([model.jnt_dofadr[c.dependent] for c in self.items], dtype=np.int64)
        self._drv_v = np.array([model.jnt_dofadr[c.driver] if c.driver >= 0 else -1 for c in self.items],
                               dtype=np.int64)
        self._ti, self._tf = self.int_table(), self.float_table()

    def __len__(self) -> int:
        return len(self.items)

    def root_driver(self, joint: int) -> int:
        """The joint at the start of `joint`'s chain of drivers (itself if independent; −1: a constant)."""
        while joint in self.by_dependent:
            joint = self.by_dependent[joint].driver
        return joint

    def apply(self, qpos: np.ndarray) -> None:
        """Set every dependent joint in qpos from its driver (in place), drivers first.

        Args:
            qpos: a model's qpos (nq,) with the independent joints set (rad, m).
        """
        if self.items:
            _apply(qpos, self._ti, self._tf)

    def motion(self, qpos: np.ndarray, qvel: np.ndarray, qacc: np.ndarray) -> None:
        """Set every dependent joint's velocity and acceleration from its driver's (in place), drivers
        first: q̇_a = s q̇_b, q̈_a = s q̈_b + s' q̇_b², with s = dq_a/dq_b and s' = d²q_a/dq_b².

        Args:
            qpos: the posture (couplings applied).
            qvel: the model's qvel (nv,) with the independent joints set (rad/s).
            qacc: the model's qacc (nv,) with the independent joints set (rad/s²).
        """
        _motion(qpos, qvel, qacc, self._ti, self._tf)

    def chain_rule(self, qpos: np.ndarray, *jacobians: np.ndarray) -> None:
        """Fold each dependent joint's Jacobian column into its driver's (in place), last coupling first,
        so that a chain's columns multiply: column_driver += column_dependent · dq_dependent/dq_driver.

        Args:
            qpos: the posture the Jacobians are at (couplings applied).
            jacobians: full Jacobians (rows, nv), e.g. mj_jacSite's jacp and jacr.
        """
        for J in jacobians:
            _fold(qpos, self._ti, self._tf, J)

    def int_table(self) -> np.ndarray:
        """The compiled loop's int table (len · INTS,): per coupling the qpos and dof addresses of the
        dependent and the driver (−1: no driver)."""
        return np.column_stack([self._dep_q, self._drv_q, self._dep_v, self._drv_v]).reshape(-1).astype(np.int64)

    def float_table(self) -> np.ndarray:
        """The compiled loop's float table (len · FLOATS,): per coupling ref_dependent, ref_driver, c0..c4."""
        return np.array([[c.ref_dependent, c.ref_driver, *c.coef] for c in self.items], dtype=float).reshape(-1)

    def polynomial_of(self, joint: int) -> Polynomial:
        """A dependent joint's value as a polynomial of its root driver (chains composed)."""
        c = self.by_dependent[joint]
        if c.driver in self.by_dependent:
            return c.polynomial()(self.polynomial_of(c.driver))
        return c.polynomial()


@njit
def _slopes(qpos: np.ndarray, ti: np.ndarray, tf: np.ndarray, k: int) -> tuple[float, float]:
    """Coupling k's dq_a/dq_b and d²q_a/dq_b² at its driver's value in qpos (tables as `int_table`,
    `float_table`: c0..c4 at tf[7k + 2 ...])."""
    f = tf[FLOATS * k:]
    x = qpos[ti[INTS * k + 1]] - f[1]
    return f[3] + x * (2 * f[4] + x * (3 * f[5] + x * 4 * f[6])), 2 * f[4] + x * (6 * f[5] + x * 12 * f[6])


@njit
def _apply(qpos: np.ndarray, ti: np.ndarray, tf: np.ndarray) -> None:
    """`Couplings.apply`: q_a = ref_a + c0 + x (c1 + x (c2 + x (c3 + x c4))), x = q_b − ref_b (0 without a
    driver), drivers first."""
    for k in range(ti.size // INTS):
        drv = ti[INTS * k + 1]
        f = tf[FLOATS * k:]
        x = qpos[drv] - f[1] if drv >= 0 else 0.0
        qpos[ti[INTS * k]] = f[0] + f[2] + x * (f[3] + x * (f[4] + x * (f[5] + x * f[6])))


@njit
def _fold(qpos: np.ndarray, ti: np.ndarray, tf: np.ndarray, J: np.ndarray) -> None:
    """`Couplings.chain_rule` on one Jacobian (rows, nv), last coupling first."""
    for k in range(ti.size // INTS - 1, -1, -1):
        drv, dep = ti[INTS * k + 3], ti[INTS * k + 2]
        if drv < 0:
            continue  # locked to a constant: no driver
        slope = _slopes(qpos, ti, tf, k)[0]
        for r in range(J.shape[0]):
            J[r, drv] += slope * J[r, dep]


@njit
def _motion(qpos: np.ndarray, qvel: np.ndarray, qacc: np.ndarray, ti: np.ndarray, tf: np.ndarray) -> None:
    """`Couplings.motion`, drivers first."""
    for k in range(ti.size // INTS):
        dep, drv = ti[INTS * k + 2], ti[INTS * k + 3]
        if drv < 0:
            qvel[dep] = 0.0
            qacc[dep] = 0.0
            continue
        s, s2 = _slopes(qpos, ti, tf, k)
        qvel[dep] = s * qvel[drv]
        qacc[dep] = s * qacc[drv] + s2 * qvel[drv] ** 2


def _ordered(model: mujoco.MjModel, found: dict[int, Coupling]) -> list[Coupling]:
    """The couplings with every driver before the joints it drives; ArmikError on a cycle."""
    order: list[Coupling] = []
    state: dict[int, int] = {}  # joint -> 1 while being resolved, 2 when placed

    def place(a: int, path: list[int]) -> None:
        if state.get(a) == 2:
            return
        if state.get(a) == 1:
            loop = [*path[path.index(a):], a]
            raise ArmikError("the joint equalities form a cycle: " + " <- ".join(joint_name(model, j) for j in loop)
                             + "; a joint cannot drive itself")
        state[a] = 1
        b = found[a].driver
        if b in found:
            place(b, [*path, a])
        state[a] = 2
        order.append(found[a])

    for a in found:
        place(a, [])
    return order


def driver_interval(poly: Polynomial, low: float, high: float, driver_low: float, driver_high: float,
                    home: float) -> tuple[float, float] | None:
    """The driver values in [driver_low, driver_high] that keep the dependent poly(q) within
    [low, high]: the feasible interval containing `home`, else the widest one, else None.

    Args:
        poly: the dependent's value as a polynomial of the driver (rad or m).
        low, high: the dependent's range; driver_low, driver_high: the driver's (±inf: unlimited).
        home: the driver's home value.

    Returns:
        (low, high) of the driver, or None if no value is feasible.
    """
    cuts = [driver_low, driver_high]
    for bound in (low, high):
        for r in np.asarray((poly - bound).roots(), dtype=complex):
            x = float(r.real)
            if abs(r.imag) < 1e-12 and driver_low < x < driver_high:
                cuts.append(x)
    cuts.sort()
    spans: list[list[float]] = []
    for a, b in itertools.pairwise(cuts):
        mid = _midpoint(a, b)
        if low - 1e-12 <= poly(mid) <= high + 1e-12:
            if spans and spans[-1][1] == a:
                spans[-1][1] = b
            else:
                spans.append([a, b])
    if not spans and driver_low == driver_high and low <= poly(driver_low) <= high:
        spans.append([driver_low, driver_high])
    if not spans:
        return None
    for a, b in spans:
        if a <= home <= b:
            return a, b
    a, b = max(spans, key=lambda s: s[1] - s[0])
    return a, b


def _midpoint(a: float, b: float) -> float:
    if np.isinf(a) and np.isinf(b):
        return 0.0
    if np.isinf(a):
        return b - 1.0
    if np.isinf(b):
        return a + 1.0
    return 0.5 * (a + b)


def joint_name(model: mujoco.MjModel, j: int) -> str:
    """A joint's name, or "joint<id>"."""
    return mujoco.mj_id2name(model, _OBJ_JOINT, j) or f"joint{j}"


def eq_name(model: mujoco.MjModel, eq: int) -> str:
    """An equality's name, or "equality <id>"."""
    return mujoco.mj_id2name(model, _OBJ_EQ, eq) or f"equality {eq}"


def dependent_message(couplings: Couplings, joint: int) -> str:
    """Why a dependent joint cannot be one of the IK's joints, naming what drives it."""
    model, c = couplings.model, couplings.by_dependent[joint]
    name, eq = joint_name(model, joint), eq_name(model, c.eq)
    if c.driver < 0:
        return (f"joint {name!r} is locked at a constant by joint equality {eq!r}, so the IK cannot move it; "
                "leave it out of joints=")
    root = couplings.root_driver(joint)
    via = "" if root == c.driver else f" (itself driven by {joint_name(model, root)!r})"
    return (f"joint {name!r} follows joint {joint_name(model, c.driver)!r}{via} through joint equality {eq!r}, "
            f"so the IK cannot move it on its own: name {joint_name(model, root) if root >= 0 else 'its driver'!r} "
            "in joints= instead")


_OBJ_BODY, _OBJ_SITE, _OBJ_TENDON = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_TENDON
_WRAP_JOINT, _WRAP_SITE = int(mujoco.mjtWrap.mjWRAP_JOINT), int(mujoco.mjtWrap.mjWRAP_SITE)
_EQ_NAMES = {int(mujoco.mjtEq.mjEQ_CONNECT): "connect", int(mujoco.mjtEq.mjEQ_WELD): "weld",
             int(mujoco.mjtEq.mjEQ_TENDON): "tendon"}


def check_other_equalities(model: mujoco.MjModel, moved_joints: list[int]) -> None:
    """Refuse an active connect, weld or tendon equality that involves what the IK moves: armik honours
    joint equalities only, and would return postures that the model's physics pulls elsewhere. A connect
    or weld matters only when the IK's joints change the pose of one of its bodies relative to the other
    (a gripper's linkage between two fingers below the arm's last joint moves as one piece: allowed).

    Args:
        model: the model; moved_joints: the IK's joints and the dependents they drive (joint ids).

    Raises:
        ArmikError: naming the first such equality.
    """
    moved_bodies = _bodies_below(model, {int(model.jnt_bodyid[j]) for j in moved_joints})
    moved = set(moved_joints)
    for eq in range(model.neq):
        kind = _EQ_NAMES.get(int(model.eq_type[eq]))
        if kind is None or not model.eq_active0[eq]:
            continue
        if kind == "tendon":
            touched = any(_tendon_touches(model, obj, moved, moved_bodies)
                          for obj in (int(model.eq_obj1id[eq]), int(model.eq_obj2id[eq])) if obj >= 0)
        else:
            ends = [max(obj, 0) if model.eq_objtype[eq] != _OBJ_SITE or obj < 0 else int(model.site_bodyid[obj])
                    for obj in (int(model.eq_obj1id[eq]), int(model.eq_obj2id[eq]))]
            touched = _moved_above(model, ends[0], moved) != _moved_above(model, ends[1], moved)
        if touched:
            raise ArmikError(f"{kind} equality {eq_name(model, eq)!r} constrains bodies or joints that the IK moves; "
                             "armik honours joint equalities (couplings) only, so its answers would not hold in the "
                             "model's physics: deactivate it (active=\"false\"), remove it, or choose joints= that "
                             "it does not touch")


def _moved_above(model: mujoco.MjModel, body: int, moved: set[int]) -> frozenset[int]:
    """The moved joints between the world and `body` (ids; empty for the world): two bodies with the
    same set keep their relative pose whatever the IK does."""
    found: set[int] = set()
    while body > 0:
        adr, num = int(model.body_jntadr[body]), int(model.body_jntnum[body])
        found.update(j for j in range(adr, adr + num) if j in moved)
        body = int(model.body_parentid[body])
    return frozenset(found)


def _bodies_below(model: mujoco.MjModel, roots: set[int]) -> set[int]:
    """The bodies in the subtrees of `roots` (body ids; parents come before children in MuJoCo)."""
    below = set(roots)
    for b in range(1, model.nbody):
        if int(model.body_parentid[b]) in below:
            below.add(b)
    return below


def _tendon_touches(model: mujoco.MjModel, tendon: int, joints: set[int], bodies: set[int]) -> bool:
    """Whether a tendon runs over a moved joint (fixed tendon) or a site or geom on a moved body."""
    start, count = int(model.tendon_adr[tendon]), int(model.tendon_num[tendon])
    for w in range(start, start + count):
        kind, obj = int(model.wrap_type[w]), int(model.wrap_objid[w])
        if kind == _WRAP_JOINT and obj in joints:
            return True
        if kind == _WRAP_SITE and int(model.site_bodyid[obj]) in bodies:
            return True
        if kind > _WRAP_SITE and obj >= 0 and int(model.geom_bodyid[obj]) in bodies:
            return True
    return False
