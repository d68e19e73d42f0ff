"""The bundled arm models: where their MJCF files live and how to build them for other subjects.

`models/planar_arm.xml` is the planar shoulder-elbow-wrist arm of a 1.75 m, 75 kg adult.
`build_planar` builds the same arm, or any planar chain, with `mujoco.MjSpec`, so that a
subject's height and mass, or arbitrary link lengths (e.g. a two-link arm for closed-form
checks), give a model of the same structure. All segment coefficients come from
`armik.anthropometry`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from armik import anthropometry as anth
from armik import constraints, myo

# The wheel ships the repository's `models/` folder inside the package as armik/mjcf; a source
# checkout or an editable install finds it beside the package at the repository root.
_HERE = Path(__file__).resolve().parent
MODELS_DIR = next((p for p in (_HERE / "mjcf", _HERE.parent / "models") if p.is_dir()), _HERE / "mjcf")

BUNDLED = {
    "planar": "planar_arm.xml",
    "human": "human_arm.xml",
}

VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {"planar_muscles": ("planar", {"muscles": True}),
                                                   "human_left": ("human", {"side": "left"})}
"""Bundled arms built with options, by name: `Arm.load("planar_muscles")` is `Arm.load("planar", muscles=True)`,
`Arm.load("human_left")` is `Arm.load("human", side="left")` (the names results and recordings carry)."""


DATA_SOURCES = ("segments de Leva 1996 (1.75 m, 75 kg male; hand to the fingertip); ranges AAOS (Norkin & White); "
                "torque limits: the subject's strength, anthropometry.STRENGTH_NM (wrist Delp et al. 1996, forearm "
                "O'Sullivan & Gallwey 2002, shoulder and elbow studies, plane of elevation Millard's set in RBDL); "
                "docs/models.md")
"""Where the bundled arms' numbers come from, in one line (`armik models` prints it)."""


def bundled_path(name: str) -> Path:
    """Path of a bundled model's MJCF file.

    Args:
        name: a key of `BUNDLED` ("planar", "human").

    Returns:
        The MJCF file's path (in the package, or in the checkout's models/ folder).

    Raises:
        ValueError: for an unknown name.
    """
    if name not in BUNDLED:
        raise ValueError(f"unknown model {name!r}; bundled models: {', '.join(sorted(BUNDLED))}")
    return MODELS_DIR / BUNDLED[name]


# A comfortable planar posture in front of the body: shoulder 30 deg, elbow 90 deg, wrist 0.
PLANAR_HOME_DEG = (30.0, 90.0, 0.0)


def _capsule_radius(length_m: float) -> float:
    # For looks only (the inertia is explicit): a segment about 1/8 as thick as it is long.
    return float(np.clip(0.12 * length_m, 0.01, 0.05))


