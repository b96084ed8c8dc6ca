"""Reading walker sessions from ROS bags: topic discovery, calibration, streaming messages.

:class:`SessionReader` opens a ROS1 ``.bag`` (uncompressed, bz2 or lz4 chunks) or a ROS2 bag
folder (sqlite3 or mcap) with rosbags' ``AnyReader``, finds the two cameras' colour, depth and
camera_info topics, builds the :class:`~gaitlab.calibration.Rig` from ``CameraInfo`` and
``/tf_static`` (or a calibration file), and streams the image messages in bag order with
bounded memory: nothing but the current message is held.

Topic discovery
---------------
Image topics (``sensor_msgs/msg/Image`` or ``CompressedImage``) and ``CameraInfo`` topics are
grouped by namespace: the part of the name before the first segment that names a stream
(``color``, ``rgb``, ``depth``, ``image…``, ``camera_info``), e.g. ``/gait_camera`` for
``/gait_camera/depth/image_raw``. A namespace whose name contains ``posture``, ``upper`` or
``top`` is the posture camera, one with ``gait``, ``lower`` or ``bottom`` the gait camera. When
names do not tell, two namespaces are told apart by their mounting height in ``/tf_static``
(the higher camera is the posture camera). Inside a namespace, an image topic whose name contains
``depth`` is the depth stream, the others colour; with several candidates, registered/aligned
depth, then raw over compressed, then the one with most messages is used. Everything can be
overridden by a :class:`~gaitlab.bags.topics.TopicNames` or a profile file (:func:`read_profile`).
"""

from __future__ import annotations

import json
import logging
import re
import sqlite3
import struct
import tomllib
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag1 import ReaderError as ReaderError1
from rosbags.rosbag2 import ReaderError as ReaderError2
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from gaitlab.bags import images
from gaitlab.bags.calibration_files import load_calibration
from gaitlab.bags.kinds import bags_in
from gaitlab.bags.topics import STREAMS, TF_STATIC_TOPIC, CameraTopics, TopicNames
from gaitlab.calibration import CameraCalibration, Intrinsics, Rig, default_rig
from gaitlab.errors import BagError, CalibrationError
from gaitlab.skeleton import CAMERAS, GAIT_CAMERA, POSTURE_CAMERA

__all__ = [
    "STREAMS",
    "SessionReader",
    "TopicSummary",
    "open_session",
    "raw_records",
    "read_profile",
    "stream_name",
]

log = logging.getLogger(__name__)

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
INFO_TYPE = "sensor_msgs/msg/CameraInfo"
TF_TYPE = "tf2_msgs/msg/TFMessage"
TF_TOPIC = "/tf"
TF_SCAN_MESSAGES = 300
"""Messages of ``/tf`` read for camera mounts missing from ``/tf_static``."""


BASE_FRAMES: tuple[str, ...] = ("walker", "base_link", "base_footprint")
"""Frames tried, in order, as the walker frame of ``/tf_static`` when none is given."""

try:  # rosbags reads sqlite3 bags with apsw when it is installed
    from apsw import Error as _ApswError
except ImportError:  # pragma: no cover
    _ApswError = sqlite3.Error  # type: ignore[assignment,misc]

READ_ERRORS: tuple[type[BaseException], ...] = (
    _ApswError,
    AnyReaderError,
    ReaderError1,
    ReaderError2,
    SerdeError,
    AssertionError,
    EOFError,
    IndexError,
    KeyError,
    OSError,
    OverflowError,
    RuntimeError,
    TypeError,
    ValueError,
    sqlite3.Error,
    struct.error,
)
"""What rosbags and its storage back-ends raise on damaged files (turned into BagError).

Measured on truncated and overwritten ROS1 (raw, bz2, lz4), mcap and sqlite3 bags: besides
rosbags' own errors, the chunk decompressors raise OSError (bz2) or RuntimeError (lz4, a
chunk overwritten in the middle of an indexed bag), the readers AssertionError, TypeError (the
mcap reader on a file that ends after its magic), OverflowError, struct.error or
UnicodeDecodeError (a ValueError). Because these are also what a bug raises, they are caught
only around the calls into rosbags (:func:`raw_records`, :meth:`SessionReader.read_messages`
and the opening of the bag), never around gaitlab's own code: a bug in gaitlab surfaces as itself,
not as a damaged bag."""

def raw_records(
    reader: Any,
    connections: Sequence[Any],
    /,
    *,
    failure: Callable[[BaseException], str],
    start_ns: int | None = None,
) -> Iterator[tuple[Any, int, bytes]]:
    """A rosbags reader's raw records of ``connections``, in bag order.

    Yields ``(connection, record_ns, raw bytes)``. Only rosbags and its storage back-ends run
    inside the ``try``: what they raise on a damaged file (:data:`READ_ERRORS`) becomes a
    :class:`BagError` with the message ``failure(error)``; whatever the caller does with a
    record is outside it (a bug there surfaces as itself).
    """
    try:
        records = reader.messages(connections=list(connections), start=start_ns)
    except READ_ERRORS as err:
        raise BagError(failure(err)) from err
    try:
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except READ_ERRORS as err:
                raise BagError(failure(err)) from err
            yield record
    finally:
        records.close()


