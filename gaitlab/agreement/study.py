"""An agreement study: pairs of one walk measured by gaitlab and by a reference, and its figures.

A pair is lined up (:mod:`gaitlab.agreement.align`), its cycles matched, and every parameter
both systems give is compared per matched cycle; a study pools its pairs. The figures, per
parameter and side (``left``, ``right`` and ``both``) and at two levels:

* ``cycle``: every matched cycle of every pair is one observation. The most data, but cycles of
  one walk are not independent: the limits of agreement and the bias's interval come from the
  differences' variance within and between pairs
  (:func:`gaitlab.agreement.stats.bland_altman_repeated`); read the ICC as agreement on
  stride-to-stride changes;
* ``session``: one observation per pair and side, each system's mean over the pair's matched
  cycles (both systems' means rest on the same strides; ``both`` holds each pair's left and
  right means, nested in the pair as above). What a clinic compares report to report; the ICC
  across sessions is the between-subject agreement a validation study reports.

**Cycle matching rule.** After the clock offset, a session cycle and a reference cycle of the
same side match when both their heel strikes (start and end) are within
:data:`gaitlab.agreement.align.EVENT_WINDOW_S` of each other; each cycle matches at most once,
the closest pairs first (the sum of the two heel strikes' distances). Only each system's valid
cycles take part, and a parameter is compared where both have it (an unmeasured knee is left
out of the knee's figures, not of the cycle's steps).

Curves (per joint and side, on the matched cycles that both systems measured): RMSE and CMC of
each matched cycle's pair of curves (median RMSE, mean CMC), and the RMSE, mean offset and CMC
of the two mean curves. Keypoints (both systems with 3D keypoints): after the rigid fit, each
keypoint's mean and median 3D distance and PCK@75 mm, the share of frames within 75 mm.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd

from gaitlab import skeleton
from gaitlab.agreement.align import EVENT_WINDOW_S, ClockOffset, RigidFit, find_offset, fit_frame
from gaitlab.agreement.measurements import Measurement, read_measurement
from gaitlab.agreement.stats import bland_altman_repeated, cmc, icc, koo_li_band, rmse
from gaitlab.errors import GaitlabError, InputError

__all__ = [
    "LEVELS",
    "PCK_THRESHOLD_M",
    "Pair",
    "PairSpec",
    "Study",
    "agreement_table",
    "analyse_pair",
    "match_cycles",
    "paired_values",
    "read_pairs",
    "run_study",
]

LEVELS: Final[tuple[str, ...]] = ("cycle", "session")
"""The two levels a figure is given at (the module docstring)."""
SIDES_AND_BOTH: Final[tuple[str, ...]] = (*skeleton.SIDES, "both")
PCK_THRESHOLD_M: Final[float] = 0.075
"""A keypoint within this of the reference's counts in PCK (the paper's PCK@75 mm)."""
CYCLE_MATCHING_RULE: Final[str] = (
    "after the clock offset, a session cycle and a reference cycle of the same side match when "
    f"both their heel strikes (start and end) are within {EVENT_WINDOW_S * 1e3:.0f} ms of each "
    "other; each cycle matches at most once, the closest pairs first; only each system's valid "
    "cycles take part, and a parameter is compared where both have it"
)
"""The cycle matching rule in words (the module docstring's), for the record and the report."""
MIN_PAIRS_FOR_ICC: Final[int] = 2
"""Fewest observations an ICC is computed from (its interval needs more to be narrow)."""


@dataclass(frozen=True)
class PairSpec:
    """One pair to compare: a gaitlab session and its reference."""

    name: str
    session: Path
    reference: Path
    offset_s: float | None = None
    walkway_columns: Path | None = None


@dataclass
class Pair:
    """One lined-up pair.

    Attributes
    ----------
    spec : PairSpec
    session, reference : Measurement
    offset : ClockOffset
    matched : DataFrame
        One row per matched cycle: ``side, session_cycle, reference_cycle, session_start_s,
        reference_start_s`` and per parameter ``<name>.session`` and ``<name>.reference``.
    curves : dict
        ``variable → side → (session (n, 101), reference (n, 101))`` over the matched cycles.
    frame_fit : RigidFit or None
    keypoint_errors_m : ndarray or None
        (n_frames, 19) 3D distance of each keypoint after the fit, NaN where either lacks it.
    root_relative_errors_m : ndarray or None
        The same with each system's pelvis moved onto the other's in every frame (the paper's
        MPJPE convention; the pelvis itself is then 0).
    warnings : list of str
    """

    spec: PairSpec
    session: Measurement
    reference: Measurement
    offset: ClockOffset
    matched: pd.DataFrame
    curves: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]
    frame_fit: RigidFit | None = None
    keypoint_errors_m: np.ndarray | None = None
    root_relative_errors_m: np.ndarray | None = None
    warnings: list[str] = field(default_factory=list)


