"""Camera calibration of the walker rig: pinhole intrinsics and walker←camera extrinsics.

Frames (docs/design.md): each camera's optical frame is x right, y down, z forward (ROS); the walker
frame has its origin on the floor below the posture camera, x forward, y left, z up. Both cameras
face the user, who walks behind the walker, so their optical z axes point towards walker −x.

Extrinsics are 4×4 homogeneous matrices ``walker_from_camera`` that map a point in the camera's
optical frame to the walker frame: ``p_walker = T[:3, :3] @ p_camera + T[:3, 3]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gaitlab.errors import CalibrationError
from gaitlab.skeleton import CAMERAS, GAIT_CAMERA, POSTURE_CAMERA


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of one camera (no distortion: the Astra's is negligible at 640×480).

    Attributes
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels.
    cx, cy : float
        Principal point in pixels, from the top-left corner.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise CalibrationError(f"image size must be positive, got {self.width}×{self.height}")
        if not (self.fx > 0 and self.fy > 0):
            raise CalibrationError(
                f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}"
            )

    @property
    def matrix(self) -> np.ndarray:
        """The 3×3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points_m: np.ndarray, /) -> np.ndarray:
        """Project optical-frame points to pixels.

        Parameters
        ----------
        points_m : ndarray, shape (..., 3)
            Points in the camera's optical frame, metres.

        Returns
        -------
        ndarray, shape (..., 2)
            Pixel coordinates (u, v); NaN where z ≤ 0 (behind the camera).
        """
        p = np.asarray(points_m, dtype=np.float64)
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * p[..., 0] / z + self.cx
            v = self.fy * p[..., 1] / z + self.cy
        uv = np.stack([u, v], axis=-1)
        uv[z <= 0] = np.nan
        return uv

    def backproject(self, uv_px: np.ndarray, depth_m: np.ndarray, /) -> np.ndarray:
        """Lift pixels with their depth (along the optical axis) to optical-frame points.

        Parameters
        ----------
        uv_px : ndarray, shape (..., 2)
            Pixel coordinates.
        depth_m : ndarray, shape (...)
            Depth (z) in metres; NaN gives NaN points.

        Returns
        -------
        ndarray, shape (..., 3)
        """
        uv = np.asarray(uv_px, dtype=np.float64)
        z = np.asarray(depth_m, dtype=np.float64)
        x = (uv[..., 0] - self.cx) / self.fx * z
        y = (uv[..., 1] - self.cy) / self.fy * z
        return np.stack([x, y, z], axis=-1)

    def scaled(self, width: int, height: int) -> Intrinsics:
        """Intrinsics of the same camera at another image size (pixel-centre convention)."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(
            width=width,
            height=height,
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
        )


# Defaults of the ASBGo walker's Orbbec Astra cameras, as published with the Smart Walker
# Database processing scripts (Palermo et al., PhysioNet multi-gait-posture 1.0.0).
DEFAULT_INTRINSICS: dict[str, Intrinsics] = {
    GAIT_CAMERA: Intrinsics(width=640, height=480, fx=519.429, fy=519.429, cx=313.237, cy=239.934),
    POSTURE_CAMERA: Intrinsics(
        width=640, height=480, fx=514.283, fy=514.283, cx=315.242, cy=245.109
    ),
}


def _check_transform(matrix: np.ndarray, what: str) -> np.ndarray:
    t = np.asarray(matrix, dtype=np.float64)
    if t.shape != (4, 4):
        raise CalibrationError(f"{what} must be a 4×4 matrix, got shape {t.shape}")
    if not np.allclose(t[3], [0, 0, 0, 1], atol=1e-9):
        raise CalibrationError(f"{what} must have a last row of (0, 0, 0, 1), got {t[3].tolist()}")
    r = t[:3, :3]
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-5) or np.linalg.det(r) < 0:
        raise CalibrationError(f"{what} has a rotation part that is not a proper rotation")
    return t


def invert_transform(matrix: np.ndarray, /) -> np.ndarray:
    """Invert a rigid 4×4 transform."""
    r, t = matrix[:3, :3], matrix[:3, 3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ t
    return out


def apply_transform(matrix: np.ndarray, points: np.ndarray, /) -> np.ndarray:
    """Apply a 4×4 rigid transform to points of shape (..., 3); NaN stays NaN."""
    p = np.asarray(points, dtype=np.float64)
    return p @ matrix[:3, :3].T + matrix[:3, 3]


def camera_mount(
    *,
    x_m: float,
    y_m: float,
    z_m: float,
    pitch_deg: float,
    roll_deg: float = 0.0,
    yaw_deg: float = 0.0,
) -> np.ndarray:
    """Build ``walker_from_camera`` for a camera on the walker front that faces the user.

    Parameters
    ----------
    x_m, y_m, z_m : float
        Position of the camera's optical centre in the walker frame, metres.
    pitch_deg : float
        Tilt of the optical axis: positive looks up (towards the torso), negative looks down
        (towards the feet), 0 is horizontal towards walker −x.
    roll_deg : float
        Rotation about the optical axis; positive turns the image's +u axis towards the
        image's +v (down), i.e. the picture turns counter-clockwise as seen on screen.
    yaw_deg : float
        Rotation about the walker's vertical (+z, right-handed), applied last.

    Returns
    -------
    ndarray, shape (4, 4)

    Notes
    -----
    The rotation is ``Rz(yaw) · R(pitch) · Rz_optical(roll)``: the camera is rolled about its
    own optical axis, tilted, then turned about the vertical.
    """
    pitch = math.radians(pitch_deg)
    # Optical axes expressed in the walker frame for a level camera facing walker −x:
    # z (forward) = −x_w, y (down) = −z_w, x (right) = y × z = +y_w.
    forward = np.array([-math.cos(pitch), 0.0, math.sin(pitch)])
    down = np.array([-math.sin(pitch), 0.0, -math.cos(pitch)])
    right = np.cross(down, forward)
    tilted = np.stack([right, down, forward], axis=1)
    cr, sr = math.cos(math.radians(roll_deg)), math.sin(math.radians(roll_deg))
    roll = np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])
    cy, sy = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    yaw = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    t = np.eye(4)
    t[:3, :3] = yaw @ tilted @ roll
    t[:3, 3] = (x_m, y_m, z_m)
    return t


@dataclass(frozen=True)
class CameraCalibration:
    """One camera: its name, intrinsics and the ``walker_from_camera`` transform."""

    name: str
    intrinsics: Intrinsics
    walker_from_camera: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        if self.name not in CAMERAS:
            raise CalibrationError(f"camera must be one of {', '.join(CAMERAS)}, got {self.name!r}")
        object.__setattr__(
            self,
            "walker_from_camera",
            _check_transform(self.walker_from_camera, f"walker_from_{self.name}"),
        )

    @property
    def camera_from_walker(self) -> np.ndarray:
        """The inverse transform, walker → camera optical frame."""
        return invert_transform(self.walker_from_camera)

    def to_walker(self, points_m: np.ndarray, /) -> np.ndarray:
        """Map optical-frame points (..., 3) to the walker frame."""
        return apply_transform(self.walker_from_camera, points_m)

    def from_walker(self, points_m: np.ndarray, /) -> np.ndarray:
        """Map walker-frame points (..., 3) to this camera's optical frame."""
        return apply_transform(self.camera_from_walker, points_m)

    def project_walker(self, points_m: np.ndarray, /) -> np.ndarray:
        """Project walker-frame points (..., 3) to pixels (..., 2) of this camera."""
        return self.intrinsics.project(self.from_walker(points_m))


