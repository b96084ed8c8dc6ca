"""The overlay video: the whole session with the detected skeleton and the gait events on it.

``gaitlab analyze --video`` and ``gaitlab overlay SESSION_FOLDER`` write ``overlay.mp4`` into a
session folder: every frame set of the recording (or every k-th, at a reduced rate), the posture
camera's image above the gait camera's, with

* the detected 2D skeleton in the report's side colours (:data:`gaitlab.skeleton.SIDE_COLOURS`),
  each keypoint and connection hidden when its confidence is below the threshold the analysis
  used for it (``run.json``'s, per keypoint where recorded,
  :class:`gaitlab.pose.thresholds.ConfidenceThresholds`): what is drawn is what the numbers
  rest on;
* each heel strike and toe off flashed for :data:`FLASH_S` as a ring on the heel or toe of its
  side and named beside it (``events.csv``);
* a band on top with the time (s, on the session folder's time base), and each side's current
  gait cycle with its number and whether it is valid (``cycles.csv``);
* optionally the simulator's true skeleton (white, thin) for a simulated session;
* a legend along the bottom, all in the report's language (:mod:`gaitlab.report.i18n`).

The frames are re-read from the recording in one streaming pass after the analysis (the pose
stages keep no images): the keypoints come from ``keypoints_2d.csv`` and
``trajectories_raw.csv``, lined up with the re-read frame sets by stamp, so memory stays bounded
whatever the session's length. The video is H.264 (libx264, ``yuv420p``, ``+faststart``) in
MP4, which every current browser plays, written with PyAV, whose wheels bundle FFmpeg and
libx264 (extra ``gaitlab[video]``); the choice of codec and preset was measured
(``benchmarks/bench_video.py``, docs/measurements.md). A few frames are also saved as one JPEG
strip, ``overlay_stills.jpg``, that the report shows.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, Final

import cv2
import numpy as np
import pandas as pd

from gaitlab import layout, skeleton
from gaitlab.analyze.overlay import bgr, draw_frame_set
from gaitlab.bags.topics import STREAMS
from gaitlab.errors import InputError, OutputError
from gaitlab.io.atomic import atomic_path, check_output_path
from gaitlab.pose.thresholds import ConfidenceThresholds
from gaitlab.progress import Progress
from gaitlab.report.i18n import _, decimal_symbol, resolve_language, use_language
from gaitlab.run_record import RunRecord

__all__ = [
    "DEFAULT_CRF",
    "DEFAULT_PRESET",
    "STILLS_FILE",
    "VIDEO_FILE",
    "X264_PRESETS",
    "Annotations",
    "VideoEncoder",
    "VideoResult",
    "compose_frame",
    "load_annotations",
    "require_av",
    "write_overlay_video",
]

log = logging.getLogger(__name__)

VIDEO_FILE: Final[str] = layout.VIDEO
STILLS_FILE: Final[str] = layout.STILLS
CODEC: Final[str] = "libx264"
DEFAULT_CRF: Final[int] = 28
"""x264's constant rate factor (0–51, lower is better and bigger); with :data:`DEFAULT_PRESET`
a simulated session's video stays under 100 MB for 10 minutes (docs/measurements.md)."""
DEFAULT_PRESET: Final[str] = "superfast"
"""x264's speed preset, with ``tune=zerolatency`` (sliced threads). Measured on the overlay's own
frames (640×1046, 2 cores): veryfast 10 ms CPU a frame, superfast 6 ms at a quarter more
bitrate, ultrafast 4 ms at half as much again (docs/measurements.md)."""
X264_PRESETS: Final[tuple[str, ...]] = (
    "ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower",
    "veryslow", "placebo",
)
"""x264's speed presets, fastest first."""
FLASH_S: Final[float] = 0.3
"""How long a gait event stays marked on the foot after it, s."""
N_STILLS: Final[int] = 4
STILL_WIDTH_PX: Final[int] = 320
STILL_TEXT_SCALE: Final[float] = 2.0
"""The stills' words against the video's: a still is shown at half its width four to a page
width (``STILL_WIDTH_PX``), so its text is drawn twice as large, about 7 pt on paper."""
_INFO_BAND_PX = 30
_LEGEND_BAND_PX = 28
_TEXT_PX = 17
_WHITE = (255, 255, 255)
_TRUTH_BGR = (235, 235, 235)
_BAND_GREY = 30
_EVENT_PART = {"heel_strike": "ankle", "toe_off": "toe"}  # a pose session's rear foot point
_STANDARD_RATES_HZ = (6.0, 10.0, 15.0, 24.0, 25.0, 30.0, 50.0, 60.0, 90.0)


def require_av() -> Any:
    """PyAV, or an :class:`OutputError` saying how to install it."""
    try:
        import av
    except ImportError as err:
        raise OutputError(
            "the overlay video needs PyAV, which is not installed: pip install 'gaitlab[video]'"
        ) from err
    return av


# --- what is drawn ---------------------------------------------------------------------------


