"""Small session bags for the tests: a rig, frames, bags by the session writer or by hand."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from scipy.spatial.transform import Rotation

from gaitlab.bags.write import SessionBagWriter, make_typestore
from gaitlab.calibration import CameraCalibration, Rig, default_rig

STAMP0 = 1_700_000_000_000_000_000
PERIOD = 33_333_333
W, H = 64, 48


def small_rig(width: int = W, height: int = H) -> Rig:
    """The test sessions' rig (the ASBGo mounting), its cameras' images ``width`` × ``height``."""
    rig = default_rig(posture_height_m=1.05, posture_pitch_deg=8.0, gait_pitch_deg=-40.0)
    return scaled_rig(rig, width, height)


def scaled_rig(rig: Rig, width: int, height: int) -> Rig:
    """``rig`` with both cameras' intrinsics scaled to ``width`` × ``height`` images."""
    cams = [
        CameraCalibration(
            name=c.name,
            intrinsics=c.intrinsics.scaled(width, height),
            walker_from_camera=c.walker_from_camera,
        )
        for c in (rig.posture, rig.gait)
    ]
    return Rig(posture=cams[0], gait=cams[1])


def frames(i: int, width: int = W, height: int = H) -> dict[str, np.ndarray]:
    """Smooth colour (JPEG-friendly) and noisy depth with holes, different per frame and camera."""
    yy, xx = np.mgrid[0:height, 0:width]
    out = {}
    for j, cam in enumerate(("posture", "gait")):
        phase = 0.3 * i + j
        color = np.stack(
            [
                127 + 100 * np.sin(xx / 9.0 + phase),
                127 + 100 * np.cos(yy / 7.0 - phase),
                127 + 80 * np.sin((xx + yy) / 13.0),
            ],
            axis=-1,
        ).astype(np.uint8)
        rng = np.random.default_rng(100 * i + j)
        depth = rng.integers(400, 6000, (height, width)).astype(np.uint16)
        depth[rng.random((height, width)) < 0.1] = 0
        out[f"{cam}_color"] = color
        out[f"{cam}_depth"] = depth
    return out


def write_session(
    path: Path, *, fmt: str = "ros1", compressed: bool = False, n: int = 10, **kw: Any
) -> Rig:
    rig = kw.pop("rig", None) or small_rig()
    with SessionBagWriter(path, fmt=fmt, compressed=compressed, rig=rig, **kw) as bag:
        for i in range(n):
            imgs = frames(i, rig.posture.intrinsics.width, rig.posture.intrinsics.height)
            for cam in ("posture", "gait"):
                stamp = STAMP0 + i * PERIOD + (1_000_000 if cam == "gait" else 0)
                bag.write_image(f"{cam}_camera", "color", stamp, imgs[f"{cam}_color"])
                bag.write_image(f"{cam}_camera", "depth", stamp, imgs[f"{cam}_depth"])
    return rig


