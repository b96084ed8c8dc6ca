"""The history index, the longitudinal report, the CSV export and index.html, on session
folders with known cycles."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import pytest
from scipy.stats import t as student_t
from support.batch import cycles_table, write_session_folder

from gaitlab.batch.history import DB_NAME, HistoryIndex, rebuild_index
from gaitlab.batch.history_report import mdc95, trend, write_history_report
from gaitlab.batch.index_html import render_index_html
from gaitlab.cli import main
from gaitlab.errors import ReportError

SESSIONS = [
    # key, patient, date, cadence, spread (relative SD of every measure)
    ("P1/2026-01-05_w1", "P1", "2026-01-05", 100.0, 0.02),
    ("P1/2026-01-12_w2", "P1", "2026-01-12", 110.0, 0.02),  # +10: far beyond the noise
    ("P1/2026-01-19_w3", "P1", "2026-01-19", 110.5, 0.02),  # +0.5: within it
    ("P1/undated_w4", "P1", None, 95.0, 0.02),
    ("P2/2026-01-07_a", "P2", "2026-01-07", 120.0, 0.05),
]


def _write(out: Path, key: str, patient: str | None, date: str | None, cadence: float,
           spread: float, **meta: str) -> None:
    write_session_folder(
        out / "sessions" / key,
        cycles=cycles_table(cadence=cadence, spread=spread, seed=len(key)),
        run={
            "input_sha256": "0" * 64,
            "config_fingerprint": "f" * 64,
            "models": [],
            "session": {"patient_id": patient, "session_date": date, **meta},
        },
    )


@pytest.fixture
def out(tmp_path: Path) -> Path:
    out = tmp_path / "out"
    for key, patient, date, cadence, spread in SESSIONS:
        _write(out, key, patient, date, cadence, spread,
               protocol={"name": "straight_0.5", "path": "straight", "speed_m_s": 0.5})
    assert rebuild_index(out) == (5, [])
    return out


def _cadence_stats(cadence: float, spread: float, key: str) -> tuple[float, float, int]:
    values = cycles_table(cadence=cadence, spread=spread, seed=len(key))[
        "cadence_steps_per_min"
    ].to_numpy()
    return float(values.mean()), float(values.std(ddof=1)), len(values)


def test_index_holds_the_report_numbers(out: Path) -> None:
    with HistoryIndex(out) as index:
        assert index.patients() == ["P1", "P2"]
        p1 = index.sessions("P1")
    assert [r.session_date for r in p1] == ["2026-01-05", "2026-01-12", "2026-01-19", None]
    assert p1[0].protocol == "straight_0.5"
    m = p1[1].measure("cadence_steps_per_min", "both")
    _, sd, _ = _cadence_stats(110.0, 0.02, SESSIONS[1][0])
    assert m is not None and (m.mean, m.n) == (pytest.approx(110.0, abs=1e-9), 12)
    assert m.sd == pytest.approx(sd, rel=1e-12)
    left = p1[1].measure("step_length_m", "left")
    assert left is not None and left.mean == pytest.approx(0.3, abs=1e-12) and left.n == 6


def test_trend_and_minimal_detectable_change_known_answers(out: Path) -> None:
    with HistoryIndex(out) as index:
        records = index.sessions("P1")
    points = trend(records, "cadence_steps_per_min", "both")
    assert [p.date.isoformat() for p in points] == ["2026-01-05", "2026-01-12", "2026-01-19"]
    stats = [_cadence_stats(c, s, k) for k, _, _, c, s in SESSIONS[:3]]
    (_, sd1, n1), (_, sd2, n2), (_, sd3, n3) = stats
    assert points[0].change is None and not points[0].beyond
    assert points[1].change == pytest.approx(10.0, abs=1e-9)
    assert points[1].mdc95 == pytest.approx(1.96 * math.sqrt(sd1**2 / n1 + sd2**2 / n2))
    assert points[1].beyond
    assert points[2].change == pytest.approx(0.5, abs=1e-9)
    assert points[2].mdc95 == pytest.approx(1.96 * math.sqrt(sd2**2 / n2 + sd3**2 / n3))
    assert not points[2].beyond
    # the report's cycle interval: Student's t, not z (n2 cycles)
    assert points[1].ci95 == pytest.approx(student_t.ppf(0.975, n2 - 1) * sd2 / math.sqrt(n2))
    assert points[1].cv_pct == pytest.approx(100 * sd2 / 110.0)
    assert math.isnan(mdc95(1.0, 1, 1.0, 5))  # one cycle: no variability to judge by


def test_history_report_html_and_pdf(out: Path, tmp_path: Path) -> None:
    dest = write_history_report(out, "P1", tmp_path / "reports" / "p1.html")
    html = dest.read_text()
    assert "Gait history — patient P1" in html
    assert "3 analysed sessions" not in html and "4 analysed sessions" in html
    assert "1 without a date, not in the trends" in html
    for label in ("Walking speed", "Cadence", "Step length", "Stance", "Knee range of motion",
                  "Trunk inclination, sagittal"):
        assert f"<h3>{label}" in html
    assert html.count("<svg") == 8
    # Only cadence changes: w2's jump, and first → last; no other measure is flagged.
    assert html.count("beyond variability</span>") == 2
    assert 'href="../out/sessions/P1/2026-01-05_w1/report.html"' in html
    pdf = write_history_report(out, "P1", tmp_path / "p1.pdf")
    assert pdf.read_bytes().startswith(b"%PDF")
    with pytest.raises(ReportError, match=r"patient 'P3' .* \(patients: 'P1', 'P2'\)"):
        write_history_report(out, "P3", tmp_path / "p3.html")


def test_history_cli_and_rebuild(out: Path, tmp_path: Path,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["history", "P2", "--out", str(tmp_path / "p2.html"), "--db", str(out)]) == 0
    assert "2026-01-07" in (tmp_path / "p2.html").read_text()
    for suffix in ("", "-wal", "-shm"):
        Path(f"{out / DB_NAME}{suffix}").unlink(missing_ok=True)
    assert main(["history", "P2", "--out", str(tmp_path / "x.html"), "--db", str(out)]) == 2
    assert "--rebuild" in capsys.readouterr().err
    assert main(["history", "P2", "--out", str(tmp_path / "x.html"), "--db", str(out),
                 "--rebuild"]) == 0
    assert main(["history", "P2", "--out", str(tmp_path / "x.txt"), "--db", str(out)]) == 2
    assert "must end in .html or .pdf" in capsys.readouterr().err


def test_export_csv_one_row_per_session(out: Path, tmp_path: Path) -> None:
    from gaitlab.batch.export import write_sessions_csv

    with HistoryIndex(out) as index:
        records = index.sessions()
    write_sessions_csv(tmp_path / "s.csv", records)
    with (tmp_path / "s.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["session_key"] for r in rows] == [
        "P1/2026-01-05_w1", "P2/2026-01-07_a", "P1/2026-01-12_w2", "P1/2026-01-19_w3",
        "P1/undated_w4",
    ]
    assert float(rows[1]["cadence_steps_per_min_both_mean"]) == pytest.approx(120.0, abs=1e-9)
    assert rows[1]["cadence_steps_per_min_both_n"] == "12"
    assert rows[1]["step_length_m_left_n"] == "6"
    assert {
        "speed_m_s_both_sd", "knee_rom_deg_right_mean", "trunk_inclination_sagittal_deg_both_mean"
    } <= set(rows[0])
    _, sd, _ = _cadence_stats(120.0, 0.05, SESSIONS[4][0])
    assert float(rows[1]["cadence_steps_per_min_both_sd"]) == pytest.approx(sd, rel=1e-12)


def test_export_input_path_is_the_analysed_bag(tmp_path: Path) -> None:
    from gaitlab.batch.export import write_sessions_csv

    out = tmp_path / "out"
    bag = "/clinic/P7/2026-02-01 walk.bag"
    write_session_folder(
        out / "sessions" / "P7" / "2026-02-01_walk",
        cycles=cycles_table(),
        run={  # as analyze writes it: the path under "session", what was read under "input"
            "input_sha256": "0" * 64,
            "session": {"path": bag, "name": "2026-02-01 walk.bag", "patient_id": "P7",
                        "session_date": "2026-02-01"},
            "input": {"topics": {"posture": {"color": "/posture_camera/color/image_raw"}},
                      "cameras": ["posture_camera", "gait_camera"]},
        },
    )
    assert rebuild_index(out) == (1, [])
    with HistoryIndex(out) as index:
        (record,) = index.sessions()
    assert record.input_path == bag
    write_sessions_csv(tmp_path / "s.csv", [record])
    with (tmp_path / "s.csv").open(newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert row["input_path"] == bag


def test_index_html_lists_sessions_with_key_figures(out: Path) -> None:
    with HistoryIndex(out) as index:
        records = index.sessions()
    html = render_index_html(records)
    assert html.count('<tr data-session="') == 5
    assert 'href="sessions/P1/2026-01-05_w1/report.html"' in html
    assert ">110.0<" in html  # cadence of w2, steps/min, one decimal as in the report
    assert "2 patients" in html
    # a per-side measure is shown per side, not pooled (a one-sided knee problem must show)
    assert "°, L / R" in html
    assert re.search(r">(\d+\.\d|n/a) / (\d+\.\d|n/a)<", html)


def test_wal_readers_do_not_block_the_writer(out: Path) -> None:
    with HistoryIndex(out) as writer, HistoryIndex(out) as reader:
        reader._db.execute("BEGIN")
        before = reader._db.execute("SELECT count(*) FROM sessions").fetchone()[0]
        writer.remove("P2/2026-01-07_a")  # commits while the reader's transaction is open
        assert reader._db.execute("SELECT count(*) FROM sessions").fetchone()[0] == before
        reader._db.execute("COMMIT")
        assert len(reader.sessions()) == before - 1
        assert writer._db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_unreadable_session_folder_is_reported_by_rebuild(out: Path) -> None:
    bad = out / "sessions" / "P9" / "broken"
    bad.mkdir(parents=True)
    (bad / "run.json").write_text(json.dumps({"session": {"patient_id": "P9"}}))
    n, problems = rebuild_index(out)
    assert n == 5 and len(problems) == 1
    assert "broken" in problems[0] and "cycles.csv" in problems[0]


def _patient(out: Path, patient: str, visits: list[tuple[str, dict, dict]]) -> None:
    """Write a patient's dated sessions: (date, cycles_table options, protocol)."""
    for date, table, protocol in visits:
        write_session_folder(
            out / "sessions" / patient / f"{date}_walk",
            cycles=cycles_table(**table),
            run={"session": {"patient_id": patient, "session_date": date, "protocol": protocol}},
        )
    assert rebuild_index(out)[1] == []


