"""Figures of the evaluation, like the paper's Fig. 5 (error vs distance, shaded standard error)
and Fig. 6 (error distributions per distance band with Wilcoxon significance marks)."""

from __future__ import annotations

import numpy as np

from roughsense.viz.figures import pyplot, save_figure


def plot_error_vs_distance(runs: dict, path=None, ax=None):
    """``runs``: {label: error_by_distance table}. Solid e_pc, dashed e_corrected, shaded SEM."""
    plt = pyplot()
    own = ax is None
    many = len(runs) > 3
    if own:
        fig, ax = plt.subplots(figsize=(11.5 if many else 7.5, 5.0 if many else 4.2))
    else:
        fig = ax.figure
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (label, df) in enumerate(runs.items()):
        if len(df) == 0:
            continue
        c = colors[i % len(colors)]
        d = df["distance"].to_numpy(float)
        for kind, ls in (("e_pc", "-"), ("e_corrected", "--")):
            m = df[f"{kind}_mean"].to_numpy(float)
            s = df[f"{kind}_sem"].to_numpy(float)
            name = "V_pc" if kind == "e_pc" else "V_corrected"
            ax.plot(d, m, ls, color=c, lw=1.6, label=f"{label}: {name}")
            ax.fill_between(d, m - s, m + s, color=c, alpha=0.18 if kind == "e_pc" else 0.10, lw=0)
    ax.set_xlabel("prediction distance [m]")
    ax.set_ylabel("mean absolute error vs V_imu")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    if many:  # keep the curves readable: the legend goes beside the axes
        ax.legend(fontsize=7, ncol=1, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    else:
        ax.legend(fontsize=8, ncol=2 if len(runs) > 1 else 1)
    ax.set_title("Prediction error against distance (shaded: standard error)")
    if path is None:
        return fig
    if own:
        return save_figure(fig, path)
    return fig


def plot_bands(runs: dict, path=None):
    """``runs``: {label: (pairs, bands)}. Box plots of e_pc / e_corrected per band, marks above."""
    plt = pyplot()
    n = len(runs)
    fig, axes = plt.subplots(1, n, figsize=(max(5.0, 4.6 * n), 4.2), squeeze=False)
    for ax, (label, (pairs, bands)) in zip(axes[0], runs.items()):
        data, pos, cols = [], [], []
        ticks, names = [], []
        for i, row in enumerate(bands.itertuples()):
            sel = pairs[(pairs["shift"] >= row.shift_from) & (pairs["shift"] <= row.shift_to)]
            data += [sel["e_pc"].to_numpy(), sel["e_corrected"].to_numpy()]
            pos += [3 * i, 3 * i + 1]
            cols += ["#4c72b0", "#dd8452"]
            ticks.append(3 * i + 0.5)
            names.append(f"{row.band}\n{row.shift_from}-{row.shift_to} cells\nn={row.n}")
        if not any(len(d) for d in data):
            ax.set_title(f"{label}: no pairs")
            continue
        bp = ax.boxplot(
            [d if len(d) else [np.nan] for d in data],
            positions=pos,
            widths=0.8,
            patch_artist=True,
            showfliers=False,
        )
        for patch, c in zip(bp["boxes"], cols):
            patch.set_facecolor(c)
            patch.set_alpha(0.75)
        top = max(float(np.nanpercentile(d, 97)) if len(d) else 0 for d in data)
        for i, row in enumerate(bands.itertuples()):
            ax.plot([3 * i, 3 * i + 1], [top * 1.06] * 2, color="k", lw=0.8)
            ax.text(3 * i + 0.5, top * 1.08, row.mark, ha="center", va="bottom", fontsize=9)
        ax.set_ylim(0, top * 1.25 + 1e-6)
        ax.set_xticks(ticks)
        ax.set_xticklabels(names, fontsize=8)
        ax.set_ylabel("absolute error")
        ax.set_title(label, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    from matplotlib.patches import Patch

    fig.legend(
        handles=[
            Patch(color="#4c72b0", alpha=0.75, label="e_pc (point cloud only)"),
            Patch(color="#dd8452", alpha=0.75, label="e_corrected (RLS)"),
        ],
        loc="upper center",
        ncol=2,
        fontsize=8,
        bbox_to_anchor=(0.5, 1.02),
    )
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    if path is None:
        return fig
    return save_figure(fig, path)


def plot_truth_agreement(est, true, spearman: float, title: str = "", path=None):
    """Scatter of the estimated V_pc_hat against the simulator's true cell roughness."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4.8, 4.4))
    ax.plot(np.asarray(true) * 100, np.asarray(est) * 100, ".", ms=3, alpha=0.5)
    hi = float(np.nanpercentile(np.r_[est, true], 99.5)) * 100
    ax.plot([0, hi], [0, hi], "k--", lw=0.8, label="y = x")
    ax.set_xlim(0, hi)
    ax.set_ylim(0, hi)
    ax.set_xlabel("true cell roughness (heightfield RMSE) [cm]")
    ax.set_ylabel("V_pc_hat from the simulated LiDAR map [cm]")
    ax.set_title(f"{title}\nSpearman rho = {spearman:.2f}, {len(est)} cells near the path", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    if path is None:
        return fig
    return save_figure(fig, path)


#: line styles of the models in the side-by-side figure
MODEL_STYLES = {
    "pc": ("#4c4c4c", "-"),
    "paper": ("#dd8452", "--"),
    "footprint": ("#55a868", ":"),
    "regression": ("#8172b3", "-."),
    "kriging": ("#937860", ":"),
    "full": ("#64b5cd", "-."),
    "corrected": ("#c44e52", "-"),
}


def plot_models(by_distance, models, title: str = "", path=None):
    """Every model side by side: mean error against prediction distance with shaded standard
    error (left), and per model the mean error, its band marks against V_pc and the
    calibration-free scores (right: a table)."""
    plt = pyplot()
    fig, (ax, tx) = plt.subplots(1, 2, figsize=(13.5, 4.8), gridspec_kw={"width_ratios": [1.25, 1.0]})
    d = by_distance["distance"].to_numpy(float)
    labels = dict(zip(models["model"], models["label"], strict=False)) if len(models) else {}
    for m in models["model"] if len(models) else []:
        if f"e_{m}_mean" not in by_distance:
            continue
        c, ls = MODEL_STYLES.get(m, ("k", "-"))
        mu = by_distance[f"e_{m}_mean"].to_numpy(float)
        se = by_distance[f"e_{m}_sem"].to_numpy(float)
        lw = 2.4 if m in ("pc", "corrected") else 1.3
        ax.plot(d, mu, ls, color=c, lw=lw, label=labels.get(m, m))
        ax.fill_between(d, mu - se, mu + se, color=c, alpha=0.10, lw=0)
    ax.set_xlabel("prediction distance [m]")
    ax.set_ylabel("mean absolute error vs V_imu")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(f"{title}: error against distance, every model (shaded: standard error)", fontsize=10)
    tx.axis("off")
    if len(models):
        cols = ["model", "mean err", "vs V_pc", "short", "medium", "long", "Spearman", "affine err"]
        cells = []
        for r in models.itertuples():
            cells.append(
                [
                    labels.get(r.model, r.model),
                    f"{r.e_mean:.3f}",
                    "-" if r.model == "pc" else f"{r.improvement_pct:+.0f} %",
                    str(getattr(r, "short", "-")),
                    str(getattr(r, "medium", "-")),
                    str(getattr(r, "long", "-")),
                    f"{r.spearman:.2f}",
                    f"{r.e_affine:.3f}",
                ]
            )
        t = tx.table(cellText=cells, colLabels=cols, loc="center", cellLoc="center")
        t.auto_set_font_size(False)
        t.set_fontsize(7.5)
        t.scale(1.0, 1.5)
        for (_row, j), cell in t.get_celld().items():
            cell.set_width(0.30 if j == 0 else 0.10)
        tx.set_title(
            "marks: Wilcoxon vs V_pc per band (*, **, ***: better; '(worse)': significantly worse); "
            "affine err: after the best affine map in hindsight",
            fontsize=7.5,
        )
    fig.tight_layout()
    if path is None:
        return fig
    return save_figure(fig, path)
