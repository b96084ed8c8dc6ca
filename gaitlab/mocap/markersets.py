"""Marker sets: recognise a lab's labels as one of the known marker sets or joint namings.

The sets (Plug-in Gait, CGM 2.x, Helen Hayes, CAST / IOR, Codamotion, Xsens MVN, Theia3D,
Pose2Sim, OpenCap, the BVH joint namings) are data: ``gaitlab/data/markersets.toml`` names, per
anatomical *role* (ASIS, lateral knee, heel …), the labels each set uses. This module

1. normalises labels (:func:`normalise_label`: ``Subject:`` prefixes, ``L_`` / ``L.`` / ``l``
   separators, a side written last),
2. recognises the set (:func:`recognise`: every ``detect`` label present, the most roles mapped).

Building the joint centres from a recognised set's markers is biomechanics, and lives with the
gait engine (:mod:`gaitlab.gait.joint_centres`).
"""

from __future__ import annotations

import functools
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

from gaitlab import skeleton

__all__ = [
    "CENTRAL_ROLES",
    "SIDED_ROLES",
    "MarkerSet",
    "expand_label",
    "marker_sets",
    "normalise_label",
    "recognise",
]

SIDED_ROLES: tuple[str, ...] = (
    "asis", "psis", "hjc", "knee_lat", "knee_med", "kjc", "ankle_lat", "ankle_med", "ajc",
    "heel", "toe", "mt1", "mt5", "shoulder", "elbow", "wrist",
)  # fmt: skip
CENTRAL_ROLES: tuple[str, ...] = (
    "sacrum", "pelvis_centre", "c7", "clav", "t10", "strn", "neck_jc", "spine_jc",
)  # fmt: skip

_SIDE_LETTER = {"left": "L", "right": "R"}


def normalise_label(label: str, /) -> str:
    """The comparable form of a marker or joint label.

    ``"Bob:L_IAS"`` → ``"lias"``, ``"L.Knee.Medial"`` → ``"lkneemedial"``, ``"thigh.L"`` →
    ``"lthigh"``, ``"mixamorig:LeftUpLeg"`` → ``"leftupleg"``: the part after the last ``:``,
    lower case, without ``.``, ``_``, ``-`` or spaces, a trailing single-letter side moved first.
    """
    name = label.rsplit(":", 1)[-1].strip()
    trailing = re.match(r"^(.+?)[._\- ]([LRlr])$", name)
    if trailing:
        name = trailing.group(2) + trailing.group(1)
    return re.sub(r"[._\-\s]", "", name).lower()


@dataclass(frozen=True)
class MarkerSet:
    """One marker set or joint naming of ``gaitlab/data/markersets.toml``.

    Attributes
    ----------
    key : str
        Its key in the table (``plugin_gait``).
    label, family : str
        What the summary and ``--show-markers`` call it.
    detect, detect_any : tuple of str
        Labels (templates) that must all be present / of which one must be.
    detect_prefix : str
        A raw-label prefix that must be present (``mixamorig``), or ``""``.
    hip_method : str
        ``harrington``, ``davis`` or ``""`` (joint centres given).
    roles : dict
        Role → alternatives, each a tuple of templates averaged.
    """

    key: str
    label: str
    family: str
    detect: tuple[str, ...]
    detect_any: tuple[str, ...]
    detect_prefix: str
    hip_method: str
    roles: dict[str, tuple[tuple[str, ...], ...]] = field(default_factory=dict)

    @property
    def is_bvh(self) -> bool:
        """Whether this is a BVH joint naming."""
        return self.family == "BVH"


def _as_alternatives(value: Any) -> tuple[tuple[str, ...], ...]:
    return tuple((v,) if isinstance(v, str) else tuple(v) for v in value)


@functools.cache
def marker_sets() -> tuple[MarkerSet, ...]:
    """The marker sets of ``gaitlab/data/markersets.toml``, in recognition order."""
    text = resources.files("gaitlab").joinpath("data/markersets.toml").read_text("utf-8")
    raw = tomllib.loads(text)["sets"]

    def roles_of(key: str) -> dict[str, tuple[tuple[str, ...], ...]]:
        entry = raw[key]
        base = roles_of(entry["extends"]) if "extends" in entry else {}
        own = {role: _as_alternatives(alts) for role, alts in entry.get("roles", {}).items()}
        return {**base, **own}

    return tuple(
        MarkerSet(
            key=key,
            label=entry["label"],
            family=entry["family"],
            detect=tuple(entry.get("detect", ())),
            detect_any=tuple(entry.get("detect_any", ())),
            detect_prefix=entry.get("detect_prefix", ""),
            hip_method=entry.get("hip_method", ""),
            roles=roles_of(key),
        )
        for key, entry in raw.items()
    )


def expand_label(template: str, side: str | None) -> str:
    """A label template of the table for one side: ``{S}KNE`` → ``LKNE`` (``None``: as is)."""
    if side is None:
        return template
    return (
        template.replace("{S}", _SIDE_LETTER[side])
        .replace("{s}", _SIDE_LETTER[side].lower())
        .replace("{Side}", side.capitalize())
        .replace("{side}", side)
    )


def _present(template: str, names: Mapping[str, str]) -> bool:
    """A template found for at least one side (or without a side)."""
    if "{" not in template:
        return normalise_label(template) in names
    return any(normalise_label(expand_label(template, s)) in names for s in skeleton.SIDES)


def _role_sides(role: str) -> tuple[str | None, ...]:
    return tuple(skeleton.SIDES) if role in SIDED_ROLES else (None,)


def _count_roles(mset: MarkerSet, names: Mapping[str, str]) -> int:
    return sum(
        any(all(normalise_label(expand_label(t, side)) in names for t in alt) for alt in alts)
        for role, alts in mset.roles.items()
        for side in _role_sides(role)
    )


def recognise(labels: Sequence[str], /, *, bvh: bool = False) -> MarkerSet | None:
    """The marker set (or BVH naming) a file's labels belong to, or ``None``.

    Parameters
    ----------
    labels : sequence of str
        The file's raw labels (tracked ones only).
    bvh : bool
        Consider the BVH joint namings (``True``) or the marker sets (``False``).
    """
    names = {normalise_label(n): n for n in labels}
    best: tuple[tuple[int, int], MarkerSet] | None = None
    for mset in marker_sets():
        if mset.is_bvh != bvh:
            continue
        if not all(_present(t, names) for t in mset.detect):
            continue
        if mset.detect_any and not any(_present(t, names) for t in mset.detect_any):
            continue
        if mset.detect_prefix and not any(
            n.lower().startswith(mset.detect_prefix.lower()) for n in labels
        ):
            continue
        # ties go to the more specific set (a prefix or a distinguishing label to detect)
        score = (_count_roles(mset, names), bool(mset.detect_prefix) + bool(mset.detect_any))
        if best is None or score > best[0]:
            best = (score, mset)
    return None if best is None else best[1]
