"""The training example runs as a test."""

from __future__ import annotations

import pytest
from examples_loader import load_example


@pytest.mark.slow  # ~30 s of CPU: two simulated sessions, train, export, evaluate
def test_train_tiny_model_example(tmp_path):
    module = load_example("train_tiny_model")
    table = module.run(tmp_path, duration_s=1.0, steps_2d=2)
    assert "| default model |" in table and "| Projection_Raw |" in table
    assert (tmp_path / "run" / "models" / "pose2d.onnx").is_file()
    assert (tmp_path / "evaluation" / "boxplot_3d.png").is_file()
