"""Joint centres from a lab's markers: gaitlab's 19 keypoints built by the marker set's method.

Given the set a file's labels belong to (:func:`gaitlab.mocap.markersets.recognise`), this
module

1. builds joint centres by the set's own method (:func:`build_keypoints`): hips from a joint
   centre the file carries, else Harrington et al. 2007 or Davis et al. 1991 from the pelvis
   markers; knees from the lateral and medial epicondyle markers, else from the lateral marker
   and half the knee width; ankles from the malleoli,
2. puts the ankle joint centre in the ``*_ankle`` keypoint (the file's, else the malleoli's
   midpoint, else the ankle marker) and the heel marker in ``*_heel``; a foot without a heel
   marker gets a virtual heel from the ankle and toe markers (:func:`virtual_heel`), and a
   joint-centre export or a BVH none (the gait engine then takes the ankle as the foot's rear
   point); the fallback is recorded (``info["heel_fallback"]``) and the metrics summary and
   report repeat it.

A user's mapping (:mod:`gaitlab.mocap.mapping`) overrides the set keypoint by keypoint, or
replaces it when no set is recognised (:func:`map_points`). Plug-in Gait's own joint-centre
model (chord function, segment frames) is :mod:`gaitlab.gait.plugin_gait`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab import skeleton
from gaitlab.errors import MotionFileError
from gaitlab.mocap.markersets import (
    SIDED_ROLES,
    MarkerSet,
    expand_label,
    normalise_label,
    recognise,
)

__all__ = [
    "CORE_KEYPOINTS",
    "DAVIS_BETA_RAD",
    "DAVIS_THETA_RAD",
    "MARKER_DIAMETER_NAMES",
    "REAR_FOOT_KEYPOINTS",
    "SUBJECT_PARAMETER_NAMES",
    "VIRTUAL_HEEL_LANDING_FRACTION",
    "build_keypoints",
    "davis_hip_centres",
    "harrington_hip_centres",
    "map_points",
    "missing_core_message",
    "subject_value",
    "vertical_axis",
    "virtual_heel",
]

CORE_KEYPOINTS: tuple[str, ...] = (
    "pelvis",
    "l_hip",
    "r_hip",
    "l_knee",
    "r_knee",
    "l_toe",
    "r_toe",
)
"""Keypoints without which no gait metric can be computed: a file lacking them is refused, as is
one without a rear point of each foot (its heel or its ankle, :data:`REAR_FOOT_KEYPOINTS`)."""

REAR_FOOT_KEYPOINTS: dict[str, tuple[str, str]] = {"left": ("l_heel", "l_ankle"),
                                                   "right": ("r_heel", "r_ankle")}
"""Per side, the keypoints either of which can be the foot's rear point
(:func:`gaitlab.gait.feet.rear_foot`)."""

_DEFAULT_KNEE_WIDTH_M = 0.100
_DEFAULT_ANKLE_WIDTH_M = 0.070
_MARKER_RADIUS_M = 0.007  # a 14 mm marker, the usual for gait

SUBJECT_PARAMETER_NAMES: dict[str, dict[str, tuple[str, ...]]] = {
    "KneeWidth": {
        "left": ("LKneeWidth", "Knee width left"),
        "right": ("RKneeWidth", "Knee width right"),
    },
    "AnkleWidth": {
        "left": ("LAnkleWidth", "Ankle width left"),
        "right": ("RAnkleWidth", "Ankle width right"),
    },
    "LegLength": {
        "left": ("LLegLength", "Leg length left"),
        "right": ("RLegLength", "Leg length right"),
    },
}
"""The names a ``PROCESSING`` group gives each side's subject parameter (mm as written; 0 = not
measured): Vicon's (``LKneeWidth``), then Qualisys' (``Knee width left``). The one table of
them: :mod:`gaitlab.gait.plugin_gait` reads it too."""

MARKER_DIAMETER_NAMES: tuple[str, ...] = ("MarkerDiameter", "Marker Diameter", "Marker diameter")
"""The names of the marker diameter (mm) in a ``PROCESSING`` group: Vicon's, then Qualisys'."""

_PARAMETER_OF: dict[str, str] = {"knee": "KneeWidth", "ankle": "AnkleWidth", "leg": "LegLength"}


def subject_value(
    processing: Mapping[str, float], names: Sequence[str], /
) -> tuple[float | None, str]:
    """A subject parameter: the first of ``names`` the group gives a positive value, and its name.

    The one reading of a length under several names (the keypoints' knee widths and leg
    lengths here, Plug-in Gait's widths, leg lengths and marker diameter in
    :mod:`gaitlab.gait.plugin_gait`): 0, a negative or a non-finite number means "not measured",
    so the next name is read (``LKneeWidth`` 0 and ``Knee width left`` 110 give 110).

    Parameters
    ----------
    processing : mapping of str to float
        A ``PROCESSING`` group (:attr:`gaitlab.mocap.c3d.MocapTrial.processing`).
    names : sequence of str
        Vicon's name first, then other vendors' (:data:`SUBJECT_PARAMETER_NAMES`,
        :data:`MARKER_DIAMETER_NAMES`).

    Returns
    -------
    value : float or None
        As written (mm); ``None`` where no name gives a positive number.
    name : str
        How a note names it: the name the value was read under, with Vicon's after another
        vendor's (``Knee width left (LKneeWidth)``); without a value, the first name the group
        carries (its 0 said), else Vicon's.
    """

    def shown(key: str) -> str:
        return key if key == names[0] else f"{key} ({names[0]})"

    carried: str | None = None
    for key in names:
        value = processing.get(key)
        if value is None or not math.isfinite(value):
            continue
        if value > 0:
            return float(value), shown(key)
        carried = carried or key
    return None, shown(carried or names[0])


# --- joint centres ---------------------------------------------------------------------------


def _unit(v: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _pelvis_frame(
    lasi: np.ndarray, rasi: np.ndarray, posterior: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float]:
    """Mid-ASIS origin, unit axes (anterior, superior, lateral to the right), PW and PD in m."""
    mid_asis = 0.5 * (lasi + rasi)
    lateral = rasi - lasi
    pw_m = float(np.nanmedian(np.linalg.norm(lateral, axis=1)))
    lateral = _unit(lateral)
    back = mid_asis - posterior
    anterior = back - np.sum(back * lateral, axis=1, keepdims=True) * lateral
    pd_m = float(np.nanmedian(np.linalg.norm(anterior, axis=1)))
    anterior = _unit(anterior)
    superior = np.cross(lateral, anterior)  # right × anterior = up
    return mid_asis, anterior, superior, lateral, pw_m, pd_m


def harrington_hip_centres(
    lasi: np.ndarray, rasi: np.ndarray, psis_mid: np.ndarray, /
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hip joint centres from the pelvis markers by the Harrington et al. 2007 regression.

    Parameters
    ----------
    lasi, rasi : ndarray, shape (n_frames, 3)
        Left and right anterior superior iliac spine markers, m.
    psis_mid : ndarray, shape (n_frames, 3)
        Midpoint of the posterior superior iliac spines (or the sacral marker), m.

    Returns
    -------
    left, right : ndarray, shape (n_frames, 3)
        Hip joint centres, m, in the frame of the inputs.
    pelvis_lateral : ndarray, shape (n_frames, 3)
        Unit vector from the left to the right ASIS (used to place knee centres).

    Notes
    -----
    Harrington ME, Zavatsky AB, Lawson SEM, Yuan Z, Theologis TN (2007), "Prediction of the hip
    joint centre in adults, children, and patients with cerebral palsy based on magnetic
    resonance imaging", J Biomech 40:595–602, the regression without leg length: in a pelvis
    frame with its origin at the mid-ASIS point, x anterior, y superior, z to the right,

        x = −0.24·PD − 9.9 mm,  y = −0.30·PW − 10.9 mm,  z = ±(0.33·PW + 7.3) mm,

    PW (pelvis width) the inter-ASIS distance and PD (pelvis depth) the distance from the mid-ASIS
    to the mid-PSIS point along x, both estimated from the markers (their median over the trial,
    as the pelvis is rigid), not measured on the subject.
    """
    mid_asis, anterior, superior, lateral, pw_m, pd_m = _pelvis_frame(lasi, rasi, psis_mid)
    pw_mm, pd_mm = 1e3 * pw_m, 1e3 * pd_m
    x = (-0.24 * pd_mm - 9.9) * 1e-3
    y = (-0.30 * pw_mm - 10.9) * 1e-3
    z = (0.33 * pw_mm + 7.3) * 1e-3
    base = mid_asis + x * anterior + y * superior
    return base - z * lateral, base + z * lateral, lateral