def build_planar(
    lengths: Sequence[float] | None = None,
    ranges: Sequence[tuple[float, float]] | None = None,
    masses: Sequence[float] | None = None,
    height: float = anth.REFERENCE_HEIGHT_M,
    mass: float = anth.REFERENCE_MASS_KG,
    q_home: ArrayLike | None = None,
    muscles: bool = False,
    sex: str = "male",
) -> mujoco.MjSpec:
    """A planar arm moving in the horizontal plane (all hinges about +z), as an `MjSpec`.

    Without `lengths` it is the human shoulder-elbow-wrist arm of a subject of `height`, `mass`
    and `sex`: the same de Leva (1996) segments as `build_human`'s (upper arm, forearm, hand to
    the fingertip; moments of inertia about the vertical from the transverse radii of gyration),
    joints named shoulder, elbow, wrist, with AAOS ranges, and motors limited to the subject's
    strength (`anthropometry.strength_limits` of the 3D arm's joint each one is,
    `anthropometry.PLANAR_STRENGTH_JOINTS`). With `lengths` it is a chain of that many links (joints j0, j1, ...),
    unlimited unless `ranges` are given; link masses default to 1 kg per metre of link, as thin
    rods.

    The shoulder is at the origin; with q = 0 the arm is stretched along +x. The endpoint
    site `hand` is at the tip of the last link. Frame: x lateral, y anterior, z up.

    Args:
        lengths: link lengths (m), one per joint; None for the human arm.
        ranges: joint ranges (deg), one (low, high) pair per joint; default the AAOS ranges for
            the human arm, unlimited joints for a chain.
        masses: link masses (kg) of a chain (ignored for the human arm); default 1 kg/m of link.
        height: the subject's height (m), for the human arm.
        mass: the subject's mass (kg), for the human arm.
        q_home: the `home` key posture (rad); default `PLANAR_HOME_DEG` for the human arm, no
            key for a chain.
        muscles: drive the human arm by its eight muscles (`anthropometry.PLANAR_MUSCLES`, MuJoCo
            muscle actuators on fixed tendons with constant moment arms) instead of torque motors.
        sex: "male" or "female": which of de Leva's columns and which strength, for the human arm.

    Returns:
        The model specification; `.compile()` gives the `MjModel`.

    Raises:
        ValueError: for a non-positive height or mass, an unknown sex, bad lengths, masses or ranges.
    """
    human = lengths is None
    if muscles and not human:
        raise ValueError("muscles=True is the human planar arm's: leave out lengths")
    if not human:
        _no_subject_for_a_chain(height, mass, sex)
    if lengths is None:
        links = _planar_human_links(height, mass, sex)
        if ranges is None:
            ranges = list(anth.PLANAR_RANGES_DEG.values())
        if q_home is None:
            q_home = np.deg2rad(PLANAR_HOME_DEG)
    else:
        links = _planar_chain_links(lengths, masses)
    n = len(links.lengths)
    range_pairs = None if ranges is None else _check_ranges(ranges, n)

    spec = _new_spec(("planar_muscle_arm" if muscles else "planar_arm") if human else f"planar_{n}link")
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1])
    body_names = ("upper_arm", "forearm", "hand") if human else tuple(f"link{i}" for i in range(n))
    _add_planar_links(spec, links, body_names, range_pairs)
    if muscles:
        _add_planar_muscles(spec, links.names, np.deg2rad(PLANAR_HOME_DEG))
        spec.add_key(name="home", qpos=np.asarray(q_home, float))
        return spec
    # A torque motor per joint (ctrl in N·m); the simulation chooses the control law. Limits: the
    # human arm's, the subject's strength; a generic chain gets enough to swing its links
    # at 100 rad/s² about the base (a generous bound: the limits only guard against blow-ups).
    for i, name in enumerate(links.names):
        if human:
            limits = anth.strength_limits(anth.PLANAR_STRENGTH_JOINTS[name], sex, float(height), float(mass))
        else:
            outer = sum(links.masses[i:]) * sum(links.lengths[i:]) ** 2
            limits = (-float(np.ceil(100.0 * outer)), float(np.ceil(100.0 * outer)))
        _add_motor(spec, name, limits)
    if q_home is not None:
        spec.add_key(name="home", qpos=np.asarray(q_home, float))
    return spec


def _add_planar_muscles(spec: mujoco.MjSpec, joints: Sequence[str], q_ref: np.ndarray) -> None:
    """The planar arm's muscles: a fixed tendon per muscle, length = −Σ r_j q_j (so a flexor, r > 0,
    shortens as its joint flexes), and a MuJoCo muscle on it whose lengthrange puts it at its
    published normalised length at the reference posture `q_ref` (rad): MuJoCo's muscle reads its
    optimal length L0 from lengthrange / operating range (`mj_setLengthRange` is not needed)."""
    for m in anth.PLANAR_MUSCLES:
        tendon = spec.add_tendon(name=m.name)
        for joint, r in zip(joints, m.moment_arm, strict=True):
            if r:
                tendon.wrap_joint(joint, -r)
        length_ref = -float(np.dot(m.moment_arm, q_ref))
        r0, r1 = m.operating_range
        low = length_ref - (m.reference_length - r0) * m.optimal_length
        act = spec.add_actuator(name=m.name, target=m.name, trntype=mujoco.mjtTrn.mjTRN_TENDON)
        lmin, lmax, vmax, fpmax, fvmax = m.shape
        act.set_to_muscle(timeconst=list(anth.MUSCLE_TIME_CONSTANTS_S), tausmooth=0.0, range=[r0, r1],
                          force=m.force, scale=1.0, lmin=lmin, lmax=lmax, vmax=vmax, fpmax=fpmax, fvmax=fvmax)
        act.lengthrange = [low, low + (r1 - r0) * m.optimal_length]
        act.ctrlrange = [0.0, 1.0]  # excitation, as MyoSuite's muscles
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE


