"""ONNX Runtime wrapper of the two pose models, with the metadata contract they carry.

Each model file states in its ONNX metadata what it expects and what it returns (docs/design.md,
"Models"): the stage, input size and channels, depth range, keypoint order, output frame,
training data, version and git hash. :func:`read_contract` checks it against gaitlab's skeleton
and pre-processing, so a clinic can drop in a model trained on its own data without a code
change, and a wrong file is refused with a one-line :class:`~gaitlab.errors.ModelError`.

Three separate steps, as docs/style.md asks: pre-processing (:func:`gaitlab.pose.preprocess.
preprocess_frame_set`), inference (:meth:`PoseEstimator.infer_2d`, :meth:`PoseEstimator.lift`)
and post-processing (:mod:`gaitlab.pose.keypoints`); :meth:`PoseEstimator.estimate` chains the
last two for a batch of frame sets. A temporal 3D-Stage lifts each frame set from a window of
them (:mod:`gaitlab.pose.temporal`): :meth:`PoseEstimator.observe` gives the frame sets' lifter
features, and :meth:`PoseEstimator.lift` with their stamps lifts a whole recording at once.
"""

from __future__ import annotations

import hashlib
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np

from gaitlab.calibration import Rig
from gaitlab.errors import InputError, ModelError
from gaitlab.pose.keypoints import (
    LIFTER_FEATURES,
    RIG_FEATURES,
    lifter_features,
    rig_features,
    sample_depth,
)
from gaitlab.pose.preprocess import N_CHANNELS, model_to_camera_px
from gaitlab.pose.temporal import window_indices
from gaitlab.pose.thresholds import ConfidenceThresholds
from gaitlab.skeleton import LEGACY_POSE_KEYPOINTS, POSE_CONNECTIONS, POSE_KEYPOINTS
from gaitlab.skeleton import N_POSE_KEYPOINTS as N_KEYPOINTS

log = logging.getLogger(__name__)

CONTRACT_VERSION: Final[str] = "1"
POSE2D_FILE: Final[str] = "pose2d.onnx"
LIFT3D_FILE: Final[str] = "lift3d.onnx"
DEFAULT_MODEL_DIR: Final[Path] = Path(__file__).resolve().parent.parent / "data" / "models"
"""Where the shipped models live inside the installed package (``gaitlab/data/models``)."""

CHANNELS: Final[str] = "gray,depth"

STAGE_2D: Final[str] = "pose2d"
STAGE_3D: Final[str] = "lift3d"
OUTPUTS_2D: Final[tuple[str, ...]] = (
    "keypoints_uv",
    "keypoint_conf",
    "keypoint_heatmaps",
    "connection_heatmaps",
)
OUTPUTS_3D: Final[tuple[str, ...]] = ("keypoints_posture_m",)
REQUIRED_KEYS: Final[tuple[str, ...]] = (
    "gaitlab_contract",
    "stage",
    "input_size_hw",
    "channels",
    "depth_range_m",
    "keypoints",
    "output_frame",
    "training_data",
    "version",
    "git_hash",
)
"""Metadata keys every gaitlab pose model must carry."""


def connection_names(*, legacy: bool = False) -> str:
    """The pose connections as the contract writes them: ``a-b,c-d,…``.

    ``legacy``: in the names of models exported before the ankle had its own name (the same
    connections, the ankle called ``*_heel``).
    """
    name = dict(zip(POSE_KEYPOINTS, LEGACY_POSE_KEYPOINTS if legacy else POSE_KEYPOINTS,
                    strict=True))
    return ",".join(f"{name[a]}-{name[b]}" for a, b in POSE_CONNECTIONS)


