"""Every notebook in examples/ runs from a fresh kernel (nbclient) and shows something: each executed
notebook holds a figure (image/png) or the inline Rerun viewer (the rerun-notebook widget), and no error."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat", reason='running the notebooks needs nbformat and nbclient (in ".[test]")')
nbclient = pytest.importorskip("nbclient", reason='running the notebooks needs nbclient (in ".[test]")')
pytest.importorskip("ipykernel", reason='running the notebooks needs a Jupyter kernel: ipykernel (in ".[test]")')

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "examples").glob("*.ipynb"))
WIDGET = "application/vnd.jupyter.widget-view+json"


def test_there_are_notebooks():
    names = {p.name for p in NOTEBOOKS}
    assert {"01_lecture_examples.ipynb", "02_human_reach_torques.ipynb", "03_armik_vs_mink.ipynb",
            "04_parameter_sweep.ipynb"} <= names


def outputs(book) -> list[dict]:
    return [o for c in book.cells if c.cell_type == "code" for o in c.get("outputs", [])]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_from_a_clean_kernel_and_shows_a_figure(path, tmp_path, monkeypatch):
    book = nbformat.read(path, as_version=4)
    assert not outputs(book), f"{path.name} is committed with outputs: clear them"
    # The kernel (a new process) imports this checkout's armik, as `python -m pytest` does, and runs in
    # an empty directory, so that whatever a notebook writes goes there.
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    client = nbclient.NotebookClient(book, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    t0 = time.perf_counter()
    client.execute()
    seconds = time.perf_counter() - t0
    outs = outputs(book)
    assert not [o for o in outs if o.get("output_type") == "error"]
    shown = [o for o in outs if "data" in o and ("image/png" in o["data"] or WIDGET in o["data"])]
    assert shown, f"{path.name} shows no figure and no inline recording"
    last_code = [c for c in book.cells if c.cell_type == "code"][-1]
    assert any("data" in o and ({"image/png", WIDGET} & set(o["data"])) for o in last_code.outputs), \
        f"{path.name} does not end with a figure or an inline recording"
    print(f"{path.name}: {seconds:.1f} s")
