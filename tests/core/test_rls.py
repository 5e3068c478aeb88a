"""RLS correction: the paper's three equations and the safeguards (roughsense.core.rls)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from roughsense.config import Config, RlsConfig
from roughsense.core.rls import Rls
from roughsense.errors import ConfigError


def _spd(P: np.ndarray) -> bool:
    return bool(P[0, 1] == P[1, 0] and P[0, 0] > 0 and np.linalg.det(P) > 0 and np.all(np.isfinite(P)))


def test_one_update_matches_hand_computation():
    # P = 10 I, theta = [1, 0], lambda = 0.995, x = [0.5, 1], y = 0.3 (worked by hand with fractions):
    # P x = [5, 10]; x^T P x = 12.5; denominator = 13.495; k = [5, 10] / 13.495
    # residual = 0.3 - 0.5 = -0.2; theta = [1 - 0.2 * 0.370508, -0.2 * 0.741015]
    # P = (10 I - k (P x)^T) / 0.995
    rls = Rls(RlsConfig())
    step = rls.update(0.5, 0.3)
    assert step.accepted and not step.gated and step.reason == "updated" and step.events == ()
    assert step.residual == pytest.approx(-0.2, abs=1e-15)
    assert rls.alpha == pytest.approx(0.9258984809188588, rel=1e-13)
    assert rls.beta == pytest.approx(-0.14820303816228234, rel=1e-13)
    expected_P = np.array(
        [[8.188404043187408, -3.7236944261879983], [-3.7236944261879983, 2.602862403905411]]
    )
    np.testing.assert_allclose(rls.P, expected_P, rtol=1e-13)
    np.testing.assert_allclose(step.P, expected_P, rtol=1e-13)
    assert (step.alpha, step.beta) == (rls.alpha, rls.beta)


def test_starts_at_identity_with_p0():
    rls = Rls(RlsConfig(p0=3.0))
    assert (rls.alpha, rls.beta) == (1.0, 0.0)
    np.testing.assert_array_equal(rls.P, 3.0 * np.eye(2))
    np.testing.assert_array_equal(rls.theta, [1.0, 0.0])
    # identity map: the corrected score equals V_pc before any update
    v = np.array([0.0, 0.25, 1.0, np.nan], dtype=np.float32)
    out = rls.predict(v)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out[:3], v[:3])
    assert np.isnan(out[3])


def test_recovers_known_alpha_beta_from_noisy_data():
    rng = np.random.default_rng(0)
    v = rng.uniform(0.0, 1.0, 500)
    y = 0.6 * v + 0.1 + rng.normal(0.0, 0.02, 500)
    rls = Rls(Config().rls)
    for a, b in zip(v, y):
        rls.update(a, b)
    assert rls.alpha == pytest.approx(0.6, rel=0.03)
    assert rls.beta == pytest.approx(0.1, abs=0.005)
    assert rls.n_gated == 0
    # independent check: exponentially weighted least squares over the same data (weights lambda^(n-i))
    lam = 0.995
    w = lam ** np.arange(len(v) - 1, -1, -1)
    X = np.column_stack([v, np.ones_like(v)])
    theta_wls = np.linalg.solve(X.T @ (w[:, None] * X), X.T @ (w * y))
    # RLS = weighted LS plus the (decayed) prior P0 = 10 I around theta0 -> nearly equal
    np.testing.assert_allclose(rls.theta, theta_wls, atol=2e-3)


def test_step_change_followed_within_the_memory_of_forgetting():
    """After a step in alpha, the estimate reaches 90 % of the step after ~ln(0.1)/ln(lambda) updates.

    Derivation: with i.i.d. features, the weighted information of the last n samples is
    (1 - lambda^n) R / (1 - lambda) and that of the older ones lambda^n R / (1 - lambda), so the
    exponentially weighted LS estimate is theta_n = (1 - lambda^n) theta_new + lambda^n theta_old.
    The fraction of the step reached is 1 - lambda^n; 90 % at n90 = ln(0.1) / ln(lambda) = 459.4
    = 2.30 / (1 - lambda) approximately. Noise (0.02 on a 0.4 step) moves the first crossing by a
    few tens of updates: we accept [0.7, 1.4] x n90.
    """
    lam = 0.995
    rng = np.random.default_rng(3)
    rls = Rls(RlsConfig(forgetting=lam))
    v = rng.uniform(0.0, 1.0, 3000)
    for a, b in zip(v, 0.4 * v + 0.1 + rng.normal(0.0, 0.02, v.size)):
        rls.update(a, b)
    a0 = rls.alpha
    assert a0 == pytest.approx(0.4, abs=0.01)
    v = rng.uniform(0.0, 1.0, 2000)
    alphas = np.array(
        [rls.update(a, b).alpha for a, b in zip(v, 0.8 * v + 0.1 + rng.normal(0.0, 0.02, v.size))]
    )
    frac = (alphas - a0) / (0.8 - a0)
    n90_theory = math.log(0.1) / math.log(lam)
    assert n90_theory == pytest.approx(459.36, abs=0.01)
    n90 = int(np.argmax(frac >= 0.9)) + 1
    assert 0.7 * n90_theory <= n90 <= 1.4 * n90_theory, n90
    # the whole trajectory follows 1 - lambda^n
    n = np.arange(1, v.size + 1)
    assert np.mean(np.abs(frac - (1 - lam**n))) < 0.03
    assert rls.alpha == pytest.approx(0.8, abs=0.02)
    assert rls.n_gated == 0


def test_outlier_burst_is_gated():
    rng = np.random.default_rng(5)
    rls = Rls(Config().rls)
    v = rng.uniform(0.0, 1.0, 1000)
    for a, b in zip(v, 0.6 * v + 0.1 + rng.normal(0.0, 0.02, v.size)):
        rls.update(a, b)
    theta, P = rls.theta, rls.P
    patience = rls.cfg.gate_patience
    steps = [rls.update(0.1 + 0.05 * i, 1.0) for i in range(patience - 1)]  # residuals 0.84 .. 0.57 > 0.5
    assert all(s.gated and not s.accepted and s.reason == "gated" for s in steps)
    assert steps[0].residual == pytest.approx(1.0 - (theta[0] * 0.1 + theta[1]))
    np.testing.assert_array_equal(rls.theta, theta)
    np.testing.assert_array_equal(rls.P, P)
    assert rls.n_gated == patience - 1
    # back to normal data: the counter restarts, nothing else changed
    s = rls.update(0.5, 0.4)
    assert s.accepted and not s.gated
    np.testing.assert_allclose(rls.theta, theta, atol=0.002)


def test_persistent_change_larger_than_gate_is_followed():
    rng = np.random.default_rng(6)
    cfg = RlsConfig()
    rls = Rls(cfg)
    v = rng.uniform(0.0, 1.0, 1000)
    for a, b in zip(v, 0.6 * v + 0.1 + rng.normal(0.0, 0.02, v.size)):
        rls.update(a, b)
    # the response jumps by +0.7: every residual exceeds the 0.5 gate
    v = rng.uniform(0.0, 1.0, 300)
    steps = [rls.update(a, b) for a, b in zip(v, 0.6 * v + 0.8 + rng.normal(0.0, 0.02, v.size))]
    assert [s.reason for s in steps[: cfg.gate_patience]] == ["gated"] * (cfg.gate_patience - 1) + [
        "gate_released"
    ]
    assert "P_reset_gate" in steps[cfg.gate_patience - 1].events
    assert all(s.accepted for s in steps[cfg.gate_patience :])
    assert rls.alpha == pytest.approx(0.6, abs=0.03)
    assert rls.beta == pytest.approx(0.8, abs=0.02)


def test_gate_patience_zero_disables_gating():
    rls = Rls(RlsConfig(gate_patience=0))
    s = rls.update(0.0, 0.9)  # residual 0.9 > gate
    assert s.accepted and not s.gated and s.reason == "updated"


@pytest.mark.parametrize("p_max", [1e6, 1e300])
def test_P_stays_spd_over_1e5_ill_conditioned_updates(p_max):
    """V_pc constant for stretches of 5000 updates (a singular information matrix): with forgetting the
    unexcited direction of P grows like lambda^-n. With the trace cap (default p_max) P is reset
    before it can go bad; with the cap disabled (1e300) the raw update loses positive definiteness
    in floating point and the SPD check must catch it."""
    rng = np.random.default_rng(1)
    rls = Rls(RlsConfig(p_max=p_max))
    levels = [0.3, None, 0.7, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]  # None = varied stretch; long constant tail
    n = 100_000
    noise = rng.normal(0.0, 0.02, n)
    varied = rng.uniform(0.0, 1.0, n)
    events: dict[str, int] = {}
    bad = 0
    for i in range(n):
        level = levels[(i // 5000) % len(levels)]
        v = varied[i] if level is None else level
        s = rls.update(v, 0.6 * v + 0.1 + noise[i])
        for e in s.events:
            events[e] = events.get(e, 0) + 1
        P = s.P
        if not (
            P[0, 1] == P[1, 0]
            and P[0, 0] > 0
            and P[0, 0] * P[1, 1] - P[0, 1] ** 2 > 0
            and P[0, 0] + P[1, 1] <= p_max
        ):
            bad += 1
    assert bad == 0
    assert _spd(rls.P)
    if p_max == 1e6:
        assert events.get("P_reset_trace", 0) > 0  # wind-up happened and was bounded
    else:
        assert events.get("P_reset_not_spd", 0) + events.get("P_inflated", 0) > 0
    # the prediction at the excited level is still right
    assert rls.alpha * 0.5 + rls.beta == pytest.approx(0.4, abs=0.01)


def test_clipping_of_alpha_and_beta():
    rls = Rls(RlsConfig(alpha_bounds=[0.5, 2.0], beta_bounds=[0.0, 0.2], gate=10.0))
    s = rls.update(1.0, 0.0)  # unclipped: alpha ~ 0.52, beta ~ -0.48
    assert "beta_clipped" in s.events and rls.beta == 0.0
    for _ in range(50):
        s = rls.update(1.0, 0.0)
    assert rls.alpha == 0.5 and rls.beta == 0.0
    assert "alpha_clipped" in s.events


def test_nonfinite_inputs_skip():
    rls = Rls(RlsConfig())
    s = rls.update(float("nan"), 0.3)
    assert not s.accepted and s.reason == "nonfinite" and rls.n_nonfinite == 1
    assert (rls.alpha, rls.beta) == (1.0, 0.0)


def test_not_spd_P_is_repaired():
    rls = Rls.from_state(RlsConfig(), {"theta": [1.0, 0.0], "P": [[1.0, 2.0], [2.0, 1.0]]})  # indefinite
    s = rls.update(0.5, 0.5)
    assert "P_reset_not_spd" in s.events or "P_inflated" in s.events
    assert _spd(rls.P)


def test_predict_clips_to_score_range():
    rls = Rls.from_state(RlsConfig(), {"theta": [2.0, -0.2], "P": [[1.0, 0.0], [0.0, 1.0]]})
    v = np.array([0.0, 0.3, 0.9])
    np.testing.assert_allclose(rls.predict(v), [0.0, 0.4, 1.0])
    np.testing.assert_allclose(rls.predict(v, clip=False), [-0.2, 0.4, 1.6])
    assert rls.predict(np.array([1, 0])).dtype == np.float64


def test_state_roundtrip_continues_identically():
    rng = np.random.default_rng(2)
    a = Rls(RlsConfig())
    data = [(x, 0.5 * x + 0.2 + rng.normal(0, 0.02)) for x in rng.uniform(0, 1, 60)]
    for x, y in data[:30]:
        a.update(x, y)
    b = Rls.from_state(a.cfg, json.loads(json.dumps(a.state())))
    for x, y in data[30:]:
        a.update(x, y)
        b.update(x, y)
    assert a.state() == b.state()
    with pytest.raises(ConfigError, match="theta"):
        Rls.from_state(RlsConfig(), {"P": [[1, 0], [0, 1]]})
    with pytest.raises(ConfigError, match="2x2"):
        Rls.from_state(RlsConfig(), {"theta": [1, 0], "P": [1, 0]})


def test_innovation_gate_uses_early_large_residuals_and_gates_late_outliers():
    cfg = RlsConfig()
    rls = Rls(cfg)
    # start: P = p0 I, so a residual of 0.6 at V_pc = 0.2 is expected (parameter uncertainty)
    assert rls.gate_for(0.2) > 0.6
    s = rls.update(0.2, 0.8)
    assert s.accepted and not s.gated
    rng = np.random.default_rng(1)
    for _ in range(400):  # converge on V_imu = 0.5 V_pc + 0.2 with noise 0.02
        v = rng.uniform(0, 1)
        rls.update(v, 0.5 * v + 0.2 + rng.normal(0, 0.02))
    # now the expected residual is small: the gate falls back to its floor, an outlier is skipped
    assert rls.gate_for(0.5) == pytest.approx(cfg.gate)
    before = rls.theta
    s = rls.update(0.5, 0.45 + 0.7)
    assert s.gated and not s.accepted
    np.testing.assert_array_equal(rls.theta, before)
    # with the adaptive part off the same early residual is gated by the fixed gate
    fixed = Rls(RlsConfig(gate_sigmas=0.0, gate=0.5))
    assert fixed.update(0.2, 0.8).gated