@dataclass(frozen=True)
class ModelContract:
    """The parsed metadata contract of one model file.

    Attributes
    ----------
    path : Path
    stage : str
        ``pose2d`` or ``lift3d``.
    input_size_hw : (int, int)
        Model image (height, width), px.
    channels : str
    depth_range_m : float
    keypoints : tuple of str
    output_frame : str
        ``model_image_px`` for the 2D-Stage, ``posture_camera`` for the 3D-Stage.
    training_data, version, git_hash : str
    sha256 : str
        Hash of the file (for ``run.json``).
    extra : dict
        Every other metadata entry (heatmap stride, lifter features, recipe …).
    """

    path: Path
    stage: str
    input_size_hw: tuple[int, int]
    channels: str
    depth_range_m: float
    keypoints: tuple[str, ...]
    output_frame: str
    training_data: str
    version: str
    git_hash: str
    sha256: str
    extra: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (for ``run.json``)."""
        return {
            "path": str(self.path),
            "stage": self.stage,
            "input_size_hw": list(self.input_size_hw),
            "channels": self.channels,
            "depth_range_m": self.depth_range_m,
            "output_frame": self.output_frame,
            "training_data": self.training_data,
            "version": self.version,
            "git_hash": self.git_hash,
            "sha256": self.sha256,
        }


def _parse_contract(path: Path, meta: dict[str, str], *, stage: str) -> ModelContract:
    missing = [k for k in REQUIRED_KEYS if k not in meta]
    if missing:
        raise ModelError(
            f"model {path} lacks metadata {', '.join(repr(k) for k in missing)} "
            f"(expected gaitlab's pose-model contract: {', '.join(REQUIRED_KEYS)})"
        )

    def bad(key: str, expected: str) -> ModelError:
        return ModelError(f"model {path}: metadata {key!r} is {meta[key]!r}, expected {expected}")

    if meta["gaitlab_contract"] != CONTRACT_VERSION:
        raise bad("gaitlab_contract", repr(CONTRACT_VERSION))
    if meta["stage"] != stage:
        raise bad("stage", repr(stage))
    try:
        h, w = (int(x) for x in meta["input_size_hw"].split(","))
    except ValueError as err:
        raise bad("input_size_hw", "'H,W' in pixels, e.g. '224,128'") from err
    if meta["channels"] != CHANNELS:
        raise bad("channels", repr(CHANNELS))
    try:
        depth_range = float(meta["depth_range_m"])
    except ValueError as err:
        raise bad("depth_range_m", "a positive number of metres") from err
    if not depth_range > 0:
        raise bad("depth_range_m", "a positive number of metres")
    keypoints = tuple(meta["keypoints"].split(","))
    legacy = keypoints == LEGACY_POSE_KEYPOINTS
    if keypoints != POSE_KEYPOINTS and not legacy:
        raise bad(
            "keypoints",
            f"gaitlab's {N_KEYPOINTS} pose keypoints in order ({','.join(POSE_KEYPOINTS)})",
        )
    frame = "model_image_px" if stage == STAGE_2D else "posture_camera"
    if meta["output_frame"] != frame:
        raise bad("output_frame", repr(frame))
    if stage == STAGE_2D and meta.get("connections") != connection_names(legacy=legacy):
        raise ModelError(
            f"model {path}: metadata 'connections' is {meta.get('connections')!r}, "
            f"expected the skeleton's 16 connections ({connection_names()})"
        )
    if stage == STAGE_3D and meta.get("lifter_features") != ",".join(LIFTER_FEATURES):
        raise ModelError(
            f"model {path}: metadata 'lifter_features' is {meta.get('lifter_features')!r}, "
            f"expected {','.join(LIFTER_FEATURES)!r}"
        )
    known = set(REQUIRED_KEYS)
    return ModelContract(
        path=path,
        stage=stage,
        input_size_hw=(h, w),
        channels=meta["channels"],
        depth_range_m=depth_range,
        keypoints=POSE_KEYPOINTS,  # a legacy model's heel channel is the same ankle joint
        output_frame=meta["output_frame"],
        training_data=meta["training_data"],
        version=meta["version"],
        git_hash=meta["git_hash"],
        sha256=hashlib.sha256(path.read_bytes()).hexdigest(),
        extra={k: v for k, v in meta.items() if k not in known},
    )


def _session(path: Path, *, threads: int) -> Any:
    import onnxruntime as ort

    if not path.is_file():
        raise ModelError(f"model file {path} does not exist")
    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    # Idle intra-op threads sleep instead of spinning: in analyze the other cores decode and
    # pre-process, and a spinning thread takes their CPU (measured: docs/measurements.md).
    opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
    opts.log_severity_level = 3
    try:
        return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    except Exception as err:  # onnxruntime raises its own untyped errors
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ModelError(f"model file {path} is not a loadable ONNX model: {first}") from err


def read_contract(path: Path | str, /, *, stage: str, session: Any = None) -> ModelContract:
    """Read and check the metadata contract of a model file.

    Parameters
    ----------
    path : Path
        The ``.onnx`` file.
    stage : str
        The stage it must be: ``pose2d`` or ``lift3d``.

    Raises
    ------
    ModelError
        The file is missing, not ONNX, or its metadata lacks or contradicts the contract.
    """
    path = Path(path)
    sess = session if session is not None else _session(path, threads=1)
    meta = dict(sess.get_modelmeta().custom_metadata_map)
    contract = _parse_contract(path, meta, stage=stage)
    expected = OUTPUTS_2D if stage == STAGE_2D else OUTPUTS_3D
    outputs = tuple(o.name for o in sess.get_outputs())
    if outputs != expected:
        raise ModelError(f"model {path} has outputs {outputs}, expected {expected}")
    return contract


@dataclass(frozen=True)
class PoseEstimate:
    """What the pose models found in a batch of N frame sets.

    Attributes
    ----------
    keypoints_2d_px : ndarray, shape (N, 17, 2)
        (u, v) in the 640×480 pixels of the camera each keypoint was found in.
    camera_index : ndarray of int8, shape (N, 17)
        0 posture camera, 1 gait camera.
    conf : ndarray, shape (N, 17)
        2D-Stage confidence in [0, 1] (the peak of the keypoint heatmap).
    keypoints_posture_m : ndarray, shape (N, 17, 3)
        3D keypoints in the posture camera's optical frame, m; NaN where ``conf`` is below the
        estimator's threshold.
    keypoints_model_px : ndarray, shape (N, 17, 2)
        (u, v) in the stacked model image.
    depth_m : ndarray, shape (N, 17)
        Depth sampled at each keypoint, m; NaN where none.
    """

    keypoints_2d_px: np.ndarray
    camera_index: np.ndarray
    conf: np.ndarray
    keypoints_posture_m: np.ndarray
    keypoints_model_px: np.ndarray
    depth_m: np.ndarray


@dataclass(frozen=True)
class PoseObservation:
    """The 2D-Stage's findings in N frame sets and the 3D-Stage's input, before lifting.

    Attributes
    ----------
    keypoints_2d_px, camera_index, conf, keypoints_model_px, depth_m : ndarray
        As in :class:`PoseEstimate`.
    features : ndarray, shape (N, 17 × 7 [+ 18]), float32
        The 3D-Stage's input (:meth:`PoseEstimator.lifter_input`): lifter features
        (:func:`gaitlab.pose.keypoints.lifter_features`), then the rig's if it takes them.
    rejected : ndarray of bool, shape (N, 17)
        Keypoints that get no 3D position: confidence below the threshold, or without depth in
        a frame set where too many lack it.
    """

    keypoints_2d_px: np.ndarray
    camera_index: np.ndarray
    conf: np.ndarray
    keypoints_model_px: np.ndarray
    depth_m: np.ndarray
    features: np.ndarray
    rejected: np.ndarray


@dataclass(frozen=True)
class PoseContracts:
    """The contracts of both stages."""

    pose2d: ModelContract
    lift3d: ModelContract

    @property
    def input_size_hw(self) -> tuple[int, int]:
        """Model image (height, width) the pre-processing must produce."""
        return self.pose2d.input_size_hw

    @property
    def depth_range_m(self) -> float:
        """Depth scale the pre-processing must use."""
        return self.pose2d.depth_range_m

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary of both models."""
        return {"pose2d": self.pose2d.to_dict(), "lift3d": self.lift3d.to_dict()}


