"""The paper's evaluation: prediction error against prediction distance (Sec. IV-C).

For each update ``u`` the rover enters cell ``c_u``; the cells it enters afterwards,
``c_{u+1}, c_{u+2}, ...``, are the path actually driven. For each shift ``s`` the prediction made
*at update u* for the cell ``c_{u+s}`` (V_pc and V_corrected, from the prediction log) is compared
with that cell's later observation (V_imu of that visit, made when the rover leaves it):

    e_pc = |V_pc - V_imu|,   e_corrected = |V_corrected - V_imu|

The shift is converted to a distance with the grid resolution (``d = s * resolution``, as in the
paper). Results: mean and standard error per distance, short / medium / long distance bands (the
shift range cut in thirds unless given) with the paired Wilcoxon signed-rank test
(``scipy.stats.wilcoxon``) of e_pc against e_corrected, the overall means and the improvement in
percent, and the per-block timing table.

    >>> ev = evaluate_run("out/")          # a folder written by `roughsense run` / `demo`
    >>> ev.overall                          # mean e_pc, mean e_corrected, improvement %
    >>> ev.plot_error_vs_distance("fig5.png"); ev.plot_bands("fig6.png")
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from roughsense.errors import InputFileError
from roughsense.io import runfolder as rf

BANDS = ("short", "medium", "long")


#: model columns of the prediction log besides v_pc / v_corrected (absent ones are skipped)
MODEL_COLUMNS = ("v_paper", "v_footprint", "v_regression", "v_kriging", "v_full")


def model_names(pairs: pd.DataFrame) -> list[str]:
    """Models evaluated in ``pairs``: 'pc', then each side-by-side model, then 'corrected' (published)."""
    side = [c[2:] for c in MODEL_COLUMNS if f"e_{c[2:]}" in pairs.columns]
    return ["pc", *side, "corrected"]


def pair_errors(
    updates: pd.DataFrame,
    predictions: pd.DataFrame,
    resolution: float,
    max_shift: int | None = None,
    min_shift: int = 1,
) -> pd.DataFrame:
    """One row per (update u, shift s) whose target cell was predicted at u and observed later:
    columns update, shift, distance, kx, ky, v_pc, v_corrected, v_imu, e_pc, e_corrected, and for
    each other model column of the log (v_paper, v_footprint, ...) its value and error e_<model>;
    v_std and model when logged."""
    cols = ["update", "shift", "distance", "kx", "ky", "v_pc", "v_corrected", "v_imu", "e_pc", "e_corrected"]
    extra = [
        c
        for c in (*MODEL_COLUMNS, "v_std", "v_hw95", "model")
        if predictions is not None and c in predictions
    ]
    if updates is None or len(updates) == 0 or predictions is None or len(predictions) == 0:
        return pd.DataFrame(columns=cols + extra)
    upd = updates.sort_values("index").reset_index(drop=True)
    idx = upd["index"].to_numpy()
    if not np.array_equal(idx, np.arange(idx.size)):
        raise InputFileError("update log: 'index' must run 0, 1, 2, ... without gaps")
    kx = upd["kx"].to_numpy(np.int64)
    ky = upd["ky"].to_numpy(np.int64)
    n = idx.size
    # observation of visit u (cell c_u) is made at update u + 1, when the rover leaves it
    obs = np.full(n, np.nan)
    if n > 1:
        nxt = upd.iloc[1:]
        same = (nxt["left_kx"].to_numpy(float) == kx[:-1]) & (nxt["left_ky"].to_numpy(float) == ky[:-1])
        obs[:-1] = np.where(same, nxt["v_imu"].to_numpy(float), np.nan)
    smax = n - 1 if max_shift is None else min(int(max_shift), n - 1)
    rows = []
    for s in range(max(min_shift, 0), smax + 1):
        u = np.arange(0, n - s)
        tgt = u + s
        ok = np.isfinite(obs[tgt])
        if ok.any():
            rows.append(
                pd.DataFrame(
                    {"update": u[ok], "shift": s, "kx": kx[tgt[ok]], "ky": ky[tgt[ok]], "v_imu": obs[tgt[ok]]}
                )
            )
    if not rows:
        return pd.DataFrame(columns=cols + extra)
    want = pd.concat(rows, ignore_index=True)
    pred = predictions[["update", "kx", "ky", "v_pc", "v_corrected", *extra]]
    m = want.merge(pred, on=["update", "kx", "ky"], how="inner")
    m = m[np.isfinite(m["v_pc"]) & np.isfinite(m["v_corrected"])].copy()
    m["distance"] = m["shift"] * float(resolution)
    m["e_pc"] = (m["v_pc"] - m["v_imu"]).abs()
    m["e_corrected"] = (m["v_corrected"] - m["v_imu"]).abs()
    errs = []
    for c in MODEL_COLUMNS:
        if c in m:
            m[f"e_{c[2:]}"] = (m[c] - m["v_imu"]).abs()
            errs.append(f"e_{c[2:]}")
    return m[cols + extra + errs].sort_values(["shift", "update"]).reset_index(drop=True)


def error_by_distance(pairs: pd.DataFrame) -> pd.DataFrame:
    """Mean and standard error of every model's error per shift / distance (columns
    e_<model>_mean, e_<model>_sem, with e_pc and e_corrected always present)."""
    names = model_names(pairs) if len(pairs) else ["pc", "corrected"]
    base = ["shift", "distance", "n"] + [f"e_{m}_{k}" for m in names for k in ("mean", "sem")]
    if len(pairs) == 0:
        return pd.DataFrame(columns=base)
    g = pairs.groupby(["shift", "distance"])
    out = g.size().rename("n").reset_index()
    sq = np.sqrt(out["n"].clip(lower=1)).to_numpy()
    for m in names:
        agg = g[f"e_{m}"].agg(["mean", "std"]).reset_index(drop=True)
        out[f"e_{m}_mean"] = agg["mean"].to_numpy()
        out[f"e_{m}_sem"] = np.nan_to_num(agg["std"].to_numpy() / sq, nan=0.0)
    return out[base]


def band_edges(max_shift: int, edges: tuple[float, float] | None = None) -> tuple[float, float]:
    """Shift limits between short|medium and medium|long: thirds of the range unless given."""
    if edges is not None:
        return float(edges[0]), float(edges[1])
    return max_shift / 3.0, 2.0 * max_shift / 3.0


def significance_mark(p: float) -> str:
    if not np.isfinite(p):
        return "n/a"
    return "***" if p < 1e-3 else "**" if p < 1e-2 else "*" if p < 0.05 else "n.s."


def band_tests(
    pairs: pd.DataFrame, edges: tuple[float, float] | None = None, model: str = "corrected"
) -> pd.DataFrame:
    """Per distance band: n, means, medians, and the paired Wilcoxon signed-rank test (two-sided)
    of e_pc against the model's error (``model``: 'corrected' = the published V_corrected, or a
    side-by-side model such as 'paper'); a significant band where the model's error is the larger
    is marked "(worse)". The columns keep the names e_corrected_* for any model."""
    from scipy.stats import wilcoxon

    rows = []
    if len(pairs) == 0:
        return pd.DataFrame(
            columns=[
                "band",
                "shift_from",
                "shift_to",
                "n",
                "e_pc_mean",
                "e_corrected_mean",
                "e_pc_median",
                "e_corrected_median",
                "improvement_pct",
                "wilcoxon_stat",
                "p_value",
                "mark",
            ]
        )
    smax = int(pairs["shift"].max())
    lo, hi = band_edges(smax, edges)
    limits = {"short": (0, lo), "medium": (lo, hi), "long": (hi, np.inf)}
    for name in BANDS:
        a, b = limits[name]
        sel = (
            pairs[(pairs["shift"] > a) & (pairs["shift"] <= b)]
            if name != "short"
            else pairs[pairs["shift"] <= b]
        )
        e1, e2 = sel["e_pc"].to_numpy(), sel[f"e_{model}"].to_numpy()
        stat = p = np.nan
        if e1.size >= 2 and np.any(e1 != e2):
            r = wilcoxon(e1, e2)
            stat, p = float(r.statistic), float(r.pvalue)
        m1 = float(e1.mean()) if e1.size else np.nan
        m2 = float(e2.mean()) if e2.size else np.nan
        worse = bool(e1.size) and float(np.median(e2 - e1)) > 0
        rows.append(
            {
                "band": name,
                "shift_from": int(np.floor(a)) + 1 if name != "short" else int(pairs["shift"].min()),
                "shift_to": int(min(np.floor(b), smax)),
                "n": int(e1.size),
                "e_pc_mean": m1,
                "e_corrected_mean": m2,
                "e_pc_median": float(np.median(e1)) if e1.size else np.nan,
                "e_corrected_median": float(np.median(e2)) if e2.size else np.nan,
                "improvement_pct": 100.0 * (m1 - m2) / m1 if e1.size and m1 > 0 else np.nan,
                "wilcoxon_stat": stat,
                "p_value": p,
                "mark": significance_mark(p) + (" (worse)" if worse and np.isfinite(p) and p < 0.05 else ""),
            }
        )
    return pd.DataFrame(rows)


def overall(pairs: pd.DataFrame) -> dict:
    """Mean errors over every (update, shift) pair and the improvement in percent."""
    if len(pairs) == 0:
        return {"n": 0, "e_pc_mean": np.nan, "e_corrected_mean": np.nan, "improvement_pct": np.nan}
    m1, m2 = float(pairs["e_pc"].mean()), float(pairs["e_corrected"].mean())
    return {
        "n": int(len(pairs)),
        "e_pc_mean": m1,
        "e_corrected_mean": m2,
        "improvement_pct": 100.0 * (m1 - m2) / m1 if m1 > 0 else np.nan,
    }


MODEL_LABELS = {
    "pc": "V_pc alone",
    "paper": "paper (alpha V_pc + beta)",
    "footprint": "footprint line",
    "regression": "regression",
    "kriging": "paper + kriging",
    "full": "regression + kriging",
    "corrected": "published V_corrected",
}


def hindsight_affine_error(pred: np.ndarray, obs: np.ndarray) -> float:
    """Mean absolute error after the best affine map ``a pred + b`` (least squares, fitted in
    hindsight on the same pairs, clipped to [0, 1]): a calibration-free score of a model."""
    pred = np.asarray(pred, float)
    obs = np.asarray(obs, float)
    if pred.size < 3:
        return np.nan
    A = np.c_[pred, np.ones_like(pred)]
    (a, b), *_ = np.linalg.lstsq(A, obs, rcond=None)
    return float(np.mean(np.abs(np.clip(a * pred + b, 0.0, 1.0) - obs)))


def model_table(pairs: pd.DataFrame, edges: tuple[float, float] | None = None) -> pd.DataFrame:
    """One row per model: mean error ± standard error, improvement over V_pc [%], the Wilcoxon
    mark of each band against V_pc, Spearman correlation of prediction with observation, and the
    mean error after the best affine map fitted in hindsight (ranking vs scale errors)."""
    from scipy.stats import spearmanr

    rows = []
    if len(pairs) == 0:
        return pd.DataFrame(columns=["model", "label", "n", "e_mean", "e_sem", "improvement_pct"])
    e_pc = float(pairs["e_pc"].mean())
    aff_pc = hindsight_affine_error(pairs["v_pc"], pairs["v_imu"])
    for m in model_names(pairs):
        col = "v_pc" if m == "pc" else f"v_{m}" if m != "corrected" else "v_corrected"
        e = pairs[f"e_{m}"].to_numpy(float)
        pred = pairs[col].to_numpy(float)
        ok = np.isfinite(e)
        row = {
            "model": m,
            "label": MODEL_LABELS.get(m, m),
            "n": int(ok.sum()),
            "e_mean": float(e[ok].mean()) if ok.any() else np.nan,
            "e_sem": float(e[ok].std(ddof=1) / np.sqrt(ok.sum())) if ok.sum() > 1 else np.nan,
        }
        row["improvement_pct"] = 100.0 * (e_pc - row["e_mean"]) / e_pc if e_pc > 0 else np.nan
        if m != "pc":
            bt = band_tests(pairs, edges, m)
            for r in bt.itertuples():
                row[r.band] = r.mark
                row[f"p_{r.band}"] = r.p_value
                row[f"improvement_{r.band}_pct"] = r.improvement_pct
        else:
            for b in BANDS:
                row[b] = "-"
        obs = pairs["v_imu"].to_numpy(float)
        okp = ok & np.isfinite(pred)
        sp = spearmanr(pred[okp], obs[okp]).statistic if okp.sum() > 2 and np.ptp(pred[okp]) > 0 else np.nan
        row["spearman"] = float(sp)
        row["e_affine"] = hindsight_affine_error(pred[okp], obs[okp])
        row["improvement_affine_pct"] = (
            100.0 * (aff_pc - row["e_affine"]) / aff_pc if aff_pc and np.isfinite(aff_pc) else np.nan
        )
        rows.append(row)
    return pd.DataFrame(rows)


def coverage(pairs: pd.DataFrame) -> dict:
    """How often the observation falls inside the published 68 % / 95 % intervals
    (``v_corrected ± v_std`` and ``± v_hw95``; ``± 1.96 v_std`` for a log without ``v_hw95``)."""
    if len(pairs) == 0 or "v_std" not in pairs:
        return {"n": 0, "cov68": np.nan, "cov95": np.nan}
    s = pairs["v_std"].to_numpy(float)
    h = pairs["v_hw95"].to_numpy(float) if "v_hw95" in pairs else 1.96 * s
    e = pairs["e_corrected"].to_numpy(float)
    ok = np.isfinite(s) & np.isfinite(h) & np.isfinite(e)
    if not ok.any():
        return {"n": 0, "cov68": np.nan, "cov95": np.nan}
    return {
        "n": int(ok.sum()),
        "cov68": float(np.mean(e[ok] <= s[ok])),
        "cov95": float(np.mean(e[ok] <= h[ok])),
        "median_std": float(np.median(s[ok])),
        "median_hw95": float(np.median(h[ok])),
    }


def timing_summary(updates: pd.DataFrame) -> pd.DataFrame:
    """Per-block time per update [us], mean and std (the paper's Table I), from the update log."""
    rows = []
    upd = updates[updates["left_kx"].notna()] if "left_kx" in updates else updates
    for col in [c for c in updates.columns if c.endswith("_us")]:
        v = upd[col].to_numpy(float)
        v = v[np.isfinite(v)]
        rows.append(
            {
                "block": col[:-3],
                "n": int(v.size),
                "mean_us": float(v.mean()) if v.size else np.nan,
                "std_us": float(v.std()) if v.size else np.nan,
            }
        )
    tot = sum(r["mean_us"] for r in rows if np.isfinite(r["mean_us"]))
    rows.append({"block": "total", "n": int(len(upd)), "mean_us": tot, "std_us": np.nan})
    return pd.DataFrame(rows)


@dataclass
class Evaluation:
    """Everything the paper reports for one run (or several pooled)."""

    pairs: pd.DataFrame
    by_distance: pd.DataFrame
    bands: pd.DataFrame
    overall: dict
    timing: pd.DataFrame
    label: str = ""
    meta: dict = field(default_factory=dict)
    models: pd.DataFrame = field(default_factory=pd.DataFrame)
    coverage: dict = field(default_factory=dict)

    def plot_error_vs_distance(self, path=None, ax=None):
        from roughsense.viz.plots_eval import plot_error_vs_distance

        return plot_error_vs_distance({self.label or "run": self.by_distance}, path=path, ax=ax)

    def plot_models(self, path=None):
        """Every model's mean error against distance (shaded SEM) and its band marks."""
        from roughsense.viz.plots_eval import plot_models

        return plot_models(self.by_distance, self.models, title=self.label, path=path)

    def plot_bands(self, path=None):
        from roughsense.viz.plots_eval import plot_bands

        return plot_bands({self.label or "run": (self.pairs, self.bands)}, path=path)

    def to_dict(self) -> dict:
        return {
            "label": self.label,
            "overall": self.overall,
            "bands": self.bands.to_dict(orient="records"),
            "models": self.models.to_dict(orient="records"),
            "coverage": self.coverage,
            "timing": self.timing.to_dict(orient="records"),
            **self.meta,
        }

    def write(self, outdir: str | os.PathLike, prefix: str = "eval") -> list[Path]:
        from roughsense.io.atomic import atomic_write_text
        from roughsense.io.costmap_file import to_jsonable

        out = Path(outdir)
        out.mkdir(parents=True, exist_ok=True)
        w = []
        for name, df in (
            ("pairs", self.pairs),
            ("error_vs_distance", self.by_distance),
            ("bands", self.bands),
            ("models", self.models),
            ("timing", self.timing),
        ):
            p = out / rf.eval_file(f"{name}.csv", prefix)
            atomic_write_text(p, df.to_csv(index=False))
            w.append(p)
        p = out / rf.eval_file("summary.json", prefix)
        atomic_write_text(p, json.dumps(to_jsonable(self.to_dict()), indent=2, default=str))
        w.append(p)
        if len(self.pairs):
            w.append(self.plot_error_vs_distance(out / rf.eval_file("error_vs_distance.png", prefix)))
            w.append(self.plot_bands(out / rf.eval_file("bands.png", prefix)))
            if len(self.models) > 2:
                w.append(self.plot_models(out / rf.eval_file("models.png", prefix)))
        return w


def evaluate(
    updates: pd.DataFrame,
    predictions: pd.DataFrame,
    resolution: float,
    max_shift: int | None = None,
    edges: tuple[float, float] | None = None,
    label: str = "",
) -> Evaluation:
    """Evaluate one run from its update log and prediction log (as the estimator writes them)."""
    pairs = pair_errors(updates, predictions, resolution, max_shift)
    return Evaluation(
        pairs,
        error_by_distance(pairs),
        band_tests(pairs, edges),
        overall(pairs),
        timing_summary(updates),
        label,
        models=model_table(pairs, edges),
        coverage=coverage(pairs),
    )


def read_run(outdir: str | os.PathLike) -> tuple[pd.DataFrame, pd.DataFrame, float]:
    """The update log, prediction log and grid resolution of a run folder."""
    d = Path(outdir)
    if not d.is_dir():
        raise InputFileError(
            f"run folder {d} does not exist (expected the output folder of `roughsense run`)"
        )
    need = {"updates": d / rf.UPDATES, "predictions": d / rf.PREDICTIONS, "config": d / rf.CONFIG}
    missing = [str(p.name) for p in need.values() if not p.is_file()]
    if missing:
        raise InputFileError(
            f"run folder {d} lacks {', '.join(missing)} (expected the output of `roughsense run`)"
        )
    from roughsense.config import load_config

    try:
        upd = pd.read_csv(need["updates"])
        pred = pd.read_csv(need["predictions"])
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise InputFileError(f"{d}: the update or prediction log is not a readable CSV: {e}") from None
    for name, df, cols in (
        (rf.UPDATES, upd, ("index", "kx", "ky", "left_kx", "left_ky", "v_imu")),
        (rf.PREDICTIONS, pred, ("update", "kx", "ky", "v_pc", "v_corrected")),
    ):
        lack = [c for c in cols if c not in df.columns]
        if lack:
            raise InputFileError(f"{d / name}: missing column(s) {', '.join(lack)}")
    return upd, pred, load_config(need["config"]).grid.resolution


def evaluate_run(
    outdir: str | os.PathLike, max_shift: int | None = None, edges=None, label: str = ""
) -> Evaluation:
    """Evaluate a run folder written by :meth:`roughsense.app.pipeline.RunResult.write`."""
    upd, pred, res = read_run(outdir)
    return evaluate(upd, pred, res, max_shift, edges, label or Path(outdir).name)
