"""Issue 19: budgets (history, time_limit, a simulation's memory), one input checker, safe outputs, and the
command line's usage errors (one line, exit 2, before any work)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import armik
import cli_cases
from armik import ArmikError, Status
from armik import files
from armik.budget import MEMORY_BUDGET, simulation_bytes

ROOT = Path(__file__).resolve().parent.parent


def cli(*args: str | bytes, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "armik.cli", *args], capture_output=True, timeout=timeout,
                          cwd=ROOT)


def one_line_exit_2(p: subprocess.CompletedProcess) -> str:
    err = p.stderr.decode(errors="replace")
    assert p.returncode == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err


# --- budgets ---------------------------------------------------------------------------------

@pytest.mark.parametrize("fast", [True, False])
def test_huge_step_budget_costs_only_the_steps_taken(planar, fast):
    armik.solve(planar, (0.3, 0.4), fast=fast)  # compiled and warm
    tracemalloc.start()
    t0 = time.perf_counter()
    r = armik.solve(planar, (0.3, 0.4), max_iter=10**9, fast=fast)
    elapsed = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert r.status is Status.CONVERGED and r.iterations < 50
    assert peak < 50e6 and elapsed < 5.0
    assert len(r.history) == r.iterations + 1


@pytest.mark.parametrize("max_iter", [2**62, 2**64, 10**16])
def test_absurd_step_budgets_are_clear_errors(planar, max_iter):
    with pytest.raises(ArmikError, match="max_iter must be at most"):
        armik.solve(planar, (0.3, 0.4), max_iter=max_iter)


@pytest.mark.parametrize("fast", [True, False])
def test_time_limit_stops_a_long_solve_with_an_honest_status(planar, fast):
    # a target beyond reach approached by 1e-7 rad steps with the stall test off: it would run for ages
    slow = dict(max_iter=10**12, step_cap=1e-7, stall_rtol=0.0, stall_qtol=0.0, restarts=0)
    armik.solve(planar, (0.5, 0.5), max_iter=3, fast=fast)
    t0 = time.perf_counter()
    r = armik.solve(planar, (0.5, 0.5), time_limit=0.5, fast=fast, **slow)
    elapsed = time.perf_counter() - t0
    assert r.status is Status.TIME_LIMIT
    assert 0.5 <= elapsed < 1.5
    assert r.iterations > 0 and r.error == pytest.approx(float(np.min(r.history.distance)))
    assert np.allclose(r.q, r.history.q[-1])


def test_time_limit_is_per_solve_in_a_batch_and_absent_by_default(planar):
    rs = armik.solve_many(planar, [(0.3, 0.4), (0.2, 0.5)], time_limit=5.0)
    assert [r.status for r in rs] == [Status.CONVERGED] * 2
    assert Status.TIME_LIMIT.code == len(Status) - 1  # one home: STATUSES[code]


@pytest.mark.parametrize("value", [0, -1.0, float("nan"), float("inf"), "1", True, 1j])
def test_bad_time_limits_are_clear_errors(planar, value):
    with pytest.raises(ArmikError, match="time_limit"):
        armik.solve(planar, (0.3, 0.4), time_limit=value)


def test_mink_refuses_time_limit(planar):
    with pytest.raises(ArmikError, match="time_limit apply to armik's methods"):
        armik.solve(planar, (0.3, 0.4), method="mink", time_limit=1.0)


def test_simulation_memory_is_estimated_and_refused_before_any_work(planar):
    t0 = time.perf_counter()
    with pytest.raises(ArmikError, match=r"500,000,151 steps and needs about \d\d\d GiB .* budget of 2 GiB"):
        armik.simulate_reach(planar, (0.3, 0.4), duration=1e6)
    assert time.perf_counter() - t0 < 1.0
    steps, need = simulation_bytes(planar, 1.0, None, 0.3)
    assert steps == 651 and 0 < need < MEMORY_BUDGET


def test_cli_long_simulation_exits_2_at_once_with_the_estimate():
    t0 = time.perf_counter()
    p = cli("reach", "--simulate", "--duration", "100000", "--no-record")
    err = one_line_exit_2(p)
    assert "50,000,151 steps" in err and "GiB" in err and time.perf_counter() - t0 < 30  # mostly start-up


def test_cli_huge_max_iter_is_no_traceback():
    p = cli("reach", "--max-iter", "1000000000", "--no-record")
    assert p.returncode == 0, p.stderr.decode()
    assert b"converged" in p.stdout


# --- one input checker -----------------------------------------------------------------------

BAD_NUMBERS = [np.array([0.5 + 1j, 0.3]), (0.5 + 1j, 0.3), (True, False), np.array([0.3, 0.2], dtype=object),
               ["0.3", "0.2"]]


@pytest.mark.parametrize("target", BAD_NUMBERS)
def test_targets_must_be_real_numbers(planar, target):
    with pytest.raises(ArmikError, match="target must be"):
        armik.solve(planar, target)


@pytest.mark.parametrize("q0", [np.array([0.1 + 1j, 0.2, 0.3]), [True, False, True],
                                np.array([0.1, 0.2, 0.3], dtype=object)])
def test_starts_must_be_real_numbers(planar, q0):
    with pytest.raises(ArmikError, match="q0 must be"):
        armik.solve(planar, (0.3, 0.4), q0=q0)
    with pytest.raises(ArmikError, match="q must be"):
        armik.velocity_ik(planar, q0, (0.0, 1.0))
    with pytest.raises(ArmikError, match="q must be"):
        armik.inverse_dynamics(planar, q0)


@pytest.mark.parametrize("v", [(0, 0, 1), (0,), (0, 1j), (True, False), np.array([0, 1], dtype=object)])
def test_velocities_must_be_task_dims_real_numbers(planar, v):
    with pytest.raises(ArmikError, match="endpoint_velocity must be"):
        armik.velocity_ik(planar, planar.q_home, v)


@pytest.mark.parametrize("target", [(), [], np.array([])])
def test_empty_target_is_a_clear_error(planar, target):
    with pytest.raises(ArmikError, match="target must have"):
        armik.solve(planar, target)


@pytest.mark.parametrize("kw", [{"max_iter": 0}, {"tol": -1}, {"restarts": -1}, {"time_limit": 0}])
def test_simulate_reach_checks_the_ik_options_as_solve_does(planar, kw):
    with pytest.raises(ArmikError, match=next(iter(kw))):
        armik.simulate_reach(planar, (0.3, 0.4), **kw)
    with pytest.raises(ArmikError, match=next(iter(kw))):
        armik.solve(planar, (0.3, 0.4), **kw)


def test_result_owns_a_copy_of_q0(planar):
    q0 = np.array([0.1, 0.2, 0.3])
    r = armik.solve(planar, (0.3, 0.4), q0=q0)
    q0[:] = 9.0
    assert np.allclose(r.q0, [0.1, 0.2, 0.3])
    Q0 = np.array([[0.1, 0.2, 0.3]] * 2)
    rs = armik.solve_many(planar, [(0.3, 0.4)] * 2, q0=Q0)
    Q0[:] = 9.0
    assert all(np.allclose(r.q0, [0.1, 0.2, 0.3]) for r in rs)


def test_a_bad_row_deep_in_a_batch_is_named_before_any_work(planar):
    seen = []
    T = np.tile([0.3, 0.4], (600, 1))
    T[517] = (np.nan, 0.0)
    with pytest.raises(ArmikError, match="target row 517"):
        armik.solve_many(planar, T, workers=2, on_result=lambda i, r: seen.append(i))
    Q = np.tile(planar.q_home, (600, 1))
    Q[333, 0] = 1e3
    with pytest.raises(ArmikError, match="q0 row 333"):
        armik.solve_many(planar, np.tile([0.3, 0.4], (600, 1)), q0=Q, on_result=lambda i, r: seen.append(i))
    assert seen == []


# --- record and output paths -----------------------------------------------------------------

@pytest.fixture(scope="module")
def result(planar):
    return armik.solve(planar, (0.3, 0.4))


@pytest.mark.parametrize("path, match", [
    ("a" * 256 + ".rrd", "too long"), (b"x.rrd", "path given as text"), ("\udcff.rrd", "not valid UTF-8"),
    ("missing_dir/x.rrd", "does not exist"), (".", "directory")])
def test_record_refuses_bad_paths(tmp_path, result, path, match):
    p = path if isinstance(path, bytes) else str(tmp_path / path)
    with pytest.raises(ArmikError, match=match):
        armik.record([result], p)
    assert not (tmp_path / "missing_dir").exists()


def test_record_refuses_a_run_without_a_history(tmp_path):
    class NoHistory:
        method, arm, status = "dls", "planar", Status.CONVERGED

    with pytest.raises(ArmikError, match="neither an IK result"):
        armik.record([NoHistory()], tmp_path / "x.rrd")


def test_a_fifo_is_refused_and_a_symlink_keeps_its_link(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    with pytest.raises(ArmikError, match="not a regular file"):
        files.output_path(fifo, "the table")
    real, link = tmp_path / "real.csv", tmp_path / "link.csv"
    real.write_text("old")
    link.symlink_to(real)
    files.write_text(files.output_path(link, "the table"), "new")
    assert link.is_symlink() and real.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "pipe.csv", "real.csv"]  # no temp left


@pytest.mark.skipif(os.geteuid() != 0, reason="making a device node needs root")
@pytest.mark.parametrize("what", ["reach", "table"])
def test_a_character_device_is_written_in_place_never_replaced(tmp_path, what):
    # a private twin of /dev/null (same major, minor) in tmp_path: the host's /dev is never touched
    dev = tmp_path / ("null.rrd" if what == "reach" else "null.csv")
    os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    if what == "reach":
        p = cli("reach", "--out", str(dev))
        assert p.returncode == 0, p.stderr.decode()
    else:
        files.write_text(files.output_path(dev, "the table"), "x,y\n1,2\n")
    assert stat.S_ISCHR(os.stat(dev).st_mode) and os.major(os.stat(dev).st_rdev) == 1
    assert [p.name for p in tmp_path.iterdir()] == [dev.name]


# --- the command line: one line, exit 2, before any work ---------------------------------------

MISTAKES = [
    ("reach", "--out", "a" * 300 + ".rrd"),
    ("reach", "--out", "/tmp/" + "d/" * 2500 + "x.rrd"),
    ("reach", "--out", b"/tmp/\xff\xfe.rrd"),
    ("reach", "--csv", "/nonexistent/t.csv"),
    ("compare", "--seed", "-1", "--n", "1"),
    ("compare", "--n", "1", "--record", "/nonexistent/x.rrd"),
    ("compare", "--n", "1", "--out", "/nonexistent/c.csv"),
    ("bench", "--out", "/nonexistent/b.json"),
    ("bench", "--seed", "-1"),
]


@pytest.fixture(scope="module")
def mistake_runs():
    """Every case of MISTAKES run by the command line, in one process (`cli_cases`)."""
    return {r.args: r for r in cli_cases.run(MISTAKES, cwd=ROOT)}


@pytest.mark.parametrize("args", MISTAKES)
def test_cli_user_mistakes_are_one_line_and_exit_2(args, mistake_runs):
    p = mistake_runs[args]
    one_line_exit_2(p)
    assert p.seconds < 30  # start-up only: no work was done
    assert not Path("/nonexistent").exists()


def test_a_user_mistake_in_a_process_of_its_own_is_one_line_and_exit_2():
    one_line_exit_2(cli("reach", "--out", b"/tmp/\xff\xfe.rrd"))


def test_ctrl_c_at_any_moment_exits_130(monkeypatch, capsys):
    import armik.cli as cli_module

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    for where in ("build_parser", "cmd_reach"):
        with monkeypatch.context() as m:
            m.setattr(cli_module, where, interrupted)
            if where == "cmd_reach":
                parser = cli_module.build_parser
                m.setattr(cli_module, "build_parser", lambda: _with_func(parser(), interrupted))
            assert cli_module.main(["reach", "--no-record"]) == 130
    assert "interrupted" in capsys.readouterr().err


def _with_func(parser, func):
    parser._subparsers._group_actions[0].choices["reach"].set_defaults(func=func)
    return parser


def test_time_limit_on_the_command_line():
    p = cli("reach", "--time-limit", "0", "--no-record")
    assert "time_limit must be positive" in one_line_exit_2(p)
    p = cli("reach", "--time-limit", "5", "--no-record")
    assert p.returncode == 0 and b"converged" in p.stdout


# --- outputs of several files: replaced as a set, one run at a time ------------------------------

def test_an_interrupted_run_never_replaces_the_complete_json_of_an_unsuffixed_out(tmp_path):
    from armik.compare import json_path, write_outputs

    out = tmp_path / "results"
    settings = {"suites": [], "arms": []}
    write_outputs([], out, settings, complete=True)
    complete = json_path(out).read_text()
    assert json_path(out) == tmp_path / "results.json"
    csv_part, json_part = write_outputs([], out, settings, complete=False)
    assert (csv_part.name, json_part.name) == ("results.partial", "results.partial.json")
    assert json_path(out).read_text() == complete


def test_a_json_out_is_refused_before_any_work(tmp_path):
    err = one_line_exit_2(cli("compare", "--n", "1", "--out", str(tmp_path / "x.json")))
    assert "give a .csv name" in err and list(tmp_path.iterdir()) == []


def test_a_second_run_on_the_same_out_is_refused(tmp_path):
    out = tmp_path / "c.csv"
    with files.exclusive(out):
        with pytest.raises(ArmikError, match="another run is writing"):
            with files.exclusive(out):
                pass
        err = one_line_exit_2(cli("compare", "--n", "1", "--suite", "lecture", "--out", str(out)))
        assert "another run is writing" in err
    assert list(tmp_path.iterdir()) == []  # the lock file goes with the run
    with files.exclusive(out):  # free again
        pass


def _dev_copy(folder: Path) -> Path:
    """A copy of the device nodes a Python process needs, to bind-mount over /dev in a private namespace."""
    dev = folder / "dev"
    dev.mkdir()
    for name, minor in (("null", 3), ("zero", 5), ("full", 7), ("random", 8), ("urandom", 9)):
        os.mknod(dev / name, 0o666 | stat.S_IFCHR, os.makedev(1, minor))
    (dev / "fd").symlink_to("/proc/self/fd")
    (dev / "shm").mkdir()
    return dev


@pytest.mark.skipif(os.geteuid() != 0 or not Path("/usr/bin/unshare").exists(),
                    reason="needs root and unshare for a private mount namespace")
@pytest.mark.parametrize("device", ["null", "full"])
def test_reach_out_dev_null_in_a_private_namespace_leaves_a_device(tmp_path, device):
    # /dev in a private mount namespace is a bind-mounted copy: the host's /dev is never touched
    dev = _dev_copy(tmp_path)
    script = (f"mount --make-rprivate / && mount --bind {dev} /dev && "
              f"{sys.executable} -m armik.cli reach --out /dev/{device}; echo rc=$?; stat -c %F /dev/{device}")
    p = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, timeout=300,
                       cwd=ROOT)
    assert "character special file" in p.stdout.splitlines()[-1], p.stdout + p.stderr
    assert stat.S_ISCHR(os.stat(dev / device).st_mode)
    assert sorted(x.name for x in dev.iterdir()) == ["fd", "full", "null", "random", "shm", "urandom", "zero"]
    csv = subprocess.run(["unshare", "-m", "sh", "-c", script.replace("--out", "--no-record --csv")],
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert "character special file" in csv.stdout.splitlines()[-1] and "Traceback" not in csv.stderr
    assert int(csv.stdout.split("rc=")[1].split()[0]) == (0 if device == "null" else 2), csv.stdout + csv.stderr
    rc = int(p.stdout.split("rc=")[1].split()[0])
    assert rc == 0 if device == "null" else rc == 2, p.stdout + p.stderr  # /dev/full: ENOSPC, one line
    assert "Traceback" not in p.stderr


def test_a_killed_caller_leaves_no_process_behind(tmp_path):
    code = ("import sys, numpy as np, armik\n"
            "arm = armik.Arm.load('planar')\n"
            "print('started', flush=True)\n"
            "armik.solve_many(arm, np.tile([0.3, 0.4], (10**6, 1)), workers=2)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, cwd=ROOT)
    assert proc.stdout is not None and proc.stdout.readline().strip() == b"started"
    time.sleep(1.0)  # mid-batch

    def children(pid: int) -> set[int]:
        out = set()
        for d in Path("/proc").iterdir():
            try:
                if d.name.isdigit() and int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.add(int(d.name))
            except (OSError, IndexError, ValueError):
                continue
        return out

    kids = children(proc.pid)
    proc.kill()
    proc.wait(timeout=30)
    time.sleep(0.5)
    alive = [k for k in kids if Path(f"/proc/{k}").exists()]
    assert alive == [], f"processes outlived their caller: {alive}"
    assert kids == set()  # solve_many runs on threads: there is no worker process at all


@pytest.mark.skipif(os.geteuid() != 0, reason="making a device node needs root")
@pytest.mark.parametrize("command", ["compare", "bench"])
def test_compare_and_bench_refuse_a_device_out(tmp_path, command):
    dev = tmp_path / "null"
    os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    assert "is a device" in one_line_exit_2(cli(command, "--out", str(dev)))
    assert [p.name for p in tmp_path.iterdir()] == ["null"] and stat.S_ISCHR(os.stat(dev).st_mode)


@pytest.mark.parametrize("dt", [5e-324, 1e-300])
def test_a_vanishing_dt_is_refused_before_any_work(planar, dt):
    with pytest.raises(ArmikError, match="give a larger dt"):
        armik.simulate_reach(planar, (0.3, 0.4), duration=0.02, dt=dt)


@pytest.mark.parametrize("name, good, bad", [("limits", False, 0.0), ("max_iter", 1, True), ("tol", 1, 1 + 0j),
                                             ("fast", True, 1), ("damping", 1, True)])
def test_a_checked_value_does_not_pass_a_look_alike_of_another_type(planar, name, good, bad):
    # the options cache once returned the record of `good` for an equal `bad` (0.0 == False, hash alike)
    armik.solve(planar, (0.3, 0.4), **{name: good})
    with pytest.raises(ArmikError, match=name):
        armik.solve(planar, (0.3, 0.4), **{name: bad})


def test_ctrl_c_while_the_command_line_loads_exits_130():
    """SIGINT a fresh `armik` process early, while the package still loads (or just after): 130, no traceback."""
    import shutil
    import signal
    import subprocess
    import sys

    exe = shutil.which("armik") or str(Path(sys.executable).parent / "armik")
    if not Path(exe).exists():
        pytest.skip("the armik console script is not installed here")
    t0 = time.perf_counter()  # the interpreter's own start-up (longer on a loaded machine) comes first
    subprocess.run([sys.executable, "-c", "import re"], check=True)
    startup = time.perf_counter() - t0
    for delay in (startup + 0.05, startup + 0.3):
        p = subprocess.Popen([exe, "reach", "--no-record"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=120)
        assert p.returncode == 130, (delay, p.returncode, err[-500:])
        # no KeyboardInterrupt traceback from armik (a helper process the import started may still
        # complain on its own that the pipe closed under it)
        assert "KeyboardInterrupt" not in err and "interrupted" in err, err[-500:]


def _interrupt_physics_after(monkeypatch, steps: int) -> None:
    """Ctrl-C (KeyboardInterrupt) at the `steps`-th physics step of the next simulation."""
    import mujoco

    real, count = mujoco.mj_step2, [0]

    def step2(m, d):
        count[0] += 1
        if count[0] == steps:
            raise KeyboardInterrupt
        real(m, d)

    monkeypatch.setattr(mujoco, "mj_step2", step2)


def test_ctrl_c_keeps_the_part_simulated(monkeypatch):
    arm = armik.Arm.load("planar")
    target = arm.forward(arm.q_home)[:2] + [0.1, 0.05]
    whole = armik.simulate_reach(arm, target, duration=0.5, hold=0.1)
    _interrupt_physics_after(monkeypatch, 200)
    with pytest.raises(armik.errors.SimulationInterrupted) as stop:
        armik.simulate_reach(arm, target, duration=0.5, hold=0.1)
    part = stop.value.result
    assert stop.value.steps == len(part.time) == 199 and stop.value.total == len(whole.time)
    for name in ("time", "q", "qvel", "endpoint", "torque", "distance", "q_desired"):
        np.testing.assert_array_equal(getattr(part, name), getattr(whole, name)[:199])


def test_ctrl_c_on_the_command_line_reports_and_records_the_part(monkeypatch, tmp_path, capsys):
    import armik.cli as cli_module

    _interrupt_physics_after(monkeypatch, 300)
    out = tmp_path / "part.rrd"
    assert cli_module.main(["reach", "--simulate", "--out", str(out)]) == 130
    printed = capsys.readouterr().out
    assert "interrupted after 299 of" in printed and "status" in printed and out.is_file()


def test_a_long_simulation_shows_a_progress_bar(capsys):
    arm = armik.Arm.load("planar")
    armik.simulate_reach(arm, arm.forward(arm.q_home)[:2] + [0.1, 0.05], duration=0.5, progress=True)
    assert "simulate_reach" in capsys.readouterr().err
