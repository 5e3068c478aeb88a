"""The online core on a synthetic run whose answer is known (V_imu = 0.6 V_pc + 0.1)."""

import numpy as np
import pytest

from roughsense.config import Config
from roughsense.core.estimator import BLOCKS, Estimator
from roughsense.core.records import CloudMap, ImuBatch, Pose, Speed
from roughsense.core.vibration import score_imu
from tests.synth import make_map, make_run


@pytest.fixture(scope="module")
def run_est():
    est = Estimator(Config())
    est.feed_all(make_run(seed=0))
    return est


def test_one_update_per_cell_entered(run_est):
    df = run_est.update_table()
    # the path runs along y = 0.05 from x = 0 to x < 9: cells kx = 0 .. 35, ky = 0
    assert df["kx"].tolist() == list(range(36))
    assert set(df["ky"]) == {0}
    assert df["left_kx"].iloc[1:].tolist() == list(range(35))


def test_rls_recovers_known_mapping(run_est):
    assert run_est.rls.alpha == pytest.approx(0.6, abs=0.06)
    assert run_est.rls.beta == pytest.approx(0.1, abs=0.03)


@pytest.fixture(scope="module")
def paper_est():
    est = Estimator(Config().replace(correction={"model": "paper"}))
    est.feed_all(make_run(seed=0))
    return est


@pytest.mark.parametrize("which", ["paper_model", "default_model"])
def test_paper_correction_applied_to_every_known_cell(which, run_est, paper_est):
    """correction.model: paper publishes the paper's Eq. 7 over every known cell; every model
    keeps the paper's line in v_paper with the same RLS."""
    est = paper_est if which == "paper_model" else run_est
    cm = est.costmap
    vpc = cm["v_pc"]
    known = np.isfinite(vpc)
    assert known.sum() > 500
    expect = np.clip(est.rls.alpha * vpc[known] + est.rls.beta, 0, 1)
    layer = "v_corrected" if which == "paper_model" else "v_paper"
    np.testing.assert_allclose(cm[layer][known], expect, rtol=1e-6, atol=1e-7)
    assert np.isnan(cm[layer][~known]).all()
    if which == "paper_model":
        assert set(np.unique(cm["model"][known])) == {1.0}  # Model.PAPER everywhere


def test_paper_rls_is_the_same_whatever_is_published(run_est, paper_est):
    assert run_est.rls.alpha == paper_est.rls.alpha and run_est.rls.beta == paper_est.rls.beta


def test_observation_uses_samples_taken_in_the_cell(run_est):
    """Independent check: batch-score the whole IMU log, then average V_imu_raw over the samples
    stamped between entering and leaving each cell."""
    recs = make_run(seed=0)
    imu = [r for r in recs if isinstance(r, ImuBatch)]
    t = np.concatenate([r.t for r in imu])
    acc = np.concatenate([r.acc for r in imu])
    s = score_imu(t, acc, 0.3, Config().imu)
    df = run_est.update_table()
    checked = 0
    for u in range(1, len(df) - 1):
        t_in, t_out = df["t"].iloc[u], df["t"].iloc[u + 1]
        sel = (t >= t_in) & (t < t_out) & np.isfinite(s.v_imu_raw)  # poses come before IMU of equal stamp
        if sel.sum() >= 20:
            assert df["v_imu_raw"].iloc[u + 1] == pytest.approx(s.v_imu_raw[sel].mean(), rel=1e-9)
            checked += 1
    assert checked > 30


def test_log_has_timings_and_predictions(run_est):
    u = run_est.updates[10]
    assert set(u.timing_us) == set(BLOCKS) and all(v >= 0 for v in u.timing_us.values())
    assert u.pred_kx.size > 100 and u.pred_kx.size == u.pred_v_corrected.size
    r = Config().estimator.log_radius
    assert np.abs(u.pred_kx - u.kx).max() <= r and np.abs(u.pred_ky - u.ky).max() <= r
    pt = run_est.prediction_table()
    assert len(pt) == sum(x.pred_kx.size for x in run_est.updates)
    tt = run_est.timing_table()
    assert list(tt["block"]) == list(BLOCKS) + ["total"]


def _border_run(hysteresis):
    cfg = Config().replace(estimator={"hysteresis": hysteresis})
    est = Estimator(cfg)
    est.feed(CloudMap(0.0, make_map(0)))
    rng = np.random.default_rng(0)
    for i in range(200):  # standing on the border x = 0.25 with 1 cm jitter
        est.feed(Pose(0.1 * i, 0.25 + rng.normal(0, 0.01), 0.1, 0.0))
    return len(est.updates)


def test_hysteresis_stops_border_flicker():
    assert _border_run(0.05) == 1
    assert _border_run(0.0) > 50


