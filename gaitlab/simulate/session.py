"""Simulate a whole walker session: motion → bodies → both cameras → sensor → ROS bag + truth.

:func:`simulate_session` is the API behind ``gaitlab simulate``. It

1. generates the motion (:func:`gaitlab.simulate.motion.generate_motion`, parametric or a
   recorded C3D/BVH file),
2. plans the frames: per camera, capture times at ``fps`` with header-stamp jitter, the gait
   camera's constant offset and dropped images (:class:`FrameTiming`),
3. renders every image from the motion sampled at *its own* capture time, in worker processes
   over chunks of frames (each frame's random numbers are seeded by its index, so the bytes do
   not depend on the number of workers),
4. writes the bag with :class:`gaitlab.bags.write.SessionBagWriter` and the ground-truth folder
   ``<out>.truth/`` beside it (docs/contracts.md, "Simulated session on disk"); both go to
   temporary names first, so a failure leaves neither.

Header stamps are ``START_STAMP_NS + capture time``: the motion's time 0 is the fixed epoch
1 700 000 000 s (2023-11-14 22:13:20 UTC), so a session is the same bytes every time.

Which camera sees which keypoint: the posture camera the trunk, arms and hips (pelvis,
mid_spine, neck, shoulders, elbows, wrists, hips), the gait camera the knees, heels and toes —
as in the paper, where the hip–knee connections cross from one image to the other. The views do
not overlap on the body, so each keypoint is visible in at most one camera
(:data:`CAMERA_KEYPOINTS`).
"""

from __future__ import annotations

import collections
import contextlib
import itertools
import json
import logging
import multiprocessing
import os
import shutil
import signal
import time
from collections.abc import Generator, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from gaitlab.calibration import CameraCalibration, Rig
from gaitlab.errors import GaitlabError, InputError, OutputError
from gaitlab.io.atomic import (
    atomic_path,
    check_output_path,
    foreign_files,
    written_by_gaitlab,
)
from gaitlab.progress import Progress
from gaitlab.simulate.body import Appearance, BodyShape, body_capsules, draw_appearance
from gaitlab.simulate.render import CameraRenderer, keypoint_visibility
from gaitlab.simulate.rig import check_rig, draw_rig
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.scene import Scene, WalkerFrame, draw_scene
from gaitlab.simulate.sensor import (
    ColorSensorModel,
    DepthSensorModel,
    color_image,
    depth_image,
)
from gaitlab.simulate.truth import (
    KEYPOINTS_2D_FILE,
    POSTURE_TRAJECTORIES_FILE,
    SCENARIO_FILE,
    TRAJECTORIES_FILE,
    TRUTH_FILES,
    TRUTH_SUFFIX,
    truth_path,
    write_truth_tables,
)
from gaitlab.skeleton import (
    CAMERA_KEYPOINTS,
    CAMERAS,
    GAIT_CAMERA,
    KEYPOINT_INDEX,
    KEYPOINTS,
    POSTURE_CAMERA,
    keypoints_to_table,
    pixel_columns,
    upgrade_legacy_columns,
)

__all__ = [
    "CAMERA_KEYPOINTS",
    "START_STAMP_NS",
    "FrameTiming",
    "SessionPlan",
    "SessionTruth",
    "load_truth",
    "plan_session",
    "render_frame",
    "simulate_session",
    "truth_path",
]


if TYPE_CHECKING:
    from gaitlab.bags.write import BagFormat

log = logging.getLogger(__name__)

START_STAMP_NS = 1_700_000_000 * 1_000_000_000
"""Header stamp of the motion's time 0 (1 700 000 000 s since the epoch)."""



# Independent random streams of one session, all derived from the scenario's seed.
_STREAM_APPEARANCE, _STREAM_SCENE, _STREAM_TIMING, _STREAM_SENSOR = 201, 202, 203, 204
_STREAM_RIG = 205
_STREAM_FRAME = 300


# --- timing --------------------------------------------------------------------------------


@dataclass(frozen=True)
class FrameTiming:
    """When each camera's images are captured and which ones are lost.

    Attributes
    ----------
    capture_s : dict of str to ndarray, shape (n,)
        Capture time of frame ``i`` per camera, s since the motion's time 0.
    stamp_ns : dict of str to ndarray of int64, shape (n,)
        Header stamps, ``START_STAMP_NS + capture``.
    keep_color, keep_depth : dict of str to ndarray of bool, shape (n,)
        False where that image is dropped.
    """

    capture_s: dict[str, np.ndarray]
    stamp_ns: dict[str, np.ndarray]
    keep_color: dict[str, np.ndarray]
    keep_depth: dict[str, np.ndarray]

    @property
    def n_frames(self) -> int:
        """Number of frame slots (including dropped images)."""
        return int(self.capture_s[POSTURE_CAMERA].shape[0])


