"""Bad input to the bag reader: each case a one-line GaitlabError naming what is wrong."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from support.bags import (
    PERIOD,
    STAMP0,
    RawBag,
    frames,
    one_camera_bag,
    small_rig,
    write_session,
)

from gaitlab.bags import images
from gaitlab.bags.calibration_files import load_calibration
from gaitlab.bags.read import SessionReader
from gaitlab.bags.sync import iter_frame_sets
from gaitlab.errors import BagError, CalibrationError


def one_line(err: pytest.ExceptionInfo[BaseException]) -> str:
    text = str(err.value)
    assert "\n" not in text and "Traceback" not in text
    return text


def test_not_a_bag(tmp_path: Path) -> None:
    p = tmp_path / "notes.bag"
    p.write_text("hello, this is not a bag\n")
    with pytest.raises(BagError) as err:
        SessionReader(p).open()
    assert "notes.bag is not a ROS1 bag" in one_line(err)
    q = tmp_path / "image.png"
    q.write_bytes(b"\x89PNG....")
    with pytest.raises(BagError, match=r"image\.png is not a ROS bag"):
        SessionReader(q).open()
    d = tmp_path / "folder"
    d.mkdir()
    with pytest.raises(BagError, match="folder is not a ROS2 bag folder"):
        SessionReader(d).open()
    with pytest.raises(BagError, match="does not exist"):
        SessionReader(tmp_path / "missing.bag").open()


def test_truncated_bag(tmp_path: Path) -> None:
    """A bag cut short is read as far as it was written (tests/bags/test_truncated_bags.py); one
    with no complete message left is refused in one line."""
    p = tmp_path / "s.bag"
    write_session(p, n=4)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) * 2 // 3])
    with SessionReader(p) as reader:
        assert reader.recovery is not None and reader.recovery["messages_recovered"] > 0
        assert len(list(iter_frame_sets(reader))) >= 1
    p.write_bytes(data[:4200])  # the bag header and nothing after it
    with pytest.raises(BagError) as err:
        SessionReader(p).open()
    assert "s.bag is truncated or its index is damaged" in one_line(err)


def test_truncated_ros2_bag(tmp_path: Path) -> None:
    p = tmp_path / "s_mcap"
    write_session(p, fmt="mcap", n=4)
    store = p / "s_mcap.mcap"
    data = store.read_bytes()
    store.write_bytes(data[: len(data) // 2])
    with SessionReader(p) as reader:
        assert reader.recovery is not None and reader.recovery["format"] == "mcap"
        list(iter_frame_sets(reader))
    store.write_bytes(data[:40])
    with pytest.raises(BagError) as err:
        SessionReader(p).open()
    assert "s_mcap" in one_line(err)




def test_one_camera_only(tmp_path: Path) -> None:
    p = tmp_path / "half.bag"
    one_camera_bag(p)
    with pytest.raises(BagError) as err:
        SessionReader(p).open()
    msg = one_line(err)
    assert "half.bag has only the gait_camera" in msg
    assert "posture_camera" in msg and "--single-camera" in msg
    with SessionReader(p, single_camera=True) as reader:
        assert reader.cameras == ("gait_camera",)
        assert reader.missing == ["posture_camera"]
        got = list(iter_frame_sets(reader))
    assert len(got) == 3
    assert got[0].posture_depth is None and got[0].posture_color is None
    np.testing.assert_array_equal(got[2].gait_depth, frames(2)["gait_depth"])
    assert got[2].time_ns == STAMP0 + 2 * PERIOD


def test_missing_depth_topic_names_what_was_found(tmp_path: Path) -> None:
    rig = small_rig()
    p = tmp_path / "session.bag"
    bag = RawBag(p)
    f = frames(0)
    bag.image("/gait/color/image_raw", STAMP0, "g", "rgb8", f["gait_color"])
    bag.image("/posture/color/image_raw", STAMP0, "p", "rgb8", f["posture_color"])
    bag.image("/posture/depth/image_raw", STAMP0, "p", "16UC1", f["posture_depth"])
    bag.info("/posture/color/camera_info", STAMP0, "p", rig.posture)
    bag.close()
    with pytest.raises(BagError) as err:
        SessionReader(p).open()
    assert one_line(err) == (
        "no depth topic for camera 'gait' in session.bag (found: /gait/color/image_raw)"
    )


def test_no_camera_info_and_no_calibration(tmp_path: Path) -> None:
    p = tmp_path / "noinfo.bag"
    one_camera_bag(p, info=False)
    with pytest.raises(CalibrationError) as err:
        SessionReader(p, single_camera=True).open()
    assert "no camera_info for the gait_camera in noinfo.bag and no calibration file" in one_line(
        err
    )
    cal = tmp_path / "rig.json"
    cal.write_text(json.dumps(small_rig().to_dict()))
    with SessionReader(p, single_camera=True, calibration=cal) as reader:
        assert reader.rig.gait.intrinsics == small_rig().gait.intrinsics


def test_no_tf_static(tmp_path: Path) -> None:
    rig = small_rig()
    p = tmp_path / "notf.bag"
    bag = RawBag(p)
    f = frames(0)
    for cam in ("posture", "gait"):
        fr = f"{cam}_camera_optical_frame"
        bag.image(f"/{cam}_camera/color/image_raw", STAMP0, fr, "rgb8", f[f"{cam}_color"])
        bag.image(f"/{cam}_camera/depth/image_raw", STAMP0, fr, "16UC1", f[f"{cam}_depth"])
        bag.info(f"/{cam}_camera/color/camera_info", STAMP0, fr, rig.camera(f"{cam}_camera"))
    bag.close()
    with pytest.raises(CalibrationError) as err:
        SessionReader(p).open()
    assert "no /tf_static transforms from a walker frame" in one_line(err)


def test_unknown_encoding(tmp_path: Path) -> None:
    rig = small_rig()
    p = tmp_path / "yuv.bag"
    bag = RawBag(p)
    bag.tf_rig(STAMP0, rig)
    f = frames(0)
    for cam in ("posture", "gait"):
        fr = f"{cam}_camera_optical_frame"
        enc = "yuv422" if cam == "gait" else "rgb8"
        arr = f[f"{cam}_color"] if cam == "posture" else f["gait_color"][:, :, :2]
        bag.image(f"/{cam}_camera/color/image_raw", STAMP0, fr, enc, arr)
        bag.image(f"/{cam}_camera/depth/image_raw", STAMP0, fr, "16UC1", f[f"{cam}_depth"])
        bag.info(f"/{cam}_camera/color/camera_info", STAMP0, fr, rig.camera(f"{cam}_camera"))
    bag.compressed(
        "/posture_camera/depth/rvl/compressedDepth",
        STAMP0,
        "x",
        "16UC1; compressedDepth rvl",
        np.zeros(20, np.uint8),
    )
    bag.close()
    with SessionReader(p) as reader, pytest.raises(BagError) as err:
        list(iter_frame_sets(reader))
    assert one_line(err).startswith(
        "/gait_camera/color/image_raw in yuv.bag: unknown colour encoding 'yuv422'"
    )
    with SessionReader(p, topics=None, profile=None) as reader:
        msgs = [m for s, _, m in reader.messages() if s == "posture_depth"]
        assert len(msgs) == 1  # the raw depth is preferred over the RVL topic
    from gaitlab.bags.images import decode_compressed_depth

    class Msg:
        format = "16UC1; compressedDepth rvl"
        data = np.zeros(20, np.uint8)

    with pytest.raises(BagError, match="RVL is not supported"):
        decode_compressed_depth(Msg(), where="/d in x.bag")


def test_mismatched_resolutions(tmp_path: Path) -> None:
    rig = small_rig()
    p = tmp_path / "sizes.bag"
    bag = RawBag(p)
    bag.tf_rig(STAMP0, rig)
    for i in range(2):
        f, s = frames(i), STAMP0 + i * PERIOD
        big = frames(i, 2 * 64, 2 * 48)
        for cam in ("posture", "gait"):
            fr = f"{cam}_camera_optical_frame"
            color = big[f"{cam}_color"] if cam == "gait" else f[f"{cam}_color"]
            bag.image(f"/{cam}_camera/color/image_raw", s, fr, "rgb8", color)
            bag.image(f"/{cam}_camera/depth/image_raw", s, fr, "16UC1", f[f"{cam}_depth"])
            bag.info(f"/{cam}_camera/color/camera_info", s, fr, rig.camera(f"{cam}_camera"))
    bag.close()
    with SessionReader(p) as reader, pytest.raises(BagError) as err:
        list(iter_frame_sets(reader))
    msg = one_line(err)
    assert "colour (/gait_camera/color/image_raw, 128×96) and depth" in msg
    assert "(/gait_camera/depth/image_raw, 64×48) of the gait camera differ in size" in msg
    with SessionReader(p) as reader:
        got = list(iter_frame_sets(reader, resize_color=True))
    assert got[1].gait_color is not None and got[1].gait_color.shape == (48, 64, 3)


def test_bad_calibration_files(tmp_path: Path) -> None:
    bad = tmp_path / "rig.json"
    bad.write_text("{not json")
    with pytest.raises(CalibrationError, match=r"rig\.json is not valid JSON"):
        load_calibration(bad)
    bad.write_text('{"posture_camera": {"width": 640}}')
    with pytest.raises(CalibrationError, match="lacks 'height'"):
        load_calibration(bad)
    with pytest.raises(CalibrationError, match="does not exist"):
        load_calibration(tmp_path / "none.json")


def test_unstamped_messages_use_record_time(tmp_path: Path) -> None:
    """Drivers that leave header stamps at 0: the bag's record times are used instead."""
    rig = small_rig()
    p = tmp_path / "nostamp.bag"
    bag = RawBag(p)
    bag.tf_rig(STAMP0, rig)
    for i in range(4):
        f, s = frames(i), STAMP0 + i * PERIOD
        for cam in ("posture", "gait"):
            fr = f"{cam}_camera_optical_frame"
            for kind, enc in (("color", "rgb8"), ("depth", "16UC1")):  # header stamp 0
                bag.image(f"/{cam}_camera/{kind}/image_raw", 0, fr, enc, f[f"{cam}_{kind}"],
                          record_ns=s)
            bag.info(f"/{cam}_camera/color/camera_info", s, fr, rig.camera(f"{cam}_camera"))
    bag.close()
    with SessionReader(p) as reader:
        stream = iter_frame_sets(reader)
        got = list(stream)
        assert stream.stats.tolerance_ns == PERIOD // 2
        assert reader.unstamped["gait_depth"] == 4
        assert any("without header stamps" in w for w in reader.warnings)
    assert [fs.time_ns for fs in got] == [STAMP0 + i * PERIOD for i in range(4)]
    np.testing.assert_array_equal(got[3].gait_depth, frames(3)["gait_depth"])


