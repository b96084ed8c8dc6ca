"""Comparison with earlier sessions: the change table and the curve overlays.

A change is judged against the stride-to-stride variability of the measure in both sessions
(:func:`judge_change`, also the patient history's criterion): the difference of the two
session means is "beyond variability" when it exceeds the minimal detectable change

    MDC95 = 1.96 · √(SEM₁² + SEM₂²),   SEM = SD / √n of each session mean,

the half-width of the 95 % confidence interval of a difference of means (Welch); with equal
SEMs it is the textbook 1.96 · √2 · SEM. Where the pose pipeline's own session-to-session
scatter of the measure was measured (:mod:`gaitlab.report.uncertainty`), its SD for each
session's models joins the SEMs under the root. It says the change is unlikely to be noise of this
patient's strides; whether it matters clinically is the physician's call (compare with the
measure's MCID where one exists).

A change is only judged when both sessions have :data:`MIN_CYCLES_TO_JUDGE` valid cycles, and
never when the MDC is zero or undefined (no stride-to-stride variation measured): a threshold
of zero would call every difference significant. Sessions walked at different walker speeds
(more than :data:`WALKER_SPEED_TOLERANCE_M_S` apart) are compared with a caveat: cadence, step
length, stance and double support all change with speed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import date
from typing import Any

from gaitlab.report.i18n import N_, _
from gaitlab.report.keytable import KEY_PARAMETERS, SIDE_LETTERS, KeyParameter, Stat, fmt, stat
from gaitlab.report.quality import finite_number
from gaitlab.report.session import Session
from gaitlab.report.uncertainty import MeasurementError, measurement_error_of_run

Z_95 = 1.96
MIN_CYCLES_TO_JUDGE = 5
"""Fewest valid cycles (of the side compared) each session needs for its change to be judged.

The MDC rests on each session's SD, and an SD from n cycles is itself uncertain by about
1/√(2(n − 1)) of its value: ±71 % from 2 cycles, ±35 % from 5, ±24 % from 10. Below 5 the MDC
is little more than a guess (two cycles once gave step width an MDC95 of 0.2 cm); 5 is also
about what a short walker session of 10–15 s yields per side."""
WALKER_SPEED_TOLERANCE_M_S = 0.05
"""Walker set speeds further apart than this make a change "at different walker speeds"."""

VERDICTS: dict[str, str] = {
    "beyond": N_("beyond variability"),
    "within": N_("within variability"),
    "too few cycles": N_("not enough cycles to judge"),
    "no variability": N_("cannot judge: no stride-to-stride variation measured"),
    "not available": N_("not available"),
}
"""What :func:`judge_change` can say, as the reports show it."""


@dataclass(frozen=True)
class Judgement:
    """Whether a change between two session means exceeds its MDC95 (SI units)."""

    mdc95: float  # NaN when not judged
    verdict: str  # a key of VERDICTS

    @property
    def beyond(self) -> bool:
        """Whether the change is beyond the stride-to-stride variability."""
        return self.verdict == "beyond"


def mdc95(
    sd_a: float, n_a: int, sd_b: float, n_b: int, /, measurement_sd: float = 0.0
) -> float:
    """1.96 · √(SD₁²/n₁ + SD₂²/n₂ + σ²); NaN when either session has fewer than 2 cycles.

    ``measurement_sd`` is σ, the pipeline's own scatter of a session's mean over the two
    sessions (√(σ₁² + σ₂²), :mod:`gaitlab.report.uncertainty`); 0 where it is not measured.
    """
    if n_a < 2 or n_b < 2:
        return math.nan
    return Z_95 * math.sqrt(sd_a**2 / n_a + sd_b**2 / n_b + measurement_sd**2)


def measurement_sd(
    earlier: MeasurementError | None, current: MeasurementError | None, column: str, side: str,
    /,
) -> float:
    """√(σ₁² + σ₂²) of a measure on one side over two sessions' models; 0 where not measured."""
    parts = [m.sd_for_side(column, side) for m in (earlier, current) if m is not None]
    return math.sqrt(sum(p * p for p in parts if p is not None))


