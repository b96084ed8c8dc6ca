"""A frame strip for visual checks: the detected skeleton drawn on both cameras' images.

``analyze --overlay N`` keeps N evenly spaced frame sets while it streams the session (their
images only: memory stays bounded) and writes ``overlay.png``: for each kept frame set, the
posture camera's image above the gait camera's (as the model sees them), with the 2D keypoints
and the skeleton's connections drawn where the 2D-Stage found them in the report's side colours
(:data:`gaitlab.skeleton.SIDE_COLOURS`: left blue, right vermillion, midline grey), dark grey
below the confidence threshold, and a legend saying so along the bottom of the strip.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from gaitlab import skeleton
from gaitlab.bags.topics import STREAMS
from gaitlab.errors import OutputError
from gaitlab.pose.thresholds import ConfidenceThresholds

__all__ = ["FrameKeeper", "bgr", "draw_frame_set", "draw_legend", "write_strip"]


def bgr(hex_colour: str, /) -> tuple[int, int, int]:
    """An ``#RRGGBB`` colour as the (blue, green, red) triple OpenCV draws with."""
    r, g, b = (int(hex_colour[i : i + 2], 16) for i in (1, 3, 5))
    return b, g, r


_COLOURS: dict[str | None, tuple[int, int, int]] = {
    **{side: bgr(colour) for side, colour in skeleton.SIDE_COLOURS.items()},
    None: bgr(skeleton.MIDLINE_COLOUR),
}
LOW_CONF_BGR: tuple[int, int, int] = (90, 90, 90)
"""Keypoints and connections below the confidence threshold (dark grey)."""
LEGEND_ROW_PX = 22
"""Height of one row of the strip's legend."""
_LEGEND_MARGIN_PX = 8
_LEGEND_SCALE = 0.45


class FrameKeeper:
    """Pass frame sets through, keeping copies of every ``step``-th one (at most ``count``)."""

    def __init__(self, frame_sets: Iterator[Any], /, *, count: int, expected: int | None) -> None:
        self._it = frame_sets
        self.count = count
        self.step = max(1, (expected or count * 30) // max(1, count))
        self.kept: list[tuple[int, Any]] = []
        self._i = 0

    def __iter__(self) -> FrameKeeper:
        return self

    def __next__(self) -> Any:
        fs = next(self._it)
        if self.count and self._i % self.step == self.step // 2 and len(self.kept) < self.count:
            self.kept.append((self._i, _copy(fs)))
        self._i += 1
        return fs


def _copy(fs: Any) -> dict[str, np.ndarray | None]:
    return {
        s: None if getattr(fs, s) is None else np.array(getattr(fs, s))
        for s in STREAMS
    }


def _as_bgr(color: np.ndarray | None, depth: np.ndarray | None) -> np.ndarray:
    if color is not None:
        if depth is not None and color.shape[:2] != depth.shape:
            # analyze decodes JPEG colour at half size (the models need no more): enlarged to
            # the depth image's pixels, in which the keypoints are drawn
            color = cv2.resize(color, depth.shape[::-1], interpolation=cv2.INTER_LINEAR)
        img = color if color.ndim == 3 else cv2.cvtColor(color, cv2.COLOR_GRAY2RGB)
        return cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    if depth is not None:  # depth-only data: a grey rendering of 0.3–4 m
        d = np.clip((depth.astype(np.float32) - 300.0) / 3700.0, 0, 1)
        g = (255 * (1 - d) * (depth > 0)).astype(np.uint8)
        return cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)
    return np.zeros((480, 640, 3), np.uint8)


