"""Property-based tests of `armik.solve` over generated arms, targets, starts, methods and options.

Arms: planar chains of 2–8 links (`Arm.load("planar", lengths=, ranges=)`, random lengths, ranges
or none), random 3D hinge chains built with `mujoco.MjSpec` (random axes and offsets), and 3D
chains that are straight at q = 0 (random axes across the links: q = 0 is a stretched, singular
posture). Targets: reachable (FK of a posture within the ranges), on the workspace boundary (the
stretched arm's tip), just outside, far outside (up to 1e4 × max_reach), straight behind the
stretched arm, at the base. Starts: q_home, random, exactly stretched (q = 0), exactly folded (π),
every joint at a bound. Every method, with random valid options.

Invariants (see `conftest_hypothesis.check_result`): no NaN or inf anywhere in a result; the
status is one of the four and consistent with the numbers (converged ⇔ error ≤ tol; max_iter ⇒ the
budget is spent; singular ⇒ within reach, σ_min < singular_tol, every restart tried; unreachable
within reach ⇒ every restart tried); every posture of the history within the ranges; the history
consistent (row 0 = q0, last row = returned q, distance = ‖endpoint − target‖ in the task dims,
endpoint = FK(q)); the same input gives a bit-identical result. And, in its own test because it
fails today (see the xfail reasons): an `unreachable` result ends at a local closest point.

Profiles: HYPOTHESIS_PROFILE=ci (default; derandomized, a few hundred examples) or long.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import assume, given, note
from hypothesis import strategies as st

import armik
from armik import Status
from armik.ik.options import DEFAULT_RESTARTS, POSE_RESTARTS
from conftest_hypothesis import (PROFILE, START_KINDS, TARGET_KINDS, Chain3DSpec, PlanarSpec, check_result, closest_slack,
                                 examples, local_closest_point_violation, make_start, make_target,
                                 results_identical)

ARMIK_METHODS = [m for m in armik.METHODS if m != "mink"]

# --- strategies ------------------------------------------------------------------------------

unit_float = st.floats(0.0, 1.0)
length = st.floats(0.05, 1.0).map(lambda x: round(x, 4))


@st.composite
def joint_range_deg(draw) -> tuple[float, float]:
    """A (low, high) range in degrees: usually holding 0, sometimes not, sometimes narrow, sometimes
    reaching exactly ±180 (so that "folded" is exactly folded)."""
    kind = draw(st.sampled_from(["around0", "around0", "anywhere", "narrow", "full"]))
    if kind == "full":
        return (-180.0, 180.0)
    if kind == "around0":
        return (draw(st.floats(-180, -1).map(lambda x: round(x, 2))), draw(st.floats(1, 180).map(lambda x: round(x, 2))))
    lo = draw(st.floats(-180, 170).map(lambda x: round(x, 2)))
    width = draw(st.floats(0.01, 1.0)) if kind == "narrow" else draw(st.floats(1.0, 180.0))
    return (lo, round(min(180.0, lo + width), 4))


@st.composite
def planar_specs(draw) -> PlanarSpec:
    n = draw(st.integers(2, 8))
    lengths = tuple(draw(st.lists(length, min_size=n, max_size=n)))
    ranges = draw(st.one_of(st.none(), st.lists(joint_range_deg(), min_size=n, max_size=n).map(tuple)))
    return PlanarSpec(lengths, ranges)


vec3 = st.tuples(*[st.floats(-1, 1).map(lambda x: round(x, 4))] * 3)


@st.composite
def hinge_range_rad(draw):
    return draw(st.one_of(st.none(), joint_range_deg().map(lambda r: (math.radians(r[0]), math.radians(r[1])))))


@st.composite
def chain3d_specs(draw, straight: bool) -> Chain3DSpec:
    """straight=False: random offsets (|each coordinate| ≤ 0.3 m) and axes. straight=True: links
    along body x with axes in the body's y-z plane, so the arm is stretched along x at q = 0."""
    n = draw(st.integers(2, 7))
    offsets, axes = [], []
    for i in range(n):
        if straight:
            offsets.append((draw(length) * 0.5, 0.0, 0.0) if i else (0.0, 0.0, 0.1))
            a = draw(st.tuples(st.floats(-1, 1), st.floats(-1, 1)))
            axes.append((0.0, round(a[0], 4), round(a[1], 4)) if math.hypot(*a) > 0.1 else (0.0, 0.0, 1.0))
        else:
            offsets.append(tuple(0.3 * c for c in draw(vec3)))
            a = draw(vec3)
            axes.append(a if math.hypot(*a) > 0.1 else (0.0, 0.0, 1.0))
    ranges = tuple(draw(hinge_range_rad()) for _ in range(n))
    tip = (draw(length) * 0.3, 0.0, 0.0) if straight else tuple(0.3 * c for c in draw(vec3))
    return Chain3DSpec(tuple(offsets), tuple(axes), ranges, tip)


