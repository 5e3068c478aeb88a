"""``roughsense demo``: the whole method on built-in simulated runs, in one call.

For each terrain and speed: simulate a Leo-Rover-like run (:mod:`roughsense.simulate`), write it
as a real ROS 2 bag with its ground truth, find the rover's own vibration line from the
stationary recording against the moving one (:func:`roughsense.core.spectrum.find_resonances`), replay
the bag through the online estimator (:func:`roughsense.app.pipeline.run_bag`) with the notch bands
found, evaluate the predictions against the later observations (:mod:`roughsense.app.evaluate`) and
compare V_pc with the true terrain roughness the simulator knows. A summary table (CSV and
Markdown, with the paper's figures beside ours) and the figures are written to ``outdir``.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from roughsense.config import Config, load_config
from roughsense.io import runfolder as rf
from roughsense.io.atomic import atomic_write_text
from roughsense.io.costmap_file import to_jsonable

#: The paper's overall mean errors (point cloud only -> corrected) and improvement, for reference.
PAPER = {"lunalab": (0.091, 0.049, 46), "lakeshore": (0.169, 0.045, 73), "mine": (0.109, 0.082, 25)}


@dataclass
class DemoResult:
    outdir: Path
    table: pd.DataFrame
    runs: dict = field(default_factory=dict)
    written: list[Path] = field(default_factory=list)


def demo_config(path: str | os.PathLike | None = None) -> Config:
    """The demo's config: the package defaults (the paper's settings; normalisation maxima fixed
    before any run was simulated, i.e. not calibrated to the simulated rover — the situation the
    online correction is for), or the user's file."""
    return load_config(path)


def truth_agreement(costmap, truth, max_distance: float | None = None, path_xy=None) -> dict:
    """Spearman and Pearson correlation of V_pc_hat with the simulator's true cell roughness over
    the cells where both are known (optionally within ``max_distance`` m of the driven path)."""
    from scipy.stats import pearsonr, spearmanr

    g = costmap.geometry
    xc, yc = g.centers()
    true = truth.lookup(xc.ravel(), yc.ravel(), "roughness").reshape(g.shape)
    est = costmap["v_pc_raw"].astype(float)
    ok = np.isfinite(true) & np.isfinite(est) & (costmap["filled"] < 0.5 if "filled" in costmap else True)
    if max_distance is not None and path_xy is not None and len(path_xy):
        from scipy.spatial import cKDTree

        d, _ = cKDTree(np.asarray(path_xy)[:, :2]).query(np.c_[xc.ravel(), yc.ravel()])
        ok &= d.reshape(g.shape) <= max_distance
    n = int(ok.sum())
    if n < 3:
        return {"n_cells": n, "spearman": np.nan, "pearson": np.nan}
    return {
        "n_cells": n,
        "spearman": float(spearmanr(est[ok], true[ok]).statistic),
        "pearson": float(pearsonr(est[ok], true[ok]).statistic),
        "est": est[ok],
        "true": true[ok],
    }


