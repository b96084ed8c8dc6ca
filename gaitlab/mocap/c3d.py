"""C3D motion-capture files: read and write markers, labelled events and subject parameters.

Reading and writing go through ezc3d (a maintained C3D library); this module adds what a gait
lab's file needs on top of it: units (``POINT:UNITS``) converted to metres, the trial's own time
base, the labelled events whichever way the vendor stored side and kind.
Mapping the markers onto gaitlab's keypoints is :func:`gaitlab.gait.motion.mocap_to_keypoints`.

Time base
    Frame ``i`` of a trial lies at ``(first_frame - 1 + i) / rate`` seconds, ``first_frame``
    being the 1-based first frame of the C3D header (Vicon Nexus and Mokka show the same times;
    the events in ``EVENT:TIMES`` are on this time base).

Events
    ``EVENT:TIMES`` holds ``(minutes, seconds)`` per event, as a (2, n) parameter or as a flat
    array of ``2n`` values in C3D's column-major order. ``EVENT:LABELS`` is either the kind
    (``"Foot Strike"``) with the side in ``EVENT:CONTEXTS`` (``"Left"``), or the whole name
    (``"Left Foot Strike"``, ``"LHS"``). Events outside the trial's time span (placeholders,
    times written into the wrong slot) are dropped with a warning naming each one.
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from gaitlab import skeleton
from gaitlab.errors import InputError, MotionFileError
from gaitlab.io.atomic import atomic_path, check_output_path

logger = logging.getLogger(__name__)

__all__ = [
    "MocapTrial",
    "read_c3d",
    "write_c3d",
]

_UNIT_SCALE_TO_M: dict[str, float] = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "dm": 0.1, "in": 0.0254}

#: Label of an event kind in gaitlab → the Vicon label written to C3D.
_VICON_KIND: dict[str, str] = {"heel_strike": "Foot Strike", "toe_off": "Foot Off"}
_VICON_SIDE: dict[str, str] = {"left": "Left", "right": "Right"}


@dataclass
class MocapTrial:
    """One motion-capture trial read from a C3D file.

    Attributes
    ----------
    path : Path
        The file it was read from.
    markers : dict of str to ndarray, shape (n_frames, 3)
        Every 3D point of the file by label (a ``Subject:`` prefix removed), in metres in the
        lab frame, NaN where a marker is
        missing (points whose units are not lengths, such as ``LKneeAngles``, are in
        :attr:`angles`).
    angles : dict of str to ndarray, shape (n_frames, 3)
        Points the file declares as angles (``POINT:ANGLES``: Plug-in Gait ``LKneeAngles`` …), in
        degrees, as the lab software wrote them.
    rate_hz : float
        Point sampling rate.
    first_frame : int
        1-based number of the first frame (C3D header).
    events : DataFrame
        Labelled events: ``time_s, side, kind`` (``heel_strike`` / ``toe_off``), on the trial's
        time base, only those inside the trial's time span.
    dropped_events : list of str
        One line per labelled event that was dropped, and why.
    processing : dict of str to float
        Numeric subject parameters of the ``PROCESSING`` group (``LKneeWidth``, ``LLegLength``
        …, mm as written), when the file has them.
    """

    path: Path
    markers: dict[str, np.ndarray]
    angles: dict[str, np.ndarray]
    rate_hz: float
    first_frame: int
    events: pd.DataFrame
    dropped_events: list[str] = field(default_factory=list)
    processing: dict[str, float] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        """Number of point frames."""
        if self.markers:
            return int(next(iter(self.markers.values())).shape[0])
        if self.angles:
            return int(next(iter(self.angles.values())).shape[0])
        return 0

    @property
    def first_time_s(self) -> float:
        """Time of the first frame on the trial's own time base, s."""
        return (self.first_frame - 1) / self.rate_hz

    @property
    def time_s(self) -> np.ndarray:
        """Frame times, shape (n_frames,), s."""
        return (self.first_frame - 1 + np.arange(self.n_frames)) / self.rate_hz


def _param(params: Mapping[str, Any], group: str, name: str) -> Any:
    try:
        return params[group][name]["value"]
    except (KeyError, TypeError):
        return None


def _as_strings(value: Any) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str):
        return [value.strip()]
    return [str(v).strip() for v in value]


