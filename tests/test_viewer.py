"""The real Rerun viewer shows a recording: a headless screenshot of the lecture's example.

Needs Vulkan (Debian: `apt-get install -y mesa-vulkan-drivers`, CPU rendering by llvmpipe).
Skipped with the reason when there is none, except under CI (CI=true), where it must run.
The viewer runs with its settings in a temporary directory, analytics disabled, on 127.0.0.1.
"""

from __future__ import annotations

import ctypes.util
import glob
import os
from pathlib import Path

import numpy as np
import pytest

import armik
from armik.recording import isolated_viewer_env, joint_color, record, run_color, screenshot

PIL = pytest.importorskip("PIL.Image", reason="Pillow is needed to read the screenshot")

ICD_DIRS = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")


def vulkan_missing() -> str | None:
    """Why the viewer cannot run here, or None."""
    if ctypes.util.find_library("vulkan") is None:
        return "no Vulkan loader (libvulkan): apt-get install -y mesa-vulkan-drivers"
    if not any(glob.glob(os.path.join(d, "*.json")) for d in ICD_DIRS):
        return "no Vulkan driver (ICD): apt-get install -y mesa-vulkan-drivers"
    return None


@pytest.fixture(scope="module")
def viewer_env(tmp_path_factory):
    reason = vulkan_missing()
    if reason:
        if os.environ.get("CI"):
            pytest.fail(f"the real-viewer test must run in CI, but: {reason}")
        pytest.skip(reason)
    return isolated_viewer_env(tmp_path_factory.mktemp("rerun-home"))


def matches(img: np.ndarray, rgb, tol: int = 30) -> np.ndarray:
    return np.abs(img - np.asarray(rgb)).sum(axis=-1) <= tol


def test_viewer_shows_the_angle_traces(tmp_path, viewer_env, planar):
    q0 = np.radians([10.0, 20.0, 30.0])
    runs = [armik.solve(planar, (0.5, 0.5), q0=q0, method=m) for m in ("dls", "mink")]
    rrd = record(runs, tmp_path / "lecture.rrd")
    png = screenshot(rrd, tmp_path / "shot.png", size=(1600, 900), env=viewer_env)
    img = np.asarray(PIL.open(png).convert("RGB")).astype(int)
    H, W, _ = img.shape
    assert abs(W / H - 16 / 9) < 0.01, img.shape

    # The default blueprint: plots in the left 3/5 (angles on top, 3/7 of the height, then the
    # distance, 2/7), the arm in 3D on the right. Regions a little inside those borders:
    angles = (slice(int(0.05 * H), int(0.42 * H)), slice(0, int(0.59 * W)))
    dist = (slice(int(0.47 * H), int(0.68 * H)), slice(0, int(0.59 * W)))
    width = angles[1].stop

    for k, run in enumerate(runs):
        for j, jn in enumerate(run.joint_names):
            color = joint_color(j, k, len(run.joint_names), overlaid=True)
            everywhere = matches(img, color)
            inside = everywhere[angles]
            xs = np.flatnonzero(inside.any(axis=0))
            assert inside.sum() >= 300, f"{jn} ({run.method}) colour {color}: {inside.sum()} pixels in the angle plot"
            assert xs.max() - xs.min() >= 0.5 * width, f"{jn} ({run.method}): trace does not span the plot"
            assert inside.sum() >= 0.9 * everywhere.sum(), f"{jn} ({run.method}) colour found outside the angle plot"
    for k in range(len(runs)):
        inside = matches(img, run_color(k))[dist]
        assert inside.sum() >= 100, f"distance trace {k}: {inside.sum()} pixels in the distance plot"


NOTICE_GREY = (33, 33, 33)  # the fill of the viewer's notices ("Software rasterizer detected", ...)


def notice_fraction(img: np.ndarray) -> float:
    """The share of the top right corner (where the viewer stacks its notices) in the notices' fill colour."""
    H, W, _ = img.shape
    corner = img[int(0.04 * H):int(0.3 * H), int(0.79 * W):]
    return float(matches(corner, NOTICE_GREY, tol=6).mean())


def test_simulated_human_reach_shows_each_torque_view_with_its_traces(tmp_path, viewer_env):
    sim = armik.simulate_reach(armik.Arm.load("human"), target=(0.51, -0.23, 1.45), duration=0.8)
    png = screenshot(record(sim, tmp_path / "human.rrd"), tmp_path / "human.png", env=viewer_env)
    img = np.asarray(PIL.open(png).convert("RGB")).astype(int)
    H, W, _ = img.shape
    # The default layout with torques: angles, distance and the arm on top (3/5 of the height), then one
    # torque view per joint group across the full width (shoulder, elbow and forearm, wrist).
    torque_row = (slice(int(0.64 * H), int(0.95 * H)), slice(0, W))
    for j, jn in enumerate(sim.joint_names):
        if np.ptp(sim.torque[:, j]) == 0 and abs(sim.torque[0, j]) < 1e-9:
            continue  # a trace on the zero line may hide under the grid
        inside = matches(img, joint_color(j))[torque_row]
        assert inside.sum() >= 200, f"{jn}: {inside.sum()} pixels of its colour in the torque views"
    assert notice_fraction(img) < 0.1, "the viewer's notices are over the picture"


DOCS = Path(__file__).resolve().parents[1] / "docs"


@pytest.mark.parametrize("name", ["recording_lecture.png", "recording_human_reach.png"])
def test_docs_pictures_carry_no_viewer_notices(name):
    img = np.asarray(PIL.open(DOCS / name).convert("RGB")).astype(int)
    assert notice_fraction(img) < 0.1  # with the notices: 0.6-0.8
