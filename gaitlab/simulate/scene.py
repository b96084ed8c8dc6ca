"""The simulated surroundings: floor, corridor walls, ceiling, the walker's frame and the light.

Everything here is fixed in the walker frame (x forward, y left, z up; origin on the floor below
the posture camera) except for the textures of floor and walls, which scroll past by the
distance the walker has travelled. On a straight path the corridor walls are planes parallel
to the walking direction; when cornering they are vertical cylinders about the turn's centre
(the walker follows a circle concentric with them), so the corridor stays put in the walker
frame in both cases.

The walker's own frame parts that the cameras can see are capsules: the two handles (where the
subject's hands rest), the uprights that carry them, the base tubes along the floor on both
sides of the user's feet and the rear wheels beside them — in the gait camera's view they fill
both bottom corners, as on the real ASBGo frames, and the nearest of them lie inside the depth
sensor's minimum range.

Floors run from glossy tiles (which lose the depth pattern at grazing angles, far from the
camera) to matt vinyl and carpet; the light from a dim corridor to strong sunlight, which
over-exposes the far floor at the top of the gait view and blinds the depth sensor there.

Simplifications: when cornering, the floor texture slides along x by the distance travelled
rather than turning with the walker; the light is fixed to the walker frame (it does not move
as the walker turns); the corridor has no end wall (beyond the sensor's 10 m range it reads 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gaitlab.simulate.body import Capsules

__all__ = [
    "FLOOR_KINDS",
    "Lighting",
    "Scene",
    "WalkerFrame",
    "draw_scene",
    "walker_frame_capsules",
]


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
    sun : float
        Strength of sunlight on the floor beyond ``sun_start_m`` in [0, 1] (0 = none): it
        multiplies the floor's brightness there by up to 4 (over-exposed) and drowns the depth
        sensor's projected pattern (no depth reading where it is strong).
    sun_start_m : float
        Horizontal distance behind the walker where the sunlit floor begins, m.
    """

    ambient: float
    diffuse: float
    direction_walker: tuple[float, float, float]
    tint_rgb: tuple[float, float, float]
    sun: float = 0.0
    sun_start_m: float = 2.0


