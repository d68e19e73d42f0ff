"""Long batches keep what they finished: Ctrl-C (SIGINT) in the middle of `armik compare`,
`scripts/compare_mink.py`, `solve_many` (and `armik bench` once it exists).

Each run is a real subprocess; SIGINT is sent once the first rows are on disk (or results are
reported). Afterwards: the process exits non-zero and says it was interrupted; the CSV and JSON
are valid and hold exactly the finished rows (the JSON marked incomplete); a recording, where
one is written, is readable; no temporary files are left; and an output file that existed
before is not silently lost to the failed run.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from armik.compare import partial_path, COLUMNS

ROOT = Path(__file__).resolve().parent.parent
SENTINEL_CSV = "arm,suite,method\nprecious,results,from-last-week\n"
SENTINEL_JSON = '{"precious": "results from last week"}\n'
# Enough work that the run is still going when the first rows are written: mink leads every suite.
# 12 rows of 800 solves; a mink row takes a second or more, the whole run several seconds.
COMPARE_ARGS = ["--arm", "planar", "--suite", "reachable", "unreachable", "stretched", "--methods", "mink", "dls",
                "sdls", "transpose", "--n", "800"]


def commands(out: Path, record: Path | None = None) -> dict[str, list[str]]:
    extra = ["--out", str(out)] + (["--record", str(record)] if record else [])
    return {"armik compare": [sys.executable, "-m", "armik.cli", "compare", *COMPARE_ARGS, *extra],
            "scripts/compare_mink.py": [sys.executable, str(ROOT / "scripts" / "compare_mink.py"), *COMPARE_ARGS,
                                        *extra]}


def start(cmd: list[str], cwd: Path, logs: Path | None = None) -> subprocess.Popen:
    """Start cmd; with `logs` (a directory) its stderr goes to logs/stderr.txt (read it while it runs)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    err = subprocess.PIPE if logs is None else (logs / "stderr.txt").open("w")
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=err, text=True, env=env)
    if logs is not None:
        proc.stderr_log = logs / "stderr.txt"
    return proc


def csv_rows(path: Path) -> list[dict[str, str]] | None:
    """The data rows of the CSV at path, or None if there is none (yet)."""
    try:
        with path.open(newline="") as f:
            return list(csv.DictReader(f))
    except FileNotFoundError:
        return None


