"""Topic names of a walker session bag (docs/contracts.md, "Bag layout").

One :class:`CameraTopics` per camera (colour, depth and their camera_info) and a
:class:`TopicNames` for the whole session. The writer uses the defaults; the reader fills the
same structure from what it discovers in a bag, or from a profile file the user gives.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from gaitlab.skeleton import CAMERAS, GAIT_CAMERA, POSTURE_CAMERA

STREAMS: tuple[str, ...] = ("posture_color", "posture_depth", "gait_color", "gait_depth")
"""The four image streams of a session, in their order everywhere: the keys of a frame set
(:class:`gaitlab.bags.sync.FrameSet`'s attributes), of ``--topic`` overrides and of the
readers' stream tables."""

TF_STATIC_TOPIC = "/tf_static"
ODOM_TOPIC = "/odom"
ODOM_FRAME = "odom"


@dataclass(frozen=True)
class CameraTopics:
    """The four topics of one RGB-D camera.

    Attributes
    ----------
    color, depth : str or None
        Image topics (``sensor_msgs/msg/Image`` or ``sensor_msgs/msg/CompressedImage``).
    color_info, depth_info : str or None
        ``sensor_msgs/msg/CameraInfo`` topics of the two streams.
    """

    color: str | None
    depth: str | None
    color_info: str | None
    depth_info: str | None

    @classmethod
    def default(cls, camera: str, /, *, compressed: bool = False) -> CameraTopics:
        """The contract's topic names of ``camera`` (raw, or compressed transports)."""
        base = f"/{camera}"
        if compressed:
            return cls(
                color=f"{base}/color/image_raw/compressed",
                depth=f"{base}/depth/image_raw/compressedDepth",
                color_info=f"{base}/color/camera_info",
                depth_info=f"{base}/depth/camera_info",
            )
        return cls(
            color=f"{base}/color/image_raw",
            depth=f"{base}/depth/image_raw",
            color_info=f"{base}/color/camera_info",
            depth_info=f"{base}/depth/camera_info",
        )

    def topics(self) -> list[str]:
        """The topic names that are set, in the order color, depth, color_info, depth_info."""
        return [t for t in (self.color, self.depth, self.color_info, self.depth_info) if t]


@dataclass(frozen=True)
class TopicNames:
    """All topics of a session: both cameras, ``/tf_static`` and the optional odometry."""

    posture: CameraTopics
    gait: CameraTopics
    tf_static: str = TF_STATIC_TOPIC
    odom: str | None = ODOM_TOPIC

    @classmethod
    def default(cls, *, compressed: bool = False) -> TopicNames:
        """The contract's layout (raw ``Image`` topics, or the compressed transports)."""
        return cls(
            posture=CameraTopics.default(POSTURE_CAMERA, compressed=compressed),
            gait=CameraTopics.default(GAIT_CAMERA, compressed=compressed),
        )

    def camera(self, name: str, /) -> CameraTopics:
        """The topics of a camera by name (``posture_camera`` or ``gait_camera``)."""
        if name == POSTURE_CAMERA:
            return self.posture
        if name == GAIT_CAMERA:
            return self.gait
        raise KeyError(f"camera must be one of {', '.join(CAMERAS)}, got {name!r}")

    def with_camera(self, name: str, topics: CameraTopics, /) -> TopicNames:
        """A copy with one camera's topics replaced."""
        return (
            replace(self, posture=topics) if name == POSTURE_CAMERA else replace(self, gait=topics)
        )

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready description (for ``scenario.json`` and ``run.json``)."""
        return {
            POSTURE_CAMERA: asdict(self.posture),
            GAIT_CAMERA: asdict(self.gait),
            "tf_static": self.tf_static,
            "odom": self.odom,
        }
