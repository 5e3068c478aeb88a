"""``roughsense run``: replay a recorded bag through the online estimator."""

from __future__ import annotations

from roughsense.cli import ConfigChoices

HELP = "replay a ROS 1 / ROS 2 (sqlite3, mcap) bag: online RLS-corrected cost map, logs, timing"
DESCRIPTION = (
    "Replay a bag holding the IMU, a cloud (an accumulated SLAM map, or raw LiDAR scans accumulated "
    "here with the pose at each scan's stamp), the rover pose (TF or odometry) and its speed (cmd_vel, "
    "odometry twist or wheel joint states) through the online estimator, and write the global cost map "
    "(.npz, .png, .ply), the cell table, the update and prediction logs, the per-block timing table and "
    "the resolved config. Topics come from the config's bag: section; a configured topic missing from "
    "the bag is replaced by the bag's only topic of that type (and said so). A bag without a cloud "
    "topic runs IMU-only: the observed V_imu map along the driven path, no prediction. Ctrl-C or an "
    "error midway keeps the outputs of what was processed, flagged partial. The outputs are staged "
    "in a hidden folder and put in place of OUTDIR whole at the end; an earlier run there is "
    "replaced only with --force."
)


def add_arguments(p):
    p.add_argument("bag", metavar="BAG", help="ROS 1 .bag, ROS 2 bag folder / .db3, or .mcap")
    p.add_argument("--config", metavar="FILE", help="YAML file of config overrides (topics: bag: section)")
    p.add_argument(
        "--engine",
        choices=ConfigChoices("roughness", "engine"),
        metavar="ENGINE",
        help="plane-fit engine: %(choices)s (default: config)",
    )
    p.add_argument("--evaluate", action="store_true", help="also run the paper's evaluation on the result")
    p.add_argument("-o", "--output", metavar="OUTDIR", default="roughsense-run", help="output folder")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace an earlier run in OUTDIR (replaced whole, only once the new run is written)",
    )


def run(args) -> int:
    from roughsense.app.pipeline import RunInterrupted, StopSignals, run_bag
    from roughsense.config import load_config
    from roughsense.core.kernels.compile import compile_log
    from roughsense.errors import RunError

    cfg = load_config(args.config)
    # SIGINT / SIGTERM / SIGHUP only set a flag from here on (never an exception inside compiled
    # code): the replay stops at the next record, the outputs of what was processed are written,
    # and RunInterrupted carries the exit code (130 / 143 / 129) to roughsense.cli.main
    from roughsense.app import figure_process

    with StopSignals() as signals:
        # a second process imports matplotlib during the replay and draws the figures after it
        figure_process.start(args.bag)
        try:
            warm_kernels()
            snap = compile_log().snapshot()
            res = run_bag(
                args.bag, cfg, outdir=args.output, engine=args.engine, force=args.force, signals=signals
            )
        except RunInterrupted as e:
            if e.written and e.result is not None:
                print_report(e.result, args.output)
            raise
        except RunError as e:
            if e.result is not None:
                print_report(e.result, args.output)
            raise
        finally:
            figure_process.stop()
    print_report(res, args.output)
    seconds, count = compile_log().since(snap)
    if count:  # a code path the warm-up does not take (e.g. another engine)
        print(
            f"note: numba compiled {count} kernel(s) during the replay ({seconds:.1f} s): the timing table includes it"
        )
    if args.evaluate:  # added to the committed run as a whole (restaged), or not at all
        from roughsense.app.signals import RunInterrupted, reason
        from roughsense.cli.evaluate_cmd import report_evaluation

        try:
            report_evaluation(args.output)
        except RunInterrupted as e:
            raise RunInterrupted(
                e.signum,
                f"{reason(e.signum)} during the evaluation: the run's outputs are complete in "
                f"{args.output}, without the evaluation (roughsense evaluate {args.output} adds it)",
            ) from None
    return 0


def warm_kernels() -> None:
    """Load (or, on a cold numba cache, compile) the estimator's kernels before the replay, so
    that no compilation lands in the replay's timing table; say so when compilation happened."""
    import sys

    from roughsense.cli.warmup_cmd import warm

    seconds, count = warm(("run",))
    if count:
        print(
            f"note: compiled {count} numba kernel(s) first ({seconds:.1f} s, once after an install or "
            "upgrade; 'roughsense warmup' does it ahead): not in the timing table",
            file=sys.stderr,
        )


def print_report(res, outdir) -> None:
    from roughsense.io import runfolder as rf

    s = res.summary()
    t = res.timing
    for line in res.notes:
        print(f"note: {line}")
    if s["imu_only"]:
        print(
            f"{s['source']}: IMU-only run (no PointCloud2 topic): no prediction was possible; "
            f"{s['cells_observed']} cells observed along the driven path ({s['updates']} cell changes); "
            "the map holds V_imu" + ("  [PARTIAL]" if s["partial"] else "")
        )
        if s["n_problems"]:
            print(f"{s['n_problems']} problem(s) found in the data (see {rf.SUMMARY}), e.g.:")
            for p in s["problems"][:5]:
                print(f"  - {p}")
        print(f"outputs in {outdir}/ ({rf.COSTMAP}, {rf.MAPS_PNG}, {rf.CELLS}, {rf.TRAJECTORY}, ...)")
        return
    print(
        f"{s['source']}: {s['updates']} updates in {s['seconds']:.1f} s; {s['cells_known']} cells known, "
        f"{s['cells_observed']} observed; alpha = {s['alpha']:.3f}, beta = {s['beta']:.3f}"
        + ("  [PARTIAL]" if s["partial"] else "")
    )
    print(
        "time per update [us]:  "
        + "   ".join(f"{r.block} {r.mean_us:,.0f}" for r in t.itertuples() if r.mean_us == r.mean_us)
    )
    if s["n_problems"]:
        print(f"{s['n_problems']} problem(s) found in the data (see {rf.SUMMARY}), e.g.:")
        for p in s["problems"][:5]:
            print(f"  - {p}")
    names = (rf.COSTMAP, rf.MAPS_PNG, rf.UPDATES, rf.PREDICTIONS, rf.TIMING)
    print(f"outputs in {outdir}/ ({', '.join(names)}, ...)")
