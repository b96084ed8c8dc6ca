"""How close an analysed session came to the simulator's ground truth.

Used by the demo, the tests and the accuracy figures of the README: the session folder that
``analyze`` wrote is lined up with the truth folder that ``simulate`` wrote beside the bag, row
by row on the shared clock (both time bases are header stamps less a stated origin:
``run.json["time_origin_ns"]`` and ``scenario.json["start_stamp_ns"]``).

Figures (all in the walker frame):

* MPJPE, mm: mean Euclidean keypoint error after aligning the pelvis (root-relative, the paper's
  main figure), and A-MPJPE, mm: without alignment;
* PCK@75 mm of the root-relative errors;
* jitter, m/s²: mean magnitude of the frame-to-frame acceleration of all keypoints (the truth's
  own is the floor a filter can reach);
* the gait parameters of the matched cycles against the true ones (mean and median absolute
  error), and the left/right symmetry index of step length and stance against the true one;
* heel-strike and toe-off times against the true events (median and 95th percentile of the
  absolute error, ms).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from gaitlab import layout, skeleton
from gaitlab.errors import InputError
from gaitlab.filters.smoothness import jitter_m_s2
from gaitlab.gait.summary import symmetry_index_pct as symmetry_index
from gaitlab.pose.metrics import keypoint_errors_3d
from gaitlab.run_record import RunRecord

__all__ = [
    "align_to_truth",
    "compare_events",
    "compare_gait",
    "compare_to_truth",
    "jitter_m_s2",
    "symmetry_index_pct",
    "track_errors",
]




def align_to_truth(
    estimate: pd.DataFrame, truth: pd.DataFrame, /, *, shift_s: float, tolerance_s: float = 2e-3
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Pair estimate rows with truth rows at the same instant.

    Parameters
    ----------
    estimate, truth : DataFrame
        Trajectory tables.
    shift_s : float
        Added to the estimate's ``time_s`` to put it on the truth's time base.
    tolerance_s : float
        Largest time difference of a pair.

    Returns
    -------
    (DataFrame, DataFrame)
        The paired rows, in the same order, on the truth's time base.
    """
    est = estimate.copy()
    est["time_s"] = est["time_s"] + shift_s
    t_true = truth["time_s"].to_numpy()
    t_est = est["time_s"].to_numpy()
    last = len(t_true) - 1
    idx = np.clip(np.searchsorted(t_true, t_est), 1, max(1, last))
    right = np.minimum(idx, last)
    left = np.abs(t_est - t_true[idx - 1]) <= np.abs(t_est - t_true[right])
    nearest = np.where(left, idx - 1, right)
    ok = np.abs(t_true[nearest] - t_est) <= tolerance_s
    if not ok.any():
        raise InputError(
            "no frame of the estimate lines up with the truth within "
            f"{tolerance_s * 1e3:.1f} ms (check the time origins)"
        )
    return est[ok].reset_index(drop=True), truth.iloc[nearest[ok]].reset_index(drop=True)


def _mean_mm(errors_m: np.ndarray) -> float:
    """Mean of the finite errors in mm; NaN when there is none (a keypoint never estimated)."""
    finite = errors_m[np.isfinite(errors_m)]
    return float(finite.mean() * 1e3) if finite.size else float("nan")


def track_errors(estimate: pd.DataFrame, truth: pd.DataFrame, /) -> dict[str, Any]:
    """Errors of paired trajectory tables (see :func:`align_to_truth`).

    Returns
    -------
    dict
        ``mpjpe_mm`` (pelvis-aligned), ``a_mpjpe_mm``, ``pck75_pct``, ``per_keypoint_mm``
        (pelvis-aligned), ``found_pct`` (keypoints with an estimate), ``jitter_m_s2`` of the
        estimate and of the truth, ``n_frames``.
    """
    t, est, _ = skeleton.table_to_keypoints(estimate, source="estimate")
    _, gt, _ = skeleton.table_to_keypoints(truth, source="truth")
    # the pose keypoints: the models give no calcaneus, the truth's heels are not estimated
    est, gt = est[:, : skeleton.N_POSE_KEYPOINTS], gt[:, : skeleton.N_POSE_KEYPOINTS]
    # a keypoint the estimate lacks is inf in these errors: count it as missing, not as error
    rel = keypoint_errors_3d(est, gt, align="root")
    absolute = keypoint_errors_3d(est, gt, align="none")
    finite = np.isfinite(rel)
    rel = np.where(finite, rel, np.nan)
    absolute = np.where(np.isfinite(absolute), absolute, np.nan)
    rel_nonroot = rel[:, 1:]
    return {
        "n_frames": len(t),
        "mpjpe_mm": float(np.nanmean(rel_nonroot) * 1e3),
        "a_mpjpe_mm": float(np.nanmean(absolute) * 1e3),
        "pck75_pct": float(100.0 * np.mean(rel_nonroot[np.isfinite(rel_nonroot)] < 0.075)),
        "per_keypoint_mm": {
            name: _mean_mm(absolute[:, i]) for i, name in enumerate(skeleton.POSE_KEYPOINTS)
        },
        "found_pct": float(100.0 * finite.mean()),
        "jitter_m_s2": jitter_m_s2(t, est),
        "truth_jitter_m_s2": jitter_m_s2(t, gt),
    }