def _event_times(raw: Any, n_events: int) -> np.ndarray:
    """Seconds of each event from ``EVENT:TIMES`` ((2, n) or flat column-major (minutes, s))."""
    arr = np.asarray(raw, dtype=np.float64)
    if arr.ndim == 2 and arr.shape[0] == 2:
        minutes, seconds = arr[0], arr[1]
    elif arr.ndim == 1 and arr.size == 2 * n_events:
        # A one-dimensional TIMES (as some BTK-written files have) still holds (minutes,
        # seconds) pairs one after the other: C3D stores parameters column-major.
        minutes, seconds = arr[0::2], arr[1::2]
    elif arr.ndim == 1 and arr.size == n_events:
        minutes, seconds = np.zeros(n_events), arr
    else:
        raise ValueError(f"EVENT:TIMES has shape {arr.shape}, expected (2, {n_events})")
    return 60.0 * minutes[:n_events] + seconds[:n_events]


_SIDE_WORDS = {"left": "left", "right": "right", "l": "left", "r": "right"}
_KIND_PATTERNS: tuple[tuple[str, str], ...] = (
    (r"foot\s*strike|heel\s*strike|initial\s*contact|\bhs\b|\bfs\b|\bic\b", "heel_strike"),
    (r"foot\s*off|toe\s*off|final\s*contact|\bto\b|\bfo\b", "toe_off"),
)


def _classify_event(label: str, context: str) -> tuple[str | None, str | None]:
    """Return (side, kind) from a label and a context, either of which may carry either."""
    text = f"{context} {label}".lower().replace("_", " ")
    kind = None
    for pattern, name in _KIND_PATTERNS:
        # Also accept compact codes such as "LHS" / "RTO" / "LFS".
        if re.search(pattern, text) or re.search(pattern, re.sub(r"^[lr](?=[a-z]{2}\b)", "", text)):
            kind = name
            break
    side = None
    for word in re.findall(r"[a-z]+", text):
        if word in ("left", "right"):
            side = word
            break
    if side is None:
        compact = re.match(r"^\s*([lr])(hs|fs|to|fo|ic)\b", label.lower())
        if compact:
            side = _SIDE_WORDS[compact.group(1)]
        elif context.lower() in _SIDE_WORDS:
            side = _SIDE_WORDS[context.lower()]
    return side, kind


def _read_events(
    params: Mapping[str, Any], *, start_s: float, end_s: float, rate_hz: float, source: str
) -> tuple[pd.DataFrame, list[str]]:
    labels = _as_strings(_param(params, "EVENT", "LABELS"))
    contexts = _as_strings(_param(params, "EVENT", "CONTEXTS"))
    used = _param(params, "EVENT", "USED")
    n = int(np.asarray(used).ravel()[0]) if used is not None else len(labels)
    raw_times = _param(params, "EVENT", "TIMES")
    if n == 0 or raw_times is None:
        return skeleton.events_table(), []
    try:
        times = _event_times(raw_times, n)
    except ValueError as err:
        raise MotionFileError(f"{source}: {err}") from err
    contexts += [""] * (n - len(contexts))
    labels += [""] * (n - len(labels))
    half_frame = 0.5 / rate_hz
    rows: list[tuple[float, str, str]] = []
    dropped: list[str] = []
    for i in range(n):
        name = f"event {i} {contexts[i]!r}/{labels[i]!r} at {times[i]:.4g} s"
        side, kind = _classify_event(labels[i], contexts[i])
        if side is None or kind is None:
            dropped.append(f"{name}: not a left/right foot strike or foot off")
            continue
        if not math.isfinite(times[i]) or not (
            start_s - half_frame <= times[i] <= end_s + half_frame
        ):
            dropped.append(
                f"{name}: outside the trial's time span {start_s:.4g}–{end_s:.4g} s "
                "(placeholder or malformed EVENT:TIMES)"
            )
            continue
        rows.append((float(times[i]), side, kind))
    for line in dropped:
        logger.warning("%s: dropped %s", source, line)
    return skeleton.events_table(rows), dropped


