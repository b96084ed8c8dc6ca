"""`gaitlab agreement`: a simulator truth, a lab's C3D, a walkway and a Smart Walker Database trial
as references; the alignment, the cycle matching, the statistics and the study's outputs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gaitlab import skeleton
from gaitlab.agreement.study import PairSpec, run_study
from gaitlab.cli import main
from gaitlab.gait import compute_gait
from gaitlab.simulate import Scenario, generate_motion
from gaitlab.simulate.truth import write_truth_tables

RATE_HZ = 30.0
ORIGIN_NS = 1_700_000_000_000_000_000


def _truth(folder: Path, *, seed: int = 3, duration_s: float = 24.0, **scenario: object) -> Path:
    """A simulator truth folder (no bag rendered): the walk's keypoints, events and cycles."""
    motion = generate_motion(Scenario(seed=seed, duration_s=duration_s, **scenario))  # type: ignore[arg-type]
    t = np.arange(0.0, motion.duration_s, 1.0 / RATE_HZ)
    folder.mkdir(parents=True)
    skeleton.keypoints_to_table(t, motion.sample(t)).to_csv(
        folder / "trajectories_walker.csv", index=False, float_format="%.6f")
    write_truth_tables(folder, events=motion.events, cycles=motion.cycles)
    (folder / "scenario.json").write_text(json.dumps({"seed": seed, "start_stamp_ns": ORIGIN_NS}))
    return folder


def _session(truth: Path, folder: Path, *, noise_m: float = 0.005, seed: int = 0) -> Path:
    """A gaitlab output folder measured from the truth's keypoints with noise (a stand-in for
    ``analyze``: the metrics engine on walker-frame trajectories, with a run.json)."""
    table = pd.read_csv(truth / "trajectories_walker.csv")
    t, kp, _ = skeleton.table_to_keypoints(table)
    kp = skeleton.pad_pose_keypoints(kp[:, : skeleton.N_POSE_KEYPOINTS])
    kp = kp + np.random.default_rng(seed).normal(0, noise_m, kp.shape)
    measured = skeleton.keypoints_to_table(t, kp)
    result = compute_gait(measured)
    result.write(folder)
    measured.to_csv(folder / "trajectories.csv", index=False, float_format="%.6f")
    (folder / "run.json").write_text(json.dumps({"time_origin_ns": ORIGIN_NS}))
    return folder


