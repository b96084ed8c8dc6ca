"""Lab files as clinics use them: the file's own events, one cycle per side, a visit's trials.

On the vendored real C3D files (tests/data/c3d, tests/data/mocap) and trials cropped from them.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from gaitlab.cli import app, main
from gaitlab.errors import InputError
from gaitlab.gait import metrics_from_c3d
from gaitlab.gait.lab_events import choose_events, events_check
from gaitlab.gait.motion import read_motion
from gaitlab.gait.trials import metrics_from_trials
from gaitlab.mocap.c3d import read_c3d, write_c3d

HERE = Path(__file__).resolve().parents[1]
C3D = HERE / "data" / "c3d"
MOCAP = HERE / "data" / "mocap"
KTK = C3D / "kineticstoolkit_walk.c3d"
QUALISYS = MOCAP / "c3d_qualisys_cgm24_gait1_with_events.c3d"
LABELLED = [
    C3D / "kineticstoolkit_walk.c3d",
    C3D / "gaitalytics_test_small.c3d",
    C3D / "btkdata_FunctionalWalk.c3d",
    QUALISYS,
    MOCAP / "c3d_pig_lowerbody_noHEE_c3dorg_2198928.c3d",
]


@pytest.fixture(autouse=True)
def _quiet() -> None:
    logging.disable(logging.WARNING)
    yield
    logging.disable(logging.NOTSET)


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err, err
    return err


def _crop(src: Path, dst: Path, start_s: float, end_s: float) -> None:
    """A trial cut from a real file: its keypoints and the labels inside, on its time base."""
    m = read_motion(src)
    sel = (m.time_s >= start_s - 1e-9) & (m.time_s <= end_s + 1e-9)
    ev = m.events[m.events.time_s.between(start_s, end_s)]
    write_c3d(dst, m.time_s[sel], m.keypoints_m[sel], ev)


@pytest.fixture(scope="module")
def visit(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Two trials of one visit: the Qualisys walk cut in two (one cycle per side each)."""
    base = tmp_path_factory.mktemp("visit")
    a, b = base / "trial1.c3d", base / "trial2.c3d"
    _crop(QUALISYS, a, 3.92, 5.75)
    _crop(QUALISYS, b, 5.50, 7.35)
    return a, b


# --- the file's own events -------------------------------------------------------------------


@pytest.mark.parametrize("path", LABELLED, ids=lambda p: p.name)
def test_auto_forms_the_cycles_from_the_files_labels(path: Path) -> None:
    result, trial = metrics_from_c3d(path)
    s = result.summary
    assert s["events_source"] == "file" and s["events_mode"] == "auto"
    # Every labelled event is used, as written (the time base is the file's).
    used = result.events.sort_values("time_s").reset_index(drop=True)
    lab = trial.events.sort_values("time_s").reset_index(drop=True)
    assert len(used) == len(lab)
    np.testing.assert_allclose(used.time_s, lab.time_s)
    assert (used.side == lab.side).all() and (used.kind == lab.kind).all()
    # Each cycle runs between two labelled strikes of its foot, its toe off between them.
    hs = set(np.round(lab.time_s[lab.kind == "heel_strike"], 6))
    to = set(np.round(lab.time_s[lab.kind == "toe_off"], 6))
    for c in result.cycles.itertuples():
        assert round(c.start_s, 6) in hs and round(c.end_s, 6) in hs
        if c.valid:
            assert c.start_s < c.toe_off_s < c.end_s and round(c.toe_off_s, 6) in to
    # The detector ran too: its agreement per side and kind.
    check = s["events_check"]
    assert check["match_window_ms"] == 150
    for side in ("left", "right"):
        for kind in ("heel_strike", "toe_off"):
            c = check[side][kind]
            assert c["n_labelled"] == int(((lab.side == side) & (lab.kind == kind)).sum())
            assert c["n_matched"] == c["n_labelled"]  # every real label is found
            assert c["median_abs_ms"] < 50
    assert any(w.startswith("events: the file's labelled") for w in s["warnings"])
    # labelled_comparison stays the detector's (not the labels against themselves).
    assert s["labelled_comparison"]["heel_strike"]["median_abs_ms"] > 0


def test_the_qualisys_labels_keep_their_absolute_time_base() -> None:
    result, trial = metrics_from_c3d(QUALISYS, events="file")
    assert trial.first_time_s == pytest.approx(3.92)
    assert result.cycles.start_s.min() == pytest.approx(4.08)  # the first labelled strike
    assert result.summary["n_cycles"]["valid_left"] + result.summary["n_cycles"]["valid_right"] == 5


def test_detect_is_todays_detector() -> None:
    result, _ = metrics_from_c3d(KTK, events="detect")
    assert result.summary["events_source"] == "detected"
    assert "events_check" not in result.summary
    assert result.detected_events is result.events


