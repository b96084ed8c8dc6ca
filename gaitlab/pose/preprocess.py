"""Pre-processing of one frame set into the 2D-Stage's input tensor, and the pixel mapping back.

This is the one pre-processing function of gaitlab: training (``gaitlab.train.dataset``) and
``gaitlab analyze`` both call :func:`preprocess_frame_set`, so a model sees at run time exactly
what it saw in training (docs/design.md, "Model input"; Palermo et al., "Input Frames").

The model image is the posture frame stacked above the gait frame (640×960 px), resized to
W × H = 128 × 224. Keypoint coordinates of the 2D-Stage are pixels (u, v) of that stacked model
image; :func:`model_to_camera_px` and :func:`camera_to_model_px` convert them to and from the
640×480 pixels of the camera each keypoint lies in (pixel-centre convention, as
:meth:`gaitlab.calibration.Intrinsics.scaled`).
"""

from __future__ import annotations

from typing import Final

import cv2
import numpy as np

from gaitlab.errors import InputError

CAMERA_SIZE: Final[tuple[int, int]] = (480, 640)
"""(height, width) of each camera's images, px."""
MODEL_SIZE: Final[tuple[int, int]] = (224, 128)
"""(height, width) of the model input, px."""
DEPTH_RANGE_M: Final[float] = 10.0
"""Depth that maps to 1.0 in the model input, m."""
N_CHANNELS: Final[int] = 2
"""Input channels: 0 grayscale image, 1 depth."""


