"""OpenSim TRC marker files (Motion Analysis "track row column"), as OpenSim and Pose2Sim use.

Layout (tab-separated; OpenSim's ``TRCFileAdapter`` and Pose2Sim write and read this)::

    PathFileType  4  (X/Y/Z)  walk.trc
    DataRate CameraRate NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame OrigNumFrames
    100.00  100.00  487  33  mm  100.00  1  487
    Frame#  Time  R.ASIS  <tab><tab>  L.ASIS  <tab><tab> …
            X1  Y1  Z1  X2  Y2  Z2 …
    <blank line>
    1  0.000  x  y  z  x  y  z …

A marker not seen in a frame has empty fields. OpenSim's convention is Y up, X forward
(Pose2Sim writes metres, Y up); gaitlab's lab frame is Z up. :func:`write_trc` turns
gaitlab's keypoints Y up; :func:`read_trc` keeps the file's axes (the mapping finds the vertical
from the data).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from gaitlab import skeleton
from gaitlab.errors import InputError, MotionFileError
from gaitlab.io.atomic import check_output_path, write_text_atomic
from gaitlab.mocap.c3d import (
    _UNIT_SCALE_TO_M,
    MocapTrial,
    checked_keypoints,
    even_rate_hz,
    unique_label,
)

logger = logging.getLogger(__name__)

__all__ = ["TRC_HEADER_FIELDS", "even_times", "read_trc", "write_trc", "z_up_to_y_up"]

TRC_HEADER_FIELDS: tuple[str, ...] = (
    "DataRate",
    "CameraRate",
    "NumFrames",
    "NumMarkers",
    "Units",
    "OrigDataRate",
    "OrigDataStartFrame",
    "OrigNumFrames",
)

def z_up_to_y_up(points: np.ndarray, /) -> np.ndarray:
    """Points (..., 3) from a Z-up frame to OpenSim's Y-up frame (a rotation, det +1).

    x forward is kept, y ← z, z ← −y: the inverse of :func:`gaitlab.mocap.axes.turn_z_up` of a
    Y-up file, so a TRC written here is read back onto the same keypoints.
    """
    from gaitlab.mocap.axes import rotation_to_z_up

    return np.asarray(points, dtype=np.float64) @ rotation_to_z_up(1, 1.0)


def _header(lines: list[str], path: Path) -> tuple[dict[str, str], list[str]]:
    """The header fields (line 3 under line 2) and the marker names (line 4)."""
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise MotionFileError(f"{path} is not a TRC file (its first line is not 'PathFileType …')")
    keys = lines[1].strip().split("\t")
    values = lines[2].strip().split("\t")
    if keys[: len(TRC_HEADER_FIELDS)] != list(TRC_HEADER_FIELDS) or len(values) < len(keys):
        raise MotionFileError(
            f"{path}: TRC line 2 must name {', '.join(TRC_HEADER_FIELDS)} and line 3 give "
            f"their values (got {lines[1].strip()!r})"
        )
    fields = {k: v.strip() for k, v in zip(keys, values, strict=False)}
    cols = lines[3].rstrip("\r\n").split("\t")
    if cols[:2] != ["Frame#", "Time"]:
        raise MotionFileError(f"{path}: TRC line 4 must start with 'Frame#' and 'Time'")
    names = [c.strip() for c in cols[2:] if c.strip()]
    return fields, names


def _data(lines: list[str], path: Path, n_markers: int) -> np.ndarray:
    """The data rows as an array (n_frames, 2 + 3·n_markers), NaN for empty fields."""
    rows = []
    width = 2 + 3 * n_markers
    for number, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        parts = line.rstrip("\r\n").split("\t")
        if len(parts) < width:
            parts += [""] * (width - len(parts))
        try:
            rows.append([float(p) if p.strip() else math.nan for p in parts[:width]])
        except ValueError:
            raise MotionFileError(
                f"{path}: line {number} holds a value that is not a number"
            ) from None
    if not rows:
        raise MotionFileError(f"{path}: the TRC file has no data rows")
    return np.asarray(rows, dtype=np.float64)


def read_trc(path: Path | str, /) -> MocapTrial:
    """Read an OpenSim TRC file as a motion-capture trial.

    Parameters
    ----------
    path : Path or str
        A ``.trc`` file.

    Returns
    -------
    MocapTrial
        Markers in metres (``Units``: mm, cm, m …), the frame times from the file's ``Time``
        column (its first frame's time gives ``first_frame``), no events. A header whose
        ``NumMarkers`` disagrees with the labelled columns (a common quirk) is read by the labels,
        with a warning.

    Raises
    ------
    MotionFileError
        The file is missing, not a TRC, or its rate, units or values are unusable.
    """
    path = Path(path)
    if not path.is_file():
        raise MotionFileError(f"TRC file {path} does not exist")
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    fields, names = _header(lines, path)
    try:
        rate_hz = float(fields["DataRate"])
    except ValueError:
        raise MotionFileError(f"{path}: DataRate {fields['DataRate']!r} is not a number") from None
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise MotionFileError(f"{path}: DataRate is {rate_hz:g}, expected a positive rate in Hz")
    units = fields["Units"].lower()
    if units not in _UNIT_SCALE_TO_M:
        raise MotionFileError(
            f"{path}: Units is {fields['Units']!r}, expected one of {', '.join(_UNIT_SCALE_TO_M)}"
        )
    declared = fields.get("NumMarkers", "")
    if declared.isdigit() and int(declared) != len(names):
        logger.warning(
            "%s: the header says %s markers but %d are labelled; reading the %d labelled ones",
            path.name, declared, len(names), len(names),
        )  # fmt: skip
    data = _data(lines, path, len(names))
    time_s = data[:, 1]
    finite = np.isfinite(time_s).all() and math.isfinite(float(np.abs(time_s).max()) * rate_hz)
    if not finite or (len(time_s) > 1 and not np.all(np.diff(time_s) > 0)):
        raise MotionFileError(f"{path}: the Time column must increase from row to row, in s")
    scale = _UNIT_SCALE_TO_M[units]
    markers: dict[str, np.ndarray] = {}
    for i, name in enumerate(names):  # a label written twice keeps both, as in a C3D
        markers[unique_label(name, markers)] = data[:, 2 + 3 * i : 5 + 3 * i] * scale
    first_frame = round(time_s[0] * rate_hz) + 1
    return MocapTrial(
        path=path,
        markers=markers,
        angles={},
        rate_hz=rate_hz,
        first_frame=first_frame,
        events=skeleton.events_table(),
    )


def even_times(time_s: np.ndarray, keypoints: np.ndarray, /) -> tuple[np.ndarray, np.ndarray]:
    """Keypoints (n, k, 3) interpolated linearly onto even times at the median interval.

    A new time between two frames of which either lacks a keypoint leaves that keypoint NaN.
    """
    if len(time_s) < 2 or not np.all(np.diff(time_s) > 0):
        raise InputError("time_s must increase to be resampled onto even times")
    period = float(np.median(np.diff(time_s)))
    n = int(np.floor((time_s[-1] - time_s[0]) / period + 1e-9)) + 1
    even = time_s[0] + period * np.arange(n)
    right = np.clip(np.searchsorted(time_s, even, side="right"), 1, len(time_s) - 1)
    left = right - 1
    w = ((even - time_s[left]) / (time_s[right] - time_s[left]))[:, None, None]
    out = (1.0 - w) * keypoints[left] + w * keypoints[right]  # NaN if either side is NaN
    on_left, on_right = (w < 1e-9)[:, 0, 0], (w > 1.0 - 1e-9)[:, 0, 0]
    out[on_left] = keypoints[left[on_left]]  # a time on a frame takes that frame as it is
    out[on_right] = keypoints[right[on_right]]
    return even, out


def write_trc(
    path: Path | str,
    time_s: np.ndarray,
    keypoints_m: np.ndarray,
    /,
    *,
    units: str = "m",
    y_up: bool = True,
    resample: bool = False,
    overwrite: bool = False,
) -> None:
    """Write the 17 keypoints as an OpenSim TRC file (Pose2Sim's layout), atomically.

    Parameters
    ----------
    path : Path or str
        The ``.trc`` file.
    time_s : ndarray, shape (n_frames,)
        Frame times, s, evenly spaced (the rate is their median step).
    keypoints_m : ndarray, shape (n_frames, 17, 3)
        Gaitlab keypoints, lab frame (Z up), m; NaN → empty fields.
    units : str
        ``m`` (as Pose2Sim writes) or ``mm``.
    y_up : bool
        Turn the Z-up lab frame Y up (:func:`z_up_to_y_up`), as OpenSim's models expect.
    resample : bool
        Camera stamps jitter and frames drop: interpolate the keypoints linearly onto even
        times at the median frame interval (a gap stays a gap: a time whose neighbours are not
        both seen is empty). Without it, uneven times are refused.
    overwrite : bool
        Replace an existing file.

    Raises
    ------
    InputError
        Shapes, times or units are inconsistent.
    OutputError
        The file exists (without ``overwrite``) or cannot be written.
    """
    path = Path(path)
    time_s, kp = checked_keypoints(time_s, keypoints_m)
    if resample:
        time_s, kp = even_times(time_s, kp)
    rate_hz = even_rate_hz(time_s, what="TRC")
    if units not in ("m", "mm"):
        raise InputError(f"units must be 'm' or 'mm', got {units!r}")
    check_output_path(path, overwrite=overwrite, what="TRC file", file=True)
    n = kp.shape[0]
    xyz = (z_up_to_y_up(kp) if y_up else kp) / _UNIT_SCALE_TO_M[units]
    first_frame = max(1, round(time_s[0] * rate_hz) + 1)
    names = list(skeleton.KEYPOINTS)
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
        "\t".join(TRC_HEADER_FIELDS),
        f"{rate_hz:.2f}\t{rate_hz:.2f}\t{n}\t{len(names)}\t{units}\t{rate_hz:.2f}\t"
        f"{first_frame}\t{n}",
        "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t",
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, len(names) + 1)),
        "",
    ]
    flat = xyz.reshape(n, -1)
    for i in range(n):
        values = "\t".join("" if math.isnan(v) else f"{v:.6f}" for v in flat[i])
        lines.append(f"{first_frame + i}\t{time_s[i]:.6f}\t{values}")
    write_text_atomic(path, "\n".join(lines) + "\n")
