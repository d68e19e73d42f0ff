"""Benchmark peers: the Robotics Toolbox for Python's C++ Levenberg-Marquardt IK on the Franka Panda.

Benchmark-only: armik never imports this module at run time, and roboticstoolbox is imported inside
the functions that need it (`pip install roboticstoolbox-python`, or `pip install "armik[bench]"`).

    from armik import peers
    peers.bench_pose_peer(n=500, seed=0)     # rtb's ets.ik_LM on 500 6-D pose targets
    peers.bench_pose_armik(n=50, seed=0)     # armik.solve (dls, sdls) on the first 50 of them

The arm: `tests/fixtures/panda.xml` (Franka's modified-DH frames and published joint limits, the
endpoint site "hand" at the flange) and `rtb_panda()`, roboticstoolbox.models.Panda's ETS from
the base to panda_link8 (the flange): their forward kinematics agree to ~1e-15 (tests/test_panda.py).

The suite (`rtb_pose_suite`): poses of the site, from MuJoCo forward kinematics of postures drawn
uniformly within the joint ranges (numpy default_rng(seed)); every target is reachable.

Success is judged by armik's own criterion, by MuJoCo FK of the MJCF, never by rtb's flag: position
error ≤ 1e-4 m AND rotation error ≤ 1e-3 rad AND q within the joint ranges (`pose_ok`).

rtb's settings (measured on roboticstoolbox-python 1.5.0, 500 targets, seed 0, from q_home):
- tol: ik_LM stops when E = ½‖e‖² < tol, e = (position error in m, rotation vector in rad), unit
  weights. E < ½·(1e-4)² = 5e-9 implies ‖p‖ < 1e-4 m and θ < 1e-4 rad, so RTB_TOL = 5e-9 is the
  loosest tolerance that guarantees armik's criterion; measured, every one of rtb's successes then
  met it (worst 9.1e-5 m, 8.6e-5 rad). rtb's default 1e-6 met it for only about 53 % of the
  targets (up to 1.4e-3 m off), 1e-7 for about 83 %, 1e-8 for 99.2 % (worst 1.2e-4 m), although
  rtb flagged every one of them a success. (With unit weights the position bound binds;
  `mask=(1, 1, 1, .01, .01, .01)` with the same tol encodes ‖p‖² + (θ/10)² < 1e-8, closer to
  armik's box: 11 iterations median instead of 14, still 100 %.)
- time: median ~200-290 µs per solve on this 2-core shared machine (14 iterations; ~7 µs of it is
  one call's fixed cost in the C++ extension, ~15 µs the Python wrapper).
- ilimit 50 iterations per search, slimit 100 searches (rtb's defaults: 30, 100): every target
  solved (with 20 one failed); ~35 % of the targets need more than the first search from q_home,
  whose answer is often rejected for leaving the joint ranges (joint_limits=True: rtb, like armik,
  must return q within the ranges).
- the restarts draw from C's rand() (Eigen's Random); `solve_rtb(seed=...)` seeds it with srand
  (glibc, through ctypes) so that a run is reproducible; where that is unavailable it is skipped.
"""

from __future__ import annotations

import ctypes
import time
from functools import lru_cache
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numpy as np

from armik.arm import Arm
from armik.errors import ArmikError

PANDA_XML = Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "panda.xml"
"""The Panda MJCF (in the source tree and the sdist, not in the wheel)."""

RTB_TOL = 5e-9      # ½·(1e-4)²: E < RTB_TOL ⇒ position error < 1e-4 m and rotation error < 1e-4 rad
RTB_ILIMIT = 50     # iterations per search
RTB_SLIMIT = 100    # searches (the first from q0, then random postures within the ranges)
POSITION_TOL = 1e-4     # m, armik's criterion
ORIENTATION_TOL = 1e-3  # rad
_INSTALL = "pip install roboticstoolbox-python (or pip install \"armik[bench]\")"


def _rtb() -> Any:
    try:
        import roboticstoolbox
    except ImportError:
        raise ArmikError(f"the Robotics Toolbox peer needs roboticstoolbox-python: {_INSTALL}") from None
    return roboticstoolbox


def rtb_version() -> str:
    """The installed roboticstoolbox-python version (ArmikError if it is not installed)."""
    return str(_rtb().__version__)


