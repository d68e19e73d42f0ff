"""Rerun recordings: read the .rrd back and compare it with the runs, labels, layout, errors, atomic writes."""

from __future__ import annotations

import dataclasses
import os
import sys
import threading
from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

import armik
from armik import ArmikError
from armik.recording import record
from armik.simulate import simulate_reach

rec_mod = sys.modules["armik.recording"]

LECTURE_Q0 = np.radians([10.0, 20.0, 30.0])
LECTURE_TARGET = (0.5, 0.5)


# --- reading a recording back ---------------------------------------------------------------

def chunks(path: Path, entity: str, static: bool | None = False, component: str | None = None):
    kw = {} if component is None else {"components": component}
    return RrdReader(path).store().stream().filter(content=entity, is_static=static, **kw).to_chunks()


def series(path: Path, entity: str, component: str = "Scalars:scalars") -> tuple[str, np.ndarray, list]:
    """(timeline name, index values sorted, the component's rows in that order) of one entity."""
    found = chunks(path, entity, component=component)
    assert found, f"no {component} at {entity}"
    timelines = {name for c in found for name in c.timeline_names}
    assert len(timelines) == 1, f"{entity} is on timelines {timelines}, expected one"
    (timeline,) = timelines
    index, rows = [], []
    for c in found:
        rb = c.to_record_batch()
        col = rb.column(timeline)
        index.append(col.cast(pa.int64()).to_numpy() if pa.types.is_duration(col.type) else col.to_numpy())
        rows.extend(rb.column(component).to_pylist())
    index = np.concatenate(index)
    order = np.argsort(index, kind="stable")
    return timeline, index[order], [rows[i] for i in order]


def scalars(path: Path, entity: str) -> tuple[str, np.ndarray, np.ndarray]:
    timeline, index, rows = series(path, entity)
    assert all(len(r) == 1 for r in rows)
    return timeline, index, np.array([r[0] for r in rows], dtype=float)


def static_component(path: Path, entity: str, component: str) -> list:
    found = chunks(path, entity, static=True, component=component)
    assert found, f"no static {component} at {entity}"
    return found[-1].to_record_batch().column(component).to_pylist()[-1]


def entities(path: Path) -> set[str]:
    return {c.entity_path for c in RrdReader(path).store().stream().to_chunks()}


def blueprint_views(path: Path) -> dict[str, str]:
    """Display name -> view class of every view in the file's blueprint."""
    reader = RrdReader(path)
    (bp,) = reader.blueprints()
    views = {}
    for c in reader.stream(store=bp).to_chunks():
        rb = c.to_record_batch()
        if "ViewBlueprint:display_name" in rb.schema.names:
            (name,) = rb.column("ViewBlueprint:display_name").to_pylist()[-1]
            (kind,) = rb.column("ViewBlueprint:class_identifier").to_pylist()[-1]
            views[name] = kind
    return views


# --- runs ----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ik_runs(planar):
    return [armik.solve(planar, LECTURE_TARGET, q0=LECTURE_Q0, method=m) for m in ("dls", "sdls", "transpose")]


@pytest.fixture(scope="module")
def sim_run(planar):
    return simulate_reach(planar, LECTURE_TARGET, q0=LECTURE_Q0, duration=2.0)  # 1151 steps


@dataclasses.dataclass
class StandInReach:
    """Only what `record` reads of a simulated reach (duck typing: a run with `time`)."""

    time: np.ndarray
    q: np.ndarray
    endpoint: np.ndarray
    distance: np.ndarray
    torque: np.ndarray
    target: np.ndarray
    joint_names: tuple[str, ...]
    status: str = "converged"
    method: str = "standin"
    arm: str = "planar"


def stand_in(arm: armik.Arm, steps: int = 50, dt: float = 0.01) -> StandInReach:
    """A made-up reach built from real arm data: a joint-space line from q_home, its kinematics."""
    s = np.linspace(0.0, 1.0, steps)[:, None]
    q = arm.q_home + s * np.radians([-20.0, -30.0, 10.0])
    endpoint = np.array([arm.forward(row) for row in q])
    target = endpoint[-1]
    return StandInReach(time=np.arange(steps) * dt, q=q, endpoint=endpoint,
                        distance=np.linalg.norm(endpoint - target, axis=1), torque=np.cos(3 * s + np.arange(3)),
                        target=target, joint_names=arm.joint_names)


