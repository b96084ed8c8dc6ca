"""The shank's axis measured in the gait camera's depth: what the ankle and knee rest on.

The gait camera sees each shank over most of its length, from the ankle up to the knee at the
top edge of the image (on the real walker too), but the
knee itself only as a few pixels at the edge, or not at all with a tall subject or a steep
mounting. What moves the knee in a walk is mostly toward the camera, which only the depth shows.
So the shank's 3D direction is measured directly: the depth along the shank's image, between the
2D-Stage's ankle and knee, back-projected and fitted with a straight line (a robust principal
axis). The front of a shank is a straight surface line parallel to the bone (a cylinder's
generator), so the fitted direction is the shank's, whatever its radius.

:func:`observe_shanks` runs on the depth frames beside the 2D-Stage; after the 3D-Stage,
:func:`place_knees` puts each ankle on its shank's axis and the knee the session's shank length
up it. Measured against the 3D-Stage's knees: docs/measurements.md, "Knees from the depth".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from gaitlab.calibration import Rig
from gaitlab.errors import InputError
from gaitlab.pose.preprocess import CAMERA_SIZE
from gaitlab.skeleton import POSE_KEYPOINTS, SIDE_PREFIX, SIDES

SAMPLE_FRACTIONS: Final[np.ndarray] = np.linspace(0.1, 0.8, 24)
"""Where the depth is read along the shank's image, as fractions of the way from the 2D ankle
(0) to the 2D knee (1), short of the thigh at the top. (Seen from above, the upper shank hides
the lower: in late stance the lowest samples land on the shank well above the sock.)"""

SAMPLE_WINDOW_PX: Final[int] = 5
"""Side of the square window whose valid-pixel median is one sample's depth, 640×480 px."""

INLIER_M: Final[float] = 0.002
"""Largest distance of a sample from the shank's line for it to count as on the shank, at 1 m
range, m (it grows with the range squared: :func:`_inlier_tolerance_m`)."""

MIN_INLIER_M: Final[float] = 0.003
"""The tolerance's floor, m."""

LEG_HALF_WIDTH_PX: Final[int] = 60
"""How far from a sample, along its image row, the leg's edges are looked for, px."""

LEG_DEPTH_BAND_M: Final[float] = 0.07
"""Depth difference from a sample within which a pixel of its row belongs to the same leg, m."""

MIN_INLIERS: Final[int] = 5
"""Fewest samples a shank direction may rest on."""

MIN_SPAN_M: Final[float] = 0.08
"""Shortest stretch of shank, along the fitted line, the inliers must cover, m."""

MIN_IMAGE_SPAN_PX: Final[float] = 25.0
"""Shortest 2D ankle–knee distance in the image for the shank to be sampled at all, px."""


