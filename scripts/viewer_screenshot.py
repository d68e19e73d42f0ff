"""Screenshot a recording in the real Rerun viewer, headless (no display, no browser).

    python scripts/viewer_screenshot.py                       # the lecture's example, dls vs mink
    python scripts/viewer_screenshot.py --rrd reach.rrd --out shot.png
    python scripts/viewer_screenshot.py --docs                # also docs/recording_lecture.png and
                                                              # docs/recording_human_reach.png

Without --rrd it records the lecture's 2D example (start 10°, 20°, 30°; target (0.5, 0.5) m)
solved by `dls` and `mink`; --docs also records a simulated reach of the human arm (its torques).
Needs Vulkan (Debian: `apt-get install -y mesa-vulkan-drivers`). The viewer runs with its settings
in a temporary directory, analytics disabled, on 127.0.0.1, and with its log limited to errors, so
that its notices (software rendering, graphics adapter) are not in the pictures.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import armik
from armik.recording import isolated_viewer_env, record, screenshot

DOCS = Path(__file__).resolve().parent.parent / "docs"


def lecture_recording(path: Path) -> Path:
    arm = armik.Arm.load("planar")
    q0 = np.radians([10.0, 20.0, 30.0])
    runs = [armik.solve(arm, (0.5, 0.5), q0=q0, method=m) for m in ("dls", "mink")]
    return record(runs, path)


def human_recording(path: Path) -> Path:
    arm = armik.Arm.load("human")
    return record(armik.simulate_reach(arm, target=(0.51, -0.23, 1.45), duration=0.8), path)


def docs_copy(png: Path, name: str) -> Path:
    """A 1200 px wide, 256-colour copy of a screenshot in docs/."""
    from PIL import Image

    img = Image.open(png)
    small = img.resize((1200, round(1200 * img.height / img.width)), Image.LANCZOS).convert("RGB")
    DOCS.mkdir(exist_ok=True)
    small.quantize(colors=256, method=Image.Quantize.FASTOCTREE).save(DOCS / name, optimize=True)
    return DOCS / name


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rrd", type=Path, help="the recording (default: record the lecture's example)")
    p.add_argument("--out", type=Path, default=Path("screenshot.png"), help="the PNG (default: screenshot.png)")
    p.add_argument("--size", default="1600x900", help="window size in points (default: 1600x900)")
    p.add_argument("--docs", action="store_true", help="also save 1200 px wide copies as docs/recording_lecture.png "
                                                       "and (a simulated human reach) docs/recording_human_reach.png")
    args = p.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        env = isolated_viewer_env(Path(tmp) / "rerun-home")
        rrd = args.rrd or lecture_recording(Path(tmp) / "lecture.rrd")
        png = screenshot(rrd, args.out, size=(w, h), env=env)
        print(f"screenshot of {args.rrd or 'the lecture example'}: {png}")
        if args.docs:
            print(f"docs copy: {docs_copy(png, 'recording_lecture.png')}")
            human = screenshot(human_recording(Path(tmp) / "human.rrd"), Path(tmp) / "human.png", size=(w, h), env=env)
            print(f"docs copy: {docs_copy(human, 'recording_human_reach.png')}")

if __name__ == "__main__":
    main()
