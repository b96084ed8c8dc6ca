"""The physician's report: one template, a self-contained HTML page and a PDF made from it.

The PDF is the same HTML printed by WeasyPrint.
:func:`build_context` turns a session folder into plain display values (every number already
formatted with its unit), :func:`render_html` fills the template, :func:`render_pdf` prints
that same HTML, and :func:`write_report` writes both atomically.
"""

from __future__ import annotations

import datetime as _dt
import logging
import math
import os
import re
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jinja2
import numpy as np
import pandas as pd
from markupsafe import Markup

from gaitlab import layout, skeleton
from gaitlab.errors import OutputError, ReportError
from gaitlab.io.atomic import atomic_path, check_output_path
from gaitlab.report import anonymize as anon
from gaitlab.report import figures
from gaitlab.report.compare import (
    MIN_CYCLES_TO_JUDGE,
    change_table,
    interval_days,
    order_earlier,
    walker_speed_caveat,
    walker_speed_m_s,
)
from gaitlab.report.gps import GPS_VARIABLES, gait_scores
from gaitlab.report.i18n import (
    N_,
    _,
    active_language,
    format_date,
    format_datetime,
    ngettext,
    resolve_language,
    use_language,
)
from gaitlab.report.keytable import KEY_PARAMETERS, SIDE_LETTERS, SIDE_NAMES, fmt, key_rows, stat
from gaitlab.report.norms import (
    CURVE_VARIABLES,
    PARAMETER_UNITS,
    Norms,
    load_norms,
)
from gaitlab.report.quality import (
    caveat_text,
    finite_number,
    group_name,
    group_quality,
    low_confidence_groups,
    missing_reason,
)
from gaitlab.report.recorded import (
    calibration_source_text,
    calibration_text,
    camera_names,
    curve_title,
    despike_text,
    filter_text,
    reason_text,
    speed_source_text,
    training_data_text,
    unmeasured_by_variable,
    warning_text,
)
from gaitlab.report.session import Session, load_session
from gaitlab.report.uncertainty import measurement_error_of_run
from gaitlab.run_record import RunRecord
from gaitlab.skeleton import MARKER_MODEL_CURVES

log = logging.getLogger(__name__)

TEMPLATES_ENV = "GAITLAB_REPORT_TEMPLATES"
"""Environment variable naming a folder of templates that override the packaged ones."""
TEMPLATE_NAME = "report.html.j2"

# What makes a report "built on poor data" (stated in a banner at the top of the report).
MIN_VALID_CYCLES_PER_SIDE = 3
MIN_VALID_FRACTION = 0.5
MAX_DROPPED_FRACTION = 0.10
MIN_MEAN_CONF = 0.5

DETAIL_COLUMNS: tuple[tuple[str, str, str, float, int], ...] = (
    # (cycles.csv column, short header, unit, scale, decimals); headers and "st/min" are
    # messages of the catalogue, shown translated
    ("start_s", N_("Start"), "s", 1.0, 2),
    ("stride_time_s", N_("Stride"), "s", 1.0, 3),
    ("cadence_steps_per_min", N_("Cadence"), N_("st/min"), 1.0, 1),
    ("stance_pct", N_("Stance"), "%", 1.0, 1),
    ("double_support_pct", N_("DblSup"), "%", 1.0, 1),
    ("step_length_m", N_("StepL"), "cm", 100.0, 1),
    ("stride_length_m", N_("StrideL"), "cm", 100.0, 1),
    ("step_width_m", N_("StepW"), "cm", 100.0, 1),
    ("speed_m_s", N_("Speed"), "m/s", 1.0, 2),
    ("knee_rom_deg", N_("KneeROM"), "°", 1.0, 1),
    ("thigh_rom_deg", N_("ThighROM"), "°", 1.0, 1),
    ("trunk_inclination_sagittal_deg", N_("Trunk"), "°", 1.0, 1),
    ("mean_conf", N_("Conf"), "0-1", 1.0, 2),
)
"""Columns of the per-cycle detail table."""
DETAIL_LABELS: tuple[str, ...] = (
    N_("cycle start"), N_("stride time"), N_("cadence"), N_("stance"), N_("double support"),
    N_("step length"), N_("stride length"), N_("step width"), N_("speed"),
    N_("knee range of motion"), N_("thigh range of motion"), N_("trunk inclination (sagittal)"),
    N_("mean keypoint confidence"),
)

SUMMARY_PARAMETERS: tuple[tuple[str, str, str, float, int], ...] = (
    ("stride_time_s", N_("Stride time"), "s", 1.0, 3),
    ("step_time_s", N_("Step time"), "s", 1.0, 3),
    ("cadence_steps_per_min", N_("Cadence"), N_("steps/min"), 1.0, 1),
    ("stance_pct", N_("Stance"), N_("% cycle"), 1.0, 1),
    ("swing_pct", N_("Swing"), N_("% cycle"), 1.0, 1),
    ("double_support_pct", N_("Double support"), N_("% cycle"), 1.0, 1),
    ("single_support_pct", N_("Single support"), N_("% cycle"), 1.0, 1),
    ("step_length_m", N_("Step length"), "cm", 100.0, 1),
    ("stride_length_m", N_("Stride length"), "cm", 100.0, 1),
    ("step_width_m", N_("Step width"), "cm", 100.0, 1),
    ("speed_m_s", N_("Speed"), "m/s", 1.0, 2),
    ("knee_rom_deg", N_("Knee ROM"), "°", 1.0, 1),
    ("knee_flexion_max_deg", N_("Peak knee flexion"), "°", 1.0, 1),
    ("knee_flexion_max_timing_pct", N_("Timing of peak knee flexion"), N_("% cycle"), 1.0, 1),
    ("hip_rom_deg", N_("Hip ROM"), "°", 1.0, 1),
    ("thigh_rom_deg", N_("Thigh ROM"), "°", 1.0, 1),
    ("ankle_rom_deg", N_("Ankle ROM"), "°", 1.0, 1),
    ("pelvic_obliquity_rom_deg", N_("Pelvic obliquity ROM"), "°", 1.0, 1),
    ("trunk_inclination_sagittal_deg", N_("Trunk inclination, sagittal"), "°", 1.0, 1),
    ("trunk_inclination_frontal_deg", N_("Trunk inclination, frontal"), "°", 1.0, 1),
    ("shoulder_flexion_rom_deg", N_("Shoulder flexion ROM"), "°", 1.0, 1),
    ("elbow_flexion_rom_deg", N_("Elbow flexion ROM"), "°", 1.0, 1),
)
"""Rows of the per-side spatio-temporal detail table (labels and units shown translated)."""
SIGNED_PARAMETERS = frozenset({"trunk_inclination_sagittal_deg", "trunk_inclination_frontal_deg"})
"""Parameters that may be negative or near zero: no coefficient of variation for them."""


@dataclass(frozen=True)
class ReportResult:
    """What :func:`write_report` wrote."""

    html_path: Path | None
    pdf_path: Path | None
    pseudonym: str | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)


# --- helpers ------------------------------------------------------------------------------


