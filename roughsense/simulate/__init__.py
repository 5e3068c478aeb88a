"""Simulated rover runs: terrain heightfields, a raycast LiDAR, an IMU from a rover body model.

Seeded and deterministic (the same seed gives bit-identical outputs)::

    from roughsense.simulate import simulate_run, write_run
    run = simulate_run("lunalab", speed=0.3, seed=0)
    paths = write_run(run, "out/sim", fmt="ros2")      # bag + stationary bag + truth.npz/json

Modules: :mod:`.terrain` (heightfields, hidden response gain, ground truth, path),
:mod:`.lidar` (MID-360-like raycast LiDAR, drifting localisation, voxel map),
:mod:`.rover` (Leo Rover-like body, IMU, stationary recording), :mod:`.run` (a whole run, writing).
The names below are imported on first use.
"""

from roughsense.lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    {
        "TERRAINS": "roughsense.simulate.terrain",
        "CellTruth": "roughsense.simulate.terrain",
        "Terrain": "roughsense.simulate.terrain",
        "make_terrain": "roughsense.simulate.terrain",
        "LidarParams": "roughsense.simulate.lidar",
        "LidarScanner": "roughsense.simulate.lidar",
        "VoxelMap": "roughsense.simulate.lidar",
        "RoverParams": "roughsense.simulate.rover",
        "simulate_stationary": "roughsense.simulate.rover",
        "SimRun": "roughsense.simulate.run",
        "simulate_run": "roughsense.simulate.run",
        "write_run": "roughsense.simulate.run",
        "write_truth": "roughsense.simulate.run",
        "load_truth": "roughsense.simulate.run",
    },
)
