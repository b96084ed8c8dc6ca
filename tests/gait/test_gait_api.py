"""compute_gait / metrics_from_c3d / GaitResult.write / `gaitlab metrics`: outputs and bad input."""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from gaitlab import skeleton
from gaitlab.cli import app
from gaitlab.errors import InputError, MetricsError, MotionFileError, OutputError
from gaitlab.gait import CYCLE_COLUMNS, compute_gait, metrics_from_c3d
from gaitlab.io.atomic import OUTPUT_MARKER
from gaitlab.mocap.c3d import write_c3d
from gaitlab.simulate import Scenario, generate_motion

DATA = Path(__file__).resolve().parents[1] / "data" / "c3d"
KP = skeleton.KEYPOINT_INDEX
FPS = 30.0


@pytest.fixture(scope="module")
def walk() -> tuple[np.ndarray, np.ndarray, object]:
    motion = generate_motion(Scenario(seed=5, duration_s=12.0, speed_m_s=0.5))
    time_s = np.arange(0.0, motion.duration_s, 1.0 / FPS)
    return time_s, skeleton.pose_keypoints_only(motion.sample(time_s)), motion


@pytest.fixture(autouse=True)
def _quiet() -> Iterator[None]:
    logger = logging.getLogger("gaitlab")
    level = logger.level
    logger.setLevel(logging.ERROR)
    yield
    logger.setLevel(level)


def test_outputs_written_and_refused(walk: tuple, tmp_path: Path) -> None:
    time_s, kp, _ = walk
    result = compute_gait(skeleton.keypoints_to_table(time_s, kp))
    assert list(result.cycles.columns) == list(CYCLE_COLUMNS)
    paths = result.write(tmp_path / "out")
    assert sorted(p.name for p in paths) == sorted(
        ["events.csv", "cycles.csv", "curves.csv", "summary.json"]
    )
    events = pd.read_csv(tmp_path / "out" / "events.csv")
    assert list(events.columns[:3]) == list(skeleton.EVENT_COLUMNS)
    assert set(events.kind) == {"heel_strike", "toe_off"}
    curves = pd.read_csv(tmp_path / "out" / "curves.csv")
    assert list(curves.columns) == ["variable", "side", "pct", "mean", "sd", "n_cycles"]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "ok"
    assert summary["parameters"]["step_length_m"]["left"]["n"] >= 4
    with pytest.raises(OutputError, match="exists"):
        result.write(tmp_path / "out")
    result.write(tmp_path / "out", overwrite=True)
    # No temporary leftovers beside the outputs.
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(
        ["events.csv", "cycles.csv", "curves.csv", "summary.json", OUTPUT_MARKER]
    )
    long = result.cycle_curves_table()
    assert set(long.columns) == {"variable", "side", "cycle", "pct", "value"}
    assert len(long) == len(result.cycles) * len(skeleton.CURVE_VARIABLES) * 101


def test_lab_frame_overground_from_the_walker_pose(walk: tuple) -> None:
    # The same walk in the world frame (the walker's odometry frame): the pelvis travels, the
    # progression is found, strides come from the heel displacement.
    time_s, kp, motion = walk
    pose = motion.sample_walker_pose(time_s)
    c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
    world = kp.copy()
    world[..., 0] = pose[:, 0:1] + c * kp[..., 0] - s * kp[..., 1]
    world[..., 1] = pose[:, 1:2] + s * kp[..., 0] + c * kp[..., 1]
    result = compute_gait(skeleton.keypoints_to_table(time_s, world))
    assert result.summary["frame"]["pelvis_travels"] is True
    assert "lab frame" in result.summary["stride_length_method"]
    truth = motion.cycles
    ours = result.cycles[result.cycles.valid]
    m = ours.merge(truth, on="side", suffixes=("", "_t"))
    m = m[(m.start_s - m.start_s_t).abs() < 0.2]
    assert len(m) >= len(truth) - 2
    assert (m.stride_length_m - m.stride_length_m_t).abs().max() < 0.01
    assert (m.step_length_m - m.step_length_m_t).abs().max() < 0.01