class PoseEstimator:
    """Both pose stages, depth sampling and 2D → 3D lifting in one object.

    Parameters
    ----------
    model_dir_or_paths : Path or (Path, Path)
        A folder holding ``pose2d.onnx`` and ``lift3d.onnx``, or the two files.
    threads : int
        ONNX Runtime intra-op threads.
    conf_threshold : float or None
        3D keypoints whose 2D confidence is below their threshold are NaN (a lost keypoint is
        a gap, never a guess): this one for every keypoint, or ``None`` for the contract's
        (:class:`gaitlab.pose.thresholds.ConfidenceThresholds`, the policy's one owner; the
        result is :attr:`thresholds`).
    batch_size : int
        Frame sets per ONNX Runtime call in :meth:`estimate`.
    """

    def __init__(
        self,
        model_dir_or_paths: Path | str | tuple[Path | str, Path | str],
        /,
        *,
        threads: int = 1,
        conf_threshold: float | None = None,
        batch_size: int = 16,
    ) -> None:
        if isinstance(model_dir_or_paths, tuple):
            p2d, p3d = (Path(p) for p in model_dir_or_paths)
        else:
            folder = Path(model_dir_or_paths)
            if not folder.is_dir():
                raise ModelError(f"model folder {folder} does not exist")
            p2d, p3d = folder / POSE2D_FILE, folder / LIFT3D_FILE
        if threads < 1:
            raise InputError(f"threads must be at least 1, got {threads!r}")
        self._s2d = _session(p2d, threads=threads)
        self._s3d = _session(p3d, threads=threads)
        self.contract = PoseContracts(
            pose2d=read_contract(p2d, stage=STAGE_2D, session=self._s2d),
            lift3d=read_contract(p3d, stage=STAGE_3D, session=self._s3d),
        )
        if self.contract.lift3d.depth_range_m != self.contract.pose2d.depth_range_m:
            raise ModelError(
                f"models {p2d} and {p3d} disagree on depth_range_m "
                f"({self.contract.pose2d.depth_range_m} vs {self.contract.lift3d.depth_range_m})"
            )
        self.thresholds = ConfidenceThresholds.resolve(
            conf_threshold, self.contract.pose2d.extra, model=p2d
        )
        """The confidence thresholds in use (the user's, else the contract's)."""
        self.batch_size = int(batch_size)
        # The 3D-Stage places a keypoint without depth from the others only as far as its
        # training showed it such keypoints (its contract's limit; none given: no limit).
        self.max_missing_depth_fraction = _contract_number(
            self.contract.lift3d.extra, "max_missing_depth_fraction", p3d, default=1.0,
            lo=0.0, hi=1.0,
        )
        self.depth_window_px = int(
            _contract_number(self.contract.lift3d.extra, "depth_window_px", p3d, default=5.0,
                             lo=1.0, hi=101.0, integer=True)
        )
        self._in2d = self._s2d.get_inputs()[0].name
        self._in3d = self._s3d.get_inputs()[0].name
        input_shape = list(self._s3d.get_inputs()[0].shape)
        self.window_frames, self.interval_s = _temporal_window(
            self.contract.lift3d.extra, p3d, input_rank=len(input_shape)
        )
        """Frame sets per window of the 3D-Stage (1: frame by frame) and their spacing, s
        (None for a frame-by-frame stage)."""
        self.takes_rig = _takes_rig(self.contract.lift3d.extra, p3d)
        """Whether the 3D-Stage also takes the rig (``RIG_FEATURES``, after the keypoints')."""
        self.n_lifter_inputs = N_KEYPOINTS * len(LIFTER_FEATURES) + (
            len(RIG_FEATURES) if self.takes_rig else 0
        )
        _check_lifter_input_shape(input_shape, self.window_frames, self.n_lifter_inputs, p3d)

    def infer_2d(
        self, batch_inputs: np.ndarray, /, *, heatmaps: bool = False
    ) -> tuple[np.ndarray, ...]:
        """Run the 2D-Stage.

        Parameters
        ----------
        batch_inputs : ndarray, shape (N, 2, H, W), float32
            Pre-processed frame sets (:func:`~gaitlab.pose.preprocess.preprocess_frame_set`).
        heatmaps : bool
            Also return the keypoint and connection heatmaps.

        Returns
        -------
        uv_model_px : ndarray, shape (N, 17, 2)
            Keypoints in model-image pixels.
        conf : ndarray, shape (N, 17)
        keypoint_heatmaps, connection_heatmaps : ndarray, shape (N, 17 | 16, H/2, W/2)
            Only with ``heatmaps=True``; values in [0, 1].
        """
        x = np.asarray(batch_inputs, dtype=np.float32)
        h, w = self.contract.input_size_hw
        if x.ndim != 4 or x.shape[1:] != (N_CHANNELS, h, w):
            raise InputError(
                f"batch_inputs must have shape (N, {N_CHANNELS}, {h}, {w}) as the model's "
                f"contract says, got {x.shape}"
            )
        names = list(OUTPUTS_2D if heatmaps else OUTPUTS_2D[:2])
        parts: list[list[np.ndarray]] = [[] for _ in names]
        for start in range(0, x.shape[0], self.batch_size):
            outs = self._s2d.run(names, {self._in2d: x[start : start + self.batch_size]})
            for acc, out in zip(parts, outs, strict=True):
                acc.append(out)
        if x.shape[0] == 0:
            return tuple(np.zeros((0, N_KEYPOINTS, 2)) for _ in names)
        return tuple(np.concatenate(p, axis=0) for p in parts)

    def lift(self, features: np.ndarray, /, *, time_s: np.ndarray | None = None) -> np.ndarray:
        """Run the 3D-Stage on lifter features (N, 17 × 7) → keypoints (N, 17, 3), m.

        A temporal 3D-Stage lifts each frame set from the window of frame sets around it in
        time, taken among these N: ``time_s`` (N,), non-decreasing, are their stamps. Without
        stamps every frame set is lifted alone, its window filled with itself.
        """
        f = np.asarray(features, dtype=np.float32)
        n_feat = self.n_lifter_inputs
        if f.ndim != 2 or f.shape[1] != n_feat:
            raise InputError(
                f"lifter features must have shape (N, {n_feat}) for this 3D-Stage "
                f"({'keypoints and rig' if self.takes_rig else 'keypoints only'}: "
                f"PoseEstimator.lifter_input), got {f.shape}"
            )
        if time_s is not None and np.shape(time_s) != (f.shape[0],):
            raise InputError(
                f"time_s must hold one stamp per frame set ({f.shape[0]}), got {np.shape(time_s)}"
            )
        if f.shape[0] == 0:
            return np.zeros((0, N_KEYPOINTS, 3))
        if self.window_frames > 1:
            windows = (
                np.repeat(np.arange(f.shape[0])[:, None], self.window_frames, axis=1)
                if time_s is None or self.interval_s is None
                else window_indices(np.asarray(time_s), self.window_frames, self.interval_s)
            )
            f = f[windows]
        outs = [
            self._s3d.run(None, {self._in3d: f[s : s + 4096]})[0]
            for s in range(0, f.shape[0], 4096)
        ]
        return np.concatenate(outs, axis=0).astype(np.float64)

    def lifter_input(self, keypoint_features: np.ndarray, rig: Rig, /) -> np.ndarray:
        """What this 3D-Stage takes: the keypoints' features, then the rig's if it takes them.

        ``keypoint_features`` (N, 17 × 7) from :func:`~gaitlab.pose.keypoints.lifter_features`;
        the rig's (:func:`~gaitlab.pose.keypoints.rig_features`) are the same in every row.
        """
        f = np.asarray(keypoint_features, dtype=np.float32)
        if not self.takes_rig:
            return f
        return np.concatenate([f, np.tile(rig_features(rig), (f.shape[0], 1))], axis=1)

    def observe(
        self,
        batch_inputs: np.ndarray,
        depth_frames: tuple[np.ndarray, np.ndarray],
        rig: Rig,
        /,
    ) -> PoseObservation:
        """The 2D-Stage, the depth at each keypoint and the lifter features of N frame sets.

        Parameters as :meth:`estimate`; lift the result with :meth:`lift_observed`.
        """
        uv_model, conf = self.infer_2d(batch_inputs)
        uv_cam, cam = model_to_camera_px(uv_model, size=self.contract.input_size_hw)
        depth_m, _ = sample_depth(
            depth_frames,
            uv_cam,
            cam,
            window_px=self.depth_window_px,
        )
        feats = self.lifter_input(
            lifter_features(
                uv_cam, cam, depth_m, rig, depth_range_m=self.contract.lift3d.depth_range_m
            ),
            rig,
        )
        rejected = (conf < self.thresholds.array) | _placed_without_enough_depth(
            depth_m, self.max_missing_depth_fraction
        )
        return PoseObservation(
            keypoints_2d_px=uv_cam,
            camera_index=cam,
            conf=conf.astype(np.float64),
            keypoints_model_px=uv_model.astype(np.float64),
            depth_m=depth_m,
            features=feats,
            rejected=np.asarray(rejected),
        )

    def lift_observed(
        self, features: np.ndarray, rejected: np.ndarray, /, *, time_s: np.ndarray | None = None
    ) -> np.ndarray:
        """3D keypoints (N, 17, 3) of observed frame sets, m; NaN where ``rejected``."""
        xyz = self.lift(features, time_s=time_s)
        xyz[np.asarray(rejected, dtype=bool)] = np.nan
        return xyz

    def estimate(
        self,
        batch_inputs: np.ndarray,
        depth_frames: tuple[np.ndarray, np.ndarray],
        rig: Rig,
        /,
        *,
        time_s: np.ndarray | None = None,
    ) -> PoseEstimate:
        """2D keypoints, depth at each, and 3D keypoints for a batch of frame sets.

        Parameters
        ----------
        batch_inputs : ndarray, shape (N, 2, 224, 128), float32
            Pre-processed frame sets.
        depth_frames : (ndarray, ndarray)
            Posture and gait depth frames, shape (N, 480, 640) each, uint16 mm.
        rig : Rig
            Calibration of the session (for back-projection).
        time_s : ndarray, shape (N,), optional
            The frame sets' stamps, s, non-decreasing: a temporal 3D-Stage takes each window
            from among them (:meth:`lift`).

        Returns
        -------
        PoseEstimate
        """
        obs = self.observe(batch_inputs, depth_frames, rig)
        return PoseEstimate(
            keypoints_2d_px=obs.keypoints_2d_px,
            camera_index=obs.camera_index,
            conf=obs.conf,
            keypoints_posture_m=self.lift_observed(obs.features, obs.rejected, time_s=time_s),
            keypoints_model_px=obs.keypoints_model_px,
            depth_m=obs.depth_m,
        )


