"""The printed page in every language: one footer message, the per-cycle detail inside the page."""

from __future__ import annotations

import re
from pathlib import Path

import pypdfium2
import pytest
from support.report_fixtures import write_session

from gaitlab.report import write_report
from gaitlab.report.i18n import _, use_language

PAGE_WORDS = {"en": ("page", "of"), "pt": ("página", "de"), "es": ("página", "de")}


def _pages(pdf: Path) -> list[tuple[str, float, pypdfium2.PdfTextPage]]:
    doc = pypdfium2.PdfDocument(pdf)
    pages = []
    for i in range(len(doc)):
        page = doc[i]
        text = page.get_textpage()
        pages.append((text.get_text_range(), page.get_width(), text))
    return pages


@pytest.fixture(scope="module", params=["en", "pt", "es"])
def printed(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[
    str, Path
]:
    """(language, the PDF of a 14-cycle session's report in it), rendered once per language."""
    folder = write_session(tmp_path_factory.mktemp("pages") / "s", n_cycles=14, seed=3)
    pdf = write_report(folder, formats=("pdf",), language=request.param).pdf_path
    assert pdf is not None
    return request.param, pdf


def test_each_page_says_its_number_and_the_count_in_its_language(
    printed: tuple[str, Path],
) -> None:
    language, pdf = printed
    pages = _pages(pdf)
    word, of = PAGE_WORDS[language]
    for k, (text, _w, _t) in enumerate(pages, start=1):
        assert re.search(rf"{word}\s+{k}\s+{of}\s+{len(pages)}\b", text), text[-200:]
        assert "(page" not in text


def test_the_per_cycle_detail_keeps_its_last_column_on_the_page(
    printed: tuple[str, Path],
) -> None:
    # Longer column names (pt, es) once pushed the header's last column, "Valid", off the page.
    language, pdf = printed
    with use_language(language):
        first, second, last = _("Cycle"), _("Start"), _("Valid")
    headers = []
    for text, width, textpage in _pages(pdf):
        headers += [line.strip() for line in text.splitlines()
                    if re.match(rf"\s*{first}\s+{second}\b", line)]
        right = max(textpage.get_charbox(j)[2] for j in range(textpage.count_chars()))
        assert right <= width - 20, f"text reaches {right:.0f} pt of the page's {width:.0f}"
    assert headers, "no per-cycle detail header found"
    assert all(h.endswith(last) for h in headers), headers  # one line, not cut nor wrapped
