"""``analyze``: from a recorded walker session to the session folder (trajectories → report).

The names below load their module when first used (PEP 562), so that reading the analysis
options (:mod:`gaitlab.analyze.config`, which the command line does at start-up) does not load
the pipeline, its models and libraries.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from gaitlab.analyze.config import FILTERS, AnalyzeConfig, config_from_options
    from gaitlab.analyze.pipeline import (
        AnalyzeResult,
        analyze_session,
        default_output_dir,
        filter_track,
        model_hashes,
    )
    from gaitlab.pose.stream import PoseTrack, estimate_track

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

_HOME: dict[str, str] = {
    "FILTERS": "gaitlab.analyze.config",
    "AnalyzeConfig": "gaitlab.analyze.config",
    "config_from_options": "gaitlab.analyze.config",
    "AnalyzeResult": "gaitlab.analyze.pipeline",
    "analyze_session": "gaitlab.analyze.pipeline",
    "default_output_dir": "gaitlab.analyze.pipeline",
    "filter_track": "gaitlab.analyze.pipeline",
    "model_hashes": "gaitlab.analyze.pipeline",
    "PoseTrack": "gaitlab.pose.stream",
    "estimate_track": "gaitlab.pose.stream",
}


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'gaitlab.analyze' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value  # loaded once
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