def _duration(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return _("not available")
    total = round(seconds)
    minutes, secs = divmod(total, 60)
    return f"{minutes} min {secs:02d} s" if minutes else f"{fmt(seconds, 1)} s"


def _models(run: RunRecord) -> list[dict[str, str]]:
    out = []
    for m in run.models:
        sha = str(m.get("sha256") or "")
        out.append({
            "name": str(m.get("name") or _("unnamed")),
            "version": str(m.get("version") or _("not available")),
            "sha256": sha[:12] if sha else _("not available"),
            "training_data": (
                training_data_text(str(m["training_data"])) if m.get("training_data")
                else _("not stated")
            ),
        })
    return out


def _walker(run: Mapping[str, Any]) -> str:
    """The walker as run.json describes it: its own entry, else the cameras and calibration."""
    if run.get("walker"):
        return str(run["walker"])
    inp = run.get("input")
    if not isinstance(inp, dict) or not inp.get("cameras"):
        return _("not recorded")
    text = _("cameras: {cameras}").format(cameras=camera_names(inp["cameras"]))
    if inp.get("missing_cameras"):
        text += " " + _("(missing: {cameras})").format(
            cameras=camera_names(inp["missing_cameras"])
        )
    if inp.get("calibration_source"):
        text += "; " + _("calibration {source}").format(
            source=calibration_source_text(inp["calibration_source"])
        )
    return text


def _warnings(session: Session) -> list[str]:
    seen: dict[str, None] = {}
    for src in (session.run.warnings, session.summary.get("warnings")):
        if isinstance(src, list):
            for w in src:
                seen.setdefault(warning_text(str(w)), None)
    return list(seen)


def _quality(session: Session) -> dict[str, Any]:
    """Section 3 (data quality) as display values.

    Frame counts, confidence overall and by body part, valid cycles and why the others were
    rejected, the analysis' warnings, and the poor-data findings for the banner at the top.
    """
    cycles = session.cycles
    counts = _frame_counts(session.run)
    conf = session.run.mean_conf
    conf_source = "run.json"
    if conf is None and "mean_conf" in cycles and cycles["mean_conf"].notna().any():
        conf = float(cycles["mean_conf"].mean())
        conf_source = _("mean over cycles")
    per_side = {}
    for side in ("left", "right"):
        rows = cycles[cycles["side"] == side]
        per_side[side] = {"valid": int(rows["valid"].sum()), "total": len(rows)}
    min_conf = _conf_threshold(session)
    return {
        "analysed": _count_text(counts["analysed"]),
        "dropped": _count_text(counts["dropped"]),
        "dropped_what": counts["dropped_what"],
        "nobody": fmt(counts["nobody"], 0) if counts["nobody"] is not None else None,
        "unmatched": _count_text(counts["unmatched"]),
        "mean_conf": fmt(conf, 2) if conf is not None else _("not available"),
        "mean_conf_source": conf_source if conf is not None else "",
        "conf_threshold": fmt(min_conf, 2),
        "groups": _group_rows(session, threshold=min_conf),
        "per_side": per_side,
        "n_valid": int(cycles["valid"].sum()),
        "n_total": len(cycles),
        "reasons": _rejection_reasons(cycles),
        "measures": _measure_cycles(session),
        "knee_sources": _knee_sources(session.run),
        "warnings": _warnings(session),
        "poor": _poor_data(session, counts, per_side, conf=conf, min_conf=min_conf),
    }


def _measure_cycles(session: Session, /) -> list[dict[str, Any]]:
    """How many valid cycles each measure rests on, per side, and why the others leave it out.

    The first row is the cycles' timing and steps (every valid cycle); then each angle the
    session measures or names in ``cycles.csv``'s ``unmeasured``. [] for a ``cycles.csv``
    written before it had that column.
    """
    cycles = session.valid_cycles
    if "unmeasured" not in cycles:
        return []
    left_out = [unmeasured_by_variable(text) for text in cycles["unmeasured"].tolist()]
    sides = cycles["side"].to_numpy(str)
    measured: set[str] = set()
    if session.curves is not None:
        curves = session.curves[np.isfinite(session.curves["mean"].to_numpy(np.float64))]
        measured = set(curves["variable"].astype(str))
    rows: list[dict[str, Any]] = [{
        "name": _("Events, timing and steps"),
        **{str(side): int(np.sum(sides == side)) for side in skeleton.SIDES},
        "why": "",
    }]
    for variable in CURVE_VARIABLES:
        reasons: Counter[str] = Counter(r[variable] for r in left_out if variable in r)
        if variable not in measured and not reasons:
            continue
        counts: dict[str, Any] = {
            side: int(sum(1 for r, s in zip(left_out, sides, strict=True)
                          if s == side and variable not in r))
            for side in skeleton.SIDES
        }
        why = "; ".join(
            _("{reason}: {n} cycle(s)").format(reason=reason, n=n)
            for reason, n in reasons.most_common(2)
        )
        rows.append({"name": curve_title(variable), **counts, "why": why})
    return rows


def _knee_sources(run: Mapping[str, Any], /) -> list[str]:
    """Per side, where the knees came from (``run.json``'s ``knees``); [] when unrecorded."""
    knees = run.get("knees")
    fractions = knees.get("source_fraction") if isinstance(knees, dict) else None
    if not isinstance(fractions, dict):
        return []
    lines = []
    for side in skeleton.SIDES:
        by_source = fractions.get(side)
        if not isinstance(by_source, dict):
            continue
        parts = [
            _(message).format(pct=fmt(100 * value, 0))
            for source, message in KNEE_SOURCE_NAMES.items()
            if (value := finite_number(by_source.get(source))) is not None and value > 0
        ]
        if parts:
            lines.append(_("Knee, {side}: {sources}.").format(
                side=_(SIDE_NAMES[side]), sources=", ".join(parts)
            ))
    return lines


KNEE_SOURCE_NAMES: dict[str, str] = {
    "leg_depth": N_("where the thigh in the posture camera's depth meets the shank in the gait "
                    "camera's in {pct} % of frame sets"),
    "shank_depth": N_("from the shank in the gait camera's depth in {pct} % of frame sets"),
    "lifted": N_("from the 3D-Stage in {pct} % of frame sets"),
    "none": N_("not found in {pct} % of frame sets"),
}
"""``run.json``'s knee sources (:data:`gaitlab.pose.shank.KNEE_SOURCES`) as the report says them."""


def _count_text(value: float | None, /) -> str:
    return fmt(value, 0) if value is not None else _("not available")


def _frame_counts(run: Mapping[str, Any], /) -> dict[str, Any]:
    """Frame sets analysed, with nobody, dropped and unmatched, from ``run.json`` (None: absent).

    ``gaitlab analyze`` counts dropped images (4 streams per frame set); the contract's
    ``dropped`` counts frame sets. Either is accepted, and ``dropped_what`` says which.
    """
    sets_doc = run.get("frame_sets")
    sets: dict[str, Any] = sets_doc if isinstance(sets_doc, dict) else {}
    dropped_images = finite_number(sets.get("dropped_images"))
    return {
        "analysed": finite_number(sets.get("analysed")),
        "nobody": finite_number(sets.get("with_nobody")),
        "dropped": (
            dropped_images if dropped_images is not None else finite_number(sets.get("dropped"))
        ),
        "dropped_what": "images" if dropped_images is not None else "frame sets",
        "unmatched": finite_number(sets.get("unmatched_images", sets.get("unmatched"))),
    }


def _rejection_reasons(cycles: pd.DataFrame, /) -> list[tuple[str, int]]:
    """Why cycles were rejected, with how many each reason hit, most frequent first."""
    reasons: Counter[str] = Counter()
    if "invalid_reason" in cycles:
        for reason in cycles.loc[~cycles["valid"], "invalid_reason"]:
            for part in str(reason).split(";"):
                part = reason_text(part.strip())
                reasons[part or _("no reason given")] += 1
    else:
        reasons.update({_("no reason given"): int((~cycles["valid"]).sum())})
    return sorted(reasons.items(), key=lambda kv: (-kv[1], kv[0]))


def _poor_data(
    session: Session,
    counts: dict[str, Any],
    per_side: dict[str, dict[str, int]],
    /,
    *,
    conf: float | None,
    min_conf: float,
) -> list[str]:
    """The findings that make this report "built on poor data" (the banner at its top)."""
    cycles = session.cycles
    n_valid = int(cycles["valid"].sum())
    n_total = len(cycles)
    poor: list[str] = []
    if n_valid == 0:
        poor.append(_(
            "No valid gait cycle in this session: no parameter, curve or normal-range comparison "
            "can be reported."
        ))
    else:
        few = {
            "left": N_("Only {n} valid left cycle(s) (fewer than {min}): left values are "
                       "unreliable."),
            "right": N_("Only {n} valid right cycle(s) (fewer than {min}): right values are "
                        "unreliable."),
        }
        for side in ("left", "right"):
            if per_side[side]["valid"] < MIN_VALID_CYCLES_PER_SIDE:
                poor.append(_(few[side]).format(
                    n=per_side[side]["valid"], min=MIN_VALID_CYCLES_PER_SIDE
                ))
        if n_total and n_valid / n_total < MIN_VALID_FRACTION:
            poor.append(_("Only {valid} of {total} cycles ({pct} %) are valid.").format(
                valid=n_valid, total=n_total, pct=f"{100 * n_valid / n_total:.0f}"
            ))
    analysed, dropped, nobody = counts["analysed"], counts["dropped"], counts["nobody"]
    if analysed is not None and dropped is not None and analysed + dropped > 0:
        per_set = 4 if counts["dropped_what"] == "images" else 1
        frac = dropped / (per_set * analysed + dropped)
        if frac > MAX_DROPPED_FRACTION:
            message = (
                N_("{pct} % of the images were dropped (more than {max} %).")
                if counts["dropped_what"] == "images"
                else N_("{pct} % of the frame sets were dropped (more than {max} %).")
            )
            poor.append(_(message).format(
                pct=f"{100 * frac:.0f}", max=f"{100 * MAX_DROPPED_FRACTION:.0f}"
            ))
    if analysed and nobody is not None and nobody / analysed > MAX_DROPPED_FRACTION:
        poor.append(_("Nobody was detected in {pct} % of the frame sets.").format(
            pct=f"{100 * nobody / analysed:.0f}"
        ))
    metrics_error = session.run.metrics_error
    if metrics_error:
        poor.append(_("The gait metrics failed: {error}").format(error=metrics_error))
    if conf is not None and conf < min_conf:
        poor.append(_("Mean keypoint confidence is low ({conf}, below {min}).").format(
            conf=fmt(conf, 2), min=fmt(min_conf, 2)
        ))
    return poor


def _group_rows(session: Session, /, *, threshold: float) -> list[dict[str, Any]]:
    """The data-quality table by body part (:mod:`gaitlab.report.quality`); [] when unrecorded.

    A left/right pair gets a row per side where ``run.json`` records the sides (one side's weak
    knee is not hidden in the pair's mean), else one row.
    """
    def conf_text(value: float | None) -> str:
        return fmt(value, 2) if value is not None else _("not available")

    def found_text(value: float | None) -> str:
        return f"{fmt(100 * value, 0)} %" if value is not None else _("not available")

    rows = []
    for g in group_quality(session.run, threshold=threshold).values():
        names = skeleton.KEYPOINT_GROUPS[g.group]
        row = {"label": g.group, "name": group_name(g.group), "side": "", "side_name": ""}
        if len(g.by_side) < len(skeleton.SIDES):
            rows.append({**row, "keypoints": ", ".join(names), "mean_conf": conf_text(g.mean_conf),
                         "found": found_text(g.found_fraction), "low": g.low})
            continue
        for side, (conf, found) in g.by_side.items():
            rows.append({
                **row, "side": side, "side_name": _(SIDE_NAMES[side]),
                "keypoints": ", ".join(n for n in names
                                       if n.startswith(skeleton.SIDE_PREFIX[side])),
                "mean_conf": conf_text(conf), "found": found_text(found),
                "low": side in g.low_sides,
            })
    return rows


def _conf_threshold(session: Session, /) -> float:
    """The confidence a cycle had to reach (``run.json``'s ``min_cycle_conf``).

    The confidence scale is the pose model's: analyze records the threshold it used for it;
    :data:`MIN_MEAN_CONF` for a session that does not say.
    """
    recorded = session.run.min_cycle_conf
    return MIN_MEAN_CONF if recorded is None else recorded


def _side_summary(session: Session) -> tuple[list[dict[str, Any]], list[str]]:
    """Section 5's per-side table, and one line per parameter left out for having no value.

    A side without a value shows "n/a" (never "n/a ± n/a"); a parameter without a value on
    either side is left out of the table, and the line says why (the keypoints it needs were
    not found, when ``run.json`` says so).
    """
    valid = session.valid_cycles
    groups = group_quality(session.run, threshold=_conf_threshold(session))
    rows, not_reported = [], []
    for column, label, unit, scale, dec in SUMMARY_PARAMETERS:
        if column not in session.cycles:
            continue
        stats = [stat(valid, column, side) for side in ("left", "right")]
        if not any(s.available for s in stats):
            why = (
                _no_pelvis_frame(session, column)
                or missing_reason(column, groups)
                or _("no valid cycle with a value")
            )
            not_reported.append(_("{label} not reported: {why}.").format(label=_(label), why=why))
            continue
        cells = []
        for s in stats:
            # CV only for quantities on a ratio scale: an angle that crosses zero has none.
            ratio_scale = column not in SIGNED_PARAMETERS
            cv = (
                100 * s.sd / abs(s.mean)
                if ratio_scale and s.available and s.mean != 0 and s.n > 1
                else math.nan
            )
            cells.append({
                "mean": fmt(s.mean * scale, dec),
                "sd": fmt(s.sd * scale, dec),
                "mean_sd": (
                    f"{fmt(s.mean * scale, dec)} ± {fmt(s.sd * scale, dec)}" if s.available
                    else _("n/a")
                ),
                "cv": fmt(cv, 1) if ratio_scale else "—",
                "n": s.n,
            })
        rows.append({"label": _(label), "unit": _(unit), "cells": cells})
    return rows, not_reported


def _detail_rows(session: Session, scrub: Scrub) -> tuple[list[dict[str, Any]], list[str]]:
    """Per-cycle rows as fixed-width text lines (and the two header lines).

    The columns are aligned in monospace text, in blocks of rows, rather than a table cell per
    number: WeasyPrint's layout time grows with the number of table cells, and a long session
    has hundreds of cycles × 15 numbers (measured: docs/measurements.md).
    """
    cycles = session.cycles.sort_values(["start_s", "side"], kind="stable")
    cols = [c for c in DETAIL_COLUMNS if c[0] in cycles]
    cells = [
        [fmt(v * c[3], c[4]) for v in cycles[c[0]].to_numpy(dtype=np.float64)] for c in cols
    ]
    numbers = [str(n) for n in cycles["cycle"].to_numpy()]
    heads = [(_(c[1]), _(c[2])) for c in cols]
    widths = [max(len(h), len(u) + 2, *(len(x) for x in col)) for (h, u), col in
              zip(heads, cells, strict=True)]
    cycle_head = _("Cycle")
    cycle_w = max(len(cycle_head), *(len(n) for n in numbers)) if numbers else len(cycle_head)
    head1 = cycle_head.rjust(cycle_w) + "".join(
        "  " + h.rjust(w) for (h, _u), w in zip(heads, widths, strict=True))
    head2 = "".rjust(cycle_w) + "".join(
        "  " + f"({u})".rjust(w) for (_h, u), w in zip(heads, widths, strict=True))
    sides = cycles["side"].to_numpy()
    valid = cycles["valid"].to_numpy(bool)
    reason = (
        cycles["invalid_reason"].to_numpy() if "invalid_reason" in cycles else [""] * len(cycles)
    )
    out = []
    for i in range(len(cycles)):
        text = numbers[i].rjust(cycle_w) + "".join(
            "  " + col[i].rjust(w) for col, w in zip(cells, widths, strict=True))
        out.append({
            "side": "L" if sides[i] == "left" else "R",
            "side_letter": _(SIDE_LETTERS.get(str(sides[i]), "R")),
            "text": text,
            "valid": bool(valid[i]),
            "reason": (
                "" if valid[i] else scrub(reason_text(str(reason[i])) or _("no reason given"))
            ),
        })
    return out, [head1, head2]


PAGE_MARGINS_MM: tuple[float, float, float, float] = (14.0, 12.0, 16.0, 12.0)
"""The printed page's margins (top, right, bottom, left), A4; report.css's ``@page`` reads them."""
PRINT_TEXT_WIDTH_PT: float = (
    (210.0 - PAGE_MARGINS_MM[1] - PAGE_MARGINS_MM[3]) / 25.4 * 72.0 - 6.0
)
"""Width of the printed page's text: A4 less the side margins and a detail block's padding."""
MONO_ADVANCE_EM: float = 0.602
"""Advance width of one character of DejaVu Sans Mono / Liberation Mono, in em."""


def detail_font_pt(heads: Sequence[str], words: dict[str, str], /) -> float:
    """The printed size of the per-cycle detail text, so that its widest line fits the page.

    A language with longer column names makes longer lines; the text is made smaller rather
    than cut at the page's edge (at most 7 pt, the print size).
    """
    widest_word = max(len(words["valid"]), len(words["yes"]), len(words["no"]))
    chars = 3 + max((len(h) for h in heads), default=0) + 2 + widest_word
    return min(7.0, math.floor(10 * PRINT_TEXT_WIDTH_PT / (MONO_ADVANCE_EM * chars)) / 10)


def _toe_off(session: Session) -> dict[str, float]:
    out = {}
    for side in ("left", "right"):
        s = stat(session.valid_cycles, "stance_pct", side)
        if s.available:
            out[side] = s.mean
    return out


def _load_templates(templates_dir: Path | str | None) -> jinja2.Environment:
    loaders: list[jinja2.BaseLoader] = []
    folder = templates_dir or os.environ.get(TEMPLATES_ENV)
    if folder:
        folder = Path(folder)
        if not folder.is_dir():
            raise ReportError(f"report templates folder {folder} not found")
        loaders.append(jinja2.FileSystemLoader(str(folder)))
    loaders.append(jinja2.PackageLoader("gaitlab.report", "templates"))
    return template_environment(loaders)


def template_environment(loaders: Sequence[jinja2.BaseLoader], /) -> jinja2.Environment:
    """The Jinja2 environment of gaitlab's pages: the first of ``loaders`` holding a template.

    HTML-escaped, strict about undefined names, with the side colours ``report.css`` reads and
    the report's messages (:func:`install_translations`).
    """
    env = jinja2.Environment(
        loader=jinja2.ChoiceLoader(list(loaders)),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.globals["side_colours"] = skeleton.SIDE_COLOURS  # report.css reads them
    env.globals["page_footer_css"] = page_footer_css
    env.globals["page_margins_css"] = " ".join(f"{m:g}mm" for m in PAGE_MARGINS_MM)
    install_translations(env)
    return env


def page_footer_css() -> Markup:
    """The page footer as a CSS ``content`` value, from one message: "page 2 of 5".

    The translated message is split at its two placeholders, which become CSS counters; the
    text between them is quoted for CSS.
    """
    message = _("page %(page)s of %(pages)s")
    parts = re.split(r"%\((page|pages)\)s", message)
    out = []
    for k, part in enumerate(parts):
        if k % 2:
            out.append(f"counter({part})")
        elif part:
            out.append('"' + part.replace("\\", "\\\\").replace('"', '\\"') + '"')
    return Markup(" ".join(out))


def install_translations(env: jinja2.Environment, /) -> None:
    """Give a template environment the report's messages (:mod:`gaitlab.report.i18n`).

    Jinja2's i18n extension, newstyle: ``{{ _("…%(name)s", name=value) }}`` escapes ``value``
    under autoescaping and a literal percent sign is written ``%%``; the language is the one in
    use (:func:`gaitlab.report.i18n.use_language`) when the template renders. A message held in
    a variable (a parameter's label) is translated with the ``translate`` filter, unformatted.
    """
    from gaitlab.report.i18n import ngettext

    env.add_extension("jinja2.ext.i18n")
    env.install_gettext_callables(  # type: ignore[attr-defined]
        gettext=_, ngettext=ngettext, newstyle=True
    )
    env.filters["translate"] = _


# --- context ------------------------------------------------------------------------------

Scrub = Callable[[str], str]
"""Removes identifying text from a display string (the identity when not anonymizing)."""


def build_context(
    session: Session,
    /,
    *,
    norms: Norms | None = None,
    norms_requested: str | None = None,
    earlier: Sequence[Session] = (),
    anonymize: bool = False,
    pseudonym_key: str | None = None,
    trunk_signal: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> dict[str, Any]:
    """Everything the template shows, as display strings and SVG markup.

    The steps, each a function of this module: :func:`_anonymizer` (pseudonym and scrubber),
    :func:`_header`, :func:`_quality_display`, :func:`_norms_display`, :func:`_key_findings`,
    :func:`_earlier_labels`, :func:`_curve_items` and :func:`_curve_legend`,
    :func:`_comparison`, then the figures over the session, the detail tables and
    :func:`_method`.

    Parameters
    ----------
    session : Session
        The session to report.
    norms : Norms, optional
        Normative bands and parameter ranges; none shown when None.
    norms_requested : str, optional
        What the user asked for (for the note when norms is None).
    earlier : sequence of Session
        Earlier sessions to compare with.
    anonymize : bool
        Replace the patient identifier by a pseudonym and remove every identifying text.
    pseudonym_key : str, optional
        Secret for stable pseudonyms (see :func:`gaitlab.report.anonymize.pseudonym`).
    trunk_signal : (time_s, sagittal_deg, frontal_deg), optional
        Continuous trunk inclination for the over-time plot.
    """
    earlier = order_earlier(earlier)
    pseudonym, scrub = _anonymizer(
        session, earlier, anonymize=anonymize, pseudonym_key=pseudonym_key
    )
    header = _header(session, pseudonym=pseudonym, anonymize=anonymize, scrub=scrub)
    quality = _quality_display(session, scrub)
    has_valid = not session.valid_cycles.empty
    norms_note, norms_info = _norms_display(norms, norms_requested, anonymize=anonymize)
    overlays = _earlier_labels(session, earlier, anonymize=anonymize)
    toe_off = _toe_off(session)
    curve_items, curves_not_reported, missing_band = _curve_items(
        session, norms, overlays, toe_off=toe_off
    )
    side_rows, side_not_reported = _side_summary(session) if has_valid else ([], [])
    detail_rows, detail_cols = _detail_rows(session, scrub)
    words = {"valid": _("Valid"), "yes": _("yes"), "no": _("no"), "excluded": _("excluded")}
    title_id = pseudonym if anonymize else (session.patient_id or "")
    return {
        "lang": active_language(),
        "not_available": _("not available"),
        "na": _("n/a"),
        "title": _("Gait analysis report") + (f" — {title_id}" if title_id else ""),
        # an anonymized report carries no date at all: a same-day report would give it away
        "generated": None if anonymize else format_datetime(_dt.datetime.now(_dt.UTC)),
        "anonymized": anonymize,
        "header": header,
        "quality": quality,
        "poor": quality["poor"],
        "has_valid": has_valid,
        **_key_findings(session, norms),
        "scores": _scores(session, norms) if has_valid else None,
        "speed_source": _speed_source(session, scrub),
        "norms": norms_info,
        "norms_note": norms_note,
        "missing_band": missing_band,
        "curves": curve_items,
        "curves_not_reported": curves_not_reported,
        "curve_legend": _curve_legend(norms, overlays) if has_valid else None,
        "toe_off": {s: fmt(v, 1) for s, v in toe_off.items()},
        "comparison": _comparison(session, overlays),
        "side_summary": side_rows,
        "side_summary_not_reported": side_not_reported,
        "detail_head": detail_cols,
        "detail_legend": ", ".join(
            f"{_(c[1])} = {_(lbl)}" for c, lbl in zip(DETAIL_COLUMNS, DETAIL_LABELS, strict=True)
        ),
        "detail_words": words,
        "video": None,  # write_report adds the overlay video's link and stills
        "detail_rows": detail_rows,
        "detail_font_pt": detail_font_pt(detail_cols, words),
        "trunk_svg": figures.trunk_figure(cycles=session.cycles, signal=trunk_signal),
        "timeline_svg": figures.timeline_figure(
            events=session.events, cycles=session.cycles, duration_s=session.duration_s
        ),
        "method": _method(session, scrub),
        "colours": skeleton.SIDE_COLOURS,
    }


def _anonymizer(
    session: Session,
    earlier: Sequence[Session],
    /,
    *,
    anonymize: bool,
    pseudonym_key: str | None,
) -> tuple[str | None, Scrub]:
    """The pseudonym (None when not anonymizing) and the scrubber of identifying text.

    The identifying strings are every session's patient id, paths, names, folders and dates.
    """
    if not anonymize:
        return None, lambda text: text
    info = session.session_info
    secrets = anon.identifying_strings(
        patient_ids=[session.patient_id, *(e.patient_id for e in earlier)],
        paths=[
            info.get("path"),
            info.get("name"),
            *(e.session_info.get("name") for e in earlier),
            str(session.folder.resolve()),
            *(e.session_info.get("path") for e in earlier),
            *(str(e.folder.resolve()) for e in earlier),
        ],
        dates=[session.session_date, *(e.session_date for e in earlier)],
    )
    return anon.pseudonym(session.patient_id, key=pseudonym_key), (
        lambda text: anon.scrub_text(text, secrets)
    )


def _header(
    session: Session, /, *, pseudonym: str | None, anonymize: bool, scrub: Scrub
) -> dict[str, Any]:
    """Section 1: who, when, the protocol, the walker and the software that made the numbers."""
    from gaitlab import __version__

    info = session.session_info
    protocol_doc = info.get("protocol")
    protocol: dict[str, Any] = protocol_doc if isinstance(protocol_doc, dict) else {}
    speed = finite_number(protocol.get("speed_m_s"))
    # a clinic's own words (a batch manifest's protocol and notes) are shown as written
    protocol_text = protocol_doc.strip() if isinstance(protocol_doc, str) else ""
    notes = info.get("notes")
    notes_text = notes.strip() if isinstance(notes, str) else ""
    recording = info.get("path")
    return {
        "patient_label": _("Pseudonym") if anonymize else _("Patient"),
        "patient": pseudonym if anonymize else (session.patient_id or _("not available")),
        "session_date": (
            _("withheld (anonymized)") if anonymize
            else (format_date(session.session_date) or _("not available"))
        ),
        "duration": _duration(session.duration_s),
        "protocol_speed": f"{fmt(speed, 2)} m/s" if speed is not None else _("not available"),
        "protocol_path": scrub(str(protocol.get("path") or _("not available"))),
        "walker": scrub(_walker(session.run)),
        "analysis_version": scrub(
            str(session.run.gaitlab_version or _("not available"))
        ),
        "report_version": __version__,
        "models": [{k: scrub(v) for k, v in m.items()} for m in _models(session.run)],
        "protocol_text": scrub(protocol_text) if protocol_text else None,
        "notes": (_("withheld (anonymized)") if anonymize else notes_text) if notes_text else None,
        # the file's name: its folder is the clinic's business (run.json keeps the whole path)
        "recording": None if anonymize or not recording else Path(str(recording)).name,
    }


def _quality_display(session: Session, scrub: Scrub, /) -> dict[str, Any]:
    """Section 3 (:func:`_quality`) with its free texts scrubbed."""
    quality = _quality(session)
    quality["warnings"] = [scrub(w) for w in quality["warnings"]]
    quality["poor"] = [scrub(p) for p in quality["poor"]]
    quality["reasons"] = [(scrub(r), n) for r, n in quality["reasons"]]
    return quality


def _norms_display(
    norms: Norms | None, requested: str | None, /, *, anonymize: bool
) -> tuple[str, dict[str, Any] | None]:
    """The note shown without norms (or ``""``), and what the report says about the norms."""
    if norms is None:
        note = (
            _("No normative reference was selected, so the curves have no band and the key table "
              "no normal ranges. Pass a norms file (--norms), ideally one built from your lab's "
              "own healthy walker sessions with \"gaitlab norms build\".")
            if not requested
            else _("Norms {name} not used.").format(name=requested)
        )
        return note, None
    n_text = ""
    if norms.n_sessions:
        n_text = _("{n} sessions").format(n=norms.n_sessions) + (
            ", " + _("{n} subjects").format(n=norms.n_subjects) if norms.n_subjects else ""
        )
    return "", {
        "population": norms.population,
        "source": norms.source,
        "licence": norms.licence,
        "attribution": norms.attribution,
        "method": norms.method,
        "n": n_text,
        "notes": list(norms.notes),
        "file": "" if anonymize else Path(norms.path).name,
    }


def _key_findings(session: Session, norms: Norms | None, /) -> dict[str, Any]:
    """Section 2: the key table's rows and where their normal ranges come from.

    ``low_conf`` holds a caveat for each row whose measure rests on keypoints of low mean
    confidence (:mod:`gaitlab.report.quality`).
    """
    valid = session.valid_cycles
    measurement = measurement_error_of_run(session.run)
    rows = key_rows(valid, norms, measurement) if not valid.empty else []
    threshold = _conf_threshold(session)
    groups = group_quality(session.run, threshold=threshold)
    low_conf: dict[str, str] = {}
    for r in rows:
        low = low_confidence_groups(
            r.param.column, groups, speed_source=_recorded_speed_source(session)
        )
        if low:
            low_conf[r.param.column] = caveat_text(_(r.param.label), low, threshold=threshold)
    sources: dict[str, list[str]] = {}
    for r in rows:
        if r.norm is not None:
            sources.setdefault(r.range_source, []).append(_(r.param.label))
    if len(sources) == 1:
        range_sources = _("Range source: {source}.").format(source=next(iter(sources)))
    else:
        range_sources = " ".join(
            f"{', '.join(labels)}: {src}." for src, labels in sources.items()
        )
    return {
        "key_rows": rows,
        "uncertainty_note": (
            _("Below each mean and symmetry index, its 95 % interval (low … high): the "
              "cycles' spread (t · SD / √n) combined with the pose pipeline's measured error "
              "per side ({source}); an asymmetry whose interval holds 0 is shown as within "
              "the uncertainty, not as a finding.").format(
                source=ngettext("{file}, {n} held-out simulated session",
                                "{file}, {n} held-out simulated sessions",
                                measurement.n_sessions).format(
                    file=measurement.source, n=measurement.n_sessions))
            if measurement is not None else
            _("Below each mean and symmetry index, its 95 % interval (low … high) from the "
              "cycles' spread alone (t · SD / √n): the measurement error of these pose models "
              "has not been measured, so the true uncertainty is larger.")
        ),
        "key_params_without_range": [_(r.param.label) for r in rows if r.norm is None],
        "flags": {r.param.column: " / ".join(_(d) for d in r.flag.split(" / ")) for r in rows},
        "range_sources": range_sources,
        "low_conf": low_conf,
    }


def _scores(session: Session, norms: Norms | None, /) -> dict[str, Any]:
    """The Gait Profile Score and the Movement Analysis Profile (:mod:`gaitlab.report.gps`)."""
    scores = gait_scores(session.curves, norms)
    if scores is None:
        return {"available": False, "reason": (
            _("no normative reference with curves is selected (--norms)") if norms is None
            or not norms.curves else _("the norms in use have none of its variables' curves")
        )}
    return {
        "available": True,
        "count": scores.label_count,
        "variables": ", ".join(_(GPS_VARIABLES[v]) for v in scores.variables),
        "left": fmt(scores.gps_side.get("left"), 1),
        "right": fmt(scores.gps_side.get("right"), 1),
        "overall": fmt(scores.gps, 1),
        "svg": figures.map_figure(scores),
    }


def _earlier_labels(
    session: Session, earlier: Sequence[Session], /, *, anonymize: bool
) -> list[tuple[str, Session]]:
    """Each earlier session with its label: its date, or its interval in days when anonymized."""
    overlays = []
    for i, e in enumerate(earlier):
        days = interval_days(e, session)
        label = (
            _("{days} d earlier").format(days=days) if days is not None and anonymize
            else (format_date(e.session_date) or _("earlier {i}").format(i=i + 1))
            if not anonymize
            else _("earlier {i}").format(i=i + 1)
        )
        overlays.append((label, e))
    return overlays


def _curve_items(
    session: Session,
    norms: Norms | None,
    overlays: Sequence[tuple[str, Session]],
    /,
    *,
    toe_off: dict[str, float],
) -> tuple[list[dict[str, Any]], list[str], list[str]]:
    """Section 4: one figure per curve variable that has data, one line per one that has not.

    Returns
    -------
    items : list of dict
        ``variable``, ``title``, ``svg`` and ``note``, for the variables with data.
    not_reported : list of str
        One line per variable left out, with why (``"Elbow flexion not reported: wrists found
        in 0 % of frame sets."``); empty when there is no valid cycle (the section says so).
    missing_band : list of str
        Titles of the variables the norms have no band for.
    """
    has_valid = not session.valid_cycles.empty
    groups = group_quality(session.run, threshold=_conf_threshold(session))
    items: list[dict[str, Any]] = []
    not_reported: list[str] = []
    missing_band = []
    if has_valid and session.curves is None:
        not_reported.append(_("Curves not available: the session has no curves.csv."))
    keypoint_angles = (session.summary.get("angle_model") or "keypoints") == "keypoints"
    for variable in CURVE_VARIABLES:
        if keypoint_angles and variable in MARKER_ONLY_CURVES:
            continue  # a marker model's angle: not a gap of this session (the hip is explained)
        title = _(figures.CURVE_TITLES.get(variable, variable))
        sides = figures.curves_from_table(session.curves, variable) if has_valid else {}
        band = norms.curves.get(variable) if norms is not None else None
        if norms is not None and band is None:
            missing_band.append(title)
        if not sides:
            if has_valid and session.curves is not None:
                why = (
                    _no_pelvis_frame(session, variable)
                    or missing_reason(variable, groups)
                    or _("no valid cycle with this angle")
                )
                not_reported.append(_("{label} not reported: {why}.").format(label=title, why=why))
            continue
        ov = [
            figures.Overlay(label, figures.curves_from_table(e.curves, variable))
            for label, e in overlays
            if not e.valid_cycles.empty
        ]
        svg = figures.curve_figure(variable, sides, norm=band, toe_off_pct=toe_off, overlays=ov)
        items.append({
            "variable": variable,
            "title": title,
            "svg": svg,
            "note": (
                "" if norms is None
                else _("band: {population}").format(population=norms.population)
                if band is not None
                else _("no band: the norms file has no data for this variable")
            ),
        })
    return items, not_reported, missing_band


def _curve_legend(norms: Norms | None, overlays: Sequence[tuple[str, Session]], /) -> str:
    """The legend drawn once above the curve figures (SVG)."""
    return figures.curve_legend(
        norm_label=(_("norm mean ± 1 SD") if norms is not None else None),
        overlay_labels=[
            _("earlier: {label}").format(label=label)
            for label, e in overlays if not e.valid_cycles.empty
        ],
    )


def _comparison(
    session: Session, overlays: Sequence[tuple[str, Session]], /
) -> dict[str, Any] | None:
    """The change since the latest earlier session, with every earlier session's values."""
    if not overlays:
        return None
    latest = overlays[-1][1]
    changes = change_table(latest, session)
    cols = []
    for label, e in overlays:
        cols.append({
            "label": label,
            "values": {
                (c.param.column, c.side): fmt(
                    stat(e.valid_cycles, c.param.column, None if c.side == "both" else c.side)
                    .mean * c.param.scale, c.param.decimals,
                )
                for c in changes
            },
            "n_valid": len(e.valid_cycles),
        })
    return {
        "against": overlays[-1][0],
        "min_cycles": MIN_CYCLES_TO_JUDGE,
        "speed_caveat": walker_speed_caveat(
            walker_speed_m_s(latest.run), walker_speed_m_s(session.run)
        ),
        "sessions": cols,
        "rows": [{**c.row(), "key": (c.param.column, c.side)} for c in changes],
        "n_beyond": sum(1 for c in changes if c.beyond_variability),
        "moved": [
            f"{c.row()['label']} {c.row()['difference']} {_(c.param.unit)}"
            for c in changes if c.beyond_variability
        ],
    }


def _recorded_speed_source(session: Session, /) -> str:
    """Where the walking speed came from (``summary.json``: odometry or stride), or ``""``."""
    speed_doc = session.summary.get("speed")
    source = session.summary.get("speed_source") or (
        speed_doc.get("source") if isinstance(speed_doc, dict) else None
    )
    return str(source) if source else ""


def _speed_source(session: Session, scrub: Scrub, /) -> str:
    """:func:`_recorded_speed_source` as shown, in the report's language."""
    return scrub(speed_source_text(_recorded_speed_source(session)))


MARKER_ONLY_CURVES: frozenset[str] = frozenset(MARKER_MODEL_CURVES) - {"hip_flexion_deg"}
"""Curves a keypoint session's report leaves out without a word: the transverse and pelvic
angles only a marker model gives (the hip angle's absence is explained, _no_pelvis_frame)."""


def _no_pelvis_frame(session: Session, measure: str, /) -> str:
    """Why the hip angle is missing from a keypoint session ("" for any other measure)."""
    if measure not in ("hip_flexion_deg", "hip_rom_deg"):
        return ""
    if (session.summary.get("angle_model") or "keypoints") != "keypoints":
        return ""
    return _("the hip angle is the thigh against the pelvis, and keypoints give no pelvis frame "
             "(no ASIS or PSIS); the thigh inclination from the vertical is reported instead")


def _method(session: Session, scrub: Scrub, /) -> dict[str, Any]:
    """Section 6's recorded choices: events, filter, calibration and angle model.

    The angle model is ``summary.json``'s ``angle_model`` (``keypoints`` when absent); a CGM
    2.x trial's method also says what its ``angle_model_sources`` recorded (:func:`_cgm_sources`).
    """
    return {
        "event_method": scrub(_event_method_text(session)),
        "filter": scrub("; ".join(t for t in (filter_text(session.run.get("filter")),
                                               despike_text(session.run.get("toe_despike"))) if t)),
        "calibration": scrub(calibration_text(session.run)),
        "angle_model": str(session.summary.get("angle_model") or "keypoints"),
        "cgm": _cgm_sources(session.summary.get("angle_model_sources") or {}),
    }


def _cgm_sources(sources: Mapping[str, Any], /) -> dict[str, Any]:
    """What the CGM method paragraph says, from ``summary.json``'s ``angle_model_sources``.

    ``hips``: ``"file"`` (the file's own hip centres on both sides, in every frame),
    ``"mixed"`` (the file's in some sides or frames, Harrington's in the others) or
    ``"harrington"``; ``file_points``: some centre or segment frame is the file's own;
    ``foot_offsets``: a static foot offset from ``PROCESSING`` was applied;
    ``medial_midpoints``: a knee or ankle keypoint is a lateral–medial midpoint. A pooled
    summary's values may be ``"mixed: …"`` (:func:`gaitlab.gait.trials.combine_trials`): any
    trial's counts. A summary without the field (written before it), or with a field of another
    shape, reads as Harrington's, with none of the others.
    """

    def values(*keys: str) -> list[str]:  # a record of another shape reads as absent
        if not isinstance(sources, Mapping):
            return []
        parts = [sources.get(key) for key in keys]
        return [str(v) for part in parts if isinstance(part, Mapping) for v in part.values()]

    hips = values("hip")
    return {
        "hips": (
            "file" if hips and all(v == "file" for v in hips)
            else "mixed" if any("file" in v for v in hips)
            else "harrington"
        ),
        "file_points": any(
            "file" in v for v in values("hip", "knee", "ankle", "thigh", "tibia", "foot")
        ),
        "foot_offsets": any("processing" in v for v in values("foot_offsets")),
        "medial_midpoints": any(
            "medial_midpoint" in v for v in values("knee_keypoint", "ankle_keypoint")
        ),
    }


def _event_method_text(session: Session, /) -> str:
    """The events the cycles rest on: the detector, or a lab file's labels checked by it.

    ``run.json``'s detector (an analyzed session), else ``summary.json``'s (a metrics folder);
    ``summary.json``'s ``events_source`` ``"file"`` (``gaitlab metrics --events``) adds how
    many labels the detector matched.
    """
    method = session.run.event_method or session.summary.get("event_method")
    if not method:
        return _("not available")
    check = session.summary.get("events_check")
    if session.summary.get("events_source") != "file" or not isinstance(check, dict):
        return str(method)
    sides = [check.get(side) for side in ("left", "right")]
    counts = [c for d in sides if isinstance(d, dict) for c in d.values() if isinstance(c, dict)]
    matched = [finite_number(c.get("n_matched")) for c in counts]
    labelled = [finite_number(c.get("n_labelled")) for c in counts]
    window = finite_number(check.get("match_window_ms"))
    if not counts or window is None or None in matched or None in labelled:
        return str(method)  # a summary.json this report cannot read: the detector's name only
    return _(
        "the file's labelled events; detector {method} as a check: {matched} of {labelled} "
        "within ±{window} ms"
    ).format(
        method=method,
        matched=int(sum(matched)),  # type: ignore[arg-type]
        labelled=int(sum(labelled)),  # type: ignore[arg-type]
        window=f"{window:.0f}",
    )


# --- rendering ------------------------------------------------------------------------------


def render_html(context: dict[str, Any], /, *, templates_dir: Path | str | None = None) -> str:
    """Fill the report template with a context from :func:`build_context`."""
    env = _load_templates(templates_dir)
    try:
        template = env.get_template(TEMPLATE_NAME)
        return template.render(**context)
    except jinja2.TemplateError as err:
        raise ReportError(f"report template {TEMPLATE_NAME} failed: {err}") from err


def _no_fetch(url: str, *args: Any, **kwargs: Any) -> dict[str, Any]:
    # The report is self-contained: any URL in it is a template bug, and the report must not
    # reach the network. WeasyPrint logs the refusal and leaves the resource out.
    raise ReportError(f"the report refers to an external resource ({url[:60]}); it must not")


def _url_fetcher() -> Any:
    """WeasyPrint's fetcher for the report: ``data:`` URLs (the stills) only, never the network."""
    try:
        from weasyprint.urls import URLFetcher
    except ImportError:  # WeasyPrint before 68 takes a function
        from weasyprint import default_url_fetcher

        def fetch(url: str, *args: Any, **kwargs: Any) -> Any:
            if url.startswith("data:"):
                return default_url_fetcher(url, *args, **kwargs)
            return _no_fetch(url)

        return fetch
    return URLFetcher(allowed_protocols=("data",))


def render_pdf(html: str, /) -> bytes:
    """Print the report's HTML to PDF with WeasyPrint (A4, the template's print CSS)."""
    # WeasyPrint logs its progress at INFO, from import on; the report's own log is enough.
    logging.getLogger("weasyprint").setLevel(logging.ERROR)
    logging.getLogger("weasyprint.progress").setLevel(logging.ERROR)
    logging.getLogger("fontTools").setLevel(logging.ERROR)
    try:
        import weasyprint
    except (ImportError, OSError) as err:  # OSError: Pango/HarfBuzz libraries missing
        raise ReportError(
            f"cannot make the PDF: WeasyPrint is not usable here ({err}); it needs Pango ≥ 1.44"
        ) from err
    doc = weasyprint.HTML(string=html, base_url=None, url_fetcher=_url_fetcher())
    return bytes(doc.write_pdf())


def _resolve_norms(norms: Norms | str | Path | None) -> tuple[Norms | None, str | None]:
    if norms is None:
        return None, None
    if isinstance(norms, Norms):
        return norms, norms.path or "given"
    return load_norms(norms), str(norms)


def write_report(
    session_folder: Path | str,
    /,
    *,
    out_dir: Path | str | None = None,
    norms: Norms | str | Path | None = None,
    compare: Sequence[Path | str] = (),
    anonymize: bool = False,
    pseudonym_key: str | None = None,
    formats: Sequence[str] = ("html", "pdf"),
    basename: str | None = None,
    overwrite: bool = False,
    templates_dir: Path | str | None = None,
    language: str | None = None,
) -> ReportResult:
    """Write ``report.html`` and ``report.pdf`` for a session folder.

    Parameters
    ----------
    session_folder : Path
        Folder written by ``gaitlab analyze`` (needs ``cycles.csv``; uses ``curves.csv``,
        ``events.csv``, ``summary.json``, ``run.json`` and ``trajectories.csv`` when present).
    out_dir : Path, optional
        Where to write (default: the session folder).
    norms : Norms, path or shipped name, optional
        Normative reference (see :mod:`gaitlab.report.norms`). A path that does not exist is an
        error; None means no bands and no ranges.
    compare : sequence of Path
        Earlier session folders to overlay and compare against.
    anonymize : bool
        Pseudonym instead of the patient identifier; no date, path or other identifying text.
    pseudonym_key : str, optional
        Secret for stable pseudonyms (default ``$GAITLAB_PSEUDONYM_KEY``; random without one).
    formats : sequence of {"html", "pdf"}
        Which outputs to write.
    basename : str, optional
        File name stem (default ``report``, or ``report_anonymized`` with ``anonymize``).
    overwrite : bool
        Replace existing reports.
    templates_dir : Path, optional
        Folder whose templates override the packaged ones (default ``$GAITLAB_REPORT_TEMPLATES``).
    language : {"en", "pt", "es"}, optional
        The report's language (:mod:`gaitlab.report.i18n`); default the environment's locale,
        else English. Numbers take its decimal separator and dates its long form; units and
        the session's own texts (warnings, rejection reasons, norms) are as recorded.

    Returns
    -------
    ReportResult

    Raises
    ------
    ReportError
        Missing session tables, a missing or invalid norms file, a template error.
    OutputError
        An output exists without ``overwrite`` or cannot be written. Nothing is written then:
        both files are rendered in memory first and each is renamed into place complete.
    """
    language = resolve_language(language)  # before anything is read or written
    unknown = sorted(set(formats) - {"html", "pdf"})
    if unknown or not formats:
        raise ReportError(f"report formats must be html and/or pdf, got {list(formats)!r}")
    folder = Path(session_folder)
    out = Path(out_dir) if out_dir is not None else folder
    stem = basename or ("report_anonymized" if anonymize else "report")
    targets = {fmt_: out / f"{stem}.{fmt_}" for fmt_ in formats}
    session = load_session(folder, trajectories=False)
    norms_obj, requested = _resolve_norms(norms)
    earlier = [load_session(p) for p in compare]
    for path in targets.values():
        check_output_path(
            path, overwrite=overwrite, what="report", file=True,
            inputs=[p for p in (norms, *compare) if isinstance(p, str | Path) and Path(p).exists()],
        )
    with use_language(language):
        context = build_context(
            session,
            norms=norms_obj,
            norms_requested=requested,
            earlier=earlier,
            anonymize=anonymize,
            pseudonym_key=pseudonym_key,
            trunk_signal=_trunk_signal(folder),
        )
        context["video"] = _video_display(folder, out, anonymize=anonymize)
        html = render_html(context, templates_dir=templates_dir)
    pdf = render_pdf(html) if "pdf" in targets else None
    try:
        if "html" in targets:
            with atomic_path(targets["html"]) as tmp:
                tmp.write_text(html, encoding="utf-8")
        if pdf is not None:
            with atomic_path(targets["pdf"]) as tmp:
                tmp.write_bytes(pdf)
    except OSError as err:
        raise OutputError(f"cannot write the report into {out}: {err.strerror or err}") from err
    return ReportResult(
        html_path=targets.get("html"),
        pdf_path=targets.get("pdf"),
        pseudonym=context["header"]["patient"] if anonymize else None,
        notes=tuple(context["poor"]),
    )


def _video_display(folder: Path, out: Path, /, *, anonymize: bool) -> dict[str, Any] | None:
    """The overlay video's link (relative to the report) and its stills, when written.

    ``gaitlab analyze --video`` and ``gaitlab overlay`` write ``overlay.mp4`` and
    ``overlay_stills.jpg`` (:mod:`gaitlab.analyze.video`); the stills go into the report as a
    data URL, so the HTML stays one file and the PDF shows them. An anonymized report has
    neither: the frames show the patient.
    """
    import base64
    import urllib.parse


    video, stills = folder / layout.VIDEO, folder / layout.STILLS
    if anonymize or not (video.is_file() or stills.is_file()):
        return None
    href = None
    if video.is_file():
        href = urllib.parse.quote(Path(os.path.relpath(video, out)).as_posix())
    data = None
    if stills.is_file():
        data = "data:image/jpeg;base64," + base64.b64encode(stills.read_bytes()).decode("ascii")
    return {"href": href, "name": layout.VIDEO, "stills": data}


def _trunk_signal(folder: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Per-frame trunk inclination from ``trajectories.csv``, computed by the metrics engine.

    The inclination's definition belongs to the metrics engine (``gaitlab.gait.kinematics``,
    the pelvis→neck line against the session's own vertical); the report only plots what that
    engine computes, and shows the per-cycle values of ``cycles.csv`` alone when the
    trajectories are missing or unusable.
    """
    path = folder / layout.TRAJECTORIES
    if not path.is_file():
        return None
    try:
        from gaitlab.errors import GaitlabError
        from gaitlab.gait.frames import find_local_frame
        from gaitlab.gait.kinematics import joint_angles
    except ImportError:  # the metrics engine is not installed: per-cycle values only
        return None
    try:
        table = pd.read_csv(path)
        time_s, kp, _conf = skeleton.table_to_keypoints(table, source=str(path))
        angles = joint_angles(kp, find_local_frame(time_s, kp, source=str(path)))
    except (OSError, ValueError, KeyError, GaitlabError) as err:
        log.warning("no per-frame trunk plot: %s", err)
        return None
    sagittal = angles["trunk_inclination_sagittal_deg"]["left"]
    frontal = angles["trunk_inclination_frontal_deg"]["left"]
    return time_s, np.asarray(sagittal, dtype=np.float64), np.asarray(frontal, dtype=np.float64)


__all__ = [
    "KEY_PARAMETERS",
    "PARAMETER_UNITS",
    "ReportResult",
    "build_context",
    "render_html",
    "render_pdf",
    "write_report",
]
