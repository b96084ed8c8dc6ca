"""``analyze``: a recorded walker session in, the session folder out.

The chain (docs/design.md, "The stages"): read + synchronise the four streams → pre-process →
2D-Stage → depth at the keypoints → 3D-Stage → walker frame → temporal filter → gait events,
cycles and metrics → report. Frame sets stream through with bounded memory: images are decoded,
pre-processed and handed to the models in small batches, and only the keypoints (a few hundred
bytes a frame set) are kept, so a 30-minute session needs no more memory than a 30-second one.

Reading and decoding run in the caller's thread (OpenCV's decoders release the GIL), the models
in a second thread (ONNX Runtime releases it too), so the two overlap on a two-core machine.

Everything is written into a temporary folder beside the output and renamed at the end: an
interrupted run leaves the previous result (or nothing) in place, never half a session.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import platform
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from gaitlab import __version__, layout, skeleton
from gaitlab.analyze.config import DEFAULT_MIN_CYCLE_CONF, AnalyzeConfig
from gaitlab.analyze.overlay import FrameKeeper, write_strip
from gaitlab.errors import (
    BagError,
    GaitlabError,
    InputError,
    MetricsError,
    ModelError,
    OutputError,
)
from gaitlab.filters.smoothness import jitter_m_s2
from gaitlab.io.atomic import atomic_path, check_output_path, json_ready, output_claim
from gaitlab.pose.keypoints import TOP_EDGE_BAND_PX, TOP_EDGE_KEYPOINTS, at_the_top_edge
from gaitlab.pose.stream import PoseTrack, estimate_track
from gaitlab.pose.thresholds import ConfidenceThresholds
from gaitlab.progress import Progress

__all__ = [
    "AnalyzeResult",
    "PoseTrack",
    "analyze_session",
    "default_output_dir",
    "default_threads",
    "leave_out_missing_cameras",
    "model_hashes",
    "open_source",
]

log = logging.getLogger(__name__)

# the session folder's file names (their owner: gaitlab.layout)
TRAJECTORIES_FILE = layout.TRAJECTORIES
RAW_TRAJECTORIES_FILE = layout.RAW_TRAJECTORIES
KEYPOINTS_2D_FILE = layout.KEYPOINTS_2D
RUN_FILE = layout.RUN
OVERLAY_FILE = layout.OVERLAY
TRC_FILE = layout.TRC


# --- inputs ---------------------------------------------------------------------------------


def default_output_dir(session: Path | str, /) -> Path:
    """The session folder ``analyze`` writes by default: beside the input, named after it."""
    path = Path(session)
    name = path.name
    for suffix in (".bag", ".mcap", ".db3"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
    return path.parent / f"{name}.gaitlab"


def _sha256_of(path: Path) -> str:
    """SHA-256 of a file, or of a folder's files (names and contents, sorted)."""
    h = hashlib.sha256()
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    for f in files:
        if path.is_dir():
            h.update(str(f.relative_to(path)).encode() + b"\0")
        with f.open("rb") as fh:
            while chunk := fh.read(1 << 20):
                h.update(chunk)
    return h.hexdigest()


class _Beside:
    """A value computed on a daemon thread beside the analysis; :meth:`result` waits for it.

    Daemon: Ctrl-C does not wait for it. Its error, if any, is raised by :meth:`result`.
    """

    def __init__(self, function: Callable[..., Any], /, *args: Any) -> None:
        self._value: Any = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(
            target=self._run, args=(function, args), daemon=True, name="gaitlab-beside"
        )
        self._thread.start()

    def _run(self, function: Callable[..., Any], args: tuple[Any, ...]) -> None:
        try:
            self._value = function(*args)
        except BaseException as err:  # re-raised by result() in the caller's thread
            self._error = err

    def result(self) -> Any:
        """The value, once computed; the function's error, raised here."""
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value


def _model_dir(config: AnalyzeConfig) -> Path:
    if config.model_dir is not None:
        return Path(config.model_dir)
    from gaitlab.pose.onnx import DEFAULT_MODEL_DIR

    return Path(DEFAULT_MODEL_DIR)


def model_hashes(config: AnalyzeConfig | None = None, /) -> list[str]:
    """SHA-256 of the two model files a configuration uses (for provenance and resume)."""
    config = config or AnalyzeConfig()
    from gaitlab.pose.onnx import LIFT3D_FILE, POSE2D_FILE

    folder = _model_dir(config)
    out = []
    for name in (POSE2D_FILE, LIFT3D_FILE):
        path = folder / name
        if not path.is_file():
            raise GaitlabError(f"model file {path} does not exist")
        out.append(_sha256_of(path))
    return out


def _topic_names(config: AnalyzeConfig) -> Any:
    """TopicNames with the user's overrides (None fields are discovered)."""
    if not config.topics:
        return None
    from gaitlab.bags.topics import CameraTopics, TopicNames

    t = config.topics
    return TopicNames(
        posture=CameraTopics(t.get("posture_color"), t.get("posture_depth"), None, None),
        gait=CameraTopics(t.get("gait_color"), t.get("gait_depth"), None, None),
        odom=t.get("odom", "/odom"),
    )


def leave_out_missing_cameras(track: PoseTrack, cameras: Sequence[str], /) -> list[str]:
    """Drop, in place, what a camera missing from the session would have seen.

    With one camera only, the model still sees a (blank) image for the other: every keypoint
    that camera is meant to see (:data:`gaitlab.skeleton.CAMERA_KEYPOINTS`), and any keypoint
    the model placed in its image, becomes NaN in 3D and 2D with confidence 0 and camera -1.

    Parameters
    ----------
    track : PoseTrack
        Modified in place.
    cameras : sequence of str
        The cameras the session has (``skeleton.CAMERAS`` for both).

    Returns
    -------
    list of str
        The keypoints left out for all frame sets, in skeleton order (empty with both cameras).
    """
    missing = [c for c in skeleton.CAMERAS if c not in cameras]
    if not missing:
        return []
    meant = {k for c in missing for k in skeleton.CAMERA_KEYPOINTS[c]}
    left_out = [k for k in skeleton.KEYPOINTS if k in meant]
    drop = np.zeros(track.conf.shape, dtype=bool)
    drop[:, [skeleton.KEYPOINT_INDEX[k] for k in left_out]] = True
    for c in missing:
        drop |= track.camera_index == skeleton.CAMERAS.index(c)
    track.keypoints_walker_m = np.where(drop[..., None], np.nan, track.keypoints_walker_m)
    track.uv_px = np.where(drop[..., None], np.nan, track.uv_px)
    track.conf = np.where(drop, 0.0, track.conf)
    track.camera_index = np.where(drop, -1, track.camera_index).astype(np.int8)
    return left_out