_GAIT_PARAMETERS = (
    ("cadence_steps_per_min", 1.0, "steps/min"),
    ("step_length_m", 100.0, "cm"),
    ("step_width_m", 100.0, "cm"),
    ("stance_pct", 1.0, "%"),
    ("knee_rom_deg", 1.0, "°"),
    ("ankle_rom_deg", 1.0, "°"),
    ("trunk_inclination_sagittal_deg", 1.0, "°"),
)


def compare_gait(
    cycles: pd.DataFrame, truth_cycles: pd.DataFrame, /, *, shift_s: float, tolerance_s: float = 0.1
) -> dict[str, Any]:
    """Per-cycle gait parameters against the true cycles (matched by side and start time).

    Returns
    -------
    dict
        ``matched`` cycles, and per parameter the mean and the mean absolute error in the
        display unit (``cadence_steps_per_min``: steps/min; lengths: cm; percentages; degrees).
    """
    est = cycles.copy()
    est["start_s"] = est["start_s"] + shift_s
    rows = []
    for _, c in est.iterrows():
        same = truth_cycles[truth_cycles["side"] == c["side"]]
        if same.empty:
            continue
        j = (same["start_s"] - c["start_s"]).abs().idxmin()
        if abs(same.loc[j, "start_s"] - c["start_s"]) <= tolerance_s:
            rows.append((c, same.loc[j]))
    out: dict[str, Any] = {"matched": len(rows), "estimated": len(est), "true": len(truth_cycles)}
    for name, scale, unit in _GAIT_PARAMETERS:
        pairs = [
            (float(c[name]), float(t[name]))
            for c, t in rows
            if name in c and name in t and np.isfinite(c[name]) and np.isfinite(t[name])
        ]
        if not pairs:
            continue
        e, g = np.array(pairs).T
        out[name] = {
            "unit": unit,
            "estimate_mean": float(np.mean(e) * scale),
            "truth_mean": float(np.mean(g) * scale),
            "mean_abs_error": float(np.mean(np.abs(e - g)) * scale),
            "median_abs_error": float(np.median(np.abs(e - g)) * scale),
            "by_side": _side_means(rows, name, scale),
        }
    matched_est = pd.DataFrame([c for c, _ in rows])
    matched_true = pd.DataFrame([t for _, t in rows])
    for name in _SYMMETRY_PARAMETERS:
        if name in matched_est and name in matched_true:
            e_si = symmetry_index_pct(matched_est, name)
            t_si = symmetry_index_pct(matched_true, name)
            out[f"symmetry_index_{name}"] = {
                "unit": "pp",
                "estimate": e_si,
                "truth": t_si,
                "abs_error": abs(e_si - t_si),
            }
    return out


_SYMMETRY_PARAMETERS = ("step_length_m", "stance_pct", "knee_rom_deg")


def _side_means(rows: list[tuple[Any, Any]], name: str, scale: float, /) -> dict[str, Any]:
    """Per side over the matched cycles: mean (estimated, true), median |error| and n.

    In the display unit; the median absolute error is of one matched cycle.
    """
    out: dict[str, Any] = {}
    for side in ("left", "right"):
        pairs = [
            (float(c[name]), float(t[name])) for c, t in rows
            if c["side"] == side and np.isfinite(c[name]) and np.isfinite(t[name])
        ]
        if pairs:
            e, g = np.array(pairs).T
            out[side] = {"estimate_mean": float(np.mean(e) * scale),
                         "truth_mean": float(np.mean(g) * scale),
                         "median_abs_error": float(np.median(np.abs(e - g)) * scale),
                         "n": len(pairs)}
    return out


def symmetry_index_pct(cycles: pd.DataFrame, name: str, /) -> float:
    """Left/right symmetry index of a per-cycle parameter's side means, %.

    :func:`gaitlab.gait.summary.symmetry_index_pct` of the two sides' means: 0 is symmetric,
    positive means the left is larger. NaN when a side has no cycle.
    """
    if cycles.empty or name not in cycles:
        return float("nan")
    left = cycles.loc[cycles["side"] == "left", name].astype(float).mean()
    right = cycles.loc[cycles["side"] == "right", name].astype(float).mean()
    return symmetry_index(float(left), float(right))


