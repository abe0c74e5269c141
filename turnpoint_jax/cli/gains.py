"""``turnpoint gains``: the presets, or one preset's or file's values and provenance."""

from __future__ import annotations

import argparse
from typing import TextIO

from turnpoint_jax.cli.common import PROG
from turnpoint_jax.gains_io import (
    DEFAULT_GAINS,
    UNITS,
    format_gains_json,
    gains_to_dict,
    load_gains,
    load_gains_robot,
)
from turnpoint_jax.presets import find_preset, is_preset_file, list_presets, load_preset_file, provenance_text


def add_parser(sub) -> None:
    """The ``gains`` subcommand's arguments."""
    p_gains = sub.add_parser("gains", help="list the gains presets or show one set of gains")
    gsub = p_gains.add_subparsers(dest="gains_command", metavar="ACTION", help="list (default) or show")
    gsub.add_parser("list", help="list the presets (the default action)")
    p_show = gsub.add_parser("show", help="print the values of a preset or a gains file")
    p_show.add_argument("name", nargs="?", default=DEFAULT_GAINS, metavar="NAME|FILE")
    p_show.add_argument("--json", action="store_true", help="print as a gains JSON file")
    p_gains.set_defaults(func=cmd_gains)


def cmd_gains(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint gains``: list the presets, or show one preset's or file's values and provenance."""
    if getattr(args, "gains_command", None) in (None, "list"):
        presets = list_presets()
        width = max(len(p.name) for p in presets)
        robots = {p.name: load_gains_robot(p.name) or "-" for p in presets}
        robot_width = max(len(r) for r in robots.values())
        for p in presets:
            mark = " (default)" if p.name == DEFAULT_GAINS else ""
            robot = robots[p.name].ljust(robot_width)
            print(f"{p.name.ljust(width)}  robot {robot}  {p.description}{mark}", file=out)
        print(
            f"'{PROG} gains show NAME' prints the values and provenance; --gains also takes a JSON file.",
            file=out,
        )
        return 0
    gains = load_gains(args.name)
    if args.json:
        out.write(format_gains_json(gains))
        return 0
    preset = find_preset(args.name)
    if preset is None and is_preset_file(args.name):
        preset = load_preset_file(args.name)
    d = gains_to_dict(gains)
    width = max(len(k) for k in d)
    print(f"gains {args.name}" + (f" ({preset.source}): {preset.description}" if preset else ""), file=out)
    for key, value in d.items():
        print(f"  {key.ljust(width)} = {value:<10g} [{UNITS[key]}]", file=out)
    if preset is not None and preset.settings is not None:
        print(f"  runs with --settings {preset.settings} (unless --settings is given)", file=out)
    if preset is not None and preset.provenance:
        print(provenance_text(preset.provenance), file=out, end="")
    return 0