@dataclass(frozen=True)
class _PlanarLinks:
    """The links of a planar chain: joint names; lengths (m), masses (kg), centre of mass from the
    proximal joint (m); principal moments of inertia (kg·m²) about the centre of mass, as
    (across, across, longitudinal)."""

    names: list[str]
    lengths: list[float]
    masses: list[float]
    coms: list[float]
    inertias: list[np.ndarray]


def _new_spec(modelname: str) -> mujoco.MjSpec:
    """An empty spec with the settings every bundled arm shares: radians, explicit inertias, 2 ms steps."""
    spec = mujoco.MjSpec()
    spec.modelname = modelname
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = 0.002
    return spec


def _no_subject_for_a_chain(height: Any, mass: Any, sex: Any) -> None:
    """Raise ValueError where a subject's height, mass or sex is given for a chain of lengths (they would be
    ignored: a chain's links take masses, kg per link)."""
    subject = (("height", height, anth.REFERENCE_HEIGHT_M), ("mass", mass, anth.REFERENCE_MASS_KG),
               ("sex", sex, "male"))
    given = [k for k, v, default in subject if v != default]
    if given:
        raise ValueError(f"{', '.join(given)}: for the human planar arm only, leave out lengths (a chain of lengths "
                         "takes masses, kg per link)")


def _check_subject(height: Any, mass: Any, sex: Any) -> None:
    """Raise ValueError unless height (m) and mass (kg) are numbers a person can have
    (`anthropometry.HEIGHT_RANGE_M`, `MASS_RANGE_KG`) and sex is one of de Leva's columns."""
    for what, value, unit, (low, high) in (("height", height, "metres", anth.HEIGHT_RANGE_M),
                                           ("mass", mass, "kilograms", anth.MASS_RANGE_KG)):
        v = float(value) if isinstance(value, numbers.Real) and not isinstance(value, bool) else math.nan
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{what} must be a positive, finite number of {unit}, got {value!r}")
        if not low <= v <= high:
            in_cm = what == "height" and 100 * low <= v <= 100 * high
            hint = f" (in {unit}: {v / 100:g} for {v:g} cm?)" if in_cm else ""
            raise ValueError(f"{what} must be a person's, {low:g}-{high:g} {unit}, got {value!r}{hint}")
    if sex not in anth.DELEVA_ARM:
        raise ValueError(f"sex must be one of {', '.join(map(repr, anth.SEXES))}, got {sex!r}")


def _planar_human_links(height: float, mass: float, sex: str) -> _PlanarLinks:
    """de Leva's upper arm, forearm and hand (to the fingertip) for a subject of `height` (m), `mass` (kg), `sex`.

    In the horizontal plane each segment turns about its medio-lateral axis (horizontal flexion at 90°
    of abduction, elbow and wrist flexion): the moment about the vertical is the transverse one.
    """
    _check_subject(height, mass, sex)
    segs = [anth.DELEVA_ARM[sex][k] for k in ("upper_arm", "forearm", "hand")]
    lengths = [s.length * height for s in segs]
    masses = [s.mass * mass for s in segs]
    coms = [s.com * L for s, L in zip(segs, lengths, strict=True)]
    # (vertical, in-plane across, longitudinal) = (transverse, sagittal, longitudinal)
    inertias = [s.inertia(L, m)[[1, 0, 2]] for s, L, m in zip(segs, lengths, masses, strict=True)]
    return _PlanarLinks(list(anth.PLANAR_RANGES_DEG), lengths, masses, coms, inertias)


def _planar_chain_links(lengths: Sequence[float], masses: Sequence[float] | None) -> _PlanarLinks:
    """Thin rods of the given lengths (m) and masses (kg, default 1 kg/m), joints j0, j1, ..."""
    lengths = [float(L) for L in lengths]
    if len(lengths) < 1 or not all(np.isfinite(L) and 1e-6 <= L <= 1e4 for L in lengths):
        raise ValueError(f"lengths must be one or more positive numbers, between 1e-6 and 1e4 m, got {lengths}")
    masses = [1.0 * L for L in lengths] if masses is None else [float(m) for m in masses]
    if len(masses) != len(lengths) or not all(np.isfinite(m) and m > 0 for m in masses):
        raise ValueError("masses must be one positive number (kg) per link")
    coms = [0.5 * L for L in lengths]
    # Thin rod about its centre: m L^2 / 12 across; a small longitudinal moment keeps it physical.
    inertias = [np.array([m * L * L / 12, m * L * L / 12, 1e-3 * m * L * L])
                for L, m in zip(lengths, masses, strict=True)]
    return _PlanarLinks([f"j{i}" for i in range(len(lengths))], lengths, masses, coms, inertias)


