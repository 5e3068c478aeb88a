"""``roughsense config``: print the resolved configuration (every key with unit and meaning)."""

from __future__ import annotations

HELP = "print the resolved config as commented YAML (defaults, or a file's overrides applied)"


def add_arguments(p):
    p.add_argument("--config", metavar="FILE", help="YAML file of overrides")
    p.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of standard output")


def run(args) -> int:
    from roughsense.config import describe, load_config
    from roughsense.io.config_file import save_config

    cfg = load_config(args.config)
    if args.output:
        save_config(cfg, args.output)
        print(f"wrote {args.output}")
    else:
        print(describe(cfg))
    return 0