def _single_camera_note(cameras: Sequence[str], left_out: Sequence[str], /) -> str | None:
    """The one-line warning (shown in the report) saying what a single-camera run leaves out."""
    missing = [c for c in skeleton.CAMERAS if c not in cameras]
    if not missing:
        return None
    return (
        f"single camera: only the {', '.join(cameras)} was recorded ({', '.join(missing)} "
        f"missing); the keypoints it would see are left out ({', '.join(left_out)}), and so "
        "is every metric that needs them"
    )


# --- filtering ------------------------------------------------------------------------------


def filter_track(
    time_s: np.ndarray, keypoints_m: np.ndarray, /, *, config: AnalyzeConfig
) -> tuple[np.ndarray, dict[str, float] | None]:
    """Apply the configured temporal filter to (n, 19, 3) trajectories; NaN gaps kept.

    The zero-phase low-pass (the default) is preceded by the toes' despike against their
    ankles (:mod:`gaitlab.filters.despike`): returns the filtered trajectories and, per toe,
    the share of frames it replaced (None with the causal One-Euro filter, which must not look
    ahead, and with ``filter="none"``).
    """
    from gaitlab import filters

    if config.filter == "none" or len(time_s) < 2:
        return keypoints_m.copy(), None
    if config.filter == "one_euro":
        return np.asarray(
            filters.one_euro(
                keypoints_m,
                time_s=time_s,
                min_cutoff_hz=config.one_euro_min_cutoff_hz,
                beta=config.one_euro_beta,
                d_cutoff_hz=config.one_euro_d_cutoff_hz,
            )
        ), None
    from gaitlab.filters.despike import despike_segments

    despiked, replaced = despike_segments(time_s, keypoints_m)
    return np.asarray(
        filters.lowpass(
            despiked,
            time_s=time_s,
            cutoff_hz=config.cutoff_hz,
            order=config.filter_order,
            max_gap_s=config.max_gap_s,
        )
    ), replaced


def fit_segments(
    keypoints_m: np.ndarray, /, *, config: AnalyzeConfig, warnings: list[str]
) -> tuple[np.ndarray, Any]:
    """Fit the knees to the session's constant thigh and shank lengths, when asked and possible.

    Returns the fitted trajectories and the :class:`~gaitlab.filters.segments.SegmentLengths`
    used (None, with the trajectories unchanged, when off or too few legs were found).
    """
    from gaitlab.filters.segments import (
        MIN_FRAMES_FOR_LENGTHS,
        estimate_segment_lengths,
        fit_segment_lengths,
    )

    if not config.segment_fit:
        return keypoints_m, None
    lengths = estimate_segment_lengths(keypoints_m)
    if lengths is None:
        warnings.append(
            f"knees not fitted to constant bone lengths: fewer than {MIN_FRAMES_FOR_LENGTHS} "
            "frames show a hip, knee and ankle together"
        )
        return keypoints_m, None
    return fit_segment_lengths(keypoints_m, lengths), lengths


# --- writing --------------------------------------------------------------------------------


