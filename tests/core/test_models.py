"""The correction models (issue 11) against hand-computed values and independent methods."""

import math

import numpy as np
import pytest

from roughsense.app.evaluate import hindsight_affine_error
from roughsense.config import Config
from roughsense.core.models.footprint import footprint_layers, footprint_offsets
from roughsense.core.models.kriging import Variogram, fit_variogram, krige
from roughsense.core.models.rlsn import RlsN
from roughsense.core.models.selfcheck import SelfCheck
from roughsense.core.rls import Rls


def test_footprint_offsets_by_hand():
    # heading 0, Leo Rover: wheels at (+-0.15, +-0.18) m; samples shifted by -0.125, 0, +0.125 m
    off = footprint_offsets(0.0, 0.30, 0.36, 0.25)
    assert off.shape == (12, 2)
    front_left = {tuple(o) for o in off[9:12]}  # sx = +0.15, sy = +0.18
    # x: 0.025 -> cell 0, 0.15 -> 1, 0.275 -> 1; y: 0.18 -> 1
    assert sorted(tuple(o) for o in off[9:12]) == [(0, 1), (1, 1), (1, 1)]
    assert front_left == {(0, 1), (1, 1)}
    # turning by 90 degrees swaps the roles of x and y
    off90 = footprint_offsets(math.pi / 2, 0.30, 0.36, 0.25)
    assert sorted(map(tuple, off90)) == sorted((-dy, dx) for dx, dy in off)


def test_footprint_layers_equal_a_brute_force_loop():
    rng = np.random.default_rng(3)
    v = rng.uniform(0, 1, (15, 17)).astype(np.float32)
    v[rng.uniform(size=v.shape) < 0.2] = np.nan
    off = footprint_offsets(0.7, 0.30, 0.36, 0.25)
    mean, mx = footprint_layers(v, off, slice(2, 13), slice(1, 16))
    for r in range(2, 13):
        for c in range(1, 16):
            vals = [v[r + dy, c + dx] for dx, dy in off if 0 <= r + dy < 15 and 0 <= c + dx < 17]
            vals = [x for x in vals if np.isfinite(x)]
            got_m, got_x = mean[r - 2, c - 1], mx[r - 2, c - 1]
            if not np.isfinite(v[r, c]) or not vals:
                assert np.isnan(got_m) and np.isnan(got_x)
            else:
                assert got_m == pytest.approx(np.mean(vals), rel=1e-6)
                assert got_x == pytest.approx(max(vals), rel=1e-6)


def test_one_regressor_rlsn_is_the_papers_rls():
    cfg = Config().replace(rls={"gate_patience": 0}).rls
    rng = np.random.default_rng(0)
    a, b = Rls(cfg), RlsN(1, cfg, (0.0, 5.0), robust="none")
    for _ in range(300):
        x = rng.uniform(0, 0.4)
        y = 0.8 * x + 0.2 + rng.normal(0, 0.05)
        a.update(x, y)
        b.update([x], y)
    assert b.theta[0] == pytest.approx(a.alpha, rel=1e-9)
    assert b.theta[1] == pytest.approx(a.beta, rel=1e-9)
    np.testing.assert_allclose(b.P, a.P, rtol=1e-8)


def test_rlsn_recovers_three_coefficients():
    cfg = Config().replace(rls={"forgetting": 1.0}).rls
    rng = np.random.default_rng(1)
    m = RlsN(2, cfg, (-5, 5), forgetting=1.0, robust="huber")
    X = rng.uniform(0, 1, (800, 2))
    y = 0.5 * X[:, 0] - 0.3 * X[:, 1] + 0.1 + rng.normal(0, 0.02, 800)
    for xi, yi in zip(X, y, strict=True):
        m.update(xi, yi)
    np.testing.assert_allclose(m.theta, [0.5, -0.3, 0.1], atol=0.01)


def test_kriging_interpolates_and_decays_to_the_global_model():
    vg = Variogram(nugget=1e-8, sill=0.04, length=1.0)
    obs = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.5]])
    r = np.array([0.2, -0.1, 0.05])
    mean, var = krige(obs, obs, r, vg)
    np.testing.assert_allclose(mean, r, atol=1e-6)  # exact at the observations (no nugget)
    np.testing.assert_allclose(var, 0.0, atol=1e-6)
    far_m, far_v = krige(np.array([[50.0, 50.0]]), obs, r, vg)
    assert abs(far_m[0]) < 1e-12 and far_v[0] == pytest.approx(0.04)
    # one observation: the simple-kriging mean is r * rho(d), by hand
    m1, v1 = krige(np.array([[0.5, 0.0]]), obs[:1], r[:1], Variogram(0.0, 0.04, 1.0))
    rho = math.exp(-0.5)
    assert m1[0] == pytest.approx(0.2 * rho, rel=1e-6)
    assert v1[0] == pytest.approx(0.04 * (1 - rho**2), rel=1e-6)


