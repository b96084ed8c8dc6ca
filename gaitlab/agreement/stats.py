"""The statistics of a concurrent-validity study: two instruments measuring the same walks.

Every function takes paired values, ``a`` the instrument under test (gaitlab) and ``b`` the
reference, and returns plain floats (NaN where a figure is not defined for the data).

* Bland–Altman agreement (Bland & Altman 1986, Lancet 327:307–310; the confidence intervals
  of the limits from Bland & Altman 1999, Stat Methods Med Res 8:135–160):
  :func:`bland_altman`; with several pairs per subject, the limits from the variance
  components of the differences (Bland & Altman 2007, J Biopharm Stat 17:571–582, the true
  value varying within a subject): :func:`bland_altman_repeated`.
* The intraclass correlation of two raters, ICC(2,1) (two-way random, absolute agreement) and
  ICC(3,1) (two-way mixed, consistency), with their 95 % confidence intervals (Shrout & Fleiss
  1979, Psychol Bull 86:420–428; the intervals of McGraw & Wong 1996, Psychol Methods
  1:30–46, cases A,1 and C,1): :func:`icc`; read with Koo & Li 2016 (J Chiropr Med 15:155–163):
  :func:`koo_li_band`.
* Waveforms: RMSE and the coefficient of multiple correlation between systems (Kadaba et al.
  1989, J Orthop Res 7:849–860, in the between-protocol form of Ferrari et al. 2010, Gait
  Posture 31:540–542): :func:`rmse`, :func:`cmc`.

The statistics are written on numpy and scipy's distributions (t, F) rather than taken from
pingouin or statsmodels: each is a few lines of a published formula, and the test suite checks
them against the papers' worked examples (tests/agreement/test_agreement_stats.py);
docs/agreement.md says which formula each figure is.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Final

import numpy as np
from scipy import stats as sps

__all__ = [
    "KOO_LI_BANDS",
    "BlandAltman",
    "Icc",
    "bland_altman",
    "bland_altman_repeated",
    "cmc",
    "icc",
    "koo_li_band",
    "rmse",
]

Z95: Final[float] = 1.959963984540054
"""The 97.5th percentile of the standard normal: the limits of agreement are bias ± Z95 · SD."""

PROPORTIONAL_BIAS_ALPHA: Final[float] = 0.05
"""A slope of the differences on the means with p below this is reported as proportional bias."""

KOO_LI_BANDS: Final[tuple[tuple[float, str], ...]] = (
    (0.5, "poor"),
    (0.75, "moderate"),
    (0.9, "good"),
    (math.inf, "excellent"),
)
"""Koo & Li 2016's reading of an ICC: below 0.5 poor, 0.5–0.75 moderate, 0.75–0.9 good, above
0.9 excellent (each band's upper bound, exclusive)."""


def _pairs(a: Any, b: Any, /) -> tuple[np.ndarray, np.ndarray]:
    """The pairs where both values are finite, as float arrays."""
    x = np.asarray(a, dtype=np.float64).ravel()
    y = np.asarray(b, dtype=np.float64).ravel()
    if x.shape != y.shape:
        raise ValueError(f"paired values differ in length: {x.size} and {y.size}")
    ok = np.isfinite(x) & np.isfinite(y)
    return x[ok], y[ok]


@dataclass(frozen=True)
class BlandAltman:
    """Agreement of paired measurements, in the measurement's unit (differences ``a − b``).

    Attributes
    ----------
    n : int
        Pairs with both values.
    bias, bias_ci_low, bias_ci_high : float
        Mean difference and its 95 % confidence interval (Student's t, n − 1 dof).
    sd : float
        SD of the differences (ddof 1).
    loa_low, loa_high : float
        95 % limits of agreement, bias ∓ 1.96 SD.
    loa_ci_half_width : float
        Half-width of each limit's 95 % confidence interval: t · SD · √(1/n + 1.96² / (2(n − 1)))
        (Bland & Altman 1999, section 2.3).
    mae : float
        Mean absolute difference.
    percent_error : float
        100 · MAE / mean |b|: the absolute difference relative to the reference's mean magnitude.
    reference_mean : float
        Mean of ``b``.
    slope, slope_ci_low, slope_ci_high, slope_p : float
        Least-squares slope of the differences on the pair means, its 95 % CI and the p-value
        of a zero slope: proportional bias when ``slope_p`` < 0.05 (Bland & Altman 1999,
        section 3.1).
    proportional_bias : bool
        ``slope_p`` < :data:`PROPORTIONAL_BIAS_ALPHA`.
    """

    n: int
    bias: float
    bias_ci_low: float
    bias_ci_high: float
    sd: float
    loa_low: float
    loa_high: float
    loa_ci_half_width: float
    mae: float
    percent_error: float
    reference_mean: float
    slope: float
    slope_ci_low: float
    slope_ci_high: float
    slope_p: float
    proportional_bias: bool

    def to_dict(self) -> dict[str, Any]:
        """The fields by name (JSON-ready apart from NaN)."""
        return asdict(self)


def _no_agreement(n: int) -> BlandAltman:
    """A result with ``n`` pairs and every figure NaN."""
    nan = math.nan
    return BlandAltman(n, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan,
                       False)


def bland_altman(a: Any, b: Any, /) -> BlandAltman:
    """Bland–Altman agreement of ``a`` (the instrument) against ``b`` (the reference).

    Pairs with a NaN on either side are left out. With one pair there is a bias but no SD; with
    fewer than three no slope.
    """
    x, y = _pairs(a, b)
    n = int(x.size)
    if n == 0:
        return _no_agreement(0)
    d = x - y
    bias = float(d.mean())
    mae = float(np.abs(d).mean())
    ref_mag = float(np.abs(y).mean())
    pct = 100.0 * mae / ref_mag if ref_mag > 0 else math.nan
    nan = math.nan
    if n < 2:
        return BlandAltman(n, bias, nan, nan, nan, nan, nan, nan, mae, pct, float(y.mean()),
                           nan, nan, nan, nan, False)
    sd = float(d.std(ddof=1))
    t = float(sps.t.ppf(0.975, n - 1))
    half = t * sd / math.sqrt(n)
    loa_half = t * sd * math.sqrt(1.0 / n + Z95**2 / (2.0 * (n - 1)))
    slope, lo, hi, p = _slope(0.5 * (x + y), d)
    return BlandAltman(
        n=n, bias=bias, bias_ci_low=bias - half, bias_ci_high=bias + half, sd=sd,
        loa_low=bias - Z95 * sd, loa_high=bias + Z95 * sd, loa_ci_half_width=loa_half,
        mae=mae, percent_error=pct, reference_mean=float(y.mean()),
        slope=slope, slope_ci_low=lo, slope_ci_high=hi, slope_p=p,
        proportional_bias=bool(math.isfinite(p) and p < PROPORTIONAL_BIAS_ALPHA),
    )


def bland_altman_repeated(a: Any, b: Any, subjects: Any, /) -> BlandAltman:
    """Bland–Altman agreement of pairs nested in subjects (several cycles of each walk).

    Parameters
    ----------
    a, b : array_like
        The instrument's and the reference's values, pair by pair.
    subjects : array_like
        Each pair's subject (any hashable labels); pairs with a NaN are left out.

    Notes
    -----
    Bland & Altman 2007, section 3 (the true value varies within a subject): a one-way analysis
    of variance of the differences d by subject (n subjects, m_i pairs each, N in all) gives
    σ²_w = MSW and σ²_b = (MSB − MSW) / ((N² − Σ m_i²) / ((n − 1) N)), 0 when negative; the
    limits are the mean difference ± 1.96 √(σ²_b + σ²_w). The bias's interval uses
    Var(d̄) = σ²_b Σ m_i² / N² + σ²_w / N with n − 1 dof. The limits' own interval has no simple
    form here and is NaN. The slope of the differences on the means is fitted over all pairs
    (its p-value ignores the nesting, so it is optimistic). With one subject this is
    :func:`bland_altman`.
    """
    x = np.asarray(a, dtype=np.float64).ravel()
    y = np.asarray(b, dtype=np.float64).ravel()
    g = np.asarray(subjects).ravel()
    ok = np.isfinite(x) & np.isfinite(y)
    x, y, g = x[ok], y[ok], g[ok]
    labels, group = np.unique(g, return_inverse=True)
    n_subjects = labels.size
    if n_subjects < 2 or n_subjects == x.size:  # one subject, or one pair each: independent
        return bland_altman(x, y)
    simple = bland_altman(x, y)
    d = x - y
    big_n = d.size
    m = np.bincount(group).astype(np.float64)
    means = np.bincount(group, weights=d) / m
    msb = float(np.sum(m * (means - d.mean()) ** 2) / (n_subjects - 1))
    msw = float(np.sum((d - means[group]) ** 2) / (big_n - n_subjects)) if big_n > n_subjects \
        else 0.0
    divisor = (big_n**2 - np.sum(m**2)) / ((n_subjects - 1) * big_n)
    var_b = max((msb - msw) / divisor, 0.0)
    sd = math.sqrt(var_b + msw)
    se_bias = math.sqrt(var_b * np.sum(m**2) / big_n**2 + msw / big_n)
    t = float(sps.t.ppf(0.975, n_subjects - 1))
    bias = float(d.mean())
    return BlandAltman(
        n=big_n, bias=bias, bias_ci_low=bias - t * se_bias, bias_ci_high=bias + t * se_bias,
        sd=sd, loa_low=bias - Z95 * sd, loa_high=bias + Z95 * sd, loa_ci_half_width=math.nan,
        mae=simple.mae, percent_error=simple.percent_error, reference_mean=simple.reference_mean,
        slope=simple.slope, slope_ci_low=simple.slope_ci_low, slope_ci_high=simple.slope_ci_high,
        slope_p=simple.slope_p, proportional_bias=simple.proportional_bias,
    )


def _slope(means: np.ndarray, diffs: np.ndarray, /) -> tuple[float, float, float, float]:
    """Slope of ``diffs`` on ``means``, its 95 % CI and p; NaN when it cannot be fitted."""
    nan = math.nan
    if means.size < 3 or np.ptp(means) == 0:
        return nan, nan, nan, nan
    fit = sps.linregress(means, diffs)
    if not math.isfinite(fit.stderr):
        return float(fit.slope), nan, nan, nan
    t = float(sps.t.ppf(0.975, means.size - 2))
    return (float(fit.slope), float(fit.slope - t * fit.stderr),
            float(fit.slope + t * fit.stderr), float(fit.pvalue))


@dataclass(frozen=True)
class Icc:
    """ICC(2,1) and ICC(3,1) of n targets each measured by k raters, with 95 % CIs.

    Attributes
    ----------
    n, k : int
        Targets (cycles or sessions) with every rater's value, and raters (here 2: gaitlab and
        the reference).
    icc2_1, icc2_1_ci_low, icc2_1_ci_high : float
        Two-way random effects, absolute agreement, single measurement (Shrout & Fleiss ICC(2,1),
        McGraw & Wong ICC(A,1)): a systematic offset between the systems lowers it.
    icc3_1, icc3_1_ci_low, icc3_1_ci_high : float
        Two-way mixed effects, consistency, single measurement (ICC(3,1), ICC(C,1)): blind to a
        constant offset.
    f_value, f_p : float
        The ANOVA's F for the targets (MSR / MSE) and its p.
    """

    n: int
    k: int
    icc2_1: float
    icc2_1_ci_low: float
    icc2_1_ci_high: float
    icc3_1: float
    icc3_1_ci_low: float
    icc3_1_ci_high: float
    f_value: float
    f_p: float

    def to_dict(self) -> dict[str, Any]:
        """The fields by name (JSON-ready apart from NaN)."""
        return asdict(self)


def icc(ratings: Any, /) -> Icc:
    """The intraclass correlations of a targets × raters table.

    Parameters
    ----------
    ratings : array_like, shape (n, k)
        One row per target, one column per rater; rows with a NaN are left out.

    Notes
    -----
    From the two-way ANOVA without replication: MSR (targets), MSC (raters) and MSE (residual),

    * ICC(2,1) = (MSR − MSE) / (MSR + (k − 1) MSE + k (MSC − MSE) / n),
    * ICC(3,1) = (MSR − MSE) / (MSR + (k − 1) MSE);

    the CI of ICC(3,1) from F = MSR / MSE with (n − 1, (n − 1)(k − 1)) dof; that of ICC(2,1) by
    McGraw & Wong's approximation, with Satterthwaite's dof v. NaN with fewer than 2 targets or
    when the targets do not vary (MSE = 0 and MSR = 0).
    """
    y = np.asarray(ratings, dtype=np.float64)
    if y.ndim != 2 or y.shape[1] < 2:
        raise ValueError(f"ratings must be targets × raters (k ≥ 2), got shape {y.shape}")
    y = y[np.isfinite(y).all(axis=1)]
    n, k = y.shape
    nan = math.nan
    if n < 2:
        return Icc(n, k, nan, nan, nan, nan, nan, nan, nan, nan)
    grand = y.mean()
    ss_rows = k * float(((y.mean(axis=1) - grand) ** 2).sum())
    ss_cols = n * float(((y.mean(axis=0) - grand) ** 2).sum())
    ss_err = float(((y - grand) ** 2).sum()) - ss_rows - ss_cols
    df_r, df_c, df_e = n - 1, k - 1, (n - 1) * (k - 1)
    msr, msc, mse = ss_rows / df_r, ss_cols / df_c, max(ss_err, 0.0) / df_e
    if msr == 0 and mse == 0:
        return Icc(n, k, nan, nan, nan, nan, nan, nan, nan, nan)
    icc2 = (msr - mse) / (msr + (k - 1) * mse + k * (msc - mse) / n)
    icc3 = (msr - mse) / (msr + (k - 1) * mse)
    if mse == 0:  # perfect agreement of the ranks: no interval can be formed
        return Icc(n, k, icc2, nan, nan, icc3, nan, nan, math.inf, 0.0)
    f = msr / mse
    f_p = float(sps.f.sf(f, df_r, df_e))
    lo3, hi3 = _icc3_interval(f, k, df_r, df_e)
    lo2, hi2 = _icc2_interval(icc2, msr, msc, mse, n, k)
    return Icc(n, k, float(icc2), lo2, hi2, float(icc3), lo3, hi3, float(f), f_p)


def _icc3_interval(f: float, k: int, df_r: int, df_e: int, /) -> tuple[float, float]:
    """95 % CI of ICC(3,1) (McGraw & Wong 1996, case C,1)."""
    f_low = f / float(sps.f.ppf(0.975, df_r, df_e))
    f_high = f * float(sps.f.ppf(0.975, df_e, df_r))
    return float((f_low - 1) / (f_low + k - 1)), float((f_high - 1) / (f_high + k - 1))


def _icc2_interval(
    icc2: float, msr: float, msc: float, mse: float, n: int, k: int, /
) -> tuple[float, float]:
    """95 % CI of ICC(2,1) (McGraw & Wong 1996, case A,1, Satterthwaite's dof)."""
    if icc2 >= 1.0:
        return math.nan, math.nan
    a = k * icc2 / (n * (1.0 - icc2))
    b = 1.0 + k * icc2 * (n - 1) / (n * (1.0 - icc2))
    num = (a * msc + b * mse) ** 2
    den = (a * msc) ** 2 / (k - 1) + (b * mse) ** 2 / ((n - 1) * (k - 1))
    if den <= 0 or not math.isfinite(num / den):
        return math.nan, math.nan
    v = num / den
    f_star = float(sps.f.ppf(0.975, n - 1, v))
    f_star2 = float(sps.f.ppf(0.975, v, n - 1))
    low = n * (msr - f_star * mse) / (f_star * (k * msc + (k * n - k - n) * mse) + n * msr)
    high = n * (f_star2 * msr - mse) / (k * msc + (k * n - k - n) * mse + n * f_star2 * msr)
    return float(low), float(high)


def koo_li_band(value: float, /) -> str | None:
    """Koo & Li 2016's word for an ICC (:data:`KOO_LI_BANDS`); None for NaN."""
    if not math.isfinite(value):
        return None
    return next(word for bound, word in KOO_LI_BANDS if value < bound)


def rmse(a: Any, b: Any, /) -> float:
    """Root-mean-square difference of the finite pairs; NaN when there is none."""
    x, y = _pairs(a, b)
    return float(np.sqrt(np.mean((x - y) ** 2))) if x.size else math.nan


def cmc(waveforms: Any, /) -> float:
    """Coefficient of multiple correlation of G waveforms sampled at the same F points.

    Parameters
    ----------
    waveforms : array_like, shape (G, F)
        One row per system (or protocol), points where any row is NaN left out.

    Returns
    -------
    float
        √(1 − [Σ (y_gf − ȳ_f)² / (F (G − 1))] / [Σ (y_gf − ȳ)² / (G F − 1)]) (Kadaba et al. 1989;
        Ferrari et al. 2010): 1 for identical curves, falling as they differ in shape, offset or
        amplitude. NaN when the ratio exceeds 1 (the curves differ more than they vary: CMC is
        not a real number, Ferrari et al. 2010), for a flat pair, or fewer than 3 points.
    """
    y = np.asarray(waveforms, dtype=np.float64)
    if y.ndim != 2 or y.shape[0] < 2:
        raise ValueError(f"waveforms must be systems × points (≥ 2 systems), got {y.shape}")
    y = y[:, np.isfinite(y).all(axis=0)]
    g, f = y.shape
    if f < 3:
        return math.nan
    within = float(((y - y.mean(axis=0)) ** 2).sum()) / (f * (g - 1))
    total = float(((y - y.mean()) ** 2).sum()) / (g * f - 1)
    if total == 0:
        return math.nan
    ratio = within / total
    return math.sqrt(1.0 - ratio) if ratio <= 1.0 else math.nan
