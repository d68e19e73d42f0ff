"""The README's commands run as written: the quick start matches CI, every example command works."""

import importlib.util
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def bash_blocks() -> list[str]:
    return re.findall(r"```bash\n(.*?)```", README, flags=re.S)


def test_quick_start_is_two_commands_and_ci_runs_the_test_one():
    section = README.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    commands = [b.strip() for b in re.findall(r"```bash\n(.*?)```", section, flags=re.S)]
    assert len(commands) == 2 and all("\n" not in c for c in commands), commands
    setup_and_run, tests = commands
    assert setup_and_run.startswith("pip install") and "armik reach" in setup_and_run
    assert tests.startswith("pip install") and "pytest" in tests
    assert tests in (ROOT / ".ci" / "run").read_text()


def example_commands() -> list[str]:
    lines = []
    for block in bash_blocks()[2:]:  # after the quick start
        lines += [ln.strip() for ln in block.splitlines() if ln.strip() and not ln.startswith("#")]
    return lines


@pytest.mark.parametrize("command", example_commands())
def test_example_command_runs(command, tmp_path):
    argv = shlex.split(command)
    if argv[0] == "armik":
        argv = [sys.executable, "-m", "armik.cli", *argv[1:]]
    elif argv[0] == "python":
        argv = [sys.executable, str(ROOT / argv[1]), *argv[2:]]
    else:
        pytest.fail(f"README example {command!r} is neither an armik nor a python command")
    if "view" in argv:
        pytest.skip("armik view opens a window")
    p = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert p.returncode in (0, 1), p.stderr  # 1: a reach that ended unconverged, as documented
    assert "Traceback" not in p.stderr


def test_examples_are_documented():
    assert len(example_commands()) >= 5


def test_python_tour_runs(tmp_path, monkeypatch):
    import armik

    if importlib.util.find_spec("armik.batch") is None:
        pytest.skip("solve_many is not in this checkout yet")
    (code,) = re.findall(r"```python\n(.*?)```", README, flags=re.S)[:1]
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "compare.rrd").is_file()
