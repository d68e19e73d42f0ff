"""Human upper-limb anthropometry and joint ranges: every coefficient of the arm models, with its source.

Nothing else in armik holds a body-segment or muscle number. Lengths are fractions of body height H,
masses fractions of body mass, centre-of-mass (COM) positions and radii of gyration fractions
of the segment length L. Inertia about the COM is I = m·(Rg·L)².

Sources
-------
- de Leva, P. (1996). Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters.
  J. Biomech. 29(9):1223-1230, Tables 1 and 4. The segments of both arms, planar and 3D.
- Winter, D. A. (2009). *Biomechanics and Motor Control of Human Movement*, 4th ed., Wiley,
  Fig. 4.1 (after Drillis & Contini 1966): the torso landmarks (heights and widths as fractions
  of body height) that place the shoulder and draw the torso.
- Norkin, C. C. & White, D. J. *Measurement of Joint Motion*, Table A.1, AAOS column
  (American Academy of Orthopaedic Surgeons) for normative ranges of motion.
- Joint strength (`STRENGTH_NM`): Delp, Grierson & Buford (1996), J. Biomech. 29:1371-1375 (wrist);
  O'Sullivan & Gallwey (2002) and Axelsson et al. (2018) (forearm); Millard's whole-body torque set
  in RBDL (after Jackson 2010 and Kentel et al. 2011) for the plane of elevation; the shoulder and
  elbow studies named there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Segment:
    """One body segment's coefficients.

    length: L / body height; mass: m / body mass; com: COM distance from the proximal joint / L;
    rg: radius of gyration about the COM / L, about the (sagittal, transverse, longitudinal) axes.
    """

    length: float
    mass: float
    com: float
    rg: tuple[float, float, float]

    def inertia(self, length_m: float, mass_kg: float) -> np.ndarray:
        """The segment's principal moments of inertia about its COM, m·(Rg·L)².

        Args:
            length_m: the segment's length L (m).
            mass_kg: its mass m (kg).

        Returns:
            (3,) kg·m², ordered (sagittal, transverse, longitudinal).
        """
        return mass_kg * (np.asarray(self.rg) * length_m) ** 2


# --- Normative ranges of motion (AAOS), degrees ----------------------------------------------
# Planar arm in the horizontal plane (KINARM-style manipulandum), angles measured from the
# segment pointing straight out laterally:
#   shoulder: horizontal abduction 45 deg ... horizontal adduction 135 deg (clinical horizontal
#             ranges 40-55 / 130-140 deg; adduction past that is blocked by the trunk);
#   elbow:    0 (straight) ... 150 deg flexion (AAOS);
#   wrist:    70 deg extension ... 80 deg flexion (AAOS), forearm in neutral (thumb up).
PLANAR_RANGES_DEG = {
    "shoulder": (-45.0, 135.0),
    "elbow": (0.0, 150.0),
    "wrist": (-70.0, 80.0),
}

REFERENCE_HEIGHT_M = 1.75
REFERENCE_MASS_KG = 75.0
HEIGHT_RANGE_M = (0.5, 2.8)
"""Heights (m) a subject may have: people's, with room on both sides (the shortest and tallest adults
measured, 0.55 and 2.72 m); a height outside is a unit mistake (175 for 1.75 m), not a person."""
MASS_RANGE_KG = (2.0, 650.0)
"""Masses (kg) a subject may have, as `HEIGHT_RANGE_M`: a newborn's to beyond the heaviest person recorded."""

