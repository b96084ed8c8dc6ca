"""The metrics examples run as tests."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
DATA = Path(__file__).resolve().parent / "data" / "c3d"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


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