def test_variogram_recovers_the_length_scale_of_a_simulated_field():
    """Exponential field, length 1.5 m, sill 0.05, nugget 0.01: the median fit over five
    realisations (one realisation of a field this size scatters by tens of percent)."""
    lengths, totals = [], []
    for seed in range(5):
        rng = np.random.default_rng(seed)
        xy = rng.uniform(0, 12, (300, 2))
        d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        C = 0.05 * np.exp(-d / 1.5) + 0.01 * np.eye(len(xy))
        r = np.linalg.cholesky(C) @ rng.normal(size=len(xy))
        vg = fit_variogram(xy, r, max_lag=6.0, bin_width=0.25, length0=1.0)
        lengths.append(vg.length)
        totals.append(vg.sill + vg.nugget)
    assert 1.0 < np.median(lengths) < 2.3
    assert np.median(totals) == pytest.approx(0.06, rel=0.35)


def test_selfcheck_starts_from_vpc_and_moves_to_the_better_model():
    sc = SelfCheck(2, [1.0], discount=0.98, min_scored=10, blend=False, rate=20.0)
    assert sc.weights()[0].tolist() == [1.0, 0.0]  # V_pc alone before any evidence
    for i in range(30):
        bands = np.zeros(3, np.int64)
        err = np.array([[0.30, 0.10]] * 3)
        sc.score(bands, err, np.ones((3, 2)))
        if i == 8:  # 9 scoring observations (27 predictions) < min_scored = 10: still V_pc
            assert sc.weights()[0].tolist() == [1.0, 0.0]
    assert sc.weights()[0].tolist() == [0.0, 1.0]
    assert sc.weights()[1].tolist() == [1.0, 0.0]  # the far band saw nothing
    assert sc.mean_error()[0] == pytest.approx([0.30, 0.10])
    n_obs = sum(0.98**k for k in range(30))
    assert sc.N[0] == pytest.approx(n_obs)
    # Hedge on the evidence: log(w1 / w0) = log(prior1 / prior0) + rate * sum_k discount^k *
    # (0.30 - 0.10), one term per scoring observation (not per prediction)
    sc = SelfCheck(2, [1.0], discount=0.98, min_scored=10, blend=True, rate=0.5, prior_pc=0.8)
    for _ in range(30):
        sc.score(np.zeros(3, np.int64), np.array([[0.30, 0.10]] * 3), np.ones((3, 2)))
    w = sc.weights()[0]
    assert w.sum() == pytest.approx(1.0)
    assert w[1] / w[0] == pytest.approx(0.2 / 0.8 * math.exp(0.5 * n_obs * 0.2), rel=1e-9)


def test_fixed_share_brings_vpc_back_soon_after_the_terrain_changes():
    """Model 1 leads for 40 observations (error 0.1 vs 0.3), then the terrain changes (0.4 vs
    0.1). Plain Hedge (no discount) needs as many observations to undo the advantage as it took to
    build (40 * 0.2 / 0.3 ~ 27); fixed share keeps V_pc's log-weight within log(1 / (share *
    prior_pc)) of the leader, so V_pc is back after a few: the step where w0 > w1 again, by hand."""

    def back_after(share):
        sc = SelfCheck(2, [1.0], discount=1.0, min_scored=0, blend=True, rate=4.0, prior_pc=0.5, share=share)
        for _ in range(40):
            sc.score(np.zeros(2, np.int64), np.array([[0.3, 0.1]] * 2), np.ones((2, 2)))
        for k in range(1, 100):
            sc.score(np.zeros(2, np.int64), np.array([[0.1, 0.4]] * 2), np.ones((2, 2)))
            w = sc.weights()[0]
            if w[0] > w[1]:
                return k
        return None

    assert back_after(0.0) == 27  # 4 * (0.3 k) > 4 * 0.2 * 40 = 32  ->  k > 26.7
    # by hand: with share 0.05 the leader's weight is at most 1 - 0.025, so log(w1 / w0) <=
    # log(0.975 / 0.025) = 3.66 before the change; each observation then moves it by -1.2 and
    # the share pulls it further towards 0: back within ceil(3.66 / 1.2) = 4 observations
    k = back_after(0.05)
    assert k is not None and k <= 4
    w = 0.975
    lr = math.log(w / (1 - w))
    n = 0
    while lr >= 0:  # the exact recursion, by hand
        n += 1
        a = 1.0 / (1.0 + math.exp(-(lr - 1.2)))  # Hedge step on the two-model mix
        a = 0.95 * a + 0.05 * 0.5  # the share
        lr = math.log(a / (1 - a))
    assert k == n


