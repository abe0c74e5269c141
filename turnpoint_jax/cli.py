"""The ``turnpoint`` command: run one world, evaluate many, show gains, run the demo.

    turnpoint run WORLD [--gains NAME|FILE] [--plot OUT.png] [--json OUT.json] [--max-time S] [--data DIR]
    turnpoint eval WORLDS... [--gains ...] [--json OUT] [--csv OUT] [--plot OUT.png] [--max-time S]
                   [--data DIR] [--chunk N] [--no-shortest] [--progress | --no-progress]
    turnpoint gains [list | show [NAME|FILE] [--json]]
    turnpoint demo [the eval options]   (also: turnpoint, no arguments)

A world argument is a world JSON file, a folder of them, ``builtin:SUITE[/NAME]``, a generator spec or a
benchmark suite (``turnpoint_jax.suites``). Every input is validated, and every output checked for
overwriting, before anything is simulated; a problem prints one line ``turnpoint: error: ...`` on stderr
and exits with status 2. Outputs are written atomically (``--force`` to replace one).

``eval`` streams its worlds through one compiled batch (``turnpoint_jax.evaluate``); ``run`` records
every step of one world. Both use ``SimConfig``'s defaults (90 s horizon) unless ``--max-time`` is given
or the world carries its own time limit (BARN), so their results for a world agree.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from turnpoint_jax.evaluate import DEFAULT_CHUNK, evaluate, world_setting
from turnpoint_jax.gains_io import (
    DEFAULT_GAINS,
    PRESET_DESCRIPTIONS,
    PRESETS,
    UNITS,
    GainsError,
    format_gains_json,
    gains_to_dict,
    load_gains,
)
from turnpoint_jax.generators import SpecError
from turnpoint_jax.results import (
    MODE_NAMES,
    check_output_path,
    eval_table,
    outcome,
    run_report,
    suite_table,
    worlds_csv,
    write_json_atomic,
    write_text_atomic,
)
from turnpoint_jax.suites import DATA_ENV, resolve_suites
from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.world import (
    WorldError,
    WorldSpec,
    pack_worlds,
)

PROG = "turnpoint"
DEMO_WORLDS = ("builtin:paper", "builtin:utrap", "builtin:gaps", "builtin:rooms")


class CliError(Exception):
    """A problem with the command line or its files, reported as one line."""


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump), raised instead of exiting."""

    def error(self, message: str):  # type: ignore[override]
        raise _UsageError(f"{message} (see '{self.prog} --help')")


def _max_time(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    dt = SimConfig().dt
    if not math.isfinite(value) or value < dt:
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds >= {dt:g}, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _eval_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--csv", metavar="OUT.csv", help="write one row per world as CSV")
    p.add_argument(
        "--data", metavar="DIR", help=f"benchmark data folder for barn: and movingai: (or ${DATA_ENV})"
    )
    p.add_argument(
        "--chunk",
        type=_positive_int,
        default=DEFAULT_CHUNK,
        metavar="N",
        help="slots of the streaming batch: worlds run side by side (bounds memory)",
    )
    p.add_argument("--no-shortest", action="store_true", help="skip the true shortest paths (no path ratios)")
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: on a terminal)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        description="Turning-point robot navigation (Hong & Park 2011) in JAX. "
        "With no command, runs the demo (eval of the shipped paper, utrap, gaps and rooms suites).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def common(p: argparse.ArgumentParser, *, plot: bool) -> None:
        p.add_argument(
            "--gains",
            default=DEFAULT_GAINS,
            metavar="NAME|FILE",
            help=f"preset ({', '.join(PRESETS)}) or gains JSON file (default: {DEFAULT_GAINS})",
        )
        p.add_argument("--json", metavar="OUT.json", help="write the results as JSON")
        if plot:
            p.add_argument("--plot", metavar="OUT.png", help="draw the rollout (format from the suffix)")
        p.add_argument(
            "--max-time",
            type=_max_time,
            default=None,
            metavar="S",
            help=f"horizon of each rollout in seconds (default: {SimConfig().max_time:g})",
        )
        p.add_argument("--force", action="store_true", help="overwrite existing output files")

    p_run = sub.add_parser("run", help="simulate one world, recording every step")
    p_run.add_argument("world", metavar="WORLD", help="world JSON file or builtin:SUITE/NAME")
    common(p_run, plot=True)
    p_run.add_argument("--data", metavar="DIR", help=f"benchmark data folder (or ${DATA_ENV})")
    p_run.set_defaults(func=cmd_run)

    p_eval = sub.add_parser("eval", help="simulate many worlds in one batch and tabulate the outcomes")
    p_eval.add_argument(
        "worlds",
        nargs="+",
        metavar="WORLD",
        help="world JSON file, folder, builtin:SUITE or builtin:SUITE/NAME",
    )
    common(p_eval, plot=True)
    _eval_options(p_eval)
    p_eval.set_defaults(func=cmd_eval)

    p_gains = sub.add_parser("gains", help="list the gains presets or show one set of gains")
    gsub = p_gains.add_subparsers(dest="gains_command", metavar="ACTION")
    gsub.add_parser("list", help="list the presets (the default action)")
    p_show = gsub.add_parser("show", help="print the values of a preset or a gains file")
    p_show.add_argument("name", nargs="?", default=DEFAULT_GAINS, metavar="NAME|FILE")
    p_show.add_argument("--json", action="store_true", help="print as a gains JSON file")
    p_gains.set_defaults(func=cmd_gains)

    p_demo = sub.add_parser("demo", help=f"eval {' '.join(DEMO_WORLDS)} (what plain 'turnpoint' does)")
    common(p_demo, plot=True)
    _eval_options(p_demo)
    p_demo.set_defaults(func=cmd_demo)
    return parser