def test_bad_records_reported_not_fatal():
    est = Estimator(Config())
    est.feed(CloudMap(0.0, make_map(0)))
    est.feed(Speed(0.0, 0.3))
    est.feed(Pose(0.0, 0.1, 0.1, 0.0))
    t = np.arange(0, 1, 0.005)
    acc = np.tile([0.0, 0.0, 9.81], (t.size, 1))
    acc[5] = np.nan
    est.feed(ImuBatch(t, acc))
    est.feed(ImuBatch(t[:10], acc[:10]))  # replayed (out of order)
    est.feed(Pose(1.0, np.nan, 0.0, 0.0))
    assert est.counts["imu_dropped"] == 11
    assert any("NaN" in p for p in est.problems) and any("out of order" in p for p in est.problems)
    assert any("not finite" in p for p in est.problems)


def test_no_cloud_no_update():
    est = Estimator(Config())
    for i in range(10):
        est.feed(Pose(float(i), 0.3 * i, 0.0, 0.0))
    assert est.updates == []
    est.feed(CloudMap(10.0, make_map(0)))
    assert len(est.updates) == 1 and np.isfinite(est.costmap["v_pc"]).sum() > 100


def test_observed_layers(run_est):
    cm = run_est.costmap
    obs = cm["observed"] == 1
    assert obs.sum() == sum(1 for u in run_est.updates if np.isfinite(u.v_imu))
    assert np.isfinite(cm["v_imu"][obs]).all() and np.isnan(cm["v_imu"][~obs]).all()
    np.testing.assert_allclose(
        cm["v_imu"][obs], np.clip(cm["v_imu_raw"][obs] / Config().imu.imu_max, 0, 1), rtol=1e-6
    )
    last = run_est.updates[-1]
    r, c = last.left_ky - cm.geometry.index0[1], last.left_kx - cm.geometry.index0[0]
    assert cm["alpha"][r, c] == pytest.approx(last.alpha) and cm["beta"][r, c] == pytest.approx(last.beta)
    assert (cm["n_samples"][obs] >= Config().estimator.min_samples).all()


@pytest.mark.parametrize(
    ("over", "column", "code"),
    [
        ({"selfcheck": False}, "v_full", 5),  # roughsense without the self-check: the full model
        ({"model": "footprint"}, "v_footprint", 2),
        ({"model": "pc"}, "v_pc", 0),
    ],
)
def test_published_prediction_is_the_selected_model(over, column, code):
    """Whatever is selected, each logged published prediction equals that model's own logged
    prediction for the same cell and update (the suite runs every model side by side)."""
    est = Estimator(Config().replace(correction=over))
    est.feed_all(make_run(seed=0))
    pt = est.prediction_table()
    assert len(pt) > 1000
    np.testing.assert_allclose(pt["v_corrected"], pt[column], rtol=1e-6, atol=1e-6)
    assert set(pt["model"]) == {code}


def test_selfcheck_publishes_vpc_until_enough_observations():
    """The self-check keeps V_pc alone until a band was scored by min_scored observations."""
    cfg = Config()
    est = Estimator(cfg)
    est.feed_all(make_run(seed=0))
    pt = est.prediction_table()
    ut = est.update_table()
    n_obs = ut["v_imu"].notna().cumsum()
    first = pt.merge(ut[["index"]].assign(n_obs=n_obs.to_numpy()), left_on="update", right_on="index")
    early = first[first["n_obs"] < cfg.correction.min_scored]
    assert len(early) > 100
    np.testing.assert_allclose(early["v_corrected"], early["v_pc"], rtol=1e-6, atol=1e-6)


def test_timing_table_says_where_compile_time_fell():
    """Kernels loaded from the cache: no compile time in any block. A kernel compiled inside the
    prediction block (a fresh numba function, no cache) is counted there, and only there, and its
    seconds are within that block's measured time."""
    from numba import njit

    est = Estimator(Config())
    est.feed_all(make_run(seed=0))
    tt = est.timing_table().set_index("block")
    assert (tt["compile_s"] == 0).all()

    est2 = Estimator(Config())
    real = est2.predictor.predict
    state = {"done": False}

    def predict_compiling(*a, **k):
        if not state["done"]:
            state["done"] = True
            njit(lambda x: x * 2.0 + 1.0)(3.0)  # compiles now, inside the timed block
        return real(*a, **k)

    est2.predictor.predict = predict_compiling
    est2.feed_all(make_run(seed=0))
    tt2 = est2.timing_table().set_index("block")
    assert tt2.loc["prediction", "compile_s"] > 0
    assert tt2.drop(index=["prediction", "total"])["compile_s"].eq(0).all()
    assert tt2.loc["total", "compile_s"] == tt2.loc["prediction", "compile_s"]
    slowest_us = max(u.timing_us["prediction"] for u in est2.updates)
    assert tt2.loc["prediction", "compile_s"] * 1e6 <= slowest_us
