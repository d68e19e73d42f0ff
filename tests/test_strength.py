"""Torque limits: the subject's published strength, per joint, direction and sex, on both arms' motors.

The published numbers are written out here from their sources (not read from `armik.anthropometry`):
Delp, Grierson & Buford (1996), J Biomech 29:1371, 10 men: wrist flexion 12.2, extension 7.1, radial
deviation 11.0, ulnar deviation 9.5 N·m; shoulder flexion at 0°, men 89.9 N·m, women half of it
("Dynamic shoulder flexion strength for use in occupational risk analysis and clinical assessment");
shoulder adductors 48.0 N·m men, 28.8 N·m women (Clin Biomech 1989, doi:10.1016/0268-0033(89)90046-6);
shoulder rotation, isometric, external / internal 39.6 / 54.6 N·m men, 20.4 / 24.7 women ("Strength curve
comparisons between gender for shoulder internal and external rotation"); elbow flexion, untrained, 49.9 N·m
men, 26.05 women ("Comparison of elbow flexor isokinetic peak torque and fatigue index..."), extension that
over 1.19 (Lategan & Krüger 2003); forearm supination 16.2, pronation 13.1 N·m men (O'Sullivan & Gallwey
2002), women the men's over 1.7 (Axelsson et al. 2018); the plane of elevation, horizontal abduction 94.6839 and
adduction 128.496 N·m (M. Millard's whole-body Gymnast torque set in RBDL, `Millard2016TorqueMuscle.cc`, after
Jackson 2010 and Kentel et al. 2011), women half of it (the shoulder study of Clin Biomech 1989: "for all
movements women were approximately 50 % as strong as men").
"""

from __future__ import annotations

import numpy as np
import pytest

from armik import Arm
from armik.simulate import simulate_reach

REFERENCE = {"male": (1.75, 75.0), "female": (1.62, 62.0)}  # the subjects the table is for
MALE = {"shoulder_elv_plane": (-94.6839, 128.496), "shoulder_elevation": (-48.0, 89.9), "shoulder_rotation": (-39.6, 54.6),
        "elbow_flexion": (-49.9 / 1.19, 49.9), "forearm_pronation": (-16.2, 13.1), "wrist_flexion": (-7.1, 12.2),
        "wrist_deviation": (-11.0, 9.5)}
FEMALE_SOURCED = {"shoulder_elv_plane": (-0.5 * 94.6839, 0.5 * 128.496), "shoulder_elevation": (-28.8, 0.5 * 89.9), "shoulder_rotation": (-20.4, 24.7),
                  "elbow_flexion": (-26.05 / 1.19, 26.05), "forearm_pronation": (-16.2 / 1.7, 13.1 / 1.7)}
# the female reference subject's mass × height over the male's: male values with no female data scale by it
FEMALE_SCALE = (62.0 * 1.62) / (75.0 * 1.75)


def limits(arm: Arm) -> dict[str, tuple[float, float]]:
    m = arm.model
    assert np.array_equal(m.actuator_ctrlrange, m.actuator_forcerange)
    return {name: tuple(m.actuator_ctrlrange[i]) for i, name in enumerate(arm.joint_names)}


def test_human_limits_are_the_published_table_for_each_sex():
    male = limits(Arm.load("human", sex="male", height=1.75, mass=75.0))
    for joint, expected in MALE.items():
        np.testing.assert_allclose(male[joint], expected, rtol=1e-12, err_msg=joint)
    female = limits(Arm.load("human", sex="female", height=1.62, mass=62.0))
    for joint, value in female.items():
        expected = FEMALE_SOURCED.get(joint, tuple(FEMALE_SCALE * np.array(MALE[joint])))
        np.testing.assert_allclose(value, expected, rtol=1e-12, err_msg=joint)
    assert female["shoulder_elevation"][1] < 0.6 * male["shoulder_elevation"][1]  # a real sex difference


@pytest.mark.parametrize("sex", ["male", "female"])
def test_limits_scale_with_mass_times_height(sex):
    h0, m0 = REFERENCE[sex]
    base = limits(Arm.load("human", sex=sex, height=h0, mass=m0))
    other = limits(Arm.load("human", sex=sex, height=1.1 * h0, mass=1.5 * m0))
    for joint in base:
        np.testing.assert_allclose(other[joint], 1.65 * np.array(base[joint]), rtol=1e-12)


@pytest.mark.parametrize("sex", ["male", "female"])
def test_planar_limits_are_the_same_joints_of_the_human_arm(sex):
    h0, m0 = REFERENCE[sex]
    human = limits(Arm.load("human", sex=sex, height=h0, mass=m0))
    planar = limits(Arm.load("planar", sex=sex, height=h0, mass=m0))
    assert planar["shoulder"] == human["shoulder_elv_plane"]  # horizontal flexion: the plane of elevation
    assert planar["elbow"] == human["elbow_flexion"]
    assert planar["wrist"] == human["wrist_flexion"]  # forearm neutral: the in-plane wrist flexes
    if sex == "male":
        np.testing.assert_allclose(planar["wrist"], (-7.1, 12.2), rtol=1e-12)


def test_a_reach_beyond_strength_says_so():
    """A fast reach needs more than the wrist can give: the motor saturates and the result says so."""
    arm = Arm.load("human")
    x0 = arm.forward(arm.q_home)
    fine = simulate_reach(arm, x0 + np.array([0.05, 0.05, 0.05]), duration=0.8, hold=0.1)
    assert fine.note == "" and not fine.saturated.any()
    fast = simulate_reach(arm, x0 + np.array([0.25, -0.2, 0.25]), duration=0.12, hold=0.1)
    assert fast.saturated.any()
    assert "more torque than the motors can give" in fast.note
    for j in np.flatnonzero(fast.saturated):
        assert arm.joint_names[j] in fast.note
        lo, hi = fast.torque_low[j], fast.torque_high[j]
        applied = fast.applied_torque[:, j]
        assert applied.min() <= lo + 1e-9 or applied.max() >= hi - 1e-9  # it hit its limit


def test_a_motor_saturated_by_joint_damping_says_so():
    """With heavy joint damping the motor spends its limit on the damping while the rigid-body torque stays far
    inside it: the note names the damping and armature share, not only the rigid-body torque."""
    from armik import models

    spec = models.build_planar()
    for joint in spec.joints:
        joint.damping = [10.0, 0.0, 0.0]
    arm = Arm.load(spec)
    x0 = arm.forward(arm.q_home)
    r = simulate_reach(arm, x0[:2] + np.array([0.15, 0.10]), duration=0.3, hold=0.1)
    j = arm.joint_names.index("wrist")
    assert r.saturated[j] and np.abs(r.torque[:, j]).max() < 0.2 * r.torque_high[j]  # not the rigid-body torque
    assert "wrist (limits" in r.note and "damping and armature" in r.note
    plain = simulate_reach(Arm.load("human"), Arm.load("human").forward(Arm.load("human").q_home)
                           + np.array([0.25, -0.2, 0.25]), duration=0.12, hold=0.1)
    assert plain.saturated.any() and "damping and armature" not in plain.note  # the rigid-body torque's case
