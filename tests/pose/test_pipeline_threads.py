"""The threaded pose loop gives the numbers of one thread; the cheaper decoding stays close.

Known answers: the threaded ``estimate_track`` (decode threads, several model runs in flight,
small batches) must give bit for bit the trajectories of one thread with one batch size; the
per-camera pre-processing must give bit for bit the stacked image's resize; JPEG colour decoded
at half size must move the model input and the keypoints by no more than the stated tolerances.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from gaitlab.bags import images
from gaitlab.bags.read import SessionReader
from gaitlab.bags.sync import iter_frame_sets
from gaitlab.errors import BagError, GaitlabError
from gaitlab.pose.onnx import load_default_models
from gaitlab.pose.preprocess import preprocess_frame_set
from gaitlab.pose.stream import PoseTrack, estimate_track
from gaitlab.progress import Progress

TRACK_FIELDS = ("time_ns", "keypoints_walker_m", "conf", "uv_px", "camera_index")

# Half-size JPEG decoding against full size, shipped models, simulated compressed session.
# Measured (docs/measurements.md): 2D keypoints move by a median 0.02 px and at most 0.6 px
# (640 × 480 pixels), confidences by at most 0.007, 3D keypoints by a median 0.05 mm; the
# tolerances leave room for other sessions.
HALF_UV_MEDIAN_PX = 0.1
HALF_UV_MAX_PX = 2.0
HALF_CONF_MAX = 0.03
HALF_XYZ_MEDIAN_MM = 1.0
HALF_INPUT_MEAN_ABS = 0.003  # model input channel 0, gray in [0, 1]
HALF_INPUT_MAX_ABS = 0.05


@pytest.fixture(scope="module")
def compressed_session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 1 s ROS2 mcap bag with JPEG colour and compressedDepth depth (640×480)."""
    from gaitlab.simulate.scenario import Scenario
    from gaitlab.simulate.session import simulate_session

    out = tmp_path_factory.mktemp("compressed") / "visit"
    simulate_session(out, Scenario(duration_s=1.0, seed=5), fmt="mcap", compressed=True,
                     progress=False)
    return out


@pytest.fixture(scope="module")
def estimators() -> dict[int, Any]:
    """The shipped models with 1 and with 2 ONNX Runtime threads per run."""
    return {n: load_default_models(threads=n) for n in (1, 2)}


def _track(bag: Path, estimator: Any, *, decode_threads: int, batch_size: int,
           pose_workers: int, jpeg_half: bool = False, knees: str = "shank_depth") -> PoseTrack:
    with SessionReader(bag) as reader:
        stream = iter_frame_sets(reader, threads=decode_threads, gray=True, jpeg_half=jpeg_half)
        return estimate_track(stream, estimator, reader.rig, batch_size=batch_size,
                              pose_workers=pose_workers, knees=knees)


@pytest.mark.parametrize("kind", ["raw", "compressed"])
def test_threaded_pipeline_gives_the_trajectories_of_one_thread(
    kind: str, short_session: Path, compressed_session: Path, estimators: dict[int, Any]
) -> None:
    bag = short_session if kind == "raw" else compressed_session
    half = kind == "compressed"
    one = _track(bag, estimators[1], decode_threads=1, batch_size=16, pose_workers=1,
                 jpeg_half=half)
    assert len(one.time_ns) >= 25
    for decode, batch, workers, ort_threads in ((3, 5, 2, 1), (2, 4, 1, 2)):
        many = _track(bag, estimators[ort_threads], decode_threads=decode, batch_size=batch,
                      pose_workers=workers, jpeg_half=half)
        for name in TRACK_FIELDS:
            np.testing.assert_array_equal(
                getattr(many, name), getattr(one, name),
                err_msg=f"{name} with {decode} decode threads, batch {batch}, {workers} "
                f"workers × {ort_threads} ONNX Runtime threads",
            )
        assert many.timings_s["pose_loop"] > 0 and many.timings_s["pose_loop_cpu"] > 0


