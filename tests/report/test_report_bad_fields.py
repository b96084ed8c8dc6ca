"""A keypoint session's report scores only what keypoints measure; malformed recorded fields
give plain text or no figure, never a traceback."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
from support.report_fixtures import write_session

from gaitlab.report.norms import load_norms
from gaitlab.report.render import build_context, render_html
from gaitlab.report.session import load_session
from gaitlab.report.uncertainty import measurement_error_for


def _edit_json(path: Path, **fields: object) -> None:
    doc = json.loads(path.read_text()) if path.is_file() else {}
    doc.update(fields)
    path.write_text(json.dumps(doc))


def test_a_keypoint_session_scores_three_of_bakers_nine_and_draws_no_hip(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s")
    curves = pd.read_csv(folder / "curves.csv")
    # a finite hip curve in a keypoint session's table is not a measurement: never shown
    hip = curves[curves.variable == "thigh_inclination_deg"].assign(variable="hip_flexion_deg")
    pd.concat([curves, hip]).to_csv(folder / "curves.csv", index=False)
    _edit_json(folder / "summary.json", angle_model="keypoints")
    ctx = build_context(load_session(folder), norms=load_norms("schwartz2008-free"))
    assert ctx["scores"]["available"] and ctx["scores"]["count"] == "3 / 9"
    assert "hip flexion" not in ctx["scores"]["variables"]
    assert 'data-variable="hip_flexion_deg"' not in render_html(ctx)


def test_malformed_recorded_fields_are_shown_plainly(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s")
    _edit_json(folder / "summary.json", event_method="zeni", events_source="file",
               events_check={"left": ["x"], "right": {"heel_strike": {"n_matched": "x"}},
                             "match_window_ms": None})
    _edit_json(folder / "run.json", input={"cameras": 3})
    html = render_html(build_context(load_session(folder)))
    events = html[html.find("<strong>Gait events:</strong>"):][:200]
    assert "as a check" not in events  # unreadable: the detector alone
    assert "cameras: 3" in html


def test_a_malformed_measurement_error_file_gives_no_intervals(tmp_path: Path) -> None:
    good = {"models_sha256": ["a", "b"], "parameters": {
        "step_length_m": {"left": {"u95": 0.03, "sd": 0.015, "n_sessions": 8}}}}
    for bad in ({**good, "models_sha256": 5}, {**good, "models_sha256": None},
                {**good, "parameters": {"step_length_m": {"left": {"u95": -1.0}}}},
                {**good, "parameters": {"step_length_m": {"left": {"u95": "x"}}}},
                {**good, "parameters": {"step_length_m": {"left": {"u95": float("nan")}}}},
                {**good, "parameters": ["step_length_m"]}):
        path = tmp_path / f"m{len(list(tmp_path.iterdir()))}.json"
        path.write_text(json.dumps(bad))
        assert measurement_error_for(("a", "b"), path=path) is None, bad
    path = tmp_path / "good.json"
    path.write_text(json.dumps(good))
    found = measurement_error_for(("a", "b"), path=path)
    assert found is not None and found.u95["step_length_m"]["left"] == 0.03