# --- 1. the numbers are the run's numbers ---------------------------------------------------

def test_ik_series_are_the_history_bit_exact(tmp_path, ik_runs):
    path = record(ik_runs, tmp_path / "ik.rrd")
    assert path == tmp_path / "ik.rrd" and path.is_file()
    for run, label in zip(ik_runs, ("dls", "sdls", "transpose")):
        h = run.history
        rows = len(h)
        for j, jn in enumerate(run.joint_names):
            timeline, index, values = scalars(path, f"/{label}/joints/{jn}")
            assert timeline == "iteration"
            np.testing.assert_array_equal(index, np.arange(rows))
            np.testing.assert_array_equal(values, np.degrees(h.q[:, j]))  # bit-exact degrees
        for key in ("distance", "sigma_min", "manipulability"):
            timeline, index, values = scalars(path, f"/{label}/{key}")
            assert timeline == "iteration" and len(values) == rows
            np.testing.assert_array_equal(values, getattr(h, key))
        assert not any(e.startswith(f"/{label}/torque") for e in entities(path))


def test_sim_series_are_the_simulation_bit_exact(tmp_path, sim_run):
    path = record(sim_run, tmp_path / "sim.rrd")
    assert len(sim_run.time) > 1000
    ns = np.round(sim_run.time * 1e9).astype(np.int64)
    for j, jn in enumerate(sim_run.joint_names):
        timeline, index, values = scalars(path, f"/dls/joints/{jn}")
        assert timeline == "time"
        np.testing.assert_array_equal(index, ns)
        assert np.abs(index * 1e-9 - sim_run.time).max() <= 1e-12 + 0.5e-9  # the nearest nanosecond
        np.testing.assert_array_equal(values, np.degrees(sim_run.q[:, j]))
        _, index_t, torque = scalars(path, f"/dls/torque/{jn}")
        np.testing.assert_array_equal(index_t, ns)
        np.testing.assert_array_equal(torque, sim_run.torque[:, j])
    timeline, index, dist = scalars(path, "/dls/distance")
    assert timeline == "time" and len(dist) == len(sim_run.time)
    np.testing.assert_array_equal(dist, sim_run.distance)
    assert not any(e.endswith("sigma_min") for e in entities(path))
    trail = static_component(path, "/dls/endpoint/path", "LineStrips3D:strips")
    np.testing.assert_allclose(np.array(trail[0]), sim_run.endpoint, atol=1e-6)  # stored as float32
    desired = static_component(path, "/dls/endpoint/desired", "LineStrips3D:strips")
    np.testing.assert_allclose(np.array(desired[0]), sim_run.endpoint_desired, atol=1e-6)


def test_stand_in_reach_by_duck_typing(tmp_path, planar):
    run = stand_in(planar)
    path = record(run, tmp_path / "s.rrd")
    for j, jn in enumerate(run.joint_names):
        timeline, index, values = scalars(path, f"/standin/joints/{jn}")
        assert timeline == "time" and len(values) == len(run.time)
        np.testing.assert_array_equal(values, np.degrees(run.q[:, j]))
    np.testing.assert_array_equal(scalars(path, "/standin/torque/elbow")[2], run.torque[:, 1])