# --- de Leva (1996): the segments of both arms (build_human, build_planar) --------------------------
# de Leva, P. (1996), J. Biomech. 29:1223-1230. Segments run between joint centres: upper arm
# SJC -> EJC (shoulder to elbow joint centre), forearm EJC -> WJC (wrist joint centre), hand
# WJC -> DAC3 (tip of the middle finger: Table 4's alternative hand row).
#   length: Table 1 mean segment length / mean stature of the sample (male 1741 mm, 73.0 kg;
#           female 1735 mm, 61.9 kg). Transcribed by Gurchiek (2018) `deleva.m` [S] and listed in
#           the shared notes (arm_data.md §1b); the two agree.
#   mass, com, rg: Table 4 (adjusted Zatsiorsky-Seluyanov values), via BMClab/BMC
#           `BSPmale_ZdeLeva.txt` / `BSPfemale_ZdeLeva.txt` [S]. COM from the proximal joint.
#   rg = (sagittal, transverse, longitudinal): radii of gyration about the segment's
#           antero-posterior axis, its medio-lateral axis and its long axis, in the anatomical
#           position. (The table does not say which of the first two is which; the larger trunk
#           value under "sagittal" implies the antero-posterior axis. Gurchiek 2018 reads it the
#           same way. The two differ by < 25 % for the arm segments.)
#   hand: both arms use the fingertip row (WJC -> DAC3, the endpoint site `hand` at the tip of the
#           middle finger), so that the planar arm reaches the lecture's (0.5, 0.5) m: to the
#           knuckle (WJC -> MET3) it reaches only 0.64 m. Its length: Table 1's WJC-DAC3 mean was
#           not found; it is derived from the two rows, which describe the same hand: its COM lies
#           at the same place, 0.7900 x 86.2 mm = 0.3624 x L (male) and 0.7474 x 78.0 = 0.3427 x L
#           (female), so L = 187.9 mm (male) and 170.1 mm (female). The radii of gyration agree
#           (male sagittal 0.628 x 86.2 = 54.1 mm = 0.288 x 187.9; tests/test_planar_model.py checks
#           all six). Mass and COM as Table 4's fingertip row.
DELEVA_STATURE_MM = {"male": 1741.0, "female": 1735.0}
DELEVA_HAND_MET3 = {
    "male": Segment(length=86.2 / 1741.0, mass=0.0061, com=0.7900, rg=(0.628, 0.513, 0.401)),
    # Hand Rg sagittal 0.531 (BMC); the Visual3D wiki's 0.631 looks like a typo (arm_data.md §1b).
    "female": Segment(length=78.0 / 1735.0, mass=0.0056, com=0.7474, rg=(0.531, 0.454, 0.335)),
}
"""de Leva's wrist -> knuckle (MET3) hand row: the knuckles' place (finger geoms) and the check on the
fingertip hand's derived length."""
HAND_TIP_MM = {sex: DELEVA_HAND_MET3[sex].com * DELEVA_HAND_MET3[sex].length * DELEVA_STATURE_MM[sex] / tip_com
               for sex, tip_com in (("male", 0.3624), ("female", 0.3427))}
"""The fingertip hand's length (mm) in de Leva's sample, derived from the equal COM of the two hand rows:
187.9 (male), 170.1 (female)."""
DELEVA_ARM: dict[str, dict[str, Segment]] = {
    "male": {
        "upper_arm": Segment(length=281.7 / 1741.0, mass=0.0271, com=0.5772, rg=(0.285, 0.269, 0.158)),
        "forearm": Segment(length=268.9 / 1741.0, mass=0.0162, com=0.4574, rg=(0.276, 0.265, 0.121)),
        "hand": Segment(length=HAND_TIP_MM["male"] / 1741.0, mass=0.0061, com=0.3624, rg=(0.288, 0.235, 0.184)),
    },
    "female": {
        "upper_arm": Segment(length=275.1 / 1735.0, mass=0.0255, com=0.5754, rg=(0.278, 0.260, 0.148)),
        "forearm": Segment(length=264.3 / 1735.0, mass=0.0138, com=0.4559, rg=(0.261, 0.257, 0.094)),
        "hand": Segment(length=HAND_TIP_MM["female"] / 1735.0, mass=0.0056, com=0.3427,
                        rg=(0.244, 0.208, 0.154)),
    },
}
SEXES = tuple(DELEVA_ARM)

