"""The command line: the default reach, its output, exit codes and one-line errors."""

import subprocess
import sys

import numpy as np
import pytest

import armik
from armik.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "armik.cli", *args], capture_output=True, text=True, timeout=120)


def test_default_reach_is_the_lecture_example(capsys):
    assert main([]) == 0
    out = capsys.readouterr().out
    assert "converged" in out
    r = armik.solve(armik.Arm.load("planar"), (0.5, 0.5), q0=np.radians([10, 20, 30]), method="dls")
    for name, angle in zip(r.joint_names, np.degrees(r.q)):
        assert f"{angle:8.2f}" in out and name in out


def test_reach_options(capsys):
    assert main(["reach", "--target", "0.3", "0.4", "--q0", "20", "40", "10", "--method", "sdls"]) == 0
    assert "sdls" in capsys.readouterr().out


def test_unconverged_exit_code_1(capsys):
    assert main(["reach", "--target", "2", "2"]) == 1
    assert "unreachable" in capsys.readouterr().out


@pytest.mark.parametrize("args", [
    ["reach", "--method", "newton"],
    ["reach", "--target", "1", "2", "3", "4"],
    ["reach", "--target", "abc", "1"],
    ["reach", "--target", "nan", "1"],
    ["reach", "--q0", "10", "20"],
    ["reach", "--q0", "10", "-20", "30"],
    ["reach", "--arm", "octopus"],
    ["reach", "--arm", "/nonexistent/arm.xml"],
    ["reach", "--tol", "-1"],
    ["reach", "--max-iter", "0"],
])
def test_usage_errors_one_line_exit_2(args):
    p = run(*args)
    assert p.returncode == 2, p.stderr
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr


def test_models_lists_planar(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    assert "shoulder" in out and "-45.0" in out and "max reach 0.770" in out
