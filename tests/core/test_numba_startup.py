"""numba's start-up without scipy.linalg (roughsense.core.kernels.numba_startup): loading a kernel
does not import SciPy, numba's BLAS answer is the one it would have computed, and a function that
does use BLAS still compiles and computes right (SciPy's BLAS imported on demand)."""

import subprocess
import sys

CHILD = r"""
import sys
import numpy as np
from roughsense.core.kernels.binning import key_bounds

pts = np.array([[0.1, 0.2, 0.0], [1.3, -0.7, 0.5], [0.6, 0.4, 9.0]])
print(tuple(int(v) for v in key_bounds(pts, 0.25)[:4]))
print("scipy.linalg" in sys.modules)
import numba
from numba.np import arraymath, linalg
print(arraymath._HAVE_BLAS, linalg.ensure_blas.__module__, arraymath.ensure_blas is linalg.ensure_blas)

@numba.njit(cache=False)
def dot(a, b):
    return np.dot(a, b)

a = np.arange(6.0).reshape(2, 3)
print(np.array_equal(dot(a, a.T), a @ a.T), "scipy.linalg" in sys.modules)
"""


def test_kernel_load_skips_scipy_linalg_and_blas_still_works():
    p = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=240)
    assert p.returncode == 0, p.stderr[-2000:]
    lines = p.stdout.split("\n")
    # floor(x / 0.25): x 0.1..1.3 -> 0..5, y -0.7..0.4 -> -3..1
    assert lines[0] == "(0, -3, 5, 1)"
    assert lines[1] == "False"  # a cached kernel loaded without scipy.linalg
    # SciPy is installed: BLAS available, numba's own probe back
    assert lines[2] == "True numba.np.linalg True"
    assert lines[3] == "True True"  # np.dot compiled through SciPy's BLAS, imported when needed