def frame_timing(scenario: Scenario, /, *, span_s: tuple[float, float]) -> FrameTiming:
    """Plan capture times, stamps and drops for both cameras.

    Parameters
    ----------
    scenario : Scenario
        ``fps``, ``stamp_jitter_ms`` (standard deviation; draws clipped to ±3 σ and to less than
        half a frame so each stream stays in order), ``camera_offset_ms`` (gait camera relative to
        the posture camera) and ``drop_rate`` (per camera and stream).
    span_s : (float, float)
        Time span the motion covers; every capture time falls inside it.
    """
    rng = np.random.default_rng([scenario.seed, _STREAM_TIMING])
    period = 1.0 / scenario.fps
    sigma = scenario.stamp_jitter_ms / 1000.0
    clip = min(3.0 * sigma, 0.45 * period)
    offset = scenario.camera_offset_ms / 1000.0
    margin = clip + max(offset, 0.0)
    start = span_s[0] + clip + max(-offset, 0.0)
    n = int(np.floor((span_s[1] - margin - start) / period)) + 1
    if n < 2:
        raise InputError(
            f"duration_s={scenario.duration_s} leaves fewer than 2 frames at fps={scenario.fps}"
        )
    nominal = start + period * np.arange(n)
    capture, stamps, keep_c, keep_d = {}, {}, {}, {}
    for cam in CAMERAS:
        jitter = np.clip(rng.normal(0.0, sigma, n) if sigma > 0 else np.zeros(n), -clip, clip)
        t = nominal + jitter + (offset if cam == GAIT_CAMERA else 0.0)
        capture[cam] = t
        stamps[cam] = START_STAMP_NS + np.round(t * 1e9).astype(np.int64)
        keep_c[cam] = rng.random(n) >= scenario.drop_rate
        keep_d[cam] = rng.random(n) >= scenario.drop_rate
    return FrameTiming(capture_s=capture, stamp_ns=stamps, keep_color=keep_c, keep_depth=keep_d)


# --- the plan ------------------------------------------------------------------------------


@dataclass(frozen=True)
class SessionPlan:
    """Everything needed to render any frame of a session on its own.

    Attributes
    ----------
    scenario : Scenario
    rig : Rig
        The calibration written to the bag (intrinsics at the rendered image size).
    timing : FrameTiming
    keypoints_walker_m : dict of str to ndarray, shape (n, 17, 3)
        The motion sampled at each camera's capture times, walker frame.
    travel_m : dict of str to ndarray, shape (n,)
        Distance the walker has travelled at each capture time (texture scroll).
    shape : BodyShape
    appearance : Appearance
    scene : Scene
    depth_model, color_model : sensor models
    mounting : dict
        How the rig was made: ``drawn`` (per camera the mounting figures and their offsets
        from the ASBGo mounting, :func:`gaitlab.simulate.rig.draw_rig`) or ``given``.
    """

    scenario: Scenario
    rig: Rig
    timing: FrameTiming
    keypoints_walker_m: dict[str, np.ndarray]
    travel_m: dict[str, np.ndarray]
    shape: BodyShape
    appearance: Appearance
    scene: Scene
    depth_model: DepthSensorModel = field(default_factory=DepthSensorModel)
    color_model: ColorSensorModel = field(default_factory=ColorSensorModel)
    mounting: dict[str, Any] = field(default_factory=dict)


def _scaled_rig(rig: Rig, size: tuple[int, int] | None) -> Rig:
    if size is None:
        return rig
    w, h = size
    if not (16 <= int(w) <= 4096 and 16 <= int(h) <= 4096):
        raise InputError(f"render_size must be (width, height) of 16–4096 px, got {size}")
    cams = [
        CameraCalibration(
            name=c.name,
            intrinsics=c.intrinsics.scaled(int(w), int(h)),
            walker_from_camera=c.walker_from_camera,
        )
        for c in (rig.posture, rig.gait)
    ]
    return Rig(posture=cams[0], gait=cams[1])


def _travel(motion: Any, times: np.ndarray) -> np.ndarray:
    xy = np.asarray(motion.walker_pose_world)[:, :2]
    step = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))]
    return np.interp(times, np.asarray(motion.time_s), step)


