"""The mink comparison: task suites, table rows, CSV/JSON, determinism, Ctrl-C, the script."""

import csv
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import armik
from armik import compare as C

ROOT = Path(__file__).resolve().parent.parent
FAST_METHODS = ["mink", "dls", "sdls", "pinv"]


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "cmp.csv"
    rows = C.compare(arms=["planar"], n=6, seed=3, out=out, progress=False)
    return rows, out


def test_csv_has_every_column_with_plausible_values(small_run):
    rows, out = small_run
    table = read_csv(out)
    assert list(table[0]) == list(C.COLUMNS)
    assert len(table) == len(rows) == len(C.SUITES) * len(armik.METHODS)  # every suite × every method, one arm
    assert {(r["suite"], r["method"]) for r in table} == {(s, m) for s in C.SUITES for m in armik.METHODS}
    for r in table:
        n = int(r["n"])
        assert n == (1 if r["suite"] == "lecture" else 6)
        assert 0.0 <= float(r["success_rate"]) <= 1.0
        assert sum(int(r[s.value]) for s in armik.Status) == n
        assert float(r["time_ms_median"]) > 0 and float(r["time_ms_p95"]) >= float(r["time_ms_median"])
        assert 0 <= float(r["iter_median"]) <= float(r["iter_p95"]) <= armik.DEFAULT_MAX_ITER
        assert 0 <= float(r["error_median_m"]) <= float(r["error_max_m"]) < 2.0
        assert int(r["range_violations"]) == 0 and float(r["max_violation_deg"]) == 0.0
        if r["method"] == "mink":
            assert r["posture_diff_deg_median"] == "" and r["posture_diff_n"] == ""
        else:
            assert 0 <= int(r["posture_diff_n"]) <= n
            if int(r["posture_diff_n"]):
                assert 0.0 <= float(r["posture_diff_deg_median"]) <= 360.0
    by = {(r["suite"], r["method"]): r for r in table}
    assert float(by["lecture", "mink"]["success_rate"]) == 1.0
    assert float(by["reachable", "dls"]["success_rate"]) == 1.0
    assert float(by["unreachable", "dls"]["success_rate"]) == 1.0  # ends unreachable at the closest point
    for s in ("reachable", "stretched", "lecture"):  # success there means converged
        for m in armik.METHODS:
            assert float(by[s, m]["success_rate"]) == pytest.approx(int(by[s, m]["converged"]) / int(by[s, m]["n"]))


def test_json_has_settings_versions_machine(small_run):
    rows, out = small_run
    doc = json.loads(out.with_suffix(".json").read_text())
    assert doc["complete"] is True
    assert doc["settings"]["n"] == 6 and doc["settings"]["seed"] == 3 and doc["settings"]["arms"] == ["planar"]
    assert doc["settings"]["mink_options"]["posture_cost"] <= 1e-3
    for pkg in ("python", "armik", "mujoco", "mink", "numpy", "daqp"):
        assert doc["versions"][pkg]
    assert doc["machine"]["cpu_count"] >= 1
    assert len(doc["rows"]) == len(rows) and set(doc["columns"]) == set(C.COLUMNS)


def strip_times(rows):
    return [{k: v for k, v in r.items() if k not in C.TIME_COLUMNS} for r in rows]


def test_same_seed_same_rows_apart_from_times(tmp_path):
    kw = dict(arms=["planar", "human"], suites=["reachable", "stretched", "unreachable"], methods=FAST_METHODS,
              n=4, progress=False)
    a = C.compare(seed=5, out=tmp_path / "a.csv", **kw)
    b = C.compare(seed=5, out=tmp_path / "b.csv", **kw)
    assert strip_times(a) == strip_times(b)
    strip = lambda p: [{k: v for k, v in r.items() if k not in C.TIME_COLUMNS} for r in read_csv(p)]  # noqa: E731
    assert strip(tmp_path / "a.csv") == strip(tmp_path / "b.csv")
    c = C.compare(seed=6, out=tmp_path / "c.csv", **kw)
    assert strip_times(c) != strip_times(a)


