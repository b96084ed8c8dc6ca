"""Reading session bags back: round trips over formats and transports, discovery, calibration."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from support.bags import PERIOD, STAMP0, H, RawBag, W, frames, small_rig, write_session

from gaitlab.bags.read import SessionReader, open_session
from gaitlab.bags.sync import iter_frame_sets
from gaitlab.bags.topics import CameraTopics, TopicNames
from gaitlab.calibration import CameraCalibration, Rig, camera_mount, default_rig
from gaitlab.errors import BagError


def bag_path(tmp_path: Path, fmt: str) -> Path:
    return tmp_path / ("session.bag" if fmt == "ros1" else f"session_{fmt}")


def assert_rig_equal(a: Rig, b: Rig) -> None:
    for name in ("posture_camera", "gait_camera"):
        ca, cb = a.camera(name), b.camera(name)
        assert ca.intrinsics == cb.intrinsics
        np.testing.assert_allclose(ca.walker_from_camera, cb.walker_from_camera, atol=1e-12)


@pytest.mark.parametrize("compressed", [False, True], ids=["raw", "compressed"])
@pytest.mark.parametrize("fmt", ["ros1", "mcap", "sqlite3"])
def test_round_trip(tmp_path: Path, fmt: str, compressed: bool) -> None:
    path = bag_path(tmp_path, fmt)
    rig = write_session(path, fmt=fmt, compressed=compressed)
    with SessionReader(path) as reader:
        assert reader.cameras == ("posture_camera", "gait_camera")
        assert reader.calibration_source == "bag"
        assert_rig_equal(reader.rig, rig)
        assert reader.topics.posture == CameraTopics.default(
            "posture_camera", compressed=compressed
        )
        stream = iter_frame_sets(reader)
        got = list(stream)
    assert len(got) == 10
    assert stream.stats.frame_sets == 10 and stream.stats.dropped == 0
    assert stream.stats.achieved_rate_hz == pytest.approx(1e9 / PERIOD, rel=1e-6)
    for i, fs in enumerate(got):
        want = frames(i)
        assert fs.index == i
        assert fs.time_ns == STAMP0 + i * PERIOD
        assert fs.stamps["gait_depth"] == STAMP0 + i * PERIOD + 1_000_000
        for key in ("posture_depth", "gait_depth"):
            np.testing.assert_array_equal(fs.image(key), want[key])  # raw and PNG: exact
        for key in ("posture_color", "gait_color"):
            img = fs.image(key)
            assert img is not None and img.shape == (H, W, 3) and img.dtype == np.uint8
            if compressed:  # JPEG q80 on a smooth image: a few grey levels
                err = np.abs(img.astype(int) - want[key].astype(int))
                assert err.mean() < 4.0 and np.percentile(err, 99) < 25
            else:
                np.testing.assert_array_equal(img, want[key])


@pytest.mark.parametrize("compression", ["bz2", "lz4"])
def test_ros1_chunk_compression(tmp_path: Path, compression: str) -> None:
    path = tmp_path / "c.bag"
    rig = write_session(path, compression=compression, n=4)
    assert b"compression=" + compression.encode() in path.read_bytes()[:200_000]
    with SessionReader(path) as reader:
        assert_rig_equal(reader.rig, rig)
        got = list(iter_frame_sets(reader))
    assert len(got) == 4
    np.testing.assert_array_equal(got[3].gait_color, frames(3)["gait_color"])
    np.testing.assert_array_equal(got[2].posture_depth, frames(2)["posture_depth"])


def test_full_resolution_compressed_threads(tmp_path: Path) -> None:
    path = tmp_path / "full.bag"
    rig = write_session(path, compressed=True, n=3, rig=default_rig())
    with open_session(path) as reader:
        assert_rig_equal(reader.rig, rig)
        got = list(iter_frame_sets(reader, threads=2))
    assert [fs.index for fs in got] == [0, 1, 2]
    assert got[2].gait_color is not None and got[2].gait_color.shape == (480, 640, 3)
    np.testing.assert_array_equal(got[2].gait_depth, frames(2, 640, 480)["gait_depth"])


# --- hand-written ROS1 bags with foreign layouts -------------------------------------------




def test_foreign_layout_by_height_and_chain(tmp_path: Path) -> None:
    """Ambiguous names (/cam_a, /cam_b), bgr8/mono8 colour, 32FC1 depth, base_link chains."""
    rig = small_rig()
    path = tmp_path / "foreign.bag"
    bag = RawBag(path)
    # base_link → mount_a → cam_a_optical (posture), base_link → cam_b_optical (gait).
    mount = np.eye(4)
    mount[:3, 3] = (0.1, 0.0, 0.5)
    mount_to_a = np.linalg.inv(mount) @ rig.posture.walker_from_camera
    bag.tf(STAMP0, [("base_link", "mount_a", mount), ("mount_a", "cam_a_optical", mount_to_a)])
    # The gait camera's mount only on /tf (as some drivers do), with a later, wrong value.
    bag.tf(STAMP0, [("base_link", "cam_b_optical", rig.gait.walker_from_camera)], topic="/tf")
    bag.tf(STAMP0 + 10 * PERIOD, [("base_link", "cam_b_optical", np.eye(4))], topic="/tf")
    for i in range(5):
        f = frames(i)
        s = STAMP0 + i * PERIOD
        bag.image("/cam_b/rgb/image_raw", s, "cam_b_optical", "bgr8", f["gait_color"][:, :, ::-1])
        depth_m = f["gait_depth"].astype(np.float32) / 1000.0
        depth_m[f["gait_depth"] == 0] = np.nan
        bag.image("/cam_b/depth/image_raw", s, "cam_b_optical", "32FC1", depth_m)
        gray = cv2.cvtColor(f["posture_color"], cv2.COLOR_RGB2GRAY)
        bag.image("/cam_a/rgb/image_raw", s, "cam_a_optical", "mono8", gray)
        bag.image("/cam_a/depth/image_raw", s, "cam_a_optical", "16UC1", f["posture_depth"])
        bag.info("/cam_a/rgb/camera_info", s, "cam_a_optical", rig.posture)
        bag.info("/cam_b/rgb/camera_info", s, "cam_b_optical", rig.gait)
    bag.close()
    with SessionReader(path) as reader:
        assert reader.topics.posture.color == "/cam_a/rgb/image_raw"
        assert reader.topics.gait.depth == "/cam_b/depth/image_raw"
        assert reader.topics.gait.depth_info == "/cam_b/rgb/camera_info"  # the only one there
        assert reader.base_frame == "base_link"
        assert_rig_equal(reader.rig, rig)
        got = list(iter_frame_sets(reader))
    assert len(got) == 5
    f = frames(4)
    np.testing.assert_array_equal(got[4].gait_color, f["gait_color"])
    np.testing.assert_array_equal(got[4].gait_depth, f["gait_depth"])  # mm → m → mm, NaN → 0
    gray = got[4].posture_color
    assert gray is not None and gray.shape == (H, W)


def test_compressed_png_colour_and_headerless_depth_png(tmp_path: Path) -> None:
    rig = small_rig()
    path = tmp_path / "png.bag"
    bag = RawBag(path)
    bag.tf_rig(STAMP0, rig)
    f = frames(0)
    for cam in ("posture", "gait"):
        frame = f"{cam}_camera_optical_frame"
        _, png = cv2.imencode(".png", cv2.cvtColor(f[f"{cam}_color"], cv2.COLOR_RGB2BGR))
        bag.compressed(f"/{cam}/color/image_raw/compressed", STAMP0, frame, "png", png.reshape(-1))
        _, dpng = cv2.imencode(".png", f[f"{cam}_depth"])
        bag.compressed(f"/{cam}/depth/image_raw/compressed", STAMP0, frame, "png", dpng.reshape(-1))
        bag.info(f"/{cam}/color/camera_info", STAMP0, frame, rig.camera(f"{cam}_camera"))
    bag.close()
    with SessionReader(path) as reader:
        (fs,) = list(iter_frame_sets(reader))
    np.testing.assert_array_equal(fs.posture_color, f["posture_color"])
    np.testing.assert_array_equal(fs.gait_depth, f["gait_depth"])


def test_profile_overrides_topics(tmp_path: Path) -> None:
    rig = small_rig()
    path = tmp_path / "p.bag"
    bag = RawBag(path)
    bag.tf(
        STAMP0,
        [
            ("walker", "p_opt", rig.posture.walker_from_camera),
            ("walker", "g_opt", rig.gait.walker_from_camera),
        ],
    )
    f = frames(0)
    for ns, cam, frame in (("/one", "posture", "p_opt"), ("/two", "gait", "g_opt")):
        bag.image(f"{ns}/color/image_raw", STAMP0, frame, "rgb8", f[f"{cam}_color"])
        bag.image(f"{ns}/depth/image_raw", STAMP0, frame, "16UC1", f[f"{cam}_depth"])
        bag.info(f"{ns}/color/camera_info", STAMP0, frame, rig.camera(f"{cam}_camera"))
    bag.close()
    profile = tmp_path / "profile.toml"
    profile.write_text(
        '[posture_camera]\ncolor = "/two/color/image_raw"\ndepth = "/two/depth/image_raw"\n'
        'color_info = "/two/color/camera_info"\ndepth_info = "/two/color/camera_info"\n'
        '[gait_camera]\ncolor = "/one/color/image_raw"\ndepth = "/one/depth/image_raw"\n'
        'color_info = "/one/color/camera_info"\ndepth_info = "/one/color/camera_info"\n'
    )
    with SessionReader(path, profile=profile) as reader:
        assert reader.topics.posture.depth == "/two/depth/image_raw"
        (fs,) = list(iter_frame_sets(reader))
        # The profile swapped them: the posture stream now carries the "gait" images.
        np.testing.assert_array_equal(fs.posture_depth, f["gait_depth"])
    as_json = tmp_path / "profile.json"
    as_json.write_text(
        json.dumps(
            {
                "gait_camera": {"depth": "/one/depth/image_raw", "color": "/one/color/image_raw"},
                "posture_camera": {"depth": "/two/depth/image_raw"},
            }
        )
    )
    with SessionReader(path, profile=as_json) as reader:
        assert reader.topics.gait.depth == "/one/depth/image_raw"
        assert reader.topics.posture.depth == "/two/depth/image_raw"
        assert reader.topics.posture.color == "/two/color/image_raw"  # discovered
    # Without a profile the two namespaces are told apart by their mounting heights.
    with SessionReader(path) as reader:
        assert reader.topics.posture.depth == "/one/depth/image_raw"
    # A topic override that is not in the bag names it and what was found.
    topics = TopicNames(
        posture=CameraTopics("/nope", None, None, None), gait=CameraTopics(None, None, None, None)
    )
    with pytest.raises(BagError, match=r"color topic /nope .* not in p.bag \(found: "):
        SessionReader(path, topics=topics).open()
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"posture_camera": {"colour": "/x"}}))
    with pytest.raises(BagError, match="may only set"):
        SessionReader(path, profile=bad)


def test_calibration_file_overrides_bag(tmp_path: Path) -> None:
    path = tmp_path / "s.bag"
    write_session(path, n=2)
    other = Rig(
        posture=CameraCalibration(
            name="posture_camera",
            intrinsics=small_rig().posture.intrinsics,
            walker_from_camera=camera_mount(x_m=0.0, y_m=0.0, z_m=1.2, pitch_deg=10.0),
        ),
        gait=small_rig().gait,
    )
    cal = tmp_path / "rig.json"
    cal.write_text(json.dumps(other.to_dict()))
    with SessionReader(path, calibration=cal) as reader:
        assert reader.calibration_source == str(cal)
        assert_rig_equal(reader.rig, other)
        assert reader.frame_ids["gait_camera"] == "gait_camera_optical_frame"


def test_ros2_bag_without_embedded_definitions(tmp_path: Path) -> None:
    """Older rosbag2 recordings carry no message definitions: the Humble type store is used."""
    import sqlite3

    from rosbags.highlevel import AnyReader, AnyReaderError

    path = tmp_path / "old"
    write_session(path, fmt="sqlite3", n=3)
    with sqlite3.connect(path / "old.db3") as db:
        db.execute("DELETE FROM message_definitions")
    with pytest.raises(AnyReaderError, match="no type definitions"), AnyReader([path]):
        pass
    with SessionReader(path) as reader:
        got = list(iter_frame_sets(reader))
        assert_rig_equal(reader.rig, small_rig())
    assert len(got) == 3
    np.testing.assert_array_equal(got[1].gait_depth, frames(1)["gait_depth"])


class _Msg:
    def __init__(self, **kw: Any) -> None:
        self.__dict__.update(kw)


def test_decode_edge_cases() -> None:
    from gaitlab.bags import images

    rng = np.random.default_rng(7)
    depth = rng.integers(0, 60000, (6, 5)).astype(np.uint16)
    # Big-endian 16UC1 with row padding (step > width × 2).
    padded = np.zeros((6, 12), np.uint8)
    padded[:, :10] = depth.astype(">u2").view(np.uint8).reshape(6, 10)
    msg = _Msg(
        encoding="16UC1", height=6, width=5, step=12, is_bigendian=1, data=padded.reshape(-1)
    )
    np.testing.assert_array_equal(images.decode_image_depth(msg), depth)
    # 32FC1 metres: NaN, inf, negative → 0; values rounded to mm.
    m = np.array([[1.2344, np.nan], [np.inf, -1.0]], np.float32)
    msg = _Msg(
        encoding="32FC1",
        height=2,
        width=2,
        step=8,
        is_bigendian=0,
        data=m.view(np.uint8).reshape(-1),
    )
    np.testing.assert_array_equal(images.decode_image_depth(msg), [[1234, 0], [0, 0]])
    # compressedDepth of a 32FC1 image: quantised inverse depth, depth = a / (q − b).
    a, b = 101.0 * 100.0, -100.0 + 1.0  # image_transport's depth_max 10 m, quantisation 100
    d = np.array([[0.5, 1.0], [2.0, 0.0]], np.float32)
    with np.errstate(divide="ignore"):
        q = np.where(d > 0, np.round(a / d + b), 0).astype(np.uint16)
    _, png = cv2.imencode(".png", q)
    header = np.frombuffer(
        np.array([0], "<i4").tobytes() + np.array([a, b], "<f4").tobytes(), np.uint8
    )
    msg = _Msg(format="32FC1; compressedDepth", data=np.concatenate([header, png.reshape(-1)]))
    got = images.decode_compressed_depth(msg)
    np.testing.assert_allclose(got, [[500, 1000], [2000, 0]], atol=1)
    # Truncated data and an undecodable payload name where they came from.
    msg = _Msg(
        encoding="rgb8", height=4, width=4, step=12, is_bigendian=0, data=np.zeros(10, np.uint8)
    )
    with pytest.raises(BagError, match=r"/x in s\.bag: image data of 10 bytes is too short"):
        images.decode_image_color(msg, where="/x in s.bag")
    msg = _Msg(format="jpeg", data=np.arange(50, dtype=np.uint8))
    with pytest.raises(BagError, match="jpeg payload of 50 bytes cannot be decoded"):
        images.decode_compressed_color(msg, where="/c in s.bag")
    with pytest.raises(BagError, match="unknown compressed colour format 'theora'"):
        images.decode_compressed_color(_Msg(format="theora", data=np.zeros(4, np.uint8)))


@pytest.mark.parametrize("compressed", [False, True], ids=["raw", "compressed"])
def test_gray_decoding(tmp_path: Path, compressed: bool) -> None:
    path = tmp_path / "g.bag"
    write_session(path, compressed=compressed, n=2)
    with SessionReader(path) as reader:
        got = list(iter_frame_sets(reader, gray=True))
    want = cv2.cvtColor(frames(1)["gait_color"], cv2.COLOR_RGB2GRAY)
    gray = got[1].gait_color
    assert gray is not None and gray.shape == (H, W) and gray.dtype == np.uint8
    err = np.abs(gray.astype(int) - want)
    assert err.max() == 0 if not compressed else err.mean() < 3.0
    np.testing.assert_array_equal(got[1].gait_depth, frames(1)["gait_depth"])
