"""The agreement study's report, in HTML and PDF, in the report's languages.

Alignment, agreement per parameter and side, Bland–Altman plots, curve overlays and keypoint
errors.

Every number shown is a number of ``agreement.json`` (the same :class:`~gaitlab.agreement.study.
Study`), converted to the display unit of :data:`DISPLAY` at the very end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

import jinja2
import numpy as np
import pandas as pd

from gaitlab import skeleton
from gaitlab.errors import ReportError
from gaitlab.report.i18n import N_, _, format_datetime, resolve_language, use_language
from gaitlab.report.keytable import SIDE_NAMES, fmt

__all__ = ["DISPLAY", "render_study_report"]

TEMPLATE: Final[str] = "agreement.html.j2"


@dataclass(frozen=True)
class Shown:
    """How a parameter is shown: label (a message), display unit, scale from SI, decimals."""

    label: str
    unit: str
    scale: float
    decimals: int


DISPLAY: Final[dict[str, Shown]] = {
    "speed_m_s": Shown(N_("Walking speed"), "m/s", 1.0, 3),
    "cadence_steps_per_min": Shown(N_("Cadence"), N_("steps/min"), 1.0, 1),
    "stride_time_s": Shown(N_("Stride time"), "ms", 1e3, 0),
    "step_time_s": Shown(N_("Step time"), "ms", 1e3, 0),
    "stance_pct": Shown(N_("Stance"), N_("% cycle"), 1.0, 1),
    "double_support_pct": Shown(N_("Double support"), N_("% cycle"), 1.0, 1),
    "step_length_m": Shown(N_("Step length"), "cm", 100.0, 1),
    "stride_length_m": Shown(N_("Stride length"), "cm", 100.0, 1),
    "step_width_m": Shown(N_("Step width"), "cm", 100.0, 1),
    "knee_rom_deg": Shown(N_("Knee range of motion"), "°", 1.0, 1),
    "knee_flexion_max_deg": Shown(N_("Peak knee flexion"), "°", 1.0, 1),
    "hip_rom_deg": Shown(N_("Hip range of motion"), "°", 1.0, 1),
    "thigh_rom_deg": Shown(N_("Thigh range of motion"), "°", 1.0, 1),
    "ankle_rom_deg": Shown(N_("Ankle range of motion"), "°", 1.0, 1),
    "trunk_inclination_sagittal_deg": Shown(N_("Trunk inclination, sagittal (+ forward)"), "°",
                                            1.0, 1),
}
"""The parameters the report shows, in its order (all of them are in agreement.csv)."""

BAND_NAMES: Final[dict[str, str]] = {
    "poor": N_("poor"), "moderate": N_("moderate"), "good": N_("good"),
    "excellent": N_("excellent"),
}
"""Koo & Li's words (messages of the catalogue)."""

KIND_NAMES: Final[dict[str, str]] = {
    "session": N_("gaitlab output folder"),
    "simulator_truth": N_("simulator truth"),
    "motion_capture": N_("motion capture"),
    "walkway": N_("instrumented walkway"),
    "smart_walker_database": N_("Smart Walker Database (Xsens)"),
}

FIT_NAMES: Final[dict[str, str]] = {
    "same frame": N_("same frame (nothing fitted)"),
    "fixed": N_("rigid fit"),
    "pelvis-following": N_("rigid fit, pelvis-following"),
}

METHOD_NAMES: Final[dict[str, str]] = {
    "given": N_("given"), "clocks": N_("the clocks' origins"), "events": N_("gait events"),
    "events+keypoints": N_("gait events, refined by the ankles"),
}


def _num(value: Any, decimals: int, scale: float = 1.0, *, signed: bool = False) -> str:
    if value is None or not math.isfinite(float(value)):
        return _("n/a")
    return fmt(float(value) * scale, decimals, signed=signed)