def test_unusable_labels_are_dropped_named_and_not_used(tmp_path: Path) -> None:
    import ezc3d

    path = tmp_path / "bad_events.c3d"
    _crop(C3D / "gaitalytics_test_small.c3d", path, 2.48, 5.84)
    c3d = ezc3d.c3d(str(path))
    # seconds written into the minutes slot (5.05 min = 303 s: outside the trial) …
    c3d.add_event(time=[5.05, 0.0], context="Left", label="Foot Strike")
    # … and a placeholder written 20 ms after a real left strike (3.42 s)
    c3d.add_event(time=[0.0, 3.44], context="Left", label="Foot Strike")
    c3d.write(str(path))
    result, _ = metrics_from_c3d(path, events="file")
    warnings = result.summary["warnings"]
    assert any("dropped labelled" in w and "303" in w for w in warnings), warnings
    assert any("3.440 s left out" in w and "duplicate" in w for w in warnings), warnings
    assert not np.isclose(result.events.time_s, 3.44).any()
    assert result.events.time_s.max() < 10
    assert len(result.events) == 13  # the file's 13 real labels


def test_file_refuses_a_file_without_labels(capsys: pytest.CaptureFixture[str]) -> None:
    trc = MOCAP / "trc_btk_gait.trc"
    with pytest.raises(InputError, match="has none"):
        metrics_from_c3d(trc, events="file")
    assert main(["metrics", str(trc), "--events", "file"]) == 2
    err = _one_line_error(capsys)
    assert "trc_btk_gait.trc" in err and "--events file" in err