def test_suites(planar):
    human = armik.Arm.load("human")
    for arm in (planar, human):
        reach = C.make_tasks(arm, "reachable", 5, seed=0)
        assert len(reach) == 5 and all(np.array_equal(t.q0, arm.q_home) for t in reach)
        assert [t.target.tolist() for t in reach] == [t.target.tolist() for t in C.make_tasks(arm, "reachable", 5, 0)]
        for t in C.make_tasks(arm, "unreachable", 5, seed=0):
            assert np.linalg.norm(t.target - arm.base) == pytest.approx(1.2 * arm.max_reach)
        for t in C.make_tasks(arm, "stretched", 5, seed=0):
            tip = arm.forward(t.q0)
            assert np.linalg.norm(tip - arm.base) == pytest.approx(arm.max_reach)  # stretched
            assert np.all((t.q0 >= arm.lower) & (t.q0 <= arm.upper))
            u = (tip - arm.base) / arm.max_reach
            d = t.target - arm.base
            assert np.linalg.norm(d - (d @ u) * u) < 1e-12 and 0.3 * arm.max_reach <= d @ u <= 0.9 * arm.max_reach
            e = (t.target - tip)[: arm.task_dims]
            assert np.linalg.norm(arm.jacobian(t.q0).T @ e) < 1e-12  # Jᵀe = 0 to rounding
    assert np.array_equal(C.bending_joints(planar), [False, True, True])
    assert np.array_equal(C.bending_joints(human), [False, False, False, True, False, True, True])
    assert len(C.make_tasks(planar, "lecture")) == 1 and C.make_tasks(human, "lecture") == []


def test_method_specs():
    assert C.parse_method("mink:lm_damping=1,damping=0.01") == ("mink", {"lm_damping": 1.0, "damping": 0.01})
    assert C._order_methods(["dls", "mink:lm_damping=1", "mink"]) == ["mink", "mink:lm_damping=1", "dls"]
    for bad in ("nope", "dls:lm_damping=1", "mink:damping", "mink:damping=x", "dls:damping=-1"):
        with pytest.raises(armik.ArmikError):
            C.parse_method(bad)


def test_interrupt_keeps_finished_rows(tmp_path, monkeypatch):
    calls = {"n": 0}
    real = C.run_method

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(C, "run_method", flaky)
    out = tmp_path / "part.csv"
    with pytest.raises(KeyboardInterrupt):
        C.compare(arms=["planar"], suites=["reachable"], methods=FAST_METHODS, n=3, out=out, progress=False)
    assert not out.exists()  # an interrupted run keeps its rows in the partial files only
    part = C.partial_path(out)
    assert [r["method"] for r in read_csv(part)] == ["mink", "dls"]
    doc = json.loads(part.with_suffix(".json").read_text())
    assert doc["complete"] is False and len(doc["rows"]) == 2
    assert not list(tmp_path.glob(".*.tmp"))


