"""The physician's report: HTML and PDF from one template, norms, comparison, anonymization.

Public names::

    write_report(session_folder, *, norms=None, compare=(), anonymize=False, ...)
    load_norms(path_or_name), build_norms(sessions, *, population, source)
    convert_schwartz_file(source_json, out_dir)

See :mod:`gaitlab.report.render` for the report's content and :mod:`gaitlab.report.norms` for
the norms file format.
"""

from __future__ import annotations

from gaitlab.report.norms import Norms, build_norms, convert_schwartz_file, load_norms, write_norms
from gaitlab.report.render import ReportResult, build_context, render_html, render_pdf, write_report
from gaitlab.report.session import Session, load_session

__all__ = [
    "Norms",
    "ReportResult",
    "Session",
    "build_context",
    "build_norms",
    "convert_schwartz_file",
    "load_norms",
    "load_session",
    "render_html",
    "render_pdf",
    "write_norms",
    "write_report",
]
