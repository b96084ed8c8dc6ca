"""Train-time augmentation of the 2D-Stage's samples (Palermo et al., "Implementation Details").

Per sample, drawn from a seeded :class:`numpy.random.Generator` so a run is reproducible:

- an affine transform (scale, rotation, shift) of both channels and the keypoints (nearest
  neighbour for depth, so no depth is invented; as the paper notes this makes the depth slightly
  incoherent with the geometry, which it found worth it);
- brightness, contrast and Gaussian noise on the image channel;
- pixel dropout on the depth channel (dead pixels);
- synthetic occluders (Sárándi et al. 2018): random boxes and ellipses painted into the image
  with their depth dropped;
- removal of the whole image channel, so the model also works on depth-only data;
- an empty view: one camera's half of the input blanked (no image, no depth) with its
  keypoints' targets removed, so that a camera that sees no one yields no confident keypoints.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class AugmentConfig:
    """Probabilities and ranges of the augmentations."""

    affine_p: float = 0.7
    scale_range: tuple[float, float] = (0.85, 1.15)
    rotation_deg: float = 10.0
    shift_px: float = 10.0
    photometric_p: float = 0.8
    brightness: float = 0.2
    contrast: float = 0.3
    noise_std: float = 0.03
    depth_dropout_p: float = 0.5
    depth_dropout_rate: float = 0.05
    occluder_p: float = 0.4
    max_occluders: int = 3
    remove_image_p: float = 0.2
    empty_view_p: float = 0.0

    def to_dict(self) -> dict[str, object]:
        """JSON-ready parameters."""
        return asdict(self)


def augment_sample(
    x: np.ndarray,
    uv_model: np.ndarray,
    visible: np.ndarray,
    rng: np.random.Generator,
    /,
    *,
    config: AugmentConfig | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Augment one 2D-Stage sample.

    Parameters
    ----------
    x : ndarray, shape (2, H, W), float32
        Model input (gray, depth).
    uv_model : ndarray, shape (17, 2)
        True keypoints in model pixels.
    visible : ndarray of bool, shape (17,)
    rng : Generator

    Returns
    -------
    x, uv_model, visible
        New arrays; keypoints moved out of the image by the affine become invisible.
    """
    cfg = config or AugmentConfig()
    x = x.astype(np.float32, copy=True)
    uv = uv_model.astype(np.float64, copy=True)
    vis = visible.copy()
    _, h, w = x.shape
    if rng.random() < cfg.affine_p:
        scale = rng.uniform(*cfg.scale_range)
        angle = rng.uniform(-cfg.rotation_deg, cfg.rotation_deg)
        m = np.asarray(
            cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), angle, scale), dtype=np.float64
        )
        m[:, 2] += rng.uniform(-cfg.shift_px, cfg.shift_px, size=2)
        x[0] = cv2.warpAffine(
            x[0], m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        x[1] = cv2.warpAffine(
            x[1], m, (w, h), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        uv = uv @ m[:, :2].T + m[:, 2]
        vis &= (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
    if rng.random() < cfg.photometric_p:
        c = 1.0 + rng.uniform(-cfg.contrast, cfg.contrast)
        b = rng.uniform(-cfg.brightness, cfg.brightness)
        mean = float(x[0].mean())
        x[0] = (x[0] - mean) * c + mean + b
        x[0] += rng.normal(0.0, cfg.noise_std * rng.random(), size=x[0].shape).astype(np.float32)
        np.clip(x[0], 0.0, 1.0, out=x[0])
    if rng.random() < cfg.depth_dropout_p:
        drop = rng.random(size=x[1].shape) < cfg.depth_dropout_rate * rng.random() * 2
        x[1][drop] = 0.0
    if rng.random() < cfg.occluder_p:
        for _ in range(int(rng.integers(1, cfg.max_occluders + 1))):
            mask = np.zeros((h, w), dtype=np.uint8)
            cx, cy = rng.uniform(0, w), rng.uniform(0, h)
            ax, ay = rng.uniform(4, w / 5), rng.uniform(4, h / 8)
            if rng.random() < 0.5:
                cv2.ellipse(
                    mask,
                    (int(cx), int(cy)),
                    (int(ax), int(ay)),
                    float(rng.uniform(0, 180)),
                    0,
                    360,
                    1,
                    -1,
                )
            else:
                cv2.rectangle(
                    mask, (int(cx - ax), int(cy - ay)), (int(cx + ax), int(cy + ay)), 1, -1
                )
            on = mask.astype(bool)
            x[0][on] = rng.uniform(0.0, 1.0)
            x[1][on] = 0.0
    if rng.random() < cfg.remove_image_p:
        x[0] = 0.0
    if cfg.empty_view_p > 0 and rng.random() < cfg.empty_view_p:
        x, vis = _empty_view(x, uv, vis, posture=bool(rng.random() < 0.5))
    return x, uv, vis


def _empty_view(
    x: np.ndarray, uv: np.ndarray, vis: np.ndarray, *, posture: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Blank the posture (top) or gait (bottom) half; its keypoints lose their targets."""
    half = x.shape[1] // 2
    rows = slice(0, half) if posture else slice(half, None)
    x[:, rows] = 0.0
    in_half = (uv[:, 1] < half - 0.5) if posture else (uv[:, 1] >= half - 0.5)
    return x, vis & ~in_half
