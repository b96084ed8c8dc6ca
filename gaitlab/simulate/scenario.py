"""The parameters of a simulated walker session, validated in one place.

A :class:`Scenario` is everything the simulator needs to generate a session: the subject, the
walk, the impairments, the cameras' timing defects and the seed. It is stored verbatim in the
ground truth (``scenario.json``) so a session can be regenerated bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.errors import InputError

PATHS: tuple[str, ...] = ("straight", "left", "right")
"""Walked paths of the Smart Walker protocol: straight, cornering left, cornering right."""

IMPAIRMENTS: dict[str, str] = {
    "stiff_knee": (
        "reduced knee flexion in swing of the impaired side (1 = about 60 % less peak swing "
        "flexion)"
    ),
    "forward_lean": "extra forward trunk lean (1 = 20° more)",
    "lateral_lean": "lateral trunk lean towards the impaired side (1 = 10°)",
    "shuffling": "short, shuffling steps with low foot clearance (1 = about half the step length)",
    "asymmetry": (
        "hemiparetic asymmetry: the impaired side has shorter stance and step (1 = strong)"
    ),
    "wide_base": "wider step width (1 = +15 cm)",
}
"""Impairments a physiotherapist would recognise, each with a magnitude in [0, 1]."""

SIDED_IMPAIRMENTS: tuple[str, ...] = ("stiff_knee", "lateral_lean", "asymmetry")
"""The impairments of one side, ``impaired_side``; the others are both sides'."""

SIDES = ("left", "right")
_RNG_STREAM_DISTANCE = 404


def _check_range(name: str, value: float, low: float, high: float, unit: str = "") -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and low <= value <= high):
        raise InputError(f"{name} must be between {low} and {high}{unit}, got {value!r}")


