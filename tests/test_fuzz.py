"""Malformed inputs: broken MJCF, impossible chains, extreme and invalid option values, at the API and the CLI.

Each input must give a clear `ArmikError` (the CLI: one line on stderr, exit code 2, no
traceback) or a finite result that keeps every invariant of `conftest_hypothesis.check_result`;
nothing may crash the interpreter or hang. MJCF parsing runs in a subprocess with a timeout (a
crash in C would take pytest down); in-process cases run under `time_limit`.
"""

from __future__ import annotations

import json
import math
import random
import signal
import subprocess
import sys
import textwrap
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, note
from hypothesis import strategies as st

import armik
from armik import ArmikError, Status
from armik.ik.options import DEFAULT_RESTARTS, POSE_RESTARTS
import cli_cases
from conftest_hypothesis import check_result, examples

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).parent / "fixtures"
SOURCES = {  # file, endpoint site
    "planar_arm": (ROOT / "models" / "planar_arm.xml", "hand"),
    "human_arm": (ROOT / "models" / "human_arm.xml", "hand"),
    "scene_arm": (FIXTURES / "scene_arm.xml", "fingertip"),
    "slide_arm": (FIXTURES / "slide_arm.xml", "tool"),
    "two_arms": (FIXTURES / "two_arms.xml", "r_hand"),
}
ARMIK_METHODS = [m for m in armik.METHODS if m != "mink"]


class Hang(Exception):
    pass


@contextmanager
def time_limit(seconds: float):
    """Raise Hang in this (main) thread if the block runs longer than `seconds`."""
    def handler(signum, frame):
        raise Hang(f"still running after {seconds} s")

    old = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def run_isolated(code: str, timeout: float = 120) -> list[dict]:
    """Run `code` in a fresh interpreter; it prints one JSON object per line. A crash (signal) or a
    hang fails the test, naming the last case the child announced."""
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)
    lines = [json.loads(x) for x in proc.stdout.splitlines() if x.startswith("{")]
    assert proc.returncode == 0, (f"child died with {proc.returncode} after {lines[-1:] if lines else 'nothing'}:\n"
                                  f"{proc.stderr[-2000:]}")
    return lines


def solve_checked(arm, target, q0=None, method="dls", **opts):
    """Solve under a time limit and check every invariant; returns the result."""
    with time_limit(60):
        r = armik.solve(arm, target, q0=q0, method=method, **opts)
    t = arm.check_target(target)
    check_result(arm, r, target=t, q0=q0, tol=opts.get("tol", 1e-4), max_iter=opts.get("max_iter", armik.DEFAULT_MAX_ITER),
                 restarts=0 if method == "mink" else opts.get(
                     "restarts", DEFAULT_RESTARTS if opts.get("orientation") is None else POSE_RESTARTS),
                 limits=opts.get("limits", True),
                 singular_tol=opts.get("singular_tol"), closest=False)
    return r


@pytest.fixture(scope="module")
def planar():
    return armik.Arm.load("planar")


# --- MJCF files ------------------------------------------------------------------------------

_LOAD_AND_SOLVE = """
import json, sys, numpy as np, armik
def outcome(path, site):
    try:
        arm = armik.Arm.load(path, site=site)
    except armik.ArmikError as e:
        return {"outcome": "ArmikError", "message": str(e)}
    except BaseException as e:
        return {"outcome": "other", "message": f"{type(e).__name__}: {e}"}
    try:
        home = arm.forward(arm.q_home)
        target = home[:2] * 0.9 if arm.task_dims == 2 else home * 0.9
        r = armik.solve(arm, target, max_iter=50)
        finite = bool(np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.history.q)) and np.isfinite(r.error))
        return {"outcome": "solved", "finite": finite, "status": r.status.value}
    except armik.ArmikError as e:
        return {"outcome": "ArmikError", "message": str(e)}
    except BaseException as e:
        return {"outcome": "other", "message": f"{type(e).__name__}: {e}"}
"""


def check_outcomes(lines: list[dict]) -> None:
    assert lines
    for x in lines:
        assert x["outcome"] in ("ArmikError", "solved"), x
        if x["outcome"] == "ArmikError":
            assert x["message"].strip(), x
        else:
            assert x["finite"], x


