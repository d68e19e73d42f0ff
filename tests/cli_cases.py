"""Many command lines in one process: `run(cases)` starts one Python that runs `armik.cli.main` on each
argument list in turn, each with its own stdout and stderr (file descriptors 1 and 2 pointed at files
of its own, so direct writes to them count too), its exit code (an uncaught exception: its traceback on
that stderr and code 1, as a process of its own would end) and its wall time. The tests of one-line
usage errors share this process: starting Python and importing armik for each case cost 0.8-1.9 s,
the case itself a few milliseconds."""

from __future__ import annotations

import base64
import json
import os
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path


@dataclass
class Ran:
    """One case's outcome, as `subprocess.run(..., capture_output=True)` gives it (bytes)."""
    args: tuple[str | bytes, ...]
    returncode: int
    stdout: bytes
    stderr: bytes
    seconds: float


def _pack(data: bytes) -> str:
    return base64.b64encode(data).decode()


def run(cases: list[tuple[str | bytes, ...]], cwd: str | Path | None = None, timeout: float = 300) -> list[Ran]:
    """Run each argument list as `python -m armik.cli *args` would, all in one fresh process.

    Args:
        cases: the argument lists (str or bytes, as a shell would pass them).
        cwd: the directory they run in; timeout: for all of them, s.
    Returns:
        One `Ran` per case, in order.
    """
    packed = json.dumps([[_pack(os.fsencode(a)) for a in args] for args in cases])
    p = subprocess.run([sys.executable, __file__], check=False, input=packed, capture_output=True, text=True, cwd=cwd,
                       timeout=timeout)
    assert p.returncode == 0, p.stderr[-2000:]
    rows = json.loads(p.stdout.splitlines()[-1])
    return [Ran(tuple(args), r["code"], base64.b64decode(r["out"]), base64.b64decode(r["err"]), r["s"])
            for args, r in zip(cases, rows, strict=True)]


def _one(argv: list[str]) -> dict:
    """Run one case with fds 1 and 2 on files of its own; its code, output and time."""
    import tempfile

    import armik.cli

    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        sys.stdout.flush(), sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
        os.dup2(out.fileno(), 1), os.dup2(err.fileno(), 2)
        t0 = time.perf_counter()
        try:
            code = armik.cli.main(argv)
        except SystemExit as exc:  # argparse's usage errors, as the process would exit
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException:  # what a process of its own would print and exit 1 on
            traceback.print_exc()
            code = 1
        finally:
            sys.stdout.flush(), sys.stderr.flush()
            seconds = time.perf_counter() - t0
            os.dup2(saved[0], 1), os.dup2(saved[1], 2)
            os.close(saved[0]), os.close(saved[1])
        out.seek(0), err.seek(0)
        return {"code": code, "out": _pack(out.read()), "err": _pack(err.read()), "s": seconds}


if __name__ == "__main__":
    cases = json.loads(sys.stdin.read())
    rows = [_one([os.fsdecode(base64.b64decode(a)) for a in args]) for args in cases]
    print(json.dumps(rows))