def compare_events(
    events: pd.DataFrame, truth_events: pd.DataFrame, /, *, shift_s: float,
    tolerance_s: float = 0.25,
) -> dict[str, Any]:
    """Detected gait events against the true ones, per kind (``heel_strike``, ``toe_off``).

    Each detected event is paired with the nearest true event of the same side and kind within
    ``tolerance_s``; errors are detected − true (positive: detected late).

    Returns
    -------
    dict
        Per kind: ``matched``, ``true``, ``median_abs_ms``, ``p95_abs_ms``, ``mean_signed_ms``.
    """
    out: dict[str, Any] = {}
    for kind in ("heel_strike", "toe_off"):
        errors: list[float] = []
        n_true = 0
        for side in skeleton.SIDES:
            det = events.loc[(events["side"] == side) & (events["kind"] == kind), "time_s"]
            true = truth_events.loc[
                (truth_events["side"] == side) & (truth_events["kind"] == kind), "time_s"
            ].to_numpy(dtype=float)
            n_true += len(true)
            if not len(true):
                continue
            for t in det.to_numpy(dtype=float) + shift_s:
                d = t - true[np.argmin(np.abs(true - t))]
                if abs(d) <= tolerance_s:
                    errors.append(d)
        e = np.asarray(errors) * 1e3
        out[kind] = {
            "matched": len(e),
            "true": n_true,
            "median_abs_ms": float(np.median(np.abs(e))) if len(e) else float("nan"),
            "p95_abs_ms": float(np.percentile(np.abs(e), 95)) if len(e) else float("nan"),
            "mean_signed_ms": float(np.mean(e)) if len(e) else float("nan"),
        }
    return out


def compare_to_truth(session_folder: Path | str, truth_folder: Path | str, /) -> dict[str, Any]:
    """All figures of an analysed simulated session against its truth.

    Parameters
    ----------
    session_folder : Path
        What ``analyze`` wrote (``trajectories.csv``, ``trajectories_raw.csv``, ``run.json``,
        ``cycles.csv`` when the metrics ran).
    truth_folder : Path
        The ``.truth`` folder beside the simulated bag.

    Returns
    -------
    dict
        ``filtered`` and ``raw``: :func:`track_errors`; ``gait``: :func:`compare_gait` (when
        both have cycles); ``events``: :func:`compare_events` (when both have events);
        ``shift_s``: the time-base shift applied.
    """
    from gaitlab.simulate.truth import (
        CYCLES_FILE,
        EVENTS_FILE,
        SCENARIO_FILE,
        TRAJECTORIES_FILE,
        start_stamp_ns,
    )

    folder, truth_dir = Path(session_folder), Path(truth_folder)
    for path in (folder / layout.RUN, folder / layout.TRAJECTORIES, truth_dir / SCENARIO_FILE):
        if not path.is_file():
            raise InputError(f"cannot compare to truth: {path} is missing")
    origin_ns = RunRecord.read(folder, required=True).time_origin_ns
    if origin_ns is None:
        raise InputError(f"cannot compare to truth: {folder / layout.RUN} has no time_origin_ns")
    start_ns = start_stamp_ns(truth_dir)
    if start_ns is None:
        raise InputError(f"cannot compare to truth: {truth_dir / SCENARIO_FILE} has no "
                         "start_stamp_ns")
    shift_s = (origin_ns - start_ns) * 1e-9
    truth = pd.read_csv(truth_dir / TRAJECTORIES_FILE)
    out: dict[str, Any] = {"shift_s": shift_s}
    for key, name in (("filtered", layout.TRAJECTORIES), ("raw", layout.RAW_TRAJECTORIES)):
        path = folder / name
        if path.is_file():
            est, gt = align_to_truth(pd.read_csv(path), truth, shift_s=shift_s)
            out[key] = track_errors(est, gt)
    if (folder / layout.CYCLES).is_file() and (truth_dir / CYCLES_FILE).is_file():
        cycles = pd.read_csv(folder / layout.CYCLES)
        valid = cycles[cycles["valid"].astype(str).str.lower().isin(["true", "1"])]
        out["gait"] = compare_gait(valid, pd.read_csv(truth_dir / CYCLES_FILE), shift_s=shift_s)
    if (folder / layout.EVENTS).is_file() and (truth_dir / EVENTS_FILE).is_file():
        out["events"] = compare_events(
            pd.read_csv(folder / layout.EVENTS), pd.read_csv(truth_dir / EVENTS_FILE),
            shift_s=shift_s,
        )
    return out
