"""Compiled passes of the correction: the whole map (:func:`correct_map_pass`) and the blend of
the region near the rover (:func:`blend_region`), the two per-update loops over many cells.

Per known cell (``v_pc`` finite): the paper's line ``clip(alpha v + beta)`` into ``v_paper``; the
published far-band model into ``v_corrected``: V_pc itself, the paper's line, or a linear model
``clip(c + w_v v + w_m fp_mean + w_x fp_max)`` (the terms whose ``use`` bit is set), optionally
plus the kriged residual ``kr`` where it is known (then clipped again); a cell the linear model
cannot predict (a footprint value unknown) gets the paper's line. ``v_std``, ``v_hw95`` and
``model`` get the constants ``std``, ``hw95`` and ``code``. Unknown cells get NaN everywhere. The arithmetic is float32 in the
order numpy would do it, so the result is bit-identical to the array expression it replaces.
"""

from __future__ import annotations

import numpy as np
from numba import njit

import roughsense.core.kernels  # noqa: F401  (numba's BLAS probe without scipy.linalg, before these load)

PC, PAPER, LINEAR = 0, 1, 2
USE_V, USE_M, USE_X = 1, 2, 4


@njit(cache=True)
def _clip01(x):
    if x < 0:
        return np.float32(0.0)
    if x > 1:
        return np.float32(1.0)
    return x


@njit(cache=True)
def correct_map_pass(
    v,
    fm,
    fx,
    kr,
    alpha,
    beta,
    kind,
    c,
    wv,
    wm,
    wx,
    use,
    add_kr,
    std,
    hw95,
    code,
    paper,
    out,
    vstd,
    vhw,
    model,
):
    nan = np.float32(np.nan)
    for i in range(v.size):
        x = v[i]
        if np.isnan(x):
            paper[i] = nan
            out[i] = nan
            vstd[i] = nan
            vhw[i] = nan
            model[i] = nan
            continue
        p = _clip01(x * alpha + beta)
        paper[i] = p
        if kind == PC:
            o = x
        elif kind == PAPER:
            o = p
        else:
            o = c
            if use & USE_V:
                o = o + wv * x
            if use & USE_M:
                o = o + wm * fm[i]
            if use & USE_X:
                o = o + wx * fx[i]
            o = _clip01(o)
        if add_kr:
            k = kr[i]
            if not np.isnan(k) and not np.isnan(o):
                o = _clip01(o + k)
        if np.isnan(o):
            o = p
        out[i] = o
        vstd[i] = std
        vhw[i] = hw95
        model[i] = code


def correct_map_layers(
    layers: dict,
    alpha: float,
    beta: float,
    kind: int,
    coef: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
    use: int = 0,
    kr_layer: str | None = None,
    std: float = float("nan"),
    code: float = float("nan"),
    hw95: float = float("nan"),
) -> None:
    """Run :func:`correct_map_pass` on a cost map's layer dict (2-D float32 arrays of one shape);
    ``coef`` = (intercept, w_v, w_m, w_x) of the linear model."""
    f32 = np.float32

    def flat(name):
        a = layers[name]
        if a.dtype != np.float32 or not a.flags.c_contiguous:
            raise ValueError(f"layer {name!r} must be a C-contiguous float32 array")
        return a.reshape(-1)

    v = flat("v_pc")
    fm = flat("fp_mean") if use & USE_M else v
    fx = flat("fp_max") if use & USE_X else v
    kr = flat(kr_layer) if kr_layer is not None else v
    correct_map_pass(
        v,
        fm,
        fx,
        kr,
        f32(alpha),
        f32(beta),
        int(kind),
        f32(coef[0]),
        f32(coef[1]),
        f32(coef[2]),
        f32(coef[3]),
        int(use),
        kr_layer is not None,
        f32(std),
        f32(hw95),
        f32(code),
        flat("v_paper"),
        flat("v_corrected"),
        flat("v_std"),
        flat("v_hw95"),
        flat("model"),
    )


@njit(cache=True)
def blend_region(P, S, bands, Wb, calb, cal95, codes, rr, cc, vcorr, vstd, vhw, model):
    """Per cell i of the region: the published mix ``sum_m W[b_i, m] P[m, i]``, its std
    ``sqrt(sum_m W cal S²)``, its 95 % half-width ``sqrt(sum_m W cal95 S²)`` and the code of the
    heaviest model (the first on ties), written into the layers at ``(rr[i], cc[i])``; returns
    the four (n,) arrays."""
    M, n = P.shape
    pub = np.empty(n)
    std = np.empty(n)
    hw = np.empty(n)
    code = np.empty(n, np.float32)
    for i in range(n):
        b = bands[i]
        acc = 0.0
        var = 0.0
        var95 = 0.0
        best = 0
        for m in range(M):
            w = Wb[b, m]
            acc += w * P[m, i]
            s2 = S[m, i] * S[m, i]
            var += w * calb[b, m] * s2
            var95 += w * cal95[b, m] * s2
            if w > Wb[b, best]:
                best = m
        pub[i] = acc
        std[i] = np.sqrt(var)
        hw[i] = np.sqrt(var95)
        code[i] = codes[best]
        vcorr[rr[i], cc[i]] = acc
        vstd[rr[i], cc[i]] = std[i]
        vhw[rr[i], cc[i]] = hw[i]
        model[rr[i], cc[i]] = code[i]
    return pub, std, hw, code
