"""The report on the real metrics engine's output for simulated walks (simulator truth in,
``gaitlab.gait`` tables out): numbers, symmetry, trunk plot, comparison and lab norms."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pandas as pd
import pytest
from support.report_fixtures import write_real_session

from gaitlab.report import build_norms, write_report
from gaitlab.report.compare import change_table
from gaitlab.report.keytable import KEY_PARAMETERS
from gaitlab.report.render import build_context, render_html
from gaitlab.report.session import load_session


@pytest.fixture(scope="module")
def sessions(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("real")
    return {
        "healthy": write_real_session(base / "healthy", seed=1, session_date="2026-11-02"),
        "stiff": write_real_session(base / "stiff", seed=2, impairments={"stiff_knee": 1.0}),
        "h2": write_real_session(base / "h2", seed=3),
        "h3": write_real_session(base / "h3", seed=4),
    }


def test_key_table_matches_metrics_tables(sessions: dict[str, Path]) -> None:
    folder = sessions["healthy"]
    ctx = build_context(load_session(folder))
    cycles = pd.read_csv(folder / "cycles.csv")
    valid = cycles[cycles["valid"]]
    summary = json.loads((folder / "summary.json").read_text())
    assert len(valid) >= 12
    for row in ctx["key_rows"]:
        col = row.param.column
        for v in row.values:
            rows = valid if v.side == "both" else valid[valid["side"] == v.side]
            assert v.stat.mean == pytest.approx(rows[col].mean(), rel=1e-12)
            if col in summary["parameters"] and v.side in summary["parameters"][col]:
                entry = summary["parameters"][col][v.side]
                # cycles.csv is written with ~7 significant digits, summary.json in full
                assert v.stat.mean == pytest.approx(entry["mean"], rel=1e-6, abs=1e-9)
                assert v.stat.n == entry["n"]
        if row.param.per_side and col in summary["symmetry"]:
            si = summary["symmetry"][col]["symmetry_index_pct"]
            assert abs(row.symmetry_index) == pytest.approx(si, rel=1e-4, abs=1e-4)
    speed = next(r for r in ctx["key_rows"] if r.param.column == "speed_m_s")
    assert speed.values[0].stat.mean == pytest.approx(0.5, abs=0.03)  # scenario: 0.5 m/s
    assert ctx["speed_source"] == "walker odometry"  # summary.json: "odometry", as shown


def test_report_on_real_output(sessions: dict[str, Path]) -> None:
    result = write_report(sessions["healthy"], norms="schwartz2008-free")
    html = result.html_path.read_text(encoding="utf-8")  # type: ignore[union-attr]
    assert html.count('class="fig" data-variable=') == 8  # all eight curves drawn
    assert "per frame" in html  # trunk inclination from trajectories.csv via gaitlab.gait
    assert 'id="poor-data"' not in html
    assert result.pdf_path is not None and result.pdf_path.stat().st_size > 20_000


def test_stiff_knee_change_is_beyond_variability(sessions: dict[str, Path]) -> None:
    healthy, stiff = load_session(sessions["healthy"]), load_session(sessions["stiff"])
    changes = {(c.param.column, c.side): c for c in change_table(healthy, stiff)}
    knee = changes[("knee_rom_deg", "right")]  # the stiff knee is the impaired (right) side's
    assert knee.difference < -10 and knee.beyond_variability
    assert knee.effect_size < -3
    a, b = knee.earlier, knee.current
    assert knee.threshold == pytest.approx(
        1.96 * math.sqrt(a.sd**2 / a.n + b.sd**2 / b.n), rel=1e-12)
    assert abs(changes[("knee_rom_deg", "left")].difference) < 3
    same = {(c.param.column, c.side): c
            for c in change_table(healthy, load_session(sessions["healthy"]))}
    assert all(c.difference == 0 and not c.beyond_variability for c in same.values())
    html = render_html(build_context(stiff, earlier=[healthy]))
    # the earlier session is named by its date, written as the report's language writes dates
    assert "2 November 2026" in html and "Change since earlier sessions" in html
    moved = re.search(r"Moved beyond variability \((\d+)\):</strong>\s*(.*?)</p>", html, re.S)
    assert moved is not None and int(moved.group(1)) >= 2
    assert "Knee range of motion (R) −" in moved.group(2)


def test_lab_norms_flag_the_stiff_knee(sessions: dict[str, Path], tmp_path: Path) -> None:
    norms = build_norms([sessions["healthy"], sessions["h2"], sessions["h3"]],
                        population="simulated healthy walkers, 0.5 m/s", source="test")
    assert set(norms.curves) >= {"knee_flexion_deg", "thigh_inclination_deg"}
    assert {p.column for p in KEY_PARAMETERS} <= set(norms.parameters)
    ctx = build_context(load_session(sessions["stiff"]), norms=norms)
    knee = next(r for r in ctx["key_rows"] if r.param.column == "knee_rom_deg")
    assert knee.any_outside
    html = render_html(ctx)
    assert "simulated healthy walkers, 0.5 m/s" in html
    assert re.search(r'data-param="knee_rom_deg">.*?outside range', html, re.DOTALL)