def _segment_points(c3d: Any, path: Path) -> dict[str, np.ndarray]:
    """Segment origins of a file with segment poses (ROTATION group; Theia3D), file units.

    Each 4×4 pose's translation is the segment's origin (Theia3D: its proximal joint centre).
    A heel offset in the foot frame (``THEIA3D:l_heel``, m) becomes a point ``l_heel``.
    """
    params = c3d["parameters"]
    rot = c3d["data"].get("rotations")
    labels = _as_strings(_param(params, "ROTATION", "LABELS"))
    if rot is None or not labels:
        return {}
    poses = np.asarray(rot, dtype=np.float64)
    if poses.ndim != 4 or poses.shape[:2] != (4, 4) or poses.shape[2] != len(labels):
        return {}
    out: dict[str, np.ndarray] = {}
    frames: dict[str, np.ndarray] = {}
    for i, label in enumerate(labels):
        name = re.sub(r"_4x4$", "", label, flags=re.IGNORECASE)
        if name.lower() == "worldbody":
            continue
        out[name] = poses[:3, 3, i, :].T.copy()
        frames[name] = np.transpose(poses[:3, :3, i, :], (2, 0, 1))
    units = _as_strings(_param(params, "POINT", "UNITS"))
    to_file_units = 1.0 / _UNIT_SCALE_TO_M.get(units[0].lower() if units else "mm", 1e-3)
    for side in ("l", "r"):
        offset = _param(params, "THEIA3D", f"{side}_heel")
        foot = frames.get(f"{side}_foot")
        if offset is None or foot is None or np.asarray(offset).size != 3:
            continue
        local = np.asarray(offset, dtype=np.float64).ravel() * to_file_units  # m → file units
        out[f"{side}_heel"] = out[f"{side}_foot"] + np.einsum("nij,j->ni", foot, local)
    logger.info("%s: %d segment poses read as their origins", path.name, len(out))
    return out


def unique_label(name: str, taken: Mapping[str, Any], /) -> str:
    """``name``, or ``<name>_2``, ``<name>_3`` … when it is taken already.

    A label written twice (Helen Hayes files: lateral, then medial) keeps both points.
    """
    label, k = name, 1
    while label in taken:
        k += 1
        label = f"{name}_{k}"
    return label


