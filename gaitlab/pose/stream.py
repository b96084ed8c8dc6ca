"""The threaded pose stream: frame sets in, one :class:`PoseTrack` of the whole session out.

This thread reads the stream and pre-processes each frame set straight into a batch
(:class:`_BatchFiller`), while worker threads run the 2D-Stage and the depth sampling on the
batches already full (:class:`_ModelStage`: ONNX Runtime and OpenCV release the GIL, so the two
overlap on a two-core machine); their observations are then put together in time order and
lifted by the 3D-Stage in one call (:func:`_assemble_track`), and the knees are placed from the
depth (:mod:`gaitlab.pose.shank`). Memory is bounded by the queue; only the keypoints and the
lifter features are kept.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gaitlab import skeleton
from gaitlab.calibration import Rig
from gaitlab.errors import GaitlabError, InputError
from gaitlab.progress import Progress

__all__ = ["KNEE_METHODS", "PoseTrack", "estimate_track"]

KNEE_METHODS: tuple[str, ...] = ("shank_depth", "lifted", "leg_depth")
"""Where the knees (and the ankles across their shank) come from: the shank's axis measured in
the gait camera's depth (:mod:`gaitlab.pose.shank`; default), the 3D-Stage's own, or where the
thigh measured in the posture camera's depth from the 3D-Stage's hip meets that shank (where
both are measured; else as ``shank_depth``). ``analyze``'s default is
:attr:`gaitlab.analyze.config.AnalyzeConfig.knees`."""


@dataclass
class PoseTrack:
    """The per-frame-set output of the pose stages for a whole session.

    Attributes
    ----------
    time_ns : ndarray of int64, shape (n,)
        Frame-set reference stamps (posture depth), ns.
    keypoints_walker_m : ndarray, shape (n, 19, 3)
        Unfiltered 3D keypoints in the walker frame, m; NaN below the confidence threshold and
        for the heels (the models give the 17 pose keypoints, no calcaneus).
    conf : ndarray, shape (n, 19)
        2D-Stage confidence (0 for the heels).
    uv_px : ndarray, shape (n, 19, 2)
        2D keypoints in the 640×480 pixels of the camera each was found in.
    camera_index : ndarray of int8, shape (n, 19)
        0 posture camera, 1 gait camera; -1 for a keypoint left out because its camera is
        missing from the session (:func:`leave_out_missing_cameras`).
    knee_source : ndarray of int8, shape (n, 2)
        How each knee was obtained, per side in :data:`gaitlab.skeleton.SIDES` order: the index
        in :data:`gaitlab.pose.shank.KNEE_SOURCES` (none, along the shank measured in the
        depth, the 3D-Stage's).
    shank_m : dict of str to float
        Per side, the shank length the knees were placed at (empty with ``knees="lifted"``).
    """

    time_ns: np.ndarray
    keypoints_walker_m: np.ndarray
    conf: np.ndarray
    uv_px: np.ndarray
    camera_index: np.ndarray
    timings_s: dict[str, float] = field(default_factory=dict)
    knee_source: np.ndarray | None = None
    shank_m: dict[str, float] = field(default_factory=dict)


@dataclass
class _Batch:
    """Frame sets ready for the models: their stamps, model inputs and depth frames."""

    seq: int  # running number: results are put back in this order
    time_ns: np.ndarray  # (n,) int64
    inputs: np.ndarray  # (n, 2, H, W) float32
    posture_depth: np.ndarray  # (n, 480, 640) uint16 mm
    gait_depth: np.ndarray


class _BatchFiller:
    """Pre-process frame sets straight into the slots of a batch (no per-frame-set arrays)."""

    def __init__(self, batch_size: int, *, size_hw: tuple[int, int], depth_range_m: float) -> None:
        self.batch_size = batch_size
        self.size_hw = size_hw
        self.depth_range_m = depth_range_m
        self._seq = 0
        self._n = 0
        self._new()

    @property
    def _no_depth(self) -> np.ndarray:
        from gaitlab.pose.preprocess import CAMERA_SIZE

        return np.zeros(CAMERA_SIZE, dtype=np.uint16)

    def _new(self) -> None:
        from gaitlab.pose.preprocess import CAMERA_SIZE, N_CHANNELS

        b = self.batch_size
        self._time = np.empty(b, dtype=np.int64)
        self._inputs = np.empty((b, N_CHANNELS, *self.size_hw), dtype=np.float32)
        self._depth = tuple(np.empty((b, *CAMERA_SIZE), dtype=np.uint16) for _ in range(2))

    def add(self, fs: Any) -> _Batch | None:
        """Put one frame set in the batch; return the batch when it is full."""
        from gaitlab.pose.preprocess import preprocess_frame_set

        i = self._n
        # a camera missing from the session (single-camera bags) has no depth reading
        depths = [self._no_depth if d is None else d for d in (fs.posture_depth, fs.gait_depth)]
        preprocess_frame_set(  # checks the images' shapes, naming the one that is wrong
            fs.posture_color, depths[0], fs.gait_color, depths[1],
            size=self.size_hw, depth_range_m=self.depth_range_m, out=self._inputs[i],
        )
        for slot, depth in zip(self._depth, depths, strict=True):
            slot[i] = depth  # the one copy of a depth frame, out of its message or decoder
        self._time[i] = fs.time_ns
        self._n += 1
        return self.flush() if self._n == self.batch_size else None

    def flush(self) -> _Batch | None:
        """The batch so far (None when empty); the next frame set starts a new one."""
        n = self._n
        if n == 0:
            return None
        batch = _Batch(
            self._seq, self._time[:n], self._inputs[:n], self._depth[0][:n], self._depth[1][:n]
        )
        self._seq += 1
        self._n = 0
        self._new()
        return batch


class _ModelStage:
    """Threads that run the 2D-Stage and depth sampling on batches, through a bounded queue.

    ONNX Runtime releases the GIL while it runs, so ``workers`` threads keep that many model
    runs in flight; the queue holds at most ``2 * workers`` batches, which bounds memory.
    """

    def __init__(
        self, estimator: Any, rig: Rig, *, workers: int, shanks: bool = False,
        thighs: bool = False,
    ) -> None:
        self.estimator = estimator
        self.rig = rig
        self.shanks = shanks
        self.thighs = thighs
        self.queue: queue.Queue[_Batch | None] = queue.Queue(maxsize=2 * workers)
        self.results: list[tuple[int, np.ndarray, Any]] = []
        self.failure: list[BaseException] = []
        self.busy_s = 0.0
        self.cpu_s = 0.0  # of the calling threads (ONNX Runtime's own pool threads not counted)
        self.cancelled = False
        self._lock = threading.Lock()
        self._threads = [
            threading.Thread(target=self._work, name=f"gaitlab-pose-{i}", daemon=True)
            for i in range(workers)
        ]
        for t in self._threads:
            t.start()

    def _work(self) -> None:
        from gaitlab.pose.shank import observe_shanks, observe_thighs

        while True:
            batch = self.queue.get()
            if batch is None:
                return
            if self.failure or self.cancelled:
                continue  # drain the queue; the reader stops at the next frame set
            t0, cpu0 = time.perf_counter(), time.thread_time()
            try:
                obs = self.estimator.observe(
                    batch.inputs, (batch.posture_depth, batch.gait_depth), self.rig
                )
                shanks = (
                    observe_shanks(
                        batch.gait_depth, obs.keypoints_2d_px, obs.camera_index, self.rig
                    ) if self.shanks else None
                )
                thighs = (
                    observe_thighs(
                        batch.posture_depth, obs.keypoints_2d_px, obs.camera_index, self.rig
                    ) if self.thighs else None
                )
            except BaseException as err:  # re-raised in the caller's thread
                self.failure.append(err)
                continue
            with self._lock:
                self.busy_s += time.perf_counter() - t0
                self.cpu_s += time.thread_time() - cpu0
                # only what the track keeps: a long session holds these for every frame set
                kept = (obs.features, obs.rejected, obs.conf, obs.keypoints_2d_px,
                        obs.camera_index, shanks, thighs)
                self.results.append((batch.seq, batch.time_ns, kept))

    def submit(self, batch: _Batch | None) -> None:
        """Queue a batch (waits while the queue is full; returns at once after a failure)."""
        if batch is None:
            return
        while not self.failure:  # a timeout, so that a failed worker cannot hang the reader
            try:
                self.queue.put(batch, timeout=0.5)
                return
            except queue.Full:
                continue

    def close(self) -> list[tuple[int, np.ndarray, Any]]:
        """Wait for the workers; the results in batch order, or the first worker's error."""
        self._join()
        if self.failure:
            err = self.failure[0]
            if isinstance(err, GaitlabError):
                raise err
            raise GaitlabError(f"pose estimation failed: {err}") from err
        return sorted(self.results, key=lambda r: r[0])

    def cancel(self) -> None:
        """Stop the workers, dropping what waits (the reader failed)."""
        self.cancelled = True
        self._join()

    def _join(self) -> None:
        """End the workers; Ctrl-C meanwhile cancels what waits but still waits for them.

        A worker left inside ONNX Runtime when the interpreter exits aborts the process
        ("terminate called without an active exception"); each finishes its batch in well
        under a second.
        """
        interrupted: KeyboardInterrupt | None = None
        for _ in self._threads:
            self.queue.put(None)
        for t in self._threads:
            while t.is_alive():
                try:
                    t.join()
                except KeyboardInterrupt as err:
                    self.cancelled = True
                    interrupted = err
        if interrupted is not None:
            raise interrupted


def _stream_through_models(
    frame_sets: Iterator[Any],
    filler: _BatchFiller,
    models: _ModelStage,
    timings: dict[str, float],
    progress: Progress | None,
) -> None:
    """Read, pre-process and batch the frame sets in this thread while the models run."""
    t_read = time.perf_counter()
    for fs in frame_sets:
        t0 = time.perf_counter()
        timings["read_decode"] += t0 - t_read
        batch = filler.add(fs)
        timings["preprocess"] += time.perf_counter() - t0
        models.submit(batch)
        if models.failure:
            return
        if progress is not None:
            progress.update()
        t_read = time.perf_counter()
    models.submit(filler.flush())


def _assemble_track(
    results: list[tuple[int, np.ndarray, Any]],
    estimator: Any,
    rig: Rig,
    timings: dict[str, float],
) -> PoseTrack:
    """One PoseTrack from the batches' observations (in batch order), sorted by stamp, lifted.

    The 3D-Stage runs here, once over the whole recording in time order, so that a temporal
    3D-Stage finds each frame set's neighbours (:meth:`PoseEstimator.lift`).
    """
    n_kp = skeleton.N_KEYPOINTS
    if not results:
        empty = np.zeros((0, n_kp, 3))
        return PoseTrack(
            np.zeros(0, np.int64), empty, np.zeros((0, n_kp)), np.zeros((0, n_kp, 2)),
            np.zeros((0, n_kp), np.int8), timings,
        )
    t0 = time.perf_counter()
    time_ns = np.concatenate([r[1] for r in results])
    order = np.argsort(time_ns, kind="stable")
    features, rejected, conf, uv_px, camera = (
        np.concatenate([r[2][i] for r in results])[order] for i in range(5)
    )
    time_ns = time_ns[order]
    kp_posture = estimator.lift_observed(
        features, rejected, time_s=(time_ns - time_ns[0]) * 1e-9
    )
    timings["lift"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    # the models give the pose keypoints; the heels (calcaneus) they do not give stay empty
    pad = skeleton.pad_pose_keypoints
    track = PoseTrack(
        time_ns=time_ns,
        keypoints_walker_m=pad(rig.posture.to_walker(kp_posture)),
        conf=pad(conf[..., None], fill=0.0)[..., 0],
        uv_px=pad(uv_px),
        camera_index=pad(camera[..., None], fill=-1)[..., 0].astype(np.int8),
        timings_s=timings,
    )
    timings["to_walker"] = time.perf_counter() - t0
    if results[0][2][5] is not None:
        t0 = time.perf_counter()
        thighs = [r[2][6] for r in results] if results[0][2][6] is not None else None
        _place_knees(track, [r[2][5] for r in results], thighs, order)
        timings["knees"] = time.perf_counter() - t0
    return track


def _place_knees(
    track: PoseTrack, shanks: list[Any], thighs: list[Any] | None, order: np.ndarray, /
) -> None:
    """Put the track's knees along the shanks (and thighs) measured in the depth (in place)."""
    from gaitlab.pose.shank import ShankObservation, ThighObservation, place_knees

    def joined(parts: list[Any], field: str) -> np.ndarray:
        return np.concatenate([getattr(o, field) for o in parts])[order]

    observed = ShankObservation(
        *(joined(shanks, f) for f in ("direction_walker", "support", "rms_m", "axis_point_walker"))
    )
    thigh = None if thighs is None else ThighObservation(
        *(joined(thighs, f) for f in ("direction_walker", "support", "rms_m"))
    )
    placed = place_knees(
        track.keypoints_walker_m, track.conf, observed, index=skeleton.KEYPOINT_INDEX,
        thighs=thigh,
    )
    track.keypoints_walker_m = placed.keypoints_m
    track.conf = placed.conf
    track.knee_source = placed.source
    track.shank_m = placed.shank_m


def estimate_track(
    frame_sets: Iterator[Any],
    estimator: Any,
    rig: Rig,
    /,
    *,
    batch_size: int = 16,
    pose_workers: int = 1,
    progress: Progress | None = None,
    knees: str,
) -> PoseTrack:
    """Run the pose stages over a stream of frame sets.

    Parameters
    ----------
    frame_sets : iterator of FrameSet
        From :func:`gaitlab.bags.sync.iter_frame_sets` (or a dataset folder reader); its own
        threads decode the images (``decode_threads``).
    estimator : PoseEstimator
        Both models (:class:`gaitlab.pose.onnx.PoseEstimator`).
    rig : Rig
        The session's calibration; 3D keypoints come out of the model in the posture camera's
        frame and are mapped to the walker frame with it.
    batch_size : int
        Frame sets per model call.
    pose_workers : int
        Threads calling the models, each on its own batch (ONNX Runtime sessions take
        concurrent runs); the results are put back in the order the frame sets came.
    progress : Progress, optional
        Updated once per frame set.
    knees : str
        One of :data:`KNEE_METHODS` (``analyze``'s default: ``AnalyzeConfig.knees``):
        ``shank_depth`` puts each ankle on its shank's axis measured in the gait camera's
        depth and the knee a shank length up it (:mod:`gaitlab.pose.shank`); ``lifted`` keeps
        the 3D-Stage's;
        ``leg_depth`` also fits the thighs in the posture camera's depth and puts each knee
        where its thigh and shank meet.

    Returns
    -------
    PoseTrack
        The same numbers whatever the thread counts: every frame set goes through the same
        operations, only on other threads.

    Notes
    -----
    The steps: this thread reads the stream and pre-processes each frame set straight into a
    batch (:class:`_BatchFiller`), while ``pose_workers`` threads run the models on the batches
    already full (:class:`_ModelStage`); their observations are then put together in time order
    and lifted by the 3D-Stage in one call (:func:`_assemble_track`). Memory is bounded by the
    queue: at most ``2 * pose_workers`` batches wait, whatever the session's length; only the
    keypoints and the lifter features are kept.
    """
    if knees not in KNEE_METHODS:
        raise InputError(f"knees must be one of {', '.join(KNEE_METHODS)}, got {knees!r}")
    filler = _BatchFiller(
        batch_size,
        size_hw=estimator.contract.input_size_hw,
        depth_range_m=estimator.contract.depth_range_m,
    )
    timings = {"read_decode": 0.0, "preprocess": 0.0}
    t_loop, cpu_loop = time.perf_counter(), time.process_time()
    models = _ModelStage(estimator, rig, workers=pose_workers,
                         shanks=knees in ("shank_depth", "leg_depth"), thighs=knees == "leg_depth")
    try:
        _stream_through_models(frame_sets, filler, models, timings, progress)
    except BaseException:
        models.cancel()
        raise
    results = models.close()
    timings["pose"] = models.busy_s
    timings["pose_cpu"] = models.cpu_s
    timings["pose_loop"] = time.perf_counter() - t_loop
    timings["pose_loop_cpu"] = time.process_time() - cpu_loop  # all threads of the process
    return _assemble_track(results, estimator, rig, timings)