def judge_change(
    difference: float, sd_a: float, n_a: int, sd_b: float, n_b: int, /,
    measurement_sd: float = 0.0,
) -> Judgement:
    """Judge a change of a session mean against the two sessions' variability.

    Parameters
    ----------
    difference : float
        Later mean − earlier mean.
    sd_a, sd_b : float
        Stride-to-stride SDs of the two sessions (ddof 1).
    n_a, n_b : int
        Their numbers of valid cycles with a value.
    measurement_sd : float
        The pipeline's scatter of the two session means (:func:`measurement_sd`), in the
        threshold beside the strides' own; 0 where it is not measured.

    Returns
    -------
    Judgement
        ``not available`` without a finite difference, ``too few cycles`` when either session
        has fewer than :data:`MIN_CYCLES_TO_JUDGE`, ``no variability`` when the MDC95 is zero
        or undefined, else ``beyond`` or ``within``.
    """
    if not math.isfinite(difference):
        return Judgement(math.nan, "not available")
    if min(n_a, n_b) < MIN_CYCLES_TO_JUDGE:
        return Judgement(math.nan, "too few cycles")
    threshold = mdc95(sd_a, n_a, sd_b, n_b, measurement_sd)
    if not (math.isfinite(threshold) and threshold > 0):
        return Judgement(math.nan, "no variability")
    return Judgement(threshold, "beyond" if abs(difference) > threshold else "within")


def walker_speed_caveat(earlier_m_s: float | None, current_m_s: float | None, /) -> str | None:
    """``"walker speed 0.30 → 0.50 m/s"`` when both are known and differ beyond the tolerance."""
    if earlier_m_s is None or current_m_s is None:
        return None
    if abs(current_m_s - earlier_m_s) <= WALKER_SPEED_TOLERANCE_M_S + 1e-9:
        return None
    return _("walker speed {earlier} → {current} m/s").format(
        earlier=fmt(earlier_m_s, 2), current=fmt(current_m_s, 2)
    )


def walker_speed_m_s(run: Mapping[str, Any], /) -> float | None:
    """The walker's set speed from ``run.json`` (``session.protocol.speed_m_s``), if recorded."""
    info = run.get("session")
    protocol = info.get("protocol") if isinstance(info, dict) else None
    return finite_number(protocol.get("speed_m_s")) if isinstance(protocol, dict) else None


@dataclass(frozen=True)
class Change:
    """The change of one parameter (one side) from an earlier session to this one, SI units."""

    param: KeyParameter
    side: str
    earlier: Stat
    current: Stat
    difference: float
    threshold: float  # MDC95, NaN when not judged
    verdict: str  # a key of VERDICTS

    @property
    def beyond_variability(self) -> bool:
        """Whether the change exceeds the MDC95 (see :func:`judge_change`)."""
        return self.verdict == "beyond"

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
            "label": _(p.label) + (
                "" if self.side == "both" else " (" + _(SIDE_LETTERS[self.side]) + ")"
            ),
            "unit": _(p.unit),
            "earlier": fmt(self.earlier.mean * p.scale, p.decimals),
            "current": fmt(self.current.mean * p.scale, p.decimals),
            "difference": fmt(self.difference * p.scale, p.decimals, signed=True),
            "threshold": fmt(self.threshold * p.scale, p.decimals),
            "effect_size": _effect_text(self.effect_size),
            "beyond": self.beyond_variability,
            "verdict": _(VERDICTS[self.verdict]),
            "within": self.verdict == "within",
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
    sigma = measurement_sd(
        measurement_error_of_run(earlier.run), measurement_error_of_run(current.run),
        param.column, side,
    )
    judged = judge_change(diff, a.sd, a.n, b.sd, b.n, sigma)
    return Change(param, side, a, b, diff, judged.mdc95, judged.verdict)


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
        ordered = sorted(zip(dates, range(len(sessions)), sessions, strict=True))
        return [s for _date, _i, s in ordered]
    return list(sessions)


def interval_days(earlier: Session, current: Session) -> int | None:
    """Days from ``earlier`` to ``current`` when both have dates."""
    a, b = _parse_date(earlier.session_date), _parse_date(current.session_date)
    return None if a is None or b is None else (b - a).days
