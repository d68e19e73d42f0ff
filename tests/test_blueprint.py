"""The recording's layout reads: each time series view has a fixed value range that the viewer labels with
at least three numbers and that holds all its data, its legend visible at the top right in room left free
beyond the data's end; torques in one view per joint group; overlaid runs in distinct hues, named by joint."""

from __future__ import annotations

import colorsys
import math

import numpy as np
import pytest
from rerun.chunk import RrdReader

import armik
from armik.recording import LEGEND_ROOM, joint_color, record, run_color, value_range

LABEL_SPACING_PT = 20  # the viewer labels a power-of-ten grid whose lines are this far apart or more (measured)
VIEW_HEIGHT_PT = 220   # the smallest time series view of the default layout at 1600 × 900 points


def blueprint(path) -> dict[str, dict[str, list]]:
    """Each view's display name -> its settings (component name -> value), read back from the file."""
    reader = RrdReader(path)
    (bp,) = reader.blueprints()
    by_id: dict[str, dict] = {}
    for c in reader.stream(store=bp).to_chunks():
        rb = c.to_record_batch()
        parts = c.entity_path.strip("/").split("/")
        if parts[0] != "view":
            continue
        entry = by_id.setdefault(parts[1], {})
        for name in rb.schema.names:
            if ":" in name and not name.startswith("rerun."):
                entry[name] = rb.column(name).to_pylist()[-1]
    return {v["ViewBlueprint:display_name"][0]: v for v in by_id.values() if "ViewBlueprint:display_name" in v}


def labels_shown(lo: float, hi: float) -> int:
    """How many numbers the viewer writes on a value axis from lo to hi in a view VIEW_HEIGHT_PT high: the
    multiples of the finest power of ten whose grid lines are LABEL_SPACING_PT apart or more."""
    for m in range(-12, 12):
        step = 10.0 ** m
        if VIEW_HEIGHT_PT * step / (hi - lo) >= LABEL_SPACING_PT:
            return math.floor(hi / step) - math.ceil(lo / step) + 1
    return 0


@pytest.fixture(scope="module")
def human_reach(tmp_path_factory):
    sim = armik.simulate_reach(armik.Arm.load("human"), target=(0.51, -0.23, 1.45), duration=0.8)
    return sim, record(sim, tmp_path_factory.mktemp("bp") / "human.rrd")


def test_torque_views_one_per_joint_group_with_readable_ticks(human_reach):
    sim, path = human_reach
    views = blueprint(path)
    groups = {"Torque, shoulder (N·m)": ["shoulder_elv_plane", "shoulder_elevation", "shoulder_rotation"],
              "Torque, elbow and forearm (N·m)": ["elbow_flexion", "forearm_pronation"],
              "Torque, wrist (N·m)": ["wrist_flexion", "wrist_deviation"]}
    assert {n for n in views if n.startswith("Torque")} == set(groups)
    for name, joints in groups.items():
        v = views[name]
        assert sorted(v["ViewContents:query"]) == sorted(f"/dls/torque/{j}" for j in joints)
        (lo, hi), = v["ScalarAxis:range"]
        cols = [sim.joint_names.index(j) for j in joints]
        data = sim.torque[:, cols]
        assert lo <= data.min() and data.max() <= hi, (name, lo, hi)
        assert labels_shown(lo, hi) >= 3, (name, lo, hi)
        assert (data.max() - data.min()) >= 0.25 * (hi - lo), f"{name}: the data fill too little of the range"


def test_every_time_series_view_has_its_legend_in_free_room(human_reach):
    sim, path = human_reach
    for name, v in blueprint(path).items():
        if v["ViewBlueprint:class_identifier"] != ["TimeSeries"]:
            continue
        assert v["PlotLegend:visible"] == [True] and v["PlotLegend:corner"] == [2], name  # 2: right top
        (rng,) = v["TimeAxis:view_range"]
        data_end_ns = round(sim.time[-1] * 1e9)
        assert rng["start"] == 0 and rng["end"] >= (1 + LEGEND_ROOM) * data_end_ns - 1, name
        assert v["TimeAxis:link"] == [1], name  # independent: the view's own range is used


def test_ik_views_range_and_room(planar, tmp_path):
    r = armik.solve(planar, (0.5, 0.5), q0=np.radians([10, 20, 30]))
    views = blueprint(record(r, tmp_path / "ik.rrd"))
    (lo, hi), = views["Joint angles (deg)"]["ScalarAxis:range"]
    deg = np.degrees(r.history.q)
    assert lo <= deg.min() and deg.max() <= hi and labels_shown(lo, hi) >= 3
    (rng,) = views["Distance to target (m)"]["TimeAxis:view_range"]
    assert rng["end"] >= r.iterations * (1 + LEGEND_ROOM)


@pytest.mark.parametrize("values", [[-3.31, 8.79], [0.0, 0.35], [-40.0, 100.0], [5.0, 5.0], [0.0, 0.0],
                                    [-0.34, -0.14], [1e-7, 3e-7], [0.0, 1.0], [-2e4, 3e4]])
def test_value_range_holds_the_data_with_three_labels(values):
    lo, hi = value_range([np.array(values)])
    assert lo < min(values) <= max(values) < hi
    assert labels_shown(lo, hi) >= 3, (values, lo, hi)


def test_overlaid_runs_have_a_hue_each_and_joint_names(planar, tmp_path):
    runs = [armik.solve(planar, (0.5, 0.5), q0=np.radians([10, 20, 30]), method=m) for m in ("dls", "sdls", "mink")]
    hues = []
    for k in range(3):
        shades = [joint_color(j, k, 3, overlaid=True) for j in range(3)]
        h = [colorsys.rgb_to_hls(*(c / 255 for c in rgb))[0] for rgb in [*shades, run_color(k)]]
        assert max(h) - min(h) < 0.03, f"run {k}: its joints and its distance are not one hue"
        assert len({tuple(c) for c in shades}) == 3  # the joints within a run differ (lightness)
        hues.append(h[-1])
    for a in range(3):
        for b in range(a + 1, 3):
            assert min(abs(hues[a] - hues[b]), 1 - abs(hues[a] - hues[b])) > 0.15, "two runs look alike"
    from test_record import static_component

    path = record(runs, tmp_path / "three.rrd")
    for label in ("dls", "sdls", "mink"):
        for jn in runs[0].joint_names:
            assert static_component(path, f"/{label}/joints/{jn}", "SeriesLines:names") == [f"{jn} ({label})"]


def test_the_status_log_gives_its_width_to_the_text(human_reach):
    """The status view shows the level and the text only: the entity path repeats the text's label and the
    timeline its step count, and with them the text was cut off beside a simulation's distance plot."""
    status = blueprint(human_reach[1])["Status"]
    shown = {c["kind"]: c["visible"] for c in status["TextLogColumns:text_log_columns"]}
    assert shown == {1: False, 2: True, 3: True}  # entity path, level, body
    assert not any(c["visible"] for c in status["TextLogColumns:timeline_columns"])
    assert {c["timeline"] for c in status["TextLogColumns:timeline_columns"]} >= {"time", "iteration"}
