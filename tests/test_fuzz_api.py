"""Issue 19: a fuzz test over the public API's argument types. Every call of `solve`, `solve_many`,
`velocity_ik`, `simulate_reach`, `inverse_dynamics`, `muscle_activations` and `record` with arguments drawn from every kind
of Python and numpy value (shapes, dtypes: bool, complex, object, strings; nan, inf, huge and tiny
numbers; odd paths) either returns a result that keeps its invariants or raises `ArmikError`: never
another exception type, and the process stays within a memory budget.

Examples per entry point: 500 in the ci profile, 5000 in the long one (HYPOTHESIS_PROFILE=long,
`conftest_hypothesis`). Kept fast: the planar arm, step budgets of a few dozen, reaches of 20 ms.
"""

from __future__ import annotations

import math
import resource
import warnings

import numpy as np
import pytest
from hypothesis import event, given, note
from hypothesis import strategies as st

import armik
from armik import ArmikError, Status
from conftest_hypothesis import examples

PLANAR = armik.Arm.load("planar")
EXAMPLES = examples(500)
MEMORY_BUDGET_MB = 1024
"""Growth of the process's peak memory allowed across the examples of all entry points."""
RECORD_GROWTH_MB = 3
"""And per recording written: rerun-sdk 0.41 keeps about 0.5 MB per RecordingStream after it is closed
(measured: 400 streams of 10 points each, +230 MB), and `record` about 2 MB per call."""
WRITES = [0]

# --- values of every kind -----------------------------------------------------------------------

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-1.0, 1.0), st.integers(-3, 3),
    st.integers(), st.sampled_from([0.0, -0.0, 1e-300, 1e300, 2**63, 2**64, 5e-324]), st.booleans(),
    st.complex_numbers(max_magnitude=2.0), st.just(None), st.text(max_size=3))
DTYPES = st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint8, np.bool_, np.complex128, object])


@st.composite
def arrays(draw, sizes=(0, 1, 2, 3, 4, 6)):
    """A numpy array of any dtype and a small shape, or a list/tuple of numbers."""
    shape = draw(st.one_of(st.sampled_from(sizes).map(lambda k: (k,)),
                           st.tuples(st.integers(0, 3), st.integers(0, 4))))
    values = draw(st.lists(st.one_of(st.floats(-2, 2), NUMBERS), min_size=int(np.prod(shape)),
                           max_size=int(np.prod(shape))))
    kind = draw(st.sampled_from(["array", "list", "tuple"]))
    if kind != "array":
        return (list if kind == "list" else tuple)(values[: shape[0]] if len(shape) == 1 else values)
    dtype = draw(DTYPES)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return np.array(values, dtype=dtype).reshape(shape)
        except (TypeError, ValueError, OverflowError):
            return np.array(values, dtype=object).reshape(shape)


def anything(sizes=(0, 1, 2, 3, 4, 6)):
    return st.one_of(NUMBERS, arrays(sizes), st.just(()), st.just({}), st.just(object()), st.binary(max_size=3))


def plausible_target():
    """Mostly well-formed planar targets (so that results get checked), some of them out of reach."""
    return st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))


def maybe(strategy, good):
    """Mostly `good` values (about 7 in 8 draws), sometimes anything: a call gets several bad arguments
    at once often enough, and all-good ones often enough to check results."""
    return st.integers(0, 7).flatmap(lambda k: strategy if k == 7 else good)


BUDGET = maybe(anything(), st.sampled_from([None, 1, 5, 30]))


