"""Body dimensions of a simulated subject from published ratios of stature.

Segment lengths and joint heights are fixed fractions of standing height ``H`` after Drillis &
Contini (1966) as tabulated by Winter (*Biomechanics and Motor Control of Human Movement*, 4th ed.,
2009, Fig. 4.1): hip (greater trochanter) height 0.530 H, knee height 0.285 H, shoulder
(acromion) height 0.818 H, upper arm 0.186 H, forearm 0.146 H, foot length 0.152 H, shoulder
width 0.259 H, hip width 0.191 H, head height 0.130 H. Girths (capsule radii, trunk width and
depth) scale with height, with ``body_width`` and with the square root of the body-mass index
relative to 22.5 kg/m².

Keypoint conventions of the simulated body (the keypoints of :mod:`gaitlab.skeleton`)
-----------------------------------------------------------------------------------------
- ``pelvis`` is the midpoint of the two hip joint centres; ``{l,r}_hip`` are the hip joint
  centres, ``pelvis_width_m`` apart (0.105 H, a typical inter-hip-joint-centre distance).
- ``{l,r}_shoulder`` are the shoulder joint centres, ``shoulder_width_m`` (0.205 H) apart:
  the biacromial breadth (0.259 H, ``torso_width_m``) less the acromion-to-joint offsets.
- ``neck`` is at shoulder (C7 / sternal notch) level, ``trunk_m`` (0.818 H − 0.530 H) from the
  pelvis; ``mid_spine`` halfway between them on the pelvis→neck line.
- ``{l,r}_ankle`` is the distal joint of the shank, ``ankle_height_m`` above the floor under
  the knee when standing, so ``shank_m`` is the knee–ankle distance (0.285 H − ankle height) and
  the leg chain is hip→knee→ankle. The ``toe`` keypoint is ``ankle_toe_m`` ahead of the ankle on
  the foot, ``toe_height_m`` above the floor when the foot is flat. ``foot_length_m`` is the
  anatomical foot length (0.152 H, back of heel to toe tip); the keypoints sit inside it, so a
  foot solid around ankle→toe of radius ≈ the ankle height covers it.
- ``{l,r}_heel`` is the calcaneus (where a heel marker sits, inside the shoe's heel counter):
  :data:`CALCANEUS_IN_FOOT` ankle-to-toe distances behind the ankle along the foot's long axis
  and below it, in the foot's sagittal plane (:func:`calcaneus_m`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from gaitlab.errors import InputError
from gaitlab.skeleton import POSE_CONNECTIONS as CONNECTIONS

if TYPE_CHECKING:
    from gaitlab.simulate.scenario import Scenario

REFERENCE_BMI: float = 22.5
"""Body-mass index (kg/m²) at which the girth factor is 1."""

BMI_RANGE: tuple[float, float] = (19.0, 30.0)
"""Range of the body-mass index drawn when a scenario leaves the mass open."""

_RNG_STREAM_MASS = 101  # independent random stream of the mass draw


@dataclass(frozen=True)
class Anthropometry:
    """Dimensions of one subject, metres (see the module notes for the keypoint conventions).

    Attributes
    ----------
    height_m, mass_kg : float
        Standing height and body mass.
    body_width : float
        Relative scale of widths and girths (1 = anthropometric average).
    hip_height_m, knee_height_m, shoulder_height_m : float
        Standing heights of the hip joint centre, the knee and the shoulder above the floor.
    ankle_height_m, toe_height_m : float
        Heights of the heel and toe keypoints above the floor when the foot is flat.
    thigh_m, shank_m : float
        Hip→knee and knee→heel distances (constant in every pose).
    ankle_toe_m : float
        Heel→toe keypoint distance.
    foot_length_m : float
        Anatomical foot length, back of the heel to the toe tip.
    trunk_m : float
        Pelvis→neck distance (the trunk line whose inclination the metrics measure).
    upper_arm_m, forearm_m : float
        Shoulder→elbow and elbow→wrist distances.
    pelvis_width_m : float
        Distance between the hip joint centres.
    shoulder_width_m : float
        Distance between the shoulder joint centres.
    limb_radius_m : dict
        Capsule radius per :data:`gaitlab.skeleton.CONNECTIONS` pair, m.
    head_radius_m : float
        Radius of a sphere standing for the head (its centre ≈ 0.09 H above the neck keypoint).
    torso_width_m : float
        Shoulder-level width of the trunk (biacromial breadth), for an ellipsoid/capsule torso.
    torso_depth_m : float
        Antero-posterior thickness of the trunk.
    """

    height_m: float
    mass_kg: float
    body_width: float
    hip_height_m: float
    knee_height_m: float
    shoulder_height_m: float
    ankle_height_m: float
    toe_height_m: float
    thigh_m: float
    shank_m: float
    ankle_toe_m: float
    foot_length_m: float
    trunk_m: float
    upper_arm_m: float
    forearm_m: float
    pelvis_width_m: float
    shoulder_width_m: float
    limb_radius_m: dict[tuple[str, str], float] = field(default_factory=dict)
    head_radius_m: float = 0.0
    torso_width_m: float = 0.0
    torso_depth_m: float = 0.0

    @property
    def bmi(self) -> float:
        """Body-mass index, kg/m²."""
        return self.mass_kg / self.height_m**2

    @property
    def leg_m(self) -> float:
        """Hip→heel distance with a straight knee."""
        return self.thigh_m + self.shank_m

    @property
    def arm_m(self) -> float:
        """Shoulder→wrist distance with a straight elbow."""
        return self.upper_arm_m + self.forearm_m

    def segment_lengths_m(self) -> dict[tuple[str, str], float]:
        """Length of every :data:`~gaitlab.skeleton.CONNECTIONS` pair, constant over a motion."""
        out: dict[tuple[str, str], float] = {}
        for a, b in CONNECTIONS:
            part = b[2:] if b[:2] in ("l_", "r_") else b
            length = {
                "mid_spine": self.trunk_m / 2,
                "neck": self.trunk_m / 2,
                "shoulder": self.shoulder_width_m / 2,
                "elbow": self.upper_arm_m,
                "wrist": self.forearm_m,
                "hip": self.pelvis_width_m / 2,
                "knee": self.thigh_m,
                "ankle": self.shank_m,
                "toe": self.ankle_toe_m,
            }[part]
            out[(a, b)] = length
        return out

    @classmethod
    def from_scenario(cls, scenario: Scenario, /) -> Anthropometry:
        """The subject of a scenario; a mass left open is drawn from the seed (BMI 19–30)."""
        mass = scenario.mass_kg
        if mass is None:
            rng = scenario.subject_rng(_RNG_STREAM_MASS)
            mass = float(rng.uniform(*BMI_RANGE)) * scenario.height_m**2
        return anthropometry(scenario.height_m, mass, scenario.body_width)


def anthropometry(height_m: float, mass_kg: float, body_width: float = 1.0) -> Anthropometry:
    """Build a subject's dimensions from height, mass and relative body width.

    Parameters
    ----------
    height_m : float
        Standing height, 1.0–2.3 m.
    mass_kg : float
        Body mass, 20–250 kg.
    body_width : float
        Relative width/girth scale, 0.5–2.

    Returns
    -------
    Anthropometry

    Raises
    ------
    InputError
        When a value is out of range.
    """
    for name, value, low, high in (
        ("height_m", height_m, 1.0, 2.3),
        ("mass_kg", mass_kg, 20.0, 250.0),
        ("body_width", body_width, 0.5, 2.0),
    ):
        if not (math.isfinite(value) and low <= value <= high):
            raise InputError(f"{name} must be between {low} and {high}, got {value!r}")
    h = float(height_m)
    bmi = mass_kg / h**2
    girth = body_width * math.sqrt(bmi / REFERENCE_BMI)
    # Skeletal widths grow less with girth than soft tissue does.
    bone_width = 1.0 + 0.35 * (girth - 1.0)
    ankle_height = 0.020 * h
    toe_height = 0.012 * h
    foot_length = 0.152 * h
    scale = h / 1.75
    radius = {
        "mid_spine": 0.110,
        "neck": 0.100,
        "shoulder": 0.050,
        "elbow": 0.045,
        "wrist": 0.035,
        "hip": 0.080,
        "knee": 0.072,
        "ankle": 0.050,
        "toe": 0.030,
    }
    limb_radius: dict[tuple[str, str], float] = {}
    for a, b in CONNECTIONS:
        part = b[2:] if b[:2] in ("l_", "r_") else b
        r = radius[part] * scale * girth
        if part == "toe":  # the foot solid must not sink below the floor
            r = min(r, 0.95 * toe_height)
        limb_radius[(a, b)] = r
    return Anthropometry(
        height_m=h,
        mass_kg=float(mass_kg),
        body_width=float(body_width),
        hip_height_m=0.530 * h,
        knee_height_m=0.285 * h,
        shoulder_height_m=0.818 * h,
        ankle_height_m=ankle_height,
        toe_height_m=toe_height,
        thigh_m=(0.530 - 0.285) * h,
        shank_m=0.285 * h - ankle_height,
        ankle_toe_m=0.80 * foot_length,
        foot_length_m=foot_length,
        trunk_m=(0.818 - 0.530) * h,
        upper_arm_m=0.186 * h,
        forearm_m=0.146 * h,
        pelvis_width_m=0.105 * h * bone_width,
        shoulder_width_m=0.205 * h * bone_width,
        limb_radius_m=limb_radius,
        head_radius_m=0.055 * h * (1.0 + 0.15 * (girth - 1.0)),
        torso_width_m=0.259 * h * (1.0 + 0.5 * (girth - 1.0)),
        torso_depth_m=0.125 * h * girth,
    )


CALCANEUS_IN_FOOT: tuple[float, float] = (0.26, 0.04)
"""The calcaneus (a heel marker's place) from the ankle, in ankle-to-toe distances: behind along
the foot's long axis, and below it towards the sole; inside the simulated shoe's heel counter
(:mod:`gaitlab.simulate.body`), also in a steeply plantarflexed foot: 5.4 cm behind and 0.8 cm
below the ankle of a 1.72 m subject."""


def calcaneus_m(ankle: np.ndarray, toe: np.ndarray, knee: np.ndarray, /) -> np.ndarray:
    """The calcaneus of each frame from the foot's ankle and toe and the knee, m.

    Parameters
    ----------
    ankle, toe, knee : ndarray, shape (n, 3)

    Returns
    -------
    ndarray, shape (n, 3)
        ``ankle − a·L·f − b·L·u``, with ``f`` the unit ankle→toe axis, ``L`` its length, ``u``
        the unit component of ankle→knee perpendicular to ``f`` (the foot's up in its sagittal
        plane) and ``(a, b)`` = :data:`CALCANEUS_IN_FOOT`; NaN where any input is.
    """
    foot = toe - ankle
    length = np.linalg.norm(foot, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        f = foot / length
        up = knee - ankle
        up = up - np.sum(up * f, axis=-1, keepdims=True) * f
        u = up / np.linalg.norm(up, axis=-1, keepdims=True)
    back, down = CALCANEUS_IN_FOOT
    return ankle - length * (back * f + down * u)
