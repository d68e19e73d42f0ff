"""The bundled planar arm: its file, its builder and its anthropometry agree."""

import mujoco
import numpy as np
import pytest

import armik
from armik import anthropometry as anth
from armik import models


def test_planar_xml_equals_builder():
    from_file = mujoco.MjModel.from_xml_path(str(models.bundled_path("planar")))
    built = models.build_planar().compile()
    for field in ("body_mass", "body_ipos", "body_inertia", "body_pos", "jnt_range", "jnt_axis",
                  "actuator_ctrlrange", "site_pos", "key_qpos"):
        np.testing.assert_allclose(getattr(from_file, field), getattr(built, field), atol=1e-6, err_msg=field)


@pytest.mark.parametrize("height,mass", [(1.75, 75.0), (1.60, 55.0), (1.90, 95.0)])
def test_planar_scales_with_height_and_mass(height, mass):
    arm = armik.Arm.load("planar", height=height, mass=mass)
    segs = anth.WINTER_ARM
    assert arm.max_reach == pytest.approx(sum(s.length for s in segs) * height, abs=1e-9)
    np.testing.assert_allclose(arm.model.body_mass[1:], [s.mass * mass for s in segs], rtol=1e-9)
    # I = m (Rg L)², the across-segment moment about the vertical joint axis (body z)
    for b, s in enumerate(segs, start=1):
        L, m = s.length * height, s.mass * mass
        assert arm.model.body_inertia[b][2] == pytest.approx(m * (s.rg[0] * L) ** 2, rel=1e-9)
        assert arm.model.body_ipos[b][0] == pytest.approx(s.com * L, rel=1e-9)


def test_planar_ranges_and_names(planar):
    assert planar.joint_names == ("shoulder", "elbow", "wrist")
    np.testing.assert_allclose(np.degrees(planar.lower), [-45, 0, -70])
    np.testing.assert_allclose(np.degrees(planar.upper), [135, 150, 80])
    assert planar.task_dims == 2 and planar.site == "hand"


def test_lecture_example_is_reachable(planar):
    assert np.hypot(0.5, 0.5) < planar.max_reach
    assert np.all(np.radians([10, 20, 30]) >= planar.lower) and np.all(np.radians([10, 20, 30]) <= planar.upper)


def test_stretched_at_zero():
    for lengths in ([1.0, 1.0], [0.3, 0.2, 0.1, 0.05]):
        arm = armik.Arm.load("planar", lengths=lengths)
        np.testing.assert_allclose(arm.forward(np.zeros(len(lengths))), [sum(lengths), 0, 0], atol=1e-12)


def test_custom_ranges_in_degrees():
    arm = armik.Arm.load("planar", lengths=[1.0, 1.0], ranges=[(-90, 90), (0, 170)])
    np.testing.assert_allclose(np.degrees(arm.lower), [-90, 0])
    np.testing.assert_allclose(np.degrees(arm.upper), [90, 170])


@pytest.mark.parametrize("kwargs", [{"lengths": [1.0, -1.0]}, {"lengths": []}, {"lengths": [1.0], "ranges": [(10, 5)]},
                                    {"height": -1.0}, {"colour": "red"}])
def test_bad_builder_options(kwargs):
    with pytest.raises(armik.ArmikError):
        armik.Arm.load("planar", **kwargs)


def test_models_found_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert models.bundled_path("planar").is_file()
    assert armik.Arm.load("planar").n == 3
