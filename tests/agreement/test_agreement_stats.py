"""The agreement statistics against the papers' worked examples and their defining properties."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gaitlab.agreement.stats import bland_altman, cmc, icc, koo_li_band, rmse

# Shrout & Fleiss 1979, Table 2: six targets rated by four judges
SHROUT_FLEISS = np.array(
    [[9, 2, 5, 8], [6, 1, 3, 2], [8, 4, 6, 8], [7, 1, 2, 6], [10, 5, 6, 9], [6, 2, 4, 7]],
    dtype=float,
)


def test_icc_reproduces_shrout_and_fleiss_table_4() -> None:
    r = icc(SHROUT_FLEISS)
    assert (r.n, r.k) == (6, 4)
    # the paper's ICC(2,1) = .29 and ICC(3,1) = .71, and its 95 % intervals (Table 4)
    assert r.icc2_1 == pytest.approx(0.2898, abs=5e-4)
    assert r.icc3_1 == pytest.approx(0.7148, abs=5e-4)
    assert (r.icc2_1_ci_low, r.icc2_1_ci_high) == pytest.approx((0.019, 0.761), abs=1e-3)
    assert (r.icc3_1_ci_low, r.icc3_1_ci_high) == pytest.approx((0.342, 0.946), abs=1e-3)


def test_icc_absolute_agreement_falls_with_a_constant_offset_consistency_does_not() -> None:
    rng = np.random.default_rng(1)
    truth = rng.normal(60, 8, 40)
    a, b = truth + rng.normal(0, 1, 40), truth + rng.normal(0, 1, 40)
    plain, shifted = icc(np.c_[a, b]), icc(np.c_[a + 10, b])
    assert plain.icc2_1 > 0.95
    assert shifted.icc3_1 == pytest.approx(plain.icc3_1, abs=1e-12)
    assert shifted.icc2_1 < plain.icc2_1 - 0.3
    for r in (plain, shifted):
        assert r.icc2_1_ci_low < r.icc2_1 < r.icc2_1_ci_high
        assert r.icc3_1_ci_low < r.icc3_1 < r.icc3_1_ci_high


def test_icc_leaves_out_incomplete_rows_and_needs_two_targets() -> None:
    r = icc([[1.0, 1.1], [np.nan, 2.0], [3.0, 2.9], [4.0, 4.2]])
    assert r.n == 3
    assert math.isnan(icc([[1.0, 2.0]]).icc2_1)
    with pytest.raises(ValueError, match="targets × raters"):
        icc([1.0, 2.0])


def test_bland_altman_figures_by_their_definitions() -> None:
    a = np.array([10.2, 11.9, 9.8, 12.5, 10.9, 11.1])
    b = np.array([10.0, 12.0, 9.5, 12.0, 11.0, 10.5])
    d = a - b
    r = bland_altman(a, b)
    assert r.n == 6
    assert r.bias == pytest.approx(d.mean())
    assert r.sd == pytest.approx(d.std(ddof=1))
    assert (r.loa_low, r.loa_high) == pytest.approx((d.mean() - 1.96 * d.std(ddof=1),
                                                     d.mean() + 1.96 * d.std(ddof=1)), rel=1e-3)
    t = 2.570581835636314  # t(0.975, 5)
    assert r.bias_ci_high - r.bias == pytest.approx(t * d.std(ddof=1) / math.sqrt(6))
    assert r.loa_ci_half_width == pytest.approx(
        t * d.std(ddof=1) * math.sqrt(1 / 6 + 1.959964**2 / 10), rel=1e-6)
    assert r.mae == pytest.approx(np.abs(d).mean())
    assert r.percent_error == pytest.approx(100 * np.abs(d).mean() / np.abs(b).mean())


def test_proportional_bias_is_found_when_the_error_grows_with_the_value() -> None:
    rng = np.random.default_rng(4)
    b = rng.uniform(20, 60, 60)
    assert bland_altman(1.2 * b + rng.normal(0, 0.5, 60), b).proportional_bias
    flat = bland_altman(b + 2 + rng.normal(0, 0.5, 60), b)
    assert not flat.proportional_bias
    assert flat.slope_ci_low < 0 < flat.slope_ci_high


def test_bland_altman_with_too_few_pairs_is_nan_not_an_error() -> None:
    one = bland_altman([1.0, np.nan], [0.5, 2.0])
    assert one.n == 1 and one.bias == pytest.approx(0.5) and math.isnan(one.sd)
    assert bland_altman([], []).n == 0


def test_cmc_is_one_for_identical_curves_and_falls_with_offset_and_shape() -> None:
    x = np.linspace(0, 2 * np.pi, 101)
    curve = 30 * np.sin(x) + 20
    assert cmc(np.vstack([curve, curve])) == pytest.approx(1.0)
    near = cmc(np.vstack([curve, curve + 2]))
    far = cmc(np.vstack([curve, curve + 8]))
    assert 1.0 > near > far > 0
    # curves that differ more than they vary: not a real number
    assert math.isnan(cmc(np.vstack([np.full(101, 0.0) + 0.1 * np.sin(x), np.full(101, 10.0)])))
    assert rmse(curve, curve + 2) == pytest.approx(2.0)


def test_koo_and_li_bands() -> None:
    assert [koo_li_band(v) for v in (0.3, 0.5, 0.8, 0.95)] == [
        "poor", "moderate", "good", "excellent"]
    assert koo_li_band(math.nan) is None


def test_the_bias_interval_covers_the_true_bias_95_times_in_100() -> None:
    rng = np.random.default_rng(11)
    hits = 0
    for _ in range(2000):
        b = rng.normal(50, 5, 25)
        r = bland_altman(b + 1.5 + rng.normal(0, 2, 25), b)
        hits += r.bias_ci_low < 1.5 < r.bias_ci_high
    assert 0.935 < hits / 2000 < 0.965


def test_repeated_pairs_per_subject_widen_the_bias_interval_to_its_true_coverage() -> None:
    """Cycles nested in walks: a per-walk bias makes the cycles' differences correlated. The
    nested limits keep their 95 % coverage of the bias where the naive ones lose it."""
    from gaitlab.agreement.stats import bland_altman_repeated

    rng = np.random.default_rng(5)
    hits_nested = hits_naive = 0
    for _ in range(400):
        walk_bias = rng.normal(0, 2.0, 12)  # 12 walks, 15 cycles each
        subjects = np.repeat(np.arange(12), 15)
        b = rng.normal(50, 5, subjects.size)
        a = b + 1.0 + walk_bias[subjects] + rng.normal(0, 1.0, subjects.size)
        nested, naive = bland_altman_repeated(a, b, subjects), bland_altman(a, b)
        hits_nested += nested.bias_ci_low < 1.0 < nested.bias_ci_high
        hits_naive += naive.bias_ci_low < 1.0 < naive.bias_ci_high
        assert nested.sd == pytest.approx(math.sqrt(4 + 1), rel=0.6)
    assert 0.9 < hits_nested / 400 < 0.99
    assert hits_naive / 400 < 0.7


def test_one_pair_per_subject_is_the_plain_bland_altman() -> None:
    from gaitlab.agreement.stats import bland_altman_repeated

    rng = np.random.default_rng(2)
    b = rng.normal(10, 2, 20)
    a = b + rng.normal(0.3, 0.5, 20)
    assert bland_altman_repeated(a, b, np.arange(20)) == bland_altman(a, b)
    assert bland_altman_repeated(a, b, np.zeros(20)) == bland_altman(a, b)