def _placed_without_enough_depth(depth_m: np.ndarray, max_fraction: float, /) -> np.ndarray:
    """(N, 17) bool: keypoints without depth in frame sets where too many lack it.

    Too many: more than ``max_fraction`` of the keypoints (the contract's
    ``max_missing_depth_fraction``).
    """
    missing = ~np.isfinite(depth_m)
    thin = missing.mean(axis=1) > max_fraction
    return np.asarray(missing & thin[:, None])


def _temporal_window(
    extra: dict[str, str], path: Path, /, *, input_rank: int
) -> tuple[int, float | None]:
    """The 3D-Stage's window from its contract: (frame sets, interval s); (1, None) if none."""
    if "temporal_window_frames" not in extra:
        if input_rank != 2:
            raise ModelError(
                f"model {path} takes inputs of rank {input_rank} but its contract names no "
                "temporal_window_frames (expected features (N, 17 × 7))"
            )
        return 1, None
    try:
        frames = int(extra["temporal_window_frames"])
        interval = float(extra.get("temporal_interval_s", "nan"))
    except ValueError as err:
        raise ModelError(
            f"model {path}: temporal_window_frames {extra['temporal_window_frames']!r} and "
            f"temporal_interval_s {extra.get('temporal_interval_s')!r} must be an odd count "
            "and a positive number of seconds"
        ) from err
    if frames < 1 or frames % 2 == 0 or not 0 < interval < math.inf or input_rank != 3:
        raise ModelError(
            f"model {path}: temporal_window_frames {frames} and temporal_interval_s {interval} "
            f"with inputs of rank {input_rank}; expected an odd count, a positive interval "
            "and windows (N, T, 17 × 7)"
        )
    return frames, interval