@dataclass(frozen=True)
class Rig:
    """The two cameras of the walker."""

    posture: CameraCalibration
    gait: CameraCalibration

    def __post_init__(self) -> None:
        if self.posture.name != POSTURE_CAMERA or self.gait.name != GAIT_CAMERA:
            raise CalibrationError(
                f"rig needs cameras named {POSTURE_CAMERA!r} and {GAIT_CAMERA!r}, "
                f"got {self.posture.name!r} and {self.gait.name!r}"
            )

    def camera(self, name: str) -> CameraCalibration:
        """The calibration of a camera by name."""
        if name == POSTURE_CAMERA:
            return self.posture
        if name == GAIT_CAMERA:
            return self.gait
        raise CalibrationError(f"camera must be one of {', '.join(CAMERAS)}, got {name!r}")

    @property
    def posture_from_gait(self) -> np.ndarray:
        """Transform from the gait camera's optical frame to the posture camera's."""
        return self.posture.camera_from_walker @ self.gait.walker_from_camera

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready description (for ``run.json`` and simulator truth)."""
        out: dict[str, object] = {}
        for cam in (self.posture, self.gait):
            k = cam.intrinsics
            out[cam.name] = {
                "width": k.width,
                "height": k.height,
                "fx": k.fx,
                "fy": k.fy,
                "cx": k.cx,
                "cy": k.cy,
                "walker_from_camera": cam.walker_from_camera.tolist(),
            }
        return out

    @classmethod
    def from_dict(cls, data: dict[str, object], /, *, source: str = "calibration") -> Rig:
        """Inverse of :meth:`to_dict`; raises :class:`CalibrationError` naming what is missing."""
        cams = []
        for name in (POSTURE_CAMERA, GAIT_CAMERA):
            entry = data.get(name)
            if not isinstance(entry, dict):
                raise CalibrationError(f"{source} has no entry for camera {name!r}")
            try:
                k = Intrinsics(
                    width=int(entry["width"]),
                    height=int(entry["height"]),
                    fx=float(entry["fx"]),
                    fy=float(entry["fy"]),
                    cx=float(entry["cx"]),
                    cy=float(entry["cy"]),
                )
                t = np.asarray(entry["walker_from_camera"], dtype=np.float64)
            except KeyError as err:
                raise CalibrationError(
                    f"{source}: camera {name!r} lacks {err.args[0]!r} "
                    "(expected width, height, fx, fy, cx, cy, walker_from_camera)"
                ) from err
            except (TypeError, ValueError) as err:
                raise CalibrationError(f"{source}: camera {name!r} has a bad value: {err}") from err
            cams.append(CameraCalibration(name=name, intrinsics=k, walker_from_camera=t))
        return cls(posture=cams[0], gait=cams[1])


ASBGO_MOUNTING: dict[str, dict[str, float]] = {
    GAIT_CAMERA: {"x_m": 0.0, "y_m": 0.0, "z_m": 0.90, "pitch_deg": -40.5, "roll_deg": 0.0,
                  "yaw_deg": 0.0},
    POSTURE_CAMERA: {"x_m": 0.0, "y_m": 0.0, "z_m": 1.00, "pitch_deg": 8.0, "roll_deg": 0.0,
                     "yaw_deg": 0.0},
}
"""The walker's camera mountings (walker frame: origin on the floor below the posture camera).