@dataclass(frozen=True)
class ShankObservation:
    """The shanks measured in the gait camera's depth, per frame set and side.

    Attributes
    ----------
    direction_walker : ndarray, shape (N, 2, 3)
        Unit vector from ankle to knee in the walker frame; NaN where the shank was not
        measured. Sides in :data:`gaitlab.skeleton.SIDES` order.
    support : ndarray, shape (N, 2)
        Share of the shank's samples the line rests on, in [0, 1] (0 where not measured).
    rms_m : ndarray, shape (N, 2)
        RMS distance of those samples from the line, m (NaN where not measured).
    axis_point_walker : ndarray, shape (N, 2, 3)
        A point of the shank's axis in the walker frame, m: the fitted surface line moved away
        from the camera by the shank's radius as its image width gives it
        (:func:`_axis_points`).
    """

    direction_walker: np.ndarray
    support: np.ndarray
    rms_m: np.ndarray
    axis_point_walker: np.ndarray

    @property
    def measured(self) -> np.ndarray:
        """(N, 2) bool: the frame sets and sides with a shank direction."""
        return np.asarray(np.isfinite(self.direction_walker).all(axis=-1))


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot products over the last axis, broadcast.

    Row by row, so that a frame set's result does not depend on the batch it came in (einsum's
    vectorised sums may).
    """
    return np.asarray((a * b).sum(axis=-1))


def _side_indices(side: str) -> tuple[int, int]:
    p = SIDE_PREFIX[side]
    return POSE_KEYPOINTS.index(p + "knee"), POSE_KEYPOINTS.index(p + "ankle")


def _sample_depth_m(depth_mm: np.ndarray, uv: np.ndarray, window_px: int) -> np.ndarray:
    """Median of the non-zero pixels in a window around each (N, S) sample, m; NaN if none."""
    height, width = CAMERA_SIZE
    r = window_px // 2
    finite = np.isfinite(uv).all(axis=-1)
    ui = np.rint(np.where(finite, uv[..., 0], -1e6)).astype(np.int64)
    vi = np.rint(np.where(finite, uv[..., 1], -1e6)).astype(np.int64)
    inside = finite & (ui >= r) & (ui < width - r) & (vi >= r) & (vi < height - r)
    offsets = np.arange(-r, r + 1)
    rows = np.clip(vi[..., None, None] + offsets[:, None], 0, height - 1)
    cols = np.clip(ui[..., None, None] + offsets[None, :], 0, width - 1)
    frame = np.arange(depth_mm.shape[0])[:, None, None, None]
    win = depth_mm[frame, rows, cols].reshape(*uv.shape[:-1], -1)
    values = np.where(win > 0, win.astype(np.float64), np.nan)
    values[~inside] = np.nan
    out = np.full(uv.shape[:-1], np.nan)
    valid = np.isfinite(values).any(axis=-1)
    if valid.any():
        out[valid] = np.nanmedian(values[valid], axis=-1)  # rows with a value only
    return out / 1000.0


LEG_MAX_HOLE_PX: Final[int] = 6
"""Longest run of pixels without a depth reading that a leg's run crosses, px. Dark fabrics
return little of the projector's light: black trousers lose a third of their pixels or more
(docs/simulator-realism.md), and a run that ended at its first hole made the leg half as wide,
its axis centimetres too near the camera (docs/measurements.md, "Dark trousers")."""


def _run_length(on_leg: np.ndarray, off_leg: np.ndarray, /) -> tuple[np.ndarray, np.ndarray]:
    """Pixels from the first of each (..., W) row to the last of the leg's run through it.

    The run goes on across holes (pixels neither on nor off the leg) of up to
    :data:`LEG_MAX_HOLE_PX` and ends at the first pixel off the leg or the first longer hole.
    Returns the count up to the run's last pixel on the leg (0: the row starts off the leg),
    and whether the run ended inside the row (its edge was found).
    """
    shape = on_leg.shape[:-1]
    alive = np.ones(shape, dtype=bool)
    hole = np.zeros(shape, dtype=np.int64)
    last = np.zeros(shape, dtype=np.int64)
    for k in range(on_leg.shape[-1]):
        on, off = on_leg[..., k], off_leg[..., k]
        alive &= ~off
        hole = np.where(on | off, 0, hole + 1)
        alive &= hole <= LEG_MAX_HOLE_PX
        last = np.where(alive & on, k + 1, last)
    return last, ~alive


def _centre_on_leg(
    depth_mm: np.ndarray, uv: np.ndarray, z_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Move each sample sideways to the middle of the leg's run of depth on its image row.

    The 2D-Stage's ankle and knee are a few pixels off the shank's image axis, which would lead
    the samples across the shank's surface instead of along it. On each sample's row the leg
    is the run of pixels, around the sample, whose depth is within :data:`LEG_DEPTH_BAND_M` of
    the sample's, across holes without a reading (:func:`_run_length`); the middle of a
    horizontal chord of a straight band lies on its centre line, whatever the band's tilt.
    Samples without depth stay where they are. Also returns the run's half width, px (NaN
    where there is no run, or its edge lies beyond :data:`LEG_HALF_WIDTH_PX`).
    """
    height, width = CAMERA_SIZE
    half = LEG_HALF_WIDTH_PX
    offsets = np.arange(-half, half + 1)
    finite = np.isfinite(uv).all(axis=-1) & np.isfinite(z_m)
    ui = np.rint(np.where(finite, uv[..., 0], 0)).astype(np.int64)
    vi = np.clip(np.rint(np.where(finite, uv[..., 1], 0)).astype(np.int64), 0, height - 1)
    cols = ui[..., None] + offsets  # (N, S, 2h+1)
    inside = (cols >= 0) & (cols < width)
    frame = np.arange(depth_mm.shape[0])[:, None, None]
    row = depth_mm[frame, vi[..., None], np.clip(cols, 0, width - 1)].astype(np.float64) / 1e3
    near = np.abs(row - np.nan_to_num(z_m)[..., None]) <= LEG_DEPTH_BAND_M
    on_leg = inside & (row > 0) & near
    off_leg = ~inside | ((row > 0) & ~near)
    right, right_edge = _run_length(on_leg[..., half:], off_leg[..., half:])
    left, left_edge = _run_length(on_leg[..., half::-1], off_leg[..., half::-1])
    shift = np.where(finite & (left > 0) & (right > 0), (right - left) / 2.0, 0.0)
    out = uv.copy()
    out[..., 0] = uv[..., 0] + shift
    found = finite & (left > 0) & (right > 0) & left_edge & right_edge
    return out, np.where(found, (left + right - 1) / 2.0, np.nan)