arm_specs = st.one_of(planar_specs(), chain3d_specs(straight=False), chain3d_specs(straight=True))


@functools.lru_cache(maxsize=256)
def build(spec) -> armik.Arm:
    return spec.build()


@st.composite
def tasks(draw, specs=arm_specs, target_kinds=TARGET_KINDS, start_kinds=START_KINDS):
    """(spec, arm, target kind, target, start kind, q0)."""
    spec = draw(specs)
    arm = build(spec)
    assume(arm.max_reach > 1e-3)  # a random 3D chain whose joints and tip nearly coincide
    tk = draw(st.sampled_from(target_kinds))
    factor = draw(st.floats(1.0 + 1e-6, 3.0) if tk in ("outside", "behind") else st.floats(10.0, 1e4))
    u = np.array(draw(st.lists(unit_float, min_size=arm.n, max_size=arm.n)))
    direction = np.array(draw(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))))
    target = make_target(arm, tk, u, direction, factor)
    sk = draw(st.sampled_from(start_kinds))
    q0 = make_start(arm, sk, np.array(draw(st.lists(unit_float, min_size=arm.n, max_size=arm.n))))
    note(f"{spec.code()}\ntarget = {target.tolist()!r}  # {tk}\n"
         f"q0 = {None if q0 is None else q0.tolist()!r}  # {sk}")
    return spec, arm, tk, target, sk, q0


def method_options(method: str):
    """Random valid options of one method (see armik.METHOD_INFO)."""
    pos = lambda lo, hi: st.floats(lo, hi)  # noqa: E731
    return {
        "transpose": st.just({}),
        "pinv": st.fixed_dictionaries({}, optional={"halving_tol": st.one_of(st.none(), st.just(0.0), pos(1e-8, 1e-2))}),
        "svd": st.fixed_dictionaries({}, optional={"rcond": st.one_of(st.just(0.0), pos(1e-15, 1e-3))}),
        "truncated": st.fixed_dictionaries({}, optional={"threshold": st.one_of(st.just(0.0), pos(1e-6, 0.5))}),
        "dls": st.fixed_dictionaries({}, optional={"damping": st.one_of(st.just(0.0), pos(1e-4, 1.0))}),
        "adaptive_dls": st.fixed_dictionaries({}, optional={"damping_max": st.one_of(st.just(0.0), pos(1e-4, 1.0)),
                                                            "epsilon": pos(1e-4, 0.5)}),
        "sdls": st.fixed_dictionaries({}, optional={"gamma_max": pos(0.05, math.pi)}),
        "lm": st.fixed_dictionaries({}, optional={"damping_gain": st.one_of(st.just(0.0), pos(1e-3, 10.0)),
                                                  "damping_min": st.one_of(st.just(0.0), pos(1e-6, 0.1))}),
    }[method]


def solve_options(arm: armik.Arm):
    """Random valid options of `armik.solve` itself (the method's come from method_options)."""
    return st.fixed_dictionaries(
        {"tol": st.sampled_from([1e-4, 1e-4, 1e-6, 1e-3, 1e-2, 1e-7])},
        optional={
            "max_iter": st.one_of(st.just(1), st.integers(2, 300)),
            "restarts": st.integers(0, 3),
            "seed": st.integers(0, 2**32 - 1),
            "step_cap": st.floats(0.01, 1.5),
            "clamp": st.floats(0.01, 2.0).map(lambda f: f * arm.max_reach),
            "line_search": st.booleans(),
            "limits": st.booleans(),
            "fast": st.booleans(),
        })


def run(arm, target, q0, method, opts):
    note(f"r = armik.solve(arm, target, q0=q0, method={method!r}, **{opts!r})")
    return armik.solve(arm, target, q0=q0, method=method, **opts)


def check(arm, r, target, q0, opts, closest=False, orientation_tol=None):
    check_result(arm, r, target=target, q0=q0, tol=opts["tol"], max_iter=opts.get("max_iter", armik.DEFAULT_MAX_ITER
                                                                                  * (1 if orientation_tol is None else 4)),
                 limits=opts.get("limits", True), closest=closest,
                 restarts=opts.get("restarts", DEFAULT_RESTARTS if orientation_tol is None else POSE_RESTARTS),
                 orientation_tol=orientation_tol)