_POSTURE_WORDS = ("posture", "upper", "top")
_GAIT_WORDS = ("gait", "lower", "bottom")
_STREAM_SEGMENT = re.compile(r"^(colou?r|rgb|depth.*|image.*|camera_info|aligned.*|ir|infra.*)$")


def stream_name(camera: str, kind: str) -> str:
    """Stream key of a camera's colour or depth images, e.g. ``('gait_camera', 'depth')``."""
    return f"{camera.removesuffix('_camera')}_{kind}"


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag as found: name, type, message count."""

    topic: str
    msgtype: str
    count: int


def _namespace(topic: str) -> str:
    parts = [p for p in topic.split("/") if p]
    ns: list[str] = []
    for p in parts:
        if _STREAM_SEGMENT.match(p.lower()):
            break
        ns.append(p)
    return "/" + "/".join(ns)


def _words(text: str) -> set[str]:
    return {w for w in re.split(r"[/_\-.]+", text.lower()) if w}


def _camera_of_name(namespace: str) -> str | None:
    words = _words(namespace)
    posture = any(w in words for w in _POSTURE_WORDS)
    gait = any(w in words for w in _GAIT_WORDS)
    if posture == gait:
        return None
    return POSTURE_CAMERA if posture else GAIT_CAMERA


def read_profile(path: Path | str, /) -> dict[str, Any]:
    """Read a topic profile (TOML or JSON).

    The profile may set, per camera table ``posture_camera`` / ``gait_camera``, any of
    ``color``, ``depth``, ``color_info``, ``depth_info``; and at the top level ``tf_static``,
    ``base_frame`` and ``calibration`` (a calibration file, relative to the profile)::

        base_frame = "base_link"
        [gait_camera]
        color = "/cam_low/rgb/image_raw"
        depth = "/cam_low/depth_registered/image_raw"

    Returns
    -------
    dict
        The checked profile.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise BagError(f"cannot read topic profile {p}: {err.strerror or err}") from err
    try:
        data = json.loads(text) if p.suffix.lower() == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        raise BagError(
            f"topic profile {p} is not valid {p.suffix.lstrip('.') or 'TOML'}: {err}"
        ) from err
    if not isinstance(data, dict):
        raise BagError(f"topic profile {p} must hold a table/object")
    allowed_top = {POSTURE_CAMERA, GAIT_CAMERA, "tf_static", "base_frame", "calibration"}
    allowed_cam = {"color", "depth", "color_info", "depth_info"}
    for key, value in data.items():
        if key not in allowed_top:
            raise BagError(
                f"topic profile {p}: unknown key {key!r} "
                f"(expected {', '.join(sorted(allowed_top))})"
            )
        if key in CAMERAS:
            if not isinstance(value, dict) or set(value) - allowed_cam:
                raise BagError(
                    f"topic profile {p}: [{key}] may only set {', '.join(sorted(allowed_cam))}"
                )
            if not all(isinstance(v, str) and v.startswith("/") for v in value.values()):
                raise BagError(f"topic profile {p}: [{key}] topics must be strings starting with /")
        elif not isinstance(value, str):
            raise BagError(f"topic profile {p}: {key} must be a string")
    if "calibration" in data:
        data["calibration"] = str((p.parent / data["calibration"]).resolve())
    return data


