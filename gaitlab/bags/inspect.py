"""What a session holds, before a long run: topics, counts, rates, gaps, calibration, choices.

:func:`inspect_session` opens a bag (or a Smart Walker Database trial) the way ``analyze`` would,
and returns a :class:`SessionInfo`: every topic with its type and count, the header-stamp rate and
the largest stamp gaps of the four image streams, the calibration (intrinsics, mounting height and
pitch of each camera) and the topics that would be used. Problems that would stop ``analyze``
(a missing camera, no calibration) are collected in ``problems`` instead of raised, so the user
sees what *was* found. ``gaitlab inspect`` prints it.
"""

from __future__ import annotations

import json
import math
import re
import struct
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.bags.topics import STREAMS
from gaitlab.calibration import Rig
from gaitlab.errors import BagError, GaitlabError

__all__ = ["SessionInfo", "StreamInfo", "inspect_session"]

_ROS1_STAMP = struct.Struct("<4xII")  # Header: uint32 seq, then stamp sec, nsec
_CDR_STAMP = struct.Struct("<4xiI")  # 4-byte encapsulation, then stamp sec, nanosec


@dataclass
class StreamInfo:
    """Header-stamp statistics of one image stream."""

    stream: str
    topic: str
    msgtype: str
    count: int
    rate_hz: float | None
    first_s: float | None
    last_s: float | None
    median_period_s: float | None = None
    largest_gaps: list[dict[str, float]] = field(default_factory=list)
    out_of_order: int = 0
    duplicates: int = 0


@dataclass
class SessionInfo:
    """What :func:`inspect_session` found (all times in s relative to the session start)."""

    path: str
    kind: str
    size_bytes: int
    duration_s: float
    start_ns: int | None
    topics: list[dict[str, Any]]
    streams: list[StreamInfo]
    cameras: list[str]
    missing_cameras: list[str]
    used: dict[str, Any]
    calibration: dict[str, Any]
    problems: list[str]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return asdict(self)

    def to_json(self) -> str:
        """Indented JSON text."""
        return json.dumps(self.to_dict(), indent=2)

    def to_text(self) -> str:
        """A human-readable summary, a few lines per section."""
        lines = [
            f"{self.path} ({self.kind}, {self.size_bytes / 1e6:.1f} MB, {self.duration_s:.2f} s)"
        ]
        lines.append("topics:")
        width = max((len(t["topic"]) for t in self.topics), default=10)
        for t in self.topics:
            rate = f"{t['rate_hz']:.2f} Hz" if t.get("rate_hz") else ""
            lines.append(f"  {t['topic']:<{width}}  {t['msgtype']:<34} {t['count']:>7}  {rate}")
        if self.streams:
            lines.append("image streams (header stamps):")
            for s in self.streams:
                period = s.median_period_s or 0.0
                gaps = ", ".join(
                    f"{g['gap_s'] * 1000:.0f} ms at {g['at_s']:.2f} s"
                    for g in s.largest_gaps
                    if g["gap_s"] > 1.5 * period
                )
                rate = f"{s.rate_hz:.2f} Hz" if s.rate_hz else "n/a"
                extra = []
                if s.out_of_order:
                    extra.append(f"{s.out_of_order} out of order")
                if s.duplicates:
                    extra.append(f"{s.duplicates} duplicate stamps")
                lines.append(
                    f"  {s.stream:<14} {s.topic}  {s.count} images, {rate}; largest gaps: "
                    f"{gaps or 'none over 1.5 periods'}"
                    + (f"; {', '.join(extra)}" if extra else "")
                )
        if self.calibration:
            lines.append(f"calibration ({self.calibration.get('source', '?')}):")
            for cam, c in self.calibration.get("cameras", {}).items():
                lines.append(
                    f"  {cam}: {c['width']}×{c['height']} fx={c['fx']:.2f} fy={c['fy']:.2f} "
                    f"cx={c['cx']:.2f} cy={c['cy']:.2f}; mounted at x={c['x_m']:.3f} "
                    f"y={c['y_m']:.3f} z={c['height_m']:.3f} m, pitch {c['pitch_deg']:+.1f}°"
                    + (" (default, not from the session)" if c.get("default") else "")
                )
                floor = self.calibration.get("floor", {}).get(cam)
                if floor and floor.get("text"):
                    lines.append(f"    floor: {floor['text']}")
        if self.used:
            lines.append("would use:")
            for key, val in self.used.items():
                lines.append(f"  {key}: {val}")
        for p in self.problems:
            lines.append(f"problem: {p}")
        return "\n".join(lines)


