"""Data quality by body part: what run.json records, and what the report makes of it."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from support.report_fixtures import write_session

from gaitlab import skeleton
from gaitlab.report.i18n import use_language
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


def test_group_quality_per_side_known_answer() -> None:
    n = 10
    conf = np.full((n, skeleton.N_POSE_KEYPOINTS), 0.9)
    conf[:, skeleton.KEYPOINT_INDEX["r_knee"]] = 0.1
    found = np.ones((n, skeleton.N_POSE_KEYPOINTS), bool)
    found[:4, skeleton.KEYPOINT_INDEX["r_knee"]] = False
    q = keypoint_group_quality(conf, found)
    assert q["mean_conf_by_group"]["knees"] == pytest.approx(0.5)
    assert q["mean_conf_by_group_side"]["knees"] == pytest.approx({"left": 0.9, "right": 0.1})
    assert q["found_fraction_by_group_side"]["knees"] == pytest.approx(
        {"left": 1.0, "right": 0.6})
    assert "trunk" not in q["mean_conf_by_group_side"]  # the midline has no sides
    assert set(q["mean_conf_by_group_side"]) == set(skeleton.POSE_KEYPOINT_GROUPS) - {"trunk"}


def _one_weak_knee(folder: Path) -> Path:
    """The demo-like session whose right knee alone is weak: the pair's mean is above 0.10."""
    _demo_like(folder)
    run = json.loads((folder / "run.json").read_text())
    run["mean_conf_by_group"] = {**DEMO_CONF, "knees": 0.25}
    run["mean_conf_by_group_side"] = {
        g: {"left": v, "right": v} for g, v in DEMO_CONF.items() if g != "trunk"}
    run["mean_conf_by_group_side"]["knees"] = {"left": 0.45, "right": 0.05}
    run["found_fraction_by_group_side"] = {
        g: {"left": v, "right": v} for g, v in DEMO_FOUND.items() if g != "trunk"}
    run["knees"] = {"method": "shank_depth", "shank_m": {"left": 0.42, "right": 0.42},
                    "source_fraction": {
                        "left": {"none": 0.0, "shank_depth": 0.96, "lifted": 0.04},
                        "right": {"none": 0.05, "shank_depth": 0.75, "lifted": 0.2}}}
    (folder / "run.json").write_text(json.dumps(run))
    return folder


def test_one_sides_weak_knee_is_not_hidden_in_the_pairs_mean(tmp_path: Path) -> None:
    ctx = build_context(load_session(_one_weak_knee(tmp_path / "s")))
    assert "knee_rom_deg" in ctx["low_conf"]
    assert "knees, right 0.05" in ctx["low_conf"]["knee_rom_deg"]
    assert "left 0.45" not in ctx["low_conf"]["knee_rom_deg"]
    html = render_html(ctx)
    quality = html[html.find('<section id="data-quality"'):html.find('<section id="curves"')]
    rows = re.findall(r'<tr data-group="knees" data-side="(\w+)"([^>]*)>(.*?)</tr>', quality,
                      re.DOTALL)
    assert [side for side, _, _ in rows] == ["left", "right"]
    (_, left_attrs, left), (_, right_attrs, right) = rows
    assert ">0.45<" in left and "low-conf" not in left_attrs and "l_knee" in left
    assert ">0.05<" in right and 'class="low-conf"' in right_attrs and "below 0.10" in right
    assert "r_knee" in right and "l_knee" not in right
    assert '<tr data-group="trunk" class="low-conf">' not in quality  # trunk 0.47: one row
    sources = re.search(r'<p class="small" id="knee-sources">(.*?)</p>', quality, re.DOTALL)
    assert sources is not None
    assert ("Knee, right: from the shank in the gait camera&#39;s depth in 75 % of frame sets, "
            "from the 3D-Stage in 20 % of frame sets, not found in 5 % of frame sets.") in (
        sources.group(1))


def test_each_measure_says_how_many_cycles_it_rests_on(tmp_path: Path) -> None:
    folder = _demo_like(tmp_path / "s")
    cycles = pd.read_csv(folder / "cycles.csv")
    cycles["unmeasured"] = ""
    right = cycles.index[(cycles["side"] == "right") & cycles["valid"]][:3]
    cycles.loc[right, "unmeasured"] = "knee_flexion_deg: missing data (100 % of frames)"
    cycles.loc[right[:1], "unmeasured"] = (
        "thigh_inclination_deg: gaps over 18 % of the cycle; "
        "knee_flexion_deg: missing data (40 % of frames), low confidence (0.05)")
    cycles.loc[right, "knee_rom_deg"] = np.nan
    cycles.to_csv(folder / "cycles.csv", index=False)
    session = load_session(folder)
    n_valid = {s: int((session.valid_cycles["side"] == s).sum()) for s in ("left", "right")}
    ctx = build_context(session)
    rows = {m["name"]: m for m in ctx["quality"]["measures"]}
    assert rows["Events, timing and steps"]["left"] == n_valid["left"]
    knee = rows["Knee flexion (+) / extension (−)"]
    assert (knee["left"], knee["right"]) == (n_valid["left"], n_valid["right"] - 3)
    assert knee["why"] == ("missing data (100 % of frames): 2 cycle(s); missing data (40 % of "
                           "frames), low confidence (0.05): 1 cycle(s)")
    thigh = rows["Thigh inclination (+ forward)"]
    assert thigh["right"] == n_valid["right"] - 1
    assert thigh["why"] == "gaps over 18 % of the cycle: 1 cycle(s)"
    assert "Elbow flexion" not in rows  # never measured in this session, nor named
    html = render_html(ctx)
    assert "Cycles each measure rests on" in html
    with use_language("pt"):
        pt = render_html(build_context(session))
    assert "Ciclos em que assenta cada medida" in pt and "falhas em 18 % do ciclo" in pt
