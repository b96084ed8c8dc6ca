import json
import shutil

import numpy as np
import pandas as pd
import pytest
from support.bags import gait_camera_only

from gaitlab import skeleton
from gaitlab.analyze import AnalyzeConfig, analyze_session, default_output_dir
from gaitlab.cli import main
from gaitlab.errors import BagError, InputError, OutputError


def _config(models, **kw):
    # untrained models give near-zero confidences: keep every keypoint for the plumbing tests
    return AnalyzeConfig(model_dir=str(models), conf_threshold=0.0, report_formats=(), **kw)


def test_analyze_writes_a_complete_session_folder(short_session, tiny_models, tmp_path):
    out = tmp_path / "s.gaitlab"
    result = analyze_session(short_session, out, config=_config(tiny_models), progress=False)
    assert result.out_dir == out
    names = {p.name for p in out.iterdir()}
    assert {"trajectories.csv", "trajectories_raw.csv", "keypoints_2d.csv", "run.json"} <= names
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left

    run = json.loads((out / "run.json").read_text())
    assert run["frame_sets"]["analysed"] == 45  # 1.5 s at 30 fps, nothing dropped
    assert run["frames"]["trajectories"] == "walker"
    assert len(run["models"]) == 2 and all(len(m["sha256"]) == 64 for m in run["models"])
    lift = run["models"][1]
    assert lift["window_frames"] >= 1
    assert (lift["window_interval_s"] > 0) if lift["window_frames"] > 1 else (
        lift["window_interval_s"] is None)
    assert run["config"]["filter"] == "lowpass" and len(run["config_fingerprint"]) == 64
    despike = run["toe_despike"]  # the toes' spikes, before the low-pass
    assert despike["k_mad"] > 0 and set(despike["replaced_fraction"]) == {"l_toe", "r_toe"}
    assert all(0.0 <= v <= 1.0 for v in despike["replaced_fraction"].values())
    edge = run["unseen_at_the_top_edge"]  # ankles beyond the gait image's top edge
    assert edge["band_px"] > 0 and set(edge["fraction"]) == {"l_ankle", "r_ankle"}
    feet = run["feet_off_their_2d_px"]  # the 3D feet projected back onto their 2D points
    assert set(feet["median"]) == {"l_ankle", "l_toe", "r_ankle", "r_toe"}
    assert all(v < feet["limit_px"] for v in feet["median"].values() if v is not None)
    assert run["input_sha256"] and run["input"]["calibration_source"]
    assert {"read_decode", "preprocess", "pose", "filter", "total"} <= set(run["timings_s"])
    assert run["threads"]["decode"] == 1  # a raw bag is read and decoded in the reader's thread

    traj = pd.read_csv(out / "trajectories.csv")
    assert list(traj.columns) == skeleton.trajectory_columns()
    truth_dir = short_session.with_suffix(".truth")
    truth = pd.read_csv(truth_dir / "trajectories_walker.csv")
    start_ns = json.loads((truth_dir / "scenario.json").read_text())["start_stamp_ns"]
    # one row per frame set; both time bases are stamps less a stated origin
    shift_s = (run["time_origin_ns"] - start_ns) * 1e-9
    np.testing.assert_allclose(traj["time_s"] + shift_s, truth["time_s"], atol=1e-6)
    kp2d = pd.read_csv(out / "keypoints_2d.csv")
    assert set(skeleton.pixel_columns("gait_camera")) <= set(kp2d.columns)


def test_existing_output_is_refused_then_replaced_atomically(short_session, tiny_models, tmp_path):
    out = tmp_path / "s.gaitlab"
    analyze_session(short_session, out, config=_config(tiny_models), progress=False)
    first = (out / "run.json").read_bytes()
    with pytest.raises(OutputError, match="exists"):
        analyze_session(short_session, out, config=_config(tiny_models), progress=False)
    assert (out / "run.json").read_bytes() == first
    analyze_session(
        short_session, out, config=_config(tiny_models), progress=False, overwrite=True
    )
    assert (out / "run.json").read_bytes() != first  # its timings differ
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # nothing left over