def test_truncated_mjcf(tmp_path):
    """Every bundled model and fixture cut at 40 places: a clear error (or, cut after the end, a model)."""
    code = _LOAD_AND_SOLVE + f"""
from pathlib import Path
sources = {json.dumps({k: [str(p), s] for k, (p, s) in SOURCES.items()})}
out = Path({str(tmp_path)!r}) / "cut.xml"
for name, (path, site) in sources.items():
    text = Path(path).read_bytes()
    cuts = sorted(set([0, 1, len(text) - 1] + [int(i * len(text) / 37) for i in range(37)]))
    for cut in cuts:
        out.write_bytes(text[:cut])
        print(json.dumps({{"case": f"{{name}}[:{{cut}}]", **outcome(str(out), site)}}), flush=True)
"""
    lines = run_isolated(code)
    check_outcomes(lines)
    assert sum(x["outcome"] == "ArmikError" for x in lines) >= len(lines) - len(SOURCES)
    assert all(str(tmp_path) in x["message"] for x in lines if x["outcome"] == "ArmikError")  # names the file


def test_mutated_mjcf(tmp_path):
    """400 seeded random mutations (cuts, deletions, junk: quotes, tags, nan, 1e999, NUL, é)."""
    code = _LOAD_AND_SOLVE + f"""
import random
from pathlib import Path
sources = {json.dumps({k: [str(p), s] for k, (p, s) in SOURCES.items()})}
out = Path({str(tmp_path)!r}) / "mutant.xml"
rnd = random.Random(9)
junk = ["<", ">", "/>", '"', "nan", "-inf", "1e999", "1e308", "0", "-1", "&", "<![CDATA[", "\\x00", "é",
        " ", "</body>", "<body>", "<joint/>", 'type="ball"', 'type="free"', 'range="1 -1"', 'axis="0 0 0"']
for i in range(400):
    name = rnd.choice(sorted(sources))
    path, site = sources[name]
    s = Path(path).read_text()
    kind = rnd.randrange(3)
    if kind == 0:
        a = rnd.randrange(len(s)); s = s[:a] + s[a + rnd.randrange(1, 60):]
    else:
        for _ in range(rnd.randrange(1, 4)):
            a = rnd.randrange(len(s)); s = s[:a] + rnd.choice(junk) + s[a:]
    out.write_text(s, encoding="utf-8", errors="surrogateescape")
    print(json.dumps({{"case": i, "source": name, **outcome(str(out), site)}}), flush=True)
"""
    lines = run_isolated(code, timeout=300)
    check_outcomes(lines)
    assert len(lines) == 400


@pytest.mark.parametrize("text, match", [
    ("", "empty file"),
    ("\x00\x01 not xml at all", "could not load MJCF file"),
    ("<mujoco><worldbody><body>", "could not load MJCF file"),
    ('<mujoco><include file="missing_part.xml"/></mujoco>', "missing_part.xml"),
    ('<mujoco><asset><mesh name="m" file="missing.stl"/></asset></mujoco>', "missing.stl"),
    ('<robot name="urdf_arm"><link name="a"/></robot>', "none called 'hand'"),
    ('<mujoco><worldbody><site name="hand"/><body><joint name="j"/><geom size="0.1"/></body></worldbody></mujoco>',
     "no hinge or slide joint moves site 'hand'"),  # a site on the world body: not on any chain
    ('<mujoco><worldbody><body><geom size="0.1"/><site name="hand"/></body></worldbody></mujoco>',
     "no hinge or slide joint moves site 'hand'"),  # no joints
    ('<mujoco><worldbody><body><joint name="j" range="0.5 0.5" limited="true"/><geom size="0.1"/>'
     '<site name="hand" pos="1 0 0"/></body></worldbody></mujoco>', r"range\[0\] should be smaller"),  # empty range
    ('<mujoco><worldbody><body><joint name="j" range="1 -1" limited="true"/><geom size="0.1"/>'
     '<site name="hand" pos="1 0 0"/></body></worldbody></mujoco>', r"range\[0\] should be smaller"),
    ('<mujoco><worldbody><body><joint name="j" axis="0 0 0"/><geom size="0.1"/><site name="hand" pos="1 0 0"/>'
     '</body></worldbody></mujoco>', "axis too small"),
    ('<mujoco><worldbody><body><joint name="j"/><geom size="0.1"/><site name="hand" pos="1e400 0 0"/></body>'
     '</worldbody></mujoco>', "too large"),
])
def test_malformed_mjcf_is_a_clear_error(tmp_path, text, match):
    path = tmp_path / "arm.xml"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    with time_limit(30), pytest.raises(ArmikError, match=match) as exc:
        armik.Arm.load(path)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("name, match", [
    ("/nonexistent/dir/arm.xml", "no MJCF file at /nonexistent/dir/arm.xml"),
    ("no_such_model", "unknown model 'no_such_model'; bundled models: planar, human"),
])
def test_missing_files_and_names(name, match):
    with pytest.raises(ArmikError, match=match):
        armik.Arm.load(name)


