"""Plug-in Gait-compatible angles: known answers on synthetic markers, and Vicon's own outputs."""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from gaitlab import skeleton
from gaitlab.errors import InputError
from gaitlab.gait.plugin_gait import (
    angles_in_use,
    chord_joint_centre,
    compare_with_outputs,
    davis_hip_centres_pig,
    fallback_reason,
    file_model_labels,
    markers_only,
    missing_inputs,
    plugin_gait_angles,
    subject_parameters,
)
from gaitlab.mocap.c3d import MocapTrial, read_c3d

DATA = Path(__file__).parents[1] / "data"
N = 5
PROCESSING = {
    "LLegLength": 900.0,
    "RLegLength": 900.0,
    "InterAsisDistance": 240.0,
    "LKneeWidth": 100.0,
    "RKneeWidth": 100.0,
    "LAnkleWidth": 70.0,
    "RAnkleWidth": 70.0,
    "MarkerDiameter": 14.0,
    "LStaticPlantFlex": 0.0,
    "RStaticPlantFlex": 0.0,
    "LStaticRotOff": 0.0,
    "RStaticRotOff": 0.0,
}


def _rows(v: np.ndarray) -> np.ndarray:
    return np.tile(np.asarray(v, dtype=float), (N, 1))


def _synthetic(
    *,
    hip_flexion_deg: float = 0.0,
    knee_flexion_deg: float = 0.0,
    toe_drop_m: float = 0.0,
    left_knee_out_m: float = 0.0,
) -> MocapTrial:
    """A standing subject (lab z up, facing +x) with the leg posed as asked, both sides alike."""
    markers = {
        "LASI": _rows([0.0, 0.12, 1.0]),
        "RASI": _rows([0.0, -0.12, 1.0]),
        "LPSI": _rows([-0.16, 0.05, 1.0]),
        "RPSI": _rows([-0.16, -0.05, 1.0]),
    }
    subject, _ = subject_parameters(PROCESSING)
    hips = davis_hip_centres_pig(
        markers["LASI"], markers["RASI"], 0.5 * (markers["LPSI"] + markers["RPSI"]), subject=subject
    )
    knee_off, ankle_off = 0.5e-3 * (100 + 14), 0.5e-3 * (70 + 14)
    hf, kf = math.radians(hip_flexion_deg), math.radians(hip_flexion_deg - knee_flexion_deg)
    for letter, side, out in (("L", "left", 1.0), ("R", "right", -1.0)):
        hjc = hips[side][0]
        lateral = np.array([0.0, out, 0.0])
        kjc = hjc + 0.4 * np.array([math.sin(hf), 0.0, -math.cos(hf)])
        if side == "left":
            kjc = kjc + np.array([0.0, left_knee_out_m, 0.0])
        ajc = kjc + 0.4 * np.array([math.sin(kf), 0.0, -math.cos(kf)])
        markers[f"{letter}KNE"] = _rows(kjc + knee_off * lateral)
        markers[f"{letter}THI"] = _rows(0.5 * (hjc + kjc) + 0.08 * lateral)
        markers[f"{letter}ANK"] = _rows(ajc + ankle_off * lateral)
        markers[f"{letter}TIB"] = _rows(0.5 * (kjc + ajc) + 0.07 * lateral)
        markers[f"{letter}TOE"] = _rows(ajc + np.array([0.15, 0.0, -toe_drop_m]))
    return MocapTrial(
        path=Path("synthetic.c3d"),
        markers=markers,
        angles={},
        rate_hz=100.0,
        first_frame=1,
        events=skeleton.events_table(),
        processing=PROCESSING,
    )


def test_straight_leg_is_zero() -> None:
    result = plugin_gait_angles(_synthetic())
    for name, sides in result.angles.items():
        if name.startswith("pelvic"):
            continue
        for side, values in sides.items():
            assert np.allclose(values, 0.0, atol=1e-6), (name, side, values[0])
    assert result.progression == "+x" and result.vertical == "+z"
    np.testing.assert_allclose(result.angles["pelvic_tilt_deg"]["left"], 0.0, atol=1e-9)


def test_known_hip_knee_and_ankle_angles() -> None:
    result = plugin_gait_angles(
        _synthetic(hip_flexion_deg=30.0, knee_flexion_deg=30.0, toe_drop_m=0.05)
    )
    plantar = math.degrees(math.atan2(0.05, 0.15))
    for side in ("left", "right"):
        np.testing.assert_allclose(result.angles["hip_flexion_deg"][side], 30.0, atol=1e-6)
        np.testing.assert_allclose(result.angles["knee_flexion_deg"][side], 30.0, atol=1e-6)
        np.testing.assert_allclose(
            result.angles["ankle_dorsiflexion_deg"][side], -plantar, atol=1e-6
        )
        np.testing.assert_allclose(result.angles["hip_adduction_deg"][side], 0.0, atol=1e-6)


