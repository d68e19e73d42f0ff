"""A shoulder that moves like a person's and an arm that stays out of the body (`armik.constraints`).

Oracles: the AAOS and McCully numbers as a table (the source's own), MuJoCo's collision pipeline on a
copy of the model with explicit contact pairs (not the distances the IK uses), finite differences of
the constraint functions for mink's linearised limit.
"""

import dataclasses

import mujoco
import numpy as np
import pytest

import armik
from armik import compare, constraints, models
from armik.ik.mink import PostureLimit

JOINTS = ("shoulder_elv_plane", "shoulder_elevation", "shoulder_rotation", "elbow_flexion", "forearm_pronation",
          "wrist_flexion", "wrist_deviation")
# Humeral twist (plane of elevation + axial rotation, deg; internal positive) admissible at each plane.
# Norkin & White, Table A.1, AAOS: medial (internal) rotation 70, lateral (external) 90, measured with the
# arm abducted 90 deg (plane 0). McCully et al. 2005 (J Shoulder Elbow Surg 14:602): no effect of the plane
# on external rotation (P = 0.584); the plane's effect on internal rotation is not quantified there, and
# armik keeps AAOS's 70 at every plane (docs/models.md).
TWIST_DEG = {0.0: (-90.0, 70.0), 45.0: (-90.0, 70.0), 90.0: (-90.0, 70.0)}
EXTENSION_DEG = 60.0  # AAOS shoulder extension: elevation in the plane behind the frontal one (-90)


@pytest.fixture(scope="module")
def human() -> armik.Arm:
    return armik.Arm.load("human")


