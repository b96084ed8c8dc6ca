"""The training run: 2D-Stage first, then the 3D-Stage on the frozen 2D outputs, then export.

Recipe of the paper ("Implementation Details"): Adam, learning rate 2e-3 decaying to 1e-5 on a
cosine schedule, gradient values clipped to ±0.2, weight decay 1e-5, batch 16 (2D) and 32 (3D).
The budget is a number of optimiser steps (sample-steps = steps × batch), not epochs: on these
CPUs a full run takes many hours.

One loop (:func:`_train_stage`) trains both stages; each brings its model, its batches and
its loss (:class:`_Stage`).

- **Resumable**: the latest checkpoint (``<run>/pose2d.pt``, ``<run>/lift3d.pt``) is rewritten
  atomically every few minutes and at the end; running again with the same run folder continues
  from it, and a finished stage is skipped.
- **Deterministic per seed**: sample order, augmentation and dropout of step ``k`` are drawn
  from generators seeded by ``(seed, k)``, so a resumed run takes the same steps as an
  uninterrupted one (up to the floating-point nondeterminism of the device).
- **Progress**: a log line with loss, pixel error, throughput and ETA every few steps, and the
  same in ``<run>/progress.jsonl``.
- Runs unchanged on CUDA when ``torch.cuda.is_available()``.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import torch

from gaitlab.errors import DatasetError, InputError
from gaitlab.io.atomic import atomic_path
from gaitlab.pose.heatmaps import target_heatmaps
from gaitlab.pose.keypoints import (
    LIFTER_DEPTH,
    LIFTER_DEPTH_MISSING,
    LIFTER_FEATURES,
    LIFTER_XYZ,
    lifter_features,
    sample_depth,
)
from gaitlab.pose.preprocess import MODEL_SIZE, model_to_camera_px
from gaitlab.skeleton import N_POSE_KEYPOINTS
from gaitlab.train.augment import AugmentConfig, augment_sample
from gaitlab.train.dataset import PoseDataset
from gaitlab.train.losses import log_cosh_loss, pose2d_loss
from gaitlab.train.models import (
    Lifter3D,
    Lifter3DConfig,
    Pose2D,
    Pose2DConfig,
    TemporalLifter3D,
    build_lifter,
)

log = logging.getLogger(__name__)

ModelT = TypeVar("ModelT", bound=torch.nn.Module)


@dataclass(frozen=True)
class StageConfig:
    """Optimisation of one stage.

    Attributes
    ----------
    steps : int
        Optimiser steps (the budget in sample-steps is ``steps × batch_size``).
    batch_size : int
    lr, lr_min : float
        Start and end of the cosine schedule.
    clip_value : float
        Gradient values are clipped to ±this.
    weight_decay : float
    seed : int
    checkpoint_every_s : float
    log_every : int
        Steps between progress lines.
    """

    steps: int = 1000
    batch_size: int = 16
    lr: float = 2e-3
    lr_min: float = 1e-5
    clip_value: float = 0.2
    weight_decay: float = 1e-5
    seed: int = 0
    checkpoint_every_s: float = 180.0
    log_every: int = 10

    def __post_init__(self) -> None:
        if self.steps < 1 or self.batch_size < 1:
            raise InputError(
                f"steps and batch_size must be ≥ 1, got {self.steps}, {self.batch_size}"
            )

    def lr_at(self, step: int) -> float:
        """Cosine-annealed learning rate of a step."""
        frac = min(1.0, step / max(1, self.steps))
        return self.lr_min + 0.5 * (self.lr - self.lr_min) * (1.0 + math.cos(math.pi * frac))


BACKBONE_INITS = ("random", "imagenet")
"""How the 2D-Stage's backbone starts: random initialisation or the ImageNet weights."""