def _interval(low: Any, high: Any, decimals: int, scale: float = 1.0) -> str:
    if low is None or high is None or not (math.isfinite(low) and math.isfinite(high)):
        return ""
    lo, hi = (fmt(v * scale, decimals, signed=True) for v in (low, high))
    return f"[{lo}, {hi}]"


def _band_range(low: float, high: float, /) -> str:
    """Koo & Li's words for an ICC's whole 95 % interval: ``good–excellent``, or one word."""
    from gaitlab.agreement.stats import koo_li_band

    words = [koo_li_band(max(v, -1.0)) for v in (low, high)]
    if words[0] is None or words[1] is None:
        return ""
    shown = [_(BAND_NAMES[w]) for w in words if w is not None]
    return shown[0] if words[0] == words[1] else f"{shown[0]}–{shown[1]}"


def _p_value(p: float, /) -> str:
    """A p-value with 3 decimals, ``< 0.001`` below that."""
    if p is None or not math.isfinite(p):
        return _("n/a")
    return f"< {fmt(0.001, 3)}" if p < 0.001 else fmt(p, 3)


def _parameter_rows(table: pd.DataFrame, level: str, /) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for name, shown in DISPLAY.items():
        first = len(rows)
        for side in (*skeleton.SIDES, "both"):
            hit = table[(table["parameter"] == name) & (table["side"] == side)
                        & (table["level"] == level)]
            if hit.empty:
                continue
            r = hit.iloc[0]
            d, s = shown.decimals, shown.scale
            band = _band_range(r["icc2_1_ci_low"], r["icc2_1_ci_high"])
            rows.append({
                "label": _(shown.label), "unit": _(shown.unit), "side": _(SIDE_NAMES[side]),
                "n": int(r["n"]),
                "bias": _num(r["bias"], d + 1, s, signed=True),
                "bias_ci": _interval(r["bias_ci_low"], r["bias_ci_high"], d + 1, s),
                "loa": _interval(r["loa_low"], r["loa_high"], d, s),
                "loa_ci": _num(r["loa_ci_half_width"], d, s),
                "icc2": _num(r["icc2_1"], 2),
                "icc2_ci": _interval(r["icc2_1_ci_low"], r["icc2_1_ci_high"], 2),
                "band": band,
                "icc3": _num(r["icc3_1"], 2),
                "mae": _num(r["mae"], d + 1, s),
                "pct": _num(r["percent_error"], 1),
                "proportional": bool(r["proportional_bias"]),
                "slope": _num(r["slope"], 2, signed=True),
                "slope_p": _p_value(r["slope_p"]),
                "first": len(rows) == first, "span": 1,
            })
        if len(rows) > first:
            rows[first]["span"] = len(rows) - first
    return rows


SESSION_PLOTS_FROM: Final[int] = 5
"""From this many pairs the Bland–Altman plots show one point per session and side (a
validation study's figure), below it one per matched cycle."""


def bland_altman_level(n_pairs: int, /) -> str:
    """The level the Bland–Altman plots are drawn at (:data:`SESSION_PLOTS_FROM`)."""
    return "session" if n_pairs >= SESSION_PLOTS_FROM else "cycle"


def _bland_altman_figures(study: Any, table: pd.DataFrame, /) -> list[str]:
    from gaitlab.agreement.study import paired_values
    from gaitlab.report.figures import bland_altman_figure

    level = bland_altman_level(len(study.pairs))
    figures = []
    for name, shown in DISPLAY.items():
        points: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for side in skeleton.SIDES:
            values = paired_values(study.pairs, name, side, level)[0] * shown.scale
            if len(values):
                points[side] = (values.mean(axis=1), values[:, 0] - values[:, 1])
        both = table[(table["parameter"] == name) & (table["side"] == "both")
                     & (table["level"] == level)]
        if not points or both.empty:
            continue
        r = both.iloc[0]
        figures.append(bland_altman_figure(
            points, title=_(shown.label), unit=_(shown.unit), bias=float(r["bias"]) * shown.scale,
            loa=(float(r["loa_low"]) * shown.scale, float(r["loa_high"]) * shown.scale),
        ))
    return figures


