"""The metrics examples run as tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from support.examples import load_example as _load

DATA = Path(__file__).resolve().parents[1] / "data" / "c3d"


def test_simulated_walk_example(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    module = _load("metrics_simulated_walk")
    assert module.main([str(tmp_path / "m"), "--impairment", "stiff_knee=0.5"]) == 0
    out = capsys.readouterr().out
    assert "summary.json" in out
    errors = module.run(tmp_path / "m2", speed_m_s=0.5, impairments={})
    assert errors["heel_strike_ms"] < 1000.0 / 30.0
    assert errors["step_length_m"] < 0.01


def test_c3d_validation_example(capsys: pytest.CaptureFixture[str]) -> None:
    module = _load("metrics_c3d_validation")
    assert module.main(["x", str(DATA)]) == 0
    out = capsys.readouterr().out
    assert out.count("HS: median") == 3
    assert "knee_flexion_deg" in out
