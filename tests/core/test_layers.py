"""The layer vocabulary covers every layer the toolkit writes; the status codes are the kernels'."""

import numpy as np

from roughsense.config import Config
from roughsense.core.estimator import GLOBAL_LAYERS
from roughsense.core.layers import LAYERS, SCORE_LAYERS, UNIT_RANGE_LAYERS, Status, label
from roughsense.core.roughness import compute_roughness
from tests.conftest import noisy_plane


def test_every_written_layer_is_in_the_vocabulary():
    r = compute_roughness(noisy_plane(40, 2.0, 0.01), Config())
    assert set(r.layers()) <= set(LAYERS)
    assert set(GLOBAL_LAYERS) <= set(LAYERS)
    assert {"v_std", "model"} <= set(LAYERS)
    assert SCORE_LAYERS == ("v_pc", "v_imu", "v_corrected")
    assert set(SCORE_LAYERS) <= set(UNIT_RANGE_LAYERS) and "slope_deg" not in UNIT_RANGE_LAYERS
    assert LAYERS["v_pc_raw"].unit == "m" and LAYERS["v_imu_raw"].unit == "1/s"
    assert label("v_pc_raw") == "V_pc_hat: plane RMSE [m]" and label("not_a_layer") == "not_a_layer"


def test_status_codes_and_labels():
    assert [int(s) for s in Status] == [0, 1, 2, 3]
    assert [s.label for s in Status] == ["ok", "empty", "sparse", "degenerate"]
    r = compute_roughness(noisy_plane(40, 2.0, 0.01), Config())
    assert set(np.unique(r.status)) <= {int(s) for s in Status}
    assert r.stats["ok"] == int((r.status == Status.OK).sum()) > 0