def match_cycles(
    session: pd.DataFrame, reference: pd.DataFrame, offset_s: float, /
) -> list[tuple[int, int]]:
    """Row pairs (session row, reference row) of matching cycles (the module's rule)."""
    out: list[tuple[int, int]] = []
    for side in skeleton.SIDES:
        s = session.index[session["side"] == side]
        r = reference.index[reference["side"] == side]
        if not len(s) or not len(r):
            continue
        d_start = np.abs(reference.loc[r, "start_s"].to_numpy()[None, :]
                         - (session.loc[s, "start_s"].to_numpy()[:, None] + offset_s))
        d_end = np.abs(reference.loc[r, "end_s"].to_numpy()[None, :]
                       - (session.loc[s, "end_s"].to_numpy()[:, None] + offset_s))
        cost = np.where((d_start <= EVENT_WINDOW_S) & (d_end <= EVENT_WINDOW_S),
                        d_start + d_end, np.inf)
        while np.isfinite(cost).any():
            i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
            out.append((int(s[i]), int(r[j])))
            cost[i, :] = np.inf
            cost[:, j] = np.inf
    return sorted(out, key=lambda p: float(session.loc[p[0], "start_s"]))


def _compared_parameters(session: pd.DataFrame, reference: pd.DataFrame, /) -> list[str]:
    """The cycle parameters both systems' tables have (:data:`skeleton.CYCLE_PARAMETERS`)."""
    return [p for p in skeleton.CYCLE_PARAMETERS if p in session and p in reference]


def _matched_table(
    session: Measurement, reference: Measurement, rows: list[tuple[int, int]], /
) -> pd.DataFrame:
    ses, ref = session.cycles, reference.cycles
    table: dict[str, Any] = {
        "side": [ses.at[i, "side"] for i, _ in rows],
        "session_cycle": [int(ses.at[i, "cycle"]) for i, _ in rows],
        "reference_cycle": [int(ref.at[j, "cycle"]) for _, j in rows],
        "session_start_s": [float(ses.at[i, "start_s"]) for i, _ in rows],
        "reference_start_s": [float(ref.at[j, "start_s"]) for _, j in rows],
    }
    for name in _compared_parameters(ses, ref):
        table[f"{name}.session"] = pd.to_numeric(ses.loc[[i for i, _ in rows], name],
                                                 errors="coerce").to_numpy(dtype=float)
        table[f"{name}.reference"] = pd.to_numeric(ref.loc[[j for _, j in rows], name],
                                                   errors="coerce").to_numpy(dtype=float)
    return pd.DataFrame(table)


def _side_row(cycles: pd.DataFrame, row: int, /) -> int:
    """The position of a cycles row among the rows of its side (the curves' row)."""
    side = cycles.at[row, "side"]
    return int(np.flatnonzero(cycles.index[cycles["side"] == side] == row)[0])


