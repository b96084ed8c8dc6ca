"""A patient's longitudinal report: the headline measures over the session dates.

For each of the report's key parameters (walking speed, cadence, step length, stance, double
support, step width, knee range of motion, trunk inclination) the report plots the session
means over dates with their 95 % confidence interval, and tabulates for each session the
mean ± SD, the number of valid cycles, the within-session coefficient of variation and the
change from the previous session.

A change is *beyond variability* when it exceeds the minimal detectable change built from the
two sessions' stride-to-stride variability,

    MDC95 = 1.96 · √(SEM₁² + SEM₂²) = 1.96 · √(SD₁²/n₁ + SD₂²/n₂)

(1.96 · √2 · SEM when both sessions have the same SEM),

the half-width of the 95 % confidence interval of the difference of two session means
(Welch), the same criterion as the session report's comparison
(:func:`gaitlab.report.compare.judge_change`). A change is only judged when both sessions have
at least :data:`~gaitlab.report.compare.MIN_CYCLES_TO_JUDGE` valid cycles (otherwise "not enough
cycles to judge"), and never declared beyond variability when the MDC is zero or undefined.
Sessions at walker speeds more than
:data:`~gaitlab.report.compare.WALKER_SPEED_TOLERANCE_M_S` apart are compared with a caveat.
The MDC only removes stride-to-stride noise: day-to-day variability (fatigue, footwear, the
walker's set-up) is not in it, so it is a lower bound on the change that matters; test–retest
MDCs from the literature (e.g. gait speed ≈ 0.1 m/s, Perera et al. 2006) are a stricter
yardstick.
"""

from __future__ import annotations

import datetime as dt
import math
import os
import urllib.parse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab import layout
from gaitlab.batch.history import SESSIONS_FOLDER, HistoryIndex, SessionRecord, rebuild_index
from gaitlab.batch.index_html import render_template
from gaitlab.errors import InputError, OutputError, ReportError
from gaitlab.io.atomic import atomic_path
from gaitlab.report.compare import (
    MIN_CYCLES_TO_JUDGE,
    VERDICTS,
    WALKER_SPEED_TOLERANCE_M_S,
    judge_change,
    mdc95,
    measurement_sd,
    walker_speed_caveat,
    walker_speed_m_s,
)
from gaitlab.report.i18n import (
    _,
    active_language,
    format_date,
    format_datetime,
    resolve_language,
    use_language,
)
from gaitlab.report.keytable import SIDE_NAMES, fmt
from gaitlab.report.uncertainty import (
    MeasurementError,
    cycles_half_width,
    measurement_error_of_run,
)

__all__ = ["TrendPoint", "history_context", "mdc95", "trend", "write_history_report"]


@dataclass(frozen=True)
class TrendPoint:
    """One session's value of one measure (SI units), with its change from the previous one.

    ``verdict`` (a key of :data:`gaitlab.report.compare.VERDICTS`) and ``mdc95`` (NaN when not
    judged) judge ``change``; ``speed_caveat`` names the walker speeds when they differ.
    """

    session_key: str
    date: dt.date
    mean: float
    sd: float
    n: int
    change: float | None = None
    mdc95: float | None = None
    verdict: str | None = None
    prev_n: int | None = None
    walker_speed_m_s: float | None = None
    speed_caveat: str | None = None

    @property
    def ci95(self) -> float:
        """Half-width of the 95 % interval of the session mean over its cycles (NaN for n < 2).

        :func:`gaitlab.report.uncertainty.cycles_half_width`: the report's cycle interval.
        """
        half = cycles_half_width(self.sd, self.n)
        return math.nan if half is None else half

    @property
    def cv_pct(self) -> float:
        """Within-session coefficient of variation, % (NaN when the mean is 0)."""
        return 100.0 * self.sd / abs(self.mean) if self.mean else math.nan

    @property
    def beyond(self) -> bool:
        """Whether the change from the previous session was judged beyond its MDC95."""
        return self.verdict == "beyond"


def trend(records: Sequence[SessionRecord], measure: str, side: str, /) -> list[TrendPoint]:
    """The dated values of one measure over a patient's sessions, oldest first.

    Sessions without a date or without a value of the measure are left out.
    """
    points: list[TrendPoint] = []
    prev_error: MeasurementError | None = None
    dated = [r for r in records if r.session_date]
    dated.sort(key=lambda r: (str(r.session_date), r.session_key))
    for r in dated:
        value = r.measure(measure, side)
        if value is None or value.n == 0 or not math.isfinite(value.mean):
            continue
        day = dt.date.fromisoformat(str(r.session_date)[:10])
        speed = walker_speed_m_s(r.run)
        if not points:
            points.append(TrendPoint(r.session_key, day, value.mean, value.sd, value.n,
                                     walker_speed_m_s=speed))
            prev_error = measurement_error_of_run(r.run)
            continue
        prev = points[-1]
        change = value.mean - prev.mean
        sigma = measurement_sd(prev_error, measurement_error_of_run(r.run), measure, side)
        judged = judge_change(change, prev.sd, prev.n, value.sd, value.n, sigma)
        points.append(
            TrendPoint(
                r.session_key, day, value.mean, value.sd, value.n, change, judged.mdc95,
                verdict=judged.verdict, prev_n=prev.n, walker_speed_m_s=speed,
                speed_caveat=walker_speed_caveat(prev.walker_speed_m_s, speed),
            )
        )
        prev_error = measurement_error_of_run(r.run)
    return points


