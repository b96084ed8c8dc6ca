"""The report's figures, drawn with matplotlib and returned as inline SVG text.

SVG keeps the figures vector in both outputs: the browser draws it in the HTML and WeasyPrint
draws the same markup into the PDF. Text stays text (``svg.fonttype = 'none'``), so the PDF is
searchable and small. Colours are Okabe & Ito's colour-blind-safe palette, left and right the
same everywhere (:data:`gaitlab.skeleton.SIDE_COLOURS`, which the overlay strip also uses).
"""

from __future__ import annotations

import io
import itertools
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import matplotlib

matplotlib.use("Agg")  # the report never opens a window

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch
from matplotlib.path import Path as MplPath
from matplotlib.ticker import ScalarFormatter

from gaitlab.report.i18n import N_, _, decimal_symbol
from gaitlab.report.keytable import SIDE_LETTERS
from gaitlab.report.norms import CurveNorm
from gaitlab.skeleton import SIDE_COLOURS

NORM_COLOUR = "#9a9a9a"
OVERLAY_DASHES = [(0, (4, 2)), (0, (1, 1.5)), (0, (6, 2, 1, 2))]
"""Line styles of earlier sessions' curves, oldest first."""
MAX_MARKERS = 150
"""Most per-cycle markers drawn in the trunk plot; longer sessions get a line only."""
SIDE_LABELS = {"left": N_("Left"), "right": N_("Right")}
"""Side names (messages of the catalogue, shown translated)."""

CURVE_TITLES: dict[str, str] = {
    "hip_flexion_deg": N_("Hip flexion (+) / extension (−)"),
    "thigh_inclination_deg": N_("Thigh inclination (+ forward)"),
    "knee_flexion_deg": N_("Knee flexion (+) / extension (−)"),
    "ankle_dorsiflexion_deg": N_("Ankle dorsiflexion (+) / plantarflexion (−)"),
    "pelvic_obliquity_deg": N_("Pelvic obliquity (+ up)"),
    "pelvic_tilt_deg": N_("Pelvic tilt (+ anterior)"),
    "pelvic_rotation_deg": N_("Pelvic rotation (+ forward)"),
    "hip_adduction_deg": N_("Hip adduction (+) / abduction (−)"),
    "hip_rotation_deg": N_("Hip rotation (+ internal)"),
    "foot_progression_deg": N_("Foot progression (+ internal)"),
    "trunk_inclination_sagittal_deg": N_("Trunk inclination, sagittal (+ forward)"),
    "trunk_inclination_frontal_deg": N_("Trunk inclination, frontal"),
    "shoulder_flexion_deg": N_("Shoulder flexion (+) / extension (−)"),
    "elbow_flexion_deg": N_("Elbow flexion"),
}
"""The curve figures' titles (messages of the catalogue: shown as ``_(title)``)."""

_RC: dict[str, Any] = {
    "svg.fonttype": "none",
    "font.family": "sans-serif",
    "font.size": 8.0,
    "axes.titlesize": 8.5,
    "axes.labelsize": 8.0,
    "xtick.labelsize": 7.5,
    "ytick.labelsize": 7.5,
    "legend.fontsize": 7.0,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "svg.hashsalt": "gaitlab",  # stable element ids: the same data gives the same SVG
}


@dataclass(frozen=True)
class SideCurve:
    """Mean and SD of one variable for one side over the gait cycle (shape (n,) each)."""

    pct: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    n_cycles: int


@dataclass(frozen=True)
class Overlay:
    """An earlier session's mean curves, drawn thin and dashed for comparison."""

    label: str
    curves: dict[str, SideCurve]


class _LocalDecimals(ScalarFormatter):
    """Matplotlib's tick numbers with the report language's decimal separator."""

    def __call__(self, x: float, pos: int | None = None) -> str:
        return super().__call__(x, pos).replace(".", decimal_symbol())


def _localize_ticks(fig: Figure) -> None:
    """Every numeric axis of ``fig`` writes its decimals as the report's language does."""
    if decimal_symbol() == ".":
        return
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if type(axis.get_major_formatter()) is ScalarFormatter:
                axis.set_major_formatter(_LocalDecimals())