# --- Torso landmarks for placing the shoulder, Winter (2009) Fig. 4.1 (Drillis & Contini 1966) --
# Heights above the floor and widths, as fractions of body height H [S: arm_data.md §1a, and
# many independent code transcriptions of the figure].
ACROMION_HEIGHT = 0.818      # shoulder (acromion) height
BIACROMIAL_WIDTH = 0.259     # acromion to acromion
ELBOW_HEIGHT = 0.630         # elbow, arm hanging
WRIST_HEIGHT = 0.485         # wrist, arm hanging
HIP_HEIGHT = 0.530           # greater trochanter (for the torso picture only)
HIP_WIDTH = 0.191            # (for the torso picture only)
HEAD_LENGTH = 0.130          # chin to vertex (for the head picture only)
# The glenohumeral joint centre lies below the acromion. We put it one de Leva upper-arm length
# above Winter's elbow height, so that the hanging arm's elbow is at 0.630 H: 0.792 H (male),
# 4.6 cm below the acromion at 1.75 m; then the hanging wrist is at 0.475 H (Winter: 0.485 H).
# Laterally it is put under the acromion, half the biacromial width from the mid-sagittal plane.


def shoulder_height(sex: str) -> float:
    """Height of the glenohumeral joint centre above the floor, standing.

    Args:
        sex: "male" or "female" (de Leva's upper-arm length).

    Returns:
        The height as a fraction of body height (dimensionless; × height in m gives m).
    """
    return ELBOW_HEIGHT + DELEVA_ARM[sex]["upper_arm"].length


# --- Normative ranges of motion for the 7-DoF arm, degrees -------------------------------------
# AAOS column of Norkin & White, Table A.1, mapped onto the ISB joint sequence (arm_data.md §3b):
#   shoulder_elv_plane  -90 (extension plane) ... 130 (40 deg past the flexion plane, toward the
#                       midline). Not an AAOS number: the plane-of-elevation range of MoBL-ARMS
#                       as used by User-in-the-Box (-90...130; MyoArm -95...130). 0 = abduction
#                       in the frontal plane, 90 = flexion in the sagittal plane.
#   shoulder_elevation  0 ... 180 (AAOS flexion 180, abduction 180); the AAOS extension limit of
#                       60 deg depends on the plane: SHOULDER_ELEVATION_DEG below.
#   shoulder_rotation   -220 ... 160: every axial rotation that some plane of elevation needs to
#                       reach the AAOS twist range (lateral 90 / medial 70) of SHOULDER_TWIST_DEG below,
#                       which bounds plane + rotation: -90 - 130 ... 70 + 90.
#   elbow_flexion       0 ... 150 (AAOS).
#   forearm_pronation   -80 (supination) ... 80 (pronation) about neutral, thumb forward with the
#                       arm hanging (AAOS 80 / 80, both measured from neutral).
#   wrist_flexion       -70 (extension) ... 80 (flexion) (AAOS).
#   wrist_deviation     -20 (radial) ... 30 (ulnar) (AAOS).
HUMAN_RANGES_DEG = {
    "shoulder_elv_plane": (-90.0, 130.0),
    "shoulder_elevation": (0.0, 180.0),
    "shoulder_rotation": (-220.0, 160.0),
    "elbow_flexion": (0.0, 150.0),
    "forearm_pronation": (-80.0, 80.0),
    "wrist_flexion": (-70.0, 80.0),
    "wrist_deviation": (-20.0, 30.0),
}


