"""Data quality by body part: confidence and detection per keypoint group, what rests on each.

The 2D-Stage's confidence is a heatmap peak, not a calibrated probability, and it differs a
lot between body parts: on the demo session the 17 keypoints average 0.55, the knees 0.06 and
the ankles 0.12–0.16 — and the knees and ankles make the knee angle. One mean over the skeleton
hides that. ``gaitlab analyze`` therefore records, per group of
:data:`gaitlab.skeleton.KEYPOINT_GROUPS`, the mean confidence and the fraction of frame sets
the keypoints were found in (``run.json``: ``mean_conf_by_group``, ``found_fraction_by_group``,
:func:`keypoint_group_quality`); the report shows them and puts a caveat on every key measure
that rests on a group whose mean confidence is below the threshold the cycles were judged by
(``run.json``'s ``min_cycle_conf``), and says why a curve it cannot draw is missing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from gaitlab import skeleton
from gaitlab.gait.kinematics import ANGLE_KEYPOINTS, angle_keypoints
from gaitlab.report.i18n import N_, _


def _groups_of(variable: str, /) -> tuple[str, ...]:
    """The keypoint groups an angle is computed from (:func:`angle_keypoints`)."""
    out: dict[str, None] = {}
    for name in angle_keypoints(variable, "left"):
        out.update({g: None for g, names in skeleton.KEYPOINT_GROUPS.items() if name in names})
    return tuple(out)


_CURVE_GROUPS: Final[dict[str, tuple[str, ...]]] = {
    **{variable: _groups_of(variable) for variable in ANGLE_KEYPOINTS},
    "hip_flexion_deg": ("hips", "knees"),  # a marker model's: its thigh, from the keypoints' hips
}

MEASURE_GROUPS: Final[dict[str, tuple[str, ...]]] = {
    # cycles.csv parameters; events come from the feet's rear points (a pose session's: the
    # ankles) and toes relative to the pelvis (Zeni)
    "speed_m_s": ("ankles",),  # stride length / time; the walker's odometry rests on none
    "cadence_steps_per_min": ("trunk", "ankles"),
    "step_length_m": ("ankles",),
    "stance_pct": ("trunk", "ankles", "toes"),
    "double_support_pct": ("trunk", "ankles", "toes"),
    "step_width_m": ("ankles",),
    **{
        parameter: _CURVE_GROUPS[curve]
        for parameter, curve in skeleton.ANGLE_PARAMETER_CURVES.items()
        if curve in _CURVE_GROUPS
    },
    # curves.csv variables
    **_CURVE_GROUPS,
}
"""The keypoint groups each measure is computed from (segments and events)."""

GROUP_NAMES: Final[dict[str, str]] = {
    "trunk": N_("trunk"),
    "shoulders": N_("shoulders"),
    "elbows": N_("elbows"),
    "wrists": N_("wrists"),
    "hips": N_("hips"),
    "knees": N_("knees"),
    "ankles": N_("ankles"),
    "toes": N_("toes"),
    "heels": N_("heels"),
}
"""Each group of :data:`gaitlab.skeleton.KEYPOINT_GROUPS` as the report names it."""


def group_name(group: str, /) -> str:
    """A keypoint group's name in the report's language."""
    return _(GROUP_NAMES.get(group, group))

def keypoint_group_quality(conf: np.ndarray, found: np.ndarray, /) -> dict[str, dict[str, Any]]:
    """Per keypoint group, the mean confidence and the fraction of frame sets found; per side too.

    Parameters
    ----------
    conf : ndarray, shape (n_frames, 19)
        2D-Stage confidence of each keypoint (0–1), as ``run.json``'s ``mean_conf`` averages.
    found : ndarray of bool, shape (n_frames, 19)
        Whether each keypoint has a 3D position in each frame set.

    Returns
    -------
    dict
        ``{"mean_conf_by_group": {group: float}, "found_fraction_by_group": {group: float},
        "mean_conf_by_group_side": {group: {side: float}}, "found_fraction_by_group_side":
        {group: {side: float}}}`` over every frame set and every keypoint of the group (of the
        side), NaN for no frame set, in the order of
        :data:`gaitlab.skeleton.POSE_KEYPOINT_GROUPS` (the heels are not a pose keypoint); the
        ``_side`` entries only for the left/right pairs (not the trunk).
    """
    conf = np.asarray(conf, dtype=np.float64)
    found = np.asarray(found, dtype=bool)
    out: dict[str, dict[str, Any]] = {
        "mean_conf_by_group": {}, "found_fraction_by_group": {},
        "mean_conf_by_group_side": {}, "found_fraction_by_group_side": {},
    }
    for group, names in skeleton.POSE_KEYPOINT_GROUPS.items():
        mean_conf, found_fraction = _conf_and_found(conf, found, names)
        out["mean_conf_by_group"][group] = mean_conf
        out["found_fraction_by_group"][group] = found_fraction
        sided = {side: [n for n in names if n.startswith(skeleton.SIDE_PREFIX[side])]
                 for side in skeleton.SIDES}
        if all(sided.values()):
            per_side = {side: _conf_and_found(conf, found, sided[side]) for side in sided}
            out["mean_conf_by_group_side"][group] = {s: v[0] for s, v in per_side.items()}
            out["found_fraction_by_group_side"][group] = {s: v[1] for s, v in per_side.items()}
    return out


def _conf_and_found(
    conf: np.ndarray, found: np.ndarray, names: list[str] | tuple[str, ...], /
) -> tuple[float, float]:
    """Mean confidence and found fraction of some keypoints over every frame set (NaN: none)."""
    idx = [skeleton.KEYPOINT_INDEX[n] for n in names]
    c = conf[:, idx]
    c = c[np.isfinite(c)]
    return (
        float(c.mean()) if c.size else math.nan,
        float(found[:, idx].mean()) if found.shape[0] else math.nan,
    )


@dataclass(frozen=True)
class GroupQuality:
    """One keypoint group's recorded quality (None where ``run.json`` does not say).

    ``by_side`` holds each side's ``(mean_conf, found_fraction)`` where ``run.json`` records
    them (a left/right pair); ``low_sides`` the sides whose mean confidence is below the
    threshold. ``low``: the group's (or a side's) mean confidence is below it.
    """

    group: str
    mean_conf: float | None
    found_fraction: float | None
    low: bool
    by_side: Mapping[str, tuple[float | None, float | None]] = field(default_factory=dict)
    low_sides: tuple[str, ...] = ()


def group_quality(run: Mapping[str, Any], /, *, threshold: float) -> dict[str, GroupQuality]:
    """The groups ``run.json`` records (``{}`` for a ``run.json`` written before it did)."""
    confs, founds = _record(run, "mean_conf_by_group"), _record(run, "found_fraction_by_group")
    side_confs = _record(run, "mean_conf_by_group_side")
    side_founds = _record(run, "found_fraction_by_group_side")
    out = {}
    for group in skeleton.KEYPOINT_GROUPS:
        if group not in confs and group not in founds:
            continue
        conf, found = finite_number(confs.get(group)), finite_number(founds.get(group))
        by_side: dict[str, tuple[float | None, float | None]] = {}
        for side in skeleton.SIDES:
            c = finite_number(_record(side_confs, group).get(side))
            f = finite_number(_record(side_founds, group).get(side))
            if c is not None or f is not None:
                by_side[side] = (c, f)
        low_sides = tuple(s for s, (c, _f) in by_side.items() if c is not None and c < threshold)
        low = bool(low_sides) or (conf is not None and conf < threshold)
        out[group] = GroupQuality(group, conf, found, low, by_side, low_sides)
    return out


def _record(doc: Mapping[str, Any], key: str, /) -> Mapping[str, Any]:
    """``doc[key]`` when it is a mapping, else ``{}`` (absent or malformed in an old file)."""
    value = doc.get(key)
    return value if isinstance(value, Mapping) else {}


def low_confidence_groups(
    measure: str, groups: Mapping[str, GroupQuality], /, *, speed_source: str = ""
) -> list[GroupQuality]:
    """The groups below the threshold that ``measure`` rests on (none for odometry speed)."""
    if measure == "speed_m_s" and "odometry" in speed_source:
        return []
    return [groups[g] for g in MEASURE_GROUPS.get(measure, ()) if g in groups and groups[g].low]


def caveat_text(label: str, low: list[GroupQuality], /, *, threshold: float) -> str:
    """The caveat of a measure resting on low-confidence groups, each by its low side.

    ``"Knee range of motion rests on keypoints found with low confidence (knees, right 0.06:
    …"``; a group whose sides ``run.json`` does not record, by its mean.
    """
    from gaitlab.report.keytable import SIDE_NAMES, fmt

    parts = []
    for g in low:
        if g.low_sides:
            parts += [
                f"{group_name(g.group)}, {_(SIDE_NAMES[s])} {fmt(g.by_side[s][0], 2)}"
                for s in g.low_sides
            ]
        elif g.mean_conf is not None:
            parts.append(f"{group_name(g.group)} {fmt(g.mean_conf, 2)}")
    return _(
        "{label} rests on keypoints found with low confidence ({parts}: mean confidence below "
        "{threshold}, the least a gait cycle's keypoints must average for it to count); "
        "read it with caution."
    ).format(label=label, parts="; ".join(parts), threshold=fmt(threshold, 2))


def missing_reason(measure: str, groups: Mapping[str, GroupQuality], /) -> str | None:
    """Why a measure has no value, from the least-found group it rests on (None: unknown).

    ``"wrists found in 0 % of frame sets"`` when that group was found in under half of them.
    """
    found = [
        (groups[g].found_fraction, g)
        for g in MEASURE_GROUPS.get(measure, ())
        if g in groups and groups[g].found_fraction is not None
    ]
    if not found:
        return None
    fraction, group = min(found)
    assert fraction is not None
    if fraction >= 0.5:
        return None
    return _("{group} found in {pct} % of frame sets").format(
        group=group_name(group), pct=f"{100 * fraction:.0f}"
    )


def finite_number(value: Any, /) -> float | None:
    """A JSON value as a finite float; None for anything else (a bool, text, NaN, ±inf)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None
