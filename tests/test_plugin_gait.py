"""Plug-in Gait-compatible angles: known answers on synthetic markers, and Vicon's own outputs."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from gaitlab import skeleton
from gaitlab.errors import InputError
from gaitlab.gait.plugin_gait import (
    chord_joint_centre,
    compare_with_outputs,
    davis_hip_centres_pig,
    plugin_gait_angles,
    subject_parameters,
)
from gaitlab.io.c3d import MocapTrial, read_c3d

DATA = Path(__file__).parent / "data"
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


# Measured 2026-12-23 (docs/metrics-validation.md); bounds slightly looser than measured.
# file: (sagittal curve RMSE, sagittal |offset|, sagittal ROM error) bound, degrees.
REAL = {
    "c3d/btkdata_FunctionalWalk.c3d": (0.05, 0.05, 0.05),
    "c3d/gaitalytics_test_small.c3d": (0.05, 0.05, 0.05),
    "c3d/kineticstoolkit_walk.c3d": (1.5, 13.0, 4.0),
    "mocap/c3d_pig_lowerbody_noHEE_c3dorg_2198928.c3d": (5.5, 14.0, 17.5),
}
SAGITTAL = ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg")


@pytest.mark.parametrize("name", sorted(REAL))
def test_against_vicon_outputs(name: str) -> None:
    trial = read_c3d(DATA / name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = plugin_gait_angles(trial)
        rows = compare_with_outputs(trial, result)
    rmse, offset, rom = REAL[name]
    seen = {(r.variable, r.side) for r in rows}
    for variable in (*SAGITTAL, "pelvic_tilt_deg", "pelvic_obliquity_deg"):
        assert {(variable, "left"), (variable, "right")} <= seen
    for row in rows:
        if row.variable.startswith("pelvic"):
            # The pelvis needs no subject parameter: it must match everywhere.
            assert row.curve_rmse_deg < 0.1 and abs(row.offset_deg) < 0.1, row
        elif row.variable in SAGITTAL:
            assert row.curve_rmse_deg < rmse, row
            assert abs(row.offset_deg) < offset, row
            assert row.rom_error_median_deg < rom, row