@pytest.fixture(scope="module")
def walk(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(session folder, truth folder) of one simulated 24 s walk."""
    root = tmp_path_factory.mktemp("agreement")
    truth = _truth(root / "walk.truth")
    return _session(truth, root / "walk.gaitlab"), truth


def _row(study: object, name: str, side: str = "both", level: str = "cycle") -> pd.Series:
    table = study.parameters  # type: ignore[attr-defined]
    hit = table[(table.parameter == name) & (table.side == side) & (table.level == level)]
    assert len(hit) == 1, (name, side, level)
    return hit.iloc[0]


def test_a_session_against_itself_agrees_perfectly(walk: tuple[Path, Path], tmp_path: Path) -> None:
    session, _ = walk
    copy = tmp_path / "copy"
    shutil.copytree(session, copy)
    study = run_study([PairSpec("self", session, copy)])
    pair = study.pairs[0]
    assert pair.offset.method == "clocks" and pair.offset.offset_s == 0.0
    assert len(pair.matched) == len(pd.read_csv(session / "cycles.csv").query("valid"))
    for name in ("step_length_m", "stance_pct", "cadence_steps_per_min", "knee_rom_deg"):
        r = _row(study, name)
        assert r.bias == pytest.approx(0.0, abs=1e-12) and r.sd == pytest.approx(0.0, abs=1e-12)
        assert r.icc2_1 == pytest.approx(1.0) and r.icc3_1 == pytest.approx(1.0)
    knee = study.curves[study.curves.variable == "knee_flexion_deg"]
    assert (knee.mean_cmc > 0.999).all() and (knee.rmse_deg_median < 1e-9).all()
    assert pair.frame_fit is not None and pair.frame_fit.model == "same frame"
    assert (study.keypoints.mean_mm < 1e-6).all() and (study.keypoints.pck75_pct == 100).all()


def test_an_injected_bias_and_noise_are_recovered_within_their_intervals(
    walk: tuple[Path, Path], tmp_path: Path
) -> None:
    session, _ = walk
    biased = tmp_path / "biased"
    shutil.copytree(session, biased)
    cycles = pd.read_csv(biased / "cycles.csv")
    valid = cycles["valid"].to_numpy(dtype=bool)
    noise = np.random.default_rng(7).normal(0, 1, valid.sum())
    noise = (noise - noise.mean()) / noise.std(ddof=1) * 0.01  # exactly mean 0, SD 10 mm
    cycles.loc[valid, "step_length_m"] += 0.03 + noise
    cycles["knee_rom_deg"] -= 4.0
    cycles.to_csv(biased / "cycles.csv", index=False)
    study = run_study([PairSpec("biased", biased, session)])
    step = _row(study, "step_length_m")
    assert step.n == valid.sum()
    assert step.bias == pytest.approx(0.03, abs=1e-6)
    assert step.sd == pytest.approx(0.01, abs=1e-6)
    assert step.bias_ci_low < 0.03 < step.bias_ci_high
    assert step.loa_low == pytest.approx(0.03 - 1.96 * 0.01, abs=1e-4)
    knee = _row(study, "knee_rom_deg", side="left")
    assert knee.bias == pytest.approx(-4.0, abs=1e-9)
    # a constant offset: consistency untouched, absolute agreement lowered
    assert knee.icc3_1 == pytest.approx(1.0) and knee.icc2_1 < 0.99


def test_a_clock_offset_is_found_from_the_events_and_the_ankles(
    walk: tuple[Path, Path], tmp_path: Path
) -> None:
    session, truth = walk
    shifted = tmp_path / "shifted.truth"
    shutil.copytree(truth, shifted)
    offset = 2.345
    for name in ("events.csv", "trajectories_walker.csv"):
        table = pd.read_csv(shifted / name)
        table["time_s"] += offset
        table.to_csv(shifted / name, index=False)
    cycles = pd.read_csv(shifted / "cycles.csv")
    cycles[["start_s", "end_s", "toe_off_s"]] += offset
    cycles.to_csv(shifted / "cycles.csv", index=False)
    (shifted / "scenario.json").write_text("{}")  # no clock origin: the offset must be found
    study = run_study([PairSpec("shifted", session, shifted)])
    found = study.pairs[0].offset
    assert found.method == "events+keypoints"
    assert found.offset_s == pytest.approx(offset, abs=max(3 * found.uncertainty_s, 0.004))
    assert found.uncertainty_s < 0.01
    assert found.runner_up_score_ratio < 0.9 and not found.warnings
    # the session is the truth's keypoints with 5 mm noise: every keypoint within ~9 mm
    assert study.keypoints.set_index("keypoint").loc["l_ankle", "mean_mm"] < 10
    # a wrong given offset matches no event and says so
    # a given offset a whole number of strides off matches events too: only the search tells
    stride = float(pd.read_csv(truth / "cycles.csv")["stride_time_s"].median())
    wrong = run_study([PairSpec("wrong", session, shifted, offset_s=offset - 2 * stride)])
    given = wrong.pairs[0].offset
    assert given.method == "given" and given.offset_s == pytest.approx(offset - 2 * stride)
    assert given.disagrees and given.found_offset_s == pytest.approx(offset, abs=0.01)
    assert given.n_events_matched > 20  # the events alone would not have said it
    from gaitlab.agreement.output import write_study

    write_study(wrong, tmp_path / "wrong", language="es", pdf=False)
    html = (tmp_path / "wrong" / "report.html").read_text()
    assert "Los eventos de la marcha dan un desfase de +2345 ms" in html


def test_keypoint_errors_are_the_accuracy_modules(walk: tuple[Path, Path]) -> None:
    from gaitlab.evaluation.accuracy import align_to_truth, track_errors

    session, truth = walk
    study = run_study([PairSpec("walk", session, truth)])
    est, gt = align_to_truth(pd.read_csv(session / "trajectories.csv"),
                             pd.read_csv(truth / "trajectories_walker.csv"), shift_s=0.0)
    theirs = track_errors(est, gt)["per_keypoint_mm"]
    ours = study.keypoints.set_index("keypoint")["mean_mm"]
    for name in ("pelvis", "l_knee", "r_ankle", "neck"):
        assert ours[name] == pytest.approx(theirs[name], rel=1e-6)


def test_the_truths_own_events_give_perfect_timing_agreement(
    walk: tuple[Path, Path], tmp_path: Path
) -> None:
    """The metrics engine on the true keypoints with the true events, against the truth: the
    same strides, so every timing figure agrees exactly and the steps within millimetres."""
    _, truth = walk
    session = tmp_path / "engine-on-truth"
    table = pd.read_csv(truth / "trajectories_walker.csv")
    compute_gait(table, labelled_events=pd.read_csv(truth / "events.csv")).write(session)
    (session / "run.json").write_text(json.dumps({"time_origin_ns": ORIGIN_NS}))
    study = run_study([PairSpec("engine", session, truth)])
    assert study.pairs[0].offset.offset_s == 0.0
    for name in ("stride_time_s", "step_time_s", "cadence_steps_per_min", "stance_pct"):
        r = _row(study, name)
        assert abs(r.bias) < 1e-4 and r.sd < 1e-4, name  # the CSVs' 6 digits
    assert abs(_row(study, "step_length_m").bias) < 0.005
    assert _row(study, "knee_rom_deg").mae < 0.5


@pytest.mark.parametrize("name", ["gaitalytics_test_small", "btkdata_FunctionalWalk",
                                  "kineticstoolkit_walk"])
def test_a_labs_c3d_against_its_own_labelled_events_and_plugin_gait_angles(
    test_data: Path, tmp_path: Path, name: str
) -> None:
    """`gaitlab metrics` with the detector's events against the file's labelled events and
    Vicon's own Plug-in Gait angles (real data)."""
    c3d = test_data / "c3d" / f"{name}.c3d"
    measured = tmp_path / "detected.metrics"
    assert main(["metrics", str(c3d), "--events", "detect", "--min-cycles", "1",
                 "--out", str(measured)]) == 0
    out = tmp_path / "agreement"
    assert main(["agreement", str(measured), "--reference", str(c3d), "--out", str(out),
                 "--no-pdf"]) == 0
    record = json.loads((out / "agreement.json").read_text())
    pair = record["pairs"][0]
    assert pair["reference"]["kind"] == "motion_capture"
    assert abs(pair["clock_offset"]["offset_s"]) < 0.02  # one file, one clock
    assert pair["matched_cycles"]["left"] >= 1 and pair["matched_cycles"]["right"] >= 1
    table = pd.read_csv(out / "agreement.csv")
    assert pair["reference"]["angles_source"] == "stored outputs"  # Vicon's own, not gaitlab's
    knee = table[(table.parameter == "knee_rom_deg") & (table.side == "both")
                 & (table.level == "cycle")].iloc[0]
    assert abs(knee.bias) < 2.0  # gaitlab's Plug-in Gait against Vicon's, cycles cut by others
    stance = table[(table.parameter == "stance_pct") & (table.side == "both")
                   & (table.level == "cycle")].iloc[0]
    assert abs(stance.bias) < 3.0


def _walkway_export(truth: Path, path: Path) -> None:
    """A GAITRite-like export of the truth's footfalls: its own column names, cm, L/R."""
    events = pd.read_csv(truth / "events.csv")
    cycles = pd.read_csv(truth / "cycles.csv")
    rows = []
    for side, letter in (("left", "L"), ("right", "R")):
        hs = events[(events.side == side) & (events.kind == "heel_strike")].time_s.to_numpy()
        to = events[(events.side == side) & (events.kind == "toe_off")].time_s.to_numpy()
        for t in hs:
            after = to[to > t]
            if not after.size:
                continue
            ending = cycles[(cycles.side == side) & (np.abs(cycles.end_s - t) < 1e-6)]
            step = float(ending.step_length_m.iloc[0]) * 100 if len(ending) else np.nan
            rows.append({"Foot": letter, "First Contact (sec.)": t,
                         "Last Contact (sec.)": float(after[0]), "Step Length (cm.)": step})
    pd.DataFrame(rows).sort_values("First Contact (sec.)").to_csv(path, index=False)


def test_a_walkway_export_in_its_own_layout(walk: tuple[Path, Path], tmp_path: Path) -> None:
    session, truth = walk
    export = tmp_path / "walkway.csv"
    _walkway_export(truth, export)
    mapping = tmp_path / "gaitrite.toml"
    mapping.write_text(
        '[columns]\nside = "Foot"\nheel_strike_s = "First Contact (sec.)"\n'
        'toe_off_s = "Last Contact (sec.)"\nstep_length_m = "Step Length (cm.)"\n'
        '[scale]\nstep_length_m = 0.01\n[sides]\nleft = "L"\nright = "R"\n'
    )
    study = run_study([PairSpec("walkway", session, export, walkway_columns=mapping)])
    pair = study.pairs[0]
    assert pair.reference.kind == "walkway"
    assert abs(pair.offset.offset_s) < 0.03
    truth_cycles = pd.read_csv(truth / "cycles.csv")
    assert len(pair.matched) >= 0.8 * len(truth_cycles)
    # the walkway's stance and steps are the truth's: the session's error shows
    assert abs(_row(study, "stance_pct").bias) < 3.0
    assert abs(_row(study, "step_length_m").bias) < 0.02
    assert "knee_rom_deg" not in set(study.parameters.parameter)  # a walkway has no knee
    # without the mapping its columns are not found: one line naming them
    assert main(["agreement", str(session), "--reference", str(export), "--out",
                 str(tmp_path / "x"), "--no-pdf"]) == 2


def test_a_smart_walker_database_trial_as_reference(tmp_path: Path) -> None:
    from gaitlab.bags.swdb import write_swdb_trial
    from gaitlab.calibration import default_rig

    rig = default_rig()
    motion = generate_motion(Scenario(seed=5, duration_s=12.0))
    t = np.arange(0.0, motion.duration_s, 1.0 / RATE_HZ)
    walker = motion.sample(t)[:, : skeleton.N_POSE_KEYPOINTS]
    posture = rig.posture.from_walker(walker)
    blank = np.zeros((480, 640), np.uint16)
    stamps = ORIGIN_NS + (t * 1e9).astype(np.int64)
    raw = write_swdb_trial(tmp_path / "swdb", rig=rig, time_ns=stamps,
                           posture_depth_mm=[blank] * len(t), gait_depth_mm=[blank] * len(t),
                           skeleton_posture_m=posture)
    session = tmp_path / "session"
    session.mkdir()
    table = skeleton.keypoints_to_table(t, skeleton.pad_pose_keypoints(walker))
    compute_gait(table).write(session)
    table.to_csv(session / "trajectories.csv", index=False)
    (session / "run.json").write_text(json.dumps({"time_origin_ns": ORIGIN_NS}))
    study = run_study([PairSpec("swdb", session, raw)])
    pair = study.pairs[0]
    assert pair.reference.kind == "smart_walker_database"
    assert pair.reference.events_source == "detected"  # Xsens files carry no events: said
    assert any("detected by gaitlab" in w for w in pair.warnings)
    assert abs(pair.offset.offset_s) < 0.005
    assert pair.frame_fit is not None and pair.frame_fit.model == "same frame"
    assert study.keypoints.mean_mm.max() < 1.0  # the same skeleton, through the camera frame
    assert abs(_row(study, "knee_rom_deg").bias) < 0.1


@pytest.mark.slow
def test_a_study_from_a_pairs_file_with_a_broken_pair(
    walk: tuple[Path, Path], tmp_path: Path
) -> None:
    session, truth = walk
    second_truth = _truth(tmp_path / "b.truth", seed=9, duration_s=16.0,
                          impairments={"stiff_knee": 0.6})
    _session(second_truth, tmp_path / "b.gaitlab", seed=2)
    pairs = tmp_path / "pairs.csv"
    pairs.write_text(
        "name,session,reference,offset_s\n"
        f"A,{session},{truth},\n"
        f"B,b.gaitlab,b.truth,\n"
        "C,missing.gaitlab,b.truth,\n"
    )
    out = tmp_path / "study"
    assert main(["agreement", str(pairs), "--out", str(out), "--language", "pt"]) == 0
    record = json.loads((out / "agreement.json").read_text())
    assert [p["name"] for p in record["pairs"]] == ["A", "B"]
    assert record["failed"][0]["name"] == "C" and "does not exist" in record["failed"][0]["reason"]
    table = pd.read_csv(out / "agreement.csv")
    session_level = table[(table.level == "session") & (table.parameter == "knee_rom_deg")
                          & (table.side == "right")]
    assert int(session_level.n.iloc[0]) == 2
    matched = pd.read_csv(out / "matched_cycles.csv")
    assert set(matched.pair) == {"A", "B"}
    html = (out / "report.html").read_text()
    assert 'lang="pt"' in html and "Concordância" in html
    import pypdfium2 as pdfium

    pdf = pdfium.PdfDocument(str(out / "report.pdf"))
    text = "".join(pdf[i].get_textpage().get_text_range() for i in range(len(pdf)))
    assert "Bland" in text and "ICC(2,1)" in text
    # the output exists: refused without --overwrite, replaced with it
    assert main(["agreement", str(pairs), "--out", str(out), "--no-pdf"]) == 2
    assert main(["agreement", str(pairs), "--out", str(out), "--no-pdf", "--overwrite"]) == 0


def test_bad_input_is_one_line_naming_what_was_expected(
    walk: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    session, truth = walk
    cases = [
        ([str(session), "--out", str(tmp_path / "o")], "--reference"),
        ([str(session), "--reference", str(tmp_path / "none.c3d"), "--out", str(tmp_path / "o")],
         "does not exist"),
        ([str(session), "--reference", str(session / "summary.json"), "--out",
          str(tmp_path / "o")], "expected a gaitlab output folder"),
    ]
    bad_pairs = tmp_path / "bad.csv"
    bad_pairs.write_text("session,offset_s\nx,1\n")
    cases.append(([str(bad_pairs), "--out", str(tmp_path / "o")], "lacks the column(s) reference"))
    offsets = tmp_path / "offsets.csv"
    offsets.write_text(f"session,reference,offset_s\n{session},{truth},soon\n")
    cases.append(([str(offsets), "--out", str(tmp_path / "o")], "is not a number"))
    for args, words in cases:
        capsys.readouterr()
        assert main(["agreement", *args]) == 2, args
        err = capsys.readouterr().err.strip()
        assert err.startswith("error:") and words in err and "\n" not in err, err
        assert "Traceback" not in err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_the_study_example_runs(tmp_path: Path, tiny_models: Path) -> None:
    """examples/agreement_study.py end to end; tiny untrained models give no gait cycles, so
    every pair is refused with its reason (the study itself is tested above)."""
    import subprocess
    import sys

    example = Path(__file__).resolve().parents[2] / "examples" / "agreement_study.py"
    proc = subprocess.run(
        [sys.executable, str(example), str(tmp_path), "--sessions", "1", "--seconds", "1.5",
         "--model-dir", str(tiny_models), "--no-pdf"],
        check=True, capture_output=True, text=True, timeout=600,
    )
    assert "no pair could be compared" in proc.stdout
    assert (tmp_path / "pairs.csv").read_text().splitlines() == [
        "name,session,reference", "s9800,sessions/s9800,recordings/s9800.truth"]
    assert (tmp_path / "recordings" / "s9800.truth" / "scenario.json").is_file()


def test_more_bad_input_is_one_line(
    walk: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    session, truth = walk
    broken_events = tmp_path / "events"
    shutil.copytree(session, broken_events)
    events = pd.read_csv(broken_events / "events.csv").astype({"time_s": object})
    events.loc[3, "time_s"] = "soon"
    events.to_csv(broken_events / "events.csv", index=False)
    letters = tmp_path / "letters"
    shutil.copytree(session, letters)
    cycles = pd.read_csv(letters / "cycles.csv")
    cycles["side"] = cycles["side"].str[0].str.upper()
    cycles.to_csv(letters / "cycles.csv", index=False)
    export = tmp_path / "walkway_cm.csv"
    _walkway_export(truth, export)
    unscaled = tmp_path / "unscaled.toml"
    unscaled.write_text('[columns]\nside = "Foot"\nheel_strike_s = "First Contact (sec.)"\n'
                        'toe_off_s = "Last Contact (sec.)"\nstep_length_m = "Step Length (cm.)"\n'
                        '[sides]\nleft = "L"\nright = "R"\n')
    listed = tmp_path / "list.json"
    listed.write_text("[1, 2]")
    restarting = tmp_path / "passes.csv"
    table = pd.read_csv(export)
    half = len(table) // 2
    table.loc[half:, ["First Contact (sec.)", "Last Contact (sec.)"]] -= 10.0
    table.to_csv(restarting, index=False)
    scaled = tmp_path / "scaled.toml"
    scaled.write_text(unscaled.read_text() + "[scale]\nstep_length_m = 0.01\n")
    cases = [
        (broken_events, truth, None, "time_s 'soon' in row 4 is not a number"),
        (letters, truth, None, "side 'R' in row 1 is not one of left, right"),
        (session, export, unscaled, "is no step_length_m in metres"),
        (session, export, listed, "expected the tables columns, scale and sides"),
        (session, restarting, scaled, "goes back in time"),
    ]
    for ses, ref, columns, words in cases:
        capsys.readouterr()
        args = ["agreement", str(ses), "--reference", str(ref), "--out", str(tmp_path / "o"),
                "--no-pdf"]
        if columns is not None:
            args += ["--walkway-columns", str(columns)]
        assert main(args) == 2, words
        err = capsys.readouterr().err.strip()
        assert err.startswith("error:") and words in err and "\n" not in err, err


def test_mirrored_side_labels_and_self_detected_events_are_warned_about(
    walk: tuple[Path, Path], tmp_path: Path
) -> None:
    session, truth = walk
    mirrored = tmp_path / "mirrored.truth"
    shutil.copytree(truth, mirrored)
    for name in ("events.csv", "cycles.csv"):
        table = pd.read_csv(mirrored / name)
        table["side"] = table["side"].map({"left": "right", "right": "left"})
        table.to_csv(mirrored / name, index=False)
    (mirrored / "scenario.json").write_text("{}")
    offset = run_study([PairSpec("mirrored", session, mirrored)]).pairs[0].offset
    assert offset.sides_swapped
    assert any("left and right look exchanged" in w for w in offset.warnings)
    plain = run_study([PairSpec("plain", session, truth)]).pairs[0].offset
    assert not plain.sides_swapped


def test_a_sessions_unmeasured_angles_stay_out_of_the_curves(
    walk: tuple[Path, Path], tmp_path: Path
) -> None:
    session, truth = walk
    partly = tmp_path / "partly"
    shutil.copytree(session, partly)
    cycles = pd.read_csv(partly / "cycles.csv")
    left = cycles.index[cycles["side"] == "left"][:4]
    cycles["unmeasured"] = cycles["unmeasured"].astype(object)
    cycles.loc[left, "unmeasured"] = "knee_flexion_deg: missing data (60 % of frames)"
    cycles.to_csv(partly / "cycles.csv", index=False)
    full = run_study([PairSpec("full", session, truth)]).curves.set_index(["variable", "side"])
    part = run_study([PairSpec("part", partly, truth)]).curves.set_index(["variable", "side"])
    knee = ("knee_flexion_deg", "left")
    assert part.loc[knee, "n_cycles"] == full.loc[knee, "n_cycles"] - 4
    thigh = ("thigh_inclination_deg", "left")
    assert part.loc[thigh, "n_cycles"] == full.loc[thigh, "n_cycles"]


def test_a_c3ds_stored_plugin_gait_outputs_are_the_references_angles(test_data: Path) -> None:
    """Each reference cycle's knee curve and range are the file's own LKneeAngles / RKneeAngles
    over the cycle, time-normalised (not gaitlab's model of the same markers)."""
    from gaitlab.agreement.measurements import read_measurement
    from gaitlab.mocap.c3d import read_c3d

    path = test_data / "c3d" / "btkdata_FunctionalWalk.c3d"
    ref = read_measurement(path)
    trial = read_c3d(path)
    assert ref.angles_source == "stored outputs"
    for side, letter in (("left", "L"), ("right", "R")):
        stored = trial.angles[f"{letter}KneeAngles"][:, 0]
        cycles = ref.cycles[ref.cycles["side"] == side]
        curves = ref.cycle_curves["knee_flexion_deg"][side]
        assert len(curves) == len(cycles) >= 1
        for k, (_, c) in enumerate(cycles.iterrows()):
            inside = (trial.time_s >= c.start_s) & (trial.time_s <= c.end_s)
            assert curves[k][0] == pytest.approx(np.interp(c.start_s, trial.time_s, stored),
                                                 abs=1e-9)
            assert c.knee_rom_deg == pytest.approx(np.ptp(stored[inside]), abs=0.5)


@pytest.mark.slow
def test_writing_a_study_never_replaces_a_folder_gaitlab_did_not_write(
    walk: tuple[Path, Path], tmp_path: Path
) -> None:
    """The library call refuses as the command does: a folder of the user's, even with
    ``overwrite``, an existing output without it, and an input's own folder."""
    from gaitlab.agreement.output import write_study
    from gaitlab.errors import OutputError

    session, truth = walk
    study = run_study([PairSpec("walk", session, truth)])
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("the patient's notes")
    with pytest.raises(OutputError):
        write_study(study, mine, overwrite=True, pdf=False)
    assert (mine / "notes.txt").read_text() == "the patient's notes"
    out = tmp_path / "study"
    write_study(study, out, pdf=False)
    with pytest.raises(OutputError, match="exists"):
        write_study(study, out, pdf=False)
    write_study(study, out, overwrite=True, pdf=False)  # its own output: replaced
    with pytest.raises(OutputError):
        write_study(study, session, overwrite=True, pdf=False)
    assert (session / "cycles.csv").is_file()

