"""The simulated surroundings: floor, corridor walls, ceiling, the walker's frame and the light.

Everything here is fixed in the walker frame (x forward, y left, z up; origin on the floor below
the posture camera) except for the textures of floor and walls, which scroll past by the
distance the walker has travelled. On a straight path the corridor walls are planes parallel
to the walking direction; when cornering they are vertical cylinders about the turn's centre
(the walker follows a circle concentric with them), so the corridor stays put in the walker
frame in both cases.

The walker's own frame parts that the cameras can see are capsules: the two handles (where the
subject's hands rest), the uprights below them and the base tubes along the floor.

Simplifications: when cornering, the floor texture slides along x by the distance travelled
rather than turning with the walker; the light is fixed to the walker frame (it does not move
as the walker turns); the corridor has no end wall (beyond the sensor's 10 m range it reads 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gaitlab.simulate.body import Capsules

__all__ = ["Lighting", "Scene", "WalkerFrame", "draw_scene", "walker_frame_capsules"]


@dataclass(frozen=True)
class Lighting:
    """Ambient plus one directional light (fixed in the walker frame).

    Attributes
    ----------
    ambient : float
        Ambient intensity (fraction of full exposure).
    diffuse : float
        Intensity of the directional light.
    direction_walker : tuple of float
        Unit vector towards the light, walker frame.
    tint_rgb : tuple of float
        Colour of the light (white balance), multiplies every channel.
    """

    ambient: float
    diffuse: float
    direction_walker: tuple[float, float, float]
    tint_rgb: tuple[float, float, float]


@dataclass(frozen=True)
class WalkerFrame:
    """Where the walker's frame parts are, walker frame, metres.

    Attributes
    ----------
    handle_left_m, handle_right_m : tuple of float
        Centre of each handle grip (the subject's hands rest there).
    base_half_width_m : float
        Lateral distance of the base tubes from the midline.
    base_rear_x_m : float
        x of the rear end of the base tubes (the rear wheels), negative: behind the cameras.
    tube_radius_m : float
    """

    handle_left_m: tuple[float, float, float]
    handle_right_m: tuple[float, float, float]
    base_half_width_m: float = 0.34
    base_rear_x_m: float = -0.45
    tube_radius_m: float = 0.016


# Labels of the scene's surfaces in the renderer's label buffer (0 = nothing in range).
FLOOR_LABEL = 1
WALL_LABEL = 2
CEILING_LABEL = 3
WALKER_LABEL = 4
BODY_LABEL_BASE = 10
"""Body pixels are labelled ``BODY_LABEL_BASE + index into body.BODY_PARTS``."""


@dataclass(frozen=True)
class Scene:
    """One session's surroundings.

    Attributes
    ----------
    path : str
        ``straight``, ``left`` or ``right``.
    turn_radius_m : float
        Radius of the walker's circle when cornering.
    wall_left_m, wall_right_m : float
        Distance of the left and right corridor walls from the walker's path, m.
    ceiling_m : float
        Ceiling height, m.
    floor_texture : ndarray, shape (Hf, Wf, 3), float32
        Floor albedo, texel ``floor_texel_m`` (axis 0 along y, axis 1 along x; wraps).
    wall_texture : ndarray, shape (Hw, Ww, 3), float32
        Wall albedo (axis 0 height from the floor, axis 1 along the wall; wraps).
    floor_texel_m, wall_texel_m : float
    walker : WalkerFrame
    lighting : Lighting
    """

    path: str
    turn_radius_m: float
    wall_left_m: float
    wall_right_m: float
    ceiling_m: float
    floor_texture: np.ndarray
    wall_texture: np.ndarray
    floor_texel_m: float
    wall_texel_m: float
    walker: WalkerFrame
    lighting: Lighting
    walker_albedo: tuple[float, float, float] = (0.55, 0.57, 0.6)


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], cell: int) -> np.ndarray:
    """Band-limited noise in [-1, 1]: random values on a coarse grid, bicubically enlarged."""
    coarse = rng.uniform(-1.0, 1.0, (shape[0] // cell + 2, shape[1] // cell + 2)).astype(np.float32)
    big = cv2.resize(coarse, (coarse.shape[1] * cell, coarse.shape[0] * cell),
                     interpolation=cv2.INTER_CUBIC)
    return big[: shape[0], : shape[1]]


def _floor_texture(rng: np.random.Generator, texel_m: float) -> np.ndarray:
    h, w = 512, 1024  # 5.12 m across, 10.24 m along at 1 cm
    base = np.array(rng.choice([[0.62, 0.6, 0.55], [0.45, 0.47, 0.5], [0.7, 0.66, 0.6],
                                [0.5, 0.42, 0.35]]), dtype=np.float32)
    base = base * np.float32(rng.uniform(0.85, 1.1))
    tex = np.empty((h, w, 3), dtype=np.float32)
    tex[:] = base
    noise = 0.08 * _smooth_noise(rng, (h, w), 16) + 0.04 * _smooth_noise(rng, (h, w), 3)
    tex *= (1.0 + noise)[..., None]
    tile_px = int(np.rint(rng.choice([0.3, 0.4, 0.5, 0.6]) / texel_m))
    n_y, n_x = h // tile_px + 1, w // tile_px + 1
    tint = 1.0 + rng.uniform(-0.06, 0.06, (n_y, n_x)).astype(np.float32)
    yy, xx = np.mgrid[0:h, 0:w]
    tex *= tint[yy // tile_px, xx // tile_px][..., None]
    grout = ((yy % tile_px) < 1) | ((xx % tile_px) < 1)
    tex[grout] *= 0.55
    return np.clip(tex, 0.0, 1.0)


def _wall_texture(rng: np.random.Generator, texel_m: float) -> np.ndarray:
    h, w = 150, 512  # 3 m high, 10.24 m along at 2 cm
    base = np.array(rng.choice([[0.85, 0.84, 0.78], [0.75, 0.8, 0.85], [0.86, 0.78, 0.68],
                                [0.7, 0.75, 0.68]]), dtype=np.float32)
    tex = np.empty((h, w, 3), dtype=np.float32)
    tex[:] = base * np.float32(rng.uniform(0.85, 1.05))
    tex *= (1.0 + 0.05 * _smooth_noise(rng, (h, w), 8))[..., None]
    # Skirting board, a handrail band, doors and posters at random places along the wall.
    skirting = int(0.1 / texel_m)
    tex[:skirting] = np.array([0.3, 0.28, 0.26], dtype=np.float32)
    rail = int(0.9 / texel_m)
    tex[rail : rail + 3] = np.array([0.5, 0.35, 0.2], dtype=np.float32)
    x = int(rng.integers(0, 60))
    while x < w - 60:
        if rng.random() < 0.5:
            dw, dh = int(0.9 / texel_m), int(2.05 / texel_m)
            colour = np.array(rng.choice([[0.45, 0.3, 0.2], [0.6, 0.6, 0.62], [0.3, 0.4, 0.55]]),
                              dtype=np.float32)
            tex[:dh, x : x + dw] = colour
            tex[:dh, x : x + 2] *= 0.5
            tex[:dh, x + dw - 2 : x + dw] *= 0.5
            x += dw
        else:
            pw, ph = int(rng.uniform(0.4, 0.8) / texel_m), int(rng.uniform(0.5, 0.9) / texel_m)
            y0 = int(rng.uniform(1.1, 1.6) / texel_m)
            tex[y0 : y0 + ph, x : x + pw] = rng.uniform(0.1, 0.95, 3).astype(np.float32)
            x += pw
        x += int(rng.uniform(1.0, 3.0) / texel_m)
    return np.clip(tex, 0.0, 1.0)


def draw_scene(
    rng: np.random.Generator,
    /,
    *,
    path: str,
    turn_radius_m: float,
    walker: WalkerFrame,
) -> Scene:
    """Draw one session's corridor, textures and lighting from ``rng``.

    Parameters
    ----------
    rng : Generator
    path : {"straight", "left", "right"}
    turn_radius_m : float
        Radius of the walker's circle when cornering (the corridor follows it).
    walker : WalkerFrame
        Where the handles are (the subject's hands).
    """
    elevation = np.radians(rng.uniform(35.0, 80.0))
    azimuth = rng.uniform(-np.pi, np.pi)
    direction = (
        float(np.cos(elevation) * np.cos(azimuth)),
        float(np.cos(elevation) * np.sin(azimuth)),
        float(np.sin(elevation)),
    )
    warmth = rng.uniform(-0.08, 0.08)
    lighting = Lighting(
        ambient=float(rng.uniform(0.35, 0.6)),
        diffuse=float(rng.uniform(0.3, 0.6)),
        direction_walker=direction,
        tint_rgb=(float(1.0 + warmth), 1.0, float(1.0 - warmth)),
    )
    wall_left = float(rng.uniform(0.8, 2.0))
    wall_right = float(rng.uniform(0.8, 2.0))
    if path != "straight":
        # The walls must stay on their side of the circle's centre.
        wall_left = min(wall_left, 0.8 * turn_radius_m)
        wall_right = min(wall_right, 0.8 * turn_radius_m)
    return Scene(
        path=path,
        turn_radius_m=float(turn_radius_m),
        wall_left_m=wall_left,
        wall_right_m=wall_right,
        ceiling_m=float(rng.uniform(2.5, 3.0)),
        floor_texture=_floor_texture(rng, 0.01),
        wall_texture=_wall_texture(rng, 0.02),
        floor_texel_m=0.01,
        wall_texel_m=0.02,
        walker=walker,
        lighting=lighting,
        walker_albedo=tuple(float(c) for c in rng.choice(
            [[0.55, 0.57, 0.6], [0.2, 0.22, 0.25], [0.3, 0.45, 0.65]])),  # type: ignore[arg-type]
    )


def walker_frame_capsules(frame: WalkerFrame, albedo: tuple[float, float, float], /) -> Capsules:
    """The walker's visible frame parts as capsules, walker frame.

    Each side: a handle grip along x through the handle centre, an upright from the handle's
    front end down to the base, and a base tube along the floor to the rear wheel. A cross bar
    joins the uprights low at the front (behind the cameras' views of the legs).
    """
    r = frame.tube_radius_m
    rows = []
    for handle in (frame.handle_left_m, frame.handle_right_m):
        hx, hy, hz = handle
        side = 1.0 if hy >= 0 else -1.0
        grip_front = np.array([hx + 0.07, hy, hz])
        rows.append((np.array([hx - 0.07, hy, hz]), grip_front, 1.6 * r))
        base_y = side * frame.base_half_width_m
        foot = np.array([hx + 0.07, base_y, 0.10])
        rows.append((grip_front, foot, r))
        rows.append((np.array([0.25, base_y, 0.10]), np.array([frame.base_rear_x_m, base_y, 0.10]),
                     r))
        # Rear wheel hub, a short fat capsule across.
        rows.append((np.array([frame.base_rear_x_m, base_y - 0.02, 0.07]),
                     np.array([frame.base_rear_x_m, base_y + 0.02, 0.07]), 0.07))
    rows.append((np.array([0.25, frame.base_half_width_m, 0.10]),
                 np.array([0.25, -frame.base_half_width_m, 0.10]), r))
    n = len(rows)
    return Capsules(
        a_m=np.array([row[0] for row in rows]),
        b_m=np.array([row[1] for row in rows]),
        radius_m=np.array([row[2] for row in rows]),
        label=np.zeros(n, dtype=np.int64),
        albedo=np.tile(np.asarray(albedo, dtype=np.float64), (n, 1)),
        stripe_m=np.zeros(n),
        contrast=np.zeros(n),
    )