def svg_markup(fig: Figure, /) -> str:
    """``fig`` as SVG markup to inline into HTML (closed after).

    Without the XML prolog, the fixed size or the metadata; tick numbers with the report
    language's decimal separator.
    """
    _localize_ticks(fig)
    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    plt.close(fig)
    text = buf.getvalue()
    # Drop the XML prolog and DOCTYPE (the SVG is inlined into HTML) and the fixed size, so
    # the figure scales to its container in the browser and in the PDF.
    start = text.find("<svg")
    text = text[start:]
    text = re.sub(r'<svg([^>]*?) width="[^"]*" height="[^"]*"', r"<svg\1", text, count=1)
    # matplotlib's RDF metadata block only names namespaces by URL; the report needs none
    text = re.sub(r"<metadata>.*?</metadata>\s*", "", text, count=1, flags=re.DOTALL)
    return text


def curves_from_table(curves: pd.DataFrame | None, variable: str) -> dict[str, SideCurve]:
    """Extract one variable's per-side curves from a ``curves.csv`` table."""
    if curves is None:
        return {}
    out = {}
    rows = curves[curves["variable"] == variable]
    for side in ("left", "right"):
        part = rows[rows["side"] == side].sort_values("pct")
        if part.empty:
            continue
        mean = part["mean"].to_numpy(dtype=np.float64)
        if not np.isfinite(mean).any():
            continue
        n = part["n_cycles"].to_numpy(dtype=np.float64)
        out[side] = SideCurve(
            pct=part["pct"].to_numpy(dtype=np.float64),
            mean=mean,
            sd=np.nan_to_num(part["sd"].to_numpy(dtype=np.float64), nan=0.0),
            n_cycles=int(np.nanmax(n)) if np.isfinite(n).any() else 0,
        )
    return out


def curve_figure(
    variable: str,
    sides: dict[str, SideCurve],
    /,
    *,
    norm: CurveNorm | None = None,
    toe_off_pct: dict[str, float] | None = None,
    overlays: Sequence[Overlay] = (),
    unit: str = "°",
) -> str:
    """One kinematic variable over the gait cycle: mean ± 1 SD per side, band, toe-off.

    Parameters
    ----------
    variable : str
        Curve variable name (``curves.csv``).
    sides : dict of side to SideCurve
        This session's curves.
    norm : CurveNorm, optional
        Normative mean ± 1 SD, drawn as a grey band behind the curves.
    toe_off_pct : dict of side to float, optional
        Mean toe-off of each side, % of the cycle, drawn as a vertical line in the side colour.
    overlays : sequence of Overlay
        Earlier sessions' means (dashed; the darker the more recent).

    Returns
    -------
    str
        SVG markup.
    """
    with plt.rc_context(_RC):  # type: ignore[arg-type]
        fig, ax = plt.subplots(figsize=(3.55, 2.3), layout="constrained")
        if norm is not None:
            band_pct = np.arange(101, dtype=np.float64)
            m, s = norm.on(band_pct)
            ax.fill_between(band_pct, m - s, m + s, color=NORM_COLOUR, alpha=0.35, lw=0,
                            label=_("norm ± 1 SD"))
        for side in ("left", "right"):
            if side not in sides:
                continue
            c = sides[side]
            colour = SIDE_COLOURS[side]
            ax.fill_between(c.pct, c.mean - c.sd, c.mean + c.sd, color=colour, alpha=0.18, lw=0)
            ax.plot(c.pct, c.mean, color=colour, lw=1.4,
                    label=f"{_(SIDE_LABELS[side])} (n = {c.n_cycles})")
        for i, overlay in enumerate(overlays):
            dash = OVERLAY_DASHES[i % 3]
            for side in ("left", "right"):
                if side in overlay.curves:
                    c = overlay.curves[side]
                    ax.plot(c.pct, c.mean, color=SIDE_COLOURS[side], lw=0.9, ls=dash, alpha=0.8,
                            label=f"{_(SIDE_LETTERS[side])}, {overlay.label}")
        for side, pct in (toe_off_pct or {}).items():
            if side in SIDE_COLOURS and np.isfinite(pct):
                ax.axvline(pct, color=SIDE_COLOURS[side], lw=0.8, ls=(0, (2, 2)))
        ax.set_xlim(0, 100)
        ax.set_xticks([0, 20, 40, 60, 80, 100])
        ax.set_xlabel(_("gait cycle (%)"))
        ax.set_ylabel(_("angle ({unit})").format(unit=unit))
        ax.set_title(_(CURVE_TITLES.get(variable, variable)), loc="left")
        ax.axhline(0.0, color="#444444", lw=0.4)
        ax.grid(True, color="#e6e6e6", lw=0.5)
        return svg_markup(fig)