# ---------------------------------------------------------------------------------------------
# Inputs and outputs, all checked before simulating.


def _check_outputs(
    force: bool, json_path: str | None, plot_path: str | None = None, csv_path: str | None = None
) -> None:
    named = {"--json": json_path, "--plot": plot_path, "--csv": csv_path}
    paths = [(flag, p) for flag, p in named.items() if p is not None]
    for i, (flag_a, a) in enumerate(paths):
        for flag_b, b in paths[i + 1 :]:
            if Path(a).resolve() == Path(b).resolve():
                raise CliError(f"{a}: {flag_a} and {flag_b} name the same file")
    for _, p in paths:
        check_output_path(p, force=force)
    if plot_path is not None:
        from turnpoint_jax.plotting import check_plot_path

        try:
            check_plot_path(plot_path)
        except ValueError as e:
            raise CliError(str(e)) from None


def _config(max_time: float | None, *, record: bool) -> SimConfig:
    return SimConfig(record=record) if max_time is None else SimConfig(record=record, max_time=max_time)


def _progress(message: str) -> None:
    if sys.stderr.isatty():
        print(f"{PROG}: {message}", file=sys.stderr, flush=True)


def _simulate(specs: Sequence[WorldSpec], gains: Gains, cfg: SimConfig):
    from turnpoint_jax.rollout import simulate

    _progress(f"simulating {len(specs)} world(s), up to {cfg.max_time:g} s each (the first call compiles)")
    results, records = simulate(pack_worlds(specs), gains, cfg)
    results.reached.block_until_ready()
    return results, records


# ---------------------------------------------------------------------------------------------
# Commands.


def _fmt(value: float | None, unit: str, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f} {unit}"


