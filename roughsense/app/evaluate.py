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


def pair_errors(
    updates: pd.DataFrame,
    predictions: pd.DataFrame,
    resolution: float,
    max_shift: int | None = None,
    min_shift: int = 1,
) -> pd.DataFrame:
    """One row per (update u, shift s) whose target cell was predicted at u and observed later:
    columns update, shift, distance, kx, ky, v_pc, v_corrected, v_imu, e_pc, e_corrected."""
    cols = ["update", "shift", "distance", "kx", "ky", "v_pc", "v_corrected", "v_imu", "e_pc", "e_corrected"]
    if updates is None or len(updates) == 0 or predictions is None or len(predictions) == 0:
        return pd.DataFrame(columns=cols)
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
        return pd.DataFrame(columns=cols)
    want = pd.concat(rows, ignore_index=True)
    pred = predictions[["update", "kx", "ky", "v_pc", "v_corrected"]]
    m = want.merge(pred, on=["update", "kx", "ky"], how="inner")
    m = m[np.isfinite(m["v_pc"]) & np.isfinite(m["v_corrected"])].copy()
    m["distance"] = m["shift"] * float(resolution)
    m["e_pc"] = (m["v_pc"] - m["v_imu"]).abs()
    m["e_corrected"] = (m["v_corrected"] - m["v_imu"]).abs()
    return m[cols].sort_values(["shift", "update"]).reset_index(drop=True)


def error_by_distance(pairs: pd.DataFrame) -> pd.DataFrame:
    """Mean and standard error of e_pc and e_corrected per shift / distance."""
    if len(pairs) == 0:
        return pd.DataFrame(
            columns=["shift", "distance", "n", "e_pc_mean", "e_pc_sem", "e_corrected_mean", "e_corrected_sem"]
        )
    g = pairs.groupby(["shift", "distance"])
    out = g.agg(
        n=("e_pc", "size"),
        e_pc_mean=("e_pc", "mean"),
        e_pc_std=("e_pc", "std"),
        e_corrected_mean=("e_corrected", "mean"),
        e_corrected_std=("e_corrected", "std"),
    ).reset_index()
    sq = np.sqrt(out["n"].clip(lower=1))
    out["e_pc_sem"] = (out.pop("e_pc_std") / sq).fillna(0.0)
    out["e_corrected_sem"] = (out.pop("e_corrected_std") / sq).fillna(0.0)
    return out


def band_edges(max_shift: int, edges: tuple[float, float] | None = None) -> tuple[float, float]:
    """Shift limits between short|medium and medium|long: thirds of the range unless given."""
    if edges is not None:
        return float(edges[0]), float(edges[1])
    return max_shift / 3.0, 2.0 * max_shift / 3.0


def significance_mark(p: float) -> str:
    if not np.isfinite(p):
        return "n/a"
    return "***" if p < 1e-3 else "**" if p < 1e-2 else "*" if p < 0.05 else "n.s."


def band_tests(pairs: pd.DataFrame, edges: tuple[float, float] | None = None) -> pd.DataFrame:
    """Per distance band: n, means, medians, and the paired Wilcoxon signed-rank test (two-sided;
    a significant band where the corrected error is the larger is marked "(worse)")."""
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
        e1, e2 = sel["e_pc"].to_numpy(), sel["e_corrected"].to_numpy()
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

    def plot_error_vs_distance(self, path=None, ax=None):
        from roughsense.viz.plots_eval import plot_error_vs_distance

        return plot_error_vs_distance({self.label or "run": self.by_distance}, path=path, ax=ax)

    def plot_bands(self, path=None):
        from roughsense.viz.plots_eval import plot_bands

        return plot_bands({self.label or "run": (self.pairs, self.bands)}, path=path)

    def to_dict(self) -> dict:
        return {
            "label": self.label,
            "overall": self.overall,
            "bands": self.bands.to_dict(orient="records"),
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