def run_one(
    outdir: Path,
    terrain: str,
    speed: float,
    seed: int,
    cfg: Config,
    fmt: str = "ros2",
    progress: bool | None = None,
    log=print,
    calibrated: bool = False,
) -> dict:
    """Simulate, write, find the notch, replay, evaluate one run; returns its summary row (with
    ``models``: one row per correction model and setting; ``calibrated`` also replays the bag
    with the normalisation maxima `roughsense calibrate` proposes from this run)."""
    from roughsense.app.evaluate import evaluate_run
    from roughsense.app.pipeline import run_bag
    from roughsense.core.spectrum import find_resonances
    from roughsense.simulate.rover import simulate_stationary
    from roughsense.simulate.run import simulate_run, write_run
    from roughsense.viz.plots_eval import plot_truth_agreement
    from roughsense.viz.plots_imu import plot_spectra

    d = Path(outdir)
    t0 = time.perf_counter()
    log(f"[{terrain} {speed:g} m/s] simulating the run (terrain, MID-360-like LiDAR, Leo-Rover-like IMU) ...")
    sim = simulate_run(terrain, speed=speed, seed=seed, progress=progress)
    paths = write_run(sim, d / rf.DEMO_SIM, fmt=fmt, stationary_seconds=20.0)
    t_sim = time.perf_counter() - t0
    # the rover's own vibration lines: stationary (wheels in the air) vs moving
    st = simulate_stationary(20.0, speed, seed, sim.rover, t0=sim.meta.get("t0", 0.0))
    res_spec = find_resonances(st.acc, sim.imu.acc, cfg.imu)
    plot_spectra(res_spec, title=f"{terrain} {speed:g} m/s: stationary vs moving", path=d / rf.SPECTRUM_PNG)
    bands = res_spec.bands
    run_cfg = cfg.replace(imu={"notch_bands": bands}) if bands else cfg
    log(
        f"[{terrain} {speed:g} m/s] rover lines found: "
        + (
            ", ".join(f"{c:.2f} Hz (width {w:.1f})" for c, w in bands)
            if bands
            else "none (config's bands kept)"
        )
    )
    t1 = time.perf_counter()
    log(f"[{terrain} {speed:g} m/s] replaying {paths['bag']} through the online estimator ...")
    res = run_bag(paths["bag"], run_cfg, outdir=d / rf.DEMO_RUN, progress=progress)
    t_run = time.perf_counter() - t1
    ev = evaluate_run(d / rf.DEMO_RUN, label=f"{terrain} {speed:g} m/s")
    ev.write(d / rf.DEMO_RUN)
    agree = truth_agreement(res.costmap, sim.truth, max_distance=cfg.grid.window / 2, path_xy=sim.driven_path)
    if agree["n_cells"] >= 3:
        plot_truth_agreement(
            agree["est"],
            agree["true"],
            agree["spearman"],
            title=f"{terrain} {speed:g} m/s",
            path=d / rf.VPC_VS_TRUTH_PNG,
        )
    model_rows = _model_rows(ev, terrain, speed, seed, "uncalibrated")
    if calibrated:
        from roughsense.app.calibrate import propose_maxima

        cal = propose_maxima(res.costmap)
        cal_cfg = run_cfg.replace(**cal.overrides())
        log(
            f"[{terrain} {speed:g} m/s] replaying with calibrated maxima pc_max = {cal.pc_max:.4f} m, "
            f"imu_max = {cal.imu_max:.3f} 1/s ..."
        )
        run_bag(paths["bag"], cal_cfg, outdir=d / "run_calibrated", progress=progress)
        ev_cal = evaluate_run(d / "run_calibrated", label=f"{terrain} {speed:g} m/s calibrated")
        ev_cal.write(d / "run_calibrated")
        model_rows += _model_rows(ev_cal, terrain, speed, seed, "calibrated")
    o = ev.overall
    tim = ev.timing.set_index("block")["mean_us"]
    marks = dict(zip(ev.bands["band"], ev.bands["mark"]))
    pvals = dict(zip(ev.bands["band"], ev.bands["p_value"]))
    row = {
        "terrain": terrain,
        "speed_ms": speed,
        "seed": seed,
        "updates": len(res.estimator.updates),
        "cells_observed": int(np.nansum(res.costmap["observed"])),
        "pairs": o["n"],
        "e_pc": o["e_pc_mean"],
        "e_corrected": o["e_corrected_mean"],
        "improvement_pct": o["improvement_pct"],
        "short": marks.get("short"),
        "medium": marks.get("medium"),
        "long": marks.get("long"),
        "p_short": pvals.get("short"),
        "p_medium": pvals.get("medium"),
        "p_long": pvals.get("long"),
        "alpha": res.estimator.rls.alpha,
        "beta": res.estimator.rls.beta,
        "spearman_vpc_true": agree["spearman"],
        "truth_cells": agree["n_cells"],
        "notch_hz": ";".join(f"{c:.2f}" for c, _ in bands),
        "prediction_us": float(tim.get("prediction", np.nan)),
        "correction_us": float(tim.get("correction", np.nan)),
        "sim_s": t_sim,
        "pipeline_s": t_run,
        "outdir": str(d),
        "cov68": ev.coverage.get("cov68", np.nan),
        "cov95": ev.coverage.get("cov95", np.nan),
        "models": model_rows,
    }
    log(
        f"[{terrain} {speed:g} m/s] mean error V_pc {row['e_pc']:.3f} -> V_corrected {row['e_corrected']:.3f} "
        f"({row['improvement_pct']:+.0f} %), Spearman(V_pc, true roughness) = {row['spearman_vpc_true']:.2f}"
    )
    return row


def _model_rows(ev, terrain: str, speed: float, seed: int, setting: str) -> list[dict]:
    rows = []
    for r in ev.models.to_dict(orient="records"):
        rows.append({"terrain": terrain, "speed_ms": speed, "seed": seed, "setting": setting, **r})
    if rows:
        rows[-1]["cov68"] = ev.coverage.get("cov68", np.nan)
        rows[-1]["cov95"] = ev.coverage.get("cov95", np.nan)
    return rows