def _curve_items(study: Any, /) -> list[dict[str, Any]]:
    from gaitlab.report.figures import Overlay, SideCurve, curve_figure

    items = []
    for variable in skeleton.CURVE_VARIABLES:
        found = {
            side: [p.curves[variable][side] for p in study.pairs
                   if variable in p.curves and side in p.curves[variable]]
            for side in skeleton.SIDES
        }
        if not any(found.values()):
            continue
        mine: dict[str, SideCurve] = {}
        theirs: dict[str, SideCurve] = {}
        pct = np.arange(101, dtype=np.float64)
        for side, parts in found.items():
            if not parts:
                continue
            a = np.concatenate([x for x, _y in parts])
            b = np.concatenate([y for _x, y in parts])
            mine[side] = SideCurve(pct, np.nanmean(a, axis=0), np.nanstd(a, axis=0), len(a))
            theirs[side] = SideCurve(pct, np.nanmean(b, axis=0), np.nanstd(b, axis=0), len(b))
        rows = study.curves[study.curves["variable"] == variable]
        items.append({
            "svg": curve_figure(variable, mine, overlays=[Overlay(_("reference"), theirs)]),
            "rows": [{
                "side": _(SIDE_NAMES[r["side"]]), "n": int(r["n_cycles"]),
                "rmse": _num(r["rmse_deg_median"], 1), "cmc": _num(r["cmc_mean"], 2),
                "undefined": int(r["cmc_undefined"]),
                "mean_rmse": _num(r["mean_rmse_deg"], 1),
                "offset": _num(r["mean_offset_deg"], 1, signed=True),
                "mean_cmc": _num(r["mean_cmc"], 2),
            } for _k, r in rows.iterrows()],
        })
    return items


def _pair_rows(record: dict[str, Any], /) -> list[dict[str, Any]]:
    rows = []
    for p in record["pairs"]:
        off = p["clock_offset"]
        fit = p["frame_fit"]
        unc = off["uncertainty_s"]
        rows.append({
            "name": p["name"],
            "reference": _(KIND_NAMES[p["reference"]["kind"]]) + (
                "; " + _("angles: its own stored Plug-in Gait outputs")
                if p["reference"].get("angles_source") == "stored outputs" else ""),
            "offset": _num(off["offset_s"], 1, 1e3, signed=True)
            + (f" ± {_num(unc, 1, 1e3)}" if unc else ""),
            "method": _(METHOD_NAMES[off["method"]]),
            "events": off["n_events_matched"],
            "hs": _num(off["event_residual_ms"]["heel_strike"]["median_abs_ms"], 0),
            "to": _num(off["event_residual_ms"]["toe_off"]["median_abs_ms"], 0),
            "cycles": f"{p['matched_cycles']['left']} / {p['matched_cycles']['right']}",
            "fit": "" if fit is None else _(FIT_NAMES[fit["model"]]),
            "fit_detail": "" if fit is None or fit["model"] == "same frame" else
            _("%(angle)s° rotation, %(rms)s mm RMS") % {
                "angle": _num(fit["rotation_deg"], 1), "rms": _num(fit["rms_residual_mm"], 0)},
            "warnings": _pair_warnings(p),
        })
    return rows


