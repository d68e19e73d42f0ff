"""The README's muscle figure: activations and joint torques of a muscle-driven reach on the bundled
planar muscle arm (docs/muscle_reach.png).

    python scripts/muscle_figure.py [--out docs/muscle_reach.png]
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import armik  # noqa: E402

MOVE_M = (0.15, 0.10)  # hand from its home position (m): forward and across the body, as the bench's reach


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="docs/muscle_reach.png")
    args = p.parse_args()
    arm = armik.Arm.load("planar", muscles=True)
    target = arm.forward(arm.q_home)[:2] + MOVE_M
    sim = armik.simulate_reach(arm, target, duration=0.8, hold=0.2)
    fig, (ax_a, ax_t) = plt.subplots(1, 2, figsize=(11, 3.8), sharex=True)
    for i, name in enumerate(sim.muscles):
        ax_a.plot(sim.time, sim.activation[:, i], label=name, lw=1.8)
    ax_a.set_ylabel("activation (0-1)")
    ax_a.set_title("Muscle activations (static optimization, Σa²)")
    ax_a.legend(ncol=2, fontsize=8)
    for j, name in enumerate(sim.joint_names):
        ax_t.plot(sim.time, sim.torque[:, j], label=name, lw=1.8)
    ax_t.set_ylabel("joint torque (N·m)")
    ax_t.set_title(f"Joint torques; reach {sim.status.value}, {sim.final_distance * 1e3:.2f} mm at the end")
    ax_t.legend(fontsize=8)
    for ax in (ax_a, ax_t):
        ax.axvline(sim.duration, color="0.6", lw=0.8, ls="--")
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"{args.out}: peak activations", dict(zip(sim.muscles, np.round(sim.activation.max(axis=0), 3),
                                                     strict=True)))


if __name__ == "__main__":
    main()
