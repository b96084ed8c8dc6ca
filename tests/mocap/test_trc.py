"""OpenSim TRC: the real BTK file, the round trip through gaitlab's writer, bad files, the CLI."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gaitlab import skeleton
from gaitlab.cli import app
from gaitlab.errors import InputError, MotionFileError, OutputError
from gaitlab.gait.motion import read_motion
from gaitlab.mocap.trc import TRC_HEADER_FIELDS, even_times, read_trc, write_trc, z_up_to_y_up

DATA = Path(__file__).resolve().parents[1] / "data" / "mocap"
REAL = DATA / "trc_btk_gait.trc"


def test_real_trc_header_quirk_units_and_rate(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING):
        trial = read_trc(REAL)
    assert "header says 66 markers but 33 are labelled" in caplog.text
    assert trial.rate_hz == 100.0 and trial.n_frames == 487 and trial.first_frame == 1
    assert len(trial.markers) == 33 and "R.Knee.Medial" in trial.markers
    np.testing.assert_allclose(trial.time_s[:3], [0.0, 0.01, 0.02])
    # mm in the file → m: frame 160 (1.59 s) has R.ASIS at 1789.75476, 114.15427, 878.27441 mm
    np.testing.assert_allclose(trial.markers["R.ASIS"][159], [1.78975476, 0.11415427, 0.87827441])
    # frame 1 has values only in unlabelled columns: every labelled marker is a gap there
    assert all(np.isnan(v[0]).all() for v in trial.markers.values())


def _walk(n: int = 50) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1)
    time_s = 0.5 + np.arange(n) / 60.0
    kp = rng.normal(0.0, 0.4, (n, skeleton.N_KEYPOINTS, 3))
    kp[5:9, 3] = np.nan
    return time_s, kp


@pytest.mark.parametrize("units", ["m", "mm"])
def test_round_trip_header_units_rate(tmp_path: Path, units: str) -> None:
    time_s, kp = _walk()
    out = tmp_path / "walk.trc"
    write_trc(out, time_s, kp, units=units)
    lines = out.read_text().splitlines()
    assert lines[0] == "PathFileType\t4\t(X/Y/Z)\twalk.trc"
    assert lines[1].split("\t") == list(TRC_HEADER_FIELDS)
    values = lines[2].split("\t")
    assert values[:6] == ["60.00", "60.00", "50", "19", units, "60.00"]
    assert values[6] == "31" and values[7] == "50"  # 0.5 s at 60 Hz is frame 31
    assert lines[3].split("\t")[:3] == ["Frame#", "Time", "pelvis"]
    assert lines[4].split("\t")[2:5] == ["X1", "Y1", "Z1"] and lines[5] == ""
    back = read_trc(out)
    assert back.rate_hz == pytest.approx(60.0)
    np.testing.assert_allclose(back.time_s, time_s, atol=1e-6)
    got = np.stack([back.markers[k] for k in skeleton.KEYPOINTS], axis=1)
    np.testing.assert_allclose(got, z_up_to_y_up(kp), atol=2e-6, equal_nan=True)


def test_y_up_is_a_rotation() -> None:
    p = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_allclose(z_up_to_y_up(p), [[1.0, 3.0, -2.0]])  # up (z) becomes y


def test_exported_trc_maps_back_onto_the_keypoints(tmp_path: Path) -> None:
    motion = read_motion(DATA / "c3d_qualisys_cgm24_gait1_with_events.c3d")
    out = tmp_path / "cgm.trc"
    write_trc(out, motion.time_s, motion.keypoints_m, units="mm")
    again = read_motion(out)  # gaitlab's own names, Y up in the file → turned Z up again
    assert again.info["marker_set_key"] == "gaitlab"
    assert "turned Z up" in again.info["vertical"]
    np.testing.assert_allclose(again.keypoints_m, motion.keypoints_m, atol=1e-5, equal_nan=True)
    np.testing.assert_allclose(again.time_s, motion.time_s, atol=1e-6)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("hello\n", "not a TRC file"),
        (
            "PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\t"
            "Units\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n100\t100\t1\t1\tfurlong\t"
            "100\t1\t1\nFrame#\tTime\tA\t\t\n\t\tX1\tY1\tZ1\n\n1\t0\t1\t2\t3\n",
            "Units is 'furlong'",
        ),
        (
            "PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\t"
            "Units\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n100\t100\t1\t1\tmm\t"
            "100\t1\t1\nFrame#\tTime\tA\t\t\n\t\tX1\tY1\tZ1\n\n1\t0\t1\tx\t3\n",
            "line 7 holds a value that is not a number",
        ),
        (
            "PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\t"
            "Units\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\ninf\t100\t1\t1\tmm\t"
            "100\t1\t1\nFrame#\tTime\tA\t\t\n\t\tX1\tY1\tZ1\n\n1\t0\t1\t2\t3\n",
            "DataRate is inf, expected a positive rate",
        ),
        (
            "PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\t"
            "Units\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n100\t100\t1\t1\tmm\t"
            "100\t1\t1\nFrame#\tTime\tA\t\t\n\t\tX1\tY1\tZ1\n\n1\t1e308\t1\t2\t3\n",
            "the Time column must increase",
        ),
    ],
)
def test_bad_trc_files(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.trc"
    path.write_text(text)
    with pytest.raises(MotionFileError, match=match):
        read_trc(path)
    with pytest.raises(MotionFileError, match="does not exist"):
        read_trc(tmp_path / "absent.trc")


def test_a_label_written_twice_keeps_both(tmp_path: Path) -> None:
    path = tmp_path / "twice.trc"
    path.write_text(
        "PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\t"
        "Units\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n100\t100\t1\t2\tmm\t"
        "100\t1\t1\nFrame#\tTime\tA\t\t\tA\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n\n"
        "1\t0\t1\t2\t3\t4\t5\t6\n"
    )
    trial = read_trc(path)
    np.testing.assert_allclose(trial.markers["A"], [[0.001, 0.002, 0.003]])
    np.testing.assert_allclose(trial.markers["A_2"], [[0.004, 0.005, 0.006]])


def test_write_refuses_bad_input(tmp_path: Path) -> None:
    time_s, kp = _walk()
    with pytest.raises(InputError, match="units"):
        write_trc(tmp_path / "a.trc", time_s, kp, units="cm")
    with pytest.raises(InputError, match="evenly spaced"):
        write_trc(tmp_path / "a.trc", time_s[::-1].copy(), kp)
    write_trc(tmp_path / "a.trc", time_s, kp)
    with pytest.raises(OutputError, match="exists"):
        write_trc(tmp_path / "a.trc", time_s, kp)


def test_cli_metrics_on_trc_with_export(tmp_path: Path) -> None:
    out = tmp_path / "trc.metrics"
    res = CliRunner().invoke(
        app,
        ["metrics", str(REAL), "-o", str(out), "--export-trc", str(tmp_path / "k.trc")],
    )
    assert res.exit_code == 0, res.output
    assert (out / "summary.json").is_file()
    back = read_trc(tmp_path / "k.trc")
    assert set(skeleton.KEYPOINTS) <= set(back.markers) and back.rate_hz == pytest.approx(100.0)
    again = tmp_path / "again.metrics"
    res = CliRunner().invoke(
        app,
        ["metrics", str(REAL), "-o", str(again), "--export-trc", str(tmp_path / "k.trc")],
    )
    assert res.exit_code == 2 and "exists (pass --overwrite" in res.output
    assert not again.exists()  # refused before any table was written


def test_cli_exports_of_jittered_trajectories(tmp_path: Path) -> None:
    motion = read_motion(REAL)
    jitter = np.random.default_rng(0).uniform(-0.002, 0.002, len(motion.time_s))  # ±2 ms
    table = tmp_path / "jittered.csv"
    skeleton.keypoints_to_table(motion.time_s + jitter, motion.keypoints_m).to_csv(
        table, index=False
    )
    trc = tmp_path / "k.trc"
    res = CliRunner().invoke(app, ["metrics", str(table), "-o", str(tmp_path / "a"),
                                   "--export-trc", str(trc)])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert read_trc(trc).rate_hz == pytest.approx(100.0, rel=0.01)  # resampled onto even times
    res = CliRunner().invoke(app, ["metrics", str(table), "-o", str(tmp_path / "b"),
                                   "--export-c3d", str(tmp_path / "k.c3d")])  # fmt: skip
    assert res.exit_code == 2 and "evenly spaced" in res.output
    assert not (tmp_path / "b").exists()  # refused before any table was written


def test_even_times_keeps_gaps_and_frames() -> None:
    time_s = np.array([0.0, 0.033, 0.067, 0.100, 0.166])  # jitter and a dropped frame
    kp = np.arange(5, dtype=float)[:, None, None] * np.ones((5, 1, 3))
    kp[3] = np.nan
    even, out = even_times(time_s, kp)
    np.testing.assert_allclose(even, np.arange(5) * 0.0335, atol=1e-12)
    assert out[0, 0, 0] == 0.0  # on a frame: that frame
    assert np.isnan(out[3]).all()  # between a seen frame and a gap: a gap


def test_analyze_exports_trc(short_session: Path, tiny_models: Path, tmp_path: Path) -> None:
    import pandas as pd

    from gaitlab.analyze import AnalyzeConfig, analyze_session

    config = AnalyzeConfig(
        model_dir=str(tiny_models), conf_threshold=0.0, report_formats=(), export_trc=True
    )
    out = tmp_path / "s.gaitlab"
    analyze_session(short_session, out, config=config, progress=False)
    back = read_trc(out / "keypoints.trc")
    traj = pd.read_csv(out / "trajectories.csv")
    assert back.rate_hz == pytest.approx(30.0, rel=0.02)  # the median stamp interval
    first = np.array([traj[f"pelvis_{a}"].iloc[0] for a in "xyz"])
    np.testing.assert_allclose(back.markers["pelvis"][0], z_up_to_y_up(first[None])[0], atol=1e-6)


def test_trc_drives_the_simulator_with_a_mapping_file(tmp_path: Path) -> None:
    from gaitlab.simulate import Scenario
    from gaitlab.simulate.recorded import recorded_motion

    base = recorded_motion(Scenario(seed=1, duration_s=8.0, motion_file=str(REAL)))  # loops
    assert len(base.cycles) >= 2 and np.isfinite(base.keypoints_walker_m).all()
    # --markers: the ankles on the heel markers instead (they sit lower than the malleoli)
    mapping = tmp_path / "heels.toml"
    mapping.write_text('l_ankle = "L.Heel"\nr_ankle = "R.Heel"\n')
    sc = Scenario(seed=1, duration_s=8.0, motion_file=str(REAL), motion_markers=str(mapping))
    heels = recorded_motion(sc)
    k = skeleton.KEYPOINT_INDEX["l_ankle"]
    assert heels.keypoints_walker_m[:, k, 2].min() < base.keypoints_walker_m[:, k, 2].min() - 0.02
    with pytest.raises(InputError, match="needs a motion_file"):
        Scenario(motion_markers=str(mapping))


def test_pose2sim_names_recognised(tmp_path: Path) -> None:
    # A Pose2Sim-style TRC (HALPE names, m, Y up), written by hand from gaitlab's own TRC.
    motion = read_motion(DATA / "c3d_qualisys_cgm24_gait1_with_events.c3d")
    ours = tmp_path / "ours.trc"
    write_trc(ours, motion.time_s, motion.keypoints_m)
    names = {"pelvis": "Hip", "neck": "Neck", "l_hip": "LHip", "r_hip": "RHip",
             "l_knee": "LKnee", "r_knee": "RKnee", "l_heel": "LHeel", "r_heel": "RHeel",
             "l_toe": "LBigToe", "r_toe": "RBigToe", "l_shoulder": "LShoulder",
             "r_shoulder": "RShoulder"}  # fmt: skip
    lines = ours.read_text().splitlines()
    header = lines[3].split("\t")
    lines[3] = "\t".join(names.get(h, h.replace("_", "")) for h in header)
    p2s = tmp_path / "pose2sim.trc"
    p2s.write_text("\n".join(lines) + "\n")
    again = read_motion(p2s)
    assert again.info["marker_set_key"] == "pose2sim"
    for k in names:
        i = skeleton.KEYPOINT_INDEX[k]
        np.testing.assert_allclose(again.keypoints_m[:, i], motion.keypoints_m[:, i], atol=1e-5)


def test_an_export_onto_a_folder_is_refused_even_with_overwrite(tmp_path: Path) -> None:
    """--overwrite would otherwise replace the folder and all it holds with the one file."""
    from gaitlab.errors import OutputError
    from gaitlab.mocap.c3d import write_c3d

    folder = tmp_path / "exports"
    folder.mkdir()
    (folder / "keep.txt").write_text("a clinician's file")
    time_s, kp = _walk()
    with pytest.raises(OutputError, match=r"TRC file .*exports is a folder"):
        write_trc(folder, time_s, kp, overwrite=True)
    with pytest.raises(OutputError, match=r"C3D file .*exports is a folder"):
        write_c3d(folder, time_s, kp, None, overwrite=True)
    assert (folder / "keep.txt").read_text() == "a clinician's file"