def test_directory_is_not_a_file(tmp_path):
    with pytest.raises(ArmikError, match="no MJCF file at"):
        armik.Arm.load(tmp_path)


@pytest.mark.parametrize("xml", [
    '<mujoco><worldbody><body><joint name="j" range="nan 1" limited="true"/><geom size="0.1"/>'
    '<site name="hand" pos="1 0 0"/></body></worldbody></mujoco>',
    '<mujoco><worldbody><body pos="nan 0 0"><joint name="j"/><geom size="0.1"/><site name="hand" pos="1 0 0"/>'
    '</body></worldbody></mujoco>',
])
def test_nan_in_mjcf_is_a_clear_error_at_load(tmp_path, xml):
    path = tmp_path / "nan.xml"
    path.write_text(xml)
    with pytest.raises(ArmikError, match="(?i)nan|finite"):
        armik.Arm.load(path)


# --- impossible or degenerate chains ---------------------------------------------------------

ZERO_SEGMENT = """<mujoco><compiler angle="radian"/><worldbody>
  <body name="a"><joint name="yaw" axis="0 0 1"/><geom size="0.05"/>
    <body name="b"><joint name="pitch" axis="0 1 0" range="-2 2"/><geom size="0.05"/>
      <body name="c" pos="0.5 0 0"><joint name="elbow" axis="0 1 0" range="-2.5 0"/><geom size="0.05"/>
        <body name="d" pos="0.4 0 0"><joint name="wrist" axis="1 0 0"/><geom size="0.05"/>
          <site name="hand"/></body></body></body></body></worldbody></mujoco>"""
ALL_ZERO = """<mujoco><worldbody><body><joint name="a" axis="0 0 1"/><geom size="0.1"/>
  <body><joint name="b" axis="0 1 0"/><geom size="0.1"/><site name="hand"/></body></body></worldbody></mujoco>"""
ON_AXIS = """<mujoco><worldbody><body><joint name="j" axis="0 0 1"/><geom size="0.1"/>
  <site name="hand" pos="0 0 0.5"/></body></worldbody></mujoco>"""


def test_zero_length_segments(tmp_path):
    """Two joints at one point (a 2-DoF shoulder) and a site at the last joint (a zero-length hand):
    loads, max_reach is the real chain's, the Jacobian has a zero column (the wrist), and reachable
    targets are reached."""
    path = tmp_path / "zero_segment.xml"
    path.write_text(ZERO_SEGMENT)
    arm = armik.Arm.load(path)
    assert arm.joint_names == ("yaw", "pitch", "elbow", "wrist")
    assert arm.max_reach == pytest.approx(0.9)
    rng = np.random.default_rng(0)
    np.testing.assert_allclose(arm.jacobian(arm.random_q(rng))[:, 3], 0.0, atol=1e-12)  # a roll at the tip
    results = [solve_checked(arm, arm.forward(q), method=m) for q in arm.random_q(rng, 8) for m in ("dls", "sdls")]
    assert all(r.converged for r in results)


@pytest.mark.parametrize("method", armik.METHODS)
def test_chain_of_zero_length(tmp_path, method):
    """Every joint and the site at one point: max_reach 0, J = 0. Off the point: unreachable at once;
    at it: converged at once; finite throughout."""
    path = tmp_path / "all_zero.xml"
    path.write_text(ALL_ZERO)
    arm = armik.Arm.load(path)
    assert arm.max_reach == 0.0
    r = solve_checked(arm, (0.0, 0.1, 0.3), method=method)
    assert r.status is Status.UNREACHABLE and r.iterations == 0
    assert solve_checked(arm, (0.0, 0.0, 0.0), method=method).status is Status.CONVERGED