def test_file_refuses_too_few_labels_auto_detects(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "few.c3d"
    _crop(KTK, path, 1.52, 2.5)  # 4 labels: no foot strikes twice
    assert main(["metrics", str(path), "--events", "file", "--out", str(tmp_path / "o")]) == 2
    err = _one_line_error(capsys)
    assert "few.c3d" in err and "4 usable" in err and "1 right heel strike" in err
    assert not (tmp_path / "o").exists()
    trial = read_c3d(path)
    choice = choose_events("auto", trial.events, time_s=trial.time_s, source=str(path))
    assert choice.source == "detected" and "form no complete" in choice.notes[-1]


def test_events_check_counts_per_side_and_kind() -> None:
    lab = pd.DataFrame(
        {"time_s": [1.0, 2.0, 2.5, 1.5], "side": ["left", "left", "left", "right"],
         "kind": ["heel_strike"] * 4}
    )
    det = pd.DataFrame(
        {"time_s": [1.01, 2.3, 1.48, 1.2, 2.9], "side": ["left", "left", "right", "left", "left"],
         "kind": ["heel_strike", "heel_strike", "heel_strike", "toe_off", "heel_strike"]}
    )
    c = events_check(det, lab)
    assert c["left"]["heel_strike"] == {
        # 2.9 s lies past the labelled span (+ 150 ms): not counted; 2.3 s matches neither
        "n_labelled": 3, "n_detected": 2, "n_matched": 1, "median_abs_ms": pytest.approx(10),
        "max_abs_ms": pytest.approx(10), "bias_ms": pytest.approx(10),
    }
    assert c["right"]["heel_strike"]["bias_ms"] == pytest.approx(-20)
    assert c["left"]["toe_off"]["n_labelled"] == 0 and c["left"]["toe_off"]["median_abs_ms"] is None


# --- one cycle per side ----------------------------------------------------------------------


def test_one_cycle_per_side_gives_a_summary_and_an_html_report(tmp_path: Path) -> None:
    out = tmp_path / "ktk.metrics"
    res = CliRunner().invoke(app, ["metrics", str(KTK), "--out", str(out)])
    assert res.exit_code == 0, res.output
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["single_cycle_sides"] == ["left", "right"]
    assert s["n_cycles"]["valid_left"] == s["n_cycles"]["valid_right"] == 1
    stride = s["parameters"]["stride_time_s"]
    assert stride["left"]["n"] == 1 and stride["left"]["sd"] is None
    assert stride["left"]["mean"] is not None and stride["both"]["n"] == 2
    assert "n = 1 per side: no variability (SD and CV not available)" in s["warnings"]
    from gaitlab.report import write_report

    report = write_report(out, out_dir=tmp_path / "r", formats=("html",))
    html = report.html_path.read_text(encoding="utf-8")  # type: ignore[union-attr]
    assert "n = 1 per side" in html
    # the events the report rests on
    assert "labelled events; detector zeni as a check: 8 of 8 within ±150 ms" in html
    assert ">nan<" not in html.lower()


# --- several trials, one summary --------------------------------------------------------------


def test_a_visits_trials_pool_into_one_summary(visit: tuple[Path, Path]) -> None:
    a, b = visit
    parts = [metrics_from_c3d(p, min_cycles=1)[0] for p in (a, b)]
    both = metrics_from_trials([a, b])
    s = both.summary
    assert s["n_trials"] == 2 and [t["trial"] for t in s["trials"]] == ["trial1.c3d", "trial2.c3d"]
    assert s["events_source"] == "file"
    assert len(both.cycles) == sum(len(p.cycles) for p in parts)
    assert list(both.cycles.trial) == ["trial1.c3d"] * len(parts[0].cycles) + [
        "trial2.c3d"
    ] * len(parts[1].cycles)
    assert not both.cycles.duplicated(["side", "cycle"]).any()
    for name in ("stride_time_s", "step_length_m", "knee_rom_deg"):
        for side in ("left", "right", "both"):
            ns = [p.summary["parameters"][name][side]["n"] for p in parts]
            means = [p.summary["parameters"][name][side]["mean"] for p in parts]
            entry = s["parameters"][name][side]
            assert entry["n"] == sum(ns)
            weighted = sum(n * m for n, m in zip(ns, means, strict=True) if n) / sum(ns)
            assert entry["mean"] == pytest.approx(weighted, rel=1e-12)
    # Curves: the mean over all valid cycles of both trials.
    knee = both.curves[(both.curves.variable == "knee_flexion_deg") & (both.curves.side == "left")]
    per = np.concatenate([p.cycle_curves["knee_flexion_deg"]["left"] for p in parts])
    np.testing.assert_allclose(knee["mean"], np.nanmean(per, axis=0))
    assert (knee["n_cycles"] == 2).all()
    assert s["single_cycle_sides"] == []  # each trial alone had n = 1 per side
    assert not any("n = 1" in w for w in s["warnings"])


def test_trials_with_different_marker_sets_are_warned(visit: tuple[Path, Path]) -> None:
    both = metrics_from_trials([visit[0], QUALISYS])
    assert "marker sets differ" in both.summary["warnings"][0]


def test_cli_takes_a_visits_trials(
    visit: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a, b = visit
    out = tmp_path / "visit.metrics"
    res = CliRunner().invoke(app, ["metrics", str(a), str(b), "--events", "detect", "--out",
                                   str(out)])
    assert res.exit_code == 0, res.output
    assert "2 trials:" in res.output
    cycles = pd.read_csv(out / "cycles.csv")
    assert set(cycles.trial) == {"trial1.c3d", "trial2.c3d"}
    s = json.loads((out / "summary.json").read_text())
    assert s["events_source"] == "detected" and s["n_trials"] == 2
    events = pd.read_csv(out / "events.csv")
    assert set(events.trial) == {"trial1.c3d", "trial2.c3d"}
    # one line each: no --out, a trajectory table among the trials, a single-file option
    assert main(["metrics", str(a), str(b)]) == 2
    assert "--out is needed" in _one_line_error(capsys)
    csv = tmp_path / "t.csv"
    csv.write_text("time_s\n0\n")
    assert main(["metrics", str(a), str(csv), "--out", str(tmp_path / "o")]) == 2
    assert "t.csv" in _one_line_error(capsys)
    assert main(["metrics", str(a), str(b), "--out", str(tmp_path / "o"), "--export-c3d",
                 str(tmp_path / "x.c3d")]) == 2
    assert "--export-c3d applies to one input file" in _one_line_error(capsys)
    assert main(["metrics", str(a), "--events", "both"]) == 2
    assert "--events must be one of auto, file, detect" in _one_line_error(capsys)


def test_the_c3d_export_says_where_its_events_come_from(tmp_path: Path) -> None:
    import ezc3d

    for mode, said in (("auto", "the file's own labels"), ("detect", "detected by gaitlab")):
        out = tmp_path / mode
        c3d = tmp_path / f"{mode}.c3d"
        res = CliRunner().invoke(app, ["metrics", str(KTK), "--events", mode, "--out", str(out),
                                       "--export-c3d", str(c3d)])
        assert res.exit_code == 0, res.output
        descriptions = ezc3d.c3d(str(c3d))["parameters"]["EVENT"]["DESCRIPTIONS"]["value"]
        assert descriptions and set(descriptions) == {said}


def test_too_few_cycles_write_the_partial_tables_and_say_where(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """One trial and a visit's trials alike: rc 2, one line naming the folder, tables in it."""
    other = KTK.parent / "gaitalytics_test_small.c3d"
    for name, inputs in (("one", [KTK]), ("visit", [KTK, other])):
        out = tmp_path / name
        assert main(["metrics", *map(str, inputs), "--min-cycles", "50", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert err.startswith("error: ") and f"(partial tables written to {out})" in err
        assert {"events.csv", "cycles.csv", "summary.json"} <= {p.name for p in out.iterdir()}


def test_a_visit_counts_each_trial_once_and_keeps_its_angle_model(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="given more than once"):
        metrics_from_trials([KTK, KTK.parent / ".." / "c3d" / KTK.name])
    other = KTK.parent / "gaitalytics_test_small.c3d"
    pooled = metrics_from_trials([KTK, other])
    assert pooled.summary["angle_model"] == "plugin_gait"  # both Plug-in Gait trials
    assert pooled.summary["rear_foot"] == {"left": "heel", "right": "heel"}
    bvh = HERE / "data" / "mocap" / "bvh_cmu_mb_02_01_walk.bvh"
    mixed = metrics_from_trials([KTK, bvh], events="detect")
    assert mixed.summary["angle_model"] == "mixed"
    assert any("different models" in w for w in mixed.warnings)
