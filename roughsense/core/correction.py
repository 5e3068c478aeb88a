"""The map correction ``V_corrected = clip(alpha * V_pc + beta, 0, 1)`` over a whole cost-map
layer, without allocating: the estimator-facing fast path of :meth:`roughsense.core.rls.Rls.predict`.

``apply_correction(v_pc, alpha, beta, out)`` writes into a preallocated ``out`` of the layer's
shape (float32 layers stay float32; NaN = unknown stays NaN, as ``np.clip`` propagates NaN).
It gives the same values as ``Rls.predict`` with the same ``alpha``, ``beta`` and clipping
(same operations in the same dtype), in a few tens of microseconds for a 400 x 400 map.

    >>> out = np.empty_like(layer)
    >>> apply_correction(layer, rls.alpha, rls.beta, out)
"""

from __future__ import annotations

import numpy as np


def apply_correction(
    v_pc: np.ndarray, alpha: float, beta: float, out: np.ndarray | None = None, clip: bool = True
) -> np.ndarray:
    """``out = alpha * v_pc + beta``, clipped to [0, 1] if ``clip``; returns ``out``.

    ``out`` (optional) must have the shape of ``v_pc`` and a floating dtype; it may be ``v_pc``
    itself (in place). The arithmetic is done in ``out``'s dtype."""
    v = np.asarray(v_pc)
    if out is None:
        out = np.empty(v.shape, v.dtype if np.issubdtype(v.dtype, np.floating) else np.float64)
    elif out.shape != v.shape:
        raise ValueError(f"out has shape {out.shape}, expected the shape of v_pc {v.shape}")
    t = out.dtype.type
    np.multiply(v, t(alpha), out=out, casting="same_kind")
    np.add(out, t(beta), out=out)
    if clip:
        np.clip(out, t(0.0), t(1.0), out=out)
    return out
