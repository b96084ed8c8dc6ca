"""The README's demo, end to end: simulate → analyze → metrics → report → comparison with truth."""

import json
import re
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from gaitlab import demo
from gaitlab.cli import main
from gaitlab.cli._app import app
from gaitlab.errors import OutputError
from gaitlab.io.atomic import OUTPUT_MARKER


class FakeChain:
    """simulate_session / analyze_session / compare_to_truth stand-ins writing tiny outputs."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        import gaitlab.simulate.session

        self.calls: list[tuple[str, bool]] = []
        monkeypatch.setattr(gaitlab.simulate.session, "simulate_session", self.simulate)
        monkeypatch.setattr(demo, "analyze_session", self.analyze)
        monkeypatch.setattr(demo, "compare_to_truth", lambda session, truth: {})

    def simulate(self, bag: Path, scenario: Any, *, overwrite: bool, **kw: Any) -> None:
        self.calls.append(("simulate", overwrite))
        if bag.exists() and not overwrite:
            raise OutputError(f"bag {bag} exists")
        bag.write_text("a simulated bag")
        bag.with_suffix(".truth").mkdir(exist_ok=True)

    def analyze(self, bag: Path, session: Path, *, overwrite: bool, **kw: Any) -> Any:
        self.calls.append(("analyze", overwrite))
        if session.exists() and not overwrite:
            raise OutputError(f"session folder {session} exists")
        session.mkdir(exist_ok=True)
        return type("Result", (), {"run": {"frame_sets": {"analysed": 1}}})()


def test_a_rerun_replaces_the_demos_own_outputs(tmp_path, monkeypatch):
    chain = FakeChain(monkeypatch)
    out = tmp_path / "demo-output"
    demo.run_demo(out, progress=False)
    assert demo.own_outputs(out) == {"session.bag", "session.truth", "session.gaitlab"}
    demo.run_demo(out, progress=False)  # no "exists" error
    assert chain.calls == [
        ("simulate", False), ("analyze", False), ("simulate", True), ("analyze", True),
    ]
    record = json.loads((out / OUTPUT_MARKER).read_text())
    assert record["files"] == ["session.bag", "session.gaitlab", "session.truth"]


def test_the_demo_never_replaces_a_file_it_did_not_write(tmp_path, monkeypatch):
    chain = FakeChain(monkeypatch)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "session.bag").write_text("the user's own recording")
    with pytest.raises(OutputError, match=r"demo bag .*session\.bag exists"):
        demo.run_demo(out, progress=False)
    assert (out / "session.bag").read_text() == "the user's own recording"
    assert chain.calls == []

    # a record naming a link the user put in the bag's place does not make the target the demo's
    elsewhere = tmp_path / "precious.bag"
    elsewhere.write_text("a recording outside the demo folder")
    demo.run_demo(tmp_path / "d", progress=False)
    (tmp_path / "d" / "session.bag").unlink()
    (tmp_path / "d" / "session.bag").symlink_to(elsewhere)
    with pytest.raises(OutputError, match="demo bag"):
        demo.run_demo(tmp_path / "d", progress=False)
    assert elsewhere.read_text() == "a recording outside the demo folder"

    demo.run_demo(out, progress=False, overwrite=True)  # asked for explicitly
    assert (out / "session.bag").read_text() == "a simulated bag"


def test_demo_lines_name_each_parameter_in_the_unit_printed(tmp_path):
    gait = {
        "matched": 9, "estimated": 10, "true": 10,
        "step_length_m": {"unit": "cm", "estimate_mean": 40.7, "truth_mean": 44.0,
                          "mean_abs_error": 3.3},
        "cadence_steps_per_min": {"unit": "steps/min", "estimate_mean": 92.0,
                                  "truth_mean": 93.1, "mean_abs_error": 1.2},
        "stance_pct": {"unit": "%", "estimate_mean": 63.0, "truth_mean": 62.0,
                       "mean_abs_error": 1.5},
        "knee_rom_deg": {"unit": "°", "estimate_mean": 55.0, "truth_mean": 58.0,
                         "mean_abs_error": 3.0},
    }
    result = demo.DemoResult(
        bag=tmp_path / "session.bag", truth=tmp_path / "session.truth",
        session=tmp_path / "session.gaitlab", comparison={"gait": gait},
        run={"frame_sets": {"analysed": 600}}, simulate_s=1.0, analyze_s=2.0,
    )
    text = "\n".join(demo.demo_lines(result))
    assert "step length: 40.7 cm vs true 44.0 cm (mean abs error 3.3 cm)" in text
    assert "cadence: 92.0 steps/min vs true 93.1 steps/min" in text
    assert "stance: 63.0% vs true 62.0%" in text and "knee ROM: 55.0° vs true 58.0°" in text
    assert not re.search(r"_(m|pct|deg|steps_per_min):", text)  # no SI-suffixed name shown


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
    # a rerun replaces the demo's own outputs and reuses its simulated session
    bag_mtime = (out / "session.bag").stat().st_mtime_ns
    again = CliRunner().invoke(
        app,
        ["demo", "--out", str(out), "--duration", "2", "--model-dir", str(tiny_models),
         "--conf-threshold", "0", "--quiet"],
    )
    assert again.exit_code == 0, again.output
    assert "reused the simulated session" in again.output and "MPJPE" in again.output
    assert (out / "session.bag").stat().st_mtime_ns == bag_mtime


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
