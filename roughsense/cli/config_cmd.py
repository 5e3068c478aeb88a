"""``roughsense config``: print the resolved configuration (every key with unit and meaning), or a
preset shipped with the package."""

from __future__ import annotations

HELP = "print the resolved config as commented YAML (defaults, or a file's overrides applied), or a preset"
DESCRIPTION = (
    "Print the resolved configuration as commented YAML: every key with its unit and meaning, at the paper's "
    "defaults or with the overrides of --config FILE applied. --preset NAME prints a preset shipped with the "
    "package (default, borealtc) as it is, with the reasons for its values: a starting point to edit, e.g. "
    "roughsense config --preset borealtc -o my.yaml. Every --config option also takes a preset's name "
    "(--config borealtc), and a documented path such as configs/borealtc.yaml works outside a checkout."
)


def add_arguments(p):
    p.add_argument("--config", metavar="FILE", help="YAML file of overrides (or a preset's name)")
    p.add_argument(
        "--preset",
        metavar="NAME",
        help="print (or with -o write) the packaged preset NAME as it is; --preset list names them",
    )
    p.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of standard output")


def run(args) -> int:
    from roughsense.config import describe, load_config
    from roughsense.errors import ArgumentError
    from roughsense.io.atomic import atomic_write_text, check_file_target
    from roughsense.io.config_file import save_config
    from roughsense.presets import preset_names, preset_path, resolve_config_path

    if args.output:
        check_file_target(args.output)  # -o DIR: a one-line error, not a traceback
    if args.preset is not None:
        if args.config:
            raise ArgumentError("give either --preset or --config, not both")
        if args.preset == "list":
            print("\n".join(preset_names()))
            return 0
        text = preset_path(args.preset).read_text()
        load_config(preset_path(args.preset))  # a preset that does not load is a bug: say so here
        if args.output:
            atomic_write_text(args.output, text)
            print(f"wrote {args.output}")
        else:
            print(text, end="" if text.endswith("\n") else "\n")
        return 0
    cfg = load_config(resolve_config_path(args.config))
    if args.output:
        save_config(cfg, args.output)
        print(f"wrote {args.output}")
    else:
        print(describe(cfg))
    return 0
