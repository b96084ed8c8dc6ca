"""What a path is, as a recording of the walker: a ROS1 bag file or a ROS2 bag folder."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

__all__ = ["BagKind", "bag_kind", "bags_in"]

BagKind = Literal["ros1", "ros2"]


def bag_kind(path: Path, /) -> BagKind | None:
    """``ros1`` for a ``.bag`` file, ``ros2`` for a folder with ``metadata.yaml``, else None.

    By the name and layout alone, as a folder of recordings is listed; whether the file really
    is a bag is the reader's to say.
    """
    if path.is_file() and path.suffix == ".bag":
        return "ros1"
    if path.is_dir() and (path / "metadata.yaml").is_file():
        return "ros2"
    return None


def bags_in(folder: Path, /) -> int:
    """How many recordings a folder holds directly (:func:`bag_kind`); 0 when unreadable."""
    try:
        entries = list(folder.iterdir())
    except OSError:
        return 0
    return sum(bag_kind(p) is not None for p in entries)