# --- Posture-dependent shoulder range (armik.constraints, coupled ranges) -----------------------
# The box ranges above apply AAOS numbers at every plane of elevation; these bound the shoulder by
# posture. Rows: (plane of elevation, low, high) in degrees, interpolated linearly between planes.
# Humeral twist. With the ISB Y-X-Y sequence R = Ry(plane) Rx(elev) Ry(rot) = [Ry(plane) Rx(elev)
# Ry(-plane)] Ry(plane + rot): a swing about a horizontal axis, then a turn of plane + rot about the
# humerus. So plane + rot is the humerus' axial twist relative to the hanging arm, and that is what
# the AAOS norms measure (Norkin & White Table A.1: medial 70, lateral 90, arm abducted 90 deg, i.e.
# plane 0). The box on `shoulder_rotation` alone applied them at every plane: at plane 90 it allowed
# twists of 0...160 deg internal and no external rotation. We bound the twist by the AAOS numbers at
# every plane: McCully et al. (2005), J Shoulder Elbow Surg 14:602-610, found no effect of the plane
# of elevation on external rotation (P = 0.584, 16 subjects). They found one on internal rotation
# (P < 0.001), and Chang et al. (J Med Biol Eng) report internal rotation growing as the plane moves
# back at 90 deg of elevation; neither abstract gives magnitudes, so that dependence is not modelled
# (the internal limit is AAOS's 70 deg at every plane). Nor is the narrowing of the rotation arc with
# elevation (Gerber et al. 2003, cadaveric); both are listed in docs/models.md as simplifications.
SHOULDER_TWIST_DEG = (
    (-90.0, -90.0, 70.0),
    (0.0, -90.0, 70.0),
    (45.0, -90.0, 70.0),
    (90.0, -90.0, 70.0),
    (130.0, -90.0, 70.0),
)
# Elevation. AAOS: flexion 180 (plane 90), abduction 180 (plane 0), extension 60 (plane -90). Behind
# the frontal plane the bound keeps the upper arm within about 60 deg of it, the AAOS extension
# (asin(sin 60 / sin|plane|) at the nodes, which the straight lines between them exceed by <= 3 deg);
# from plane -60 to 0 it rises linearly to 180. In front (plane 90...130, horizontal adduction
# toward the midline) the AAOS table has no limit: 180 is kept (all planes meet at the vertical).
SHOULDER_ELEVATION_DEG = (
    (-90.0, 0.0, 60.0),
    (-80.0, 0.0, 61.6),
    (-70.0, 0.0, 67.2),
    (-65.0, 0.0, 72.9),
    (-62.0, 0.0, 78.8),
    (-60.0, 0.0, 90.0),
    (0.0, 0.0, 180.0),
    (130.0, 0.0, 180.0),
)
BODY_MARGIN_M = 0.01
"""The clearance (m) the IK keeps between the arm's geoms and the torso and head."""
BODY_GEOMS = ("chest", "abdomen", "shoulders", "neck", "head", "nose")
"""The human arm model's torso and head geoms (armik.models.build_human), which the arm keeps out of."""


