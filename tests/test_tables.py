"""Results as tables: `to_frame()` round-trips the result's arrays (degrees where the column says so),
for armik's IK, mink through the same entry point and simulated reaches; `--csv` writes the same table."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import armik
from armik.cli import main

pd = pytest.importorskip("pandas", reason="the tables need pandas (pip install \"armik[analysis]\")")

Q0 = np.radians([10.0, 20.0, 30.0])


@pytest.fixture(scope="module")
def human_sim():
    return armik.simulate_reach(armik.Arm.load("human"), target=(0.51, -0.23, 1.45), duration=0.3, hold=0.05)


def check_history_columns(df, h, names) -> None:
    """Every array of the history is a column of the frame, converted as its name says."""
    assert len(df) == len(h) and list(df["iteration"]) == list(range(len(h)))
    for j, jn in enumerate(names):
        np.testing.assert_array_equal(df[f"{jn}_deg"].to_numpy(), np.degrees(h.q[:, j]))
    for k, axis in enumerate("xyz"):
        np.testing.assert_array_equal(df[f"endpoint_{axis}_m"].to_numpy(), h.endpoint[:, k])
    np.testing.assert_array_equal(df["distance_m"].to_numpy(), h.distance)
    np.testing.assert_array_equal(df["attempt"].to_numpy(), h.attempt)
    np.testing.assert_array_equal(df["sigma_min_m_per_rad"].to_numpy(), h.sigma_min)
    np.testing.assert_array_equal(df["manipulability"].to_numpy(), h.manipulability)


@pytest.mark.parametrize("method", ["dls", "pinv", "mink"])
def test_ik_frame_round_trips(planar, method):
    r = armik.solve(planar, (0.5, 0.5), q0=Q0, method=method)
    df = r.to_frame()
    check_history_columns(df, r.history, r.joint_names)
    assert set(df["method"]) == {method} and set(df["status"]) == {r.status.value} and set(df["arm"]) == {"planar"}
    np.testing.assert_allclose(df[[f"{jn}_deg" for jn in r.joint_names]].iloc[-1], np.degrees(r.q))
    np.testing.assert_allclose(df[[f"{jn}_deg" for jn in r.joint_names]].iloc[0], np.degrees(r.q0))
    assert df["distance_m"].iloc[-1] == pytest.approx(r.error)
    assert list(df[["target_x_m", "target_y_m"]].iloc[0]) == [0.5, 0.5]
    assert "orientation_error_rad" not in df


def test_history_frame_without_names_numbers_the_joints(planar):
    h = armik.solve(planar, (0.3, 0.4), q0=Q0).history
    df = h.to_frame()
    check_history_columns(df, h, ["q0", "q1", "q2"])


def test_frame_with_restarts_and_orientation():
    human = armik.Arm.load("human")
    target = human.forward(human.q_home) + [0.15, 0.05, 0.1]
    r = armik.solve(human, target, orientation=human.site_rotation(human.q_home))
    df = r.to_frame()
    check_history_columns(df, r.history, r.joint_names)
    np.testing.assert_array_equal(df["orientation_error_rad"].to_numpy(), r.history.orientation_error)
    assert len(r.joint_names) == 7 and all(f"{jn}_deg" in df for jn in r.joint_names)


def test_sim_frame_round_trips(human_sim):
    s = human_sim
    df = s.to_frame()
    assert len(df) == len(s.time)
    np.testing.assert_array_equal(df["time_s"].to_numpy(), s.time)
    for j, jn in enumerate(s.joint_names):
        np.testing.assert_array_equal(df[f"{jn}_deg"].to_numpy(), np.degrees(s.q[:, j]))
        np.testing.assert_array_equal(df[f"{jn}_desired_deg"].to_numpy(), np.degrees(s.q_desired[:, j]))
        np.testing.assert_array_equal(df[f"{jn}_deg_per_s"].to_numpy(), np.degrees(s.qvel[:, j]))
        np.testing.assert_array_equal(df[f"{jn}_torque_Nm"].to_numpy(), s.torque[:, j])
    for k, axis in enumerate("xyz"):
        np.testing.assert_array_equal(df[f"endpoint_{axis}_m"].to_numpy(), s.endpoint[:, k])
        np.testing.assert_array_equal(df[f"endpoint_desired_{axis}_m"].to_numpy(), s.endpoint_desired[:, k])
    np.testing.assert_array_equal(df["distance_m"].to_numpy(), s.distance)
    np.testing.assert_array_equal(df["moving"].to_numpy(), s.moving)
    assert df["hand_speed_m_per_s"].max() == pytest.approx(s.peak_speed)
    assert set(df["status"]) == {s.status.value} and set(df["controller"]) == {s.controller}


def test_frames_concatenate_into_a_sweep(planar):
    frames = [armik.solve(planar, t, q0=Q0, method=m).to_frame() for t in [(0.5, 0.5), (0.3, 0.4)]
              for m in ("dls", "sdls")]
    sweep = pd.concat(frames, ignore_index=True)
    assert len(sweep) == sum(len(f) for f in frames)
    assert sweep.groupby("method").size().to_dict() == {
        "dls": len(frames[0]) + len(frames[2]), "sdls": len(frames[1]) + len(frames[3])}


def test_reach_csv_is_the_frame(planar, tmp_path, capsys):
    csv = tmp_path / "reach.csv"
    assert main(["reach", "--method", "sdls", "--no-record", "--csv", str(csv)]) == 0
    assert f"table       {csv}" in capsys.readouterr().out
    written = pd.read_csv(csv)
    expected = armik.solve(planar, (0.5, 0.5), q0=Q0, method="sdls").to_frame()
    pd.testing.assert_frame_equal(written, expected, check_exact=False, rtol=1e-12)


def test_simulated_reach_csv_is_the_frame(tmp_path):
    csv = tmp_path / "sim.csv"
    assert main(["reach", "--simulate", "--duration", "0.3", "--hold", "0.05", "--no-record", "--csv", str(csv)]) == 0
    written = pd.read_csv(csv)
    sim = armik.simulate_reach(armik.Arm.load("planar"), (0.5, 0.5), duration=0.3, hold=0.05, q0=Q0)
    pd.testing.assert_frame_equal(written, sim.to_frame(), check_exact=False, rtol=1e-9, atol=1e-12)


def test_compare_csv_has_every_solve(tmp_path):
    import armik.compare as compare

    csv = tmp_path / "solves.csv"
    assert main(["compare", "--n", "3", "--arm", "planar", "--suite", "reachable", "lecture", "--methods", "dls",
                 "mink", "--out", str(tmp_path / "c.csv"), "--no-progress", "--csv", str(csv)]) == 0
    df = pd.read_csv(csv)
    table = pd.read_csv(tmp_path / "c.csv")
    assert len(df) == 2 * (3 + 1)  # two methods, 3 reachable tasks and the lecture's
    by = df.groupby(["suite", "method"])
    for _, row in table.iterrows():
        g = by.get_group((row["suite"], row["method"]))
        assert g["success"].mean() == pytest.approx(row["success_rate"])
        assert g["iterations"].median() == pytest.approx(row["iter_median"])
        assert (g["status"] == "converged").sum() == row["converged"]
    lecture = df[df["suite"] == "lecture"].iloc[0]
    assert [lecture["shoulder_start_deg"], lecture["elbow_start_deg"], lecture["wrist_start_deg"]] == \
        pytest.approx([10, 20, 30])
    again = armik.solve(armik.Arm.load("planar"), (0.5, 0.5), q0=Q0, method=lecture["method"], tol=1e-4)
    assert lecture["shoulder_deg"] == pytest.approx(np.degrees(again.q[0]))
    assert compare.solves_frame([]).empty


def test_without_pandas_the_error_names_the_extra_and_csv_still_works(planar, monkeypatch, tmp_path, capsys):
    r = armik.solve(planar, (0.5, 0.5), q0=Q0)
    expected = r.to_frame()
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now fails
    with pytest.raises(armik.ArmikError, match=r'armik\[analysis\]'):
        r.to_frame()
    columns = r.to_columns()  # the same columns as numpy arrays, no pandas needed
    assert list(columns) == list(expected.columns)
    assert main(["reach", "--no-record", "--csv", str(tmp_path / "r.csv")]) == 0
    monkeypatch.undo()
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "r.csv"), expected, check_exact=False, rtol=1e-12)


def test_to_columns_is_the_frame(planar, human_sim):
    r = armik.solve(planar, (0.3, 0.4), q0=Q0, method="lm")
    for result in (r, human_sim):
        df, cols = result.to_frame(), result.to_columns()
        assert list(df.columns) == list(cols)
        for name, values in cols.items():
            assert list(df[name]) == list(values), name
