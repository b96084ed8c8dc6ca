"""The realism check runs (examples are run as tests) and the simulated frame is like the real one.

Figures are those of examples/realism_check.py on the nominal rig; tolerances are the goal
(±5 percentage points of zero pixels, ±0.1 m of depth) where the simulator meets it, and the
measured gap elsewhere (docs/simulator-realism.md).
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
from support.examples import load_example

ROOT = Path(__file__).resolve().parents[2]


def test_realism_check_writes_the_picture_and_the_table(tmp_path: Path) -> None:
    module = load_example("realism_check")
    assert module.main(["x", str(tmp_path), str(ROOT / "tests" / "data" / "real-asbgo")]) == 0
    picture = cv2.imread(str(tmp_path / "gait_sim_vs_real.png"))
    assert picture.shape == (960, 1280, 3)
    rows = {r["figure"]: r for r in json.loads(
        (tmp_path / "depth_statistics.json").read_text())["rows"]}
    assert len(rows) == 9
    for name in ("zero overall %", "zero centre box %", "zero left 20 px %",
                 "zero right 55 px %", "zero top 16 px %", "zero bottom 30 px %",
                 "depth p5 m", "depth p50 m"):
        assert rows[name]["within"], rows[name]
    # The named gap: the simulated far floor reaches ≈ 0.1 m further than the real one
    # (95th percentile of valid depth), where the real sunlit floor is lost sooner.
    assert abs(rows["depth p95 m"]["difference"]) < 0.2
    assert "| zero centre box % |" in (tmp_path / "depth_statistics.md").read_text()


def test_a_missing_real_frame_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    module = load_example("realism_check")
    assert module.main(["x", str(tmp_path / "out"), str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "nothing" in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()
