"""The confidence below which a keypoint is dropped: one policy, resolved once, drawn as used.

A 2D keypoint whose confidence is below its threshold gets no 3D position (a lost keypoint is
a gap, never a guess). The thresholds are, in this order:

1. the user's one threshold for every keypoint (``--conf-threshold``);
2. the 2D model's contract, one per keypoint (``conf_threshold_per_keypoint``, fitted on
   held-out data by :mod:`gaitlab.train.calibrate`), where it has them;
3. the contract's one ``conf_threshold``;
4. :data:`DEFAULT_CONF_THRESHOLD`.

:class:`ConfidenceThresholds` holds the result; the estimator applies it, ``run.json`` records
it (:meth:`~ConfidenceThresholds.record`) and every picture of a session — the overlay strip,
the video — reads it back from there (:meth:`~ConfidenceThresholds.from_run`), so what is drawn
is what the numbers rest on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from gaitlab import skeleton
from gaitlab.errors import InputError, ModelError

__all__ = ["DEFAULT_CONF_THRESHOLD", "SOURCES", "ConfidenceThresholds"]

DEFAULT_CONF_THRESHOLD: Final[float] = 0.01
"""Confidence below which a keypoint is a gap when neither the user nor the model gives one.

The 2D-Stage's confidence is the peak of a keypoint's heatmap; a self-occluded keypoint (a heel
behind its shin) still gets a useful 3D estimate from the lifter at peaks of 0.05–0.2, so only
keypoints the model essentially did not find (the wrists on the handles, out of both views) are
dropped. The shipped contracts give their own, per keypoint."""

SOURCES: Final[tuple[str, ...]] = (
    "user", "contract per keypoint", "contract", "default", "unrecorded"
)
"""Where the thresholds came from (the module's order; ``unrecorded``: a session record that
gives none, drawn with every keypoint shown)."""


def _in_unit_interval(value: float, what: str, /, *, model: Path | None = None) -> float:
    if not (math.isfinite(value) and 0.0 <= value <= 1.0):
        if model is None:
            raise InputError(f"conf_threshold must be in [0, 1], got {value!r}")
        raise ModelError(f"model {model}: {what} {value!r} is outside [0, 1]")
    return float(value)


@dataclass(frozen=True)
class ConfidenceThresholds:
    """Each pose keypoint's confidence threshold and where the thresholds came from.

    Attributes
    ----------
    per_keypoint : tuple of float
        One per keypoint of :data:`gaitlab.skeleton.POSE_KEYPOINTS`, in that order.
    source : str
        One of :data:`SOURCES`.
    """

    per_keypoint: tuple[float, ...]
    source: str

    def __post_init__(self) -> None:
        if len(self.per_keypoint) != skeleton.N_POSE_KEYPOINTS:
            raise ValueError(f"{len(self.per_keypoint)} thresholds for "
                             f"{skeleton.N_POSE_KEYPOINTS} keypoints")
        if self.source not in SOURCES:
            raise ValueError(f"unknown threshold source {self.source!r}")

    @classmethod
    def uniform(cls, value: float, source: str, /) -> ConfidenceThresholds:
        """One threshold for every keypoint."""
        return cls((float(value),) * skeleton.N_POSE_KEYPOINTS, source)

    @classmethod
    def resolve(
        cls, user: float | None, contract: Mapping[str, str], /, *, model: Path | None = None
    ) -> ConfidenceThresholds:
        """The policy of the module, applied.

        The user's, else the contract's per keypoint, else the contract's one, else
        :data:`DEFAULT_CONF_THRESHOLD`.

        Parameters
        ----------
        user : float or None
            ``--conf-threshold``.
        contract : mapping
            The 2D model's contract metadata (``conf_threshold_per_keypoint``: 17 numbers in
            keypoint order, comma-separated; ``conf_threshold``).
        model : Path, optional
            The model file, for messages.

        Raises
        ------
        InputError
            The user's threshold outside [0, 1].
        ModelError
            The contract's thresholds not numbers, not 17, or outside [0, 1].
        """
        if user is not None:
            return cls.uniform(_in_unit_interval(float(user), "conf_threshold"), "user")
        text = contract.get("conf_threshold_per_keypoint")
        if text is not None:
            try:
                values = [float(v) for v in str(text).split(",")]
            except ValueError as err:
                raise ModelError(f"model {model}: conf_threshold_per_keypoint is not numbers") \
                    from err
            if len(values) != skeleton.N_POSE_KEYPOINTS:
                raise ModelError(
                    f"model {model}: conf_threshold_per_keypoint must be "
                    f"{skeleton.N_POSE_KEYPOINTS} numbers in keypoint order, got {len(values)}"
                )
            checked = [_in_unit_interval(v, "conf_threshold_per_keypoint", model=model)
                       for v in values]
            return cls(tuple(checked), "contract per keypoint")
        one = contract.get("conf_threshold")
        if one is not None:
            try:
                value = float(one)
            except ValueError as err:
                raise ModelError(f"model {model}: conf_threshold {one!r} is not a number") \
                    from err
            return cls.uniform(_in_unit_interval(value, "conf_threshold", model=model),
                               "contract")
        return cls.uniform(DEFAULT_CONF_THRESHOLD, "default")

    @property
    def array(self) -> np.ndarray:
        """The thresholds, shape (17,)."""
        return np.asarray(self.per_keypoint, dtype=np.float64)

    def for_all_keypoints(self) -> np.ndarray:
        """Shape (19,): the pose keypoints' thresholds, and the largest for the heels.

        The models give no heel; it is never drawn as found.
        """
        out = np.full(skeleton.N_KEYPOINTS, max(self.per_keypoint))
        out[: skeleton.N_POSE_KEYPOINTS] = self.array
        return out

    @property
    def single(self) -> float | None:
        """The one threshold when every keypoint has the same, else None."""
        first = self.per_keypoint[0]
        return first if all(v == first for v in self.per_keypoint) else None

    def text(self, decimal: str = ".", /) -> str:
        """``0.05``, or the per-keypoint range ``0.0014–0.129`` (``decimal``: the separator)."""
        one = self.single
        if one is not None:
            return f"{one:g}".replace(".", decimal)
        lo, hi = (f"{v:.3g}".replace(".", decimal) for v in (min(self.per_keypoint),
                                                              max(self.per_keypoint)))
        return f"{lo}–{hi}"

    def record(self) -> dict[str, Any]:
        """``run.json``'s fields.

        ``conf_threshold`` (the one threshold, else the largest), ``conf_threshold_per_keypoint``
        (name → value; null for one threshold) and ``conf_threshold_source``.
        """
        return {
            "conf_threshold": self.single if self.single is not None else max(self.per_keypoint),
            "conf_threshold_per_keypoint": (
                None if self.single is not None
                else dict(zip(skeleton.POSE_KEYPOINTS, self.per_keypoint, strict=True))
            ),
            "conf_threshold_source": self.source,
        }

    @classmethod
    def from_run(cls, run: Mapping[str, Any], /, *, source: str = "run.json") -> \
            ConfidenceThresholds:
        """The thresholds a session was analysed with, from its ``run.json``.

        A record without any (written before thresholds were recorded) gives 0 for every
        keypoint, source ``unrecorded``: everything found is drawn.

        Raises
        ------
        InputError
            When a recorded threshold is not a number (naming ``source``).
        """
        per = run.get("conf_threshold_per_keypoint")
        origin = run.get("conf_threshold_source")
        if isinstance(per, Mapping):
            names = skeleton.POSE_KEYPOINTS
            if not all(k in per for k in names) and all(
                k in per for k in skeleton.LEGACY_POSE_KEYPOINTS
            ):  # a record written before the ankle had its own name
                names = skeleton.LEGACY_POSE_KEYPOINTS
            missing = [k for k in names if k not in per]
            if missing:
                raise InputError(f"{source}: conf_threshold_per_keypoint lacks {missing[0]}")
            try:
                values = tuple(float(per[k]) for k in names)
            except (TypeError, ValueError):
                raise InputError(f"{source}: conf_threshold_per_keypoint holds a value that is "
                                 "not a number") from None
            return cls(values, origin if origin in SOURCES else "contract per keypoint")
        one = run.get("conf_threshold")
        if one is None:
            return cls.uniform(0.0, "unrecorded")
        if isinstance(one, bool) or not isinstance(one, int | float) or not math.isfinite(one):
            raise InputError(f"{source}: conf_threshold must be a number, got {one!r}")
        return cls.uniform(float(one), origin if origin in SOURCES else "user")