def run_demo(
    outdir: str | os.PathLike = "roughsense-demo",
    terrains=("lunalab",),
    speeds=(0.3,),
    seed: int | list[int] = 0,
    cfg: Config | None = None,
    fmt: str = "ros2",
    progress: bool | None = None,
    log=print,
    calibrated: bool = False,
) -> DemoResult:
    """Run the demo for every terrain x speed; write ``summary.csv``, ``summary.md`` and figures."""
    from roughsense.app.evaluate import evaluate_run
    from roughsense.viz.plots_eval import plot_error_vs_distance

    cfg = cfg or demo_config()
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    rows, curves = [], {}
    seeds = [seed] if isinstance(seed, int) else list(seed)
    for sd in seeds:
        for terrain in terrains:
            for speed in speeds:
                d = out / (f"{terrain}_{speed:g}ms" + (f"_seed{sd}" if sd != 0 else ""))
                rows.append(run_one(d, terrain, float(speed), sd, cfg, fmt, progress, log, calibrated))
                curves[f"{terrain} {speed:g} m/s" + (f" seed {sd}" if sd else "")] = evaluate_run(
                    d / rf.DEMO_RUN
                ).by_distance
    models = pd.DataFrame([m for r in rows for m in r.pop("models")])
    table = pd.DataFrame(rows)
    res = DemoResult(out, table)
    res.written.append(atomic_write_text(out / rf.DEMO_SUMMARY_CSV, table.to_csv(index=False)))
    res.written.append(atomic_write_text(out / rf.DEMO_SUMMARY_MODELS_CSV, models.to_csv(index=False)))
    res.written.append(atomic_write_text(out / rf.DEMO_SUMMARY_MD, summary_markdown(table, models)))
    res.written.append(
        atomic_write_text(out / rf.DEMO_SUMMARY_JSON, json.dumps(to_jsonable(rows), indent=2, default=str))
    )
    res.written.append(plot_error_vs_distance(curves, path=out / rf.ERROR_VS_DISTANCE_PNG))
    return res


def summary_markdown(table: pd.DataFrame, models: pd.DataFrame | None = None) -> str:
    lines = [
        "| terrain | speed [m/s] | updates | mean e_pc | mean e_corrected | improvement | bands (short/med/long) "
        "| Spearman V_pc vs true roughness | alpha | beta | paper (e_pc -> e_corr, impr.) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        p = PAPER.get(r.terrain)
        ref = f"{p[0]:.3f} -> {p[1]:.3f} ({p[2]} %)" if p else ""
        lines.append(
            f"| {r.terrain} | {r.speed_ms:g} | {r.updates} | {r.e_pc:.3f} | {r.e_corrected:.3f} | "
            f"{r.improvement_pct:+.0f} % | {r.short} / {r.medium} / {r.long} | {r.spearman_vpc_true:.2f} | "
            f"{r.alpha:.2f} | {r.beta:.2f} | {ref} |"
        )
    text = (
        "\n".join(lines) + "\n\nBand marks: paired Wilcoxon signed-rank test of e_pc vs e_corrected "
        "(*** p<0.001, ** p<0.01, * p<0.05, n.s. not significant).\n"
    )
    if models is not None and len(models):
        text += "\n" + models_markdown(models)
    return text


def models_markdown(models: pd.DataFrame) -> str:
    """Every correction model side by side, one row per run and setting: improvement of the mean
    error over V_pc [%] per model; for the published V_corrected its band marks, Spearman, the
    error after the best affine map in hindsight, and the 68 / 95 % interval coverage."""
    side = [m for m in ("paper", "footprint", "regression", "kriging", "full") if m in set(models["model"])]
    out = []
    for setting, grp in models.groupby("setting", sort=False):
        out.append(f"### {setting} maxima\n")
        head = (
            "| run | seed | e_pc | "
            + " | ".join(side)
            + " | **published** | bands (s/m/l) | Spearman pc → pub | affine err pc → pub | cov 68/95 |"
        )
        out += [head, "|" + "---|" * (len(side) + 8)]
        for (terrain, speed, seed), g in grp.groupby(["terrain", "speed_ms", "seed"], sort=False):
            m = g.set_index("model")
            if "corrected" not in m.index:
                continue
            pub = m.loc["corrected"]
            cells = [f"{m.loc[k, 'improvement_pct']:+.0f} %" if k in m.index else "" for k in side]
            out.append(
                f"| {terrain} {speed:g} m/s | {seed} | {m.loc['pc', 'e_mean']:.3f} | "
                + " | ".join(cells)
                + f" | **{pub['improvement_pct']:+.0f} %** | {pub['short']} / {pub['medium']} / {pub['long']} | "
                f"{m.loc['pc', 'spearman']:.2f} → {pub['spearman']:.2f} | "
                f"{m.loc['pc', 'e_affine']:.3f} → {pub['e_affine']:.3f} | "
                f"{pub.get('cov68', np.nan):.2f} / {pub.get('cov95', np.nan):.2f} |"
            )
        out.append("")
    out.append(
        "Improvement: of the mean absolute error over V_pc alone, pooled over every (update, shift) "
        "pair. Bands: Wilcoxon of e_pc vs the published error. cov: fraction of observations inside "
        "V_corrected ± v_std (68 %) and ± v_hw95 (95 %).\n"
    )
    return "\n".join(out)
