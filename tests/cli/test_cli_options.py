"""``analyze`` and ``batch`` take the same analysis options and build the same AnalyzeConfig
from them (one declaration, one builder: ``config_from_options``)."""

from __future__ import annotations

import inspect
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from typer.testing import CliRunner

from gaitlab.analyze.config import AnalyzeConfig, config_from_options
from gaitlab.cli import main
from gaitlab.cli._analysis import ANALYSIS_OPTIONS
from gaitlab.cli._app import app


def _capture(monkeypatch: pytest.MonkeyPatch) -> dict[str, AnalyzeConfig]:
    """Replace the library calls of analyze and batch; record the config each is given."""
    import gaitlab.analyze
    import gaitlab.batch.run

    seen: dict[str, AnalyzeConfig] = {}

    def fake_analyze(session: Any, out: Any, *, config: AnalyzeConfig, **kw: Any) -> Any:
        seen["analyze"] = config
        run = {"frame_sets": {"analysed": 1}, "throughput_frame_sets_s": 1.0}
        return SimpleNamespace(out_dir=Path(out or "s.gaitlab"), run=run, warnings=[])

    def fake_batch(source: Any, out: Any, *, config: AnalyzeConfig, **kw: Any) -> Any:
        seen["batch"] = config
        return SimpleNamespace(ok=True, summary_lines=lambda: [])

    monkeypatch.setattr(gaitlab.analyze, "analyze_session", fake_analyze)
    monkeypatch.setattr(gaitlab.batch.run, "run_batch", fake_batch)
    return seen


def test_analyze_and_batch_build_the_same_config(monkeypatch, tmp_path) -> None:
    seen = _capture(monkeypatch)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.bag").touch()  # analyze answers a missing recording before its options
    options = [
        "--topic", "gait_depth=/lower/depth/image_raw", "--topic", "odom=/walker/odom",
        "--single-camera", "--overlay", "3", "--filter", "one_euro", "--cutoff-hz", "5",
        "--calibration", "intr.json", "--calibration", "extr.json", "--depth-only",
        "--conf-threshold", "0.05", "--event-method", "velocity", "--no-pdf", "--threads", "2",
        "--decode-threads", "2", "--batch-size", "8", "--model-dir", "models",
    ]
    runner = CliRunner()
    r = runner.invoke(app, ["analyze", "s.bag", *options, "--quiet"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["batch", str(tmp_path), "--out", "o", *options, "--quiet"])
    assert r.exit_code == 0, r.output
    assert seen["analyze"] == seen["batch"]
    config = seen["batch"]
    assert config.topics == {"gait_depth": "/lower/depth/image_raw", "odom": "/walker/odom"}
    assert config.single_camera and config.depth_only and config.overlay_frames == 3
    assert config.calibration == ("intr.json", "extr.json") and config.report_formats == ("html",)
    assert config == config_from_options(
        topic=["gait_depth=/lower/depth/image_raw", "odom=/walker/odom"], single_camera=True,
        overlay=3, filter="one_euro", cutoff_hz=5, calibration=["intr.json", "extr.json"],
        depth_only=True, conf_threshold=0.05, event_method="velocity", pdf=False, threads=2,
        decode_threads=2, batch_size=8, model_dir="models",
    )


def test_without_options_both_commands_use_the_default_config(monkeypatch, tmp_path) -> None:
    seen = _capture(monkeypatch)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.bag").touch()
    runner = CliRunner()
    assert runner.invoke(app, ["analyze", "s.bag", "-q"]).exit_code == 0
    assert runner.invoke(app, ["batch", str(tmp_path), "-o", "o", "-q"]).exit_code == 0
    assert seen["analyze"] == seen["batch"] == AnalyzeConfig() == config_from_options()


def test_the_cli_defaults_are_config_from_options_defaults() -> None:
    api = inspect.signature(config_from_options).parameters
    assert [p.name for p in ANALYSIS_OPTIONS] == list(api)
    for p in ANALYSIS_OPTIONS:
        expected = api[p.name].default
        assert p.default == (None if expected == () else expected), p.name


@pytest.mark.parametrize(
    "args, message",
    [
        (["analyze", "s.bag", "--filter", "kalman"], "--filter: filter must be one of lowpass"),
        (["batch", "in/", "-o", "o", "--filter", "kalman"], "--filter: filter must be one of"),
        (["analyze", "s.bag", "--topic", "gait_depth"], "--topic must be STREAM=TOPIC"),
        (["batch", "in/", "-o", "o", "--topic", "depth=/x"], "--topic: unknown topic override"),
        (["batch", "in/", "-o", "o", "--overlay", "99"], "--overlay: overlay_frames must be"),
        (["analyze", "s.bag", "--cutoff-hz", "40"], "--cutoff-hz: cutoff_hz must be between"),
        (["analyze", "s.bag", "--event-method", "x"], "--event-method: event method must be"),
        (["batch", "in/", "-o", "o", "--knees", "x"], "--knees: knees must be one of shank_depth"),
    ],
)
def test_bad_analysis_options_name_the_option(tmp_path, monkeypatch, capsys, args, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.bag").touch()  # analyze answers a missing recording before its options
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and message in err, err
    assert list(tmp_path.iterdir()) == [tmp_path / "s.bag"]
