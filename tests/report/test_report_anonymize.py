"""--anonymize: a pseudonym, and no identifying text in either output (PDF text included)."""

from __future__ import annotations

import re
from pathlib import Path

import pypdfium2
import pytest
from support.report_fixtures import write_session

from gaitlab.cli import main
from gaitlab.report import write_report
from gaitlab.report.anonymize import pseudonym, scrub_text

PATIENT = "Jane Q. Public-1956"
DATE = "2026-11-30"
EARLIER_DATE = "2026-11-16"
RECORDING = "/clinic/jane_public/walk_jane_public_2026-11-30.bag"


def pdf_strings(path: Path) -> str:
    doc = pypdfium2.PdfDocument(path)
    try:
        text = "\n".join(doc[i].get_textpage().get_text_range() for i in range(len(doc)))
        meta = " ".join(str(v) for v in doc.get_metadata_dict().values())
    finally:
        doc.close()
    return re.sub(r"\s+", " ", text + " " + meta)


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, str, str | None]:
    base = tmp_path_factory.mktemp("anon")
    current = write_session(
        base / "jane_public_2026-11-30", n_cycles=8, patient_id=PATIENT, session_date=DATE,
        recording=RECORDING,
        warnings=[f"frames missing in {RECORDING} between 3.0 and 3.4 s",
                  f"patient {PATIENT} stopped twice"],
    )
    earlier = write_session(
        base / "jane_public_2026-11-16", n_cycles=8, seed=5, patient_id=PATIENT,
        session_date=EARLIER_DATE, recording="/clinic/jane_public/walk_2026-11-16.bag",
    )
    result = write_report(current, compare=[earlier], anonymize=True, pseudonym_key="lab-secret")
    assert result.html_path is not None and result.pdf_path is not None
    assert result.html_path.name == "report_anonymized.html"
    return (result.html_path.read_text(encoding="utf-8"), pdf_strings(result.pdf_path),
            result.pseudonym)


IDENTIFYING = (PATIENT, "Jane", "jane_public", DATE, EARLIER_DATE, "walk_",
               "2026-11", "/clinic")


@pytest.mark.parametrize("which", [0, 1], ids=["html", "pdf"])
def test_no_identifying_text(outputs: tuple[str, str, str | None], which: int) -> None:
    text = outputs[which]
    for s in IDENTIFYING:
        assert s.lower() not in text.lower(), s


def test_pseudonym_shown_and_stable(outputs: tuple[str, str, str | None]) -> None:
    html, pdf, pseudo = outputs
    assert pseudo == pseudonym(PATIENT, key="lab-secret")
    assert re.fullmatch(r"P-[0-9a-f]{10}", pseudo)
    assert pseudo in html and pseudo in pdf
    assert pseudonym(PATIENT, key="other-secret") != pseudo
    assert pseudonym(PATIENT) != pseudonym(PATIENT)  # no key: random each time


def test_compare_labels_are_intervals(outputs: tuple[str, str, str | None]) -> None:
    html = outputs[0]
    assert "14 d earlier" in html
    assert "Change since earlier sessions" in html


def test_warnings_kept_but_scrubbed(outputs: tuple[str, str, str | None]) -> None:
    html = outputs[0]
    assert "frames missing in [removed] between 3.0 and 3.4 s" in html
    assert "patient [removed] stopped twice" in html


def test_scrub_leaves_units_alone() -> None:
    assert scrub_text("0.5 m/s, steps/min, L/R", ["Jane"]) == "0.5 m/s, steps/min, L/R"
    assert scrub_text("see /data/x/y.bag and C:\\p\\q.bag", []) == "see [removed] and [removed]"


def test_cli_anonymize(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = write_session(tmp_path / "s", n_cycles=4, patient_id=PATIENT)
    assert main(["report", str(folder), "--anonymize", "--no-pdf"]) == 0
    out = capsys.readouterr().out
    assert "pseudonym P-" in out
    html = (folder / "report_anonymized.html").read_text(encoding="utf-8")
    assert PATIENT not in html and "Jane" not in html
