"""One meaning per keypoint name: the ankle joint, the heel (calcaneus) and the foot's rear point.

The simulator's truth carries both; the gait engine takes the heel as the foot's rear point where
the data have it and the ankle otherwise (every pose session); a Plug-in Gait trial is measured
with Plug-in Gait's own angles and joint centres.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from gaitlab import skeleton
from gaitlab.gait import compute_gait
from gaitlab.gait.api import PLUGIN_GAIT_CURVES, metrics_from_c3d
from gaitlab.gait.feet import rear_foot, rear_foot_part
from gaitlab.gait.kinematics import N_PCT
from gaitlab.gait.plugin_gait import PIG_OUTPUT
from gaitlab.simulate import Scenario, generate_motion
from gaitlab.simulate.anthropometry import CALCANEUS_IN_FOOT

K = skeleton.KEYPOINT_INDEX
DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.fixture(scope="module")
def motion():
    return generate_motion(Scenario(seed=8, duration_s=8.0, speed_m_s=0.6))


def test_the_simulated_heel_is_the_calcaneus_behind_the_ankle(motion) -> None:
    kp = motion.keypoints_walker_m
    for p in ("l_", "r_"):
        ankle, toe, heel = kp[:, K[p + "ankle"]], kp[:, K[p + "toe"]], kp[:, K[p + "heel"]]
        foot = toe - ankle
        length = np.linalg.norm(foot, axis=1)
        along = np.einsum("ij,ij->i", heel - ankle, foot) / length
        # behind the ankle along the foot, by the stated fraction of the ankle–toe distance
        np.testing.assert_allclose(along / length, -CALCANEUS_IN_FOOT[0], atol=1e-9)
        # a rigid offset of the foot: its distance to the ankle never changes
        dist = np.linalg.norm(heel - ankle, axis=1)
        assert np.ptp(dist) < 1e-9
        assert heel[:, 2].min() > 0.0  # never below the floor


def test_rear_foot_is_the_heel_where_the_data_have_it(motion) -> None:
    kp = motion.keypoints_walker_m.copy()
    assert rear_foot_part(kp, "left") == "heel"
    np.testing.assert_array_equal(rear_foot(kp, "left"), kp[:, K["l_heel"]])
    pose = skeleton.pose_keypoints_only(kp)
    assert rear_foot_part(pose, "left") == "ankle"
    np.testing.assert_array_equal(rear_foot(pose, "right"), kp[:, K["r_ankle"]])
    # a heel marker lost for most of the trial: the ankle, decided once for the whole session
    sparse = kp.copy()
    sparse[: int(0.6 * len(kp)), K["l_heel"]] = np.nan
    assert rear_foot_part(sparse, "left") == "ankle" and rear_foot_part(sparse, "right") == "heel"


def test_the_engine_says_which_rear_point_and_angles_it_used(motion) -> None:
    t = np.arange(0.0, motion.duration_s, 1 / 30)
    logging.disable(logging.WARNING)
    try:
        pose = compute_gait(skeleton.keypoints_to_table(t, skeleton.pose_keypoints_only(
            motion.sample(t))))
        full = compute_gait(skeleton.keypoints_to_table(t, motion.sample(t)))
    finally:
        logging.disable(logging.NOTSET)
    assert pose.summary["rear_foot"] == {"left": "ankle", "right": "ankle"}
    assert full.summary["rear_foot"] == {"left": "heel", "right": "heel"}
    assert pose.summary["angle_model"] == full.summary["angle_model"] == "keypoints"
    # the knee angle rests on the ankle, not on the heel: the same either way (the cycles'
    # bounds move a little with the events' rear point)
    a = pose.cycles[pose.cycles.valid].knee_rom_deg.median()
    b = full.cycles[full.cycles.valid].knee_rom_deg.median()
    assert abs(a - b) < 1.0
    # steps from the calcaneus or from the ankle: the same walk, within a few centimetres
    assert abs(pose.cycles.step_length_m.median() - full.cycles.step_length_m.median()) < 0.03


@pytest.mark.parametrize("name", [
    "c3d/btkdata_FunctionalWalk.c3d", "c3d/gaitalytics_test_small.c3d",
    "c3d/kineticstoolkit_walk.c3d", "mocap/c3d_pig_lowerbody_noHEE_c3dorg_2198928.c3d",
])
def test_a_plug_in_gait_trial_gets_vicons_angles_through_the_engine(name: str) -> None:
    """The mean curves of ``gaitlab metrics`` against Vicon's own outputs in the same file, cut
    at the same cycles: RMS within 0.2° (measured 0.00–0.15°, docs/metrics-validation.md)."""
    logging.disable(logging.WARNING)
    try:
        result, trial = metrics_from_c3d(DATA / name)
    finally:
        logging.disable(logging.NOTSET)
    assert result.summary["angle_model"] == "plugin_gait"
    assert result.summary["rear_foot"] == {"left": "heel", "right": "heel"}
    for variable in PLUGIN_GAIT_CURVES:
        output, axis = PIG_OUTPUT[variable]
        for side in skeleton.SIDES:
            vicon = trial.angles[side[0].upper() + output][:, axis]
            cycles = result.cycles[(result.cycles.side == side) & result.cycles.valid]
            theirs = np.mean([np.interp(np.linspace(c.start_s, c.end_s, N_PCT), trial.time_s,
                                        vicon) for c in cycles.itertuples()], axis=0)
            ours = result.curves[(result.curves.variable == variable)
                                 & (result.curves.side == side)]["mean"].to_numpy()
            # the engine resamples with a cubic spline, this check linearly: 0.3° at a peak
            assert np.sqrt(np.nanmean((ours - theirs) ** 2)) < 0.2, (variable, side)
            assert np.nanmax(np.abs(ours - theirs)) < 0.5, (variable, side)


def test_a_session_from_before_the_thigh_had_its_name_reads_as_the_thigh(tmp_path: Path) -> None:
    """Its ``hip_flexion_deg`` / ``hip_rom_deg`` were the thigh against the vertical: the report
    shows them as the thigh inclination, never as a hip angle."""
    import pandas as pd
    from support.report_fixtures import write_session

    from gaitlab.report.session import load_session

    folder = write_session(tmp_path / "old")
    # as written then: the thigh's columns under the hip's names
    cycles = pd.read_csv(folder / "cycles.csv").drop(columns=["hip_rom_deg"])
    cycles.rename(columns={"thigh_rom_deg": "hip_rom_deg"}).to_csv(folder / "cycles.csv",
                                                                   index=False)
    curves = pd.read_csv(folder / "curves.csv")
    curves["variable"] = curves["variable"].replace({"thigh_inclination_deg": "hip_flexion_deg"})
    curves.to_csv(folder / "curves.csv", index=False)
    session = load_session(folder)
    assert "thigh_rom_deg" in session.cycles and "hip_rom_deg" not in session.cycles
    assert session.curves is not None
    assert "thigh_inclination_deg" in set(session.curves.variable)
    assert "hip_flexion_deg" not in set(session.curves.variable)


def test_events_rest_on_the_rear_point_detected_or_labelled(motion) -> None:
    """One list of keypoints for the near-gap flag of detected and labelled events alike."""
    from gaitlab.gait.events import event_keypoints

    kp = motion.keypoints_walker_m
    with_heels = {skeleton.KEYPOINTS[i] for i in event_keypoints(kp)}
    assert with_heels == {"pelvis", "l_toe", "r_toe", "l_heel", "r_heel"}
    pose = {skeleton.KEYPOINTS[i] for i in event_keypoints(skeleton.pose_keypoints_only(kp))}
    assert pose == {"pelvis", "l_toe", "r_toe", "l_ankle", "r_ankle"}


def _untracked_copy(tmp_path: Path, *labels: str) -> Path:
    """gaitalytics_test_small.c3d with ``labels`` and the file's own model points present but
    never tracked (0 with residual −1: C3D's missing), so the markers alone give the model."""
    import ezc3d

    from gaitlab.gait.plugin_gait import file_model_labels
    from gaitlab.mocap.c3d import read_c3d

    src = DATA / "c3d" / "gaitalytics_test_small.c3d"
    drop = set(file_model_labels(read_c3d(src))) | set(labels)
    c3d = ezc3d.c3d(str(src))
    points = c3d["data"]["points"]
    residuals = c3d["data"]["meta_points"]["residuals"]
    for i, label in enumerate(c3d["parameters"]["POINT"]["LABELS"]["value"]):
        if label in drop:
            points[:3, i, :] = 0.0
            residuals[0, i, :] = -1.0
    c3d["data"]["points"] = points
    c3d["data"]["meta_points"]["residuals"] = residuals
    out = tmp_path / "untracked.c3d"
    c3d.write(str(out))
    return out


def test_an_untracked_thigh_wand_keeps_that_sides_keypoints_and_says_so(tmp_path: Path) -> None:
    """LTHI present but never tracked: the left knee and ankle stay the marker set's keypoints
    and the left angles the keypoints' (a note names LTHI); the right side stays Plug-in
    Gait's, whose knee angle is Vicon's."""
    logging.disable(logging.WARNING)
    try:
        result, trial = metrics_from_c3d(_untracked_copy(tmp_path, "LTHI"))
    finally:
        logging.disable(logging.NOTSET)
    valid = result.cycles[result.cycles.valid]
    assert set(valid.side) == {"left", "right"}
    assert (valid.side == "left").sum() >= 2 and (valid.side == "right").sum() >= 2
    left_rom = valid[valid.side == "left"].knee_rom_deg
    assert left_rom.notna().all() and (left_rom > 30).all()
    assert result.summary["angle_model"] == "plugin_gait"
    notes = result.summary["angle_model_notes"]
    for what in ("left knee_flexion_deg", "left knee joint centre", "left ankle joint centre"):
        assert any(what in n and "LTHI" in n and "kept" in n for n in notes), (what, notes)
    assert not any(n.startswith("Plug-in Gait's right") for n in notes)
    right = result.curves[(result.curves.variable == "knee_flexion_deg")
                          & (result.curves.side == "right")]["mean"].to_numpy()
    cycles = valid[valid.side == "right"]
    vicon = np.mean([np.interp(np.linspace(c.start_s, c.end_s, N_PCT), trial.time_s,
                               trial.angles["RKneeAngles"][:, 0]) for c in cycles.itertuples()],
                    axis=0)
    assert np.sqrt(np.nanmean((right - vicon) ** 2)) < 0.5


def test_untracked_tibia_wands_keep_the_keypoint_knee_and_ankle(tmp_path: Path) -> None:
    """Both TIB never tracked: knee and ankle ROM from the keypoints on both sides, not None;
    the hip angles (which need no tibia) stay Plug-in Gait's."""
    logging.disable(logging.WARNING)
    try:
        result, _ = metrics_from_c3d(_untracked_copy(tmp_path, "LTIB", "RTIB"))
    finally:
        logging.disable(logging.NOTSET)
    valid = result.cycles[result.cycles.valid]
    assert set(valid.side) == {"left", "right"}
    assert valid.knee_rom_deg.notna().all() and valid.ankle_rom_deg.notna().all()
    assert result.summary["angle_model"] == "plugin_gait"
    notes = result.summary["angle_model_notes"]
    for side, letter in (("left", "L"), ("right", "R")):
        assert any(f"{side} knee_flexion_deg" in n and f"{letter}TIB" in n for n in notes)
        assert not any(f"{side} hip_flexion_deg" in n for n in notes)
    hip = result.curves[result.curves.variable == "hip_flexion_deg"]["mean"]
    assert hip.notna().any()


def test_the_engine_validation_example_prints_every_curve() -> None:
    from support.examples import load_example

    module = load_example("pig_engine_validation")
    lines = module.rows(DATA / "c3d" / "gaitalytics_test_small.c3d")
    assert len(lines) == len(PLUGIN_GAIT_CURVES)
    assert all("| plugin_gait |" in line for line in lines)