def test_fewer_than_two_cycles_gives_partial(walk: tuple) -> None:
    time_s, kp, _ = walk
    short = time_s < 2.4
    table = skeleton.keypoints_to_table(time_s[short], kp[short])
    with pytest.raises(MetricsError, match="at least 2 are needed") as info:
        compute_gait(table)
    partial = info.value.partial  # type: ignore[attr-defined]
    assert partial.summary["status"] == "insufficient cycles"
    assert partial.summary["warnings"][-1].startswith("trajectories:")
    assert len(partial.events) >= 2


def test_long_gaps_invalidate_their_cycles(walk: tuple) -> None:
    time_s, kp, _ = walk
    kp = kp.copy()
    gap = (time_s > 5.0) & (time_s < 6.5)
    kp[gap, KP["l_ankle"]] = np.nan
    kp[gap, KP["l_toe"]] = np.nan
    short = (time_s > 8.0) & (time_s < 8.1)  # 3 frames: interpolated
    kp[short, KP["r_knee"]] = np.nan
    result = compute_gait(skeleton.keypoints_to_table(time_s, kp))
    c = result.cycles
    spans_gap = (c.start_s < 6.5) & (c.end_s > 5.0)
    assert spans_gap.any()
    assert not c[spans_gap].valid.any()
    assert c[spans_gap].invalid_reason.str.contains("missing data|near a gap|no left").all()
    assert not c.invalid_reason.str.contains("gap or the recording", regex=False).any()
    # Said apart: an event beside the gap, and one at the recording's first or last instants.
    at_edge = (c.start_s - time_s[0] < 0.1) | (time_s[-1] - c.end_s < 0.1)
    beside = c.invalid_reason.str.contains("event near a gap in the keypoints", regex=False)
    assert not (beside & at_edge).any() and not (beside & ~spans_gap).any()
    edge = c.invalid_reason.str.contains("event at the recording's start or end", regex=False)
    assert (edge == (at_edge & c.invalid_reason.str.contains("event "))).all()
    assert c[~spans_gap].valid.sum() >= 4
    assert any("gaps longer than" in w for w in result.warnings)


def test_a_cycle_keeps_every_measure_its_data_allow(walk: tuple) -> None:
    # The right knee unseen for 4 s (above the image): those cycles keep their timing, steps
    # and every angle without the knee; the knee's angles are left out with their reason, and
    # the summary and mean curves rest on the cycles that measured them.
    time_s, kp, _ = walk
    whole = compute_gait(skeleton.keypoints_to_table(time_s, kp))
    kp = kp.copy()
    unseen = (time_s > 3.0) & (time_s < 7.0)
    kp[unseen, KP["r_knee"]] = np.nan
    result = compute_gait(skeleton.keypoints_to_table(time_s, kp))
    c = result.cycles
    assert c.valid.sum() == whole.cycles.valid.sum()
    pd.testing.assert_series_equal(c.step_length_m, whole.cycles.step_length_m)
    hit = (c.side == "right") & (c.start_s < 7.0) & (c.end_s > 3.0)
    inside = hit & (c.start_s > 3.0) & (c.end_s < 7.0)
    assert inside.sum() >= 2 and hit.sum() > inside.sum()
    for variable in ("thigh_inclination_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg"):
        assert c[inside].unmeasured.str.contains(
            f"{variable}: missing data (100 % of frames)", regex=False
        ).all()
        # A cycle half in the gap: too little of its curve is left once short gaps are filled.
        assert c[hit & ~inside].unmeasured.str.contains(
            rf"{variable}: (?:missing data|gaps over \d+ % of the cycle)"
        ).all()
    assert c.loc[hit, ["knee_rom_deg", "thigh_rom_deg", "ankle_rom_deg"]].isna().all().all()
    assert c.loc[hit, "elbow_flexion_rom_deg"].notna().all()
    assert (c.loc[~hit, "unmeasured"].eq("")).all()
    assert c.loc[~hit, "knee_rom_deg"].notna().all()
    knee = result.summary["parameters"]["knee_rom_deg"]
    assert knee["right"]["n"] == int((c.valid & (c.side == "right")).sum() - hit.sum())
    assert knee["left"]["n"] == int((c.valid & (c.side == "left")).sum())
    curve = result.curves[(result.curves.variable == "knee_flexion_deg")
                          & (result.curves.side == "right")]
    assert curve.n_cycles.max() == knee["right"]["n"]
    assert any(w.startswith("angles not measured in some of the") and "knee_flexion_deg" in w
               for w in result.warnings)


