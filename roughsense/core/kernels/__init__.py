"""Compiled (numba) kernels, one module per job. Pure numerics, no I/O.

- :mod:`~roughsense.core.kernels.hashing` — the 64-bit mixer, the per-cell random generator,
  content hashes and signatures of a cell's points
- :mod:`~roughsense.core.kernels.binning` — key bounds and the counting sort of points by cell
- :mod:`~roughsense.core.kernels.planefit` — selection, RANSAC, refit, RMSE; one cell, all cells,
  threaded
- :mod:`~roughsense.core.kernels.cache` — the windowed fit cache of the local predictor
- :mod:`~roughsense.core.kernels.compile` — how much time numba spent compiling (the compile log)

The whole-map entry points (key bounds, binning, signatures, all-cell fits) release the GIL
(``nogil``): a caller may do other work on another thread meanwhile.

Import from the module that does the job (``from roughsense.core.kernels.planefit import
fit_cells``); this package exports nothing itself, so importing one job compiles only its kernels.
"""

from roughsense.core.kernels.numba_startup import light_blas_probe as _light_blas_probe

_light_blas_probe()  # before any kernel loads: numba's BLAS probe without importing scipy.linalg
