"""The bundled arm models: where their MJCF files live and how to build them for other subjects.

`models/planar_arm.xml` is the planar shoulder-elbow-wrist arm of a 1.75 m, 75 kg adult.
`build_planar` builds the same arm, or any planar chain, with `mujoco.MjSpec`, so that a
subject's height and mass, or arbitrary link lengths (e.g. a two-link arm for closed-form
checks), give a model of the same structure. All segment coefficients come from
`armik.anthropometry`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from armik import anthropometry as anth

# The wheel ships the repository's `models/` folder inside the package as armik/mjcf; a source
# checkout or an editable install finds it beside the package at the repository root.
_HERE = Path(__file__).resolve().parent
MODELS_DIR = next((p for p in (_HERE / "mjcf", _HERE.parent / "models") if p.is_dir()), _HERE / "mjcf")

BUNDLED = {
    "planar": "planar_arm.xml",
    "human": "human_arm.xml",
}


def bundled_path(name: str) -> Path:
    """Path of a bundled model's MJCF file. Raises ValueError for an unknown name."""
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
    q_home: Sequence[float] | None = None,
) -> mujoco.MjSpec:
    """A planar arm moving in the horizontal plane (all hinges about +z), as an `MjSpec`.

    Without `lengths` it is the human shoulder-elbow-wrist arm of a subject of `height` (m) and
    `mass` (kg) from Winter (2009) Table 4.1 / Fig. 4.1, joints named shoulder, elbow, wrist,
    with AAOS ranges. With `lengths` (m) it is a chain of that many links (joints j0, j1, ...),
    unlimited unless `ranges` (degrees, one (lo, hi) pair per joint) are given; link masses
    default to 1 kg per metre of link, as thin rods.

    The shoulder is at the origin; with q = 0 the arm is stretched along +x. The endpoint
    site `hand` is at the tip of the last link. Frame: x lateral, y anterior, z up.
    """
    human = lengths is None
    if human:
        if not (np.isfinite(height) and height > 0 and np.isfinite(mass) and mass > 0):
            raise ValueError(f"height and mass must be positive, got height={height}, mass={mass}")
        segs = anth.WINTER_ARM
        lengths = [s.length * height for s in segs]
        masses = [s.mass * mass for s in segs]
        coms = [s.com * L for s, L in zip(segs, lengths)]
        inertias = [s.inertia(L, m) for s, L, m in zip(segs, lengths, masses)]
        names = list(anth.PLANAR_RANGES_DEG)
        if ranges is None:
            ranges = list(anth.PLANAR_RANGES_DEG.values())
        if q_home is None:
            q_home = np.deg2rad(PLANAR_HOME_DEG)
    else:
        lengths = [float(L) for L in lengths]
        if len(lengths) < 1 or not all(np.isfinite(L) and L > 0 for L in lengths):
            raise ValueError(f"lengths must be one or more positive numbers (m), got {lengths}")
        masses = [1.0 * L for L in lengths] if masses is None else [float(m) for m in masses]
        if len(masses) != len(lengths) or not all(np.isfinite(m) and m > 0 for m in masses):
            raise ValueError("masses must be one positive number (kg) per link")
        coms = [0.5 * L for L in lengths]
        # Thin rod about its centre: m L^2 / 12 across; a small longitudinal moment keeps it physical.
        inertias = [np.array([m * L * L / 12, m * L * L / 12, 1e-3 * m * L * L]) for L, m in zip(lengths, masses)]
        names = [f"j{i}" for i in range(len(lengths))]
    n = len(lengths)
    if ranges is not None:
        ranges = [tuple(float(v) for v in r) for r in ranges]
        if len(ranges) != n or not all(len(r) == 2 and np.all(np.isfinite(r)) and r[0] < r[1] for r in ranges):
            raise ValueError(f"ranges must be {n} (low, high) pairs in degrees with low < high, got {ranges}")

    spec = mujoco.MjSpec()
    spec.modelname = "planar_arm" if human else f"planar_{n}link"
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = 0.002
    parent = spec.worldbody
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1])
    for i, (name, L, m, c, inertia) in enumerate(zip(names, lengths, masses, coms, inertias)):
        body = parent.add_body(name=f"link{i}" if not human else ("upper_arm", "forearm", "hand")[i],
                               pos=[lengths[i - 1] if i else 0.0, 0, 0])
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
    parent.add_site(name="hand", pos=[lengths[-1], 0, 0], size=[0.01, 0, 0])
    for name in names:
        # A torque motor per joint (ctrl in N·m); the simulation chooses the control law.
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    if q_home is not None:
        spec.add_key(name="home", qpos=np.asarray(q_home, float))
    return spec


# Builders by bundled name: Arm.load(name, **options) calls these.
BUILDERS = {"planar": build_planar}