def test_arm_bodies_move_with_the_joints(tmp_path, ik_runs, planar):
    run = ik_runs[0]
    path = record(run, tmp_path / "arm.rrd")
    m, d = planar.model, mujoco.MjData(planar.model)
    for body in ("upper_arm", "forearm", "hand"):
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        timeline, index, trans = series(path, f"/dls/arm/{body}", "Transform3D:translation")
        _, _, quats = series(path, f"/dls/arm/{body}", "Transform3D:quaternion")
        assert timeline == "iteration" and len(trans) == len(run.history)
        for row, q in enumerate(run.history.q):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            np.testing.assert_allclose(trans[row][0], d.xpos[b], atol=1e-6)
            w, x, y, z = d.xquat[b]
            np.testing.assert_allclose(np.abs(np.dot(quats[row][0], [x, y, z, w])), 1.0, atol=1e-6)
    # each segment's capsule, from the model: full length 2·half-length, radius size[0]
    g = m.body_geomadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "forearm")]
    geom = rr.escape_entity_path_part(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}")
    length = static_component(path, f"/dls/arm/forearm/{geom}", "Capsules3D:lengths")
    radius = static_component(path, f"/dls/arm/forearm/{geom}", "Capsules3D:radii")
    assert length == pytest.approx([2 * m.geom_size[g][1]], rel=1e-6)
    assert radius == pytest.approx([m.geom_size[g][0]], rel=1e-6)
    target = static_component(path, "/target", "Points3D:positions")
    np.testing.assert_allclose(target, [run.target], atol=1e-6)


def test_timelines_and_no_log_time(tmp_path, ik_runs, sim_run):
    path = record([ik_runs[0], sim_run], tmp_path / "mix.rrd")
    timelines = {c.entity_path: set(c.timeline_names) for c in RrdReader(path).store().stream().to_chunks()
                 if not c.is_static}
    assert timelines, "no temporal data"
    for entity, names in timelines.items():
        want = {"iteration"} if entity.startswith("/dls/") else {"time"}
        assert names == want, (entity, names)  # no log_time/log_tick: everything is send_columns


def test_status_entry(tmp_path, planar, ik_runs):
    far = armik.solve(planar, (2.0, 0.0), method="dls")
    assert far.status is armik.Status.UNREACHABLE
    path = record([ik_runs[0], far], tmp_path / "st.rrd")
    for label, run, level in (("dls", ik_runs[0], "INFO"), ("dls_2", far, "WARN")):
        timeline, index, text = series(path, f"/{label}/status", "TextLog:text")
        assert timeline == "iteration" and list(index) == [len(run.history) - 1]
        assert text == [[f"{label}: {run.status.value} (dls, {run.iterations} iterations, "
                         f"final distance {run.error:.3g} m)"]]
        assert series(path, f"/{label}/status", "TextLog:level")[2] == [[level]]


# --- 2. the blueprint ----------------------------------------------------------------------

def test_blueprint_is_in_the_file(tmp_path, ik_runs, sim_run):
    views = blueprint_views(record(ik_runs[:1], tmp_path / "ik.rrd"))
    assert views["Joint angles (deg)"] == "TimeSeries"
    assert views["Distance to target (m)"] == "TimeSeries"
    assert views["Arm"] == "3D"
    assert "Torque (N·m)" not in views and "σ_min (m/rad)" in views
    views = blueprint_views(record([ik_runs[0], sim_run], tmp_path / "mix.rrd"))
    assert {name for name in views if name.startswith("Torque")} == {
        "Torque, shoulder (N·m)", "Torque, elbow and forearm (N·m)", "Torque, wrist (N·m)"}
    assert all(views[name] == "TimeSeries" for name in views if name.startswith("Torque"))


def test_runs_overlay_in_the_same_views(tmp_path, ik_runs):
    path = record(ik_runs[:2], tmp_path / "two.rrd")
    reader = RrdReader(path)
    queries = []
    for c in reader.stream(store=reader.blueprints()[0]).to_chunks():
        rb = c.to_record_batch()
        if "ViewContents:query" in rb.schema.names:
            queries.append(rb.column("ViewContents:query").to_pylist()[-1])
    angle_view = next(q for q in queries if "/dls/joints/**" in q)
    assert "/sdls/joints/**" in angle_view  # both runs' joints in one view
    assert any("/dls/distance" in q and "/sdls/distance" in q for q in queries)
    names = {static_component(path, f"/{lb}/joints/elbow", "SeriesLines:names")[0] for lb in ("dls", "sdls")}
    assert names == {"elbow (dls)", "elbow (sdls)"}
    colors = [static_component(path, f"/{lb}/joints/elbow", "SeriesLines:colors")[0] for lb in ("dls", "sdls")]
    assert colors[0] != colors[1]
    for k, packed in enumerate(colors):  # 0xRRGGBBAA: the colours the viewer test looks for
        r, g, b = rec_mod.joint_color(1, k, 3, overlaid=True)
        assert packed == (r << 24) | (g << 16) | (b << 8) | 0xFF