def draw_frame_set(
    images: dict[str, np.ndarray | None],
    uv_px: np.ndarray,
    camera_index: np.ndarray,
    conf: np.ndarray,
    /,
    *,
    thresholds: ConfidenceThresholds,
    hide_below: bool = False,
) -> np.ndarray:
    """Draw one frame set's keypoints on its two images, stacked posture above gait (BGR).

    Keypoints and connections below their threshold (the analysis's, per keypoint) are dark
    grey, or not drawn at all with ``hide_below`` (the overlay video's choice: a hidden
    keypoint is one the analysis dropped).
    """
    floor = thresholds.for_all_keypoints()
    panels = [
        _as_bgr(images["posture_color"], images["posture_depth"]),
        _as_bgr(images["gait_color"], images["gait_depth"]),
    ]
    for a, b in skeleton.CONNECTION_INDICES:
        if camera_index[a] != camera_index[b]:
            continue  # a limb crossing the two views has no line in either image
        pa, pb = uv_px[a], uv_px[b]
        if not (np.isfinite(pa).all() and np.isfinite(pb).all()):
            continue
        good = conf[a] >= floor[a] and conf[b] >= floor[b]
        if hide_below and not good:
            continue
        colour = _COLOURS[skeleton.keypoint_side(skeleton.KEYPOINTS[b])]
        cv2.line(
            panels[int(camera_index[a])],
            (round(pa[0]), round(pa[1])),
            (round(pb[0]), round(pb[1])),
            colour if good else LOW_CONF_BGR,
            2,
            cv2.LINE_AA,
        )
    for k, name in enumerate(skeleton.KEYPOINTS):
        p = uv_px[k]
        if not np.isfinite(p).all():
            continue
        good = conf[k] >= floor[k]
        if hide_below and not good:
            continue
        colour = _COLOURS[skeleton.keypoint_side(name)] if good else LOW_CONF_BGR
        cv2.circle(panels[int(camera_index[k])], (round(p[0]), round(p[1])), 5, colour, -1)
    w = max(p.shape[1] for p in panels)
    panels = [  # padded only where the widths differ: a copy per frame costs the video time
        p if p.shape[1] == w
        else cv2.copyMakeBorder(p, 0, 0, 0, w - p.shape[1], cv2.BORDER_CONSTANT)
        for p in panels
    ]
    return np.vstack(panels)


def write_strip(
    path: Path,
    kept: list[tuple[int, dict[str, np.ndarray | None]]],
    track: Any,
    /,
    *,
    thresholds: ConfidenceThresholds,
    width_px: int = 320,
) -> Path | None:
    """Write the kept frame sets side by side as one PNG (each panel ``width_px`` wide)."""
    tiles = []
    for i, images in kept:
        if i >= len(track.time_ns):
            continue
        tile = draw_frame_set(
            images, track.uv_px[i], track.camera_index[i], track.conf[i],
            thresholds=thresholds,
        )
        scale = width_px / tile.shape[1]
        size = (width_px, round(tile.shape[0] * scale))
        tile = cv2.resize(tile, size, interpolation=cv2.INTER_AREA)
        cv2.putText(
            tile, f"t = {(track.time_ns[i] - track.time_ns[0]) * 1e-9:.2f} s", (6, 18),
            cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA,
        )
        tiles.append(tile)
    if not tiles:
        return None
    strip = np.hstack(tiles)
    strip = np.vstack([strip, draw_legend(strip.shape[1], thresholds=thresholds)])
    if not cv2.imwrite(str(path), strip):
        raise OutputError(f"cannot write the frame strip {path}")
    return path


def draw_legend(width_px: int, /, *, thresholds: ConfidenceThresholds) -> np.ndarray:
    """The strip's legend: a dot of each colour followed by what it means, left to right.

    Entries that do not fit in ``width_px`` go on to a new row.

    Returns
    -------
    ndarray, shape (LEGEND_ROW_PX * n_rows, width_px, 3)
        BGR, uint8, on a dark background.
    """
    entries = [
        (_COLOURS["left"], "left"),
        (_COLOURS["right"], "right"),
        (_COLOURS[None], "midline"),
        (LOW_CONF_BGR, f"conf < {thresholds.text()}"),
    ]
    placed: list[tuple[int, int, tuple[int, int, int], str]] = []  # row, x, colour, label
    row, x = 0, _LEGEND_MARGIN_PX
    for colour, label in entries:
        (text_w, _), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, _LEGEND_SCALE, 1)
        entry_w = 14 + text_w
        if x > _LEGEND_MARGIN_PX and x + entry_w > width_px:
            row, x = row + 1, _LEGEND_MARGIN_PX
        placed.append((row, x, colour, label))
        x += entry_w + 14
    band = np.full((LEGEND_ROW_PX * (row + 1), width_px, 3), 30, np.uint8)
    for r, x, colour, label in placed:
        mid = r * LEGEND_ROW_PX + LEGEND_ROW_PX // 2
        cv2.circle(band, (x + 5, mid), 5, colour, -1)
        cv2.putText(band, label, (x + 14, mid + 5), cv2.FONT_HERSHEY_SIMPLEX, _LEGEND_SCALE,
                    (255, 255, 255), 1, cv2.LINE_AA)
    return band