def plan_session(
    scenario: Scenario,
    /,
    *,
    rig: Rig | None = None,
    render_size: tuple[int, int] | None = None,
    motion: Any = None,
) -> tuple[SessionPlan, Any]:
    """Generate the motion and plan every frame of a session.

    Parameters
    ----------
    scenario : Scenario
    rig : Rig, optional
        Camera calibration; when not given, drawn from the seed around the ASBGo mounting
        (:func:`gaitlab.simulate.rig.draw_rig`, spread ``scenario.rig_variation``).
    render_size : (int, int), optional
        Render (and write) images of this (width, height) instead of the rig's 640×480; the
        intrinsics in the bag and truth are scaled to match. For fast tests.
    motion : Motion, optional
        A motion generated beforehand (otherwise :func:`generate_motion` of the scenario).

    Returns
    -------
    plan : SessionPlan
    motion : Motion
    """
    if motion is None:
        from gaitlab.simulate.motion import generate_motion

        motion = generate_motion(scenario)
    if rig is None:
        rig, drawn = draw_rig(np.random.default_rng([scenario.seed, _STREAM_RIG]),
                              spread=scenario.rig_variation, at_edges=scenario.rig_at_edges)
        mounting: dict[str, Any] = {"source": "drawn", "cameras": drawn}
    else:
        check_rig(rig)
        mounting = {"source": "given"}
    rig = _scaled_rig(rig, render_size)
    t = np.asarray(motion.time_s, dtype=np.float64)
    timing = frame_timing(scenario, span_s=(float(t[0]), float(t[-1])))
    kp = {
        cam: np.asarray(motion.sample(timing.capture_s[cam]), dtype=np.float64) for cam in CAMERAS
    }
    for cam in CAMERAS:
        bad = np.logical_not(np.isfinite(kp[cam]).all(axis=2))
        if np.any(bad):
            frame, joint = np.argwhere(bad)[0]
            source = scenario.motion_file or "the motion"
            raise InputError(
                f"{source} has no position for {KEYPOINTS[joint]} at "
                f"t={timing.capture_s[cam][frame]:.3f} s ({int(np.any(bad, axis=1).sum())} frames "
                f"affected); the body needs all {len(KEYPOINTS)} keypoints in every frame"
            )
    travel = {cam: _travel(motion, timing.capture_s[cam]) for cam in CAMERAS}
    dense = np.asarray(motion.keypoints_walker_m)
    wrists = {
        side: np.nanmean(dense[:, KEYPOINT_INDEX[f"{side}_wrist"]], axis=0) for side in ("l", "r")
    }
    walker = WalkerFrame(
        handle_left_m=tuple(float(v) for v in wrists["l"]),  # type: ignore[arg-type]
        handle_right_m=tuple(float(v) for v in wrists["r"]),  # type: ignore[arg-type]
    )
    scene = draw_scene(
        np.random.default_rng([scenario.seed, _STREAM_SCENE]),
        path=scenario.path,
        turn_radius_m=scenario.turn_radius_m,
        walker=walker,
    )
    appearance = draw_appearance(scenario.subject_rng(_STREAM_APPEARANCE))
    shape = BodyShape.from_anthropometry(motion.anthropometry)
    depth_model, color_model = draw_sensor_models(
        np.random.default_rng([scenario.seed, _STREAM_SENSOR])
    )
    plan = SessionPlan(
        scenario=scenario,
        rig=rig,
        timing=timing,
        keypoints_walker_m=kp,
        travel_m=travel,
        shape=shape,
        appearance=appearance,
        scene=scene,
        depth_model=depth_model,
        color_model=color_model,
        mounting=mounting,
    )
    return plan, motion


def draw_sensor_models(rng: np.random.Generator, /) -> tuple[DepthSensorModel, ColorSensorModel]:
    """Draw one session's sensor defects.

    How many holes and dead pixels, the near limit, the registration borders (±30 % around
    the widths measured on real frames), the exposure, noise and blur vary a little from
    session to session (units, sensors and rooms differ); the structured-light geometry does
    not.
    """
    measured = DepthSensorModel().border_px
    depth = DepthSensorModel(
        edge_dropout=float(rng.uniform(0.3, 0.7)),
        patches_per_frame=float(rng.uniform(0.5, 4.0)),
        dead_pixel_rate=float(rng.uniform(0.001, 0.006)),
        min_range_m=float(rng.uniform(0.55, 0.65)),
        border_px=tuple(  # type: ignore[arg-type]
            round(b * rng.uniform(0.7, 1.3)) for b in measured
        ),
    )
    color = ColorSensorModel(
        exposure=float(rng.uniform(0.8, 1.15)),
        noise_dn=float(rng.uniform(1.5, 4.0)),
        blur_sigma_px=float(rng.uniform(0.4, 0.9)),
    )
    return depth, color