def _check_ranges(ranges: Sequence[tuple[float, float]], n: int) -> list[tuple[float, ...]]:
    """`ranges` as n (low, high) pairs of floats (deg) with low < high, or ValueError."""
    pairs = [tuple(float(v) for v in r) for r in ranges]
    if len(pairs) != n or not all(len(r) == 2 and np.all(np.isfinite(r)) and r[0] < r[1] for r in pairs):
        raise ValueError(f"ranges must be {n} (low, high) pairs in degrees with low < high, got {pairs}")
    return pairs


def _add_planar_links(spec: mujoco.MjSpec, links: _PlanarLinks, body_names: Sequence[str],
                      ranges: list[tuple[float, ...]] | None) -> None:
    """The chain of bodies along +x, a hinge about +z at each body's origin, and the `hand` site at the tip."""
    parent = spec.worldbody
    rows = zip(body_names, links.names, links.lengths, links.masses, links.coms, links.inertias, strict=True)
    for i, (body_name, name, L, m, c, inertia) in enumerate(rows):
        body = parent.add_body(name=body_name, pos=[links.lengths[i - 1] if i else 0.0, 0, 0])
        body.mass = m
        body.ipos = [c, 0, 0]
        # Body x runs along the segment: longitudinal moment about x, the across moments about y, z.
        body.inertia = [inertia[2], inertia[1], inertia[0]]
        body.explicitinertial = True
        joint = body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], damping=0.05)
        if ranges is not None:
            joint.range = np.deg2rad(ranges[i])
            joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        else:
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, L, 0, 0], size=[_capsule_radius(L), 0, 0],
                      contype=0, conaffinity=0, rgba=[0.85, 0.7, 0.6, 1], mass=0)
        parent = body
    parent.add_site(name="hand", pos=[links.lengths[-1], 0, 0], size=[0.01, 0, 0])


# --- The 3D 7-DoF human arm -------------------------------------------------------------------

@dataclass(frozen=True)
class HumanJoint:
    """One hinge of the 7-DoF arm.

    body: the body it moves; axis: right arm, in that body's frame with the arm hanging at q = 0
    (= in world axes: x forward, y left, z up); damping (N·m·s/rad) and armature (kg·m²) keep the
    simulation calm (numerical aids: `SimResult` and `inverse_dynamics` report their torques apart).
    The actuator limits are the subject's strength, `anthropometry.strength_limits`.
    """

    name: str
    body: str
    axis: tuple[float, float, float]
    damping: float
    armature: float


# ISB sequence (Wu et al. 2005; axes as in arm_data.md §3b): shoulder Y-X-Y (plane of elevation
# about the thorax vertical, elevation about the rotated -x, axial rotation about the humerus),
# elbow flexion about the humeral medio-lateral axis, pronation about the forearm, then wrist
# flexion and deviation. Zero pose: arm hanging, forearm in neutral (thumb forward, palm facing
# the thigh), so that at q = 0 the wrist flexion axis is +x and the deviation axis +y (in the
# anatomical, supinated pose they are -y and +x, as in arm_data.md). Positive = the named motion.
# Torque limits: the subject's strength per direction and sex (anthropometry.STRENGTH_NM, with
# its sources), scaled with mass × height.
# Armature: 0.01 kg·m² at shoulder and elbow; 0.001 at forearm and wrist, whose own inertias are
# only ~0.002-0.004 kg·m² (0.01 would triple them).
HUMAN_JOINTS = (
    HumanJoint("shoulder_elv_plane", "upper_arm", (0.0, 0.0, 1.0), 0.5, 0.01),
    HumanJoint("shoulder_elevation", "upper_arm", (-1.0, 0.0, 0.0), 0.5, 0.01),
    HumanJoint("shoulder_rotation", "upper_arm", (0.0, 0.0, 1.0), 0.5, 0.01),
    HumanJoint("elbow_flexion", "forearm", (0.0, -1.0, 0.0), 0.3, 0.01),
    HumanJoint("forearm_pronation", "forearm", (0.0, 0.0, 1.0), 0.1, 0.001),
    HumanJoint("wrist_flexion", "hand", (1.0, 0.0, 0.0), 0.1, 0.001),
    HumanJoint("wrist_deviation", "hand", (0.0, 1.0, 0.0), 0.1, 0.001),
)