@dataclass(frozen=True)
class Scenario:
    """One simulated session.

    Attributes
    ----------
    seed : int
        Seed of every random choice (body, clothing, scene, variability, sensor noise).
    subject_seed : int or None
        Seed of the subject's own choices (the mass when none is given, clothing, walking
        style: trunk lean, crouch, sway, toe-out, base width), apart from the visit's (scene,
        mounting, timing, step-to-step variability, sensor noise), which stay ``seed``'s. The
        visits of one simulated patient share it, so a history finds only the changes the
        scenarios make (speed, impairments); ``None``: ``seed`` draws them too, as before.
    duration_s : float
        Length of the recording, s.
    speed_m_s : float
        Mean walking speed, m/s (the protocol's speeds are 0.3, 0.5, 0.7).
    height_m : float
        Subject's standing height, m.
    mass_kg : float or None
        Body mass, kg; ``None`` picks one from the seed (BMI 19–30).
    body_width : float
        Scale of body widths and girths relative to the anthropometric average.
    path : str
        ``straight``, ``left`` or ``right`` (cornering).
    turn_radius_m : float
        Radius of the walker's path when cornering, m.
    impairments : dict of str to float
        Magnitudes in [0, 1] of the impairments in :data:`IMPAIRMENTS`.
    impaired_side : str
        Side of the one-sided impairments (stiff knee, asymmetry, lateral lean).
    walker_distance_m : float or None
        Mean horizontal distance from the posture camera to the subject's pelvis, m; ``None``
        draws it from the seed within the range where the subject's hands reach the handles
        (:func:`gaitlab.simulate.rig.walker_distance_range_m`); the drawn value is what the
        scenario then holds.
    distance_drift_m : float
        Amplitude of the slow drift of that distance, m.
    speed_drift : float
        Relative amplitude of the slow drift of the walking speed.
    stride_variability : float
        Coefficient of variation of stride time (healthy adults ≈ 0.02).
    fps : float
        Camera frame rate, Hz.
    stamp_jitter_ms : float
        Standard deviation of header-stamp jitter, ms.
    camera_offset_ms : float
        Constant offset of the gait camera's stamps relative to the posture camera's, ms.
    drop_rate : float
        Fraction of images dropped at random (per camera and stream).
    motion_file : str or None
        A recorded motion (C3D, TRC or BVH) to drive the body instead of the parametric
        generator.
    motion_markers : str or None
        A marker mapping file (TOML / JSON, :mod:`gaitlab.mocap.mapping`) for ``motion_file``.
    rig_variation : float
        Scale in [0, 1] of the per-session variation of the camera mounting around the ASBGo
        walker's (:data:`gaitlab.simulate.rig.RIG_VARIATION`); 0 keeps the nominal mounting.
    rig_at_edges : bool
        Put every mounting offset at the edge of its range (± ``rig_variation`` × its full
        range, the sign drawn): the rigs a held-out test should include.
    """

    seed: int = 0
    duration_s: float = 30.0
    speed_m_s: float = 0.5
    height_m: float = 1.72
    mass_kg: float | None = None
    body_width: float = 1.0
    path: str = "straight"
    turn_radius_m: float = 3.0
    impairments: dict[str, float] = field(default_factory=dict)
    impaired_side: str = "right"
    walker_distance_m: float | None = None
    distance_drift_m: float = 0.04
    speed_drift: float = 0.05
    stride_variability: float = 0.02
    fps: float = 30.0
    stamp_jitter_ms: float = 1.5
    camera_offset_ms: float = 0.0
    drop_rate: float = 0.0
    motion_file: str | None = None
    rig_variation: float = 1.0
    motion_markers: str | None = None
    rig_at_edges: bool = False
    subject_seed: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.subject_seed is not None and (
            isinstance(self.subject_seed, bool)
            or not isinstance(self.subject_seed, int)
            or self.subject_seed < 0
        ):
            raise InputError(
                f"subject_seed must be a non-negative integer, got {self.subject_seed!r}"
            )
        _check_range("duration_s", self.duration_s, 1.0, 3600.0, " s")
        _check_range("speed_m_s", self.speed_m_s, 0.1, 1.5, " m/s")
        _check_range("height_m", self.height_m, 1.45, 2.00, " m")
        if self.mass_kg is not None:
            _check_range("mass_kg", self.mass_kg, 30.0, 200.0, " kg")
        _check_range("body_width", self.body_width, 0.7, 1.4)
        if self.path not in PATHS:
            raise InputError(f"path must be one of {', '.join(PATHS)}, got {self.path!r}")
        _check_range("turn_radius_m", self.turn_radius_m, 1.0, 50.0, " m")
        for name, magnitude in self.impairments.items():
            if name not in IMPAIRMENTS:
                raise InputError(
                    f"unknown impairment {name!r} (known: {', '.join(IMPAIRMENTS)})"
                )
            _check_range(f"impairment {name}", magnitude, 0.0, 1.0)
        if self.impaired_side not in SIDES:
            raise InputError(
                f"impaired_side must be one of {', '.join(SIDES)}, got {self.impaired_side!r}"
            )
        _check_range("rig_variation", self.rig_variation, 0.0, 1.0)
        self._resolve_walker_distance()
        _check_range("distance_drift_m", self.distance_drift_m, 0.0, 0.2, " m")
        _check_range("speed_drift", self.speed_drift, 0.0, 0.3)
        _check_range("stride_variability", self.stride_variability, 0.0, 0.15)
        _check_range("fps", self.fps, 5.0, 60.0, " Hz")
        _check_range("stamp_jitter_ms", self.stamp_jitter_ms, 0.0, 10.0, " ms")
        _check_range("camera_offset_ms", self.camera_offset_ms, -100.0, 100.0, " ms")
        _check_range("drop_rate", self.drop_rate, 0.0, 0.5)
        if self.motion_file is not None and not Path(self.motion_file).is_file():
            raise InputError(f"motion file {self.motion_file} does not exist")
        if self.motion_markers is not None and self.motion_file is None:
            raise InputError("motion_markers (--markers) needs a motion_file (--motion)")

    def _resolve_walker_distance(self) -> None:
        """Draw the walker distance if left open; refuse one where the hands miss the handles."""
        from gaitlab.simulate.anthropometry import Anthropometry
        from gaitlab.simulate.rig import walker_distance_range_m

        body = Anthropometry.from_scenario(self)
        # The motion leans the trunk 10–16° forward, plus 20° per unit of forward_lean.
        near, far = walker_distance_range_m(
            height_m=body.height_m, shoulder_height_m=body.shoulder_height_m,
            trunk_m=body.trunk_m, arm_m=body.arm_m,
            lean_deg=13.0 + 20.0 * float(self.impairments.get("forward_lean", 0.0)),
        )
        if self.walker_distance_m is None:
            rng = np.random.default_rng([self.seed, _RNG_STREAM_DISTANCE])
            object.__setattr__(self, "walker_distance_m", round(float(rng.uniform(near, far)), 3))
            return
        # Recorded motions bring their own arms: only the range's outer limits apply.
        low, high = (0.3, 1.6) if self.motion_file is not None else (round(near - 0.05, 2),
                                                                    round(far + 0.03, 2))
        _check_range("walker_distance_m", self.walker_distance_m, low, high,
                     f" m (where a {self.height_m:g} m subject's hands reach the handles)")

    @property
    def distance_m(self) -> float:
        """The walker distance, m (drawn when it was left open, so never ``None``)."""
        assert self.walker_distance_m is not None  # resolved in __post_init__
        return float(self.walker_distance_m)

    def impairment(self, name: str) -> float:
        """Magnitude of an impairment (0 when absent)."""
        if name not in IMPAIRMENTS:
            raise InputError(f"unknown impairment {name!r} (known: {', '.join(IMPAIRMENTS)})")
        return float(self.impairments.get(name, 0.0))

    def subject_rng(self, stream: int, /) -> np.random.Generator:
        """The random stream ``stream`` of the subject's own choices (see ``subject_seed``)."""
        seed = self.seed if self.subject_seed is None else self.subject_seed
        return np.random.default_rng([seed, stream])

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict of every parameter."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], /) -> Scenario:
        """Build a scenario from a dict, rejecting unknown keys by name."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InputError(
                f"unknown scenario parameter {unknown[0]!r} (known: {', '.join(sorted(known))})"
            )
        return cls(**data)


def parse_impairments(specs: list[str] | None, /) -> dict[str, float]:
    """Parse CLI impairment specs ``name`` or ``name=magnitude`` (default magnitude 0.5)."""
    out: dict[str, float] = {}
    for spec in specs or []:
        name, _, value = spec.partition("=")
        name = name.strip()
        if name not in IMPAIRMENTS:
            raise InputError(
                f"unknown --impairment {name!r} (known: {', '.join(IMPAIRMENTS)}; "
                "write name or name=magnitude with magnitude in [0, 1])"
            )
        try:
            magnitude = float(value) if value else 0.5
        except ValueError as err:
            raise InputError(
                f"--impairment {name}: magnitude must be a number in [0, 1], got {value!r}"
            ) from err
        _check_range(f"--impairment {name}", magnitude, 0.0, 1.0)
        out[name] = magnitude
    return out
