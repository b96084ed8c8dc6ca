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
from gaitlab.pose.thresholds import ConfidenceThresholds
from gaitlab.report import figures

THRESHOLD = ConfidenceThresholds.uniform(0.1, "user")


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
    img = draw_frame_set(images, uv, camera, conf, thresholds=THRESHOLD)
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
    path = write_strip(tmp_path / "overlay.png", kept, track, thresholds=THRESHOLD,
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
    wide = draw_legend(960, thresholds=THRESHOLD)
    narrow = draw_legend(200, thresholds=THRESHOLD)
    assert wide.shape == (LEGEND_ROW_PX, 960, 3)
    assert narrow.shape[0] > LEGEND_ROW_PX and narrow.shape[1] == 200
    left = bgr(skeleton.SIDE_COLOURS["left"])
    low = LOW_CONF_BGR
    assert _count(narrow, left) == _count(wide, left) and _count(narrow, low) == _count(wide, low)


def test_each_keypoint_is_drawn_by_its_own_threshold() -> None:
    """With a contract's per-keypoint thresholds the strip (and the video, which draws through
    the same function) shows exactly the keypoints the analysis kept: a keypoint at 0.05 is
    kept where its threshold is 0.01 and dropped where it is 0.1."""
    images, uv, camera, conf = _frame()
    per = np.full(skeleton.N_POSE_KEYPOINTS, 0.01)
    per[skeleton.KEYPOINT_INDEX["l_knee"]] = 0.1
    thresholds = ConfidenceThresholds(tuple(per), "contract per keypoint")
    conf[skeleton.KEYPOINT_INDEX["l_knee"]] = 0.05
    conf[skeleton.KEYPOINT_INDEX["r_knee"]] = 0.05
    img = draw_frame_set(images, uv, camera, conf, thresholds=thresholds)
    assert _pixel(img, uv, "l_knee") == LOW_CONF_BGR
    assert _pixel(img, uv, "r_knee") == bgr(skeleton.SIDE_COLOURS["right"])
    # the single threshold a contract also carries would have hidden the right knee too
    assert _pixel(draw_frame_set(images, uv, camera, conf, thresholds=THRESHOLD), uv,
                  "r_knee") == LOW_CONF_BGR


def test_thresholds_round_trip_through_run_json() -> None:
    import json

    per = tuple(float(v) for v in np.linspace(0.001, 0.13, skeleton.N_POSE_KEYPOINTS))
    contract = {"conf_threshold_per_keypoint": ",".join(map(str, per)), "conf_threshold": "0.105"}
    resolved = ConfidenceThresholds.resolve(None, contract)
    assert resolved.per_keypoint == per and resolved.source == "contract per keypoint"
    record = json.loads(json.dumps(resolved.record()))
    assert ConfidenceThresholds.from_run(record) == resolved
    assert resolved.text() == "0.001–0.13"
    user = ConfidenceThresholds.resolve(0.2, contract)
    assert user.single == 0.2 and user.source == "user"
    assert ConfidenceThresholds.from_run(json.loads(json.dumps(user.record()))) == user
    assert ConfidenceThresholds.resolve(None, {"conf_threshold": "0.105"}).single == 0.105
    assert ConfidenceThresholds.resolve(None, {}).source == "default"
    assert ConfidenceThresholds.from_run({}).source == "unrecorded"


def test_a_record_from_before_the_ankle_had_its_name_is_read() -> None:
    """Sessions analysed 12-18 to 12-23 recorded per-keypoint thresholds under the old names
    (the ankle called ``*_heel``): the video of such a folder still draws them."""
    per = {name: 0.01 * (k + 1) for k, name in enumerate(skeleton.LEGACY_POSE_KEYPOINTS)}
    got = ConfidenceThresholds.from_run({"conf_threshold": 0.105,
                                         "conf_threshold_per_keypoint": per})
    assert got.per_keypoint == tuple(0.01 * (k + 1) for k in range(skeleton.N_POSE_KEYPOINTS))
    assert got.array[skeleton.KEYPOINT_INDEX["r_ankle"]] == per["r_heel"]