class SessionReader:
    """A walker session bag, opened for streaming; use as a context manager.

    Parameters
    ----------
    path : Path or str
        ROS1 ``.bag`` file or ROS2 bag folder.
    topics : TopicNames, optional
        Topic names that override discovery (``None`` fields are discovered).
    profile : Path, optional
        A profile file (:func:`read_profile`) with topic names, base frame, calibration file.
    calibration : Path or sequence of Path, optional
        Calibration file(s) that override the bag's camera_info and ``/tf_static``
        (:func:`gaitlab.bags.calibration_files.load_calibration`).
    single_camera : bool
        Accept a bag with one camera only and analyse that half; otherwise such a bag is an
        error naming what is missing.
    depth_only : bool
        Read only the depth streams (no colour topic needed; FrameSet colours are ``None``).
    base_frame : str, optional
        Walker frame in ``/tf_static``; :data:`BASE_FRAMES` are tried when not given.
    allow_uncalibrated : bool
        When a camera has no ``/tf_static`` mounting and no calibration file is given, open the
        bag anyway instead of refusing it: the camera is listed in :attr:`uncalibrated` and holds
        the walker's documented mounting until its pose is measured
        (:func:`gaitlab.floor.calibrate_from_floor`, which analyze and inspect call).

    Attributes
    ----------
    topics : TopicNames
        The topics in use (``None`` where a stream is not read).
    cameras : tuple of str
        The cameras present (both, or one with ``single_camera``).
    rig : Rig
        Calibration. With one camera only, the missing camera's entry is the default rig's.
    calibration_source : str
        Where the calibration came from (``bag``, the file name, ``uncalibrated`` or, after
        :func:`gaitlab.floor.calibrate_from_floor`, ``floor``).
    uncalibrated : list of str
        With ``allow_uncalibrated``: the cameras without a mounting in the bag or a file.
    floor : dict of str to FloorPose
        Set by :func:`gaitlab.floor.calibrate_from_floor`: the floor fit of each camera whose
        pose came from it.
    floor_mounted : list of str
        Set by :func:`gaitlab.floor.calibrate_from_floor`: the uncalibrated cameras whose pose
        is the documented mounting because they see no floor.
    found : list of TopicSummary
        Every topic of the bag.
    warnings : list of str
        What was worked around (intrinsics scaled to the image size, messages without header
        stamps synchronised by record time), for ``run.json``.
    """

    def __init__(
        self,
        path: Path | str,
        /,
        *,
        topics: TopicNames | None = None,
        profile: Path | str | None = None,
        calibration: Path | str | Sequence[Path | str] | None = None,
        single_camera: bool = False,
        depth_only: bool = False,
        base_frame: str | None = None,
        allow_uncalibrated: bool = False,
    ) -> None:
        self.path = Path(path)
        self.name = self.path.name
        self._override = topics
        self._profile = read_profile(profile) if profile is not None else {}
        self._calibration_arg = calibration
        if calibration is None and "calibration" in self._profile:
            self._calibration_arg = self._profile["calibration"]
        self.single_camera = single_camera
        self.depth_only = depth_only
        self.base_frame_arg = base_frame or self._profile.get("base_frame")
        self.tf_topic = self._profile.get("tf_static", TF_STATIC_TOPIC)
        self._reader: AnyReader | None = None
        self.bag_opened = False  # the file opened as a bag (discovery may still have failed)
        self.found: list[TopicSummary] = []
        self.topics = TopicNames(
            posture=CameraTopics(None, None, None, None),
            gait=CameraTopics(None, None, None, None),
        )
        self.cameras: tuple[str, ...] = ()
        self.missing: list[str] = []
        self.rig: Rig = default_rig()
        self.calibration_source = ""
        self.base_frame: str | None = None
        self.frame_ids: dict[str, str] = {}
        self._conns: dict[str, Any] = {}
        self._stream_of_conn: dict[int, str] = {}
        self._tf: dict[tuple[str, str], np.ndarray] | None = None
        self._kinds: dict[str, str] = {}
        self.warnings: list[str] = []
        self.unstamped: dict[str, int] = {}
        self.allow_uncalibrated = allow_uncalibrated
        self.uncalibrated: list[str] = []  # cameras with intrinsics but no mounting
        self.floor: dict[str, Any] = {}
        self.floor_mounted: list[str] = []
        self.recovery: dict[str, Any] | None = None  # set when the bag was cut short

    # --- lifecycle ---------------------------------------------------------------------------

    def __enter__(self) -> SessionReader:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def open(self) -> None:
        """Open the bag, discover its topics and read its calibration."""
        if not self.path.exists():
            raise BagError(f"{self.path} does not exist")
        try:
            reader = AnyReader([self.path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
            reader.open()
        except READ_ERRORS as err:
            reader = self._recover(err)
        self._reader = reader
        self.bag_opened = True
        try:
            self.found = [TopicSummary(c.topic, c.msgtype, c.msgcount) for c in reader.connections]
            self._discover()
            self._calibrate()
            self._check_image_sizes()
        except BaseException:
            self.close()
            raise

    def _recover(self, err: BaseException) -> AnyReader:
        """Open a bag cut short (no index, no summary, torn pages) with :mod:`gaitlab.bags.recover`.

        Raises the :class:`BagError` of the original failure when the file is not a bag cut
        short, or when nothing could be recovered from it.
        """
        from gaitlab.bags.recover import open_recovered

        looks_cut = self._looks_like_a_bag()
        if not looks_cut:
            raise BagError(self._open_error(err)) from err
        try:
            reader, storage = open_recovered(self.path)
        except READ_ERRORS as again:
            log.debug("%s: recovery failed too: %s", self.name, again)
            raise BagError(self._open_error(err)) from err
        n = sum(c.msgcount for c in reader.connections)
        if n == 0:
            reader.close()
            raise BagError(self._open_error(err)) from err
        self.recovery = {
            "reason": str(err) or type(err).__name__,
            "format": "ros1" if self.path.suffix == ".bag" and self.path.is_file() else
            storage.path.suffix.lstrip(".").replace("db3", "sqlite3"),
            "file_bytes": int(storage.file_bytes),
            "bytes_read": int(storage.bytes_read),
            "torn_last_chunk": bool(storage.torn_chunk),
            "messages_recovered": int(n),
            "first_record_ns": int(reader.start_time),
            "last_record_ns": int(reader.end_time) - 1,
        }
        whole = storage.bytes_read >= storage.file_bytes and not storage.torn_chunk
        self.recovery["file_complete"] = whole
        span_s = (reader.end_time - 1 - reader.start_time) * 1e-9
        text = (
            f"recording read front to back: {self.name} could not be read as written "
            f"({self.recovery['reason']}), but its file is complete; all {n} messages "
            f"({span_s:.2f} s) were read"
            if whole else
            f"recording cut short: {self.name} could not be read as written "
            f"({self.recovery['reason']}); {n} complete messages were recovered by reading it "
            f"front to back, up to {span_s:.2f} s after its first message — the session ends "
            "there"
        )
        log.warning("%s", text)
        self.warnings.append(text)
        return reader

    def _looks_like_a_bag(self) -> bool:
        """A ROS1 file with the bag magic, or a ROS2 folder (or file) with one mcap/db3 file."""
        if self.path.is_file():
            if self.path.suffix in (".mcap", ".db3"):
                return True
            with open(self.path, "rb") as fh:
                return fh.read(13).startswith(b"#ROSBAG V2.0")
        files = [p for p in self.path.iterdir() if p.suffix in (".mcap", ".db3")]
        return len(files) == 1

    def _open_error(self, err: BaseException) -> str:
        text = str(err) or type(err).__name__
        if self.path.is_dir():
            if not (self.path / "metadata.yaml").exists():
                held = bags_in(self.path)
                if held:
                    return (
                        f"{self.path} is a folder of {held} recordings, not one: "
                        f"`gaitlab batch {self.path}` analyses them all"
                    )
                return f"{self.path} is not a ROS2 bag folder (no metadata.yaml)"
            return f"cannot open ROS2 bag {self.path}: {text}"
        with open(self.path, "rb") as fh:
            magic = fh.read(13)
        if magic.startswith(b"#ROSBAG V2.0"):
            if "index" in text.lower() or "header" in text.lower():
                return (
                    f"{self.path} is truncated or its index is damaged ({text}); "
                    "`rosbag reindex` may repair it"
                )
            return f"cannot read ROS1 bag {self.path}: {text}"
        if self.path.suffix != ".bag":
            return f"{self.path} is not a ROS bag (expected a ROS1 .bag file or a ROS2 bag folder)"
        # the magic says it all; the reader's own complaint about the bytes would only confuse
        return f"{self.path} is not a ROS1 bag (its first bytes are not '#ROSBAG V2.0')"

    def close(self) -> None:
        """Close the bag (idempotent)."""
        if self._reader is not None:
            reader, self._reader = self._reader, None
            try:
                reader.close()
            except AnyReaderError:  # pragma: no cover - already closed
                pass

    @property
    def reader(self) -> AnyReader:
        """The open rosbags reader."""
        if self._reader is None:
            raise BagError(f"{self.path} is not open")
        return self._reader

    # --- discovery -----------------------------------------------------------------------------

    def _found_text(self, topics: Iterable[str] | None = None) -> str:
        shown = list(topics) if topics is not None else [t.topic for t in self.found]
        return ", ".join(shown) if shown else "no topics"

    def _discover(self) -> None:
        conns = {c.topic: c for c in self.reader.connections}
        self._conns = conns
        image_topics = [c.topic for c in self.reader.connections if c.msgtype in IMAGE_TYPES]
        info_topics = [c.topic for c in self.reader.connections if c.msgtype == INFO_TYPE]
        override: dict[str, dict[str, str | None]] = {cam: {} for cam in CAMERAS}
        for cam in CAMERAS:
            if self._override is not None:
                ct = self._override.camera(cam)
                for f in ("color", "depth", "color_info", "depth_info"):
                    if getattr(ct, f):
                        override[cam][f] = getattr(ct, f)
            for f, v in dict(self._profile.get(cam, {})).items():
                override[cam][f] = v
        for cam, fields in override.items():
            for f, topic in fields.items():
                if topic not in conns:
                    raise BagError(
                        f"{f} topic {topic} of camera {cam!r} given in the options is not in "
                        f"{self.name} (found: {self._found_text()})"
                    )
                want = (INFO_TYPE,) if f.endswith("_info") else IMAGE_TYPES
                if conns[topic].msgtype not in want:
                    raise BagError(
                        f"{f} topic {topic} of camera {cam!r} in {self.name} is "
                        f"{conns[topic].msgtype}, expected {' or '.join(want)}"
                    )

        by_ns: dict[str, list[str]] = {}
        for t in image_topics + info_topics:
            by_ns.setdefault(_namespace(t), []).append(t)
        image_ns = [ns for ns in by_ns if any(t in image_topics for t in by_ns[ns])]
        # Namespaces of topics given by the user belong to that camera; the camera's other
        # streams are then looked for there, never in the other camera's namespace.
        assigned: dict[str, str] = {
            _namespace(topic): cam
            for cam, fields in override.items()
            for topic in fields.values()
            if topic
        }
        unknown: list[str] = []
        for ns in image_ns:
            if ns in assigned:
                continue
            which = _camera_of_name(ns)
            if which is None or which in assigned.values():
                unknown.append(ns)
            else:
                assigned[ns] = which
        if unknown:
            self._assign_by_height(unknown, assigned, by_ns, info_topics)

        chosen: dict[str, dict[str, str | None]] = {}
        for cam in CAMERAS:
            ns_list = [ns for ns, c in assigned.items() if c == cam]
            cam_topics = [t for ns in ns_list for t in by_ns[ns]]
            imgs = [t for t in cam_topics if t in image_topics]
            infos = [t for t in cam_topics if t in info_topics]
            depth = [t for t in imgs if "depth" in t.lower()]
            color = [t for t in imgs if "depth" not in t.lower()]
            depth_info = [t for t in infos if "depth" in t.lower()]
            color_info = [t for t in infos if "depth" not in t.lower()]
            pick: dict[str, str | None] = {
                "color": self._best(color),
                "depth": self._best(depth),
                "color_info": self._best(color_info) or self._best(depth_info),
                "depth_info": self._best(depth_info) or self._best(color_info),
            }
            pick.update(override[cam])
            if self.depth_only:
                pick["color"] = None
            chosen[cam] = pick

        present = [cam for cam in CAMERAS if chosen[cam]["color"] or chosen[cam]["depth"]]
        if not image_topics:
            raise BagError(
                f"no image topics (sensor_msgs/msg/Image or CompressedImage) in {self.name} "
                f"(found: {self._found_text(f'{t.topic} [{t.msgtype}]' for t in self.found)})"
            )
        for cam in present:
            pick = chosen[cam]
            cam_found = [t for t in image_topics + info_topics if t in pick.values()] or [
                t for ns, c in assigned.items() if c == cam for t in by_ns[ns]
            ]
            short = cam.removesuffix("_camera")
            if not pick["depth"]:
                raise BagError(
                    f"no depth topic for camera '{short}' in {self.name} "
                    f"(found: {self._found_text(cam_found)})"
                )
            if not pick["color"] and not self.depth_only:
                raise BagError(
                    f"no colour topic for camera '{short}' in {self.name} "
                    f"(found: {self._found_text(cam_found)}; pass depth_only / --depth-only "
                    "to analyse depth alone)"
                )
        if len(present) == 0:
            raise BagError(
                f"no camera could be identified in {self.name} "
                f"(image topics: {self._found_text(image_topics)}); give the topics in a profile"
            )
        if len(present) == 1:
            other = next(c for c in CAMERAS if c not in present)
            self.missing = [other]
            if not self.single_camera:
                raise BagError(
                    f"{self.name} has only the {present[0]} "
                    f"({self._found_text(t for t in chosen[present[0]].values() if t)}); "
                    f"no topics for the {other} were found "
                    f"(image topics: {self._found_text(image_topics)}). "
                    "Pass single_camera / --single-camera to analyse the half that exists"
                )
            log.warning("%s: only the %s is present, %s is missing", self.name, present[0], other)
        self.cameras = tuple(present)
        self.topics = TopicNames(
            posture=CameraTopics(**chosen[POSTURE_CAMERA])
            if POSTURE_CAMERA in present
            else CameraTopics(None, None, None, None),
            gait=CameraTopics(**chosen[GAIT_CAMERA])
            if GAIT_CAMERA in present
            else CameraTopics(None, None, None, None),
            tf_static=self.tf_topic,
            odom="/odom" if "/odom" in conns else None,
        )
        self._stream_of_conn = {}
        for cam in present:
            ct = self.topics.camera(cam)
            for kind, topic in (("color", ct.color), ("depth", ct.depth)):
                if topic:
                    self._stream_of_conn[conns[topic].id] = stream_name(cam, kind)
                    self._kinds[stream_name(cam, kind)] = conns[topic].msgtype

    def _best(self, topics: list[str]) -> str | None:
        if not topics:
            return None

        def rank(t: str) -> tuple[int, int, int, int]:
            low = t.lower()
            registered = "registered" in low or "aligned" in low
            compressed = self._conns[t].msgtype.endswith("CompressedImage")
            return (not registered, compressed, -self._conns[t].msgcount, len(t))

        return min(topics, key=rank)

    def _assign_by_height(
        self,
        unknown: list[str],
        assigned: dict[str, str],
        by_ns: dict[str, list[str]],
        info_topics: list[str],
    ) -> None:
        free = [c for c in CAMERAS if c not in assigned.values()]
        if not free:
            log.info("%s: image topics under %s are not used", self.name, ", ".join(unknown))
            return
        if len(unknown) == 1 and len(free) == 2 and not assigned:
            raise BagError(
                f"cannot tell which camera the topics under {unknown[0]} in {self.name} belong "
                "to (no posture/gait/upper/lower/top/bottom in their names); give the topics "
                "in a profile or with the topic options"
            )
        if len(unknown) == 1 and len(free) == 1:
            assigned[unknown[0]] = free[0]
            return
        heights: dict[str, float] = {}
        if len(unknown) == 2 and len(free) == 2:
            tf = self._tf_edges()
            base = self._pick_base(tf)
            for ns in unknown:
                infos = [t for t in by_ns[ns] if t in info_topics]
                frame = self._first_frame_id(infos[0]) if infos else None
                if frame and base:
                    chain = _compose(tf, base, frame)
                    if chain is not None:
                        heights[ns] = float(chain[2, 3])
        if len(heights) != 2:
            raise BagError(
                f"cannot tell the posture and gait cameras apart in {self.name}: namespaces "
                f"{', '.join(unknown)} have no telling names and no /tf_static mounting heights; "
                "give the topics in a profile or with the topic options"
            )
        upper, lower = sorted(heights, key=heights.__getitem__, reverse=True)
        assigned[upper], assigned[lower] = POSTURE_CAMERA, GAIT_CAMERA
        log.info("%s: %s is higher (posture camera), %s the gait camera", self.name, upper, lower)

    # --- calibration ---------------------------------------------------------------------------

    def read_messages(
        self,
        connections: Sequence[Any],
        /,
        *,
        failure: Callable[[BaseException], str],
        start_ns: int | None = None,
    ) -> Iterator[tuple[Any, int, Any]]:
        """The deserialised messages of ``connections``, in bag order, read by rosbags.

        Yields ``(connection, record_ns, message)``, from record time ``start_ns`` on when given.
        Only rosbags and its storage back-ends run
        inside the ``try``: what they raise on a damaged file (:data:`READ_ERRORS`) becomes a
        :class:`BagError` with the message ``failure(error)``; whatever the caller does with a
        message is outside it.
        """
        reader = self.reader
        for conn, record_ns, raw in raw_records(reader, connections, failure=failure,
                                                start_ns=start_ns):
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except READ_ERRORS as err:
                raise BagError(failure(err)) from err
            yield conn, record_ns, msg

    def _cannot_read(self, topic: str) -> Callable[[BaseException], str]:
        return lambda err: f"{self.name}: cannot read {topic}: {err}"

    def _first(self, topic: str) -> Any | None:
        for _, _, msg in self.read_messages([self._conns[topic]], failure=self._cannot_read(topic)):
            return msg
        return None

    def _first_frame_id(self, topic: str) -> str | None:
        msg = self._first(topic)
        return None if msg is None else str(msg.header.frame_id).lstrip("/")

    def _tf_edges(self) -> dict[tuple[str, str], np.ndarray]:
        """Transforms parent → child from ``/tf_static``, completed from the start of ``/tf``.

        Some drivers publish the camera mounts on ``/tf`` instead: edges missing from the static
        topic are taken from the first :data:`TF_SCAN_MESSAGES` messages of ``/tf`` (the first
        value of each, the mount being rigid).
        """
        if self._tf is not None:
            return self._tf
        edges: dict[tuple[str, str], np.ndarray] = {}
        sources: list[tuple[str, int | None]] = [(self.tf_topic, None)]
        if self.tf_topic != TF_TOPIC:
            sources.append((TF_TOPIC, TF_SCAN_MESSAGES))
        for topic, limit in sources:
            conns = [
                c for c in self.reader.connections if c.topic == topic and c.msgtype == TF_TYPE
            ]
            if not conns:
                continue
            messages = self.read_messages(conns, failure=self._cannot_read(topic))
            for n, (_, _, msg) in enumerate(messages):
                if limit is not None and n >= limit:
                    break
                for t in getattr(msg, "transforms", []):
                    parent = str(t.header.frame_id).lstrip("/")
                    child = str(t.child_frame_id).lstrip("/")
                    if (parent, child) in edges:
                        continue
                    edges[(parent, child)] = self._transform(t, topic, parent, child)
        self._tf = edges
        return edges

    def _transform(self, t: Any, topic: str, parent: str, child: str) -> np.ndarray:
        q, v = t.transform.rotation, t.transform.translation
        quat = np.array([q.x, q.y, q.z, q.w], dtype=np.float64)
        if not np.isfinite(quat).all() or np.linalg.norm(quat) < 1e-9:
            raise BagError(
                f"{self.name}: {topic} transform {parent} → {child} has an invalid rotation "
                "quaternion"
            )
        m = np.eye(4)
        m[:3, :3] = Rotation.from_quat(quat / np.linalg.norm(quat)).as_matrix()
        m[:3, 3] = (v.x, v.y, v.z)
        return m

    def _pick_base(self, tf: dict[tuple[str, str], np.ndarray]) -> str | None:
        frames = {f for edge in tf for f in edge}
        if self.base_frame_arg:
            return self.base_frame_arg
        return next((f for f in BASE_FRAMES if f in frames), None)

    def _calibrate(self) -> None:
        if self._calibration_arg is not None:
            self.rig = load_calibration(self._calibration_arg)
            arg = self._calibration_arg
            self.calibration_source = (
                str(arg) if isinstance(arg, (str, Path)) else ", ".join(map(str, arg))
            )
            for cam in self.cameras:
                ct = self.topics.camera(cam)
                info = ct.color_info or ct.depth_info
                frame = self._first_frame_id(info) if info else None
                self.frame_ids[cam] = frame or f"{cam}_optical_frame"
            return
        cams: dict[str, CameraCalibration] = {}
        tf = self._tf_edges()
        base = self._pick_base(tf)
        self.base_frame = base
        for cam in self.cameras:
            ct = self.topics.camera(cam)
            info_topic = ct.color_info or ct.depth_info
            msg = self._first(info_topic) if info_topic else None
            if msg is None:
                infos_found = [t.topic for t in self.found if t.msgtype == INFO_TYPE]
                found = (
                    f"{info_topic} has no message"
                    + (" before the recording was cut" if self.recovery is not None else "")
                    if info_topic else f"found: {self._found_text(infos_found)}"
                )
                raise CalibrationError(
                    f"no camera_info for the {cam} in {self.name} and no calibration file given "
                    f"({found})"
                )
            k = np.asarray(msg.k if hasattr(msg, "k") else msg.K, dtype=np.float64)
            try:
                intr = Intrinsics(
                    width=int(msg.width),
                    height=int(msg.height),
                    fx=float(k[0]),
                    fy=float(k[4]),
                    cx=float(k[2]),
                    cy=float(k[5]),
                )
            except CalibrationError as err:
                raise CalibrationError(f"{self.name}: {info_topic}: {err}") from err
            frame = str(msg.header.frame_id).lstrip("/")
            self.frame_ids[cam] = frame
            chain = _compose(tf, base, frame) if base is not None else None
            if chain is None and self.allow_uncalibrated:
                self.uncalibrated.append(cam)  # its mounting is measured after open
                chain = default_rig().camera(cam).walker_from_camera
            if base is None and chain is None:
                raise CalibrationError(
                    f"no {self.tf_static_text()} transforms from a walker frame "
                    f"({' / '.join(BASE_FRAMES)}) in {self.name}, needed for the {cam} "
                    f"(frame {frame!r}); give a calibration file or the base frame"
                )
            if chain is None:
                frames = ", ".join(sorted({f for e in tf for f in e}))
                raise CalibrationError(
                    f"no {self.tf_static_text()} transform chain from {base!r} to {frame!r} "
                    f"(the {cam}) in {self.name} (frames: {frames or 'none'}); "
                    "give a calibration file"
                )
            try:
                cams[cam] = CameraCalibration(name=cam, intrinsics=intr, walker_from_camera=chain)
            except CalibrationError as err:
                raise CalibrationError(f"{self.name}: {err}") from err
        fallback = default_rig()
        self.rig = Rig(
            posture=cams.get(POSTURE_CAMERA, fallback.posture),
            gait=cams.get(GAIT_CAMERA, fallback.gait),
        )
        self.calibration_source = "bag" if not self.uncalibrated else (
            "uncalibrated" if len(self.uncalibrated) == len(self.cameras)
            else f"bag + uncalibrated ({', '.join(self.uncalibrated)})"
        )

    def _check_image_sizes(self) -> None:
        """Match the intrinsics to the depth images' size (the frame the keypoints are read in).

        Intrinsics for another size of the same aspect ratio are scaled, with a warning; another
        aspect ratio is a :class:`CalibrationError`.
        """
        cams = {POSTURE_CAMERA: self.rig.posture, GAIT_CAMERA: self.rig.gait}
        for cam in self.cameras:
            stream = stream_name(cam, "depth")
            topic = self.stream_topic(stream)
            msg = self._first(topic)
            if msg is None:
                continue
            if hasattr(msg, "width"):
                w, h = int(msg.width), int(msg.height)
            else:
                h, w = self.decode(stream, msg).shape[:2]
            k = cams[cam].intrinsics
            if (w, h) == (k.width, k.height):
                continue
            source = "camera_info" if self.calibration_source == "bag" else self.calibration_source
            if w * k.height != h * k.width:
                raise CalibrationError(
                    f"depth images of the {cam} on {topic} in {self.name} are {w}×{h}, but its "
                    f"calibration ({source}) is for {k.width}×{k.height}, another aspect ratio"
                )
            text = (
                f"intrinsics of the {cam} ({source}, {k.width}×{k.height}) scaled to its "
                f"{w}×{h} images"
            )
            log.warning("%s: %s", self.name, text)
            self.warnings.append(text)
            cams[cam] = CameraCalibration(
                name=cam, intrinsics=k.scaled(w, h), walker_from_camera=cams[cam].walker_from_camera
            )
        self.rig = Rig(posture=cams[POSTURE_CAMERA], gait=cams[GAIT_CAMERA])

    def tf_static_text(self) -> str:
        """The ``/tf_static`` topic name, for messages."""
        return self.tf_topic

    # --- messages ------------------------------------------------------------------------------

    @property
    def streams(self) -> tuple[str, ...]:
        """The stream keys read, in :data:`STREAMS` order."""
        return tuple(s for s in STREAMS if s in self._kinds)

    def stream_topic(self, stream: str, /) -> str:
        """The topic of a stream key."""
        cam = f"{stream.rsplit('_', 1)[0]}_camera"
        kind = stream.rsplit("_", 1)[1]
        topic = getattr(self.topics.camera(cam), kind)
        assert topic is not None
        return str(topic)

    def stream_count(self, stream: str, /) -> int:
        """Number of messages of a stream in the bag."""
        return int(self._conns[self.stream_topic(stream)].msgcount)

    def nominal_period_ns(self, stream: str | None = None, *, sample: int = 64) -> int | None:
        """Frame period of a stream: the median header-stamp step of its first messages.

        Dropped frames and late records do not bias the median; with fewer than three stamps
        the mean period over the bag's span is used. None if neither is known.
        """
        stream = stream or self.streams[0]
        conn = self._conns[self.stream_topic(stream)]
        stamps: list[int] = []
        for _, record_ns, msg in self.read_messages([conn], failure=self._cannot_read(conn.topic)):
            st = msg.header.stamp
            stamp = int(st.sec) * 1_000_000_000 + int(st.nanosec)
            stamps.append(stamp if stamp > 0 else int(record_ns))
            if len(stamps) >= sample:
                break
        steps = np.diff(np.unique(stamps))
        if steps.size >= 2:
            return int(np.median(steps))
        n, span = self.stream_count(stream), self.reader.duration
        if n < 2 or span <= 0:
            return None
        return round(span / (n - 1))

    def messages(self, streams: Sequence[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """Stream the image messages in bag order.

        Parameters
        ----------
        streams : sequence of str, optional
            Stream keys to read (default: all of :attr:`streams`).

        Yields
        ------
        stream : str
            Stream key, e.g. ``gait_depth``.
        stamp_ns : int
            Header stamp (capture time), ns.
        msg : object
            The deserialised message; decode it with :meth:`decode`.
        """
        wanted = set(streams or self.streams)
        conns = [c for c in self.reader.connections if self._stream_of_conn.get(c.id) in wanted]
        messages = self.read_messages(
            conns,
            failure=lambda err: (
                f"{self.name} is truncated or damaged: reading failed after its start ({err})"
            ),
        )
        for conn, record_ns, msg in messages:
            stream = self._stream_of_conn[conn.id]
            yield stream, self._stamp(stream, msg, record_ns), msg

    def _stamp(self, stream: str, msg: Any, record_ns: int) -> int:
        """Header stamp, ns; the bag's record time for drivers that leave the stamp at 0."""
        st = msg.header.stamp
        stamp = int(st.sec) * 1_000_000_000 + int(st.nanosec)
        if stamp > 0:
            return stamp
        if stream not in self.unstamped:
            log.warning(
                "%s: %s has messages without header stamps; their record times are used",
                self.name,
                self.stream_topic(stream),
            )
            self.warnings.append(
                f"{self.stream_topic(stream)} has messages without header stamps: "
                "synchronised by record time"
            )
        self.unstamped[stream] = self.unstamped.get(stream, 0) + 1
        return int(record_ns)

    def sample_depth(self, camera: str, /, *, count: int) -> list[np.ndarray]:
        """Up to ``count`` depth images of a camera, spread evenly over the recording.

        Each is the first message at or after one of ``count`` evenly spaced record times (the
        bag's index lets rosbags seek there without reading what lies between); a time with no
        message after it gives none, so fewer may come back.

        Returns
        -------
        list of ndarray of uint16, shape (H, W)
            Depth, mm.
        """
        stream = stream_name(camera, "depth")
        conn = self._conns[self.stream_topic(stream)]
        start, span = int(self.reader.start_time), int(self.reader.duration)
        out: list[np.ndarray] = []
        seen: set[int] = set()
        if self.recovery is not None and self.recovery["format"] != "ros1":
            # no index to seek with: one pass, taking the first message after each time
            targets = [start + (span * k) // max(1, count) for k in range(max(1, count))]
            failure = self._cannot_read(conn.topic)
            for _, record_ns, msg in self.read_messages([conn], failure=failure):
                if targets and record_ns >= targets[0]:
                    out.append(self.decode(stream, msg))
                    while targets and record_ns >= targets[0]:
                        targets.pop(0)
                if not targets:
                    break
            return out
        for k in range(max(1, count)):
            at = start + (span * k) // max(1, count)
            for _, record_ns, msg in self.read_messages(
                [conn], failure=self._cannot_read(conn.topic), start_ns=at
            ):
                if record_ns not in seen:
                    seen.add(record_ns)
                    out.append(self.decode(stream, msg))
                break
        return out

    def decode(self, stream: str, msg: Any, /, *, gray: bool = False) -> np.ndarray:
        """Decode a message of a stream: colour → uint8 RGB, depth → uint16 mm.

        Colour is gray (H, W) with ``gray`` and for mono8 cameras.
        """
        where = f"{self.stream_topic(stream)} in {self.name}"
        if stream.endswith("_depth"):
            return images.decode_depth(msg, where=where)
        return images.decode_color(msg, where=where, gray=gray)

    def describe(self) -> dict[str, Any]:
        """A JSON-ready summary of what is used (topics, cameras, calibration source)."""
        return {
            "path": str(self.path),
            "cameras": list(self.cameras),
            "missing_cameras": list(self.missing),
            "topics": self.topics.to_dict(),
            "calibration_source": self.calibration_source,
            "recovery": self.recovery,
            "floor_calibration": {
                "cameras": {cam: fit.to_dict() for cam, fit in self.floor.items()},
                "documented_mounting": list(self.floor_mounted),
            } if self.uncalibrated else None,
            "base_frame": self.base_frame,
            "frame_ids": dict(self.frame_ids),
            "rig": self.rig.to_dict(),
            "warnings": list(self.warnings),
        }


def _compose(tf: dict[tuple[str, str], np.ndarray], base: str, target: str) -> np.ndarray | None:
    """``base_from_target`` through a chain of transforms (either direction), or None."""
    if base == target:
        return np.eye(4)
    neighbours: dict[str, list[tuple[str, np.ndarray]]] = {}
    for (parent, child), m in tf.items():
        neighbours.setdefault(parent, []).append((child, m))
        inv = np.eye(4)
        inv[:3, :3] = m[:3, :3].T
        inv[:3, 3] = -m[:3, :3].T @ m[:3, 3]
        neighbours.setdefault(child, []).append((parent, inv))
    seen = {base}
    frontier = [(base, np.eye(4))]
    while frontier:
        nxt = []
        for frame, acc in frontier:
            for other, m in neighbours.get(frame, []):
                if other in seen:
                    continue
                total = acc @ m
                if other == target:
                    return total
                seen.add(other)
                nxt.append((other, total))
        frontier = nxt
    return None


def open_session(path: Path | str, /, **options: Any) -> SessionReader:
    """Open a session bag (see :class:`SessionReader` for the options); close it when done."""
    reader = SessionReader(path, **options)
    reader.open()
    return reader
