"""The headline parameters of the report's key table, computed from ``cycles.csv``.

Every number in the key table is the mean (± SD, n) of one column of ``cycles.csv`` over the
valid cycles, per side or over both sides, converted to the display unit at the very end; the
table's numbers are therefore the cycles table's numbers, nothing re-derived.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from gaitlab.gait.summary import symmetry_index_pct
from gaitlab.report.i18n import N_, _, decimal_symbol
from gaitlab.report.norms import Norms, ParameterNorm
from gaitlab.report.uncertainty import (
    Interval,
    MeasurementError,
    mean_interval,
    symmetry_interval,
)

SIDE_LETTERS = {"left": N_("L"), "right": N_("R")}
"""A side's letter wherever the report abbreviates it (a message of the catalogue)."""
SIDE_NAMES: dict[str, str] = {"left": N_("left"), "right": N_("right"), "both": N_("both sides")}
"""A side's name in running text (messages of the catalogue)."""


@dataclass(frozen=True)
class KeyParameter:
    """A row of the key table.

    Attributes
    ----------
    column : str
        Column of ``cycles.csv`` (SI units).
    label : str
        What the physician reads (an English message of the catalogue: shown as ``_(label)``).
    per_side : bool
        One value per side (with symmetry) or one over both sides.
    unit : str
        Display unit; ``scale`` converts the SI value into it (a message too: ``% cycle``).
    decimals : int
        Decimals shown.
    """

    column: str
    label: str
    per_side: bool
    unit: str
    scale: float = 1.0
    decimals: int = 1


KEY_PARAMETERS: tuple[KeyParameter, ...] = (
    KeyParameter("speed_m_s", N_("Walking speed"), False, "m/s", 1.0, 2),
    KeyParameter("cadence_steps_per_min", N_("Cadence"), False, N_("steps/min"), 1.0, 1),
    KeyParameter("step_length_m", N_("Step length"), True, "cm", 100.0, 1),
    KeyParameter("stance_pct", N_("Stance"), True, N_("% cycle"), 1.0, 1),
    KeyParameter("double_support_pct", N_("Double support"), False, N_("% cycle"), 1.0, 1),
    KeyParameter("step_width_m", N_("Step width"), False, "cm", 100.0, 1),
    KeyParameter("knee_rom_deg", N_("Knee range of motion"), True, "°", 1.0, 1),
    KeyParameter(
        "trunk_inclination_sagittal_deg", N_("Trunk inclination, sagittal (+ forward)"), False,
        "°", 1.0, 1,
    ),
)
"""The headline parameters, in the order of the key table (issue 6)."""


@dataclass(frozen=True)
class Stat:
    """Mean, SD and count of one parameter over valid cycles, in SI units."""

    mean: float
    sd: float
    n: int

    @property
    def available(self) -> bool:
        """Whether there is at least one finite value."""
        return self.n > 0 and math.isfinite(self.mean)


def stat(valid: pd.DataFrame, column: str, side: str | None = None) -> Stat:
    """Mean, SD (ddof 1; 0 for one cycle) and n of ``column`` over ``valid`` rows of one side."""
    if column not in valid:
        return Stat(math.nan, math.nan, 0)
    rows = valid if side is None else valid[valid["side"] == side]
    values = rows[column].to_numpy(dtype=np.float64)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return Stat(math.nan, math.nan, 0)
    sd = float(values.std(ddof=1)) if values.size > 1 else 0.0
    return Stat(float(values.mean()), sd, int(values.size))


def symmetry_text(si: float) -> str:
    """``'2.1 % (L > R)'``: the magnitude and which side is larger."""
    if not math.isfinite(si):
        return _("n/a")
    side = _("L > R") if si > 0 else _("R > L") if si < 0 else _("L = R")
    return f"{fmt(abs(si), 1)} % ({side})"


def fmt(value: float | None, decimals: int, *, signed: bool = False) -> str:
    """Format a number with fixed decimals and a true minus sign; "n/a" when missing.

    The decimal separator and "n/a" are the report language's (:mod:`gaitlab.report.i18n`).
    """
    if value is None or not math.isfinite(value):
        return _("n/a")
    if round(value, decimals) == 0:
        value = 0.0  # no "−0.0"
    text = f"{value:+.{decimals}f}" if signed else f"{value:.{decimals}f}"
    return text.replace("-", "−").replace(".", decimal_symbol())