def wait_for(predicate, proc: subprocess.Popen, timeout: float, what: str) -> None:
    t0 = time.monotonic()
    while not predicate():
        if proc.poll() is not None:
            out, err = proc.communicate()
            err = err if err is not None else getattr(proc, "stderr_log", Path(os.devnull)).read_text()
            pytest.fail(f"the run ended (code {proc.returncode}) before {what}:\n{err[-2000:]}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail(f"no {what} within {timeout} s")
        time.sleep(0.05)


def interrupt(proc: subprocess.Popen, timeout: float = 60, logs: Path | None = None) -> tuple[int, str, str]:
    """SIGINT, then wait; returns (exit code, stdout, stderr). A run that does not stop fails the test."""
    assert proc.poll() is None, "the run ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"still running {timeout} s after SIGINT:\n{err or ''}"[-2000:])
    if logs is not None:
        err = (logs / "stderr.txt").read_text()
    return proc.returncode, out, err


def check_tables(csv_path: Path) -> list[dict[str, str]]:
    """The CSV and the JSON beside it are valid, agree, and hold finished rows only; returns the rows."""
    rows = csv_rows(csv_path)
    assert rows is not None, f"no CSV at {csv_path}"
    with csv_path.open(newline="") as f:
        assert next(csv.reader(f)) == list(COLUMNS)
    for row in rows:
        n = int(row["n"])
        assert n >= 1 and row["arm"] == "planar"
        assert 0.0 <= float(row["success_rate"]) <= 1.0
        assert sum(int(row[s]) for s in ("converged", "unreachable", "singular", "max_iter")) == n
    doc = json.loads(csv_path.with_suffix(".json").read_text())
    assert doc["complete"] is False, "an interrupted run's JSON must say it is incomplete"
    assert [(r["suite"], r["method"]) for r in doc["rows"]] == [(r["suite"], r["method"]) for r in rows]
    assert [r["n"] for r in doc["rows"]] == [int(r["n"]) for r in rows]
    return rows


def no_temporary_files(directory: Path) -> None:
    leftovers = [p.name for p in directory.iterdir() if p.name.endswith(".tmp") or p.name.startswith(".")]
    assert not leftovers, f"temporary files left behind: {leftovers}"


# --- compare -----------------------------------------------------------------------------------

@pytest.mark.parametrize("tool", ["armik compare", "scripts/compare_mink.py"])
def test_compare_interrupted_keeps_finished_rows(tmp_path, tool):
    (tmp_path / "out").mkdir()
    out, rrd = tmp_path / "out" / "cmp.csv", tmp_path / "out" / "cmp.rrd"
    partial = partial_path(out)  # an unfinished run writes here; `out` only when complete
    proc = start(commands(out, rrd)[tool], tmp_path, logs=tmp_path)
    wait_for(lambda: bool(csv_rows(partial)), proc, timeout=240, what="a first finished row")
    code, stdout, stderr = interrupt(proc, logs=tmp_path)
    assert code != 0, "an interrupted run must exit non-zero"
    assert "interrupted" in stderr.lower() and "Traceback" not in stderr, stderr[-2000:]
    assert "wrote" not in stdout  # no claim of a finished table
    rows = check_tables(partial)
    assert not out.exists()  # no claim of a complete table
    assert 1 <= len(rows) < 12  # 3 suites × 4 methods: it stopped in the middle
    assert f"{len(rows)} finished row" in stderr, stderr  # says what it kept
    if rrd.exists():  # a recording, where one is written, is whole
        from rerun.chunk import RrdReader

        reader = RrdReader(rrd)
        assert reader.recordings() and reader.blueprints()
    no_temporary_files(tmp_path / "out")


@pytest.mark.parametrize("when", ["before the first row", "after the first row"])
def test_interrupted_compare_does_not_silently_replace_an_existing_table(tmp_path, when):
    (tmp_path / "out").mkdir()
    out = tmp_path / "out" / "cmp.csv"
    out.write_text(SENTINEL_CSV)
    out.with_suffix(".json").write_text(SENTINEL_JSON)
    proc = start(commands(out)["armik compare"], tmp_path, logs=tmp_path)
    if when == "before the first row":  # the progress bar shows the first row's solves under way
        wait_for(lambda: "planar/reachable/mink" in (tmp_path / "stderr.txt").read_text(), proc, timeout=240,
                 what="the first row under way")
    else:
        wait_for(lambda: bool(csv_rows(partial_path(out))), proc, timeout=240, what="a first finished row")
    code, stdout, stderr = interrupt(proc, logs=tmp_path)
    assert code != 0 and "interrupted" in stderr.lower()
    # The old table is still there, or kept under a name the run reports (or the run refused to start).
    kept = [p for p in (tmp_path / "out").iterdir() if p.is_file() and p.read_text() == SENTINEL_CSV]
    assert kept, f"the existing {out.name} was replaced: {out.read_text()[:200]!r}"
    assert kept == [out] or any(str(p) in stderr or p.name in stderr for p in kept), stderr


# --- solve_many --------------------------------------------------------------------------------

SOLVE_MANY_CHILD = """
import json, sys, numpy as np, armik
from armik.batch import SolveManyInterrupted, solve_many
arm = armik.Arm.load("planar")
rng = np.random.default_rng(0)
T = np.array([arm.forward(q)[:2] for q in arm.random_q(rng, 200000)])
count = 0
def on_result(i, r):
    global count
    count += 1
    if count % 200 == 0:
        sys.stdout.write(json.dumps({"progress": count}) + "\\n")  # one write: SIGINT cannot split it
        sys.stdout.flush()
try:
    solve_many(arm, T, method="dls", workers={workers}, on_result=on_result, progress=False)
    print(json.dumps({"finished": True}), flush=True)
    sys.exit(0)
except SolveManyInterrupted as exc:
    res = exc.results
    done = [i for i, r in enumerate(res) if r is not None]
    # every kept result is a whole one: the same as solving that target again
    sample = done[:: max(1, len(done) // 50)]
    same = all(np.array_equal(res[i].q, armik.solve(arm, T[i], method="dls").q) for i in sample)
    finite = all(np.all(np.isfinite(res[i].q)) for i in done)
    print("\\n" + json.dumps({{"interrupted": True, "completed": exc.completed, "total": len(res), "done": len(done),
                      "same": same, "finite": finite, "message": str(exc)}}), flush=True)
    sys.exit(130)
"""


@pytest.mark.skipif(importlib.util.find_spec("armik.batch") is None, reason="armik.batch (solve_many) not in this "
                                                                           "checkout yet")
@pytest.mark.parametrize("workers", [1, 2])
def test_solve_many_interrupted_keeps_finished_results(tmp_path, workers):
    code = textwrap.dedent(SOLVE_MANY_CHILD).replace("{workers}", str(workers)).replace("{{", "{").replace("}}", "}")
    proc = start([sys.executable, "-c", code], tmp_path)
    seen = []

    def progressed():
        line = proc.stdout.readline()
        if line.startswith("{"):
            seen.append(json.loads(line))
        return any(x.get("progress", 0) >= 400 for x in seen)

    wait_for(progressed, proc, timeout=240, what="400 finished solves")
    rc, stdout, stderr = interrupt(proc)
    lines = [json.loads(x) for x in stdout.splitlines() if x.startswith("{")]
    report = [x for x in lines if x.get("interrupted")]
    assert rc == 130 and report, (rc, stdout[-1000:], stderr[-2000:])
    r = report[0]
    assert 400 <= r["completed"] == r["done"] < r["total"]
    assert r["same"] and r["finite"]
    assert "interrupted" in r["message"]


# --- bench -------------------------------------------------------------------------------------

BENCH_ARGS = ["--arm", "planar", "--arm", "human", "--sections", "floor", "methods", "--methods", "mink", "dls", "sdls",
              "transpose", "--n", "2000", "--repeats", "3"]


def bench_doc(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):  # the atomic write never leaves half a file, but be safe
        return None


@pytest.mark.skipif(importlib.util.find_spec("armik.bench") is None,
                    reason="armik.bench (`armik bench`) is not in this checkout yet")
def test_bench_interrupted_keeps_finished_sections(tmp_path):
    (tmp_path / "out").mkdir()
    out = tmp_path / "out" / "bench.json"
    proc = start([sys.executable, "-m", "armik.cli", "bench", *BENCH_ARGS, "--out", str(out)], tmp_path, logs=tmp_path)
    partial = partial_path(out)  # an unfinished run writes here; `out` only when complete
    wait_for(lambda: bool((bench_doc(partial) or {}).get("finished")), proc, timeout=300, what="a finished section")
    code, stdout, stderr = interrupt(proc, logs=tmp_path)
    assert code != 0 and "interrupted" in stderr.lower() and "Traceback" not in stderr, stderr[-2000:]
    assert str(partial) in stderr  # says where the finished sections are
    assert not out.exists()
    doc = bench_doc(partial)
    assert doc is not None, "the JSON is not valid"
    assert doc["complete"] is False and doc["interrupted"] is True
    finished = doc["finished"]
    assert finished and len(finished) < 4  # floor and methods for two arms: it stopped in the middle
    # exactly the finished sections have figures
    assert len(doc["floor"]) == sum(f.startswith("floor:") for f in finished)
    assert {r["arm"] for r in doc["methods"]} == {f.split(":")[1] for f in finished if f.startswith("methods:")}
    no_temporary_files(tmp_path / "out")


@pytest.mark.skipif(importlib.util.find_spec("armik.bench") is None,
                    reason="armik.bench (`armik bench`) is not in this checkout yet")
def test_interrupted_bench_does_not_silently_replace_an_existing_file(tmp_path):
    (tmp_path / "out").mkdir()
    out = tmp_path / "out" / "bench.json"
    out.write_text(SENTINEL_JSON)
    proc = start([sys.executable, "-m", "armik.cli", "bench", *BENCH_ARGS, "--out", str(out)], tmp_path, logs=tmp_path)
    wait_for(lambda: "planar" in (tmp_path / "stderr.txt").read_text(), proc, timeout=300, what="the bench under way")
    code, stdout, stderr = interrupt(proc, logs=tmp_path)
    assert code != 0, f"exit code {code} after Ctrl-C; stderr:\n{stderr[-3000:]}"
    kept = [p for p in (tmp_path / "out").iterdir() if p.is_file() and p.read_text() == SENTINEL_JSON]
    assert kept, f"the existing {out.name} was replaced"
    assert kept == [out] or any(p.name in stderr for p in kept), stderr


@pytest.mark.parametrize("failure", ["ValueError", "NoSolutionFound"])
def test_a_ctrl_c_inside_minks_qp_is_not_taken_for_a_failed_step(monkeypatch, failure):
    """daqp, interrupted, returns an error or no solution; mink then raises ValueError or NoSolutionFound,
    which a step takes for a stall (the run would go on, the Ctrl-C lost). With a SIGINT counted meanwhile
    `_qp_step` raises KeyboardInterrupt; without one, the solver's own failure goes on as it was."""
    import mink

    from armik import interrupts
    from armik.ik import mink as adapter

    def interrupted(*args, sigint=True, **kwargs):
        if sigint:
            interrupts._COUNT[0] += 1
        raise ValueError("daqp failed") if failure == "ValueError" else mink.exceptions.NoSolutionFound("daqp")

    monkeypatch.setattr(adapter.mink, "solve_ik", interrupted)
    with pytest.raises(KeyboardInterrupt):
        adapter._qp_step(None, [], 0.01, {})
    monkeypatch.setattr(adapter.mink, "solve_ik", lambda *a, **k: interrupted(*a, sigint=False, **k))
    with pytest.raises(ValueError if failure == "ValueError" else mink.exceptions.NoSolutionFound):
        adapter._qp_step(None, [], 0.01, {})


def test_a_ctrl_c_swallowed_whole_still_stops_the_run(monkeypatch):
    """A SIGINT whose KeyboardInterrupt something dropped (a finalizer, daqp returning as if nothing happened)
    is counted (`armik.interrupts`): mink's QP step, `compare.run_method` and the bench's timing loop raise
    it as they go on, so Ctrl-C stops them; without a counted SIGINT they run as before."""
    import mink
    import numpy as np

    import armik
    from armik import compare, interrupts
    from armik.ik import mink as adapter

    def swallowed(*args, **kwargs):
        interrupts._COUNT[0] += 1  # the handler ran, its KeyboardInterrupt went missing
        return np.zeros(3)

    monkeypatch.setattr(adapter.mink, "solve_ik", swallowed)
    with pytest.raises(KeyboardInterrupt):
        adapter._qp_step(None, [], 0.01, {})
    monkeypatch.setattr(adapter.mink, "solve_ik", lambda *a, **k: np.zeros(3))
    np.testing.assert_array_equal(adapter._qp_step(None, [], 0.01, {}), np.zeros(3))
    assert mink is adapter.mink

    arm = armik.Arm.load("planar")
    tasks = compare.make_tasks(arm, "reachable", 3, 0)
    real = compare.solve
    calls = []

    def solve_then_lose_a_ctrl_c(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            interrupts._COUNT[0] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(compare, "solve", solve_then_lose_a_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        compare.run_method(arm, tasks, "dls")
    assert len(calls) == 2  # stopped right after the solve the Ctrl-C landed in
    calls.clear()
    assert len(compare.run_method(arm, tasks[:1], "dls")) == 1  # nothing counted: runs as before


def test_a_ctrl_c_as_the_temporary_file_is_made_leaves_nothing_behind(tmp_path, monkeypatch):
    """A real SIGINT delivered right after the temporary file is created (before the code that would remove
    it knows its name: a compare interrupted there left `.cmp.partial.json.*.tmp` behind) raises the
    KeyboardInterrupt once the name is known, and the file is removed; the output is not written."""
    import os

    from armik import files

    real = files.create

    def create_then_sigint(*args, **kwargs):
        made = real(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)  # Python raises at the next bytecode: here, as the file exists
        return made

    monkeypatch.setattr(files, "create", create_then_sigint)
    out = tmp_path / "cmp.partial.json"
    with pytest.raises(KeyboardInterrupt):
        files.write_text(out, "{}")
    assert not out.exists()
    no_temporary_files(tmp_path)
