"""Temporal filters for keypoint trajectories.

The paper's causal One-Euro filter (:class:`OneEuroFilter`, :func:`one_euro`) and, for offline
use, a zero-phase Butterworth low-pass with gap handling (:func:`lowpass`,
:func:`interpolate_gaps`).
"""

from gaitlab.filters.lowpass import interpolate_gaps, lowpass
from gaitlab.filters.one_euro import OneEuroFilter, one_euro

__all__ = ["OneEuroFilter", "interpolate_gaps", "lowpass", "one_euro"]