@pytest.mark.parametrize("method", armik.METHODS)
def test_site_on_the_hinge_axis(tmp_path, method):
    """A site on its only joint's axis: the endpoint cannot move (J ≡ 0), yet 0.5 m from the joint, so a
    target in its plane counts as within reach: the solve ends singular (σ_min = 0), finite, quickly."""
    path = tmp_path / "on_axis.xml"
    path.write_text(ON_AXIS)
    arm = armik.Arm.load(path)
    r = solve_checked(arm, (0.0, 0.1), method=method)
    assert r.status in (Status.SINGULAR, Status.UNREACHABLE)
    assert r.iterations == 0


@pytest.mark.parametrize("options, match", [
    (dict(lengths=[0.0, 1.0]), "positive"),
    (dict(lengths=[-1.0, 1.0]), "positive"),
    (dict(lengths=[math.nan, 1.0]), "positive"),
    (dict(lengths=[math.inf, 1.0]), "positive"),
    (dict(lengths=[]), "positive"),
    (dict(lengths="abc"), "float"),
    (dict(lengths=[1.0, 1.0], ranges=[(10, 10), (0, 1)]), "low < high"),  # an empty range
    (dict(lengths=[1.0, 1.0], ranges=[(10, -10), (0, 1)]), "low < high"),
    (dict(lengths=[1.0, 1.0], ranges=[(math.nan, 1), (0, 1)]), "low < high"),
    (dict(lengths=[1.0, 1.0], ranges=[(0, 1)]), "2 \\(low, high\\) pairs"),
    (dict(lengths=[1.0], bogus=1), "takes no option 'bogus'; its options: lengths, ranges"),
    (dict(side="left"), "takes no option 'side'"),  # the human arm's: it leaked build_planar's TypeError
    (dict(lengths=[0.3, 0.3], height=1.8), "height: for the human planar arm only"),  # it was ignored
    (dict(lengths=[0.3, 0.3], mass=60.0, sex="female"), "mass, sex: for the human planar arm only"),
    (dict(height=-1.0), "positive"),
    (dict(lengths=[1e300, 1.0]), "between 1e-6 and 1e4 m"),
    (dict(lengths=[1e-300, 1.0]), "between 1e-6 and 1e4 m"),
])
def test_bad_planar_builds(options, match):
    with pytest.raises(ArmikError, match=match):
        armik.Arm.load("planar", **options)


# --- option values ---------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, match", [
    (dict(tol=0), "tol must be positive"),
    (dict(tol=-1e-4), "tol must be positive"),
    (dict(tol=math.nan), "tol"),
    (dict(tol=math.inf), "tol"),
    (dict(tol="small"), "tol must be a number"),
    (dict(max_iter=0), "max_iter"),
    (dict(max_iter=1.5), "max_iter"),
    (dict(max_iter=True), "max_iter"),
    (dict(max_iter=-3), "max_iter"),
    (dict(damping=-0.1), "damping"),
    (dict(damping=math.nan), "damping"),
    (dict(damping=math.inf), "damping"),
    (dict(method="truncated", threshold=2.0), "threshold"),
    (dict(method="adaptive_dls", epsilon=0.0), "epsilon"),
    (dict(method="sdls", damping=0.1), "unknown option"),
    (dict(method="nope"), "choose one of: transpose, pinv"),
    (dict(restarts=-1), "restarts"),
    (dict(step_cap=0.0), "step_cap"),
    (dict(clamp=-1.0), "clamp"),
    (dict(stall_window=0), "stall_window"),
    (dict(secondary="elegance"), "secondary"),
    (dict(orientation=np.eye(2)), "orientation"),
    (dict(q0=[0.0, 0.0]), "q0 must have 3 values"),
    (dict(q0=[math.nan, 0.0, 0.0]), "q0 must be finite"),
    (dict(q0=[10.0, 0.0, 0.0]), "outside the joint ranges"),
    (dict(seed=-1), "seed"),
    (dict(seed=1.5), "seed"),
])
def test_bad_options_are_clear_errors(planar, kwargs, match):
    target = (-0.3, -0.5)  # within reach, out of the ranges: the solve needs its restarts
    with time_limit(30), pytest.raises(ArmikError, match=match):
        armik.solve(planar, target, **kwargs)