def test_intrinsics_follow_the_image_size(tmp_path: Path) -> None:
    full = small_rig(640, 480)
    p = tmp_path / "sizes.bag"
    bag = RawBag(p)
    bag.tf(
        STAMP0,
        [
            ("walker", c.name + "_optical_frame", c.walker_from_camera)
            for c in (full.posture, full.gait)
        ],
    )
    f = frames(0)  # 64×48 images, camera_info for 640×480
    for cam in ("posture", "gait"):
        fr = f"{cam}_camera_optical_frame"
        bag.image(f"/{cam}_camera/color/image_raw", STAMP0, fr, "rgb8", f[f"{cam}_color"])
        bag.image(f"/{cam}_camera/depth/image_raw", STAMP0, fr, "16UC1", f[f"{cam}_depth"])
        bag.info(f"/{cam}_camera/color/camera_info", STAMP0, fr, full.camera(f"{cam}_camera"))
    bag.close()
    with SessionReader(p) as reader:
        assert reader.rig.gait.intrinsics == full.gait.intrinsics.scaled(64, 48)
        assert "scaled to its 64×48 images" in reader.warnings[0]
    bad = small_rig(640, 400)
    cal = tmp_path / "rig.json"
    cal.write_text(json.dumps(bad.to_dict()))
    with pytest.raises(CalibrationError) as err:
        SessionReader(p, calibration=cal).open()
    assert "are 64×48, but its calibration" in one_line(err) and "640×400" in one_line(err)


