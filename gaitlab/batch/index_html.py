"""``index.html`` in the batch output: every session with its key figures and links.

Rendered with Jinja2 and the report's stylesheet (the templates of :mod:`gaitlab.report`
are on the loader path, so the index looks like the reports it links to). Autoescaping is on:
patient ids, notes and file names are text, whatever they hold.
"""

from __future__ import annotations

import datetime as dt
import math
import urllib.parse
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import jinja2

from gaitlab.batch.history import FAILED_FOLDER, FAILURE_FILE, SESSIONS_FOLDER, SessionRecord
from gaitlab.errors import ReportError
from gaitlab.io.atomic import write_text_atomic
from gaitlab.report.i18n import N_, _, active_language, format_date, format_datetime, use_language
from gaitlab.report.keytable import SIDE_LETTERS

if TYPE_CHECKING:
    from gaitlab.batch.run import BatchResult

INDEX_MEASURES: dict[str, str] = {
    "speed_m_s": N_("Speed"),
    "cadence_steps_per_min": N_("Cadence"),
    "step_length_m": N_("Step length"),
    "stance_pct": N_("Stance"),
    "knee_rom_deg": N_("Knee ROM"),
    "trunk_inclination_sagittal_deg": N_("Trunk incl. (+ fwd)"),
}
"""The key figures of the index (issue 7's history measures) with short column labels
(messages of the catalogue); the values are in the report's display units."""


STATUS_NAMES: dict[str, str] = {"done": N_("done"), "skipped": N_("skipped"),
                                 "failed": N_("failed")}
"""A batch's session statuses as the index names them (messages of the catalogue)."""


def template_env() -> jinja2.Environment:
    """The batch templates, with the report's templates (``report.css``) behind them."""
    from gaitlab.report.render import template_environment

    return template_environment(
        [
            jinja2.PackageLoader("gaitlab.batch", "templates"),
            jinja2.PackageLoader("gaitlab.report", "templates"),
        ]
    )


def render_template(name: str, /, **context: Any) -> str:
    """Render one of the batch templates.

    Raises
    ------
    ReportError
        When the template fails.
    """
    try:
        return template_env().get_template(name).render(**context)
    except jinja2.TemplateError as err:
        raise ReportError(f"template {name} failed: {err}") from err


def key_parameters() -> dict[str, Any]:
    """The report's key parameters by ``cycles.csv`` column (label, unit, scale, decimals)."""
    from gaitlab.report.keytable import KEY_PARAMETERS

    return {p.column: p for p in KEY_PARAMETERS}


def display_value(record: SessionRecord, measure: str, /) -> str:
    """A session's mean of one measure in the report's display unit.

    ``left / right`` for a measure the report gives per side (a one-sided problem must not hide
    in a pooled mean), else over both sides.
    """
    from gaitlab.report.keytable import fmt

    param = key_parameters()[measure]

    def one(side: str) -> str:
        value = record.measure(measure, side)
        if value is None or value.n == 0 or not math.isfinite(value.mean):
            return _("n/a")
        return fmt(value.mean * param.scale, param.decimals)

    return f"{one('left')} / {one('right')}" if param.per_side else one("both")


def session_href(record: SessionRecord, /) -> str:
    """The URL of a session folder relative to the batch output folder."""
    return urllib.parse.quote(f"{SESSIONS_FOLDER}/{record.session_key}")


def render_index_html(
    records: Sequence[SessionRecord], /, *, result: BatchResult | None = None,
    language: str | None = None, out: Path | None = None,
) -> str:
    """The index page as HTML text (see the module notes).

    In ``language`` (``en``, ``pt``, ``es``; default the environment's locale, else English).
    With the batch folder ``out``, each failed session links to its ``failed/<key>/`` record.
    """
    with use_language(language):
        return _render_index_html(records, result=result, out=out)


def _failure_href(out: Path | None, key: str | None, /) -> str | None:
    if out is None or key is None or not (out / FAILED_FOLDER / key / FAILURE_FILE).is_file():
        return None
    return urllib.parse.quote(f"{FAILED_FOLDER}/{key}/{FAILURE_FILE}")


def _render_index_html(
    records: Sequence[SessionRecord], /, *, result: BatchResult | None, out: Path | None
) -> str:
    from gaitlab import __version__

    params = key_parameters()
    sides = f"{_(SIDE_LETTERS['left'])} / {_(SIDE_LETTERS['right'])}"
    columns = [
        {"label": _(label), "unit": f"{_(params[m].unit)}, {sides}" if params[m].per_side
         else _(params[m].unit)}
        for m, label in INDEX_MEASURES.items()
        if m in params
    ]
    measures = [m for m in INDEX_MEASURES if m in params]
    sessions = [
        {
            "key": r.session_key,
            "patient": r.patient_id or _("not given"),
            "date": format_date(r.session_date) or _("not given"),
            "protocol": r.protocol or "",
            "notes": r.notes or "",
            "figures": [display_value(r, m) for m in measures],
            "href": session_href(r),
        }
        for r in sorted(
            records, key=lambda r: (r.patient_id or "\uffff", r.session_date or "", r.session_key)
        )
    ]
    failures, missing, batch = [], [], None
    if result is not None:
        failures = [
            {"name": o.name, "origin": o.origin, "reason": o.reason,
             "kept": _failure_href(out, o.key)}
            for o in result.with_status("failed")
        ]
        missing = [
            {"name": o.name, "missing": _(" and ").join(
                _("no {field}").format(field=field) for field in o.missing_metadata
            )}
            for o in result.outcomes
            if o.missing_metadata and o.analysed
        ]
        counts = result.to_dict()["counts"]
        batch = {
            "counts": ", ".join(
                f"{n} {_(STATUS_NAMES.get(status, status))}" for status, n in counts.items()
            ),
            "executor": result.executor,
        }
    return render_template(
        "index.html.j2",
        lang=active_language(),
        title=_("gaitlab — sessions"),
        version=__version__,
        generated=format_datetime(dt.datetime.now(dt.UTC)),
        n_sessions=len(records),
        n_patients=len({r.patient_id for r in records if r.patient_id is not None}),
        columns=columns,
        sessions=sessions,
        failures=failures,
        missing=missing,
        batch=batch,
    )


def write_index_html(
    path: Path, records: Sequence[SessionRecord], /, *, result: BatchResult | None = None,
    language: str | None = None,
) -> None:
    """Write the index page atomically (in ``language``, see :func:`render_index_html`)."""
    write_text_atomic(
        Path(path),
        render_index_html(records, result=result, language=language, out=Path(path).parent),
    )