def test_hindsight_affine_error_is_zero_for_an_affine_relation():
    p = np.linspace(0, 0.3, 50)
    assert hindsight_affine_error(p, 2 * p + 0.1) == pytest.approx(0.0, abs=1e-12)
    assert hindsight_affine_error(p, np.full(50, 0.4)) == pytest.approx(0.0, abs=1e-12)


def test_selfcheck_interval_calibration_is_the_68th_percentile_of_standardised_errors():
    """calibration() is the square of a percentile of |e| / sigma per band and model: the
    68.27th raised by split conformal's finite-sample factor (1 + 1/N), N the (discounted)
    observations that scored the band; ± sqrt(cal) sigma then holds at least 68 % of the scored
    errors, whatever their distribution."""
    rng = np.random.default_rng(3)
    sc = SelfCheck(2, [1.0], discount=0.98, min_scored=10, blend=True, rate=4.0)
    assert sc.calibration().tolist() == [[1.0, 1.0], [1.0, 1.0]]  # nothing scored yet
    z_all = []
    for _ in range(20):
        e = np.c_[rng.exponential(0.2, 5), np.where(rng.uniform(size=5) < 0.3, 0.9, 0.05)]  # bimodal
        sigma = np.c_[np.full(5, 0.1), np.full(5, 0.2)]
        sc.score(np.zeros(5, np.int64), e, (e / sigma) ** 2)
        z_all.append(e / sigma)
    z = np.concatenate(z_all)  # 100 < the 500 kept: all of them
    N = (1 - 0.98**20) / (1 - 0.98)  # 16.6 discounted observations
    f = 1 + 1 / N
    cal = sc.calibration()
    np.testing.assert_allclose(np.sqrt(cal[0]), np.percentile(z, 68.27 * f, axis=0), rtol=1e-12)
    assert cal[1].tolist() == [1.0, 1.0]  # band 1 never scored
    # the 95 % half-width has its own percentile (not 1.96 x the 68 % one)
    cal95 = sc.calibration95()
    np.testing.assert_allclose(np.sqrt(cal95[0]), np.percentile(z, min(95.0 * f, 100.0), axis=0), rtol=1e-12)
    assert cal95[1].tolist() == [1.96**2, 1.96**2]
    assert np.sqrt(cal95[0, 0]) > 1.96 * np.sqrt(cal[0, 0])  # exponential errors: a heavy tail
    inside = (z <= np.sqrt(cal[0])).mean(axis=0)
    assert abs(inside[0] - 0.6827 * f) < 0.03  # continuous errors: the level itself
    assert inside[1] == 1.0  # bimodal (70 % at 0.05, 30 % at 0.9): the 72nd percentile is the upper mode


@pytest.mark.parametrize("n", [1, 2, 3, 10, 499, 500])
def test_partial_sort_percentile_equals_numpy(n):
    from roughsense.core.models.selfcheck import _percentile

    a = np.random.default_rng(n).exponential(size=(6, n))
    np.testing.assert_allclose(_percentile(a, 68.27), np.percentile(a, 68.27, axis=-1), rtol=1e-14, atol=0)


