"""The arm: a MuJoCo model, the joints the IK may move, and its forward kinematics and Jacobian."""

from __future__ import annotations

import copy
import inspect
import math
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from armik import models, myo, reach
from armik.constraints import Constraints, clearance, within_ranges
from armik.couplings import Couplings, check_other_equalities, dependent_message, driver_interval
from armik.errors import ArmikError, real_array

_HINGE, _SLIDE = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
_BALL, _FREE = int(mujoco.mjtJoint.mjJNT_BALL), int(mujoco.mjtJoint.mjJNT_FREE)
_OBJ_SITE, _OBJ_JOINT = mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_JOINT
_WRAP_SITE = int(mujoco.mjtWrap.mjWRAP_SITE)
_WRAP_GEOMS = (int(mujoco.mjtWrap.mjWRAP_SPHERE), int(mujoco.mjtWrap.mjWRAP_CYLINDER))
MAX_TARGET_REACHES = 1e6
"""Targets farther than this many arm reaches from the shoulder are refused: beyond it the distance
to the target swamps, in double precision, every change the arm can make (no honest status exists)."""
RANGE_SLACK_RAD, RANGE_SLACK_M = 1e-3, 1e-4
"""How far (rad for a hinge, m for a slide) a coupled joint's polynomial may pass its own range before
its driver's range is narrowed: a polynomial fitted to a range overshoots it by the fit's error
(MyoSuite's myolegs_osl knee drives six joints, four of which its polynomials carry 0.04-0.24 mrad or
0.04 mm past their ranges, and an exact narrowing cut the knee from 0-120° to 1.1-42°)."""


DEFAULT_SITE = "hand"
"""The endpoint site an arm takes when none is named (the bundled arms' and the Panda's)."""


def _endpoint_site(model: mujoco.MjModel, site: str | None) -> str:
    """The endpoint site's name: `site`, or DEFAULT_SITE, or else the model's only endpoint candidate
    (`_candidate_sites`). Raises ArmikError naming the sites there are, candidates first."""
    sites = [mujoco.mj_id2name(model, _OBJ_SITE, i) or f"site{i}" for i in range(model.nsite)]
    candidates = [sites[i] for i in _candidate_sites(model)]
    given = site is not None
    if site is None:
        site = sites[0] if len(sites) == 1 else DEFAULT_SITE
        if DEFAULT_SITE not in sites and len(candidates) == 1:
            site = candidates[0]
    if mujoco.mj_name2id(model, _OBJ_SITE, site) < 0:
        hint = "" if sites else "; add a <site> where the endpoint is"
        listed = (f"sites that could be an endpoint: {_some(candidates)}; all sites: "
                  if len(sites) > 1 and len(candidates) < len(sites) else "sites: ")
        what = (f"no site {site!r} in the model" if given else
                f"no endpoint site named (site=...), and the model has none called {DEFAULT_SITE!r}"
                + (" and no single site a joint moves" if sites else ""))
        raise ArmikError(f"{what}; {listed}{_some(sites)}{hint}"
                         + ("; pass site=... to choose one" if len(sites) > 1 else ""))
    return site


def _candidate_sites(model: mujoco.MjModel) -> list[int]:
    """The sites that could be an arm's endpoint: on a body a joint moves, and not on a tendon's path
    (a muscle's via points and wrapping side sites, as in MyoSuite's models)."""
    on_path = {int(model.wrap_objid[w]) for w in range(model.nwrap) if model.wrap_type[w] == _WRAP_SITE}
    on_path |= {int(model.wrap_prm[w]) for w in range(model.nwrap)
                if model.wrap_type[w] in _WRAP_GEOMS and model.wrap_prm[w] >= 0}
    return [i for i in range(model.nsite) if i not in on_path and _hinged(model, int(model.site_bodyid[i]))]


def _hinged(model: mujoco.MjModel, body: int) -> bool:
    """Whether a hinge or slide joint moves `body` (on it or an ancestor; a free joint alone does not: the
    IK moves hinges and slides, so a site on a floating pelvis is no endpoint)."""
    while body > 0:
        adr, num = int(model.body_jntadr[body]), int(model.body_jntnum[body])
        if any(int(model.jnt_type[j]) in (_HINGE, _SLIDE) for j in range(adr, adr + num)):
            return True
        body = int(model.body_parentid[body])
    return False


def _some(names: list[str], shown: int = 12) -> str:
    """names joined by commas, the first `shown` of a long list and how many there are in all."""
    if not names:
        return "(none)"
    return ", ".join(names) if len(names) <= shown else f"{', '.join(names[:shown])}, ... ({len(names)} in all)"