# --- Joint strength: the torque motors' limits (armik.models) ------------------------------------
# Peak voluntary isometric joint torque (N·m) per joint and direction, for the reference subject of
# each sex (`STRENGTH_SUBJECT`); the models scale it with mass × height, as gravity torques scale.
# Assumption: a study's mean subject is taken as our reference subject (the studies below do not
# all give their subjects' size). Negative/positive follow the joint's sign (models.HUMAN_JOINTS).
#   wrist: Delp, Grierson & Buford (1996), "Maximum isometric moments generated by the wrist muscles
#          in flexion-extension and radial-ulnar deviation", J. Biomech. 29:1371-1375, 10 healthy adult
#          males, mean peak moments: flexion 12.2, extension 7.1, radial deviation 11.0, ulnar
#          deviation 9.5 N·m [V: abstract]. No female data: females get the male values scaled.
#   shoulder elevation (+): static shoulder flexion at 0° (arm at the side), males 89.9 N·m; "female
#          subjects produced, on average, half of the torque output of males" -> 0.5 x 89.9 = 44.95 N·m
#          (derived). "Dynamic shoulder flexion strength for use in occupational risk analysis and
#          clinical assessment" (26 M, 25 F) [V: abstract].
#   shoulder elevation (−, depression: adduction/extension): the adductors' peak torque, 48.0 N·m men,
#          28.8 N·m women, "Isokinetic muscle strength parameters for shoulder movements", Clin.
#          Biomech. 1989, doi:10.1016/0268-0033(89)90046-6 [V: abstract]. Isokinetic (concentric)
#          peaks, below isometric strength: a conservative limit.
#   shoulder rotation (− external, + internal): maximal isometric torque, upper arm at the side,
#          elbow 90°: men 39.6 external, 54.6 internal; women 20.4, 24.7 N·m (15 M, 15 F). "Strength
#          curve comparisons between gender for shoulder internal and external rotation" [V: abstract].
#   elbow (+ flexion, − extension): flexion, non-resistance-trained men 49.9, women 26.05 N·m (isokinetic
#          concentric peak torque; "Comparison of elbow flexor isokinetic peak torque and fatigue index
#          between men and women of different training level", 68 subjects) [V: abstract]. Extension =
#          flexion / 1.19, the flexion/extension ratio of Lategan & Krüger (2003, 199 men, isokinetic;
#          applied to women too) [V: abstract]: 41.9 and 21.9 N·m (derived). Conservative, as above.
#   forearm (+ pronation, − supination): O'Sullivan & Gallwey (2002), J. Electromyogr. Kinesiol.
#          12:275-285, 24 men, the largest mean maxima over elbow and forearm angles: supination 16.2,
#          pronation 13.1 N·m [V: abstract]. Women: "men had approximately 70 % higher forearm torque"
#          (Axelsson et al. 2018, J. Hand Surg. Am. 43:677.e1, 262 M, 237 F) -> the men's / 1.7 (derived).
#   plane of elevation (+ horizontal adduction, toward the flexion plane; − horizontal abduction): the
#          maximal active isometric torques of the shoulder's horizontal adductors and abductors, 128.496
#          and 94.6839 N·m, in M. Millard's whole-body "Gymnast" torque set (RBDL, the Rigid Body Dynamics
#          Library, muscle addon: `Millard2016TorqueMuscle::GymnastWholeBody`, rows {shoulder, horizontal
#          adduction / abduction}), fitted to a young elite male gymnast from Jackson (2010, "The mechanics
#          of the table contact phase of gymnastics vaulting", PhD thesis, Loughborough University) and
#          Kentel, King & Mitchell (2011, J. Appl. Biomech. 27:345-354) [V: source table]. An athlete, not a norm: the
#          same set's shoulder flexion (91.1) and rotation (external 43.6, internal 50.5 N·m) are within
#          10 % of the typical men's values above, so its horizontal torques are taken as the men's. For
#          scale: athletes' uninjured shoulders, isokinetic at 60°/s, 82-89 (abduction) and 112-117 N·m
#          (adduction) (Clinics 2011;66:313, Table 1; sexes pooled) [V: table]. Women: half the men's, the
#          sex ratio "for all movements" of the Clin Biomech 1989 shoulder study above (derived).


@dataclass(frozen=True)
class Strength:
    """A joint's strength: the torque magnitudes (N·m) it can give in its negative and positive
    directions, for the reference subject of a sex; source: where the numbers come from."""

    negative: float
    positive: float
    source: str


