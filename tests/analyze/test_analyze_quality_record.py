"""analyze records the keypoint confidence and detection per body part in run.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gaitlab import skeleton
from gaitlab.analyze import AnalyzeConfig, analyze_session


def test_run_json_holds_confidence_by_group(short_session: Path, tmp_path: Path) -> None:
    out = tmp_path / "s.gaitlab"
    analyze_session(short_session, out, config=AnalyzeConfig(report_formats=()), progress=False)
    run = json.loads((out / "run.json").read_text())
    conf, found = run["mean_conf_by_group"], run["found_fraction_by_group"]
    assert list(conf) == list(found) == list(skeleton.POSE_KEYPOINT_GROUPS)
    # each keypoint in one group: the size-weighted means are the run's overall figures
    sizes = {g: len(k) for g, k in skeleton.POSE_KEYPOINT_GROUPS.items()}
    n = skeleton.N_POSE_KEYPOINTS
    assert sum(conf[g] * sizes[g] for g in sizes) / n == pytest.approx(run["mean_conf"], abs=1e-9)
    assert sum(found[g] * sizes[g] for g in sizes) / n == pytest.approx(
        run["keypoints_found_fraction"], abs=1e-9)
    assert all(0.0 <= v <= 1.0 for v in [*conf.values(), *found.values()])
