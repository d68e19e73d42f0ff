"""Render the human arm at q_home and at a target reached with armik.solve, to a PNG.

    python scripts/render_arm.py                      # -> docs/human_arm.png
    python scripts/render_arm.py --target 0.45 -0.35 1.55 --method sdls --out /tmp/arm.png

Offscreen rendering with `mujoco.Renderer`, MUJOCO_GL=egl by default (osmesa also works: set
MUJOCO_GL=osmesa). Debian packages it needs: for EGL `libegl1 libegl-mesa0 libgl1-mesa-dri`
(`apt-get install libegl1 libgl1-mesa-dri`); for OSMesa `libosmesa6`. Pillow writes the PNG (it
comes with matplotlib, the `plot` extra).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported

import mujoco
import numpy as np
from PIL import Image, ImageDraw

import armik
from armik import models

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_TARGET = (0.45, -0.35, 1.55)  # m: forward, to the right and above the shoulder


def scene_model(target: np.ndarray) -> mujoco.MjModel:
    """The bundled human arm plus, for the picture only, a sky and the target marker."""
    spec = mujoco.MjSpec.from_file(str(models.bundled_path("human")))
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[1, 1, 1], rgb2=[0.72, 0.78, 0.86], width=256, height=256)
    spec.worldbody.add_geom(name="target", type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=target, size=[0.02, 0, 0],
                            rgba=[0.1, 0.75, 0.2, 0.6], contype=0, conaffinity=0)
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 1280
    for light in spec.lights:
        light.castshadow = False  # the torso's self-shadows only make blotches
    return spec.compile()


def render(model: mujoco.MjModel, q: np.ndarray, size: int) -> np.ndarray:
    """One RGB image (size × size) of the arm at q (rad), from the right front, a little above."""
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = [0.22, -0.15, 1.36]
    cam.distance, cam.azimuth, cam.elevation = 1.45, 118.0, -18.0
    with mujoco.Renderer(model, size, size) as renderer:
        renderer.update_scene(data, cam)
        return renderer.render()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", type=float, nargs=3, default=DEFAULT_TARGET, metavar=("X", "Y", "Z"))
    parser.add_argument("--method", default="dls")
    parser.add_argument("--size", type=int, default=480, help="pixels per panel")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "human_arm.png")
    args = parser.parse_args()

    arm = armik.Arm.load("human")
    target = np.asarray(args.target, float)
    result = armik.solve(arm, target, method=args.method)
    print(result)
    model = scene_model(target)
    panels = [render(model, arm.q_home, args.size), render(model, result.q, args.size)]
    image = Image.fromarray(np.concatenate(panels, axis=1))
    draw = ImageDraw.Draw(image)
    draw.text((10, 10), "q_home", fill=(0, 0, 0))
    draw.text((args.size + 10, 10), f"target {tuple(round(float(t), 3) for t in target)} m, {args.method}: "
              f"{result.status}, error {result.error * 1e3:.3f} mm, {result.iterations} iterations", fill=(0, 0, 0))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    image.save(args.out, optimize=True)
    print(f"wrote {args.out} ({args.out.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
