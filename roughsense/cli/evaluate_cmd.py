"""``roughsense evaluate``: the paper's error-vs-distance analysis of a run folder."""

from __future__ import annotations

from pathlib import Path

HELP = "evaluate a run folder: prediction error vs distance, Wilcoxon tests per band, timing table"
DESCRIPTION = (
    "Pair each prediction made at update time with the later observation of that cell along the path "
    "actually driven; report mean error (and standard error) against prediction distance, short / "
    "medium / long bands with the paired Wilcoxon signed-rank test, the overall improvement and the "
    "per-block timing; write tables (CSV, JSON) and figures (like the paper's Fig. 5 and 6)."
)


def add_arguments(p):
    p.add_argument("outdir", metavar="OUTDIR", help="folder written by `roughsense run` or `roughsense demo`")
    p.add_argument("--max-shift", type=int, help="largest shift in cells (default: all logged)")
    p.add_argument(
        "--bands",
        nargs=2,
        type=float,
        metavar=("S1", "S2"),
        help="shift limits between short|medium and medium|long (default: thirds)",
    )
    p.add_argument("-o", "--output", metavar="DIR", help="where to write (default: OUTDIR)")


def run(args) -> int:
    check_options(args.max_shift, args.bands)
    report_evaluation(args.outdir, args.max_shift, args.bands, args.output)
    return 0


def check_options(max_shift, bands) -> None:
    """--max-shift a whole number of cells >= 1; --bands two finite limits, 0 < S1 < S2 (a NaN
    limit was a ValueError traceback, inverted or negative ones gave empty bands)."""
    import math

    from roughsense.errors import ConfigError

    if max_shift is not None and max_shift < 1:
        raise ConfigError(f"--max-shift {max_shift}: expected a number of cells >= 1")
    if bands is not None:
        s1, s2 = bands
        if not (math.isfinite(s1) and math.isfinite(s2) and 0 < s1 < s2):
            raise ConfigError(f"--bands {s1:g} {s2:g}: expected two finite shifts in cells, 0 < S1 < S2")


def report_evaluation(outdir, max_shift=None, bands=None, output=None):
    """Evaluate a run folder and write the ``eval_*`` files; into a run folder they are added as
    a whole (:func:`~roughsense.io.atomic.restaged`), its summary then naming them."""
    from roughsense.app.evaluate import evaluate_run
    from roughsense.io import runfolder as rf
    from roughsense.io.atomic import restaged

    ev = evaluate_run(outdir, max_shift=max_shift, edges=bands)
    o = ev.overall
    if o["n"] == 0:
        print(f"{outdir}: no prediction could be paired with a later observation (too short a run?)")
    else:
        print(
            f"mean error: V_pc {o['e_pc_mean']:.3f} -> V_corrected {o['e_corrected_mean']:.3f} "
            f"({o['improvement_pct']:+.0f} % improvement) over {o['n']} (prediction, observation) pairs"
        )
        for r in ev.bands.itertuples():
            print(
                f"  {r.band:6s} ({r.shift_from}-{r.shift_to} cells, n={r.n}): {r.e_pc_mean:.3f} -> "
                f"{r.e_corrected_mean:.3f}  Wilcoxon p = {r.p_value:.2g} {r.mark}"
            )
    dest = Path(output or outdir)
    if rf.is_run_folder(dest):  # added to the run as a whole: the folder is the run with or without them
        with restaged(dest) as stage:
            names = [p.name for p in ev.write(stage)]
            rf.list_in_summary(stage)
    else:
        names = [p.name for p in ev.write(dest)]
    for name in names:
        print(f"wrote {dest / name}")
    return ev
