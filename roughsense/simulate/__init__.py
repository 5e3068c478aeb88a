"""Simulated rover runs: terrain heightfields, a raycast LiDAR, an IMU from a rover body model.

Seeded and deterministic (the same seed gives bit-identical outputs)::

    from roughsense.simulate import simulate_run, write_run
    run = simulate_run("lunalab", speed=0.3, seed=0)
    paths = write_run(run, "out/sim", fmt="ros2")      # bag + stationary bag + truth.npz/json

Modules: :mod:`.terrain` (heightfields, hidden response gain, ground truth, path),
:mod:`.lidar` (MID-360-like raycast LiDAR, drifting localisation, voxel map),
:mod:`.rover` (Leo Rover-like body, IMU, stationary recording), :mod:`.run` (a whole run, writing).
"""

from roughsense.simulate.lidar import LidarParams, LidarScanner, VoxelMap
from roughsense.simulate.rover import RoverParams, simulate_stationary
from roughsense.simulate.run import SimRun, load_truth, simulate_run, write_run, write_truth
from roughsense.simulate.terrain import TERRAINS, CellTruth, Terrain, make_terrain

__all__ = [
    "TERRAINS",
    "CellTruth",
    "Terrain",
    "make_terrain",
    "LidarParams",
    "LidarScanner",
    "VoxelMap",
    "RoverParams",
    "simulate_stationary",
    "SimRun",
    "simulate_run",
    "write_run",
    "write_truth",
    "load_truth",
]