@dataclass
class Annotations:
    """What the video draws, per analysed frame set, from a session folder.

    Attributes
    ----------
    stamp_ns : ndarray of int64, shape (n,)
        Frame-set stamps (``run.json``'s ``time_origin_ns`` + ``time_s``).
    time_s : ndarray, shape (n,)
        The session folder's time base.
    uv_px : ndarray, shape (n, 19, 2)
        Detected 2D keypoints in the pixels of the camera each was found in (NaN: none).
    camera_index : ndarray of int8, shape (n, 19)
        0 posture camera, 1 gait camera, -1 none.
    conf : ndarray, shape (n, 19)
        2D confidence.
    thresholds : ConfidenceThresholds
        The analysis's (``run.json``): below its threshold a keypoint is hidden (the analysis
        dropped it).
    events : DataFrame
        ``time_s, side, kind`` (empty without ``events.csv``).
    cycles : DataFrame
        ``side, cycle, start_s, end_s, valid`` (empty without ``cycles.csv``).
    truth : tuple of (stamp_ns, uv_px, camera_index), optional
        The simulator's projections of the true keypoints, same shapes over its own frames.
    """

    stamp_ns: np.ndarray
    time_s: np.ndarray
    uv_px: np.ndarray
    camera_index: np.ndarray
    conf: np.ndarray
    thresholds: ConfidenceThresholds
    events: pd.DataFrame
    cycles: pd.DataFrame
    truth: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def __post_init__(self) -> None:
        # looked up once per frame: plain arrays, not DataFrame filters
        self.event_time_s = self.events["time_s"].to_numpy(np.float64)
        self.event_side = self.events["side"].astype(str).to_numpy()
        self.event_kind = self.events["kind"].astype(str).to_numpy()
        self.cycle_side = self.cycles["side"].astype(str).to_numpy()
        self.cycle_start_s = self.cycles["start_s"].to_numpy(np.float64)
        self.cycle_end_s = self.cycles["end_s"].to_numpy(np.float64)
        self.cycle_number = self.cycles["cycle"].to_numpy()
        self.cycle_valid = self.cycles["valid"].to_numpy(bool)

    def row_of(self, stamp_ns: int, /, *, tolerance_ns: int = 1_000_000) -> int | None:
        """The frame set at ``stamp_ns`` (within ``tolerance_ns``), or None."""
        return _nearest(self.stamp_ns, stamp_ns, tolerance_ns)

    def truth_at(self, stamp_ns: int, /) -> tuple[np.ndarray, np.ndarray] | None:
        """The true keypoints (uv, camera) at ``stamp_ns`` (within 2 ms), or None."""
        if self.truth is None:
            return None
        row = _nearest(self.truth[0], stamp_ns, 2_000_000)
        return None if row is None else (self.truth[1][row], self.truth[2][row])

    @property
    def rate_hz(self) -> float:
        """The recording's frame-set rate, Hz.

        Frame sets over their span, snapped to a standard rate within 1 % (a camera's stamps
        jitter; a video player wants 30, not 29.69).
        """
        if len(self.stamp_ns) < 2:
            return 30.0
        rate = (len(self.stamp_ns) - 1) * 1e9 / float(self.stamp_ns[-1] - self.stamp_ns[0])
        standard = min(_STANDARD_RATES_HZ, key=lambda r: abs(r - rate))
        return standard if abs(standard - rate) <= 0.01 * standard else rate


def _nearest(stamps: np.ndarray, stamp: int, tolerance: int) -> int | None:
    i = int(np.searchsorted(stamps, stamp))
    best = None
    for j in (i - 1, i):
        if 0 <= j < len(stamps) and abs(int(stamps[j]) - stamp) <= tolerance and (
            best is None or abs(int(stamps[j]) - stamp) < abs(int(stamps[best]) - stamp)
        ):
            best = j
    return best


def _read_table(path: Path, columns: list[str], /) -> pd.DataFrame:
    try:
        table = skeleton.upgrade_legacy_columns(pd.read_csv(path))
    except (OSError, ValueError) as err:
        raise InputError(f"cannot read {path}: {err}") from err
    missing = [c for c in columns if c not in table]
    if missing:
        raise InputError(f"{path} has no column {missing[0]!r} (is it a gaitlab session folder?)")
    return table


def _pixels(table: pd.DataFrame, /) -> tuple[np.ndarray, np.ndarray]:
    """(uv_px, camera_index) from a 2D keypoint table (``{camera}_{kp}_u/_v/_visible``)."""
    n = len(table)
    uv = np.full((n, skeleton.N_KEYPOINTS, 2), np.nan)
    camera = np.full((n, skeleton.N_KEYPOINTS), -1, np.int8)
    for cam_i, cam in enumerate(skeleton.CAMERAS):
        for k, name in enumerate(skeleton.KEYPOINTS):
            if f"{cam}_{name}_visible" not in table:
                continue  # a heel, in a table written before the heels had columns
            seen = table[f"{cam}_{name}_visible"].to_numpy() > 0
            take = seen & (camera[:, k] < 0)  # analyze finds each keypoint in one image
            camera[take, k] = cam_i
            uv[take, k, 0] = table[f"{cam}_{name}_u"].to_numpy()[take]
            uv[take, k, 1] = table[f"{cam}_{name}_v"].to_numpy()[take]
    return uv, camera


