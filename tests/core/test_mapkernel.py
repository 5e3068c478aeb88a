"""The compiled whole-map correction against the numpy expression it replaces, bit for bit."""

import numpy as np
import pytest

from roughsense.core.models import mapkernel as mk


def _layers(seed=0, shape=(40, 57)):
    rng = np.random.default_rng(seed)
    f32 = np.float32
    v = rng.uniform(0, 0.6, shape).astype(f32)
    v[rng.uniform(size=shape) < 0.3] = np.nan
    fm = (v + rng.normal(0, 0.05, shape)).astype(f32)
    fm[rng.uniform(size=shape) < 0.05] = np.nan  # footprint unknown in places
    fx = (fm + 0.1).astype(f32)
    kr = rng.normal(0, 0.2, shape).astype(f32)
    kr[rng.uniform(size=shape) < 0.6] = np.nan
    out = {k: np.full(shape, 7.0, f32) for k in ("v_paper", "v_corrected", "v_std", "v_hw95", "model")}
    return {"v_pc": v, "fp_mean": fm, "fp_max": fx, "kr_full": kr, **out}


def _reference(L, a, b, kind, coef, use, kr, std, code, hw95):
    """The numpy array expression (float32, numpy's order of operations)."""
    f = np.float32
    v = L["v_pc"]
    paper = np.clip(v * f(a) + f(b), 0, 1)
    if kind == mk.PC:
        out = v.copy()
    elif kind == mk.PAPER:
        out = paper.copy()
    else:
        out = np.full(v.shape, f(coef[0]), f)
        for bit, name, w in (
            (mk.USE_V, "v_pc", coef[1]),
            (mk.USE_M, "fp_mean", coef[2]),
            (mk.USE_X, "fp_max", coef[3]),
        ):
            if use & bit:
                out += f(w) * L[name]
        out = np.clip(out, 0, 1)
    if kr is not None:
        out = np.clip(out + np.nan_to_num(L[kr], nan=0.0), 0, 1)
    out = np.where(np.isnan(out) & np.isfinite(v), paper, out)
    const = lambda c: v * f(0) + f(c)  # noqa: E731
    return paper, out, const(std), const(hw95), const(code)


@pytest.mark.parametrize(
    ("kind", "coef", "use", "kr"),
    [
        (mk.PC, (0, 0, 0, 0), 0, None),
        (mk.PAPER, (0, 0, 0, 0), 0, None),
        (mk.PAPER, (0, 0, 0, 0), 0, "kr_full"),  # the paper's line + kriged residuals
        (mk.LINEAR, (0.1, 0.0, 1.3, 0.0), mk.USE_M, None),  # footprint line
        (mk.LINEAR, (0.05, 0.7, 0.4, -0.2), mk.USE_V | mk.USE_M | mk.USE_X, "kr_full"),  # full
    ],
)
def test_compiled_pass_equals_the_array_expression(kind, coef, use, kr):
    L = _layers()
    mk.correct_map_layers(L, 1.7, 0.12, kind, coef, use, kr, std=0.21, code=3.0, hw95=0.55)
    ref = _reference(L, 1.7, 0.12, kind, coef, use, kr, 0.21, 3.0, 0.55)
    for name, r in zip(("v_paper", "v_corrected", "v_std", "v_hw95", "model"), ref, strict=True):
        np.testing.assert_array_equal(L[name], r, err_msg=name)
    assert np.isnan(L["v_corrected"][np.isnan(L["v_pc"])]).all()
    assert np.isfinite(L["v_corrected"][np.isfinite(L["v_pc"])]).all()


def test_layers_must_be_contiguous_float32():
    L = _layers()
    L["v_std"] = L["v_std"].astype(np.float64)
    with pytest.raises(ValueError, match="v_std"):
        mk.correct_map_layers(L, 1.0, 0.0, mk.PC)


def test_blend_region_mix_std_and_95_half_width_by_hand():
    """Two models, one cell in band 0 with weights (0.25, 0.75): the mix, sqrt(sum w cal S²) and
    sqrt(sum w cal95 S²) computed by hand; the heaviest model's code."""
    P = np.array([[0.2], [0.6]])
    S = np.array([[0.1], [0.3]])
    Wb = np.array([[0.25, 0.75]])
    cal = np.array([[1.5, 0.5]])
    cal95 = np.array([[6.0, 3.0]])
    layers = {k: np.full((2, 2), np.nan, np.float32) for k in ("v", "s", "h", "m")}
    pub, std, hw, code = mk.blend_region(
        P,
        S,
        np.array([0]),
        Wb,
        cal,
        cal95,
        np.array([0.0, 4.0], np.float32),
        np.array([1]),
        np.array([0]),
        layers["v"],
        layers["s"],
        layers["h"],
        layers["m"],
    )
    assert pub[0] == pytest.approx(0.25 * 0.2 + 0.75 * 0.6)
    assert std[0] == pytest.approx(np.sqrt(0.25 * 1.5 * 0.01 + 0.75 * 0.5 * 0.09))
    assert hw[0] == pytest.approx(np.sqrt(0.25 * 6.0 * 0.01 + 0.75 * 3.0 * 0.09))
    assert code[0] == 4.0 and layers["h"][1, 0] == pytest.approx(hw[0]) and np.isnan(layers["h"][0, 0])
