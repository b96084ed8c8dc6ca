"""Ray casting of one RGB-D camera's view: depth, colour and a label buffer.

The scene is made of few, simple solids (capsules for the body and the walker's
tubes, planes or vertical cylinders for floor, walls and ceiling), so each camera ray is
intersected analytically with numpy rather than rasterised by a graphics library: OpenGL needs
a display or EGL driver that these machines lack, and the analytic intersection gives exact
depth, which is what the ground truth is checked against.

Rays go through pixel centres; a ray's direction in the optical frame is ``((u - cx)/fx,
(v - cy)/fy, 1)``, so the ray parameter at a hit is the depth ``z`` itself (what a registered
depth image stores). Everything fixed to the walker (floor, walls, ceiling, the walker's frame)
is cast once per camera; each frame only casts the body's capsules, each inside its projected
bounding box (the culling that makes it fast), and z-tests them against the static depth.

The label buffer says what each pixel shows: 0 nothing (beyond every surface), the scene's
surfaces (:data:`~gaitlab.simulate.scene.FLOOR_LABEL` …) or a body part
(``BODY_LABEL_BASE + index`` into :data:`~gaitlab.simulate.body.BODY_PARTS`). The ground truth's
visibility flags are read from it (:func:`keypoint_visibility`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gaitlab.calibration import CameraCalibration, Intrinsics
from gaitlab.errors import InputError
from gaitlab.simulate.body import Capsules, keypoint_thickness_m
from gaitlab.simulate.scene import (
    BODY_LABEL_BASE,
    CEILING_LABEL,
    FLOOR_LABEL,
    WALKER_LABEL,
    WALL_LABEL,
    Scene,
    walker_frame_capsules,
)

__all__ = ["CameraRenderer", "RenderBuffers", "keypoint_visibility"]

_NEAR_M = 0.02


@dataclass(frozen=True)
class RenderBuffers:
    """What one camera saw in one frame, at the renderer's resolution.

    Attributes
    ----------
    depth_m : ndarray of float32, shape (H, W)
        Depth (optical-axis z) of the first surface, m; ``inf`` where there is none.
    label : ndarray of uint8, shape (H, W)
        What each pixel shows (see the module docstring).
    color : ndarray of float32, shape (H, W, 3) or None
        Shaded linear RGB in [0, 1] (before sensor noise); None for a depth-only render.
    dropout_p : ndarray of float32, shape (H, W) or None
        Chance that the depth sensor gets no reading from the surface seen there, whatever
        its distance: dark materials (little infrared comes back), glossy floors at grazing
        angles and sunlit floor (the projected pattern is drowned). Applied by
        :func:`gaitlab.simulate.sensor.depth_image`.
    """

    depth_m: np.ndarray
    label: np.ndarray
    color: np.ndarray | None
    dropout_p: np.ndarray | None = None


def _capsule_hits(
    x: np.ndarray,
    y: np.ndarray,
    dd: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    r: float,
) -> np.ndarray:
    """Depth of the first hit of rays ``(x, y, 1)`` with one capsule (``inf`` for a miss).

    Parameters
    ----------
    x : ndarray, shape (w,)
        Ray slopes ``(u - cx)/fx`` of the region's columns.
    y : ndarray, shape (h,)
        Ray slopes ``(v - cy)/fy`` of its rows.
    dd : ndarray, shape (h, w)
        ``x² + y² + 1`` per ray.
    a, b : ndarray, shape (3,)
        Capsule end points, optical frame.
    r : float
        Radius.

    Notes
    -----
    The capsule is a finite cylinder closed by two spheres. A ray that misses the infinite
    cylinder misses it; one that enters the infinite cylinder between the ends hits the side
    there; one that enters beyond an end hits that end's sphere or nothing (the formulation of
    I. Quilez's capsule intersection). Quadratics in the ray parameter, written out for rays
    from the optical centre.
    """
    f32 = np.float32
    da = x * f32(a[0]) + (y * f32(a[1]) + f32(a[2]))[:, None]  # d·a
    r2 = r * r
    aa = float(a @ a)
    ba = b - a
    baba = float(ba @ ba)
    if baba < 1e-8:  # a sphere (a capsule shorter than 0.1 mm)
        disc = da * da - dd * f32(aa - r2)
        t = (da - np.sqrt(np.maximum(disc, 0))) / dd
        return np.where((disc >= 0) & (t > 0), t, f32(np.inf))
    db = x * f32(b[0]) + (y * f32(b[1]) + f32(b[2]))[:, None]  # d·b
    baoa = -float(ba @ a)
    bard = db - da
    qa = np.maximum(f32(baba) * dd - bard * bard, f32(1e-7 * baba))
    qb = f32(-baba) * da - f32(baoa) * bard
    qc = f32(baba * aa - baoa * baoa - r2 * baba)
    disc = qb * qb - qa * qc
    hit = disc >= 0  # a ray that misses the infinite cylinder misses the capsule
    t = (-qb - np.sqrt(np.maximum(disc, 0))) / qa
    along = f32(baoa) + t * bard
    on_side = (along > 0) & (along < f32(baba))
    # Entering beyond an end: the end's sphere is hit first, or nothing (Quilez's capsule).
    at_a = along <= 0
    dc = np.where(at_a, da, db)
    disc_cap = dc * dc - dd * (np.where(at_a, f32(aa), f32(float(b @ b))) - f32(r2))
    t_cap = (dc - np.sqrt(np.maximum(disc_cap, 0))) / dd
    t = np.where(on_side, t, np.where(disc_cap >= 0, t_cap, f32(np.inf)))
    return np.where(hit & (t > 0), t, f32(np.inf))


class CameraRenderer:
    """Render one camera's view of a scene and a body, frame by frame.

    Parameters
    ----------
    camera : CameraCalibration
        Intrinsics and ``walker_from_camera`` (full resolution).
    scene : Scene
    width, height : int, optional
        Render at this resolution instead (intrinsics scaled, pixel-centre convention); for
        fast tests. Both or neither.

    Notes
    -----
    Cost at 640×480 on one core of the measured machine: see benchmarks/bench_simulate.py.
    """

    def __init__(
        self,
        camera: CameraCalibration,
        scene: Scene,
        /,
        *,
        width: int | None = None,
        height: int | None = None,
    ) -> None:
        k = camera.intrinsics
        if (width is None) != (height is None):
            raise InputError("render width and height must be given together")
        if width is not None and height is not None:
            if not (8 <= width <= 4096 and 8 <= height <= 4096):
                raise InputError(f"render size must be 8–4096 px, got {width}×{height}")
            k = k.scaled(width, height)
        self.camera = camera
        self.intrinsics: Intrinsics = k
        self.scene = scene
        self.camera_from_walker = camera.camera_from_walker
        w, h = k.width, k.height
        self._x = ((np.arange(w) - k.cx) / k.fx).astype(np.float32)
        self._y = ((np.arange(h) - k.cy) / k.fy).astype(np.float32)
        self._dd = (self._x[None, :] ** 2 + self._y[:, None] ** 2 + 1).astype(np.float32)
        # Inward unit normals of the frustum's side planes through the optical centre, at the
        # outer edges of the border pixels.
        sx0, sx1 = (-0.5 - k.cx) / k.fx, (w - 0.5 - k.cx) / k.fx
        sy0, sy1 = (-0.5 - k.cy) / k.fy, (h - 0.5 - k.cy) / k.fy
        planes = [(1.0, 0.0, -sx0), (-1.0, 0.0, sx1), (0.0, 1.0, -sy0), (0.0, -1.0, sy1)]
        self._frustum = [np.asarray(p) / np.linalg.norm(p) for p in planes]
        light = np.asarray(scene.lighting.direction_walker, dtype=np.float64)
        self._light_cam = (self.camera_from_walker[:3, :3] @ light).astype(np.float32)
        self._tint = np.asarray(scene.lighting.tint_rgb, dtype=np.float32)
        self._cast_static()

    # --- static part ---------------------------------------------------------------------------

    def _cast_static(self) -> None:
        sc = self.scene
        h, w = self._dd.shape
        rot = self.camera.walker_from_camera[:3, :3].astype(np.float32)
        origin = self.camera.walker_from_camera[:3, 3]
        d = np.stack(np.broadcast_arrays(self._x[None, :], self._y[:, None], np.float32(1)), -1)
        dw = d @ rot.T  # ray directions in the walker frame, (h, w, 3)
        cx, cy, cz = (float(c) for c in origin)
        inf = np.float32(np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_floor = np.where(dw[..., 2] < -1e-6, -cz / dw[..., 2], inf)
            t_ceil = np.where(dw[..., 2] > 1e-6, (sc.ceiling_m - cz) / dw[..., 2], inf)
            if sc.path == "straight":
                t_wall = np.where(
                    dw[..., 1] > 1e-6,
                    (sc.wall_left_m - cy) / dw[..., 1],
                    np.where(dw[..., 1] < -1e-6, (-sc.wall_right_m - cy) / dw[..., 1], inf),
                )
            else:
                sign = 1.0 if sc.path == "left" else -1.0
                big_r = sc.turn_radius_m
                inner = big_r - (sc.wall_left_m if sign > 0 else sc.wall_right_m)
                outer = big_r + (sc.wall_right_m if sign > 0 else sc.wall_left_m)
                px, py = cx, cy - sign * big_r  # camera relative to the turn's centre
                qa = dw[..., 0] ** 2 + dw[..., 1] ** 2
                qb = px * dw[..., 0] + py * dw[..., 1]
                t_wall = np.full((h, w), inf, dtype=np.float32)
                for rho, far in ((inner, False), (outer, True)):
                    qc = px * px + py * py - rho * rho
                    disc = qb * qb - qa * qc
                    root = np.sqrt(np.maximum(disc, 0))
                    t = (-qb + root) / qa if far else (-qb - root) / qa
                    t_wall = np.minimum(t_wall, np.where((disc >= 0) & (t > 0), t, inf))
        depth = np.minimum(np.minimum(t_floor, t_ceil), t_wall).astype(np.float32)
        label = np.zeros((h, w), dtype=np.uint8)
        label[np.isfinite(depth) & (depth == t_floor)] = FLOOR_LABEL
        label[np.isfinite(depth) & (depth == t_ceil)] = CEILING_LABEL
        label[np.isfinite(depth) & (depth == t_wall)] = WALL_LABEL
        hit_w = origin.astype(np.float32) + dw * np.where(np.isfinite(depth), depth, 0)[..., None]

        # Surface normals (walker frame) for the shading of planes and walls.
        normal_w = np.zeros((h, w, 3), dtype=np.float32)
        normal_w[label == FLOOR_LABEL] = (0, 0, 1)
        normal_w[label == CEILING_LABEL] = (0, 0, -1)
        wall = label == WALL_LABEL
        if sc.path == "straight":
            normal_w[wall] = np.where(hit_w[wall][:, 1:2] > 0, (0, -1, 0), (0, 1, 0))
        else:
            sign = 1.0 if sc.path == "left" else -1.0
            rel = hit_w[wall][:, :2] - np.array([0.0, sign * sc.turn_radius_m], dtype=np.float32)
            radial = rel / np.linalg.norm(rel, axis=1, keepdims=True)
            dist = np.linalg.norm(rel, axis=1, keepdims=True)
            towards = np.where(dist < sc.turn_radius_m, radial, -radial)
            normal_w[wall] = np.concatenate([towards, np.zeros_like(dist)], axis=1)

        # The walker's frame parts, cast like body capsules.
        parts = walker_frame_capsules(sc.walker, sc.walker_albedo).transformed(
            self.camera_from_walker
        )
        cap_idx = np.full((h, w), -1, dtype=np.int16)
        cap_shade = np.zeros((h, w), dtype=np.float32)
        self._cast_capsules(parts, depth, cap_idx, cap_shade)
        label[cap_idx >= 0] = WALKER_LABEL
        shade = self._shade_planes(normal_w)
        color = np.zeros((h, w, 3), dtype=np.float32)
        ceiling = label == CEILING_LABEL
        color[ceiling] = np.float32(0.92) * shade[ceiling][:, None]
        self._paint(parts, cap_idx, cap_shade, color, tint=np.ones(3, dtype=np.float32))
        self.static_depth = depth
        self.static_label = label
        self._static_color = color
        floor = label == FLOOR_LABEL
        walls = label == WALL_LABEL
        behind_m = np.where(floor, -hit_w[..., 0], 0.0)
        sunlit = self._sunlit(behind_m) * floor
        shade = shade * (1.0 + 3.0 * sunlit)
        dropout = self._static_dropout(behind_m, depth, floor, sunlit)
        walker_dark = np.concatenate([[0.0], _dark_dropout(parts.albedo)]).astype(np.float32)
        self.static_dropout = np.where(
            cap_idx >= 0, np.take(walker_dark, cap_idx.astype(np.intp) + 1), dropout
        ).astype(np.float32)
        # Floor and walls share one texture atlas (floor on top, the wall tiled twice below it,
        # both 1024 texels wide), so one cv2.remap with wrap-around textures them per frame:
        # u = u0 + rate · travelled distance, v fixed.
        ftex, wtex = sc.floor_texture, sc.wall_texture
        fh, fw = ftex.shape[:2]
        wh, ww = wtex.shape[:2]
        reps = fw // ww
        if reps * ww != fw:
            raise InputError(f"wall texture width {ww} must divide floor texture width {fw}")
        self._atlas = (np.vstack([ftex, np.tile(wtex, (1, reps, 1))]) * self._tint).astype(
            np.float32
        )
        self._texture_shade = np.where(floor | walls, shade, 0).astype(np.float32)[..., None]
        if sc.path == "straight":
            along = hit_w[..., 0]
            scroll = np.ones((h, w), dtype=np.float32)
        else:
            sign = 1.0 if sc.path == "left" else -1.0
            rel_x = hit_w[..., 0]
            rel_y = hit_w[..., 1] - np.float32(sign * sc.turn_radius_m)
            rho = np.hypot(rel_x, rel_y)
            along = rho * np.arctan2(rel_x, -sign * rel_y)
            scroll = rho / np.float32(sc.turn_radius_m)
        self._map_u = np.select(
            [floor, walls], [hit_w[..., 0] / sc.floor_texel_m, along / sc.wall_texel_m], 0
        ).astype(np.float32)
        self._rate_u = np.select(
            [floor, walls], [np.float32(1 / sc.floor_texel_m), scroll / sc.wall_texel_m], 0
        ).astype(np.float32)
        floor_v = np.mod(np.floor(hit_w[..., 1] / sc.floor_texel_m + fh / 2), fh)
        wall_v = fh + np.clip(np.floor(hit_w[..., 2] / sc.wall_texel_m), 0, wh - 1)
        self._map_v = np.select([floor, walls], [floor_v, wall_v], 0).astype(np.float32)
        self._static_color = (color * self._tint).astype(np.float32)

    def _sunlit(self, behind_m: np.ndarray) -> np.ndarray:
        """Sunlight on the floor in [0, 1]: rises over 0.4 m from ``sun_start_m`` behind."""
        lt = self.scene.lighting
        ramp = np.clip((behind_m - lt.sun_start_m) / 0.4, 0.0, 1.0)
        return (np.float32(lt.sun) * ramp).astype(np.float32)

    def _static_dropout(
        self, behind_m: np.ndarray, depth: np.ndarray, floor: np.ndarray, sunlit: np.ndarray
    ) -> np.ndarray:
        """Chance of no depth reading on the static scene (glossy floor, sun, dark frame)."""
        grazing = np.clip((np.where(np.isfinite(depth), depth, 0.0) - 1.8) / 1.5, 0.0, 1.0)
        glossy = np.float32(0.8 * self.scene.floor_gloss) * grazing
        p = np.where(floor, np.maximum(glossy, 0.95 * sunlit), 0.0)
        return p.astype(np.float32)

    def _shade_planes(self, normal_walker: np.ndarray) -> np.ndarray:
        lw = np.asarray(self.scene.lighting.direction_walker, dtype=np.float32)
        lam = np.maximum(normal_walker @ lw, 0)
        lt = self.scene.lighting
        return (np.float32(lt.ambient) + np.float32(lt.diffuse) * lam).astype(np.float32)

    # --- capsules ------------------------------------------------------------------------------

    def _bbox(self, a: np.ndarray, b: np.ndarray, r: float) -> tuple[int, int, int, int] | None:
        """Pixel bounding box (u0, u1, v0, v1) of a capsule's projection, or None if unseen.

        A capsule is the convex hull of its end spheres, so its projection's extreme slopes
        ``x/z`` and ``y/z`` are those of the spheres: for a sphere at distance ``d`` from the
        optical centre in the xz-plane (or yz-plane), the tangent planes through the y-axis (or
        x-axis) have slopes ``tan(atan2(c_x, c_z) ± asin(r / d))`` — exact, not a box estimate.
        """
        k = self.intrinsics
        # Outside the view frustum when both end spheres lie beyond one of its side planes
        # (the capsule, their convex hull, lies beyond it too).
        for normal in self._frustum:
            if float(a @ normal) < -r and float(b @ normal) < -r:
                return None
        lo_x, hi_x, lo_y, hi_y = np.inf, -np.inf, np.inf, -np.inf
        for c in (a, b):
            cz = float(c[2])
            if cz + r <= _NEAR_M:
                continue
            if cz - r <= _NEAR_M:
                return 0, k.width, 0, k.height
            for axis in (0, 1):
                comp = float(c[axis])
                theta = np.arctan2(comp, cz)
                alpha = np.arcsin(min(r / np.hypot(comp, cz), 1.0))
                lo, hi = np.tan(theta - alpha), np.tan(theta + alpha)
                if axis == 0:
                    lo_x, hi_x = min(lo_x, lo), max(hi_x, hi)
                else:
                    lo_y, hi_y = min(lo_y, lo), max(hi_y, hi)
        if not np.isfinite(lo_x):
            return None
        u0 = max(int(np.floor(k.fx * lo_x + k.cx)), 0)
        u1 = min(int(np.ceil(k.fx * hi_x + k.cx)) + 1, k.width)
        v0 = max(int(np.floor(k.fy * lo_y + k.cy)), 0)
        v1 = min(int(np.ceil(k.fy * hi_y + k.cy)) + 1, k.height)
        if u0 >= u1 or v0 >= v1:
            return None
        return u0, u1, v0, v1

    def _cast_capsules(
        self, caps: Capsules, depth: np.ndarray, cap_idx: np.ndarray, shade: np.ndarray | None
    ) -> None:
        """Z-test every capsule inside its bounding box; record its index and Lambert shade.

        ``shade`` None: depth and indices only. The shade is computed only inside the rows and
        columns where the capsule won pixels.

        The shade of a capsule's pixels comes from the hit point's normal, written out per
        region with broadcasting (no per-pixel gathers): with ``P = t·d`` and ``s`` the hit's
        position along the axis, ``n·L = (t d·L − a·L − s ab·L) / r``.
        """
        lt = self.scene.lighting
        light = self._light_cam
        f32 = np.float32
        for i in range(len(caps)):
            a, b, r = caps.a_m[i], caps.b_m[i], float(caps.radius_m[i])
            box = self._bbox(a, b, r)
            if box is None:
                continue
            u0, u1, v0, v1 = box
            x, y = self._x[u0:u1], self._y[v0:v1]
            t = _capsule_hits(x, y, self._dd[v0:v1, u0:u1], a, b, r)
            region = depth[v0:v1, u0:u1]
            nearer = t < region
            if not nearer.any():
                continue
            np.copyto(region, t, where=nearer)
            np.copyto(cap_idx[v0:v1, u0:u1], np.int16(i), where=nearer)
            if shade is None:
                continue
            rows = np.flatnonzero(nearer.any(axis=1))
            cols = np.flatnonzero(nearer.any(axis=0))
            r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
            nearer, t = nearer[r0:r1, c0:c1], t[r0:r1, c0:c1]
            x, y = x[c0:c1], y[r0:r1]
            v0, v1, u0, u1 = v0 + r0, v0 + r1, u0 + c0, u0 + c1
            ts = np.where(nearer, t, f32(0))
            ab = b - a
            ab2 = max(float(ab @ ab), 1e-10)
            d_ab = x * f32(ab[0]) + (y * f32(ab[1]) + f32(ab[2]))[:, None]
            along = np.clip((ts * d_ab - f32(a @ ab)) / f32(ab2), 0, 1)
            d_l = x * light[0] + (y * light[1] + light[2])[:, None]
            n_l = (ts * d_l - f32(a @ light) - along * f32(ab @ light)) * f32(1 / r)
            n_z = (ts - f32(a[2]) - along * f32(ab[2])) * f32(1 / r)
            # Lambert shading, plus a little light from the cameras' side (the room behind
            # them) so surfaces turned away from the lamp are not black.
            val = f32(lt.ambient) + f32(lt.diffuse) * np.maximum(n_l, 0) + f32(
                0.15
            ) * np.maximum(-n_z, 0)
            period = float(caps.stripe_m[i])
            if period > 0:
                assert caps.stripe_offset_m is not None
                k = 2 * np.pi / period
                phase = along * f32(k * np.sqrt(ab2)) + f32(k * caps.stripe_offset_m[i])
                val *= 1 + f32(caps.contrast[i]) * np.sign(np.sin(phase))
            np.copyto(shade[v0:v1, u0:u1], val, where=nearer)

    @staticmethod
    def _paint(caps: Capsules, cap_idx: np.ndarray, shade: np.ndarray, color: np.ndarray, *,
               tint: np.ndarray) -> None:
        """Colour = albedo × light tint × shade on the pixels the capsules won."""
        lut = (np.vstack([np.zeros((1, 3)), caps.albedo]) * tint).astype(np.float32)
        rgb = np.take(lut, cap_idx.astype(np.intp) + 1, axis=0)
        rgb *= shade[..., None]
        np.copyto(color, rgb, where=(cap_idx >= 0)[..., None])

    # --- one frame -----------------------------------------------------------------------------

    def render(self, body_walker: Capsules, /, *, travel_m: float = 0.0, color: bool = True
               ) -> RenderBuffers:
        """Render one frame.

        Parameters
        ----------
        body_walker : Capsules
            The body (from :func:`~gaitlab.simulate.body.body_capsules`), walker frame.
        travel_m : float
            Distance the walker has travelled (scrolls the floor and wall textures), m.
        color : bool
            Also shade the colour image (False: depth and labels only).

        Returns
        -------
        RenderBuffers
        """
        caps = body_walker.transformed(self.camera_from_walker)
        depth = self.static_depth.copy()
        cap_idx = np.full(depth.shape, -1, dtype=np.int16)
        shade = np.zeros(depth.shape, dtype=np.float32) if color else None
        self._cast_capsules(caps, depth, cap_idx, shade)
        part = np.concatenate([[0], BODY_LABEL_BASE + caps.label]).astype(np.uint8)
        body = cap_idx >= 0
        label = np.where(body, np.take(part, cap_idx.astype(np.intp) + 1), self.static_label)
        dark = np.concatenate([[0.0], _dark_dropout(caps.albedo)]).astype(np.float32)
        dropout = np.where(body, np.take(dark, cap_idx.astype(np.intp) + 1),
                           self.static_dropout)
        if shade is None:
            return RenderBuffers(depth_m=depth, label=label, color=None, dropout_p=dropout)
        map_u = self._map_u + self._rate_u * np.float32(travel_m)
        texture: np.ndarray = cv2.remap(self._atlas, map_u, self._map_v, cv2.INTER_NEAREST,
                                        borderMode=cv2.BORDER_WRAP).astype(np.float32, copy=False)
        texture *= self._texture_shade
        texture += self._static_color
        self._paint(caps, cap_idx, shade, texture, tint=self._tint)
        img = texture
        return RenderBuffers(depth_m=depth, label=label, color=img, dropout_p=dropout)


def _dark_dropout(albedo_rgb: np.ndarray, /) -> np.ndarray:
    """Chance of no depth reading on a material of this albedo, shape (n,).

    Dark fabrics and leather send little of the projector's infrared back: below a luminance
    of 0.2 the chance rises linearly to 0.6 for black.
    """
    luminance = np.asarray(albedo_rgb, dtype=np.float64) @ np.array([0.299, 0.587, 0.114])
    return np.clip((0.2 - luminance) / 0.2, 0.0, 1.0) * 0.6


def keypoint_visibility(
    keypoints_walker_m: np.ndarray,
    body_walker: Capsules,
    buffers: RenderBuffers,
    renderer: CameraRenderer,
    /,
) -> tuple[np.ndarray, np.ndarray]:
    """Project keypoints into a rendered view and decide which ones the camera sees.

    A keypoint is visible when its projection lies inside the image, the pixel there shows the
    body (label buffer), and the rendered depth there is no more than the keypoint's body
    thickness (:func:`~gaitlab.simulate.body.keypoint_thickness_m`) in front of or behind the
    keypoint — otherwise something else (another limb, the walker) hides it.

    Parameters
    ----------
    keypoints_walker_m : ndarray, shape (19, 3)
    body_walker : Capsules
        The body the view was rendered with, walker frame.
    buffers : RenderBuffers
    renderer : CameraRenderer

    Returns
    -------
    uv_px : ndarray, shape (19, 2)
        Projection at the camera's full resolution (its calibration's intrinsics).
    visible : ndarray of bool, shape (19,)
    """
    cam = renderer.camera
    kp_cam = cam.from_walker(keypoints_walker_m)
    uv_full = cam.intrinsics.project(kp_cam)
    uv = renderer.intrinsics.project(kp_cam)
    thick = keypoint_thickness_m(kp_cam, body_walker.transformed(renderer.camera_from_walker))
    h, w = buffers.depth_m.shape
    visible = np.zeros(len(kp_cam), dtype=bool)
    with np.errstate(invalid="ignore"):
        inside = (uv[:, 0] >= -0.5) & (uv[:, 0] < w - 0.5) & (uv[:, 1] >= -0.5) & (
            uv[:, 1] < h - 0.5
        )
    for j in np.flatnonzero(inside):
        iu, iv = int(np.floor(uv[j, 0] + 0.5)), int(np.floor(uv[j, 1] + 0.5))
        if buffers.label[iv, iu] < BODY_LABEL_BASE or not np.isfinite(thick[j]):
            continue
        visible[j] = abs(float(kp_cam[j, 2]) - float(buffers.depth_m[iv, iu])) <= thick[j]
    return uv_full, visible
