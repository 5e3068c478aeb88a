"""``roughsense info BAG``: what a bag holds (format, time range, topics with types, counts, rates)."""

from __future__ import annotations

HELP = "list a bag's topics (type, message count, rate), its format and time range"
DESCRIPTION = (
    "Print the format (ROS 1 .bag, ROS 2 sqlite3 or mcap), the bag-time range and every topic "
    "with its message type, count and mean rate. With --check, also read the run as "
    "'roughsense run' would (topics from the config) and list the problems found."
)


def add_arguments(p):
    p.add_argument("bag", metavar="BAG", help="ROS 1 .bag file, ROS 2 bag folder, .db3 or .mcap file")
    p.add_argument(
        "--check",
        action="store_true",
        help="also decode the configured topics and report problems (corrupt messages, time jumps, ...)",
    )
    p.add_argument("--config", metavar="FILE", help="YAML file of overrides (topics, frames) used by --check")
    p.add_argument("--csv", metavar="FILE", help="also write the topics table as CSV")


def run(args) -> int:
    from roughsense.io.bags import bag_info

    if args.csv:  # a folder or a file's subfolder named: one line before the bag is read
        from roughsense.io.atomic import check_file_target

        check_file_target(args.csv, "--csv")
    info = bag_info(args.bag)
    print(info.to_text())
    if args.csv:
        from roughsense.io.atomic import atomic_write_text

        atomic_write_text(args.csv, info.table().to_csv(index=False))
        print(f"wrote {args.csv}")
    if args.check:
        from roughsense.config import load_config
        from roughsense.io.bags import open_bag

        cfg = load_config(args.config)
        with open_bag(args.bag, cfg.bag) as bag:
            for _ in bag.records(batch_imu=True):
                pass
            rep = bag.report
        counts = ", ".join(f"{v} {k}" for k, v in sorted(rep.counts.items())) or "no records"
        print(f"records:   {counts}")
        for line in rep.notes():
            print(f"note: {line}")
        for line in rep.warnings():
            print(f"warning: {line}")
        if rep.ok:
            print("no problems found")
    return 0