@lru_cache(maxsize=1)
def rtb_panda() -> Any:
    """roboticstoolbox.models.Panda's ETS from the base to panda_link8 (the flange), 7 joints, with
    Franka's joint limits: its `fkine(q)` equals the pose of the site "hand" of `panda_arm()`.
    Cached (parsing the URDF takes a while): treat it as read-only."""
    return _rtb().models.Panda().ets(end="panda_link8")


_HINGE, _SLIDE = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)


def _frame(pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """The 4×4 transform of a MuJoCo pos and quat (w, x, y, z)."""
    T = np.eye(4)
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=float))
    T[:3, :3], T[:3, 3] = R.reshape(3, 3), pos
    return T


def _z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) taking the z axis onto the unit vector `axis` (Rodrigues)."""
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(z, axis), float(z @ axis)
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + K + K @ K * ((1.0 - c) / s**2)


def rtb_ets(arm: Arm) -> Any:
    """The Robotics Toolbox ETS of an arm's chain, world to site, from the MuJoCo model: each body's
    pos and quat, and each hinge (slide) as a rotation (translation) about z between the transforms that
    take z onto its axis at its anchor; consecutive fixed transforms are merged, so rtb evaluates no more
    than the chain needs. Its `eval(q)` is the site's pose for the arm's q (tests/test_robots.py).

    Args:
        arm: an arm whose chain from the world to the site holds exactly its joints, hinges and slides,
            in the arm's order (a robot arm; no coupled or held joints on the way).
    Returns:
        A roboticstoolbox ETS with the arm's joint ranges (±π for an unlimited hinge, ±1 m for an
        unlimited slide: rtb's restarts need finite ones). Raises ArmikError for another kind of chain.
    """
    rtb = _rtb()
    m, seq, fixed = arm.model, [], np.eye(4)
    bounds = arm.sample_bounds()  # an unlimited hinge gets ±π: rtb draws its restarts within finite limits
    joints = arm.chain_joints()
    if [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints] != list(arm.joint_names) or any(
            m.jnt_type[j] not in (_HINGE, _SLIDE) for j in joints):
        raise ArmikError(f"the Robotics Toolbox peer needs a chain of the arm's own hinge and slide joints, in "
                         f"order, from the world to the site; {arm.name}'s chain is another kind")
    for b in arm.chain_bodies():
        fixed = fixed @ _frame(m.body_pos[b], m.body_quat[b])
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            k = joints.index(j)
            R, p = _z_to(m.jnt_axis[j] / np.linalg.norm(m.jnt_axis[j])), m.jnt_pos[j]
            into, back = np.eye(4), np.eye(4)
            into[:3, :3], into[:3, 3], back[:3, :3], back[:3, 3] = R, p, R.T, -R.T @ p
            lim = [float(bounds[0][k]), float(bounds[1][k])]
            joint = rtb.ET.Rz(qlim=lim) if m.jnt_type[j] == _HINGE else rtb.ET.tz(qlim=lim)
            seq += [rtb.ET.SE3(fixed @ into), joint]
            fixed = back
    seq.append(rtb.ET.SE3(fixed @ _frame(m.site_pos[arm.site_id], m.site_quat[arm.site_id])))
    return rtb.ETS([e for e in seq if e.isjoint or not np.allclose(e.A(), np.eye(4), rtol=0, atol=1e-15)])


def panda_arm(path: str | Path | None = None) -> Arm:
    """The Panda MJCF as an armik Arm (site "hand", 7 joints, q_home = Franka's ready pose)."""
    path = Path(path) if path is not None else PANDA_XML
    if not path.is_file():
        raise ArmikError(f"no Panda MJCF at {path}: it lives in armik's source tree (tests/fixtures/panda.xml)")
    return Arm.load(str(path))


class PoseSuite(NamedTuple):
    """n pose targets: q (n, 7) the postures they came from (rad), T (n, 4, 4) the site poses."""

    q: np.ndarray
    T: np.ndarray

    @property
    def positions(self) -> np.ndarray:
        """(n, 3) target positions (m)."""
        return self.T[:, :3, 3]

    @property
    def rotations(self) -> np.ndarray:
        """(n, 3, 3) target orientations (world from site)."""
        return self.T[:, :3, :3]


def site_pose(arm: Arm, q: np.ndarray) -> np.ndarray:
    """The 4×4 pose of the arm's endpoint site at q, from MuJoCo forward kinematics."""
    arm.set_q(arm.check_q(q))
    T = np.eye(4)
    T[:3, :3] = arm.data.site_xmat[arm.site_id].reshape(3, 3)
    T[:3, 3] = arm.data.site_xpos[arm.site_id]
    return T


def rtb_pose_suite(n: int = 500, seed: int = 0, arm: Arm | None = None) -> PoseSuite:
    """n reachable pose targets: FK (MuJoCo, our MJCF) of postures uniform within the joint ranges
    (`Arm.sample_bounds`: ±π for an unlimited hinge, as Kinova's Gen3 has), drawn with numpy
    default_rng(seed). Needs no roboticstoolbox."""
    arm = arm if arm is not None else panda_arm()
    rng = np.random.default_rng(seed)
    Q = rng.uniform(*arm.sample_bounds(), size=(int(n), arm.n))
    return PoseSuite(q=Q, T=np.array([site_pose(arm, q) for q in Q]).reshape(-1, 4, 4))


def pose_error(arm: Arm, q: np.ndarray, T: np.ndarray) -> tuple[float, float]:
    """(position error m, rotation error rad) of the site at q against the pose T, by MuJoCo FK;
    the rotation error is the angle of T_R · R(q)ᵀ (armik's measure)."""
    P = site_pose(arm, q)
    R_err = np.asarray(T, dtype=float)[:3, :3] @ P[:3, :3].T
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, R_err.reshape(-1))
    angle = 2.0 * float(np.arctan2(np.linalg.norm(quat[1:]), abs(quat[0])))
    return float(np.linalg.norm(np.asarray(T, dtype=float)[:3, 3] - P[:3, 3])), angle