def _check_joint_ranges(model: mujoco.MjModel) -> None:
    """Refuse a hinge or slide joint with an empty or reversed range (MuJoCo compiles it as unlimited)."""
    for j in range(model.njnt):
        low, high = model.jnt_range[j]
        if model.jnt_type[j] in (_HINGE, _SLIDE) and (low != 0.0 or high != 0.0) and low >= high:
            raise ArmikError(f"joint {_jname(model, j)!r} has an {'empty' if low == high else 'reversed'} range "
                             f"({low:g} {high:g}, in the model's units rad or m): give low < high, or no range")


class Arm:
    """A serial chain in a MuJoCo model, from its root to an endpoint site.

    Attributes (angles in radians, lengths in metres):
      joint_names  the joints the IK moves, root to tip;
      slides       the indices of those that are slide joints (their values are m, not rad; read as m,
                   where hinges read in degrees);
      lower, upper joint ranges (±inf for an unlimited joint);
      q_home       the home posture (keyframe "home" if the model has one, else qpos0);
      max_reach    the farthest the endpoint gets from `base` within the joint ranges (m, by search:
                   `armik.reach`; `reach(limits=False)` without them);
      base         the reach centre: on the first joint's axis, nearest the second's (the shoulder);
      q_farthest   a posture within the ranges at `max_reach` (rad; q = 0 for an arm stretched there);
      task_dims    2 for a planar arm (all hinges about world z: the task is x, y), else 3;
      model, data  the MuJoCo model and this arm's working data. Joints not in `joint_names`
                   keep the values they have in `data.qpos` (the "home" key or qpos0);
      source       how `Arm.load` made the model, for rebuilding it elsewhere (armik.distributed):
                   ("mjcf", text) the MJCF file's text, ("builder", name, options) a bundled model
                   built with options; None for an Arm made from an MjModel directly.
    """

    source: tuple | None = None

    def __init__(self, model: mujoco.MjModel, site: str | None = None, joints: Sequence[str] | None = None,
                 name: str | None = None) -> None:
        """The chain of `model` from its root to `site`.

        Args:
            model: a compiled MuJoCo model (lengths in m, angles in rad).
            site: the endpoint site's name; default "hand", or the model's one site that moves
                and is off the tendon paths (a muscle's via points and side sites do not count).
            joints: the hinge and slide joints the IK may move, by name; default all of them on the
                chain from the root to the site (a ball joint on it is then an error).
            name: the arm's name (default the model's).

        Raises:
            ArmikError: for a model with non-finite values, an unknown site or joint, a joint off the
                chain or of another type, no joint at all, or an empty joint range.
        """
        for field in ("body_pos", "body_quat", "body_mass", "jnt_pos", "jnt_axis", "jnt_range", "site_pos",
                      "site_quat"):
            if not np.all(np.isfinite(getattr(model, field))):  # MuJoCo compiles NaN with only a warning
                raise ArmikError(f"the model has a non-finite value in {field.replace('_', ' ')} "
                                 "(NaN or inf in the MJCF)")
        self.model = model
        self.data = mujoco.MjData(model)
        self.name = name or model.names[: model.names.find(b"\0")].decode() or "arm"
        self.site = _endpoint_site(model, site)
        self.site_id = mujoco.mj_name2id(model, _OBJ_SITE, self.site)
        self.couplings = Couplings(model)  # before the joints: a dependent joint is not the IK's to move
        _check_joint_ranges(model)
        ids = self._pick_joints(self.chain_joints(), joints)
        self.joint_ids = np.array(ids)
        self.joint_names = tuple(_jname(model, j) for j in ids)
        self.n = len(ids)
        self.slides = tuple(int(j) for j in np.flatnonzero(model.jnt_type[self.joint_ids] == _SLIDE))
        self.qpos_adr = model.jnt_qposadr[self.joint_ids].copy()
        self.dof_adr = model.jnt_dofadr[self.joint_ids].copy()
        limited = model.jnt_limited[self.joint_ids].astype(bool)
        rng = model.jnt_range[self.joint_ids]
        self.lower = np.where(limited, rng[:, 0], -np.inf)
        self.upper = np.where(limited, rng[:, 1], np.inf)
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        if key >= 0:
            self.data.qpos[:] = model.key_qpos[key]
        self.couplings.apply(self.data.qpos)
        self._narrow_to_dependents()
        check_other_equalities(model, self._moved_joints())
        self.constraints = Constraints(model, self.joint_names, self._moved_bodies())
        self.q_home = np.clip(self.data.qpos[self.qpos_adr], self.lower, self.upper)
        self._qpos_slice = _as_slice(self.qpos_adr)
        self._coupled = len(self.couplings) > 0
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self.base, self.max_reach, self.task_dims = self._geometry()

    # --- construction ------------------------------------------------------------------
    @classmethod
    def load(cls, name_or_path: str | Path | mujoco.MjSpec | mujoco.MjModel = "planar", site: str | None = None,
             joints: Sequence[str] | None = None, **options: Any) -> Arm:
        """Load a bundled arm by name ("planar", "human", "planar_muscles"; "myoarm", "myoelbow" with
        `armik[myo]`), any
        MJCF file, or a model you hold (a `mujoco.MjSpec` or `mujoco.MjModel`).

        Args:
            name_or_path: a name of `armik.models.BUNDLED`, `armik.models.VARIANTS` or `armik.myo.MODELS`, the
                path of an MJCF file, an MjSpec
                (compiled here) or an MjModel.
            site: the endpoint site's name (default "hand", or the model's one site that moves, off the
                tendon paths; for the myo models their documented site, see `armik.myo`).
            joints: the joints the IK may move (default: the independent hinge and slide joints that
                move the site; the myo models' own list).
            **options: for "planar", `lengths` (m) and `ranges` (deg) for an arbitrary chain, or
                `height` (m) and `mass` (kg) for the human arm of another subject, `muscles=True` for
                its muscle-driven variant (see
                `armik.models.build_planar`); for "human", `height` (m), `mass` (kg), `sex`, `side`
                (see `armik.models.build_human`). None otherwise.

        Returns:
            The arm, at its home posture.

        Raises:
            ArmikError: for an unknown name, a missing or bad file, bad options, a myo model without
                myo-sim (saying how to install it), or a model `Arm` refuses.
        """
        if isinstance(name_or_path, (mujoco.MjSpec, mujoco.MjModel)):
            if options:
                raise ArmikError(f"options {sorted(options)} apply to bundled models only")
            return cls._from_model(name_or_path, site, joints)
        name = str(name_or_path)
        if name in myo.MODELS:
            if options:
                raise ArmikError(f"model {name!r} takes no options")
            info = myo.MODELS[name]
            arm = cls(myo.compile_spec(myo.build(name)), site=site or info.site,
                      joints=info.joints if joints is None else joints, name=name)
            arm.source = ("builder", name, {})
            return arm
        if name in models.VARIANTS:  # a bundled arm built with options, by its own name
            base, preset = models.VARIANTS[name]
            return cls._from_builder(base, site, joints, {**preset, **options})
        if name in models.BUNDLED:
            if options:
                return cls._from_builder(name, site, joints, options)
            path = models.bundled_path(name)
            return cls._from_file(path, site, joints, name)
        path = Path(name)
        if options:
            raise ArmikError(f"options {sorted(options)} apply to bundled models only, not to a file")
        if not path.suffix and not path.exists():
            raise ArmikError(f"unknown model {name!r}; bundled models: {', '.join(models.BUNDLED)}, "
                             f"with {myo.INSTALL}: {', '.join(myo.MODELS)}; or give the path of an MJCF file")
        return cls._from_file(path, site, joints, path.stem)

    @classmethod
    def _from_builder(cls, name: str, site: str | None, joints: Sequence[str] | None, options: dict[str, Any]) -> Arm:
        builder = models.BUILDERS.get(name)
        if builder is None:
            raise ArmikError(f"model {name!r} takes no options")
        takes = list(inspect.signature(builder).parameters)
        unknown = sorted(set(options) - set(takes))
        if unknown:
            raise ArmikError(f"model {name!r} takes no option {', '.join(map(repr, unknown))}; its options: "
                             f"{', '.join(takes)}")
        try:
            spec = builder(**options)
        except TypeError as exc:
            raise ArmikError(f"bad options for model {name!r}: {exc}") from None
        except ValueError as exc:
            raise ArmikError(str(exc)) from None
        # the bundled muscle arm and the left arm are other arms: their results and recordings say so
        label = name + ("_muscles" if options.get("muscles") else "") + ("_left" * (options.get("side") == "left"))
        arm = cls(_compile_spec(spec, f"model {name!r}"), site=site, joints=joints, name=label)
        arm.source = ("builder", name, copy.deepcopy(options))
        return arm

    @classmethod
    def _from_model(cls, model: mujoco.MjSpec | mujoco.MjModel, site: str | None, joints: Sequence[str] | None) -> Arm:
        """An arm of a model held in memory. Its `source` stays None: `armik.distributed` ships the
        pickled MjModel, which is exact (an MjSpec's XML need not load back: myo-sim's does not)."""
        if isinstance(model, mujoco.MjSpec):
            model = _compile_spec(model, model.modelname or "the MjSpec")
        return cls(model, site=site, joints=joints)

    @classmethod
    def _from_file(cls, path: Path, site: str | None, joints: Sequence[str] | None, name: str) -> Arm:
        arm = cls(_compile_file(path), site=site, joints=joints, name=name)
        try:
            arm.source = ("mjcf", path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError):  # (the text is only a way to rebuild the model elsewhere)
            pass
        return arm

    def _pick_joints(self, chain: list[int], joints: Sequence[str] | None) -> list[int]:
        """The IK's joints: `joints` checked, or the independent hinge and slide joints that move the site
        (on the chain, or driving a coupled joint on it), root to tip."""
        m, site = self.model, self.site
        movers: list[int] = []  # root to tip; an off-chain driver where its first dependent is
        for joint in chain:
            j = joint
            if j in self.couplings.by_dependent:
                j = self.couplings.root_driver(j)  # the driver moves the site through the dependent
                if j in chain:
                    continue  # placed at its own place on the chain
            if j >= 0 and j not in movers:
                movers.append(j)
        if joints is None:
            balls = [j for j in movers if m.jnt_type[j] == _BALL]
            if balls:
                raise ArmikError(
                    f"joint {_jname(m, balls[0])!r} on the chain to site {site!r} is a ball joint; armik moves "
                    "hinge and slide joints only: pass joints=[...] to choose them (the ball joint then "
                    "keeps its value)")
            ids = [j for j in movers if m.jnt_type[j] in (_HINGE, _SLIDE)]  # free joints: held fixed
        else:
            ids = []
            for jn in [joints] if isinstance(joints, str) else joints:  # a single name: that one joint
                j = mujoco.mj_name2id(m, _OBJ_JOINT, jn)
                if j < 0:
                    raise ArmikError(f"no joint {jn!r} in the model; joints: "
                                     f"{', '.join(_jname(m, i) for i in range(m.njnt))}")
                if j in self.couplings.by_dependent:
                    raise ArmikError(dependent_message(self.couplings, j))
                if m.jnt_type[j] not in (_HINGE, _SLIDE):
                    raise ArmikError(f"joint {jn!r} is not a hinge or slide joint; armik moves only those")
                if j not in movers:
                    raise ArmikError(f"joint {jn!r} is not on the chain from the root to site {site!r}, "
                                     "so it cannot move the endpoint")
                ids.append(j)
            ids = [j for j in movers if j in ids]  # root-to-tip order
        if not ids:
            raise ArmikError(f"no hinge or slide joint moves site {site!r}")
        return ids

    def _moved_bodies(self) -> list[int]:
        """The bodies the IK's joints move (body ids): theirs and everything below them."""
        m = self.model
        holders = {int(m.jnt_bodyid[j]) for j in self._moved_joints()}
        moved = []
        for b in range(m.nbody):
            a = b
            while a > 0 and a not in holders:
                a = int(m.body_parentid[a])
            if a > 0:
                moved.append(b)
        return moved

    def _moved_joints(self) -> list[int]:
        """The IK's joints and the dependents they drive (joint ids)."""
        mine = {int(j) for j in self.joint_ids}
        return [*mine, *(c.dependent for c in self.couplings.items
                         if self.couplings.root_driver(c.dependent) in mine)]

    def _narrow_to_dependents(self) -> None:
        """Narrow each driver's range to the values that keep the joints it drives within their ranges
        (MuJoCo's limits hold the dependents there too), to within the fit's slack (`RANGE_SLACK_RAD`)."""
        m = self.model
        index = {int(j): i for i, j in enumerate(self.joint_ids)}
        for c in self.couplings.items:
            i = index.get(self.couplings.root_driver(c.dependent), -1)
            if i < 0 or not m.jnt_limited[c.dependent]:
                continue
            slack = RANGE_SLACK_M if m.jnt_type[c.dependent] == _SLIDE else RANGE_SLACK_RAD
            low, high = m.jnt_range[c.dependent]
            span = driver_interval(self.couplings.polynomial_of(c.dependent), float(low) - slack, float(high) + slack,
                                   float(self.lower[i]), float(self.upper[i]), float(self.data.qpos[self.qpos_adr[i]]))
            if span is None:
                raise ArmikError(f"no value of joint {self.joint_names[i]!r} in its range keeps the joint it drives, "
                                 f"{_jname(m, c.dependent)!r}, within that joint's range ({low:g}..{high:g})")
            self.lower[i], self.upper[i] = span

    def chain_bodies(self) -> list[int]:
        """The model's body ids from the world's first child to the site's body, root to tip."""
        m = self.model
        body = int(m.site_bodyid[self.site_id])
        bodies = []
        while body > 0:
            bodies.append(body)
            body = int(m.body_parentid[body])
        return bodies[::-1]

    def chain_joints(self) -> list[int]:
        """The model's joint ids on the chain from the root to the site, root to tip (every type: the IK's
        hinges and slides, and any free or ball joint it holds)."""
        m = self.model
        joints: list[int] = []
        for b in self.chain_bodies():
            joints.extend(range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]))
        return joints

    def _geometry(self) -> tuple[np.ndarray, float, int]:
        """Reach centre, reach and task dimension (`armik.reach`), read off the model at q = 0 and by
        search. The joints counted are those that move: the IK's and the dependents they drive, on the
        chain (the distance between consecutive anchors on a chain does not change with the posture).
        Sets `_reach_free`, the reach with no joint ranges."""
        m, d = self.model, self.data
        chain = self.chain_joints()
        moved = set(self._moved_joints())
        joints = np.array([j for j in chain if j in moved and m.jnt_type[j] in (_HINGE, _SLIDE)], dtype=int)
        q_save = d.qpos.copy()
        self.write_q(d.qpos, np.zeros(self.n))
        mujoco.mj_kinematics(m, d)
        anchors, axes = d.xanchor[joints].copy(), d.xaxis[joints].copy()
        site = d.site_xpos[self.site_id].copy()
        slides = m.jnt_type[joints] == _SLIDE
        c = reach.centre(anchors, axes, ~slides)
        points = np.vstack([c, anchors[1:], site]) if len(anchors) else np.vstack([c, site])
        bound = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
        if np.any(slides):  # a slide joint can lengthen the chain by its largest excursion from 0
            rng = np.where(m.jnt_limited[joints, None].astype(bool), m.jnt_range[joints], np.inf)[slides]
            ext = np.max(np.abs(rng), axis=1)
            bound = bound + float(np.sum(ext)) if np.all(np.isfinite(ext)) else np.inf
        planar = bool(np.all(np.where(slides, np.abs(axes[:, 2]) < 1e-9, np.abs(axes[:, 2]) > 1 - 1e-9)))
        self.plane_z = float(site[2])  # a planar arm's endpoint stays at this height
        self.task_dims = 2 if planar else 3
        self._reach_free, reach_in_range = bound, bound
        self.q_farthest = np.clip(np.zeros(self.n), self.lower, self.upper)
        if np.isfinite(bound) and bound > 0:
            evaluate, starts = reach.evaluator(self, c), [np.zeros(self.n), self.q_home]
            free = np.full(self.n, np.inf)
            self._reach_free, q_free = reach.farthest(evaluate, -free, free, starts, bound)
            limited = bool(np.any(np.isfinite(self.lower) | np.isfinite(self.upper)))
            reach_in_range, self.q_farthest = self._reach_free, q_free
            if limited:
                reach_in_range, self.q_farthest = reach.farthest(evaluate, self.lower, self.upper, starts,
                                                                 self._reach_free)
        d.qpos[:] = q_save
        mujoco.mj_kinematics(m, d)
        return c, reach_in_range, self.task_dims

    @property
    def length_scale(self) -> float:
        """The arm's size (m) where a rule needs one (the reversal guard's least damping, how far a target
        may be): `max_reach`, or 1 m where a slide without limits leaves the reach unbounded (inf)."""
        return self.max_reach if math.isfinite(self.max_reach) else 1.0

    def reach(self, limits: bool = True) -> float:
        """The farthest the endpoint gets from `base` (m), within the joint ranges or without them.

        Args:
            limits: whether the joint ranges hold (as `solve`'s option).

        Returns:
            `max_reach`, or the reach with no joint ranges.
        """
        return self.max_reach if limits else self._reach_free

    def reach_floor(self, target: np.ndarray, limits: bool = True) -> tuple[bool, float]:
        """Whether a target lies beyond reach, and the least endpoint error any posture can have there.

        Args:
            target: (3,) m.
            limits: whether the joint ranges hold.

        Returns:
            (beyond, floor m): ‖target − base‖ > reach, and max(0, ‖target − base‖ − reach).
        """
        R = self.reach(limits)
        dist = float(np.linalg.norm((np.asarray(target, dtype=float) - self.base)[: self.task_dims]))
        return dist > R, max(0.0, dist - R)

    def _value_and_range(self, j: int, value: float) -> str:
        """"name=value unit (range lo..hi)" of joint j as people read it: degrees, or m for a slide joint."""
        if j in self.slides:
            return f"{self.joint_names[j]}={value:.4f} m (range {self.lower[j]:.3f}..{self.upper[j]:.3f})"
        return (f"{self.joint_names[j]}={np.degrees(value):.2f} deg (range {np.degrees(self.lower[j]):.1f}.."
                f"{np.degrees(self.upper[j]):.1f})")

    # --- kinematics --------------------------------------------------------------------
    def set_q(self, q: np.ndarray) -> None:
        """Write q into `data.qpos` and update the kinematics (positions and frames), unchecked.

        Args:
            q: joint angles (n,) rad (m for a slide joint).
        """
        self.data.qpos[self._qpos_slice] = q
        if self._coupled:
            self.couplings.apply(self.data.qpos)
        mujoco.mj_kinematics(self.model, self.data)

    def write_q(self, qpos: np.ndarray, q: ArrayLike) -> None:
        """Write a posture into any qpos of this model: the IK's joints, then the joints they drive
        (the model's joint equalities). Use it wherever a posture goes into an MjData.

        Args:
            qpos: a qpos array (nq,) of `model` (changed in place).
            q: joint values (n,) rad (m for a slide joint).
        """
        qpos[self._qpos_slice] = q
        self.couplings.apply(qpos)

    def endpoint(self) -> np.ndarray:
        """The endpoint site's world position for the q last set.

        Returns:
            (3,) m: a view into `data`, copy it to keep it.
        """
        return self.data.site_xpos[self.site_id]

    def forward(self, q: ArrayLike) -> np.ndarray:
        """Forward kinematics: where the endpoint is at a posture (which stays set).

        Args:
            q: joint angles (n,) rad.

        Returns:
            The endpoint position (3,) m in world coordinates.

        Raises:
            ArmikError: unless q is n finite numbers.
        """
        self.set_q(self.check_q(q))
        return self.endpoint().copy()

    def site_rotation(self, q: ArrayLike) -> np.ndarray:
        """The endpoint site's orientation at a posture (which stays set).

        Args:
            q: joint angles (n,) rad.

        Returns:
            A 3×3 rotation matrix (world from site).

        Raises:
            ArmikError: unless q is n finite numbers.
        """
        self.set_q(self.check_q(q))
        return self.data.site_xmat[self.site_id].reshape(3, 3).copy()

    def jacobian_full(self) -> tuple[np.ndarray, np.ndarray]:
        """The endpoint's position and rotation Jacobians at the q last set, from `mj_jacSite`.

        Returns:
            (Jp, Jr), each (3, n) (new arrays): m/rad and rad/rad.
        """
        mujoco.mj_comPos(self.model, self.data)  # mj_jacSite needs mj_kinematics and mj_comPos
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.site_id)
        if self._coupled:  # a driver's column gains its dependents' (chain rule)
            self.couplings.chain_rule(self.data.qpos, self._jacp, self._jacr)
        return self._jacp[:, self.dof_adr], self._jacr[:, self.dof_adr]

    def jacobian(self, q: ArrayLike) -> np.ndarray:
        """The task Jacobian d endpoint / d q at a posture (which stays set), from `mj_jacSite`.

        Args:
            q: joint angles (n,) rad.

        Returns:
            (task_dims, n) m/rad.

        Raises:
            ArmikError: unless q is n finite numbers.
        """
        self.set_q(self.check_q(q))
        return self.jacobian_full()[0][: self.task_dims].copy()

    def claim(self) -> threading.Lock:
        """This arm's working data (`data`) for the calling thread, until it releases the returned lock.

        An Arm is single-threaded: `solve` and `velocity_ik` work in `arm.data` and leave it at their
        posture, so a second thread arriving meanwhile gets a clear error instead of a wrong answer.

        Returns:
            The arm's lock, acquired. Raises ArmikError when another thread holds it.
        """
        lock = self.__dict__.get("_busy")
        if lock is None:
            lock = self.__dict__.setdefault("_busy", threading.Lock())  # (setdefault: atomic under the GIL)
        if not lock.acquire(blocking=False):
            raise ArmikError(f"this Arm ({self.name}) is in use by another thread: an Arm is single-threaded; give "
                             "each thread its own Arm.load(...), or use solve_many(..., workers=k) for parallel solves")
        return lock

    # --- input checking ----------------------------------------------------------------
    def check_q(self, q: ArrayLike | None, name: str = "q", within_limits: bool = False,
                slack: float = 1e-9) -> np.ndarray:
        """Check joint angles and return them as a float array.

        Args:
            q: n joint angles (rad; m for a slide joint), or None for `q_home`.
            name: what to call q in an error message.
            within_limits: also require q within the joint ranges, to `slack`.
            slack: how far past a range q may lie (rad, or m): the default 1e-9 is rounding, and q is
                clipped onto the ranges; a larger one (a posture a simulation's soft limits reach) leaves
                q as it is.

        Returns:
            q as an (n,) float array (rad).

        Raises:
            ArmikError: if q is not n finite numbers (or is outside the ranges, when asked).
        """
        if q is None:
            return self.q_home.copy()
        v = real_array(q, name, f"{self.n} numbers (rad)").reshape(-1)
        if v.shape != (self.n,):
            raise ArmikError(f"{name} must have {self.n} values (one per joint: {', '.join(self.joint_names)}), "
                             f"got {v.size}")
        if not np.all(np.isfinite(v)):
            raise ArmikError(f"{name} must be finite, got {v}")
        if within_limits:
            out = (v < self.lower - slack) | (v > self.upper + slack)
            if np.any(out):
                bad = ", ".join(self._value_and_range(int(i), float(v[i])) for i in np.flatnonzero(out))
                hint = " (angles in radians: degrees given?)" if np.any(np.abs(v) > 2 * np.pi) else ""
                raise ArmikError(f"{name} is outside the joint ranges{hint}: {bad}")
            if slack <= 1e-9:
                v = np.clip(v, self.lower, self.upper)  # within the rounding slack: onto the range
        return v

    def check_target(self, target: ArrayLike) -> np.ndarray:
        """Check a target position and return it in 3-D.

        Args:
            target: (x, y, z) m; a planar arm also takes (x, y), in its plane.

        Returns:
            The target (3,) m.

        Raises:
            ArmikError: for anything but 3 (or, planar, 2) finite numbers, a target off a planar
                arm's plane, or one more than `MAX_TARGET_REACHES` reaches away (`length_scale`, at least 1 m).
        """
        t = real_array(target, "target", "numbers (m)").reshape(-1)
        if self.task_dims == 2 and t.shape == (2,):
            t = np.array([t[0], t[1], self.plane_z])
        if t.shape != (3,):
            want = "2 values (x, y) or 3" if self.task_dims == 2 else "3 values (x, y, z)"
            raise ArmikError(f"target must have {want} in metres, got {t.size}")
        if not np.all(np.isfinite(t)):
            raise ArmikError(f"target must be finite, got {t}")
        far = float(np.max(np.abs(t - self.base)))  # (no overflow for huge coordinates)
        if far > MAX_TARGET_REACHES * max(self.length_scale, 1.0):
            reach = (f"{self.max_reach:.3g} m" if math.isfinite(self.max_reach) else
                     "unbounded: a slide joint without limits")
            raise ArmikError(f"target is {far:.3g} m from the shoulder, more than {MAX_TARGET_REACHES:.0e} times the "
                             f"arm's reach ({reach}; at least 1 m counted): give a target in metres near the arm")
        if self.task_dims == 2 and abs(t[2] - self.plane_z) > 1e-9:
            raise ArmikError(f"this planar arm reaches in the plane z = {self.plane_z:g} m; got z = {t[2]:g} "
                             "(give (x, y) only)")
        return t

    def random_q(self, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        """Uniform random postures within `sample_bounds` that the arm can take: inside its coupled
        ranges and at least the IK's margin from its body (`armik.constraints`), by rejection; for an
        arm without such constraints, plain uniform draws.

        Args:
            rng: the random generator.
            size: how many postures, or None for one.

        Returns:
            (n,) or (size, n) rad (m for slide joints).

        Raises:
            ArmikError: when 1000 rounds of draws find too few admissible postures.
        """
        lo, hi = self.sample_bounds()
        shape = (self.n,) if size is None else (size, self.n)
        c = self.constraints
        if not (c.coupled or c.has_body):
            return rng.uniform(lo, hi, size=shape)
        want, kept = 1 if size is None else size, list[np.ndarray]()
        for _ in range(1000):
            if sum(len(k) for k in kept) >= want:
                break
            Q = rng.uniform(lo, hi, size=(max(want, 16), self.n))
            kept.append(Q[self.admissible(Q, c.margin)])  # postures the IK may return: clear by its margin
        Q = np.concatenate(kept)[:want]
        if len(Q) < want:
            raise ArmikError(f"{self.name}: found only {len(Q)} admissible postures of {want} asked for")
        return Q[0] if size is None else Q

    def admissible(self, Q: ArrayLike, margin: float = 0.0) -> np.ndarray:
        """Which postures the arm can take: within its joint and coupled ranges, and every arm geom at
        least `margin` (m) from its body (`armik.constraints`). Works in its own MjData (thread-safe).

        Args:
            Q: (N, n) or (n,) postures, rad.
            margin: the clearance from the body, m (0: not inside it).

        Returns:
            (N,) bool.
        """
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        ok = within_ranges(Q, self.lower, self.upper, self.constraints.table)
        if len(self.constraints.pairs):
            data = mujoco.MjData(self.model)  # its own: solve_many's threads draw restart postures at once
            data.qpos[:] = self.data.qpos
            for i in np.flatnonzero(ok):
                ok[i] = self._clearance(data, Q[i], margin + 1e-3) >= margin
        return ok

    def body_clearance(self, q: ArrayLike, reach: float = 0.1) -> float:
        """The least distance between the arm's geoms and its body at a posture (negative: inside by that
        much), looking no farther than `reach`. Works in its own MjData (thread-safe).

        Args:
            q: (n,) posture, rad.
            reach: how far to look, m (farther counts as `reach`).

        Returns:
            The distance, m (`reach` for an arm without a body).
        """
        if not len(self.constraints.pairs):
            return reach
        data = mujoco.MjData(self.model)
        data.qpos[:] = self.data.qpos
        return self._clearance(data, np.asarray(q, dtype=float), reach)

    def _clearance(self, data: mujoco.MjData, q: np.ndarray, reach: float) -> float:
        """The body clearance (m, up to `reach`) of posture q, computed in `data`."""
        data.qpos[self._qpos_slice] = q
        if self._coupled:
            self.couplings.apply(data.qpos)
        mujoco.mj_kinematics(self.model, data)
        return clearance(self.model, data, self.constraints.pairs, reach, self.constraints.shapes)[0]

    def sample_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Finite bounds to sample postures from.

        Returns:
            (low, high), each (n,): the joint ranges, or ±π rad for an unlimited hinge and ±1 m for
            an unlimited slide.
        """
        slide = self.model.jnt_type[self.joint_ids] == _SLIDE
        default = np.where(slide, 1.0, np.pi)
        return (np.where(np.isfinite(self.lower), self.lower, -default),
                np.where(np.isfinite(self.upper), self.upper, default))

    @property
    def muscles(self) -> tuple[str, ...]:
        """The names of the model's muscle actuators (empty for a torque-driven arm)."""
        return tuple(mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, int(a)) or f"actuator{a}"
                     for a in muscle_actuators(self.model))

    def __repr__(self) -> str:
        return (f"Arm({self.name!r}, joints={list(self.joint_names)}, site={self.site!r}, "
                f"max_reach={self.max_reach:.3f} m)")


