"""The files of a session folder (what ``analyze`` writes, ``metrics`` a part of): one name each.

Every writer and reader of a session folder — the pipeline, the metrics engine, the report, the
video, the batch, the agreement study — takes the names from here (docs/contracts.md, "Session
folder"); the simulator's truth folder has its own, in :mod:`gaitlab.simulate.truth`.
"""

from __future__ import annotations

from typing import Final

__all__ = [
    "CURVES",
    "CYCLES",
    "EVENTS",
    "KEYPOINTS_2D",
    "METRICS_FILES",
    "OVERLAY",
    "RAW_TRAJECTORIES",
    "REPORT_HTML",
    "REPORT_PDF",
    "RUN",
    "STILLS",
    "SUMMARY",
    "TRAJECTORIES",
    "TRC",
    "VIDEO",
]

TRAJECTORIES: Final[str] = "trajectories.csv"
"""Filtered 3D keypoints, walker frame (the trajectory layout of docs/design.md)."""
RAW_TRAJECTORIES: Final[str] = "trajectories_raw.csv"
"""The same before the temporal filter, with the 2D confidences."""
KEYPOINTS_2D: Final[str] = "keypoints_2d.csv"
"""Each keypoint's pixel in the camera it was found in."""
EVENTS: Final[str] = "events.csv"
CYCLES: Final[str] = "cycles.csv"
CURVES: Final[str] = "curves.csv"
SUMMARY: Final[str] = "summary.json"
RUN: Final[str] = "run.json"
"""The run's record: versions, inputs, models, thresholds, configuration, counts, timings."""
REPORT_HTML: Final[str] = "report.html"
REPORT_PDF: Final[str] = "report.pdf"
OVERLAY: Final[str] = "overlay.png"
"""The strip of a few frame sets with their keypoints (``--overlay N``)."""
VIDEO: Final[str] = "overlay.mp4"
"""The overlay video (``--video``, ``gaitlab overlay``)."""
STILLS: Final[str] = "overlay_stills.jpg"
"""Four frames of the video just after heel strikes, for the report."""
TRC: Final[str] = "keypoints.trc"
"""The keypoints as an OpenSim TRC file (``--export-trc``)."""

METRICS_FILES: Final[tuple[str, ...]] = (EVENTS, CYCLES, CURVES, SUMMARY)
"""What the metrics engine writes (:meth:`gaitlab.gait.api.GaitResult.write`)."""
