"""``analyze``: from a recorded walker session to the session folder (trajectories → report)."""

from gaitlab.analyze.config import FILTERS, AnalyzeConfig, config_from_options
from gaitlab.analyze.pipeline import (
    AnalyzeResult,
    PoseTrack,
    analyze_session,
    default_output_dir,
    estimate_track,
    filter_track,
    model_hashes,
)

__all__ = [
    "FILTERS",
    "AnalyzeConfig",
    "AnalyzeResult",
    "PoseTrack",
    "analyze_session",
    "config_from_options",
    "default_output_dir",
    "estimate_track",
    "filter_track",
    "model_hashes",
]
