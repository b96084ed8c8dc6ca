"""BVH (Biovision Hierarchy) motion files: parse the hierarchy and motion, run forward kinematics.

Written by hand because no maintained PyPI library covers what is needed here (hierarchy,
per-joint channel orders, End Sites, forward kinematics to positions); the rotation algebra is
scipy's.

Format (Biovision BVH, as written by most motion-capture and animation tools)::

    HIERARCHY
    ROOT Hips
    {
        OFFSET 0 0 0
        CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
        JOINT LeftUpLeg
        {
            OFFSET 9 -4 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            ...
            End Site
            {
                OFFSET 0 -5 0
            }
        }
    }
    MOTION
    Frames: 120
    Frame Time: 0.008333
    <one line of channel values per frame, in hierarchy order>

Forward kinematics: a joint's local transform is a translation by ``OFFSET`` plus its position
channels, followed by its rotation channels applied in the order listed (``Zrotation Xrotation
Yrotation`` is ``R = Rz·Rx·Ry``, intrinsic), in degrees. Its global transform is its parent's
composed with it; its position is the origin of that transform. An End Site is a point at its
OFFSET in its parent's frame and is named ``<parent>_end`` (``<parent>_end2`` … for more).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from gaitlab.errors import MotionFileError

_CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


@dataclass(frozen=True)
class BvhJoint:
    """One joint of a BVH hierarchy.

    Attributes
    ----------
    name : str
        Joint name (End Sites are ``<parent>_end``).
    parent : int
        Index of the parent joint, −1 for the root.
    offset : ndarray, shape (3,)
        Offset from the parent, file units.
    channels : tuple of str
        Channel names in file order (none for an End Site).
    end_site : bool
        Whether this is an End Site (a point without channels).
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]
    end_site: bool = False


@dataclass(frozen=True)
class BvhMotion:
    """A BVH file's hierarchy and motion.

    Attributes
    ----------
    path : Path
        The file.
    joints : tuple of BvhJoint
        In hierarchy (file) order, End Sites included.
    frame_time_s : float
        Time between frames, s.
    values : ndarray, shape (n_frames, n_channels)
        Channel values per frame, file units and degrees.
    """

    path: Path
    joints: tuple[BvhJoint, ...]
    frame_time_s: float
    values: np.ndarray

    @property
    def names(self) -> list[str]:
        """Joint names in hierarchy order."""
        return [j.name for j in self.joints]

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.values.shape[0])

    @property
    def rate_hz(self) -> float:
        """Frame rate, Hz."""
        return 1.0 / self.frame_time_s

    @property
    def time_s(self) -> np.ndarray:
        """Frame times from 0, s, shape (n_frames,)."""
        return np.arange(self.n_frames) * self.frame_time_s

    def positions(self, *, scale_m: float = 1.0) -> np.ndarray:
        """Global joint positions by forward kinematics.

        Parameters
        ----------
        scale_m : float
            Metres per file unit (0.01 for centimetres, 0.0254 for inches).

        Returns
        -------
        ndarray, shape (n_frames, n_joints, 3)
            In the file's world axes, metres, in :attr:`joints` order.
        """
        n = self.n_frames
        out = np.empty((n, len(self.joints), 3))
        rot_global: list[np.ndarray] = []
        col = 0
        for k, joint in enumerate(self.joints):
            trans = np.broadcast_to(joint.offset, (n, 3)).astype(np.float64)
            rot_order = ""
            rot_cols: list[int] = []
            for ch in joint.channels:
                if ch.endswith("position"):
                    trans[:, "XYZ".index(ch[0])] += self.values[:, col]
                else:
                    rot_order += ch[0]
                    rot_cols.append(col)
                col += 1
            if rot_order:
                local = Rotation.from_euler(
                    rot_order.upper(), self.values[:, rot_cols], degrees=True
                ).as_matrix()
            else:
                local = np.broadcast_to(np.eye(3), (n, 3, 3))
            if joint.parent < 0:
                out[:, k] = trans
                rot_global.append(np.array(local))
            else:
                parent_rot = rot_global[joint.parent]
                out[:, k] = out[:, joint.parent] + np.einsum("nij,nj->ni", parent_rot, trans)
                rot_global.append(np.einsum("nij,njk->nik", parent_rot, local))
        return out * scale_m