def test_failure_midway_leaves_the_previous_result(short_session, tiny_models, tmp_path):
    out = tmp_path / "s.gaitlab"
    analyze_session(short_session, out, config=_config(tiny_models), progress=False)
    first = (out / "run.json").read_bytes()
    broken = tmp_path / "broken_models"
    shutil.copytree(tiny_models, broken)
    (broken / "lift3d.onnx").write_bytes(b"not an onnx file")
    with pytest.raises(Exception):  # noqa: B017  (the model error type is the pose stage's)
        analyze_session(short_session, out, config=_config(broken), progress=False, overwrite=True)
    assert (out / "run.json").read_bytes() == first


def test_filters_are_selectable_and_recorded(short_session, tiny_models, tmp_path):
    raw = None
    for name in ("none", "one_euro", "lowpass"):
        out = tmp_path / name
        analyze_session(
            short_session, out, config=_config(tiny_models, filter=name), progress=False
        )
        run = json.loads((out / "run.json").read_text())
        assert run["config"]["filter"] == name
        traj = pd.read_csv(out / "trajectories.csv")
        if name == "none":
            raw = traj
            pd.testing.assert_frame_equal(traj, pd.read_csv(out / "trajectories_raw.csv"))
        else:
            # The tiny untrained model's output barely moves: any change shows the filter ran.
            assert not np.array_equal(traj["l_heel_x"], raw["l_heel_x"])
            assert run["jitter_m_s2"]["filtered"] < run["jitter_m_s2"]["raw"]


def test_overlay_strip_is_written(short_session, tiny_models, tmp_path):
    import cv2

    out = tmp_path / "o"
    analyze_session(
        short_session, out, config=_config(tiny_models, overlay_frames=3), progress=False
    )
    from gaitlab.analyze.overlay import draw_legend

    strip = cv2.imread(str(out / "overlay.png"))
    assert strip is not None and strip.shape[1] == 3 * 320  # three frame sets side by side
    from gaitlab.pose.thresholds import ConfidenceThresholds

    legend_px = draw_legend(3 * 320, thresholds=ConfidenceThresholds.uniform(0.0, "user")).shape[0]
    # posture above gait, each 640×480 scaled to 320 wide, then the legend along the bottom
    assert strip.shape[0] == 480 + legend_px


def test_default_output_dir_is_beside_the_session(tmp_path):
    assert default_output_dir(tmp_path / "a.bag") == tmp_path / "a.gaitlab"
    assert default_output_dir(tmp_path / "ros2session") == tmp_path / "ros2session.gaitlab"


def test_bad_config_values_name_the_parameter():
    with pytest.raises(InputError, match="filter must be one of lowpass, one_euro, none"):
        AnalyzeConfig(filter="kalman")
    with pytest.raises(InputError, match="unknown topic override 'depth'"):
        AnalyzeConfig(topics={"depth": "/x"})
    assert AnalyzeConfig(threads=1).fingerprint() == AnalyzeConfig(threads=2).fingerprint()
    assert AnalyzeConfig(cutoff_hz=5).fingerprint() != AnalyzeConfig().fingerprint()


def test_a_new_analysis_revision_changes_the_fingerprint(monkeypatch):
    """A batch analyses again what an older gaitlab analysed with the same options."""
    from gaitlab.analyze import config as config_module

    before = AnalyzeConfig().fingerprint()
    monkeypatch.setattr(config_module, "ANALYSIS_REVISION", "a later revision")
    assert AnalyzeConfig().fingerprint() != before


