"""The overlay strip draws the sides in the report's colours and carries a legend."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np

from gaitlab import skeleton
from gaitlab.analyze.overlay import (
    LEGEND_ROW_PX,
    LOW_CONF_BGR,
    bgr,
    draw_frame_set,
    draw_legend,
    write_strip,
)
from gaitlab.report import figures

THRESHOLD = 0.1


def _frame() -> tuple[dict[str, np.ndarray | None], np.ndarray, np.ndarray, np.ndarray]:
    """Black images; every keypoint on its own spot of the posture image, well apart."""
    images: dict[str, np.ndarray | None] = {
        "posture_color": np.zeros((480, 640, 3), np.uint8),
        "posture_depth": None,
        "gait_color": np.zeros((480, 640, 3), np.uint8),
        "gait_depth": None,
    }
    k = np.arange(skeleton.N_KEYPOINTS)
    uv = np.stack([40.0 + 35.0 * k, 60.0 + 20.0 * (k % 3)], axis=1)
    camera = np.zeros(skeleton.N_KEYPOINTS, np.intp)
    conf = np.full(skeleton.N_KEYPOINTS, 0.9)
    conf[skeleton.KEYPOINT_INDEX["r_toe"]] = 0.01  # below the threshold
    return images, uv, camera, conf


def _pixel(img: np.ndarray, uv: np.ndarray, name: str) -> tuple[int, ...]:
    u, v = uv[skeleton.KEYPOINT_INDEX[name]]
    return tuple(int(c) for c in img[round(v), round(u)])


def test_bgr_is_the_hex_colour_reversed() -> None:
    assert bgr("#0072B2") == (0xB2, 0x72, 0x00)
    assert bgr("#D55E00") == (0x00, 0x5E, 0xD5)


def test_keypoints_drawn_in_the_report_side_colours() -> None:
    images, uv, camera, conf = _frame()
    img = draw_frame_set(images, uv, camera, conf, conf_threshold=THRESHOLD)
    assert img.shape == (960, 640, 3)  # posture above gait
    # the report's figures and the strip take their colours from one table
    assert figures.SIDE_COLOURS is skeleton.SIDE_COLOURS
    left, right = bgr(skeleton.SIDE_COLOURS["left"]), bgr(skeleton.SIDE_COLOURS["right"])
    assert left == (178, 114, 0) and right == (0, 94, 213)  # blue left, vermillion right
    for name in ("l_knee", "l_ankle", "l_wrist"):
        assert _pixel(img, uv, name) == left, name
    for name in ("r_knee", "r_ankle"):
        assert _pixel(img, uv, name) == right, name
    assert _pixel(img, uv, "neck") == bgr(skeleton.MIDLINE_COLOUR)
    assert _pixel(img, uv, "r_toe") == LOW_CONF_BGR


def _count(img: np.ndarray, colour: tuple[int, int, int]) -> int:
    return int((img == np.array(colour, np.uint8)).all(axis=2).sum())


def test_strip_has_a_legend_with_every_colour(tmp_path: Path) -> None:
    images, uv, camera, conf = _frame()
    n = 3
    track = SimpleNamespace(
        time_ns=np.arange(n) * 33_000_000,
        uv_px=np.repeat(uv[None], n, axis=0),
        camera_index=np.repeat(camera[None], n, axis=0),
        conf=np.repeat(conf[None], n, axis=0),
    )
    kept = [(i, images) for i in range(n)]
    path = write_strip(tmp_path / "overlay.png", kept, track, conf_threshold=THRESHOLD,
                       width_px=320)
    assert path is not None
    strip = cv2.imread(str(path))
    assert strip.shape[1] == 3 * 320
    tile_h = round(960 * 320 / 640)
    legend = strip[tile_h:]
    assert legend.shape[0] == LEGEND_ROW_PX  # one row fits 960 px
    for colour in (*(bgr(c) for c in skeleton.SIDE_COLOURS.values()),
                   bgr(skeleton.MIDLINE_COLOUR), LOW_CONF_BGR):
        assert _count(legend, colour) > 40, colour  # a filled dot of each
    # and the legend names them (white, antialiased text on the dark band)
    assert int((legend.min(axis=2) > 200).sum()) > 150


def test_legend_wraps_on_a_narrow_strip() -> None:
    wide = draw_legend(960, conf_threshold=THRESHOLD)
    narrow = draw_legend(200, conf_threshold=THRESHOLD)
    assert wide.shape == (LEGEND_ROW_PX, 960, 3)
    assert narrow.shape[0] > LEGEND_ROW_PX and narrow.shape[1] == 200
    left = bgr(skeleton.SIDE_COLOURS["left"])
    low = LOW_CONF_BGR
    assert _count(narrow, left) == _count(wide, left) and _count(narrow, low) == _count(wide, low)