# --- the invariants ----------------------------------------------------------------------------

@pytest.mark.parametrize("method", ARMIK_METHODS)
@examples(ci=40)
@given(data=st.data())
def test_invariants(method, data):
    """Finite, honest status, within the ranges, consistent history, for any arm, target, start, options."""
    spec, arm, tk, target, sk, q0 = data.draw(tasks())
    opts = {**data.draw(solve_options(arm)), **data.draw(method_options(method))}
    r = run(arm, target, q0, method, opts)
    check(arm, r, target, q0, opts)


@examples(ci=20)
@given(data=st.data())
def test_invariants_with_orientation(data):
    """The same on 3D chains with an orientation target (the site's orientation at a random posture)."""
    spec, arm, tk, target, sk, q0 = data.draw(tasks(specs=st.one_of(chain3d_specs(False), chain3d_specs(True)),
                                                     target_kinds=("reachable",)))
    method = data.draw(st.sampled_from(ARMIK_METHODS))
    lo, hi = arm.sample_bounds()
    qt = lo + np.array(data.draw(st.lists(unit_float, min_size=arm.n, max_size=arm.n))) * (hi - lo)
    target, R = arm.forward(qt), arm.site_rotation(qt)
    opts = {"tol": 1e-4, "max_iter": data.draw(st.integers(1, 400)), "restarts": data.draw(st.integers(0, 2)),
            "orientation": R, "orientation_tol": data.draw(st.sampled_from([1e-3, 1e-2])),
            **data.draw(method_options(method))}
    note(f"target = {target.tolist()}; R = {R.tolist()}")
    r = run(arm, target, q0, method, opts)
    check(arm, r, target, q0, opts, orientation_tol=opts["orientation_tol"])


@examples(ci=30)
@given(data=st.data())
def test_same_input_bit_identical(data):
    """The same call, even after other solves moved the arm, gives a bit-identical result; so does a
    freshly built arm of the same spec."""
    spec, arm, tk, target, sk, q0 = data.draw(tasks())
    method = data.draw(st.sampled_from(ARMIK_METHODS))
    opts = {**data.draw(solve_options(arm)), **data.draw(method_options(method))}
    r1 = run(arm, target, q0, method, opts)
    other = make_target(arm, "reachable", np.full(arm.n, 0.3), np.ones(3), 1.0)
    armik.solve(arm, other, method="sdls", max_iter=20)  # leaves the arm's data elsewhere
    r2 = run(arm, target, q0, method, opts)
    assert results_identical(r1, r2)
    r3 = run(spec.build(), target, q0, method, opts)
    assert results_identical(r1, r3)


def mink_task(data):
    spec, arm, tk, target, sk, q0 = data.draw(tasks(specs=st.one_of(planar_specs(), chain3d_specs(True))))
    opts = data.draw(st.fixed_dictionaries(
        {"tol": st.sampled_from([1e-4, 1e-3])},
        optional={"max_iter": st.integers(1, 150), "damping": st.floats(1e-6, 1e-1),
                  "posture_cost": st.one_of(st.just(0.0), st.floats(1e-5, 1e-2)),
                  "lm_damping": st.one_of(st.just(0.0), st.floats(1e-3, 1.0))}))
    return arm, target, q0, opts, run(arm, target, q0, "mink", opts)


@examples(ci=25)
@given(data=st.data())
def test_mink_invariants(data):
    """mink on a smaller sample: the same invariants (mink has no restarts) but the ranges, which
    test_mink_stays_within_ranges checks."""
    arm, target, q0, opts, r = mink_task(data)
    check_result(arm, r, target=target, q0=q0, tol=opts["tol"], max_iter=opts.get("max_iter", 500), restarts=0,
                 closest=False, limits=False)
    assert results_identical(r, run(arm, target, q0, "mink", opts))


@examples(ci=25)
@given(data=st.data())
def test_mink_stays_within_ranges(data):
    """Every posture mink passes through and returns lies within the joint ranges (no slack)."""
    arm, target, q0, opts, r = mink_task(data)
    below = np.max(arm.lower - r.history.q)
    above = np.max(r.history.q - arm.upper)
    assert below <= 0 and above <= 0, f"outside the ranges by {max(below, above):.3g} rad"


