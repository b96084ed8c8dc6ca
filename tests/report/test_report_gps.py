"""The Gait Profile Score and Movement Analysis Profile against the norms in use."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from support.report_fixtures import write_session

from gaitlab.report import write_report
from gaitlab.report.gps import GPS_VARIABLES, gait_scores
from gaitlab.report.norms import CurveNorm, Norms

PCT = np.arange(101, dtype=np.float64)


def _norms(variables: list[str]) -> Norms:
    curves = {v: CurveNorm(v, "deg", PCT, 20 * np.sin(PCT / 100 * 2 * np.pi) + k, np.full(101, 4.0))
              for k, v in enumerate(variables)}
    return Norms(population="test walkers", source="test", curves=curves)


def _curves(norms: Norms, offsets: dict[tuple[str, str], float]) -> pd.DataFrame:
    rows = []
    for (variable, side), offset in offsets.items():
        mean = norms.curves[variable].mean + offset
        rows += [{"variable": variable, "side": side, "pct": p, "mean": m, "sd": 1.0,
                  "n_cycles": 8} for p, m in zip(PCT, mean, strict=True)]
    return pd.DataFrame(rows)


def test_a_constant_offset_is_its_own_gvs_and_the_gps_is_their_rms() -> None:
    norms = _norms(list(GPS_VARIABLES))
    offsets = {(v, s): (3.0 if s == "left" else -6.0) + k
               for k, v in enumerate(GPS_VARIABLES) for s in ("left", "right")}
    scores = gait_scores(_curves(norms, offsets), norms)
    assert scores is not None
    for key, offset in offsets.items():
        assert scores.gvs[key] == pytest.approx(abs(offset))
    left = [abs(o) for (v, s), o in offsets.items() if s == "left"]
    assert scores.gps_side["left"] == pytest.approx(math.sqrt(np.mean(np.square(left))))
    assert scores.gps == pytest.approx(math.sqrt(np.mean(np.square(list(offsets.values())))))
    assert scores.label_count == "9 / 9"  # a marker model's curves: all of Baker's nine


def test_only_the_variables_both_have_are_scored() -> None:
    norms = _norms(["knee_flexion_deg", "hip_flexion_deg"])
    curves = _curves(norms, {("knee_flexion_deg", "left"): 2.0,
                             ("knee_flexion_deg", "right"): 4.0})
    scores = gait_scores(curves, norms)
    assert scores is not None and scores.variables == ("knee_flexion_deg",)
    assert set(scores.missing) == set(GPS_VARIABLES) - {"knee_flexion_deg"}
    assert scores.label_count == "1 / 9"
    assert gait_scores(curves, None) is None
    assert gait_scores(None, norms) is None


def test_the_report_shows_the_score_and_its_profile_with_the_norms(tmp_path: Path) -> None:
    folder = write_session(tmp_path / "s", n_cycles=10)
    result = write_report(folder, norms="schwartz2008-free", formats=("html",))
    html = result.html_path.read_text(encoding="utf-8")  # type: ignore[union-attr]
    assert 'id="gait-profile-score"' in html and "Gait Profile Score" in html
    assert "of Baker" in html and "<svg" in html.split('id="gait-profile-score"')[1][:20000]
    plain = write_report(folder, formats=("html",), overwrite=True)
    text = plain.html_path.read_text(encoding="utf-8")  # type: ignore[union-attr]
    assert "Gait Profile Score: not computed" in text
