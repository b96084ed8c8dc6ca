"""The One-Euro filter (Casiez, Roussel & Vogel 2012), streaming and vectorised.

The filter is a first-order low-pass whose cutoff rises with the signal's speed: slow motion is
smoothed hard (little jitter), fast motion passes with little lag. For each sample ``x`` at
time ``t`` (``Δt`` since the element's previous sample)::

    α(f)   = 1 / (1 + τ/Δt),  τ = 1 / (2π f)
    ẋ      = (x − x_prev) / Δt                    (raw previous sample, as the reference code)
    ẋ̂      = α(d_cutoff) ẋ + (1 − α(d_cutoff)) ẋ̂_prev
    f_c    = min_cutoff + β |ẋ̂|
    x̂      = α(f_c) x + (1 − α(f_c)) x̂_prev

The paper's walker values are ``min_cutoff_hz = 1.5`` and ``beta = 0.15`` (Palermo et al.,
after VNect), ``d_cutoff_hz = 1.0`` (Casiez's default). ``beta`` multiplies a speed in the
signal's units per second: gaitlab filters positions in metres, so ``beta`` is in s/m.

Every element (keypoint × axis) keeps its own state and time, so a missing sample (NaN) leaves
that element's state untouched and gives NaN out; after a gap longer than ``max_gap_s`` the
element restarts from its next sample rather than gliding from a stale state.

References
----------
G. Casiez, N. Roussel, D. Vogel, "1€ filter: a simple speed-based low-pass filter for noisy
input in interactive systems", CHI 2012, doi:10.1145/2207676.2208639.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from gaitlab.errors import InputError
from gaitlab.filters._tables import as_signal, from_signal

__all__ = ["OneEuroFilter", "one_euro"]

MIN_CUTOFF_HZ = 1.5
BETA = 0.15
D_CUTOFF_HZ = 1.0
MAX_GAP_S = 0.5


def _check_positive(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{name} must be a positive number, got {value!r}")
    return v


class OneEuroFilter:
    """Streaming One-Euro filter over an array of signals (e.g. 17 keypoints × 3 axes).

    Parameters
    ----------
    min_cutoff_hz : float
        Cutoff at rest, Hz (``fc_min``).
    beta : float
        Cutoff slope, Hz per unit/s of (smoothed) speed.
    d_cutoff_hz : float
        Cutoff of the speed estimate, Hz.
    max_gap_s : float
        An element whose previous valid sample is older than this restarts, s.

    Examples
    --------
    >>> f = OneEuroFilter()
    >>> for t, kp in zip(time_s, keypoints_m):  # doctest: +SKIP
    ...     smooth = f.update(t, kp)             # kp: (17, 3), NaN where missing
    """

    def __init__(
        self,
        *,
        min_cutoff_hz: float = MIN_CUTOFF_HZ,
        beta: float = BETA,
        d_cutoff_hz: float = D_CUTOFF_HZ,
        max_gap_s: float = MAX_GAP_S,
    ) -> None:
        self.min_cutoff_hz = _check_positive("min_cutoff_hz", min_cutoff_hz)
        self.d_cutoff_hz = _check_positive("d_cutoff_hz", d_cutoff_hz)
        self.max_gap_s = _check_positive("max_gap_s", max_gap_s)
        b = float(beta)
        if not (math.isfinite(b) and b >= 0):
            raise InputError(f"beta must be ≥ 0, got {beta!r}")
        self.beta = b
        self._shape: tuple[int, ...] | None = None
        self._t_last: float | None = None

    def reset(self) -> None:
        """Forget all state (the next sample starts afresh)."""
        self._shape = None
        self._t_last = None

    def _init_state(self, shape: tuple[int, ...]) -> None:
        self._shape = shape
        self._x_raw = np.full(shape, np.nan)
        self._x_hat = np.full(shape, np.nan)
        self._dx_hat = np.zeros(shape)
        self._t = np.full(shape, np.nan)

    def update(self, time_s: float, values: np.ndarray, /) -> np.ndarray:
        """Filter one sample.

        Parameters
        ----------
        time_s : float
            Sample time, s; must increase from call to call.
        values : ndarray, shape (...)
            The sample (any fixed shape, e.g. (17, 3) in metres); NaN where missing.

        Returns
        -------
        ndarray, same shape
            Filtered values; NaN where the input is NaN.
        """
        x = np.asarray(values, dtype=np.float64)
        t = float(time_s)
        if not math.isfinite(t):
            raise InputError(f"time_s must be finite, got {time_s!r}")
        if self._shape is None:
            self._init_state(x.shape)
        elif x.shape != self._shape:
            raise InputError(
                f"sample shape {x.shape} differs from the first sample's {self._shape}"
            )
        if self._t_last is not None and t <= self._t_last:
            raise InputError(f"time_s must increase: got {t:.6f} s after {self._t_last:.6f} s")
        self._t_last = t
        valid = np.isfinite(x)
        with np.errstate(invalid="ignore"):
            dt = t - self._t
            fresh = valid & ~(dt <= self.max_gap_s)  # no previous sample, or one too old
        cont = valid & ~fresh
        out = np.full(x.shape, np.nan)

        if fresh.any():
            self._x_hat[fresh] = x[fresh]
            self._x_raw[fresh] = x[fresh]
            self._dx_hat[fresh] = 0.0
            self._t[fresh] = t
            out[fresh] = x[fresh]
        if cont.any():
            dtc = dt[cont]
            xc = x[cont]
            two_pi_dt = 2.0 * math.pi * dtc
            a_d = two_pi_dt * self.d_cutoff_hz / (1.0 + two_pi_dt * self.d_cutoff_hz)
            dx = (xc - self._x_raw[cont]) / dtc
            dx_hat = a_d * dx + (1.0 - a_d) * self._dx_hat[cont]
            cutoff = self.min_cutoff_hz + self.beta * np.abs(dx_hat)
            a = two_pi_dt * cutoff / (1.0 + two_pi_dt * cutoff)
            x_hat = a * xc + (1.0 - a) * self._x_hat[cont]
            self._x_hat[cont] = x_hat
            self._dx_hat[cont] = dx_hat
            self._x_raw[cont] = xc
            self._t[cont] = t
            out[cont] = x_hat
        return out


def one_euro(
    track: pd.DataFrame | np.ndarray,
    /,
    *,
    time_s: np.ndarray | None = None,
    min_cutoff_hz: float = MIN_CUTOFF_HZ,
    beta: float = BETA,
    d_cutoff_hz: float = D_CUTOFF_HZ,
    max_gap_s: float = MAX_GAP_S,
) -> pd.DataFrame | np.ndarray:
    """Run the One-Euro filter causally over a whole trajectory.

    Parameters
    ----------
    track : DataFrame or ndarray
        A trajectory table (``time_s`` and ``{kp}_x/_y/_z/_conf``, gaitlab.skeleton; the
        coordinates are filtered, confidences kept) or an array of shape (n_frames, ...).
    time_s : ndarray, shape (n_frames,), optional
        Sample times, s (required for an array; a table's ``time_s`` column otherwise).
    min_cutoff_hz, beta, d_cutoff_hz, max_gap_s
        See :class:`OneEuroFilter`.

    Returns
    -------
    DataFrame or ndarray
        Of the same type and shape as ``track``; NaN stays NaN.
    """
    t, signal, meta = as_signal(track, time_s=time_s, what="one_euro input")
    f = OneEuroFilter(
        min_cutoff_hz=min_cutoff_hz, beta=beta, d_cutoff_hz=d_cutoff_hz, max_gap_s=max_gap_s
    )
    out = np.empty_like(signal)
    for i in range(signal.shape[0]):
        out[i] = f.update(t[i], signal[i])
    return from_signal(out, meta)
