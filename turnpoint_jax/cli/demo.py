"""``turnpoint demo`` (also plain ``turnpoint``): the paper comparison, the generated suite and the figures
folder (``turnpoint_jax.demo``).
"""

from __future__ import annotations

import argparse
from typing import TextIO

from turnpoint_jax import arguments
from turnpoint_jax.cli.common import (
    CliError,
    DefaultGains,
    batch_options,
    max_time_option,
    planner_list,
    robot_arg,
    robot_option,
    settings_option,
    sim_config,
    tuned_gains,
)
from turnpoint_jax.gains_io import DEFAULT_GAINS
from turnpoint_jax.generators import MAX_COUNT
from turnpoint_jax.presets import preset_names


def add_parser(sub) -> None:
    from turnpoint_jax.demo import DEFAULT_FOLDER, DEMO_PLANNERS, DEMO_WORLDS

    p = sub.add_parser(
        "demo",
        help="the paper's comparison, a thousand generated worlds and their figures (what plain "
        "'turnpoint' does)",
        description="Reproduce the paper's Tables 3-4 on the shipped paper-like worlds (the turning-point "
        "method against VFH+, CVM and DWA in the same simulator), evaluate a built-in suite of generated "
        "worlds (paper-like, U-trap, gap and clutter worlds) with the turning-point method, and write the "
        "figures and results into one folder, named at the end. No network, no arguments needed.",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help=f"folder to write (default: {DEFAULT_FOLDER}, or {DEFAULT_FOLDER}-N if that exists)",
    )
    p.add_argument(
        "--worlds",
        type=arguments.positive_int_up_to(MAX_COUNT),
        default=DEMO_WORLDS,
        metavar="N",
        help=f"size of the generated suite, split over its four generators (default: {DEMO_WORLDS}; "
        f"<= {MAX_COUNT:,})",
    )
    p.add_argument(
        "--planners",
        type=planner_list,
        default=DEMO_PLANNERS,
        metavar="LIST",
        help=f"planners of the paper comparison, tps included (default: {','.join(DEMO_PLANNERS)})",
    )
    p.add_argument(
        "--gains",
        default=DefaultGains(DEFAULT_GAINS),
        metavar="NAME|FILE",
        help=f"the turning-point method's gains: preset ({', '.join(preset_names())}) or gains JSON file "
        f"(default: {DEFAULT_GAINS})",
    )
    settings_option(p)
    max_time_option(p)
    batch_options(p, progress_default="on")
    p.add_argument("--no-animation", action="store_true", help="skip the GIF of the U-trap experiment")
    p.add_argument("--force", action="store_true", help="replace an existing --out folder")
    robot_option(p)
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint demo``: the paper comparison, the generated suite, the figures folder (``demo.py``)."""
    from turnpoint_jax.demo import DemoError, choose_folder, run_demo

    profile = robot_arg(args)
    gains = tuned_gains(args, profile)
    cfg = sim_config(args.max_time, record=False, settings=args.settings)
    try:
        choose_folder(args.out, force=args.force)  # checked before anything runs
        run_demo(
            gains=gains,
            gains_name=str(args.gains),
            cfg=cfg,
            worlds=args.worlds,
            planners=args.planners,
            out_folder=args.out,
            force=args.force,
            chunk=args.chunk,
            progress=True if args.progress is None else args.progress,
            animate=not args.no_animation,
            out=out,
            robot=profile,
        )
    except DemoError as e:
        raise CliError(str(e)) from None
    return 0
