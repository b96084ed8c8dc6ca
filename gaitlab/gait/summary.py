"""Session summary: per-side statistics, variability, symmetry, mean curves.

* mean, SD (sample, ddof = 1), coefficient of variation ``cv_pct`` = SD / |mean| · 100 and the
  number of cycles ``n``, over the **valid** cycles, per side and for both sides together;
* symmetry of each bilateral parameter: the ratio left / right and the symmetry index
  SI = 2 |L − R| / (L + R) · 100 % of Robinson, Herzog & Nigg 1987 (J Manipulative Physiol
  Ther 10:172–176), from the per-side means;
* mean ± SD curves per variable and side over the valid cycles (``curves.csv``, long format).
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Final

import numpy as np
import pandas as pd

from gaitlab import skeleton
from gaitlab.gait.kinematics import ANGLE_VARIABLES, N_PCT

__all__ = [
    "SUMMARY_PARAMETERS",
    "counts",
    "mean_curves",
    "parameter_stats",
    "symmetry",
    "symmetry_index_pct",
]

SUMMARY_PARAMETERS: Final[tuple[str, ...]] = skeleton.CYCLE_PARAMETERS
"""Cycle parameters summarised in ``summary.json``."""

MIDLINE_PARAMETERS: Final[frozenset[str]] = frozenset(
    {"trunk_inclination_sagittal_deg", "trunk_inclination_frontal_deg"}
)
"""Parameters of the body's midline: no left/right symmetry for them."""


def _finite_or_none(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def _stats(values: np.ndarray) -> dict[str, Any]:
    v = values[np.isfinite(values)]
    n = len(v)
    mean = float(np.mean(v)) if n else np.nan
    sd = float(np.std(v, ddof=1)) if n > 1 else np.nan
    cv = 100.0 * sd / abs(mean) if n > 1 and abs(mean) > 1e-12 else np.nan
    return {
        "mean": _finite_or_none(mean),
        "sd": _finite_or_none(sd),
        "cv_pct": _finite_or_none(cv),
        "n": n,
    }


def counts(events: pd.DataFrame, cycles: pd.DataFrame, /) -> dict[str, Any]:
    """``summary.json``'s ``n_events`` (side → kind → n) and ``n_cycles`` (per side, valid too)."""
    sides = cycles["side"].to_numpy(str)
    valid = cycles["valid"].to_numpy(bool)
    return {
        "n_events": {
            s: {
                k: int(((events.side == s) & (events.kind == k)).sum())
                for k in skeleton.EVENT_KINDS
            }
            for s in skeleton.SIDES
        },
        "n_cycles": {
            **{s: int(np.sum(sides == s)) for s in skeleton.SIDES},
            **{f"valid_{s}": int(np.sum(valid & (sides == s))) for s in skeleton.SIDES},
        },
    }


def parameter_stats(cycles: pd.DataFrame, /) -> dict[str, dict[str, dict[str, Any]]]:
    """Per parameter: ``{"left": stats, "right": stats, "both": stats}`` over valid cycles."""
    valid = cycles[cycles["valid"].astype(bool)] if len(cycles) else cycles
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for name in SUMMARY_PARAMETERS:
        entry: dict[str, dict[str, Any]] = {}
        for side in skeleton.SIDES:
            entry[side] = _stats(valid.loc[valid["side"] == side, name].to_numpy(np.float64))
        entry["both"] = _stats(valid[name].to_numpy(np.float64))
        out[name] = entry
    return out


def symmetry_index_pct(left: float | None, right: float | None, /) -> float:
    """Signed symmetry index, %: 200·(L − R) / |L + R| (Robinson, Herzog & Nigg 1987).

    0 is symmetric, positive means the left is larger; ``summary.json``'s
    ``symmetry_index_pct`` is its magnitude. NaN when a side is missing or L + R is zero. The
    one definition every symmetry index of gaitlab uses (summary, report, its interval, the
    comparison with a simulated truth).
    """
    if left is None or right is None or not (math.isfinite(left) and math.isfinite(right)):
        return math.nan
    denom = abs(left + right)
    return 200.0 * (left - right) / denom if denom > 1e-12 else math.nan


def symmetry(stats: dict[str, dict[str, dict[str, Any]]], /) -> dict[str, dict[str, Any]]:
    """Ratio L/R and symmetry index of each bilateral parameter, from the per-side means."""
    out: dict[str, dict[str, Any]] = {}
    for name, entry in stats.items():
        if name in MIDLINE_PARAMETERS:
            continue
        left, right = entry["left"]["mean"], entry["right"]["mean"]
        ratio = None
        if left is not None and right is not None and abs(right) > 1e-12:
            ratio = left / right
        out[name] = {
            "ratio_left_right": _finite_or_none(ratio) if ratio is not None else None,
            "symmetry_index_pct": _finite_or_none(abs(symmetry_index_pct(left, right))),
        }
    return out


def mean_curves(
    cycle_curves: dict[str, dict[str, np.ndarray]], valid: dict[str, np.ndarray], /
) -> pd.DataFrame:
    """The curves table: ``variable, side, pct, mean, sd, n_cycles`` over valid cycles.

    Parameters
    ----------
    cycle_curves : dict
        ``variable → side → ndarray (n_cycles_of_side, 101)``.
    valid : dict
        ``side → bool ndarray (n_cycles_of_side,)``.
    """
    pct = np.arange(N_PCT, dtype=np.float64)
    frames = []
    for variable in ANGLE_VARIABLES:
        for side in skeleton.SIDES:
            curves = cycle_curves[variable][side][valid[side]]
            count = np.sum(np.isfinite(curves), axis=0) if len(curves) else np.zeros(N_PCT)
            with np.errstate(invalid="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns
                mean = np.nanmean(curves, axis=0) if len(curves) else np.full(N_PCT, np.nan)
                sd = (
                    np.nanstd(curves, axis=0, ddof=1) if len(curves) > 1 else np.full(N_PCT, np.nan)
                )
            sd = np.where(count > 1, sd, np.nan)
            frames.append(
                pd.DataFrame(
                    {
                        "variable": variable,
                        "side": side,
                        "pct": pct,
                        "mean": mean,
                        "sd": sd,
                        "n_cycles": count.astype(np.int64),
                    }
                )
            )
    return pd.concat(frames, ignore_index=True)