# Home: hand in front of the lower chest, elbow bent, forearm neutral (thumb up), wrist straight.
# Elevation 50 deg keeps the shoulder away from the Y-X-Y gimbal lock at elevation 0.
HUMAN_HOME_DEG = {
    "shoulder_elv_plane": 70.0, "shoulder_elevation": 50.0, "shoulder_rotation": -10.0,
    "elbow_flexion": 90.0, "forearm_pronation": 0.0, "wrist_flexion": 0.0, "wrist_deviation": 0.0,
}

_SKIN = [0.87, 0.72, 0.6, 1.0]
_SHIRT = [0.35, 0.45, 0.6, 1.0]


def build_human(height: float = anth.REFERENCE_HEIGHT_M, mass: float = anth.REFERENCE_MASS_KG,
                sex: str = "male", side: str = "right") -> mujoco.MjSpec:
    """The 7-DoF human arm on a fixed torso, as an `MjSpec`; `models/human_arm.xml` is the default.

    Lengths and masses scale with height and mass by de Leva (1996) (columns chosen by `sex`);
    inertias follow as m·(Rg·L)². The left arm is the mirror image of the right across the
    sagittal plane (y -> -y, axis (ax, ay, az) -> (-ax, ay, -az)), so the same q puts its hand at
    the mirror image of the right hand.

    World frame: origin on the floor under the mid-point between the shoulders, x forward, y left,
    z up. Joints as in `HUMAN_JOINTS`, ranges `anthropometry.HUMAN_RANGES_DEG`. The endpoint site
    `hand` is at the tip of the middle finger (DAC3), the distal end of de Leva's fingertip hand
    segment (as the planar arm's). Torque limits: the subject's strength (`anthropometry.strength_limits`: per
    joint, direction and sex, scaled with mass × height as gravity torques are).

    Args:
        height: the subject's height (m).
        mass: the subject's mass (kg).
        sex: "male" or "female": which of de Leva's columns.
        side: "right" or "left" arm.

    Returns:
        The model specification; `.compile()` gives the `MjModel`.

    Raises:
        ValueError: for a height or mass that is not a positive finite number, or an unknown sex or side.
    """
    _check_subject(height, mass, sex)
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    H, M = float(height), float(mass)
    s = H / anth.REFERENCE_HEIGHT_M          # scale of the picture-only geoms
    seg = anth.DELEVA_ARM[sex]
    L = {k: v.length * H for k, v in seg.items()}

    spec = _new_spec("human_arm" if side == "right" else "human_arm_left")
    spec.worldbody.add_light(pos=[1.5, -1.0, 3.0], dir=[-0.5, 0.35, -1.0])
    torso = _add_torso(spec.worldbody, H, s)
    shoulder = [0.0, -_ym(side) * anth.BIACROMIAL_WIDTH * H / 2, anth.shoulder_height(sex) * H]
    bodies = _add_arm_bodies(torso, seg, L, {k: v.mass * M for k, v in seg.items()}, shoulder)
    for j in HUMAN_JOINTS:
        lo, hi = anth.HUMAN_RANGES_DEG[j.name]
        bodies[j.body].add_joint(name=j.name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=_side_axis(j.axis, side),
                                 range=np.deg2rad([lo, hi]), limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                                 damping=j.damping, armature=j.armature)
    _add_arm_geoms(bodies, {**L, "knuckle": anth.DELEVA_HAND_MET3[sex].length * H}, s, _ym(side))
    for j in HUMAN_JOINTS:
        # A torque motor per joint (ctrl in N·m), limited to the subject's strength in each direction.
        _add_motor(spec, j.name, anth.strength_limits(j.name, sex, H, M))
    spec.add_key(name="home", qpos=np.deg2rad([HUMAN_HOME_DEG[j.name] for j in HUMAN_JOINTS]))
    constraints.add_to_spec(spec, shoulder_ranges(), anth.BODY_GEOMS, anth.BODY_MARGIN_M)
    return spec


