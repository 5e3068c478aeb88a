"""The run-folder schema (roughsense.io.runfolder): the names a run writes, finding the cost map
of a folder, the one trajectory reader."""

import numpy as np
import pytest

from roughsense.errors import InputFileError
from roughsense.io import runfolder as rf


def test_names_of_a_run_and_its_evaluation():
    run = (rf.COSTMAP, rf.MAPS_PNG, rf.RLS_PNG, rf.COSTMAP_PLY, rf.CELLS, rf.UPDATES, rf.PREDICTIONS)
    assert run == (
        "costmap.npz",
        "maps.png",
        "rls.png",
        "costmap_v_corrected.ply",
        "cells.csv",
        "updates.csv",
        "predictions.csv",
    )
    assert (rf.TRAJECTORY, rf.TIMING, rf.CONFIG, rf.SUMMARY) == (
        "trajectory.csv",
        "timing.csv",
        "config.yaml",
        "summary.json",
    )
    assert (
        rf.eval_file("bands.csv") == "eval_bands.csv"
        and rf.eval_file("summary.json", "b") == "b_summary.json"
    )
    assert rf.map_costmap("site") == "site_costmap.npz"
    assert rf.layer_file("site", "v_pc", ".png") == "site_v_pc.png"
    assert rf.sim_bag(rf.SIM_BAG, "ros1") == "run.bag" and rf.sim_bag(rf.SIM_BAG, "ros2-mcap") == "run"


def test_find_costmap_and_cloud(tmp_path):
    with pytest.raises(InputFileError, match=r"holds no cost map \(expected costmap.npz or \*_costmap.npz\)"):
        rf.find_costmap(tmp_path)
    (tmp_path / "a_costmap.npz").write_bytes(b"")
    assert rf.find_costmap(tmp_path) == tmp_path / "a_costmap.npz"
    (tmp_path / "b_costmap.npz").write_bytes(b"")
    with pytest.raises(InputFileError, match="several cost maps"):
        rf.find_costmap(tmp_path)
    (tmp_path / "costmap.npz").write_bytes(b"")
    assert rf.find_costmap(tmp_path) == tmp_path / "costmap.npz"  # a run's own name wins
    assert rf.find_cloud(tmp_path) is None
    (tmp_path / "cloud_map.ply").write_bytes(b"")
    (tmp_path / "map.pcd").write_bytes(b"")
    assert rf.find_cloud(tmp_path) == tmp_path / "map.pcd"


def test_read_trajectory(tmp_path):
    p = tmp_path / rf.TRAJECTORY
    p.write_text("t,x,y\n0.0,1.5,-2.0\n0.1,1.75,-2.25\n")
    xyz = rf.read_trajectory(p)
    assert xyz.shape == (2, 3) and xyz[1, 0] == 1.75 and xyz[1, 1] == -2.25 and np.isnan(xyz[:, 2]).all()
    p.write_text("t,x,z\n0.0,1.0,2.0\n")
    with pytest.raises(InputFileError, match=r"missing column\(s\) y \(expected t, x, y, z\)"):
        rf.read_trajectory(p)
    with pytest.raises(InputFileError, match="does not exist"):
        rf.read_trajectory(tmp_path / "none.csv")