@examples(ci=30)
@given(data=st.data())
def test_invariants_with_secondary(data):
    """test_invariants with a null-space objective (secondary=...): converged ⇔ error ≤ tol still."""
    spec, arm, tk, target, sk, q0 = data.draw(tasks())
    method = data.draw(st.sampled_from(ARMIK_METHODS))
    opts = {**data.draw(solve_options(arm)), **data.draw(method_options(method)),
            "secondary": data.draw(st.sampled_from(["posture", "limits", "manipulability"])),
            "secondary_weight": data.draw(st.sampled_from([0.1, 0.0, 1.0])),
            "secondary_iters": data.draw(st.integers(0, 60))}
    r = run(arm, target, q0, method, opts)
    check(arm, r, target, q0, opts)


# --- unreachable ⇒ a local closest point ------------------------------------------------------

# Known failures, reported (minimal reproductions: test_bug_* below). Strict in the derandomized ci
# profile, so a fix shows up as XPASS and the mark must go; not strict in the random long profile.
STRICT = PROFILE == "ci"
CLOSEST_XFAIL: dict[str, str] = {}


@pytest.mark.parametrize("method", [pytest.param(m, marks=pytest.mark.xfail(strict=STRICT, reason=CLOSEST_XFAIL[m]))
                                    if m in CLOSEST_XFAIL else m for m in ARMIK_METHODS])
@examples(ci=25)
@given(data=st.data())
def test_unreachable_ends_at_local_closest_point(method, data):
    """An `unreachable` result is at a local closest point: a projected gradient descent within the
    ranges from the returned q gets no closer than max(tol, 1e-3·max_reach), also where Jᵀe = 0 but
    the distance curves down (a stretched arm pointing away). Default solve options, random method
    options; targets out of reach or at the edge, where `unreachable` is the expected ending."""
    spec, arm, tk, target, sk, q0 = data.draw(tasks(target_kinds=("outside", "far", "behind", "boundary", "base")))
    opts = {"tol": 1e-4, **data.draw(method_options(method))}
    r = run(arm, target, q0, method, opts)
    check(arm, r, target, q0, opts)
    if r.status is Status.UNREACHABLE:
        why = local_closest_point_violation(arm, r.q, target, slack=closest_slack(arm, 1e-4))
        assert why is None, why


# --- minimal reproductions of the reported failures (shrunk by hand from the properties above) ---
# Each asserts the property that fails; xfail(strict=True): a fix turns it into XPASS, a failure
# of the suite, so the mark goes with the fix.

def _closest(arm, r, target):
    return local_closest_point_violation(arm, r.q, np.asarray(target, float), slack=closest_slack(arm, 1e-4))


@pytest.mark.parametrize("method, q0", [("sdls", [-1.0, -2.0]), ("dls", [3.0, 1.0])])
def test_bug_far_target_stops_short(method, q0):
    arm = armik.Arm.load("planar", lengths=[1.0, 1.0])
    target = np.array([0.0, 2000.0, 0.0])
    r = armik.solve(arm, target[:2], q0=q0, method=method)
    assert r.status is Status.UNREACHABLE
    assert r.error - (2000.0 - 2.0) <= closest_slack(arm, 1e-4), r  # the closest point: stretched toward +y
    assert _closest(arm, r, target) is None


@pytest.mark.parametrize("method", ["dls", "adaptive_dls", "pinv", "svd", "truncated"])
def test_bug_clamping_drops_every_joint(method):
    arm = armik.Arm.load("planar", lengths=[1.0, 1.0], ranges=[[-90, 90], [30, 150]])
    q0 = np.radians([90.0, 30.0])  # both joints at a bound
    target = np.array([0.0, 2.2, 0.0])  # beyond reach (2 m), straight up
    r = armik.solve(arm, target[:2], q0=q0, method=method)
    t = armik.solve(arm, target[:2], q0=q0, method="transpose")  # its step is Jᵀe: it gets to 0.268 m
    assert r.iterations > 0
    assert r.error <= t.error + closest_slack(arm, 1e-4), (r, t)
    assert _closest(arm, r, target) is None


@pytest.mark.parametrize("method", ARMIK_METHODS)
def test_bug_stretched_away_from_target(method):
    arm = armik.Arm.load("planar", lengths=[1.0, 1.0])
    target = np.array([-3.0, 0.0, 0.0])
    r = armik.solve(arm, target[:2], q0=[0.0, 0.0], method=method)
    assert r.error <= 1.0 + closest_slack(arm, 1e-4), r
    assert _closest(arm, r, target) is None