def _axis_points(
    points: np.ndarray, inliers: np.ndarray, direction: np.ndarray, half_width_m: np.ndarray
) -> np.ndarray:
    """A point of each shank's axis, in the camera frame: behind the surface line's centroid.

    The samples lie on the shank's front, the generator of the cylinder nearest the camera; the
    axis is one radius behind it, in the plane through the camera and the line. The radius is
    the median half width of the leg's runs through the inliers (:func:`_centre_on_leg`).
    """
    keep = inliers & np.isfinite(half_width_m)
    centroid = np.where(inliers[..., None], np.nan_to_num(points), 0.0).sum(axis=1) / np.maximum(
        inliers.sum(axis=1), 1
    )[:, None]
    radius = np.full(keep.shape[0], np.nan)
    some = keep.any(axis=1)
    radius[some] = np.nanmedian(np.where(keep, half_width_m, np.nan)[some], axis=1)
    d = np.nan_to_num(direction)
    away = centroid - _dot(centroid, d)[:, None] * d  # from the camera, ⟂ axis
    away /= np.maximum(np.linalg.norm(away, axis=-1, keepdims=True), 1e-9)
    return np.asarray(centroid + radius[:, None] * away)


def _fit_lines(points: np.ndarray, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal axis of each row's kept points: centroid (M, 3) and unit direction (M, 3)."""
    w = keep.astype(np.float64)
    n = np.maximum(w.sum(axis=1), 1.0)
    p = np.where(keep[..., None], points, 0.0)
    centroid = p.sum(axis=1) / n[:, None]
    d = np.where(keep[..., None], points - centroid[:, None, :], 0.0)
    cov = (d[..., :, None] * d[..., None, :]).sum(axis=1) / n[:, None, None]
    _, vecs = np.linalg.eigh(cov)
    return centroid, vecs[..., -1]


def _inlier_tolerance_m(points: np.ndarray) -> np.ndarray:
    """Distance from a line within which a sample is on the shank, per sample (..., ) m.

    The depth of a structured-light sensor is quantised in disparity, so its steps grow with
    the square of the range: :data:`INLIER_M` at 1 m, never below :data:`MIN_INLIER_M`.
    """
    z = np.nan_to_num(points[..., 2], nan=1.0)
    return np.maximum(MIN_INLIER_M, INLIER_M * z**2)


def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Sample pairs at least a third of the samples apart (the candidate lines' two points)."""
    i, j = np.triu_indices(n, k=max(1, n // 3))
    return i, j


def _robust_lines(
    points: np.ndarray, valid: np.ndarray, /
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The line through the most samples, refitted on them; (direction, inliers, distance).

    Every pair of samples (:func:`_pairs`) proposes a line; the one with the most samples
    within :func:`_inlier_tolerance_m` wins (an exhaustive RANSAC: a thigh, a hand or the other
    leg in front of the shank, or the floor behind its edge, are what it leaves out), and its
    inliers are fitted by their principal axis.
    """
    m, n, _ = points.shape
    p = np.nan_to_num(points)
    tol = _inlier_tolerance_m(points)
    i, j = _pairs(n)
    pair_ok = valid[:, i] & valid[:, j]  # (M, P)
    a = p[:, i]  # (M, P, 3)
    u = p[:, j] - a
    u /= np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-9)
    rel = p[:, None, :, :] - a[:, :, None, :]  # (M, P, S, 3)
    along = _dot(rel, u[:, :, None, :])
    dist = np.linalg.norm(rel - along[..., None] * u[:, :, None, :], axis=-1)
    close = (dist <= tol[:, None, :]) & valid[:, None, :] & pair_ok[..., None]
    best = close.sum(axis=2).argmax(axis=1)
    keep = close[np.arange(m), best]
    direction = np.full((m, 3), np.nan)
    enough = keep.sum(axis=1) >= MIN_INLIERS
    if enough.any():
        centroid, direction = _fit_lines(p, keep & enough[:, None])
        rel1 = p - centroid[:, None, :]
        along1 = _dot(rel1, direction[:, None, :])
        dist1 = np.linalg.norm(rel1 - along1[..., None] * direction[:, None, :], axis=-1)
        keep &= dist1 <= tol
    else:
        dist1 = np.full(valid.shape, np.inf)
    return direction, keep, dist1


def _checked_inputs(
    what: str, camera: str, depth_mm: np.ndarray, uv_camera_px: np.ndarray,
    camera_index: np.ndarray, /,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The depth frames, 2D keypoints and camera indices as arrays.

    A one-line error unless they are (N, 480, 640) and (N, 17, 2) of the same N.
    """
    depth = np.asarray(depth_mm)
    uv = np.asarray(uv_camera_px, dtype=np.float64)
    n = uv.shape[0]
    if depth.shape != (n, *CAMERA_SIZE) or uv.shape != (n, len(POSE_KEYPOINTS), 2):
        raise InputError(
            f"{what} needs {camera} depth (N, {CAMERA_SIZE[0]}, {CAMERA_SIZE[1]}) and "
            f"keypoints (N, {len(POSE_KEYPOINTS)}, 2) of the same N, got {depth.shape} and "
            f"{uv.shape}"
        )
    return depth, uv, np.asarray(camera_index)


@dataclass(frozen=True)
class _Line:
    """A leg segment's fitted line per frame set (:func:`_fitted_line`)."""

    ok: np.ndarray  # (N,) bool: passed the gates
    direction: np.ndarray  # (N, 3) in the camera frame
    walker: np.ndarray  # (N, 3) in the walker frame, oriented
    inliers: np.ndarray  # (N, S) bool
    support: np.ndarray  # (N,) share of the samples on the line
    rms_m: np.ndarray  # (N,) their RMS distance from it


def _fitted_line(points: np.ndarray, seen: np.ndarray, rotation: np.ndarray, /, *, up: bool,
                 ) -> _Line:
    """The robust line through each frame set's samples (camera frame), with the gates.

    :func:`_robust_lines`, then :data:`MIN_INLIERS` samples over :data:`MIN_SPAN_M` of the
    segment; the direction turned into the walker frame (``rotation``) and pointed up (``up``)
    or down.
    """
    direction, inliers, dist = _robust_lines(points, np.isfinite(points).all(axis=-1))
    along = _dot(np.nan_to_num(points), np.nan_to_num(direction)[:, None, :])
    extent = np.where(inliers, along, -np.inf).max(axis=1) + np.where(
        inliers, -along, -np.inf
    ).max(axis=1)  # max − min over the inliers; -inf where there are none
    ok = seen & (inliers.sum(axis=1) >= MIN_INLIERS) & (np.nan_to_num(extent) >= MIN_SPAN_M)
    walker = _dot(direction[:, None, :], rotation)  # rotation @ d, row by row
    wrong_way = walker[:, 2] < 0 if up else walker[:, 2] > 0
    walker *= np.where(wrong_way, -1.0, 1.0)[:, None]
    count = inliers.sum(axis=1)
    sq = np.where(inliers, dist, 0.0) ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(sq.sum(axis=1) / count)
    return _Line(ok=ok, direction=direction, walker=walker, inliers=inliers,
                 support=count / points.shape[1], rms_m=rms)


def observe_shanks(
    gait_depth_mm: np.ndarray,
    uv_camera_px: np.ndarray,
    camera_index: np.ndarray,
    rig: Rig,
    /,
) -> ShankObservation:
    """Measure each shank's direction in the gait camera's depth.

    Parameters
    ----------
    gait_depth_mm : ndarray, shape (N, 480, 640), uint16
        Gait camera depth frames, mm, 0 = no reading.
    uv_camera_px : ndarray, shape (N, 17, 2)
        The 2D-Stage's keypoints in their camera's pixels (pose keypoint order).
    camera_index : ndarray of int, shape (N, 17)
        0 posture camera, 1 gait camera.
    rig : Rig
        The session's calibration (the gait camera's intrinsics and mounting).

    Returns
    -------
    ShankObservation

    Notes
    -----
    A side is measured where its 2D ankle is in the gait camera's image and its 2D knee at
    least :data:`MIN_IMAGE_SPAN_PX` above it (a knee the 2D-Stage placed in the posture camera's
    image is taken at the top edge, straight above the ankle). The depth is read at
    :data:`SAMPLE_FRACTIONS` of the way from ankle to knee, each sample moved to the middle of
    the leg on its image row (:func:`_centre_on_leg`), back-projected with the gait camera's
    intrinsics, and fitted with a straight line through the most samples
    (:func:`_robust_lines`): what lies in front of the shank (the thigh, a hand, the other leg)
    or behind its edge (the floor) is left out. A line needs :data:`MIN_INLIERS` samples over
    :data:`MIN_SPAN_M` of shank.
    """
    depth, uv, cam = _checked_inputs(
        "observe_shanks", "gait", gait_depth_mm, uv_camera_px, camera_index
    )
    n = uv.shape[0]
    directions = np.full((n, len(SIDES), 3), np.nan)
    support = np.zeros((n, len(SIDES)))
    rms = np.full((n, len(SIDES)), np.nan)
    rotation = rig.gait.walker_from_camera[:3, :3]
    translation = rig.gait.walker_from_camera[:3, 3]
    fx = rig.gait.intrinsics.fx
    axis_points = np.full((n, len(SIDES), 3), np.nan)
    for s, side in enumerate(SIDES):
        knee, ankle = _side_indices(side)
        a, k = uv[:, ankle], uv[:, knee].copy()
        # a knee the 2D-Stage put in the other image is above this one: the shank runs up
        # from the ankle to the top edge
        above = cam[:, knee] != 1
        k[above] = np.stack([a[above, 0], np.zeros(int(above.sum()))], axis=-1)
        seen = (cam[:, ankle] == 1) & np.isfinite(a).all(-1) & np.isfinite(k).all(-1)
        seen &= np.linalg.norm(np.nan_to_num(k - a), axis=-1) >= MIN_IMAGE_SPAN_PX
        if not seen.any():
            continue
        samples_uv = a[:, None, :] + SAMPLE_FRACTIONS[None, :, None] * (k - a)[:, None, :]
        z = _sample_depth_m(depth, samples_uv, SAMPLE_WINDOW_PX)
        z[~seen] = np.nan
        samples_uv, half_width_px = _centre_on_leg(depth, samples_uv, z)
        z = _sample_depth_m(depth, samples_uv, SAMPLE_WINDOW_PX)
        z[~seen] = np.nan
        points = rig.gait.intrinsics.backproject(samples_uv, z)
        # from the ankle up to the knee: a standing or walking shank never points down
        line = _fitted_line(points, seen, rotation, up=True)
        ok = line.ok
        axis_point = _axis_points(points, line.inliers, line.direction, half_width_px * z / fx)
        directions[ok, s] = line.walker[ok]
        axis_points[ok, s] = _dot(axis_point[ok][:, None, :], rotation) + translation
        support[ok, s], rms[ok, s] = line.support[ok], line.rms_m[ok]
    return ShankObservation(
        direction_walker=directions, support=support, rms_m=rms, axis_point_walker=axis_points
    )


THIGH_FRACTIONS: Final[np.ndarray] = np.linspace(0.15, 0.95, 24)
"""Where the posture camera's depth is read along the thigh, as fractions of the way from the
2D-Stage's hip down to :data:`THIGH_LAST_ROW_PX` (the hip itself is the pelvis's surface)."""

THIGH_LAST_ROW_PX: Final[float] = 470.0
"""The lowest posture-image row the thigh is sampled at (the edge rows have no depth)."""

MIN_THIGH_SUPPORT: Final[float] = 0.3
"""Least share of the thigh's samples its line must rest on (a hand or the other thigh across
the samples leaves fewer)."""

MIN_THIGH_IMAGE_SPAN_PX: Final[float] = 90.0
"""Fewest rows of thigh below the 2D hip for the thigh to be fitted: less is the groin and the
pelvis's surface more than the thigh's (chosen on the validation sessions:
docs/measurements.md, "The thigh from the posture depth")."""


@dataclass(frozen=True)
class ThighObservation:
    """The thighs measured in the posture camera's depth, per frame set and side.

    Attributes
    ----------
    direction_walker : ndarray, shape (N, 2, 3)
        Unit vector from hip to knee in the walker frame; NaN where not measured.
    support : ndarray, shape (N, 2)
        Share of the thigh's samples the line rests on (0 where not measured).
    rms_m : ndarray, shape (N, 2)
        RMS distance of those samples from the line, m (NaN where not measured).
    """

    direction_walker: np.ndarray
    support: np.ndarray
    rms_m: np.ndarray

    @property
    def measured(self) -> np.ndarray:
        """(N, 2) bool: the frame sets and sides with a thigh direction."""
        return np.asarray(np.isfinite(self.direction_walker).all(axis=-1))


def _image_lines(uv: np.ndarray, ok: np.ndarray, /) -> np.ndarray:
    """Each row's samples moved onto the image line u = a·v + b fitted through its ``ok`` ones.

    Rows with fewer than four usable samples keep their samples. Sums row by row.
    """
    w = ok.astype(np.float64)
    n = w.sum(axis=1)
    u, v = np.nan_to_num(uv[..., 0]), np.nan_to_num(uv[..., 1])
    sv, su = (w * v).sum(axis=1), (w * u).sum(axis=1)
    svv, svu = (w * v * v).sum(axis=1), (w * v * u).sum(axis=1)
    det = n * svv - sv * sv
    fit = (n >= 4) & (np.abs(det) > 1e-9)
    safe = np.where(fit, det, 1.0)
    a = np.where(fit, (n * svu - sv * su) / safe, 0.0)
    b = np.where(fit, (su - a * sv) / np.maximum(n, 1.0), 0.0)
    out = uv.copy()
    out[..., 0] = np.where(fit[:, None], a[:, None] * uv[..., 1] + b[:, None], uv[..., 0])
    return out


def observe_thighs(
    posture_depth_mm: np.ndarray,
    uv_camera_px: np.ndarray,
    camera_index: np.ndarray,
    rig: Rig,
    /,
) -> ThighObservation:
    """Measure each thigh's direction in the posture camera's depth, below the 2D-Stage's hip.

    Parameters
    ----------
    posture_depth_mm : ndarray, shape (N, 480, 640), uint16
        Posture camera depth frames, mm, 0 = no reading.
    uv_camera_px, camera_index : ndarray
        As :func:`observe_shanks`.
    rig : Rig

    Returns
    -------
    ThighObservation

    Notes
    -----
    The posture camera sees the thighs from the hips down to its image's bottom edge, the
    knees below it. A side is measured where its 2D hip is in the posture image at least
    :data:`MIN_THIGH_IMAGE_SPAN_PX` above :data:`THIGH_LAST_ROW_PX`. The depth is read at
    :data:`THIGH_FRACTIONS` of the way down, first straight below the hip, each sample centred
    on the leg's run of depth on its row (:func:`_centre_on_leg`); then again along the image
    line through those centres (the thigh leans in the image), centred again, back-projected and
    fitted by the line through the most samples (:func:`_robust_lines`), with the shank's gates
    (:data:`MIN_INLIERS` samples over :data:`MIN_SPAN_M`) and :data:`MIN_THIGH_SUPPORT`. The
    direction is the front surface line's, as the shank's: a thigh narrows to the knee, so it
    may lean a little from the bone.
    """
    depth, uv, cam = _checked_inputs(
        "observe_thighs", "posture", posture_depth_mm, uv_camera_px, camera_index
    )
    n = uv.shape[0]
    directions = np.full((n, len(SIDES), 3), np.nan)
    support = np.zeros((n, len(SIDES)))
    rms = np.full((n, len(SIDES)), np.nan)
    rotation = rig.posture.walker_from_camera[:3, :3]
    for s, side in enumerate(SIDES):
        hip = POSE_KEYPOINTS.index(SIDE_PREFIX[side] + "hip")
        h = uv[:, hip]
        span = THIGH_LAST_ROW_PX - h[:, 1]
        seen = (cam[:, hip] == 0) & np.isfinite(h).all(-1)
        seen &= np.nan_to_num(span, nan=0.0) >= MIN_THIGH_IMAGE_SPAN_PX
        if not seen.any():
            continue
        rows = h[:, 1:2] + THIGH_FRACTIONS[None, :] * span[:, None]
        samples_uv = np.stack([np.repeat(h[:, :1], len(THIGH_FRACTIONS), axis=1), rows], -1)
        for first in (True, False):
            z = _sample_depth_m(depth, samples_uv, SAMPLE_WINDOW_PX)
            z[~seen] = np.nan
            samples_uv, _ = _centre_on_leg(depth, samples_uv, z)
            if first:
                samples_uv = _image_lines(samples_uv, np.isfinite(z))
        z = _sample_depth_m(depth, samples_uv, SAMPLE_WINDOW_PX)
        z[~seen] = np.nan
        points = rig.posture.intrinsics.backproject(samples_uv, z)
        line = _fitted_line(points, seen, rotation, up=False)  # from the hip down to the knee
        ok = line.ok & (line.support >= MIN_THIGH_SUPPORT)
        directions[ok, s] = line.walker[ok]
        support[ok, s], rms[ok, s] = line.support[ok], line.rms_m[ok]
    return ThighObservation(direction_walker=directions, support=support, rms_m=rms)


KNEE_SOURCES: Final[tuple[str, ...]] = ("none", "shank_depth", "lifted", "leg_depth")
"""How each knee of each frame set was obtained (codes 0–3 of :class:`PlacedKnees`): not at
all, from the ankle along the shank measured in the depth, the 3D-Stage's own, or where the
thigh measured in the posture depth from the hip meets that shank."""

MAX_THIGH_DISAGREEMENT_DEG: Final[float] = 5.0
"""Largest angle between the thigh measured in the depth and the 3D-Stage's for the knee to be
placed on it (:func:`_meet_thighs`); it also caps what the thigh can correct. Chosen with
:data:`MIN_THIGH_SUPPORT` on the validation split (docs/measurements.md, "The thigh from the
posture depth")."""

LEG_LENGTH_WEIGHT: Final[float] = 0.1
"""Weight of the session's thigh and shank lengths against the two measured lines' meeting, in
:func:`_meet`: enough to hold the knee where a nearly straight leg's two lines run together,
too little to move it where they cross."""

MIN_FRAMES_FOR_SHANK: Final[int] = 30
"""Fewest frame sets with a 3D-Stage knee and ankle that a side's shank length may rest on."""

LEG_EXTENDED_PERCENTILE: Final[float] = 95.0
"""The percentile of a side's 3D-Stage hip–ankle distances taken as its leg's length: the leg
near full extension (heel strike, terminal stance), past the odd frame set off its place."""

MAX_SHANK_OF_HALF_LEG: Final[float] = 1.25
"""Longest a side's shank length (the median 3D-Stage knee–ankle distance) may be against half
its leg's length (:data:`LEG_EXTENDED_PERCENTILE`) before that median is taken for knees the
3D-Stage put off their place (a knee beyond both images) and half the leg is used instead:
thigh and shank are of one length within a few per cent (0.245 and 0.246 of the height, Winter
2009, "Biomechanics and Motor Control of Human Movement", Table 4.1). Set in the gap the
validation sessions show: their sides' median reaches 0.95–1.09 of half the leg, the knees off
their place 1.50–1.77 (docs/measurements.md, "A shank length off its place")."""


@dataclass(frozen=True)
class PlacedKnees:
    """The knees after :func:`place_knees`.

    Attributes
    ----------
    keypoints_m : ndarray, shape (N, K, 3)
        The keypoints with the ankles and knees moved where the shank was measured.
    conf : ndarray, shape (N, K)
        Confidences; a knee placed along the shank takes its ankle's 2D-Stage confidence: its
        position rests on the ankle's 2D point and on the shank's depth, whose fit passed the
        gates of :func:`observe_shanks` (:attr:`source` says which knees these are).
    source : ndarray of int8, shape (N, 2)
        Per side (:data:`gaitlab.skeleton.SIDES` order), the index in :data:`KNEE_SOURCES`.
    shank_m : dict of str to float
        Per side, the shank length the knees were placed at (NaN: too few frames, none placed).
    """

    keypoints_m: np.ndarray
    conf: np.ndarray
    source: np.ndarray
    shank_m: dict[str, float]


def _meet(
    hip: np.ndarray, thigh: np.ndarray, ankle: np.ndarray, shank: np.ndarray,
    thigh_m: float, shank_m: float, /,
) -> np.ndarray:
    """The knee where the thigh's line from the hip and the shank's line from the ankle meet.

    The points ``hip + a·thigh`` and ``ankle + b·shank`` closest to each other, with the session's
    lengths as a weak prior (:data:`LEG_LENGTH_WEIGHT`): ``a, b`` minimise
    ``|hip + a·thigh − ankle − b·shank|² + w((a − thigh_m)² + (b − shank_m)²)``; the knee is their
    midpoint. Rows of (M, 3) unit directions (thigh: hip → knee, shank: ankle → knee).
    """
    w = LEG_LENGTH_WEIGHT
    c = _dot(thigh, shank)
    gap = hip - ankle
    r1 = w * thigh_m - _dot(thigh, gap)
    r2 = w * shank_m + _dot(shank, gap)
    det = (1.0 + w) ** 2 - c**2
    a = ((1.0 + w) * r1 + c * r2) / det
    b = (c * r1 + (1.0 + w) * r2) / det
    return np.asarray(0.5 * (hip + a[:, None] * thigh + ankle + b[:, None] * shank))


def place_knees(
    keypoints_m: np.ndarray,
    conf: np.ndarray,
    shanks: ShankObservation,
    /,
    *,
    index: dict[str, int],
    thighs: ThighObservation | None = None,
) -> PlacedKnees:
    """Put each ankle on its measured shank axis and the knee a shank length up that axis.

    Parameters
    ----------
    keypoints_m : ndarray, shape (N, K, 3)
        The 3D-Stage's keypoints in the walker frame, m (NaN where rejected).
    conf : ndarray, shape (N, K)
        Their 2D-Stage confidences.
    shanks : ShankObservation
        From :func:`observe_shanks`, the same N frame sets.
    index : dict of str to int
        Keypoint name → index in K (``{side}_hip``, ``{side}_knee``, ``{side}_ankle``).
    thighs : ThighObservation, optional
        From :func:`observe_thighs`, the same N frame sets: where a side's thigh and shank are
        both measured and its hip has a position, the knee goes where the two lines meet
        (:func:`_meet`, source ``leg_depth``).

    Returns
    -------
    PlacedKnees

    Notes
    -----
    The shank length of a side is the median 3D-Stage knee–ankle distance over the session
    (a bone does not change length, and the median of a few hundred frames is steady where each
    frame's knee is not), bounded by half the leg (:func:`_shank_length`). The ankle keeps the
    3D-Stage's position along the measured axis and loses what it had across it: it goes to the
    nearest point of the axis. The knee is then
    ``ankle + length × direction``, or, with the thigh measured too, where the thigh's line from
    the 3D-Stage's hip meets the shank's (the hip's position is the 3D-Stage's strength, the
    thigh's direction its weakness). Where the shank was not measured, or the ankle has no 3D
    position, the 3D-Stage's ankle and knee stay (or their gaps).
    """
    kp = np.array(keypoints_m, dtype=np.float64, copy=True)
    cf = np.array(conf, dtype=np.float64, copy=True)
    n = kp.shape[0]
    source = np.zeros((n, len(SIDES)), dtype=np.int8)
    lengths: dict[str, float] = {}
    for s, side in enumerate(SIDES):
        knee, ankle = index[SIDE_PREFIX[side] + "knee"], index[SIDE_PREFIX[side] + "ankle"]
        lifted = np.isfinite(kp[:, knee]).all(axis=-1)
        length = _shank_length(kp[:, index[SIDE_PREFIX[side] + "hip"]], kp[:, knee], kp[:, ankle])
        lengths[side] = length
        source[lifted, s] = KNEE_SOURCES.index("lifted")
        if not np.isfinite(length):
            continue
        placed = shanks.measured[:, s] & np.isfinite(kp[:, ankle]).all(axis=-1)
        placed &= np.isfinite(shanks.axis_point_walker[:, s]).all(axis=-1)
        d = shanks.direction_walker[placed, s]
        p0 = shanks.axis_point_walker[placed, s]
        on_axis = p0 + _dot(kp[placed, ankle] - p0, d)[:, None] * d
        kp[placed, ankle] = on_axis
        kp[placed, knee] = on_axis + length * d
        cf[placed, knee] = cf[placed, ankle]
        source[placed, s] = KNEE_SOURCES.index("shank_depth")
        if thighs is not None:
            _meet_thighs(kp, source, placed, s, thighs, index=index, shank_m=length,
                         lifted=np.asarray(keypoints_m, dtype=np.float64))
    return PlacedKnees(keypoints_m=kp, conf=cf, source=source, shank_m=lengths)


def _shank_length(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, /) -> float:
    """A side's shank length from the 3D-Stage's hip, knee and ankle (M, 3) over a session, m.

    The median knee–ankle distance; where it is over :data:`MAX_SHANK_OF_HALF_LEG` times half
    the leg's length (hip–ankle, :data:`LEG_EXTENDED_PERCENTILE`), half the leg. NaN with fewer
    than :data:`MIN_FRAMES_FOR_SHANK` frame sets to rest on.
    """
    bone = np.linalg.norm(knee - ankle, axis=-1)
    bone = bone[np.isfinite(bone)]
    if bone.size < MIN_FRAMES_FOR_SHANK:
        return float("nan")
    length = float(np.median(bone))
    leg = np.linalg.norm(hip - ankle, axis=-1)
    leg = leg[np.isfinite(leg)]
    if leg.size >= MIN_FRAMES_FOR_SHANK:
        half_leg = 0.5 * float(np.percentile(leg, LEG_EXTENDED_PERCENTILE))
        if length > MAX_SHANK_OF_HALF_LEG * half_leg:
            return half_leg
    return length


def _meet_thighs(
    kp: np.ndarray, source: np.ndarray, placed: np.ndarray, s: int, thighs: ThighObservation,
    /, *, index: dict[str, int], shank_m: float, lifted: np.ndarray,
) -> None:
    """Move side ``s``'s shank-placed knees to where the measured thigh meets the shank.

    Not where the measured thigh lies further than :data:`MAX_THIGH_DISAGREEMENT_DEG` from the
    3D-Stage's (``lifted``: its hip → knee, where it has one): such a fit is taken for a hand,
    the other thigh or the groin.
    """
    side = SIDES[s]
    hip = index[SIDE_PREFIX[side] + "hip"]
    knee, ankle = index[SIDE_PREFIX[side] + "knee"], index[SIDE_PREFIX[side] + "ankle"]
    bone = np.linalg.norm(kp[:, knee] - kp[:, hip], axis=-1)  # knees placed on the shank
    bone = bone[np.isfinite(bone) & placed]
    if bone.size < MIN_FRAMES_FOR_SHANK:
        return
    both = placed & thighs.measured[:, s] & np.isfinite(kp[:, hip]).all(axis=-1)
    theirs = lifted[:, knee] - lifted[:, hip]
    theirs /= np.maximum(np.linalg.norm(theirs, axis=-1, keepdims=True), 1e-9)
    cos = _dot(np.nan_to_num(thighs.direction_walker[:, s]), np.nan_to_num(theirs))
    known = np.isfinite(theirs).all(axis=-1)  # no 3D-Stage knee: nothing to disagree with
    both &= ~known | (cos >= np.cos(np.radians(MAX_THIGH_DISAGREEMENT_DEG)))
    if not both.any():
        return
    up = kp[both, knee] - kp[both, ankle]
    shank = up / np.linalg.norm(up, axis=-1, keepdims=True)
    kp[both, knee] = _meet(kp[both, hip], thighs.direction_walker[both, s], kp[both, ankle],
                           shank, float(np.median(bone)), shank_m)
    source[both, s] = KNEE_SOURCES.index("leg_depth")
