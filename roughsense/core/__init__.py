"""Pure numerics and the online estimator: no files, no screen, no matplotlib, no Open3D
visualisation, no progress bars (the import contract, ``tests/test_architecture.py``).

=====================  ====================================================================
module                 job
=====================  ====================================================================
:mod:`.layers`         the vocabulary: layer names, scores, labels, units, :class:`Status`
:mod:`.records`        typed input records (IMU samples, poses, speeds, map clouds)
:mod:`.grid`           the cell lattice, :class:`GridGeometry`, the local window
:mod:`.cells`          points binned by cell (:class:`CellCloud`)
:mod:`.kernels`        compiled kernels: hashing, binning, plane fit, windowed fit cache
:mod:`.roughness`      per-cell plane fit and V_pc, engines behind :data:`ENGINES`
:mod:`.predictor`      the cached local V_pc prediction around the rover
:mod:`.vibration`      V_imu: notch filter, windowed std, speed normalisation
:mod:`.spectrum`       Welch spectra, resonance peaks, notch bands
:mod:`.rls`, models    the correction of V_pc from the observations
:mod:`.costmap`        :class:`CostMap`: named float32 layers over a grid (in memory)
:mod:`.estimator`      :class:`Estimator`: records in, cost map and logs out
=====================  ====================================================================
"""

from roughsense.lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    {
        "LAYERS": "roughsense.core.layers",
        "SCORE_LAYERS": "roughsense.core.layers",
        "Layer": "roughsense.core.layers",
        "Status": "roughsense.core.layers",
        "ImuSample": "roughsense.core.records",
        "ImuBatch": "roughsense.core.records",
        "Pose": "roughsense.core.records",
        "Speed": "roughsense.core.records",
        "CloudMap": "roughsense.core.records",
        "GridGeometry": "roughsense.core.grid",
        "cell_keys": "roughsense.core.grid",
        "CellCloud": "roughsense.core.cells",
        "ENGINES": "roughsense.core.roughness",
        "RoughnessResult": "roughsense.core.roughness",
        "compute_roughness": "roughsense.core.roughness",
        "LocalPredictor": "roughsense.core.predictor",
        "ImuScorer": "roughsense.core.vibration",
        "ImuScores": "roughsense.core.vibration",
        "score_imu": "roughsense.core.vibration",
        "observe_cell": "roughsense.core.vibration",
        "propose_imu_max": "roughsense.core.vibration",
        "demo_imu": "roughsense.core.vibration",
        "welch_spectrum": "roughsense.core.spectrum",
        "find_spectral_peaks": "roughsense.core.spectrum",
        "match_peaks": "roughsense.core.spectrum",
        "find_resonances": "roughsense.core.spectrum",
        "bands_yaml": "roughsense.core.spectrum",
        "Rls": "roughsense.core.rls",
        "CostMap": "roughsense.core.costmap",
        "Estimator": "roughsense.core.estimator",
        "UpdateRecord": "roughsense.core.estimator",
    },
)
