"""The README's generated figures agree with the JSON they come from (scripts/readme_figures.py)."""

from __future__ import annotations

import copy
import importlib.util
import json
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("readme_figures", ROOT / "scripts" /
                                                  "readme_figures.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_readme_shows_the_figures_of_its_sources() -> None:
    script = _script()
    assert script.main(["--check"]) == 0, "run scripts/readme_figures.py"


def test_a_changed_figure_changes_the_readme() -> None:
    script = _script()
    doc = json.loads(script.EVALUATION.read_text(encoding="utf-8"))
    table = script.pose_models(doc)
    assert f"| shipped models | {doc['rows']['default model']['mpjpe_2d_px']:.2f} |" in table
    changed = copy.deepcopy(doc)
    changed["rows"]["Projection_Raw"]["mpjpe_mm"] = 99.94
    assert "| 99.9 |" in script.pose_models(changed) and "| 99.9 |" not in table
    soak = json.loads(script.SOAK.read_text(encoding="utf-8"))
    soak["lost"] = ["PAT-A/visit01"]
    assert script.soak_batch(soak).startswith("**1 sessions lost")
