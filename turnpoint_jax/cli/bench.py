"""``turnpoint bench``: raycast, step and gradient throughput against numpy (``turnpoint_jax.bench``)."""

from __future__ import annotations

import argparse
from typing import TextIO

from turnpoint_jax import arguments
from turnpoint_jax.cli.common import (
    PROG,
    CliError,
    check_outputs,
    cpu_devices_option,
    progress,
    robot_arg,
    robot_option,
)
from turnpoint_jax.generators import MAX_COUNT
from turnpoint_jax.results import write_report


def add_parser(sub) -> None:
    from turnpoint_jax.bench import BenchOptions

    d = BenchOptions()
    p = sub.add_parser("bench", help="throughput of the raycast, the step and the gradient, against numpy")

    def option(flag: str, limit: int, default: int, metavar: str, what: str) -> None:
        p.add_argument(
            flag,
            type=arguments.positive_int_up_to(limit),
            default=default,
            metavar=metavar,
            help=f"{what} (<= {limit:,})",
        )

    option("--worlds", MAX_COUNT, d.worlds, "N", "batch of worlds")
    option("--steps", 100_000, d.steps, "T", "steps of the rollouts")
    option("--beams", 10_000, d.beams, "K", "beams per scan")
    option("--boxes", 1_000, d.boxes, "B", "boxes per room")
    option("--repeats", 1_000, d.repeats, "R", "timed calls")
    p.add_argument(
        "--planners",
        nargs="+",
        default=list(d.planners),
        metavar="NAME",
        help="planners to time (tps, vfh, cvm, dwa; default: all)",
    )
    cpu_devices_option(p)
    p.add_argument(
        "--skip",
        nargs="+",
        default=[],
        metavar="SECTION",
        help="early-exit, gradient, numpy, planners, pipeline",
    )
    p.add_argument("--json", metavar="OUT.json", help="write the figures as JSON")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    robot_option(p)
    p.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint bench``: raycast, step and gradient throughput against numpy (``bench.py``)."""
    from turnpoint_jax import bench

    try:
        planners = bench.parse_planners(args.planners)
        skip = bench.parse_names(args.skip, bench.SECTIONS, "section")
    except ValueError as e:
        raise CliError(f"--planners/--skip: {e}") from None
    check_outputs(args.force, args.json)
    opts = bench.BenchOptions(
        worlds=args.worlds,
        steps=args.steps,
        beams=args.beams,
        boxes=args.boxes,
        repeats=args.repeats,
        planners=planners,
        skip=skip,
        robot=robot_arg(args),
    )
    report = bench.run_benchmark(opts, log=progress)
    sizes = f"--worlds {opts.worlds} --steps {opts.steps} --beams {opts.beams} --boxes {opts.boxes}"
    report["command"] = f"{PROG} bench {sizes} --repeats {opts.repeats} --planners {' '.join(planners)}"
    if skip:
        report["command"] += f" --skip {' '.join(skip)}"
    if args.cpu_devices:
        report["command"] += f" --cpu-devices {args.cpu_devices}"
    if args.robot is not None:
        report["command"] += f" --robot {args.robot}"
        report["robot"] = opts.robot.name
    print(bench.format_report(report), file=out)
    if args.json is not None:
        write_report(report, args.json, force=args.force)
        print(f"wrote {args.json}", file=out)
    return 0
