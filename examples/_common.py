"""Shared bits of the examples: an output folder argument and a seeded synthetic SLAM map."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def out_dir(description: str, default: str) -> Path:
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", default=default, help=f"output folder (default {default})")
    out = Path(ap.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def synthetic_map(seed: int = 0, size: float = 12.0, density: float = 1500.0) -> np.ndarray:
    """An exported-SLAM-map-like cloud [m]: gentle slope, smooth ground on the left, a rock field
    on the right, a few boulders."""
    rng = np.random.default_rng(seed)
    n = int(size * size * density)
    xy = rng.uniform(0.0, size, (n, 2))
    z = 0.05 * xy[:, 0] + 0.08 * np.sin(0.6 * xy[:, 1])
    z += rng.normal(0.0, 1.0, n) * np.where(xy[:, 0] > size / 2, 0.02, 0.004)
    for cx, cy, r, h in zip(*rng.uniform([size / 2, 0, 0.1, 0.05], [size, size, 0.3, 0.2], (25, 4)).T):
        d = np.hypot(xy[:, 0] - cx, xy[:, 1] - cy)
        z += np.where(d < r, h * np.sqrt(np.clip(1 - (d / r) ** 2, 0, 1)), 0.0)
    return np.c_[xy, z]
