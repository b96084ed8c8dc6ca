"""Sensor defects of an Orbbec-Astra-like structured-light RGB-D camera.

Depth (uint16 millimetres, 0 = no reading) is made from the renderer's exact depth by:

1. **disparity quantisation**: a structured-light camera measures the disparity
   ``δ = f·b / z`` of the projected pattern with sub-pixel steps (1/8 px here), so the depth
   step grows with the square of the distance, ``Δz ≈ z² Δδ / (f·b)`` — about 3 mm at 1 m and
   27 mm at 3 m for the Astra's 75 mm baseline (Khoshelham & Elberink 2012, Sensors 12:1437,
   for the same principle in the Kinect); a little disparity noise before rounding;
2. **projector shadows**: the projector sits beside the IR camera, so background just beside
   a foreground edge is not lit by the pattern and reads 0; a background pixel is shadowed
   when a nearer pixel within its row's disparity range blocks it: pixel ``u`` is dark when
   ``δ(u + k) − k > δ(u)`` for some ``k > 0`` (in pixels);
3. **edge dropout**: pixels on depth discontinuities drop out with some probability
   (mixed returns at silhouettes);
4. **random dead patches and pixels**: a few elliptical holes (interference) and scattered
   dead pixels;
5. **surfaces that return no pattern**: blotchy holes where the renderer says the surface is
   dark, glossy at a grazing angle or sunlit (``RenderBuffers.dropout_p``);
6. **range limits**: nothing nearer than ``min_range_m`` (the walker's own frame beside the
   gait camera) or beyond ``max_range_m``;
7. **registration borders**: the depth image is registered to the colour camera, which leaves
   bands without data along the image's borders (widths in ``border_px``).

Colour is the renderer's shaded image with exposure, a slight blur (optics), read noise and
8-bit quantisation.

Every random choice comes from the generator passed in, seeded per frame by the caller, so a
session is the same bytes whatever the number of worker processes.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["ColorSensorModel", "DepthSensorModel", "color_image", "depth_image"]


@dataclass(frozen=True)
class DepthSensorModel:
    """Parameters of the depth defects (defaults after the Orbbec Astra's datasheet).

    Attributes
    ----------
    baseline_m : float
        Projector–IR-camera baseline, m.
    subpixel : float
        Disparity step, px.
    disparity_noise_px : float
        Standard deviation of the disparity noise before quantisation, px.
    min_range_m, max_range_m : float
        Working range; outside it the sensor reads 0. The Astra's datasheet gives 0.6–8 m.
    edge_jump_m : float
        A depth step larger than this between neighbours is an edge.
    edge_dropout : float
        Probability that an edge pixel reads 0.
    patches_per_frame : float
        Mean number of elliptical holes per frame.
    patch_radius_px : float
        Mean radius of a hole at 640 px image width.
    dead_pixel_rate : float
        Fraction of scattered dead pixels.
    shadows : bool
        Model the projector's shadows.
    border_px : tuple of int
        Widths of the bands without data that registration to colour leaves along the left,
        right, top and bottom borders, px at 640×480 (the real ASBGo gait frames: ≈ 20, 55,
        16, 30).
    """

    baseline_m: float = 0.075
    subpixel: float = 1.0 / 8.0
    disparity_noise_px: float = 0.04
    min_range_m: float = 0.6
    max_range_m: float = 10.0
    edge_jump_m: float = 0.05
    edge_dropout: float = 0.5
    patches_per_frame: float = 2.0
    patch_radius_px: float = 9.0
    dead_pixel_rate: float = 0.003
    shadows: bool = True
    border_px: tuple[int, int, int, int] = (20, 55, 16, 30)


@dataclass(frozen=True)
class ColorSensorModel:
    """Parameters of the colour image.

    Attributes
    ----------
    exposure : float
        Gain from linear radiance to the 8-bit range.
    noise_dn : float
        Standard deviation of the read noise, in 8-bit steps.
    blur_sigma_px : float
        Gaussian blur of the optics at 640 px width (0 = none).
    """

    exposure: float = 1.0
    noise_dn: float = 2.5
    blur_sigma_px: float = 0.6


def _shadow_mask(disparity: np.ndarray) -> np.ndarray:
    """Pixels in the projector's shadow (projector to the right of the IR camera).

    ``max_{k≥1} δ(u+k) − k = max_{j>u} (δ(j) − j) + u``: a running maximum from the right edge.
    """
    h, w = disparity.shape
    cols = np.arange(w, dtype=np.float32)
    g = disparity - cols
    running = np.maximum.accumulate(g[:, ::-1], axis=1)[:, ::-1]
    blocker = np.full((h, w), -np.inf, dtype=np.float32)
    blocker[:, :-1] = running[:, 1:] + cols[:-1]
    return blocker > disparity + 0.5


def _blotches(dropout_p: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Pixels lost to ``dropout_p``, in blotches a few pixels across rather than salt noise.

    Uniform noise on a grid 6 px apart, enlarged bilinearly, is compared with the chance; the
    enlarged noise is not uniform any more, so the lost fraction follows ``dropout_p`` only
    roughly (it is exact at 0 and 1).
    """
    h, w = dropout_p.shape
    coarse = rng.random((h // 6 + 2, w // 6 + 2), dtype=np.float32)
    noise = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR)
    return noise < dropout_p


def _clear_borders(ok: np.ndarray, border_px: tuple[int, int, int, int]) -> None:
    """Blank the registration bands (widths at 640×480, scaled to the image)."""
    h, w = ok.shape
    left, right, top, bottom = (
        round(b * scale) for b, scale in zip(border_px, (w / 640, w / 640, h / 480, h / 480),
                                                   strict=True)
    )
    ok[:, :left] = False
    ok[:, w - right:] = False
    ok[:top] = False
    ok[h - bottom:] = False


def depth_image(
    depth_m: np.ndarray,
    /,
    *,
    fx_px: float,
    rng: np.random.Generator,
    model: DepthSensorModel = DepthSensorModel(),
    dropout_p: np.ndarray | None = None,
) -> np.ndarray:
    """Turn exact depth into what the sensor reports.

    Parameters
    ----------
    depth_m : ndarray of float, shape (H, W)
        Exact depth from the renderer, m; ``inf`` where nothing is hit.
    fx_px : float
        Focal length at this image size, px (sets the disparity scale).
    rng : Generator
        Per-frame generator.
    model : DepthSensorModel
    dropout_p : ndarray of float32, shape (H, W), optional
        Chance per pixel that the surface returns no pattern (from the renderer).

    Returns
    -------
    ndarray of uint16, shape (H, W)
        Millimetres, 0 = no reading.
    """
    z = np.asarray(depth_m, dtype=np.float32)
    h, w = z.shape
    scale = w / 640.0
    fb = np.float32(fx_px * model.baseline_m)
    with np.errstate(divide="ignore"):
        disparity = fb / z  # 0 where nothing was hit (z = inf)
    # Uniform noise of the same standard deviation: it only dithers the quantisation, and
    # draws much faster than Gaussian noise (docs/measurements.md).
    sigma = np.float32(model.disparity_noise_px * scale * np.sqrt(12.0))
    noisy = disparity + sigma * (rng.random((h, w), dtype=np.float32) - np.float32(0.5))
    step = np.float32(model.subpixel * scale)
    quantised = np.round(noisy * (1 / step)) * step
    ok = (z >= model.min_range_m) & (z <= model.max_range_m) & (quantised > 0)
    if model.shadows:
        ok &= ~_shadow_mask(disparity)
    # Edge dropout: a depth step to a neighbour (3×3 max minus min) beyond edge_jump_m.
    zf = np.minimum(z, np.float32(1e3))
    kernel = np.ones((3, 3), np.uint8)
    edge = (cv2.dilate(zf, kernel) - cv2.erode(zf, kernel)) > model.edge_jump_m
    ey, ex = np.nonzero(edge)
    drop = rng.random(ey.size) < model.edge_dropout
    ok[ey[drop], ex[drop]] = False
    # Holes and dead pixels.
    n_holes = int(rng.poisson(model.patches_per_frame))
    if n_holes:
        holes = np.zeros((h, w), dtype=np.uint8)
        for _ in range(n_holes):
            centre = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            axes = tuple(
                max(1, int(rng.exponential(model.patch_radius_px * scale))) for _ in range(2)
            )
            cv2.ellipse(holes, centre, axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
        ok &= holes == 0
    n_dead = int(rng.binomial(h * w, model.dead_pixel_rate))
    ok.reshape(-1)[rng.integers(0, h * w, n_dead)] = False
    if dropout_p is not None:
        ok &= ~_blotches(dropout_p, rng)
    _clear_borders(ok, model.border_px)
    with np.errstate(divide="ignore", invalid="ignore"):
        mm = np.round(np.float32(fb * 1000.0) / quantised)
    # Range-limited depth fits uint16 (≤ 10 m = 10 000 mm).
    return np.where(ok, mm, 0).astype(np.uint16)


def color_image(
    radiance: np.ndarray,
    /,
    *,
    rng: np.random.Generator,
    model: ColorSensorModel = ColorSensorModel(),
) -> np.ndarray:
    """Turn the renderer's shaded colour into an 8-bit RGB image.

    Parameters
    ----------
    radiance : ndarray of float32, shape (H, W, 3)
        Shaded linear RGB, about [0, 1].
    rng : Generator
        Per-frame generator.
    model : ColorSensorModel

    Returns
    -------
    ndarray of uint8, shape (H, W, 3)
    """
    img: np.ndarray = np.asarray(radiance, dtype=np.float32) * np.float32(255.0 * model.exposure)
    h, w = img.shape[:2]
    sigma = model.blur_sigma_px * w / 640.0
    if sigma > 0.2:
        img = cv2.GaussianBlur(img, (0, 0), sigma)
    if model.noise_dn > 0:
        # Noise drawn at a quarter of the pixels' count and enlarged (close to a sensor's
        # slightly correlated, demosaicked noise); triangular — the difference of two uniform
        # draws, std noise_dn — which is near Gaussian and far cheaper to draw.
        shape = (h // 2 + 1, w // 2 + 1, 3)
        small = rng.random(shape, dtype=np.float32) - rng.random(shape, dtype=np.float32)
        small *= np.float32(model.noise_dn * np.sqrt(6.0))
        small += np.float32(0.5)  # rounding offset of the conversion below
        noise = cv2.resize(small, (w // 2 * 2 + 2, h // 2 * 2 + 2),
                           interpolation=cv2.INTER_NEAREST)[:h, :w]
        img += noise
    else:
        img += np.float32(0.5)
    return np.clip(img, 0, 255).astype(np.uint8)