@dataclass(frozen=True)
class RunConfig:
    """Everything a training run needs besides the data."""

    pose2d: Pose2DConfig = field(default_factory=Pose2DConfig)
    lift3d: Lifter3DConfig = field(default_factory=Lifter3DConfig)
    stage2d: StageConfig = field(default_factory=StageConfig)
    stage3d: StageConfig = field(
        default_factory=lambda: StageConfig(steps=3000, batch_size=32, checkpoint_every_s=60)
    )
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    lifter_augmented_copies: int = 1
    lifter_depth_missing_p: float = 0.05
    """Chance, per keypoint and training sample, that the 3D-Stage sees its depth as missing
    (so it learns to place a keypoint from the others where the depth image has a hole)."""
    lifter_max_missing_depth_fraction: float = 0.25
    """Written into the 3D-Stage's contract: in a frame set where more than this fraction of the
    keypoints have no depth, those get no 3D position (with ``lifter_depth_missing_p`` 0.05 the
    training rarely hid more than 4 of 17 at once; a blank depth frame is outside it)."""
    backbone_init: str = "random"
    """``random`` or ``imagenet`` (:func:`gaitlab.train.pretrained.load_imagenet_backbone`)."""

    def __post_init__(self) -> None:
        if self.backbone_init not in BACKBONE_INITS:
            raise DatasetError(
                f"backbone init must be one of {', '.join(BACKBONE_INITS)}, "
                f"got {self.backbone_init!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters."""
        return asdict(self)


def pick_device(name: str | None = None) -> torch.device:
    """``cuda`` when available (or asked for), else ``cpu``."""
    if name:
        return torch.device(name)
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def _save(path: Path, state: dict[str, Any]) -> None:
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def _load(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # torch raises many unrelated types for a corrupt file
        raise DatasetError(f"checkpoint {path} cannot be read: {err}") from err


def _progress(run_dir: Path, stage: str, record: dict[str, Any]) -> None:
    with (run_dir / "progress.jsonl").open("a", encoding="utf-8") as fh:
        fh.write(json.dumps({"stage": stage, **record}) + "\n")


def _batch_indices(n: int, batch: int, step: int, seed: int) -> np.ndarray:
    """Samples of a step: consecutive slices of a per-epoch permutation seeded by (seed, epoch)."""
    start = step * batch
    out: list[int] = []
    while len(out) < batch:
        epoch, offset = divmod(start + len(out), n)
        perm = np.random.default_rng([seed, epoch]).permutation(n)
        out.extend(perm[offset : offset + batch - len(out)].tolist())
    return np.asarray(out, dtype=np.intp)


@dataclass(frozen=True)
class _Stage:
    """What one stage brings to the shared training loop (:func:`_train_stage`).

    Attributes
    ----------
    name : str
        For messages: ``2D-Stage``, ``3D-Stage``.
    key : str
        ``pose2d`` / ``lift3d``: the checkpoint ``<run>/<key>.pt``, the ``stage`` of its
        ``progress.jsonl`` lines and the checkpoint's ``<key>_config``.
    config : StageConfig
        Steps, batch size, learning-rate schedule, clipping, seed, checkpoint interval.
    model_config : dict
        The network's parameters, stored in the checkpoint and checked on resume.
    n_samples : int
        Training samples the batches are drawn from.
    make_batch : callable
        ``(indices (batch,), step) → batch``: the samples of a step, on the device.
    batch_loss : callable
        ``(model, batch) → (loss, parts)``: the scalar loss to minimise and a dict of floats
        logged with it (running means in the log line, the step's values in the progress file).
    describe : callable
        ``(loss, running means of parts) → str``: the stage's part of a log line.
    log_every : int
        Steps between progress lines.
    checkpoint_extra : dict
        More entries of the checkpoint (run parameters, training data).
    """

    name: str
    key: str
    config: StageConfig
    model_config: dict[str, Any]
    n_samples: int
    make_batch: Callable[[np.ndarray, int], Any]
    batch_loss: Callable[[torch.nn.Module, Any], tuple[torch.Tensor, dict[str, float]]]
    describe: Callable[[float, dict[str, float]], str]
    log_every: int
    checkpoint_extra: dict[str, Any] = field(default_factory=dict)


def _train_stage(
    stage: _Stage,
    build: Callable[[], ModelT],
    run_dir: Path,
    /,
    *,
    max_seconds: float | None = None,
    stop_at_step: int | None = None,
) -> ModelT:
    """Train (or resume, or load a finished) stage; returns its model in eval mode.

    The model is built by ``build`` after seeding torch with the stage's seed; the checkpoint
    ``<run>/<key>.pt`` (model, optimiser, step, wall and CPU time) is resumed from when it
    exists, rewritten every ``checkpoint_every_s`` and at the end. Each step takes its samples
    from :func:`_batch_indices`, seeds torch by ``(seed, step)`` (dropout), sets the cosine
    learning rate, clips the gradient values and takes an Adam step.
    """
    sc = stage.config
    ckpt_path = run_dir / f"{stage.key}.pt"
    config_key = f"{stage.key}_config"
    torch.manual_seed(sc.seed)
    model = build()
    opt = torch.optim.Adam(model.parameters(), lr=sc.lr, weight_decay=sc.weight_decay)
    step, elapsed, cpu_base = 0, 0.0, 0.0
    cpu_start = time.process_time()
    state = _load(ckpt_path)
    if state is not None:
        if config_key in state and state[config_key] != stage.model_config:
            raise InputError(
                f"checkpoint {ckpt_path} was trained with model {state[config_key]}, "
                f"not {stage.model_config} (use another run folder)"
            )
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        step, elapsed = int(state["step"]), float(state["elapsed_s"])
        cpu_base = float(state.get("cpu_s", 0.0))
        log.info("resuming the %s from %s at step %d of %d", stage.name, ckpt_path, step, sc.steps)

    def save() -> None:
        _save(
            ckpt_path,
            {
                "model": model.state_dict(),
                "optimizer": opt.state_dict(),
                "step": step,
                "elapsed_s": elapsed,
                "cpu_s": cpu_base + time.process_time() - cpu_start,
                config_key: stage.model_config,
                "samples_seen": step * sc.batch_size,
                **stage.checkpoint_extra,
            },
        )

    model.train()
    t_start, t_ckpt = time.monotonic(), time.monotonic()
    base_elapsed, base_step = elapsed, step
    running: dict[str, list[float]] = {}
    while step < sc.steps:
        batch = stage.make_batch(
            _batch_indices(stage.n_samples, sc.batch_size, step, sc.seed), step
        )
        torch.manual_seed(sc.seed * 1_000_003 + step)
        for g in opt.param_groups:
            g["lr"] = sc.lr_at(step)
        loss, parts = stage.batch_loss(model, batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_value_(model.parameters(), sc.clip_value)
        opt.step()
        step += 1
        for name, value in parts.items():
            running.setdefault(name, []).append(value)
        now = time.monotonic()
        elapsed = base_elapsed + (now - t_start)
        if step % stage.log_every == 0 or step == sc.steps:
            rate = (step - base_step) * sc.batch_size / max(now - t_start, 1e-9)
            eta = (sc.steps - step) * sc.batch_size / max(rate, 1e-9)
            means = {name: float(np.mean(values)) for name, values in running.items()}
            running.clear()
            loss_value = float(loss.detach())
            log.info(
                "%s step %d/%d %s, %.1f samples/s, ETA %s",
                stage.name,
                step,
                sc.steps,
                stage.describe(loss_value, means),
                rate,
                _hms(eta),
            )
            _progress(
                run_dir,
                stage.key,
                {
                    "step": step,
                    "loss": loss_value,
                    "lr": sc.lr_at(step),
                    "samples_per_s": rate,
                    "eta_s": eta,
                    "elapsed_s": elapsed,
                    **parts,
                },
            )
        if now - t_ckpt >= sc.checkpoint_every_s:
            save()
            t_ckpt = now
        if stop_at_step is not None and step >= stop_at_step:
            break
        if max_seconds is not None and now - t_start >= max_seconds:
            log.info("%s: time budget reached at step %d; checkpoint saved", stage.name, step)
            break
    if step > base_step or not ckpt_path.is_file():
        # a finished stage loaded again keeps its checkpoint (and the data it was trained on)
        save()
    return model.eval()


def make_2d_batch(
    data: PoseDataset,
    indices: np.ndarray,
    *,
    step: int,
    seed: int,
    augment: AugmentConfig | None,
) -> dict[str, torch.Tensor]:
    """Inputs, targets and heatmaps of a batch (augmented when ``augment`` is given)."""
    xs, uvs, viss, kms, cms = [], [], [], [], []
    for j, i in enumerate(indices):
        x = np.asarray(data.inputs[i], dtype=np.float32)
        uv = data.uv_model_px[i]
        vis = data.supervised[i].copy()  # every keypoint with a target, hidden or not
        if augment is not None:
            rng = np.random.default_rng([seed, step, j])
            x, uv, vis = augment_sample(x, np.nan_to_num(uv), vis, rng, config=augment)
        km, cm = target_heatmaps(
            np.nan_to_num(uv), vis, data.camera_index[i], model_size=MODEL_SIZE
        )
        xs.append(x)
        uvs.append(np.nan_to_num(uv))
        viss.append(vis)
        kms.append(km)
        cms.append(cm)
    return {
        "x": torch.from_numpy(np.stack(xs)),
        "uv": torch.from_numpy(np.stack(uvs).astype(np.float32)),
        "visible": torch.from_numpy(np.stack(viss)),
        "keypoint_maps": torch.from_numpy(np.stack(kms)),
        "connection_maps": torch.from_numpy(np.stack(cms)),
    }


def build_pose2d(config: Pose2DConfig, device: torch.device, *, init: str = "random") -> Pose2D:
    """A 2D-Stage on ``device`` (channels-last memory layout: faster on CPU).

    ``init="imagenet"`` starts the backbone from the ImageNet EfficientNet-lite0
    (:mod:`gaitlab.train.pretrained`); the heads start from random either way.
    """
    model = Pose2D(config)
    if init == "imagenet":
        from gaitlab.train.pretrained import load_imagenet_backbone

        load_imagenet_backbone(model.backbone)
    return model.to(device).to(memory_format=torch.channels_last)  # type: ignore[call-overload]


def train_pose2d(
    data: PoseDataset,
    run_dir: Path | str,
    /,
    *,
    config: RunConfig,
    device: torch.device | None = None,
    max_seconds: float | None = None,
    stop_at_step: int | None = None,
) -> Pose2D:
    """Train (or resume, or just load a finished) 2D-Stage; returns it in eval mode.

    Parameters
    ----------
    data : PoseDataset
        Training samples.
    run_dir : Path
        Run folder: checkpoint ``pose2d.pt`` and ``progress.jsonl``.
    config : RunConfig
    device : torch.device, optional
    max_seconds : float, optional
        Stop (with a checkpoint) after this much wall time; a later call resumes.
    stop_at_step : int, optional
        Stop (with a checkpoint) once this step is reached; a later call resumes.
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    device = device or pick_device()
    sc = config.stage2d

    def make_batch(indices: np.ndarray, step: int) -> dict[str, torch.Tensor]:
        batch = make_2d_batch(data, indices, step=step, seed=sc.seed, augment=config.augment)
        return {name: value.to(device) for name, value in batch.items()}

    def batch_loss(
        model: torch.nn.Module, batch: dict[str, torch.Tensor]
    ) -> tuple[torch.Tensor, dict[str, float]]:
        out = model(batch["x"].contiguous(memory_format=torch.channels_last))
        return pose2d_loss(
            out, batch["uv"], batch["visible"], batch["keypoint_maps"], batch["connection_maps"]
        )

    stage = _Stage(
        name="2D-Stage",
        key="pose2d",
        config=sc,
        model_config=config.pose2d.to_dict(),
        n_samples=len(data),
        make_batch=make_batch,
        batch_loss=batch_loss,
        describe=lambda loss, means: f"loss {loss:.3f} L1 {means['l1_px']:.2f} px",
        log_every=sc.log_every,
        checkpoint_extra={"run_config": config.to_dict(), "training_data": data.describe()},
    )
    return _train_stage(
        stage,
        lambda: build_pose2d(config.pose2d, device, init=config.backbone_init),
        run_dir,
        max_seconds=max_seconds,
        stop_at_step=stop_at_step,
    )


def load_pose2d(checkpoint: Path | str, /, *, device: torch.device | None = None) -> Pose2D:
    """A 2D-Stage from a checkpoint written by :func:`train_pose2d`, in eval mode."""
    state = _load(Path(checkpoint))
    if state is None:
        raise DatasetError(f"checkpoint {checkpoint} does not exist")
    model = build_pose2d(Pose2DConfig(**state["pose2d_config"]), device or torch.device("cpu"))
    model.load_state_dict(state["model"])
    return model.eval()


@torch.no_grad()
def predict_2d(
    model: Pose2D,
    inputs: np.ndarray,
    /,
    *,
    batch_size: int = 32,
    device: torch.device | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Run a torch 2D-Stage on model inputs (N, 2, H, W) → uv (N, 17, 2) model px, conf (N, 17)."""
    device = device or next(model.parameters()).device
    model.eval()
    uvs, confs = [], []
    for s in range(0, len(inputs), batch_size):
        x = torch.from_numpy(np.asarray(inputs[s : s + batch_size], dtype=np.float32)).to(device)
        out = model(x.contiguous(memory_format=torch.channels_last))
        uvs.append(out["uv"].cpu().numpy())
        confs.append(out["conf"].cpu().numpy())
    return np.concatenate(uvs).astype(np.float64), np.concatenate(confs).astype(np.float64)


def lifter_training_set(
    model: Pose2D,
    data: PoseDataset,
    /,
    *,
    config: RunConfig,
    chunk: int = 64,
) -> tuple[np.ndarray, np.ndarray]:
    """Lifter features from the frozen 2D-Stage's outputs, and their 3D targets.

    Each sample is taken once clean and ``config.lifter_augmented_copies`` times with the
    image-level augmentations (no affine, no empty view: they would break the link between the
    pixels and the 3D truth), so the lifter sees 2D errors like those of unseen subjects.
    """
    # No affine and no empty view: both would break the link between pixels and 3D truth.
    aug = replace(config.augment, affine_p=0.0, empty_view_p=0.0)
    feats, targets = [], []
    n = len(data)
    for copy in range(1 + config.lifter_augmented_copies):
        for s in range(0, n, chunk):
            idx = np.arange(s, min(n, s + chunk))
            x = np.asarray(data.inputs[idx], dtype=np.float32)
            if copy > 0:
                for j, i in enumerate(idx):
                    rng = np.random.default_rng([config.stage3d.seed, 7919, copy, int(i)])
                    x[j], _, _ = augment_sample(
                        x[j], np.zeros((17, 2)), np.ones(17, bool), rng, config=aug
                    )
            uv_model, _ = predict_2d(model, x)
            uv_cam, cam = model_to_camera_px(uv_model)
            depth_m, _ = sample_depth(data.depth_frames(idx), uv_cam, cam)
            rigs = data.rigs(idx)
            for j in range(len(idx)):
                feats.append(
                    lifter_features(uv_cam[j : j + 1], cam[j : j + 1], depth_m[j : j + 1], rigs[j])
                )
            targets.append(data.keypoints_posture_m[idx])
    return np.concatenate(feats).astype(np.float32), np.concatenate(targets).astype(np.float32)


def _cached_lifter_set(
    run_dir: Path, build: Callable[[], tuple[np.ndarray, np.ndarray]], /, *, key: str
) -> tuple[np.ndarray, np.ndarray]:
    """The lifter training set of this run's finished 2D-Stage, built once and kept in the run.

    Building it runs the 2D-Stage over every training sample (and an augmented copy), the
    longest part of the 3D-Stage's training on a CPU; a resumed or repeated 3D-Stage reads it
    back from ``<run>/lifter_set.npz`` when it was built for the same ``key`` (the 2D-Stage's
    checkpoint, the data and the copies), and builds it again otherwise.
    """
    path = run_dir / "lifter_set.npz"
    if path.is_file():
        try:
            with np.load(path) as cached:
                if str(cached["key"]) == key:
                    return cached["features"], cached["targets_m"]
        except (OSError, KeyError, ValueError) as err:
            log.info("rebuilding %s: %s", path, err)
        else:
            log.info("rebuilding %s: made for another 2D-Stage, data or copies", path)
    feats, targets = build()
    with atomic_path(path) as tmp, tmp.open("wb") as fh:
        np.savez(fh, features=feats, targets_m=targets, key=np.array(key))
    return feats, targets


def _lifter_set_key(pose2d_checkpoint: Path, data: PoseDataset, config: RunConfig) -> str:
    """What the lifter training set depends on: the 2D-Stage's weights, the data, the copies.

    The weights, not the checkpoint file: a resumed run rewrites the file (its wall and CPU
    time) without changing a weight.
    """
    return (
        f"pose2d weights {_weights_digest(pose2d_checkpoint)}; {data.describe()}; "
        f"{len(data)} samples; "
        f"{config.lifter_augmented_copies} augmented copies, seed {config.stage3d.seed}"
    )


def _weights_digest(checkpoint: Path) -> str:
    """SHA-256 over a checkpoint's model tensors (names, shapes and values, in name order)."""
    state = _load(checkpoint)
    if state is None:
        raise DatasetError(f"checkpoint {checkpoint} does not exist")
    digest = hashlib.sha256()
    for name in sorted(state["model"]):
        tensor = state["model"][name].detach().cpu().contiguous()
        digest.update(f"{name}{tuple(tensor.shape)}{tensor.dtype}".encode())
        digest.update(tensor.numpy().tobytes())
    return digest.hexdigest()


def _hide_depth(features: torch.Tensor, p: float, generator: torch.Generator) -> torch.Tensor:
    """Mark each keypoint's depth missing with chance ``p``.

    As a hole in the depth image would: no depth, no back-projection, the flag set. Columns
    after the keypoints' (the rig's) are left as they are.
    """
    if p <= 0:
        return features
    n_kp = N_POSE_KEYPOINTS * len(LIFTER_FEATURES)
    f = features[:, :n_kp].reshape(features.shape[0], N_POSE_KEYPOINTS, len(LIFTER_FEATURES))
    f = f.clone()
    hide = torch.rand(f.shape[:2], generator=generator) < p
    f[..., LIFTER_DEPTH] = torch.where(hide, 0.0, f[..., LIFTER_DEPTH])
    f[..., LIFTER_DEPTH_MISSING] = torch.where(hide, 1.0, f[..., LIFTER_DEPTH_MISSING])
    f[..., LIFTER_XYZ] = torch.where(hide[..., None], 0.0, f[..., LIFTER_XYZ])
    return torch.cat([f.reshape(features.shape[0], n_kp), features[:, n_kp:]], dim=1)


def with_rig_columns(features: np.ndarray, data: PoseDataset, config: RunConfig, /) -> np.ndarray:
    """The lifter set with each sample's rig features appended, when the 3D-Stage takes them.

    ``features`` holds the dataset's samples once per copy (:func:`lifter_training_set`).
    """
    from gaitlab.pose.keypoints import rig_features

    if not config.lift3d.rig_features:
        return features
    per_session = np.stack([rig_features(s.rig) for s in data.sessions])
    rig = per_session[data.session_of]
    copies = len(features) // len(data)
    return np.concatenate([features, np.tile(rig, (copies, 1))], axis=1).astype(np.float32)


def lifter_windows(data: PoseDataset, config: RunConfig, /) -> np.ndarray | None:
    """For a temporal 3D-Stage, each lifter sample's window: (copies × N, T) sample indices.

    The lifter set holds the dataset's N samples once per copy (clean, then augmented), so a
    window stays within its copy and its recording (:mod:`gaitlab.pose.temporal`). None for
    a 3D-Stage that works frame by frame.
    """
    from gaitlab.pose.temporal import session_window_indices

    cfg = config.lift3d
    if not cfg.temporal:
        return None
    one = session_window_indices(data.session_of, data.time_s, cfg.window_frames, cfg.interval_s)
    n = len(data)
    return np.concatenate([one + copy * n for copy in range(1 + config.lifter_augmented_copies)])


def train_lifter(
    features: np.ndarray,
    targets_m: np.ndarray,
    run_dir: Path | str,
    /,
    *,
    config: RunConfig,
    device: torch.device | None = None,
    windows: np.ndarray | None = None,
) -> Lifter3D | TemporalLifter3D:
    """Train (or resume, or load a finished) 3D-Stage on lifter features; returns it (eval).

    ``windows`` (M, T): for a temporal 3D-Stage, the samples of each sample's window
    (:func:`lifter_windows`); each training sample is then its window of features.
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    device = device or pick_device()
    sc = config.stage3d
    f = torch.from_numpy(np.asarray(features, dtype=np.float32))
    y = torch.from_numpy(np.asarray(targets_m, dtype=np.float32))
    if config.lift3d.temporal and (windows is None or windows.shape[1:] != (
        config.lift3d.window_frames,
    )):
        raise DatasetError(
            f"a temporal 3D-Stage needs each sample's window of {config.lift3d.window_frames} "
            "samples (lifter_windows)"
        )
    win = None if windows is None else torch.from_numpy(np.asarray(windows, dtype=np.int64))

    def inputs(indices: np.ndarray | torch.Tensor) -> torch.Tensor:
        return f[indices] if win is None else f[win[indices]]

    def build() -> Lifter3D | TemporalLifter3D:
        model = build_lifter(config.lift3d).to(device)
        model.start_output_at_mean(inputs(torch.arange(len(y))).to(device), y.to(device))
        return model

    def make_batch(indices: np.ndarray, step: int) -> tuple[torch.Tensor, torch.Tensor]:
        gen = torch.Generator().manual_seed(sc.seed * 1_000_003 + step)
        x = inputs(indices)
        feats = _hide_depth(x.reshape(-1, x.shape[-1]), config.lifter_depth_missing_p, gen)
        return feats.reshape(x.shape).to(device), y[indices].to(device)

    def batch_loss(
        model: torch.nn.Module, batch: tuple[torch.Tensor, torch.Tensor]
    ) -> tuple[torch.Tensor, dict[str, float]]:
        features_batch, targets_batch = batch
        return log_cosh_loss(model(features_batch), targets_batch), {}

    stage = _Stage(
        name="3D-Stage",
        key="lift3d",
        config=sc,
        model_config=config.lift3d.to_dict(),
        n_samples=len(f),
        make_batch=make_batch,
        batch_loss=batch_loss,
        describe=lambda loss, means: f"log-cosh {loss:.4f}",
        log_every=sc.log_every * 20,
    )
    return _train_stage(stage, build, run_dir)


def load_lifter(checkpoint: Path | str, /) -> Lifter3D | TemporalLifter3D:
    """A 3D-Stage from a checkpoint written by :func:`train_lifter`, in eval mode."""
    state = _load(Path(checkpoint))
    if state is None:
        raise DatasetError(f"checkpoint {checkpoint} does not exist")
    # checkpoints from before residual_to_projection existed hold a plain regression
    model = build_lifter(
        Lifter3DConfig(**{"residual_to_projection": False, **state["lift3d_config"]})
    )
    model.load_state_dict(state["model"])
    return model.eval()


def _hms(seconds: float) -> str:
    s = int(max(0, seconds))
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"


def run_training(
    train_roots: list[Path] | list[str],
    run_dir: Path | str,
    /,
    *,
    config: RunConfig,
    device: str | None = None,
    max_seconds_2d: float | None = None,
    export_to: Path | str | None = None,
) -> dict[str, Any]:
    """The whole run: 2D-Stage, lifter features from its frozen outputs, 3D-Stage, export.

    Parameters
    ----------
    train_roots : list of Path
        Session caches (or folders of them) to train on.
    run_dir : Path
        Run folder (checkpoints, progress); running again resumes.
    config : RunConfig
    device : str, optional
        ``cpu`` or ``cuda``; CUDA when available by default.
    max_seconds_2d : float, optional
        Wall-time budget of this call for the 2D-Stage; when it runs out the run stops after a
        checkpoint (no 3D-Stage, no export) and a later call resumes.
    export_to : Path, optional
        Folder for ``pose2d.onnx`` and ``lift3d.onnx`` (default ``<run>/models``).

    Returns
    -------
    dict
        ``finished`` (bool), ``steps_2d``, ``samples_2d``, ``elapsed_2d_s``, ``models`` (folder).
    """
    from gaitlab.pose.onnx import LIFT3D_FILE, POSE2D_FILE
    from gaitlab.train.export import export_lifter, export_pose2d
    from gaitlab.train.models import parameter_count

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    dev = pick_device(device)
    if dev.type == "cpu":
        torch.set_num_threads(max(1, torch.get_num_threads()))
    data = PoseDataset(train_roots)
    log.info("training on %s", data.describe())
    (run_dir / "run.json").write_text(
        json.dumps(
            {"config": config.to_dict(), "training_data": data.describe(), "device": str(dev)},
            indent=2,
        )
    )
    pose2d = train_pose2d(data, run_dir, config=config, device=dev, max_seconds=max_seconds_2d)
    state = torch.load(run_dir / "pose2d.pt", map_location="cpu", weights_only=False)
    result: dict[str, Any] = {
        "steps_2d": int(state["step"]),
        "samples_2d": int(state["samples_seen"]),
        "elapsed_2d_s": float(state["elapsed_s"]),
        "cpu_2d_s": float(state.get("cpu_s", float("nan"))),
        "finished": int(state["step"]) >= config.stage2d.steps,
    }
    if not result["finished"]:
        return result
    pose2d = pose2d.to("cpu").eval()
    done3d = _load(run_dir / "lift3d.pt")
    if done3d is not None and int(done3d["step"]) >= config.stage3d.steps:
        # finished before: train_lifter only loads it, so skip building its features
        feats = np.zeros((1, config.lift3d.n_inputs), np.float32)
        targets = np.zeros((1, N_POSE_KEYPOINTS, 3), np.float32)
        windows = (
            np.zeros((1, config.lift3d.window_frames), np.intp) if config.lift3d.temporal else None
        )
    else:
        feats, targets = _cached_lifter_set(
            run_dir,
            lambda: lifter_training_set(pose2d, data, config=config),
            key=_lifter_set_key(run_dir / "pose2d.pt", data, config),
        )
        feats = with_rig_columns(feats, data, config)
        windows = lifter_windows(data, config)
    lifter = train_lifter(
        feats, targets, run_dir, config=config, device=dev, windows=windows
    ).to("cpu").eval()
    out = Path(export_to) if export_to is not None else run_dir / "models"
    out.mkdir(parents=True, exist_ok=True)
    recipe = (
        f"2D: {result['samples_2d']} sample-steps, batch {config.stage2d.batch_size}, "
        f"Adam {config.stage2d.lr:g} cosine to {config.stage2d.lr_min:g}; "
        f"3D: {config.stage3d.steps * config.stage3d.batch_size} sample-steps"
    )
    export_pose2d(
        pose2d,
        out / POSE2D_FILE,
        training_data=str(state.get("training_data") or data.describe()),
        extra={
            "recipe": recipe,
            "model_config": json.dumps(config.pose2d.to_dict()),
            "parameters": parameter_count(pose2d),
        },
    )
    export_lifter(
        lifter,
        out / LIFT3D_FILE,
        training_data=data.describe(),
        extra={
            "recipe": recipe,
            "model_config": json.dumps(config.lift3d.to_dict()),
            "parameters": parameter_count(lifter),
            "depth_missing_p": config.lifter_depth_missing_p,
            "max_missing_depth_fraction": config.lifter_max_missing_depth_fraction,
        },
    )
    result["models"] = str(out)
    return result