def _pair_warnings(pair: dict[str, Any], /) -> list[str]:
    """The pair's warnings in the report's language, from the record's figures.

    The same conditions as :func:`gaitlab.agreement.align.find_offset`'s and
    :func:`gaitlab.agreement.study.analyse_pair`'s English warnings (agreement.json, the CLI).
    """
    from gaitlab.agreement.align import EVENT_WINDOW_S

    off = pair["clock_offset"]
    out = []
    ratio = off["runner_up_score_ratio"]
    if off["ambiguous"]:
        out.append(_("The clock offset is ambiguous: %(other)s ms fits the events almost as well "
                     "(%(pct)s %% of the best's score); check it or give it.") % {
            "other": _num(off["runner_up_s"], 0, 1e3, signed=True),
            "pct": _num(100 * ratio, 0)})
    found = off["found_offset_s"]
    if off["disagrees"]:
        out.append(_("The gait events give an offset of %(found)s ms, not the %(used)s ms used "
                     "(%(whose)s).") % {
            "found": _num(found, 0, 1e3, signed=True),
            "used": _num(off["offset_s"], 0, 1e3, signed=True),
            "whose": _(METHOD_NAMES[off["method"]])})
    if off["n_events_matched"] == 0:
        out.append(_("No gait event lies within %(window)s ms of the reference's at this "
                     "offset.") % {"window": f"{EVENT_WINDOW_S * 1e3:.0f}"})
    if off["sides_swapped"]:
        out.append(_("The reference's left and right look exchanged: its events fit gaitlab's "
                     "much better with the sides swapped; check its side labels."))
    if pair["reference"]["events_source"] == "detected":
        out.append(_("The reference's gait events were detected by gaitlab on its keypoints "
                     "(it has no usable labelled events): its timing figures are gaitlab's "
                     "detector against itself."))
    if pair["session"]["keypoints_3d"] and pair["reference"]["keypoints_3d"] \
            and pair["frame_fit"] is None:
        out.append(_("No keypoint comparison: the two share too few frames with keypoints."))
    return out


def _keypoint_rows(table: pd.DataFrame, /) -> list[dict[str, Any]]:
    return [{
        "name": r["keypoint"], "n": int(r["n_frames"]), "mean": _num(r["mean_mm"], 0),
        "median": _num(r["median_mm"], 0), "pck": _num(r["pck75_pct"], 0),
        "rel": _num(r["root_relative_mean_mm"], 0),
        "rel_pck": _num(r["root_relative_pck75_pct"], 0),
    } for _k, r in table.iterrows()]


def study_context(study: Any, record: dict[str, Any], /) -> dict[str, Any]:
    """Everything the template shows, as display strings and SVG (in the active language)."""
    import datetime as dt

    from gaitlab import __version__
    from gaitlab.report.i18n import active_language

    table = study.parameters
    n_cycles = {s: sum(p["matched_cycles"][s] for p in record["pairs"]) for s in skeleton.SIDES}
    return {
        "lang": active_language(), "version": __version__,
        "generated": format_datetime(dt.datetime.now(dt.UTC)),
        "n_pairs": len(record["pairs"]), "n_cycles": n_cycles,
        "failed": record["failed"],
        "pairs": _pair_rows(record),
        "session_rows": _parameter_rows(table, "session"),
        "cycle_rows": _parameter_rows(table, "cycle"),
        "ba_figures": _bland_altman_figures(study, table),
        "ba_level": bland_altman_level(len(record["pairs"])),
        "curves": _curve_items(study),
        "keypoints": _keypoint_rows(study.keypoints),
        "window_ms": f"{record['event_window_s'] * 1e3:.0f}",
        "na": _("n/a"),
    }


def render_study_report(
    study: Any, record: dict[str, Any], /, *, language: str | None = None, pdf: bool = True
) -> tuple[str, bytes | None]:
    """The study's HTML and, with ``pdf``, its PDF.

    Raises
    ------
    ReportError
        When the template fails or the PDF cannot be made.
    """
    from gaitlab.report.render import render_pdf, template_environment

    env = template_environment([jinja2.PackageLoader("gaitlab.report", "templates")])
    with use_language(resolve_language(language)):
        context = study_context(study, record)
        try:
            html = env.get_template(TEMPLATE).render(**context)
        except jinja2.TemplateError as err:
            raise ReportError(f"agreement report template failed: {err}") from err
        return html, render_pdf(html) if pdf else None