def test_an_unseen_estimate_keeps_the_steps_and_leaves_out_the_angles(walk: tuple) -> None:
    # The left ankle beyond the gait image's top edge in every swing (its position the pose
    # stages' estimate, 15 cm off, confidence UNSEEN_CONF): the events and steps still use the
    # position; the knee and ankle angles of those cycles are left out, their reason naming it.
    time_s, kp, _ = walk
    whole = compute_gait(skeleton.keypoints_to_table(time_s, kp))
    lifted = kp[:, KP["l_ankle"], 2] > np.percentile(kp[:, KP["l_ankle"], 2], 70)  # in swing
    kp = kp.copy()
    kp[lifted, KP["l_ankle"], 2] -= 0.15
    conf = np.where(np.isfinite(kp).all(axis=2), 1.0, 0.0)
    conf[lifted, KP["l_ankle"]] = skeleton.UNSEEN_CONF
    result = compute_gait(skeleton.keypoints_to_table(time_s, kp, conf=conf))
    c, w = result.cycles, whole.cycles
    assert c.valid.sum() == w.valid.sum()
    np.testing.assert_allclose(c.stance_pct, w.stance_pct, atol=2.0)
    np.testing.assert_allclose(c.step_length_m, w.step_length_m, atol=0.02)
    left = c.side == "left"
    assert c.loc[left, ["knee_rom_deg", "ankle_rom_deg"]].isna().all().all()
    assert c[left].unmeasured.str.contains(
        r"ankle_dorsiflexion_deg: missing data \(\d+ % of frames, \d+ % beyond the image's "
        r"edge\)").all()
    assert c.loc[~left, "knee_rom_deg"].notna().all() and c.loc[~left, "unmeasured"].eq("").all()
    # Without the mark the same table reads the estimate as seen: a wrong angle, not an empty one
    marked_seen = compute_gait(skeleton.keypoints_to_table(time_s, kp)).cycles
    assert marked_seen.loc[marked_seen.side == "left", "ankle_rom_deg"].notna().all()


def test_knees_never_seen_leave_the_spatiotemporal_measures(walk: tuple) -> None:
    # Knees out of view in every frame (a tall subject, a steep mounting): the session is
    # still measured, its knee angles empty with their reason.
    time_s, kp, _ = walk
    kp = kp.copy()
    kp[:, [KP["l_knee"], KP["r_knee"]]] = np.nan
    result = compute_gait(skeleton.keypoints_to_table(time_s, kp))
    c = result.cycles
    assert result.summary["status"] == "ok"
    assert c.valid.sum() >= 8
    assert c.knee_rom_deg.isna().all()
    assert c.unmeasured.str.contains("knee_flexion_deg: missing data (100 % of frames)",
                                     regex=False).all()
    assert result.summary["parameters"]["knee_rom_deg"]["left"]["n"] == 0
    assert result.summary["parameters"]["step_length_m"]["left"]["n"] >= 4


def test_standing_still(walk: tuple) -> None:
    time_s, kp, _ = walk
    still = np.repeat(kp[:1], len(time_s), axis=0)
    with pytest.raises(MetricsError, match="standing still"):
        compute_gait(skeleton.keypoints_to_table(time_s, still))


