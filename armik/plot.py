"""Figures like the lecture's: joint angles and distance to the target over iterations or time.

matplotlib is an optional extra: `pip install "armik[plot]"`. Without it these functions raise
ArmikError saying so (the command line prints that as one line).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from armik import files, tables
from armik.errors import ArmikError


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")  # files only: no display needed
        import matplotlib.pyplot as plt
    except ImportError:
        raise ArmikError('plotting needs matplotlib: pip install "armik[plot]" (or pip install matplotlib)') from None
    return plt


def _check_out(path: str | os.PathLike) -> Path:
    path = files.output_path(path, "the plot")
    if path.suffix.lower() not in (".png", ".pdf", ".svg", ".jpg", ".jpeg"):
        raise ArmikError(f"plot file must end in .png, .pdf, .svg or .jpg, got {path.name!r}")
    return path


def _save(fig: Any, path: Path) -> Path:
    with files.writing(path, f"the plot {path}", suffix=path.suffix) as tmp:  # (matplotlib: format by suffix)
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
    return path


def _slides(run: Any) -> tuple[int, ...]:
    """The slide joints of an IKResult or a SimResult; none for a look-alike without them."""
    return tuple(getattr(run, "slides", ()))


def _traces(run: Any) -> tuple[np.ndarray, str, np.ndarray, np.ndarray, tuple[str, ...]]:
    """(x, x label, angles in degrees (rows, n; slide joints m), distance (rows,), joint names) of an IK solve
    or a reach."""
    if hasattr(run, "history"):
        h = run.history
        return (np.arange(len(h.distance)), "iteration", tables.readable(h.q, _slides(run)), h.distance,
                tuple(run.joint_names))
    if hasattr(run, "time"):
        return run.time, "time (s)", tables.readable(run.q, _slides(run)), run.distance, tuple(run.joint_names)
    raise ArmikError(f"cannot plot {type(run).__name__}: expected an IKResult or a SimResult")


def plot_runs(runs: Any, path: str | os.PathLike, labels: Sequence[str] | None = None,
              title: str | None = None) -> Path:
    """Joint angles (degrees) and distance to the target (m) against iteration or time, one column per run.

    Simulated reaches add a row of their joint torques (N·m), muscle-driven ones a row of their muscles'
    activations (0-1; the `MUSCLES_SHOWN` most active, named in a legend).

    Args:
        runs: one IKResult or SimResult, or a list of them.
        path: the figure to write (.png, .pdf, .svg or .jpg).
        labels: a title per run (default: their methods).
        title: a title over the whole figure.

    Returns:
        `path`, written.

    Raises:
        ArmikError: without matplotlib, for an empty list, a label count unlike the run count, or a
            path that cannot be written.
    """
    runs = list(runs) if isinstance(runs, (list, tuple)) else [runs]
    if not runs:
        raise ArmikError("nothing to plot: the run list is empty")
    labels = list(labels) if labels is not None else [getattr(r, "method", f"run {i}") for i, r in enumerate(runs)]
    if len(labels) != len(runs):
        raise ArmikError(f"labels must have one entry per run: {len(runs)} runs, {len(labels)} labels")
    path = _check_out(path)
    plt = _pyplot()
    rows = 3 if any(hasattr(r, "torque") for r in runs) else 2  # simulated reaches add their torques
    rows += any(len(getattr(r, "muscles", ())) for r in runs)  # muscle-driven ones their activations
    fig, axes = plt.subplots(rows, len(runs), figsize=(4.2 * len(runs) + 1, 3 * rows), squeeze=False, sharex="col")
    for k, (run, label) in enumerate(zip(runs, labels, strict=True)):
        x, xlabel, deg, dist, names = _traces(run)
        status = getattr(run, "status", "")
        top, bottom = axes[0, k], axes[1, k]
        slides = _slides(run)
        for j, name in enumerate(names):
            top.plot(x, deg[:, j], marker="." if len(x) < 60 else None, label=f"{name} (m)" if j in slides else name)
        top.set_title(f"{label}: {getattr(status, 'value', status)}")
        top.set_ylabel("joint angle (deg; slide joints m)" if slides else "joint angle (deg)")
        top.grid(alpha=0.3)
        bottom.plot(x, dist, color="k", marker="." if len(x) < 60 else None)
        bottom.set_yscale("log" if np.all(dist > 0) and dist.max() / max(dist.min(), 1e-300) > 100 else "linear")
        bottom.set_ylabel("distance to target (m)")
        bottom.grid(alpha=0.3)
        if rows >= 3:
            _sim_rows(axes[2:, k], run, x, names)
        axes[rows - 1, k].set_xlabel(xlabel)
    axes[0, 0].legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    try:
        return _save(fig, path)
    finally:
        plt.close(fig)


MUSCLES_SHOWN = 10
"""How many muscles (the most active) a muscle-driven reach's activation row shows."""