def expect_result_or_armik_error(call):
    """call() must return or raise ArmikError; returns its result (None after an ArmikError)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a numpy warning (e.g. a complex cast) is a silent coercion
            out = call()
    except ArmikError as exc:
        note(f"ArmikError: {exc}")
        event("ArmikError")
        return None
    event("a result")
    return out


@pytest.fixture(scope="module", autouse=True)
def memory_budget():
    """The fuzz examples may not grow the process's peak memory beyond MEMORY_BUDGET_MB; a simulated
    reach gets a budget of 1 MB (about 4 s of the planar arm at 2 ms: a drawn duration of 1000 s is
    refused at once rather than simulated for minutes), which also exercises the refusal."""
    import armik.budget

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    saved, armik.budget.MEMORY_BUDGET = armik.budget.MEMORY_BUDGET, 2**20
    yield
    armik.budget.MEMORY_BUDGET = saved
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - before
    allowed = MEMORY_BUDGET_MB + RECORD_GROWTH_MB * WRITES[0]
    assert grown < allowed, f"peak memory grew {grown:.0f} MB ({WRITES[0]} recordings written)"


def check_ik(r: armik.IKResult, arm: armik.Arm, max_iter, limits=True) -> None:
    """The invariants of any IKResult (within the ranges unless limits=False)."""
    assert isinstance(r, armik.IKResult) and r.status in set(Status)
    assert np.all(np.isfinite(r.q)) and r.q.shape == (arm.n,)
    if limits is not False:
        assert np.all(r.q >= arm.lower) and np.all(r.q <= arm.upper)
    assert math.isfinite(r.error) and r.error >= 0 and r.error == r.history.distance[-1]
    assert np.array_equal(r.history.q[-1], r.q) and len(r.history) >= 1
    assert r.iterations <= (max_iter if isinstance(max_iter, int) else armik.DEFAULT_MAX_ITER)
    assert (r.status is Status.CONVERGED) == (r.error <= r.tol)


# --- the entry points ----------------------------------------------------------------------------

@EXAMPLES
@given(target=maybe(anything(), plausible_target()), q0=maybe(anything(), st.just(None)),
       method=maybe(anything(), st.sampled_from([m for m in armik.METHODS if m != "mink"])),
       max_iter=BUDGET, tol=maybe(anything(), st.just(1e-4)),
       extra=st.dictionaries(st.sampled_from(["time_limit", "restarts", "seed", "step_cap", "limits", "damping"]),
                             anything(), max_size=2))
def test_solve(target, q0, method, max_iter, tol, extra):
    r = expect_result_or_armik_error(lambda: armik.solve(PLANAR, target, q0=q0, method=method, tol=tol,
                                                         max_iter=max_iter, **extra))
    if r is not None:
        check_ik(r, PLANAR, max_iter, extra.get("limits", True))


@EXAMPLES
@given(targets=maybe(anything(), st.lists(plausible_target(), min_size=0, max_size=6)),
       q0=maybe(anything(), st.just(None)), max_iter=BUDGET, workers=maybe(anything(), st.sampled_from([None, 1, 2])),
       chunksize=maybe(anything(), st.sampled_from([None, 1, 3])))
def test_solve_many(targets, q0, max_iter, workers, chunksize):
    rs = expect_result_or_armik_error(lambda: armik.solve_many(PLANAR, targets, q0=q0, max_iter=max_iter,
                                                               workers=workers, chunksize=chunksize))
    if rs is not None:
        assert isinstance(rs, list)
        for r in rs:
            check_ik(r, PLANAR, max_iter)


@EXAMPLES
@given(q=maybe(anything(), st.just(PLANAR.q_home)), v=maybe(anything(), st.tuples(st.floats(-1, 1), st.floats(-1, 1))),
       method=maybe(anything(), st.sampled_from(["dls", "pinv", "sdls", "transpose"])))
def test_velocity_ik(q, v, method):
    dq = expect_result_or_armik_error(lambda: armik.velocity_ik(PLANAR, q, v, method=method))
    if dq is not None:
        assert dq.shape == (PLANAR.n,) and np.all(np.isfinite(dq))


@EXAMPLES
@given(target=maybe(anything(), plausible_target()),
       duration=maybe(anything(), st.sampled_from([0.02, 0.04])), dt=maybe(anything(), st.just(None)),
       hold=maybe(anything(), st.just(0.0)), q0=maybe(anything(), st.just(None)), max_iter=BUDGET,
       controller=maybe(anything(), st.sampled_from(["computed_torque", "pd", "off"])))
def test_simulate_reach(target, duration, dt, hold, q0, max_iter, controller):
    kw = {} if max_iter is None else {"max_iter": max_iter}
    sim = expect_result_or_armik_error(lambda: armik.simulate_reach(PLANAR, target, duration=duration, dt=dt,
                                                                    hold=hold, q0=q0, controller=controller, **kw))
    if sim is not None:
        assert sim.status in set(Status) and len(sim.time) == len(sim.q) >= 2
        assert np.all(np.isfinite(sim.q)) and np.all(np.isfinite(sim.torque))


@EXAMPLES
@given(q=maybe(anything(), st.just(PLANAR.q_home)), qvel=maybe(anything(), st.just(None)),
       qacc=maybe(anything(), st.just(None)))
def test_inverse_dynamics(q, qvel, qacc):
    tau = expect_result_or_armik_error(lambda: armik.inverse_dynamics(PLANAR, q, qvel, qacc))
    if tau is not None:
        assert tau.total.shape[1] == PLANAR.n and np.all(np.isfinite(tau.total))
        np.testing.assert_allclose(tau.total, tau.gravity + tau.dynamic)


MUSCLES = armik.Arm.load("planar_muscles")


@EXAMPLES
@given(q=maybe(anything(), st.just(MUSCLES.q_home)), qvel=maybe(anything(), st.just(None)),
       qacc=maybe(anything(), st.just(None)), exponent=maybe(anything(), st.sampled_from([2.0, 2, 3.0])))
def test_muscle_activations(q, qvel, qacc, exponent):
    sol = expect_result_or_armik_error(lambda: armik.muscle_activations(MUSCLES, q, qvel, qacc, exponent=exponent))
    if sol is not None:
        assert np.all((sol.activation >= 0) & (sol.activation <= 1)) and np.all(np.isfinite(sol.torque))
        np.testing.assert_allclose(sol.torque + sol.reserve, sol.required, atol=1e-6)


RESULT = armik.solve(PLANAR, (0.3, 0.4))
NAMES = st.one_of(st.text(max_size=8), st.sampled_from(["x.rrd", "a" * 300 + ".rrd", "\udcff.rrd", "no/dir/x.rrd",
                                                         ".", "", "x.txt", "d" * 5000]))


@EXAMPLES
@given(runs=maybe(anything(), st.just([RESULT])), name=maybe(st.one_of(anything(), st.binary(max_size=5)), NAMES),
       labels=maybe(anything(), st.sampled_from([None, ["a"], ["a", "b"], ["bad label"], ["target"]])),
       valid=st.integers(0, 9))
def test_record(tmp_path_factory, runs, name, labels, valid):
    folder = tmp_path_factory.getbasetemp() / "fuzz_record"
    folder.mkdir(exist_ok=True)
    path = name if not isinstance(name, str) else str(folder / name)
    if valid and isinstance(name, str) and name == "x.rrd":  # writing a real file is slow: test 1 in 10 of them
        return
    out = expect_result_or_armik_error(lambda: armik.record(runs, path, labels=labels))
    if out is not None:
        WRITES[0] += 1
        assert out.is_file() and out.stat().st_size > 0
