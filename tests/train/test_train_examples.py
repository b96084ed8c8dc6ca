"""The training example runs as a test."""

from __future__ import annotations

import json

import numpy as np
import pytest
from support.examples import load_example


@pytest.mark.slow  # ~30 s of CPU: two simulated sessions, train, export, evaluate
def test_train_tiny_model_example(tmp_path):
    module = load_example("train_tiny_model")
    table = module.run(tmp_path, duration_s=1.0, steps_2d=2)
    assert "| default model |" in table and "| Projection_Raw |" in table
    assert (tmp_path / "run" / "models" / "pose2d.onnx").is_file()
    assert (tmp_path / "evaluation" / "boxplot_3d.png").is_file()


def test_simulate_training_set_ends_bad_input_in_one_line(tmp_path, monkeypatch, capsys):
    module = load_example("simulate_training_set")
    out = tmp_path / "sim"
    monkeypatch.setattr("sys.argv", ["simulate_training_set.py", str(out), "--train", "1",
                                     "--test", "0", "--first-train-seed", "-1"])
    with pytest.raises(SystemExit) as exit_:
        module.main()
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err == "error: seed must be a non-negative integer, got -1"
    assert not out.exists()


def test_simulate_training_set_refuses_training_seeds_among_the_held_out(
    tmp_path, monkeypatch, capsys
):
    module = load_example("simulate_training_set")
    out = tmp_path / "sim"
    monkeypatch.setattr("sys.argv", ["simulate_training_set.py", str(out), "--train", "3",
                                     "--test", "2", "--first-train-seed", "9498",
                                     "--first-test-seed", "9500"])
    with pytest.raises(SystemExit) as exit_:
        module.main()
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "error: --first-train-seed 9498 with --train 3 reaches the held-out seeds 9500–9501: "
        "start the training seeds elsewhere"
    )
    assert not out.exists()


def _run_simulate_training_set(monkeypatch, module, *argv):
    monkeypatch.setattr("sys.argv", ["simulate_training_set.py", *argv])
    module.main()


def test_simulate_training_set_refuses_a_cache_of_another_scenario(tmp_path, monkeypatch, capsys):
    module = load_example("simulate_training_set")
    out = tmp_path / "sim"
    cache = out / "train" / "sim01000"
    cache.mkdir(parents=True)
    planned = module.draw_scenario(np.random.default_rng(2026), 1000, duration_s=8.0).to_dict()
    (cache / "session.json").write_text(json.dumps({"scenario": {**planned, "duration_s": 4.0}}))
    with pytest.raises(SystemExit) as exit_:
        _run_simulate_training_set(monkeypatch, module, str(out), "--train", "1", "--test", "0")
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"error: {cache} was simulated from another scenario (duration_s: cached 4.0, planned "
        "8.0); these options draw other subjects: use another OUT or remove that folder"
    )
    assert not (out / "manifest.json").exists()


def test_simulate_training_set_refuses_a_cache_without_its_scenario(tmp_path, monkeypatch, capsys):
    """A cache folder cut short (no session.json) ends in one line, before anything is simulated."""
    module = load_example("simulate_training_set")
    out = tmp_path / "sim"
    cache = out / "train" / "sim01000"
    cache.mkdir(parents=True)
    with pytest.raises(SystemExit) as exit_:
        _run_simulate_training_set(monkeypatch, module, str(out), "--train", "1", "--test", "0")
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {cache / 'session.json'}: no readable scenario (")
    assert err.endswith("remove that folder (a cache cut short) or use another OUT")
    assert "\n" not in err
    assert not (out / "manifest.json").exists() and not list((out / "bags").glob("*.bag"))


def test_simulate_training_set_keeps_the_earlier_entries_in_the_manifest(tmp_path, monkeypatch):
    """A run that adds subjects keeps the held-out entries an earlier run wrote."""
    module = load_example("simulate_training_set")
    out = tmp_path / "sim"
    (out / "test" / "sim09000").mkdir(parents=True)
    earlier = [
        {"split": "test", "name": "sim09000", "scenario": {"seed": 9000}},
        {"split": "test", "name": "sim09001", "scenario": {"seed": 9001}},  # its cache is gone
    ]
    (out / "manifest.json").write_text(json.dumps(earlier))
    _run_simulate_training_set(monkeypatch, module, str(out), "--train", "0", "--test", "0")
    assert json.loads((out / "manifest.json").read_text()) == earlier[:1]
