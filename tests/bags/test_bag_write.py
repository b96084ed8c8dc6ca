"""The session bag writer: layout, atomicity and bad input (read back with rosbags directly)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from scipy.spatial.transform import Rotation
from support.bags import scaled_rig

from gaitlab.bags.topics import TopicNames
from gaitlab.bags.write import SessionBagWriter
from gaitlab.calibration import Rig, default_rig
from gaitlab.errors import InputError, OutputError
from gaitlab.io.atomic import OUTPUT_MARKER

STAMP0 = 1_700_000_000_123_456_789
PERIOD = 33_333_333


def small_rig(width: int = 64, height: int = 48) -> Rig:
    return scaled_rig(default_rig(), width, height)


def out_path(tmp_path: Path, fmt: str) -> Path:
    return tmp_path / ("s.bag" if fmt == "ros1" else f"s_{fmt}")


@pytest.mark.parametrize("fmt", ["ros1", "mcap", "sqlite3"])
def test_layout_and_raw_payload(tmp_path: Path, fmt: str) -> None:
    rig = small_rig()
    rng = np.random.default_rng(0)
    color = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    depth = rng.integers(0, 9000, (48, 64), dtype=np.uint16)
    path = out_path(tmp_path, fmt)
    with SessionBagWriter(path, fmt=fmt, rig=rig, odometry=True) as bag:
        for i in range(3):
            for cam in ("posture_camera", "gait_camera"):
                bag.write_image(cam, "color", STAMP0 + i * PERIOD, color)
                bag.write_image(cam, "depth", STAMP0 + i * PERIOD, depth)
            bag.write_odometry(
                STAMP0 + i * PERIOD,
                x_m=0.5 * i,
                y_m=0.0,
                heading_rad=0.25,
                v_forward_m_s=0.5,
                v_lateral_m_s=0.0,
                yaw_rate_rad_s=0.0,
            )
    if fmt != "ros1":
        suffix = ".mcap" if fmt == "mcap" else ".db3"
        # gaitlab's output marker: the folder is a bag gaitlab wrote (--overwrite may replace it)
        assert sorted(p.name for p in path.iterdir()) == [
            OUTPUT_MARKER, "metadata.yaml", path.name + suffix
        ]
    assert [p.name for p in tmp_path.iterdir()] == [path.name]
    topics = TopicNames.default()
    with AnyReader([path]) as reader:
        counts = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        assert counts[topics.posture.color] == ("sensor_msgs/msg/Image", 3)
        assert counts[topics.gait.depth_info] == ("sensor_msgs/msg/CameraInfo", 3)
        assert counts["/tf_static"] == ("tf2_msgs/msg/TFMessage", 1)
        assert counts["/odom"] == ("nav_msgs/msg/Odometry", 3)
        assert reader.start_time == STAMP0
        seen = 0
        for conn, stamp, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == topics.gait.color:
                assert msg.encoding == "rgb8"
                assert msg.header.frame_id == "gait_camera_optical_frame"
                got = np.asarray(msg.data).reshape(48, 64, 3)
                np.testing.assert_array_equal(got, color)
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == stamp
                seen += 1
            elif conn.topic == topics.posture.depth:
                assert msg.encoding == "16UC1"
                got = np.asarray(msg.data).view("<u2").reshape(48, 64)
                np.testing.assert_array_equal(got, depth)
            elif conn.topic == "/tf_static":
                by_child = {t.child_frame_id: t for t in msg.transforms}
                t = by_child["gait_camera_optical_frame"]
                assert t.header.frame_id == "walker"
                q = t.transform.rotation
                rot = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
                np.testing.assert_allclose(rot, rig.gait.walker_from_camera[:3, :3], atol=1e-12)
                assert t.transform.translation.z == pytest.approx(rig.gait.walker_from_camera[2, 3])
            elif conn.topic == "/odom":
                assert msg.child_frame_id == "walker"
                assert 2 * np.arctan2(msg.pose.pose.orientation.z, msg.pose.pose.orientation.w) == (
                    pytest.approx(0.25)
                )
        assert seen == 3


def test_exception_leaves_nothing(tmp_path: Path) -> None:
    path = tmp_path / "s.bag"
    with pytest.raises(RuntimeError), SessionBagWriter(path, rig=small_rig()) as bag:
        bag.write_image("gait_camera", "depth", STAMP0, np.zeros((48, 64), np.uint16))
        raise RuntimeError("simulated crash")
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_while_the_bag_is_finished_stays_ctrl_c(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Ctrl-C (exit 130) is not "cannot finish bag" (exit 2); the temporary bag goes either way.
    path = tmp_path / "s.bag"
    bag = SessionBagWriter(path, rig=small_rig())
    bag.open()
    bag.write_image("gait_camera", "depth", STAMP0, np.zeros((48, 64), np.uint16))

    def interrupted() -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(bag, "_flush_queue", interrupted)
    with pytest.raises(KeyboardInterrupt):
        bag.close()
    assert list(tmp_path.iterdir()) == []


def test_ros2_exception_leaves_nothing(tmp_path: Path) -> None:
    path = tmp_path / "s_mcap"
    with pytest.raises(InputError), SessionBagWriter(path, fmt="mcap", rig=small_rig()) as bag:
        bag.write_image("gait_camera", "depth", STAMP0, np.zeros((48, 60), np.uint16))
    assert list(tmp_path.iterdir()) == []


def test_bad_input(tmp_path: Path) -> None:
    rig = small_rig()
    with pytest.raises(InputError, match="bag format"):
        SessionBagWriter(tmp_path / "a.bag", fmt="ros3", rig=rig)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="only available for ROS1"):
        SessionBagWriter(tmp_path / "a", fmt="mcap", rig=rig, compression="lz4")
    with pytest.raises(InputError, match="compression must be one of"):
        SessionBagWriter(tmp_path / "a.bag", rig=rig, compression="zip")
    (tmp_path / "exists.bag").write_bytes(b"x")
    with pytest.raises(OutputError, match="exists"):
        SessionBagWriter(tmp_path / "exists.bag", rig=rig)
    with SessionBagWriter(tmp_path / "b.bag", rig=rig) as bag:
        with pytest.raises(InputError, match="uint8 with shape"):
            bag.write_image("gait_camera", "color", STAMP0, np.zeros((48, 64), np.uint8))
        with pytest.raises(InputError, match="expected 64×48"):
            bag.write_image("gait_camera", "depth", STAMP0, np.zeros((480, 640), np.uint16))
        with pytest.raises(InputError, match="camera must be one of"):
            bag.write_image("top", "depth", STAMP0, np.zeros((48, 64), np.uint16))
        with pytest.raises(InputError, match="odometry=True"):
            bag.write_odometry(
                STAMP0,
                x_m=0,
                y_m=0,
                heading_rad=0,
                v_forward_m_s=0,
                v_lateral_m_s=0,
                yaw_rate_rad_s=0,
            )
    assert (tmp_path / "b.bag").is_file()


@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_encode_threads_write_the_same_bag(tmp_path: Path, fmt: str) -> None:
    rig = small_rig()
    rng = np.random.default_rng(1)
    imgs = [
        (
            rng.integers(0, 256, (48, 64, 3), dtype=np.uint8),
            rng.integers(0, 9000, (48, 64), dtype=np.uint16),
        )
        for _ in range(6)
    ]
    contents = []
    for threads in (1, 3):
        path = tmp_path / (f"t{threads}.bag" if fmt == "ros1" else f"t{threads}")
        with SessionBagWriter(
            path, fmt=fmt, rig=rig, compressed=True, odometry=True, encode_threads=threads
        ) as bag:
            for i, (color, depth) in enumerate(imgs):
                buf = color.copy()
                bag.write_image("posture_camera", "color", STAMP0 + i * PERIOD, buf)
                buf[:] = 0  # the writer must have taken its own copy
                bag.write_image("posture_camera", "depth", STAMP0 + i * PERIOD, depth)
                bag.write_image("gait_camera", "depth", STAMP0 + i * PERIOD, depth)
                bag.write_odometry(
                    STAMP0 + i * PERIOD,
                    x_m=i,
                    y_m=0,
                    heading_rad=0,
                    v_forward_m_s=0.5,
                    v_lateral_m_s=0,
                    yaw_rate_rad_s=0,
                )
        with AnyReader([path]) as reader:
            contents.append([(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()])
    assert contents[0] == contents[1]
    assert len(contents[0]) == 6 * 7 + 1  # 3 images + 3 infos + odom per frame, tf_static
    with pytest.raises(InputError, match="encode_threads"):
        SessionBagWriter(tmp_path / "x.bag", rig=rig, encode_threads=0)