def test_knee_moved_outwards_is_hip_abduction() -> None:
    result = plugin_gait_angles(_synthetic(left_knee_out_m=0.05))
    assert result.angles["hip_adduction_deg"]["left"][0] < -5.0
    np.testing.assert_allclose(result.angles["hip_adduction_deg"]["right"], 0.0, atol=1e-6)


def test_chord_joint_centre_geometry() -> None:
    rng = np.random.default_rng(1)
    prox = rng.normal(size=(20, 3))
    lateral = prox + np.array([0.05, 0.0, -0.4])
    wand = 0.5 * (prox + lateral) + np.array([0.08, 0.01, 0.0])
    jc = chord_joint_centre(wand, prox, lateral, offset_m=0.06)
    np.testing.assert_allclose(np.linalg.norm(jc - lateral, axis=1), 0.06, atol=1e-12)
    cos_right = np.einsum("ij,ij->i", prox - jc, lateral - jc)
    np.testing.assert_allclose(cos_right, 0.0, atol=1e-12)
    # Medial: on the side of the line lateral → proximal away from the wand.
    assert np.all((jc - lateral)[:, 0] < 0)


def test_missing_marker_names_file_and_marker() -> None:
    trial = _synthetic()
    del trial.markers["LTIB"]
    with pytest.raises(InputError, match=r"synthetic\.c3d: no LTIB marker"):
        plugin_gait_angles(trial)


def test_static_offsets_in_degrees_are_recognised() -> None:
    subject, notes = subject_parameters({"LStaticPlantFlex": 12.0, "RStaticPlantFlex": 11.0})
    assert subject.static_plantar_flexion_rad["left"] == pytest.approx(math.radians(12.0))
    assert any("degrees" in n for n in notes)
    assert any("LKneeWidth" in n for n in notes)


def test_file_joint_centre_is_used_and_gaps_filled() -> None:
    trial = _synthetic(hip_flexion_deg=20.0, knee_flexion_deg=20.0)
    derived = plugin_gait_angles(trial).joint_centres["knee"]["left"]
    own = derived + np.array([0.0, 0.0, 0.01])
    own[0] = np.nan
    trial.markers["LKJC"] = own
    result = plugin_gait_angles(trial)
    np.testing.assert_allclose(result.joint_centres["knee"]["left"][1:], own[1:])
    np.testing.assert_allclose(result.joint_centres["knee"]["left"][0], derived[0])
    np.testing.assert_allclose(
        result.joint_centres["knee"]["right"],
        plugin_gait_angles(_synthetic(hip_flexion_deg=20.0, knee_flexion_deg=20.0)).joint_centres[
            "knee"
        ]["right"],
    )
    assert "left knee joint centre: the file's LKJC (the lab's own model)" in result.sources
    assert "right knee joint centre: chord function of HJC, THI, KNE" in result.sources
    assert any("LKJC" in n and "1 frame(s)" in n for n in result.assumptions)
    # A point of that name far from the knee is not a knee centre.
    trial.markers["LKJC"] = derived + np.array([0.0, 0.0, 0.5])
    far = plugin_gait_angles(trial)
    np.testing.assert_allclose(far.joint_centres["knee"]["left"], derived)
    assert any(n.startswith("LKJC ignored") for n in far.assumptions)


def test_file_segment_points_give_the_frames() -> None:
    """A thigh frame written by the lab (LFEO …) turned 10° about its axis: hip rotation +10°."""
    trial = _synthetic()
    hjc = plugin_gait_angles(trial).joint_centres["hip"]["left"]
    kjc = plugin_gait_angles(trial).joint_centres["knee"]["left"]
    t = math.radians(10.0)  # internal: the thigh's x turns towards the right (−y)
    axes = {"A": [math.cos(t), -math.sin(t), 0.0], "L": [math.sin(t), math.cos(t), 0.0]}
    trial.markers["LFEO"] = kjc
    trial.markers["LFEP"] = hjc
    for k, v in axes.items():
        trial.markers[f"LFE{k}"] = kjc + 0.3 * np.asarray(v)
    result = plugin_gait_angles(trial)
    np.testing.assert_allclose(result.angles["hip_rotation_deg"]["left"], 10.0, atol=1e-6)
    np.testing.assert_allclose(result.angles["knee_rotation_deg"]["left"], -10.0, atol=1e-6)
    assert any("LFEO/LFEA/LFEL/LFEP" in s for s in result.sources)
    assert set(file_model_labels(trial)) == {"LFEO", "LFEA", "LFEL", "LFEP"}
    assert file_model_labels(markers_only(trial)) == []