def _keypoints_2d_table(time_s: np.ndarray, track: PoseTrack) -> pd.DataFrame:
    """``time_s`` then ``{camera}_{kp}_u/_v/_visible`` for both cameras (NaN where not found)."""
    cols: dict[str, np.ndarray] = {"time_s": time_s}
    for cam_i, cam in enumerate(skeleton.CAMERAS):
        for k, name in enumerate(skeleton.KEYPOINTS):
            here = track.camera_index[:, k] == cam_i
            cols[f"{cam}_{name}_u"] = np.where(here, track.uv_px[:, k, 0], np.nan)
            cols[f"{cam}_{name}_v"] = np.where(here, track.uv_px[:, k, 1], np.nan)
            cols[f"{cam}_{name}_visible"] = here.astype(np.int8)
    return pd.DataFrame(cols)


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"gaitlab": __version__, "python": platform.python_version()}
    for pkg in ("numpy", "scipy", "pandas", "onnxruntime", "opencv-python-headless", "rosbags"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


@dataclass
class AnalyzeResult:
    """What ``analyze`` wrote: the folder, the run record and the warnings."""

    out_dir: Path
    run: dict[str, Any]
    warnings: list[str]

    @property
    def n_frame_sets(self) -> int:
        """Frame sets analysed."""
        return int(self.run["frame_sets"]["analysed"])


def resolve_min_cycle_conf(config: AnalyzeConfig, estimator: Any, /) -> float:
    """The mean confidence a cycle's keypoints must reach.

    The user's, else the 2D model's contract's ``min_cycle_conf``, else
    :data:`DEFAULT_MIN_CYCLE_CONF`.

    (The keypoints' own thresholds are :class:`gaitlab.pose.thresholds.ConfidenceThresholds`,
    resolved by the estimator.)
    """
    if config.min_cycle_conf is not None:
        return float(config.min_cycle_conf)
    recommended = estimator.contract.pose2d.extra.get("min_cycle_conf")
    if recommended is None:
        return DEFAULT_MIN_CYCLE_CONF
    try:
        value = float(recommended)
    except ValueError as err:
        raise ModelError(
            f"model contract has a min_cycle_conf that is not a number: {recommended!r}"
        ) from err
    if not 0.0 <= value <= 1.0:
        raise ModelError(f"model contract's min_cycle_conf {value} is outside [0, 1]")
    return value


def default_threads(config: AnalyzeConfig) -> tuple[int, int, int]:
    """(ONNX Runtime threads per run, decode threads, pose workers).

    Measured on 2 cores (benchmarks/bench_analyze.py, docs/measurements.md): one intra-op
    thread per run and one run per core in flight cost less CPU per frame set than two
    intra-op threads on one run — the 2D-Stage is too small to split well, and the cores are
    shared with decoding — and decoding in one thread per core (up to 4) keeps the models fed
    on compressed bags; raw bags are not decoded in threads at all (:meth:`_BagSource.frame_sets`).
    """
    from gaitlab.timing import available_cores

    cores = available_cores()
    infer = config.threads or 1
    decode = config.decode_threads or min(cores, 4)
    workers = config.pose_workers or max(1, cores // infer)
    return infer, decode, workers


def analyze_session(
    session: Path | str,
    out_dir: Path | str | None = None,
    /,
    *,
    config: AnalyzeConfig | None = None,
    overwrite: bool = False,
    progress: bool = True,
    metadata: dict[str, Any] | None = None,
    on_frames: Callable[[int, int | None], None] | None = None,
    keep_partial: Path | str | None = None,
) -> AnalyzeResult:
    """Analyse one recorded session and write its session folder.

    Parameters
    ----------
    session : Path
        A ROS1 ``.bag``, a ROS2 bag folder (sqlite3 or mcap), or a Smart Walker Database trial
        folder (depth only).
    out_dir : Path, optional
        The session folder; default :func:`default_output_dir`.
    config : AnalyzeConfig
        Topics, calibration, models, filter, threads …
    overwrite : bool
        Replace an existing session folder (only once the new one is complete).
    progress : bool
        Show a progress bar on stderr (frame sets/s and ETA).
    metadata : dict, optional
        Session metadata for the report and the batch index: ``patient_id``, ``session_date``,
        ``protocol`` (dict), ``notes``.
    on_frames : callable, optional
        Called as ``on_frames(done, expected)`` with the frame sets read so far and the number
        expected (None when unknown), every half second and once at the end of the pose
        stages: how ``gaitlab batch`` follows a session run in another process.
    keep_partial : Path, optional
        Where the session folder's tables go when writing it fails part-way (a full disk, a
        report that cannot be rendered): how ``gaitlab batch`` keeps a failed session's
        outputs apart. By default they are removed.

    Returns
    -------
    AnalyzeResult

    Raises
    ------
    GaitlabError
        With a one-line message: an unreadable input, a missing calibration or model, an
        existing output without ``overwrite``, or a session in which nobody was seen.

    Notes
    -----
    The steps, each a function below: check the input and the output folder
    (:func:`_check_paths`); claim the output folder, refusing a second run writing it
    (:func:`_one_writer`); load the models and resolve the thresholds (:func:`_load_models`);
    stream the session through the pose stages (:func:`_read_session`); check that somebody was
    seen and filter the trajectories (:func:`_trajectories`); the gait metrics
    (:func:`_gait_metrics`); the run record (:func:`_run_record`); write the session folder with
    its report (:func:`_write_session_folder`).
    """
    config = config or AnalyzeConfig()
    session = Path(session)
    out = _check_paths(session, out_dir, config, overwrite=overwrite)
    with _one_writer(out):
        return _analyze(session, out, config, progress=progress, metadata=metadata,
                        on_frames=on_frames, keep_partial=keep_partial)


@contextlib.contextmanager
def _one_writer(out: Path, /) -> Iterator[None]:
    """Be the only run writing ``out`` (:func:`~gaitlab.io.atomic.output_claim`), or refuse.

    Raises
    ------
    OutputError
        When another run (another process) writes it, or the claim cannot be created.
    """
    stack = contextlib.ExitStack()
    try:
        held = stack.enter_context(output_claim(out, wait=False))
    except OSError as err:
        raise OutputError(f"cannot write output {out}: {err.strerror or err}") from err
    with stack:
        if not held:
            raise OutputError(
                f"another gaitlab run is writing {out}: wait for it to end, or choose another "
                "--out"
            )
        yield


def _analyze(
    session: Path,
    out: Path,
    config: AnalyzeConfig,
    /,
    *,
    progress: bool,
    metadata: dict[str, Any] | None,
    on_frames: Callable[[int, int | None], None] | None,
    keep_partial: Path | str | None,
) -> AnalyzeResult:
    """:func:`analyze_session`'s steps, once ``out`` is checked and claimed."""
    if config.video:  # say so now, not after the whole analysis
        from gaitlab.analyze.video import require_av

        require_av()
    t_start = time.perf_counter()
    models = _load_models(config)
    input_sha = _Beside(_sha256_of, session)  # hashed while the pose loop runs (2 s for 1.8 GB)
    reading = _read_session(session, config, models, progress=progress, on_frames=on_frames)
    warnings = list(reading.warnings)  # run.json's list: every later step appends to it
    timings = reading.timings
    traj = _trajectories(
        session.name, reading.track, config=config, models=models, warnings=warnings,
        timings=timings, rig=reading.rig,
    )
    metrics = _gait_metrics(
        session.name, traj, reading.odometry, config=config, models=models,
        warnings=warnings, timings=timings,
    )
    run = _run_record(
        session, config, models, reading, traj, metrics, input_sha=input_sha.result(),
        metadata=metadata, warnings=warnings,
    )
    _write_session_folder(
        out, run, config, models, reading, traj, metrics, timings=timings, t_start=t_start,
        progress=progress, keep_partial=keep_partial,
    )
    for w in warnings:
        if w not in metrics.warnings:  # the metrics engine logged its own
            log.warning("%s: %s", session.name, w)
    return AnalyzeResult(out_dir=out, run=run, warnings=warnings)


def _check_paths(
    session: Path, out_dir: Path | str | None, config: AnalyzeConfig, /, *, overwrite: bool
) -> Path:
    """The session folder to write; the input must exist and the output be writable.

    The folder must not be, hold or lie inside the recording or a file the analysis reads,
    and ``overwrite`` replaces only a folder gaitlab wrote
    (:func:`gaitlab.io.atomic.check_output_path`).
    """
    if not session.exists():
        raise InputError(f"session {session} does not exist")
    out = Path(out_dir) if out_dir is not None else default_output_dir(session)
    named = (config.posture_from_gait, config.profile, config.norms, config.model_dir)
    inputs = [session, *(Path(p) for p in config.calibration), *(Path(p) for p in named if p)]
    check_output_path(
        out, overwrite=overwrite, what="output folder", folder=True,
        inputs=[p for p in inputs if p.exists()],
    )
    return out


@dataclass
class _Models:
    """The pose models of a run, their files' hashes, the thresholds and threads in use."""

    estimator: Any
    folder: Path
    sha256: list[str]
    thresholds: ConfidenceThresholds
    min_cycle_conf: float
    inference_threads: int
    decode_threads: int
    pose_workers: int


def _load_models(config: AnalyzeConfig, /) -> _Models:
    """Open both models; the thresholds are the user's, else the models' recommendation."""
    from gaitlab.pose.onnx import PoseEstimator

    infer_threads, decode_threads, pose_workers = default_threads(config)
    folder = _model_dir(config)
    estimator = PoseEstimator(folder, threads=infer_threads, batch_size=config.batch_size,
                              conf_threshold=config.conf_threshold)
    min_cycle_conf = resolve_min_cycle_conf(config, estimator)
    return _Models(
        estimator=estimator,
        folder=folder,
        sha256=model_hashes(config),
        thresholds=estimator.thresholds,
        min_cycle_conf=min_cycle_conf,
        inference_threads=infer_threads,
        decode_threads=decode_threads,
        pose_workers=pose_workers,
    )


@dataclass
class _Reading:
    """What streaming a session through the pose stages gave."""

    track: PoseTrack
    cameras: tuple[str, ...]  # the cameras the session has
    keypoints_left_out: list[str]  # those a missing camera would have seen
    kept: list[tuple[int, Any]]  # frame sets kept for overlay.png
    sync_stats: dict[str, Any]
    odometry: pd.DataFrame | None
    describe: dict[str, Any]
    warnings: list[str]
    timings: dict[str, float]
    rig_check: dict[str, Any] | None = None  # gaitlab.floor.rig_self_check's record
    recording: dict[str, Any] | None = None  # how much of a cut-short bag was recovered
    decode_threads: int | None = None  # the threads that decoded the images, when the source says
    rig: Any = None  # the session's Rig, as the pose stages used it


def _rig_check(source: Any, config: AnalyzeConfig, /) -> tuple[dict[str, Any] | None, list[str]]:
    """The rig self-check of a bag (:func:`gaitlab.floor.rig_self_check`); none for other inputs."""
    reader = getattr(source, "reader", None)
    if reader is None or not config.rig_check:
        return None, []
    from gaitlab.floor import rig_self_check

    return rig_self_check(
        reader, height_tolerance_m=config.rig_check_height_m,
        angle_tolerance_deg=config.rig_check_angle_deg,
    )


def _read_session(
    session: Path,
    config: AnalyzeConfig,
    models: _Models,
    /,
    *,
    progress: bool,
    on_frames: Callable[[int, int | None], None] | None = None,
) -> _Reading:
    """Open the session, run the pose stages over its frame sets, and close it."""
    t0 = time.perf_counter()
    source = open_source(session, config)
    timings: dict[str, float] = {"open": time.perf_counter() - t0}
    try:
        t0 = time.perf_counter()
        rig_check, check_warnings = _rig_check(source, config)
        timings["rig_check"] = time.perf_counter() - t0
        stream = source.frame_sets(
            decode_threads=models.decode_threads,
            model_size_hw=models.estimator.contract.input_size_hw,
        )
        keeper = FrameKeeper(
            stream, count=config.overlay_frames, expected=source.expected_frame_sets
        )
        with Progress(
            source.expected_frame_sets, label=f"analyzing {session.name}", unit="frame sets",
            enabled=progress, on_update=on_frames,
        ) as bar:
            track = estimate_track(
                keeper,
                models.estimator,
                source.rig,
                batch_size=config.batch_size,
                pose_workers=models.pose_workers,
                progress=bar,
                knees=config.knees,
            )
        cameras = tuple(source.cameras)
        left_out = leave_out_missing_cameras(track, cameras)
        note = _single_camera_note(cameras, left_out)
        reading = _Reading(
            track=track,
            cameras=cameras,
            keypoints_left_out=left_out,
            kept=keeper.kept,
            rig=source.rig,
            decode_threads=getattr(source, "decode_threads_used", None),
            sync_stats=source.sync_stats(stream),
            odometry=source.odometry(),
            describe=source.describe(),
            warnings=[*source.warnings, *check_warnings, *([note] if note else [])],
            timings=timings,
            rig_check=rig_check,
            recording=getattr(getattr(source, "reader", None), "recovery", None),
        )
    finally:
        # The decoding threads end before the exception (an error, Ctrl-C) goes on: a thread
        # still inside a decoder at interpreter exit aborts the process.
        if "stream" in locals():
            stream.close()
        source.close()
    timings.update(track.timings_s)
    return reading


@dataclass
class _Trajectories:
    """The session's trajectories, raw and filtered, on the time base of its first frame set."""

    origin_ns: int
    time_s: np.ndarray
    found: np.ndarray  # (n, 19) bool: a 3D estimate above the confidence threshold
    empty_frames: int
    filtered: np.ndarray
    segment_lengths: Any  # SegmentLengths the knees were fitted to, or None
    despiked: dict[str, float] | None  # per toe, the share of frames replaced (None: not run)
    unseen: np.ndarray  # (n, 19) bool: positions that are unseen estimates (_mark_unseen)
    feet_off_2d_px: dict[str, float]  # per foot keypoint, the median reprojection distance
    raw_table: pd.DataFrame
    table: pd.DataFrame


def _trajectories(
    name: str,
    track: PoseTrack,
    /,
    *,
    config: AnalyzeConfig,
    models: _Models,
    warnings: list[str],
    timings: dict[str, float],
    rig: Any = None,
) -> _Trajectories:
    """Check that somebody was seen, then filter the trajectories (NaN gaps kept).

    With the session's ``rig``, also how far the 3D feet lie from their 2D points
    (:func:`feet_off_their_2d_px`), with a warning where a foot is off them.
    """
    n = len(track.time_ns)
    if n == 0:
        raise BagError(f"{name}: no synchronised frame set could be formed")
    found = np.isfinite(track.keypoints_walker_m).all(axis=2)
    if not found.any():
        raise BagError(
            f"{name}: nobody was detected in any of its {n} frame sets "
            f"(confidence below {models.thresholds.text()})"
        )
    empty_frames = int((~found.any(axis=1)).sum())
    if empty_frames:
        warnings.append(
            f"{empty_frames} of {n} frame sets had no keypoint above the confidence threshold "
            "(nobody in view, or a poor view); they are gaps in the trajectories"
        )
    origin_ns = int(track.time_ns[0])
    time_s = (track.time_ns - origin_ns) * 1e-9
    t0 = time.perf_counter()
    filtered, replaced = filter_track(time_s, track.keypoints_walker_m, config=config)
    filtered, lengths = fit_segments(filtered, config=config, warnings=warnings)
    timings["filter"] = time.perf_counter() - t0
    conf = _mark_unseen(track)
    unseen = (conf == skeleton.UNSEEN_CONF) & found
    _warn_unseen(unseen, warnings=warnings)
    feet_px = feet_off_their_2d_px(track, rig) if rig is not None else {}
    _warn_feet_off(feet_px, warnings=warnings)
    conf_f = np.where(np.isfinite(filtered).all(axis=2), conf, 0.0)
    return _Trajectories(
        origin_ns=origin_ns,
        time_s=time_s,
        found=found,
        empty_frames=empty_frames,
        filtered=filtered,
        segment_lengths=lengths,
        despiked=replaced,
        unseen=unseen,
        feet_off_2d_px=feet_px,
        raw_table=skeleton.keypoints_to_table(time_s, track.keypoints_walker_m, conf=conf),
        table=skeleton.keypoints_to_table(time_s, filtered, conf=conf_f),
    )


def _mark_unseen(track: PoseTrack, /) -> np.ndarray:
    """The track's confidences, :data:`gaitlab.skeleton.UNSEEN_CONF` where a keypoint is unseen.

    Unseen: a gait-camera ankle at the image's top edge (:func:`gaitlab.pose.keypoints.
    at_the_top_edge`), whose 3D-Stage position the events keep and the angles leave out.
    """
    k = skeleton.N_POSE_KEYPOINTS
    unseen = np.zeros(track.conf.shape, dtype=bool)
    unseen[:, :k] = at_the_top_edge(track.uv_px[:, :k], track.camera_index[:, :k])
    unseen &= np.isfinite(track.keypoints_walker_m).all(axis=2)
    return np.asarray(np.where(unseen, skeleton.UNSEEN_CONF, track.conf))


UNSEEN_WARNING_FRACTION: float = 0.01
"""Share of the frame sets with an ankle beyond the gait image's top edge from which analyze
warns (a tall subject, or a mounting too steep for the subject)."""


def _warn_unseen(unseen: np.ndarray, /, *, warnings: list[str]) -> None:
    """A warning per ankle at the gait image's top edge in more than a few frame sets."""
    for side in skeleton.SIDES:
        share = float(unseen[:, skeleton.KEYPOINT_INDEX[skeleton.SIDE_PREFIX[side] + "ankle"]]
                      .mean())
        if share >= UNSEEN_WARNING_FRACTION:
            warnings.append(
                f"the {side} ankle is at the top edge of the gait camera's image in "
                f"{100 * share:.0f} % of the frame sets (beyond it in swing: a tall subject or a "
                "steep mounting); the knee and ankle angles leave those frame sets out"
            )


FEET_OFF_2D_PX: float = 25.0
"""Median distance in the gait camera's image, px (640×480), between a foot keypoint's 3D
position projected back and the 2D-Stage's point it was lifted from, beyond which the 3D foot
is not what the camera saw. Held-out sessions stay within 2–15 px; with a short subject's hips
on the posture image's bottom edge the 3D-Stage moves a foot 15–23 cm while its 2D points are
right, 40–67 px (docs/measurements.md, "A second validation split, and feet off their 2D
points")."""


def feet_off_their_2d_px(track: PoseTrack, rig: Any, /) -> dict[str, float]:
    """Per ankle and toe, the median reprojection distance of its 3D position, gait camera px.

    Over the frame sets where the keypoint has a 3D position in front of the gait camera and
    was found in its image; NaN where there is none.
    """
    out: dict[str, float] = {}
    for name in ("l_ankle", "l_toe", "r_ankle", "r_toe"):
        j = skeleton.KEYPOINT_INDEX[name]
        seen = (track.camera_index[:, j] == 1) & np.isfinite(track.keypoints_walker_m[:, j]).all(
            axis=1) & np.isfinite(track.uv_px[:, j]).all(axis=1)
        if not seen.any():
            out[name] = float("nan")
            continue
        uv = rig.gait.project_walker(track.keypoints_walker_m[seen, j])
        off = np.linalg.norm(uv - track.uv_px[seen, j], axis=1)
        off = off[np.isfinite(off)]  # a 3D point behind the camera projects nowhere
        out[name] = float(np.median(off)) if off.size else float("nan")
    return out


def _warn_feet_off(feet_px: dict[str, float], /, *, warnings: list[str]) -> None:
    """A warning per side whose ankle or toe lies off its 2D points (:data:`FEET_OFF_2D_PX`)."""
    for side in skeleton.SIDES:
        p = skeleton.SIDE_PREFIX[side]
        values = np.array([feet_px.get(p + k, np.nan) for k in ("ankle", "toe")], dtype=float)
        if not np.isfinite(values).any():
            continue
        worst = float(np.nanmax(values))
        if worst > FEET_OFF_2D_PX:
            warnings.append(
                f"the {side} foot's 3D position lies {worst:.0f} px (median) from the points the "
                "gait camera saw it at: the step lengths, their symmetry index and the ankle "
                "angle of that side are not reliable"
            )


@dataclass
class _Metrics:
    """The gait metrics (or what could be computed), the error that stopped them, their warnings."""

    gait: Any  # GaitResult or None
    error: str | None
    warnings: list[str]


def odometry_table(odometry: pd.DataFrame | None, origin_ns: int, /) -> pd.DataFrame | None:
    """The bag's odometry on the trajectories' time base, as the metrics engine takes it.

    From :func:`gaitlab.bags.odometry.read_odometry` to :func:`gaitlab.gait.compute_gait`.
    """
    if odometry is None:
        return None
    return pd.DataFrame(
        {
            "time_s": (odometry["stamp_ns"].to_numpy() - origin_ns) * 1e-9,
            "linear_x_m_s": odometry["linear_x_m_s"].to_numpy(),
            "linear_y_m_s": odometry["linear_y_m_s"].to_numpy(),
            "angular_z_rad_s": odometry["angular_z_rad_s"].to_numpy(),
        }
    )


def session_gait(
    table: pd.DataFrame,
    odometry: pd.DataFrame | None,
    /,
    *,
    config: AnalyzeConfig,
    min_cycle_conf: float,
    source: str = "trajectories",
) -> Any:
    """The metrics engine as analyze runs it on a session's filtered trajectories.

    Parameters
    ----------
    table : DataFrame
        Filtered trajectories (:func:`gaitlab.skeleton.keypoints_to_table`), walker frame.
    odometry : DataFrame or None
        From :func:`odometry_table`.
    config : AnalyzeConfig
        Its event method, heel-strike correction and gap length.
    min_cycle_conf : float
        The mean confidence below which a cycle is invalid (the model's recommendation).

    Returns
    -------
    GaitResult
        :func:`gaitlab.gait.compute_gait`'s result; raises its ``MetricsError``.
    """
    from gaitlab.gait import compute_gait
    from gaitlab.gait.api import METRICS_MAX_GAP_S
    from gaitlab.gait.cycles import ValidityOptions
    from gaitlab.gait.events import event_options_for

    return compute_gait(
        table,
        odometry=odometry,
        event_options=event_options_for(config.event_method, hs_correction=config.hs_correction),
        validity=ValidityOptions(min_mean_conf=min_cycle_conf),
        max_gap_s=max(config.max_gap_s, METRICS_MAX_GAP_S),
        source=source,
    )


def _gait_metrics(
    name: str,
    traj: _Trajectories,
    odometry: pd.DataFrame | None,
    /,
    *,
    config: AnalyzeConfig,
    models: _Models,
    warnings: list[str],
    timings: dict[str, float],
) -> _Metrics:
    """Events, cycles and metrics of the filtered trajectories (with the walker's odometry)."""
    t0 = time.perf_counter()
    gait = None
    error = None
    try:
        gait = session_gait(
            traj.table,
            odometry_table(odometry, traj.origin_ns),
            config=config,
            min_cycle_conf=models.min_cycle_conf,
            source=name,
        )
    except MetricsError as err:
        error = str(err)
        gait = getattr(err, "partial", None)
        warnings.append(f"gait metrics: {err}")
    timings["metrics"] = time.perf_counter() - t0
    gait_warnings: list[str] = []
    if gait is not None:
        gait_warnings = [str(w) for w in gait.warnings]  # the metrics engine logged them
        warnings.extend(gait_warnings)
    return _Metrics(gait=gait, error=error, warnings=gait_warnings)


def _run_record(
    session: Path,
    config: AnalyzeConfig,
    models: _Models,
    reading: _Reading,
    traj: _Trajectories,
    metrics: _Metrics,
    /,
    *,
    input_sha: str,
    metadata: dict[str, Any] | None,
    warnings: list[str],
) -> dict[str, Any]:
    """``run.json`` (docs/contracts.md) without its timings, which come as it is written."""
    from gaitlab.report.quality import keypoint_group_quality

    track, time_s = reading.track, traj.time_s
    n = len(time_s)
    meta = dict(metadata or {})
    return {
        "gaitlab_version": __version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "command": "analyze",
        "session": {
            "path": str(session),
            "name": session.name,
            "patient_id": meta.get("patient_id"),
            "session_date": meta.get("session_date"),
            "protocol": meta.get("protocol"),
            "notes": meta.get("notes"),
            "duration_s": float(time_s[-1]) if n > 1 else 0.0,
        },
        "input_sha256": input_sha,
        "input": reading.describe,
        "cameras_used": list(reading.cameras),
        "keypoints_left_out": list(reading.keypoints_left_out),
        "rig_check": reading.rig_check,
        "recording": _recording_record(reading.recording, traj.origin_ns),
        "time_origin_ns": traj.origin_ns,
        "frames": {"trajectories": skeleton.WALKER_FRAME, "model_output": "posture_camera"},
        "units": {"position": "m", "time": "s"},
        "models": _models_record(models.estimator, models.folder, models.sha256),
        "config": config.to_dict(),
        "config_fingerprint": config.fingerprint(),
        "threads": {
            "inference": models.inference_threads,
            "decode": reading.decode_threads or models.decode_threads,
            "pose_workers": models.pose_workers,
        },
        "filter": _filter_record(config),
        "segment_lengths": _segment_record(traj.segment_lengths),
        "toe_despike": _despike_record(traj.despiked),
        "feet_off_their_2d_px": {"limit_px": FEET_OFF_2D_PX, "median": traj.feet_off_2d_px},
        "unseen_at_the_top_edge": {
            "band_px": TOP_EDGE_BAND_PX,
            "fraction": {skeleton.KEYPOINTS[j]: float(traj.unseen[:, j].mean())
                         for j in TOP_EDGE_KEYPOINTS},
        },
        "knees": _knees_record(config, track),
        "event_method": config.event_method,
        "hs_correction": config.hs_correction,
        **models.thresholds.record(),
        "min_cycle_conf": models.min_cycle_conf,
        "frame_sets": {
            "analysed": n,
            "with_nobody": traj.empty_frames,
            **reading.sync_stats,
        },
        "mean_conf": float(np.mean(track.conf[:, : skeleton.N_POSE_KEYPOINTS])),
        **keypoint_group_quality(track.conf, traj.found),
        "keypoints_found_fraction": float(traj.found[:, : skeleton.N_POSE_KEYPOINTS].mean()),
        "jitter_m_s2": {
            "raw": jitter_m_s2(time_s, track.keypoints_walker_m),
            "filtered": jitter_m_s2(time_s, traj.filtered),
        },
        "odometry": reading.odometry is not None,
        "metrics_error": metrics.error,
        "versions": _versions(),
        "warnings": warnings,
    }


def _knees_record(config: AnalyzeConfig, track: PoseTrack, /) -> dict[str, Any]:
    """``run.json``'s ``knees``: how the knees were obtained, per side (docs/contracts.md)."""
    from gaitlab.pose.shank import KNEE_SOURCES

    out: dict[str, Any] = {"method": config.knees, "shank_m": dict(track.shank_m)}
    if track.knee_source is not None and len(track.knee_source):
        fractions = {}
        for s, side in enumerate(skeleton.SIDES):
            knee_index = skeleton.KEYPOINT_INDEX[skeleton.SIDE_PREFIX[side] + "knee"]
            knee = track.keypoints_walker_m[:, knee_index]
            # a knee left out afterwards (its camera missing from the session) is none
            source = np.where(np.isfinite(knee).all(axis=1), track.knee_source[:, s], 0)
            fractions[side] = {name: float(np.mean(source == code))
                               for code, name in enumerate(KNEE_SOURCES)}
        out["source_fraction"] = fractions
    return out


def _recording_record(recovery: dict[str, Any] | None, origin_ns: int, /) -> dict[str, Any]:
    """``run.json``'s ``recording``: complete, or how much of a cut-short bag was recovered."""
    if recovery is None:
        return {"complete": True}
    end_ns = recovery.get("last_record_ns")
    return {
        "complete": bool(recovery.get("file_complete", False)),
        **recovery,
        "ends_at_s": (int(end_ns) - origin_ns) * 1e-9 if end_ns is not None else None,
    }


def _write_session_folder(
    out: Path,
    run: dict[str, Any],
    config: AnalyzeConfig,
    models: _Models,
    reading: _Reading,
    traj: _Trajectories,
    metrics: _Metrics,
    /,
    *,
    timings: dict[str, float],
    t_start: float,
    progress: bool = False,
    keep_partial: Path | str | None = None,
) -> None:
    """Write the tables, overlay, run.json and report into a temporary folder, then rename it.

    ``run.json`` is written twice: first without the report's timing (the report reads it),
    then complete. When writing fails, what was written goes to ``keep_partial`` (if given).
    """
    gait = metrics.gait
    with atomic_path(out, directory=True, failed_to=keep_partial) as tmp:
        t0 = time.perf_counter()
        traj.table.to_csv(tmp / TRAJECTORIES_FILE, index=False, float_format="%.6f")
        traj.raw_table.to_csv(tmp / RAW_TRAJECTORIES_FILE, index=False, float_format="%.6f")
        _keypoints_2d_table(traj.time_s, reading.track).to_csv(
            tmp / KEYPOINTS_2D_FILE, index=False, float_format="%.3f"
        )
        if gait is not None:
            gait.write(tmp, overwrite=True)
        if config.export_trc:
            from gaitlab.mocap.trc import write_trc

            write_trc(tmp / TRC_FILE, traj.time_s, traj.filtered, resample=True, overwrite=True)
        if reading.kept:
            write_strip(
                tmp / OVERLAY_FILE, reading.kept, reading.track,
                thresholds=models.thresholds,
            )
        timings["write_tables"] = time.perf_counter() - t0
        run["timings_s"] = {k: round(v, 4) for k, v in timings.items()}
        (tmp / RUN_FILE).write_text(json.dumps(json_ready(run), indent=2) + "\n", "utf-8")
        if config.video:  # re-reads the recording, drawing what was just written (and run.json)
            from gaitlab.analyze.video import write_overlay_video

            t0 = time.perf_counter()
            write_overlay_video(tmp, recording=run["session"]["path"], language=config.language,
                                progress=progress)
            timings["video"] = time.perf_counter() - t0
        if config.report_formats and gait is not None:
            from gaitlab.report import write_report

            t0 = time.perf_counter()
            write_report(
                tmp, norms=config.norms, formats=config.report_formats, overwrite=True,
                language=config.language,
            )
            timings["report"] = time.perf_counter() - t0
        elif config.report_formats:
            run["warnings"].append("no report: the gait metrics could not be computed")
        timings["total"] = time.perf_counter() - t_start
        run["timings_s"] = {k: round(v, 4) for k, v in timings.items()}
        n = run["frame_sets"]["analysed"]
        run["throughput_frame_sets_s"] = n / timings["total"] if timings["total"] > 0 else None
        (tmp / RUN_FILE).write_text(json.dumps(json_ready(run), indent=2) + "\n", "utf-8")



def _models_record(estimator: Any, model_dir: Path, hashes: list[str]) -> list[dict[str, Any]]:
    from gaitlab.pose.onnx import LIFT3D_FILE, POSE2D_FILE

    contracts = estimator.contract.to_dict()
    out = []
    for key, name, sha in (("pose2d", POSE2D_FILE, hashes[0]), ("lift3d", LIFT3D_FILE, hashes[1])):
        c = contracts[key]
        out.append(
            {
                "name": name,
                "path": str(model_dir / name),
                "sha256": sha,
                "version": c.get("version"),
                "training_data": c.get("training_data"),
                "contract": c,
            }
        )
    # how the 3D-Stage saw the recording: frame by frame, or windows of frame sets
    out[1]["window_frames"] = int(estimator.window_frames)
    out[1]["window_interval_s"] = estimator.interval_s
    return out


def _filter_record(config: AnalyzeConfig) -> dict[str, Any]:
    if config.filter == "lowpass":
        return {
            "name": "butterworth_zero_phase",
            "cutoff_hz": config.cutoff_hz,
            "order": config.filter_order,
            "max_gap_s": config.max_gap_s,
        }
    if config.filter == "one_euro":
        return {
            "name": "one_euro",
            "min_cutoff_hz": config.one_euro_min_cutoff_hz,
            "beta": config.one_euro_beta,
            "d_cutoff_hz": config.one_euro_d_cutoff_hz,
            "reference": "Casiez, Roussel & Vogel 2012",
        }
    return {"name": "none"}


def _despike_record(replaced: dict[str, float] | None) -> dict[str, Any] | None:
    if replaced is None:
        return None
    from gaitlab.filters import despike

    return {
        "method": "Hampel identifier on each toe's offset from its ankle, before the low-pass",
        "half_window_s": despike.HALF_WINDOW_S,
        "k_mad": despike.K_MAD,
        "floor_m": despike.FLOOR_M,
        "replaced_fraction": {k: round(v, 4) for k, v in replaced.items()},
    }


def _segment_record(lengths: Any) -> dict[str, Any] | None:
    if lengths is None:
        return None
    return {
        **lengths.to_dict(),
        "method": "knees fitted to the session's median thigh (hip-knee) and shank (knee-ankle) "
        "lengths, both sides pooled (gaitlab.filters.segments)",
    }


# --- sources --------------------------------------------------------------------------------


class _BagSource:
    """A ROS bag opened for analysis."""

    def __init__(self, path: Path, config: AnalyzeConfig) -> None:
        from gaitlab.bags.read import SessionReader
        from gaitlab.floor import calibrate_from_floor

        self.path = path
        self.config = config
        self.reader = SessionReader(
            path,
            topics=_topic_names(config),
            profile=config.profile,
            calibration=list(config.calibration) or None,
            single_camera=config.single_camera,
            depth_only=config.depth_only,
            allow_uncalibrated=True,  # no tf and no file: the cameras' pose from their floor
        )
        self.reader.open()
        try:
            calibrate_from_floor(self.reader, posture_from_gait=config.posture_from_gait)
        except BaseException:
            self.reader.close()
            raise
        self.rig = self.reader.rig
        self.cameras: tuple[str, ...] = tuple(self.reader.cameras)
        self.warnings: list[str] = list(self.reader.warnings)
        ref = "posture_depth" if "posture_depth" in self.reader.streams else "gait_depth"
        self.expected_frame_sets: int | None = self.reader.stream_count(ref)
        topics = {self.reader.stream_topic(s) for s in self.reader.streams}
        self.compressed = any(
            c.msgtype.endswith("CompressedImage")
            for c in self.reader.reader.connections
            if c.topic in topics
        )

    def frame_sets(
        self, *, decode_threads: int, model_size_hw: tuple[int, int] | None = None
    ) -> Any:
        """The session's synchronised frame sets, decoded for the models.

        The models take grayscale, so JPEG colour decodes straight to gray (less CPU), and at
        half size when the model image is no larger than that (``model_size_hw``: even height,
        each camera's half of it within 240 × 320): the resize to the model input then starts
        from a quarter of the pixels. Raw images need no decoding (they are views into their
        messages), so unless the user set ``decode_threads`` a raw bag is read in one thread.
        """
        from gaitlab.bags.sync import iter_frame_sets
        from gaitlab.pose.preprocess import HALF_CAMERA_SIZE

        if self.config.decode_threads is None and not self.compressed:
            decode_threads = 1
        self.decode_threads_used = decode_threads

        half = model_size_hw is not None and (
            model_size_hw[0] % 2 == 0
            and model_size_hw[0] // 2 <= HALF_CAMERA_SIZE[0]
            and model_size_hw[1] <= HALF_CAMERA_SIZE[1]
        )
        return iter_frame_sets(
            self.reader,
            tolerance_s=self.config.sync_tolerance_s,
            threads=decode_threads,
            gray=True,
            jpeg_half=half,
        )

    def sync_stats(self, stream: Any) -> dict[str, Any]:
        stats = stream.stats
        return {
            "dropped_images": int(stats.dropped),
            "unmatched_images": int(sum(s.unmatched for s in stats.streams.values())),
            "clock_jumps": int(stats.clock_jumps),
            "sync": stats.to_dict(),
        }

    def odometry(self) -> pd.DataFrame | None:
        from gaitlab.bags.odometry import read_odometry

        return read_odometry(self.reader)

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": "ros_bag", **self.reader.describe()}
        return out

    def close(self) -> None:
        self.reader.close()


def open_source(session: Path, config: AnalyzeConfig) -> Any:
    """The recording opened as the pipeline reads it: a bag, or a Smart Walker Database trial.

    The source has ``rig``, ``frame_sets(…)`` and ``close()`` (a bag's also its ``reader``); the
    video re-reads a session through it with the analysis's own options.
    """
    from gaitlab.bags.swdb import is_swdb_trial

    if is_swdb_trial(session):
        from gaitlab.analyze.swdb_source import SwdbSource

        return SwdbSource(session, config)
    return _BagSource(session, config)
