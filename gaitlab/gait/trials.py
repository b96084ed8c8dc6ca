"""Several walkway trials of one visit, one summary (as clinics average their trials).

A gait lab records a visit as several short trials (a few strides each along the walkway);
the clinical numbers are the means over the valid cycles of all of them. Each trial is
measured on its own (its own frame, events and cycle validity, :func:`metrics_from_motion`);
the combination pools their cycles and per-cycle curves, so the summary is the cycle-weighted
mean (each cycle counts once, whichever trial it comes from).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from gaitlab import skeleton
from gaitlab.errors import InputError, MetricsError
from gaitlab.gait.api import (
    GaitResult,
    _require_cycles,
    flag_single_cycles,
    metrics_from_motion,
)
from gaitlab.gait.cycles import ValidityOptions
from gaitlab.gait.events import EventOptions
from gaitlab.gait.kinematics import ANGLE_VARIABLES, N_PCT
from gaitlab.gait.summary import counts, mean_curves, parameter_stats, symmetry

if TYPE_CHECKING:
    from gaitlab.gait.motion import RecordedMotion

__all__ = ["ANTHROPOMETRY_TOLERANCE_MM", "combine_trials", "metrics_from_trials"]

logger = logging.getLogger(__name__)

ANTHROPOMETRY_TOLERANCE_MM = 10.0
"""Leg lengths, knee and ankle widths (a C3D's ``PROCESSING`` group) of one subject differ by
less than this between trials of a visit, mm (measured once per visit, usually copied); more
suggests files of different subjects, which the combination warns about."""

_ANTHROPOMETRY = ("LLegLength", "RLegLength", "LKneeWidth", "RKneeWidth", "LAnkleWidth",
                  "RAnkleWidth")


def _trial_names(paths: Sequence[Path]) -> list[str]:
    """Each trial's name in the tables: the file name, or the path where names repeat."""
    names = [p.name for p in paths]
    if len(set(names)) < len(names):
        return [str(p) for p in paths]
    return names


def _mixing_warnings(motions: Sequence[RecordedMotion], names: Sequence[str]) -> list[str]:
    """Warnings when the trials do not look like one subject's: marker sets, anthropometry."""
    out = []
    sets = [str(m.info.get("marker_set")) for m in motions]
    if len(set(sets)) > 1:
        listed = "; ".join(f"{n}: {s}" for n, s in zip(names, sets, strict=True))
        out.append(f"the trials' marker sets differ ({listed}): one subject's visit?")
    for key in _ANTHROPOMETRY:
        values = [(n, m.trial.processing.get(key)) for n, m in zip(names, motions, strict=True)]
        known = [(n, v) for n, v in values if v is not None]
        if len(known) > 1:
            lo, hi = min(v for _, v in known), max(v for _, v in known)
            if hi - lo > ANTHROPOMETRY_TOLERANCE_MM:
                listed = ", ".join(f"{n}: {v:g}" for n, v in known)
                out.append(
                    f"the trials' {key} differ by {hi - lo:.0f} mm ({listed}): files of "
                    "different subjects?"
                )
    return out


def _pool_models(
    summary: dict[str, Any],
    trials: Sequence[dict[str, Any]],
    names: Sequence[str],
    /,
    *,
    warnings: list[str],
) -> None:
    """The pooled summary's angle model, rear foot and heel sources, from its trials'.

    One value where every trial agrees; ``"mixed"`` (with a warning naming each trial's)
    where they differ: a mean over a Plug-in Gait trial's and a keypoint trial's curves is not
    one model's curve.
    """
    models = [str(t.get("angle_model") or "keypoints") for t in trials]
    summary["angle_model"] = models[0] if len(set(models)) == 1 else "mixed"
    if len(set(models)) > 1:
        listed = ", ".join(f"{n}: {m}" for n, m in zip(names, models, strict=True))
        warnings.append(
            f"the trials' angles come from different models ({listed}): their mean curves mix "
            "them"
        )
    summary["angle_model_notes"] = [
        f"{n}: {note}" for n, t in zip(names, trials, strict=True)
        for note in t.get("angle_model_notes") or []
    ]
    sources = [t["angle_model_sources"] for t in trials if t.get("angle_model_sources")]
    if sources:
        summary["angle_model_sources"] = _pooled(sources)
    for key in ("rear_foot", "heel_source", "heel_fallback", "events_mode"):
        values = [t.get(key) for t in trials]
        if values and all(v == values[0] for v in values):
            summary[key] = values[0]
        else:
            summary[key] = {n: v for n, v in zip(names, values, strict=True)}


def _pooled(values: Sequence[Any], /) -> Any:
    """The trials' ``angle_model_sources`` as one (nested dicts merged key by key).

    Per key and side the value where every trial that has it agrees, else ``"mixed: a, b"``;
    label lists joined.
    """
    if all(isinstance(v, Mapping) for v in values):
        keys = dict.fromkeys(k for v in values for k in v)
        return {k: _pooled([v[k] for v in values if k in v]) for k in keys}
    if all(isinstance(v, list) for v in values):
        return list(dict.fromkeys(x for v in values for x in v))
    distinct = list(dict.fromkeys(str(v) for v in values))
    return distinct[0] if len(distinct) == 1 else f"mixed: {', '.join(distinct)}"


def combine_trials(
    results: Sequence[GaitResult],
    names: Sequence[str],
    /,
    *,
    min_cycles: int = 2,
    warnings: Sequence[str] = (),
    trial_info: Sequence[Mapping[str, Any]] | None = None,
) -> GaitResult:
    """Pool the cycles and curves of several trials' results into one.

    Parameters
    ----------
    results : sequence of GaitResult
        One per trial, each measured on its own.
    names : sequence of str
        Each trial's name (its file), the ``trial`` column of the events and cycles.
    min_cycles : int
        Fewest valid cycles over all trials (both sides together).
    warnings : sequence of str
        Warnings of the combination itself (put first).
    trial_info : sequence of mapping, optional
        Extra fields per trial for ``summary["trials"]``.

    Returns
    -------
    GaitResult
        ``events`` and ``cycles`` with a leading ``trial`` column; cycles renumbered per side
        across the trials (``cycle`` stays a unique number per side, as the report expects), in
        trial order; ``curves`` over all valid cycles; ``summary`` as one trial's over all
        cycles, plus ``n_trials`` and ``trials`` (per trial: ``source``, ``n_frames``,
        ``duration_s``, ``events_source``, ``n_cycles``, ``frame``, ``events_check`` where
        present) and ``events_source`` (``"file"`` or ``"detected"`` when the trials agree, else
        ``"mixed"``); ``warnings`` each prefixed by its trial's name; ``frame``, ``time_s`` and
        ``angles`` ``None`` (one per trial).

    Raises
    ------
    MetricsError
        Fewer than ``min_cycles`` valid cycles over all trials (``err.partial``: the combined
        result).
    """
    if not results or len(results) != len(names):
        raise InputError("combine_trials needs one name per result and at least one result")
    cycles_parts, events_parts = [], []
    offset = dict.fromkeys(skeleton.SIDES, 0)
    for r, name in zip(results, names, strict=True):
        c = r.cycles.copy()
        for side in skeleton.SIDES:
            sel = c["side"] == side
            # Per side, the trials' cycles follow each other: (side, cycle) stays unique.
            c.loc[sel, "cycle"] = c.loc[sel, "cycle"].to_numpy() + offset[side]
            offset[side] += int(sel.sum())
        c.insert(0, "trial", name)
        cycles_parts.append(c)
        e = r.events.copy()
        e.insert(0, "trial", name)
        events_parts.append(e)
    cycles = pd.concat(cycles_parts, ignore_index=True)
    events = pd.concat(events_parts, ignore_index=True)
    # Rows of each side in trial order, as the cycles table lists them.
    cycle_curves: dict[str, dict[str, np.ndarray]] = {
        v: {
            s: np.concatenate([r.cycle_curves[v][s].reshape(-1, N_PCT) for r in results])
            for s in skeleton.SIDES
        }
        for v in ANGLE_VARIABLES
    }
    valid = cycles["valid"].to_numpy(bool)
    sides = cycles["side"].to_numpy(str)
    curves = mean_curves(cycle_curves, {s: valid[sides == s] for s in skeleton.SIDES})
    stats = parameter_stats(cycles)
    all_warnings = list(warnings)
    for r, name in zip(results, names, strict=True):
        # A trial's "n = 1" is not the visit's: the pooled one is flagged below.
        all_warnings += [f"{name}: {w}" for w in r.warnings if not w.startswith("n = 1 ")]
    sources = {r.summary.get("events_source", "detected") for r in results}
    first = results[0].summary
    progressions = list(dict.fromkeys(str(r.summary["frame"]["progression"]) for r in results))
    speed = stats["speed_m_s"]["both"]
    speed_sources = list(dict.fromkeys(str(r.summary["speed"]["source"]) for r in results))
    trials = []
    for k, (r, name) in enumerate(zip(results, names, strict=True)):
        s = r.summary
        entry: dict[str, Any] = {
            "trial": name,
            "source": s.get("source"),
            "n_frames": s["n_frames"],
            "duration_s": s["duration_s"],
            "rate_hz": s["rate_hz"],
            "frame": s["frame"],
            "events_source": s.get("events_source"),
            "n_cycles": s["n_cycles"],
            "status": s.get("status"),
        }
        for key in ("events_check", "labelled_events", "marker_set"):
            if key in s:
                entry[key] = s[key]
        if trial_info is not None:
            entry.update(trial_info[k])
        trials.append(entry)
    summary: dict[str, Any] = {
        "source": " + ".join(str(r.summary.get("source")) for r in results),
        "n_trials": len(results),
        "trials": trials,
        "n_frames": int(sum(r.summary["n_frames"] for r in results)),
        "duration_s": float(sum(r.summary["duration_s"] for r in results)),
        "rate_hz": first["rate_hz"],
        "frame": {**first["frame"], "progression": " / ".join(progressions)},
        "event_method": first["event_method"],
        "hs_refinement": first["hs_refinement"],
        "events_source": sources.pop() if len(sources) == 1 else "mixed",
        **counts(events, cycles),
        "parameters": stats,
        "symmetry": symmetry(stats),
        "speed": {
            "mean_m_s": speed["mean"],
            "sd_m_s": speed["sd"],
            "source": speed_sources[0] if len(speed_sources) == 1 else " / ".join(speed_sources),
        },
        "stride_length_method": first["stride_length_method"],
        "toe_off_pct": {s: stats["stance_pct"][s]["mean"] for s in skeleton.SIDES},
        "warnings": all_warnings,
    }
    for key in ("marker_set", "hip_centre_method"):
        if key in first:
            summary[key] = first[key]
    _pool_models(summary, [r.summary for r in results], names, warnings=all_warnings)
    flag_single_cycles(summary, warnings=all_warnings)
    result = GaitResult(
        events=events,
        cycles=cycles,
        curves=curves,
        cycle_curves=cycle_curves,
        summary=summary,
        warnings=all_warnings,
    )
    _require_cycles(result, min_cycles=min_cycles, source=summary["source"])
    return result


def metrics_from_trials(
    sources: Sequence[Path | str | RecordedMotion],
    /,
    *,
    mapping: Mapping[str, Any] | None = None,
    event_method: str = "zeni",
    event_options: EventOptions | None = None,
    validity: ValidityOptions | None = None,
    min_cycles: int = 2,
    events: str = "auto",
) -> GaitResult:
    """The metrics of several motion-capture trials of one visit, pooled (``gaitlab metrics A B``).

    Parameters
    ----------
    sources : sequence
        C3D, TRC or BVH files (or motions already read, :func:`gaitlab.gait.motion.read_motion`),
        at least one.
    mapping, event_method, event_options, validity, events
        As :func:`gaitlab.gait.metrics_from_c3d`, for every trial.
    min_cycles : int
        Fewest valid cycles over all trials; a trial alone may have none.

    Returns
    -------
    GaitResult
        :func:`combine_trials`' of the trials' results; the warnings start with any sign that
        the trials are not one subject's (marker sets, leg lengths or knee / ankle widths that
        differ).

    Raises
    ------
    InputError, MotionFileError
        A file cannot be read or mapped, or ``events="file"`` on a trial without usable labels
        (the message names the file).
    MetricsError
        A trial without walking, or fewer than ``min_cycles`` valid cycles over all trials.
    """
    from gaitlab.gait.motion import RecordedMotion, read_motion

    if not sources:
        raise InputError("metrics_from_trials needs at least one motion file")
    files = [Path(s).resolve() for s in sources if not isinstance(s, RecordedMotion)]
    twice = sorted({str(f) for f in files if files.count(f) > 1})
    if twice:
        raise InputError(
            f"{twice[0]} is given more than once: each trial of a visit counts once"
        )
    motions = [
        s if isinstance(s, RecordedMotion) else read_motion(s, mapping=mapping) for s in sources
    ]
    names = _trial_names([Path(m.trial.path) for m in motions])
    mixing = _mixing_warnings(motions, names)
    for line in mixing:
        logger.warning("%s", line)
    results = []
    for motion in motions:
        try:
            r = metrics_from_motion(
                motion,
                event_method=event_method,
                event_options=event_options,
                validity=validity,
                min_cycles=0,  # the visit's cycles count together (checked once combined)
                events=events,
            )
        except MetricsError as err:
            raise MetricsError(f"{err} (one of {len(motions)} trials)") from err
        results.append(r)
    return combine_trials(results, names, min_cycles=min_cycles, warnings=mixing)
