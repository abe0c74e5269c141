"""``turnpoint run``: one world, every step recorded; its summary, ``--json``, ``--plot``, ``--animate``."""

from __future__ import annotations

import argparse
from typing import TextIO

from turnpoint_jax import arguments, lyapunov
from turnpoint_jax import planner as planners_registry
from turnpoint_jax.cli.common import (
    NON_FINITE_STATUS,
    CliError,
    check_outputs,
    output_options,
    planner_option,
    planner_params,
    progress,
    report_robot,
    robot_arg,
    sim_config,
    simulate_worlds,
    warn,
    with_robot,
)
from turnpoint_jax.evaluate import large_worlds_note, world_setting
from turnpoint_jax.results import MODE_NAMES, outcome, run_report, write_report
from turnpoint_jax.suites import DATA_ENV, resolve_suites


def add_parser(sub) -> None:
    """The ``run`` subcommand's arguments."""
    p_run = sub.add_parser("run", help="simulate one world, recording every step")
    p_run.add_argument("world", metavar="WORLD", help="world JSON file or builtin:SUITE/NAME")
    output_options(p_run)
    planner_option(p_run)
    p_run.add_argument("--data", metavar="DIR", help=f"benchmark data folder (or ${DATA_ENV})")
    _animation_options(p_run)
    p_run.set_defaults(func=cmd_run)


def _animation_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--animate", metavar="OUT.gif", help="write an animation of the rollout (GIF; MP4 needs ffmpeg)"
    )
    p.add_argument(
        "--fps", type=arguments.positive_int, default=15, metavar="N", help="frames per second (default: 15)"
    )
    p.add_argument(
        "--frames",
        type=arguments.positive_int,
        default=120,
        metavar="N",
        help="frames at most (default: 120)",
    )
    p.add_argument(
        "--plot-step",
        type=int,
        default=None,
        metavar="N",
        help="in --plot, show the planner's scan, corners and free segments at step N (negative: from "
        "the end)",
    )


def _fmt(value: float | None, unit: str, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f} {unit}"


def _summary_lines(args, spec, report, results, gains, cfg) -> list[tuple[str, str]]:
    """The run's summary as (label, value) rows, in the order printed."""
    s = report["summary"]
    steps = report["mode_steps"]
    vmax = float(gains.Vmax)
    speed = float(results.mean_speed[0])  # [m/s] unrounded, as the plot's title shows it
    ran = len(report["trajectory"]) * cfg.robot.dt  # [s] time driven before the rollout ended
    lines = [
        ("world", f"{spec.name} ({spec.source})"),
        *(
            [("gains", args.gains), ("settings", args.settings)]
            if planners_registry.get(args.planner).tuned_presets
            else [("planner", args.planner), ("params", args.gains)]
        ),
        ("outcome", outcome(s)),
        ("reached", "yes" if s["reached"] else "no"),
        ("collided", "yes" if s["collided"] else "no"),
        (
            "time to goal",
            _fmt(s["time_to_goal_s"], "s")
            if s["reached"]
            else f"- (not reached; stopped at {ran:.2f} s of {cfg.rollout.max_time:g} s)",
        ),
        ("path length", _fmt(s["path_length_m"], "m")),
        (
            "shortest path",
            _fmt(s["shortest_path_m"], "m")
            + (f" (path / shortest {s['path_ratio']:.3f})" if s["path_ratio"] is not None else ""),
        ),
        (
            "mean speed",
            _fmt(speed, "m/s", 3) + (f" ({speed / vmax:.2f} Vmax)" if vmax > 0 else ""),
        ),
        ("min clearance", _fmt(s["min_clearance_m"], "m", 3)),
        ("smoothness", _fmt(s["angular_accel_mean_radps2"], "rad/s^2", 3) + " mean |dw/dt|"),
        (
            "modes [steps]",
            ", ".join(
                f"{MODE_NAMES[m]} {steps[k]}" for m, k in enumerate(("straight", "turning", "local_minimum"))
            )
            + f" (local minimum entered {s['local_minima']} times)",
        ),
        ("turning points", f"{len(report['turning_points'])} distinct"),
    ]
    if report["lyapunov"] is not None:  # turnpoint_jax.lyapunov: V's changes and the causes of its rises
        lines.append(("Lyapunov V", lyapunov.summary_line(report["lyapunov"])))
    if not planners_registry.get(args.planner).turning_points:  # no modes and no turning points
        lines = [(k, v) for k, v in lines if k not in ("modes [steps]", "turning points")]
    return lines


def cmd_run(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint run``: one world, every step recorded; its summary, and --json, --plot, --animate."""
    (suite,) = resolve_suites([args.world], data_dir=args.data)
    (spec, *rest) = suite.specs
    if rest:
        raise CliError(f"{args.world}: holds {len(rest) + 1} worlds; 'run' takes one (use 'eval' for many)")
    profile = robot_arg(args)
    gains = planner_params(args, profile, [spec])
    check_outputs(args.force, args.json, args.plot, animate_path=args.animate)
    if args.plot_step is not None and args.plot is None:
        raise CliError("--plot-step needs --plot")
    if args.plot_step is not None and not planners_registry.get(args.planner).turning_points:
        raise CliError(f"--plot-step draws the turning-point search, not the {args.planner} planner")
    cfg, gains = with_robot(profile, sim_config(args.max_time, record=True, settings=args.settings), gains)
    cfg, gains = world_setting(spec, cfg.replace(planner=args.planner), gains)

    from turnpoint_jax.shortest_path import shortest_path_length, too_many_walls

    results, records = simulate_worlds([spec], gains, cfg)
    if too_many_walls(spec):
        shortest = None
        warn(large_worlds_note([spec]))
    else:
        shortest = shortest_path_length(spec, cfg.robot.radius)
    report = run_report(
        spec, results, records, gains, cfg, gains_name=args.gains, shortest=shortest, suite=suite.label
    )
    report["config"]["settings"] = cfg.settings()
    report["config"]["robot"] = report_robot([spec], cfg, gains, profile)
    ran_steps = len(report["trajectory"])
    if args.plot_step is not None and not -ran_steps <= args.plot_step < ran_steps:
        raise CliError(
            f"--plot-step {args.plot_step}: the rollout ran {ran_steps} steps "
            f"(use 0 to {ran_steps - 1}, or a negative step from the end)"
        )
    s = report["summary"]
    lines = _summary_lines(args, spec, report, results, gains, cfg)
    width = max(len(k) for k, _ in lines)
    for key, value in lines:
        print(f"{key.ljust(width)}  {value}", file=out)
    if args.json is not None:
        write_report(report, args.json, force=args.force)
        print(f"wrote {args.json}", file=out)
    if args.plot is not None:
        from turnpoint_jax.plotting import plot_rollout

        plot_rollout(spec, records, results, cfg, gains, args.plot, step=args.plot_step)
        print(f"wrote {args.plot}", file=out)
    if args.animate is not None:
        from turnpoint_jax.animation import rollout_animation

        progress(f"drawing the animation ({args.frames} frames at most)")
        anim = rollout_animation(spec, records, results, cfg, gains, frames=args.frames)
        count = anim.save(args.animate, fps=args.fps, force=args.force)
        print(f"wrote {args.animate} ({count} frames at {args.fps} fps)", file=out)
    if "non_finite" in s:
        warn(f"{spec.name}: non-finite result ({', '.join(s['non_finite'])}); flagged 'non_finite'")
        return NON_FINITE_STATUS
    return 0