def _storage_id(folder: Path) -> str:
    try:
        text = (folder / "metadata.yaml").read_text(encoding="utf-8")
    except OSError:
        return "unknown storage"
    m = re.search(r"storage_identifier:\s*(\S+)", text)
    return m.group(1) if m else "unknown storage"


def _size(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def _mounting(rig: Rig, defaults: Sequence[str] = ()) -> dict[str, Any]:
    out = {}
    for cam in (rig.posture, rig.gait):
        k = cam.intrinsics
        t = cam.walker_from_camera
        forward = t[:3, 2]
        out[cam.name] = {
            "width": k.width,
            "height": k.height,
            "fx": k.fx,
            "fy": k.fy,
            "cx": k.cx,
            "cy": k.cy,
            "x_m": float(t[0, 3]),
            "y_m": float(t[1, 3]),
            "height_m": float(t[2, 3]),
            # Pitch as in gaitlab.calibration.camera_mount: + looks up, − looks down.
            "pitch_deg": math.degrees(math.asin(float(np.clip(forward[2], -1, 1)))),
            "default": cam.name in defaults,
        }
    return out


def _stamps_info(stream: str, topic: str, msgtype: str, stamps: list[int], t0: int) -> StreamInfo:
    s = np.asarray(stamps, dtype=np.int64)
    info = StreamInfo(stream, topic, msgtype, int(s.size), None, None, None)
    if s.size == 0:
        return info
    d = np.diff(s)
    info.out_of_order = int((d < 0).sum())
    srt = np.sort(s)
    ds = np.diff(srt)
    info.duplicates = int((ds == 0).sum())
    info.first_s = float((srt[0] - t0) / 1e9)
    info.last_s = float((srt[-1] - t0) / 1e9)
    if s.size > 1 and srt[-1] > srt[0]:
        info.rate_hz = float((s.size - 1) / ((srt[-1] - srt[0]) / 1e9))
        info.median_period_s = float(np.median(ds) / 1e9)
        for i in np.argsort(ds, kind="stable")[::-1][:3]:
            info.largest_gaps.append(
                {"gap_s": float(ds[i] / 1e9), "at_s": float((srt[i] - t0) / 1e9)}
            )
    return info


def _inspect_swdb(path: Path, calibration: Any) -> SessionInfo:
    from gaitlab.bags.swdb import SwdbTrial

    problems: list[str] = []
    try:
        trial = SwdbTrial(path, calibration=calibration)
    except GaitlabError as err:
        return SessionInfo(
            str(path),
            "smart_walker_database_trial",
            _size(path),
            0.0,
            None,
            [],
            [],
            [],
            [],
            {},
            {},
            [str(err)],
        )
    t0 = int(trial.time_ns[0]) if len(trial) else 0
    streams = [
        _stamps_info(
            f"{cam.removesuffix('_camera')}_depth",
            str(trial.path / folder),
            "depth PNG",
            [f.stamp_ns for f in trial.frames[cam]],
            t0,
        )
        for cam, folder in (
            ("posture_camera", "posture_depth_registered"),
            ("gait_camera", "gait_depth_registered"),
        )
    ]
    desc = trial.describe()
    return SessionInfo(
        path=str(path),
        kind="smart_walker_database_trial",
        size_bytes=_size(path),
        duration_s=float(desc["duration_s"]),
        start_ns=t0,
        topics=[],
        streams=streams,
        cameras=["posture_camera", "gait_camera"],
        missing_cameras=[],
        used={
            "frame sets": f"{len(trial)} rows of synchronized_data_idx.csv"
            if trial.processed and (trial.processed / "synchronized_data_idx.csv").is_file()
            else f"{len(trial)} pairs matched by stamp",
            "colour": "none (depth only)",
            "skeleton": "aligned_skeleton_3d.csv" if desc["skeleton"] else "none",
        },
        calibration={"source": "participant calibration files", "cameras": _mounting(trial.rig)},
        problems=problems,
    )


def inspect_session(
    path: Path | str,
    /,
    *,
    profile: Path | str | None = None,
    calibration: Path | str | Sequence[Path | str] | None = None,
    single_camera: bool = False,
    depth_only: bool = False,
    scan: bool = True,
    floor: Callable[[Any], dict[str, dict[str, Any]]] | None = None,
) -> SessionInfo:
    """Describe a session bag (or Smart Walker Database trial) without analysing it.

    Parameters
    ----------
    path : Path
        ROS1 ``.bag``, ROS2 bag folder, or a Smart Walker Database trial folder.
    profile, calibration, single_camera, depth_only
        As for :class:`gaitlab.bags.read.SessionReader`.
    scan : bool
        Read the header stamps of the image streams for rates and gaps (a pass over the image
        messages; False gives counts and the bag's own span only).
    floor : callable, optional
        The floor step analyze runs after opening (``gaitlab inspect`` passes
        :func:`gaitlab.floor.floor_check_entries`): given the open reader, it mounts the cameras
        without a mounting by their floor and returns per camera its floor check, each with a
        ``text``. Without it, such cameras are listed as ``uncalibrated`` (the documented
        mounting shown) and no floor is checked.

    Returns
    -------
    SessionInfo

    Raises
    ------
    BagError
        Only when the file cannot be opened as a bag at all (not a bag, truncated). Missing
        topics or calibration are listed in ``problems``.
    """
    from gaitlab.bags.swdb import is_swdb_trial

    p = Path(path)
    if is_swdb_trial(p):
        return _inspect_swdb(p, calibration)
    reader, problems = _open_reader(p, profile=profile, calibration=calibration,
                                    single_camera=single_camera, depth_only=depth_only)
    try:
        floors = _floor_step(reader, floor, problems) if floor is not None and not problems else {}
        ok = not problems
        listing = _listing(p, reader, discovered=ok, scan=scan)
        used, calib = (
            _used_and_calibration(reader, floors, start_ns=listing.start_ns) if ok else ({}, {})
        )
    finally:
        reader.close()
    return SessionInfo(
        path=str(p),
        kind=listing.kind,
        size_bytes=_size(p),
        duration_s=float(listing.duration_s),
        start_ns=listing.start_ns,
        topics=listing.topics,
        streams=listing.streams,
        cameras=list(reader.cameras) if ok else [],
        missing_cameras=list(reader.missing) if ok else [],
        used=used,
        calibration=calib,
        problems=problems,
    )


def _open_reader(
    p: Path, /, *, profile: Path | str | None, calibration: Any, single_camera: bool,
    depth_only: bool,
) -> tuple[Any, list[str]]:
    """The session reader, opened as analyze opens it, and the problems it found.

    Raises
    ------
    BagError
        Only when the file cannot be opened as a bag at all.
    """
    from gaitlab.bags.read import SessionReader

    reader = SessionReader(
        p,
        profile=profile,
        calibration=calibration,
        single_camera=single_camera,
        depth_only=depth_only,
        allow_uncalibrated=True,  # as analyze: no tf, the cameras' pose measured after open
    )
    problems: list[str] = []
    try:
        reader.open()
    except GaitlabError as err:
        if not reader.bag_opened:
            raise
        problems.append(str(err))
    return reader, problems


def _floor_step(
    reader: Any, floor: Callable[[Any], dict[str, dict[str, Any]]], problems: list[str], /
) -> dict[str, dict[str, Any]]:
    """The floor step's entries per camera; a failure (no floor in view …) is a problem."""
    try:
        return floor(reader)
    except GaitlabError as err:
        problems.append(str(err))
        return {}


def _open_raw(p: Path, reader: Any, /) -> Any:
    """The bag opened by rosbags for the listing.

    The session reader closes itself on a problem, so the listing opens the bag again; a
    recording cut short is read front to back, as the session reader read it.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from gaitlab.bags.read import READ_ERRORS

    try:
        raw = AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        raw.open()
    except READ_ERRORS as err:
        if reader.recovery is None:
            raise BagError(f"cannot open {p}: {err}") from err
        from gaitlab.bags.recover import open_recovered

        raw = open_recovered(p)[0]
    return raw


@dataclass
class _Listing:
    """What the raw bag holds: its kind, span, topics and (scanned) image streams."""

    kind: str
    start_ns: int | None
    duration_s: float
    topics: list[dict[str, Any]]
    streams: list[StreamInfo]


def _listing(p: Path, reader: Any, /, *, discovered: bool, scan: bool) -> _Listing:
    """The bag's topics and, with ``scan``, each image stream's stamps (rates and gaps).

    ``discovered``: the session reader found the streams (scan those), else every image topic.
    """
    from gaitlab.bags.read import IMAGE_TYPES, READ_ERRORS, raw_records

    def damaged(err: BaseException) -> str:
        return f"{p} is truncated or damaged: {err}"

    raw = _open_raw(p, reader)
    try:
        try:  # rosbags' own calls only: what they raise on a damaged file is a BagError
            connections = list(raw.connections)
            start = raw.start_time if connections else None
            duration = raw.duration / 1e9 if connections else 0.0
            is2 = bool(raw.is2)
        except READ_ERRORS as err:
            raise BagError(damaged(err)) from err
        kind = "ros2" if is2 else "ros1"
        if is2:
            kind += f" ({_storage_id(p)})"
        topics = [
            {
                "topic": c.topic,
                "msgtype": c.msgtype,
                "count": c.msgcount,
                "rate_hz": (c.msgcount - 1) / duration if duration > 0 and c.msgcount > 1 else None,
            }
            for c in connections
        ]
        streams: list[StreamInfo] = []
        if scan:
            if discovered:
                wanted = {reader.stream_topic(s): s for s in reader.streams}
            else:  # without a discovery, scan every image topic
                wanted = {c.topic: c.topic for c in connections if c.msgtype in IMAGE_TYPES}
            conns = [c for c in connections if c.topic in wanted]
            parse = _CDR_STAMP if is2 else _ROS1_STAMP
            stamps: dict[str, list[int]] = {c.topic: [] for c in conns}
            for conn, _, data in raw_records(raw, conns, failure=damaged):
                if len(data) < parse.size:
                    raise BagError(damaged(ValueError(
                        f"a {conn.topic} message of {len(data)} bytes has no header stamp")))
                sec, nsec = parse.unpack_from(data, 0)
                stamps[conn.topic].append(sec * 1_000_000_000 + nsec)
            t0 = min((v[0] for v in stamps.values() if v), default=start or 0)
            types = {c.topic: c.msgtype for c in conns}
            streams = [
                _stamps_info(wanted[topic], topic, types[topic], st, t0)
                for topic, st in stamps.items()
            ]
            order = {s: i for i, s in enumerate(STREAMS)}
            streams.sort(key=lambda s: (order.get(s.stream, 9), s.topic))
    finally:
        raw.close()
    return _Listing(kind, start, duration, topics, streams)


def _used_and_calibration(
    reader: Any, floors: dict[str, dict[str, Any]], /, *, start_ns: int | None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """What analyze would use, and the calibration with its floor check (``floors``).

    The streams, the frame-set time, the sync tolerance and how a recovered recording was read.
    """
    used: dict[str, Any] = {}
    for s in reader.streams:
        used[s] = f"{reader.stream_topic(s)} [{reader._kinds[s].rsplit('/', 1)[-1]}]"
    ref = "posture_depth" if "posture_depth" in reader.streams else "gait_depth"
    period = reader.nominal_period_ns(ref)
    used["frame-set time"] = f"{ref} stamps"
    if period:
        used["sync tolerance"] = f"{period / 2e6:.1f} ms (half the {ref} period)"
    if reader.missing:
        used["missing"] = ", ".join(reader.missing) + " (analysed without it)"
    calib = {
        "source": reader.calibration_source,
        "base_frame": reader.base_frame,
        "frame_ids": reader.frame_ids,
        # without the floor step, an uncalibrated camera shows the documented mounting
        "cameras": _mounting(
            reader.rig, defaults=[*reader.missing, *(reader.uncalibrated if not floors else ())]
        ),
        "floor": floors,
    }
    if reader.recovery is not None:
        used["recording"] = (
            "read front to back (complete file): "
            if reader.recovery.get("file_complete") else "cut short: "
        ) + (
            f"{reader.recovery['messages_recovered']} messages recovered, "
            f"ending {(reader.recovery['last_record_ns'] - (start_ns or 0)) * 1e-9:.2f} s "
            "after the start"
        )
    return used, calib
