"""The README's demo, end to end: simulate → analyze → metrics → report → comparison with truth."""

import pytest
from typer.testing import CliRunner

from gaitlab.cli import main
from gaitlab.cli._app import app


def test_demo_runs_the_whole_chain(tmp_path, tiny_models):
    out = tmp_path / "demo"
    result = CliRunner().invoke(
        app,
        ["demo", "--out", str(out), "--duration", "2", "--model-dir", str(tiny_models),
         "--conf-threshold", "0", "--quiet"],
    )
    assert result.exit_code == 0, result.output
    assert "simulated" in result.output and "MPJPE" in result.output
    assert (out / "session.bag").is_file() and (out / "session.truth" / "scenario.json").is_file()
    assert (out / "session.gaitlab" / "run.json").is_file()
    code = main(["demo", "--out", str(out), "--duration", "2", "--quiet"])
    assert code == 2  # exists without --overwrite


@pytest.mark.slow
def test_demo_with_the_shipped_models_writes_the_report(tmp_path):
    from gaitlab.pose.onnx import DEFAULT_MODEL_DIR

    if not (DEFAULT_MODEL_DIR / "pose2d.onnx").is_file():
        pytest.fail("the shipped pose models are missing from gaitlab/data/models")
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--duration", "8", "--quiet"]) == 0
    session = out / "session.gaitlab"
    for name in ("trajectories.csv", "events.csv", "cycles.csv", "summary.json", "run.json"):
        assert (session / name).is_file(), name