def _sim_rows(axes: Any, run: Any, x: np.ndarray, names: Sequence[str]) -> None:
    """A simulated reach's torque row and (muscle-driven) its activation row, in `axes` (1 or 2)."""
    if hasattr(run, "torque"):
        for j, name in enumerate(names):
            axes[0].plot(x, run.torque[:, j], label=name)
    axes[0].set_ylabel("joint torque (N·m)")
    axes[0].grid(alpha=0.3)
    if len(axes) < 2:
        return
    muscles = tuple(getattr(run, "muscles", ()))
    if muscles:
        act = run.activation
        for i in np.argsort(-act.max(axis=0))[:MUSCLES_SHOWN]:
            axes[1].plot(x, act[:, i], label=muscles[i])
        axes[1].legend(fontsize=7, loc="upper right", ncol=2)
    axes[1].set_ylabel("muscle activation (0-1)")
    axes[1].set_ylim(0, None)
    axes[1].grid(alpha=0.3)


SUITE_COLORS = {"reachable": "tab:blue", "unreachable": "tab:red", "stretched": "tab:purple", "lecture": "tab:green",
                "pose": "tab:orange"}
"""The colour of each task suite in the comparison figure."""
PAGE_WIDTH_IN = 10.0
"""The comparison figure's width (inches; 1100 px at the saved 110 dpi): a landscape page."""


def comparison_figure(rows: Sequence[dict[str, Any]]) -> Any:
    """The comparison as a figure: per arm, success rate (linear, 0 to 1) and median solve time (log) per
    method, the suites side by side in their colours.

    A success of 0 is written as "0" at the bar's foot (a zero bar is otherwise invisible); times are
    dots, not bars, as a bar on a log axis starts at an arbitrary floor.

    Args:
        rows: `armik.compare.compare`'s rows (success_rate in 0..1, time_ms_median in ms).

    Returns:
        The matplotlib figure, PAGE_WIDTH_IN wide, one row of two panels per arm.

    Raises:
        ArmikError: without matplotlib, or for no rows.
    """
    if not rows:
        raise ArmikError("nothing to plot: no comparison rows")
    plt = _pyplot()
    arms = list(dict.fromkeys(r["arm"] for r in rows))
    suites = list(dict.fromkeys(r["suite"] for r in rows))
    fig, axes = plt.subplots(len(arms), 2, figsize=(PAGE_WIDTH_IN, 3.0 * len(arms) + 0.8), squeeze=False,
                             gridspec_kw={"width_ratios": [3, 2]})
    width = 0.8 / len(suites)
    for a, arm in enumerate(arms):
        methods = list(dict.fromkeys(r["method"] for r in rows if r["arm"] == arm))
        succ, speed = axes[a, 0], axes[a, 1]
        for k, suite in enumerate(suites):
            sel = {r["method"]: r for r in rows if r["arm"] == arm and r["suite"] == suite}
            xs = [i + (k - (len(suites) - 1) / 2) * width for i, m in enumerate(methods) if m in sel]
            rates = [float(sel[m]["success_rate"]) for m in methods if m in sel]
            times = [float(sel[m]["time_ms_median"]) for m in methods if m in sel]
            color = SUITE_COLORS.get(suite, f"C{k}")
            succ.bar(xs, rates, width=width, color=color, label=suite)
            for x, v in zip(xs, rates, strict=True):
                if v == 0:
                    succ.text(x, 0.01, "0", ha="center", va="bottom", fontsize=7, color=color, fontweight="bold")
            speed.plot(xs, times, "o", color=color, markersize=4, label=suite)
        for ax in (succ, speed):
            ax.set_xticks(range(len(methods)), methods, rotation=45, ha="right", fontsize=8)
            ax.grid(alpha=0.3, axis="y")
        succ.set_ylim(0, 1.05)
        succ.set_ylabel(f"{arm}: success rate (0-1)")
        speed.set_yscale("log")
        speed.set_ylabel(f"{arm}: median solve (ms, log)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, ncols=len(suites), loc="upper center", fontsize=8, frameon=False,
               title="task suite", title_fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.5 / fig.get_size_inches()[1]))
    return fig


def plot_comparison(rows: Sequence[dict[str, Any]], path: str | os.PathLike) -> Path:
    """Save `comparison_figure` of compare's rows: per arm, success rate and median solve time per method.

    Args:
        rows: `armik.compare.compare`'s rows (success_rate in 0..1, time_ms_median in ms).
        path: the figure to write (.png, .pdf, .svg or .jpg).

    Returns:
        `path`, written.

    Raises:
        ArmikError: without matplotlib, for no rows, or a path that cannot be written.
    """
    if not rows:
        raise ArmikError("nothing to plot: no comparison rows")
    path = _check_out(path)
    plt = _pyplot()
    fig = comparison_figure(rows)
    try:
        return _save(fig, path)
    finally:
        plt.close(fig)