#: Metres per file unit that BVH files are written in: m, cm, mm, inches, and the CMU
#: database's units (its ASF length unit: 0.45 inch, Carnegie Mellon mocap documentation).
BVH_UNITS_M: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "in": 0.0254,
    "CMU units": 0.0254 / 0.45,
}

_NOMINAL_LEG_M = 0.85


def rest_up_axis(motion: BvhMotion, /, *, leg_chain: Sequence[int]) -> tuple[int, float]:
    """The file's vertical axis and its sign, from the rest pose of a leg.

    Parameters
    ----------
    motion : BvhMotion
        The hierarchy.
    leg_chain : sequence of int
        Joint indices from the hip joint down to the ankle (their OFFSETs are the leg's bones
        in the rest pose, which hang down along the file's vertical).

    Returns
    -------
    axis : int
        0, 1 or 2 (X, Y, Z of the file).
    sign : float
        +1 when up is the positive direction of that axis.
    """
    leg = np.sum([motion.joints[i].offset for i in leg_chain[1:]], axis=0)
    axis = int(np.argmax(np.abs(leg)))
    return axis, (1.0 if leg[axis] < 0 else -1.0)


def infer_unit(leg_length: float, /) -> tuple[str, float]:
    """The unit (name, metres per unit) putting a leg of ``leg_length`` units nearest 0.85 m.

    0.85 m is the hip-to-ankle length of an adult; the units are far apart (×2.2 at least), so
    the nearest is unambiguous for any adult or child.
    """
    name = min(
        BVH_UNITS_M, key=lambda u: abs(math.log(leg_length * BVH_UNITS_M[u] / _NOMINAL_LEG_M))
    )
    return name, BVH_UNITS_M[name]


def _tokens(path: Path) -> list[str]:
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError as err:
        raise MotionFileError(f"BVH file {path} does not exist") from err
    except OSError as err:
        raise MotionFileError(f"cannot read BVH file {path}: {err.strerror}") from err
    return text.replace("{", " { ").replace("}", " } ").split()


