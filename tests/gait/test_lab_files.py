"""Lab files as they come: real trials under the labels other labs' tools write.

The markers of real vendored C3D files (tests/data) are renamed into another lab's naming and
written into tmp_path as a new C3D (ezc3d: points, rate, time base, labelled events and subject
parameters; a label written twice stays twice, as Helen Hayes C3D files have it). Each must be
recognised as its set and give the original trial's cycles: the same cadence within 1 %.
Also: the heel fallback (no heel markers) of the 120 Hz btkdata trial still finds every toe off.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest

from gaitlab.gait import metrics_from_c3d
from gaitlab.gait.api import metrics_from_motion
from gaitlab.gait.motion import RecordedMotion, mocap_to_keypoints, read_motion
from gaitlab.mocap.c3d import MocapTrial, read_c3d

DATA = Path(__file__).resolve().parents[1] / "data"
HELEN_HAYES = DATA / "mocap" / "c3d_helenhayes_btk_gait.c3d"
FUNCTIONAL_WALK = DATA / "c3d" / "btkdata_FunctionalWalk.c3d"  # 120 Hz, labelled events


def write_renamed_c3d(trial: MocapTrial, path: Path, rename: dict[str, str]) -> None:
    """A C3D of the trial's markers under new labels (``LKNE_2`` → written as a second label).

    Markers in mm, the trial's rate and first frame, its labelled events as Vicon writes them
    and its PROCESSING parameters (knee widths, leg lengths).
    """
    import ezc3d

    names = list(trial.markers)
    labels = [rename.get(n, n) for n in names]
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [trial.rate_hz]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = labels
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    xyz = np.stack([trial.markers[n] for n in names], axis=1) * 1e3  # (n_frames, n, 3)
    data = np.ones((4, len(names), trial.n_frames))
    data[:3] = np.transpose(xyz, (2, 1, 0))
    missing = np.isnan(data[:3]).any(axis=0)
    data[:3, missing] = 0.0
    c3d["data"]["points"] = data
    residuals = np.where(missing, -1.0, 0.0)[None]
    c3d["data"]["meta_points"]["residuals"] = residuals
    c3d["data"]["meta_points"]["camera_masks"] = np.zeros((7, len(names), trial.n_frames), bool)
    c3d["header"]["points"]["first_frame"] = trial.first_frame - 1
    c3d.add_parameter("TRIAL", "ACTUAL_START_FIELD", [trial.first_frame, 0])
    c3d.add_parameter("TRIAL", "ACTUAL_END_FIELD", [trial.first_frame + trial.n_frames - 1, 0])
    for key, value in trial.processing.items():
        c3d.add_parameter("PROCESSING", key, [value])
    for t, side, kind in trial.events[["time_s", "side", "kind"]].itertuples(index=False):
        c3d.add_event(
            time=[0.0, float(t)],
            context=side.capitalize(),
            label="Foot Strike" if kind == "heel_strike" else "Foot Off",
            description="",
            subject="",
            icon_id=1,
        )
    c3d.write(str(path))


def _cadence(result) -> float:
    return float(result.summary["parameters"]["cadence_steps_per_min"]["both"]["mean"])


def _dotted_helen_hayes() -> dict[str, str]:
    """BTK's Helen Hayes trial as a Motion Analysis template abbreviates it: L.ASI … L.TO."""
    out = {"VSAC": "V.SACR"}
    for s in "LR":
        for part in ("ASI", "THI", "KNE", "ANK", "HEE"):
            out[f"{s}{part}"] = f"{s}.{part}"
        # the medial knee and ankle: the same label again (the C3D's second LKNE, LANK)
        out |= {f"{s}KNE_2": f"{s}.KNE", f"{s}ANK_2": f"{s}.ANK"}
        out |= {f"{s}TOE": f"{s}.TO", f"{s}SHA": f"{s}.TIB"}
    return out