def test_lattice_covariance_equals_the_variogram_on_cell_centres():
    """Kriging on cell indices with the lookup table gives what the variogram gives on the
    cell centres' distances (to rounding)."""
    from roughsense.core.models.kriging import LatticeCovariance

    rng = np.random.default_rng(5)
    res = 0.25
    vg = Variogram(0.01, 0.04, 0.9)
    ti = rng.integers(-30, 30, (200, 2))
    oi = rng.integers(-80, 80, (40, 2))  # offsets beyond the first table: it grows
    cov = LatticeCovariance(vg, res)
    r = rng.normal(0, 0.2, (40, 2))
    m1, v1 = krige((ti + 0.5) * res, (oi + 0.5) * res, r, vg)
    m2, v2 = krige(ti, oi, r, vg, cov=cov)
    np.testing.assert_allclose(m2, m1, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(v2, v1, rtol=1e-9, atol=1e-12)
    assert cov.table.shape[0] >= 110  # offsets up to 109 cells


def test_vpc_interval_before_any_observation_is_the_uniform_std_then_its_own_errors():
    """Before anything is observed V_pc's predictive std is the RMS error of a prediction p of a
    score uniform on [0, 1], sqrt(1/12 + (p - 1/2)^2) (not the vacuous 1); once a band is
    calibrated, ± v_std is a percentile of V_pc's own absolute errors there (68.27 times split
    conformal's finite-sample factor 1 + 1/N), whatever the prior std was."""
    from roughsense.core.models.suite import CorrectionSuite

    suite = CorrectionSuite(Config())
    F = np.array([[0.2, 0.2, 0.2, 0.0, 0.3], [0.6, 0.6, 0.6, 0.1, 0.3]])
    P, S = suite.predict(F, np.array([[0.125, 0.125], [0.375, 0.125]]))
    np.testing.assert_allclose(S[0], [math.sqrt(1 / 12 + 0.09), math.sqrt(1 / 12 + 0.01)], rtol=1e-12)
    assert S[0][0] == pytest.approx(0.41633320, rel=1e-7)
    np.testing.assert_array_equal(P[0], F[:, 0])
    sc = suite.board
    errs = []
    for k in range(4):  # four observations, two predictions each, all in band 0
        e = np.array([0.05, 0.30]) + 0.01 * k
        err = np.tile(e[:, None], (1, len(suite.models)))
        sc.score(np.zeros(2, np.int64), err, (err / S[0][0]) ** 2)
        errs.extend(e)
    half_width = S[0][0] * math.sqrt(sc.calibration()[0, 0])
    N = 1 + 0.98 + 0.98**2 + 0.98**3  # discounted observations
    assert half_width == pytest.approx(np.percentile(errs, 68.27 * (1 + 1 / N)), rel=1e-9)


def test_adaptive_intervals_raise_the_level_after_misses_and_lower_it_after_covers():
    """Adaptive conformal inference by hand: level += rate * (miss - (1 - nominal)) per
    observation and band; the calibration then takes that percentile of |e| / sigma."""
    sc = SelfCheck(2, [1.0], discount=0.98, min_scored=10, blend=True, rate=4.0, interval_rate=0.05)
    b = np.zeros(4, np.int64)
    sc.adapt_intervals(b, np.ones(4, bool), np.ones(4, bool))  # every interval missed
    np.testing.assert_allclose(sc.level[0], [0.6827 + 0.05 * 0.6827, 0.95 + 0.05 * 0.95])
    assert sc.level[1].tolist() == [0.6827, 0.95]  # band 1 saw nothing
    sc.adapt_intervals(b, np.array([1, 0, 0, 0], bool), np.zeros(4, bool))  # 1 of 4 missed, none
    np.testing.assert_allclose(
        sc.level[0], [0.6827 + 0.05 * 0.6827 + 0.05 * (0.25 - 0.3173), 0.95 + 0.05 * 0.95 - 0.05 * 0.05]
    )
    for _ in range(200):  # misses all the time: capped below 1
        sc.adapt_intervals(b, np.ones(4, bool), np.ones(4, bool))
    assert sc.level[0].tolist() == [0.999, 0.999]
    rng = np.random.default_rng(1)
    for _ in range(5):
        e = rng.exponential(0.2, (6, 2))
        sc.score(np.zeros(6, np.int64), e, e**2)
    z = np.sort(sc._zr[0, 0, :30])
    # level 0.999 times the finite-sample factor is above 1: the largest error kept
    assert math.sqrt(sc.calibration()[0, 0]) == pytest.approx(z.max(), rel=1e-12)
    fixed = SelfCheck(2, [1.0], discount=0.98, min_scored=10, blend=True, rate=4.0, interval_rate=0.0)
    fixed.adapt_intervals(b, np.ones(4, bool), np.ones(4, bool))
    assert fixed.level[0].tolist() == [0.6827, 0.95]


def test_early_switch_lets_in_only_a_model_significantly_better_than_vpc():
    """``early_z``: before ``min_scored`` a band may publish a model whose paired error
    difference to V_pc is below zero by early_z standard errors (after early_min observations);
    a model that is better on average but not consistently stays out, and without early_z the
    band is V_pc alone until min_scored."""
    rng = np.random.default_rng(4)
    kw: dict = {"discount": 0.98, "min_scored": 20, "blend": True, "rate": 4.0, "prior_pc": 0.9}
    early = SelfCheck(3, [1.0], early_z=3.0, early_min=5, **kw)
    plain = SelfCheck(3, [1.0], **kw)
    for k in range(8):
        e_pc = 0.4 + 0.02 * rng.standard_normal(4)
        # model 1: 0.2 better every time; model 2: 0.05 better on average, +-0.3 from one to the next
        err = np.c_[e_pc, e_pc - 0.2, e_pc - 0.05 + (0.3 if k % 2 else -0.3)]
        for sc in (early, plain):
            sc.score(np.zeros(4, np.int64), err, np.ones_like(err))
        if k + 1 < 5:  # fewer than early_min observations: V_pc alone
            assert early.weights()[0].tolist() == [1.0, 0.0, 0.0]
    w = early.weights()[0]
    assert w[2] == 0.0 and w[1] > 0.5  # the consistent model took over, the erratic one did not
    assert plain.weights()[0].tolist() == [1.0, 0.0, 0.0]
    # by hand: model 1's paired difference is -0.2 exactly, its standard error 0: significant at any z
    assert early.significant(3.0)[0].tolist() == [True, True, False]
