import numpy as np
import pytest

from roughsense.app.calibrate import propose_maxima
from roughsense.cli import main
from roughsense.config import load_config
from roughsense.core.costmap import CostMap
from roughsense.core.grid import GridGeometry
from roughsense.errors import CostMapError
from roughsense.io.costmap_file import save_costmap


def cm():
    g = GridGeometry(0.5, (0, 0), (10, 10))
    pc = np.arange(1, 101, dtype=np.float32).reshape(10, 10) / 1000.0  # 0.001 .. 0.100 m
    imu = np.full((10, 10), np.nan, np.float32)
    imu[0, :] = np.arange(1, 11)  # 10 observed cells: 1 .. 10
    return CostMap(g, {"v_pc_raw": pc, "v_imu_raw": imu})


def test_percentiles_by_hand():
    c = propose_maxima(cm(), 50.0)
    assert c.pc_max == pytest.approx(np.percentile(np.arange(1, 101) / 1000.0, 50))
    assert c.imu_max == pytest.approx(5.5)
    assert (c.n_pc, c.n_imu) == (100, 10)


def test_region_restricts_cells():
    # cells whose centres lie in x, y in [0, 1]: columns 0-1, rows 0-1 -> v_pc_raw 0.001, 0.002, 0.011, 0.012
    c = propose_maxima(cm(), 100.0, region=(0, 1, 0, 1))
    assert c.pc_max == pytest.approx(0.012) and c.imu_max == pytest.approx(2.0)
    with pytest.raises(CostMapError, match="holds no cell"):
        propose_maxima(cm(), region=(50, 60, 50, 60))


def test_cli_writes_loadable_config(tmp_path, capsys):
    p = save_costmap(cm(), tmp_path / "m.npz")
    assert main(["calibrate", str(p), "--percentile", "100", "-o", str(tmp_path / "cal.yaml")]) == 0
    cfg = load_config(tmp_path / "cal.yaml")
    assert cfg.roughness.pc_max == pytest.approx(0.1) and cfg.imu.imu_max == pytest.approx(10.0)
    assert main(["calibrate", str(tmp_path / "missing.npz")]) == 2
