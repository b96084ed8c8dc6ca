"""Comparison with earlier sessions: the change table and the curve overlays.

A change is judged against the stride-to-stride variability of the measure in both sessions:
the difference of the two session means is "beyond variability" when it exceeds
1.96 · √(SD₁²/n₁ + SD₂²/n₂), the half-width of the 95 % confidence interval of a difference of
means (Welch). It says the change is unlikely to be noise of this patient's strides; whether it
matters clinically is the physician's call (compare with the measure's MCID where one exists).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import date

from gaitlab.report.keytable import KEY_PARAMETERS, KeyParameter, Stat, fmt, stat
from gaitlab.report.session import Session

Z_95 = 1.96


@dataclass(frozen=True)
class Change:
    """The change of one parameter (one side) from an earlier session to this one, SI units."""

    param: KeyParameter
    side: str
    earlier: Stat
    current: Stat
    difference: float
    threshold: float
    beyond_variability: bool

    @property
    def effect_size(self) -> float:
        """Difference over the pooled stride-to-stride SD (Cohen's d); NaN when undefined."""
        a, b = self.earlier, self.current
        if a.n < 2 or b.n < 2:
            return math.nan
        pooled = math.sqrt(((a.n - 1) * a.sd**2 + (b.n - 1) * b.sd**2) / (a.n + b.n - 2))
        return self.difference / pooled if pooled > 0 else math.nan

    def row(self) -> dict[str, str | bool]:
        """Display strings of this change for the template."""
        p = self.param
        return {
            "label": p.label + ("" if self.side == "both" else f" ({self.side[0].upper()})"),
            "unit": p.unit,
            "earlier": fmt(self.earlier.mean * p.scale, p.decimals),
            "current": fmt(self.current.mean * p.scale, p.decimals),
            "difference": fmt(self.difference * p.scale, p.decimals, signed=True),
            "threshold": fmt(self.threshold * p.scale, p.decimals),
            "effect_size": _effect_text(self.effect_size),
            "beyond": self.beyond_variability,
            "available": self.earlier.available and self.current.available,
        }


def _effect_text(d: float) -> str:
    # Beyond ±99 SD the number says only "the SD is tiny" (e.g. simulated data).
    if math.isfinite(d) and abs(d) > 99:
        return "> +99" if d > 0 else "< −99"
    return fmt(d, 2, signed=True)


def change(earlier: Session, current: Session, param: KeyParameter, side: str) -> Change:
    """The change of ``param`` on ``side`` (``'both'`` pools sides) between two sessions."""
    key = None if side == "both" else side
    a = stat(earlier.valid_cycles, param.column, key)
    b = stat(current.valid_cycles, param.column, key)
    diff = b.mean - a.mean
    if a.available and b.available:
        threshold = Z_95 * math.sqrt(a.sd**2 / a.n + b.sd**2 / b.n)
        beyond = abs(diff) > threshold
    else:
        threshold, beyond = math.nan, False
    return Change(param, side, a, b, diff, threshold, bool(beyond))


def change_table(earlier: Session, current: Session) -> list[Change]:
    """Every key parameter (per side where it has sides) from ``earlier`` to ``current``."""
    out = []
    for p in KEY_PARAMETERS:
        for side in ("left", "right") if p.per_side else ("both",):
            out.append(change(earlier, current, p, side))
    return out


def _parse_date(text: str | None) -> date | None:
    if not text:
        return None
    try:
        return date.fromisoformat(str(text)[:10])
    except ValueError:
        return None


def order_earlier(sessions: Sequence[Session]) -> list[Session]:
    """Earlier sessions oldest first: by ``session_date`` when all have one, else as given."""
    dates = [_parse_date(s.session_date) for s in sessions]
    if all(d is not None for d in dates):
        return [s for _, _, s in sorted(zip(dates, range(len(sessions)), sessions, strict=True))]
    return list(sessions)


def interval_days(earlier: Session, current: Session) -> int | None:
    """Days from ``earlier`` to ``current`` when both have dates."""
    a, b = _parse_date(earlier.session_date), _parse_date(current.session_date)
    return None if a is None or b is None else (b - a).days
