"""A camera's pose from the floor it sees: height, pitch and roll from its depth images.

The floor fixes three of a camera's six degrees of freedom: its height above the floor and the
two angles of its optical axis against the vertical (pitch and roll). The other three — where
the camera sits on the walker (x, y) and its heading (yaw) — are not seen in a plane and come
from the walker's documented mounting (:data:`gaitlab.calibration.ASBGO_MOUNTING`) or a
calibration file.

Method (per depth image): the valid pixels are back-projected into the camera's optical frame
on a regular grid (:func:`floor_points`); RANSAC (Fischler & Bolles 1981) draws planes through
three points and keeps the one with most inliers among the planes that *could* be the floor —
its upward normal within :data:`PRIOR_TOLERANCE_DEG` of the up direction of the expected
mounting, the camera 0.15–2.5 m above it — which rejects the walls, the user's legs and the
walker's uprights; the plane is then refined by weighted total least squares on its inliers
(weights from the structured-light depth noise, which grows with the square of the range;
Khoshelham & Elberink 2012), twice, with the inlier band shrinking to the noise, so the walker's
base tubes and the shoes just above the floor drop out. Over the frames of a session the
median of the per-frame figures is the pose, their standard deviation its uncertainty
(:func:`fit_floor`).

Conventions: those of :func:`gaitlab.calibration.camera_mount` — pitch positive looking up,
negative looking down (the gait camera's −40.5° is 40.5° below horizontal), roll positive
turning the picture counter-clockwise on screen. In the camera's optical frame the floor's
upward unit normal is ``n = (−sin roll · cos pitch, −cos roll · cos pitch, sin pitch)`` and
floor points satisfy ``n · p = −height``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.calibration import (
    ASBGO_MOUNTING,
    CameraCalibration,
    Intrinsics,
    Rig,
    camera_mount,
    invert_transform,
)
from gaitlab.errors import CalibrationError, InputError
from gaitlab.skeleton import GAIT_CAMERA, POSTURE_CAMERA

log = logging.getLogger(__name__)

__all__ = [
    "DEFAULT_TOLERANCE",
    "FloorCheck",
    "FloorNotFoundError",
    "FloorPose",
    "PlaneFit",
    "calibrate_from_floor",
    "calibrate_session",
    "check_against_floor",
    "fit_floor",
    "fit_plane",
    "floor_check_entries",
    "floor_points",
    "mounting_of",
    "rig_from_floor",
    "rig_self_check",
    "session_floor",
    "up_in_camera",
]

PRIOR_TOLERANCE_DEG = 25.0
"""Largest angle between a candidate plane's normal and the expected up direction."""
HEIGHT_RANGE_M = (0.15, 2.5)
"""Camera heights above a candidate floor that are accepted, m."""
MIN_FLOOR_FRACTION = 0.10
"""Least share of the image's pixels on the floor for a frame to count."""
MIN_FLOOR_POINTS = 150
"""Least number of grid points on the floor for a frame to count."""
MAX_POINTS = 6000
"""Grid points used per frame (the image is sampled on a regular grid down to this)."""
RANSAC_ITERATIONS = 256
"""Plane hypotheses drawn per frame."""
DEPTH_NOISE_M = (0.004, 0.0032)
"""Depth noise model ``σ(z) = a + b·z²`` (m, 1/m): quantisation of 1/8 px disparity at the
Astra's 75 mm baseline and ≈ 520 px focal length, plus a floor of sensor noise."""
SESSION_FRAMES = 12
"""Depth frames per camera a session's floor is fitted on, spread over the recording."""
MAX_SESSION_FRAMES = 200
"""Most depth frames per camera :func:`calibrate_session` accepts (each is a seek and a fit)."""
DEFAULT_TOLERANCE: dict[str, float] = {"height_m": 0.02, "angle_deg": 2.0}
"""Largest difference between a calibration and the floor before the self-check warns."""


class FloorNotFoundError(CalibrationError):
    """No floor plane could be found in a camera's depth images."""


def up_in_camera(walker_from_camera: np.ndarray, /) -> np.ndarray:
    """The walker's up direction (+z) in a camera's optical frame, shape (3,)."""
    return np.asarray(walker_from_camera, dtype=np.float64)[:3, :3].T @ np.array([0.0, 0.0, 1.0])


def _pitch_roll_deg(up: np.ndarray) -> tuple[float, float]:
    pitch = math.degrees(math.asin(float(np.clip(up[2], -1.0, 1.0))))
    roll = math.degrees(math.atan2(-float(up[0]), -float(up[1])))
    return pitch, roll


def mounting_of(walker_from_camera: np.ndarray, /) -> dict[str, float]:
    """The floor-related figures of a calibration: ``height_m``, ``pitch_deg``, ``roll_deg``.

    Parameters
    ----------
    walker_from_camera : ndarray, shape (4, 4)
        The walker frame has its origin on the floor, so the height is the translation's z.
    """
    t = np.asarray(walker_from_camera, dtype=np.float64)
    pitch, roll = _pitch_roll_deg(up_in_camera(t))
    return {"height_m": float(t[2, 3]), "pitch_deg": pitch, "roll_deg": roll}