class RawBag:
    """A ROS1 bag written message by message, for layouts the session writer never makes."""

    def __init__(self, path: Path) -> None:
        self.store = make_typestore(ros2=False)
        self.t = self.store.types
        self.writer = Writer1(path)
        self.writer.open()
        self.conns: dict[str, Any] = {}

    def header(self, stamp: int, frame: str) -> Any:
        sec, nsec = divmod(stamp, 10**9)
        return self.t["std_msgs/msg/Header"](
            seq=0,
            stamp=self.t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
            frame_id=frame,
        )

    def write(self, topic: str, msg: Any, record: int) -> None:
        if topic not in self.conns:
            self.conns[topic] = self.writer.add_connection(
                topic, msg.__msgtype__, typestore=self.store
            )
        self.writer.write(
            self.conns[topic], record, self.store.serialize_ros1(msg, msg.__msgtype__)
        )

    def image(self, topic: str, stamp: int, frame: str, enc: str, arr: np.ndarray, *,
              record_ns: int | None = None) -> None:
        """An Image message stamped ``stamp``, recorded at ``record_ns`` (default: the stamp)."""
        data = np.ascontiguousarray(arr)
        h, w = data.shape[:2]
        msg = self.t["sensor_msgs/msg/Image"](
            header=self.header(stamp, frame),
            height=h,
            width=w,
            encoding=enc,
            is_bigendian=0,
            step=data.nbytes // h,
            data=data.reshape(-1).view(np.uint8),
        )
        self.write(topic, msg, stamp if record_ns is None else record_ns)

    def compressed(self, topic: str, stamp: int, frame: str, fmt: str, data: np.ndarray) -> None:
        msg = self.t["sensor_msgs/msg/CompressedImage"](
            header=self.header(stamp, frame), format=fmt, data=data
        )
        self.write(topic, msg, stamp)

    def info(self, topic: str, stamp: int, frame: str, cam: CameraCalibration) -> None:
        k = cam.intrinsics
        msg = self.t["sensor_msgs/msg/CameraInfo"](
            header=self.header(stamp, frame),
            height=k.height,
            width=k.width,
            distortion_model="plumb_bob",
            D=np.zeros(5),
            K=k.matrix.reshape(-1),
            R=np.eye(3).reshape(-1),
            P=np.hstack([k.matrix, np.zeros((3, 1))]).reshape(-1),
            binning_x=0,
            binning_y=0,
            roi=self.t["sensor_msgs/msg/RegionOfInterest"](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
            ),
        )
        self.write(topic, msg, stamp)

    def tf_rig(self, stamp: int, rig: Rig) -> None:
        """``/tf_static`` with the walker → optical-frame mount of both cameras of ``rig``."""
        self.tf(
            stamp,
            [
                ("walker", c.name + "_optical_frame", c.walker_from_camera)
                for c in (rig.posture, rig.gait)
            ],
        )

    def tf(
        self, stamp: int, edges: list[tuple[str, str, np.ndarray]], topic: str = "/tf_static"
    ) -> None:
        t = self.t
        transforms = []
        for parent, child, m in edges:
            q = Rotation.from_matrix(m[:3, :3]).as_quat()
            transforms.append(
                t["geometry_msgs/msg/TransformStamped"](
                    header=self.header(stamp, parent),
                    child_frame_id=child,
                    transform=t["geometry_msgs/msg/Transform"](
                        translation=t["geometry_msgs/msg/Vector3"](x=m[0, 3], y=m[1, 3], z=m[2, 3]),
                        rotation=t["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
                    ),
                )
            )
        self.write(topic, t["tf2_msgs/msg/TFMessage"](transforms=transforms), stamp)

    def close(self) -> None:
        self.writer.close()


def one_camera_bag(path: Path, *, info: bool = True) -> None:
    rig = small_rig()
    bag = RawBag(path)
    bag.tf(STAMP0, [("walker", "gait_camera_optical_frame", rig.gait.walker_from_camera)])
    for i in range(3):
        f, s = frames(i), STAMP0 + i * PERIOD
        bag.image(
            "/gait_camera/color/image_raw", s, "gait_camera_optical_frame", "rgb8", f["gait_color"]
        )
        bag.image(
            "/gait_camera/depth/image_raw", s, "gait_camera_optical_frame", "16UC1", f["gait_depth"]
        )
        if info:
            bag.info("/gait_camera/color/camera_info", s, "gait_camera_optical_frame", rig.gait)
    bag.close()


def gait_camera_only(src: Path, dst: Path) -> None:
    """Copy a simulated bag's gait camera topics, /tf_static and /odom into a new ROS1 bag."""
    from rosbags.highlevel import AnyReader

    bag = RawBag(dst)
    with AnyReader([src], default_typestore=bag.store) as reader:
        conns = [
            c for c in reader.connections
            if c.topic.startswith("/gait_camera/") or c.topic in ("/tf_static", "/odom")
        ]
        for conn, record_ns, raw in reader.messages(connections=conns):
            bag.write(conn.topic, reader.deserialize(raw, conn.msgtype), record_ns)
    bag.close()