def pose_ok(arm: Arm, q: np.ndarray, T: np.ndarray, tol: float = POSITION_TOL,
            orientation_tol: float = ORIENTATION_TOL) -> bool:
    """armik's criterion: position error ≤ tol, rotation error ≤ orientation_tol, q within the ranges."""
    q = np.asarray(q, dtype=float)
    if q.shape != (arm.n,) or not np.all(np.isfinite(q)) or np.any(q < arm.lower) or np.any(q > arm.upper):
        return False
    pos, rot = pose_error(arm, q, T)
    return pos <= tol and rot <= orientation_tol


class RtbSolve(NamedTuple):
    """One ets.ik_LM solve: its answer (rtb's own success flag and residual E) and the wall time (s)."""

    q: np.ndarray
    success: bool
    iterations: int
    searches: int
    residual: float
    seconds: float


def _seed_c_rand(seed: int) -> bool:
    """srand(seed) in the C library rtb's extension draws its restarts from; False where unavailable."""
    try:
        libc = ctypes.CDLL(None)
        libc.srand(ctypes.c_uint(int(seed) & 0xFFFFFFFF))
    except (OSError, AttributeError, TypeError):
        return False
    return True


def solve_rtb(ets: Any, Tep: np.ndarray, q0: np.ndarray, tol: float = RTB_TOL, ilimit: int = RTB_ILIMIT,
              slimit: int = RTB_SLIMIT, mask: Any = None, seed: int | None = None, method: str = "chan",
              k: float = 1.0) -> RtbSolve:
    """Run the C++ `ets.ik_LM` once on the 4×4 pose Tep from q0 (joint_limits=True) and time it.

    roboticstoolbox-python 1.5 returns an IKSolution (attributes q, success, iterations, searches,
    residual; since 1.5 it no longer unpacks as a tuple); before 1.4.2 a bare tuple: both are read.
    `seed` seeds C's rand() first (the random restarts), outside the timed call. Only the ik_LM call
    is timed (its Python wrapper included, ~15 µs).
    """
    T = np.ascontiguousarray(getattr(Tep, "A", Tep), dtype=float)
    if T.shape != (4, 4):
        raise ArmikError(f"Tep must be a 4×4 pose, got shape {T.shape}")
    q0 = np.ascontiguousarray(q0, dtype=float)
    if seed is not None:
        _seed_c_rand(seed)
    t0 = time.perf_counter()
    sol = ets.ik_LM(T, q0=q0, ilimit=int(ilimit), slimit=int(slimit), tol=float(tol), mask=mask,
                    joint_limits=True, k=k, method=method)
    seconds = time.perf_counter() - t0
    if isinstance(sol, tuple):  # roboticstoolbox < 1.4.2: a bare tuple
        q, success, iterations, searches, residual = sol[:5]
    else:
        q, success, iterations, searches, residual = sol.q, sol.success, sol.iterations, sol.searches, sol.residual
    return RtbSolve(q=np.array(q, dtype=float).reshape(-1), success=bool(success), iterations=int(iterations),
                    searches=int(searches), residual=float(residual), seconds=seconds)