# --- rendering one frame ---------------------------------------------------------------------


@dataclass(frozen=True)
class FrameImages:
    """One frame slot of both cameras.

    Attributes
    ----------
    index : int
    color, depth : dict of str to ndarray or None
        uint8 (H, W, 3) RGB and uint16 (H, W) mm per camera; None where dropped.
    uv_px : dict of str to ndarray, shape (19, 2)
        Projections at the bag's resolution.
    visible : dict of str to ndarray of bool, shape (19,)
    seconds : dict of str to float
        CPU time spent per stage (``render``, ``sensor``), s.
    """

    index: int
    color: dict[str, np.ndarray | None]
    depth: dict[str, np.ndarray | None]
    uv_px: dict[str, np.ndarray]
    visible: dict[str, np.ndarray]
    seconds: dict[str, float]


class FrameRenderer:
    """Render any frame of a plan (one per worker process; builds both cameras' renderers)."""

    def __init__(self, plan: SessionPlan, /) -> None:
        self.plan = plan
        self.renderers = {cam: CameraRenderer(plan.rig.camera(cam), plan.scene) for cam in CAMERAS}

    def __call__(self, index: int, /) -> FrameImages:
        plan = self.plan
        color: dict[str, np.ndarray | None] = {}
        depth: dict[str, np.ndarray | None] = {}
        uv, vis = {}, {}
        spent = {"render": 0.0, "sensor": 0.0}
        for ci, cam in enumerate(CAMERAS):
            t0 = time.process_time()
            kp = plan.keypoints_walker_m[cam][index]
            caps = body_capsules(kp, plan.shape, plan.appearance)
            renderer = self.renderers[cam]
            want_color = bool(plan.timing.keep_color[cam][index])
            buffers = renderer.render(
                caps, travel_m=float(plan.travel_m[cam][index]), color=want_color
            )
            uv[cam], vis[cam] = keypoint_visibility(kp, caps, buffers, renderer)
            t1 = time.process_time()
            rng = np.random.default_rng([plan.scenario.seed, _STREAM_FRAME + ci, index])
            depth[cam] = (
                depth_image(
                    buffers.depth_m, fx_px=renderer.intrinsics.fx, rng=rng,
                    model=plan.depth_model, dropout_p=buffers.dropout_p,
                )
                if plan.timing.keep_depth[cam][index]
                else None
            )
            color[cam] = (
                color_image(buffers.color, rng=rng, model=plan.color_model)
                if buffers.color is not None
                else None
            )
            spent["render"] += t1 - t0
            spent["sensor"] += time.process_time() - t1
        return FrameImages(
            index=index, color=color, depth=depth, uv_px=uv, visible=vis, seconds=spent
        )


def render_frame(plan: SessionPlan, index: int, /) -> FrameImages:
    """Render frame slot ``index`` of a plan on its own (the same bytes as in the session)."""
    if not 0 <= index < plan.timing.n_frames:
        raise InputError(f"frame index must be in [0, {plan.timing.n_frames}), got {index}")
    return FrameRenderer(plan)(index)


_WORKER: FrameRenderer | None = None


def _init_worker(plan: SessionPlan) -> None:
    global _WORKER
    # Ctrl-C reaches the whole process group: the parent alone answers it (it stops the pool);
    # a worker interrupted mid-task would leave the parent waiting for its result for ever.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER = FrameRenderer(plan)


def _render_chunk(indices: list[int]) -> list[FrameImages]:
    assert _WORKER is not None
    return [_WORKER(i) for i in indices]