_DELP = "Delp, Grierson & Buford 1996 (J Biomech 29:1371), males"
_HORIZONTAL = "isometric, Millard's Gymnast set in RBDL (after Jackson 2010, Kentel et al. 2011)"
_HORIZONTAL_NM = (94.6839, 128.496)  # horizontal abduction, adduction (N·m), men
_SHOULDER_SEX = 0.5  # women / men, shoulder movements (Clin Biomech 1989, doi:10.1016/0268-0033(89)90046-6)
_ROTATION = "isometric, 'Strength curve comparisons between gender for shoulder internal and external rotation'"
_ELBOW = "isokinetic, untrained ('Comparison of elbow flexor isokinetic peak torque...'); Lategan & Kruger 2003"
_ELBOW_RATIO = 1.19  # elbow flexion / extension peak torque, Lategan & Krüger (2003)
_FOREARM = "O'Sullivan & Gallwey 2002 (J Electromyogr Kinesiol 12:275), men"
_FOREARM_SEX = 1.7  # men's / women's forearm torque, Axelsson et al. (2018)
STRENGTH_SUBJECT = {"male": (REFERENCE_HEIGHT_M, REFERENCE_MASS_KG), "female": (1.62, 62.0)}
"""(height m, mass kg) of the subject `STRENGTH_NM` is for, by sex: 1.75 m, 75 kg; 1.62 m (the
50th-percentile female stature, Huston 2009) and 62 kg (de Leva's female sample mean, 61.9 kg), the
worked subjects of arm_data.md §1c."""
STRENGTH_NM: dict[str, dict[str, Strength | None]] = {
    "male": {
        "shoulder_elv_plane": Strength(*_HORIZONTAL_NM, _HORIZONTAL + ": horizontal abduction 94.7, "
                                                                   "adduction 128.5"),
        "shoulder_elevation": Strength(48.0, 89.9, "adductors, Clin Biomech 1989 (isokinetic); flexion at 0°, "
                                                   "'Dynamic shoulder flexion strength...'"),
        "shoulder_rotation": Strength(39.6, 54.6, _ROTATION + ": external 39.6, internal 54.6"),
        "elbow_flexion": Strength(49.9 / _ELBOW_RATIO, 49.9, _ELBOW + ": flexion 49.9, extension flexion / 1.19"),
        "forearm_pronation": Strength(16.2, 13.1, _FOREARM + ": supination 16.2, pronation 13.1"),
        "wrist_flexion": Strength(7.1, 12.2, _DELP + ": extension 7.1, flexion 12.2"),
        "wrist_deviation": Strength(11.0, 9.5, _DELP + ": radial 11.0, ulnar 9.5"),
    },
    "female": {  # None: no female number found; the male value, scaled to the subject
        "shoulder_elv_plane": Strength(_SHOULDER_SEX * _HORIZONTAL_NM[0], _SHOULDER_SEX * _HORIZONTAL_NM[1],
                                       _HORIZONTAL + ", men's; women half (Clin Biomech 1989)"),
        "shoulder_elevation": Strength(28.8, 0.5 * 89.9, "adductors, Clin Biomech 1989 (isokinetic); flexion: "
                                                         "half the males' ('Dynamic shoulder flexion strength...')"),
        "shoulder_rotation": Strength(20.4, 24.7, _ROTATION + ": external 20.4, internal 24.7"),
        "elbow_flexion": Strength(26.05 / _ELBOW_RATIO, 26.05, _ELBOW + ": flexion 26.05, extension flexion / 1.19"),
        "forearm_pronation": Strength(16.2 / _FOREARM_SEX, 13.1 / _FOREARM_SEX,
                                      _FOREARM + ", the men's / 1.7 (Axelsson et al. 2018)"),
        "wrist_flexion": None,
        "wrist_deviation": None,
    },
}

PLANAR_STRENGTH_JOINTS = {"shoulder": "shoulder_elv_plane", "elbow": "elbow_flexion", "wrist": "wrist_flexion"}
"""The planar arm's joints as the 3D arm's: horizontal flexion is the plane of elevation at 90° of
elevation; the planar wrist flexes with the forearm in neutral (arm_data.md §3a)."""


def strength_limits(joint: str, sex: str, height: float, mass: float) -> tuple[float, float]:
    """A joint's torque limits for a subject: `STRENGTH_NM` scaled by mass × height.

    Args:
        joint: a key of `STRENGTH_NM[sex]` (a 3D arm joint name).
        sex: "male" or "female".
        height: the subject's height (m).
        mass: the subject's mass (kg).

    Returns:
        (low, high) N·m: low = −negative strength, high = positive strength.
    """
    entry = STRENGTH_NM[sex][joint]
    ref_sex = sex if entry is not None else "male"
    entry = entry if entry is not None else STRENGTH_NM["male"][joint]
    assert entry is not None
    h0, m0 = STRENGTH_SUBJECT[ref_sex]
    scale = (mass * height) / (m0 * h0)
    return -entry.negative * scale, entry.positive * scale


