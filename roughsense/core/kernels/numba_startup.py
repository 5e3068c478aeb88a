"""numba's start-up without the work our kernels never use.

Loading the first kernel from numba's disk cache imports numba's whole library of NumPy
implementations once per process; one of them, ``numba.np.arraymath``, probes at import whether
SciPy's BLAS is there by importing ``scipy.linalg.cython_blas``, which runs all of
``scipy.linalg`` (~0.15 s, a sixth of a warm ``roughsense map``). Our kernels call no BLAS.
:func:`light_blas_probe` imports ``numba.np.arraymath`` with that probe answered from the files
SciPy installs (``scipy/linalg/cython_blas*`` present: the answer numba's probe gives when SciPy
imports), then restores numba's own ``ensure_blas``: a kernel that does call BLAS still imports
SciPy's on its first compilation, as before. Without the numba internals this expects (another
numba version), it does nothing.
"""

from __future__ import annotations

import sys
from pathlib import Path


def _scipy_blas_installed() -> bool:
    """Whether SciPy's Cython BLAS module is installed (found without importing SciPy)."""
    import importlib.util

    try:
        spec = importlib.util.find_spec("scipy")
    except (ImportError, ValueError):
        return False
    if spec is None or not spec.submodule_search_locations:
        return False
    return any(any((Path(d) / "linalg").glob("cython_blas.*")) for d in spec.submodule_search_locations)


def light_blas_probe() -> bool:
    """Import ``numba.np.arraymath`` with its BLAS probe answered from the installed files (see
    the module docstring). Returns whether the probe was replaced (False: arraymath was already
    imported, or this numba has no ``ensure_blas`` where expected)."""
    if "numba.np.arraymath" in sys.modules:
        return False
    try:
        from numba.np import linalg
    except ImportError:
        return False
    original = getattr(linalg, "ensure_blas", None)
    if original is None:
        return False
    installed = _scipy_blas_installed()

    def probe() -> None:
        if not installed:
            raise ImportError("scipy 0.16+ is required for linear algebra")

    linalg.ensure_blas = probe
    try:
        from numba.np import arraymath
    finally:
        linalg.ensure_blas = original
    if getattr(arraymath, "ensure_blas", None) is probe:
        arraymath.ensure_blas = original
    return True


__all__ = ["light_blas_probe"]