def cmd_run(args: argparse.Namespace, out: TextIO) -> int:
    (suite,) = resolve_suites([args.world], data_dir=args.data)
    (spec, *rest) = suite.specs
    if rest:
        raise CliError(f"{args.world}: holds {len(rest) + 1} worlds; 'run' takes one (use 'eval' for many)")
    gains = load_gains(args.gains)
    _check_outputs(args.force, args.json, args.plot)
    cfg, gains = world_setting(spec, _config(args.max_time, record=True), gains)

    from turnpoint_jax.shortest_path import shortest_path_length

    results, records = _simulate([spec], gains, cfg)
    shortest = shortest_path_length(spec, cfg.radius)
    report = run_report(
        spec, results, records, gains, cfg, gains_name=args.gains, shortest=shortest, suite=suite.label
    )
    s = report["summary"]
    steps = report["mode_steps"]
    vmax = float(gains.Vmax)
    speed = float(results.mean_speed[0])  # [m/s] unrounded, as the plot's title shows it
    ran = len(report["trajectory"]) * cfg.dt  # [s] time driven before the rollout ended
    lines = [
        ("world", f"{spec.name} ({spec.source})"),
        ("gains", args.gains),
        ("outcome", outcome(s)),
        ("reached", "yes" if s["reached"] else "no"),
        ("collided", "yes" if s["collided"] else "no"),
        (
            "time to goal",
            _fmt(s["time_to_goal_s"], "s")
            if s["reached"]
            else f"- (not reached; stopped at {ran:.2f} s of {cfg.max_time:g} s)",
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
        (
            "modes [steps]",
            ", ".join(
                f"{MODE_NAMES[m]} {steps[k]}" for m, k in enumerate(("straight", "turning", "local_minimum"))
            )
            + f" (local minimum entered {s['local_minima']} times)",
        ),
        ("turning points", f"{len(report['turning_points'])} distinct"),
    ]
    width = max(len(k) for k, _ in lines)
    for key, value in lines:
        print(f"{key.ljust(width)}  {value}", file=out)
    if args.json is not None:
        write_json_atomic(report, args.json, force=args.force)
        print(f"wrote {args.json}", file=out)
    if args.plot is not None:
        from turnpoint_jax.plotting import plot_rollout

        plot_rollout(spec, records, results, cfg, gains, args.plot)
        print(f"wrote {args.plot}", file=out)
    return 0


_WORLD_TABLE_LIMIT = 40  # worlds: above this only the per-suite table is printed


def _evaluate(world_args: Sequence[str], args: argparse.Namespace, out: TextIO) -> int:
    suites = resolve_suites(world_args, data_dir=args.data)
    gains = load_gains(args.gains)
    _check_outputs(args.force, args.json, args.plot, args.csv)
    cfg = _config(args.max_time, record=False)
    n = sum(len(s.specs) for s in suites)
    progress = sys.stderr.isatty() if args.progress is None else args.progress

    report, timing = evaluate(
        suites,
        gains,
        cfg,
        gains_name=args.gains,
        chunk=args.chunk,
        shortest=not args.no_shortest,
        progress=progress,
    )
    print(
        f"gains {args.gains}, horizon {cfg.max_time:g} s, {n} worlds in {len(suites)} suite(s): "
        f"{timing['seconds']:.1f} s, {timing['worlds_per_s']:.1f} worlds/s, "
        f"{timing['world_steps_per_s']:,.0f} world-steps/s",
        file=out,
    )
    if n <= _WORLD_TABLE_LIMIT:
        print(eval_table(report), file=out)
        print(file=out)
    print(suite_table(report), file=out)
    # The figure re-runs a sample of worlds: drawn first, so a failure there leaves no other file behind.
    if args.plot is not None:
        _plot_sample(suites, report, gains, cfg, args.plot)
        print(f"wrote {args.plot}", file=out)
    if args.json is not None:
        write_json_atomic(report, args.json, force=args.force)
        print(f"wrote {args.json}", file=out)
    if args.csv is not None:
        write_text_atomic(worlds_csv(report["worlds"]), args.csv, force=args.force)
        print(f"wrote {args.csv}", file=out)
    return 0


_PLOT_SAMPLE = 12  # worlds drawn by eval --plot


def _plot_sample(suites, report, gains: Gains, cfg: SimConfig, path: str) -> None:
    """Re-run a sample of worlds (failures first) with records and draw them in a grid."""
    import dataclasses

    from turnpoint_jax.plotting import save_figure, suite_grid_figure
    from turnpoint_jax.rollout import simulate

    specs = [spec for suite in suites for spec in suite.specs]
    rows = report["worlds"]
    order = sorted(range(len(rows)), key=lambda i: (rows[i]["reached"], i))[:_PLOT_SAMPLE]
    chosen = [specs[i] for i in order]
    # Worlds of one robot profile share a batch; plot those of the first world's profile.
    rec_cfg, rec_gains = world_setting(chosen[0], cfg, gains)

    def same_robot(spec: WorldSpec) -> bool:
        c, g = world_setting(spec, cfg, gains)
        return c == rec_cfg and float(g.Vmax) == float(rec_gains.Vmax)

    chosen = [s for s in chosen if same_robot(s)]
    rec_cfg = dataclasses.replace(rec_cfg, record=True)
    results, records = simulate(pack_worlds(chosen), rec_gains, rec_cfg)
    outcomes = [
        outcome({"reached": bool(r), "collided": bool(c)})
        for r, c in zip(results.reached, results.collided, strict=True)
    ]
    save_figure(suite_grid_figure(chosen, records, results, outcomes), path)


def cmd_eval(args: argparse.Namespace, out: TextIO) -> int:
    return _evaluate(args.worlds, args, out)


def cmd_demo(args: argparse.Namespace, out: TextIO) -> int:
    return _evaluate(DEMO_WORLDS, args, out)


def cmd_gains(args: argparse.Namespace, out: TextIO) -> int:
    if getattr(args, "gains_command", None) in (None, "list"):
        width = max(len(n) for n in PRESETS)
        for name in PRESETS:
            mark = " (default)" if name == DEFAULT_GAINS else ""
            print(f"{name.ljust(width)}  {PRESET_DESCRIPTIONS.get(name, '')}{mark}", file=out)
        print(f"'{PROG} gains show NAME' prints the values; --gains also takes a JSON file.", file=out)
        return 0
    gains = load_gains(args.name)
    if args.json:
        out.write(format_gains_json(gains))
        return 0
    d = gains_to_dict(gains)
    width = max(len(k) for k in d)
    print(f"gains {args.name}", file=out)
    for key, value in d.items():
        print(f"  {key.ljust(width)} = {value:<10g} [{UNITS[key]}]", file=out)
    return 0


# ---------------------------------------------------------------------------------------------
# Entry point.


def _error(message: str) -> int:
    print(f"{PROG}: error: {' '.join(str(message).split())}", file=sys.stderr)
    return 2


def _os_message(e: OSError) -> str:
    if e.filename is not None and e.strerror:
        return f"{e.filename}: {e.strerror}"
    return str(e)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help")):
        argv = ["demo", *argv]  # options without a command are the demo's
    try:
        args = parser.parse_args(argv)
    except _UsageError as e:
        return _error(str(e))
    except SystemExit as e:  # --help
        return e.code if isinstance(e.code, int) else 0
    try:
        return args.func(args, sys.stdout)
    except (WorldError, GainsError, SpecError, CliError) as e:
        return _error(str(e))
    except OSError as e:  # an output that exists (use --force), a missing folder, a failed write
        return _error(_os_message(e))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
