"""Data quality by body part: what run.json records, and what the report makes of it."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from report_fixtures import write_session

from gaitlab import skeleton
from gaitlab.report.quality import MEASURE_GROUPS, keypoint_group_quality
from gaitlab.report.render import build_context, render_html
from gaitlab.report.session import load_session

# The demo session's confidences (gaitlab demo, shipped models): the knees far below the
# 0.10 a cycle must reach, the ankles just above it, the wrists never found.
DEMO_CONF = {"trunk": 0.47, "shoulders": 0.90, "elbows": 0.92, "wrists": 0.0, "hips": 0.94,
             "knees": 0.06, "ankles": 0.14, "toes": 1.0}
DEMO_FOUND = {**dict.fromkeys(DEMO_CONF, 1.0), "wrists": 0.0}


def test_group_quality_known_answer() -> None:
    n = 10
    conf = np.tile(np.linspace(0.0, 0.8, skeleton.N_POSE_KEYPOINTS), (n, 1))
    found = np.ones((n, skeleton.N_POSE_KEYPOINTS), bool)
    found[:, skeleton.KEYPOINT_INDEX["l_wrist"]] = False
    found[: n // 2, skeleton.KEYPOINT_INDEX["r_wrist"]] = False
    q = keypoint_group_quality(conf, found)
    assert list(q["mean_conf_by_group"]) == list(skeleton.POSE_KEYPOINT_GROUPS)
    for group, names in skeleton.POSE_KEYPOINT_GROUPS.items():
        expected = np.mean([conf[0, skeleton.KEYPOINT_INDEX[k]] for k in names])
        assert q["mean_conf_by_group"][group] == pytest.approx(expected, abs=1e-12)
    assert q["found_fraction_by_group"]["wrists"] == pytest.approx(0.25)
    assert q["found_fraction_by_group"]["knees"] == 1.0
    # every keypoint in exactly one group: the groups' weighted mean is run.json's mean_conf
    sizes = {g: len(k) for g, k in skeleton.POSE_KEYPOINT_GROUPS.items()}
    assert sum(sizes.values()) == skeleton.N_POSE_KEYPOINTS
    assert sorted(k for ks in skeleton.POSE_KEYPOINT_GROUPS.values() for k in ks) == sorted(
        skeleton.POSE_KEYPOINTS)
    weighted = sum(q["mean_conf_by_group"][g] * sizes[g] for g in sizes) / skeleton.N_POSE_KEYPOINTS
    assert weighted == pytest.approx(float(conf.mean()), abs=1e-12)
    assert set().union(*MEASURE_GROUPS.values()) <= set(skeleton.POSE_KEYPOINT_GROUPS)


def _demo_like(folder: Path, *, speed_source: str = "walker odometry",
               groups: bool = True) -> Path:
    """A fixture session with the demo's confidences, and no wrist: no elbow angle at all."""
    write_session(folder, n_cycles=8, seed=4)
    cycles = pd.read_csv(folder / "cycles.csv")
    cycles["elbow_flexion_rom_deg"] = np.nan
    cycles.to_csv(folder / "cycles.csv", index=False)
    curves = pd.read_csv(folder / "curves.csv")
    elbow = curves["variable"] == "elbow_flexion_deg"
    curves.loc[elbow, ["mean", "sd"]] = np.nan
    curves.to_csv(folder / "curves.csv", index=False)
    run = json.loads((folder / "run.json").read_text())
    run["min_cycle_conf"] = 0.1
    run["mean_conf"] = 0.55
    if groups:
        run["mean_conf_by_group"] = DEMO_CONF
        run["found_fraction_by_group"] = DEMO_FOUND
    (folder / "run.json").write_text(json.dumps(run))
    summary = json.loads((folder / "summary.json").read_text())
    summary["speed_source"] = speed_source
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


def _key_row(html: str, column: str) -> str:
    row = re.search(rf'<tr data-param="{column}">.*?</tr>', html, re.DOTALL)
    assert row is not None, column
    return row.group(0)


def test_low_confidence_caveat_in_the_key_findings(tmp_path: Path) -> None:
    ctx = build_context(load_session(_demo_like(tmp_path / "s")))
    assert set(ctx["low_conf"]) == {"knee_rom_deg"}  # heels 0.14 are above 0.10
    caveat = ctx["low_conf"]["knee_rom_deg"]
    assert "Knee range of motion" in caveat and "knees 0.06" in caveat and "0.10" in caveat
    html = render_html(ctx)
    key = html[html.find('<section id="key-findings"'):html.find('<section id="data-quality"')]
    assert 'id="low-confidence"' in key and "knees 0.06" in key
    assert "low keypoint confidence" in _key_row(html, "knee_rom_deg")
    assert "low keypoint confidence" not in _key_row(html, "step_length_m")
    assert "low keypoint confidence" not in _key_row(html, "speed_m_s")  # odometry


def test_stride_speed_rests_on_the_ankles(tmp_path: Path) -> None:
    folder = _demo_like(tmp_path / "s", speed_source="stride")
    run = json.loads((folder / "run.json").read_text())
    run["mean_conf_by_group"] = {**DEMO_CONF, "ankles": 0.05}
    (folder / "run.json").write_text(json.dumps(run))
    ctx = build_context(load_session(folder))
    assert {"speed_m_s", "step_length_m", "step_width_m", "knee_rom_deg", "cadence_steps_per_min",
            "stance_pct", "double_support_pct"} == set(ctx["low_conf"])
    assert "trunk_inclination_sagittal_deg" not in ctx["low_conf"]


def test_data_quality_shows_each_group(tmp_path: Path) -> None:
    html = render_html(build_context(load_session(_demo_like(tmp_path / "s"))))
    quality = html[html.find('<section id="data-quality"'):html.find('<section id="curves"')]
    rows = dict(re.findall(r'<tr data-group="(\w+)"[^>]*>(.*?)</tr>', quality, re.DOTALL))
    assert list(rows) == list(skeleton.POSE_KEYPOINT_GROUPS)
    assert ">0.06<" in rows["knees"] and "below 0.10" in rows["knees"]
    assert ">0.14<" in rows["ankles"] and "below" not in rows["ankles"]
    assert ">0 %<" in rows["wrists"] and ">100 %<" in rows["knees"]
    assert '<tr data-group="knees" class="low-conf">' in quality


def test_no_elbow_panel_without_wrists_and_no_na_rows(tmp_path: Path) -> None:
    html = render_html(build_context(load_session(_demo_like(tmp_path / "s"))))
    assert 'data-variable="elbow_flexion_deg"' not in html
    assert html.count('class="fig" data-variable=') == 7
    assert "Elbow flexion not reported: wrists found in 0 % of frame sets." in html
    assert "Elbow flexion ROM not reported: wrists found in 0 % of frame sets." in html
    detail = html[html.find('<section id="detail"'):html.find("<h3>Trunk inclination")]
    assert "<td>Elbow flexion ROM</td>" not in detail and "<td>Shoulder flexion ROM</td>" in detail
    assert "n/a ± n/a" not in html


def test_without_group_records_the_reason_is_generic(tmp_path: Path) -> None:
    # a run.json written before the groups were recorded: no caveat, no group table
    ctx = build_context(load_session(_demo_like(tmp_path / "s", groups=False)))
    assert ctx["low_conf"] == {} and ctx["quality"]["groups"] == []
    html = render_html(ctx)
    assert "Elbow flexion not reported: no valid cycle with this angle." in html
    assert "Keypoints by body part" not in html