def test_script(tmp_path):
    out = tmp_path / "s.csv"
    cmd = [sys.executable, str(ROOT / "scripts" / "compare_mink.py"), "--arm", "planar", "--suite", "lecture",
           "--methods", "mink", "dls", "--n", "2", "--seed", "1", "--out", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "lecture" in p.stdout and "mink" in p.stdout and "%" in p.stderr  # table on stdout, bar on stderr
    assert len(read_csv(out)) == 2 and out.with_suffix(".json").exists()
    bad = subprocess.run([*cmd[:2], "--methods", "nope", "--out", str(tmp_path / "x.csv")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "unknown method 'nope'" in bad.stderr and "Traceback" not in bad.stderr


def test_record(tmp_path):
    kw = dict(arms=["planar"], suites=["lecture"], methods=["mink", "dls"], n=1, progress=False,
              record=tmp_path / "r.rrd")
    if importlib.util.find_spec("armik.recording") is None:
        with pytest.raises(armik.ArmikError, match="armik.recording"):
            C.compare(**kw)
    else:
        C.compare(**kw)
        assert (tmp_path / "r.rrd").stat().st_size > 0


def test_violation_in_degrees_counts_hinges_only():
    """A slide joint's excursion is a length: it counts as a range violation, but not in the figure in degrees."""
    arm = armik.Arm.load(Path(__file__).parent / "fixtures" / "slide_arm.xml", site="tool")
    assert arm.slides == (0, 1, 4)
    q = arm.q_home.copy()
    q[4] = arm.upper[4] + 0.05  # the slide 5 cm out
    assert C._excursion(arm, q[None]) == pytest.approx(0.05)
    assert C._excursion(arm, q[None], hinges_only=True) == 0.0
    q[3] = arm.upper[3] + 0.01  # and a hinge 0.01 rad out
    assert C._excursion(arm, q[None], hinges_only=True) == pytest.approx(0.01)


def test_the_stretched_suites_apply_to_a_robot_not_stretched_at_zero():
    """The Panda is not stretched at q = 0 (its elbow is offset and cannot straighten): the suites start from
    its farthest posture found (`arm.q_farthest`), every start is at full reach, and dls meets them."""
    arm = armik.Arm.load(Path(__file__).parent / "fixtures" / "panda.xml")
    assert np.linalg.norm(arm.forward(np.clip(np.zeros(arm.n), arm.lower, arm.upper)) - arm.base) < arm.max_reach - 0.01
    assert np.linalg.norm(arm.forward(arm.q_farthest) - arm.base) == pytest.approx(arm.max_reach, abs=1e-12)
    for suite in ("unreachable", "stretched"):
        tasks = C.make_tasks(arm, suite, 8, seed=0)
        assert len(tasks) == 8
        for t in tasks:
            start = t.q0 if suite == "stretched" else None
            if start is not None:
                assert np.linalg.norm(arm.forward(start) - arm.base) >= arm.max_reach * (1 - 1e-9)
            assert C.success(suite, arm, armik.solve(arm, t.target, q0=t.q0, method="dls"))


def test_the_pose_suite_asks_for_the_orientation_too():
    """pose: targets are a random posture's site position and orientation (reachable by construction); a
    success holds the orientation within 1e-3 rad, checked here from the returned posture's own forward
    kinematics; mink gets the same orientation through the same entry point."""
    human = armik.Arm.load("human")
    tasks = C.make_tasks(human, "pose", 12, seed=2)
    assert len(tasks) == 12 and all(t.orientation is not None and t.orientation.shape == (3, 3) for t in tasks)
    solves: list = []
    rows = C.compare(arms=["human"], suites=["pose"], methods=["mink", "dls", "sdls"], n=12, seed=2,
                     progress=False, solves=solves)
    assert [r["method"] for r in rows] == ["mink", "dls", "sdls"]
    assert all(r["success_rate"] >= 11 / 12 for r in rows[1:]), rows
    for s in solves:
        task, r = tasks[s.task], s.run.result
        np.testing.assert_array_equal(r.target, task.target)
        angle = np.arccos(np.clip((np.trace(human.site_rotation(r.q).T @ task.orientation) - 1) / 2, -1, 1))
        assert C.success("pose", human, r) == (angle <= 1e-3 + 1e-9 and np.linalg.norm(human.forward(r.q)
                                                                                      - task.target) <= 1e-4 + 1e-12
                                               and human.body_clearance(r.q, 1e-3) >= 0.0), (s.method, angle)
        assert r.orientation_error is not None
    assert all(C.solves_rows(solves)[i]["orientation_error_rad"] is not None for i in range(len(solves)))


def test_site_chooses_the_endpoint_of_an_arm_with_several(tmp_path):
    """A model with two hands needs a site: without it the error names them; with --site each hand is its own
    arm, its targets where that hand reaches (from forward kinematics of that site)."""
    path = str(Path(__file__).parent / "fixtures" / "two_arms.xml")
    with pytest.raises(armik.ArmikError, match="l_hand"):
        C.compare(arms=[path], suites=["reachable"], methods=["dls"], n=2, progress=False)
    for hand in ("l_hand", "r_hand"):
        solves: list = []
        out = tmp_path / f"{hand}.csv"
        C.compare(arms=[path], suites=["reachable"], methods=["dls"], n=3, progress=False, solves=solves, site=hand,
                  out=out)
        arm = armik.Arm.load(path, site=hand)
        expected = C.make_tasks(arm, "reachable", 3, seed=0)
        assert [s.run.result.target.tolist() for s in solves] == [t.target.tolist() for t in expected]
        assert json.loads(out.with_suffix(".json").read_text())["settings"]["site"] == hand
    import argparse

    assert C.add_arguments(argparse.ArgumentParser()).parse_args(["--site", "l_hand"]).site == "l_hand"


def test_minks_orientation_cost_is_for_the_pose_suite():
    """mink:orientation_cost=... is mink's option for pose targets: it is taken with the pose suite in the run
    and changes mink's pose solves, and left out of the position suites' (where solve would refuse it)."""
    kw = dict(arms=["human"], suites=["reachable", "pose"], n=4, seed=1, progress=False)
    base, heavy = [], []
    C.compare(methods=["mink"], solves=base, **kw)
    C.compare(methods=["mink:orientation_cost=5"], solves=heavy, **kw)
    same = [np.array_equal(a.run.result.q, b.run.result.q) for a, b in zip(base, heavy, strict=True)]
    suites = [s.suite for s in base]
    assert all(ok for ok, suite in zip(same, suites, strict=True) if suite == "reachable")
    assert not all(ok for ok, suite in zip(same, suites, strict=True) if suite == "pose")