@pytest.fixture(scope="module")
def tall_session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 1.5 s ROS1 bag of a 1.95 m subject: the posture image holds much of the thighs."""
    from gaitlab.simulate.scenario import Scenario
    from gaitlab.simulate.session import simulate_session

    out = tmp_path_factory.mktemp("tall") / "tall.bag"
    simulate_session(out, Scenario(duration_s=1.5, seed=5, height_m=1.95), progress=False)
    return out


def test_knees_where_thigh_and_shank_meet_do_not_depend_on_the_threads(
    tall_session: Path, estimators: dict[int, Any]
) -> None:
    """``knees="leg_depth"``: the thighs fitted in the posture depth on the pose threads, put
    together in time order whatever the batches."""
    from gaitlab.pose.shank import KNEE_SOURCES

    one = _track(tall_session, estimators[1], decode_threads=1, batch_size=16, pose_workers=1,
                 knees="leg_depth")
    many = _track(tall_session, estimators[1], decode_threads=2, batch_size=5, pose_workers=2,
                  knees="leg_depth")
    for name in TRACK_FIELDS:
        np.testing.assert_array_equal(getattr(many, name), getattr(one, name), err_msg=name)
    assert one.knee_source is not None
    np.testing.assert_array_equal(many.knee_source, one.knee_source)
    # this subject's hips leave enough thigh in the posture image: knees meet the thighs
    assert (one.knee_source == KNEE_SOURCES.index("leg_depth")).any()


def _stacked_reference(pc: np.ndarray, pd: np.ndarray, gc: np.ndarray, gd: np.ndarray,
                       size: tuple[int, int]) -> np.ndarray:
    """docs/design.md's definition, literally: stack, resize (area for gray, nearest: depth)."""
    h, w = size
    gray = np.concatenate([cv2.cvtColor(pc, cv2.COLOR_RGB2GRAY), gc]).astype(np.float32) / 255
    depth = np.concatenate([pd, gd])
    out = np.empty((2, h, w), np.float32)
    out[0] = cv2.resize(gray, (w, h), interpolation=cv2.INTER_AREA)
    small = cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST).astype(np.float32)
    out[1] = np.clip(small / np.float32(10000.0), 0, 1)
    return out


@pytest.mark.parametrize("size", [(224, 128), (256, 160), (96, 64), (225, 128)])
def test_per_camera_preprocessing_is_the_stacked_resize(size: tuple[int, int]) -> None:
    rng = np.random.default_rng(size[0])
    pc = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    gc = rng.integers(0, 256, (480, 640), dtype=np.uint8)
    pd = rng.integers(0, 12000, (480, 640)).astype(np.uint16)
    gd = rng.integers(0, 12000, (480, 640)).astype(np.uint16)
    want = _stacked_reference(pc, pd, gc, gd, size)
    np.testing.assert_array_equal(preprocess_frame_set(pc, pd, gc, gd, size=size), want)
    slot = np.full((3, 2, *size), -1.0, np.float32)
    preprocess_frame_set(pc, pd, gc, gd, size=size, out=slot[1])
    np.testing.assert_array_equal(slot[1], want)
    assert np.all(slot[[0, 2]] == -1.0)  # only its slot was written


def test_half_size_jpeg_input_is_close_to_full_size() -> None:
    # a smooth scene with edges and noise, JPEG-compressed as the walker's cameras are
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:480, 0:640]
    base = 120 + 60 * np.sin(xx / 37.0) * np.cos(yy / 23.0) + 50 * ((xx - 320) ** 2 < 90**2)
    rgb = np.clip(base[..., None] + rng.normal(0, 6, (480, 640, 3)), 0, 255).astype(np.uint8)
    msg = _Compressed(format="rgb8; jpeg compressed bgr8", data=images.encode_jpeg(rgb))
    full = images.decode_compressed_color(msg, gray=True)
    half = images.decode_compressed_color(msg, gray=True, jpeg_half=True)
    assert full.shape == (480, 640) and half.shape == (240, 320)
    depth = np.full((480, 640), 2000, np.uint16)
    a = preprocess_frame_set(full, depth, full, depth)
    b = preprocess_frame_set(half, depth, half, depth)
    diff = np.abs(a[0] - b[0])
    assert diff.mean() < HALF_INPUT_MEAN_ABS and diff.max() < HALF_INPUT_MAX_ABS
    np.testing.assert_array_equal(a[1], b[1])  # depth untouched
    # half size applies to JPEG only: a PNG colour image keeps its size
    png = _Compressed(format="rgb8; png compressed bgr8",
                      data=cv2.imencode(".png", rgb[..., ::-1])[1].reshape(-1))
    assert images.decode_compressed_color(png, gray=True, jpeg_half=True).shape == (480, 640)


