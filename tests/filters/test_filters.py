"""Temporal filters: known answers on synthetic signals, with stated tolerances."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.signal import butter, sosfreqz

from gaitlab.errors import InputError
from gaitlab.filters import OneEuroFilter, interpolate_gaps, lowpass, one_euro
from gaitlab.skeleton import keypoints_to_table

FS = 30.0


def fit(t: np.ndarray, x: np.ndarray, f_hz: float) -> tuple[float, float]:
    """Amplitude and phase (rad) of the f_hz component by least squares."""
    a = np.column_stack([np.sin(2 * np.pi * f_hz * t), np.cos(2 * np.pi * f_hz * t)])
    (s, c), *_ = np.linalg.lstsq(a, x, rcond=None)
    return math.hypot(s, c), math.atan2(c, s)


def expected_gain(f_hz: float, cutoff_hz: float = 6.0, order: int = 4) -> float:
    sos = butter(order, cutoff_hz, fs=FS, output="sos")
    _, h = sosfreqz(sos, worN=[f_hz], fs=FS)
    return float(np.abs(h[0]) ** 2)  # forward-backward: magnitude squared


@pytest.mark.parametrize("f_hz", [1.0, 4.0, 6.0, 9.0, 12.0])
def test_lowpass_attenuation_and_zero_phase(f_hz: float) -> None:
    t = np.arange(0, 20, 1 / FS)
    x = np.sin(2 * np.pi * f_hz * t + 0.3)
    y = lowpass(x, time_s=t, cutoff_hz=6.0)
    core = slice(60, -60)  # away from the ends
    amp, phase = fit(t[core], y[core], f_hz)
    assert amp == pytest.approx(expected_gain(f_hz), abs=0.01)
    if f_hz == 6.0:
        assert amp == pytest.approx(0.5, abs=0.01)  # −3 dB per pass
    if amp > 0.05:
        assert phase == pytest.approx(fit(t[core], x[core], f_hz)[1], abs=math.radians(0.5))


def test_lowpass_gaps_short_filled_long_kept() -> None:
    t = np.arange(0, 10, 1 / FS)
    truth = np.sin(2 * np.pi * 0.8 * t)
    rng = np.random.default_rng(0)
    x = truth + rng.normal(0, 0.01, t.size)  # 1 cm of jitter
    x[100:103] = np.nan  # 0.1 s: filled
    x[200:215] = np.nan  # 0.5 s: kept
    y = lowpass(x, time_s=t, cutoff_hz=4.0, max_gap_s=0.2)
    assert np.isnan(y[200:215]).all()
    assert np.isfinite(y[:200]).all() and np.isfinite(y[215:]).all()
    ok = np.ones(t.size, bool)
    ok[:15] = ok[-15:] = ok[185:230] = False  # the ends of each run
    assert np.max(np.abs(y[ok] - truth[ok])) < 0.025  # ≈ 4σ of the filtered noise
    assert np.max(np.abs(y[100:103] - truth[100:103])) < 0.03  # filled from noisy neighbours
    assert np.std(y[ok] - truth[ok]) < 0.7 * 0.01  # the jitter is reduced


def test_lowpass_white_noise_known_reduction() -> None:
    """White noise through the forward-backward filter keeps sqrt(mean |H|⁴) of its std."""
    t = np.arange(0, 300, 1 / FS)
    noise = np.random.default_rng(5).normal(0, 0.01, t.size)
    y = lowpass(noise, time_s=t, cutoff_hz=4.0)
    _, h = sosfreqz(butter(4, 4.0, fs=FS, output="sos"), worN=4096, fs=FS)
    want = 0.01 * np.sqrt(np.mean(np.abs(h) ** 4))  # 0.49 σ
    assert np.std(y[30:-30]) == pytest.approx(want, rel=0.05)


def test_lowpass_non_uniform_timestamps() -> None:
    """Jittered stamps and dropped frames: resampling keeps the in-band signal in time."""
    rng = np.random.default_rng(1)
    t = np.arange(0, 12, 1 / FS) + rng.uniform(-0.004, 0.004, int(12 * FS))
    t = np.delete(t, [50, 51, 200])  # dropped frames
    truth = np.sin(2 * np.pi * 1.0 * t)
    x = truth + 0.05 * np.sin(2 * np.pi * 11 * t)
    y = lowpass(x, time_s=t, cutoff_hz=5.0)
    core = slice(15, -15)
    err = np.abs(y - truth)[core]
    assert np.percentile(err, 95) < 0.005
    near_drop = np.zeros(t.size, bool)
    near_drop[[*range(44, 56), *range(193, 205)]] = True
    assert np.max(err[~near_drop[core]]) < 0.01
    assert np.max(lowpass(truth, time_s=t, cutoff_hz=5.0)[core] - truth[core]) < 1e-3
    # Treating the samples as uniform distorts the response around the dropped frames.
    y_uniform = lowpass(x, time_s=np.arange(t.size) / FS, cutoff_hz=5.0)
    assert np.max(np.abs(y_uniform[core] - truth[core])) > 2 * np.max(err)


def test_lowpass_table_keeps_time_and_conf() -> None:
    t = np.arange(0, 4, 1 / FS)
    kp = np.zeros((t.size, 19, 3))
    kp[:, :, 0] = np.sin(2 * np.pi * t)[:, None] + 0.2 * np.sin(2 * np.pi * 13 * t)[:, None]
    kp[10:14, 3, :] = np.nan
    table = keypoints_to_table(t, kp)
    out = lowpass(table, cutoff_hz=6.0)
    assert isinstance(out, pd.DataFrame)
    assert list(out.columns) == list(table.columns)
    np.testing.assert_array_equal(out["time_s"], table["time_s"])
    np.testing.assert_array_equal(out["r_shoulder_conf"], table["r_shoulder_conf"])
    assert np.isfinite(out["r_shoulder_x"]).all()  # a 0.13 s gap is filled
    assert np.isnan(table["r_shoulder_x"][10:14]).all()  # the input is untouched


def test_interpolate_gaps_exact() -> None:
    t = np.arange(10) / 10.0
    x = np.array([np.nan, 1, 2, np.nan, np.nan, 5, np.nan, np.nan, np.nan, np.nan])
    y = interpolate_gaps(x, time_s=t, max_gap_s=0.2)
    np.testing.assert_allclose(y[:6], [np.nan, 1, 2, 3, 4, 5], rtol=1e-12)
    assert np.isnan(y[6:]).all()  # the end is never extrapolated
    np.testing.assert_array_equal(
        interpolate_gaps(x, time_s=t, method="linear")[:6], [np.nan, 1, 2, 3, 4, 5]
    )
    q = np.array([0.0, 1, 4, np.nan, 16, 25])  # a parabola: the cubic spline is exact
    assert interpolate_gaps(q, time_s=np.arange(6.0) / 10)[3] == pytest.approx(9.0)
    z = interpolate_gaps(x, time_s=t, max_gap_s=0.1)
    assert np.isnan(z[3:5]).all()  # 0.2 s without a sample > 0.1 s
    xs = np.stack([x, 2 * x], axis=1)
    np.testing.assert_array_equal(interpolate_gaps(xs, time_s=t)[3], [3, 6])


def test_filter_bad_input() -> None:
    t = np.arange(30) / FS
    with pytest.raises(InputError, match="Nyquist"):
        lowpass(np.zeros(30), time_s=t, cutoff_hz=16.0)
    with pytest.raises(InputError, match="order"):
        lowpass(np.zeros(30), time_s=t, order=0)
    with pytest.raises(InputError, match="needs time_s"):
        lowpass(np.zeros(30))
    with pytest.raises(InputError, match="increase strictly"):
        one_euro(np.zeros(3), time_s=np.array([0.0, 0.1, 0.1]))
    with pytest.raises(InputError, match="min_cutoff_hz"):
        OneEuroFilter(min_cutoff_hz=0)
    f = OneEuroFilter()
    f.update(0.0, np.zeros((17, 3)))
    with pytest.raises(InputError, match="sample shape"):
        f.update(0.1, np.zeros((16, 3)))
    with pytest.raises(InputError, match="time_s must increase"):
        f.update(0.0, np.zeros((17, 3)))


# --- One-Euro -----------------------------------------------------------------------------


def test_one_euro_ramp_lag_is_exact_with_non_uniform_dt() -> None:
    """For a ramp x = v t, the steady lag is v τ(f_c), τ = 1/(2π f_c), whatever the Δt."""
    rng = np.random.default_rng(2)
    t = np.cumsum(rng.uniform(0.02, 0.05, 400))
    v = 0.8  # m/s
    x = v * t
    for beta in (0.0, 0.15, 1.0):
        y = one_euro(x, time_s=t, beta=beta, min_cutoff_hz=1.5)
        fc = 1.5 + beta * v
        lag = x[-50:] - y[-50:]
        np.testing.assert_allclose(lag, v / (2 * np.pi * fc), rtol=1e-6)


def test_one_euro_beta0_is_a_first_order_low_pass() -> None:
    t = np.arange(0, 20, 1 / FS)
    for f_hz in (0.5, 1.5, 5.0):
        x = np.sin(2 * np.pi * f_hz * t)
        y = one_euro(x, time_s=t, beta=0.0, min_cutoff_hz=1.5)
        w = 2 * np.pi * 1.5 / FS
        a = w / (1 + w)
        gain = abs(a / (1 - (1 - a) * np.exp(-2j * np.pi * f_hz / FS)))
        assert fit(t[60:], y[60:], f_hz)[0] == pytest.approx(gain, rel=0.01)


def test_one_euro_jitter_reduction_at_rest() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0, 60, 1 / FS)
    sigma = 0.01  # m
    x = 0.5 + rng.normal(0, sigma, (t.size, 17, 3))
    y = one_euro(x, time_s=t)  # the paper's parameters
    w = 2 * np.pi * 1.5 / FS
    a = w / (1 + w)
    want = sigma * math.sqrt(a / (2 - a))  # white noise through the rest-cutoff EMA
    assert float(np.std(y[30:])) == pytest.approx(want, rel=0.1)
    assert y.shape == x.shape


def test_one_euro_nan_aware_and_restart() -> None:
    t = np.arange(0, 4, 1 / FS)
    base = np.stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * t)], axis=1)
    x = base.copy()
    x[30:33, 1] = np.nan  # 0.1 s: state kept
    x[60:90, 0] = np.nan  # 1 s: restart
    y = one_euro(x, time_s=t)
    ref1 = one_euro(base[:, 1], time_s=t)
    assert np.isnan(y[30:33, 1]).all() and np.isnan(y[60:90, 0]).all()
    # Column 0 before the gap is unaffected by column 1's gap.
    np.testing.assert_array_equal(y[:60, 0], one_euro(base[:60, 0], time_s=t[:60]))
    # After a short gap the filter carries on from its state (close to the unbroken output).
    assert np.max(np.abs(y[40:, 1] - ref1[40:])) < 0.05
    # After the long gap it restarts at the first new sample.
    assert y[90, 0] == x[90, 0]
    np.testing.assert_allclose(y[90:, 0], one_euro(x[90:, 0], time_s=t[90:]))


def test_one_euro_streaming_equals_batch() -> None:
    rng = np.random.default_rng(4)
    t = np.arange(0, 2, 1 / FS)
    x = rng.normal(size=(t.size, 17, 3))
    f = OneEuroFilter(beta=0.5)
    streamed = np.stack([f.update(ti, xi) for ti, xi in zip(t, x, strict=True)])
    np.testing.assert_array_equal(streamed, one_euro(x, time_s=t, beta=0.5))
    f.reset()
    np.testing.assert_array_equal(f.update(5.0, x[0]), x[0])


def test_lowpass_does_not_filter_across_a_break_in_time() -> None:
    """Two recordings 1 s apart at different levels: each is filtered on its own."""
    t = np.concatenate([np.arange(0, 3, 1 / FS), 4 + np.arange(0, 3, 1 / FS)])
    x = np.where(t < 3.5, 0.0, 1.0)
    y = lowpass(x, time_s=t, cutoff_hz=6.0)
    np.testing.assert_allclose(y, x, atol=1e-9)  # no ringing from the other level
    # The same samples taken as one uniform recording ring at the step.
    z = lowpass(x, time_s=np.arange(t.size) / FS, cutoff_hz=6.0)
    assert np.max(np.abs(z - x)) > 0.05