def bounds_at(arm: armik.Arm, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.empty(arm.n), np.empty(arm.n)
    constraints.range_bounds(q, arm.lower, arm.upper, arm.constraints.table, lo, hi)
    return lo, hi


def posture(**deg: float) -> np.ndarray:
    return np.radians([deg.get(j, 0.0) for j in JOINTS])


@pytest.mark.parametrize("plane", sorted(TWIST_DEG))
def test_admissible_twist_matches_the_cited_table(human, plane):
    lo, hi = bounds_at(human, posture(shoulder_elv_plane=plane, shoulder_elevation=90.0))
    twist = np.degrees([lo[2], hi[2]]) + plane
    np.testing.assert_allclose(twist, TWIST_DEG[plane], atol=1e-9)


def test_external_rotation_is_available_in_the_flexion_plane(human):
    """At plane 90 the box alone allowed twists of 0...160 deg internal only; now 45 deg external is a posture
    the arm can take, and 20 deg beyond the internal limit is not."""
    external = posture(shoulder_elv_plane=90.0, shoulder_elevation=90.0, shoulder_rotation=-135.0, elbow_flexion=90)
    too_internal = posture(shoulder_elv_plane=90.0, shoulder_elevation=90.0, shoulder_rotation=0.0, elbow_flexion=90)
    ok = constraints.within_ranges(np.array([external, too_internal]), human.lower, human.upper,
                                   human.constraints.table)
    assert ok.tolist() == [True, False]


def test_elevation_behind_the_body_is_the_aaos_extension(human):
    lo, hi = bounds_at(human, posture(shoulder_elv_plane=-90.0))
    assert np.degrees(hi[1]) == pytest.approx(EXTENSION_DEG)
    _, hi0 = bounds_at(human, posture(shoulder_elv_plane=0.0))
    assert np.degrees(hi0[1]) == pytest.approx(180.0)


def collision_copy(margin: float) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The human arm with an explicit contact pair (MuJoCo's collision pipeline, with `margin`) between
    every arm geom and every torso and head geom, except the upper arm and the shoulders it hangs from."""
    spec = models.build_human()
    arm_geoms = ("upper_arm", "forearm", "forearm_muscle", "palm", "finger2", "finger3", "finger4", "finger5",
                 "thumb")
    for a in arm_geoms:
        for b in ("chest", "abdomen", "shoulders", "neck", "head", "nose"):
            if (a, b) != ("upper_arm", "shoulders"):
                spec.add_pair(geomname1=a, geomname2=b, margin=margin)
    model = spec.compile()
    return model, mujoco.MjData(model)


def test_random_postures_are_in_range_and_out_of_the_body(human):
    """20,000 uniform postures: every one within the coupled ranges, and no arm geom within the margin of
    the torso or head by MuJoCo's own collision detection."""
    Q = human.random_q(np.random.default_rng(17), 20_000)
    assert constraints.within_ranges(Q, human.lower, human.upper, human.constraints.table).all()
    model, data = collision_copy(human.constraints.margin)
    deepest = np.inf
    for q in Q:
        data.qpos[:] = q
        mujoco.mj_fwdPosition(model, data)
        if data.ncon:
            deepest = min(deepest, float(data.contact.dist[: data.ncon].min()))
    assert deepest >= human.constraints.margin - 1e-9, deepest


def test_uniform_box_postures_do_go_inside_the_body(human):
    """The oracle can fail: the box ranges alone put the hand in the chest; and `Arm.body_clearance`
    says inside where MuJoCo's collision pipeline does, by the same depth: to 1 µm down to 5 cm inside;
    deeper, MuJoCo 3.17's pipeline and its mj_geomDistance differ (up to 0.5 mm at 12 cm, 0.4 %), so
    1 % of the depth is allowed there."""
    Q = np.random.default_rng(3).uniform(*human.sample_bounds(), size=(2000, human.n))
    model, data = collision_copy(0.0)
    inside = 0
    for q in Q:
        data.qpos[:] = q
        mujoco.mj_fwdPosition(model, data)
        depth = float(data.contact.dist[: data.ncon].min()) if data.ncon else 0.0
        inside += depth < 0
        tolerance = 1e-6 if depth > -0.05 else 0.01 * abs(depth)
        assert min(human.body_clearance(q, 1e-3), 0.0) == pytest.approx(depth, abs=tolerance)
    assert inside > 20


def test_a_converged_solve_inside_the_body_is_no_success(human):
    """The comparison counts a posture inside the chest as a failure, whoever returned it (mink's whole
    QP steps can end there), and mink's result says so in its note."""
    Q = np.random.default_rng(3).uniform(*human.sample_bounds(), size=(400, human.n))
    q = next(q for q in Q if human.body_clearance(q, 1e-3) < -0.01)
    r = armik.solve(human, human.forward(human.random_q(np.random.default_rng(5))), method="dls")
    assert r.converged and compare.success("reachable", human, r)
    inside = dataclasses.replace(r, q=q)
    assert inside.converged and not compare.success("reachable", human, inside)


@pytest.mark.parametrize("method", ["dls", "sdls"])
def test_solutions_keep_the_limits_and_the_margin(human, method):
    """2,000 reachable targets: ≥ 99 % converge, and every returned posture is within the coupled ranges
    and clear of the body by the margin (MuJoCo's collision pipeline as the judge)."""
    rng = np.random.default_rng(23)
    Q = human.random_q(rng, 2000)
    targets = np.array([human.forward(q) for q in Q])
    results = armik.solve_many(human, targets, method=method)
    assert np.mean([r.converged for r in results]) >= 0.99
    R = np.array([r.q for r in results])
    assert constraints.within_ranges(R, human.lower, human.upper, human.constraints.table, slack=1e-9).all()
    model, data = collision_copy(human.constraints.margin)
    for q in R:
        data.qpos[:] = q
        mujoco.mj_fwdPosition(model, data)
        assert not data.ncon or data.contact.dist[: data.ncon].min() >= human.constraints.margin - 1e-6


def test_a_target_inside_the_chest_ends_at_its_surface(human):
    """The only postures that reach a point inside the chest are inside the body: the solve keeps the
    margin, does not converge, and says the body stopped it."""
    chest = human.model.geom("chest").id
    human.set_q(human.q_home)
    target = human.data.geom_xpos[chest] + [0.05, -0.05, 0.0]
    r = armik.solve(human, target)
    assert not r.converged
    assert human.admissible(r.q, human.constraints.margin - 1e-9)[0]
    assert "body" in r.note


@pytest.mark.parametrize("fast", [True, False])
def test_a_binding_twist_limit_holds_the_rotation(human, fast):
    """A hand pose of a posture with 30 deg more internal twist than AAOS's 70: the solve presses the rotation
    against its coupled bound (a pinned joint, dropped from the step) and never goes past it (it may then
    find the pose with the forearm and wrist instead)."""
    q0 = posture(shoulder_elv_plane=60.0, shoulder_elevation=60.0, shoulder_rotation=0.0, elbow_flexion=90.0)
    beyond = posture(shoulder_elv_plane=60.0, shoulder_elevation=60.0, shoulder_rotation=40.0, elbow_flexion=90.0)
    r = armik.solve(human, human.forward(beyond), orientation=human.site_rotation(beyond), q0=q0, restarts=0,
                    fast=fast)
    twist = np.degrees(r.history.q[:, 0] + r.history.q[:, 2])
    assert twist.max() <= 70.0 + 1e-12  # pressed against it, never past it
    assert twist.max() == pytest.approx(70.0, abs=1e-9)


def test_mink_limit_is_the_linearised_constraint(human):
    """PostureLimit's rows are the constraint functions' gradients (finite differences), and mink's
    solutions stay within the coupled ranges."""
    import mink

    limit = PostureLimit(human, gain=1.0)
    cfg = mink.Configuration(human.model)
    rng = np.random.default_rng(5)
    for q in human.random_q(rng, 20):
        cfg.update(q)
        c = limit.compute_qp_inequalities(cfg, 1.0)
        lo, hi = bounds_at(human, q)
        k = 0
        for j in (1, 2):  # elevation, rotation: upper row then lower row, driver = plane
            for bound, sign in ((hi, 1.0), (lo, -1.0)):
                assert c.h[k] == pytest.approx(sign * (bound[j] - q[j]))
                dq = np.zeros(human.n)
                dq[0] = 1e-7
                slope = (bounds_at(human, q + dq)[0 if sign < 0 else 1][j] - bound[j]) / 1e-7
                assert c.G[k, human.dof_adr[0]] == pytest.approx(-sign * slope, abs=1e-5)
                k += 1
    for q in human.random_q(np.random.default_rng(6), 15):
        r = armik.solve(human, human.forward(q), method="mink")
        assert constraints.within_ranges(r.q, human.lower, human.upper, human.constraints.table, slack=1e-9).all()


def test_the_ellipsoid_bound_never_exceeds_the_distance(human):
    """`constraints.ellipsoid_gap`, the broad phase against the chest, abdomen and head, is a lower bound
    of MuJoCo's distance at every posture and pair apart (so no near pair is skipped; where they
    overlap both are negative, and the broad phase passes them), and a useful one."""
    m, pairs, shapes = human.model, human.constraints.pairs, human.constraints.shapes
    data = mujoco.MjData(m)
    ell = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
    flat = (data.geom_xpos.reshape(-1), data.geom_xmat.reshape(-1), shapes)
    gaps, dists = [], []
    for q in np.random.default_rng(9).uniform(*human.sample_bounds(), size=(300, human.n)):
        data.qpos[:] = q
        mujoco.mj_kinematics(m, data)
        for a, b in pairs:
            if m.geom_type[b] == ell:
                gaps.append(constraints.ellipsoid_gap(int(b), int(a), *flat))
                dists.append(mujoco.mj_geomDistance(m, data, int(a), int(b), 10.0, None))
    gaps, dists = np.array(gaps), np.array(dists)
    apart = gaps > 0.0
    assert np.all(gaps[apart] <= dists[apart] + 1e-9), float(np.max(gaps[apart] - dists[apart]))
    assert np.all(dists[~apart] < 0.5)
    assert np.mean(gaps > 0.8 * dists) > 0.85  # a tight one (the tangent plane): 92 % of 54,000 pairs


def test_an_ellipsoid_against_an_ellipsoid_is_bounded_through_the_capsule_that_holds_it():
    """An arm's ellipsoid (the forearm's muscle, the palm) enters `constraints.ellipsoid_gap` as the capsule
    that holds it (`_enclosing_capsule`): every point of its surface lies within the capsule, and the gap
    stays a lower bound of MuJoCo's distance with the longest semi-axis along each of the three axes, in
    random placements against a torso-sized ellipsoid; and it is tighter than the same gap from the
    ellipsoid's bounding sphere (a sphere geom of that radius about its centre), which it used before."""
    rng = np.random.default_rng(21)
    u = rng.normal(size=(2000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    sizes = [(0.1, 0.03, 0.05), (0.03, 0.1, 0.05), (0.05, 0.03, 0.1), (0.04, 0.014, 0.052)]
    spec = mujoco.MjSpec()
    for k, size in enumerate(sizes):  # geoms 2k: the ellipsoid, 2k + 1: its bounding sphere
        body = spec.worldbody.add_body(name=f"b{k}")
        body.add_freejoint()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=size)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[max(size), 0, 0])
    torso = spec.worldbody.add_body(name="torso")
    torso.add_freejoint()
    torso.add_geom(type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=[0.12, 0.07, 0.2])
    m = spec.compile()
    e, shapes = 2 * len(sizes), constraints.geom_shapes(m)
    for k, size in enumerate(sizes):
        r, h, ax = constraints._enclosing_capsule(2 * k, shapes)
        p = u * np.array(size)  # the surface, in the ellipsoid's frame
        off = p.copy()
        off[:, ax] -= np.clip(p[:, ax], -h, h)
        assert np.max(np.linalg.norm(off, axis=1)) <= r + 1e-12
        assert r + h == pytest.approx(max(size)) and r < max(size)
    data = mujoco.MjData(m)
    flat = (data.geom_xpos.reshape(-1), data.geom_xmat.reshape(-1), shapes)
    gaps, spheres, dists = [], [], []
    for _ in range(1500):
        quat = rng.normal(size=(len(sizes) + 1, 4))
        data.qpos[:] = np.column_stack([rng.uniform(-0.3, 0.3, (len(sizes) + 1, 3)),
                                        quat / np.linalg.norm(quat, axis=1, keepdims=True)]).reshape(-1)
        mujoco.mj_kinematics(m, data)
        for k in range(len(sizes)):
            gaps.append(constraints.ellipsoid_gap(e, 2 * k, *flat))
            spheres.append(constraints.ellipsoid_gap(e, 2 * k + 1, *flat))
            dists.append(mujoco.mj_geomDistance(m, data, 2 * k, e, 10.0, None))
    gaps, spheres, dists = np.array(gaps), np.array(spheres), np.array(dists)
    apart = gaps > 0.0
    assert apart.mean() > 0.3
    assert np.all(gaps[apart] <= dists[apart] + 1e-9), float(np.max(gaps[apart] - dists[apart]))
    assert np.mean(gaps > spheres) > 0.9 and np.mean(gaps[dists > 0] > 0.8 * dists[dists > 0]) > 0.6


def test_keep_clear_bends_the_step_in_the_damped_task_metric():
    """One violated pair: the step moves along H⁻¹Gᵀ, H = JᵀJ + μ²I (numpy's solve as the oracle), just far
    enough that G·dq reaches margin + buffer − d; a pair that the step keeps clear leaves it alone."""
    rng = np.random.default_rng(12)
    mu2 = constraints.BODY_METRIC_M ** 2
    for m in (2, 3, 6):
        J, G, dq = rng.normal(size=(m, 7)), rng.normal(size=(1, 7)), rng.normal(size=7)
        d, margin = np.array([0.012]), 0.01
        need = margin + constraints.BODY_BUFFER_M - d[0]
        dq -= G[0] * (G[0] @ dq - need + 0.05) / (G[0] @ G[0])  # violated: G·dq = need − 0.05
        out = dq.copy()
        constraints.keep_clear(out, G, d, 1, margin, J)
        w = np.linalg.solve(J.T @ J + mu2 * np.eye(7), G[0])
        np.testing.assert_allclose(out, dq + w * (need - G[0] @ dq) / (G[0] @ w), atol=1e-12)
        assert G[0] @ out == pytest.approx(need, abs=1e-12)
        clear = out.copy()
        constraints.keep_clear(clear, G, d + 0.1, 1, margin, J)  # 10 cm farther: nothing to do
        np.testing.assert_array_equal(clear, out)


def test_the_capsule_distance_is_mujocos(human):
    """`constraints.segments_gap`, the broad phase between capsules and spheres (forearm, fingers, shoulders,
    neck, nose), is MuJoCo's own distance of the pair (closed form against `mj_geomDistance`), apart or
    overlapping; and for generic segments in random directions (parallel ones included)."""
    m, pairs, shapes = human.model, human.constraints.pairs, human.constraints.shapes
    data = mujoco.MjData(m)
    rounded = (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_SPHERE))
    round_pairs = [(int(a), int(b)) for a, b in pairs if m.geom_type[a] in rounded and m.geom_type[b] in rounded]
    assert len(round_pairs) >= 20
    flat = (data.geom_xpos.reshape(-1), data.geom_xmat.reshape(-1), shapes)
    gaps, dists = [], []
    for q in np.random.default_rng(10).uniform(*human.sample_bounds(), size=(300, human.n)):
        data.qpos[:] = q
        mujoco.mj_kinematics(m, data)
        for a, b in round_pairs:
            gaps.append(constraints.segments_gap(a, b, *flat))
            dists.append(mujoco.mj_geomDistance(m, data, a, b, 10.0, None))
    np.testing.assert_allclose(gaps, dists, rtol=0, atol=1e-9)
    assert min(dists) < 0.0 < max(dists)  # both cases were met
    # two free capsules: random placements, and parallel axes (the closed form's degenerate case)
    spec = mujoco.MjSpec()
    for name in ("a", "b"):
        body = spec.worldbody.add_body(name=name)
        body.add_freejoint()
        body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.03, 0.1, 0])
    mm = spec.compile()
    dd = mujoco.MjData(mm)
    rng = np.random.default_rng(11)
    free = (dd.geom_xpos.reshape(-1), dd.geom_xmat.reshape(-1), constraints.geom_shapes(mm))
    for k in range(2000):
        dd.qpos[0:3], dd.qpos[7:10] = rng.uniform(-0.2, 0.2, 3), rng.uniform(-0.2, 0.2, 3)
        quat = rng.normal(size=4)
        dd.qpos[3:7] = quat / np.linalg.norm(quat)
        dd.qpos[10:14] = dd.qpos[3:7] if k % 4 == 0 else (lambda v: v / np.linalg.norm(v))(rng.normal(size=4))
        mujoco.mj_kinematics(mm, dd)
        assert constraints.segments_gap(0, 1, *free) == pytest.approx(
            mujoco.mj_geomDistance(mm, dd, 0, 1, 10.0, None), abs=1e-9)