# --- 3. labels -----------------------------------------------------------------------------

def test_same_method_gets_distinct_labels(tmp_path, planar, ik_runs, sim_run):
    other = armik.solve(planar, (0.3, 0.6), q0=LECTURE_Q0, method="dls")
    path = record([ik_runs[0], other, sim_run], tmp_path / "same.rrd")
    for label, run in (("dls", ik_runs[0]), ("dls_2", other)):
        np.testing.assert_array_equal(scalars(path, f"/{label}/joints/shoulder")[2], np.degrees(run.history.q[:, 0]))
    np.testing.assert_array_equal(scalars(path, "/dls_3/joints/shoulder")[2], np.degrees(sim_run.q[:, 0]))
    assert rec_mod._labels([ik_runs[0]] * 4, None) == ["dls", "dls_2", "dls_3", "dls_4"]


def test_given_labels(tmp_path, ik_runs):
    path = record(ik_runs[:2], tmp_path / "l.rrd", labels=["damped", "selective"])
    assert {"/damped/distance", "/selective/distance"} <= entities(path)


@pytest.mark.parametrize("labels, match", [
    (["a"], "one entry per run"),
    (["a", "b", "c"], "one entry per run"),
    (["a", "a"], "unique"),
    (["a", "b/c"], "bad label"),
    (["target", "b"], "bad label"),
    (["", "b"], "bad label"),
])
def test_bad_labels(tmp_path, ik_runs, labels, match):
    with pytest.raises(ArmikError, match=match):
        record(ik_runs[:2], tmp_path / "x.rrd", labels=labels)
    assert list(tmp_path.iterdir()) == []


# --- 4. errors: clear, and nothing written --------------------------------------------------

def test_empty_run_list(tmp_path):
    with pytest.raises(ArmikError, match="at least one run"):
        record([], tmp_path / "x.rrd")
    assert list(tmp_path.iterdir()) == []


def test_run_with_no_history(tmp_path, ik_runs):
    h = ik_runs[0].history
    empty = dataclasses.replace(h, **{f.name: getattr(h, f.name)[:0] for f in dataclasses.fields(h)
                                      if getattr(h, f.name) is not None})
    run = dataclasses.replace(ik_runs[0], history=empty)
    with pytest.raises(ArmikError, match="empty history"):
        record([ik_runs[1], run], tmp_path / "x.rrd")
    assert list(tmp_path.iterdir()) == []


def test_sim_with_no_steps(tmp_path, planar):
    run = stand_in(planar)
    run = dataclasses.replace(run, time=run.time[:0], q=run.q[:0])
    with pytest.raises(ArmikError, match="no simulation steps"):
        record(run, tmp_path / "x.rrd")
    assert list(tmp_path.iterdir()) == []


def test_not_a_run(tmp_path):
    with pytest.raises(ArmikError, match="neither an IK result"):
        record(object(), tmp_path / "x.rrd", arm=armik.Arm.load("planar"))
    assert list(tmp_path.iterdir()) == []


def test_bad_arrays(tmp_path, planar):
    run = stand_in(planar)
    with pytest.raises(ArmikError, match="torque has shape"):
        record(dataclasses.replace(run, torque=run.torque[:, :2]), tmp_path / "x.rrd")
    with pytest.raises(ArmikError, match="distance has shape"):
        record(dataclasses.replace(run, distance=run.distance[:-1]), tmp_path / "x.rrd")
    assert list(tmp_path.iterdir()) == []


def test_no_path_and_no_spawn(ik_runs):
    with pytest.raises(ArmikError, match="path"):
        record(ik_runs[0])