@pytest.mark.parametrize("method", ARMIK_METHODS)
@pytest.mark.parametrize("case", ["lambda0_singular", "lambda1e6", "max_iter1", "tol_tiny", "tol_huge",
                                  "step_cap_tiny", "clamp_tiny", "step_cap_huge"])
def test_extreme_options_give_finite_honest_results(planar, method, case):
    """Extreme but valid values: finite results that keep every invariant."""
    damping = {"dls": "damping", "adaptive_dls": "damping_max"}.get(method)
    target, q0, opts = (0.3, 0.4), None, {}
    if case == "lambda0_singular":
        target, q0 = (0.5, 0.0), np.zeros(3)  # stretched along +x, target on the line: Jᵀe = 0
        if damping:
            opts[damping] = 0.0
    elif case == "lambda1e6":
        if not damping:
            pytest.skip(f"{method} takes no damping λ (only dls and adaptive_dls do), so a huge λ does not apply to it")
        opts[damping] = 1e6
    elif case == "max_iter1":
        opts["max_iter"] = 1
    elif case == "tol_tiny":
        opts["tol"] = 1e-300
    elif case == "tol_huge":
        opts["tol"] = 1e300
    elif case == "step_cap_tiny":
        opts["step_cap"] = 1e-300
    elif case == "clamp_tiny":
        opts["clamp"] = 1e-300
    elif case == "step_cap_huge":
        opts["step_cap"] = 1e300
    r = solve_checked(planar, target, q0=q0, method=method, **opts)
    if case == "max_iter1":
        assert r.iterations <= 1 and r.status in (Status.MAX_ITER, Status.CONVERGED, Status.UNREACHABLE,
                                                   Status.SINGULAR)
    if case == "tol_huge":
        assert r.status is Status.CONVERGED and r.iterations == 0


@pytest.mark.parametrize("opts", [dict(damping=1e6), dict(step_cap=1e-300), dict(clamp=1e-300)])
def test_tiny_steps_do_not_claim_unreachable(planar, opts):
    r = solve_checked(planar, (0.3, 0.4), **opts)
    assert armik.solve(planar, (0.3, 0.4)).converged  # reachable
    assert r.status is not Status.UNREACHABLE, r


def _target_cases():
    for target in [(1e150, 0.0), (-1e100, 1e100), (1e15, 0.0), (1e4, 0.0), (1e-300, -1e-300), (5e-324, 0.0),
                   (-0.0, 0.5), (0.5, -0.0)]:
        for method in armik.METHODS:
            yield pytest.param(target, method, id=f"{method}-{target}")


@pytest.mark.parametrize("target, method", list(_target_cases()))
def test_huge_tiny_and_signed_zero_targets(planar, method, target):
    """Far (1e4 m: a result; beyond 1e6 reaches: a clear error), tiny, subnormal and −0.0 coordinates."""
    if max(map(abs, target)) > 1e6 * max(planar.max_reach, 1.0):
        with pytest.raises(ArmikError, match="times the arm's reach"):
            armik.solve(planar, target, method=method)
        return
    r = solve_checked(planar, target, method=method)
    if abs(target[0]) > 1e3:  # the pseudo-inverses may dither at the stretched arm (singular), mink thrash
        allowed = {Status.UNREACHABLE} | ({Status.SINGULAR, Status.MAX_ITER} if method in ("pinv", "svd", "mink")
                                          else set())
        assert r.status in allowed, r
    if 0.0 in target and -0.0 in target and math.copysign(1, min(target, key=abs)) < 0:
        plus = armik.solve(planar, tuple(abs(v) if v == 0 else v for v in target), method=method)
        np.testing.assert_allclose(r.q, plus.q, atol=1e-12)  # the sign of a zero coordinate does not matter


@pytest.mark.parametrize("method", ["dls", "sdls", "mink"])
@pytest.mark.parametrize("target", [(1e155, 0.0), (1e300, 1e300)])
def test_astronomic_targets(planar, method, target):
    with pytest.raises(ArmikError, match="times the arm's reach"):
        armik.solve(planar, target, method=method)


def test_restarts_are_bounded_by_the_step_budget(planar):
    with time_limit(10):
        r = armik.solve(planar, (0.3, 0.4), step_cap=1e-300, restarts=10**9, max_iter=500)
    assert len(r.history) <= 10 * 500


# --- hypothesis: any combination of extreme values -------------------------------------------