def test_the_distance_upper_bound_is_never_below_mujocos_distance(human):
    """`constraints.distance_bound`, which lets a trial inside the body be refused before MuJoCo's
    penetration depth is computed, is an upper bound of `mj_geomDistance` on every pair of the human arm
    at random postures (in and out of the body) and on free capsules, spheres and ellipsoids against
    ellipsoids in random placements; a pair it calls overlapping overlaps; and it is a useful one (it
    finds most overlapping pairs)."""
    kinds = {"capsule": ([0.03, 0.1, 0], mujoco.mjtGeom.mjGEOM_CAPSULE),
             "sphere": ([0.04, 0, 0], mujoco.mjtGeom.mjGEOM_SPHERE),
             "ellipsoid": ([0.05, 0.03, 0.08], mujoco.mjtGeom.mjGEOM_ELLIPSOID)}
    spec = mujoco.MjSpec()
    for name in ("capsule", "sphere", "ellipsoid", "body"):
        body = spec.worldbody.add_body(name=name)
        body.add_freejoint()
        size, kind = kinds["ellipsoid"] if name == "body" else kinds[name]
        body.add_geom(name=name, type=kind, size=[0.12, 0.07, 0.2] if name == "body" else size)
    free = spec.compile()
    cases = [(human.model, human.constraints.pairs, human.constraints.shapes,
              np.random.default_rng(13).uniform(*human.sample_bounds(), size=(300, human.n)))]
    rng = np.random.default_rng(14)
    Q = np.zeros((3000, free.nq))
    for j in range(4):
        Q[:, 7 * j:7 * j + 3] = rng.uniform(-0.2, 0.2, (3000, 3))
        quat = rng.normal(size=(3000, 4))
        Q[:, 7 * j + 3:7 * j + 7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    cases.append((free, np.array([[0, 3], [1, 3], [2, 3], [3, 0]]), constraints.geom_shapes(free), Q))
    bounds, dists = [], []
    for m, pairs, shapes, postures in cases:
        data = mujoco.MjData(m)
        flat = (data.geom_xpos.reshape(-1), data.geom_xmat.reshape(-1), shapes)
        for q in postures:
            data.qpos[:] = q
            mujoco.mj_kinematics(m, data)
            for a, b in pairs:
                bounds.append(constraints.distance_bound(int(a), int(b), *flat))
                dists.append(mujoco.mj_geomDistance(m, data, int(a), int(b), 10.0, None))
    bounds, dists = np.array(bounds), np.array(dists)
    known = np.isfinite(bounds)
    assert known.all()  # every pair of these kinds has one
    assert np.all(bounds >= dists - constraints.CERTAIN_M / 10), float(np.max(dists - bounds))
    assert np.all(dists[bounds < 0] < 0)
    assert np.mean(bounds[dists < 0] < 0) > 0.5


def test_a_clearance_stopped_at_a_limit_decides_as_the_least_distance(human):
    """`constraints.clearance` with a limit (the line search's, `clear_limit`) stops at the first pair it finds
    nearer, by the distance bound or by MuJoCo's distance: below the limit exactly when the least distance
    over every pair is, and the least distance itself when that is not below it; the line search's
    decision (`clear_enough`) is the same either way."""
    m, pairs, shapes = human.model, human.constraints.pairs, human.constraints.shapes
    data = mujoco.MjData(m)
    reach = human.constraints.margin + constraints.BODY_ZONE_M
    below, early = 0, 0
    for q in np.random.default_rng(15).uniform(*human.sample_bounds(), size=(300, human.n)):
        data.qpos[:] = q
        mujoco.mj_kinematics(m, data)
        least = constraints.clearance(m, data, pairs, reach, shapes)[0]
        for clear_now in (reach, human.constraints.margin, 0.004, -0.01):
            limit = constraints.clear_limit(clear_now, human.constraints.margin)
            stopped = constraints.clearance(m, data, pairs, reach, shapes, limit=limit)[0]
            assert (stopped < limit) == (least < limit)
            assert constraints.clear_enough(stopped, clear_now, human.constraints.margin) == \
                constraints.clear_enough(least, clear_now, human.constraints.margin)
            if least >= limit:
                assert stopped == least
            below += least < limit
            early += stopped != least
    assert 50 < below < 1100 and early > 10  # both outcomes met, and stops before the least pair


def test_the_arm_without_its_constraints_is_the_box_only_arm(human):
    """`constraints.remove_from_spec` (the bench's comparison) leaves the joints' own ranges and nothing else."""
    bare = armik.Arm.load(constraints.remove_from_spec(models.build_human()))
    assert not bare.constraints.coupled and not bare.constraints.has_body
    assert np.array_equal(bare.lower, human.lower) and np.array_equal(bare.upper, human.upper)
    q = human.random_q(np.random.default_rng(4))
    assert np.allclose(bare.forward(q), human.forward(q), atol=1e-12)


@pytest.mark.parametrize("bound", ["elevation", "twist"])
def test_reduced_gradient_follows_the_coupled_bound(human, bound):
    """At a joint pressed against its coupled bound, `constraints.reduced_gradient` gives the driver the
    derivative of −½‖e‖² along the bound (the joint following it as the plane moves), by central
    differences; the pressed joint's own component is dropped."""
    q = posture(shoulder_elv_plane=-50.0, shoulder_elevation=60.0, shoulder_rotation=10.0, elbow_flexion=20.0)
    j = 1 if bound == "elevation" else 2
    lo, hi = bounds_at(human, q)
    q[j] = hi[j] if bound == "elevation" else lo[j]  # elevation at its plane's highest, or the most external twist
    human.set_q(q)
    J = human.jacobian(q)
    rng = np.random.default_rng(4)
    for _ in range(200):  # a far target the arm is pressed against that bound for
        d = rng.normal(size=3)
        target = human.base + 1.2 * human.max_reach * d / np.linalg.norm(d)
        e = target - human.endpoint()
        plain = J.T @ e
        if (plain[j] > 0) if bound == "elevation" else (plain[j] < 0):
            break
    else:
        pytest.fail("no target presses the joint against its bound")

    def f(plane: float) -> float:
        p = q.copy()
        p[0] = plane
        lo_p, hi_p = bounds_at(human, p)
        p[j] = hi_p[j] if bound == "elevation" else lo_p[j]
        return -0.5 * float(np.sum((target - human.forward(p)) ** 2))

    g = np.empty(human.n)
    constraints.reduced_gradient(J, e, q, lo, hi, human.constraints.table, g)
    assert g[j] == 0.0
    h = 1e-6
    fd = (f(q[0] + h) - f(q[0] - h)) / (2 * h)
    assert g[0] == pytest.approx(fd, rel=1e-5, abs=1e-9)
    assert abs(g[0] - plain[0]) > 1e-3  # the bound's slope matters here


def test_out_of_reach_stalls_at_the_shoulder_ranges_restart(human):
    """Beyond reach, a stall where the step cannot follow a coupled range (not singular, not a closest
    point) restarts instead of giving up: dls ends at the closest point on ≥ 99 % of the comparison's
    out-of-reach suite (96.8 % when such stalls gave up)."""
    tasks = compare.make_tasks(human, "unreachable", 300, seed=0)
    ok = [compare.success("unreachable", human, armik.solve(human, t.target, q0=t.q0, method="dls")) for t in tasks]
    assert np.mean(ok) >= 0.99, np.mean(ok)