def shoulder_ranges() -> list[constraints.CoupledRange]:
    """The human arm's posture-dependent shoulder range (`anthropometry.SHOULDER_TWIST_DEG`,
    `SHOULDER_ELEVATION_DEG`) as coupled ranges on the plane of elevation (rad)."""
    out = []
    for joint, rows, offset in (("shoulder_elevation", anth.SHOULDER_ELEVATION_DEG, 0.0),
                                ("shoulder_rotation", anth.SHOULDER_TWIST_DEG, 1.0)):
        x, low, high = np.radians(np.array(rows)).T
        out.append(constraints.CoupledRange(joint, "shoulder_elv_plane", offset, tuple(x), tuple(low), tuple(high)))
    return out


def _add_motor(spec: mujoco.MjSpec, joint: str, limits: tuple[float, float]) -> None:
    """A torque motor on `joint` (ctrl in N·m), its ctrlrange and forcerange `limits` (low, high) N·m."""
    act = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_motor()
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.ctrlrange = list(limits)
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = list(limits)


# Picture geoms: no mass, in visual group 1. They collide in one pair only, the forearm and hand
# against the torso (chest, abdomen, shoulders, neck, head, nose): contact bit 2 is the arm's
# contype and the torso's conaffinity, so the arm meets the body and neither meets itself. (The
# upper arm stays out: MuJoCo's parent filter would drop upper_arm-torso contacts anyway.)
_VISUAL: dict[str, Any] = {"contype": 0, "conaffinity": 0, "group": 1}
CONTACT_BIT = 2
_TORSO: dict[str, Any] = {**_VISUAL, "conaffinity": CONTACT_BIT}
_LIMB: dict[str, Any] = {**_VISUAL, "contype": CONTACT_BIT}


def _ym(side: str) -> float:
    """The sign of y of a point given for the right side: +1 on the right arm, -1 on the left."""
    return 1.0 if side == "right" else -1.0


def _side_axis(a: tuple[float, float, float], side: str) -> list[float]:
    """An axis given for the right arm, on `side`: the reflection y -> -y also flips the sense of rotation."""
    return list(a) if side == "right" else [-a[0], a[1], -a[2]]


def _add_torso(world: Any, H: float, s: float) -> Any:
    """The fixed torso and head (for context only) of a subject of height H (m); s: H / reference height."""
    torso = world.add_body(name="torso")
    z_acr, z_hip, w = anth.ACROMION_HEIGHT * H, anth.HIP_HEIGHT * H, anth.BIACROMIAL_WIDTH * H
    z_chin = z_acr + 0.052 * H
    ell, cap = mujoco.mjtGeom.mjGEOM_ELLIPSOID, mujoco.mjtGeom.mjGEOM_CAPSULE
    torso.add_geom(name="chest", type=ell, pos=[-0.01 * s, 0, z_acr - 0.2 * s],
                   size=[0.105 * s, 0.165 * s, 0.25 * s], rgba=_SHIRT, **_TORSO)
    torso.add_geom(name="abdomen", type=ell, pos=[-0.01 * s, 0, z_hip + 0.1 * s],
                   size=[0.095 * s, 0.9 * anth.HIP_WIDTH * H / 2, 0.16 * s], rgba=_SHIRT, **_TORSO)
    y_sh, z_sh = w / 2 - 0.06 * s, z_acr - 0.05 * s
    torso.add_geom(name="shoulders", type=cap, size=[0.055 * s, 0, 0],
                   fromto=[-0.01 * s, -y_sh, z_sh, -0.01 * s, y_sh, z_sh], rgba=_SHIRT, **_TORSO)
    torso.add_geom(name="neck", type=cap, size=[0.05 * s, 0, 0],
                   fromto=[-0.01 * s, 0, z_acr - 0.03 * s, -0.01 * s, 0, z_chin + 0.02 * s], rgba=_SKIN, **_TORSO)
    head_c = [0.0, 0.0, z_chin + anth.HEAD_LENGTH * H / 2]
    torso.add_geom(name="head", type=ell, pos=head_c,
                   size=[0.1 * s, 0.078 * s, anth.HEAD_LENGTH * H / 2], rgba=_SKIN, **_TORSO)
    torso.add_geom(name="nose", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.018 * s, 0, 0],
                   pos=[0.1 * s, 0, head_c[2] - 0.01 * s], rgba=_SKIN, **_TORSO)
    return torso