@pytest.mark.parametrize("method", ["pinv", "svd"])
def test_bug_pseudo_inverse_unreachable_not_closest(planar, method):
    angle = np.radians(10.0)
    target = planar.base + 1.2 * planar.max_reach * np.array([np.cos(angle), np.sin(angle), 0.0])
    r = armik.solve(planar, target[:2], method=method)
    # Dithering at the stretched, singular arm short of the closest point is the method's failure:
    # it must say singular, not unreachable; where it says unreachable it is at the closest point.
    assert r.status in (Status.UNREACHABLE, Status.SINGULAR), r
    if r.status is Status.UNREACHABLE:
        assert r.error <= 0.2 * planar.max_reach + 1e-3, r  # the stretched arm's tip is 0.2 max_reach away
        assert _closest(planar, r, target) is None


def test_bug_secondary_converged_reported_max_iter(planar):
    r = armik.solve(planar, (0.5, 0.3), method="dls", secondary="posture", max_iter=10)
    assert r.error <= r.tol
    assert r.status is Status.CONVERGED, r


# Bug F (reported, fixed in the fast path since): adaptive_dls with damping_max=0 raised OverflowError there.
def test_fast_adaptive_dls_zero_damping_stays_finite():
    from conftest_hypothesis import build_chain3d

    arm = armik.Arm(build_chain3d(((0.0, 0.0, 0.1), (0.46875, 0.0, 0.0), (0.2025, 0.0, 0.0), (0.37305, 0.0, 0.0),
                                   (0.1174, 0.0, 0.0)),
                                  ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0)),
                                  (None, None, (-0.08726646259971647, 1.6144295580947547), None, None),
                                  (0.01875, 0.0, 0.0)).compile(), site="tip")
    target = [-0.2782191598930482, -0.2741388320020618, 0.10000000000000003]
    reference = armik.solve(arm, target, method="adaptive_dls", damping_max=0.0, epsilon=0.00390625, fast=False)
    assert reference.converged
    r = armik.solve(arm, target, method="adaptive_dls", damping_max=0.0, epsilon=0.00390625)
    assert np.all(np.isfinite(r.q))


def test_bug_mink_leaves_range():
    from conftest_hypothesis import build_chain3d

    arm = armik.Arm(build_chain3d(((0.0, 0.0, 0.1), (0.5, 0.0, 0.0)), ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0)),
                                  (None, (0.0, math.radians(1.0))), (0.3, 0.0, 0.0)).compile(), site="tip")
    r = armik.solve(arm, [-0.8, -9.797174393178826e-17, 0.1], method="mink")  # behind the stretched arm
    assert np.all(r.history.q >= arm.lower) and np.all(r.history.q <= arm.upper), np.max(arm.lower - r.history.q)


def test_bug_boundary_target_fast_and_reference_agree():
    arm = armik.Arm.load("planar", lengths=[0.738, 0.81])
    target = (-0.47091848940885256, 1.474632081684406)  # the stretched arm's tip: exactly at max_reach
    q0 = [5.02149895058341, 0.0]  # stretched, pointing away from it
    fast = armik.solve(arm, target, q0=q0)
    reference = armik.solve(arm, target, q0=q0, fast=False)
    assert (fast.status, fast.restarts) == (reference.status, reference.restarts), (fast, reference)
    assert fast.converged


def test_bug_q0_just_outside_a_range_is_returned_outside():
    arm = armik.Arm.load("planar", lengths=[1.0, 1.0], ranges=[[-90, 90], [0, 1]])
    q0 = np.array([0.0, arm.upper[1] + 1e-12])  # accepted: within check_q's 1e-9 slack
    r = armik.solve(arm, (-3.0, 0.0), q0=q0)  # stalls at once (bug C), so q0 is what it returns
    assert np.all(r.q <= arm.upper) and np.all(r.history.q <= arm.upper), r.q - arm.upper


@pytest.mark.parametrize("method", ["pinv", "svd"])
def test_bug_folded_start_beyond_reach(method):
    arm = armik.Arm.load("planar", lengths=[1.0, 0.5])
    target = np.array([-2.5, 0.0, 0.0])
    r = armik.solve(arm, target[:2], q0=[math.pi, math.pi], method=method)
    if r.status is Status.UNREACHABLE:
        assert _closest(arm, r, target) is None, r
    assert r.error <= 1.0 + closest_slack(arm, 1e-4) or r.status is not Status.UNREACHABLE, r
