"""Writing walker sessions as ROS bags (ROS1 ``.bag``, ROS2 mcap or sqlite3).

:class:`SessionBagWriter` writes the layout of docs/contracts.md ("Bag layout"): per camera a
colour and a depth stream (raw ``sensor_msgs/Image`` or the compressed transports), a
``sensor_msgs/CameraInfo`` beside every image with the same stamp, ``/tf_static`` once at open
(``walker`` → each optical frame) and, on request, ``/odom``.

The bag is written under a temporary name beside the target and renamed when the writer closes
without an error, so an exception inside the ``with`` block leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import logging
from collections import deque
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag1 import WriterError as Writer1Error
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.rosbag2 import WriterError as Writer2Error
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore
from scipy.spatial.transform import Rotation

from gaitlab.bags import images
from gaitlab.bags.topics import ODOM_FRAME, CameraTopics, TopicNames
from gaitlab.calibration import Intrinsics, Rig
from gaitlab.errors import InputError, OutputError
from gaitlab.io.atomic import atomic_path, check_output_path
from gaitlab.skeleton import CAMERAS, WALKER_FRAME, optical_frame_id

__all__ = ["BAG_FORMATS", "SessionBagWriter", "make_typestore"]

log = logging.getLogger(__name__)

BagFormat = Literal["ros1", "mcap", "sqlite3"]
BAG_FORMATS: tuple[BagFormat, ...] = ("ros1", "mcap", "sqlite3")
_ROS1_COMPRESSION = {"bz2": Writer1.CompressionFormat.BZ2, "lz4": Writer1.CompressionFormat.LZ4}

_TF_MESSAGE = "tf2_msgs/msg/TFMessage"
_IMAGE = "sensor_msgs/msg/Image"
_COMPRESSED = "sensor_msgs/msg/CompressedImage"
_CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
_ODOMETRY = "nav_msgs/msg/Odometry"


def make_typestore(*, ros2: bool) -> Typestore:
    """The type store for writing: ROS2 Humble, or ROS1 Noetic with ``tf2_msgs/TFMessage`` added.

    Noetic's store in rosbags lacks ``tf2_msgs/msg/TFMessage``; it is registered from its
    one-line definition so ``/tf_static`` can be written to ROS1 bags.
    """
    if ros2:
        return get_typestore(Stores.ROS2_HUMBLE)
    store = get_typestore(Stores.ROS1_NOETIC)
    if _TF_MESSAGE not in store.types:
        store.register(
            get_types_from_msg("geometry_msgs/TransformStamped[] transforms", _TF_MESSAGE)
        )
    return store


class SessionBagWriter:
    """Write one walker session to a ROS bag; use as a context manager.

    Parameters
    ----------
    path : Path or str
        Output: a ``.bag`` file for ROS1, a folder for ROS2 (mcap or sqlite3).
    fmt : {"ros1", "mcap", "sqlite3"}
        Bag format.
    compressed : bool
        Write JPEG colour (``CompressedImage``, quality 80) and ``compressedDepth`` PNG depth
        instead of raw ``Image`` messages.
    rig : Rig
        Calibration written as ``CameraInfo`` (intrinsics) and ``/tf_static`` (extrinsics).
    odometry : bool
        Create the ``/odom`` topic (:meth:`write_odometry`).
    topics : TopicNames, optional
        Topic names; the contract's defaults for raw or compressed when not given.
    compression : {"bz2", "lz4"}, optional
        ROS1 chunk compression.
    overwrite : bool
        Replace an existing output (only once the new bag is complete).
    encode_threads : int
        Threads that encode compressed images (OpenCV releases the GIL, so 2 threads use both
        cores); messages are still written in call order. Ignored for raw bags.

    Examples
    --------
    >>> with SessionBagWriter("s.bag", rig=default_rig()) as bag:  # doctest: +SKIP
    ...     bag.write_image("gait_camera", "depth", stamp_ns, depth_mm)
    """

    def __init__(
        self,
        path: Path | str,
        /,
        *,
        fmt: BagFormat = "ros1",
        compressed: bool = False,
        rig: Rig,
        odometry: bool = False,
        topics: TopicNames | None = None,
        compression: str | None = None,
        overwrite: bool = False,
        encode_threads: int = 1,
    ) -> None:
        if fmt not in BAG_FORMATS:
            raise InputError(f"bag format must be one of {', '.join(BAG_FORMATS)}, got {fmt!r}")
        if compression is not None:
            if fmt != "ros1":
                raise InputError(
                    f"chunk compression {compression!r} is only available for ROS1 bags, not {fmt}"
                )
            if compression not in _ROS1_COMPRESSION:
                raise InputError(
                    f"ROS1 compression must be one of {', '.join(_ROS1_COMPRESSION)}, "
                    f"got {compression!r}"
                )
        if not isinstance(encode_threads, int) or encode_threads < 1:
            raise InputError(f"encode_threads must be a positive integer, got {encode_threads!r}")
        if not isinstance(rig, Rig):
            raise InputError(f"rig must be a gaitlab.calibration.Rig, got {type(rig).__name__}")
        self.path = Path(path)
        self.fmt: BagFormat = fmt
        self.compressed = compressed
        self.rig = rig
        self.topics = topics or TopicNames.default(compressed=compressed)
        self.compression = compression
        self.odometry = odometry
        self.counts: dict[str, int] = {}
        check_output_path(self.path, overwrite=overwrite, what="bag")

        self._ros2 = fmt != "ros1"
        self._store = make_typestore(ros2=self._ros2)
        self._types: dict[str, Any] = {
            name: self._store.types[name]
            for name in (
                _IMAGE,
                _COMPRESSED,
                _CAMERA_INFO,
                _ODOMETRY,
                _TF_MESSAGE,
                "std_msgs/msg/Header",
                "builtin_interfaces/msg/Time",
                "sensor_msgs/msg/RegionOfInterest",
                "geometry_msgs/msg/TransformStamped",
                "geometry_msgs/msg/Transform",
                "geometry_msgs/msg/Vector3",
                "geometry_msgs/msg/Quaternion",
                "geometry_msgs/msg/Point",
                "geometry_msgs/msg/Pose",
                "geometry_msgs/msg/PoseWithCovariance",
                "geometry_msgs/msg/Twist",
                "geometry_msgs/msg/TwistWithCovariance",
            )
        }
        self._serialize = self._store.serialize_cdr if self._ros2 else self._store.serialize_ros1
        self._stack = contextlib.ExitStack()
        self._writer: Writer1 | Writer2 | None = None
        self._conns: dict[str, Any] = {}
        self._seq: dict[str, int] = {}
        self._tf_pending = True
        self._writer_path = self.path
        self._pool = (
            ThreadPoolExecutor(encode_threads, thread_name_prefix="gaitlab-encode")
            if compressed and encode_threads > 1
            else None
        )
        self._queue: deque[Callable[[], list[tuple[str, int, Any]]]] = deque()
        self._queue_max = 2 * encode_threads
        self._closed = False

    # --- lifecycle ---------------------------------------------------------------------------

    def __enter__(self) -> SessionBagWriter:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self._abort(exc_type, exc, tb)

    def open(self) -> None:
        """Create the temporary bag and its connections (``/tf_static`` comes with the first)."""
        if self._writer is not None or self._closed:
            raise OutputError(f"bag writer for {self.path} was already opened")
        tmp = self._stack.enter_context(atomic_path(self.path, directory=self._ros2))
        try:
            # rosbags creates its output itself and refuses an existing one.
            if self._ros2:
                tmp.rmdir()
                plugin = StoragePlugin.MCAP if self.fmt == "mcap" else StoragePlugin.SQLITE3
                writer: Writer1 | Writer2 = Writer2(tmp, version=8, storage_plugin=plugin)
            else:
                tmp.unlink()
                writer = Writer1(tmp)
                if self.compression:
                    writer.set_compression(_ROS1_COMPRESSION[self.compression])
            writer.open()
            self._writer = writer
            self._writer_path = tmp
            for cam in CAMERAS:
                ct = self.topics.camera(cam)
                self._add_camera(cam, ct)
            self._add(self.topics.tf_static, _TF_MESSAGE, latching=True)
            if self.odometry:
                if not self.topics.odom:
                    raise InputError("odometry=True needs an odom topic name in topics")
                self._add(self.topics.odom, _ODOMETRY)
        except OSError as err:
            self._abort(type(err), err, err.__traceback__)
            raise OutputError(f"cannot write bag {self.path}: {err}") from err
        except BaseException as err:
            self._abort(type(err), err, err.__traceback__)
            raise

    def close(self) -> None:
        """Finish the bag and move it to its final path."""
        if self._closed:
            return
        if self._writer is None:
            raise OutputError(f"bag writer for {self.path} was never opened")
        try:
            self._flush_queue()
            if self._pool is not None:
                self._pool.shutdown()
            if self._tf_pending:
                self._write_tf_static(1)
            self._writer.close()
            if self._ros2:
                self._rename_storage_file()
        except (OSError, Writer1Error, Writer2Error) as err:
            self._abort(type(err), err, err.__traceback__)
            raise OutputError(f"cannot finish bag {self.path}: {err}") from err
        except BaseException as err:  # Ctrl-C (exit 130) or a bug: not the bag's fault
            self._abort(type(err), err, err.__traceback__)
            raise
        self._writer = None
        self._closed = True
        try:
            self._stack.close()
        except OSError as err:
            raise OutputError(f"cannot move the finished bag to {self.path}: {err}") from err
        log.info("wrote %s (%s)", self.path, ", ".join(f"{t}: {n}" for t, n in self.counts.items()))

    def _rename_storage_file(self) -> None:
        # rosbags names the storage file after its folder, here the temporary one: give it the
        # final name and update metadata.yaml, which lists it by relative path.
        folder = Path(self._writer_path)
        for old in folder.iterdir():
            if old.name.startswith(folder.name) and old.suffix in (".mcap", ".db3"):
                new = folder / f"{self.path.name}{old.suffix}"
                old.rename(new)
                meta = folder / "metadata.yaml"
                meta.write_text(meta.read_text().replace(old.name, new.name))

    def _abort(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._closed:
            return
        self._closed = True
        self._queue.clear()
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
        if self._writer is not None:
            with contextlib.suppress(Exception):
                self._writer.close()
            self._writer = None
        self._stack.__exit__(exc_type, exc, tb)

    # --- connections ---------------------------------------------------------------------------

    def _add(self, topic: str, msgtype: str, *, latching: bool = False) -> None:
        assert self._writer is not None
        if topic in self._conns:
            raise InputError(f"topic {topic} is used twice in the bag's topic names")
        if isinstance(self._writer, Writer1):
            conn = self._writer.add_connection(
                topic, msgtype, typestore=self._store, latching=1 if latching else None
            )
        else:
            conn = self._writer.add_connection(topic, msgtype, typestore=self._store)
        self._conns[topic] = conn
        self._seq[topic] = 0
        self.counts[topic] = 0

    def _add_camera(self, camera: str, topics: CameraTopics) -> None:
        missing = [
            f for f in ("color", "depth", "color_info", "depth_info") if not getattr(topics, f)
        ]
        if missing:
            raise InputError(f"topic names of {camera} lack {', '.join(missing)}")
        img_type = _COMPRESSED if self.compressed else _IMAGE
        assert topics.color and topics.depth and topics.color_info and topics.depth_info
        self._add(topics.color, img_type)
        self._add(topics.depth, img_type)
        self._add(topics.color_info, _CAMERA_INFO)
        self._add(topics.depth_info, _CAMERA_INFO)

    def _write(self, topic: str, stamp_ns: int, msg: Any) -> None:
        if self._writer is None:
            raise OutputError(f"bag {self.path} is not open for writing")
        if self._tf_pending:
            self._write_tf_static(stamp_ns)
        data = self._serialize(msg, msg.__msgtype__)
        self._writer.write(self._conns[topic], stamp_ns, data)
        self.counts[topic] += 1

    def _enqueue(self, job: Callable[[], list[tuple[str, int, Any]]]) -> None:
        self._queue.append(job)
        while len(self._queue) > self._queue_max:
            for topic, when, msg in self._queue.popleft()():
                self._write(topic, when, msg)

    def _flush_queue(self) -> None:
        while self._queue:
            for topic, when, msg in self._queue.popleft()():
                self._write(topic, when, msg)

    # --- messages ------------------------------------------------------------------------------

    def _header(self, topic: str, stamp_ns: int, frame_id: str) -> Any:
        t = self._types
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        stamp = t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
        if self._ros2:
            return t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)
        seq = self._seq[topic]
        self._seq[topic] = seq + 1  # numbered in call order, also when written later
        return t["std_msgs/msg/Header"](seq=seq, stamp=stamp, frame_id=frame_id)

    def _camera_info(self, topic: str, stamp_ns: int, camera: str, k: Intrinsics) -> Any:
        t = self._types
        kmat = k.matrix.reshape(-1)
        pmat = np.hstack([k.matrix, np.zeros((3, 1))]).reshape(-1)
        roi = t["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        arrays = {"d": np.zeros(5), "k": kmat, "r": np.eye(3).reshape(-1), "p": pmat}
        if not self._ros2:
            arrays = {key.upper(): val for key, val in arrays.items()}
        return t[_CAMERA_INFO](
            header=self._header(topic, stamp_ns, optical_frame_id(camera)),
            height=k.height,
            width=k.width,
            distortion_model="plumb_bob",
            binning_x=0,
            binning_y=0,
            roi=roi,
            **arrays,
        )

    def _write_tf_static(self, stamp_ns: int) -> None:
        # Written once, stamped with the session's first message so the bag's time span is
        # the recording's (a stamp of 0 would stretch it back to 1970).
        self._tf_pending = False
        t = self._types
        topic = self.topics.tf_static
        transforms = []
        for cam in CAMERAS:
            m = self.rig.camera(cam).walker_from_camera
            qx, qy, qz, qw = Rotation.from_matrix(m[:3, :3]).as_quat()
            transforms.append(
                t["geometry_msgs/msg/TransformStamped"](
                    header=self._header(topic, stamp_ns, WALKER_FRAME),
                    child_frame_id=optical_frame_id(cam),
                    transform=t["geometry_msgs/msg/Transform"](
                        translation=t["geometry_msgs/msg/Vector3"](
                            x=float(m[0, 3]), y=float(m[1, 3]), z=float(m[2, 3])
                        ),
                        rotation=t["geometry_msgs/msg/Quaternion"](
                            x=float(qx), y=float(qy), z=float(qz), w=float(qw)
                        ),
                    ),
                )
            )
        self._write(topic, stamp_ns, t[_TF_MESSAGE](transforms=transforms))

    def write_image(
        self,
        camera: str,
        stream: Literal["color", "depth"],
        stamp_ns: int,
        image: np.ndarray,
        *,
        record_ns: int | None = None,
    ) -> None:
        """Write one image and its ``CameraInfo`` with the same stamp.

        Parameters
        ----------
        camera : {"posture_camera", "gait_camera"}
        stream : {"color", "depth"}
        stamp_ns : int
            Capture time, ns since the epoch (header stamp and bag time).
        image : ndarray
            Colour: uint8, shape (H, W, 3), RGB. Depth: uint16, shape (H, W), millimetres,
            0 = no reading. H, W must match the camera's intrinsics.
        record_ns : int, optional
            Bag (receive) time, ns; ``stamp_ns`` when not given. A record time later than the
            stamp models transport latency, and readers see messages in record order.
        """
        if camera not in CAMERAS:
            raise InputError(f"camera must be one of {', '.join(CAMERAS)}, got {camera!r}")
        if stream not in ("color", "depth"):
            raise InputError(f"stream must be 'color' or 'depth', got {stream!r}")
        stamp_ns = int(stamp_ns)
        if stamp_ns <= 0:
            raise InputError(f"stamp_ns must be a positive time in ns, got {stamp_ns}")
        k = self.rig.camera(camera).intrinsics
        what = f"{camera} {stream} image"
        img = (
            images.check_color(image, what=what)
            if stream == "color"
            else images.check_depth(image, what=what)
        )
        if img.shape[:2] != (k.height, k.width):
            raise InputError(
                f"{what} is {img.shape[1]}×{img.shape[0]}, expected {k.width}×{k.height} "
                "(the camera's intrinsics)"
            )
        ct = self.topics.camera(camera)
        topic = ct.color if stream == "color" else ct.depth
        info_topic = ct.color_info if stream == "color" else ct.depth_info
        assert topic and info_topic
        frame = optical_frame_id(camera)
        t = self._types
        header = self._header(topic, stamp_ns, frame)
        when = stamp_ns if record_ns is None else int(record_ns)
        info = self._camera_info(info_topic, stamp_ns, camera, k)
        if self.compressed:
            encode: Callable[[np.ndarray], np.ndarray]
            if stream == "color":
                encode, fmt = images.encode_jpeg, images.COLOR_JPEG_FORMAT
            else:
                encode, fmt = images.encode_compressed_depth, images.DEPTH_PNG_FORMAT
            if self._pool is not None:
                # The caller may reuse its buffer: the worker gets a copy.
                future = self._pool.submit(encode, img.copy())

                def finish() -> list[tuple[str, int, Any]]:
                    msg = t[_COMPRESSED](header=header, format=fmt, data=future.result())
                    return [(topic, when, msg), (info_topic, when, info)]

                self._enqueue(finish)
                return
            msg = t[_COMPRESSED](header=header, format=fmt, data=encode(img))
        else:
            h, w = img.shape[:2]
            if stream == "color":
                enc, step = "rgb8", w * 3
            else:
                enc, step = "16UC1", w * 2
            msg = t[_IMAGE](
                header=header,
                height=h,
                width=w,
                encoding=enc,
                is_bigendian=0,
                step=step,
                data=img.reshape(-1).view(np.uint8),
            )
        self._write(topic, when, msg)
        self._write(info_topic, when, info)

    def write_odometry(
        self,
        stamp_ns: int,
        *,
        x_m: float,
        y_m: float,
        heading_rad: float,
        v_forward_m_s: float,
        v_lateral_m_s: float,
        yaw_rate_rad_s: float,
    ) -> None:
        """Write the walker's pose in ``odom`` and its twist in the walker frame.

        Parameters
        ----------
        stamp_ns : int
            Time, ns.
        x_m, y_m : float
            Walker position in the odometry frame, m.
        heading_rad : float
            Walker yaw in the odometry frame (counter-clockwise from odom x), rad.
        v_forward_m_s, v_lateral_m_s, yaw_rate_rad_s : float
            Twist in the walker frame: forward (x), lateral (y, left) speed and yaw rate.
        """
        if not self.odometry or not self.topics.odom:
            raise InputError("write_odometry needs a writer opened with odometry=True")
        t = self._types
        topic = self.topics.odom
        half = 0.5 * float(heading_rad)
        pose = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=float(x_m), y=float(y_m), z=0.0),
            orientation=t["geometry_msgs/msg/Quaternion"](
                x=0.0, y=0.0, z=float(np.sin(half)), w=float(np.cos(half))
            ),
        )
        twist = t["geometry_msgs/msg/Twist"](
            linear=t["geometry_msgs/msg/Vector3"](
                x=float(v_forward_m_s), y=float(v_lateral_m_s), z=0.0
            ),
            angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=float(yaw_rate_rad_s)),
        )
        msg = t[_ODOMETRY](
            header=self._header(topic, int(stamp_ns), ODOM_FRAME),
            child_frame_id=WALKER_FRAME,
            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
        )
        if self._queue:  # keep call order behind images still being encoded
            self._enqueue(lambda: [(topic, int(stamp_ns), msg)])
        else:
            self._write(topic, int(stamp_ns), msg)
