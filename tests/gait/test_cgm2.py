"""CGM 2.x trials: the CGM 2.1-style lower body (Plug-in Gait segments, Harrington hip centres).

The Qualisys CGM 2.4 file of tests/data carries no CGM 2 model outputs, so the checks are an
independent computation of Harrington's regression, the keypoints' knee, and physiological
ranges (the figures: docs/metrics-validation.md, "CGM 2.x trials").
"""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gaitlab import skeleton
from gaitlab.cli import main
from gaitlab.gait import compute_gait
from gaitlab.gait.api import (
    ANGLE_MODELS,
    PLUGIN_GAIT_CURVES,
    metrics_from_c3d,
    metrics_from_motion,
)
from gaitlab.gait.kinematics import N_PCT
from gaitlab.gait.motion import RecordedMotion, mocap_to_keypoints, read_motion
from gaitlab.gait.plugin_gait import (
    CGM21_STYLE,
    MODEL_FOR_MARKER_SET,
    PLUGIN_GAIT,
    plugin_gait_angles,
    subject_parameters,
)

CGM24 = Path(__file__).resolve().parents[1] / "data" / "mocap" / (
    "c3d_qualisys_cgm24_gait1_with_events.c3d"
)
MODEL_NAME = "CGM 2.1-style (Plug-in Gait segments, Harrington 2007 hip centres)"


@pytest.fixture(scope="module")
def motion():
    return read_motion(CGM24)


@pytest.fixture(scope="module")
def result():
    logging.disable(logging.WARNING)
    try:
        return metrics_from_c3d(CGM24)[0]
    finally:
        logging.disable(logging.NOTSET)