def muscle_actuators(model: mujoco.MjModel) -> np.ndarray:
    """The ids of a model's muscle actuators: MuJoCo's muscle gain (force-length-velocity) or its
    muscle activation dynamics.

    Args:
        model: the model.

    Returns:
        Actuator ids (k,), in model order.
    """
    muscle = ((model.actuator_gaintype == mujoco.mjtGain.mjGAIN_MUSCLE)
              | (model.actuator_dyntype == mujoco.mjtDyn.mjDYN_MUSCLE))
    return np.flatnonzero(muscle)


def _jname(model: mujoco.MjModel, j: int) -> str:
    return mujoco.mj_id2name(model, _OBJ_JOINT, j) or f"joint{j}"


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """A slice when the indices are contiguous (faster to assign through), else the indices."""
    if idx.size and np.all(np.diff(idx) == 1):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


def _compile_file(path: Path) -> mujoco.MjModel:
    if not path.is_file():
        raise ArmikError(f"no MJCF file at {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        msg = " ".join(str(exc).split())
        raise ArmikError(f"could not load MJCF file {path}: {msg}") from None
    return _compile_spec(spec, f"MJCF file {path}")


def _compile_spec(spec: mujoco.MjSpec, what: str) -> mujoco.MjModel:
    """Compile a spec, refusing a keyframe whose qpos has the wrong length (MuJoCo pads it silently)."""
    keys = [(key.name, len(key.qpos)) for key in spec.keys]  # before compiling: it pads them
    try:
        model = spec.compile()
    except ValueError as exc:
        msg = " ".join(str(exc).split())
        raise ArmikError(f"could not load {what}: {msg}") from None
    for name, size in keys:
        if size not in (0, model.nq):
            raise ArmikError(f"keyframe {name or '(unnamed)'!r} of {what} has {size} qpos values; the "
                             f"model has nq = {model.nq} (one per joint coordinate)")
    return model