def _frames(
    plan: SessionPlan, workers: int, chunk: int
) -> Generator[FrameImages, None, None]:
    n = plan.timing.n_frames
    chunks = [list(range(i, min(i + chunk, n))) for i in range(0, n, chunk)]
    if workers <= 1:
        renderer = FrameRenderer(plan)
        for c in chunks:
            for i in c:
                yield renderer(i)
        return
    # Fork: workers start at once and share the parent's imports. (Never call
    # cv2.setNumThreads in a forked worker: with the parent's OpenCV pool running it deadlocks.)
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    # A bounded window of chunks in flight (in order): the workers run ahead of the bag
    # writer by a few chunks only, so memory stays flat however long the session.
    window = 2 * workers + 1
    with ctx.Pool(workers, initializer=_init_worker, initargs=(plan,)) as pool:
        pending: collections.deque[Any] = collections.deque()
        todo = iter(chunks)
        for c in itertools.islice(todo, window):
            pending.append(pool.apply_async(_render_chunk, (c,)))
        while pending:
            result = pending.popleft().get()
            nxt = next(todo, None)
            if nxt is not None:
                pending.append(pool.apply_async(_render_chunk, (nxt,)))
            yield from result


# --- the truth -------------------------------------------------------------------------------


@dataclass(frozen=True)
class SessionTruth:
    """The ground truth of a simulated session, as written beside its bag.

    Attributes
    ----------
    bag_path, truth_dir : Path
    scenario : Scenario
    rig : Rig
    start_stamp_ns : int
        Stamp of time 0 of every ``time_s`` column.
    trajectories_walker, trajectories_posture_camera : DataFrame
        Trajectory layout at the posture camera's capture times (every frame slot, dropped
        images included), walker frame / posture optical frame, m.
    keypoints_2d : DataFrame
        ``time_s`` (posture capture time) and both cameras' ``{cam}_{kp}_u/_v/_visible`` of the
        same frame slot, px at the bag's image size.
    events, cycles : DataFrame
        The true gait events and per-cycle values the motion was built with.
    meta : dict
        The whole of ``scenario.json``.
    """

    bag_path: Path
    truth_dir: Path
    scenario: Scenario
    rig: Rig
    start_stamp_ns: int
    trajectories_walker: pd.DataFrame
    trajectories_posture_camera: pd.DataFrame
    keypoints_2d: pd.DataFrame
    events: pd.DataFrame
    cycles: pd.DataFrame
    meta: dict[str, Any]

    @property
    def time_s(self) -> np.ndarray:
        """Posture-camera capture times of the frame slots, s."""
        return self.trajectories_walker["time_s"].to_numpy()


def load_truth(bag_path: Path | str, /) -> SessionTruth:
    """Read the ground truth written beside a simulated bag.

    Parameters
    ----------
    bag_path : Path
        The bag (``x.bag`` or ROS2 folder ``x``) or its truth folder ``x.truth``.

    Raises
    ------
    InputError
        The truth folder or one of its files is missing or unreadable (named).
    """
    from gaitlab.calibration import Rig as _Rig

    p = Path(bag_path)
    folder = p if p.name.endswith(TRUTH_SUFFIX) else truth_path(p)
    if not folder.is_dir():
        raise InputError(f"no ground truth folder {folder} beside {p} (simulate writes one)")
    missing = [f for f in TRUTH_FILES if not (folder / f).is_file()]
    if missing:
        raise InputError(f"ground truth folder {folder} lacks {', '.join(missing)}")
    try:
        meta = json.loads((folder / SCENARIO_FILE).read_text(encoding="utf-8"))
        scenario = Scenario.from_dict(meta["scenario"])
        rig = _Rig.from_dict(meta["rig"], source=str(folder / SCENARIO_FILE))
        # upgraded: a truth simulated before the ankle had its own name calls it the heel
        tables = {
            name: upgrade_legacy_columns(pd.read_csv(folder / f"{name}.csv"))
            for name in (
                "trajectories_walker",
                "trajectories_posture_camera",
                "keypoints_2d",
                "events",
                "cycles",
            )
        }
    except (OSError, ValueError, KeyError, GaitlabError) as err:
        # A GaitlabError here is a scenario this version refuses (e.g. one simulated before
        # the walker's geometry changed): name the folder, keep the reason.
        raise InputError(f"cannot read ground truth in {folder}: {err}") from err
    bag = Path(meta.get("bag", p.name))
    return SessionTruth(
        bag_path=folder.parent / bag.name,
        truth_dir=folder,
        scenario=scenario,
        rig=rig,
        start_stamp_ns=int(meta["start_stamp_ns"]),
        meta=meta,
        **tables,
    )