def test_the_toe_despike_runs_with_the_low_pass_only():
    from gaitlab.analyze.pipeline import filter_track
    from gaitlab.skeleton import KEYPOINT_INDEX, N_KEYPOINTS

    t = np.arange(0.0, 3.0, 1 / 30)
    kp = np.zeros((len(t), N_KEYPOINTS, 3))
    kp[:, :, 0] = t[:, None]  # everything walking at 1 m/s
    kp[:, KEYPOINT_INDEX["l_toe"], 0] += 0.15
    kp[40, KEYPOINT_INDEX["l_toe"]] += [0.0, 0.12, 0.0]  # a spike
    low, replaced = filter_track(t, kp, config=AnalyzeConfig())
    assert replaced is not None and replaced["l_toe"] == pytest.approx(1 / len(t))
    assert abs(low[40, KEYPOINT_INDEX["l_toe"], 1]) < 0.005
    for name in ("one_euro", "none"):
        out, replaced = filter_track(t, kp, config=AnalyzeConfig(filter=name))
        assert replaced is None
        assert out[40, KEYPOINT_INDEX["l_toe"], 1] > 0.01  # left to the causal filter, or raw


def test_not_a_bag_is_a_one_line_error(tmp_path, tiny_models, capsys):
    bogus = tmp_path / "notes.bag"
    bogus.write_text("this is not a bag")
    with pytest.raises(BagError):
        analyze_session(bogus, config=_config(tiny_models), progress=False)
    code = main(["analyze", str(bogus), "--model-dir", str(tiny_models), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("error: ") and "notes.bag" in err and "\n" not in err
    assert not (tmp_path / "notes.gaitlab").exists()


def test_truncated_bag_is_a_one_line_error(short_session, tiny_models, tmp_path, capsys):
    # a bag cut short is analysed as far as it goes (tests/bags/test_truncated_bags.py); one cut
    # before its first complete message is refused
    cut = tmp_path / "cut.bag"
    data = short_session.read_bytes()
    cut.write_bytes(data[:6000])
    code = main(["analyze", str(cut), "--model-dir", str(tiny_models), "--quiet", "--no-report"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith("error: ") and "cut.bag" in err and "\n" not in err
    assert not (tmp_path / "cut.gaitlab").exists()


def test_missing_session_and_unwritable_output(tmp_path, tiny_models, short_session):
    with pytest.raises(InputError, match="does not exist"):
        analyze_session(tmp_path / "nope.bag", config=_config(tiny_models), progress=False)
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="cannot create folder"):
        analyze_session(
            short_session, blocker / "out", config=_config(tiny_models), progress=False
        )


def test_analyze_reads_a_smart_walker_database_trial(short_session, tiny_models, tmp_path):
    from gaitlab.bags.read import SessionReader
    from gaitlab.bags.swdb import write_swdb_trial
    from gaitlab.bags.sync import iter_frame_sets

    with SessionReader(short_session) as reader:
        rig = reader.rig
        sets = list(iter_frame_sets(reader))[:20]
    trial = write_swdb_trial(
        tmp_path / "db",
        rig=rig,
        time_ns=np.array([fs.time_ns for fs in sets]),
        posture_depth_mm=[fs.posture_depth for fs in sets],
        gait_depth_mm=[fs.gait_depth for fs in sets],
    )
    out = tmp_path / "trial.gaitlab"
    result = analyze_session(trial, out, config=_config(tiny_models), progress=False)
    run = result.run
    assert run["frame_sets"]["analysed"] == 20
    assert run["input"]["kind"] == "smart_walker_database_trial"
    assert any("depth only" in w for w in run["warnings"])
    assert len(pd.read_csv(out / "trajectories.csv")) == 20


def test_shipped_models_filtered_trajectories_are_accurate_and_smooth(short_session, tmp_path):
    """Issue 4's accuracy check on a short held-out session (seed 11 is not a training seed).

    Filtered MPJPE must not be worse than the model card's frame-wise figure (a 25 % margin for
    a 1.5 s session), and the filter must remove most of the raw output's jitter. The causal
    One-Euro filter (the paper's parameters) lags the motion: on the six held-out 30 s sessions
    of the model card it reads 29.7 mm where the zero-phase low-pass reads 18.2 and the raw
    output 18.9, so it is allowed 60 % over the card.
    """
    from gaitlab.evaluation.accuracy import compare_to_truth
    from gaitlab.pose.onnx import DEFAULT_MODEL_DIR

    card = json.loads((DEFAULT_MODEL_DIR / "evaluation.json").read_text())
    card_mpjpe_mm = card["rows"]["default model"]["mpjpe_mm"]
    out = tmp_path / "shipped"
    for name in ("lowpass", "one_euro"):
        analyze_session(
            short_session, out, config=AnalyzeConfig(filter=name, report_formats=()),
            progress=False, overwrite=True,
        )
        cmp_ = compare_to_truth(out, short_session.with_suffix(".truth"))
        filt, raw = cmp_["filtered"], cmp_["raw"]
        margin = 1.6 if name == "one_euro" else 1.25
        assert filt["mpjpe_mm"] <= margin * card_mpjpe_mm, (name, filt["mpjpe_mm"], card_mpjpe_mm)
        assert filt["jitter_m_s2"] < 0.6 * raw["jitter_m_s2"], (name, filt, raw)


@pytest.fixture(scope="module")
def legs_bag(short_session, tmp_path_factory):
    """The short session with the gait camera only (no posture camera topics at all)."""
    half = tmp_path_factory.mktemp("single_camera") / "legs.bag"
    gait_camera_only(short_session, half)
    return half


def test_single_camera_analyses_the_legs_alone(legs_bag, tiny_models, tmp_path):
    half = legs_bag
    with pytest.raises(BagError, match=r"has only the gait_camera.*--single-camera"):
        analyze_session(half, config=_config(tiny_models), progress=False)

    out = tmp_path / "legs.gaitlab"
    config = _config(tiny_models, single_camera=True)
    result = analyze_session(half, out, config=config, progress=False)
    run = json.loads((out / "run.json").read_text())
    assert run["frame_sets"]["analysed"] == 45
    assert run["cameras_used"] == ["gait_camera"]
    upper = list(skeleton.CAMERA_KEYPOINTS["posture_camera"])
    assert run["keypoints_left_out"] == upper
    note = next(w for w in result.warnings if w.startswith("single camera:"))
    assert "posture_camera missing" in note and "pelvis" in note and "\n" not in note

    traj = pd.read_csv(out / "trajectories_raw.csv")
    kp2d = pd.read_csv(out / "keypoints_2d.csv")
    for name in upper:
        assert traj[[f"{name}_x", f"{name}_y", f"{name}_z"]].isna().all().all(), name
        assert (traj[f"{name}_conf"] == 0).all()
    assert not kp2d[[c for c in kp2d.columns if c.startswith("posture_camera")
                     and c.endswith("_visible")]].to_numpy().any()
    # a leg keypoint is kept exactly where the model found it in the gait camera's image
    lower = skeleton.CAMERA_KEYPOINTS["gait_camera"]
    for name in lower:
        seen = kp2d[f"gait_camera_{name}_visible"].to_numpy() == 1
        np.testing.assert_array_equal(traj[f"{name}_z"].notna().to_numpy(), seen, err_msg=name)
    assert traj[[f"{name}_z" for name in lower]].notna().to_numpy().any()
    # the metrics engine needs the pelvis to find the vertical: the run says why none came
    assert run["metrics_error"] and "pelvis" in run["metrics_error"]


def test_single_camera_with_the_shipped_models_tracks_the_legs(legs_bag, tmp_path):
    out = tmp_path / "legs.gaitlab"
    main_args = ["analyze", str(legs_bag), "--out", str(out), "--single-camera", "--quiet"]
    assert main(main_args) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["cameras_used"] == ["gait_camera"]
    # 1.5 s hold two heel strikes: the legs alone find the frame and the events (no "cannot
    # find the vertical"), but no whole cycle.
    assert "0 valid gait cycles" in run["metrics_error"]
    assert "vertical" not in run["metrics_error"]
    traj = pd.read_csv(out / "trajectories.csv")
    for name in skeleton.CAMERA_KEYPOINTS["gait_camera"]:  # knees, ankles, toes
        assert traj[f"{name}_z"].notna().mean() >= 0.5, name
    assert traj["pelvis_z"].isna().all() and traj["neck_z"].isna().all()