def _pixel_columns() -> list[str]:
    return [
        c for cam in skeleton.CAMERAS for c in skeleton.pixel_columns(cam, skeleton.POSE_KEYPOINTS)
    ]


def load_annotations(
    folder: Path | str, /, *, truth_folder: Path | str | None = None
) -> Annotations:
    """Read what the video draws from a session folder (and a simulated session's truth).

    Raises
    ------
    InputError
        No ``run.json``, ``keypoints_2d.csv`` or ``trajectories_raw.csv``, or a table without
        its columns.
    """
    folder = Path(folder)
    run = _read_run(folder)
    pixels = _read_table(folder / layout.KEYPOINTS_2D, ["time_s", *_pixel_columns()])
    conf_cols = [f"{k}_conf" for k in skeleton.POSE_KEYPOINTS]
    raw = _read_table(folder / layout.RAW_TRAJECTORIES, ["time_s", *conf_cols])
    if len(raw) != len(pixels):
        raise InputError(
            f"{folder}: keypoints_2d.csv and trajectories_raw.csv differ in length "
            f"({len(pixels)} and {len(raw)} rows)"
        )
    time_s = raw["time_s"].to_numpy(np.float64)
    if not (np.isfinite(time_s).all() and (np.diff(time_s) > 0).all()):
        raise InputError(
            f"{folder / 'trajectories_raw.csv'}: time_s must be finite and increasing, row by row"
        )
    origin_ns = int(_run_number(run, "time_origin_ns", folder))
    uv, camera = _pixels(pixels)
    events = (
        _read_table(folder / layout.EVENTS, ["time_s", "side", "kind"])
        if (folder / layout.EVENTS).is_file() else pd.DataFrame(columns=["time_s", "side", "kind"])
    )
    cycle_cols = ["side", "cycle", "start_s", "end_s", "valid"]
    cycles = (
        _read_table(folder / layout.CYCLES, cycle_cols)
        if (folder / layout.CYCLES).is_file() else pd.DataFrame(columns=cycle_cols)
    )
    cycles["valid"] = cycles["valid"].astype(str).str.lower().isin(("true", "1"))
    return Annotations(
        stamp_ns=origin_ns + np.round(time_s * 1e9).astype(np.int64),
        time_s=time_s,
        uv_px=uv,
        camera_index=camera,
        conf=skeleton.pad_pose_keypoints(raw[conf_cols].to_numpy(np.float64)[..., None], fill=0.0)[
            ..., 0
        ],
        thresholds=ConfidenceThresholds.from_run(run, source=str(folder / layout.RUN)),
        events=events,
        cycles=cycles,
        truth=_read_truth(Path(truth_folder)) if truth_folder is not None else None,
    )


def _read_run(folder: Path, /) -> RunRecord:
    if not folder.is_dir():
        raise InputError(f"session folder {folder} not found")
    return RunRecord.read(folder, required=True)


def _run_number(run: RunRecord, key: str, folder: Path, /) -> int | float:
    """``run.json``'s number ``key``, 0 when absent (an int stays exact: stamps are ns)."""
    value = run.get(key) or 0
    finite = (
        -(2**63) <= value < 2**63 if isinstance(value, int) else np.isfinite(value)
    ) if isinstance(value, int | float) else False
    if isinstance(value, bool) or not finite:
        raise InputError(f"{folder / 'run.json'}: {key} must be a number, got {value!r}")
    return value


def _read_truth(truth_dir: Path, /) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The simulator's 2D truth, each keypoint in the camera it is meant to be seen by."""
    from gaitlab.simulate.truth import KEYPOINTS_2D_FILE, SCENARIO_FILE, start_stamp_ns

    start_ns = start_stamp_ns(truth_dir)
    if start_ns is None:
        raise InputError(f"truth folder {truth_dir}: no start_stamp_ns in {SCENARIO_FILE}")
    table = _read_table(truth_dir / KEYPOINTS_2D_FILE, ["time_s", *_pixel_columns()])
    n = len(table)
    uv = np.full((n, skeleton.N_KEYPOINTS, 2), np.nan)
    camera = np.full((n, skeleton.N_KEYPOINTS), -1, np.int8)
    for cam_i, cam in enumerate(skeleton.CAMERAS):
        for name in skeleton.CAMERA_KEYPOINTS[cam]:
            k = skeleton.KEYPOINT_INDEX[name]
            camera[:, k] = cam_i
            uv[:, k, 0] = table[f"{cam}_{name}_u"].to_numpy()
            uv[:, k, 1] = table[f"{cam}_{name}_v"].to_numpy()
    stamps = start_ns + np.round(table["time_s"].to_numpy(np.float64) * 1e9).astype(np.int64)
    return stamps, uv, camera


# --- drawing ---------------------------------------------------------------------------------


