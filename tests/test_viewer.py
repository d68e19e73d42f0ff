"""The real Rerun viewer shows a recording: a headless screenshot of the lecture's example.

Needs Vulkan (Debian: `apt-get install -y mesa-vulkan-drivers`, CPU rendering by llvmpipe).
Skipped with the reason when there is none, except under CI (CI=true), where it must run.
The viewer runs with its settings in a temporary directory, analytics disabled, on 127.0.0.1.
"""

from __future__ import annotations

import ctypes.util
import glob
import os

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
            color = joint_color(j, k)
            everywhere = matches(img, color)
            inside = everywhere[angles]
            xs = np.flatnonzero(inside.any(axis=0))
            assert inside.sum() >= 300, f"{jn} ({run.method}) colour {color}: {inside.sum()} pixels in the angle plot"
            assert xs.max() - xs.min() >= 0.5 * width, f"{jn} ({run.method}): trace does not span the plot"
            assert inside.sum() >= 0.9 * everywhere.sum(), f"{jn} ({run.method}) colour found outside the angle plot"
    for k in range(len(runs)):
        inside = matches(img, run_color(k))[dist]
        assert inside.sum() >= 100, f"distance trace {k}: {inside.sum()} pixels in the distance plot"