DAVIS_THETA_RAD: float = math.radians(28.4)
"""Davis et al. 1991's θ, the angle of the ASIS–trochanter line in the sagittal plane."""
DAVIS_BETA_RAD: float = math.radians(18.0)
"""Davis et al. 1991's β, the pelvis' angle in the sagittal plane."""


def davis_hip_centres(
    lasi: np.ndarray,
    rasi: np.ndarray,
    sacrum: np.ndarray,
    /,
    *,
    leg_length_m: float | Mapping[str, float],
    marker_radius_m: float = _MARKER_RADIUS_M,
    asis_trochanter_m: Mapping[str, float | None] | None = None,
    inter_asis_m: float | None = None,
    theta_rad: float = DAVIS_THETA_RAD,
    beta_rad: float = DAVIS_BETA_RAD,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hip joint centres by the Davis et al. 1991 regression (the Helen Hayes model).

    The one implementation of the regression: the marker sets' keypoints use Davis' published
    angles and the markers' own inter-ASIS distance; Plug-in Gait
    (:func:`gaitlab.gait.plugin_gait.davis_hip_centres_pig`) passes its rounded angles and the
    subject's measured distances.

    Parameters
    ----------
    lasi, rasi, sacrum : ndarray, shape (n_frames, 3)
        ASIS markers and the sacral (or mid-PSIS) marker, m.
    leg_length_m : float or mapping of side to float
        Leg length (ASIS to medial malleolus), m: one for both sides, or per side (C then rests
        on their mean, and each side's ASIS–trochanter distance, when not given, on its own).
    marker_radius_m : float
        Radius of the markers, m.
    asis_trochanter_m : mapping of side to float, optional
        Measured ASIS–trochanter distances, m (``None`` or ≤ 0: from the leg length).
    inter_asis_m : float, optional
        Measured inter-ASIS distance, m (default: the markers' median distance).
    theta_rad, beta_rad : float
        The regression's angles (default Davis' 28.4° and 18°).

    Returns
    -------
    left, right, pelvis_lateral : ndarray, shape (n_frames, 3)
        As :func:`harrington_hip_centres`.

    Notes
    -----
    Davis RB, Õunpuu S, Tyburski D, Gage JR (1991), "A gait analysis data collection and
    reduction technique", Hum Mov Sci 10:575–587. In the pelvis frame (origin mid-ASIS, x
    anterior, z superior), with C = 0.115·L − 15.3 mm (L the mean leg length), the
    ASIS–trochanter distance d = 0.1288·L − 48.56 mm (where not measured), r the marker radius
    and a half the inter-ASIS distance:

        x = C·cosθ·sinβ − (d + r)·cosβ,  z = −C·cosθ·cosβ − (d + r)·sinβ,
        lateral distance from the midline = a − C·sinθ.
    """
    mid_asis, anterior, superior, lateral, pw_m, _ = _pelvis_frame(lasi, rasi, sacrum)
    legs_mm = (
        {side: 1e3 * float(leg_length_m[side]) for side in skeleton.SIDES}
        if isinstance(leg_length_m, Mapping)
        else dict.fromkeys(skeleton.SIDES, 1e3 * float(leg_length_m))
    )
    c_mm = 0.115 * float(np.mean(list(legs_mm.values()))) - 15.3
    r_mm = 1e3 * marker_radius_m
    half_m = 0.5 * (pw_m if inter_asis_m is None else inter_asis_m)
    half = half_m - c_mm * math.sin(theta_rad) * 1e-3
    out = {}
    for side in skeleton.SIDES:
        measured = (asis_trochanter_m or {}).get(side)
        d_mm = 1e3 * measured if measured is not None and measured > 0 else (
            0.1288 * legs_mm[side] - 48.56
        )
        x = (c_mm * math.cos(theta_rad) * math.sin(beta_rad)
             - (d_mm + r_mm) * math.cos(beta_rad)) * 1e-3
        z = (-c_mm * math.cos(theta_rad) * math.cos(beta_rad)
             - (d_mm + r_mm) * math.sin(beta_rad)) * 1e-3
        base = mid_asis + x * anterior + z * superior
        out[side] = base - half * lateral if side == "left" else base + half * lateral
    return out["left"], out["right"], lateral


# --- building the keypoints ------------------------------------------------------------------


@dataclass
class _Context:
    """What the build steps share: the points by normalised label, and what they used."""

    points: dict[str, np.ndarray]
    raw_names: dict[str, str]
    processing: Mapping[str, float]
    vertical: int
    n_frames: int
    used: dict[str, list[str]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    method: dict[str, Any] = field(default_factory=dict)
    labels_used: set[str] = field(default_factory=set)


def _role(
    ctx: _Context, mset: MarkerSet | None, role: str, side: str | None
) -> tuple[np.ndarray, str] | None:
    """The role's point (first alternative present; later ones fill its missing frames)."""
    if mset is None:
        return None
    out: np.ndarray | None = None
    names: list[str] = []
    for alt in mset.roles.get(role, ()):
        keys = [normalise_label(expand_label(t, side)) for t in alt]
        if not all(k in ctx.points for k in keys):
            continue
        value = np.mean(np.stack([ctx.points[k] for k in keys]), axis=0)
        if out is None:
            out = value.copy()
        else:
            fill = np.isnan(out).any(axis=1) & ~np.isnan(value).any(axis=1)
            if not fill.any():
                continue
            out[fill] = value[fill]
        ctx.labels_used.update(keys)
        names.append("+".join(ctx.raw_names[k] for k in keys))
    return None if out is None else (out, ", else ".join(names))


def _subject_value_m(
    processing: Mapping[str, float], what: str, side: str
) -> tuple[float | None, str]:
    """A side's knee width or leg length (m) and its name (:func:`subject_value`)."""
    value, name = subject_value(processing, SUBJECT_PARAMETER_NAMES[_PARAMETER_OF[what]][side])
    return (None if value is None else value * 1e-3), name


def _fill_posterior(
    lasi: np.ndarray, rasi: np.ndarray, posterior: np.ndarray, vertical: int
) -> tuple[np.ndarray, int]:
    """The posterior pelvis point where it is missing, from the ASIS pair and the lab vertical.

    Its median position in a frame of the two ASIS and the lab's vertical axis (frames where all
    three are seen) is put back where only the ASIS are seen; this assumes the pelvic tilt varies
    little over the trial (a few degrees in gait). Returns the filled point and how many frames.
    """
    up = np.zeros(3)
    up[vertical] = 1.0
    lateral = _unit(rasi - lasi)
    anterior = _unit(np.cross(np.broadcast_to(up, lateral.shape), lateral))
    superior = np.cross(lateral, anterior)
    mid = 0.5 * (lasi + rasi)
    rel = posterior - mid
    local = np.stack([np.sum(rel * a, axis=1) for a in (anterior, superior, lateral)], axis=1)
    seen = ~np.isnan(local).any(axis=1)
    need = np.isnan(posterior).any(axis=1) & ~np.isnan(mid).any(axis=1)
    if not seen.any() or not need.any():
        return posterior, 0
    med = np.median(local[seen], axis=0)
    out = posterior.copy()
    out[need] = (
        mid[need] + med[0] * anterior[need] + med[1] * superior[need] + med[2] * lateral[need]
    )
    return out, int(need.sum())


def _hips(ctx: _Context, mset: MarkerSet | None) -> dict[str, np.ndarray]:
    """Hip joint centres (the file's own, else by the set's regression) and the pelvis lateral."""
    out: dict[str, np.ndarray] = {}
    given = {s: _role(ctx, mset, "hjc", s) for s in skeleton.SIDES}
    if all(given.values()):
        for side, found in given.items():
            assert found is not None
            out[side] = found[0]
            ctx.used[f"{side[0]}_hip"] = [found[1]]
        ctx.method["hip_centre_method"] = "joint centres in the file"
        out["lateral"] = _unit(out["right"] - out["left"])
        return out
    asis = {s: _role(ctx, mset, "asis", s) for s in skeleton.SIDES}
    if not all(asis.values()):
        return out
    lasi, lname = asis["left"]  # type: ignore[misc]
    rasi, rname = asis["right"]  # type: ignore[misc]
    psis = {s: _role(ctx, mset, "psis", s) for s in skeleton.SIDES}
    if all(psis.values()):
        posterior = 0.5 * (psis["left"][0] + psis["right"][0])  # type: ignore[index]
        pname = f"{psis['left'][1]}+{psis['right'][1]}"  # type: ignore[index]
    else:
        sacrum = _role(ctx, mset, "sacrum", None)
        if sacrum is None:
            return out
        posterior, pname = sacrum
    posterior, n_filled = _fill_posterior(lasi, rasi, posterior, ctx.vertical)
    if n_filled:
        ctx.warnings.append(
            f"{pname} missing in {n_filled} of {ctx.n_frames} frames: placed from the ASIS "
            "markers and the lab vertical (its median position relative to them)"
        )
    method = mset.hip_method if mset is not None else "harrington"
    if method == "davis":
        leg = _leg_length_m(ctx, mset, lasi, rasi)
        left, right, lateral = davis_hip_centres(lasi, rasi, posterior, leg_length_m=leg[0])
        ctx.method["hip_centre_method"] = f"Davis 1991 (leg length {leg[0]:.3f} m, {leg[1]})"
    else:
        left, right, lateral = harrington_hip_centres(lasi, rasi, posterior)
        ctx.method["hip_centre_method"] = "Harrington 2007 (PW, PD from the ASIS/PSIS markers)"
    ctx.method["pelvis_width_m"] = float(np.nanmedian(np.linalg.norm(rasi - lasi, axis=1)))
    for side, value in (("left", left), ("right", right)):
        ctx.used[f"{side[0]}_hip"] = [f"{lname}, {rname}, {pname} ({method})"]
        out[side] = value
    out["lateral"] = lateral
    return out


def _leg_length_m(
    ctx: _Context, mset: MarkerSet | None, lasi: np.ndarray, rasi: np.ndarray
) -> tuple[float, str]:
    """Mean leg length of both sides: the subject's parameter, else ASIS → malleolus markers."""
    values = [_subject_value_m(ctx.processing, "leg", s)[0] for s in skeleton.SIDES]
    if all(v is not None for v in values):
        return float(np.mean(values)), "subject parameters"  # type: ignore[arg-type]
    lengths = []
    for side, asis in (("left", lasi), ("right", rasi)):
        mal = _role(ctx, mset, "ankle_med", side) or _role(ctx, mset, "ankle_lat", side)
        if mal is not None:
            lengths.append(float(np.nanmedian(np.linalg.norm(mal[0] - asis, axis=1))))
    if lengths:
        return float(np.mean(lengths)), "ASIS to malleolus markers"
    return 0.85, "no leg length found: 0.85 m assumed"


def _knee(
    ctx: _Context, mset: MarkerSet | None, side: str, lateral: np.ndarray | None
) -> np.ndarray | None:
    """Knee centre: the file's, else mid-epicondyles, else lateral marker + half knee width."""
    given = _role(ctx, mset, "kjc", side)
    key = f"{side[0]}_knee"
    if given is not None:
        ctx.used[key] = [given[1]]
        return given[0]
    lat = _role(ctx, mset, "knee_lat", side)
    if lat is None:
        return None
    med = _role(ctx, mset, "knee_med", side)
    if med is not None:
        ctx.used[key] = [f"{lat[1]}+{med[1]} (midpoint)"]
        ctx.method.setdefault("medial_midpoints", {})[key] = f"{lat[1]}+{med[1]}"
        return 0.5 * (lat[0] + med[0])
    if lateral is None:
        ctx.used[key] = [f"{lat[1]} (lateral marker; no knee width axis)"]
        return lat[0]
    width, name = _subject_value_m(ctx.processing, "knee", side)
    shown = (
        f"{width * 1e3:.0f} mm, {name}" if width
        else f"{_DEFAULT_KNEE_WIDTH_M * 1e3:.0f} mm assumed"
    )
    width = width or _DEFAULT_KNEE_WIDTH_M
    sign = 1.0 if side == "left" else -1.0  # medial is +lateral (to the right) for the left knee
    ctx.used[key] = [f"{lat[1]} moved medially by half the knee width ({shown})"]
    return lat[0] + sign * 0.5 * width * lateral


def _ankle(ctx: _Context, mset: MarkerSet | None, side: str) -> tuple[np.ndarray, str] | None:
    """Ankle centre: the file's, else mid-malleoli, else the lateral malleolus marker."""
    given = _role(ctx, mset, "ajc", side)
    if given is not None:
        return given[0], f"ankle joint centre ({given[1]})"
    lat = _role(ctx, mset, "ankle_lat", side)
    med = _role(ctx, mset, "ankle_med", side)
    if lat is not None and med is not None:
        ctx.method.setdefault("medial_midpoints", {})[f"{side[0]}_ankle"] = f"{lat[1]}+{med[1]}"
        return 0.5 * (lat[0] + med[0]), f"ankle centre ({lat[1]}+{med[1]})"
    found = lat or med
    if found is None:
        return None
    return found[0], f"ankle marker ({found[1]})"


def _central(
    ctx: _Context, mset: MarkerSet | None, kp: str, roles: Sequence[str]
) -> np.ndarray | None:
    """A trunk keypoint: the joint-centre role, else the mean of the marker roles present."""
    found = [r for r in (_role(ctx, mset, role, None) for role in roles[:1]) if r is not None]
    if not found:
        found = [r for r in (_role(ctx, mset, role, None) for role in roles[1:]) if r is not None]
    if not found:
        return None
    ctx.used[kp] = ["+".join(f[1] for f in found)]
    return np.mean(np.stack([f[0] for f in found]), axis=0)


def _feet(ctx: _Context, mset: MarkerSet | None, side: str, kp_out: dict[str, np.ndarray]) -> None:
    """Ankle joint centre, heel (calcaneus) and toe of one foot.

    The ankle is the file's joint centre, else the malleoli's midpoint, else the ankle marker
    (:func:`_ankle`). The heel is the heel marker; without one, a virtual heel from the ankle
    marker and the toe (:func:`virtual_heel`), which stands for the calcaneus; a joint-only file
    (BVH) gets no heel, and the gait engine takes the ankle as the foot's rear point.
    """
    pre = side[0] + "_"
    heel = _role(ctx, mset, "heel", side)
    ankle = _ankle(ctx, mset, side)
    if ankle is not None:
        kp_out[pre + "ankle"] = ankle[0]
        ctx.used[pre + "ankle"] = [ankle[1]]
    if heel is not None:
        kp_out[pre + "heel"] = heel[0]
        ctx.used[pre + "heel"] = [heel[1]]
        ctx.method.setdefault("heel_source", {})[side] = f"heel marker ({heel[1]})"
    toe = _role(ctx, mset, "toe", side)
    if toe is None:
        mts = [m for m in (_role(ctx, mset, r, side) for r in ("mt1", "mt5")) if m is not None]
        if mts:
            toe = (np.mean(np.stack([m[0] for m in mts]), axis=0), "+".join(m[1] for m in mts))
    if heel is None and ankle is not None:
        if toe is not None and not ankle[1].startswith("ankle joint"):
            what = f"virtual heel from the {ankle[1]} and the toe ({toe[1]})"
            kp_out[pre + "heel"] = virtual_heel(ankle[0], toe[0], vertical_axis=ctx.vertical)
            ctx.used[pre + "heel"] = [f"{what}: no heel marker"]
        else:
            what = f"{ankle[1]}, the foot's rear point (no heel)"
        ctx.method.setdefault("heel_source", {})[side] = what
        ctx.method.setdefault("heel_fallback", {})[side] = what
    if toe is None and ankle is not None:
        # a BVH foot without a toe joint: its End Site is the tip of the foot
        end = ctx.raw_names.get(_end_site_of(ctx, mset, side) or "")
        if end is not None:
            ctx.labels_used.add(normalise_label(end))
            toe = (ctx.points[normalise_label(end)], end)
    if toe is not None:
        kp_out[pre + "toe"] = toe[0]
        ctx.used[pre + "toe"] = [toe[1]]


#: The heel-landing fraction (:class:`gaitlab.gait.events.EventOptions`) for virtual heels.
VIRTUAL_HEEL_LANDING_FRACTION = 0.7
#: The heel relative to the ankle marker, in ankle-to-toe distances: along that line, and
#: perpendicular to it in its vertical plane (median over ten feet, module notes).
_VIRTUAL_HEEL_FRACTION = (-0.275, -0.24)


def virtual_heel(ankle: np.ndarray, toe: np.ndarray, /, *, vertical_axis: int = 2) -> np.ndarray:
    """A heel point from the ankle and toe markers, for a foot without a heel marker.

    The heel lies 0.275 ankle-to-toe distances behind the ankle marker along the ankle → toe
    line and 0.24 below it, in the plane of that line and the lab vertical (so it pitches with
    the foot; the distance is the trial's median, the foot being rigid): the median offsets of
    the heel markers of ten feet of five real trials with heel, ankle and toe markers
    (docs/metrics-validation.md), so a child's foot gets a child's heel.
    """
    foot_m = float(np.nanmedian(np.linalg.norm(toe - ankle, axis=1)))
    d = _unit(toe - ankle)
    up = np.zeros(3)
    up[vertical_axis] = 1.0
    u = _unit(up - (d @ up)[:, None] * d)
    back, down = _VIRTUAL_HEEL_FRACTION
    return ankle + foot_m * (back * d + down * u)


def _end_site_of(ctx: _Context, mset: MarkerSet | None, side: str) -> str | None:
    """The normalised label of the End Site of the set's ankle joint, when the file has one."""
    for alt in mset.roles.get("ajc", ()) if mset is not None else ():
        key = normalise_label(expand_label(alt[0], side)) + "end"
        if key in ctx.points:
            return key
    return None


def build_keypoints(
    points: Mapping[str, np.ndarray],
    mset: MarkerSet | None,
    /,
    *,
    processing: Mapping[str, float] | None = None,
    vertical_axis: int = 2,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Gaitlab keypoints from a file's points by a recognised marker set.

    Parameters
    ----------
    points : mapping of str to ndarray, shape (n_frames, 3)
        The file's tracked points by raw label, m, lab frame.
    mset : MarkerSet or None
        From :func:`recognise`; ``None`` builds nothing (a user mapping must give everything).
    processing : mapping, optional
        Subject parameters (``PROCESSING`` group: knee / ankle widths, leg lengths; mm).
    vertical_axis : int
        The lab's vertical axis (0, 1, 2), for the pelvis gap filling.

    Returns
    -------
    keypoints : dict of str to ndarray, shape (n_frames, 3)
        Those that could be built, by keypoint name.
    info : dict
        ``sources`` (keypoint → what it was built from), ``hip_centre_method``,
        ``pelvis_width_m``, ``heel_source`` and ``heel_fallback`` (side → the point used),
        ``medial_midpoints`` (``l_knee`` … → the lateral and medial markers whose midpoint the
        keypoint is), ``warnings``.
    """
    n = next(iter(points.values())).shape[0] if points else 0
    norm = {normalise_label(k): k for k in points}
    ctx = _Context(
        points={normalise_label(k): np.asarray(v, dtype=np.float64) for k, v in points.items()},
        raw_names=norm,
        processing=processing or {},
        vertical=vertical_axis,
        n_frames=n,
    )
    out: dict[str, np.ndarray] = {}
    hips = _hips(ctx, mset)
    for side in skeleton.SIDES:
        if side in hips:
            out[f"{side[0]}_hip"] = hips[side]
    centre = _role(ctx, mset, "pelvis_centre", None)
    if centre is not None:
        out["pelvis"] = centre[0]
        ctx.used["pelvis"] = [centre[1]]
    elif "l_hip" in out and "r_hip" in out:
        out["pelvis"] = 0.5 * (out["l_hip"] + out["r_hip"])
        ctx.used["pelvis"] = ["midpoint of the hip centres"]
    for side in skeleton.SIDES:
        knee = _knee(ctx, mset, side, hips.get("lateral"))
        if knee is not None:
            out[f"{side[0]}_knee"] = knee
        _feet(ctx, mset, side, out)
        for part in ("shoulder", "elbow", "wrist"):
            found = _role(ctx, mset, part, side)
            if found is not None:
                out[f"{side[0]}_{part}"] = found[0]
                ctx.used[f"{side[0]}_{part}"] = [found[1]]
    neck = _central(ctx, mset, "neck", ("neck_jc", "c7", "clav"))
    if neck is not None:
        out["neck"] = neck
    spine = _central(ctx, mset, "mid_spine", ("spine_jc", "t10", "strn"))
    if spine is not None:
        out["mid_spine"] = spine
    info: dict[str, Any] = {
        "hip_centre_method": None,
        "pelvis_width_m": None,
        **ctx.method,
        "sources": dict(ctx.used),
        "labels_used": ctx.labels_used,
        "warnings": ctx.warnings,
    }
    return out, info


def vertical_axis(points: Mapping[str, np.ndarray], /) -> int:
    """The lab's vertical axis: the one along which the points spread the most over a frame.

    A walking person is taller than wide or deep, so the median per-frame extent of the points
    is largest along the vertical; the progression is excluded by taking extents per frame.
    """
    stack = np.stack([np.asarray(v, dtype=np.float64) for v in points.values()], axis=1)
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            extent = np.nanmax(stack, axis=1) - np.nanmin(stack, axis=1)
            med = np.nanmedian(extent, axis=0)
    if not np.isfinite(med).all():
        return 2
    return int(np.argmax(med))


#: The roles a keypoint is built from, in the order :func:`build_keypoints` tries them.
_KEYPOINT_ROLES: dict[str, tuple[tuple[str, ...], ...]] = {
    "hip": (("hjc",), ("asis", "psis"), ("asis", "sacrum")),
    "knee": (("kjc",), ("knee_lat",)),
    "heel": (("heel",),),
    "ankle": (("ajc",), ("ankle_lat",), ("ankle_med",)),
    "toe": (("toe",), ("mt1",), ("mt5",)),
}


def _needs(mset: MarkerSet, keypoint: str) -> str:
    """The labels a keypoint needs in a set, e.g. ``LASI, RASI and LPSI+RPSI or SACR``."""
    part = "hip" if keypoint == "pelvis" else keypoint.split("_", 1)[-1]
    side = "right" if keypoint.startswith("r_") else "left"
    sides = tuple(skeleton.SIDES) if part == "hip" else (side,)
    options = []
    for roles in _KEYPOINT_ROLES.get(part, ()):
        names = []
        for role in roles:
            alts = mset.roles.get(role, ())
            if not alts:
                break
            for s in sides if role in SIDED_ROLES else (None,):
                names.append("+".join(expand_label(t, s) for t in alts[0]))
        else:
            options.append(" and ".join(names))
    return " or ".join(options) or "a mapping"


def missing_core_message(
    source: str,
    missing: Sequence[str],
    labels: Sequence[str],
    mset: MarkerSet | None,
    mapping: Mapping[str, Sequence[Sequence[str]]] | None = None,
) -> MotionFileError:
    """The one-line refusal for a file whose keypoints cannot all be built.

    A keypoint the user's mapping names is said to need the mapping's markers (the file lacks
    them), not the recognised set's.
    """
    shown = ", ".join(sorted(labels)[:40]) + (" …" if len(labels) > 40 else "")
    what = f"recognised as {mset.label}" if mset is not None else "no known marker set"
    needs = []
    rear = {ankle: heel for heel, ankle in REAR_FOOT_KEYPOINTS.values()}
    for k in missing:
        if k in rear and mset is not None and not (mapping and k in mapping):
            heel = rear[k]
            needs.append(f"{heel} or {k} (needs {_needs(mset, heel)} or {_needs(mset, k)})")
        elif mapping and k in mapping:
            groups = " or ".join("+".join(g) for g in mapping[k])
            needs.append(f"{k} (the mapping's {groups}: not in the file)")
        else:
            needs.append(f"{k} (needs {_needs(mset, k)})" if mset is not None else k)
    sep = "; " if any("(" in n for n in needs) else ", "
    return MotionFileError(
        f"{source}: cannot map the markers onto gaitlab's keypoints ({what}): missing "
        f"{sep.join(needs)} (found markers: {shown or 'none'}); "
        "give a mapping with "
        '--markers FILE (TOML or JSON: keypoint = "MARKER" or "mid(A, B)")'
    )


def _apply_mapping(
    kps: dict[str, np.ndarray],
    used: dict[str, list[str]],
    points: Mapping[str, np.ndarray],
    mapping: Mapping[str, Sequence[Sequence[str]]],
    warnings: list[str],
    used_labels: set[str],
) -> None:
    """Overrides from a user's mapping, keypoint by keypoint (first alternative present wins)."""
    norm = {normalise_label(k): k for k in points}
    for key, alternatives in mapping.items():
        value: np.ndarray | None = None
        names: list[str] = []
        absent: list[str] = []
        for group in alternatives:
            labels = [norm.get(normalise_label(m)) for m in group]
            if any(lab is None for lab in labels):
                absent += [m for m, lab in zip(group, labels, strict=True) if lab is None]
                continue
            mean = np.mean(np.stack([points[lab] for lab in labels if lab]), axis=0)
            if value is None:
                value = mean.copy()
            else:
                fill = np.isnan(value).any(axis=1) & ~np.isnan(mean).any(axis=1)
                if not fill.any():
                    continue
                value[fill] = mean[fill]
            names.append("+".join(lab for lab in labels if lab))
            used_labels.update(normalise_label(lab) for lab in labels if lab)
        if value is None:
            kps.pop(key, None)
            used.pop(key, None)
            warnings.append(
                f"the mapping's {key} names markers the file lacks ({', '.join(absent)})"
            )
            continue
        kps[key] = value
        used[key] = names


def map_points(
    points: Mapping[str, np.ndarray],
    /,
    *,
    n_frames: int,
    source: str,
    mapping: Mapping[str, Sequence[Sequence[str]]] | None = None,
    processing: Mapping[str, float] | None = None,
    bvh: bool = False,
) -> tuple[np.ndarray, dict[str, Any]]:
    """A file's points → the 19 keypoints: recognise the set, build, apply the user's mapping.

    Parameters
    ----------
    points : mapping of str to ndarray, shape (n_frames, 3)
        Every point of the file by raw label, m, lab frame; all-NaN points count as absent.
    n_frames : int
        Number of frames (for a file without points).
    source : str
        The file, for messages.
    mapping : mapping, optional
        A user's mapping (:func:`gaitlab.mocap.mapping.parse_mapping`), applied last.
    processing : mapping, optional
        Subject parameters (mm), as :func:`build_keypoints`.
    bvh : bool
        Recognise BVH joint namings instead of marker sets.

    Returns
    -------
    keypoints_m : ndarray, shape (n_frames, 19, 3)
        In :data:`gaitlab.skeleton.KEYPOINTS` order; NaN where absent.
    info : dict
        :func:`build_keypoints`'s, plus ``marker_set`` (label or None), ``marker_set_key``,
        ``marker_set_family``, ``missing`` (keypoints left NaN), ``unused_markers``.

    Raises
    ------
    MotionFileError
        A keypoint of :data:`CORE_KEYPOINTS` cannot be built: one line naming what is missing,
        the markers found and the ``--markers`` option.
    """
    tracked = {k: v for k, v in points.items() if not np.isnan(v).all()}
    mset = recognise(list(tracked), bvh=bvh)
    vertical = vertical_axis(tracked) if tracked and not bvh else 2
    kps, info = build_keypoints(tracked, mset, processing=processing, vertical_axis=vertical)
    if mapping:
        _apply_mapping(
            kps, info["sources"], tracked, mapping, info["warnings"], info["labels_used"]
        )
        for key in mapping:
            info.get("medial_midpoints", {}).pop(key, None)
        for side in skeleton.SIDES:
            if f"{side[0]}_heel" in mapping:
                info.get("heel_fallback", {}).pop(side, None)
                info.setdefault("heel_source", {})[side] = (
                    f"the mapping ({', '.join(info['sources'].get(f'{side[0]}_heel', []))})"
                )
    missing = [k for k in skeleton.KEYPOINTS if k not in kps]
    core_missing = [k for k in CORE_KEYPOINTS if k in missing]
    core_missing += [
        pair[1] for pair in REAR_FOOT_KEYPOINTS.values() if all(k in missing for k in pair)
    ]
    if core_missing:
        raise missing_core_message(source, core_missing, list(tracked), mset, mapping)
    kp = np.full((n_frames, skeleton.N_KEYPOINTS, 3), np.nan)
    for name, value in kps.items():
        kp[:, skeleton.KEYPOINT_INDEX[name]] = value
    used_labels = info.pop("labels_used")
    info.update(
        marker_set=mset.label if mset else ("user mapping" if mapping else None),
        marker_set_key=mset.key if mset else None,
        marker_set_family=mset.family if mset else None,
        missing=missing,
        unused_markers=sorted(k for k in tracked if normalise_label(k) not in used_labels),
    )
    if info.get("heel_fallback"):
        for side, what in info["heel_fallback"].items():
            made = (
                f"the {side} heel keypoint (and its heel strikes) come from the {what}"
                if str(what).startswith("virtual heel")
                else f"its heel strikes come from the {what}"
            )
            info["warnings"].append(
                f"no heel marker on the {side}: {made}; accuracy of this fallback: "
                "docs/metrics-validation.md"
            )
    if missing:
        info["warnings"].append(
            f"{Path(source).name}: no tracked markers for keypoints {', '.join(missing)}; "
            "their columns are NaN"
        )
    return kp, info
