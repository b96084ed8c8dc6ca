"""95 % intervals of the report's per-side means and symmetry indices.

Two sources of uncertainty, combined in quadrature:

* **the cycles** — a session's mean over n valid cycles varies from cycle to cycle: the
  standard error ``SD / √n``, times Student's t (0.975, n − 1);
* **the measurement** — what the pose pipeline gets wrong on a whole session, per side: the
  ``u95`` (1.96 × RMS of the per-session errors, bias included) measured through ``gaitlab
  analyze`` on held-out sessions with impairments on each side
  (``benchmarks/measure_side_error.py``, stored in ``gaitlab/data/models/measurement_error.json``
  in each ``cycles.csv`` column's own unit, for the models whose SHA-256 it names). Other
  models have no such figure: their intervals are the cycles' alone, and the report says so.

A symmetry index ``SI = 200 (L − R) / (L + R)`` (Robinson et al. 1987) takes the cycles' part by
the delta method on the two side means (independent sides) and the measurement's part from the
measured error of the SI itself (the per-side errors are correlated, so their u95 would
overstate it). An SI whose interval holds 0 is an asymmetry these data cannot show: the report
shows it as such, not flagged. Intervals: ``half = √((t·SE)² + u95²)``.

A change between two sessions (:func:`gaitlab.report.compare.judge_change`) adds each
session's measurement SD (not its u95: a patient's bias repeats from visit to visit, its
scatter does not) to the two standard errors of its MDC95.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from gaitlab.gait.summary import symmetry_index_pct

__all__ = [
    "MEASUREMENT_ERROR_FILE",
    "Interval",
    "MeasurementError",
    "cycles_half_width",
    "mean_interval",
    "measurement_error_for",
    "measurement_error_of_run",
    "symmetry_interval",
]

log = logging.getLogger(__name__)

MEASUREMENT_ERROR_FILE = Path(__file__).resolve().parent.parent / "data" / "models" / (
    "measurement_error.json"
)
"""The shipped models' measured per-side error (``benchmarks/measure_side_error.py --write``)."""


@dataclass(frozen=True)
class Interval:
    """A 95 % interval: the value, its bounds and whether the measurement error is in it."""

    value: float
    low: float
    high: float
    with_measurement: bool

    @property
    def holds_zero(self) -> bool:
        """Whether 0 lies inside (a difference or asymmetry these data cannot show)."""
        return self.low <= 0.0 <= self.high


@dataclass(frozen=True)
class MeasurementError:
    """The pipeline's u95 per parameter (``cycles.csv`` column, SI units) and side."""

    u95: dict[str, dict[str, float]]  # column -> {"left", "right", "symmetry_index"} -> u95
    source: str  # the table's file name
    sd: dict[str, dict[str, float]] = field(default_factory=dict)  # the errors' SD, same keys
    n_sessions: int = 0  # the held-out simulated sessions the table was measured on

    def for_side(self, column: str, side: str) -> float | None:
        """u95 of a side's session mean, in the column's SI unit; None when not measured."""
        return self.u95.get(column, {}).get(side)

    def sd_for_side(self, column: str, side: str) -> float | None:
        """SD of a side's per-session error (its bias repeats from session to session)."""
        return self.sd.get(column, {}).get(side)


def measurement_error_of_run(run: Mapping[str, Any], /) -> MeasurementError | None:
    """The measured error of a run's pose models (``run.json``'s SHA-256s), if measured."""
    models = run.get("models")
    if not isinstance(models, list):
        return None
    shas = tuple(str(m.get("sha256") or "") for m in models if isinstance(m, dict))
    return measurement_error_for(shas) if shas and all(shas) else None