def test_kineticstoolkit_uses_vicons_own_centres() -> None:
    trial = read_c3d(DATA / "c3d/kineticstoolkit_walk.c3d")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = plugin_gait_angles(trial)
        rederived = plugin_gait_angles(markers_only(trial))
    for side, letter in (("left", "L"), ("right", "R")):
        np.testing.assert_array_equal(
            result.joint_centres["knee"][side], trial.markers[f"{letter}KJC"]
        )
        np.testing.assert_array_equal(
            result.joint_centres["ankle"][side], trial.markers[f"{letter}AJC"]
        )
        np.testing.assert_array_equal(
            result.joint_centres["hip"][side], trial.markers[f"{letter}FEP"]
        )
        assert (
            f"{side} knee joint centre: the file's {letter}KJC (the lab's own model)"
            in result.sources
        )
        assert (
            f"{side} ankle joint centre: the file's {letter}AJC (the lab's own model)"
            in result.sources
        )
        # The chord function with the KAD thigh rotation offset is 36–38 mm away (documented).
        gap = np.linalg.norm(
            rederived.joint_centres["knee"][side] - trial.markers[f"{letter}KJC"], axis=1
        )
        assert 0.030 < float(np.median(gap)) < 0.045
    assert any("the lab's model" in n for n in result.assumptions)
    assert not any("MarkerDiameter" in n for n in result.assumptions)  # not used: all from the file
    assert any("MarkerDiameter" in n for n in rederived.assumptions)


# Measured 2026-12-23 (docs/metrics-validation.md); bounds slightly looser than measured.
# (file, model): (curve RMSE, |offset|, ROM error) bound, degrees; "file": the file's own joint
# centres and segment points (every variable checked), "markers": re-derived from the markers
# and the subject parameters alone (sagittal angles checked).
REAL = {
    ("c3d/btkdata_FunctionalWalk.c3d", "file"): (0.02, 0.02, 0.02),
    ("c3d/gaitalytics_test_small.c3d", "file"): (0.02, 0.02, 0.02),
    ("c3d/kineticstoolkit_walk.c3d", "file"): (0.02, 0.02, 0.02),
    ("mocap/c3d_pig_lowerbody_noHEE_c3dorg_2198928.c3d", "file"): (0.1, 0.1, 0.2),
    ("c3d/btkdata_FunctionalWalk.c3d", "markers"): (0.02, 0.02, 0.02),
    ("c3d/gaitalytics_test_small.c3d", "markers"): (0.02, 0.02, 0.02),
    ("c3d/kineticstoolkit_walk.c3d", "markers"): (1.2, 12.5, 4.0),
    ("mocap/c3d_pig_lowerbody_noHEE_c3dorg_2198928.c3d", "markers"): (5.5, 13.5, 17.5),
}
SAGITTAL = ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg")


@pytest.mark.parametrize(("name", "model"), sorted(REAL))
def test_against_vicon_outputs(name: str, model: str) -> None:
    trial = read_c3d(DATA / name)
    assert file_model_labels(trial)  # all four carry Vicon's segment points
    if model == "markers":
        trial = markers_only(trial)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = plugin_gait_angles(trial)
        rows = compare_with_outputs(trial, result)
    from_file = any("the lab's own" in s for s in result.sources)
    assert from_file == (model == "file")
    rmse, offset, rom = REAL[name, model]
    seen = {(r.variable, r.side) for r in rows}
    for variable in (*SAGITTAL, "pelvic_tilt_deg", "pelvic_obliquity_deg"):
        assert {(variable, "left"), (variable, "right")} <= seen
    for row in rows:
        if row.variable.startswith("pelvic"):
            # The pelvis needs no subject parameter: it must match everywhere.
            assert row.curve_rmse_deg < 0.1 and abs(row.offset_deg) < 0.1, row
        if row.variable in SAGITTAL or model == "file":
            assert row.curve_rmse_deg < rmse, row
            assert abs(row.offset_deg) < offset, row
            assert row.rom_error_median_deg < rom, row


@pytest.mark.parametrize(
    ("key", "value", "field", "expected"),
    [
        ("LKneeWidth", 5000.0, "knee_width_mm", 100.0),  # a width: PiG's default
        ("RAnkleWidth", 2.0, "ankle_width_mm", 70.0),
        ("RLegLength", 1e9, "leg_length_mm", 850.0),  # a leg length: as absent (no markers)
        ("LThighRotation", 1e6, "thigh_rotation_rad", 0.0),  # an offset: 0
        ("RStaticRotOff", -4.0, "static_rotation_offset_rad", 0.0),
    ],
)
def test_implausible_subject_parameters_are_treated_as_absent(
    key: str, value: float, field: str, expected: float
) -> None:
    side = "left" if key[0] == "L" else "right"
    subject, notes = subject_parameters({**PROCESSING, key: value})
    assert getattr(subject, field)[side] == expected
    other = "right" if side == "left" else "left"
    reference, _ = subject_parameters(PROCESSING)
    assert getattr(subject, field)[other] == getattr(reference, field)[other]
    said = [n for n in notes if n.startswith(f"{key} = ")]
    assert len(said) == 1 and f"{value:g}" in said[0] and "outside the plausible" in said[0]


