"""``roughsense live``: join a ROS 2 graph over DDS, publish the corrected cost map while the rover drives."""

from __future__ import annotations

from roughsense.cli import RegistryChoices

HELP = "live on the rover: ROS 2 topics over DDS in, the corrected cost map out (no ROS install)"
DESCRIPTION = (
    "Join a ROS 2 graph over DDS (Cyclone DDS; domain id from the config's live.domain_id or "
    "ROS_DOMAIN_ID; network settings from CYCLONEDDS_URI), subscribe to the IMU, cloud (map or scans), "
    "TF / odometry and speed topics of the config's bag: section with the QoS ROS 2 publishers use, "
    "feed them to the same online estimator as `roughsense run`, and publish the corrected map as "
    "nav_msgs/OccupancyGrid and grid_map_msgs/GridMap (reliable, transient local) at most "
    "live.publish_rate times a second. Ctrl-C or SIGTERM (or --duration) stops it and writes the "
    "outputs of `roughsense run` for what was received (flagged partial when stopped by a signal), "
    "plus the latency of every update (live_latency.csv, live_timing.csv) and per-topic counts and "
    "drops (live_topics.csv). Needs the live extra: pip install 'roughsense[live]'."
)


def add_arguments(p):
    p.add_argument(
        "--config", metavar="FILE", help="YAML file of config overrides (topics: bag:, DDS: live:)"
    )
    p.add_argument("-o", "--output", metavar="OUTDIR", default="roughsense-live", help="output folder")
    p.add_argument(
        "--record",
        metavar="BAG",
        help="also write the messages received as a ROS 2 bag (BAG.mcap, else a sqlite3 bag folder) "
        "that `roughsense run` replays",
    )
    p.add_argument(
        "--duration",
        metavar="S",
        type=float,
        help="stop S seconds after the first message arrives (default: run until Ctrl-C / SIGTERM)",
    )
    p.add_argument("--domain-id", metavar="N", type=int, help="DDS domain id (overrides live.domain_id)")
    p.add_argument(
        "--loopback",
        action="store_true",
        help="this machine only: DDS on the loopback interface, multicast off (unless CYCLONEDDS_URI is set)",
    )
    p.add_argument(
        "--engine",
        choices=RegistryChoices("roughsense.core.roughness", "ENGINES"),
        metavar="ENGINE",
        help="plane-fit engine: %(choices)s (default: config)",
    )
    p.add_argument("--no-plots", action="store_true", help="do not draw the figures at the end")


def run(args) -> int:
    import os

    from roughsense.config import load_config
    from roughsense.errors import RunError
    from roughsense.live.dds import loopback_config, require_cyclonedds

    require_cyclonedds()
    cfg = load_config(args.config)
    if args.domain_id is not None:
        cfg = cfg.replace(live={"domain_id": args.domain_id})
    if args.loopback and not os.environ.get("CYCLONEDDS_URI"):
        os.environ["CYCLONEDDS_URI"] = loopback_config()
    from roughsense.app.live import run_live

    def started(node) -> None:
        print(f"joined DDS domain {node.domain_id}; subscribed to:", flush=True)
        for c in node.source.connections:
            print(f"  {c.topic}  ({c.msgtype}; {c.qos.describe()})")
        print("publishing: " + ", ".join(f"{t} ({m})" for t, m in node.publisher.topics().items()))
        until = f"for {args.duration:g} s after the first message" if args.duration else "until Ctrl-C"
        print(f"running {until}", flush=True)

    try:
        res = run_live(
            cfg,
            outdir=args.output,
            record=args.record,
            duration=args.duration,
            engine=args.engine,
            on_start=started,
            plots=not args.no_plots,
        )
    except RunError as e:
        if e.result is not None:
            print_live_report(e.result, args.output)
        raise
    print_live_report(res, args.output)
    if res.signum is not None:  # stopped by a signal: its exit code (130 / 143 / 129)
        from roughsense.app.signals import RunInterrupted, reason

        where = f" in {args.output}" if args.output else ""
        raise RunInterrupted(
            res.signum,
            f"{reason(res.signum)}: the outputs of what was received are{where} (flagged partial)",
            res,
            written=True,
        )
    return 0


def print_live_report(res, outdir) -> None:
    from roughsense.cli.run_cmd import print_report

    lv = res.live
    if res.partial:
        print(f"stopped: {res.reason}; outputs of what was received written (flagged partial)")
    elif lv.get("stopped_by"):
        print(f"stopped: {lv['stopped_by']}")
    print_report(res, outdir)
    n = {t: v["messages"] for t, v in lv.get("topics", {}).items()}
    print("received: " + ", ".join(f"{t} {k}" for t, k in n.items()))
    d = lv.get("dropped", {})
    print(
        f"dropped: {d.get('dds', 0)} by DDS (lost/rejected), {d.get('late', 0)} later than the re-sorting "
        f"window, {d.get('imu_out_of_order', 0)} IMU out of order, {d.get('imu_missing_from_stamps', 0)} IMU samples missing from the stamps; {lv.get('published', {}).get('maps', 0)} maps published"
    )
    for topic, k in lv.get("incompatible_qos", {}).items():
        print(
            f"warning: a publisher of {topic} offers a QoS this reader cannot match ({k} times): see live.*_qos"
        )
    t = res.live_timing
    if t is not None and len(t) and t["n"].max() > 0:
        print(
            "latency per update [ms]:  "
            + "   ".join(f"{r.block} {r.median_ms:,.1f} (p95 {r.p95_ms:,.1f})" for r in t.itertuples() if r.n)
        )
    if lv.get("recorded"):
        print(f"recorded: {lv['recorded']} (replay with `roughsense run {lv['recorded']}`)")