@lru_cache(maxsize=8)
def _load(path: Path) -> dict[str, Any] | None:
    try:
        record = json.loads(path.read_text("utf-8"))
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def measurement_error_for(
    models_sha256: tuple[str, ...], /, *, path: Path = MEASUREMENT_ERROR_FILE
) -> MeasurementError | None:
    """The measured error of these models (their SHA-256 in run.json order), if measured.

    A file whose models differ is not these models' (None); a malformed one (a non-list of
    hashes, a non-number, a negative or non-finite u95 or SD) is logged and ignored (None): the
    report's intervals then rest on the cycles alone.
    """
    record = _load(path)
    if record is None:
        return None
    try:
        return _measurement_error(record, models_sha256, path=path)
    except (AttributeError, TypeError, ValueError) as err:
        log.warning("%s is malformed (%s): the report's intervals use the cycles alone", path, err)
        return None


def _measurement_error(
    record: dict[str, Any], models_sha256: tuple[str, ...], /, *, path: Path
) -> MeasurementError | None:
    shas = record.get("models_sha256")
    if not isinstance(shas, list) or not all(isinstance(x, str) for x in shas):
        raise ValueError("models_sha256 is not a list of hashes")
    if tuple(shas) != tuple(models_sha256):
        return None
    parameters = record.get("parameters", {})
    if not isinstance(parameters, dict):
        raise ValueError("parameters is not a mapping")
    tables: dict[str, dict[str, dict[str, float]]] = {"u95": {}, "sd": {}}
    n = 0
    for column, entry in parameters.items():  # the columns' own units
        for key, table in tables.items():
            table[column] = {}
            for part in ("left", "right", "symmetry_index"):
                values = entry.get(part)
                if not isinstance(values, dict) or key not in values:
                    continue
                value = float(values[key])
                if not math.isfinite(value) or value < 0:
                    raise ValueError(f"{column}.{part}.{key} = {value} is not a spread")
                table[column][part] = value
        for part in ("left", "right"):
            if isinstance(entry.get(part), dict):
                n = max(n, int(entry[part].get("n_sessions", 0)))
    return MeasurementError(tables["u95"], source=path.name, sd=tables["sd"], n_sessions=n)


def cycles_half_width(sd: float, n: int, /) -> float | None:
    """Half-width of the 95 % interval of a mean over ``n`` cycles of spread ``sd``.

    Student's t (0.975, n − 1) × SD / √n; None below 2 cycles. The one cycle-to-cycle
    interval of gaitlab: the report's (:func:`mean_interval`, with the measurement's u95 beside
    it) and the history's error bars.
    """
    if n < 2 or not math.isfinite(sd):
        return None
    return float(stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n))


def mean_interval(values: np.ndarray, u95: float | None, /) -> Interval | None:
    """The 95 % interval of a side's mean over its cycles, with the measurement's u95."""
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    cycles = cycles_half_width(float(values.std(ddof=1)), values.size) if values.size > 1 else None
    if cycles is None and u95 is None:
        return None
    half = math.hypot(cycles or 0.0, u95 or 0.0)
    mean = float(values.mean()) if values.size else math.nan
    return Interval(mean, mean - half, mean + half, with_measurement=u95 is not None)


def symmetry_interval(
    left: np.ndarray, right: np.ndarray, u95_si: float | None, /
) -> Interval | None:
    """The 95 % interval of the symmetry index (%) of two sides' cycles."""
    a = np.asarray(left, dtype=np.float64)
    b = np.asarray(right, dtype=np.float64)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if a.size < 2 or b.size < 2:
        return None
    mean_l, mean_r = float(a.mean()), float(b.mean())
    total = mean_l + mean_r
    if abs(total) < 1e-12:
        return None
    si = symmetry_index_pct(mean_l, mean_r)
    grad_l = 400.0 * mean_r / total**2
    grad_r = -400.0 * mean_l / total**2
    se = math.sqrt(grad_l**2 * a.var(ddof=1) / a.size + grad_r**2 * b.var(ddof=1) / b.size)
    half = math.hypot(1.96 * se, u95_si or 0.0)
    return Interval(si, si - half, si + half, with_measurement=u95_si is not None)