def test_judge_change_known_answers() -> None:
    from gaitlab.report.compare import MIN_CYCLES_TO_JUDGE, judge_change

    assert MIN_CYCLES_TO_JUDGE == 5
    mdc = 1.96 * math.sqrt(1 / 5 + 1 / 5)  # 1.2396
    assert judge_change(1.2, 1.0, 5, 1.0, 5).verdict == "within"
    assert judge_change(-1.3, 1.0, 5, 1.0, 5).verdict == "beyond"
    assert judge_change(1.3, 1.0, 5, 1.0, 5).mdc95 == pytest.approx(mdc)
    # fewer cycles than the minimum on either side: not judged, however large the change
    assert judge_change(100.0, 1.0, 4, 1.0, 50).verdict == "too few cycles"
    assert not judge_change(100.0, 1.0, 2, 1.0, 2).beyond
    # a zero or undefined SEM never declares a change significant
    for sd in (0.0, math.nan):
        judged = judge_change(1.0, sd, 10, sd, 10)
        assert judged.verdict == "no variability" and not judged.beyond
    assert judge_change(math.nan, 1.0, 10, 1.0, 10).verdict == "not available"


def test_history_needs_enough_cycles_to_judge(tmp_path: Path) -> None:
    out = tmp_path / "out"
    protocol = {"name": "straight_0.5", "path": "straight", "speed_m_s": 0.5}
    _patient(out, "P5", [
        # two cycles per side: huge changes, but nothing to judge them by
        ("2026-02-02", {"n": 2, "cadence": 100.0, "step_length": 0.30}, protocol),
        ("2026-02-09", {"n": 2, "cadence": 130.0, "step_length": 0.45}, protocol),
    ])
    with HistoryIndex(out) as index:
        records = index.sessions("P5")
    (_, second) = trend(records, "cadence_steps_per_min", "both")
    assert second.change == pytest.approx(30.0) and second.n == 4
    assert second.verdict == "too few cycles" and not second.beyond
    assert second.mdc95 is not None and math.isnan(second.mdc95)
    html = write_history_report(out, "P5", tmp_path / "p5.html").read_text()
    assert "beyond variability</span>" not in html
    assert "not enough cycles to judge (n = 4 and 4; at least 5 each)" in html  # both sides
    assert "not enough cycles to judge (n = 2 and 2; at least 5 each)" in html  # one side