def curve_legend(*, norm_label: str | None, overlay_labels: Sequence[str] = ()) -> str:
    """The legend shared by all curve figures (drawn once above them), as SVG."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Line2D | Patch] = [
        Line2D([], [], color=SIDE_COLOURS["left"], lw=1.6, label=_("Left mean ± 1 SD")),
        Line2D([], [], color=SIDE_COLOURS["right"], lw=1.6, label=_("Right mean ± 1 SD")),
        Line2D([], [], color="#555555", lw=0.9, ls=(0, (2, 2)),
               label=_("toe-off (side colour)")),
    ]
    if norm_label:
        handles.append(Patch(color=NORM_COLOUR, alpha=0.35, label=norm_label))
    for i, label in enumerate(overlay_labels):
        handles.append(Line2D([], [], color="#333333", lw=0.9, ls=OVERLAY_DASHES[i % 3],
                              label=label))
    with plt.rc_context(_RC):  # type: ignore[arg-type]
        fig = plt.figure(figsize=(7.2, 0.32 * (1 + (len(handles) - 1) // 4)))
        fig.legend(handles=handles, loc="center", ncols=4, frameon=False, fontsize=7.5)
        return svg_markup(fig)


def _decimate(t: np.ndarray, y: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Bin a long signal to at most ``max_points`` means (keeps the SVG small; NaN bins stay)."""
    if len(t) <= max_points:
        return t, y
    edges = np.linspace(0, len(t), max_points + 1).astype(int)
    tb = np.array([t[a:b].mean() for a, b in itertools.pairwise(edges)])
    with np.errstate(all="ignore"):
        yb = np.array(
            [np.nanmean(y[a:b]) if np.isfinite(y[a:b]).any() else np.nan
             for a, b in itertools.pairwise(edges)]
        )
    return tb, yb


TRUNK_PLANES: tuple[tuple[str, str, str], ...] = (
    ("trunk_inclination_sagittal_deg", N_("sagittal (+ forward)"), "#009E73"),
    ("trunk_inclination_frontal_deg", N_("frontal"), "#CC79A7"),
)
"""(cycles.csv column, legend label, Okabe–Ito colour) of the trunk plot's two planes."""


