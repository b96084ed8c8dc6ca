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
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from gaitlab import skeleton
from gaitlab.report.i18n import N_, _

MEASURE_GROUPS: Final[dict[str, tuple[str, ...]]] = {
    # cycles.csv parameters; events come from the feet's rear points (a pose session's: the
    # ankles) and toes relative to the pelvis (Zeni)
    "speed_m_s": ("ankles",),  # stride length / time; the walker's odometry rests on none
    "cadence_steps_per_min": ("trunk", "ankles"),
    "step_length_m": ("ankles",),
    "stance_pct": ("trunk", "ankles", "toes"),
    "double_support_pct": ("trunk", "ankles", "toes"),
    "step_width_m": ("ankles",),
    "knee_rom_deg": ("hips", "knees", "ankles"),
    "hip_rom_deg": ("hips", "knees"),
    "thigh_rom_deg": ("hips", "knees"),
    "ankle_rom_deg": ("knees", "ankles", "toes"),
    "pelvic_obliquity_rom_deg": ("hips",),
    "trunk_inclination_sagittal_deg": ("trunk",),
    "trunk_inclination_frontal_deg": ("trunk",),
    "shoulder_flexion_rom_deg": ("trunk", "shoulders", "elbows"),
    "elbow_flexion_rom_deg": ("shoulders", "elbows", "wrists"),
    # curves.csv variables (definitions: gaitlab.gait.kinematics)
    "hip_flexion_deg": ("hips", "knees"),
    "thigh_inclination_deg": ("hips", "knees"),
    "knee_flexion_deg": ("hips", "knees", "ankles"),
    "ankle_dorsiflexion_deg": ("knees", "ankles", "toes"),
    "pelvic_obliquity_deg": ("hips",),
    "shoulder_flexion_deg": ("trunk", "shoulders", "elbows"),
    "elbow_flexion_deg": ("shoulders", "elbows", "wrists"),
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

def keypoint_group_quality(conf: np.ndarray, found: np.ndarray, /) -> dict[str, dict[str, float]]:
    """Per keypoint group, the mean confidence and the fraction of frame sets found.

    Parameters
    ----------
    conf : ndarray, shape (n_frames, 19)
        2D-Stage confidence of each keypoint (0–1), as ``run.json``'s ``mean_conf`` averages.
    found : ndarray of bool, shape (n_frames, 19)
        Whether each keypoint has a 3D position in each frame set.

    Returns
    -------
    dict
        ``{"mean_conf_by_group": {group: float}, "found_fraction_by_group": {group: float}}``
        over every frame set and every keypoint of the group (NaN for no frame set), in the
        order of :data:`gaitlab.skeleton.POSE_KEYPOINT_GROUPS` (the heels are not a pose
        keypoint).
    """
    conf = np.asarray(conf, dtype=np.float64)
    found = np.asarray(found, dtype=bool)
    mean_conf, found_fraction = {}, {}
    for group, names in skeleton.POSE_KEYPOINT_GROUPS.items():
        idx = [skeleton.KEYPOINT_INDEX[n] for n in names]
        c = conf[:, idx]
        c = c[np.isfinite(c)]
        mean_conf[group] = float(c.mean()) if c.size else math.nan
        found_fraction[group] = float(found[:, idx].mean()) if found.shape[0] else math.nan
    return {"mean_conf_by_group": mean_conf, "found_fraction_by_group": found_fraction}


@dataclass(frozen=True)
class GroupQuality:
    """One keypoint group's recorded quality (None where ``run.json`` does not say)."""

    group: str
    mean_conf: float | None
    found_fraction: float | None
    low: bool  # mean confidence below the threshold


def group_quality(run: Mapping[str, Any], /, *, threshold: float) -> dict[str, GroupQuality]:
    """The groups ``run.json`` records (``{}`` for a ``run.json`` written before it did)."""
    confs = run.get("mean_conf_by_group")
    founds = run.get("found_fraction_by_group")
    confs = confs if isinstance(confs, dict) else {}
    founds = founds if isinstance(founds, dict) else {}
    out = {}
    for group in skeleton.KEYPOINT_GROUPS:
        if group not in confs and group not in founds:
            continue
        conf, found = finite_number(confs.get(group)), finite_number(founds.get(group))
        out[group] = GroupQuality(group, conf, found, conf is not None and conf < threshold)
    return out


def low_confidence_groups(
    measure: str, groups: Mapping[str, GroupQuality], /, *, speed_source: str = ""
) -> list[GroupQuality]:
    """The groups below the threshold that ``measure`` rests on (none for odometry speed)."""
    if measure == "speed_m_s" and "odometry" in speed_source:
        return []
    return [groups[g] for g in MEASURE_GROUPS.get(measure, ()) if g in groups and groups[g].low]


def caveat_text(label: str, low: list[GroupQuality], /, *, threshold: float) -> str:
    """``"Knee range of motion rests on keypoints found with low confidence: knees 0.06 …"``."""
    from gaitlab.report.keytable import fmt

    parts = ", ".join(
        f"{group_name(g.group)} {fmt(g.mean_conf, 2)}" for g in low if g.mean_conf is not None
    )
    return _(
        "{label} rests on keypoints found with low confidence ({parts}: mean confidence below "
        "{threshold}, the least a gait cycle's keypoints must average for it to count); "
        "read it with caution."
    ).format(label=label, parts=parts, threshold=fmt(threshold, 2))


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
