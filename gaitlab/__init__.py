"""gaitlab: clinical gait analysis on a smart rehabilitation walker.

From a recorded ASBGo-walker session (a ROS bag from two RGB-D cameras) to filtered 3D keypoint
trajectories in the walker frame, gait events and cycles, per-cycle gait and posture metrics and
a physician's report. See docs/design.md for the stages and docs/contracts.md for the contracts.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from gaitlab.errors import GaitlabError

try:
    __version__ = version("gaitlab")
except PackageNotFoundError:  # running from a checkout that was not installed
    __version__ = "0.0.0+checkout"

__all__ = ["GaitlabError", "__version__"]