@dataclass(frozen=True)
class WalkerFrame:
    """Where the walker's frame parts are, walker frame, metres.

    Attributes
    ----------
    handle_left_m, handle_right_m : tuple of float
        Centre of each handle grip (the subject's hands rest there).
    base_half_width_m : float
        Lateral distance of the base tubes from the midline (the real frames put the rear
        wheels ≈ 0.37 m either side of the gait camera's axis).
    base_rear_x_m : float
        x of the rear wheels' axles, negative: behind the cameras (≈ 0.8 m on the real frames,
        where the wheels appear beside the user's feet).
    tube_radius_m : float
        Radius of the base tubes.
    upright_radius_m : float
        Radius of the uprights that carry the handles (the wide grey posts at the gait image's
        bottom corners).
    wheel_radius_m : float
    """

    handle_left_m: tuple[float, float, float]
    handle_right_m: tuple[float, float, float]
    base_half_width_m: float = 0.37
    base_rear_x_m: float = -0.80
    tube_radius_m: float = 0.025
    upright_radius_m: float = 0.035
    wheel_radius_m: float = 0.075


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
    walker_albedo : tuple of float
    floor_kind : str
        One of :data:`FLOOR_KINDS`.
    floor_gloss : float
        How glossy the floor is in [0, 1]: the chance that its depth reading is lost grows
        with it at grazing angles (far from the camera).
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
    floor_kind: str = "matt_tiles"
    floor_gloss: float = 0.0


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], cell: int) -> np.ndarray:
    """Band-limited noise in [-1, 1]: random values on a coarse grid, bicubically enlarged."""
    coarse = rng.uniform(-1.0, 1.0, (shape[0] // cell + 2, shape[1] // cell + 2)).astype(np.float32)
    big = cv2.resize(coarse, (coarse.shape[1] * cell, coarse.shape[0] * cell),
                     interpolation=cv2.INTER_CUBIC)
    return big[: shape[0], : shape[1]]


FLOOR_KINDS: dict[str, tuple[float, float]] = {
    "glossy_tiles": (0.6, 1.0),
    "matt_tiles": (0.1, 0.35),
    "vinyl": (0.2, 0.5),
    "carpet": (0.0, 0.05),
}
"""Floor kinds and the range of their gloss (see :attr:`Scene.floor_gloss`)."""

_TILE_COLOURS = [[0.50, 0.16, 0.12], [0.58, 0.26, 0.17], [0.62, 0.60, 0.55], [0.45, 0.47, 0.50],
                 [0.70, 0.66, 0.60], [0.50, 0.42, 0.35]]
"""Tile albedos: terracotta and red (as on the real walker's frames), greys and beiges."""
_PLAIN_COLOURS = [[0.55, 0.52, 0.46], [0.35, 0.38, 0.42], [0.42, 0.30, 0.25], [0.25, 0.30, 0.36]]


def _floor_texture(rng: np.random.Generator, texel_m: float, kind: str) -> np.ndarray:
    h, w = 512, 1024  # 5.12 m across, 10.24 m along at 1 cm
    tiled = kind.endswith("tiles")
    palette = _TILE_COLOURS if tiled else _PLAIN_COLOURS
    base = np.array(palette[int(rng.integers(len(palette)))], dtype=np.float32)
    base = base * np.float32(rng.uniform(0.85, 1.1))
    tex = np.empty((h, w, 3), dtype=np.float32)
    tex[:] = base
    fine = 0.12 if kind == "carpet" else 0.04
    noise = 0.08 * _smooth_noise(rng, (h, w), 16) + fine * _smooth_noise(rng, (h, w), 3)
    tex *= (1.0 + noise)[..., None]
    if not tiled:
        return np.clip(tex, 0.0, 1.0)
    tile_px = int(np.rint(rng.choice([0.3, 0.4, 0.5, 0.6]) / texel_m))
    n_y, n_x = h // tile_px + 1, w // tile_px + 1
    tint = 1.0 + rng.uniform(-0.06, 0.06, (n_y, n_x)).astype(np.float32)
    yy, xx = np.mgrid[0:h, 0:w]
    tex *= tint[yy // tile_px, xx // tile_px][..., None]
    grout = ((yy % tile_px) < 1) | ((xx % tile_px) < 1)
    tex[grout] = np.float32(rng.uniform(0.5, 0.8))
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
    lighting = _draw_lighting(rng)
    wall_left = float(rng.uniform(0.8, 2.0))
    wall_right = float(rng.uniform(0.8, 2.0))
    if path != "straight":
        # The walls must stay on their side of the circle's centre.
        wall_left = min(wall_left, 0.8 * turn_radius_m)
        wall_right = min(wall_right, 0.8 * turn_radius_m)
    floor_kind = str(rng.choice(list(FLOOR_KINDS), p=[0.4, 0.25, 0.2, 0.15]))
    gloss_low, gloss_high = FLOOR_KINDS[floor_kind]
    return Scene(
        path=path,
        turn_radius_m=float(turn_radius_m),
        wall_left_m=wall_left,
        wall_right_m=wall_right,
        ceiling_m=float(rng.uniform(2.5, 3.0)),
        floor_texture=_floor_texture(rng, 0.01, floor_kind),
        wall_texture=_wall_texture(rng, 0.02),
        floor_texel_m=0.01,
        wall_texel_m=0.02,
        walker=walker,
        lighting=lighting,
        walker_albedo=tuple(float(c) for c in rng.choice(
            [[0.55, 0.57, 0.6], [0.2, 0.22, 0.25], [0.3, 0.45, 0.65]])),  # type: ignore[arg-type]
        floor_kind=floor_kind,
        floor_gloss=float(rng.uniform(gloss_low, gloss_high)),
    )


def _draw_lighting(rng: np.random.Generator, /) -> Lighting:
    """From a dim corridor to a sunlit one (about a third of sessions have sun on the floor)."""
    elevation = np.radians(rng.uniform(35.0, 80.0))
    azimuth = rng.uniform(-np.pi, np.pi)
    direction = (
        float(np.cos(elevation) * np.cos(azimuth)),
        float(np.cos(elevation) * np.sin(azimuth)),
        float(np.sin(elevation)),
    )
    warmth = rng.uniform(-0.08, 0.08)
    dim = float(rng.uniform(0.6, 1.0))
    sunny = rng.random() < 0.35
    return Lighting(
        ambient=float(rng.uniform(0.35, 0.6)) * dim,
        diffuse=float(rng.uniform(0.3, 0.6)) * dim,
        direction_walker=direction,
        tint_rgb=(float(1.0 + warmth), 1.0, float(1.0 - warmth)),
        sun=float(rng.uniform(0.5, 1.0)) if sunny else 0.0,
        sun_start_m=float(rng.uniform(1.6, 2.6)),
    )


def walker_frame_capsules(frame: WalkerFrame, albedo: tuple[float, float, float], /) -> Capsules:
    """The walker's visible frame parts as capsules, walker frame.

    Each side: a handle grip along x through the handle centre; an upright from the base tube
    up and back to the grip's front end; the base tube along the floor from the front of the
    walker back to the rear wheel, beside the user's feet; the wheel (a short fat capsule
    across); the motor and battery housing on the base; a brake lever rising from the base in
    front of the wheel. A cross bar joins the base tubes at the front, under the cameras.
    """
    r = frame.tube_radius_m
    base_z = 0.11
    rows = []
    for handle in (frame.handle_left_m, frame.handle_right_m):
        hx, hy, hz = handle
        side = 1.0 if hy >= 0 else -1.0
        grip_front = np.array([hx + 0.07, hy, hz])
        rows.append((np.array([hx - 0.07, hy, hz]), grip_front, 0.02))
        base_y = side * frame.base_half_width_m
        # The upright rises from the base tube, leaning back and outwards, to a bar that
        # carries the grip.
        foot = np.array([-0.22, side * 0.24, base_z])
        top = np.array([hx + 0.25, side * (abs(hy) + 0.22), hz - 0.06])
        rows.append((foot, top, frame.upright_radius_m))
        rows.append((top, grip_front, 0.6 * frame.upright_radius_m))
        rear = frame.base_rear_x_m
        rows.append((np.array([0.08, base_y, base_z]), np.array([rear, base_y, base_z]), r))
        rows.append((np.array([rear, base_y - side * 0.03, frame.wheel_radius_m]),
                     np.array([rear, base_y + side * 0.02, frame.wheel_radius_m]),
                     frame.wheel_radius_m))
        # The motor and battery housing on the base, in the gait view's lower corners.
        rows.append((np.array([-0.30, side * 0.34, 0.24]), np.array([-0.52, side * 0.34, 0.24]),
                     0.09))
        lever = np.array([rear + 0.18, base_y - side * 0.02, base_z])
        rows.append((lever, lever + np.array([0.02, 0.0, 0.16]), 0.012))
    rows.append((np.array([0.08, frame.base_half_width_m, base_z]),
                 np.array([0.08, -frame.base_half_width_m, base_z]), r))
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