def test_half_size_jpeg_keypoints_within_tolerance(
    compressed_session: Path, estimators: dict[int, Any]
) -> None:
    full, half = (
        _track(compressed_session, estimators[1], decode_threads=1, batch_size=16,
               pose_workers=1, jpeg_half=h)
        for h in (False, True)
    )
    np.testing.assert_array_equal(full.time_ns, half.time_ns)
    uv = np.linalg.norm(full.uv_px - half.uv_px, axis=-1)[:, :17]  # the heels: not estimated
    assert np.median(uv) < HALF_UV_MEDIAN_PX and uv.max() < HALF_UV_MAX_PX
    assert np.abs(full.conf - half.conf).max() < HALF_CONF_MAX
    found = [np.isfinite(t.keypoints_walker_m).all(-1) for t in (full, half)]
    both = found[0] & found[1]
    mm = 1e3 * np.linalg.norm(full.keypoints_walker_m - half.keypoints_walker_m, axis=-1)[both]
    assert np.median(mm) < HALF_XYZ_MEDIAN_MM


@dataclass
class _Compressed:
    format: str
    data: np.ndarray


class _FailingEstimator:
    """Models that fail on their second batch."""

    def __init__(self, real: Any) -> None:
        self.real = real
        self.contract = real.contract
        self.calls = 0

    def observe(self, *args: Any) -> Any:
        self.calls += 1
        if self.calls == 2:
            raise RuntimeError("simulated ONNX Runtime failure")
        return self.real.observe(*args)

    def lift_observed(self, *args: Any, **kwargs: Any) -> Any:
        return self.real.lift_observed(*args, **kwargs)


def test_a_model_failure_stops_the_loop_with_one_error(
    short_session: Path, estimators: dict[int, Any]
) -> None:
    failing = _FailingEstimator(estimators[1])
    with SessionReader(short_session) as reader, pytest.raises(
        GaitlabError, match="pose estimation failed: simulated ONNX Runtime failure"
    ):
        estimate_track(iter_frame_sets(reader, gray=True), failing, reader.rig, batch_size=4,
                       pose_workers=2, knees="shank_depth")


def test_a_reader_failure_is_raised_as_it_was(
    short_session: Path, estimators: dict[int, Any]
) -> None:
    def broken(stream: Any) -> Any:
        yield from itertools.islice(stream, 10)
        raise BagError("s.bag is truncated or damaged: reading failed after its start (test)")

    with SessionReader(short_session) as reader, pytest.raises(BagError, match="truncated"):
        estimate_track(broken(iter_frame_sets(reader, gray=True)), estimators[1], reader.rig,
                       batch_size=4, pose_workers=2, knees="shank_depth")


def test_progress_reports_the_frame_sets_done(
    short_session: Path, estimators: dict[int, Any]
) -> None:
    reports: list[tuple[int, int | None]] = []
    with SessionReader(short_session) as reader:
        expected = reader.stream_count("posture_depth")
        with Progress(expected, label="t", enabled=False,
                      on_update=lambda d, t: reports.append((d, t))) as bar:
            track = estimate_track(iter_frame_sets(reader, gray=True), estimators[1], reader.rig,
                                   progress=bar, knees="shank_depth")
    assert reports[-1] == (len(track.time_ns), expected)
    assert [d for d, _ in reports] == sorted(d for d, _ in reports)