def test_plausible_ranges_of_the_other_lengths() -> None:
    processing = {**PROCESSING, "MarkerDiameter": 140.0, "InterAsisDistance": 2400.0,
                  "LAsisTrocanterDistance": 900.0}
    subject, notes = subject_parameters(processing, leg_length_from_markers_mm=910.0)
    assert subject.marker_diameter_mm == 14.0
    assert subject.inter_asis_mm is None  # measured from the markers
    assert subject.asis_trochanter_mm["left"] == 0.0  # the regression
    assert any("5–30 mm" in n for n in notes) and any("100–450 mm" in n for n in notes)
    # A leg length of 1 m is kept; one of 2 m falls back to the markers' measure.
    subject, notes = subject_parameters({**PROCESSING, "LLegLength": 2000.0},
                                        leg_length_from_markers_mm=910.0)
    assert subject.leg_length_mm == {"left": 910.0, "right": 900.0}
    assert any("LLegLength = 2000" in n and "400–1300 mm" in n for n in notes)


def test_offsets_in_degrees_are_bounded_by_90() -> None:
    processing = {**PROCESSING, "LStaticPlantFlex": 10.0, "RStaticPlantFlex": 8.0,
                  "LTibialTorsion": 120.0, "RTibialTorsion": 20.0}
    subject, notes = subject_parameters(processing)
    assert subject.tibial_torsion_rad["left"] == 0.0
    assert subject.tibial_torsion_rad["right"] == pytest.approx(math.radians(20.0))
    assert any("LTibialTorsion = 120°" in n and "±90°" in n for n in notes)
    # An impossible static plantar flexion does not turn the file's units to degrees.
    subject, notes = subject_parameters({**PROCESSING, "LStaticPlantFlex": 1e6,
                                         "RStaticPlantFlex": 0.1})
    assert subject.static_plantar_flexion_rad == {"left": 0.0, "right": 0.1}
    assert not any("read as degrees" in n for n in notes)


def test_an_implausible_knee_width_does_not_reach_the_angles() -> None:
    """LKneeWidth 5000 mm gave a hip ROM of 433°: now the default width, same as absent."""
    trial = _synthetic(hip_flexion_deg=30.0, knee_flexion_deg=40.0)
    bad = dataclasses.replace(trial, processing={**PROCESSING, "LKneeWidth": 5000.0})
    ok = dataclasses.replace(trial, processing=PROCESSING)
    for v in ("hip_flexion_deg", "knee_flexion_deg"):
        np.testing.assert_allclose(plugin_gait_angles(bad).angles[v]["left"],
                                   plugin_gait_angles(ok).angles[v]["left"], atol=1e-9)
    assert any("LKneeWidth = 5000" in n for n in plugin_gait_angles(bad).assumptions)


def test_an_untracked_marker_is_named() -> None:
    """A marker present but never tracked: said in the assumptions, and named as the reason a
    structure is missing (:func:`fallback_reason`)."""
    trial = _synthetic(knee_flexion_deg=20.0)
    markers = {**trial.markers, "LTHI": np.full_like(trial.markers["LTHI"], np.nan)}
    pig = plugin_gait_angles(dataclasses.replace(trial, markers=markers))
    assert any(n.startswith("LTHI present but never tracked") for n in pig.assumptions)
    everywhere = np.ones(N, dtype=bool)
    assert missing_inputs(pig, "knee", "left", everywhere) == ["LTHI"]
    why = fallback_reason(pig, "knee_flexion_deg", "left", everywhere)
    assert why is not None and "LTHI" in why and "100 %" in why
    assert fallback_reason(pig, "knee_flexion_deg", "right", everywhere) is None
    other = {"knee_flexion_deg": {s: np.full(N, 5.0) for s in skeleton.SIDES}}
    angles, notes = angles_in_use(pig, other, ("knee_flexion_deg",))
    np.testing.assert_array_equal(angles["knee_flexion_deg"]["left"], 5.0)
    np.testing.assert_allclose(angles["knee_flexion_deg"]["right"], 20.0, atol=1e-6)
    assert len(notes) == 1 and "left knee_flexion_deg" in notes[0]
