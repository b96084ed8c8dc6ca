"""The training example runs as a test."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.slow  # ~30 s of CPU: two simulated sessions, train, export, evaluate
def test_train_tiny_model_example(tmp_path):
    spec = importlib.util.spec_from_file_location(
        "train_tiny_model", EXAMPLES / "train_tiny_model.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    table = module.run(tmp_path, duration_s=1.0, steps_2d=2)
    assert "| default model |" in table and "| Projection_Raw |" in table
    assert (tmp_path / "run" / "models" / "pose2d.onnx").is_file()
    assert (tmp_path / "evaluation" / "boxplot_3d.png").is_file()