HALF_CAMERA_SIZE: Final[tuple[int, int]] = (CAMERA_SIZE[0] // 2, CAMERA_SIZE[1] // 2)
"""(height, width) of a grayscale image decoded at half size (JPEG's scaled decoding), px."""


def _check_image(name: str, image: np.ndarray | None, *, depth: bool) -> np.ndarray | None:
    if image is None:
        if depth:
            raise InputError(f"{name} is required (a (480, 640) uint16 depth image in mm)")
        return None
    a = np.asarray(image)
    if depth:
        if a.shape != CAMERA_SIZE:
            raise InputError(f"{name} must have shape {CAMERA_SIZE} (depth in mm), got {a.shape}")
        return a
    if a.shape in (CAMERA_SIZE, HALF_CAMERA_SIZE, (*CAMERA_SIZE, 3)):
        return a
    raise InputError(
        f"{name} must have shape {(*CAMERA_SIZE, 3)} (rgb8), {CAMERA_SIZE} (mono) or "
        f"{HALF_CAMERA_SIZE} (mono at half size), got {a.shape}"
    )


def _gray01(image: np.ndarray) -> np.ndarray:
    """A camera's image as float32 gray in [0, 1], in one pass over the pixels."""
    if image.ndim == 3:
        image = cv2.cvtColor(np.ascontiguousarray(image, dtype=np.uint8), cv2.COLOR_RGB2GRAY)
    if image.dtype == np.uint8:
        # the same IEEE operations as astype(float32) / 255, without the intermediate copy
        return np.divide(image, np.float32(255.0), dtype=np.float32)
    return np.clip(image.astype(np.float32), 0.0, 1.0)


def _resize_into(image: np.ndarray, out: np.ndarray, interpolation: int) -> None:
    """Resize ``image`` to ``out``'s (height, width) and write it there."""
    height, width = out.shape
    result = cv2.resize(
        np.ascontiguousarray(image), (width, height), dst=out, interpolation=interpolation
    )
    if result is not out and not np.shares_memory(result, out):  # OpenCV wrote elsewhere
        out[:] = result


def preprocess_frame_set(
    posture_color: np.ndarray | None,
    posture_depth_mm: np.ndarray,
    gait_color: np.ndarray | None,
    gait_depth_mm: np.ndarray,
    /,
    *,
    size: tuple[int, int] = MODEL_SIZE,
    depth_range_m: float = DEPTH_RANGE_M,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Turn the four images of a frame set into the 2D-Stage's input.

    Parameters
    ----------
    posture_color, gait_color : ndarray, shape (480, 640, 3) or (480, 640) or (240, 320), or None
        Colour images, uint8 RGB or gray; (240, 320) is gray decoded at half size
        (:func:`gaitlab.bags.images.decode_compressed_color` with ``jpeg_half``). ``None``
        (depth-only data such as the Smart Walker Database) gives a zero image channel, which
        the models are trained to cope with.
    posture_depth_mm, gait_depth_mm : ndarray, shape (480, 640), uint16
        Depth registered to colour, millimetres, 0 where the sensor has no reading.
    size : (int, int)
        (height, width) of the model input, px.
    depth_range_m : float
        Depth that maps to 1.0; deeper readings are clipped to 1.
    out : ndarray, shape (2, H, W), float32, optional
        Where to write the result (a slot of a batch), instead of a new array.

    Returns
    -------
    ndarray, shape (2, H, W), float32
        Channel 0: grayscale in [0, 1]; channel 1: depth / ``depth_range_m`` in [0, 1]
        (0 = no reading). Posture camera in the top half, gait camera in the bottom half.

    Notes
    -----
    Resizing uses OpenCV's area interpolation for the image and nearest-neighbour for depth,
    as the paper does ("Implementation Details"), so no depth value is invented between the
    person and the background. With an even H each camera fills exactly one half of the model
    image, so each is resized on its own into its half (the same pixels as resizing the stacked
    640 × 960 image, without building it); with an odd H the row across the seam mixes both
    cameras, and the stacked image is resized.
    """
    if not (depth_range_m > 0):
        raise InputError(f"depth_range_m must be positive, got {depth_range_m!r}")
    pc = _check_image("posture_color", posture_color, depth=False)
    gc = _check_image("gait_color", gait_color, depth=False)
    pd = _check_image("posture_depth_mm", posture_depth_mm, depth=True)
    gd = _check_image("gait_depth_mm", gait_depth_mm, depth=True)
    assert pd is not None and gd is not None
    height, width = size
    if out is None:
        out = np.empty((N_CHANNELS, height, width), dtype=np.float32)
    elif out.shape != (N_CHANNELS, height, width) or out.dtype != np.float32:
        raise InputError(
            f"out must be float32 with shape {(N_CHANNELS, height, width)}, got {out.dtype} "
            f"with shape {out.shape}"
        )
    depth_small = np.empty((height, width), dtype=np.uint16)
    if height % 2 == 0:
        half = height // 2
        for rows, color, depth in ((slice(0, half), pc, pd), (slice(half, height), gc, gd)):
            if color is None:
                out[0, rows] = 0.0
            else:
                _resize_into(_gray01(color), out[0, rows], cv2.INTER_AREA)
            _resize_into(depth, depth_small[rows], cv2.INTER_NEAREST)
    else:
        grays = [
            np.zeros(CAMERA_SIZE, np.float32) if c is None
            else cv2.resize(_gray01(c), CAMERA_SIZE[::-1], interpolation=cv2.INTER_AREA)
            if c.shape[:2] != CAMERA_SIZE else _gray01(c)
            for c in (pc, gc)
        ]
        _resize_into(np.concatenate(grays, axis=0), out[0], cv2.INTER_AREA)
        _resize_into(np.concatenate([pd, gd], axis=0), depth_small, cv2.INTER_NEAREST)
    np.divide(depth_small, np.float32(1000.0 * depth_range_m), out=out[1], dtype=np.float32)
    np.clip(out[1], 0.0, 1.0, out=out[1])
    return out


def model_to_camera_px(
    uv_model: np.ndarray,
    /,
    *,
    size: tuple[int, int] = MODEL_SIZE,
) -> tuple[np.ndarray, np.ndarray]:
    """Map (u, v) in the stacked model image to (u, v) in the 640×480 camera image.

    Parameters
    ----------
    uv_model : ndarray, shape (..., 2)
        Pixel coordinates in the model image (H × W = ``size``).
    size : (int, int)
        (height, width) of the model image.

    Returns
    -------
    uv_camera_px : ndarray, shape (..., 2)
        Pixel coordinates in the camera the keypoint falls in.
    camera_index : ndarray of int8, shape (...)
        0 for the posture camera (top half), 1 for the gait camera (bottom half).
    """
    uv = np.asarray(uv_model, dtype=np.float64)
    height, width = size
    sx = width / CAMERA_SIZE[1]
    sy = height / (2 * CAMERA_SIZE[0])
    u = (uv[..., 0] + 0.5) / sx - 0.5
    v_stacked = (uv[..., 1] + 0.5) / sy - 0.5
    camera = (v_stacked >= CAMERA_SIZE[0] - 0.5).astype(np.int8)
    v = v_stacked - camera.astype(np.float64) * CAMERA_SIZE[0]
    return np.stack([u, v], axis=-1), camera


def camera_to_model_px(
    uv_camera_px: np.ndarray,
    camera_index: np.ndarray | int,
    /,
    *,
    size: tuple[int, int] = MODEL_SIZE,
) -> np.ndarray:
    """Inverse of :func:`model_to_camera_px`: camera pixels (..., 2) to model-image pixels."""
    uv = np.asarray(uv_camera_px, dtype=np.float64)
    cam = np.asarray(camera_index, dtype=np.int64)
    height, width = size
    sx = width / CAMERA_SIZE[1]
    sy = height / (2 * CAMERA_SIZE[0])
    u = (uv[..., 0] + 0.5) * sx - 0.5
    v = (uv[..., 1] + cam * CAMERA_SIZE[0] + 0.5) * sy - 0.5
    return np.stack([u, v], axis=-1)