# --- Muscles of the planar arm (armik.models.build_planar(muscles=True)) ----------------------
# One source: the MoBL upper-extremity model, Holzbaur, Murray & Delp (2005), Ann Biomed Eng
# 33:829-840, in MyoSuite's MuJoCo implementation (myo-sim's `myoarm_r`, MuJoCo muscle actuators).
# For each muscle: its maximal isometric force F0 (gainprm[2]), optimal fibre length L0 (from its
# lengthrange and operating range), its normalised fibre length at MyoArm's home posture (plane of
# elevation 60°, elevation 45°, elbow 90°, forearm and wrist neutral), its MuJoCo operating range and
# force-length-velocity shape (lmin, lmax, vmax, fpmax, fvmax), and its moment arms (m, positive
# = flexion) at that posture about the plane of elevation (the planar shoulder: horizontal
# flexion), elbow flexion and wrist flexion, the shoulder's through the model's shoulder-rhythm
# couplings. tests/test_muscles.py measures them again from myo-sim when it is installed.
# Simplifications: the moment arms are constant (as in Li & Todorov 2004's planar arm); the wrist
# muscles are taken as monoarticular (FCR's elbow moment arm, 1.3 cm, is left out), and the planar
# arm's reference posture is its home posture (shoulder 30°, elbow 90°, wrist 0).


@dataclass(frozen=True)
class MuscleData:
    """One muscle of the planar arm: name; F0 (N); L0 (m); normalised length at the reference posture;
    MuJoCo's operating range (normalised lengths); moment arms (shoulder, elbow, wrist) m; MuJoCo's
    (lmin, lmax, vmax (L0/s), fpmax, fvmax)."""

    name: str
    force: float
    optimal_length: float
    reference_length: float
    operating_range: tuple[float, float]
    moment_arm: tuple[float, float, float]
    shape: tuple[float, float, float, float, float]


PLANAR_MUSCLES = (
    # shoulder (plane of elevation) flexor and extensor: anterior and posterior deltoid
    MuscleData("DELT1", 1051.85, 0.09829, 0.9482, (0.3371, 1.5332), (0.02357, 0.0, 0.0), (0, 1.8, 10, 0.5183, 1.4)),
    MuscleData("DELT3", 163.23, 0.11111, 1.1248, (0.2366, 1.3398), (-0.0165, 0.0, 0.0), (0, 1.8, 10, 0.8737, 1.4)),
    # elbow flexor and extensor: brachialis, lateral head of triceps
    MuscleData("BRA", 1168.76, 0.05762, 0.8106, (0.5262, 1.2196), (0.0, 0.0227, 0.0), (0, 1.8, 10, 0.9207, 1.4)),
    MuscleData("TRIlat", 682.22, 0.06360, 1.0736, (0.5383, 1.2945), (0.0, -0.01619, 0.0), (0, 1.8, 10, 1.1690, 1.4)),
    # biarticular shoulder-elbow pair: short head of biceps, long head of triceps
    MuscleData("BICshort", 270.82, 0.17746, 0.8309, (0.4864, 1.5086), (0.01845, 0.03541, 0.0),
               (0, 1.8, 10, 1.8088, 1.4)),
    MuscleData("TRIlong", 670.07, 0.17912, 1.1765, (0.6926, 1.5232), (-0.00098, -0.01619, 0.0),
               (0, 1.8, 10, 1.8711, 1.4)),
    # wrist flexor and extensor: flexor carpi radialis, extensor carpi radialis brevis
    MuscleData("FCR", 407.90, 0.11876, 0.7402, (0.75, 1.05), (0.0, 0.0, 0.01846), (0.5, 1.6, 1.5, 1.3, 1.2)),
    MuscleData("ECRB", 252.20, 0.10508, 0.8661, (0.75, 1.05), (0.0, 0.0, -0.01533), (0.5, 1.6, 1.5, 1.3, 1.2)),
)
"""The planar arm's muscles (MoBL via MyoSuite, see above)."""

MUSCLE_TIME_CONSTANTS_S = (0.01, 0.04)
"""Activation and deactivation time constants (s): MuJoCo's defaults, as in MyoSuite's models."""