@dataclass(frozen=True)
class KeyValue:
    """One displayed value of the key table with its flag against the normal range."""

    side: str  # "left", "right" or "both"
    stat: Stat
    display: str
    sd_display: str
    outside: bool
    direction: str = ""  # "above" or "below" the normal range when outside
    interval: Interval | None = None  # 95 % interval of the mean (SI units)
    ci_display: str = ""


@dataclass(frozen=True)
class KeyRow:
    """A row of the key table, ready for the template."""

    param: KeyParameter
    values: tuple[KeyValue, ...]
    norm: ParameterNorm | None
    range_display: str
    range_source: str
    symmetry_display: str
    symmetry_index: float
    symmetry_interval: Interval | None = None
    symmetry_ci_display: str = ""

    @property
    def symmetry_uncertain(self) -> bool:
        """Whether the symmetry index's interval holds 0: no asymmetry these data can show."""
        return self.symmetry_interval is not None and self.symmetry_interval.holds_zero

    @property
    def any_outside(self) -> bool:
        """Whether any of the row's values is outside the normal range."""
        return any(v.outside for v in self.values)

    @property
    def flag(self) -> str:
        """``'above'``, ``'below'``, both joined, or ``''``."""
        found = dict.fromkeys(v.direction for v in self.values if v.outside)
        return " / ".join(found)


def interval_text(interval: Interval | None, scale: float, decimals: int) -> str:
    """``'43.1 … 48.3'``: the 95 % interval in the display unit; empty without an interval.

    Short, so that the key table keeps its width in every language (the table's note says
    what the interval is).
    """
    if interval is None:
        return ""
    low, high = fmt(interval.low * scale, decimals), fmt(interval.high * scale, decimals)
    return f"{low} … {high}"


def _side_values(valid: pd.DataFrame, column: str, side: str) -> np.ndarray:
    if column not in valid:
        return np.zeros(0)
    rows = valid if side == "both" else valid[valid["side"] == side]
    return rows[column].to_numpy(dtype=np.float64)


def key_rows(
    valid: pd.DataFrame, norms: Norms | None, measurement: MeasurementError | None = None
) -> list[KeyRow]:
    """Build the key table from the valid cycles and the norms' parameter ranges.

    Each per-side mean and each symmetry index carries its 95 % interval
    (:mod:`gaitlab.report.uncertainty`): the cycles' spread, and the pipeline's measured error
    when ``measurement`` has it for the parameter.
    """
    rows = []
    for p in KEY_PARAMETERS:
        norm = norms.parameters.get(p.column) if norms is not None else None
        sides = ("left", "right") if p.per_side else ("both",)
        values = []
        for side in sides:
            s = stat(valid, p.column, None if side == "both" else side)
            outside = bool(norm is not None and s.available and not norm.contains(s.mean))
            direction = ""
            if outside and norm is not None:
                direction = N_("above") if s.mean > norm.high else N_("below")
            u95 = measurement.for_side(p.column, side) if measurement and p.per_side else None
            interval = mean_interval(_side_values(valid, p.column, side), u95)
            values.append(
                KeyValue(
                    side=side,
                    stat=s,
                    display=fmt(s.mean * p.scale, p.decimals),
                    sd_display=fmt(s.sd * p.scale, p.decimals),
                    outside=outside,
                    direction=direction,
                    interval=interval,
                    ci_display=interval_text(interval, p.scale, p.decimals),
                )
            )
        if norm is not None:
            range_display = (
                f"{fmt(norm.low * p.scale, p.decimals)}–{fmt(norm.high * p.scale, p.decimals)}"
            )
            range_source = norm.source or _("norms file")
        else:
            range_display, range_source = _("not available"), ""
        si, si_interval = math.nan, None
        if p.per_side:
            si = symmetry_index_pct(values[0].stat.mean, values[1].stat.mean)
            u95_si = measurement.for_side(p.column, "symmetry_index") if measurement else None
            si_interval = symmetry_interval(
                _side_values(valid, p.column, "left"), _side_values(valid, p.column, "right"),
                u95_si,
            )
        rows.append(
            KeyRow(
                param=p,
                values=tuple(values),
                norm=norm,
                range_display=range_display,
                range_source=range_source,
                symmetry_display=symmetry_text(si) if p.per_side else "",
                symmetry_index=si,
                symmetry_interval=si_interval,
                symmetry_ci_display=interval_text(si_interval, 1.0, 1),
            )
        )
    return rows
