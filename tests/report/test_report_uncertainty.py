"""The key table's 95 % intervals: the cycles' spread and the pipeline's measured error."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from support.report_fixtures import write_session

from gaitlab.report import write_report
from gaitlab.report.keytable import key_rows
from gaitlab.report.uncertainty import (
    MEASUREMENT_ERROR_FILE,
    MeasurementError,
    mean_interval,
    measurement_error_for,
    symmetry_interval,
)


def test_the_mean_interval_is_t_times_the_standard_error_and_the_u95_in_quadrature() -> None:
    values = np.array([40.0, 42.0, 44.0, 46.0, 48.0])  # SD √10, n 5
    alone = mean_interval(values, None)
    assert alone is not None and not alone.with_measurement
    half = 2.7764451 * math.sqrt(10.0) / math.sqrt(5.0)  # t(0.975, 4)
    assert alone.high - alone.value == pytest.approx(half, rel=1e-6)
    both = mean_interval(values, 3.0)
    assert both is not None and both.with_measurement
    assert both.high - both.value == pytest.approx(math.hypot(half, 3.0), rel=1e-6)
    assert mean_interval(np.array([44.0]), None) is None  # one cycle: no spread to speak of


def test_the_symmetry_interval_matches_resampled_cycles() -> None:
    rng = np.random.default_rng(4)
    left, right = rng.normal(0.46, 0.03, 14), rng.normal(0.42, 0.03, 14)
    interval = symmetry_interval(left, right, None)
    assert interval is not None
    si = [200 * (a.mean() - b.mean()) / (a.mean() + b.mean()) for a, b in (
        (rng.choice(left, left.size), rng.choice(right, right.size)) for _ in range(4000))]
    low, high = np.percentile(si, [2.5, 97.5])
    # the delta method against a bootstrap of the cycles: within a fifth of the half-width
    assert abs(interval.low - low) < 0.2 * (high - low) / 2
    assert abs(interval.high - high) < 0.2 * (high - low) / 2
    wide = symmetry_interval(left, right, 20.0)  # a measured SI error of 20 pp
    assert wide is not None and wide.holds_zero and not interval.holds_zero


def _cycles(left: float, right: float, n: int = 12, sd: float = 0.02) -> pd.DataFrame:
    rng = np.random.default_rng(0)
    rows = [{"side": side, "valid": True, "step_length_m": rng.normal(mean, sd)}
            for side, mean in (("left", left), ("right", right)) for _ in range(n)]
    return pd.DataFrame(rows)


def test_an_asymmetry_inside_the_measured_error_is_not_a_finding() -> None:
    cycles = _cycles(0.457, 0.415)  # 9.6 % (L > R): the reported case
    plain = {r.param.column: r for r in key_rows(cycles, None)}["step_length_m"]
    assert not plain.symmetry_uncertain  # the cycles alone would call it real
    measured = MeasurementError({"step_length_m": {"left": 0.018, "right": 0.02,
                                                   "symmetry_index": 17.8}}, source="test")
    row = {r.param.column: r for r in key_rows(cycles, None, measured)}["step_length_m"]
    assert row.symmetry_uncertain and row.symmetry_interval is not None
    assert row.symmetry_interval.with_measurement
    left = row.values[0]
    assert left.interval is not None and left.interval.high - left.interval.value > 0.018
    assert " … " in row.symmetry_ci_display


def test_the_shipped_table_applies_to_the_shipped_models_only(tmp_path: Path) -> None:
    record = json.loads(MEASUREMENT_ERROR_FILE.read_text("utf-8"))
    shas = tuple(record["models_sha256"])
    from gaitlab.analyze import AnalyzeConfig, model_hashes

    assert shas == tuple(model_hashes(AnalyzeConfig()))  # measured on what ships
    shipped = measurement_error_for(shas)
    assert shipped is not None
    for column in ("step_length_m", "stance_pct", "knee_rom_deg"):
        for part in ("left", "right", "symmetry_index"):
            assert shipped.u95[column][part] > 0, (column, part)
    assert measurement_error_for(("ab" * 32, "cd" * 32)) is None
    assert shipped.source == MEASUREMENT_ERROR_FILE.name and shipped.n_sessions >= 8


def test_the_measured_errors_source_is_said_in_the_reports_language(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=10)
    run = json.loads((folder / "run.json").read_text("utf-8"))
    record = json.loads(MEASUREMENT_ERROR_FILE.read_text("utf-8"))
    run["models"] = [{"name": f"m{i}", "sha256": s} for i, s in enumerate(record["models_sha256"])]
    (folder / "run.json").write_text(json.dumps(run), encoding="utf-8")
    html = write_report(folder, formats=("html",), language="pt").html_path.read_text(  # type: ignore[union-attr]
        encoding="utf-8")
    assert "sessões simuladas de teste" in html and "held-out" not in html


def test_the_report_shows_the_intervals_and_says_what_they_hold(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=10)  # models not measured: cycles only
    html = write_report(folder, formats=("html",)).html_path.read_text(  # type: ignore[union-attr]
        encoding="utf-8")
    assert "95 % interval (low … high)" in html and "has not been measured" in html


def test_a_change_inside_the_pipelines_scatter_is_not_beyond_variability() -> None:
    from gaitlab.report.compare import judge_change, measurement_sd

    # +1 cm of step length between two visits with tight strides: beyond the strides' noise
    assert judge_change(0.010, 0.01, 20, 0.01, 20).beyond
    measured = MeasurementError({}, source="test", sd={"step_length_m": {"left": 0.008}})
    sigma = measurement_sd(measured, measured, "step_length_m", "left")
    assert sigma == pytest.approx(0.008 * math.sqrt(2))
    judged = judge_change(0.010, 0.01, 20, 0.01, 20, sigma)
    assert not judged.beyond and judged.mdc95 > 0.010
    assert measurement_sd(None, measured, "step_length_m", "right") == 0.0  # not measured


def test_a_malformed_table_falls_back_to_the_cycles_alone(tmp_path: Path) -> None:
    bad = tmp_path / "measurement_error.json"
    bad.write_text(json.dumps({"models_sha256": ["a", "b"],
                               "parameters": {"step_length_m": {"left": {"u95": "wide"}}}}))
    assert measurement_error_for(("a", "b"), path=bad) is None