@dataclass(frozen=True)
class PlaneFit:
    """The floor in one depth image.

    Attributes
    ----------
    up_camera : ndarray, shape (3,)
        Upward unit normal of the floor in the optical frame.
    height_m : float
        Distance of the optical centre above the floor, m.
    inliers, points : int
        Grid points on the floor, and valid grid points in all.
    grid_points : int
        Grid points in the image (valid or not).
    rms_m : float
        Root-mean-square distance of the inliers from the plane, m.
    """

    up_camera: np.ndarray
    height_m: float
    inliers: int
    points: int
    grid_points: int
    rms_m: float

    @property
    def floor_fraction(self) -> float:
        """Share of the image's grid points on the floor."""
        return self.inliers / self.grid_points if self.grid_points else 0.0

    @property
    def pitch_deg(self) -> float:
        """Pitch of the optical axis (positive up), degrees."""
        return _pitch_roll_deg(self.up_camera)[0]

    @property
    def roll_deg(self) -> float:
        """Roll about the optical axis, degrees."""
        return _pitch_roll_deg(self.up_camera)[1]


def floor_points(
    depth_mm: np.ndarray, intrinsics: Intrinsics, /, *, max_points: int = MAX_POINTS
) -> tuple[np.ndarray, int]:
    """Back-project the valid pixels of a depth image on a regular grid.

    Parameters
    ----------
    depth_mm : ndarray of uint16, shape (H, W)
        Depth along the optical axis, mm; 0 = no reading.
    intrinsics : Intrinsics
        For this image size (scaled when the image is another size of the same aspect).
    max_points : int
        The grid is coarsened until it has at most about this many pixels.

    Returns
    -------
    points : ndarray, shape (n, 3)
        Optical-frame points of the valid grid pixels, m.
    grid_points : int
        Pixels of the grid, valid or not.
    """
    depth = np.asarray(depth_mm)
    if depth.ndim != 2:
        raise CalibrationError(f"a depth image must be 2-D (H, W), got shape {depth.shape}")
    h, w = depth.shape
    k = intrinsics if (intrinsics.width, intrinsics.height) == (w, h) else intrinsics.scaled(w, h)
    step = max(1, math.ceil(math.sqrt(h * w / max_points)))
    v, u = np.mgrid[step // 2 : h : step, step // 2 : w : step]
    z_m = depth[v, u].astype(np.float64) / 1000.0
    ok = z_m > 0
    uv = np.stack([u[ok], v[ok]], axis=-1).astype(np.float64)
    return k.backproject(uv, z_m[ok]), int(u.size)


def _noise_m(z_m: np.ndarray) -> np.ndarray:
    a, b = DEPTH_NOISE_M
    return a + b * z_m**2


def _hypotheses(points: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` planes through three random points each: rows (nx, ny, nz, height), normal up."""
    idx = rng.integers(0, len(points), size=(n, 3))
    a, b, c = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
    normal = np.cross(b - a, c - a)
    norm = np.linalg.norm(normal, axis=1)
    good = norm > 1e-9
    normal = normal[good] / norm[good, None]
    height = -np.einsum("ij,ij->i", normal, a[good])
    flip = height < 0  # the camera lies above the floor: orient the normal towards it
    normal[flip] *= -1.0
    height[flip] *= -1.0
    return np.column_stack([normal, height])


def _refine(
    points: np.ndarray, up: np.ndarray, height: float
) -> tuple[np.ndarray, float, np.ndarray]:
    """Weighted total least squares on the points within 2.5 σ of the plane, twice."""
    sigma = _noise_m(points[:, 2])
    inl = np.abs(points @ up + height) < 3.0 * sigma + 0.01
    for band in (3.0, 2.5):
        if inl.sum() < 3:
            break
        p, w = points[inl], 1.0 / sigma[inl] ** 2
        centre = (w[:, None] * p).sum(axis=0) / w.sum()
        d = (p - centre) * np.sqrt(w)[:, None]
        normal = np.linalg.svd(d, full_matrices=False)[2][-1]
        if normal @ up < 0:
            normal = -normal
        up, height = normal, float(-normal @ centre)
        inl = np.abs(points @ up + height) < band * sigma
    return up, height, inl


def fit_plane(
    points_m: np.ndarray,
    /,
    *,
    expected_up: np.ndarray,
    rng: np.random.Generator,
    grid_points: int | None = None,
    tolerance_deg: float = PRIOR_TOLERANCE_DEG,
) -> PlaneFit | None:
    """Fit the floor to optical-frame points (RANSAC, then weighted least squares).

    Parameters
    ----------
    points_m : ndarray, shape (n, 3)
        Valid points of one depth image (:func:`floor_points`).
    expected_up : ndarray, shape (3,)
        The walker's up direction in the camera frame by the expected mounting
        (:func:`up_in_camera`); planes whose normal is more than ``tolerance_deg`` away are not
        the floor.
    rng : Generator
    grid_points : int, optional
        Pixels of the sampling grid, for the floor fraction (default: ``len(points_m)``).
    tolerance_deg : float

    Returns
    -------
    PlaneFit or None
        None when no plane has at least :data:`MIN_FLOOR_POINTS` inliers and
        :data:`MIN_FLOOR_FRACTION` of the grid.
    """
    pts = np.asarray(points_m, dtype=np.float64)
    grid = int(grid_points if grid_points is not None else len(pts))
    if len(pts) < MIN_FLOOR_POINTS:
        return None
    prior = np.asarray(expected_up, dtype=np.float64)
    prior = prior / np.linalg.norm(prior)
    planes = _hypotheses(pts, rng, RANSAC_ITERATIONS)
    cos_tol = math.cos(math.radians(tolerance_deg))
    lo, hi = HEIGHT_RANGE_M
    keep = (planes[:, :3] @ prior >= cos_tol) & (planes[:, 3] >= lo) & (planes[:, 3] <= hi)
    if not keep.any():
        return None
    planes = planes[keep]
    band = 2.5 * _noise_m(pts[:, 2]) + 0.005
    resid = np.abs(pts @ planes[:, :3].T + planes[:, 3])
    counts = (resid < band[:, None]).sum(axis=0)
    best = planes[int(np.argmax(counts))]
    up, height, inl = _refine(pts, best[:3], float(best[3]))
    n_in = int(inl.sum())
    if n_in < MIN_FLOOR_POINTS or n_in < MIN_FLOOR_FRACTION * grid:
        return None
    if up @ prior < cos_tol or not lo <= height <= hi:
        return None
    rms = float(np.sqrt(np.mean((pts[inl] @ up + height) ** 2)))
    return PlaneFit(up_camera=up, height_m=height, inliers=n_in, points=len(pts),
                    grid_points=grid, rms_m=rms)


@dataclass(frozen=True)
class FloorPose:
    """A camera's height, pitch and roll from its floor over the frames of a session.

    Attributes
    ----------
    camera : str
    height_m, pitch_deg, roll_deg : float
        Medians over the frames in which the floor was found (:func:`mounting_of` conventions).
    height_sd_m, pitch_sd_deg, roll_sd_deg : float
        Their standard deviations over those frames (NaN with one frame).
    frames_used, frames_tried : int
        Frames with a floor, and frames looked at.
    floor_fraction : float
        Median share of the image on the floor.
    rms_mm : float
        Median RMS distance of the floor points from their plane, mm.
    """

    camera: str
    height_m: float
    pitch_deg: float
    roll_deg: float
    height_sd_m: float
    pitch_sd_deg: float
    roll_sd_deg: float
    frames_used: int
    frames_tried: int
    floor_fraction: float
    rms_mm: float

    def walker_from_camera(self, mount: Mapping[str, float], /) -> np.ndarray:
        """The camera's ``walker_from_camera``: the floor's three figures, the rest from ``mount``.

        Parameters
        ----------
        mount : mapping
            ``x_m``, ``y_m``, ``yaw_deg`` (e.g. an entry of
            :data:`gaitlab.calibration.ASBGO_MOUNTING`); other keys are ignored.
        """
        return camera_mount(
            x_m=float(mount.get("x_m", 0.0)),
            y_m=float(mount.get("y_m", 0.0)),
            z_m=self.height_m,
            pitch_deg=self.pitch_deg,
            roll_deg=self.roll_deg,
            yaw_deg=float(mount.get("yaw_deg", 0.0)),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready figures (NaN as None)."""
        out: dict[str, Any] = {}
        for key, value in self.__dict__.items():
            if isinstance(value, float):
                out[key] = round(value, 6) if math.isfinite(value) else None
            else:
                out[key] = value
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], /) -> FloorPose:
        """The pose :meth:`to_dict` wrote (None back to NaN)."""
        figures: dict[str, Any] = {k: math.nan if v is None else v for k, v in data.items()}
        return cls(**figures)

    def text(self) -> str:
        """One line: ``0.903 m ± 0.002, pitch −40.5° ± 0.1, roll 1.0° ± 0.1 (12 of 12 frames)``."""

        def sd(value: float, fmt: str) -> str:
            return f" ± {value:{fmt}}" if math.isfinite(value) else ""

        return (
            f"height {self.height_m:.3f} m{sd(self.height_sd_m, '.3f')}, pitch "
            f"{self.pitch_deg:.1f}°{sd(self.pitch_sd_deg, '.1f')}, roll {self.roll_deg:.1f}°"
            f"{sd(self.roll_sd_deg, '.1f')} ({self.frames_used} of {self.frames_tried} frames)"
        )


def fit_floor(
    depths_mm: Iterable[np.ndarray],
    intrinsics: Intrinsics,
    /,
    *,
    camera: str,
    expected: np.ndarray,
    seed: int = 0,
    where: str = "",
) -> FloorPose:
    """The camera's pose above the floor from several depth images of one session.

    Parameters
    ----------
    depths_mm : iterable of ndarray of uint16, shape (H, W)
        Depth images of the camera, mm (0 = no reading); frames spread over the session.
    intrinsics : Intrinsics
        The camera's intrinsics (scaled to the images' size when it differs).
    camera : str
        The camera's name, for messages.
    expected : ndarray, shape (4, 4)
        The expected ``walker_from_camera`` (the documented mounting, or the calibration under
        check): it tells which planes may be the floor (:data:`PRIOR_TOLERANCE_DEG`).
    seed : int
        Seed of the RANSAC draws (the fit is reproducible).
    where : str
        What the images are (``gait_camera depth in session.bag``), for messages.

    Returns
    -------
    FloorPose

    Raises
    ------
    FloorNotFoundError
        No frame shows enough floor (none in view, covered by the user, no depth readings).
    """
    rng = np.random.default_rng(seed)
    up = up_in_camera(expected)
    fits: list[PlaneFit] = []
    tried = 0
    for depth in depths_mm:
        tried += 1
        pts, grid = floor_points(depth, intrinsics)
        fit = fit_plane(pts, expected_up=up, rng=rng, grid_points=grid)
        if fit is not None:
            fits.append(fit)
    if not fits:
        raise FloorNotFoundError(
            f"the floor could not be found in {where or f'the {camera} depth'} ({tried} frames "
            f"looked at: no near-horizontal plane covers {MIN_FLOOR_FRACTION:.0%} of the image)"
        )
    return _combine(camera, fits, tried)


def _combine(camera: str, fits: list[PlaneFit], tried: int) -> FloorPose:
    """Median over frames after dropping frames far (> 4 MAD) from the median normal."""
    figures = np.array([[f.height_m, f.pitch_deg, f.roll_deg] for f in fits])
    med = np.median(figures, axis=0)
    mad = np.median(np.abs(figures - med), axis=0) * 1.4826
    limit = np.maximum(4.0 * mad, [0.005, 0.3, 0.3])
    keep = (np.abs(figures - med) <= limit).all(axis=1)
    used = figures[keep]
    kept = [f for f, k in zip(fits, keep, strict=True) if k]
    centre = np.median(used, axis=0)
    sd = used.std(axis=0, ddof=1) if len(used) > 1 else np.full(3, np.nan)
    return FloorPose(
        camera=camera,
        height_m=float(centre[0]),
        pitch_deg=float(centre[1]),
        roll_deg=float(centre[2]),
        height_sd_m=float(sd[0]),
        pitch_sd_deg=float(sd[1]),
        roll_sd_deg=float(sd[2]),
        frames_used=len(used),
        frames_tried=tried,
        floor_fraction=float(np.median([f.floor_fraction for f in kept])),
        rms_mm=float(np.median([f.rms_m for f in kept]) * 1000.0),
    )


@dataclass(frozen=True)
class FloorCheck:
    """A calibration against the floor: the differences and whether they exceed the tolerance.

    Attributes
    ----------
    camera : str
    calibration, floor : dict
        ``height_m, pitch_deg, roll_deg`` of the calibration (:func:`mounting_of`) and the fit.
    difference : dict
        ``height_m``, ``pitch_deg``, ``roll_deg``: floor − calibration.
    tolerance : dict
        ``height_m``, ``angle_deg``.
    exceeded : list of str
        The figures beyond the tolerance (empty: the calibration agrees with the floor).
    """

    camera: str
    calibration: dict[str, float]
    floor: dict[str, float]
    difference: dict[str, float]
    tolerance: dict[str, float]
    exceeded: list[str]

    @property
    def ok(self) -> bool:
        """The calibration agrees with the floor within the tolerance."""
        return not self.exceeded

    def warning(self, source: str) -> str | None:
        """The one-line warning when the check failed (None when it passed)."""
        if self.ok:
            return None
        d, c, f = self.difference, self.calibration, self.floor
        parts = {
            "height_m": f"height {c['height_m']:.3f} m vs floor {f['height_m']:.3f} m "
            f"({d['height_m'] * 100:+.1f} cm)",
            "pitch_deg": f"pitch {c['pitch_deg']:.1f}° vs floor {f['pitch_deg']:.1f}° "
            f"({d['pitch_deg']:+.1f}°)",
            "roll_deg": f"roll {c['roll_deg']:.1f}° vs floor {f['roll_deg']:.1f}° "
            f"({d['roll_deg']:+.1f}°)",
        }
        return (
            f"rig self-check: the {self.camera} is not where its calibration ({source}) puts "
            f"it — {'; '.join(parts[k] for k in self.exceeded)} (tolerance "
            f"{self.tolerance['height_m'] * 100:g} cm / {self.tolerance['angle_deg']:g}°); the "
            "camera may have been knocked or re-mounted: recalibrate (gaitlab calibrate)"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record for ``run.json``."""
        return {
            "camera": self.camera,
            "calibration": self.calibration,
            "floor": self.floor,
            "difference": self.difference,
            "tolerance": self.tolerance,
            "exceeded": list(self.exceeded),
            "ok": self.ok,
        }


def check_against_floor(
    walker_from_camera: np.ndarray,
    floor: FloorPose,
    /,
    *,
    height_tolerance_m: float = DEFAULT_TOLERANCE["height_m"],
    angle_tolerance_deg: float = DEFAULT_TOLERANCE["angle_deg"],
) -> FloorCheck:
    """Compare a camera's calibration with its floor fit (the rig self-check).

    Parameters
    ----------
    walker_from_camera : ndarray, shape (4, 4)
        The calibration under check (from the bag's ``/tf_static`` or a file).
    floor : FloorPose
        The fit of the same camera in the same session.
    height_tolerance_m, angle_tolerance_deg : float
        Differences beyond these are flagged.
    """
    cal = mounting_of(walker_from_camera)
    fit = {"height_m": floor.height_m, "pitch_deg": floor.pitch_deg, "roll_deg": floor.roll_deg}
    diff = {k: fit[k] - cal[k] for k in cal}
    diff["roll_deg"] = (diff["roll_deg"] + 180.0) % 360.0 - 180.0
    exceeded = [k for k in ("height_m", "pitch_deg", "roll_deg")
                if abs(diff[k]) > (height_tolerance_m if k == "height_m" else angle_tolerance_deg)]
    return FloorCheck(
        camera=floor.camera,
        calibration={k: round(v, 6) for k, v in cal.items()},
        floor={k: round(v, 6) for k, v in fit.items()},
        difference={k: round(v, 6) for k, v in diff.items()},
        tolerance={"height_m": height_tolerance_m, "angle_deg": angle_tolerance_deg},
        exceeded=exceeded,
    )


def session_floor(
    reader: Any,
    cameras: Iterable[str],
    /,
    *,
    expected: Rig,
    frames: int = SESSION_FRAMES,
) -> dict[str, FloorPose | FloorNotFoundError]:
    """Fit the floor of each camera over a session's depth images.

    Parameters
    ----------
    reader : SessionReader
        An open session (:meth:`gaitlab.bags.read.SessionReader.sample_depth` gives the frames).
    cameras : iterable of str
    expected : Rig
        The mounting each camera is expected at (its calibration, or the documented one).
    frames : int
        Depth frames per camera, spread over the recording.

    Returns
    -------
    dict
        Per camera its :class:`FloorPose`, or the :class:`FloorNotFoundError` saying why none.
    """
    out: dict[str, FloorPose | FloorNotFoundError] = {}
    for cam in cameras:
        calib = expected.camera(cam)
        where = f"the {cam} depth of {getattr(reader, 'name', 'the session')}"
        try:
            out[cam] = fit_floor(
                reader.sample_depth(cam, count=frames), calib.intrinsics, camera=cam,
                expected=calib.walker_from_camera, where=where,
            )
        except FloorNotFoundError as err:
            out[cam] = err
    return out


def _mounting_text(mount: Mapping[str, float]) -> str:
    return (
        f"{mount['z_m']:.2f} m above the floor, pitch {mount['pitch_deg']:+.1f}°, roll "
        f"{mount.get('roll_deg', 0.0):+.1f}°, x {mount.get('x_m', 0.0):.2f} m, y "
        f"{mount.get('y_m', 0.0):.2f} m, yaw {mount.get('yaw_deg', 0.0):+.1f}°"
    )


def rig_from_floor(
    reader: Any,
    cameras: Iterable[str],
    /,
    *,
    where: str,
    mounting: Mapping[str, Mapping[str, float]] = ASBGO_MOUNTING,
    posture_from_gait: np.ndarray | None = None,
    frames: int = SESSION_FRAMES,
    mounting_source: str = "the walker's documented mounting",
) -> tuple[Rig, dict[str, FloorPose], list[str], list[str]]:
    """Mount cameras that have intrinsics but no extrinsics by the floor they see.

    Height, pitch and roll of each camera come from its floor; x, y and yaw, which a plane does
    not fix, from ``mounting``. A camera that sees no floor (the posture camera, which looks up
    at the trunk, usually does not) keeps its whole pose from ``mounting``: its pose relative to
    the gait camera is then the walker's documented one. With ``posture_from_gait`` (a measured
    transform between the two cameras, e.g. the walker recorder's ``extrinsics.json``) the
    posture camera follows the gait camera through it instead.

    Parameters
    ----------
    reader : SessionReader
        An open session; its ``rig`` holds the intrinsics (and the mounting of the cameras that
        have one).
    cameras : iterable of str
        The cameras to mount.
    where : str
        The session, for messages.
    mounting : mapping
        Per camera ``x_m, y_m, z_m, pitch_deg, roll_deg, yaw_deg``
        (default :data:`gaitlab.calibration.ASBGO_MOUNTING`).
    posture_from_gait : ndarray, shape (4, 4), optional
        Gait camera optical frame → posture camera optical frame.
    frames : int
        Depth frames per camera.
    mounting_source : str
        What ``mounting`` is, for the notes.

    Returns
    -------
    rig : Rig
    floors : dict of str to FloorPose
        The cameras mounted by their floor.
    documented : list of str
        The cameras that saw no floor and keep the documented mounting.
    notes : list of str
        One line per camera saying where its pose came from (for ``run.json``'s warnings).

    Raises
    ------
    FloorNotFoundError
        The gait camera sees no floor (the pose of the legs rests on it).
    """
    cams = sorted(cameras, key=lambda c: c != GAIT_CAMERA)  # the gait camera first
    documented_rig = Rig(
        posture=CameraCalibration(
            name=POSTURE_CAMERA, intrinsics=reader.rig.posture.intrinsics,
            walker_from_camera=camera_mount(**mounting[POSTURE_CAMERA]),
        ),
        gait=CameraCalibration(
            name=GAIT_CAMERA, intrinsics=reader.rig.gait.intrinsics,
            walker_from_camera=camera_mount(**mounting[GAIT_CAMERA]),
        ),
    )
    measured = posture_from_gait is not None and POSTURE_CAMERA in cams
    fits = session_floor(
        reader, [c for c in cams if not (measured and c == POSTURE_CAMERA)],
        expected=documented_rig, frames=frames,
    )
    calibrations = {c: reader.rig.camera(c) for c in (POSTURE_CAMERA, GAIT_CAMERA)}
    floors: dict[str, FloorPose] = {}
    documented: list[str] = []
    notes: list[str] = []
    for cam in cams:
        if measured and cam == POSTURE_CAMERA:
            assert posture_from_gait is not None
            walker_from_gait = calibrations[GAIT_CAMERA].walker_from_camera
            calibrations[cam] = CameraCalibration(
                name=cam, intrinsics=calibrations[cam].intrinsics,
                walker_from_camera=walker_from_gait @ invert_transform(posture_from_gait),
            )
            notes.append(
                f"calibration: the {cam}'s pose follows the gait camera's through the given "
                "posture-from-gait transform"
            )
            continue
        fit = fits[cam]
        if isinstance(fit, FloorNotFoundError):
            if cam == GAIT_CAMERA:
                raise FloorNotFoundError(
                    f"{where}: {fit}; give a calibration file (--calibration, e.g. one written "
                    "by `gaitlab calibrate` on a session with the floor in view)"
                )
            documented.append(cam)
            calibrations[cam] = documented_rig.camera(cam)
            notes.append(
                f"calibration: the {cam} sees no floor, so its pose relative to the gait camera "
                f"is {mounting_source} ({_mounting_text(mounting[cam])}); give "
                "the measured transform between the cameras (--posture-from-gait) or a "
                "calibration file (--calibration) for its true pose"
            )
            continue
        floors[cam] = fit
        calibrations[cam] = CameraCalibration(
            name=cam, intrinsics=calibrations[cam].intrinsics,
            walker_from_camera=fit.walker_from_camera(mounting[cam]),
        )
        notes.append(
            f"calibration: the {cam}'s {fit.text()} come from the floor it sees; its x, y and "
            f"yaw are {mounting_source}"
        )
    rig = Rig(posture=calibrations[POSTURE_CAMERA], gait=calibrations[GAIT_CAMERA])
    return rig, floors, documented, notes


def calibrate_from_floor(reader: Any, /, *, posture_from_gait: Path | str | None = None) -> None:
    """Mount a session's uncalibrated cameras by their floor (:func:`rig_from_floor`).

    The cameras an open reader (``SessionReader(..., allow_uncalibrated=True)``) lists as
    ``uncalibrated`` get their height, pitch and roll from the floor in their depth images and
    the rest from the walker's documented mounting; a camera that sees no floor (usually the
    posture camera) keeps the documented mounting, with a warning, and a gait camera that sees
    none is a :class:`CalibrationError`. The reader's ``rig``, ``floor``, ``floor_mounted``,
    ``warnings`` and ``calibration_source`` (``floor``, or ``bag + floor (camera)``) are
    updated. Nothing is done when every camera is calibrated.

    Parameters
    ----------
    reader : SessionReader
        An open session.
    posture_from_gait : Path, optional
        A file with the measured transform between the cameras
        (:func:`gaitlab.bags.calibration_files.load_posture_from_gait`); the posture camera then
        follows the gait camera's floor pose through it.
    """
    from gaitlab.bags.calibration_files import load_posture_from_gait

    cameras = list(reader.uncalibrated)
    if not cameras:
        return
    reader.rig, reader.floor, reader.floor_mounted, notes = rig_from_floor(
        reader, cameras, where=f"{reader.name} (no {reader.tf_topic} mounting)",
        posture_from_gait=(
            load_posture_from_gait(posture_from_gait) if posture_from_gait is not None else None
        ),
    )
    for note in notes:
        log.info("%s: %s", reader.name, note)  # analyze logs run.json's warnings at the end
    reader.warnings.extend(notes)
    reader.calibration_source = "floor" if len(cameras) == len(reader.cameras) else (
        f"bag + floor ({', '.join(cameras)})"
    )


def floor_check_entries(reader: Any, /) -> dict[str, dict[str, Any]]:
    """Per camera, :func:`rig_self_check`'s entry with its ``text`` (``gaitlab inspect``).

    The uncalibrated cameras are mounted by their floor first (:func:`calibrate_from_floor`),
    as analyze mounts them.
    """
    calibrate_from_floor(reader)
    check, _ = rig_self_check(reader)
    return {cam: {**entry, "text": _floor_text(entry)} for cam, entry in check["cameras"].items()}


def _floor_text(entry: Mapping[str, Any], /) -> str:
    """One camera's floor fit beside its calibration, as one line."""
    fit, status = entry.get("floor"), entry.get("status")
    if not fit:
        return f"{status} ({entry.get('reason') or 'no floor in view'})"
    text = FloorPose.from_dict(fit).text()
    check = entry.get("check")
    if check:
        d = check["difference"]
        text += (
            f"; vs calibration {d['height_m'] * 100:+.1f} cm, pitch {d['pitch_deg']:+.1f}°, "
            f"roll {d['roll_deg']:+.1f}° — "
            + ("agrees" if check["ok"] else f"FLAGGED ({', '.join(check['exceeded'])})")
        )
    elif status == "from floor":
        text += " (the calibration comes from it: no tf)"
    return text


def rig_self_check(
    reader: Any,
    /,
    *,
    height_tolerance_m: float = DEFAULT_TOLERANCE["height_m"],
    angle_tolerance_deg: float = DEFAULT_TOLERANCE["angle_deg"],
    frames: int = SESSION_FRAMES,
) -> tuple[dict[str, Any], list[str]]:
    """The rig self-check of a session: every calibrated camera against its floor.

    A camera whose pose came from its floor (no tf, no file: ``reader.floor``) is recorded, not
    checked against itself. A gait camera without a visible floor is a warning (nothing could be
    checked); a posture camera without one is only recorded, since it usually looks above the
    floor.

    Parameters
    ----------
    reader : SessionReader
        An open session with its ``rig`` and ``calibration_source``.
    height_tolerance_m, angle_tolerance_deg : float
        :func:`check_against_floor`'s tolerances.
    frames : int
        Depth frames per camera.

    Returns
    -------
    record : dict
        For ``run.json``'s ``rig_check``: ``calibration_source``, ``frames_per_camera``,
        ``tolerance`` and per camera ``status`` (``ok``, ``flagged``, ``no floor``,
        ``from floor``, ``documented mounting``), ``floor`` (the fit), ``check``
        (:meth:`FloorCheck.to_dict`) and ``reason``.
    warnings : list of str
        One line per flagged camera, and for a gait camera whose floor could not be found.
    """
    source = str(reader.calibration_source)
    from_floor = dict(getattr(reader, "floor", {}))
    documented = list(getattr(reader, "floor_mounted", []))
    to_check = [c for c in reader.cameras if c not in from_floor and c not in documented]
    fits = session_floor(reader, to_check, expected=reader.rig, frames=frames)
    cameras: dict[str, Any] = {}
    warnings: list[str] = []
    for cam in reader.cameras:
        if cam in from_floor:
            cameras[cam] = {"status": "from floor", "floor": from_floor[cam].to_dict(),
                            "check": None, "reason": None}
            continue
        if cam in documented:
            cameras[cam] = {"status": "documented mounting", "floor": None, "check": None,
                            "reason": "no floor in view"}
            continue
        fit = fits[cam]
        if isinstance(fit, FloorNotFoundError):
            cameras[cam] = {"status": "no floor", "floor": None, "check": None,
                            "reason": str(fit)}
            if cam == GAIT_CAMERA:
                warnings.append(f"rig self-check not done: {fit}")
            continue
        check = check_against_floor(
            reader.rig.camera(cam).walker_from_camera, fit,
            height_tolerance_m=height_tolerance_m, angle_tolerance_deg=angle_tolerance_deg,
        )
        cameras[cam] = {"status": "ok" if check.ok else "flagged", "floor": fit.to_dict(),
                        "check": check.to_dict(), "reason": None}
        text = check.warning(source)
        if text:
            warnings.append(text)
    record = {
        "calibration_source": source,
        "frames_per_camera": frames,
        "tolerance": {"height_m": height_tolerance_m, "angle_deg": angle_tolerance_deg},
        "cameras": cameras,
    }
    return record, warnings


def calibrate_session(
    session: Path | str,
    out: Path | str,
    /,
    *,
    mounting: Path | str | None = None,
    posture_from_gait: Path | str | None = None,
    frames: int = SESSION_FRAMES,
    overwrite: bool = False,
    **reader_options: Any,
) -> tuple[Rig, dict[str, Any]]:
    """Estimate a session's rig from its floor and write it as a calibration file.

    The file is gaitlab's calibration JSON (``Rig.to_dict`` layout, what ``--calibration``
    reads), with the figures behind it under ``gaitlab_calibration``: per camera the floor fit
    (or why none) and the mounting the other degrees of freedom came from.

    Parameters
    ----------
    session : Path
        A ROS1 bag or ROS2 bag folder (its ``/tf_static``, if any, is not used: the floor is).
    out : Path
        The calibration file to write (atomically).
    mounting : Path, optional
        A JSON file with, per camera (``posture_camera``, ``gait_camera``), any of ``x_m, y_m,
        z_m, pitch_deg, roll_deg, yaw_deg`` (:func:`gaitlab.calibration.camera_mount`): the
        given offsets for what the floor does not fix, and the whole pose of a camera that sees
        no floor. Missing figures are the walker's documented mounting.
    posture_from_gait : Path, optional
        The measured gait → posture transform
        (:func:`gaitlab.bags.calibration_files.load_posture_from_gait`).
    frames : int
        Depth frames per camera.
    overwrite : bool
        Replace an existing file.
    **reader_options
        Passed to :class:`gaitlab.bags.read.SessionReader` (``profile``, ``topics``,
        ``single_camera``, ``depth_only``).

    Returns
    -------
    rig : Rig
    record : dict
        What was written under ``gaitlab_calibration``.

    Raises
    ------
    FloorNotFoundError
        The gait camera sees no floor.
    CalibrationError, BagError, OutputError, InputError
        A bad mounting file, an unreadable session, an existing output or a folder at ``out``,
        ``frames`` outside
        1 to :data:`MAX_SESSION_FRAMES`.
    """
    import json

    from gaitlab.bags.calibration_files import load_posture_from_gait
    from gaitlab.bags.read import SessionReader
    from gaitlab.io.atomic import check_output_path, write_text_atomic

    if not 1 <= frames <= MAX_SESSION_FRAMES:
        raise InputError(
            f"--frames must be between 1 and {MAX_SESSION_FRAMES} depth frames per camera, "
            f"got {frames}"
        )
    target = Path(out)
    inputs = [p for p in (session, mounting, posture_from_gait) if p is not None]
    check_output_path(
        target, overwrite=overwrite, what="calibration file", file=True, inputs=inputs
    )
    mount = _read_mounting(Path(mounting)) if mounting is not None else dict(ASBGO_MOUNTING)
    transform = load_posture_from_gait(posture_from_gait) if posture_from_gait else None
    with SessionReader(session, allow_uncalibrated=True, **reader_options) as reader:
        rig, floors, documented, notes = rig_from_floor(
            reader, reader.cameras, where=reader.name, mounting=mount,
            posture_from_gait=transform, frames=frames,
            mounting_source=f"the mounting of {mounting}" if mounting else
            "the walker's documented mounting",
        )
        record = {
            "method": "floor plane (gaitlab.floor): height, pitch and roll from the floor; x, y "
            "and yaw from the mounting",
            "session": str(session),
            "frames_per_camera": frames,
            "cameras": {cam: fit.to_dict() for cam, fit in floors.items()},
            "documented_mounting": documented,
            "posture_from_gait": str(posture_from_gait) if posture_from_gait else None,
            "mounting": {cam: dict(mount[cam]) for cam in (POSTURE_CAMERA, GAIT_CAMERA)},
            "mounting_source": str(mounting) if mounting else "gaitlab.calibration.ASBGO_MOUNTING",
            "notes": notes,
        }
    data = {**rig.to_dict(), "gaitlab_calibration": record}
    write_text_atomic(target, json.dumps(data, indent=2) + "\n")
    return rig, record


def _read_mounting(path: Path) -> dict[str, dict[str, float]]:
    """A mounting file: per camera the figures of :func:`camera_mount` (the rest documented)."""
    from gaitlab.bags.calibration_files import read_json

    data = read_json(path, what="mounting file")
    keys = set(ASBGO_MOUNTING[GAIT_CAMERA])
    if not isinstance(data, dict) or set(data) - {POSTURE_CAMERA, GAIT_CAMERA}:
        raise CalibrationError(
            f"mounting file {path} must be an object with posture_camera and/or gait_camera"
        )
    out = {cam: dict(ASBGO_MOUNTING[cam]) for cam in (POSTURE_CAMERA, GAIT_CAMERA)}
    for cam, entry in data.items():
        bad = set(entry) - keys if isinstance(entry, dict) else {"(not an object)"}
        if bad:
            raise CalibrationError(
                f"mounting file {path}: {cam} has {', '.join(sorted(bad))} (expected any of "
                f"{', '.join(sorted(keys))})"
            )
        try:
            figures = {k: float(v) for k, v in entry.items()}
        except (TypeError, ValueError) as err:
            raise CalibrationError(f"mounting file {path}: {cam}: {err}") from err
        infinite = sorted(k for k, v in figures.items() if not math.isfinite(v))
        if infinite:
            raise CalibrationError(
                f"mounting file {path}: {cam} has {', '.join(infinite)} not a finite number"
            )
        out[cam].update(figures)
    return out
