"""``roughsense report``: one self-contained HTML report per run folder."""

from __future__ import annotations

HELP = "one self-contained HTML report per run (maps, 3D view, evaluation, RLS, timing, problems)"
DESCRIPTION = (
    "Write report.html into each run folder of OUTDIR (OUTDIR itself if it is a run folder, else every run "
    "folder below it, e.g. a demo's): the run's summary and settings, the maps, a 3D render, the evaluation "
    "(error against distance, distance bands with Wilcoxon marks, the correction models), the RLS trace, the "
    "timing table and every problem found. One file per run, images embedded: it opens anywhere and can be "
    "mailed. Figures missing from the folder are drawn from its data; nothing else in the folder changes."
)


def add_arguments(p):
    p.add_argument("outdir", metavar="OUTDIR", help="a run folder, or a folder holding run folders")
    p.add_argument("-o", "--output", metavar="FILE", help="write here instead (one run folder only)")
    p.add_argument(
        "--no-3d", action="store_true", help="leave the 3D render out (no offscreen renderer needed)"
    )


def run(args) -> int:
    from roughsense.app.report import find_runs, write_report
    from roughsense.errors import ArgumentError
    from roughsense.io import runfolder as rf
    from roughsense.io.atomic import restaged

    runs = find_runs(args.outdir)
    if args.output and len(runs) > 1:
        raise ArgumentError(f"-o names one file but {args.outdir} holds {len(runs)} runs: leave -o out")
    for r in runs:
        if args.output:
            out = write_report(r, args.output, render_3d=not args.no_3d)
        else:  # added to the run folder as a whole, its summary naming it (every file of the run)
            with restaged(r) as stage:
                write_report(r, stage / rf.REPORT_HTML, render_3d=not args.no_3d)
                rf.list_in_summary(stage)
            out = r / rf.REPORT_HTML
        print(f"wrote {out}")
    return 0