EXTREMES = [0.0, -0.0, 5e-324, 1e-300, 1e-12, 1e-3, 0.5, 1.0, 1e3, 1e12, 1e300, -1.0, math.nan, math.inf,
            -math.inf, None, True, "1", 2**70]
OPTION_NAMES = ["tol", "max_iter", "restarts", "seed", "step_cap", "clamp", "line_search", "limits",
                "singular_tol", "stall_window", "stall_rtol", "stall_qtol", "damping", "damping_max", "epsilon",
                "threshold", "rcond", "halving_tol", "gamma_max"]


@examples(ci=150)
@given(method=st.sampled_from(armik.METHODS),
       options=st.dictionaries(st.sampled_from(OPTION_NAMES), st.sampled_from(EXTREMES)
                               | st.integers(-3, 600), max_size=4),
       target=st.sampled_from([(0.3, 0.4), (0.5, 0.5), (2.0, 0.0), (0.0, 0.0), (1e6, -1e6), (math.nan, 0.0),
                               (0.1,), (0.1, 0.2, 0.3, 0.4), "a", None]),
       q0=st.sampled_from([None, (0.0, 0.0, 0.0), (0.2, 0.3, 0.1), (9.0, 0.0, 0.0), (math.inf, 0.0, 0.0), (1.0,)]))
def test_any_option_values(planar, method, options, target, q0):
    """Any combination of odd values for the options, target and q0: ArmikError or a finite, honest
    result, within 30 s. (Values that trigger the reported bugs L and N are avoided: a negative or
    non-integer seed with restarts, and unbounded restarts with a degenerate step.)"""
    if "seed" in options and not (isinstance(options["seed"], int) and not isinstance(options["seed"], bool)
                                  and options["seed"] >= 0):
        options["seed"] = 0 if options.get("restarts", 10) else options["seed"]  # bug L
    if isinstance(options.get("restarts"), int) and options["restarts"] > 100:
        options["restarts"] = 100  # bug N
    note(f"armik.solve(planar, {target!r}, q0={q0!r}, method={method!r}, **{options!r})")
    try:
        with time_limit(30):
            r = armik.solve(planar, target, q0=q0, method=method, **options)
    except ArmikError as exc:
        assert str(exc).strip()
        return
    t = planar.check_target(target)
    mi = options.get("max_iter", armik.DEFAULT_MAX_ITER)
    check_result(planar, r, target=t, q0=None if q0 is None else np.asarray(q0, float), tol=float(options.get("tol", 1e-4)),
                 max_iter=mi, restarts=None, limits=bool(options.get("limits", True)), closest=False,
                 singular_tol=options.get("singular_tol"))


# --- the command line ------------------------------------------------------------------------

BAD_INPUT = [
    ("--tol", "0"), ("--tol", "-1"), ("--tol", "nan"), ("--max-iter", "0"), ("--max-iter", "1.5"),
    ("--target", "1"), ("--target", "nan", "0"), ("--target", "0.1", "0.2", "0.3", "0.4"), ("--q0", "999", "0", "0"),
    ("--q0", "1"), ("--method", "bogus"), ("--arm", "/nonexistent/arm.xml"), ("--arm", "no_such_model"),
    ("--site", "nosuch", "--arm", str(FIXTURES / "scene_arm.xml")), ("--arm", str(FIXTURES / "ball_arm.xml")),
    ("--target", "1e300", "1e300"),
]


@pytest.fixture(scope="module")
def bad_input_runs():
    """`armik reach` with each case of BAD_INPUT, in one process (`cli_cases`)."""
    return {r.args[1:]: r for r in cli_cases.run([("reach", *args) for args in BAD_INPUT], cwd=ROOT)}


@pytest.mark.parametrize("args", BAD_INPUT)
def test_cli_bad_input_is_one_line_and_exit_2(args, bad_input_runs):
    proc = bad_input_runs[args]
    err = proc.stderr.decode()
    assert proc.returncode == 2, (proc.returncode, err[-500:])
    assert "Traceback" not in err
    assert err.count("\n") == 1 and "error" in err, err


def test_cli_truncated_model_file(tmp_path):
    text = (ROOT / "models" / "planar_arm.xml").read_text()
    path = tmp_path / "cut.xml"
    path.write_text(text[: len(text) // 2])
    proc = subprocess.run([sys.executable, "-m", "armik.cli", "reach", "--arm", str(path)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and str(path) in proc.stderr