@pytest.mark.parametrize("where", ["missing_dir", "is_dir", "parent_is_file"])
def test_unwritable_path(tmp_path, ik_runs, where):
    keep = tmp_path / "keep.rrd"
    keep.write_bytes(b"precious")
    bad = {"missing_dir": tmp_path / "no" / "such" / "x.rrd", "is_dir": tmp_path,
           "parent_is_file": keep / "x.rrd"}[where]
    with pytest.raises(ArmikError, match="cannot write the recording"):
        record(ik_runs[0], bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.rrd"]
    assert keep.read_bytes() == b"precious"


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only directory")
def test_read_only_directory(tmp_path, ik_runs):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(ArmikError, match="not writable"):
            record(ik_runs[0], ro / "x.rrd")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


def test_failure_while_writing_keeps_the_old_file(tmp_path, ik_runs, monkeypatch):
    path = tmp_path / "good.rrd"
    record(ik_runs[0], path)
    good = path.read_bytes()

    def broken(rec, runs):
        rec.send_columns("x", indexes=[rr.TimeColumn("iteration", sequence=[0])],
                         columns=rr.Scalars.columns(scalars=[1.0]))  # half a recording, then a failure
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(rec_mod, "_send", broken)
    with pytest.raises(RuntimeError, match="disk on fire"):
        record(ik_runs[1], path)
    assert path.read_bytes() == good  # the old recording is untouched
    assert [p.name for p in tmp_path.iterdir()] == ["good.rrd"]  # and no temporary file is left


def test_failure_while_writing_leaves_no_file(tmp_path, ik_runs, monkeypatch):
    monkeypatch.setattr(rec_mod, "_check_file", lambda p: (_ for _ in ()).throw(OSError("short write")))
    with pytest.raises(ArmikError, match="short write"):
        record(ik_runs[0], tmp_path / "new.rrd")
    assert list(tmp_path.iterdir()) == []


def test_overwrites_a_good_file_keeping_its_mode(tmp_path, ik_runs):
    path = tmp_path / "r.rrd"
    record(ik_runs[0], path)
    path.chmod(0o640)
    record(ik_runs[1], path)
    assert path.stat().st_mode & 0o777 == 0o640
    assert "/sdls/distance" in entities(path) and "/dls/distance" not in entities(path)


# --- 5. arms -------------------------------------------------------------------------------

def test_arm_options_need_the_arm(tmp_path, two_link):
    run = armik.solve(two_link, (1.0, 1.0), method="dls")
    assert run.arm == "planar"  # a bundled name, but built with options: other joints
    with pytest.raises(ArmikError, match="pass the arm"):
        record(run, tmp_path / "x.rrd")
    path = record(run, tmp_path / "x.rrd", arm=two_link)
    np.testing.assert_array_equal(scalars(path, "/dls/joints/j1")[2], np.degrees(run.history.q[:, 1]))
    assert {"/dls/arm/link0", "/dls/arm/link1"} <= entities(path)


def test_one_arm_per_run(tmp_path, planar, two_link):
    a = armik.solve(planar, LECTURE_TARGET, q0=LECTURE_Q0)
    b = armik.solve(two_link, (1.0, 1.0))
    path = record([a, b], tmp_path / "x.rrd", arm=[planar, two_link])
    assert {"/dls/arm/upper_arm", "/dls_2/arm/link1"} <= entities(path)
    with pytest.raises(ArmikError, match="one per run"):
        record([a, b], tmp_path / "y.rrd", arm=[planar])


MJCF = """
<mujoco>
  <asset><mesh name="tetra" vertex="0 0 0  0.05 0 0  0 0.05 0  0 0 0.05"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="base">
      <joint name="j0" type="hinge" axis="0 0 1"/>
      <geom name="post" type="cylinder" fromto="0 0 0 0 0 0.2" size="0.03"/>
      <geom name="cube" type="box" pos="0 0 0.25" size="0.04 0.03 0.02"/>
      <body name="arm" pos="0 0 0.3">
        <joint name="j1" type="hinge" axis="0 1 0"/>
        <geom name="rod" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
        <geom name="egg" type="ellipsoid" pos="0.15 0 0" size="0.05 0.03 0.03"/>
        <geom name="ball" type="sphere" pos="0.3 0 0" size="0.025"/>
        <geom name="tip" type="mesh" mesh="tetra" pos="0.32 0 0"/>
        <geom name="hidden" type="sphere" size="0.1" group="4"/>
        <site name="tool" pos="0.35 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_any_mjcf_geoms(tmp_path):
    xml = tmp_path / "toy.xml"
    xml.write_text(MJCF)
    arm = armik.Arm.load(xml, site="tool")
    run = armik.solve(arm, arm.forward([0.3, -0.2]), method="dls")
    with pytest.raises(ArmikError, match="not a bundled model"):
        record(run, tmp_path / "x.rrd")
    path = record(run, tmp_path / "x.rrd", arm=arm)
    found = entities(path)
    kinds = {"post": "Cylinders3D", "cube": "Boxes3D", "rod": "Capsules3D", "egg": "Ellipsoids3D",
             "ball": "Ellipsoids3D", "tip": "Mesh3D"}
    for geom, archetype in kinds.items():
        body = "base" if geom in ("post", "cube") else "arm"
        entity = f"/dls/arm/{body}/{geom}"
        assert entity in found
        cols = {n for c in chunks(path, entity, static=True) for n in c.to_record_batch().schema.names}
        assert any(n.startswith(archetype + ":") for n in cols), (entity, cols)
    assert not any("floor" in e or "hidden" in e for e in found)  # planes and hidden groups are left out
    half = static_component(path, "/dls/arm/base/cube", "Boxes3D:half_sizes")
    np.testing.assert_allclose(half, [[0.04, 0.03, 0.02]], rtol=1e-6)


# --- 6. re-entrant, and spawn --------------------------------------------------------------

def test_does_not_touch_the_global_recording(tmp_path, ik_runs):
    theirs = rr.RecordingStream("someone_else")
    previous = rr.set_global_data_recording(theirs)
    try:
        mem = theirs.memory_recording()
        record(ik_runs[0], tmp_path / "a.rrd")
        assert rr.get_global_data_recording().get_recording_id() == theirs.get_recording_id()
        rr.log("theirs", rr.Scalars(1.0))
        data = mem.drain_as_bytes()
        assert b"theirs" in data and b"dls" not in data  # none of our data went to the user's recording
    finally:
        rr.set_global_data_recording(previous)


def test_concurrent_recordings(tmp_path, ik_runs):
    errors = []

    def work(k):
        try:
            record(ik_runs[k % 2], tmp_path / f"{k}.rrd")
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    for k in range(4):
        run, label = ik_runs[k % 2], ("dls", "sdls")[k % 2]
        assert entities(tmp_path / f"{k}.rrd") >= {f"/{label}/distance"}
        np.testing.assert_array_equal(scalars(tmp_path / f"{k}.rrd", f"/{label}/distance")[2], run.history.distance)


def test_spawn_opens_the_viewer_on_loopback(tmp_path, ik_runs, monkeypatch):
    calls = []

    class FakePopen:
        returncode = None

        def __init__(self, cmd, **kw):
            calls.append(cmd)

        def wait(self, timeout=None):
            raise rec_mod.subprocess.TimeoutExpired("rerun", timeout)  # the viewer keeps running

    monkeypatch.setattr(rec_mod.subprocess, "Popen", FakePopen)
    monkeypatch.setenv("DISPLAY", ":0")  # as on a desktop
    path = record(ik_runs[0], tmp_path / "v.rrd", spawn=True)
    assert calls and calls[0][-1] == str(path)
    assert calls[0][calls[0].index("--bind") + 1] == "127.0.0.1"
    temp = record(ik_runs[0], spawn=True)  # no path: a temporary file
    try:
        assert temp.is_file() and calls[1][-1] == str(temp)
    finally:
        temp.unlink()


def test_view_missing_file(tmp_path):
    with pytest.raises(ArmikError, match="no recording"):
        rec_mod.view(tmp_path / "nope.rrd")


def test_armik_record_is_callable_after_importing_the_module(tmp_path, ik_runs):
    import armik.recording  # noqa: F401  (the module has its own name: armik.record stays the function)

    path = armik.record(ik_runs[0], tmp_path / "m.rrd")
    assert "/dls/distance" in entities(path)


def test_runs_as_any_iterable_and_orientation(tmp_path, ik_runs):
    human = armik.Arm.load("human")
    posed = armik.solve(human, human.forward(human.q_home) + [0.05, 0.0, 0.0],
                        orientation=human.site_rotation(human.q_home))
    assert posed.history.orientation_error is not None
    path = record((r for r in [ik_runs[0], posed]), tmp_path / "g.rrd")
    _, _, err = scalars(path, "/dls_2/orientation_error")
    np.testing.assert_array_equal(err, posed.history.orientation_error)
    assert "Orientation error (rad)" in blueprint_views(path)
    assert "/dls/orientation_error" not in entities(path)


def test_rerun_switched_off(tmp_path, ik_runs, monkeypatch):
    monkeypatch.setenv("RERUN", "off")
    with pytest.raises(ArmikError, match="switched off"):
        record(ik_runs[0], tmp_path / "x.rrd")
    assert list(tmp_path.iterdir()) == []


# --- muscle-driven reaches ------------------------------------------------------------------

def check_muscles_read_back(path: Path, sim) -> None:
    ns = np.round(sim.time * 1e9).astype(np.int64)
    assert sim.muscles
    for i, name in enumerate(sim.muscles):
        timeline, index, act = scalars(path, f"/{sim.method}/muscles/{rr.escape_entity_path_part(name)}")
        assert timeline == "time"
        np.testing.assert_array_equal(index, ns)
        np.testing.assert_array_equal(act, sim.activation[:, i])
    assert blueprint_views(path)["Muscle activation (0-1)"] == "TimeSeries"


def test_muscle_activations_read_back(tmp_path):
    arm = armik.Arm.load("planar", muscles=True)
    sim = simulate_reach(arm, arm.forward(arm.q_home)[:2] + [0.1, 0.05], duration=0.5, hold=0.1)
    check_muscles_read_back(record(sim, tmp_path / "m.rrd"), sim)


@pytest.mark.skipif(not armik.myo.installed(), reason='needs myo-sim: pip install "armik[myo]"')
def test_myoarm_activations_read_back(tmp_path):
    arm = armik.Arm.load("myoarm")
    sim = simulate_reach(arm, arm.forward(arm.q_home) + [0.05, 0.05, 0.05], duration=0.8)
    check_muscles_read_back(record(sim, tmp_path / "myo.rrd", arm=arm), sim)


def test_slide_joints_are_recorded_in_metres(tmp_path):
    """A slide joint's series is its length (m) and the angle view says so; hinges stay in degrees."""
    arm = armik.Arm.load(Path(__file__).parent / "fixtures" / "slide_arm.xml", site="tool")
    q = arm.random_q(np.random.default_rng(5))
    run = armik.solve(arm, arm.forward(q))
    path = record(run, tmp_path / "slide.rrd", arm=arm)
    for j, jn in enumerate(arm.joint_names):
        values = scalars(path, f"/dls/joints/{jn}")[2]
        want = run.history.q[:, j] if j in arm.slides else np.degrees(run.history.q[:, j])
        np.testing.assert_array_equal(values, want)
    assert "Joint angles (deg; slide joints m)" in blueprint_views(path)


def test_a_scaled_bundled_arm_needs_the_arm(tmp_path):
    """A run of a bundled arm built with other options carries the same name: recording it without arm= would
    draw the default arm's geometry under it, so record refuses; with the arm it draws the run's."""
    tall = armik.Arm.load("human", height=1.95)
    run = armik.solve(tall, tall.forward(tall.q_home) + np.array([0.05, 0.05, 0.0]))
    assert run.arm == "human" and run.converged
    with pytest.raises(ArmikError, match="other than the default one"):
        record(run, tmp_path / "x.rrd")
    sim = simulate_reach(tall, tall.forward(tall.q_home) + np.array([0.05, 0.0, 0.05]), duration=0.2, hold=0.05)
    with pytest.raises(ArmikError, match="other than the default one"):
        record(sim, tmp_path / "y.rrd")
    record([run, sim], tmp_path / "z.rrd", arm=tall)
    default = armik.Arm.load("human")
    record(armik.solve(default, default.forward(default.q_home) + 0.05), tmp_path / "d.rrd")  # the default: fine


def test_an_arm_with_only_collision_geoms_is_drawn(tmp_path):
    """A robot whose visual meshes were left out keeps only its collision geoms (group 3): they are drawn
    rather than no arm at all; a model that has visual geoms keeps its group-3 geoms hidden (test_any_mjcf_geoms)."""
    xml = tmp_path / "bare_robot.xml"
    xml.write_text("""<mujoco><worldbody><geom name="base" type="cylinder" size="0.05 0.02" group="3"/>
      <body name="link1"><joint name="j1" axis="0 0 1"/>
        <geom name="c1" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" group="3"/>
        <body name="link2" pos="0.3 0 0"><joint name="j2" axis="0 0 1"/>
          <geom name="c2" type="capsule" fromto="0 0 0 0.25 0 0" size="0.02" group="3"/>
          <site name="tool" pos="0.25 0 0"/></body></body></worldbody></mujoco>""")
    arm = armik.Arm.load(xml, site="tool")
    run = armik.solve(arm, arm.forward([0.4, 0.6]))
    found = entities(record(run, tmp_path / "r.rrd", arm=arm))
    assert {"/dls/arm/link1/c1", "/dls/arm/link2/c2"} <= found, sorted(found)


def test_the_default_arm_is_loaded_once_per_thread_and_handed_out_as_loaded():
    """record() without arm= draws with the bundled arm: loaded once per thread (an Arm is single-threaded),
    and at its load posture every time, whatever the run drawn before did to it."""
    import threading

    from armik import recording

    fresh = armik.Arm.load("human")
    arm = recording._default_arm("human")
    arm.set_q(arm.q_home + 0.3)  # as drawing a run leaves it
    again = recording._default_arm("human")
    assert again is arm
    np.testing.assert_array_equal(again.data.qpos, fresh.data.qpos)
    np.testing.assert_array_equal(again.data.site_xpos, fresh.data.site_xpos)  # the kinematics too
    other = []
    t = threading.Thread(target=lambda: other.append(recording._default_arm("human")))
    t.start()
    t.join()
    assert other[0] is not arm


def test_a_pose_solve_draws_the_target_frame_and_the_hands(tmp_path):
    """A pose solve's recording has the target orientation's axes at the target (static) and the hand site's
    axes at every iteration, read back equal to the target rotation and to the forward kinematics of each
    history posture; the result carries its target orientation."""
    arm = armik.Arm.load("human")
    q = arm.random_q(np.random.default_rng(3))
    R = arm.site_rotation(q)
    r = armik.solve(arm, arm.forward(q), orientation=R)
    assert r.converged and r.target_orientation is not None
    target = np.empty(9)
    mujoco.mju_quat2Mat(target, r.target_orientation)
    np.testing.assert_allclose(target.reshape(3, 3), R, atol=1e-12)
    path = record(r, tmp_path / "pose.rrd")
    length = 0.15 * arm.max_reach
    vectors = np.array(static_component(path, "/dls/endpoint/target_frame", "Arrows3D:vectors"))
    np.testing.assert_allclose(vectors, length * R.T, atol=1e-6)  # the columns of R: its x, y, z axes
    timeline, index, rows = series(path, "/dls/endpoint/frame", "Arrows3D:vectors")
    assert timeline == "iteration" and list(index) == list(range(len(r.history.q)))
    for t, qt in enumerate(r.history.q):
        np.testing.assert_allclose(np.array(rows[t]), length * arm.site_rotation(qt).T, atol=1e-6)
    assert "/dls/endpoint/frame" not in entities(record(armik.solve(arm, arm.forward(q)), tmp_path / "pos.rrd"))
