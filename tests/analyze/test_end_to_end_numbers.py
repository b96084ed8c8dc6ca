"""The clinical numbers end to end: a simulated session through analyze with the shipped models.

What a physician reads (cadence, stance, step width, step length, knee range of motion) is
compared with the simulator's truth over the valid cycles that match a true cycle. The
tolerances are clinical: cadence ±1 %, stance ±2 percentage points, step width and length
±1.5 cm, knee ROM ±3°.

The sessions are simulated as the real ASBGo walker records them (its measured camera
mounting, walker parts in view, the Astra's depth defects), and analysed with the shipped
models. Measured with the v5 models (2026-12-18): cadence 68.4 vs 68.4 steps/min, stance
66.4 vs 66.0 %, step width 12.9 vs 12.0 cm, knee ROM 50.9 vs 52.7° (v4: 52.1), step length
43.3 vs 44.1 cm (v4: 42.3, outside the tolerance). A model whose figure leaves its tolerance
fails here.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from gaitlab.analyze import AnalyzeConfig, analyze_session
from gaitlab.evaluation.accuracy import compare_to_truth
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.session import simulate_session

pytestmark = pytest.mark.slow

SECONDS = 12.0
VISIT_1 = Scenario(duration_s=SECONDS, speed_m_s=0.5, height_m=1.72, path="straight", seed=0)
VISIT_2 = Scenario(duration_s=8.0, speed_m_s=0.5, height_m=1.72, path="straight", seed=0,
                   impairments={"stiff_knee": 0.5}, impaired_side="right")
VISIT_3 = Scenario(duration_s=8.0, speed_m_s=0.5, height_m=1.72, path="straight", seed=0,
                   impairments={"stiff_knee": 0.7}, impaired_side="left")


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three visits of one simulated patient, 12, 8 and 8 s (a stiff right, then left, knee)."""
    folder = tmp_path_factory.mktemp("e2e")
    for name, scenario in (("visit1.bag", VISIT_1), ("visit2.bag", VISIT_2),
                           ("visit3.bag", VISIT_3)):
        simulate_session(folder / name, scenario, compressed=True, progress=False)
    return folder