@pytest.mark.parametrize("fmt", ["ros1", "sqlite3", "mcap"])
def test_damaged_bytes_never_escape_as_other_errors(tmp_path: Path, fmt: str) -> None:
    """Overwrite 8 bytes at random places: each bag reads, or fails with a BagError."""
    import shutil

    src = tmp_path / ("src.bag" if fmt == "ros1" else "src")
    write_session(src, fmt=fmt, compressed=True, n=3)
    store = src if fmt == "ros1" else next(f for f in src.iterdir() if f.suffix != ".yaml")
    data = store.read_bytes()
    rng = np.random.default_rng(5)
    outcomes = {"read": 0, "error": 0}
    for k in range(12):
        dst = tmp_path / (f"d{k}.bag" if fmt == "ros1" else f"d{k}")
        if fmt == "ros1":
            target = dst
        else:
            shutil.copytree(src, dst)
            target = dst / store.name
        damaged = bytearray(data)
        at = int(rng.integers(64, len(data) - 8))
        damaged[at : at + 8] = rng.integers(0, 256, 8, dtype=np.uint8).tobytes()
        target.write_bytes(bytes(damaged))
        try:
            with SessionReader(dst) as reader:
                list(iter_frame_sets(reader))
            outcomes["read"] += 1
        except (BagError, CalibrationError) as err:
            one_line(pytest.ExceptionInfo.from_exception(err))
            outcomes["error"] += 1
    assert sum(outcomes.values()) == 12


