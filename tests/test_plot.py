"""The comparison figure fits a page: one row per arm, success on a linear 0-1 axis where a 0 is written out,
times as dots on a log axis (no bars from an arbitrary floor)."""

from __future__ import annotations

import pytest

pytest.importorskip("matplotlib", reason='drawing the figure needs matplotlib (pip install "armik[plot]")')

from armik.plot import comparison_figure, plot_comparison  # noqa: E402

METHODS = ("mink", "transpose", "pinv", "svd", "truncated", "dls", "adaptive_dls", "sdls", "lm")
SUITES = ("reachable", "unreachable", "stretched", "lecture")


def rows() -> list[dict]:
    out = []
    for arm in ("planar", "human"):
        for s, suite in enumerate(SUITES):
            for m, method in enumerate(METHODS):
                rate = 0.0 if (method in ("pinv", "svd") and suite == "unreachable") else 1 - 0.05 * ((s + m) % 4)
                out.append({"arm": arm, "suite": suite, "method": method, "success_rate": rate,
                            "time_ms_median": 0.05 * (1 + m) * (1 + s)})
    return out


def test_full_comparison_fits_a_page(tmp_path):
    from PIL import Image

    png = plot_comparison(rows(), tmp_path / "c.png")
    w, h = Image.open(png).size
    assert w <= 1300 and h <= 1300, (w, h)  # the old layout, a column per (arm, suite), was 2870 px wide


def test_success_is_linear_from_zero_and_a_zero_is_written():
    import matplotlib.pyplot as plt

    data = rows()
    fig = comparison_figure(data)
    try:
        axes = fig.axes
        assert len(axes) == 4  # (success, time) for each of two arms
        for succ, speed in (axes[0:2], axes[2:4]):
            assert succ.get_yscale() == "linear" and succ.get_ylim()[0] == 0 and succ.get_ylim()[1] >= 1
            heights = sorted(round(p.get_height(), 9) for p in succ.patches)
            assert len(heights) == len(SUITES) * len(METHODS)
            zeros = [t for t in succ.texts if t.get_text() == "0"]
            assert len(zeros) == sum(r["success_rate"] == 0 for r in data if r["arm"] == "planar")
            assert speed.get_yscale() == "log" and not speed.patches  # dots, not bars
            assert sum(len(line.get_xdata()) for line in speed.lines) == len(SUITES) * len(METHODS)
    finally:
        plt.close(fig)