def _harrington_by_hand(markers: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Harrington et al. 2007 (J Biomech 40:595–602) written out again, in Plug-in Gait's pelvis
    frame (x anterior, y left, z up): x = −0.24·PD − 9.9, superior −0.30·PW − 10.9, lateral
    0.33·PW + 7.3 mm; PW the median ASIS distance, PD the median mid-ASIS–mid-PSIS distance."""
    lasi, rasi = markers["LASI"], markers["RASI"]
    mid_asis = 0.5 * (lasi + rasi)
    mid_psis = 0.5 * (markers["LPSI"] + markers["RPSI"])
    y = (lasi - rasi) / np.linalg.norm(lasi - rasi, axis=1, keepdims=True)
    z = np.cross(mid_asis - mid_psis, y)
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    x = np.cross(y, z)
    pw_mm = 1e3 * np.median(np.linalg.norm(lasi - rasi, axis=1))
    pd_mm = 1e3 * np.median(np.linalg.norm(mid_asis - mid_psis, axis=1))
    forward, up, out = -0.24 * pd_mm - 9.9, -0.30 * pw_mm - 10.9, 0.33 * pw_mm + 7.3
    return {
        side: mid_asis + 1e-3 * (forward * x + up * z + sign * out * y)
        for side, sign in (("left", 1.0), ("right", -1.0))
    }


def test_a_cgm2_trial_gets_harrington_hip_centres(motion) -> None:
    assert motion.info["marker_set_key"] == "cgm2"
    model = MODEL_FOR_MARKER_SET[motion.info["marker_set_key"]]
    assert model is CGM21_STYLE and MODEL_FOR_MARKER_SET["plugin_gait"] is PLUGIN_GAIT
    cgm = plugin_gait_angles(motion.trial, model=model)
    davis = plugin_gait_angles(motion.trial, model=PLUGIN_GAIT)
    expected = _harrington_by_hand(motion.trial.markers)
    for side in skeleton.SIDES:
        ours = cgm.joint_centres["hip"][side]
        assert np.isfinite(ours).all()
        assert np.max(np.linalg.norm(ours - expected[side], axis=1)) < 1e-3, side
        # not Davis' (measured 23.7 mm apart on this file: docs/metrics-validation.md)
        apart = np.median(np.linalg.norm(ours - davis.joint_centres["hip"][side], axis=1))
        assert 0.010 < apart < 0.040, (side, apart)
    # the hip centres are medial to the ASIS, below and behind them
    gap = cgm.joint_centres["hip"]["left"] - cgm.joint_centres["hip"]["right"]
    assert 0.12 < np.median(np.linalg.norm(gap, axis=1)) < 0.22


def test_the_cgm2_angles_exist_and_are_physiological(result, motion) -> None:
    assert result.summary["angle_model"] == CGM21_STYLE.key
    valid = result.cycles[result.cycles.valid]
    assert (valid.side == "left").sum() >= 2 and (valid.side == "right").sum() >= 2
    for variable in ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg"):
        for side in skeleton.SIDES:
            curve = result.curves[(result.curves.variable == variable)
                                  & (result.curves.side == side)]["mean"].to_numpy()
            assert len(curve) == N_PCT and np.isfinite(curve).all(), (variable, side)
    # measured 49.7–70.5° (knee) and 42.3–55.6° (hip) per cycle
    assert valid.knee_rom_deg.between(45.0, 75.0).all(), valid.knee_rom_deg.tolist()
    assert valid.hip_rom_deg.between(30.0, 60.0).all(), valid.hip_rom_deg.tolist()
    # the hip is the thigh against the pelvis: its ROM is the thigh's against the vertical
    # within the pelvic tilt's few degrees of excursion (measured −0.7 … +3.5°)
    assert (valid.hip_rom_deg - valid.thigh_rom_deg).abs().max() < 5.0
    for side in skeleton.SIDES:
        hip = result.curves[(result.curves.variable == "hip_flexion_deg")
                            & (result.curves.side == side)]["mean"].to_numpy()
        # flexed at heel strike, extended in late stance (30–60 % of the cycle)
        assert 30 <= int(np.argmin(hip)) * 100 // (N_PCT - 1) <= 60, side
        assert hip[0] - hip.min() > 25.0, side


def test_the_cgm2_knee_agrees_with_the_keypoint_knee(result, motion) -> None:
    """The same cycles with the keypoint angles (knee from KNE moved medially by half the knee
    width, ankle the ANK marker): per-cycle knee ROM within 3° (measured ≤ 1.3°)."""
    logging.disable(logging.WARNING)
    try:
        keypoints = compute_gait(
            skeleton.keypoints_to_table(motion.time_s, motion.keypoints_m),
            labelled_events=result.events,
        )
    finally:
        logging.disable(logging.NOTSET)
    assert keypoints.summary["angle_model"] == "keypoints"
    ours = result.cycles[result.cycles.valid].set_index("start_s").knee_rom_deg
    theirs = keypoints.cycles[keypoints.cycles.valid].set_index("start_s").knee_rom_deg
    common = ours.index.intersection(theirs.index)
    assert len(common) >= 4
    assert (ours[common] - theirs[common]).abs().max() < 3.0


def test_the_summary_and_report_name_the_model_and_what_it_lacks(tmp_path: Path) -> None:
    out = tmp_path / "cgm"
    logging.disable(logging.WARNING)
    try:
        assert main(["metrics", str(CGM24), "--out", str(out)]) == 0
    finally:
        logging.disable(logging.NOTSET)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["angle_model"] == "cgm2_1_style" and "cgm2_1_style" in ANGLE_MODELS
    notes = summary["angle_model_notes"]
    assert notes[0].startswith(MODEL_NAME)
    for lacking in ("static trial", "KAD", "Hara"):
        assert any(lacking in n for n in notes), lacking
    # the file's zero widths are defaults, named as the file names them
    assert any(n.startswith("Knee width left (LKneeWidth) absent or 0") for n in notes)
    # no Plug-in Gait output name for what is not Plug-in Gait's
    assert not any("Plug-in Gait's left" in n or "Plug-in Gait's right" in n for n in notes)
    curves = {str(v) for v in pd.read_csv(out / "curves.csv").variable}
    assert set(PLUGIN_GAIT_CURVES) <= curves
    from gaitlab.report import write_report

    write_report(out, formats=("html",))  # the report's method names the model too
    html = (out / "report.html").read_text()
    assert "CGM 2.1-style lower-body model" in html and "Harrington et al. 2007" in html
    assert "computed from keypoints" not in html


def test_qualisys_subject_parameters_are_read_and_checked(motion) -> None:
    processing = {**motion.trial.processing, "Knee width left": 120.0, "Ankle width right": 75.0,
                  "Leg length left": 880.0, "Leg length right": 0.89, "Marker diameter": 12.0}
    subject, notes = subject_parameters(processing)
    assert subject.knee_width_mm == {"left": 120.0, "right": 100.0}
    assert subject.ankle_width_mm == {"left": 70.0, "right": 75.0}
    assert subject.marker_diameter_mm == 12.0
    # a leg length in metres is outside the plausible range: treated as absent, and said so
    assert subject.leg_length_mm == {"left": 880.0, "right": 850.0}
    assert any(n.startswith("Leg length right (RLegLength) = 0.89 mm outside the plausible")
               for n in notes)
    # the widths reach the chord function: the knee centre at (width + marker) / 2 from KNE
    trial = dataclasses.replace(motion.trial, processing=processing)
    cgm = plugin_gait_angles(trial, model=CGM21_STYLE)
    dist = np.linalg.norm(cgm.joint_centres["knee"]["left"] - trial.markers["LKNE"], axis=1)
    np.testing.assert_allclose(dist, 0.5e-3 * (120.0 + 12.0), atol=1e-9)
    assert not any("Knee width left" in n for n in cgm.assumptions)


# --- what the notes, the summary and the report say follows the file ---------------------------


def _motion_of(trial) -> RecordedMotion:
    """A trial (changed in memory) as :func:`read_motion` would give it (the file is Z up)."""
    time_s, kp, info = mocap_to_keypoints(trial)
    return RecordedMotion(trial=trial, time_s=time_s, keypoints_m=kp, info=info)


@pytest.fixture(scope="module")
def lab_trial(motion):
    """The CGM 2.4 trial with what a CGM 2.x lab file may carry besides: medial knee and ankle
    markers (LKNM, LMED …; their midpoints with KNE / ANK 10 % past the chord function's
    centres), the lab's own hip centres (LHJC, RHJC: Harrington's moved 10 mm forward) and a
    static plantar flexion."""
    base = plugin_gait_angles(motion.trial, model=CGM21_STYLE)
    markers = dict(motion.trial.markers)
    for side, letter in (("left", "L"), ("right", "R")):
        knee, ankle = base.joint_centres["knee"][side], base.joint_centres["ankle"][side]
        markers[f"{letter}KNM"] = markers[f"{letter}KNE"] + 2.2 * (knee - markers[f"{letter}KNE"])
        markers[f"{letter}MED"] = markers[f"{letter}ANK"] + 2.2 * (ankle - markers[f"{letter}ANK"])
        markers[f"{letter}HJC"] = base.joint_centres["hip"][side] + np.array([0.010, 0.0, 0.0])
    processing = {**motion.trial.processing, "LStaticPlantFlex": 0.2}
    return dataclasses.replace(motion.trial, markers=markers, processing=processing)


def test_the_notes_say_what_was_done_for_this_file(motion, lab_trial) -> None:
    plain = plugin_gait_angles(motion.trial, model=CGM21_STYLE).assumptions
    assert any("no knee alignment device (KAD) or medial knee marker" in n for n in plain)
    assert any(n.startswith("no inverse kinematics") for n in plain)
    cgm = plugin_gait_angles(lab_trial, model=CGM21_STYLE)
    np.testing.assert_allclose(
        cgm.joint_centres["hip"]["left"], lab_trial.markers["LHJC"], atol=1e-12
    )
    assert cgm.origins["hip"] == {"left": "file", "right": "file"}
    notes = cgm.assumptions
    assert notes[0].startswith(
        "CGM 2.1-style (Plug-in Gait segments, the file's own hip centres)"
    ) and "the file's LHJC and RHJC" in notes[0]
    # the file's hip centres placed the hips: Harrington is claimed nowhere
    assert not any("Harrington" in n for n in notes), [n for n in notes if "Harrington" in n]
    assert not any("medial knee marker" in n for n in notes)
    assert any(n.startswith("medial markers in the file (LKNM, LMED, RKNM, RMED), not used")
               for n in notes)
    assert not any(n.startswith("no inverse kinematics") for n in notes)
    assert any(n.startswith("the file's own model points used (LHJC, RHJC") for n in notes)
    assert any("StaticPlantFlex +11.5°" in n for n in notes)
    assert cgm.origins["foot_offsets"] == {"left": "processing", "right": "none"}
    # one side's file centre, the other Harrington's: each said for its side
    one = dataclasses.replace(
        lab_trial, markers={k: v for k, v in lab_trial.markers.items() if k != "RHJC"}
    )
    mixed = plugin_gait_angles(one, model=CGM21_STYLE).assumptions[0]
    assert "hip centres: left the file's LHJC, right Harrington 2007" in mixed, mixed


def test_the_medial_midpoints_stay_the_knee_and_ankle_keypoints(lab_trial) -> None:
    from gaitlab.gait.api import _with_plugin_gait_centres

    lab = _motion_of(lab_trial)
    assert lab.info["medial_midpoints"]["l_knee"] == "LKNE+LKNM"
    pig = plugin_gait_angles(lab_trial, model=CGM21_STYLE)
    kp, chosen = _with_plugin_gait_centres(lab.keypoints_m, pig, lab.info)
    both = dict.fromkeys(skeleton.SIDES, "medial_midpoint")
    assert chosen == {"knee": both, "ankle": both}
    markers = lab_trial.markers
    knee = kp[:, skeleton.KEYPOINT_INDEX["l_knee"]]
    np.testing.assert_allclose(knee, 0.5 * (markers["LKNE"] + markers["LKNM"]), atol=1e-12)
    assert np.nanmax(np.linalg.norm(knee - pig.joint_centres["knee"]["left"], axis=1)) > 1e-3
    assert any(n.startswith("knee and ankle keypoints (events, steps) at the midpoints of "
                            "LKNE+LKNM") for n in pig.assumptions)
    # Plug-in Gait keeps its chord-function centres as the keypoints
    pig_model = plugin_gait_angles(lab_trial, model=PLUGIN_GAIT)
    kp_pig, chosen_pig = _with_plugin_gait_centres(lab.keypoints_m, pig_model, lab.info)
    assert chosen_pig["knee"] == dict.fromkeys(skeleton.SIDES, "model")
    np.testing.assert_allclose(kp_pig[:, skeleton.KEYPOINT_INDEX["l_knee"]],
                               pig_model.joint_centres["knee"]["left"], atol=1e-12)


def test_the_summary_records_the_sources(lab_trial) -> None:
    logging.disable(logging.WARNING)
    try:
        summary = metrics_from_motion(_motion_of(lab_trial)).summary
    finally:
        logging.disable(logging.NOTSET)
    sources = summary["angle_model_sources"]
    assert sources["hip"] == {"left": "file", "right": "file"}
    assert sources["file_points"]["hip"] == {"left": ["LHJC"], "right": ["RHJC"]}
    assert sources["knee"] == {"left": "chord", "right": "chord"}
    assert sources["medial_markers"] == {"left": ["LKNM", "LMED"], "right": ["RKNM", "RMED"]}
    assert sources["knee_keypoint"] == dict.fromkeys(skeleton.SIDES, "medial_midpoint")
    assert sources["foot_offsets"] == {"left": "processing", "right": "none"}
    assert any("not the file's hip centres the angles rest on" in n
               for n in summary["angle_model_notes"])


def test_the_report_says_what_the_analysis_recorded(tmp_path: Path, lab_trial) -> None:
    from gaitlab.report import write_report

    out = tmp_path / "cgm"
    logging.disable(logging.WARNING)
    try:
        assert main(["metrics", str(CGM24), "--out", str(out)]) == 0
        lab = metrics_from_motion(_motion_of(lab_trial)).summary["angle_model_sources"]
    finally:
        logging.disable(logging.NOTSET)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["angle_model_sources"]["hip"] == {"left": "harrington", "right": "harrington"}
    (out / "summary.json").write_text(json.dumps({**summary, "angle_model_sources": lab}))
    for language, harrington, file_hips, offsets, medial in (
        ("en", "Harrington et al. 2007", "Hip joint centres: the file's own",
         "the foot offsets are those of the file's subject parameters", "midway between the "
         "lateral and medial markers"),
        ("es", "Harrington et al. 2007", "Centros articulares de la cadera: los del propio "
         "archivo", "los desplazamientos del pie son los de los parámetros del sujeto",
         "a medio camino entre los marcadores lateral y medial"),
        ("pt", "Harrington et al. 2007", "Centros articulares da anca: os do próprio ficheiro",
         "os desvios do pé são os dos parâmetros do sujeito", "a meio caminho entre os "
         "marcadores lateral e medial"),
    ):
        write_report(out, formats=("html",), language=language, overwrite=True)
        html = (out / "report.html").read_text()
        assert "CGM 2.1" in html and file_hips in html, language
        assert harrington not in html and offsets in html and medial in html, language
        assert "no foot offsets" not in html and "ni desplazamientos del pie" not in html


def test_a_zero_under_one_name_reads_the_next_name_in_both_paths(motion) -> None:
    """``LKneeWidth`` 0 (not measured) and ``Knee width left`` 110: the keypoints and the
    Plug-in Gait / CGM path both take 110 mm, and name the parameter they read."""
    processing = {**motion.trial.processing, "LKneeWidth": 0.0, "Knee width left": 110.0,
                  "RKneeWidth": 0.0, "MarkerDiameter": 0.0}
    subject, notes = subject_parameters(processing)
    assert subject.knee_width_mm["left"] == 110.0
    assert subject.marker_diameter_mm == 14.0  # "Marker diameter" 14 read after the 0
    assert not any("Knee width left" in n or "MarkerDiameter" in n for n in notes), notes
    # nothing positive under any name: the note names the first name the file carries
    assert any(n.startswith("RKneeWidth absent or 0: 100 mm assumed") for n in notes), notes
    trial = dataclasses.replace(motion.trial, processing=processing)
    _, _, info = mocap_to_keypoints(trial)
    assert info["sources"]["l_knee"] == [
        "LKNE moved medially by half the knee width (110 mm, Knee width left (LKneeWidth))"
    ]
    cgm = plugin_gait_angles(trial, model=CGM21_STYLE)
    dist = np.linalg.norm(cgm.joint_centres["knee"]["left"] - trial.markers["LKNE"], axis=1)
    np.testing.assert_allclose(dist, 0.5e-3 * (110.0 + 14.0), atol=1e-9)


def test_a_sources_record_of_another_shape_reads_as_absent() -> None:
    """A hand-edited summary.json: the report's CGM paragraph falls back, no traceback."""
    from gaitlab.report.render import _cgm_sources

    absent = {"hips": "harrington", "file_points": False, "foot_offsets": False,
              "medial_midpoints": False}
    for odd in ("file", ["hip"], {"hip": "file", "knee_keypoint": 3}, {"hip": None}):
        assert _cgm_sources(odd) == absent, odd  # type: ignore[arg-type]
    assert _cgm_sources({"hip": {"left": "file", "right": "file"}})["hips"] == "file"