def _keypoints_2d_table(
    time_s: np.ndarray, uv: dict[str, np.ndarray], vis: dict[str, np.ndarray]
) -> pd.DataFrame:
    cols: dict[str, np.ndarray] = {"time_s": time_s}
    for cam in CAMERAS:
        names = pixel_columns(cam)
        for j in range(len(KEYPOINTS)):
            cols[names[3 * j]] = uv[cam][:, j, 0]
            cols[names[3 * j + 1]] = uv[cam][:, j, 1]
            cols[names[3 * j + 2]] = vis[cam][:, j].astype(np.int64)
    return pd.DataFrame(cols)


def _write_truth(
    folder: Path,
    plan: SessionPlan,
    motion: Any,
    uv: dict[str, np.ndarray],
    vis: dict[str, np.ndarray],
    meta: dict[str, Any],
) -> None:
    timing = plan.timing
    t_post = timing.capture_s[POSTURE_CAMERA]
    kp_w = plan.keypoints_walker_m[POSTURE_CAMERA]
    kp_c = plan.rig.posture.from_walker(kp_w)
    keypoints_to_table(t_post, kp_w).to_csv(folder / TRAJECTORIES_FILE, index=False)
    keypoints_to_table(t_post, kp_c).to_csv(folder / POSTURE_TRAJECTORIES_FILE, index=False)
    _keypoints_2d_table(t_post, uv, vis).to_csv(folder / KEYPOINTS_2D_FILE, index=False)
    write_truth_tables(folder, events=motion.events, cycles=motion.cycles)
    (folder / SCENARIO_FILE).write_text(
        json.dumps(meta, indent=2, default=_json_default), encoding="utf-8"
    )


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.integer | np.floating):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


# --- the whole session -----------------------------------------------------------------------


def simulate_session(
    out_path: Path | str,
    scenario: Scenario,
    /,
    *,
    fmt: str = "ros1",
    compressed: bool = False,
    overwrite: bool = False,
    odometry: bool = True,
    workers: int | None = None,
    progress: bool = True,
    rig: Rig | None = None,
    render_size: tuple[int, int] | None = None,
    chunk_frames: int = 4,
    timings: dict[str, float] | None = None,
) -> SessionTruth:
    """Simulate a session and write its bag and ground truth.

    Parameters
    ----------
    out_path : Path
        The bag: ``x.bag`` for ROS1; for ROS2 (``fmt`` mcap or sqlite3) the folder ``x`` (a
        trailing ``.bag`` is dropped). The truth goes to ``x.truth/``.
    scenario : Scenario
    fmt : {"ros1", "mcap", "sqlite3"}
    compressed : bool
        JPEG colour and compressedDepth PNG depth instead of raw images.
    overwrite : bool
        Replace an existing bag and truth (only once the new ones are complete).
    odometry : bool
        Write the walker's ``/odom`` at the posture camera's frame times.
    workers : int, optional
        Rendering processes (default: the CPU count); 1 renders in this process.
    progress : bool
        Show a progress bar on stderr.
    rig : Rig, optional
        Calibration; when not given, drawn from the seed around the ASBGo mounting
        (:func:`gaitlab.simulate.rig.draw_rig`, spread ``scenario.rig_variation``).
    render_size : (int, int), optional
        Smaller images for tests; see :func:`plan_session`.
    chunk_frames : int
        Frames per task handed to a worker.
    timings : dict, optional
        Filled with the time spent per stage, s: ``motion`` (wall clock), ``render`` and
        ``sensor`` (CPU time summed over the workers), ``write`` (CPU time of encoding and bag
        writing in this process) and ``total`` (wall clock).

    Returns
    -------
    SessionTruth
        As :func:`load_truth` would read it back.

    Raises
    ------
    InputError, OutputError, MotionFileError
        Bad parameters, an existing output without ``overwrite``, an unwritable folder, an
        unreadable motion file. Nothing is left behind.
    """
    from gaitlab import __version__
    from gaitlab.bags.topics import TopicNames
    from gaitlab.bags.write import SessionBagWriter

    out, truth_dir, bag_format, n_workers = _checked_request(
        out_path, scenario, fmt=fmt, workers=workers, overwrite=overwrite
    )
    spent = {"motion": 0.0, "render": 0.0, "sensor": 0.0, "write": 0.0}
    t_start = time.perf_counter()
    plan, motion = plan_session(scenario, rig=rig, render_size=render_size)
    spent["motion"] = time.perf_counter() - t_start
    n = plan.timing.n_frames
    uv = {cam: np.full((n, len(KEYPOINTS), 2), np.nan) for cam in CAMERAS}
    vis = {cam: np.zeros((n, len(KEYPOINTS)), dtype=bool) for cam in CAMERAS}
    bar = Progress(n, label="simulating", unit="frame sets", enabled=progress)
    topics = TopicNames.default(compressed=compressed)
    bag_published = truth_done = False
    try:
        with atomic_path(truth_dir, directory=True) as tmp_truth:
            with SessionBagWriter(
                out, fmt=bag_format, compressed=compressed, rig=plan.rig, odometry=odometry,
                overwrite=overwrite,
            ) as bag:
                frames = _frames(plan, n_workers, max(1, int(chunk_frames)))
                # closing(): on an error the worker pool is stopped at once, not when the
                # generator happens to be collected.
                with contextlib.closing(frames):
                    _write_frames(bag, frames, plan, motion, uv, vis, spent, bar,
                                  odometry=odometry)
                meta = _meta(
                    plan, out, fmt=fmt, compressed=compressed, odometry=odometry,
                    counts=dict(bag.counts), topics=topics.to_dict(), version=__version__,
                    both_cameras=_seen_by_both(vis, scenario),
                )
                _write_truth(tmp_truth, plan, motion, uv, vis, meta)
            # The bag is in place; the truth folder is renamed when this block ends.
            bag_published = True
        truth_done = True
    finally:
        bar.close()
        if bag_published and not truth_done and not truth_dir.exists():
            _remove_bag_without_truth(out)
    spent["total"] = time.perf_counter() - t_start
    if timings is not None:
        timings.update(spent)
    log.info("simulated %d frame sets into %s in %.1f s", n, out, spent["total"])
    return load_truth(out)


