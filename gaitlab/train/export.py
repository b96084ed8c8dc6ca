"""Export of the trained stages to ONNX (opset 17) with gaitlab's metadata contract.

``torch.onnx.export(..., dynamo=False)`` (the TorchScript exporter: the dynamo one keeps opset
18), batch axis dynamic, the contract of :mod:`gaitlab.pose.onnx` written into the model's
``metadata_props``, then ``onnx.checker`` and a parity check of onnxruntime against torch.
"""

from __future__ import annotations

import io
import logging
import subprocess
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from gaitlab import __version__
from gaitlab.errors import ModelError
from gaitlab.io.atomic import atomic_path
from gaitlab.pose.keypoints import DEPTH_WINDOW_PX, LIFTER_FEATURES, RIG_FEATURES
from gaitlab.pose.onnx import (
    CHANNELS,
    CONTRACT_VERSION,
    OUTPUTS_2D,
    OUTPUTS_3D,
    STAGE_2D,
    STAGE_3D,
    connection_names,
)
from gaitlab.pose.preprocess import DEPTH_RANGE_M, MODEL_SIZE, N_CHANNELS
from gaitlab.skeleton import POSE_KEYPOINTS
from gaitlab.train.models import Lifter3D, Pose2D, Pose2DExport, TemporalLifter3D

log = logging.getLogger(__name__)
OPSET = 17


def git_hash() -> str:
    """The repository's commit hash, or ``unknown`` outside a git checkout."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
        )
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def contract_metadata(
    stage: str, *, training_data: str, extra: dict[str, Any] | None = None
) -> dict[str, str]:
    """The metadata contract of a stage (keys of :data:`gaitlab.pose.onnx.REQUIRED_KEYS`)."""
    meta = {
        "gaitlab_contract": CONTRACT_VERSION,
        "stage": stage,
        "input_size_hw": f"{MODEL_SIZE[0]},{MODEL_SIZE[1]}",
        "channels": CHANNELS,
        "depth_range_m": repr(DEPTH_RANGE_M),
        "keypoints": ",".join(POSE_KEYPOINTS),
        "output_frame": "model_image_px" if stage == STAGE_2D else "posture_camera",
        "training_data": training_data,
        "version": __version__,
        "git_hash": git_hash(),
    }
    if stage == STAGE_2D:
        meta["connections"] = connection_names()
        meta["heatmap_stride"] = "2"
    else:
        meta["lifter_features"] = ",".join(LIFTER_FEATURES)
        meta["depth_window_px"] = str(DEPTH_WINDOW_PX)
    for k, v in (extra or {}).items():
        meta[k] = str(v)
    return meta


def _write_onnx(
    module: torch.nn.Module,
    example: torch.Tensor,
    path: Path,
    *,
    input_name: str,
    outputs: tuple[str, ...],
    metadata: dict[str, str],
) -> None:
    import onnx

    module = module.eval()
    buf = io.BytesIO()
    dynamic = {input_name: {0: "batch"}, **{o: {0: "batch"} for o in outputs}}
    # The TorchScript exporter is deprecated in favour of dynamo, which cannot write opset 17.
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            module,
            (example,),
            buf,  # type: ignore[arg-type]  # a binary file object is accepted at run time
            input_names=[input_name],
            output_names=list(outputs),
            dynamic_axes=dynamic,
            opset_version=OPSET,
            dynamo=False,
        )
    proto = onnx.load_from_string(buf.getvalue())
    for key, value in metadata.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    proto.producer_name = "gaitlab"
    proto.producer_version = __version__
    try:
        onnx.checker.check_model(proto)
    except onnx.checker.ValidationError as err:
        raise ModelError(f"exported model for {path} fails onnx.checker: {err}") from err
    with atomic_path(path) as tmp:
        onnx.save(proto, str(tmp))


def export_pose2d(
    model: Pose2D, path: Path | str, /, *, training_data: str, extra: dict[str, Any] | None = None
) -> Path:
    """Export the 2D-Stage to ``path`` with its contract; returns the path."""
    path = Path(path)
    example = torch.zeros(1, N_CHANNELS, *MODEL_SIZE)
    _write_onnx(
        Pose2DExport(model).eval(),
        example,
        path,
        input_name="input",
        outputs=OUTPUTS_2D,
        metadata=contract_metadata(STAGE_2D, training_data=training_data, extra=extra),
    )
    return path


def export_lifter(
    model: Lifter3D | TemporalLifter3D,
    path: Path | str,
    /,
    *,
    training_data: str,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Export the 3D-Stage to ``path`` with its contract; returns the path.

    A temporal 3D-Stage takes windows (N, T, 17 × 7) and its contract says how they are made
    (``temporal_window_frames`` T, ``temporal_interval_s``; :mod:`gaitlab.pose.temporal`); one
    that takes the rig has its 18 features after the keypoints' and names them
    (``rig_features``).
    """
    path = Path(path)
    cfg = model.config
    n_feat = cfg.n_inputs
    example = torch.zeros(2, cfg.window_frames, n_feat) if cfg.temporal else torch.zeros(2, n_feat)
    window: dict[str, Any] = (
        {"temporal_window_frames": cfg.window_frames, "temporal_interval_s": repr(cfg.interval_s)}
        if cfg.temporal
        else {}
    )
    if cfg.rig_features:
        window["rig_features"] = ",".join(RIG_FEATURES)
    _write_onnx(
        model.eval(),
        example,
        path,
        input_name="features",
        outputs=OUTPUTS_3D,
        metadata=contract_metadata(
            STAGE_3D, training_data=training_data, extra={**window, **(extra or {})}
        ),
    )
    return path


def parity_2d(model: Pose2D, path: Path | str, x: np.ndarray, /) -> dict[str, float]:
    """Max abs difference of each output between torch and onnxruntime on inputs ``x``."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    with torch.no_grad():
        ref = Pose2DExport(model).eval()(torch.from_numpy(np.asarray(x, dtype=np.float32)))
    got = sess.run(list(OUTPUTS_2D), {"input": np.asarray(x, dtype=np.float32)})
    return {
        n: float(np.abs(r.numpy() - g).max()) for n, r, g in zip(OUTPUTS_2D, ref, got, strict=True)
    }


def parity_3d(model: Lifter3D | TemporalLifter3D, path: Path | str, f: np.ndarray, /) -> float:
    """Max abs difference (m) of the 3D-Stage between torch and onnxruntime on its inputs ``f``.

    ``f``: features (N, 17 × 7), or windows (N, T, 17 × 7) for a temporal 3D-Stage.
    """
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    with torch.no_grad():
        ref = model.eval()(torch.from_numpy(np.asarray(f, dtype=np.float32))).numpy()
    got = sess.run(None, {"features": np.asarray(f, dtype=np.float32)})[0]
    return float(np.abs(ref - got).max())
