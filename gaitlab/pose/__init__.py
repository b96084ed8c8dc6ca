"""Pose estimation at run time: pre-processing, the two ONNX stages, post-processing, metrics.

onnxruntime only; nothing here imports PyTorch (that is :mod:`gaitlab.train`).
"""

from gaitlab.pose.onnx import (
    ModelContract,
    PoseContracts,
    PoseEstimate,
    PoseEstimator,
    PoseObservation,
    load_default_models,
    read_contract,
)
from gaitlab.pose.preprocess import (
    MODEL_SIZE,
    camera_to_model_px,
    model_to_camera_px,
    preprocess_frame_set,
)
from gaitlab.pose.projection import projection_raw

__all__ = [
    "MODEL_SIZE",
    "ModelContract",
    "PoseContracts",
    "PoseEstimate",
    "PoseEstimator",
    "PoseObservation",
    "camera_to_model_px",
    "load_default_models",
    "model_to_camera_px",
    "preprocess_frame_set",
    "projection_raw",
    "read_contract",
]