def read_c3d(path: Path | str, /) -> MocapTrial:
    """Read a C3D file's 3D points, angles, time base and labelled events.

    Parameters
    ----------
    path : Path or str
        A C3D file (any vendor; Intel, DEC or MIPS floats as ezc3d reads them).

    Returns
    -------
    MocapTrial
        Markers in metres whatever ``POINT:UNITS`` says, NaN where missing (ezc3d's NaN or a
        negative residual).

    Raises
    ------
    MotionFileError
        The file does not exist, is not a C3D, has no 3D points, or its units are unknown.
    """
    path = Path(path)
    if not path.is_file():
        raise MotionFileError(f"C3D file {path} does not exist")
    with path.open("rb") as fh:
        head = fh.read(2)
    # Byte 2 of every C3D header is the constant 0x50 (the C3D "key").
    if len(head) < 2 or head[1] != 0x50:
        raise MotionFileError(f"{path} is not a C3D file (its header lacks the C3D key 0x50)")
    import ezc3d

    try:
        c3d = ezc3d.c3d(str(path), extract_forceplat_data=False)
    except Exception as err:  # ezc3d raises plain RuntimeError/IOError on bad files
        raise MotionFileError(f"{path} is not a readable C3D file: {err}") from err
    params = c3d["parameters"]
    rate = _param(params, "POINT", "RATE")
    rate_hz = float(np.asarray(rate).ravel()[0]) if rate is not None else 0.0
    if not rate_hz > 0:
        rate_hz = float(c3d["header"]["points"]["frame_rate"])
    if not rate_hz > 0:
        raise MotionFileError(f"{path}: POINT:RATE is {rate_hz}, expected a positive rate in Hz")
    labels = _as_strings(_param(params, "POINT", "LABELS"))
    for extra in ("LABELS2", "LABELS3", "LABELS4"):
        labels += _as_strings(_param(params, "POINT", extra))
    points = np.asarray(c3d["data"]["points"], dtype=np.float64)
    segments = _segment_points(c3d, path)
    if (points.ndim != 3 or points.shape[1] == 0 or points.shape[2] == 0) and not segments:
        raise MotionFileError(
            f"{path} holds no 3D points (POINT:USED is 0) and no segment poses (ROTATION group)"
        )
    units_raw = _as_strings(_param(params, "POINT", "UNITS"))
    units = units_raw[0].lower() if units_raw else "mm"
    if units not in _UNIT_SCALE_TO_M:
        raise MotionFileError(
            f"{path}: POINT:UNITS is {units_raw[0]!r}, expected one of "
            f"{', '.join(_UNIT_SCALE_TO_M)}"
        )
    scale = _UNIT_SCALE_TO_M[units]
    residuals = c3d["data"]["meta_points"]["residuals"]
    angle_names = set(_as_strings(_param(params, "POINT", "ANGLES")))
    non_marker = set()
    for group in ("FORCES", "MOMENTS", "POWERS", "SCALARS"):
        non_marker |= set(_as_strings(_param(params, "POINT", group)))
    markers: dict[str, np.ndarray] = {}
    angles: dict[str, np.ndarray] = {}
    for i in range(points.shape[1]):
        name = labels[i] if i < len(labels) else f"POINT{i + 1}"
        # Vicon Nexus prefixes labels with the subject ("Bob:LASI"); the mapping wants "LASI".
        if ":" in name:
            name = name.split(":", 1)[1]
        xyz = points[:3, i, :].T.copy()
        bad = residuals[0, i, :] < 0
        xyz[bad] = np.nan
        if name in angle_names:
            angles[name] = xyz
        elif name in non_marker:
            continue
        else:
            markers[unique_label(name, markers)] = xyz * scale
    for name, xyz in segments.items():
        markers.setdefault(name, xyz * scale)
    first_frame = int(c3d["header"]["points"]["first_frame"]) + 1  # ezc3d counts from 0
    n_frames = points.shape[2] if points.shape[1] else next(iter(segments.values())).shape[0]
    start_s = (first_frame - 1) / rate_hz
    end_s = (first_frame - 2 + n_frames) / rate_hz
    events, dropped = _read_events(
        params, start_s=start_s, end_s=end_s, rate_hz=rate_hz, source=str(path)
    )
    processing: dict[str, float] = {}
    for key, entry in params.get("PROCESSING", {}).items():
        if key == "__METADATA__":
            continue
        value = np.asarray(entry.get("value", []))
        if value.size == 1 and np.issubdtype(value.dtype, np.number):
            processing[key] = float(value.ravel()[0])
    return MocapTrial(
        path=path,
        markers=markers,
        angles=angles,
        rate_hz=rate_hz,
        first_frame=first_frame,
        events=events,
        dropped_events=dropped,
        processing=processing,
    )


# --- mapping onto the 17 keypoints -----------------------------------------------------------


# --- export ----------------------------------------------------------------------------------


def checked_keypoints(
    time_s: np.ndarray, keypoints_m: np.ndarray, /
) -> tuple[np.ndarray, np.ndarray]:
    """Frame times (n,) and keypoints (n, 17, 3) as float arrays, their shapes checked.

    Raises
    ------
    InputError
        A keypoint array not (n_frames, 17, 3), or times not one per frame (≥ 2 frames).
    """
    time_s = np.asarray(time_s, dtype=np.float64)
    kp = np.asarray(keypoints_m, dtype=np.float64)
    if kp.ndim != 3 or kp.shape[1:] != (skeleton.N_KEYPOINTS, 3):
        raise InputError(
            f"keypoints_m must have shape (n_frames, {skeleton.N_KEYPOINTS}, 3), got {kp.shape}"
        )
    if time_s.shape != (kp.shape[0],) or kp.shape[0] < 2:
        raise InputError(
            f"time_s must have shape ({kp.shape[0]},) with at least 2 frames, got {time_s.shape}"
        )
    return time_s, kp


def even_rate_hz(time_s: np.ndarray, /, *, what: str) -> float:
    """The frame rate of evenly spaced times (within 1 % of their median step), Hz.

    Raises
    ------
    InputError
        The times are uneven or do not increase (``what`` names the format being written).
    """
    dt = np.diff(time_s)
    period = float(np.median(dt))
    if not period > 0 or np.max(np.abs(dt - period)) > 0.01 * period:
        raise InputError(f"time_s must be evenly spaced and increasing to be written as {what}")
    return 1.0 / period


