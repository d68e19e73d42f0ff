"""The benchmark runs on a small workload, writes its JSON, prints its table, and keeps what finished on
Ctrl-C. (No timing is asserted: only that the figures are there and plausible.)"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from armik import bench

SMALL = dict(n=4, repeats=1, batch=30, sim_repeats=1, record_steps=301, progress=False)


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    f = bench.run(methods=["dls", "sdls", "mink"], out=out, **SMALL)
    return f, out


def test_every_section_has_its_figures(figures):
    f, out = figures
    assert f["complete"] and not f["interrupted"]
    assert json.loads(out.read_text()) == json.loads(json.dumps(f, default=float))
    assert {"platform", "cpu_count"} <= set(f["machine"]) and {"mujoco", "numpy", "mink"} <= set(f["versions"])
    assert f["settings"]["n"] == 4 and f["settings"]["seed"] == 0
    assert [r["arm"] for r in f["floor"]] == ["planar", "human"]
    assert all(r["python_us"] > 0 for r in f["floor"])
    rows = {(r["arm"], r["method"]): r for r in f["methods"]}
    assert set(rows) == {(a, m) for a in ("planar", "human") for m in ("dls", "sdls", "mink")}
    for r in rows.values():
        assert 0 <= r["success_rate"] <= 1 and r["us_per_iter"] > 0 and r["median_us"] > 0
        assert r["p95_us"] >= r["median_us"] and r["x_floor"] > 0 and r["mink_over_armik"] > 0
    assert rows[("human", "mink")]["mink_over_armik"] == 1.0
    modes = [r["mode"] for r in f["simulate"] if r["arm"] == "human"]
    assert modes[0] == "simulate_reach" and all(r["x_real_time"] > 0 for r in f["simulate"])
    assert f["simulate"][0]["steps"] == 501
    assert f["record"][0]["steps"] == 301 and f["record"][0]["steps_per_s"] > 0
    assert [r["arm"] for r in f["solve_many"]] == ["planar", "human"]  # every arm of the run
    assert all(r["identical"] and r["one_over_loop"] > 0 and r["all_over_one"] > 0 for r in f["solve_many"])
    assert all(r["one_over_loop_best"] > 0 and r["all_over_one_best"] > 0 for r in f["solve_many"])
    tasks = {(r["method"], r["task"]): r for r in f["tasks"]}
    assert set(tasks) == set(bench.TASKS) and all(r["mink_over_armik"] > 0 for r in tasks.values())
    assert tasks[("mink", "pose")]["mink_over_armik"] == 1.0
    cons = {r["method"]: r for r in f["constraints"]}
    assert set(cons) == {"dls", "sdls"}
    assert all(r["cost"] > 0 and r["bare_us_per_iter"] > 0 and 0 <= r["bare_success_rate"] <= 1 for r in cons.values())
    assert all(r["solve_many_us_per_iter"] > 0 and r["bare_solve_many_us_per_iter"] > 0 for r in cons.values())
    assert all(r["floor_us"] > 0 and min(r["x_floor"], r["bare_x_floor"], r["solve_many_x_floor"],
                                         r["bare_solve_many_x_floor"]) > 0 for r in cons.values())
    assert f["pose_peer"] or "not run" in f["pose_peer_note"]
    muscles = {(r["arm"], r["mode"]): r for r in f["muscles"]}
    assert {m for a, m in muscles if a == "planar_muscles"} == {"simulate_reach", "simulate_reach, 100 Hz control",
                                                                 "muscles + physics (track)", "physics alone (mj_step)"}
    assert muscles[("planar_muscles", "simulate_reach, 100 Hz control")]["steps"] == 101
    for (arm, mode), r in muscles.items():  # no timing asserted (a shared machine): the rows' consistency
        assert r["x_real_time"] > 0 and r["muscles"] > 0 and r["status"] == "converged"
        physics = muscles[(arm, "physics alone (mj_step)")]
        assert r["x_physics"] == pytest.approx(r["wall_ms"] / physics["wall_ms"])
        assert r["x_real_time"] == pytest.approx(r["simulated_s"] / (r["wall_ms"] / 1e3))


def test_table_shows_every_section(figures):
    text = bench.format_table(figures[0])
    for heading in ("Floor", "IK on the same targets", "Tasks on the human arm", "Simulated reach", "Recording",
                    "solve_many", "Muscle-driven reach", "posture constraints"):
        assert heading in text
    assert "human   dls" in text and "INTERRUPTED" not in text


def test_interrupt_keeps_the_finished_sections(tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(bench, "simulate_speed", interrupted)
    out = tmp_path / "b.json"
    with pytest.raises(bench.BenchInterrupted) as info:
        bench.run(arms=["planar"], methods=["dls"], sections=["floor", "methods", "simulate"], out=out, **SMALL)
    assert isinstance(info.value, KeyboardInterrupt)
    from armik.compare import partial_path

    assert not out.exists()  # an interrupted run writes its partial file only
    kept = json.loads(partial_path(out).read_text())
    assert kept["interrupted"] and not kept["complete"]
    assert kept["finished"] == ["floor:planar", "methods:planar"]
    assert kept["floor"][0]["arm"] == "planar" and kept["methods"][0]["method"] == "dls"
    text = bench.format_table(info.value.figures)
    assert "INTERRUPTED" in text and "planar  dls" in text


def test_human_sections_without_the_human_arm_say_so():
    """solve_many runs on the arms asked for; the human arm's sections, asked without it, leave a note in
    the figures and the table instead of nothing."""
    f = bench.run(arms=["planar"], sections=["solve_many", "tasks", "constraints"], **SMALL)
    assert [r["arm"] for r in f["solve_many"]] == ["planar"] and f["solve_many"][0]["identical"]
    assert not f["tasks"] and not f["constraints"]
    assert f["notes"] == ["tasks, constraints: the human arm's section(s), not run: add --arm human"]
    text = bench.format_table(f)
    assert "planar" in text.split("solve_many:")[1] and "add --arm human" in text


def test_bad_arguments():
    with pytest.raises(bench.ArmikError, match="unknown method"):
        bench.run(methods=["newton"], **SMALL)
    with pytest.raises(bench.ArmikError, match="unknown section"):
        bench.run(sections=["floors"], **SMALL)
    with pytest.raises(bench.ArmikError, match="--robot no_such_robot.xml: no such MJCF file"):
        bench.run(robots=["no_such_robot.xml"], **SMALL)  # before any section runs


def test_script_runs(tmp_path):
    out = tmp_path / "s.json"
    script = Path(__file__).resolve().parent.parent / "scripts" / "bench.py"
    p = subprocess.run([sys.executable, str(script), "--arm", "planar", "--n", "3", "--repeats", "1", "--methods",
                        "dls", "--sections", "floor", "methods", "--out", str(out), "--no-progress"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "planar  dls" in p.stdout and json.loads(out.read_text())["complete"]
    p = subprocess.run([sys.executable, str(script), "--n", "-1", "--no-progress"], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 2 and "error" in p.stderr


def test_command_line_exit_code_when_interrupted(tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(bench, "simulate_speed", interrupted)
    out = tmp_path / "c.json"
    code = bench.main(["--arm", "planar", "--n", "2", "--repeats", "1", "--methods", "dls", "--sections", "floor",
                       "simulate", "--out", str(out), "--no-progress"])
    assert code == 130
    captured = capsys.readouterr()
    from armik.compare import partial_path

    assert "interrupted" in captured.err and str(partial_path(out)) in captured.err and "Floor" in captured.out
    assert json.loads(partial_path(out).read_text())["finished"] == ["floor:planar"]
