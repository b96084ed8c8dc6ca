"""The session report's comparison: judged only on enough cycles, with a walker-speed caveat."""

from __future__ import annotations

import json
import math
from pathlib import Path

from support.report_fixtures import write_session

from gaitlab.report.compare import change_table
from gaitlab.report.render import build_context, render_html
from gaitlab.report.session import load_session


def _with_speed(folder: Path, speed_m_s: float) -> Path:
    run = json.loads((folder / "run.json").read_text())
    run["session"]["protocol"]["speed_m_s"] = speed_m_s
    (folder / "run.json").write_text(json.dumps(run))
    return folder


def test_few_cycles_are_not_judged(tmp_path: Path) -> None:
    # 3 cycles per side (n = 3 < 5): a 15° knee change, but no verdict
    earlier = load_session(write_session(tmp_path / "a", n_cycles=3, invalid_every=0,
                                         session_date="2026-10-01"))
    current = load_session(write_session(tmp_path / "b", n_cycles=3, invalid_every=0, seed=1,
                                         knee_rom_offset_deg=-15.0))
    changes = {(c.param.column, c.side): c for c in change_table(earlier, current)}
    knee = changes[("knee_rom_deg", "left")]
    assert knee.difference < -10 and knee.verdict == "too few cycles"
    assert not knee.beyond_variability and math.isnan(knee.threshold)
    # per side n = 3: none judged; over both sides n = 6: judged
    assert {c.verdict for c in changes.values() if c.side != "both"} == {"too few cycles"}
    assert all(c.verdict in ("beyond", "within") for c in changes.values() if c.side == "both")
    ctx = build_context(current, earlier=[earlier])
    assert ctx["comparison"]["speed_caveat"] is None
    html = render_html(ctx)
    assert "not enough cycles to judge" in html and "± n/a" not in html


def test_enough_cycles_are_judged_and_speeds_compared(tmp_path: Path) -> None:
    earlier = load_session(_with_speed(
        write_session(tmp_path / "a", n_cycles=10, session_date="2026-10-01"), 0.3))
    current = load_session(write_session(tmp_path / "b", n_cycles=10, seed=1,
                                         knee_rom_offset_deg=-15.0))
    knee = next(c for c in change_table(earlier, current)
                if (c.param.column, c.side) == ("knee_rom_deg", "left"))
    assert knee.verdict == "beyond" and knee.threshold > 0
    ctx = build_context(current, earlier=[earlier])
    assert ctx["comparison"]["speed_caveat"] == "walker speed 0.30 → 0.50 m/s"
    html = render_html(ctx)
    assert 'id="speed-caveat"' in html and "walker speed 0.30 → 0.50 m/s" in html
    # within the tolerance: no caveat
    _with_speed(earlier.folder, 0.53)
    ctx = build_context(current, earlier=[load_session(earlier.folder)])
    assert ctx["comparison"]["speed_caveat"] is None