def test_history_zero_variability_never_flags(tmp_path: Path) -> None:
    out = tmp_path / "out"
    protocol = {"speed_m_s": 0.5}
    _patient(out, "P6", [  # identical strides within each session: SD 0, MDC95 0
        ("2026-03-02", {"cadence": 100.0, "spread": 0.0}, protocol),
        ("2026-03-09", {"cadence": 101.0, "spread": 0.0}, protocol),
    ])
    with HistoryIndex(out) as index:
        records = index.sessions("P6")
    (_, second) = trend(records, "cadence_steps_per_min", "both")
    assert second.change == pytest.approx(1.0) and second.sd == 0.0
    assert second.verdict == "no variability" and not second.beyond
    html = write_history_report(out, "P6", tmp_path / "p6.html").read_text()
    assert "beyond variability</span>" not in html
    assert "cannot judge: no stride-to-stride variation measured" in html


def test_history_caveat_for_different_walker_speeds(tmp_path: Path) -> None:
    out = tmp_path / "out"
    _patient(out, "P7", [
        ("2026-04-06", {"cadence": 100.0}, {"name": "straight_0.3", "speed_m_s": 0.3}),
        ("2026-04-13", {"cadence": 110.0}, {"name": "straight_0.5", "speed_m_s": 0.5}),
        ("2026-04-20", {"cadence": 110.5}, {"name": "straight 0.52", "speed_m_s": 0.52}),
    ])
    with HistoryIndex(out) as index:
        records = index.sessions("P7")
    points = trend(records, "cadence_steps_per_min", "both")
    assert [p.speed_caveat for p in points] == [
        None, "walker speed 0.30 → 0.50 m/s", None,  # 0.02 m/s is within the tolerance
    ]
    assert points[1].beyond  # still judged, with the caveat beside it
    html = write_history_report(out, "P7", tmp_path / "p7.html").read_text()
    assert "caution: walker speed 0.30 → 0.50 m/s" in html
    assert "walker speed 0.50 → 0.52" not in html
    assert "caution: walker speed 0.30 → 0.52 m/s" in html  # first → last
    assert ">0.30 m/s<" in html  # the sessions table shows each walker speed
