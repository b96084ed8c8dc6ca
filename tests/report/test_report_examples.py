"""The report example runs end to end (examples are run as tests)."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pypdfium2
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_report_example_runs(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, str(ROOT / "examples" / "report_from_simulated_sessions.py"),
         str(tmp_path), "--seconds", "10"],
        check=True, capture_output=True, text=True, timeout=300,
    )
    html = (tmp_path / "visit2" / "report.html").read_text(encoding="utf-8")
    assert "PAT-0042" in html and "Change since earlier sessions" in html
    assert "simulated healthy adults, walker, 0.5 m/s" in html
    anon = (tmp_path / "visit2" / "report_anonymized.html").read_text(encoding="utf-8")
    assert "PAT-0042" not in anon and "2026-11-30" not in anon
    assert len(pypdfium2.PdfDocument(tmp_path / "visit2" / "report.pdf")) >= 3


def test_templates_are_package_data() -> None:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    data = config["tool"]["setuptools"]["package-data"]["gaitlab"]
    assert "report/templates/*" in data
    assert "weasyprint" in " ".join(config["project"]["dependencies"])
    for name in ("report.html.j2", "report.css"):
        assert (ROOT / "gaitlab" / "report" / "templates" / name).is_file()