def _matched_curves(
    session: Measurement, reference: Measurement, rows: list[tuple[int, int]], /
) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    for variable in skeleton.CURVE_VARIABLES:
        a, b = session.cycle_curves.get(variable), reference.cycle_curves.get(variable)
        if a is None or b is None:
            continue
        by_side: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for side in skeleton.SIDES:
            mine = [(i, j) for i, j in rows if session.cycles.at[i, "side"] == side]
            if side not in a or side not in b or not mine:
                continue
            ses = np.array([a[side][_side_row(session.cycles, i)] for i, _ in mine])
            ref = np.array([b[side][_side_row(reference.cycles, j)] for _, j in mine])
            both = np.isfinite(ses).any(axis=1) & np.isfinite(ref).any(axis=1)
            if both.any():
                by_side[side] = (ses[both], ref[both])
        if by_side:
            out[variable] = by_side
    return out


def analyse_pair(spec: PairSpec, /) -> Pair:
    """Read, line up and match one pair.

    Raises
    ------
    InputError
        Either side unreadable, or no cycle of the session matches one of the reference's.
    """
    session = read_measurement(spec.session, role="session")
    if session.kind not in ("session", "simulator_truth"):
        raise InputError(
            f"session {spec.session} is a {session.kind.replace('_', ' ')}: the session side "
            "is a gaitlab output folder (analyze or metrics)"
        )
    reference = read_measurement(spec.reference, walkway_columns=spec.walkway_columns)
    for role, measured in (("session", session), ("reference", reference)):
        if measured.cycles.empty:
            raise InputError(f"{role} {measured.path} has no valid gait cycle to compare")
    offset = find_offset(session, reference, given_s=spec.offset_s)
    rows = match_cycles(session.cycles, reference.cycles, offset.offset_s)
    if not rows:
        raise InputError(
            f"pair {spec.name}: no cycle of {spec.session} matches one of {spec.reference} at "
            f"the clock offset {offset.offset_s:+.3f} s (check the offset: --offset)"
        )
    pair = Pair(spec, session, reference, offset, _matched_table(session, reference, rows),
                _matched_curves(session, reference, rows), warnings=list(offset.warnings))
    if reference.events_source == "detected":
        pair.warnings.append(
            "the reference's gait events were detected by gaitlab on its keypoints (it has no "
            "usable labelled events): its timing figures are gaitlab's detector against itself"
        )
    if session.keypoints is not None and reference.keypoints is not None:
        try:
            pair.frame_fit, ses_kp, ref_kp = fit_frame(
                session.keypoints, reference.keypoints, offset.offset_s,
                same_frame=session.frame == reference.frame == "walker",
            )
            pair.keypoint_errors_m = np.linalg.norm(ses_kp - ref_kp, axis=2)
            root = skeleton.KEYPOINT_INDEX["pelvis"]
            pair.root_relative_errors_m = np.linalg.norm(
                (ses_kp - ses_kp[:, root : root + 1]) - (ref_kp - ref_kp[:, root : root + 1]),
                axis=2,
            )
        except InputError as err:
            pair.warnings.append(f"no keypoint comparison: {err}")
    return pair


def paired_values(
    pairs: Sequence[Pair], name: str, side: str, level: str, /
) -> tuple[np.ndarray, np.ndarray]:
    """One parameter's (n, 2) session and reference values, and each row's pair.

    ``side`` is ``left``, ``right`` or ``both``; ``level`` one of :data:`LEVELS`: every matched
    cycle, or each pair's mean per side over its matched cycles (``both``: the left and the
    right means of each pair, two observations of one subject).

    Returns
    -------
    (values, pair_index)
        ``values`` (n, 2); ``pair_index`` (n,): the position in ``pairs`` each row came from.
    """
    parts, owners = [], []
    for k, pair in enumerate(pairs):
        m = pair.matched
        if f"{name}.session" not in m:
            continue
        for one in (skeleton.SIDES if side == "both" else (side,)):
            rows = m[m["side"] == one]
            values = rows[[f"{name}.session", f"{name}.reference"]].to_numpy(dtype=float)
            values = values[np.isfinite(values).all(axis=1)]
            if not len(values):
                continue
            if level == "session":
                values = values.mean(axis=0, keepdims=True)
            parts.append(values)
            owners.append(np.full(len(values), k))
    if not parts:
        return np.empty((0, 2)), np.empty(0, dtype=int)
    return np.concatenate(parts), np.concatenate(owners)