def _add_arm_bodies(torso: Any, seg: dict[str, anth.Segment], L: dict[str, float], m: dict[str, float],
                    shoulder: list[float]) -> dict[str, Any]:
    """upper_arm -> forearm -> hand from `shoulder` (m), each body at its proximal joint centre.

    L (m) and m (kg): the segments' lengths and masses by name. Returns the bodies by name.
    """
    bodies = {}
    parent, pos = torso, shoulder
    for name in ("upper_arm", "forearm", "hand"):
        body = parent.add_body(name=name, pos=pos)
        moments = seg[name].inertia(L[name], m[name])  # (sagittal, transverse, longitudinal)
        body.mass = m[name]
        body.ipos = [0.0, 0.0, -seg[name].com * L[name]]
        # Upper arm: anatomical axes = body axes. Forearm and hand are in neutral at q = 0, turned
        # 90 deg about their long axis from the anatomical pose: the sagittal axis is body y.
        if name == "upper_arm":
            body.inertia = [moments[0], moments[1], moments[2]]
        else:
            body.inertia = [moments[1], moments[0], moments[2]]
        body.explicitinertial = True
        bodies[name] = body
        parent, pos = body, [0.0, 0.0, -L[name]]
    return bodies


def _add_arm_geoms(bodies: dict[str, Any], L: dict[str, float], s: float, ym: float) -> None:
    """Looks: capsules for the segments, ellipsoids for the palm and fingers, and the `hand` site.

    L: segment lengths (m), and "knuckle": wrist to the middle finger's knuckle (m); s: the subject's
    height / reference height; ym: `_ym(side)`. The middle finger ends at the site, the fingertip.
    """
    cap, ell = mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_ELLIPSOID
    ua, fa, hd = bodies["upper_arm"], bodies["forearm"], bodies["hand"]
    ua.add_geom(name="upper_arm", type=cap, fromto=[0, 0, 0, 0, 0, -L["upper_arm"]], size=[0.048 * s, 0, 0],
                rgba=_SKIN, **_VISUAL)  # touches the torso at the shoulder: no contacts
    fa.add_geom(name="forearm", type=cap, fromto=[0, 0, 0, 0, 0, -L["forearm"]], size=[0.032 * s, 0, 0],
                rgba=_SKIN, **_LIMB)
    fa.add_geom(name="forearm_muscle", type=ell, pos=[0, 0, -0.3 * L["forearm"]],
                size=[0.042 * s, 0.04 * s, 0.1 * s], rgba=_SKIN, **_LIMB)
    # Neutral forearm: thumb side +x, palm facing the body (+y for the right hand, -y for the left).
    knuckle, r = L["knuckle"], 0.0085 * s
    hd.add_geom(name="palm", type=ell, pos=[0, 0, -0.55 * knuckle],
                size=[0.04 * s, 0.014 * s, 0.6 * knuckle], rgba=_SKIN, **_LIMB)
    # Fingers from the knuckle row (index on the thumb side), straight; the middle finger's capsule
    # ends at the fingertip (the site), the others in proportion (index 0.88, ring 0.92, little 0.73
    # of it, for looks only).
    finger3 = L["hand"] - knuckle - r - 0.005 * s  # the capsule's segment; its cap adds r at the tip
    fingers = zip((0.024, 0.008, -0.008, -0.023), (0.88, 1.0, 0.92, 0.73), strict=True)
    for i, (x, share) in enumerate(fingers):
        hd.add_geom(name=f"finger{i + 2}", type=cap, size=[r, 0, 0],
                    fromto=[x * s, 0, -knuckle - 0.005 * s, x * s, 0, -knuckle - 0.005 * s - share * finger3],
                    rgba=_SKIN, **_LIMB)
    hd.add_geom(name="thumb", type=cap, size=[0.01 * s, 0, 0],
                fromto=[0.03 * s, ym * 0.006 * s, -0.015 * s, 0.058 * s, ym * 0.022 * s, -0.07 * s],
                rgba=_SKIN, **_LIMB)
    hd.add_site(name="hand", pos=[0, 0, -L["hand"]], size=[0.012 * s, 0, 0], rgba=[0.9, 0.2, 0.2, 1])


# Builders by bundled name: Arm.load(name, **options) calls these.
BUILDERS: dict[str, Callable[..., mujoco.MjSpec]] = {"planar": build_planar, "human": build_human, **myo.BUILDERS}