def _check_lifter_input_shape(
    shape: list[Any], window_frames: int, n_inputs: int, path: Path, /
) -> None:
    """The 3D-Stage's declared input shape must fit its contract (fixed axes only)."""
    expected = [n_inputs] if window_frames == 1 else [window_frames, n_inputs]
    declared = shape[1:]
    if any(isinstance(d, int) and d != e for d, e in zip(declared, expected, strict=False)):
        raise ModelError(
            f"model {path} takes inputs of shape {shape}, but its contract's window and features "
            f"make (N, {', '.join(map(str, expected))})"
        )


def _contract_number(
    extra: dict[str, str], key: str, path: Path, /, *, default: float, lo: float, hi: float,
    integer: bool = False,
) -> float:
    """A number from a model's contract, within [lo, hi]; ``default`` when the key is absent."""
    if key not in extra:
        return default
    try:
        value = float(extra[key])
    except ValueError:
        value = math.nan
    if not lo <= value <= hi or (integer and value != int(value)):
        kind = "an integer" if integer else "a number"
        raise ModelError(
            f"model {path}: metadata {key!r} is {extra[key]!r}, expected {kind} in [{lo:g}, {hi:g}]"
        )
    return value


def _takes_rig(extra: dict[str, str], path: Path, /) -> bool:
    """Whether a 3D-Stage's contract names the rig features (and names them as gaitlab does)."""
    if "rig_features" not in extra:
        return False
    if extra["rig_features"] != ",".join(RIG_FEATURES):
        raise ModelError(
            f"model {path}: metadata 'rig_features' is {extra['rig_features']!r}, expected "
            f"{','.join(RIG_FEATURES)!r}"
        )
    return True



def load_default_models(*, threads: int = 1, conf_threshold: float | None = None
                        ) -> PoseEstimator:
    """The models shipped with gaitlab (``gaitlab/data/models``; see ``models/README.md``)."""
    if not (DEFAULT_MODEL_DIR / POSE2D_FILE).is_file():
        raise ModelError(
            f"no shipped pose models in {DEFAULT_MODEL_DIR} (expected {POSE2D_FILE} and "
            f"{LIFT3D_FILE}; train them with `gaitlab train` or pass a model folder)"
        )
    return PoseEstimator(DEFAULT_MODEL_DIR, threads=threads, conf_threshold=conf_threshold)