def _verdict_text(verdict: str | None, n_a: int | None, n_b: int) -> str:
    """The judgement as the table shows it (the cycle counts when there are too few)."""
    if verdict is None:
        return ""
    if verdict == "too few cycles":
        return _("{verdict} (n = {n_a} and {n_b}; at least {min} each)").format(
            verdict=_(VERDICTS[verdict]), n_a=n_a, n_b=n_b, min=MIN_CYCLES_TO_JUDGE
        )
    return _(VERDICTS[verdict])


def _trend_svg(
    series: dict[str, list[TrendPoint]], *, unit: str, scale: float
) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gaitlab.report.figures import svg_markup
    from gaitlab.skeleton import SIDE_COLOURS

    colours = {**SIDE_COLOURS, "both": "#222222"}
    rc = {"svg.fonttype": "none", "svg.hashsalt": "gaitlab", "font.size": 8.0}
    with plt.rc_context(rc):  # type: ignore[arg-type]
        fig, ax = plt.subplots(figsize=(7.0, 2.1), layout="constrained")
        # Left and right are drawn a little apart (a few hours) so that equal values stay visible.
        dodge = {"left": -0.12, "right": 0.12, "both": 0.0}
        dates: set[dt.date] = set()
        for side, points in series.items():
            if not points:
                continue
            dates.update(p.date for p in points)
            x = np.array([p.date for p in points], dtype="datetime64[D]").astype("datetime64[h]")
            x = x + np.timedelta64(round(24 * dodge[side]), "h")
            y = np.array([p.mean * scale for p in points])
            err = np.array([0.0 if math.isnan(p.ci95) else p.ci95 * scale for p in points])
            ax.errorbar(
                x, y, yerr=err, marker="o", ms=4, capsize=3, lw=1.2, color=colours[side],
                label=_(SIDE_NAMES.get(side, side)),
            )
            beyond = np.array([p.beyond for p in points])
            if beyond.any():
                ax.plot(
                    x[beyond], y[beyond], ls="none", marker="o", ms=9, mfc="none",
                    mec="#8a1c00", mew=1.5,
                )
        ticks = sorted(dates)
        if len(ticks) <= 12:
            ax.set_xticks(np.array(ticks, dtype="datetime64[D]"))
            ax.set_xticklabels([format_date(d) or "" for d in ticks])
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        if len(series) > 1:
            ax.legend(loc="best", frameon=False)
        fig.autofmt_xdate()
        return svg_markup(fig)