def bench_pose_peer(n: int = 500, seed: int = 0, tol: float = RTB_TOL, ilimit: int = RTB_ILIMIT,
                    slimit: int = RTB_SLIMIT, mask: Any = None, repeats: int = 3,
                    arm: Arm | None = None) -> dict[str, Any]:
    """rtb's ets.ik_LM on `rtb_pose_suite(n, seed)`, each from the arm's q_home (Franka's ready pose):
    on `arm`'s chain (`rtb_ets`), or on rtb's own Panda (from Franka's URDF) when arm is None.

    Returns a dict: success (share of targets meeting armik's criterion by our own MuJoCo FK),
    rtb_success (share rtb itself flagged), median_us and p95_us (per target the fastest of
    `repeats` identical solves: C's rand() is reseeded with seed·100003 + i before each), iterations
    and searches medians (and means), worst position (m) and rotation (rad) errors of the targets
    judged successful, the settings, and rtb's version.
    """
    ets = rtb_panda() if arm is None else rtb_ets(arm)
    arm = arm if arm is not None else panda_arm()
    suite = rtb_pose_suite(n, seed, arm)
    q0 = arm.q_home.copy()
    repeats = max(1, int(repeats))
    ok, flagged, times, iters, searches, worst_p, worst_r = [], [], [], [], [], 0.0, 0.0
    for i, T in enumerate(suite.T):
        tries = [solve_rtb(ets, T, q0, tol=tol, ilimit=ilimit, slimit=slimit, mask=mask, seed=seed * 100003 + i)
                 for _ in range(repeats)]
        best = min(tries, key=lambda r: r.seconds)
        good = pose_ok(arm, best.q, T)
        if good:
            pos, rot = pose_error(arm, best.q, T)
            worst_p, worst_r = max(worst_p, pos), max(worst_r, rot)
        ok.append(good)
        flagged.append(best.success)
        times.append(best.seconds * 1e6)
        iters.append(best.iterations)
        searches.append(best.searches)
    t = np.array(times)
    return {
        "peer": "roboticstoolbox ets.ik_LM (C++, Chan's damping)",
        "rtb_version": rtb_version(),
        "n": int(n), "seed": int(seed), "tol": float(tol), "ilimit": int(ilimit), "slimit": int(slimit),
        "mask": None if mask is None else [float(x) for x in mask], "repeats": repeats,
        "success": float(np.mean(ok)), "rtb_success": float(np.mean(flagged)),
        "median_us": float(np.median(t)), "p95_us": float(np.percentile(t, 95)), "mean_us": float(t.mean()),
        "iterations_median": float(np.median(iters)), "iterations_mean": float(np.mean(iters)),
        "searches_median": float(np.median(searches)), "searches_mean": float(np.mean(searches)),
        "worst_position_error": worst_p, "worst_rotation_error": worst_r,
    }


def bench_pose_armik(n: int = 50, seed: int = 0, methods: tuple[str, ...] = ("dls", "sdls"),
                     tol: float = POSITION_TOL, orientation_tol: float = ORIENTATION_TOL,
                     arm: Arm | None = None, **options: Any) -> dict[str, dict[str, Any]]:
    """armik.solve on the first n targets of the same suite (same seed, same q_home start), per
    method: success (our check, as for rtb), converged (armik's status), median_us, p95_us,
    iterations median. `options` go to armik.solve."""
    from armik.ik.solve import solve

    arm = arm if arm is not None else panda_arm()
    suite = rtb_pose_suite(n, seed, arm)
    out: dict[str, dict[str, Any]] = {}
    for m in methods:
        ok, conv, times, iters = [], [], [], []
        for T in suite.T:
            t0 = time.perf_counter()
            r = solve(arm, T[:3, 3].copy(), orientation=T[:3, :3].copy(), method=m, tol=tol,
                      orientation_tol=orientation_tol, **options)
            times.append((time.perf_counter() - t0) * 1e6)
            ok.append(pose_ok(arm, r.q, T, tol, orientation_tol))
            conv.append(r.converged)
            iters.append(r.iterations)
        t = np.array(times)
        out[m] = {"n": int(n), "seed": int(seed), "success": float(np.mean(ok)), "converged": float(np.mean(conv)),
                  "median_us": float(np.median(t)), "p95_us": float(np.percentile(t, 95)),
                  "iterations_median": float(np.median(iters))}
    return out