def agreement_table(pairs: Sequence[Pair], /) -> pd.DataFrame:
    """Every parameter's figures per side and level (one row each; SI units as named).

    Columns: ``parameter, side, level, n`` and :class:`gaitlab.agreement.stats.BlandAltman`'s
    fields, ``icc2_1, icc2_1_ci_low, icc2_1_ci_high, icc2_1_band, icc3_1, icc3_1_ci_low,
    icc3_1_ci_high``.
    """
    names = [p for p in skeleton.CYCLE_PARAMETERS
             if any(f"{p}.session" in pair.matched for pair in pairs)]
    rows = []
    for name in names:
        for side in SIDES_AND_BOTH:
            for level in LEVELS:
                values, owner = paired_values(pairs, name, side, level)
                if not len(values):
                    continue
                ba = bland_altman_repeated(values[:, 0], values[:, 1], owner).to_dict()
                rel = icc(values) if len(values) >= MIN_PAIRS_FOR_ICC else None
                rows.append({
                    "parameter": name, "side": side, "level": level, **ba,
                    "icc2_1": rel.icc2_1 if rel else math.nan,
                    "icc2_1_ci_low": rel.icc2_1_ci_low if rel else math.nan,
                    "icc2_1_ci_high": rel.icc2_1_ci_high if rel else math.nan,
                    "icc2_1_band": koo_li_band(rel.icc2_1) if rel else None,
                    "icc3_1": rel.icc3_1 if rel else math.nan,
                    "icc3_1_ci_low": rel.icc3_1_ci_low if rel else math.nan,
                    "icc3_1_ci_high": rel.icc3_1_ci_high if rel else math.nan,
                })
    return pd.DataFrame(rows)


def curve_table(pairs: Sequence[Pair], /) -> pd.DataFrame:
    """Per curve and side, over every pair's matched cycles.

    Columns ``variable, side, n_cycles, rmse_deg_median`` (per cycle), ``cmc_mean,
    cmc_undefined`` (cycles whose CMC is not real),
    and of the mean curves ``mean_rmse_deg, mean_offset_deg`` (session − reference),
    ``mean_cmc``.
    """
    rows = []
    for variable in skeleton.CURVE_VARIABLES:
        for side in skeleton.SIDES:
            found = [p.curves[variable][side] for p in pairs
                     if variable in p.curves and side in p.curves[variable]]
            if not found:
                continue
            ses = np.concatenate([a for a, _ in found])
            ref = np.concatenate([b for _, b in found])
            per_rmse = np.array([rmse(a, b) for a, b in zip(ses, ref, strict=True)])
            per_cmc = np.array([cmc(np.vstack([a, b])) for a, b in zip(ses, ref, strict=True)])
            mean_a, mean_b = np.nanmean(ses, axis=0), np.nanmean(ref, axis=0)
            rows.append({
                "variable": variable, "side": side, "n_cycles": len(ses),
                "rmse_deg_median": float(np.nanmedian(per_rmse)),
                "cmc_mean": float(np.nanmean(per_cmc)) if np.isfinite(per_cmc).any()
                else math.nan,
                "cmc_undefined": int((~np.isfinite(per_cmc)).sum()),
                "mean_rmse_deg": rmse(mean_a, mean_b),
                "mean_offset_deg": float(np.nanmean(mean_a - mean_b)),
                "mean_cmc": cmc(np.vstack([mean_a, mean_b])),
            })
    return pd.DataFrame(rows)