def history_context(
    patient_id: str, records: Sequence[SessionRecord], /, *, link_base: Path | None = None,
    out: Path | None = None,
) -> dict[str, Any]:
    """Everything the history template shows, as display strings and SVG.

    Parameters
    ----------
    patient_id : str
    records : sequence of SessionRecord
        The patient's sessions.
    link_base : Path, optional
        Folder the report will be written to (links to the session reports are relative to
        it); no links when not given.
    out : Path, optional
        The batch output folder the sessions lie in.
    """
    from gaitlab import __version__
    from gaitlab.report.keytable import KEY_PARAMETERS

    measures: list[dict[str, Any]] = []
    runs = {r.session_key: r.run for r in records}
    for p in KEY_PARAMETERS:
        sides = ("left", "right") if p.per_side else ("both",)
        series = {side: trend(records, p.column, side) for side in sides}
        if not any(series.values()):
            measures.append({"label": p.label, "name": _(p.label), "unit": _(p.unit), "svg": None,
                             "rows": []})
            continue
        rows = []
        for side, points in series.items():
            for q in points:
                rows.append(
                    {
                        "date": q.date.isoformat(),
                        "side": side,
                        "mean": fmt(q.mean * p.scale, p.decimals),
                        "sd": fmt(q.sd * p.scale, p.decimals),
                        "n": q.n,
                        "ci95": fmt(q.ci95 * p.scale, p.decimals),
                        "cv": fmt(q.cv_pct, 1),
                        "change": fmt(
                            None if q.change is None else q.change * p.scale, p.decimals,
                            signed=True,
                        ),
                        "mdc": (
                            fmt(q.mdc95 * p.scale, p.decimals)
                            if q.mdc95 is not None and math.isfinite(q.mdc95) else "—"
                        ),
                        "beyond": q.beyond,
                        "verdict": _verdict_text(q.verdict, q.prev_n, q.n),
                        "speed_caveat": q.speed_caveat or "",
                    }
                )
        rows.sort(key=lambda r: (r["date"], r["side"]))
        for row in rows:  # sorted on the ISO date and the side's key, then shown translated
            row["date"] = format_date(str(row["date"]))
            row["side"] = _(SIDE_NAMES.get(str(row["side"]), str(row["side"])))
        overall = []
        for side, points in series.items():
            if len(points) >= 2:
                a, b = points[0], points[-1]
                sigma = measurement_sd(
                    measurement_error_of_run(runs[a.session_key]),
                    measurement_error_of_run(runs[b.session_key]), p.column, side,
                )
                judged = judge_change(b.mean - a.mean, a.sd, a.n, b.sd, b.n, sigma)
                overall.append(
                    {
                        "side": _(SIDE_NAMES.get(side, side)),
                        "first": format_date(a.date),
                        "last": format_date(b.date),
                        "change": fmt((b.mean - a.mean) * p.scale, p.decimals, signed=True),
                        "mdc": fmt(judged.mdc95 * p.scale, p.decimals),
                        "beyond": judged.beyond,
                        "verdict": _verdict_text(judged.verdict, a.n, b.n),
                        "speed_caveat": walker_speed_caveat(
                            a.walker_speed_m_s, b.walker_speed_m_s
                        ) or "",
                    }
                )
        measures.append(
            {
                "label": p.label,
                "name": _(p.label),
                "unit": _(p.unit),
                "svg": _trend_svg(series, unit=_(p.unit), scale=p.scale),
                "rows": rows,
                "overall": overall,
            }
        )
    sessions = []
    for r in sorted(records, key=lambda r: (r.session_date or "\uffff", r.session_key)):
        href = None
        if link_base is not None and out is not None:
            target = Path(out) / SESSIONS_FOLDER / r.session_key / layout.REPORT_HTML
            href = urllib.parse.quote(os.path.relpath(target, link_base))
        speed = walker_speed_m_s(r.run)
        sessions.append(
            {
                "date": format_date(r.session_date) or _("not given"),
                "walker_speed": "" if speed is None else f"{fmt(speed, 2)} m/s",
                "protocol": r.protocol or "",
                "notes": r.notes or "",
                "key": r.session_key,
                "href": href,
            }
        )
    return {
        "lang": active_language(),
        "na": _("n/a"),
        "title": _("Gait history — patient {patient}").format(patient=patient_id),
        "patient": patient_id,
        "version": __version__,
        "generated": format_datetime(dt.datetime.now(dt.UTC)),
        "n_sessions": len(records),
        "n_undated": sum(1 for r in records if not r.session_date),
        "sessions": sessions,
        "measures": measures,
        "min_cycles": MIN_CYCLES_TO_JUDGE,
        "speed_tolerance": fmt(WALKER_SPEED_TOLERANCE_M_S, 2),
    }


def write_history_report(
    out: Path,
    patient_id: str,
    dest: Path,
    /,
    *,
    rebuild: bool = False,
    overwrite: bool = True,
    language: str | None = None,
) -> Path:
    """Render a patient's history from a batch output folder to HTML or PDF.

    Parameters
    ----------
    out : Path
        The batch output folder (or its ``gaitlab-history.sqlite``).
    patient_id : str
        The patient's id, verbatim.
    dest : Path
        ``.html`` or ``.pdf`` file to write (atomically).
    rebuild : bool
        Rebuild the database from the session folders first.
    overwrite : bool
        Replace an existing ``dest``.
    language : {"en", "pt", "es"}, optional
        The page's language (default the environment's locale, else English).

    Returns
    -------
    Path
        ``dest``.

    Raises
    ------
    ReportError
        When the patient has no session in the index.
    OutputError
        When ``dest`` cannot be written.
    """
    language = resolve_language(language)
    out, dest = Path(out), Path(dest)
    folder = out.parent if out.suffix == ".sqlite" else out
    if dest.suffix.lower() not in (".html", ".htm", ".pdf"):
        raise InputError(f"history --out {dest} must end in .html or .pdf")
    if dest.exists() and not overwrite:
        raise OutputError(f"history report {dest} exists (pass --overwrite to replace it)")
    if rebuild:
        rebuild_index(folder)
    with HistoryIndex(out, create=False) as index:
        records = index.sessions(patient_id)
        known = index.patients()
    if not records:
        shown = ", ".join(repr(p) for p in known[:10]) or "none"
        raise ReportError(
            f"no session of patient {patient_id!r} in {folder} (patients: {shown})"
        )
    dest_dir = dest.parent if str(dest.parent) else Path(".")
    with use_language(language):
        context = history_context(patient_id, records, link_base=dest_dir.resolve(), out=folder)
        html = render_template("history.html.j2", **context)
    try:
        dest_dir.mkdir(parents=True, exist_ok=True)
        with atomic_path(dest) as tmp:
            if dest.suffix.lower() == ".pdf":
                from gaitlab.report.render import render_pdf

                tmp.write_bytes(render_pdf(html))
            else:
                tmp.write_text(html, encoding="utf-8")
    except OSError as err:
        raise OutputError(f"cannot write history report {dest}: {err.strerror or err}") from err
    return dest
