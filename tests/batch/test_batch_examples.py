"""The batch example runs end to end (examples are run as tests)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_batch_example_runs(tmp_path: Path, tiny_models: Path) -> None:
    # Tiny untrained models: the batch, its rerun and the outputs are real; the metrics (and
    # so the history) need trained models, which the example says.
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "batch_simulated_clinic.py"), str(tmp_path),
         "--patients", "1", "--visits", "1", "--seconds", "1.5", "--jobs", "2",
         "--model-dir", str(tiny_models), "--conf-threshold", "0"],
        check=True, capture_output=True, text=True, timeout=600,
    )
    out = proc.stdout
    assert "batch: 0 done, 0 skipped, 1 failed" in out
    assert "failed PAT-A/visit1: no gait metrics" in out
    assert "rerun: 0 done, 0 skipped, 1 failed" in out
    assert "no gait metrics (unchanged, not redone)" in out
    assert "no history to draw" in out
    assert (tmp_path / "recordings" / "PAT-A" / "visit1.bag.json").is_file()
    assert len(list((tmp_path / "batch" / "sessions" / "PAT-A").glob("*/run.json"))) == 1
    assert (tmp_path / "batch" / "index.html").is_file()
