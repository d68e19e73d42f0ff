"""The muscle figures of the muscles issue: static optimization against MuJoCo's physics and scipy on
the bundled muscle arm, MyoElbow and MyoArm (those two need myo-sim, the `myo` extra), and 0.8 s
muscle-driven reaches. tests/test_muscles.py asserts the same properties; this prints the numbers.

    python scripts/muscle_check.py
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import numpy as np  # noqa: E402
import test_muscles as T  # noqa: E402

import armik  # noqa: E402
from armik import Arm  # noqa: E402
rows = []
def measure(arm, cases, label):
    worst_t = worst_obj = 0.0; feas = 0; amin, amax = 1, 0
    for q, v, a in cases:
        sol = T.solve_with_terms(arm, q, v, a)
        meas = T.muscle_torque(arm, q, v, sol.activation)
        amin, amax = min(amin, sol.activation.min()), max(amax, sol.activation.max())
        if sol.feasible:
            feas += 1
            worst_t = max(worst_t, np.abs(meas - sol.required).max())
            worst_obj = max(worst_obj, abs(sol.objective - T.scipy_objective(sol)))
    print(f"{label}: feasible {feas}/{len(cases)}, worst |tau_muscles - tau| {worst_t:.1e} N·m, worst |obj - scipy| {worst_obj:.1e}, a in [{amin:.3g}, {amax:.3g}]")
planar = Arm.load("planar_muscles")
measure(planar, list(T.states(planar, 1, True)), "planar_muscles 50 moving states")
sim = armik.simulate_reach(planar, planar.forward(planar.q_home)[:2] + [0.15, 0.10], duration=0.8)
measure(planar, T.points_along(sim), "planar_muscles 50 points along a reach")
rms = lambda x: np.sqrt(np.mean(x**2))
print("planar reach: final", sim.final_distance*1e3, "mm; dev", np.linalg.norm(sim.endpoint - sim.endpoint_desired, axis=1).max()*1e3, "mm; reserve share", rms(sim.reserve)/rms(sim.torque))
if not armik.myo.installed():
    sys.exit("MyoElbow and MyoArm need myo-sim: pip install \"armik[myo]\"")
elbow2 = Arm.load("myoelbow")
measure(elbow2, list(T.states(elbow2, 6, False)), "myoelbow 50 postures with gravity")
elbow = Arm.load("myoelbow", joints=["r_elbow_flex"])
s2 = armik.simulate_reach(elbow, elbow.forward(elbow.q_home - [0.4]), duration=0.8)
measure(elbow, T.points_along(s2), "myoelbow (elbow) 50 points along a reach")
arm = Arm.load("myoarm")
measure(arm, list(T.states(arm, 7, False)), "myoarm 50 postures with gravity")
s3 = armik.simulate_reach(arm, arm.forward(arm.q_home) + [0.05, 0.05, 0.05], duration=0.8)
measure(arm, T.points_along(s3), "myoarm 50 points along a reach")
print("myoarm reach: final", s3.final_distance*1e3, "mm; dev", np.linalg.norm(s3.endpoint - s3.endpoint_desired, axis=1).max()*1e3, "mm; reserve share", rms(s3.reserve)/rms(s3.torque), s3.status)
