"""A Smart Walker Database trial folder as an ``analyze`` input (depth only)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from gaitlab.analyze.config import AnalyzeConfig
from gaitlab.bags.swdb import SwdbTrial
from gaitlab.skeleton import CAMERAS


class SwdbSource:
    """Frame sets, calibration and description of one database trial.

    The database publishes depth only, so the colour channel of the model input is zero (the
    paper reports its model still works with the image input removed) and there is no
    odometry: gait speed comes from the stride.
    """

    def __init__(self, path: Path, config: AnalyzeConfig) -> None:
        self.trial = SwdbTrial(path, calibration=list(config.calibration) or None)
        self.rig = self.trial.rig
        self.cameras: tuple[str, ...] = CAMERAS
        self.expected_frame_sets: int | None = len(self.trial)
        self.warnings: list[str] = [
            "Smart Walker Database trial: depth only (no colour), no odometry"
        ]

    def frame_sets(
        self, *, decode_threads: int, model_size_hw: tuple[int, int] | None = None
    ) -> Any:
        """Depth-only frame sets in the database's synchronisation order.

        ``model_size_hw`` is the bag source's (it chooses how colour is decoded); there is no
        colour here.
        """
        del model_size_hw
        return self.trial.frame_sets(threads=decode_threads)

    def sync_stats(self, stream: Any) -> dict[str, Any]:
        """Synchronisation counts for ``run.json``."""
        del stream  # the database's own synchronisation table pairs the frames
        return {"dropped_images": 0, "unmatched_images": 0, "clock_jumps": 0,
                "sync": {"source": "synchronized_data_idx.csv or file-name stamps"}}

    def odometry(self) -> pd.DataFrame | None:
        """The database has no walker odometry."""
        return None

    def describe(self) -> dict[str, Any]:
        """Folders, counts and calibration, for ``run.json``."""
        return self.trial.describe()

    def close(self) -> None:
        """Nothing to release: the trial's files are opened per frame."""
