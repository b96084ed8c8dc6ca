"""Keeping the message catalogues in step with the code (a maintainer's tool; needs Babel).

``python -m gaitlab.report.catalogue update`` extracts every message of the report, the history
page, the batch index and the overlay video (``_()``, ``N_()``, ``ngettext()`` in their Python
modules, ``{{ _() }}`` and ``{% trans %}`` in their templates) and merges it into each
``locale/{language}/LC_MESSAGES/gaitlab.po``: a new message comes in untranslated, a removed one
becomes obsolete. Translate the empty ``msgstr`` entries, then ``… compile`` writes the ``.mo``
files gaitlab reads at run time (committed, so an installed gaitlab needs no Babel step).
``tests/report/test_report_i18n.py`` fails while a message has no translation or a ``.mo`` is stale.
"""

from __future__ import annotations

import io
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from gaitlab.io.atomic import atomic_path
from gaitlab.report.i18n import DOMAIN, LANGUAGES, LOCALE_DIR

__all__ = ["SOURCES", "compile_catalogues", "extract", "po_path", "read_po", "update_catalogues"]

PACKAGE = Path(__file__).resolve().parent.parent
SOURCES: tuple[str, ...] = (
    "report/i18n.py",
    "report/render.py",
    "report/keytable.py",
    "report/quality.py",
    "report/figures.py",
    "report/compare.py",
    "report/gps.py",
    "report/recorded.py",
    "agreement/report.py",
    "report/templates/agreement.html.j2",
    "report/templates/report.html.j2",
    "report/templates/report.css",
    "batch/index_html.py",
    "batch/history_report.py",
    "batch/templates/index.html.j2",
    "batch/templates/history.html.j2",
    "analyze/video.py",
)
"""Files (relative to the gaitlab package) whose messages the catalogues hold."""
KEYWORDS: dict[str, Any] = {"_": None, "N_": None, "gettext": None, "ngettext": (1, 2)}
JINJA_OPTIONS = {"extensions": "jinja2.ext.i18n", "trimmed": "false", "newstyle_gettext": "true"}


def po_path(language: str, /) -> Path:
    """The ``.po`` file of one language."""
    return LOCALE_DIR / language / "LC_MESSAGES" / f"{DOMAIN}.po"


def _messages() -> Iterator[tuple[str, int, Any, list[str]]]:
    from babel.messages.extract import extract

    for rel in SOURCES:
        path = PACKAGE / rel
        method = "python" if rel.endswith(".py") else "jinja2.ext:babel_extract"
        options = {} if method == "python" else JINJA_OPTIONS
        with path.open("rb") as fh:
            for lineno, message, comments, _context in extract(
                method, fh, keywords=KEYWORDS, options=options
            ):
                yield rel, lineno, message, comments


def extract() -> Any:
    """Every message of :data:`SOURCES` as a Babel ``Catalog`` (the template of the ``.po``)."""
    from babel.messages.catalog import Catalog

    catalog = Catalog(domain=DOMAIN, project="gaitlab", charset="utf-8")
    for rel, lineno, message, comments in _messages():
        if not message or message == "" or (isinstance(message, tuple) and not message[0]):
            continue
        catalog.add(message, None, [(f"gaitlab/{rel}", lineno)], auto_comments=comments)
    return catalog


def read_po(language: str, /) -> Any:
    """One language's catalogue as Babel reads it."""
    from babel.messages.pofile import read_po as babel_read_po

    with po_path(language).open("rb") as fh:
        return babel_read_po(fh, locale=language, domain=DOMAIN)


def update_catalogues() -> list[Path]:
    """Merge the extracted messages into every language's ``.po`` (new ones untranslated)."""
    from babel.messages.catalog import Catalog
    from babel.messages.pofile import write_po

    template = extract()
    written = []
    for language in LANGUAGES:
        if language == "en":
            continue
        path = po_path(language)
        catalog = read_po(language) if path.is_file() else Catalog(locale=language, domain=DOMAIN)
        catalog.update(template, no_fuzzy_matching=True)
        path.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        write_po(buf, catalog, width=100, sort_output=False, include_previous=False)
        with atomic_path(path) as tmp:
            tmp.write_bytes(buf.getvalue())
        written.append(path)
    return written


def compile_catalogues() -> list[Path]:
    """Write each ``.mo`` from its ``.po`` (untranslated and fuzzy messages left out)."""
    from babel.messages.mofile import write_mo

    written = []
    for language in LANGUAGES:
        if language == "en":
            continue
        catalog = read_po(language)
        buf = io.BytesIO()
        write_mo(buf, catalog, use_fuzzy=False)
        mo = po_path(language).with_suffix(".mo")
        with atomic_path(mo) as tmp:
            tmp.write_bytes(buf.getvalue())
        written.append(mo)
    return written


def main(argv: list[str] | None = None) -> int:
    """``python -m gaitlab.report.catalogue update|compile``."""
    args = sys.argv[1:] if argv is None else argv
    if args not in (["update"], ["compile"]):
        print("usage: python -m gaitlab.report.catalogue update|compile", file=sys.stderr)
        return 2
    for path in update_catalogues() if args == ["update"] else compile_catalogues():
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