class _Text:
    """Text in any language on a BGR image (OpenCV's fonts have no accents): cached masks."""

    def __init__(self, size_px: int) -> None:
        from matplotlib import get_data_path
        from PIL import ImageFont

        self.size_px = size_px

        font = Path(get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
        self.font = ImageFont.truetype(str(font), size_px)
        self._masks: dict[str, np.ndarray] = {}

    def mask(self, text: str, /) -> np.ndarray:
        """The text's coverage, uint8, shape (h, w)."""
        found = self._masks.get(text)
        if found is None:
            from PIL import Image, ImageDraw

            left, top, right, bottom = self.font.getbbox(text)
            size = (max(1, int(right - left)), max(1, int(bottom - top)))
            img = Image.new("L", size, 0)
            ImageDraw.Draw(img).text((-left, -top), text, font=self.font, fill=255)
            if len(self._masks) > 256:
                self._masks.clear()  # the clock's texts: each shown once
            found = self._masks[text] = np.asarray(img)
        return found

    def width(self, text: str, /) -> int:
        """Width of ``text`` in pixels."""
        return int(self.mask(text).shape[1])

    def px(self, at_video_size: float, /) -> int:
        """A length laid out beside this text: ``at_video_size`` px at the video's text size."""
        return round(at_video_size * self.size_px / _TEXT_PX)

    def draw(
        self, img: np.ndarray, text: str, x: int, y: int, colour: tuple[int, ...], *,
        shadow: bool = False,
    ) -> int:
        """Draw ``text`` with its top-left corner at (x, y); return its right end.

        ``shadow`` first draws it in black one pixel down and right (legible on any image).
        """
        if shadow:
            self.draw(img, text, x + 1, y + 1, (0, 0, 0))
        m = self.mask(text)
        h, w = m.shape
        x0, y0 = max(0, x), max(0, y)
        x1, y1 = min(img.shape[1], x + w), min(img.shape[0], y + h)
        if x1 <= x0 or y1 <= y0:
            return x + w
        a = m[y0 - y : y1 - y, x0 - x : x1 - x, None].astype(np.float32) / 255.0
        region = img[y0:y1, x0:x1].astype(np.float32)
        img[y0:y1, x0:x1] = (region * (1 - a) + np.array(colour, np.float32) * a).astype(np.uint8)
        return x + w


_SIDE_BGR = {side: bgr(c) for side, c in skeleton.SIDE_COLOURS.items()}


def _with_truth(
    images: dict[str, np.ndarray | None], uv: np.ndarray, camera: np.ndarray, /
) -> dict[str, np.ndarray | None]:
    """Copies of the colour images with the true skeleton drawn thin and white on them.

    Drawn under the detected skeleton, which stays fully visible on top.
    """
    out = dict(images)
    for cam_i, cam in enumerate(("posture", "gait")):  # the FrameSet's names, in CAMERAS order
        img = images[f"{cam}_color"]
        if img is None:
            continue
        img = img.copy()
        white = _TRUTH_BGR if img.ndim == 3 else _TRUTH_BGR[0]
        for a, b in skeleton.CONNECTION_INDICES:
            if camera[a] == camera[b] == cam_i and np.isfinite(uv[[a, b]]).all():
                cv2.line(img, (round(uv[a][0]), round(uv[a][1])),
                         (round(uv[b][0]), round(uv[b][1])), white, 1, cv2.LINE_AA)
        for k in np.flatnonzero(camera == cam_i):
            if np.isfinite(uv[k]).all():
                cv2.circle(img, (round(uv[k][0]), round(uv[k][1])), 8, white, 1, cv2.LINE_AA)
        out[f"{cam}_color"] = img
    return out


def _event_label(kind: str, /) -> str:
    return _("heel strike") if kind == "heel_strike" else _("toe off")


def _side_letter(side: str, /) -> str:
    return _("L") if side == "left" else _("R")


def _draw_events(
    panels: np.ndarray, ann: Annotations, row: int | None, t_s: float, text: _Text,
    height_px: int,
) -> None:
    """Ring the heel (heel strike) or toe (toe off) of each event of the last FLASH_S, named."""
    times = ann.event_time_s
    recent = np.flatnonzero((times <= t_s + 1e-6) & (times > t_s - FLASH_S))
    for n, i in enumerate(recent):
        side, kind = ann.event_side[i], ann.event_kind[i]
        if side not in _SIDE_BGR or kind not in _EVENT_PART:
            continue
        colour = _SIDE_BGR[side]
        k = skeleton.KEYPOINT_INDEX[skeleton.side_keypoint(side, _EVENT_PART[kind])]
        p = ann.uv_px[row, k] if row is not None else np.array([np.nan, np.nan])
        cam = int(ann.camera_index[row, k]) if row is not None else -1
        label = f"{_event_label(kind)} {_side_letter(side)}"
        if np.isfinite(p).all() and cam >= 0:
            centre = (round(p[0]), round(p[1]) + cam * height_px)
            fade = 1.0 - (t_s - times[i]) / FLASH_S
            cv2.circle(panels, centre, round(12 + 10 * (1 - fade)), colour, 3, cv2.LINE_AA)
            x = centre[0] + text.px(24)
            if x + text.width(label) > panels.shape[1] - 4:  # no room on the right: the left
                x = max(4, centre[0] - text.px(24) - text.width(label))
            text.draw(panels, label, x, centre[1] - text.px(10), _WHITE, shadow=True)
        else:  # the foot is not drawn: name the event in the gait image's corner
            x = 10 if side == "right" else panels.shape[1] // 2
            text.draw(panels, label, x, panels.shape[0] - text.px(28 + 22 * n), _WHITE,
                      shadow=True)


def _cycle_text(ann: Annotations, side: str, t_s: float, /) -> str:
    here = np.flatnonzero(
        (ann.cycle_side == side) & (ann.cycle_start_s <= t_s) & (ann.cycle_end_s > t_s)
    )
    if not here.size:
        return f"{_side_letter(side)}: —"
    i = here[0]
    state = _("valid") if ann.cycle_valid[i] else _("invalid")
    cycle = _("cycle")
    return f"{_side_letter(side)}: {cycle} {int(ann.cycle_number[i])} · {state}"


def _info_band(width_px: int, ann: Annotations, t_s: float, text: _Text) -> np.ndarray:
    """The clock and each side's cycle, at the places :func:`_info_layout` gives them."""
    texts = [f"t = {t_s:.2f} s".replace(".", decimal_symbol()),
             *(_cycle_text(ann, side, t_s) for side in ("left", "right"))]
    layout_, n_rows = _info_layout(width_px, text)
    row_px = text.px(_INFO_BAND_PX)
    band = np.full((row_px * n_rows, width_px, 3), _BAND_GREY, np.uint8)
    for (r, x), label, side in zip(layout_, texts, (None, "left", "right"), strict=True):
        if side is not None:
            cv2.circle(band, (x + text.px(5), r * row_px + row_px // 2), text.px(5),
                       _SIDE_BGR[side], -1, cv2.LINE_AA)
            x += text.px(16)
        text.draw(band, label, x, r * row_px + text.px(6), _WHITE)
    return band


def _info_layout(width_px: int, text: _Text, /) -> tuple[list[tuple[int, int]], int]:
    """(row, x) of the clock and the two sides' entries, and the rows: the same every frame.

    Laid out for the widest each entry can be (the longest clock, a three-digit cycle number,
    the longer of valid and invalid), so that no frame's band is taller than another's (the
    encoder takes frames of one size) and nothing moves; an entry that does not fit the width
    goes on to a new row (the stills' larger words).
    """
    state = max((_("valid"), _("invalid")), key=text.width)
    widest = [f"t = {8888.88:.2f} s".replace(".", decimal_symbol()),
              *(f"{_side_letter(s)}: {_('cycle')} 888 · {state}" for s in ("left", "right"))]
    places: list[tuple[int, int]] = []
    row, x = 0, 8
    for i, label in enumerate(widest):
        w = (text.px(16) if i else 0) + text.width(label)
        if x > 8 and x + w > width_px - 8:
            row, x = row + 1, 8
        places.append((row, x))
        x += w + text.px(24)
    return places, row + 1


def _legend_band(
    width_px: int, thresholds: ConfidenceThresholds, text: _Text, *, truth: bool
) -> np.ndarray:
    """The video's legend: the side colours, the event rings, the truth, what is hidden."""
    threshold = thresholds.text(decimal_symbol())
    entries: list[tuple[tuple[int, int, int] | None, str]] = [
        (_SIDE_BGR["left"], _("left")),
        (_SIDE_BGR["right"], _("right")),
        (bgr(skeleton.MIDLINE_COLOUR), _("midline")),
        (None, _("ring: heel strike (heel), toe off (toe)")),
        *([(_TRUTH_BGR, _("truth (simulation)"))] if truth else []),
        (None, _("hidden: confidence below {threshold}").format(threshold=threshold)),
    ]
    rows: list[list[tuple[int, tuple[int, int, int] | None, str]]] = [[]]
    x = 8
    dot = text.px(16)
    entries = [piece for colour, label in entries
               for piece in _wrapped(colour, label, text, width_px - 16 - dot)]
    for colour, label in entries:
        w = (dot if colour else 0) + text.width(label)
        if x > 8 and x + w > width_px - 8:
            rows.append([])
            x = 8
        rows[-1].append((x, colour, label))
        x += w + text.px(18)
    row_px = text.px(_LEGEND_BAND_PX)
    band = np.full((row_px * len(rows), width_px, 3), _BAND_GREY, np.uint8)
    for r, entries_in_row in enumerate(rows):
        mid = r * row_px + row_px // 2
        for x, colour, label in entries_in_row:
            if colour is not None:
                cv2.circle(band, (x + text.px(5), mid), text.px(5), colour, -1, cv2.LINE_AA)
                x += dot
            text.draw(band, label, x, mid - text.px(9), _WHITE)
    return band


def _wrapped(
    colour: tuple[int, int, int] | None, label: str, text: _Text, width_px: int, /
) -> list[tuple[tuple[int, int, int] | None, str]]:
    """A legend entry as lines that fit ``width_px`` (the dot on the first), split at spaces."""
    lines: list[str] = []
    for word in label.split(" "):
        if lines and text.width(f"{lines[-1]} {word}") <= width_px:
            lines[-1] = f"{lines[-1]} {word}"
        else:
            lines.append(word)
    return [(colour if i == 0 else None, line) for i, line in enumerate(lines)]


def compose_frame(
    images: dict[str, np.ndarray | None],
    ann: Annotations,
    row: int | None,
    stamp_ns: int,
    /,
    *,
    text: _Text,
    legend: np.ndarray,
) -> np.ndarray:
    """One video frame (BGR): info band, both cameras with the skeleton and events, legend.

    ``row`` is the frame set's row of ``ann`` (None: a frame set the analysis did not keep,
    drawn without a skeleton). Returns an array of even height and width (H.264's 4:2:0).
    """
    n = skeleton.N_KEYPOINTS
    uv = ann.uv_px[row] if row is not None else np.full((n, 2), np.nan)
    camera = ann.camera_index[row] if row is not None else np.full(n, -1, np.int8)
    conf = ann.conf[row] if row is not None else np.zeros(n)
    truth = ann.truth_at(stamp_ns)
    if truth is not None:
        images = _with_truth(images, truth[0], truth[1])
    panels = draw_frame_set(
        images, np.where(camera[:, None] >= 0, uv, np.nan), np.maximum(camera, 0), conf,
        thresholds=ann.thresholds, hide_below=True,
    )
    height_px = panels.shape[0] // 2
    t_s = 0.0
    if len(ann.stamp_ns):
        t_s = (stamp_ns - int(ann.stamp_ns[0])) * 1e-9 + float(ann.time_s[0])
    _draw_events(panels, ann, row, t_s, text, height_px)
    w = panels.shape[1]
    frame = np.vstack([_info_band(w, ann, t_s, text), panels, legend[:, :w]])
    pad_h, pad_w = frame.shape[0] % 2, frame.shape[1] % 2
    if pad_h or pad_w:
        frame = cv2.copyMakeBorder(frame, 0, pad_h, 0, pad_w, cv2.BORDER_CONSTANT)
    return frame


# --- encoding --------------------------------------------------------------------------------


class VideoEncoder:
    """H.264 in MP4 through PyAV: open, :meth:`write` BGR frames, :meth:`close`.

    Parameters
    ----------
    path : Path
        The file to write (MP4).
    width_px, height_px : int
        Frame size (even).
    rate_hz : float
        Nominal frame rate; each frame's presentation time is given in frame periods.
    crf : int
        x264 constant rate factor.
    preset : str
        x264 speed preset.
    """

    def __init__(
        self, path: Path, /, *, width_px: int, height_px: int, rate_hz: float,
        crf: int = DEFAULT_CRF, preset: str = DEFAULT_PRESET,
    ) -> None:
        av = require_av()
        self._av = av
        self.rate = Fraction(rate_hz).limit_denominator(1001)
        try:
            self.container = av.open(str(path), mode="w", format="mp4",
                                     options={"movflags": "+faststart"})
            self.stream = self.container.add_stream(
                CODEC, rate=self.rate,
                # zerolatency: sliced threads, faster on two cores and as small (measured)
                options={"crf": str(crf), "preset": preset, "tune": "zerolatency"},
            )
        except (av.FFmpegError, ValueError) as err:
            raise OutputError(f"cannot write the video {path}: {err}") from err
        self.stream.width, self.stream.height = width_px, height_px
        self.stream.pix_fmt = "yuv420p"
        self.stream.codec_context.thread_count = 0  # x264 picks its threads
        self.path = path
        self.frames = 0
        self._last_pts = -1

    def write(self, frame_bgr: np.ndarray, /, *, pts: int | None = None) -> None:
        """Encode one frame; ``pts`` in frame periods (default: the next one)."""
        # OpenCV's BGR → I420 is faster than FFmpeg's scaler inside encode (measured)
        yuv = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2YUV_I420)
        frame = self._av.VideoFrame.from_ndarray(yuv, format="yuv420p")
        frame.pts = max(self._last_pts + 1, pts if pts is not None else self._last_pts + 1)
        frame.time_base = 1 / self.rate
        self._last_pts = frame.pts
        try:
            for packet in self.stream.encode(frame):
                self.container.mux(packet)
        except (self._av.FFmpegError, OSError) as err:
            raise OutputError(f"cannot write the video {self.path}: {err}") from err
        self.frames += 1

    def close(self) -> None:
        """Flush the encoder and finish the file."""
        try:
            for packet in self.stream.encode():
                self.container.mux(packet)
            self.container.close()
        except (self._av.FFmpegError, OSError) as err:
            raise OutputError(f"cannot finish the video {self.path}: {err}") from err


# --- the whole pass --------------------------------------------------------------------------


@dataclass(frozen=True)
class VideoResult:
    """What :func:`write_overlay_video` wrote."""

    path: Path
    stills_path: Path | None
    n_frames: int
    rate_hz: float
    size_bytes: int
    wall_s: float

    @property
    def bitrate_mbit_s(self) -> float:
        """Mean bitrate of the file, Mbit/s."""
        duration_s = self.n_frames / self.rate_hz if self.rate_hz else 0.0
        return 8e-6 * self.size_bytes / duration_s if duration_s else math.nan


@contextlib.contextmanager
def _frame_sets(recording: Path, config: Any) -> Iterator[Iterator[Any]]:
    """The recording's frame sets in colour, synchronised as ``analyze`` did (closed after).

    The recording is opened by ``analyze``'s own source (same topics, calibration and options);
    a bag's frame sets are then re-read in colour at full size, where ``analyze`` decodes gray
    for the models. A Smart Walker Database trial has depth only.
    """
    from gaitlab.analyze.pipeline import default_threads, open_source
    from gaitlab.bags.sync import iter_frame_sets

    source = open_source(recording, config)
    try:
        reader = getattr(source, "reader", None)
        if reader is None:
            yield source.frame_sets(decode_threads=1)
        else:  # JPEG colour in threads, as analyze decodes it; raw images need no decoding
            decode = default_threads(config)[1]  # the analysis' own decode threads
            threads = decode if getattr(source, "compressed", False) else 1
            yield iter_frame_sets(
                reader, tolerance_s=config.sync_tolerance_s, gray=False, threads=threads
            )
    finally:
        source.close()


def _recording_and_config(
    folder: Path, run: RunRecord, recording: Path | str | None, /
) -> tuple[Path, Any]:
    """The recording the folder was analysed from, and the options it was read with."""
    from gaitlab.analyze.config import AnalyzeConfig

    recorded = run.session.path
    if recording is None and not recorded:
        raise InputError(f"{folder}/run.json names no recording: pass it (--recording)")
    path = Path(recording if recording is not None else str(recorded))
    if recording is None and not path.is_absolute() and not path.exists():
        path = folder.parent / path.name  # a folder analysed beside its bag, moved with it
    if not path.exists():
        if recording is not None:
            raise InputError(f"recording {path} not found")
        raise InputError(
            f"recording {path} (from {folder}/run.json) not found: pass it (--recording)"
        )
    options = run.config
    known = {f for f in AnalyzeConfig.__dataclass_fields__}
    kwargs = {k: v for k, v in options.items() if k in known}
    try:
        for key in ("calibration", "report_formats"):  # lists in run.json (AnalyzeConfig.to_dict)
            if key in kwargs:
                kwargs[key] = tuple(kwargs[key])
        config = AnalyzeConfig(**kwargs)
    except (InputError, TypeError, ValueError) as err:
        raise InputError(f"{folder}/run.json: its options cannot be read back ({err})") from err
    return path, config


def _still_rows(ann: Annotations, n_frames: int, /, *, step: int = 1) -> list[int]:
    """Rows for the stills: frames just after heel strikes spread over the session, else even.

    The heel strikes that start a valid cycle are taken first (a still shows what the numbers
    rest on); the others only where too few cycles are valid. Each row is one the video draws
    (a multiple of ``step``, the reduced rate's).
    """
    if n_frames == 0:
        return []
    strikes = np.asarray(ann.cycle_start_s, np.float64)[np.asarray(ann.cycle_valid, bool)]
    if len(strikes) < N_STILLS:
        strikes = ann.events[ann.events["kind"] == "heel_strike"]["time_s"].to_numpy(np.float64)
    strikes = np.unique(strikes)
    if len(strikes) >= N_STILLS:
        picks = strikes[np.linspace(0, len(strikes) - 1, N_STILLS).round().astype(int)]
        rows = np.searchsorted(ann.time_s, picks + 0.05)
    else:
        rows = np.linspace(0, n_frames - 1, N_STILLS + 2)[1:-1].round().astype(int)
    last = (n_frames - 1) // step * step
    return sorted({min(-(-int(r) // step) * step, last) for r in rows})


def write_overlay_video(
    session_folder: Path | str,
    /,
    *,
    recording: Path | str | None = None,
    out: Path | str | None = None,
    rate_hz: float | None = None,
    crf: int = DEFAULT_CRF,
    preset: str = DEFAULT_PRESET,
    truth: bool | None = None,
    language: str | None = None,
    overwrite: bool = False,
    progress: bool = True,
) -> VideoResult:
    """Write the overlay video (and its stills) of an analysed session.

    Parameters
    ----------
    session_folder : Path
        Written by ``gaitlab analyze`` (``run.json``, ``keypoints_2d.csv``,
        ``trajectories_raw.csv``; ``events.csv`` and ``cycles.csv`` when the metrics ran).
    recording : Path, optional
        The bag (or database trial) it was analysed from; default ``run.json``'s
        ``session.path`` (or a file of that name beside the folder).
    out : Path, optional
        The video file (default ``SESSION_FOLDER/overlay.mp4``); the stills go beside it.
    rate_hz : float, optional
        A reduced frame rate (every k-th frame set, k = round(recording rate / rate_hz));
        default the recording's rate.
    crf, preset : int, str
        x264 quality (lower crf: better, bigger) and speed preset.
    truth : bool, optional
        Draw the simulator's true skeleton; default: when the recording has a ``.truth``
        folder beside it (a simulated session).
    language : str, optional
        ``en``, ``pt`` or ``es`` for the labels (default from the environment's locale).
    overwrite : bool
        Replace an existing video.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    VideoResult

    Raises
    ------
    InputError
        A folder that is not a session folder, a recording that cannot be found or read.
    OutputError
        PyAV missing, or the video cannot be written. Nothing is left half-written.
    """
    t0 = time.perf_counter()
    language = resolve_language(language)
    folder = Path(session_folder)
    run = _read_run(folder)
    path_in, config = _recording_and_config(folder, run, recording)
    from gaitlab.simulate.truth import truth_path

    truth_dir = truth_path(path_in)
    if truth is None:
        truth = truth_dir.is_dir()
    elif truth and not truth_dir.is_dir():
        raise InputError(f"no truth folder {truth_dir} for recording {path_in} (--truth)")
    ann = load_annotations(folder, truth_folder=truth_dir if truth else None)
    if rate_hz is not None and not rate_hz > 0:
        raise InputError(f"--rate must be a positive frame rate in Hz, got {rate_hz!r}")
    if isinstance(crf, bool) or not isinstance(crf, int) or not 0 <= crf <= 51:
        raise InputError(f"--crf must be an integer from 0 to 51 (x264's range), got {crf!r}")
    if preset not in X264_PRESETS:
        raise InputError(f"preset must be one of {', '.join(X264_PRESETS)}, got {preset!r}")
    step = max(1, round(ann.rate_hz / rate_hz)) if rate_hz else 1
    target = Path(out) if out is not None else folder / VIDEO_FILE
    check_output_path(target, overwrite=overwrite, what="video", file=True, inputs=[path_in])
    require_av()
    with use_language(language), atomic_path(target) as tmp:
        n, stills = _encode(path_in, config, ann, tmp, step=step, crf=crf, preset=preset,
                            truth=bool(truth), progress=progress)
        if n == 0:
            raise InputError(f"{path_in}: no frame set of the recording lines up with {folder}")
    stills_path = _write_stills(target.with_name(STILLS_FILE), stills)
    return VideoResult(
        path=target, stills_path=stills_path, n_frames=n, rate_hz=ann.rate_hz / step,
        size_bytes=target.stat().st_size, wall_s=time.perf_counter() - t0,
    )


def _encode(
    recording: Path, config: Any, ann: Annotations, tmp: Path, /, *, step: int, crf: int,
    preset: str, truth: bool, progress: bool,
) -> tuple[int, list[np.ndarray]]:
    """Stream the recording once: draw, encode; return the frame count and the stills."""
    text, still_text = _Text(_TEXT_PX), _Text(round(_TEXT_PX * STILL_TEXT_SCALE))
    still_rows = set(_still_rows(ann, len(ann.stamp_ns), step=step))
    stills: list[np.ndarray] = []
    encoder: VideoEncoder | None = None
    period_ns = 1e9 / ann.rate_hz * step
    first = int(ann.stamp_ns[0]) if len(ann.stamp_ns) else 0
    legend: np.ndarray | None = None
    still_legend: np.ndarray | None = None
    try:
        with _frame_sets(recording, config) as frame_sets, Progress(
            math.ceil(len(ann.stamp_ns) / step), label=f"overlay video {recording.name}",
            unit="frames", enabled=progress,
        ) as bar:
            for i, fs in enumerate(frame_sets):
                row = ann.row_of(int(fs.time_ns))
                index = row if row is not None else i
                if index % step:
                    continue
                images = {s: getattr(fs, s) for s in STREAMS}
                if legend is None:
                    width = max(_width(images, "posture"), _width(images, "gait"))
                    legend = _legend_band(width, ann.thresholds, text, truth=truth)
                    still_legend = _legend_band(width, ann.thresholds, still_text, truth=truth)
                frame = compose_frame(images, ann, row, int(fs.time_ns), text=text, legend=legend)
                if encoder is None:
                    encoder = VideoEncoder(tmp, width_px=frame.shape[1], height_px=frame.shape[0],
                                           rate_hz=ann.rate_hz / step, crf=crf, preset=preset)
                encoder.write(frame, pts=round((int(fs.time_ns) - first) / period_ns))
                if row in still_rows:  # drawn again, its words large enough to read on paper
                    assert still_legend is not None
                    stills.append(compose_frame(images, ann, row, int(fs.time_ns),
                                                text=still_text, legend=still_legend))
                bar.update()
    finally:  # PyAV's errors are translated where PyAV is called (VideoEncoder)
        if encoder is not None:
            encoder.close()
    return (encoder.frames if encoder is not None else 0), stills


def _width(images: dict[str, np.ndarray | None], camera: str, /) -> int:
    img = images[f"{camera}_color"]
    img = img if img is not None else images[f"{camera}_depth"]
    return int(img.shape[1]) if img is not None else 640


def _write_stills(path: Path, stills: list[np.ndarray], /) -> Path | None:
    """The stills side by side, each STILL_WIDTH_PX wide, as one JPEG (None: no stills)."""
    if not stills:
        return None
    tiles = []
    for s in stills:
        scale = STILL_WIDTH_PX / s.shape[1]
        tiles.append(cv2.resize(s, (STILL_WIDTH_PX, round(s.shape[0] * scale)),
                                interpolation=cv2.INTER_AREA))
    h = max(t.shape[0] for t in tiles)
    strip = np.hstack([cv2.copyMakeBorder(t, 0, h - t.shape[0], 0, 0, cv2.BORDER_CONSTANT)
                       for t in tiles])
    ok, data = cv2.imencode(".jpg", strip, [cv2.IMWRITE_JPEG_QUALITY, 85])
    if not ok:
        raise OutputError(f"cannot encode the stills {path}")
    with atomic_path(path) as tmp:
        tmp.write_bytes(data.tobytes())
    return path
