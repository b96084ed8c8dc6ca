"""A lab's axes turned Z up: the rotation every motion-capture path shares."""

from __future__ import annotations

import numpy as np

__all__ = ["rotation_to_z_up", "turn_z_up"]


def rotation_to_z_up(axis: int, sign: float) -> np.ndarray:
    """The right-handed rotation whose rows are the new x, y, z in file coordinates."""
    z = np.zeros(3)
    z[axis] = sign
    x = np.zeros(3)
    x[0 if axis != 0 else 1] = 1.0
    return np.stack([x, np.cross(z, x), z])


def turn_z_up(points: np.ndarray, /, *, axis: int, sign: float = 1.0) -> np.ndarray:
    """Points (..., 3) rotated so that the file's vertical (``axis``, ``sign``) becomes +z."""
    return np.asarray(points, dtype=np.float64) @ rotation_to_z_up(axis, sign).T