def write_c3d(
    path: Path | str,
    time_s: np.ndarray,
    keypoints_m: np.ndarray,
    events: pd.DataFrame | None,
    /,
    *,
    units: str = "mm",
    overwrite: bool = False,
    subject: str = "",
    events_description: str = "detected by gaitlab",
) -> None:
    """Export the keypoints and gait events as a C3D file (opens in Mokka and Vicon tools).

    Parameters
    ----------
    path : Path or str
        Output file, written atomically.
    time_s : ndarray, shape (n_frames,)
        Frame times, s, evenly spaced; the rate and the first frame come from them (the first
        frame is ``round(time_s[0] · rate) + 1`` so event times keep their time base).
    keypoints_m : ndarray, shape (n_frames, 19, 3)
        Keypoints in :data:`gaitlab.skeleton.KEYPOINTS` order, m; NaN → a missing point.
    events : DataFrame or None
        ``time_s, side, kind``; written to the EVENT group as ``Foot Strike`` / ``Foot Off``
        labels with ``Left`` / ``Right`` contexts, as Vicon Nexus does.
    units : str
        ``POINT:UNITS`` of the file: ``mm`` (the usual) or ``m``.
    overwrite : bool
        Replace an existing file.
    subject : str
        Written to each event's ``SUBJECTS`` entry.
    events_description : str
        Each event's ``DESCRIPTIONS`` entry: where the events come from.

    Raises
    ------
    InputError
        Shapes or times are inconsistent, or ``units`` is unknown.
    OutputError
        The file exists (without ``overwrite``) or cannot be written.
    """
    import ezc3d

    path = Path(path)
    time_s, kp = checked_keypoints(time_s, keypoints_m)
    rate_hz = even_rate_hz(time_s, what="C3D")
    if units not in ("mm", "m"):
        raise InputError(f"units must be 'mm' or 'm', got {units!r}")
    first_frame = round(time_s[0] * rate_hz) + 1
    if first_frame < 1:
        raise InputError(f"time_s starts at {time_s[0]} s; C3D frames start at or after 0 s")
    scale = 1e3 if units == "mm" else 1.0
    check_output_path(path, overwrite=overwrite, what="C3D file", file=True)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate_hz]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(skeleton.KEYPOINTS)
    c3d["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = [
        f"gaitlab keypoint {k}" for k in skeleton.KEYPOINTS
    ]
    c3d["parameters"]["POINT"]["UNITS"]["value"] = [units]
    data = np.ones((4, skeleton.N_KEYPOINTS, kp.shape[0]))
    data[:3] = np.transpose(kp, (2, 1, 0)) * scale
    missing = np.isnan(data[:3]).any(axis=0)
    data[:3, missing] = 0.0
    data[3, missing] = 0.0
    c3d["data"]["points"] = data
    residuals = np.zeros((1, skeleton.N_KEYPOINTS, kp.shape[0]))
    residuals[0, missing] = -1.0
    c3d["data"]["meta_points"]["residuals"] = residuals
    c3d["data"]["meta_points"]["camera_masks"] = np.zeros(
        (7, skeleton.N_KEYPOINTS, kp.shape[0]), dtype=bool
    )
    c3d.add_parameter("TRIAL", "ACTUAL_START_FIELD", [first_frame, 0])
    c3d.add_parameter("TRIAL", "ACTUAL_END_FIELD", [first_frame + kp.shape[0] - 1, 0])
    c3d.add_parameter("TRIAL", "CAMERA_RATE", [rate_hz])
    c3d["header"]["points"]["first_frame"] = first_frame - 1
    if events is not None and len(events):
        for col in skeleton.EVENT_COLUMNS:
            if col not in events:
                raise InputError(f"events lack column {col!r} (expected time_s, side, kind)")
        for t, side, kind in events[list(skeleton.EVENT_COLUMNS)].itertuples(index=False):
            if side not in _VICON_SIDE or kind not in _VICON_KIND:
                raise InputError(f"event ({t}, {side!r}, {kind!r}) has an unknown side or kind")
            minutes = math.floor(float(t) / 60.0)
            c3d.add_event(
                time=[minutes, float(t) - 60.0 * minutes],
                context=_VICON_SIDE[side],
                label=_VICON_KIND[kind],
                description=events_description,
                subject=subject,
                icon_id=1 if kind == "heel_strike" else 2,
            )
    with atomic_path(path) as tmp:
        try:
            c3d.write(str(tmp))
        except Exception as err:
            raise MotionFileError(f"cannot write C3D file {path}: {err}") from err