def _checked_request(
    out_path: Path | str, scenario: Scenario, /, *, fmt: str, workers: int | None,
    overwrite: bool,
) -> tuple[Path, Path, BagFormat, int]:
    """The bag's path, its truth folder, its format and the worker count, each checked."""
    from gaitlab.bags.write import BAG_FORMATS

    if not isinstance(scenario, Scenario):
        raise InputError(f"scenario must be a gaitlab Scenario, got {type(scenario).__name__}")
    if fmt not in BAG_FORMATS:
        raise InputError(f"bag format must be one of {', '.join(BAG_FORMATS)}, got {fmt!r}")
    out = Path(out_path)
    if fmt != "ros1" and out.name.endswith(".bag"):
        out = out.with_name(out.name[: -len(".bag")])
    truth_dir = truth_path(out)
    _check_outputs(out, truth_dir, scenario, overwrite=overwrite)
    n_workers = int(workers) if workers is not None else (os.cpu_count() or 1)
    if n_workers < 1:
        raise InputError(f"workers must be at least 1, got {workers}")
    return out, truth_dir, fmt, n_workers


def _write_frames(
    bag: Any, frames: Iterator[Any], plan: Any, motion: Any,
    uv: dict[str, np.ndarray], vis: dict[str, np.ndarray], spent: dict[str, float],
    bar: Progress, /, *, odometry: bool,
) -> None:
    """Write each rendered frame set into the bag, keeping its true 2D keypoints (in place)."""
    timing = plan.timing
    for frame in frames:
        t0 = time.process_time()
        i = frame.index
        for cam in CAMERAS:
            uv[cam][i], vis[cam][i] = frame.uv_px[cam], frame.visible[cam]
            stamp = int(timing.stamp_ns[cam][i])
            for kind, image in (("color", frame.color[cam]), ("depth", frame.depth[cam])):
                if image is not None:
                    bag.write_image(cam, kind, stamp, image)
        if odometry:
            _write_odometry(
                bag, motion, timing.capture_s[POSTURE_CAMERA][i],
                int(timing.stamp_ns[POSTURE_CAMERA][i]),
            )
        spent["write"] += time.process_time() - t0
        spent["render"] += frame.seconds["render"]
        spent["sensor"] += frame.seconds["sensor"]
        bar.update(1)


def _seen_by_both(vis: dict[str, np.ndarray], scenario: Scenario, /) -> int:
    """How many frames show a keypoint in both cameras (a warning names them)."""
    both = vis[POSTURE_CAMERA] & vis[GAIT_CAMERA]
    n_both = int(both.any(axis=1).sum())
    if n_both:
        names = [KEYPOINTS[j] for j in np.flatnonzero(both.any(axis=0))]
        log.warning(
            "%s seen by both cameras in %d of %d frames: the ASBGo mounting keeps the views "
            "apart where the hands reach the handles (walker_distance_m=%g)", ", ".join(names),
            n_both, len(both), scenario.walker_distance_m,
        )
    return n_both


