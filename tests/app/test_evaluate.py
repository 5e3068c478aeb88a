"""Error bookkeeping of the evaluation on a hand-made log whose answer is known."""

import numpy as np
import pandas as pd
import pytest

from roughsense.app.evaluate import band_tests, error_by_distance, evaluate, overall, pair_errors


def hand_log():
    # the rover enters cells kx = 0, 1, 2, 3, 4 (ky = 0); cell k is observed with V_imu = 0.1 k
    # at update k + 1 (when it leaves it); the last cell is never left, so never observed.
    # At update u every cell ahead is predicted with V_pc = 0.5 and V_corrected = 0.1 k, off by
    # +0.05 for the predictions made at updates 0 and 1.
    upd = pd.DataFrame(
        {
            "index": [0, 1, 2, 3, 4],
            "t": [0.0, 1, 2, 3, 4],
            "kx": [0, 1, 2, 3, 4],
            "ky": [0] * 5,
            "left_kx": [np.nan, 0, 1, 2, 3],
            "left_ky": [np.nan, 0, 0, 0, 0],
            "v_imu": [np.nan, 0.0, 0.1, 0.2, 0.3],
            "prediction_us": [10.0, 20, 30, 40, 50],
            "observation_us": [1.0, 1, 1, 1, 1],
        }
    )
    rows = []
    for u in range(5):
        for k in range(u, 5):
            rows.append(
                {
                    "update": u,
                    "kx": k,
                    "ky": 0,
                    "v_pc": 0.5,
                    "v_corrected": 0.1 * k + (0.05 if u < 2 else 0.0),
                }
            )
    rows.append({"update": 0, "kx": 9, "ky": 9, "v_pc": 0.9, "v_corrected": 0.9})  # never visited: ignored
    return upd, pd.DataFrame(rows)


def test_pairs_by_hand():
    upd, pred = hand_log()
    p = pair_errors(upd, pred, resolution=0.25)
    # shift s from update u targets cell u + s, observed iff u + s <= 3: pairs (u, s) with u + s <= 3, s >= 1
    expect = {(u, s) for u in range(4) for s in range(1, 4) if u + s <= 3}
    assert set(zip(p["update"], p["shift"])) == expect
    row = p[(p["update"] == 0) & (p["shift"] == 3)].iloc[0]
    assert row.kx == 3 and row.v_imu == pytest.approx(0.3) and row.distance == pytest.approx(0.75)
    assert row.e_pc == pytest.approx(0.2) and row.e_corrected == pytest.approx(0.05)
    row = p[(p["update"] == 2) & (p["shift"] == 1)].iloc[0]
    assert row.kx == 3 and row.e_corrected == pytest.approx(0.0) and row.e_pc == pytest.approx(0.2)


def test_means_and_improvement_by_hand():
    upd, pred = hand_log()
    p = pair_errors(upd, pred, 0.25)
    d = error_by_distance(p)
    s1 = d[d["shift"] == 1].iloc[0]
    # shift 1: u=0 -> cell 1, u=1 -> cell 2, u=2 -> cell 3
    e_pc = [abs(0.5 - 0.1), abs(0.5 - 0.2), abs(0.5 - 0.3)]
    assert s1.n == 3 and s1.e_pc_mean == pytest.approx(np.mean(e_pc))
    assert s1.e_pc_sem == pytest.approx(np.std(e_pc, ddof=1) / np.sqrt(3))
    o = overall(p)
    assert o["n"] == 6
    assert o["improvement_pct"] == pytest.approx(100 * (1 - p["e_corrected"].mean() / p["e_pc"].mean()))


def test_observation_value_is_that_of_the_cell_left():
    upd, pred = hand_log()
    p = pair_errors(upd, pred, 0.25)
    # cell kx is observed at update kx + 1 with V_imu = 0.1 * kx ... check against the log directly
    for r in p.itertuples():
        obs_row = upd[(upd["left_kx"] == r.kx)].iloc[0]
        assert r.v_imu == pytest.approx(obs_row.v_imu)


def test_wilcoxon_bands_detect_a_real_improvement():
    rng = np.random.default_rng(0)
    n = 300
    pairs = pd.DataFrame({"shift": rng.integers(1, 13, n)})
    pairs["e_pc"] = rng.uniform(0.05, 0.2, n)
    pairs["e_corrected"] = pairs["e_pc"] * 0.5
    long = pairs["shift"] > 8
    pairs.loc[long, "e_corrected"] = pairs.loc[long, "e_pc"] + rng.normal(0, 0.02, long.sum())
    b = band_tests(pairs)
    assert list(b["band"]) == ["short", "medium", "long"]
    assert b["n"].sum() == n
    assert b.loc[0, "mark"] == "***" and b.loc[1, "mark"] == "***"
    assert b.loc[2, "p_value"] > 0.01
    assert b.loc[0, "improvement_pct"] == pytest.approx(50.0)


def test_evaluate_timing_table():
    upd, pred = hand_log()
    ev = evaluate(upd, pred, 0.25)
    t = ev.timing.set_index("block")
    assert t.loc["prediction", "mean_us"] == pytest.approx(
        np.mean([20, 30, 40, 50])
    )  # update 0 observes nothing
    assert t.loc["total", "mean_us"] == pytest.approx(35 + 1)


def test_significantly_worse_band_is_marked_worse():
    rng = np.random.default_rng(2)
    pairs = pd.DataFrame({"shift": rng.integers(1, 10, 200), "e_pc": rng.uniform(0.05, 0.1, 200)})
    pairs["e_corrected"] = pairs["e_pc"] * 1.5
    b = band_tests(pairs)
    assert all(m == "*** (worse)" for m in b["mark"])
    assert (b["improvement_pct"] < 0).all()