def _xsens_points(trial: MocapTrial) -> dict[str, str]:
    """Plug-in Gait labels → Xsens MVN's landmark and joint point names (MVNX <points>)."""
    out = {"SACR": "pSacrum", "C7": "pC7SpinalProcess", "CLAV": "pIJ", "STRN": "pPX"}
    for s, side in (("L", "Left"), ("R", "Right")):
        out |= {
            f"{s}ASI": f"p{side}ASI",
            f"{s}KNE": f"p{side}KneeLatEpicondyle",
            f"{s}ANK": f"p{side}LatMalleolus",
            f"{s}HEE": f"p{side}HeelFoot",
            f"{s}TOE": f"p{side}Toe",
            f"{s}SHO": f"p{side}Acromion",
            f"{s}ELB": f"p{side}ArmLatEpicondyle",
            f"{s}WRA": f"p{side}RadialStyloid",
            f"{s}WRB": f"p{side}UlnarStyloid",
            # joint centres where the file has them (kineticstoolkit: Plug-in Gait's KJC, AJC)
            f"{s}KJC": f"j{side}Knee",
            f"{s}AJC": f"j{side}Ankle",
        }
    return {k: v for k, v in out.items() if k in trial.markers}


@pytest.fixture(autouse=True)
def _quiet() -> None:
    logging.getLogger("gaitlab").setLevel(logging.ERROR)
    yield
    logging.getLogger("gaitlab").setLevel(logging.NOTSET)


@pytest.mark.parametrize("sacrum", ["V.SACR", "SACR"])
def test_dotted_helen_hayes_labels_are_recognised(sacrum: str, tmp_path: Path) -> None:
    trial = read_c3d(HELEN_HAYES)
    rename = _dotted_helen_hayes() | {"VSAC": sacrum, "ROFF": "R.OFF"}
    path = tmp_path / "dotted.c3d"
    write_renamed_c3d(trial, path, rename)
    motion = read_motion(path)
    assert motion.info["marker_set_key"] == "helen_hayes"
    assert motion.info["hip_centre_method"].startswith("Davis")
    assert motion.info["sources"]["l_toe"] == ["L.TO"]
    assert "L.KNE+L.KNE_2" in motion.info["sources"]["l_knee"][0]  # lateral + medial
    assert not motion.info.get("heel_fallback")
    original, _ = metrics_from_c3d(HELEN_HAYES)
    result, _ = metrics_from_c3d(path)
    assert result.summary["n_cycles"]["valid_left"] + result.summary["n_cycles"]["valid_right"] >= 2
    assert _cadence(result) == pytest.approx(_cadence(original), rel=0.01)
    # the same trial: the keypoints agree with the original labels' to a fraction of a mm
    np.testing.assert_allclose(
        motion.keypoints_m, read_motion(HELEN_HAYES).keypoints_m, atol=1e-4, equal_nan=True
    )


@pytest.mark.parametrize(
    ("name", "hips"),
    [
        ("gaitalytics_test_small.c3d", "Harrington"),  # landmarks only: pSacrum, pLeftASI …
        ("kineticstoolkit_walk.c3d", "Harrington"),  # with jLeftKnee, jLeftAnkle
    ],
)
def test_xsens_mvn_point_export_is_recognised(name: str, hips: str, tmp_path: Path) -> None:
    src = DATA / "c3d" / name
    trial = read_c3d(src)
    if "SACR" not in trial.markers:  # MVN has no PSIS, only its sacrum: the PSIS midpoint
        sacrum = 0.5 * (trial.markers["LPSI"] + trial.markers["RPSI"])
        trial = dataclasses.replace(trial, markers={**trial.markers, "SACR": sacrum})
    rename = _xsens_points(trial)
    path = tmp_path / "mvn.c3d"
    write_renamed_c3d(trial, path, rename)
    motion = read_motion(path)
    assert motion.info["marker_set_key"] == "xsens_mvn_points"
    assert motion.info["marker_set_family"] == "Xsens MVN"
    assert motion.info["hip_centre_method"].startswith(hips)
    assert motion.info["sources"]["l_heel"] == ["pLeftHeelFoot"]
    if "LKJC" in trial.markers:
        assert motion.info["sources"]["l_knee"] == ["jLeftKnee"]
    original, _ = metrics_from_c3d(src)
    result, _ = metrics_from_c3d(path)
    assert result.summary["marker_set"].startswith("Xsens MVN")
    assert result.summary["n_cycles"]["valid_left"] + result.summary["n_cycles"]["valid_right"] >= 2
    assert _cadence(result) == pytest.approx(_cadence(original), rel=0.01)