@pytest.fixture(scope="module")
def gait(recordings: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The first visit analysed with the shipped models, compared with its truth."""
    out = tmp_path_factory.mktemp("e2e-out") / "visit1.gaitlab"
    analyze_session(recordings / "visit1.bag", out, config=AnalyzeConfig(report_formats=()),
                    progress=False)
    comparison = compare_to_truth(out, recordings / "visit1.truth")
    gait: dict[str, Any] = comparison.get("gait", {})
    return gait


def _pair(gait: dict[str, Any], name: str) -> tuple[float, float]:
    assert gait.get("matched", 0) >= 8, f"too few cycles matched a true one: {gait}"
    return gait[name]["estimate_mean"], gait[name]["truth_mean"]


def test_cadence_at_clinical_tolerance(gait: dict[str, Any]) -> None:
    cadence, true_cadence = _pair(gait, "cadence_steps_per_min")
    assert cadence == pytest.approx(true_cadence, rel=0.01)


def test_stance_at_clinical_tolerance(gait: dict[str, Any]) -> None:
    stance, true_stance = _pair(gait, "stance_pct")
    assert stance == pytest.approx(true_stance, abs=2.0)


def test_step_width_at_clinical_tolerance(gait: dict[str, Any]) -> None:
    width_cm, true_width_cm = _pair(gait, "step_width_m")
    assert width_cm == pytest.approx(true_width_cm, abs=1.5)


def test_knee_range_of_motion_at_clinical_tolerance(gait: dict[str, Any]) -> None:
    rom, true_rom = _pair(gait, "knee_rom_deg")
    assert rom == pytest.approx(true_rom, abs=3.0)


def test_step_length_at_clinical_tolerance(gait: dict[str, Any]) -> None:
    length_cm, true_length_cm = _pair(gait, "step_length_m")
    assert length_cm == pytest.approx(true_length_cm, abs=1.5)


@pytest.mark.parametrize(("visit", "side"), [("visit2", "right"), ("visit3", "left")])
def test_a_stiff_knee_reads_stiff_on_its_own_side(
    recordings: Path, tmp_path: Path, visit: str, side: str
) -> None:
    """The impaired knee's range of motion and the asymmetry's side, from the knees placed
    along the shanks measured in the depth (the default ``knees="shank_depth"``)."""
    out = tmp_path / f"{visit}.gaitlab"
    analyze_session(recordings / f"{visit}.bag", out, config=AnalyzeConfig(report_formats=()),
                    progress=False)
    gait = compare_to_truth(out, recordings / f"{visit}.truth")["gait"]
    knee = gait["knee_rom_deg"]["by_side"][side]
    assert knee["estimate_mean"] == pytest.approx(knee["truth_mean"], abs=4.0)
    si = gait["symmetry_index_knee_rom_deg"]
    assert abs(si["truth"]) >= 10.0
    assert si["estimate"] * si["truth"] > 0, f"the asymmetry is read on the wrong side: {si}"
    knees = json.loads((out / "run.json").read_text("utf-8"))["knees"]
    assert knees["method"] == "shank_depth"
    assert knees["source_fraction"][side]["shank_depth"] >= 0.8


def test_batch_of_two_visits_is_done_with_a_history(recordings: Path, tmp_path: Path) -> None:
    from gaitlab.batch import run_batch
    from gaitlab.batch.history_report import write_history_report

    manifest = tmp_path / "sessions.csv"
    with manifest.open("w", newline="", encoding="utf-8") as f:
        rows = csv.writer(f)
        rows.writerow(["session", "patient_id", "session_date", "protocol"])
        rows.writerow([recordings / "visit1.bag", "P-017", "2026-11-02", "straight 0.5 m/s"])
        rows.writerow([recordings / "visit2.bag", "P-017", "2026-12-01", "straight 0.5 m/s"])
    out = tmp_path / "batch"
    result = run_batch(manifest, out, config=AnalyzeConfig(), jobs=1, progress=False)
    assert [o.status for o in result.outcomes] == ["done", "done"], [
        o.reason for o in result.outcomes]
    for outcome in result.outcomes:
        summary = json.loads((out / "sessions" / str(outcome.key) / "summary.json").read_text())
        assert summary, outcome.key
    page = write_history_report(out, "P-017", tmp_path / "P-017.html")
    html = page.read_text(encoding="utf-8")
    assert "P-017" in html and "2026-11-02" in html and "2026-12-01" in html


def test_the_gait_camera_alone_gives_the_cadence(recordings: Path, tmp_path: Path) -> None:
    """A recording of the gait camera only, analysed with --single-camera: the legs alone."""
    from support.bags import gait_camera_only

    from gaitlab.evaluation.accuracy import compare_to_truth

    legs = tmp_path / "legs.bag"
    gait_camera_only(recordings / "visit1.bag", legs)
    out = tmp_path / "legs.gaitlab"
    config = AnalyzeConfig(single_camera=True, report_formats=("html",))
    analyze_session(legs, out, config=config, progress=False)
    run = json.loads((out / "run.json").read_text())
    assert run["cameras_used"] == ["gait_camera"] and run.get("metrics_error") is None
    assert any(w.startswith("legs only:") for w in run["warnings"])
    assert (out / "report.html").is_file()
    gait = compare_to_truth(out, recordings / "visit1.truth")["gait"]
    assert gait["matched"] >= 6
    cadence, true_cadence = _pair(gait, "cadence_steps_per_min")
    assert cadence == pytest.approx(true_cadence, rel=0.01)


TALL_STEEP = Scenario(duration_s=8.0, speed_m_s=0.5, height_m=1.95, path="straight", seed=4,
                      rig_variation=0.0)
"""A tall subject behind a gait camera at the steep end of its mounting (−48.5°, 8° below the
ASBGo's): the knees are above the gait camera's image in most frames."""


def test_batch_reports_a_session_whose_knees_leave_the_view(tmp_path: Path) -> None:
    from gaitlab.batch import run_batch
    from gaitlab.calibration import default_rig

    bag = tmp_path / "in" / "tall.bag"
    bag.parent.mkdir()
    simulate_session(bag, TALL_STEEP, rig=default_rig(gait_pitch_deg=-48.5), compressed=True,
                     progress=False)
    image = json.loads((bag.with_suffix(".truth") / "scenario.json").read_text())["image_size"]
    truth_2d = pd.read_csv(bag.with_suffix(".truth") / "keypoints_2d.csv")
    for knee in ("l_knee", "r_knee"):  # the knee above the gait image's top edge
        assert (truth_2d[f"gait_camera_{knee}_v"] < 0).mean() > 0.5, image
    result = run_batch(bag.parent, tmp_path / "out", config=AnalyzeConfig(report_formats=()),
                       jobs=1, progress=False)
    assert [o.status for o in result.outcomes] == ["done"], [o.reason for o in result.outcomes]
    folder = tmp_path / "out" / "sessions" / str(result.outcomes[0].key)
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["status"] == "ok"
    gait = compare_to_truth(folder, bag.with_suffix(".truth"))["gait"]
    assert gait["matched"] >= 0.9 * gait["true"]  # every true cycle valid for timing and steps
    cadence = gait["cadence_steps_per_min"]
    assert cadence["estimate_mean"] == pytest.approx(cadence["truth_mean"], rel=0.01)
    # The knee: measured from the shank below the image's edge, or left out with its reason;
    # never a silent gap. (Measured: 5 of the 6 valid cycles keep it; the sixth loses the right
    # knee in 18 % of its frames, where neither the shank nor the 3D-Stage placed it.)
    cycles = pd.read_csv(folder / "cycles.csv", keep_default_na=False, na_values=[""])
    valid = cycles[cycles["valid"].astype(str) == "True"]
    unmeasured = valid["unmeasured"].fillna("").astype(str)
    no_knee = valid["knee_rom_deg"].isna()
    assert unmeasured[no_knee].str.contains("knee_flexion_deg: ").all()
    assert no_knee.mean() <= 1 / 3, unmeasured[no_knee].tolist()
    knees = json.loads((folder / "run.json").read_text("utf-8"))["knees"]
    # measured 2026-12-24: the shank in 85 % (left) and 80 % (right) of the frames
    assert min(knees["source_fraction"][s]["shank_depth"] for s in ("left", "right")) >= 0.75
