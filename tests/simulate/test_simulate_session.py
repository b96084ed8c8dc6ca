"""Whole simulated sessions: the bag holds exactly the rendered frames, the calibration and the
stamps; the truth folder is complete and right; failures leave nothing behind."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rosbags.highlevel import AnyReader
from scipy.spatial.transform import Rotation

from gaitlab.bags import images
from gaitlab.errors import InputError, OutputError
from gaitlab.io.atomic import OUTPUT_MARKER
from gaitlab.simulate import motion as motion_mod
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import (
    START_STAMP_NS,
    TRUTH_FILES,
    load_truth,
    plan_session,
    render_frame,
    simulate_session,
    truth_path,
)
from gaitlab.skeleton import CAMERAS, KEYPOINTS, pixel_columns, trajectory_columns

SIZE = (96, 72)


def _read(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    with AnyReader([path]) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return out


@pytest.mark.parametrize(
    "fmt, compressed", [("ros1", False), ("mcap", True), ("sqlite3", False)]
)
def test_bag_holds_the_rendered_frames_calibration_and_stamps(tmp_path, fmt, compressed):
    scenario = Scenario(duration_s=1.0, seed=4, stamp_jitter_ms=2.0, camera_offset_ms=12.0)
    out = tmp_path / "s.bag"
    truth = simulate_session(out, scenario, fmt=fmt, compressed=compressed, workers=1,
                             progress=False, render_size=SIZE)
    bag = out if fmt == "ros1" else tmp_path / "s"
    assert truth.bag_path == bag and bag.exists() and truth.truth_dir == tmp_path / "s.truth"
    msgs = _read(bag)
    plan, _ = plan_session(scenario, render_size=SIZE)
    n = plan.timing.n_frames
    for cam in CAMERAS:
        suffix = ("/color/image_raw/compressed", "/depth/image_raw/compressedDepth") if \
            compressed else ("/color/image_raw", "/depth/image_raw")
        col, dep = msgs[f"/{cam}{suffix[0]}"], msgs[f"/{cam}{suffix[1]}"]
        assert len(col) == len(dep) == n
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in col]
        np.testing.assert_array_equal(stamps, plan.timing.stamp_ns[cam])
        assert [t for t, _ in col] == stamps  # bag time = header stamp
        info = msgs[f"/{cam}/color/camera_info"][0][1]
        k = plan.rig.camera(cam).intrinsics
        kmat = info.K if fmt == "ros1" else info.k
        np.testing.assert_allclose(np.asarray(kmat).reshape(3, 3), k.matrix)
        assert (info.width, info.height) == SIZE
        for i in (0, n // 2, n - 1):
            frame = render_frame(plan, i)
            got_d = images.decode_depth(dep[i][1])
            np.testing.assert_array_equal(got_d, frame.depth[cam])  # raw or PNG: exact
            got_c = images.decode_color(col[i][1])
            if compressed:
                # JPEG (deterministic in OpenCV) of exactly the rendered frame, within its loss.
                np.testing.assert_array_equal(got_c, images.decode_color(col[i][1]))
                assert bytes(col[i][1].data) == bytes(images.encode_jpeg(frame.color[cam]))
                mse = np.mean((got_c.astype(float) - frame.color[cam].astype(float)) ** 2)
                assert 10 * np.log10(255**2 / mse) > 28.0  # PSNR, dB
            else:
                np.testing.assert_array_equal(got_c, frame.color[cam])
    # The gait camera's constant offset (12 ms) shows in the stamps, jitter on top.
    diff = (plan.timing.stamp_ns["gait_camera"] - plan.timing.stamp_ns["posture_camera"]) / 1e6
    assert np.median(diff) == pytest.approx(12.0, abs=1.5) and diff.std() > 0.5
    # Extrinsics in /tf_static match the rig exactly.
    tf = msgs["/tf_static"][0][1].transforms
    for t in tf:
        cam = t.child_frame_id.removesuffix("_optical_frame")
        m = plan.rig.camera(cam).walker_from_camera
        q = [t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
             t.transform.rotation.w]
        np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), m[:3, :3], atol=1e-9)
        v = t.transform.translation
        np.testing.assert_allclose([v.x, v.y, v.z], m[:3, 3], atol=1e-12)
    assert len(msgs["/odom"]) == n


def test_truth_folder_layout_and_frames(tmp_path):
    scenario = Scenario(duration_s=1.5, seed=2, drop_rate=0.15, path="left")
    out = tmp_path / "walk.bag"
    truth = simulate_session(out, scenario, workers=1, progress=False, render_size=SIZE)
    folder = truth_path(out)
    assert sorted(p.name for p in folder.iterdir()) == sorted([*TRUTH_FILES, OUTPUT_MARKER])
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    meta = json.loads((folder / "scenario.json").read_text())
    assert meta["scenario"] == scenario.to_dict() and meta["seed"] == 2
    assert meta["start_stamp_ns"] == START_STAMP_NS
    n = meta["frame_slots"]
    for cam in CAMERAS:
        kept = n - len(meta["dropped"][cam]["color"])
        assert meta["frame_counts"][f"/{cam}/color/image_raw"] == kept
        assert 0 < kept < n  # some images were dropped
    walker = truth.trajectories_walker
    assert list(walker.columns) == trajectory_columns() and len(walker) == n
    assert list(truth.keypoints_2d.columns) == [
        "time_s", *pixel_columns("posture_camera"), *pixel_columns("gait_camera")
    ]
    # time_s = (stamp − start) / 1e9 of the posture camera.
    plan, motion = plan_session(scenario, render_size=SIZE)
    np.testing.assert_allclose(walker["time_s"],
                               (plan.timing.stamp_ns["posture_camera"] - START_STAMP_NS) / 1e9,
                               atol=1e-9)
    # Keypoints are the motion at those times, and the camera table is the rig's transform.
    xyz = [f"{k}_{a}" for k in KEYPOINTS for a in "xyz"]
    kp = walker[xyz].to_numpy().reshape(n, 19, 3)
    np.testing.assert_allclose(kp, motion.sample(walker["time_s"].to_numpy()), atol=1e-6)
    cam_kp = truth.trajectories_posture_camera[xyz].to_numpy().reshape(n, 19, 3)
    np.testing.assert_allclose(cam_kp, truth.rig.posture.from_walker(kp), atol=1e-6)
    # 2D projections agree with the calibration; visible flags agree with re-rendering.
    frame = render_frame(plan, 5)
    for cam in CAMERAS:
        cols = pixel_columns(cam)
        row = truth.keypoints_2d.iloc[5]
        uv = row[cols].to_numpy().reshape(19, 3)
        np.testing.assert_allclose(uv[:, :2], frame.uv_px[cam], atol=1e-4)
        np.testing.assert_array_equal(uv[:, 2].astype(bool), frame.visible[cam])
    vis = np.stack([truth.keypoints_2d[[c for c in pixel_columns(cam) if c.endswith("visible")]]
                    .to_numpy() for cam in CAMERAS])
    assert vis.sum(axis=0).max() <= 1  # never in both cameras
    assert vis.sum() > 0
    pd.testing.assert_frame_equal(truth.events.reset_index(drop=True),
                                  motion.events.reset_index(drop=True), check_dtype=False)
    assert load_truth(folder).meta == truth.meta


def test_a_session_at_a_cadence_comes_back_at_that_cadence(tmp_path):
    scenario = Scenario(duration_s=6.0, seed=9, speed_m_s=0.7, height_m=1.8,
                        stride_variability=0.0, speed_drift=0.0)
    truth = simulate_session(tmp_path / "c.bag", scenario, workers=1, progress=False,
                             render_size=(32, 24))
    expected = motion_mod.model_cadence_steps_per_min(scenario.speed_m_s,
                                                      height_m=scenario.height_m)
    hs = truth.events[truth.events["kind"] == "heel_strike"]["time_s"].to_numpy()
    steps_per_min = 60.0 * (len(hs) - 1) / (hs[-1] - hs[0])
    assert steps_per_min == pytest.approx(expected, abs=1.0)
    assert truth.cycles["cadence_steps_per_min"].mean() == pytest.approx(expected, abs=1.0)
    # And the keypoints move at that cadence: the heel's height peaks once per stride.
    heel_z = truth.trajectories_walker["l_heel_z"].to_numpy()
    t = truth.time_s
    spec = np.abs(np.fft.rfft(heel_z - heel_z.mean()))
    freq = np.fft.rfftfreq(len(t), t[1] - t[0])
    assert freq[np.argmax(spec)] * 120 == pytest.approx(expected, rel=0.08)


def test_same_seed_same_bytes_whatever_the_workers(tmp_path):
    scenario = Scenario(duration_s=1.0, seed=6, drop_rate=0.1)
    digests = []
    for workers, name in ((1, "a"), (2, "b")):
        simulate_session(tmp_path / f"{name}.bag", scenario, workers=workers, progress=False,
                         render_size=SIZE, chunk_frames=3)
        digests.append(hashlib.sha256((tmp_path / f"{name}.bag").read_bytes()).hexdigest())
    assert digests[0] == digests[1]
    other = simulate_session(tmp_path / "c.bag", Scenario(duration_s=1.0, seed=7), workers=1,
                             progress=False, render_size=SIZE)
    assert hashlib.sha256(other.bag_path.read_bytes()).hexdigest() != digests[0]


def test_existing_output_and_bad_arguments(tmp_path):
    out = tmp_path / "x.bag"
    out.write_bytes(b"old")
    with pytest.raises(OutputError, match="exists"):
        simulate_session(out, Scenario(duration_s=1.0), progress=False, render_size=SIZE)
    assert out.read_bytes() == b"old"
    with pytest.raises(InputError, match="bag format"):
        simulate_session(tmp_path / "y.bag", Scenario(duration_s=1.0), fmt="ros3")
    with pytest.raises(InputError, match="render_size"):
        simulate_session(tmp_path / "y.bag", Scenario(duration_s=1.0), render_size=(4, 4))
    with pytest.raises(InputError, match="workers"):
        simulate_session(tmp_path / "y.bag", Scenario(duration_s=1.0), workers=0)
    (tmp_path / "file").write_text("")
    with pytest.raises(OutputError):
        simulate_session(tmp_path / "file" / "z.bag", Scenario(duration_s=1.0), progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "x.bag"]
    with pytest.raises(InputError, match="ground truth"):
        load_truth(tmp_path / "x.bag")


def test_overwrite_replaces_both(tmp_path):
    out = tmp_path / "o.bag"
    simulate_session(out, Scenario(duration_s=1.0, seed=1), progress=False, workers=1,
                     render_size=SIZE)
    first = load_truth(out).meta["frame_slots"]
    truth = simulate_session(out, Scenario(duration_s=2.0, seed=1), progress=False, workers=1,
                             render_size=SIZE, overwrite=True)
    assert truth.meta["frame_slots"] > first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.bag", "o.truth"]


def test_a_failure_midway_leaves_neither_bag_nor_truth(tmp_path, monkeypatch):
    from gaitlab.bags import write as bagwrite

    calls = {"n": 0}
    original = bagwrite.SessionBagWriter.write_image

    def failing(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 10:
            raise OSError(28, "No space left on device")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(bagwrite.SessionBagWriter, "write_image", failing)
    with pytest.raises(OSError):
        simulate_session(tmp_path / "f.bag", Scenario(duration_s=1.0), workers=1,
                         progress=False, render_size=SIZE)
    assert list(tmp_path.iterdir()) == []


def test_truth_written_but_not_renamed_removes_the_bag(tmp_path, monkeypatch):
    from gaitlab.simulate import session as session_mod

    def broken(*args, **kwargs):
        raise OSError(13, "Permission denied")

    monkeypatch.setattr(session_mod, "write_truth_tables", broken)
    with pytest.raises(OSError):
        simulate_session(tmp_path / "g.bag", Scenario(duration_s=1.0), workers=1,
                         progress=False, render_size=SIZE)
    assert list(tmp_path.iterdir()) == []


def test_full_resolution_session_with_two_workers(tmp_path):
    scenario = Scenario(duration_s=1.0, seed=12)
    timings: dict[str, float] = {}
    truth = simulate_session(tmp_path / "full.bag", scenario, workers=2, progress=False,
                             compressed=True, timings=timings)
    assert truth.meta["image_size"] == [640, 480]
    msgs = _read(truth.bag_path)
    plan, _ = plan_session(scenario)
    frame = render_frame(plan, 7)
    for cam in CAMERAS:
        depth = images.decode_depth(msgs[f"/{cam}/depth/image_raw/compressedDepth"][7][1])
        np.testing.assert_array_equal(depth, frame.depth[cam])
        assert depth.shape == (480, 640)
    assert set(timings) == {"motion", "render", "sensor", "write", "total"}
    vis = truth.keypoints_2d[[c for c in truth.keypoints_2d if c.endswith("_visible")]]
    assert vis.to_numpy().mean() > 0.1


def test_example_runs(tmp_path):
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[2] / "examples" / "simulate_session.py"
    out = subprocess.run(
        [sys.executable, str(script), str(tmp_path), "--duration", "1", "--image-size", "96x72"],
        capture_output=True, text=True, timeout=120, check=False,
    )
    assert out.returncode == 0, out.stderr
    assert "frame sets" in out.stdout and "gait_camera" in out.stdout
    assert (tmp_path / "session.bag").is_file() and (tmp_path / "session.truth").is_dir()


def test_a_motion_with_missing_keypoints_is_refused_by_name(tmp_path):
    scenario = Scenario(duration_s=1.0, seed=1)
    motion = motion_mod.generate_motion(scenario)
    holes = motion.keypoints_walker_m.copy()
    holes[100:120, 7] = np.nan  # l_elbow lost for a while
    broken = motion_mod.Motion(
        rate_hz=motion.rate_hz, time_s=motion.time_s, keypoints_walker_m=holes,
        events=motion.events, cycles=motion.cycles, walker_pose_world=motion.walker_pose_world,
        walker_twist=motion.walker_twist, anthropometry=motion.anthropometry,
    )
    with pytest.raises(InputError, match="no position for l_elbow"):
        plan_session(scenario, motion=broken, render_size=SIZE)


def test_the_truth_folder_has_one_name_for_every_reader(tmp_path: Path) -> None:
    """A dotted ROS2 bag folder keeps its dots in its truth's name (only ``.bag`` is taken off):
    the rule simulate writes by and the video reads by (it took off the last dotted part)."""
    from gaitlab.simulate.truth import TRUTH_SUFFIX

    assert truth_path(tmp_path / "visit.v2") == tmp_path / f"visit.v2{TRUTH_SUFFIX}"
    assert truth_path(tmp_path / "visit.2026.bag") == tmp_path / "visit.2026.truth"