def _stamp_bug(self: SessionReader, stream: str, msg: object, record_ns: int) -> int:
    raise KeyError("sec")  # a bug in gaitlab's own code, of a type a damaged bag also raises


def _transform_bug(self: SessionReader, *args: object) -> np.ndarray:
    raise ValueError("quaternion order")


def _decode_bug(msg: object, /, *, where: str = "") -> np.ndarray:
    raise IndexError("row out of range")


@pytest.mark.parametrize(
    "target, name, bug, error",
    [
        (SessionReader, "_stamp", _stamp_bug, KeyError),
        (SessionReader, "_transform", _transform_bug, ValueError),
        (images, "decode_depth", _decode_bug, IndexError),
    ],
    ids=["stamp", "tf_static", "decode_depth"],
)
def test_a_bug_in_gaitlab_is_not_reported_as_a_damaged_bag(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, target: object, name: str, bug: object,
    error: type[Exception],
) -> None:
    p = tmp_path / "s.bag"
    write_session(p, n=4)
    monkeypatch.setattr(target, name, bug)
    with pytest.raises(error) as err:
        with SessionReader(p) as reader:
            list(iter_frame_sets(reader))
    assert not isinstance(err.value, BagError)


def test_damage_found_while_streaming_is_a_one_line_bag_error(tmp_path: Path) -> None:
    p = tmp_path / "s.bag"
    write_session(p, n=80, compression="bz2")
    data = p.read_bytes()
    at = int(len(data) * 0.85)  # in the last chunk: the bag opens, reading it fails later
    p.write_bytes(data[:at] + bytes(64) + data[at + 64 :])
    with SessionReader(p) as reader:
        with pytest.raises(BagError) as err:
            list(iter_frame_sets(reader))
    assert "s.bag is truncated or damaged: reading failed after its start" in one_line(err)


@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_a_bug_in_the_inspectors_own_code_surfaces_as_itself(
    tmp_path: Path, fmt: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The inspector reads stamps through rosbags inside a ``try`` that makes its errors "damaged
    bag": a KeyError of gaitlab's own stamp table is a bug and surfaces as itself (the ``try``
    held gaitlab's code too)."""
    from gaitlab.bags import inspect as session_info

    p = tmp_path / ("s.bag" if fmt == "ros1" else "s_mcap")
    write_session(p, fmt=fmt, n=4)

    def planted(*args: object, **kwargs: object) -> None:
        raise KeyError("planted in gaitlab's reading code")

    with monkeypatch.context() as m:
        m.setattr(session_info, "_stamps_info", planted)
        with pytest.raises(KeyError, match="planted"):
            session_info.inspect_session(p)
    assert session_info.inspect_session(p).streams  # and unplanted, it reads


def test_an_odometry_topic_of_another_type_is_one_line(tmp_path: Path) -> None:
    import dataclasses

    from gaitlab.bags.odometry import read_odometry

    p = tmp_path / "s.bag"
    write_session(p, n=3)
    with SessionReader(p) as reader:
        image_topic = reader.topics.posture.color
        reader.topics = dataclasses.replace(reader.topics, odom=image_topic)
        with pytest.raises(BagError) as err:
            read_odometry(reader)
    assert f"odometry topic {image_topic} in s.bag is sensor_msgs/msg/Image, expected " \
           "nav_msgs/msg/Odometry" in one_line(err)
