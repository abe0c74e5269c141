"""``turnpoint compare``: several planners on the same suites, tabulated as the paper's Tables 3-4."""

from __future__ import annotations

import argparse
import sys
from typing import TextIO

from turnpoint_jax import planner as planners_registry
from turnpoint_jax.cli.common import (
    CliError,
    DefaultGains,
    batch_options,
    check_outputs,
    check_world_settings,
    cpu_devices_option,
    horizon_text,
    output_options,
    planner_list,
    report_robot,
    robot_arg,
    sim_config,
    simulate_worlds,
    tuned_gains,
    warn,
    with_robot,
)
from turnpoint_jax.evaluate import world_setting
from turnpoint_jax.results import worlds_csv, write_report, write_text_atomic
from turnpoint_jax.suites import DATA_ENV, resolve_suites
from turnpoint_jax.types import SimConfig
from turnpoint_jax.world import WorldSpec


def add_parser(sub) -> None:
    """The ``compare`` subcommand's arguments."""
    p_compare = sub.add_parser(
        "compare", help="run several planners on the same worlds and tabulate them (the paper's Tables 3-4)"
    )
    p_compare.add_argument("worlds", nargs="+", metavar="SUITE", help="world arguments, one suite each")
    p_compare.add_argument(
        "--planners",
        type=planner_list,
        default=planners_registry.names(),
        metavar="LIST",
        help=f"comma-separated planners, in table order (default: {','.join(planners_registry.names())})",
    )
    output_options(p_compare)
    p_compare.add_argument("--csv", metavar="OUT.csv", help="write one row per planner and world as CSV")
    p_compare.add_argument(
        "--data", metavar="DIR", help=f"benchmark data folder for barn: and movingai: (or ${DATA_ENV})"
    )
    p_compare.add_argument("--no-shortest", action="store_true", help="skip the true shortest paths")
    batch_options(p_compare, progress_default="on a terminal")
    cpu_devices_option(p_compare)
    p_compare.set_defaults(func=cmd_compare)


def cmd_compare(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint compare``: several planners on the same suites, tabulated as the paper's Tables 3-4."""
    from turnpoint_jax.compare import compare, compare_csv_rows, suite_tables

    suites = resolve_suites(args.worlds, data_dir=args.data)
    from turnpoint_jax.baselines import DEFAULT_PARAMS, default_params

    profile = robot_arg(args)
    planners = tuple(args.planners)
    tuned = [name for name in planners if planners_registry.get(name).tuned_presets]
    if not tuned and not isinstance(args.gains, DefaultGains):
        raise CliError("--gains names the turning-point method's gains, and --planners leaves out tps")
    params, names = {}, {}
    for name in planners:  # --gains is the turning-point method's; the baselines run their defaults
        if name in tuned:
            params[name] = tuned_gains(args, profile, [s for u in suites for s in u.specs])
            names[name] = args.gains
        else:
            params[name], names[name] = default_params(name), DEFAULT_PARAMS
    check_outputs(args.force, args.json, args.plot, args.csv)
    cfg = sim_config(args.max_time, record=False, settings=args.settings)
    for name in planners:
        robot_cfg, params[name] = with_robot(profile, cfg, params[name])
    cfg = robot_cfg
    suites = check_world_settings(suites, cfg, params[planners[0]], None)
    specs = [s for u in suites for s in u.specs]  # the worlds that run
    n = sum(len(s.specs) for s in suites)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    report, timing = compare(
        suites,
        planners,
        params,
        cfg,
        names=names,
        chunk=args.chunk,
        shortest=not args.no_shortest,
        progress=progress,
        warn=warn,
    )
    report["config"]["settings"] = cfg.settings()
    report["config"]["robot"] = report_robot(specs, cfg, params[planners[0]], profile)
    runs = ", ".join(f"{p} {timing[p]['seconds']:.1f} s" for p in planners)
    gains = f", gains {args.gains}, settings {args.settings}" if tuned else ""
    print(
        f"planners {','.join(planners)}{gains}, {horizon_text(specs, cfg)}, "
        f"{n} worlds in {len(suites)} suite(s): {runs}",
        file=out,
    )
    print(suite_tables(report), file=out)
    if args.plot is not None:  # drawn first: a failure there leaves no other file behind
        from turnpoint_jax.plotting import compare_figure, save_figure

        spec = suites[0].specs[0]
        tracks = _compare_tracks(spec, planners, params, cfg)
        radius = world_setting(spec, cfg, params[planners[0]])[0].robot.radius
        save_figure(compare_figure(spec, tracks, radius=radius), args.plot)
        print(f"wrote {args.plot} ({spec.name}, the first world of {suites[0].label})", file=out)
    if args.json is not None:
        write_report(report, args.json, force=args.force)
        print(f"wrote {args.json}", file=out)
    if args.csv is not None:
        write_text_atomic(worlds_csv(compare_csv_rows(report)), args.csv, force=args.force)
        print(f"wrote {args.csv}", file=out)
    return 0


def _compare_tracks(spec: WorldSpec, planners, params, cfg: SimConfig) -> dict:
    """Each planner's recorded rollout on one world: ``{planner: (xy (N, 2) [m], outcome text)}``."""
    from turnpoint_jax.compare import track

    tracks = {}
    for name in planners:
        c, g = world_setting(spec, cfg.replace(planner=name, record=True), params[name])
        results, records = simulate_worlds([spec], g, c)
        tracks[name] = track(records, results, c)
    return tracks
