"""Checking the engine against labelled events and a lab's own joint angles.

Used by the tests on the real C3D files and by ``examples/metrics_c3d_validation.py``, which
prints the figures quoted in the project note.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from gaitlab import skeleton
from gaitlab.gait.cycles import cycle_timing
from gaitlab.gait.kinematics import normalise_cycle
from gaitlab.gait.lab_events import matched_events
from gaitlab.gait.plugin_gait import PIG_OUTPUT

__all__ = ["PLUG_IN_GAIT_ANGLES", "compare_angles", "compare_events", "labelled_cadence"]

PLUG_IN_GAIT_ANGLES: dict[str, tuple[str, int]] = {
    variable: PIG_OUTPUT[variable]
    for variable in ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg",
                     "pelvic_obliquity_deg")
}
"""The variables compared, each with its Plug-in Gait output point (without its L/R prefix) and
component (:data:`gaitlab.gait.plugin_gait.PIG_OUTPUT`, their one table)."""


def compare_events(
    detected: pd.DataFrame,
    labelled: pd.DataFrame,
    /,
    *,
    match_window_s: float = 0.15,
    span_margin_s: float = 0.05,
) -> dict[str, dict[str, Any]]:
    """Detected against labelled events, the sides pooled per kind.

    The matching is :func:`gaitlab.gait.lab_events.matched_events` (per side, with the
    labelled span: :func:`gaitlab.gait.lab_events.events_check`).

    Returns
    -------
    dict
        Per kind (``heel_strike``, ``toe_off``): ``n_labelled, matched, missed, extra,
        median_abs_ms, max_abs_ms, bias_ms`` (bias = median of detected − labelled).
    """
    out: dict[str, dict[str, Any]] = {}
    if len(labelled) == 0:
        return out
    found = matched_events(detected, labelled, match_window_s=match_window_s,
                           span_margin_s=span_margin_s)
    for kind in skeleton.EVENT_KINDS:
        errors: list[float] = []
        missed = extra = n_lab = 0
        for side in skeleton.SIDES:
            n_side, n_det, matched = found[(side, kind)]
            n_lab += n_side
            errors.extend(matched.tolist())
            missed += n_side - len(matched)
            extra += n_det - len(matched)
        e = 1e3 * np.asarray(errors)
        out[kind] = {
            "n_labelled": n_lab,
            "matched": len(errors),
            "missed": missed,
            "extra": extra,
            "median_abs_ms": float(np.median(np.abs(e))) if len(e) else np.nan,
            "max_abs_ms": float(np.max(np.abs(e))) if len(e) else np.nan,
            "bias_ms": float(np.median(e)) if len(e) else np.nan,
        }
    return out


def labelled_cadence(events: pd.DataFrame, /) -> float:
    """Mean cadence (steps/min) of the cycles that a set of events forms."""
    cycles = cycle_timing(events)
    return float(cycles["cadence_steps_per_min"].mean()) if len(cycles) else np.nan


def compare_angles(
    cycles: pd.DataFrame,
    time_s: np.ndarray,
    angles: dict[str, dict[str, np.ndarray]],
    lab_angles: dict[str, np.ndarray],
    /,
) -> pd.DataFrame:
    """Compare gaitlab's angles with a lab's Plug-in Gait angles, cycle by cycle.

    Parameters
    ----------
    cycles : DataFrame
        Cycles (``side, cycle, start_s, end_s, valid``); only valid ones are compared.
    time_s : ndarray, shape (n_frames,)
    angles : dict
        :func:`gaitlab.gait.kinematics.joint_angles` of the same frames.
    lab_angles : dict
        ``MocapTrial.angles`` (``LKneeAngles`` … → (n_frames, 3), degrees).

    Returns
    -------
    DataFrame
        One row per variable and side present in both: ``variable, side, n_cycles, rmse_deg,
        offset_deg`` (mean gaitlab − lab), ``rmse_after_offset_deg`` and ``rom_diff_deg`` (mean
        of gaitlab ROM − lab ROM per cycle), ``lab_rom_deg``.
    """
    rows = []
    valid = cycles[cycles["valid"].astype(bool)]
    for variable, (point, comp) in PLUG_IN_GAIT_ANGLES.items():
        for side in skeleton.SIDES:
            name = ("L" if side == "left" else "R") + point
            if name not in lab_angles or variable not in angles:
                continue
            ref = lab_angles[name][:, comp]
            ours = angles[variable][side]
            rmse, offset, rmse_c, rom_d, lab_rom = [], [], [], [], []
            for a, b in valid.loc[valid.side == side, ["start_s", "end_s"]].itertuples(index=False):
                g = normalise_cycle(time_s, ours, a, b)
                r = normalise_cycle(time_s, ref, a, b)
                ok = np.isfinite(g) & np.isfinite(r)
                if ok.sum() < 90:
                    continue
                d = g[ok] - r[ok]
                rmse.append(float(np.sqrt(np.mean(d**2))))
                offset.append(float(np.mean(d)))
                rmse_c.append(float(np.std(d)))
                rom_d.append(float(np.ptp(g[ok]) - np.ptp(r[ok])))
                lab_rom.append(float(np.ptp(r[ok])))
            if not rmse:
                continue
            rows.append(
                {
                    "variable": variable,
                    "side": side,
                    "n_cycles": len(rmse),
                    "rmse_deg": float(np.mean(rmse)),
                    "offset_deg": float(np.mean(offset)),
                    "rmse_after_offset_deg": float(np.mean(rmse_c)),
                    "rom_diff_deg": float(np.mean(rom_d)),
                    "lab_rom_deg": float(np.mean(lab_rom)),
                }
            )
    return pd.DataFrame(
        rows,
        columns=[
            "variable",
            "side",
            "n_cycles",
            "rmse_deg",
            "offset_deg",
            "rmse_after_offset_deg",
            "rom_diff_deg",
            "lab_rom_deg",
        ],
    )