def test_xsens_mvn_joints_give_the_hip_centres(tmp_path: Path) -> None:
    # btkdata carries its hip centres as points: written as jLeftHip / jRightHip they are used
    trial = read_c3d(FUNCTIONAL_WALK)
    rename = {"LeftHipCenterScore": "jLeftHip", "RightHipCenterScore": "jRightHip"}
    rename |= _xsens_points(trial)
    path = tmp_path / "mvn_joints.c3d"
    write_renamed_c3d(trial, path, rename)
    motion = read_motion(path)
    assert motion.info["marker_set_key"] == "xsens_mvn_points"
    assert motion.info["hip_centre_method"] == "joint centres in the file"
    assert motion.info["sources"]["l_hip"] == ["jLeftHip"]
    result, _ = metrics_from_c3d(path)
    original, _ = metrics_from_c3d(FUNCTIONAL_WALK)
    assert _cadence(result) == pytest.approx(_cadence(original), rel=0.01)


def _without(trial: MocapTrial, drop: set[str], rename: dict[str, str] | None = None):
    rename = rename or {}
    markers = {rename.get(k, k): v for k, v in trial.markers.items() if k not in drop}
    trial = dataclasses.replace(trial, markers=markers)
    time_s, kp, info = mocap_to_keypoints(trial)
    info["format"] = "C3D"
    motion = RecordedMotion(trial=trial, time_s=time_s, keypoints_m=kp, info=info)
    return metrics_from_motion(motion, min_cycles=1), info


@pytest.mark.parametrize(
    "variant",
    ["no heel markers", "no heel markers, toe labelled MT2", "toe labelled MT2"],
)
def test_120hz_trial_without_heel_markers_finds_every_toe_off(variant: str) -> None:
    trial = read_c3d(FUNCTIONAL_WALK)
    assert trial.rate_hz == 120.0
    drop = {"LHEE", "RHEE"} if "no heel" in variant else set()
    # a lab that labels the Plug-in Gait toe marker by its landmark, the second metatarsal head
    rename = {"LTOE": "LMT2", "RTOE": "RMT2"} if "MT2" in variant else None
    result, info = _without(trial, drop, rename)
    assert bool(info.get("heel_fallback")) == bool(drop)
    if rename:
        assert info["sources"]["l_toe"] == ["LMT2"]
    # every labelled toe off is found (within 30 ms) and no cycle lacks one
    det = result.events[result.events.kind == "toe_off"]
    for t, side in trial.events.loc[trial.events.kind == "toe_off", ["time_s", "side"]].values:
        near = det[(det.side == side) & (np.abs(det.time_s - t) < 0.03)]
        assert len(near) == 1, (variant, side, t)
    reasons = result.cycles.loc[~result.cycles.valid.astype(bool), "invalid_reason"]
    assert not reasons.str.contains("toe off").any(), list(reasons)
    assert result.summary["n_cycles"]["valid_left"] >= 2
    assert result.summary["n_cycles"]["valid_right"] >= 2
    original, _ = metrics_from_c3d(FUNCTIONAL_WALK)
    assert _cadence(result) == pytest.approx(_cadence(original), rel=0.01)