def keypoint_table(pairs: Sequence[Pair], /) -> pd.DataFrame:
    """Per keypoint, over every pair with keypoints.

    Columns ``keypoint, n_frames, mean_mm, median_mm, pck75_pct`` (after the frame fit) and
    ``root_relative_mean_mm``,
    ``root_relative_pck75_pct`` (pelvis on pelvis in every frame, over the frames where both
    systems have the pelvis too).
    """
    columns = ["keypoint", "n_frames", "mean_mm", "median_mm", "pck75_pct",
               "root_relative_mean_mm", "root_relative_pck75_pct"]
    found = [p for p in pairs if p.keypoint_errors_m is not None]
    if not found:
        return pd.DataFrame(columns=columns)
    e = np.concatenate([p.keypoint_errors_m for p in found if p.keypoint_errors_m is not None])
    rel = np.concatenate([p.root_relative_errors_m for p in found
                          if p.root_relative_errors_m is not None])
    rows = []
    for k, name in enumerate(skeleton.KEYPOINTS):
        ok = np.isfinite(e[:, k])
        if ok.any():
            col = e[ok, k]
            col_rel = rel[np.isfinite(rel[:, k]), k]  # frames with both pelvises too
            rows.append([name, int(ok.sum()), float(col.mean() * 1e3),
                         float(np.median(col) * 1e3),
                         float(100 * np.mean(col < PCK_THRESHOLD_M)),
                         float(col_rel.mean() * 1e3) if col_rel.size else math.nan,
                         float(100 * np.mean(col_rel < PCK_THRESHOLD_M)) if col_rel.size
                         else math.nan])
    return pd.DataFrame(rows, columns=columns)


@dataclass
class Study:
    """Every pair of a study and the figures pooled over them."""

    pairs: list[Pair]
    failed: list[tuple[PairSpec, str]]
    parameters: pd.DataFrame
    curves: pd.DataFrame
    keypoints: pd.DataFrame


def run_study(specs: Sequence[PairSpec], /) -> Study:
    """Analyse each pair, then pool.

    A pair that cannot be read or lined up is listed with its reason.

    Raises
    ------
    InputError
        When no pair could be analysed (a single pair's own error).
    """
    pairs, failed = [], []
    for spec in specs:
        try:
            pairs.append(analyse_pair(spec))
        except GaitlabError as err:
            if len(specs) == 1:
                raise
            failed.append((spec, str(err)))
    if not pairs:
        raise InputError(f"no pair could be compared: {failed[0][0].name}: {failed[0][1]}")
    return Study(pairs, failed, agreement_table(pairs), curve_table(pairs), keypoint_table(pairs))


PAIRS_COLUMNS: Final[dict[str, bool]] = {
    "session": True, "reference": True, "offset_s": False, "name": False,
    "walkway_columns": False,
}
"""Columns of a study's pairs file, each with whether it is required."""


def read_pairs(path: Path | str, /) -> list[PairSpec]:
    """A study's pairs file, read.

    CSV with ``session, reference[, offset_s][, name][, walkway_columns]``; relative paths are
    taken from the file's folder.

    Raises
    ------
    InputError
        A required column missing, an offset that is not a number, a name twice, no row.
    """
    path = Path(path)
    try:
        table = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (OSError, ValueError, pd.errors.ParserError) as err:
        raise InputError(f"cannot read pairs file {path}: {err}") from err
    missing = [c for c, required in PAIRS_COLUMNS.items() if required and c not in table]
    if missing:
        raise InputError(
            f"pairs file {path} lacks the column(s) {', '.join(missing)} (expected "
            f"{', '.join(PAIRS_COLUMNS)})"
        )
    if table.empty:
        raise InputError(f"pairs file {path} has no pair")
    base = path.parent
    specs = []
    for k, row in table.iterrows():
        line = int(str(k)) + 2
        offset = row.get("offset_s", "").strip()
        try:
            offset_s = float(offset) if offset else None
        except ValueError:
            raise InputError(f"pairs file {path} line {line}: offset_s {offset!r} is not a "
                             "number of seconds") from None
        columns = row.get("walkway_columns", "").strip()
        session = base / row["session"].strip()
        specs.append(PairSpec(
            row.get("name", "").strip() or session.name, session,
            base / row["reference"].strip(), offset_s, base / columns if columns else None,
        ))
    names = [s.name for s in specs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputError(f"pairs file {path}: pair name {twice[0]!r} appears twice (add a name "
                         "column)")
    return specs
