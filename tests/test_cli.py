"""The command line: the default reach, its output, exit codes and one-line errors."""

import subprocess
import warnings
import sys

import numpy as np
import pytest

import armik
import cli_cases
from armik.cli import default_target, main


def run(*args):
    return subprocess.run([sys.executable, "-m", "armik.cli", *args], capture_output=True, text=True, timeout=120)


def test_default_reach_is_the_lecture_example(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main([]) == 0
    assert (tmp_path / "reach.rrd").is_file()  # the default recording
    out = capsys.readouterr().out
    assert "converged" in out
    r = armik.solve(armik.Arm.load("planar"), (0.5, 0.5), q0=np.radians([10, 20, 30]), method="dls")
    for name, angle in zip(r.joint_names, np.degrees(r.q)):
        assert f"{angle:8.2f}" in out and name in out


def test_reach_options(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["reach", "--target", "0.3", "0.4", "--q0", "20", "40", "10", "--method", "sdls"]) == 0
    assert "sdls" in capsys.readouterr().out


def test_unconverged_exit_code_1(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["reach", "--target", "2", "2"]) == 1
    assert "unreachable" in capsys.readouterr().out


USAGE_ERRORS = [
    ("reach", "--method", "newton"),
    ("reach", "--target", "1", "2", "3", "4"),
    ("reach", "--target", "abc", "1"),
    ("reach", "--target", "nan", "1"),
    ("reach", "--q0", "10", "20"),
    ("reach", "--q0", "10", "-20", "30"),
    ("reach", "--arm", "octopus"),
    ("reach", "--arm", "/nonexistent/arm.xml"),
    ("reach", "--tol", "-1"),
    ("reach", "--max-iter", "0"),
    ("reach", "--duration", "0.5"),
    ("reach", "--simulate", "--max-iter", "50"),
    ("reach", "--arm", "human", "--orientation", "10", "20"),
    ("reach", "--arm", "human", "--orientation", "0", "0", "0", "0"),
]


@pytest.fixture(scope="module")
def usage_runs():
    """Every case of USAGE_ERRORS run by the command line, in one process (`cli_cases`)."""
    return {r.args: r for r in cli_cases.run(USAGE_ERRORS)}


@pytest.mark.parametrize("args", USAGE_ERRORS)
def test_usage_errors_one_line_exit_2(args, usage_runs):
    p = usage_runs[args]
    err = p.stderr.decode()
    assert p.returncode == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err


def test_a_usage_error_in_a_process_of_its_own_is_one_line_exit_2():
    p = run("reach", "--method", "newton")
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr, p.stderr


def test_models_lists_planar(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    assert "shoulder" in out and "-45.0" in out and f"max reach {armik.Arm.load('planar').max_reach:.3f}" in out
    assert "torque   -7.1 ..  12.2 N·m" in out  # the planar wrist: Delp et al. 1996's extension and flexion
    assert "de Leva 1996" in out


@pytest.mark.parametrize("sub", ["reach", "models", "view", "compare", "bench"])
def test_every_subcommand_has_help(sub):
    p = run(sub, "--help")
    assert p.returncode == 0 and "usage: armik" in p.stdout


def test_top_level_help_lists_every_command():
    p = run("--help")
    for sub in ("reach", "models", "view", "compare", "bench"):
        assert sub in p.stdout


@pytest.mark.parametrize("args", [
    ["reach", "--out", "/nonexistent/dir/reach.rrd"],
    ["reach", "--plot", "figure.txt"],
    ["compare", "--n", "2", "--suite", "lecture", "--out", "/nonexistent/dir/c.csv"],
    ["view", "missing.rrd"],
])
def test_output_errors_leave_nothing_behind(args, tmp_path):
    p = subprocess.run([sys.executable, "-m", "armik.cli", *args], cwd=tmp_path, capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
    assert list(tmp_path.iterdir()) == []  # no partial recording, table or figure


def test_unreadable_mjcf(tmp_path):
    bad = tmp_path / "arm.xml"
    bad.write_text("<mujoco><worldbody><body name='a'><joint type='hinge'/>")
    p = run("reach", "--arm", str(bad))
    assert p.returncode == 2 and "could not load MJCF" in p.stderr and "Traceback" not in p.stderr


def test_plot_without_matplotlib_says_how_to_install(monkeypatch, capsys, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now fails
    assert main(["reach", "--plot", "out.png", "--no-record"]) == 2
    err = capsys.readouterr().err
    assert 'pip install "armik[plot]"' in err
    assert not (tmp_path / "out.png").exists()


def test_reach_writes_recording_and_plot(tmp_path, capsys):
    pytest.importorskip("matplotlib", reason='drawing the figure needs matplotlib (pip install "armik[plot]")')
    rrd, png = tmp_path / "r.rrd", tmp_path / "r.png"
    assert main(["reach", "--out", str(rrd), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert rrd.is_file() and png.is_file() and f"armik view {rrd}" in out


def test_plot_needs_one_label_per_run(tmp_path):
    from armik.plot import plot_runs

    r = armik.solve(armik.Arm.load("planar"), (0.5, 0.5))
    with pytest.raises(armik.ArmikError, match="one entry per run: 2 runs, 1 labels"):
        plot_runs([r, r], tmp_path / "p.png", labels=["only one"])
    assert not (tmp_path / "p.png").exists()


def test_simulated_reach_summary(capsys, tmp_path):
    assert main(["reach", "--simulate", "--duration", "0.8", "--no-record"]) == 0
    out = capsys.readouterr().out
    assert "peak speed" in out and "peak torque" in out and "distance" in out


def test_a_muscle_driven_reach_shows_no_motor_limits(capsys):
    """The muscle arm has no motors: its summary says the muscles set the strength and shows no ±inf limits
    (the torque-driven arm's shows the subject's limits, the cited numbers)."""
    assert main(["reach", "--muscles", "--simulate", "--duration", "0.5", "--hold", "0", "--no-record"]) == 0
    out = capsys.readouterr().out
    assert "inf" not in out and "motors' limits" not in out and out.count("(muscles)") == 3
    assert "the muscles'" in out and "reserve" in out


def test_version_prints_the_package_version():
    import importlib.metadata

    p = run("--version")
    assert p.returncode == 0
    try:
        expected = importlib.metadata.version("armik")
    except importlib.metadata.PackageNotFoundError:
        expected = armik.__version__
    assert p.stdout.strip() == f"armik {expected}"


def test_site_is_used_for_bundled_arms(tmp_path, capsys):
    assert main(["reach", "--arm", "planar", "--site", "hand", "--no-record"]) == 0
    capsys.readouterr()
    p = run("reach", "--arm", "human", "--site", "elbow", "--no-record")
    assert p.returncode == 2 and "no site 'elbow'" in p.stderr and "sites: hand" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_a_reader_that_stops_early_loses_no_file_and_no_exit_code(tmp_path):
    """`armik reach ... | head -1`: with stdout closed before anything is printed, the CSV is still written
    and the exit code is the reach's (1: singular), not 0."""
    csv_path = tmp_path / "r.csv"
    p = subprocess.Popen([sys.executable, "-m", "armik.cli", "reach", "--target", "0.7", "0.7", "--method", "pinv",
                          "--csv", str(csv_path), "--no-record"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    p.stdout.close()  # the reader is gone before the first line
    _, err = p.communicate(timeout=300)
    assert p.returncode == 1, err
    assert csv_path.exists() and csv_path.read_text().count("\n") > 5
    assert "Traceback" not in err and "BrokenPipe" not in err


def test_max_iter_takes_the_ceiling_as_its_help_writes_it():
    """--max-iter's help says "at most 1e15": 1e15 is taken as a whole number; 2.5 is a usage error."""
    ok = subprocess.run([sys.executable, "-m", "armik.cli", "reach", "--max-iter", "1e15", "--no-record"],
                        capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run([sys.executable, "-m", "armik.cli", "reach", "--max-iter", "2.5", "--no-record"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "not a whole number" in bad.stderr


@pytest.mark.parametrize("args, says", [
    (["--duration", "0.5"], "--duration is for a simulated reach (--simulate)"),
    (["--hold", "0.1", "--substeps", "5"], "--hold, --substeps are for a simulated reach (--simulate)"),
    (["--controller", "pd"], "--controller is for a simulated reach"),
    (["--simulate", "--tol", "1e-3"], "--tol is for a single IK solve (without --simulate)"),
    (["--simulate", "--time-limit", "1"], "--time-limit is for a single IK solve"),
    (["--simulate", "--orientation", "0", "0", "0"], "--orientation is for a single IK solve"),
    (["--simulate", "--secondary", "posture"], "--secondary is for a single IK solve"),
])
def test_an_option_this_reach_would_not_read_is_refused(args, says, capsys):
    """An option that would be ignored (a simulation's without --simulate, a single solve's with it) is an error
    that names it, before any work."""
    assert main(["reach", "--no-record", *args]) == 2
    assert says in capsys.readouterr().err


def test_the_subject_of_a_reach_is_scaled_from_the_command_line(capsys):
    """--height, --mass, --sex and --side build the subject's arm: the segments printed by `armik models` are
    the API's for that subject, the reach is solved on it, and an arm they do not scale is a usage error."""
    subject = dict(height=1.62, mass=60.0, sex="female", side="left")
    assert main(["reach", "--arm", "human", "--height", "1.62", "--mass", "60", "--sex", "female", "--side", "left",
                 "--no-record"]) == 0
    out = capsys.readouterr().out
    target = [float(v) for v in out.split("\ntarget")[1].split("(")[1].split(")")[0].split(",")]
    subject_target, default = default_target(armik.Arm.load("human", **subject)), default_target(armik.Arm.load("human"))
    assert np.max(np.abs(subject_target - default)) > 0.05  # (so the comparison below tells the arms apart)
    np.testing.assert_allclose(target, subject_target, atol=1e-4)  # printed to 0.1 mm; the left arm's: y > 0
    assert main(["reach", "--arm", "examples/my_arm.xml", "--height", "1.6", "--no-record"]) == 2
    assert "options ['height'] apply to bundled models only" in capsys.readouterr().err
    assert main(["reach", "--side", "left", "--no-record"]) == 2  # the planar arm has no side
    assert "model 'planar' takes no option 'side'" in capsys.readouterr().err
    assert main(["reach", "--arm", "human_left", "--height", "1.6", "--no-record"]) == 0  # the variants scale too
    assert main(["reach", "--height", "175", "--no-record"]) == 2
    assert "1.75 for 175 cm" in capsys.readouterr().err


def _intrinsic_xyz_deg(R):
    """Euler angles (deg) with R = Rx(a) Ry(b) Rz(c): MJCF's euler with eulerseq "xyz" (axes moving with the
    frame), solved from R by hand (independent of MuJoCo's mju_euler2Quat, which the command uses)."""
    a, b, c = np.arctan2(-R[1, 2], R[2, 2]), np.arcsin(np.clip(R[0, 2], -1, 1)), np.arctan2(-R[0, 1], R[0, 0])
    return np.degrees([a, b, c])


@pytest.mark.parametrize("form", ["euler", "quaternion"])
def test_reach_to_a_pose_from_the_command_line(form, tmp_path, capsys):
    """--orientation: the pose of a random posture, given as MJCF Euler angles (deg) or a quaternion; the
    solve converges and the site's final rotation (read back from the CSV's joint angles) is the target's."""
    import mujoco

    human = armik.Arm.load("human")
    q = human.random_q(np.random.default_rng(7))
    t, R = human.forward(q), human.site_rotation(q)
    if form == "euler":
        given = _intrinsic_xyz_deg(R)
        a, b, c = np.radians(given)
        rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
        rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
        np.testing.assert_allclose(rx @ ry @ rz, R, atol=1e-12)  # the angles are R's
    else:
        given = np.empty(4)
        mujoco.mju_mat2Quat(given, R.reshape(-1))
        given = -3.0 * given  # the same rotation: normalised, and q and −q alike
    out = tmp_path / "pose.csv"
    args = ["reach", "--arm", "human", "--target", *map(str, t), "--orientation", *(f"{v:.12g}" for v in given),
            "--no-record", "--csv", str(out)]
    assert main(args) == 0
    assert "orientation" in capsys.readouterr().out
    import csv

    with out.open() as f:
        last = list(csv.DictReader(f))[-1]
    q_end = np.radians([float(last[f"{name}_deg"]) for name in human.joint_names])
    angle = np.arccos(np.clip((np.trace(human.site_rotation(q_end).T @ R) - 1) / 2, -1, 1))
    assert angle <= 1.1e-3 and np.linalg.norm(human.forward(q_end) - t) <= 1.1e-4
    target = np.empty(9)  # the table carries the target orientation: R's quaternion (either sign)
    mujoco.mju_quat2Mat(target, np.array([float(last[f"target_q{a}"]) for a in "wxyz"]))
    np.testing.assert_allclose(target.reshape(3, 3), R, atol=1e-9)


ELBOW_THAT_CANNOT_FOLD = """<mujoco model="stiff_elbow">
  <compiler angle="degree"/>
  <worldbody>
    <body name="upper">
      <joint name="shoulder" type="hinge" axis="0 0 1" range="-90 90"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.02"/>
      <body name="fore" pos="0.5 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1" range="0 60"/>
        <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.02"/>
        <site name="hand" pos="0.5 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_the_default_target_of_a_user_arm_is_one_it_can_reach(tmp_path):
    """A two-link arm whose elbow folds only to 60 deg reaches no nearer than 0.87 m of its shoulder: a
    default target at 60 % of its 1 m reach (the old rule) was out of reach. The default is the endpoint at
    the middle of the ranges, and `armik reach` with no target converges there."""
    from armik.cli import default_target

    path = tmp_path / "stiff_elbow.xml"
    path.write_text(ELBOW_THAT_CANNOT_FOLD)
    arm = armik.Arm.load(path)
    t = default_target(arm)
    np.testing.assert_allclose(t, arm.forward(np.radians([0.0, 30.0]))[:2], atol=1e-12)
    assert np.linalg.norm(t - arm.base[:2]) > 0.866  # out of the hole the elbow leaves
    p = run("reach", "--arm", str(path), "--no-record")
    assert p.returncode == 0 and "converged" in p.stdout, p.stdout + p.stderr


UNLIMITED_YAW_PITCH = """<mujoco model="yaw_pitch">
  <worldbody>
    <body name="l1" pos="0 0 1">
      <joint name="yaw" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
      <body name="l2" pos="0.3 0 0">
        <joint name="pitch" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
        <site name="tip" pos="0.3 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_the_default_target_of_an_unlimited_arm_is_one_it_can_reach(tmp_path):
    """Yaw then pitch, no ranges: the middle of the ranges is the start, and the old fallback (60 % of the reach
    toward the home endpoint, 0.36 m out) lies inside the circle the pitch link sweeps, 0.24 m from anything
    the arm reaches: `armik reach` ended unreachable (and warned of inf − inf). The default is now the endpoint
    of a posture, and the reach converges there."""
    path = tmp_path / "yaw_pitch.xml"
    path.write_text(UNLIMITED_YAW_PITCH)
    arm = armik.Arm.load(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        t = default_target(arm)
    r_sq = np.sum((t[:2] - arm.base[:2]) ** 2)  # on the torus the tip sweeps: (ρ − 0.3)² + (z − 1)² = 0.3²
    assert (np.sqrt(r_sq) - 0.3) ** 2 + (t[2] - 1.0) ** 2 == pytest.approx(0.09, abs=1e-12)
    assert np.linalg.norm(t - arm.forward(arm.q_home)) >= 0.1 * arm.max_reach
    p = run("reach", "--arm", str(path), "--no-record")
    assert p.returncode == 0 and "converged" in p.stdout and "Warning" not in p.stderr, p.stdout + p.stderr


@pytest.mark.parametrize("args, says", [
    (["reach", "--foo"], "armik reach: error: unrecognized arguments: --foo (see armik reach --help)"),
    (["models", "planar"], "(see armik models --help)"),
    (["compare", "--tol", "0"], "--tol must be positive"),
    (["compare", "--max-iter", "0"], "--max-iter must be a whole number >= 1"),
])
def test_a_usage_error_points_to_the_help_that_lists_the_options(args, says, capsys):
    """An unknown option after a sub-command is named by that sub-command (whose --help lists its options, not
    the top level's); compare's --tol and --max-iter are checked before its suites are built (one line, no bar)."""
    try:
        code = main(args)
    except SystemExit as exit_:  # argparse's errors exit; armik's return the code
        code = exit_.code
    assert code == 2
    err = capsys.readouterr().err
    assert says in err and len(err.strip().splitlines()) == 1, err
