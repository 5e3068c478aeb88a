"""Shared fixtures. Real data (BorealTC) are read in place from ../shared/data/borealtc (or
$ROUGHSENSE_BOREALTC); tests that need them skip with a reason when the folder is absent."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("ROUGHSENSE_PROGRESS", "0")
REPO = Path(__file__).resolve().parents[1]
BOREALTC = Path(os.environ.get("ROUGHSENSE_BOREALTC", REPO.parent / "shared" / "data" / "borealtc"))


@pytest.fixture
def borealtc_dir() -> Path:
    if not BOREALTC.is_dir():
        pytest.skip(
            f"BorealTC data not found at {BOREALTC} (set ROUGHSENSE_BOREALTC to a download of "
            f"norlab-ulaval/BorealTC data/borealtc)"
        )
    return BOREALTC


def noisy_plane(n_per_cell: int, size: float, sigma: float, seed: int = 0, res: float = 0.25) -> np.ndarray:
    """Points on z = 0 over [0, size]^2 with Gaussian z noise sigma, about n_per_cell per cell."""
    rng = np.random.default_rng(seed)
    n = int(n_per_cell * (size / res) ** 2)
    xy = rng.uniform(0.0, size, (n, 2))
    return np.c_[xy, rng.normal(0.0, sigma, n)]


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