def trunk_figure(
    *,
    cycles: pd.DataFrame,
    signal: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> str | None:
    """Trunk inclination over the session: per cycle (points) and, when given, continuously.

    Parameters
    ----------
    cycles : DataFrame
        ``cycles.csv`` rows (valid ones are drawn filled, invalid hollow).
    signal : (time_s, sagittal_deg, frontal_deg), optional
        Continuous inclination, each shape (n_frames,).

    Returns
    -------
    str or None
        SVG markup, or None when there is nothing to draw.
    """
    with plt.rc_context(_RC):  # type: ignore[arg-type]
        fig = trunk_plot(cycles=cycles, signal=signal)
        return None if fig is None else svg_markup(fig)


def trunk_plot(
    *,
    cycles: pd.DataFrame,
    signal: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Figure | None:
    """The matplotlib figure of :func:`trunk_figure` (call it inside the report's rc context).

    The legend names colours (one per plane) and marks (per frame, cycle mean, invalid cycle)
    separately rather than every combination, and takes as many rows as it needs to stay
    inside the figure.
    """
    from matplotlib.lines import Line2D

    have = [c for c in TRUNK_PLANES if c[0] in cycles and cycles[c[0]].notna().any()]
    if not have and signal is None:
        return None
    fig, ax = plt.subplots(figsize=(7.2, 2.1), layout="constrained")
    planes = list(TRUNK_PLANES) if signal is not None else have
    handles = [
        Line2D([], [], color=colour, lw=1.4, label=_(label)) for _col, label, colour in planes
    ]
    if signal is not None:
        t, sag, fro = signal
        for y, (_col, _label, colour) in zip((sag, fro), TRUNK_PLANES, strict=True):
            tb, yb = _decimate(t, y, 1500)
            ax.plot(tb, yb, color=colour, lw=0.7, alpha=0.55)
        handles.append(Line2D([], [], color="#555555", lw=0.7, alpha=0.55, label=_("per frame")))
    mid = (0.5 * (cycles["start_s"] + cycles["end_s"])).to_numpy() if not cycles.empty else None
    valid = cycles["valid"].to_numpy(bool)
    any_mean = any_invalid = False
    for col, _label, colour in have:
        assert mid is not None
        y = cycles[col].to_numpy(dtype=np.float64)
        order = np.argsort(mid)
        ok = order[valid[order]]
        # Markers only for short sessions: thousands of SVG markers make the PDF slow.
        style = "o-" if ok.size <= MAX_MARKERS else "-"
        if ok.size:
            ax.plot(mid[ok], y[ok], style, ms=2.2, lw=0.6, color=colour)
            any_mean = True
        if (~valid).any() and (~valid).sum() <= MAX_MARKERS:
            ax.plot(mid[~valid], y[~valid], "o", ms=2.2, mfc="none", color=colour, mew=0.6)
            any_invalid = True
    if any_mean:
        handles.append(Line2D([], [], color="#555555", marker="o", ms=2.2, lw=0.6,
                              label=_("cycle mean")))
    if any_invalid:
        handles.append(Line2D([], [], color="#555555", marker="o", ms=2.2, mfc="none",
                              mew=0.6, ls="none", label=_("invalid cycle")))
    ax.set_xlabel(_("time in session (s)"))
    ax.set_ylabel(_("inclination (°)"))
    ax.axhline(0.0, color="#444444", lw=0.4)
    ax.grid(True, color="#e6e6e6", lw=0.5)
    _fitted_legend(fig, handles)
    return fig


def _fitted_legend(fig: Figure, handles: Sequence[Any]) -> None:
    """A legend above the axes in as few rows as keep it inside the figure's width."""
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    for ncols in range(len(handles), 0, -1):
        legend = fig.legend(handles=handles, loc="outside upper center", frameon=False,
                            ncols=ncols)
        if legend.get_window_extent(renderer).width <= fig.bbox.width * 0.98 or ncols == 1:
            return
        legend.remove()


def _ticks(x: np.ndarray, y0: float, y1: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertical ticks at ``x`` as one NaN-separated polyline (a single SVG path)."""
    xs = np.repeat(x, 3)
    ys = np.tile([y0, y1, np.nan], x.size)
    xs[2::3] = np.nan
    return xs, ys


def timeline_figure(
    *, events: pd.DataFrame | None, cycles: pd.DataFrame, duration_s: float | None
) -> str | None:
    """Gait events over the session, one lane per side; invalid cycles shaded.

    Returns
    -------
    str or None
        SVG markup, or None when the session has neither events nor cycles.
    """
    if (events is None or events.empty) and cycles.empty:
        return None
    with plt.rc_context(_RC):  # type: ignore[arg-type]
        fig, ax = plt.subplots(figsize=(7.2, 1.55), layout="constrained")
        lanes = {"left": 1.0, "right": 0.0}
        for side, y in lanes.items():
            rows = cycles[(cycles["side"] == side) & ~cycles["valid"]]
            if not rows.empty:
                # One compound path for all invalid spans (one SVG element, not hundreds).
                rects = [
                    MplPath([(a, y + 0.05), (b, y + 0.05), (b, y + 0.95), (a, y + 0.95),
                             (a, y + 0.05)], closed=True)
                    for a, b in zip(rows["start_s"], rows["end_s"], strict=True)
                ]
                ax.add_patch(PathPatch(MplPath.make_compound_path(*rects), color="#bbbbbb",
                                       alpha=0.6, lw=0))
            if events is not None and not events.empty:
                ev = events[events["side"] == side]
                hs = ev[ev["kind"] == "heel_strike"]["time_s"].to_numpy(dtype=np.float64)
                to = ev[ev["kind"] == "toe_off"]["time_s"].to_numpy(dtype=np.float64)
                ax.plot(*_ticks(hs, y + 0.1, y + 0.9), color=SIDE_COLOURS[side], lw=0.6)
                ax.plot(*_ticks(to, y + 0.3, y + 0.7), color=SIDE_COLOURS[side], lw=0.6,
                        alpha=0.6)
        ax.set_yticks([0.5, 1.5], [_("Right"), _("Left")])
        ax.set_ylim(0, 2)
        if duration_s:
            ax.set_xlim(0, duration_s)
        ax.set_xlabel(_("time in session (s) — tall ticks: heel strike, short: toe-off, "
                        "grey: invalid cycle"))
        ax.spines["left"].set_visible(False)
        ax.tick_params(axis="y", length=0)
        return svg_markup(fig)


def map_figure(scores: Any, /) -> str | None:
    """The Movement Analysis Profile: each variable's GVS per side, then the GPS (degrees).

    ``scores`` is a :class:`gaitlab.report.gps.GaitScores`; None when it is None.
    """
    from gaitlab.report.gps import GPS_VARIABLES

    if scores is None:
        return None
    with plt.rc_context(_RC):  # type: ignore[arg-type]
        labels = [_(GPS_VARIABLES[v]) for v in scores.variables] + [_("GPS")]
        fig, ax = plt.subplots(figsize=(7.2, 2.2), layout="constrained")
        x = np.arange(len(labels), dtype=np.float64)
        for k, side in enumerate(("left", "right")):
            values = [scores.gvs.get((v, side), np.nan) for v in scores.variables]
            values.append(scores.gps_side.get(side, np.nan))
            ax.bar(x + (k - 0.5) * 0.38, values, width=0.36, color=SIDE_COLOURS[side],
                   label=_(SIDE_LABELS[side]))
        ax.axvline(len(scores.variables) - 0.5, color=NORM_COLOUR, lw=0.8)
        ax.set_xticks(x, labels)
        ax.set_ylabel(_("score (°)"))
        ax.legend(loc="upper left", frameon=False, ncols=2)
        ax.set_ylim(0, max(1.0, 1.25 * float(np.nanmax(
            [*scores.gvs.values(), *scores.gps_side.values()]))))
        return svg_markup(fig)


def bland_altman_figure(
    points: dict[str, tuple[np.ndarray, np.ndarray]],
    /,
    *,
    title: str,
    unit: str,
    bias: float,
    loa: tuple[float, float],
) -> str:
    """A Bland–Altman plot: each pair's difference against its mean.

    Per side (the side colours), with the bias (solid) and the 95 % limits of agreement
    (dashed); the legend is the page's, once for all plots.

    Parameters
    ----------
    points : dict of side to (means, differences)
        In the display unit; differences are gaitlab − reference.
    title, unit : str
        The parameter's name and display unit (already translated).
    bias, loa : float
        The bias and the two limits, display unit (drawn where finite).

    Returns
    -------
    str
        SVG markup.
    """
    with plt.rc_context(_RC):  # type: ignore[arg-type]
        fig, ax = plt.subplots(figsize=(3.55, 2.3), layout="constrained")
        for side in ("left", "right"):
            if side in points and len(points[side][0]):
                means, diffs = points[side]
                ax.scatter(means, diffs, s=9, color=SIDE_COLOURS[side], alpha=0.75, lw=0)
        ax.axhline(0.0, color="#444444", lw=0.4)
        if np.isfinite(bias):
            ax.axhline(bias, color="#1d1d1d", lw=1.0)
        for limit in loa:
            if np.isfinite(limit):
                ax.axhline(limit, color="#1d1d1d", lw=0.8, ls=(0, (4, 2)))
        ax.set_xlabel(_("mean of the two systems ({unit})").format(unit=unit))
        ax.set_ylabel(_("gaitlab − reference ({unit})").format(unit=unit))
        ax.set_title(title, loc="left")
        ax.grid(True, color="#e6e6e6", lw=0.5)
        return svg_markup(fig)