def test_bad_tables() -> None:
    with pytest.raises(InputError, match="lacks trajectory columns"):
        compute_gait(pd.DataFrame({"time_s": [0.0, 1.0]}))
    t = np.arange(30) / 30.0
    kp = np.zeros((30, 19, 3))
    kp[:, 17:] = np.nan
    table = skeleton.keypoints_to_table(t, kp)
    table.loc[5, "time_s"] = 0.0
    with pytest.raises(InputError, match="increase"):
        compute_gait(table)
    with pytest.raises(MetricsError, match="frames"):
        compute_gait(skeleton.keypoints_to_table(t[:5], kp[:5]))


def test_c3d_in_metres_and_millimetres_agree(walk: tuple, tmp_path: Path) -> None:
    time_s, kp, _ = walk
    events = skeleton.events_table([(1.0, "left", "heel_strike")])
    write_c3d(tmp_path / "m.c3d", time_s, kp, events, units="m")
    write_c3d(tmp_path / "mm.c3d", time_s, kp, events, units="mm")
    # Our own export carries gaitlab's keypoint names: map them back one to one.
    mapping = {k: [[k]] for k in skeleton.KEYPOINTS}
    a, _ = metrics_from_c3d(tmp_path / "m.c3d", mapping=mapping)
    b, _ = metrics_from_c3d(tmp_path / "mm.c3d", mapping=mapping)
    # C3D stores float32: metres and millimetres round apart by ~1e-7 m, which is up to ~1e-4°
    # on the short arm segments.
    angles = [c for c in a.cycles.columns if c.endswith("_deg")]
    pd.testing.assert_frame_equal(
        a.cycles.drop(columns=angles), b.cycles.drop(columns=angles), atol=1e-5
    )
    pd.testing.assert_frame_equal(a.cycles[angles], b.cycles[angles], atol=1e-4)
    direct = compute_gait(skeleton.keypoints_to_table(time_s, kp))
    np.testing.assert_allclose(
        a.cycles.step_length_m.to_numpy(), direct.cycles.step_length_m.to_numpy(), atol=1e-5
    )


def test_c3d_without_markers(tmp_path: Path, walk: tuple) -> None:
    time_s, kp, _ = walk
    # gaitlab's own export is a known set: without its pelvis and hips it cannot be mapped
    kp = kp.copy()
    kp[:, [skeleton.KEYPOINT_INDEX[k] for k in ("pelvis", "l_hip", "r_hip")]] = np.nan
    write_c3d(tmp_path / "k.c3d", time_s, kp, None)
    with pytest.raises(MotionFileError, match=r"missing pelvis, .*found markers: l_ankle, l_elbow"):
        metrics_from_c3d(tmp_path / "k.c3d")


def test_cli_on_truth_folder_and_c3d(walk: tuple, tmp_path: Path) -> None:
    time_s, kp, _ = walk
    truth = tmp_path / "s.truth"
    truth.mkdir()
    skeleton.keypoints_to_table(time_s, kp).to_csv(truth / "trajectories_walker.csv", index=False)
    runner = CliRunner()
    res = runner.invoke(app, ["metrics", str(truth), "--out", str(tmp_path / "m")])
    assert res.exit_code == 0, res.output
    assert "valid cycles" in res.output
    assert (tmp_path / "m" / "summary.json").is_file()
    out = tmp_path / "c3d"
    res = runner.invoke(
        app,
        [
            "metrics",
            str(DATA / "gaitalytics_test_small.c3d"),
            "--out",
            str(out),
            "--export-c3d",
            str(tmp_path / "back.c3d"),
        ],
    )
    assert res.exit_code == 0, res.output
    events = pd.read_csv(out / "events.csv")
    assert events.time_s.min() > 2.4  # the file's own time base (starts at 2.48 s)
    from gaitlab.mocap.c3d import read_c3d

    back = read_c3d(tmp_path / "back.c3d")
    assert len(back.events) == len(events)