def read_bvh(path: Path | str, /) -> BvhMotion:
    """Read a BVH file.

    Parameters
    ----------
    path : Path or str
        The ``.bvh`` file.

    Returns
    -------
    BvhMotion

    Raises
    ------
    MotionFileError
        When the file is missing, not a BVH file, or inconsistent (unknown channel, a frame
        with the wrong number of values, no frames); the message names the file and what was
        expected.
    """
    path = Path(path)
    tok = _tokens(path)
    pos = 0

    def fail(what: str) -> MotionFileError:
        return MotionFileError(f"{path} is not a valid BVH file: {what}")

    def take() -> str:
        nonlocal pos
        if pos >= len(tok):
            raise fail("it ends inside the HIERARCHY section")
        pos += 1
        return tok[pos - 1]

    def number(what: str) -> float:
        value = take()
        try:
            out = float(value)
        except ValueError:
            raise fail(f"expected a number for {what}, got {value!r}") from None
        if not math.isfinite(out):
            raise fail(f"{what} is not finite")
        return out

    if not tok or tok[0].upper() != "HIERARCHY":
        raise fail("it does not start with HIERARCHY")
    pos = 1
    joints: list[BvhJoint] = []

    def parse_joint(name: str, parent: int) -> None:
        if take() != "{":
            raise fail(f"expected '{{' after joint {name!r}")
        offset = None
        channels: tuple[str, ...] = ()
        index = len(joints)
        joints.append(BvhJoint(name, parent, np.zeros(3), ()))  # placeholder, filled below
        while True:
            word = take()
            if word == "OFFSET":
                offset = np.array([number(f"the OFFSET of {name!r}") for _ in range(3)])
            elif word == "CHANNELS":
                count = number(f"the channel count of {name!r}")
                if count != int(count) or not 0 <= count <= 6:
                    raise fail(f"joint {name!r} has a channel count of {count:g}")
                channels = tuple(take() for _ in range(int(count)))
                bad = [c for c in channels if c not in _CHANNELS]
                if bad:
                    raise fail(
                        f"joint {name!r} has unknown channel {bad[0]!r} "
                        f"(expected {', '.join(_CHANNELS)})"
                    )
            elif word == "JOINT":
                parse_joint(take(), index)
            elif word == "End":
                if take() != "Site":
                    raise fail(f"expected 'End Site' in joint {name!r}")
                if take() != "{" or take() != "OFFSET":
                    raise fail(f"expected '{{ OFFSET' in the End Site of {name!r}")
                end = np.array([number(f"the End Site OFFSET of {name!r}") for _ in range(3)])
                if take() != "}":
                    raise fail(f"expected '}}' after the End Site of {name!r}")
                label = f"{name}_end"
                if any(j.name == label for j in joints):  # a second End Site of this joint
                    label = f"{name}_end{sum(j.name.startswith(label) for j in joints) + 1}"
                joints.append(BvhJoint(label, index, end, (), end_site=True))
            elif word == "}":
                break
            else:
                raise fail(f"unexpected {word!r} in joint {name!r}")
        if offset is None:
            raise fail(f"joint {name!r} has no OFFSET")
        joints[index] = BvhJoint(name, parent, offset, channels)

    if take() != "ROOT":
        raise fail("expected ROOT after HIERARCHY")
    parse_joint(take(), -1)
    if pos < len(tok) and tok[pos] == "ROOT":
        raise fail("more than one ROOT is not supported")
    if pos >= len(tok) or tok[pos].upper() != "MOTION":
        raise fail("expected MOTION after the hierarchy")
    pos += 1
    header = [take() for _ in range(2)]
    if header[0] != "Frames:":
        raise fail(f"expected 'Frames:', got {header[0]!r}")
    try:
        n_frames = int(header[1])
    except ValueError:
        raise fail(f"the frame count {header[1]!r} is not an integer") from None
    if take() != "Frame" or take() != "Time:":
        raise fail("expected 'Frame Time:' after the frame count")
    frame_time = number("Frame Time")
    if not frame_time > 0:
        raise fail(f"Frame Time must be positive, got {frame_time:g}")
    if n_frames < 1:
        raise fail(f"it has {n_frames} frames")
    n_channels = sum(len(j.channels) for j in joints)
    data = tok[pos:]
    if len(data) != n_frames * n_channels:
        raise fail(
            f"MOTION has {len(data)} values, expected {n_frames} frames × {n_channels} channels"
        )
    try:
        values = np.array(data, dtype=np.float64).reshape(n_frames, n_channels)
    except ValueError as err:
        raise fail(f"a MOTION value is not a number ({err})") from None
    if not np.all(np.isfinite(values)):
        raise fail("MOTION holds non-finite values")
    names = [j.name for j in joints]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise fail(f"joint name {dup[0]!r} appears twice")
    return BvhMotion(path=path, joints=tuple(joints), frame_time_s=frame_time, values=values)


def write_bvh(
    path: Path | str,
    /,
    *,
    joints: Sequence[BvhJoint],
    frame_time_s: float,
    values: np.ndarray,
) -> None:
    """Write a BVH file (atomically) from a hierarchy and per-frame channel values.

    Parameters
    ----------
    path : Path or str
        Output file.
    joints : sequence of BvhJoint
        In hierarchy order (each parent before its children), End Sites named ``<parent>_end``.
    frame_time_s : float
        Time between frames, s.
    values : ndarray, shape (n_frames, n_channels)
        Channel values in hierarchy order.
    """
    from gaitlab.io.atomic import write_text_atomic

    children: dict[int, list[int]] = {}
    for i, j in enumerate(joints):
        children.setdefault(j.parent, []).append(i)
    lines = ["HIERARCHY"]

    def emit(i: int, depth: int) -> None:
        j = joints[i]
        pad = "  " * depth
        off = " ".join(f"{v:.6f}" for v in j.offset)
        if j.end_site:
            lines.extend([f"{pad}End Site", f"{pad}{{", f"{pad}  OFFSET {off}", f"{pad}}}"])
            return
        lines.append(f"{pad}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {off}")
        if j.channels:
            lines.append(f"{pad}  CHANNELS {len(j.channels)} {' '.join(j.channels)}")
        for c in children.get(i, []):
            emit(c, depth + 1)
        lines.append(f"{pad}}}")

    for root in children.get(-1, []):
        emit(root, 0)
    values = np.asarray(values, dtype=np.float64)
    lines += ["MOTION", f"Frames: {values.shape[0]}", f"Frame Time: {frame_time_s:.8f}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in values]
    write_text_atomic(path, "\n".join(lines) + "\n")
