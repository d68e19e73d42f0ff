"""The README's commands run as written: the quick start matches CI, every example command exits 0, the
README stays short (at most 200 lines) and every relative link in it and in docs/ resolves."""

import contextlib
import importlib.util
import io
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


# Run a command as on a plain `pip install .`: the optional extras (matplotlib, pandas) cannot be imported.
PLAIN = ("import runpy, sys; sys.modules.update(matplotlib=None, pandas=None); kind, target, *rest = sys.argv[1:]; "
         "sys.argv = [target, *rest]; "
         "runpy.run_module(target, run_name='__main__') if kind == 'module' else runpy.run_path(target, run_name='__main__')")


@pytest.mark.parametrize("plain", [False, True], ids=["with extras", "plain install"])
@pytest.mark.parametrize("command", example_commands())
def test_example_command_runs(command, plain, tmp_path):
    argv = shlex.split(command)
    if argv[0] == "armik":
        argv = ["-m", "armik.cli", *argv[1:]]
    elif argv[0] == "python":
        argv = [str(ROOT / argv[1]), *argv[2:]]
    else:
        pytest.fail(f"README example {command!r} is neither an armik nor a python command")
    assert "view" not in argv[2:3], "an `armik view` example would wait for its window: keep it out of the blocks"
    # A path of this repository (examples/my_arm.xml) is given absolute: the command runs in an empty directory.
    argv = [str(ROOT / a) if "/" in a and (ROOT / a).exists() else a for a in argv]
    if plain:
        argv = [sys.executable, "-c", PLAIN, *(["module", *argv[1:]] if argv[0] == "-m" else ["script", *argv])]
    else:
        argv = [sys.executable, *argv]
    p = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr
    assert "Traceback" not in p.stderr
    if plain and "lecture_examples" in command:  # the extras really were missing, and it said so
        assert 'plots skipped: they need matplotlib (pip install "armik[plot]")' in p.stdout


def test_examples_are_documented():
    assert len(example_commands()) >= 5


def test_python_tour_runs(tmp_path, monkeypatch):
    import armik

    if importlib.util.find_spec("armik.batch") is None:
        pytest.skip("solve_many is not in this checkout yet")
    (code,) = re.findall(r"```python\n(.*?)```", README, flags=re.S)[:1]
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "compare.rrd").is_file() and (tmp_path / "reach.csv").is_file()
    printed = out.getvalue()
    for expected in printed_outputs(code):  # the outputs the README shows are what the code prints
        assert expected in printed, f"the README shows {expected!r}; the code printed:\n{printed}"


def printed_outputs(code: str) -> list[str]:
    """What the tour says its prints print: a print's trailing comment (its parts around "...", before a
    ": " remark; a comment ending in ":" only introduces) and the comment lines under it (a table)."""
    out, after_print = [], False
    for line in code.splitlines():
        if line.startswith("print(") and "  # " in line:
            comment = line.split("  # ", 1)[1]
            if not comment.endswith(":"):  # "...:" introduces the output on the comment lines below
                parts = comment.split(": ", 1)[0].split("...")
                out += [part.strip(" ,") for part in parts if part.strip(" ,")]
            after_print = True
        elif line.startswith("# ") and after_print:
            out.append(line[2:].strip())
        else:
            after_print = False
    return out


MAX_README_LINES = 200


def test_readme_is_short():
    n = len(README.splitlines())
    assert n <= MAX_README_LINES, f"README.md has {n} lines; move detail to docs/ (at most {MAX_README_LINES})"


def anchors(markdown: str) -> set[str]:
    """GitHub's anchors of a Markdown file's headings: lower case, punctuation dropped, spaces to dashes."""
    out = set()
    for title in re.findall(r"^#+ (.+)$", markdown, flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")
        out.add(slug)
    return out


DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("doc", DOCUMENTS, ids=[d.relative_to(ROOT).as_posix() for d in DOCUMENTS])
def test_relative_links_resolve(doc):
    text = doc.read_text()
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    assert links or doc.name != "README.md"
    for link in links:
        if re.match(r"[a-z]+:", link):  # http:, https:, mailto: are not checked here
            continue
        target, _, anchor = link.partition("#")
        path = (doc.parent / target).resolve() if target else doc
        assert path.exists(), f"{doc.name}: the link {link!r} points to nothing"
        assert ROOT in path.parents or path == ROOT, f"{doc.name}: {link!r} leaves the repository"
        if anchor and path.suffix == ".md":
            assert anchor in anchors(path.read_text()), f"{doc.name}: no heading #{anchor} in {path.name}"


def test_docs_are_linked_from_the_readme():
    for doc in DOCUMENTS[1:]:
        assert f"docs/{doc.name}" in README or any(doc.name in d.read_text() for d in DOCUMENTS if d != doc), \
            f"docs/{doc.name} is linked from nowhere"