def test_cli_errors(tmp_path: Path, walk: tuple) -> None:
    from gaitlab.cli import main

    bad = tmp_path / "walk.c3d"
    bad.write_text("not a c3d\n")
    assert main(["metrics", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()
    assert main(["metrics", str(tmp_path / "absent.csv")]) == 2
    time_s, kp, _ = walk
    short = time_s < 2.4
    csv = tmp_path / "short.csv"
    skeleton.keypoints_to_table(time_s[short], kp[short]).to_csv(csv, index=False)
    assert main(["metrics", str(csv), "--out", str(tmp_path / "p")]) == 2
    summary = json.loads((tmp_path / "p" / "summary.json").read_text())
    assert summary["status"] == "insufficient cycles"


def test_y_up_lab_frame(walk: tuple) -> None:
    # A lab whose vertical is +y, the walk along −z: the walker frame rotated by
    # (x, y, z) → (−y, z, −x), a proper rotation; every cycle value comes back the same.
    time_s, kp, _ = walk
    rot = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    assert np.linalg.det(rot) == pytest.approx(1.0)
    rotated = kp @ rot.T
    a = compute_gait(skeleton.keypoints_to_table(time_s, kp))
    b = compute_gait(skeleton.keypoints_to_table(time_s, rotated))
    assert b.summary["frame"]["vertical"] == "+y"
    assert b.summary["frame"]["progression"] == "-z"
    pd.testing.assert_frame_equal(a.cycles, b.cycles, atol=1e-6)


def test_legs_alone_give_the_same_gait(walk: tuple) -> None:
    """The gait camera alone (pelvis, hips and upper body never seen): the knees' averaged
    midpoint stands in for the pelvis, and cadence, stance and step width stay right."""
    time_s, kp, _ = walk
    full = compute_gait(skeleton.keypoints_to_table(time_s, kp), source="full")
    legs = kp.copy()
    upper = [KP[k] for k in skeleton.CAMERA_KEYPOINTS["posture_camera"]]
    legs[:, upper] = np.nan
    alone = compute_gait(skeleton.keypoints_to_table(time_s, legs), source="legs")
    assert any(w.startswith("legs only:") for w in alone.warnings)
    a, f = alone.cycles[alone.cycles["valid"]], full.cycles[full.cycles["valid"]]
    assert len(a) >= len(f) - 2
    for name, tol in (("cadence_steps_per_min", 1.0), ("stance_pct", 2.0),
                      ("step_width_m", 0.015), ("step_length_m", 0.015)):
        assert a[name].mean() == pytest.approx(f[name].mean(), abs=tol), name
    assert alone.cycles["hip_rom_deg"].isna().all()  # no hips, no hip angle
    with pytest.raises(MetricsError, match="cannot find the vertical"):
        nothing = legs.copy()
        nothing[:, [KP["l_knee"], KP["r_knee"]]] = np.nan
        compute_gait(skeleton.keypoints_to_table(time_s, nothing), source="feet")


def test_a_pelvis_seen_in_part_of_the_walk_is_stood_in_for_the_events_only(walk: tuple) -> None:
    """A short subject's pelvis and hips, between the two cameras' views, seen in 60 % of the
    frames: the events rest on the legs for the whole walk and every cycle stays valid; the
    trunk's angles come from the pelvis where it is seen, never from the stand-in."""
    time_s, kp, _ = walk
    full = compute_gait(skeleton.keypoints_to_table(time_s, kp), source="full")
    part = kp.copy()
    unseen = (np.arange(len(time_s)) % 50) >= 30  # 39 % of the frames, in stretches of 0.7 s
    part[np.ix_(unseen, [KP["pelvis"], KP["l_hip"], KP["r_hip"]])] = np.nan
    result = compute_gait(skeleton.keypoints_to_table(time_s, part), source="part")
    assert any(w.startswith("legs only: the pelvis is missing, or more than 20 cm off its place "
                            "over the knees, in 39 % of the frames")
               for w in result.warnings)
    c, f = result.cycles, full.cycles
    assert c["valid"].sum() >= f["valid"].sum() - 1
    v = c[c["valid"]]
    assert v["cadence_steps_per_min"].mean() == pytest.approx(
        f.loc[f["valid"], "cadence_steps_per_min"].mean(), rel=0.01)
    # every cycle spans an unseen stretch: no trunk angle, and the reason says so
    trunk = "trunk_inclination_sagittal_deg"
    assert v[trunk].isna().all()
    assert v["unmeasured"].str.contains(f"{trunk}: missing data", regex=False).all()
    # where the pelvis is seen throughout a cycle, its trunk angle is the true one
    seen = kp.copy()
    seen[:, [KP["l_hip"], KP["r_hip"]]] = np.nan
    seen[: len(time_s) // 3, KP["pelvis"]] = np.nan  # 33 %: stood in for the events
    third = compute_gait(skeleton.keypoints_to_table(time_s, seen), source="third")
    late = third.cycles[third.cycles["valid"] & (third.cycles["start_s"] > time_s[-1] / 2)]
    ref = f[f["valid"] & (f["start_s"] > time_s[-1] / 2)]
    assert len(late) >= 3 and late[trunk].notna().all()
    assert late[trunk].mean() == pytest.approx(ref[trunk].mean(), abs=0.5)


def test_cli_metrics_of_a_session_use_its_heel_strike_correction(
    walk: tuple, tmp_path: Path
) -> None:
    """Re-running the metrics on analyze's trajectories gives analyze's heel strikes."""
    time_s, kp, _ = walk
    session = tmp_path / "s.gaitlab"
    session.mkdir()
    skeleton.keypoints_to_table(time_s, kp).to_csv(session / "trajectories.csv", index=False)
    (session / "run.json").write_text(json.dumps({"hs_correction": "zeni_lead"}))
    runner = CliRunner()
    strikes = {}
    for name, extra in (("default", []), ("zeni_lead", ["--hs-correction", "zeni_lead"]),
                        ("heel_landing", ["--hs-correction", "heel_landing"])):
        res = runner.invoke(app, ["metrics", str(session), "-o", str(tmp_path / name), *extra])
        assert res.exit_code == 0, res.output
        events = pd.read_csv(tmp_path / name / "events.csv")
        strikes[name] = events[events["kind"] == "heel_strike"]["time_s"].to_numpy()
    assert np.array_equal(strikes["default"], strikes["zeni_lead"])
    assert not np.array_equal(strikes["default"], strikes["heel_landing"])
    res = runner.invoke(app, ["metrics", str(session), "--hs-correction", "late"])
    assert res.exit_code != 0 and "hs_correction must be one of" in res.output


def test_a_pelvis_estimate_that_jumps_off_its_knees_counts_as_unseen(walk: tuple) -> None:
    """A pose estimate of a pelvis the cameras barely see (a short subject's, between the views)
    jumps by decimetres: a pelvis 20–50 cm off its place over the knees in 40 % of the frames
    turned every cycle into "turning" and the whole walk into "lab data" (0 valid cycles of a
    healthy 1.55 m subject). It now counts as unseen: the legs stand in for the events, the
    cycles are valid, and no trunk angle rests on the jumping pelvis."""
    time_s, kp, _ = walk
    full = compute_gait(skeleton.keypoints_to_table(time_s, kp), source="full")
    jumpy = kp.copy()
    rng = np.random.default_rng(3)
    off = rng.random(len(time_s)) < 0.4
    jump = rng.choice([-1, 1], off.sum()) * rng.uniform(0.25, 0.5, off.sum())
    jumpy[off, KP["pelvis"], 0] += jump
    result = compute_gait(skeleton.keypoints_to_table(time_s, jumpy), source="jumpy")
    assert any("more than 20 cm off its place over the knees" in w for w in result.warnings)
    c, f = result.cycles, full.cycles
    assert c["valid"].sum() >= f["valid"].sum() - 1
    assert c.loc[c["valid"], "stride_time_s"].mean() == pytest.approx(
        f.loc[f["valid"], "stride_time_s"].mean(), rel=0.01)
    assert c.loc[c["valid"], "trunk_inclination_sagittal_deg"].isna().all()
    # a pelvis in its place, as a walk moves it, changes nothing
    assert not any(w.startswith("legs only") for w in full.warnings)