Gait camera: height 0.90 m and pitch −40.5° are measured on real ASBGo gait-camera depth
(a RANSAC floor plane over three frames gives 0.902–0.906 m and 40.4–40.5°, roll ≈ 1°, within
the per-session variation; the table in docs/contracts.md). Posture camera: no real posture
frame was at hand, so its mounting is derived from what the paper says it sees — the upper
body only, with the wrists on the handles — for the simulator's users (1.45–2.00 m tall, pelvis
1.05–1.35 m behind it, as the real gait frames place the knees ≈ 1.15 m behind the gait
camera): 1.00 m up, looking 8° up, both handles and the trunk from pelvis to neck in view.
"""


def default_rig(
    *,
    posture_height_m: float = ASBGO_MOUNTING[POSTURE_CAMERA]["z_m"],
    posture_pitch_deg: float = ASBGO_MOUNTING[POSTURE_CAMERA]["pitch_deg"],
    gait_height_m: float = ASBGO_MOUNTING[GAIT_CAMERA]["z_m"],
    gait_pitch_deg: float = ASBGO_MOUNTING[GAIT_CAMERA]["pitch_deg"],
    gait_x_m: float = ASBGO_MOUNTING[GAIT_CAMERA]["x_m"],
) -> Rig:
    """The walker's rig with the Astra's intrinsics and the mountings of :data:`ASBGO_MOUNTING`.

    The posture camera (origin of the walker frame's x and y) looks slightly up at the trunk,
    arms and the hands on the handles; the gait camera, lower on the frame, looks down at the
    shins and feet, its image's top edge at the knees. The keyword arguments override one
    mounting figure each.
    """
    posture = dict(ASBGO_MOUNTING[POSTURE_CAMERA], z_m=posture_height_m,
                   pitch_deg=posture_pitch_deg)
    gait = dict(ASBGO_MOUNTING[GAIT_CAMERA], z_m=gait_height_m, pitch_deg=gait_pitch_deg,
                x_m=gait_x_m)
    return Rig(
        posture=CameraCalibration(
            name=POSTURE_CAMERA,
            intrinsics=DEFAULT_INTRINSICS[POSTURE_CAMERA],
            walker_from_camera=camera_mount(**posture),
        ),
        gait=CameraCalibration(
            name=GAIT_CAMERA,
            intrinsics=DEFAULT_INTRINSICS[GAIT_CAMERA],
            walker_from_camera=camera_mount(**gait),
        ),
    )
