"""Every real motion-capture file of tests/data: recognised, analysed, events vs the labels.

The figures and what they mean: docs/metrics-validation.md ("Every real motion-capture file").
Tolerances are the measured figures rounded up by a few ms, so a regression shows.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
from support.examples import load_example

from gaitlab.gait import metrics_from_c3d
from gaitlab.gait.motion import read_motion
from gaitlab.skeleton import KEYPOINT_INDEX

DATA = Path(__file__).resolve().parents[1] / "data"
MOCAP = DATA / "mocap"

#: file → (marker-set key, heel fallback expected)
EXPECTED = {
    "c3d_pig_lowerbody_noHEE_c3dorg_2198928.c3d": ("plugin_gait", True),
    "c3d_qualisys_cgm24_gait1_with_events.c3d": ("cgm2", False),
    "c3d_codamotion_gaitwands_20150204.c3d": ("codamotion", False),
    "c3d_helenhayes_btk_gait.c3d": ("helen_hayes", False),
    "c3d_theia_markerless_treadmill_rotations.c3d": ("theia", False),
    "bvh_cmu_mb_02_01_walk.bvh": ("bvh_cmu_motionbuilder", True),
    "bvh_cmu_3dsmax_131_01_start_walk_stop.bvh": ("bvh_cmu_3dsmax", True),
    "trc_btk_gait.trc": ("motion_analysis_dotted", False),
    "kineticstoolkit_walk.c3d": ("plugin_gait", False),
    "gaitalytics_test_small.c3d": ("plugin_gait", False),
    "btkdata_FunctionalWalk.c3d": ("plugin_gait", False),
}

#: labelled file → heel strike (median, p95) and toe off (median) bounds, ms; cadence bound %.
LABELLED_BOUNDS = {
    "btkdata_FunctionalWalk.c3d": (12, 17, 8, 0.1),
    "gaitalytics_test_small.c3d": (9, 16, 10, 0.4),
    "kineticstoolkit_walk.c3d": (15, 18, 32, 0.5),
    "c3d_pig_lowerbody_noHEE_c3dorg_2198928.c3d": (20, 33, 15, 0.4),  # virtual heel (no HEE)
    "c3d_qualisys_cgm24_gait1_with_events.c3d": (39, 42, 4, 0.1),  # see the docs
    "btkdata_FunctionalWalk.c3d without heel markers": (13, 17, 8, 0.1),
    "gaitalytics_test_small.c3d without heel markers": (18, 34, 10, 0.4),
    "kineticstoolkit_walk.c3d without heel markers": (25, 30, 32, 0.7),
    "c3d_qualisys_cgm24_gait1_with_events.c3d without heel markers": (41, 45, 4, 0.1),
}


@pytest.fixture(scope="module")
def rows() -> dict[str, dict]:
    module = load_example("mocap_validation")
    logging.getLogger("gaitlab").setLevel(logging.ERROR)
    try:
        return {r["file"]: r for r in module.validate((MOCAP, DATA / "c3d"))}
    finally:
        logging.getLogger("gaitlab").setLevel(logging.NOTSET)


def test_every_vendored_file_is_covered() -> None:
    found = {p.name for d in (MOCAP, DATA / "c3d") for p in d.iterdir()}
    motion = {n for n in found if n.endswith((".c3d", ".trc", ".bvh"))}
    assert motion == set(EXPECTED)
    for folder in (MOCAP, DATA / "c3d"):  # the licences beside the files
        assert any(p.name.startswith("LICENSE") for p in folder.iterdir())


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_file_recognised_and_analysed(name: str, rows: dict[str, dict]) -> None:
    key, fallback = EXPECTED[name]
    folder = MOCAP if (MOCAP / name).exists() else DATA / "c3d"
    motion = read_motion(folder / name)
    assert motion.info["marker_set_key"] == key
    assert bool(motion.info.get("heel_fallback")) is fallback
    kp = motion.keypoints_m
    # the lower body is there, Z up: the pelvis above the ankles by a leg's length
    k = KEYPOINT_INDEX
    legs = np.nanmedian(
        kp[:, k["pelvis"], 2] - 0.5 * (kp[:, k["l_ankle"], 2] + kp[:, k["r_ankle"], 2])
    )
    assert 0.35 < legs < 1.1, legs  # the c3d.org Plug-in Gait sample is a child's
    row = rows[name]
    assert row["cycles_valid"] >= 2
    assert 95 < row["cadence"] < 165


@pytest.mark.parametrize("name", sorted(LABELLED_BOUNDS))
def test_events_against_the_labels(name: str, rows: dict[str, dict]) -> None:
    hs_med, hs_p95, to_med, cad = LABELLED_BOUNDS[name]
    row = rows[name]
    assert row["hs_missed"] == 0 and row["to_missed"] == 0
    assert row["hs_median_ms"] <= hs_med
    assert row["hs_p95_ms"] <= hs_p95
    assert row["to_median_ms"] <= to_med
    assert abs(row["cadence_error_pct"]) <= cad


def test_fallback_is_said_in_the_summary(tmp_path: Path) -> None:
    path = MOCAP / "c3d_pig_lowerbody_noHEE_c3dorg_2198928.c3d"
    result, _ = metrics_from_c3d(path)
    fb = result.summary["heel_fallback"]
    assert set(fb) == {"left", "right"} and "LANK" in fb["left"] and "LTOE" in fb["left"]
    assert any("no heel marker on the left" in w for w in result.summary["warnings"])
    assert any("refined at 0.7 of the heel's fastest descent" in w for w in result.warnings)
    result.write(tmp_path / "out")
    text = (tmp_path / "out" / "summary.json").read_text()
    assert "virtual heel" in text and "docs/metrics-validation.md" in text
    from gaitlab.report import write_report

    write_report(tmp_path / "out", formats=("html",))  # the report repeats it in its warnings
    html = (tmp_path / "out" / "report.html").read_text()
    assert "no heel marker on the left" in html and "virtual heel from the ankle marker" in html


def test_trc_and_c3d_of_the_same_trial_agree() -> None:
    # BTK's Gait.c3d and Gait.trc hold the same Helen Hayes trial (duplicate 4-letter labels in
    # the C3D, dotted names in the TRC): the keypoints must agree to a fraction of a millimetre.
    c3d = read_motion(MOCAP / "c3d_helenhayes_btk_gait.c3d")
    trc = read_motion(MOCAP / "trc_btk_gait.trc")
    assert c3d.info["hip_centre_method"].startswith("Davis")
    lower = [KEYPOINT_INDEX[k] for k in ("l_hip", "r_hip", "l_knee", "r_knee", "l_heel", "r_toe")]
    diff = np.linalg.norm(c3d.keypoints_m[:, lower] - trc.keypoints_m[:, lower], axis=-1)
    assert np.nanmedian(diff) < 1e-3


def test_theia_cadence_matches_the_foot_oscillation(rows: dict[str, dict]) -> None:
    # Treadmill, no labels: the cadence must match the dominant frequency of the feet's
    # fore-aft motion (one stride per period, two steps) within 2 %.
    motion = read_motion(MOCAP / "c3d_theia_markerless_treadmill_rotations.c3d")
    kp, rate = motion.keypoints_m, motion.trial.rate_hz
    k = KEYPOINT_INDEX
    rel = kp[:, k["l_heel"], :2] - kp[:, k["pelvis"], :2]
    rel = rel[~np.isnan(rel).any(axis=1)]
    axis = int(np.argmax(np.std(rel, axis=0)))
    sig = rel[:, axis] - rel[:, axis].mean()
    n_fft = 1 << 16
    spec = np.abs(np.fft.rfft(sig * np.hanning(len(sig)), n_fft))
    freq = np.fft.rfftfreq(n_fft, 1.0 / rate)
    stride_hz = freq[np.argmax(spec * (freq > 0.3))]
    assert rows["c3d_theia_markerless_treadmill_rotations.c3d"]["cadence"] == pytest.approx(
        120.0 * stride_hz, rel=0.02
    )


#: file → the largest |heel strike − force-plate contact| expected, ms (measured + a margin).
PLATE_BOUNDS = {
    "btkdata_FunctionalWalk.c3d": 14,
    "gaitalytics_test_small.c3d": 9,
    "kineticstoolkit_walk.c3d": 20,
    "c3d_helenhayes_btk_gait.c3d": 10,  # no labels: the plates are its only reference
    "c3d_qualisys_cgm24_gait1_with_events.c3d": 8,  # its labels are 25–35 ms before the plates
    "c3d_pig_lowerbody_noHEE_c3dorg_2198928.c3d": 31,  # virtual heel
    "c3d_codamotion_gaitwands_20150204.c3d": 66,  # 50–62 ms early: docs/metrics-validation.md
    "c3d_qualisys_cgm24_gait1_with_events.c3d without heel markers": 11,
    "gaitalytics_test_small.c3d without heel markers": 25,
    "kineticstoolkit_walk.c3d without heel markers": 32,
    "btkdata_FunctionalWalk.c3d without heel markers": 11,
}


@pytest.mark.parametrize("name", sorted(PLATE_BOUNDS))
def test_heel_strikes_against_the_force_plates(name: str, rows: dict[str, dict]) -> None:
    errors = rows[name]["plate_hs_ms"]
    assert len(errors) >= 2
    assert max(abs(e) for e in errors) <= PLATE_BOUNDS[name]