def _remove_bag_without_truth(out: Path, /) -> None:
    """The bag was renamed but its truth could not be: leave neither.

    Only what this run wrote: a ROS2 folder goes only when it holds nothing but gaitlab's files.
    """
    if out.is_dir() and written_by_gaitlab(out) and not foreign_files(out):
        shutil.rmtree(out, ignore_errors=True)
    elif out.is_file():
        out.unlink(missing_ok=True)


def _check_outputs(out: Path, truth_dir: Path, scenario: Scenario, /, *, overwrite: bool) -> None:
    """Refuse outputs that exist (without ``overwrite``) or that gaitlab did not simulate.

    A bag is replaced only when it is a simulated one: a ROS2 folder with gaitlab's marker, or
    a ROS1 file with a ground-truth folder of gaitlab's beside it. A recording of the walker's
    is never overwritten by a simulation.
    """
    inputs = [p for p in (scenario.motion_file, scenario.motion_markers) if p]
    check_output_path(out, overwrite=overwrite, what="bag", inputs=inputs)
    check_output_path(
        truth_dir, overwrite=overwrite, what="ground truth folder", folder=True, inputs=inputs
    )
    if out.is_file() and not written_by_gaitlab(truth_dir):
        raise OutputError(
            f"bag {out} exists and has no ground-truth folder {truth_dir.name} of gaitlab's "
            f"beside it (not a simulated bag?): --overwrite replaces only a simulated bag"
        )


def _write_odometry(bag: Any, motion: Any, t_s: float, stamp_ns: int) -> None:
    tm = np.asarray(motion.time_s)
    pose = np.asarray(motion.walker_pose_world)
    twist = np.asarray(motion.walker_twist)
    x, y = (float(np.interp(t_s, tm, pose[:, k])) for k in (0, 1))
    heading = float(np.interp(t_s, tm, np.unwrap(pose[:, 2])))
    v, lat, yaw = (float(np.interp(t_s, tm, twist[:, k])) for k in range(3))
    bag.write_odometry(
        stamp_ns,
        x_m=x,
        y_m=y,
        heading_rad=heading,
        v_forward_m_s=v,
        v_lateral_m_s=lat,
        yaw_rate_rad_s=yaw,
    )


def _meta(
    plan: SessionPlan,
    out: Path,
    *,
    fmt: str,
    both_cameras: int,
    compressed: bool,
    odometry: bool,
    counts: dict[str, int],
    topics: dict[str, object],
    version: str,
) -> dict[str, Any]:
    timing = plan.timing
    k = plan.rig.posture.intrinsics
    sc = plan.scene
    return {
        "bag": out.name,
        "format": fmt,
        "compressed": compressed,
        "odometry": odometry,
        "gaitlab_version": version,
        "seed": plan.scenario.seed,
        "scenario": plan.scenario.to_dict(),
        "start_stamp_ns": START_STAMP_NS,
        "image_size": [k.width, k.height],
        "rig": plan.rig.to_dict(),
        "rig_mounting": plan.mounting,
        "topics": topics,
        "frame_slots": timing.n_frames,
        "frame_counts": counts,
        "dropped": {
            cam: {
                "color": np.flatnonzero(~timing.keep_color[cam]).tolist(),
                "depth": np.flatnonzero(~timing.keep_depth[cam]).tolist(),
            }
            for cam in CAMERAS
        },
        "camera_keypoints": {cam: list(names) for cam, names in CAMERA_KEYPOINTS.items()},
        "frames_with_a_keypoint_in_both_cameras": int(both_cameras),
        "body": {
            "appearance": plan.appearance.__dict__,
            "shape": {
                "head_radius_m": plan.shape.head_radius_m,
                "torso_width_m": plan.shape.torso_width_m,
                "torso_depth_m": plan.shape.torso_depth_m,
                "pelvis_width_m": plan.shape.pelvis_width_m,
            },
        },
        "scene": {
            "path": sc.path,
            "wall_left_m": sc.wall_left_m,
            "wall_right_m": sc.wall_right_m,
            "ceiling_m": sc.ceiling_m,
            "lighting": sc.lighting.__dict__,
            "floor_kind": sc.floor_kind,
            "floor_gloss": sc.floor_gloss,
            "handles_m": [sc.walker.handle_left_m, sc.walker.handle_right_m],
        },
        "sensor": {"depth": plan.depth_model.__dict__, "color": plan.color_model.__dict__},
    }
