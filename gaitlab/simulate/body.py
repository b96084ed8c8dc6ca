"""The simulated subject's body: simple solids around the skeleton, with clothing and skin.

The body is a set of capsules (a segment with a radius; a sphere is a capsule of zero length)
built around the pose keypoints of :mod:`gaitlab.skeleton` in the walker frame:

- limbs: one capsule per arm and leg connection (upper arm, forearm, thigh, shank), the radius
  from the subject's anthropometry; a foot capsule from heel to toe; a sphere for each hand;
- torso: two parallel capsules per trunk segment (pelvis→mid_spine, mid_spine→neck), set apart
  across the body so the trunk is wider than deep (``torso_width_m`` × ``torso_depth_m``), one
  along the spine between them, a capsule across the hips and one across the shoulders;
- neck and head: a short capsule and a sphere above the neck, along the trunk's axis.

Every capsule carries a part label (for the renderer's label buffer), an albedo (clothing or
skin colour) and a stripe period for a little fabric texture. Keypoints are joint centres, so
each lies inside the solids of its segments; :func:`keypoint_thickness_m` says how deep.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from gaitlab.errors import InputError
from gaitlab.skeleton import KEYPOINT_INDEX, N_POSE_KEYPOINTS
from gaitlab.skeleton import POSE_CONNECTIONS as CONNECTIONS

__all__ = [
    "BODY_PARTS",
    "Appearance",
    "BodyShape",
    "Capsules",
    "body_capsules",
    "draw_appearance",
    "keypoint_thickness_m",
]

BODY_PARTS: Final[tuple[str, ...]] = (
    "torso",
    "head",
    "neck",
    "upper_arm",
    "forearm",
    "hand",
    "thigh",
    "shank",
    "foot",
)
"""Body-part names; the renderer labels body pixels ``BODY_LABEL_BASE + index``."""

_K = KEYPOINT_INDEX

# Skin tones (linear-ish RGB in [0, 1]) spanning light to dark, after the spread of the
# Fitzpatrick scale; clothing colours are drawn from muted palettes typical of rehab wards.
_SKIN_TONES = np.array(
    [
        [0.93, 0.78, 0.67],
        [0.87, 0.69, 0.56],
        [0.78, 0.58, 0.44],
        [0.64, 0.45, 0.32],
        [0.49, 0.33, 0.23],
        [0.36, 0.24, 0.17],
    ]
)
_SHIRTS = np.array(
    [
        [0.80, 0.15, 0.15],
        [0.15, 0.30, 0.65],
        [0.20, 0.55, 0.30],
        [0.85, 0.85, 0.82],
        [0.25, 0.25, 0.28],
        [0.90, 0.70, 0.20],
        [0.55, 0.35, 0.60],
        [0.35, 0.60, 0.70],
    ]
)
_TROUSERS = np.array(
    [
        [0.12, 0.16, 0.30],
        [0.20, 0.20, 0.22],
        [0.45, 0.40, 0.32],
        [0.30, 0.33, 0.40],
        [0.10, 0.10, 0.10],
        [0.55, 0.55, 0.58],
    ]
)
_SHOES = np.array(
    [[0.08, 0.08, 0.08], [0.90, 0.90, 0.90], [0.35, 0.22, 0.12], [0.20, 0.25, 0.45],
     [0.30, 0.30, 0.33], [0.55, 0.15, 0.20], [0.70, 0.62, 0.50]]
)
_SOLES = np.array([[0.92, 0.92, 0.90], [0.10, 0.10, 0.10], [0.55, 0.42, 0.30]])
_SOCKS = np.array([[0.90, 0.90, 0.90], [0.10, 0.10, 0.12], [0.35, 0.35, 0.40]])
_TROUSER_EASE_M = {"fitted": 0.006, "jeans": 0.014, "tracksuit": 0.026, "wide": 0.040}
"""How much wider than the limb trousers hang (radius added to thigh and shank), per cut, m."""
_HAIR = np.array([[0.08, 0.06, 0.05], [0.30, 0.20, 0.10], [0.60, 0.45, 0.25], [0.70, 0.70, 0.70]])


@dataclass(frozen=True)
class Appearance:
    """Colours (RGB in [0, 1]) and texture of one subject's skin and clothing.

    Attributes
    ----------
    skin_rgb, hair_rgb, shirt_rgb, trousers_rgb, shoes_rgb : tuple of float
        Albedo of each material.
    shirt_stripe_m, trousers_stripe_m : float
        Period of the fabric's stripes along the limb axes, m (0 = plain fabric).
    texture_contrast : float
        Relative amplitude of the stripes.
    trousers_cut : str
        ``fitted``, ``jeans``, ``tracksuit`` or ``wide``: how loosely the trousers hang.
    sole_rgb, sock_rgb : tuple of float
        Albedo of the shoes' soles and of the socks between hem and shoe.
    """

    skin_rgb: tuple[float, float, float]
    hair_rgb: tuple[float, float, float]
    shirt_rgb: tuple[float, float, float]
    trousers_rgb: tuple[float, float, float]
    shoes_rgb: tuple[float, float, float]
    shirt_stripe_m: float
    trousers_stripe_m: float
    texture_contrast: float
    trousers_cut: str = "jeans"
    sole_rgb: tuple[float, float, float] = (0.92, 0.92, 0.90)
    sock_rgb: tuple[float, float, float] = (0.9, 0.9, 0.9)

    @property
    def trousers_ease_m(self) -> float:
        """Radius the trousers add to thigh and shank, m."""
        return _TROUSER_EASE_M[self.trousers_cut]


def _pick(rng: np.random.Generator, palette: np.ndarray, jitter: float) -> tuple[float, ...]:
    colour = palette[rng.integers(len(palette))] * (1.0 + jitter * rng.uniform(-1, 1, 3))
    return tuple(float(c) for c in np.clip(colour, 0.02, 0.98))


def draw_appearance(rng: np.random.Generator, /) -> Appearance:
    """Draw skin tone, hair and clothing colours and fabric texture from ``rng``."""
    skin = _pick(rng, _SKIN_TONES, 0.05)
    hair = _pick(rng, _HAIR, 0.1)
    shirt = _pick(rng, _SHIRTS, 0.12)
    trousers = _pick(rng, _TROUSERS, 0.12)
    shoes = _pick(rng, _SHOES, 0.1)
    return Appearance(
        skin_rgb=(skin[0], skin[1], skin[2]),
        hair_rgb=(hair[0], hair[1], hair[2]),
        shirt_rgb=(shirt[0], shirt[1], shirt[2]),
        trousers_rgb=(trousers[0], trousers[1], trousers[2]),
        shoes_rgb=(shoes[0], shoes[1], shoes[2]),
        shirt_stripe_m=float(rng.choice([0.0, 0.015, 0.03, 0.06])),
        trousers_stripe_m=float(rng.choice([0.0, 0.0, 0.008, 0.02])),
        texture_contrast=float(rng.uniform(0.04, 0.15)),
        trousers_cut=str(rng.choice(list(_TROUSER_EASE_M))),
        sole_rgb=_rgb(_pick(rng, _SOLES, 0.05)),
        sock_rgb=_rgb(_pick(rng, _SOCKS, 0.1)),
    )


def _rgb(colour: tuple[float, ...]) -> tuple[float, float, float]:
    return (colour[0], colour[1], colour[2])


@dataclass(frozen=True)
class BodyShape:
    """Radii and widths of the body's solids, metres.

    Attributes
    ----------
    limb_radius_m : dict
        Capsule radius per skeleton connection ``(proximal, distal)`` (arms, legs, feet).
    head_radius_m : float
    torso_width_m, torso_depth_m : float
        Chest width (shoulder to shoulder, outer) and front-to-back depth.
    pelvis_width_m : float
        Width across the hips (outer).
    head_offset_m : float
        Height of the head's centre above the neck keypoint along the trunk (0: 1.25 radii).
    """

    limb_radius_m: dict[tuple[str, str], float]
    head_radius_m: float
    torso_width_m: float
    torso_depth_m: float
    pelvis_width_m: float
    head_offset_m: float = 0.0

    def __post_init__(self) -> None:
        for pair in CONNECTIONS:
            r = self.limb_radius_m.get(pair)
            if r is None or not (0.0 < r < 0.3):
                raise InputError(
                    f"limb_radius_m[{pair}] must be a radius in (0, 0.3) m, got {r!r}"
                )
        for name in ("head_radius_m", "torso_width_m", "torso_depth_m", "pelvis_width_m"):
            value = getattr(self, name)
            if not (0.02 < value < 1.0):
                raise InputError(f"{name} must be in (0.02, 1.0) m, got {value!r}")

    @classmethod
    def from_anthropometry(cls, anthropometry: Any, /, *, width_scale: float = 1.0) -> BodyShape:
        """Take the radii from the motion generator's ``Anthropometry``.

        Parameters
        ----------
        anthropometry : Anthropometry
            :class:`gaitlab.simulate.anthropometry.Anthropometry`: ``limb_radius_m`` (per
            connection), ``head_radius_m``, ``torso_width_m`` (biacromial), ``torso_depth_m``,
            ``pelvis_width_m`` (between the hip-joint centres) and ``height_m``.
        width_scale : float
            Extra scale of all widths (1 when the anthropometry already holds the scenario's
            ``body_width``).

        Notes
        -----
        The chest is drawn 0.9 × biacromial breadth wide (the shoulders' capsule and the upper
        arms make up the rest); the outer hip width is the hip-centre distance plus a thigh's
        diameter; the head's centre is 0.09 × height above the neck keypoint, as the motion
        generator assumes.
        """
        s = float(width_scale)
        limb = {p: float(r) * s for p, r in anthropometry.limb_radius_m.items()}
        thigh = limb.get(("r_hip", "r_knee"), 0.07)
        return cls(
            limb_radius_m=limb,
            head_radius_m=float(anthropometry.head_radius_m),
            torso_width_m=0.9 * float(anthropometry.torso_width_m) * s,
            torso_depth_m=float(anthropometry.torso_depth_m) * s,
            pelvis_width_m=float(anthropometry.pelvis_width_m) * s + 2.0 * thigh,
            head_offset_m=0.09 * float(anthropometry.height_m),
        )

    @classmethod
    def typical(cls, *, height_m: float = 1.72, width_scale: float = 1.0) -> BodyShape:
        """Average adult proportions (for tests and examples without a motion generator)."""
        h, s = height_m / 1.72, width_scale
        radius = {
            "r_shoulder": 0.045,
            "r_elbow": 0.036,
            "r_hip": 0.070,
            "r_knee": 0.050,
            "r_ankle": 0.035,
        }
        limb: dict[tuple[str, str], float] = {}
        for a, b in CONNECTIONS:
            key = "r_" + a[2:] if a.startswith("l_") else a
            limb[(a, b)] = radius.get(key, 0.05) * h * s
        return cls(
            limb_radius_m=limb,
            head_radius_m=0.095 * h,
            torso_width_m=0.36 * h * s,
            torso_depth_m=0.22 * h * s,
            pelvis_width_m=0.33 * h * s,
        )


@dataclass(frozen=True)
class Capsules:
    """A set of capsules (segment ``a``→``b`` swept by a sphere of ``radius_m``).

    Attributes
    ----------
    a_m, b_m : ndarray, shape (m, 3)
        End points, in the frame the capsules were built in (walker, or a camera's).
    radius_m : ndarray, shape (m,)
    label : ndarray of int, shape (m,)
        Part index into :data:`BODY_PARTS` (the renderer adds its label offset).
    albedo : ndarray, shape (m, 3)
        RGB in [0, 1].
    stripe_m : ndarray, shape (m,)
        Texture stripe period along the axis, m (0 = none).
    contrast : ndarray, shape (m,)
        Stripe amplitude.
    stripe_offset_m : ndarray, shape (m,), optional
        Added to the distance along the axis before the stripes are drawn, so the stripes of
        neighbouring, parallel capsules (the trunk's) line up; zeros when not given.
    """

    a_m: np.ndarray
    b_m: np.ndarray
    radius_m: np.ndarray
    label: np.ndarray
    albedo: np.ndarray
    stripe_m: np.ndarray
    contrast: np.ndarray
    stripe_offset_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.stripe_offset_m is None:
            object.__setattr__(self, "stripe_offset_m", np.zeros(len(self.radius_m)))

    def __len__(self) -> int:
        return int(self.radius_m.shape[0])

    def transformed(self, matrix: np.ndarray, /) -> Capsules:
        """The same capsules with their end points mapped by a rigid 4×4 transform."""
        r, t = matrix[:3, :3], matrix[:3, 3]
        return Capsules(
            a_m=self.a_m @ r.T + t,
            b_m=self.b_m @ r.T + t,
            radius_m=self.radius_m,
            label=self.label,
            albedo=self.albedo,
            stripe_m=self.stripe_m,
            contrast=self.contrast,
            stripe_offset_m=self.stripe_offset_m,
        )

    @staticmethod
    def concatenate(parts: list[Capsules], /) -> Capsules:
        """Join several capsule sets."""
        return Capsules(
            *(
                np.concatenate([getattr(p, f) for p in parts])
                for f in ("a_m", "b_m", "radius_m", "label", "albedo", "stripe_m", "contrast",
                          "stripe_offset_m")
            )
        )


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else fallback


def body_capsules(
    keypoints_m: np.ndarray, shape: BodyShape, appearance: Appearance, /
) -> Capsules:
    """Build the body's capsules around one pose.

    Parameters
    ----------
    keypoints_m : ndarray, shape (19, 3) or (17, 3)
        Keypoints in the walker frame (x forward, y left, z up), metres, skeleton order (the
        pose keypoints are enough: the shoe is built around the ankle and toe).
    shape : BodyShape
    appearance : Appearance

    Returns
    -------
    Capsules
        In the walker frame.
    """
    kp = np.asarray(keypoints_m, dtype=np.float64)[:N_POSE_KEYPOINTS]
    if kp.shape != (N_POSE_KEYPOINTS, 3) or not np.isfinite(kp).all():
        raise InputError(
            f"a body pose needs {N_POSE_KEYPOINTS} finite keypoints ({N_POSE_KEYPOINTS}, 3), "
            f"got shape {np.shape(keypoints_m)}"
        )
    rows: list[tuple[np.ndarray, np.ndarray, float, int, tuple[float, ...], float]] = []
    part = {name: i for i, name in enumerate(BODY_PARTS)}
    app = appearance

    def add(a: np.ndarray, b: np.ndarray, r: float, name: str, rgb: tuple[float, ...], st: float):
        rows.append((a, b, float(r), part[name], rgb, st))

    p = {name: kp[i] for name, i in _K.items() if i < N_POSE_KEYPOINTS}
    up = _unit(p["neck"] - p["pelvis"], np.array([0.0, 0.0, 1.0]))
    # Trunk: two parallel capsules per segment, spread across the body so the trunk is as wide
    # as torso_width_m (chest) or pelvis_width_m (waist) and as deep as torso_depth_m.
    r_trunk = 0.5 * shape.torso_depth_m
    for lo, hi, across_a, across_b, width in (
        ("pelvis", "mid_spine", "r_hip", "l_hip", max(shape.pelvis_width_m * 0.95, 2.2 * r_trunk)),
        ("mid_spine", "neck", "r_shoulder", "l_shoulder", max(shape.torso_width_m, 2.2 * r_trunk)),
    ):
        axis = _unit(p[hi] - p[lo], up)
        lateral = p[across_b] - p[across_a]
        lateral = _unit(lateral - axis * float(lateral @ axis), np.array([0.0, 1.0, 0.0]))
        half = 0.5 * width - r_trunk
        top = p[hi] - axis * (0.35 * r_trunk if hi == "neck" else 0.0)
        for sign in (-1.0, 1.0):
            add(p[lo] + sign * half * lateral, top + sign * half * lateral, r_trunk, "torso",
                app.shirt_rgb, app.shirt_stripe_m)
    # A third capsule along the spine fills the groove between the two columns.
    add(p["pelvis"], p["neck"] - up * (0.6 * r_trunk), r_trunk, "torso", app.shirt_rgb,
        app.shirt_stripe_m)
    # Hips and shoulders: the hip-joint centres sit inside the pelvis capsule.
    hip_axis = _unit(p["l_hip"] - p["r_hip"], np.array([0.0, 1.0, 0.0]))
    r_pelvis = 0.45 * shape.torso_depth_m
    ext = max(0.5 * shape.pelvis_width_m - r_pelvis - 0.5 * float(np.linalg.norm(
        p["l_hip"] - p["r_hip"])), 0.0)
    add(p["r_hip"] - hip_axis * ext, p["l_hip"] + hip_axis * ext, r_pelvis, "torso",
        app.trousers_rgb, 0.0)
    r_sh = 0.8 * shape.limb_radius_m[("r_shoulder", "r_elbow")]
    add(p["r_shoulder"], p["l_shoulder"], r_sh, "torso", app.shirt_rgb, app.shirt_stripe_m)
    # Neck and head along the trunk's axis.
    r_head = shape.head_radius_m
    head_centre = p["neck"] + up * (shape.head_offset_m or 1.25 * r_head)
    add(p["neck"], head_centre - up * 0.5 * r_head, 0.42 * r_head, "neck", app.skin_rgb, 0.0)
    add(head_centre, head_centre + up * 1e-5, r_head, "head", app.skin_rgb, 0.0)
    hair = head_centre + up * 0.25 * r_head
    add(hair, hair + up * 1e-5, 0.9 * r_head, "head", app.hair_rgb, 0.0)
    # Limbs.
    for side in ("r_", "l_"):
        sh, el, wr = p[side + "shoulder"], p[side + "elbow"], p[side + "wrist"]
        add(sh, el, shape.limb_radius_m[(side + "shoulder", side + "elbow")], "upper_arm",
            app.shirt_rgb, app.shirt_stripe_m)
        add(el, wr, shape.limb_radius_m[(side + "elbow", side + "wrist")], "forearm",
            app.skin_rgb, 0.0)
        hand_dir = _unit(wr - el, -up)
        r_hand = 1.15 * shape.limb_radius_m[(side + "elbow", side + "wrist")]
        add(wr + hand_dir * 0.6 * r_hand, wr + hand_dir * 1.3 * r_hand, r_hand, "hand",
            app.skin_rgb, 0.0)
        hip, knee, ankle, toe = (p[side + n] for n in ("hip", "knee", "ankle", "toe"))
        ease = app.trousers_ease_m
        add(hip, knee, shape.limb_radius_m[(side + "hip", side + "knee")] + ease, "thigh",
            app.trousers_rgb, app.trousers_stripe_m)
        _add_shank_and_shoe(add, knee, ankle, toe, up, shape.limb_radius_m[(side + "knee",
                            side + "ankle")], ease, app)

    n = len(rows)
    contrast = np.where(np.array([r[5] for r in rows]) > 0, app.texture_contrast, 0.0)
    # Stripes measured from the pelvis along each capsule's axis, so that the trunk's parallel
    # capsules show continuous stripes.
    offsets = []
    for a, b, *_ in rows:
        axis = b - a
        length = float(np.linalg.norm(axis))
        offsets.append(float((a - p["pelvis"]) @ axis) / length if length > 1e-6 else 0.0)
    return Capsules(
        a_m=np.array([r[0] for r in rows]).reshape(n, 3),
        b_m=np.array([r[1] for r in rows]).reshape(n, 3),
        radius_m=np.array([r[2] for r in rows]),
        label=np.array([r[3] for r in rows], dtype=np.int64),
        albedo=np.array([r[4] for r in rows], dtype=np.float64).reshape(n, 3),
        stripe_m=np.array([r[5] for r in rows]),
        contrast=contrast,
        stripe_offset_m=np.array(offsets),
    )


def _add_shank_and_shoe(
    add: Any, knee: np.ndarray, ankle: np.ndarray, toe: np.ndarray, up: np.ndarray,
    r_shank: float, ease: float, app: Appearance,
) -> None:
    """The trouser leg down to its hem, the sock, and a shoe shaped as a shoe.

    ``ankle`` is the shank's distal joint (:mod:`gaitlab.simulate.anthropometry`); the shoe is
    built around it: a heel counter that reaches behind and below it around the calcaneus (so
    that from the walker's front the ankle and heel are hidden behind their own shoe, as on the
    real frames), a sole along the floor, an instep rising to the ankle and a toe box ending a
    little beyond the toe keypoint.
    """
    foot_dir = _unit(toe - ankle, np.array([1.0, 0.0, 0.0]))  # toes point along the walk
    leg_dir = _unit(knee - ankle, up)
    hem = ankle + leg_dir * 0.09
    add(knee, hem, r_shank + ease, "shank", app.trousers_rgb, app.trousers_stripe_m)
    add(hem, ankle + leg_dir * 0.03, 0.75 * r_shank, "shank", app.sock_rgb, 0.0)
    length = float(np.linalg.norm(toe - ankle))
    down = -up
    sole_a = ankle - 0.05 * foot_dir + 0.05 * down
    sole_b = toe + 0.03 * foot_dir + 0.03 * down
    add(sole_a, sole_b, 0.018, "foot", app.sole_rgb, 0.0)
    add(ankle - 0.035 * foot_dir + 0.02 * down, ankle + 0.02 * foot_dir + 0.01 * down, 0.042,
        "foot", app.shoes_rgb, 0.0)
    add(ankle + 0.01 * foot_dir, ankle + 0.55 * length * foot_dir + 0.01 * down, 0.040, "foot",
        app.shoes_rgb, 0.0)
    add(ankle + 0.5 * length * foot_dir + 0.005 * down, toe + 0.015 * foot_dir + 0.012 * down,
        0.030, "foot", app.shoes_rgb, 0.0)


def keypoint_thickness_m(
    keypoints_m: np.ndarray, capsules: Capsules, /, *, margin_m: float = 0.01
) -> np.ndarray:
    """The body's thickness at each keypoint: the diameter of the thickest solid holding it, m.

    A keypoint is a joint centre inside one or more capsules. The camera sees it, rather than
    something in front of it, when the rendered depth at its pixel is within this thickness of
    the keypoint's depth: the surface of the limb itself (also when the limb is seen end-on, up
    to its diameter) but not another limb or the walker in front of it.

    Parameters
    ----------
    keypoints_m : ndarray, shape (k, 3)
        In the same frame as ``capsules``.
    capsules : Capsules
    margin_m : float
        Added tolerance (pixel discretisation, float32 depth).

    Returns
    -------
    ndarray, shape (k,)
        NaN for a keypoint inside no capsule.
    """
    kp = np.asarray(keypoints_m, dtype=np.float64)
    ab = capsules.b_m - capsules.a_m  # (m, 3)
    ab2 = np.maximum((ab * ab).sum(axis=1), 1e-12)
    ap = kp[:, None, :] - capsules.a_m[None]  # (k, m, 3)
    h = np.clip((ap * ab[None]).sum(axis=2) / ab2[None], 0.0, 1.0)
    dist = np.linalg.norm(ap - h[..., None] * ab[None], axis=2)  # (k, m)
    inside = dist < capsules.radius_m[None]
    diameter = np.where(inside, 2.0 * capsules.radius_m[None], -np.inf).max(axis=1)
    return np.where(np.isfinite(diameter), diameter + margin_m, np.nan)
