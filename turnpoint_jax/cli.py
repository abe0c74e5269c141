"""The ``turnpoint`` command: run one world, evaluate many, show gains, run the demo.

    turnpoint run WORLD [--planner tps|vfh|cvm|dwa] [--gains NAME|FILE] [--plot OUT.png] [--json OUT.json]
                  [--max-time S] [--data DIR] [--plot-step N] [--animate OUT.gif|OUT.mp4] [--fps N]
                  [--frames N]
    turnpoint eval WORLDS... [--planner ...] [--gains ...] [--json OUT] [--csv OUT] [--plot OUT.png]
                   [--max-time S] [--data DIR] [--chunk N] [--no-shortest] [--progress | --no-progress]
                   [--skip-invalid] [--resume]
    turnpoint compare SUITE... [--planners tps,vfh,cvm,dwa] [--gains NAME|FILE] [--json OUT] [--csv OUT]
                   [--plot OUT.png] [--max-time S] [--data DIR] [--chunk N] [--no-shortest] [--force]
    turnpoint gains [list | show [NAME|FILE] [--json]]
    turnpoint field WORLD --plot OUT.png [--gains ...] [--turning-point X,Y] [--fields NAMES] [--profile]
    turnpoint tune --train SPEC... --val SPEC... --steps N --out DIR [--method grad|cmaes|random] [--resume]
                   [--batch B] [--seed S] [--max-time S] [--force] [--gains START] [--tune-rd] [--data DIR]
    turnpoint demo [--out DIR] [--worlds N] [--planners LIST] [--gains ...] [--settings ...] [--max-time S]
                   [--no-animation] [--force]   (also: turnpoint, no arguments)

A world argument is a world JSON file, a folder of them, ``builtin:SUITE[/NAME]``, a generator spec or a
benchmark suite (``turnpoint_jax.suites``). Every input is validated, and every output checked for
overwriting, before anything is simulated; a problem prints one line ``turnpoint: error: ...`` on stderr
and exits with status 2. Outputs are written atomically (``--force`` to replace one). An eval writing
``--json`` (or ``--csv``) journals its finished worlds beside it; ``--resume`` continues an interrupted one.
A result that came out NaN is flagged and makes eval exit with status 3 (docs/reliability.md).

``--planner`` picks the turning-point method (``tps``, the default) or a baseline (``vfh``, ``cvm``, ``dwa``:
``turnpoint_jax.baselines``); with a baseline, ``--gains`` names its parameters (``default``, a preset of
it, or a JSON file of its fields). ``compare`` runs several planners on the same worlds and prints the
paper's Tables 3-4 layout (``turnpoint_jax.compare``).

``eval`` streams its worlds through one compiled batch (``turnpoint_jax.evaluate``); ``run`` records
every step of one world. Both use ``SimConfig``'s defaults (90 s horizon) unless ``--max-time`` is given
or the world carries its own time limit (BARN), so their results for a world agree.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Collection, Sequence
from pathlib import Path
from typing import TextIO

from turnpoint_jax import arguments, compile_cache
from turnpoint_jax import planner as planners_registry
from turnpoint_jax.evaluate import DEFAULT_CHUNK, evaluate, world_setting
from turnpoint_jax.files import InputError
from turnpoint_jax.gains_io import (
    DEFAULT_GAINS,
    UNITS,
    GainsError,
    format_gains_json,
    gains_to_dict,
    load_gains,
    load_gains_robot,
)
from turnpoint_jax.generators import MAX_COUNT, SpecError
from turnpoint_jax.presets import (
    find_preset,
    is_preset_file,
    list_presets,
    load_preset_file,
    preset_names,
    provenance_text,
)
from turnpoint_jax.results import (
    MODE_NAMES,
    check_output_path,
    eval_table,
    outcome,
    robot_dict,
    run_report,
    suite_table,
    worlds_csv,
    write_report,
    write_text_atomic,
)
from turnpoint_jax.robots import DEFAULT_ROBOT, RobotProfile, load_robot, robot_names
from turnpoint_jax.sharding import MAX_CPU_DEVICES
from turnpoint_jax.suites import DATA_ENV, resolve_suites
from turnpoint_jax.turning_point import parse_settings
from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.world import (
    COORDINATE_LIMIT,
    WorldError,
    WorldSpec,
    pack_worlds,
)

PROG = "turnpoint"


class CliError(Exception):
    """A problem with the command line or its files, reported as one line."""


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump), raised instead of exiting."""

    def error(self, message: str):  # type: ignore[override]
        raise _UsageError(f"{message} (see '{self.prog} --help')")


def _host_port(text: str) -> str:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return text


def _distributed_options(p: argparse.ArgumentParser) -> None:
    """Several processes (machines) sharing one evaluation (turnpoint_jax.sharding, docs/scaling.md)."""
    p.add_argument(
        "--coordinator",
        type=_host_port,
        metavar="HOST:PORT",
        help="address of process 0 for a multi-process run (or $JAX_COORDINATOR_ADDRESS)",
    )
    p.add_argument(
        "--num-processes",
        type=arguments.positive_int,
        metavar="N",
        help="processes in the run ($JAX_NUM_PROCESSES)",
    )
    p.add_argument(
        "--process-id",
        type=arguments.nonnegative_int,
        metavar="I",
        help="this process, 0..N-1 (or $JAX_PROCESS_ID)",
    )
    p.add_argument(
        "--process-timeout",
        type=arguments.positive_int,
        metavar="S",
        help="seconds a process waits for the others to start and to finish, and a silent process is "
        "still taken to be alive ($TURNPOINT_DISTRIBUTED_TIMEOUT_S; default: 300)",
    )


def _start_processes(args: argparse.Namespace) -> None:
    """Join a multi-process run if one is asked for (before anything else uses JAX)."""
    from turnpoint_jax.sharding import initialize

    n, i = args.num_processes, args.process_id
    if n is not None and i is not None and i >= n:
        raise CliError(f"--process-id {i} must be below --num-processes {n}")
    try:
        initialize(args.coordinator, n, i, timeout_s=args.process_timeout)
    except (RuntimeError, ValueError) as e:
        raise CliError(f"multi-process start failed: {e}") from None


def _batch_options(p: argparse.ArgumentParser, *, progress_default: str) -> None:
    """--chunk and --progress, shared by eval, compare and demo."""
    p.add_argument(
        "--chunk",
        type=arguments.positive_int,
        default=DEFAULT_CHUNK,
        metavar="N",
        help=f"slots of the streaming batch: worlds side by side (bounds memory; default: {DEFAULT_CHUNK})",
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help=f"progress bar (default: {progress_default})",
    )


def _eval_options(p: argparse.ArgumentParser) -> None:
    _distributed_options(p)
    p.add_argument("--csv", metavar="OUT.csv", help="write one row per world as CSV")
    p.add_argument(
        "--data", metavar="DIR", help=f"benchmark data folder for barn: and movingai: (or ${DATA_ENV})"
    )
    p.add_argument("--no-shortest", action="store_true", help="skip the true shortest paths (no path ratios)")
    p.add_argument(
        "--skip-invalid",
        action="store_true",
        help="leave out invalid world files (each reason on stderr and under 'skipped' in --json)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted eval from its journal (OUT.json.journal beside --json, or --csv)",
    )
    _batch_options(p, progress_default="on a terminal")


class _DefaultGains(str):
    """The ``--gains`` default, told apart from the same name given on the command line."""


def _planner_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--planner",
        choices=planners_registry.names(),
        default="tps",
        help="the turning-point method (tps, default) or a baseline in the same simulator: vector field "
        "histogram (vfh), curvature velocity method (cvm), dynamic window approach (dwa)",
    )


def _planners(text: str) -> tuple[str, ...]:
    from turnpoint_jax.compare import parse_planners

    try:
        return parse_planners(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _robot_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robot",
        default=None,
        metavar="NAME|FILE",
        help=f"robot profile ({', '.join(robot_names())}) or robot JSON file: the robot's size, limits, "
        "scanner and top speed (Vmax); with no --gains, its tuned preset (default: gimor, the paper's "
        "robot, with the gains' own Vmax)",
    )


def _robot(args: argparse.Namespace) -> RobotProfile | None:
    """The profile ``--robot`` names (None without it), with a note on stderr when the planners read only
    the front of its scanner."""
    if getattr(args, "robot", None) is None:
        return None
    profile = load_robot(args.robot)
    _, note = profile.planner_scanner()
    if note is not None:
        _warn(note)
    return profile


def _tuned_gains(args: argparse.Namespace, profile: RobotProfile | None) -> Gains:
    """The gains ``--gains`` names, or with ``--robot`` and no ``--gains`` the robot's tuned preset; a note
    on stderr when they were tuned for another robot than the one they run on."""
    said = False
    if profile is not None and isinstance(args.gains, _DefaultGains):
        if profile.gains is not None:
            args.gains = _DefaultGains(profile.gains)
        else:
            _warn(
                f"robot {profile.name} has no tuned gains preset; running the '{DEFAULT_GAINS}' gains "
                f"(tuned for {DEFAULT_ROBOT}) with its Vmax {profile.v_max:g} m/s"
            )
            said = True
    gains = load_gains(args.gains)
    tuned_for = load_gains_robot(args.gains)
    running = DEFAULT_ROBOT if profile is None else profile.name
    if tuned_for is not None and tuned_for != running and not said:
        _warn(f"gains {args.gains} were tuned for robot {tuned_for}; running them on robot {running}")
    if profile is not None and (note := profile.rd_note(float(gains.RD), str(args.gains))) is not None:
        _warn(note)
    return gains


def _report_robot(specs, cfg: SimConfig, params, profile: RobotProfile | None) -> dict:
    """A report's ``config.robot``: the robot the worlds ran (one a world names itself, such as BARN's
    Jackal, replaces ``--robot``'s); with worlds of several robots, the base one and the others' names."""
    from turnpoint_jax.evaluate import robot_profile

    base = DEFAULT_ROBOT if profile is None else profile.name
    named = {p.name if (p := robot_profile(s)) is not None else None for s in specs}
    if named == {None}:
        return robot_dict(cfg, base)
    if len(named) == 1:
        world_cfg, _ = world_setting(specs[0], cfg, params)
        return robot_dict(world_cfg, robot_profile(specs[0]).name)
    return {**robot_dict(cfg, base), "worlds_with_their_own_robot": sorted(n for n in named if n)}


def _with_robot(profile: RobotProfile | None, cfg: SimConfig, params):
    """``cfg`` and ``params`` for the robot (unchanged without ``--robot``)."""
    return (cfg, params) if profile is None else profile.apply(cfg, params)


def _planner_params(args: argparse.Namespace, profile: RobotProfile | None = None):
    """The parameters ``--gains`` names for ``--planner``: gains for tps (``_tuned_gains``), else the
    baseline's parameters (its defaults unless ``--gains`` was given); ``args.gains`` is set to the name
    they go by."""
    from turnpoint_jax.baselines import DEFAULT_PARAMS, load_params

    planner = args.planner
    if planners_registry.get(planner).tuned_presets:
        return _tuned_gains(args, profile)
    given = not isinstance(args.gains, _DefaultGains)
    params = load_params(planner, args.gains if given else None)
    if not given:
        args.gains = DEFAULT_PARAMS
    return params


def _package_version() -> str:
    from turnpoint_jax import __version__

    return __version__


def build_parser() -> argparse.ArgumentParser:
    """The ``turnpoint`` argument parser with every subcommand and its help."""
    parser = _Parser(
        prog=PROG,
        description="Turning-point robot navigation (Hong & Park 2011) in JAX. "
        "With no command, runs the demo (the paper's comparison, a thousand generated worlds, figures).",
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {_package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def common(p: argparse.ArgumentParser, *, plot: bool) -> None:
        p.add_argument(
            "--gains",
            default=_DefaultGains(DEFAULT_GAINS),
            metavar="NAME|FILE",
            help=f"preset ({', '.join(preset_names())}) or gains JSON file (default: {DEFAULT_GAINS})",
        )
        p.add_argument(
            "--settings",
            type=_settings,
            default="default",
            metavar="paper|default",
            help="planner margins: 'default' (measured, docs/margins.md) or 'paper' (the method as printed); "
            "',FIELD=VALUE' overrides one margin (in its unit, or 'off')",
        )
        p.add_argument("--json", metavar="OUT.json", help="write the results as JSON")
        if plot:
            p.add_argument(
                "--plot",
                metavar="OUT.png",
                help="draw it (run: the rollout; eval: a grid of sample worlds, failures first; compare: the "
                "planners' paths on the first world); the format from the suffix (.png, .pdf, .svg)",
            )
        p.add_argument(
            "--max-time",
            type=arguments.max_time,
            default=None,
            metavar="S",
            help=f"horizon of each rollout in seconds (default: {SimConfig().rollout.max_time:g})",
        )
        p.add_argument("--force", action="store_true", help="overwrite existing output files")
        _robot_option(p)

    p_run = sub.add_parser("run", help="simulate one world, recording every step")
    p_run.add_argument("world", metavar="WORLD", help="world JSON file or builtin:SUITE/NAME")
    common(p_run, plot=True)
    _planner_option(p_run)
    p_run.add_argument("--data", metavar="DIR", help=f"benchmark data folder (or ${DATA_ENV})")
    _animation_options(p_run)
    p_run.set_defaults(func=cmd_run)

    p_eval = sub.add_parser("eval", help="simulate many worlds in one batch and tabulate the outcomes")
    p_eval.add_argument(
        "worlds",
        nargs="+",
        metavar="WORLD",
        help="world JSON file, folder, builtin:SUITE or builtin:SUITE/NAME",
    )
    common(p_eval, plot=True)
    _planner_option(p_eval)
    _eval_options(p_eval)
    p_eval.set_defaults(func=cmd_eval)

    p_gains = sub.add_parser("gains", help="list the gains presets or show one set of gains")
    gsub = p_gains.add_subparsers(dest="gains_command", metavar="ACTION", help="list (default) or show")
    gsub.add_parser("list", help="list the presets (the default action)")
    p_show = gsub.add_parser("show", help="print the values of a preset or a gains file")
    p_show.add_argument("name", nargs="?", default=DEFAULT_GAINS, metavar="NAME|FILE")
    p_show.add_argument("--json", action="store_true", help="print as a gains JSON file")
    p_gains.set_defaults(func=cmd_gains)

    _demo_parser(sub)

    p_compare = sub.add_parser(
        "compare", help="run several planners on the same worlds and tabulate them (the paper's Tables 3-4)"
    )
    p_compare.add_argument("worlds", nargs="+", metavar="SUITE", help="world arguments, one suite each")
    p_compare.add_argument(
        "--planners",
        type=_planners,
        default=planners_registry.names(),
        metavar="LIST",
        help=f"comma-separated planners, in table order (default: {','.join(planners_registry.names())})",
    )
    common(p_compare, plot=True)
    p_compare.add_argument("--csv", metavar="OUT.csv", help="write one row per planner and world as CSV")
    p_compare.add_argument(
        "--data", metavar="DIR", help=f"benchmark data folder for barn: and movingai: (or ${DATA_ENV})"
    )
    p_compare.add_argument("--no-shortest", action="store_true", help="skip the true shortest paths")
    _batch_options(p_compare, progress_default="on a terminal")
    p_compare.set_defaults(func=cmd_compare)

    _bench_parser(sub)

    p_field = sub.add_parser("field", help="draw the velocity fields of Eqs. 8-9 over a world as heat maps")
    p_field.add_argument("world", metavar="WORLD", help="world JSON file or builtin:SUITE/NAME")
    p_field.add_argument(
        "--gains",
        default=_DefaultGains(DEFAULT_GAINS),
        metavar="NAME|FILE",
        help=f"preset or gains file (default: {DEFAULT_GAINS})",
    )
    p_field.add_argument(
        "--turning-point", type=_point, default=None, metavar="X,Y", help="a turning point p_t [m]"
    )
    p_field.add_argument(
        "--fields",
        type=_field_names,
        default=None,
        metavar="NAMES",
        help="comma-separated: arrival (Eq. 8), turning (Eq. 9), combined "
        "(default: arrival, or all three with --turning-point)",
    )
    p_field.add_argument(
        "--resolution",
        type=arguments.positive_float,
        default=0.05,
        metavar="M",
        help="grid step [m] (default: 0.05)",
    )
    p_field.add_argument("--normalise", action="store_true", help="colour by v_nv / Vmax")
    p_field.add_argument("--profile", action="store_true", help="add the fields along the line start-goal")
    p_field.add_argument(
        "--plot", required=True, metavar="OUT.png", help="image to write (format from the suffix)"
    )
    p_field.add_argument("--data", metavar="DIR", help=f"benchmark data folder (or ${DATA_ENV})")
    p_field.add_argument("--force", action="store_true", help="overwrite an existing image")
    _robot_option(p_field)
    p_field.set_defaults(func=cmd_field)

    from optimise.cli import add_parser as add_tune_parser  # gain tuning (optimise/)

    add_tune_parser(sub)
    for name, text in EXAMPLES.items():
        p = sub.choices[name]
        p.formatter_class = argparse.RawDescriptionHelpFormatter
        p.epilog = "examples:\n" + text
    return parser


#: The examples at the end of each subcommand's --help.
EXAMPLES = {
    "run": """  turnpoint run builtin:paper/paper_1a
  turnpoint run builtin:paper/paper_2a --plot run.png --animate run.gif
  turnpoint run my_world.json --gains paper-dm --settings paper --json run.json""",
    "eval": """  turnpoint eval builtin:utrap builtin:gaps
  turnpoint eval random:1000:seed=0 utrap:200:seed=1 --json r.json --csv r.csv --plot r.png
  turnpoint eval barn:test --data DIR --planner dwa
  turnpoint eval worlds/ --skip-invalid --json r.json    (interrupted? the same again with --resume)""",
    "compare": """  turnpoint compare builtin:paper
  turnpoint compare paperlike:16:seed=123 gaps:32:seed=7 --planners tps,dwa --json cmp.json
  turnpoint compare barn:test --data DIR --plot barn.png""",
    "field": """  turnpoint field builtin:paper/paper_1a --plot field.png
  turnpoint field builtin:paper/paper_1a --turning-point 4.3,6.0 --profile --plot field.png""",
    "demo": """  turnpoint demo
  turnpoint demo --worlds 200 --out demo-small --no-animation
  turnpoint demo --gains paper-dm --settings paper""",
    "bench": """  turnpoint bench
  turnpoint bench --worlds 1024 --skip gradient planners --json bench.json
  turnpoint bench --cpu-devices 2""",
    "tune": """  turnpoint tune --train random:192:seed=101 utrap:32:seed=102 --val random:24:seed=301 \\
                 --steps 40 --batch 8 --max-time 45 --out runs/tune
  turnpoint tune --method cmaes --train ... --val ... --steps 25 --out runs/tune
  turnpoint tune ... --out runs/tune --resume                 (continue after an interruption)""",
}


def _demo_parser(sub) -> None:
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
        type=_planners,
        default=DEMO_PLANNERS,
        metavar="LIST",
        help=f"planners of the paper comparison, tps included (default: {','.join(DEMO_PLANNERS)})",
    )
    p.add_argument(
        "--gains",
        default=_DefaultGains(DEFAULT_GAINS),
        metavar="NAME|FILE",
        help=f"the turning-point method's gains: preset ({', '.join(preset_names())}) or gains JSON file "
        f"(default: {DEFAULT_GAINS})",
    )
    p.add_argument(
        "--settings",
        type=_settings,
        default="default",
        metavar="paper|default",
        help="planner margins: 'default' (docs/margins.md) or 'paper' (the method as printed)",
    )
    p.add_argument(
        "--max-time",
        type=arguments.max_time,
        default=None,
        metavar="S",
        help=f"horizon of each rollout in seconds (default: {SimConfig().rollout.max_time:g})",
    )
    _batch_options(p, progress_default="on")
    p.add_argument("--no-animation", action="store_true", help="skip the GIF of the U-trap experiment")
    p.add_argument("--force", action="store_true", help="replace an existing --out folder")
    _robot_option(p)
    p.set_defaults(func=cmd_demo)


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


def _point(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        x, y = (float(v) for v in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres, got {text!r}") from None
    if not (abs(x) <= COORDINATE_LIMIT and abs(y) <= COORDINATE_LIMIT):  # False for NaN too
        limit = f"{COORDINATE_LIMIT:g}"
        raise argparse.ArgumentTypeError(f"expected X,Y in metres within +-{limit}, got {text!r}")
    return x, y


def _field_names(text: str) -> tuple[str, ...]:
    from turnpoint_jax.plotting import FIELD_TITLES

    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in FIELD_TITLES]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"expected names from {', '.join(FIELD_TITLES)}, got {text!r}")
    twice = [n for i, n in enumerate(names) if n in names[:i]]
    if twice:
        raise argparse.ArgumentTypeError(f"{twice[0]!r} given twice in {text!r}")
    return names


# ---------------------------------------------------------------------------------------------
# Inputs and outputs, all checked before simulating.


def _check_outputs(
    force: bool,
    json_path: str | None,
    plot_path: str | None = None,
    csv_path: str | None = None,
    animate_path: str | None = None,
    *,
    journal: Path | None = None,
    rewrite: Collection[str] = (),
) -> None:
    """Refuse now what writing the outputs later would; ``journal``: the eval's journal file, which no
    output may share, and ``rewrite``: outputs (``journal.output_key``) a resumed run may write again."""
    from turnpoint_jax.journal import output_key

    named = {"--json": json_path, "--plot": plot_path, "--csv": csv_path, "--animate": animate_path}
    paths = [(flag, p) for flag, p in named.items() if p is not None]
    for i, (flag_a, a) in enumerate(paths):
        for flag_b, b in paths[i + 1 :]:
            if Path(a).resolve() == Path(b).resolve():
                raise CliError(f"{a}: {flag_a} and {flag_b} name the same file")
        if journal is not None and Path(a).resolve() == journal.resolve():
            raise CliError(f"{a}: {flag_a} names the file of the eval's journal")
    for _, p in paths:
        check_output_path(p, force=force or output_key(p) in rewrite)
    if plot_path is not None:
        from turnpoint_jax.plotting import check_plot_path

        try:
            check_plot_path(plot_path)
        except ValueError as e:
            raise CliError(str(e)) from None
    if animate_path is not None:
        from turnpoint_jax.animation import check_animation_path

        try:
            check_animation_path(animate_path)
        except ValueError as e:
            raise CliError(str(e)) from None


def _settings(text: str) -> str:
    try:
        parse_settings(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


def _config(max_time: float | None, *, record: bool, settings: str = "default") -> SimConfig:
    cfg = (
        SimConfig.create(record=record)
        if max_time is None
        else SimConfig.create(record=record, max_time=max_time)
    )
    return cfg.replace(**parse_settings(settings))


def _progress(message: str) -> None:
    if sys.stderr.isatty():
        print(f"{PROG}: {message}", file=sys.stderr, flush=True)


def _simulate(specs: Sequence[WorldSpec], gains: Gains, cfg: SimConfig):
    from turnpoint_jax.rollout import simulate

    _progress(
        f"simulating {len(specs)} world(s), up to {cfg.rollout.max_time:g} s each (the first call compiles)"
    )
    results, records = simulate(pack_worlds(specs), gains, cfg)
    results.reached.block_until_ready()
    return results, records


# ---------------------------------------------------------------------------------------------
# Commands.


def _fmt(value: float | None, unit: str, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f} {unit}"


def cmd_run(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint run``: one world, every step recorded; its summary, and --json, --plot, --animate."""
    (suite,) = resolve_suites([args.world], data_dir=args.data)
    (spec, *rest) = suite.specs
    if rest:
        raise CliError(f"{args.world}: holds {len(rest) + 1} worlds; 'run' takes one (use 'eval' for many)")
    profile = _robot(args)
    gains = _planner_params(args, profile)
    _check_outputs(args.force, args.json, args.plot, animate_path=args.animate)
    if args.plot_step is not None and args.plot is None:
        raise CliError("--plot-step needs --plot")
    if args.plot_step is not None and not planners_registry.get(args.planner).turning_points:
        raise CliError(f"--plot-step draws the turning-point search, not the {args.planner} planner")
    cfg, gains = _with_robot(profile, _config(args.max_time, record=True, settings=args.settings), gains)
    cfg, gains = world_setting(spec, cfg.replace(planner=args.planner), gains)

    from turnpoint_jax.shortest_path import shortest_path_length

    results, records = _simulate([spec], gains, cfg)
    shortest = shortest_path_length(spec, cfg.robot.radius)
    report = run_report(
        spec, results, records, gains, cfg, gains_name=args.gains, shortest=shortest, suite=suite.label
    )
    report["config"]["settings"] = cfg.settings()
    report["config"]["robot"] = _report_robot([spec], cfg, gains, profile)
    ran_steps = len(report["trajectory"])
    if args.plot_step is not None and not -ran_steps <= args.plot_step < ran_steps:
        raise CliError(
            f"--plot-step {args.plot_step}: the rollout ran {ran_steps} steps "
            f"(use 0 to {ran_steps - 1}, or a negative step from the end)"
        )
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
    if not planners_registry.get(args.planner).turning_points:  # no modes and no turning points
        lines = [(k, v) for k, v in lines if k not in ("modes [steps]", "turning points")]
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

        _progress(f"drawing the animation ({args.frames} frames at most)")
        anim = rollout_animation(spec, records, results, cfg, gains, frames=args.frames)
        count = anim.save(args.animate, fps=args.fps, force=args.force)
        print(f"wrote {args.animate} ({count} frames at {args.fps} fps)", file=out)
    if "non_finite" in s:
        _warn(f"{spec.name}: non-finite result ({', '.join(s['non_finite'])}); flagged 'non_finite'")
        return NON_FINITE_STATUS
    return 0


def cmd_field(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint field``: the velocity fields of Eqs. 8-9 over a world as heat maps (--plot)."""
    (suite,) = resolve_suites([args.world], data_dir=args.data)
    (spec, *rest) = suite.specs
    if rest:
        raise CliError(f"{args.world}: holds {len(rest) + 1} worlds; 'field' takes one")
    profile = _robot(args)
    gains = _tuned_gains(args, profile)
    _check_outputs(args.force, None, args.plot)
    cfg, gains = _with_robot(profile, SimConfig(), gains)
    _, gains = world_setting(spec, cfg, gains)  # a world's robot profile sets Vmax (BARN)
    x0, y0, x1, y1 = spec.bounds
    if args.resolution > max(x1 - x0, y1 - y0):
        raise CliError(f"--resolution: {args.resolution:g} m is larger than the world ({spec.name})")
    fields = args.fields
    if fields is not None and "turning" in fields and args.turning_point is None:
        raise CliError("--fields turning needs --turning-point X,Y")
    from turnpoint_jax.plotting import FIELD_TITLES, save_figure, velocity_field, velocity_field_figure

    if fields is None:
        fields = ("arrival",) if args.turning_point is None else tuple(FIELD_TITLES)
    vmax = float(gains.Vmax)
    for name in fields:
        _, _, v = velocity_field(spec, gains, args.turning_point, field=name, resolution=args.resolution)
        print(
            f"{FIELD_TITLES[name]:<32} v_nv {v.min():.3f} to {v.max():.3f} m/s, "
            f"{(v >= 0.99 * vmax).mean():.1%} of the workspace at >= 0.99 Vmax",
            file=out,
        )
    fig = velocity_field_figure(
        spec,
        gains,
        args.turning_point,
        fields=fields,
        resolution=args.resolution,
        normalise=args.normalise,
        profile=args.profile,
    )
    check_output_path(args.plot, force=args.force)
    save_figure(fig, args.plot)
    print(f"wrote {args.plot}", file=out)
    return 0


_WORLD_TABLE_LIMIT = 40  # worlds: above this only the per-suite table is printed


def _evaluate(world_args: Sequence[str], args: argparse.Namespace, out: TextIO) -> int:
    from turnpoint_jax.journal import output_key
    from turnpoint_jax.sharding import is_writer

    _start_processes(args)
    skipped: list[WorldError] | None = [] if args.skip_invalid else None
    suites = resolve_suites(world_args, data_dir=args.data, skipped=skipped)
    profile = _robot(args)
    gains = _planner_params(args, profile)
    journal_file, rewrite = _journal_outputs(args)
    if is_writer():  # with several processes, process 0 alone prints and writes
        _check_outputs(args.force, args.json, args.plot, args.csv, journal=journal_file, rewrite=rewrite)
    cfg, gains = _with_robot(profile, _config(args.max_time, record=False, settings=args.settings), gains)
    cfg = cfg.replace(planner=args.planner)
    suites = _check_settings(suites, cfg, gains, skipped)
    for e in skipped or []:
        _warn(f"skipped {e}")
    n = sum(len(s.specs) for s in suites)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    journal = _open_journal(args, suites, gains, cfg) if is_writer() else None

    try:
        report, timing = evaluate(
            suites,
            gains,
            cfg,
            gains_name=args.gains,
            chunk=args.chunk,
            shortest=not args.no_shortest,
            progress=progress,
            journal=journal,
            warn=_warn,
        )
    finally:
        if journal is not None:
            journal.close()  # kept until the outputs are written: an interrupted run resumes from it
    report["config"]["settings"] = cfg.settings()
    report["config"]["robot"] = _report_robot([s for u in suites for s in u.specs], cfg, gains, profile)
    if skipped is not None:
        report["skipped"] = [{"source": e.source, "reason": str(e)} for e in skipped]
    flagged = [w for w in report["worlds"] if "non_finite" in w]
    if flagged:
        report["non_finite"] = [w["name"] for w in flagged]
    if not is_writer():
        return 0
    for w in flagged:
        _warn(f"{w['name']}: non-finite result ({', '.join(w['non_finite'])}); flagged 'non_finite'")
    which = (
        f"gains {args.gains}, settings {args.settings}"
        if planners_registry.get(args.planner).tuned_presets
        else f"planner {args.planner}, params {args.gains}"
    )
    print(
        f"{which}, horizon {cfg.rollout.max_time:g} s, "
        f"{n} worlds in {len(suites)} suite(s): "
        f"{timing['seconds']:.1f} s, {timing['worlds_per_s']:.1f} worlds/s, "
        f"{timing['world_steps_per_s']:,.0f} world-steps/s",
        file=out,
    )
    if n <= _WORLD_TABLE_LIMIT:
        print(eval_table(report), file=out)
        print(file=out)
    print(suite_table(report), file=out)

    def replaceable(path: str) -> bool:
        """Record ``path`` in the journal (a resumed run may write it again); whether it may replace a
        file, as checked before simulating."""
        if journal is not None:
            journal.add_output(path)
        return args.force or output_key(path) in rewrite

    # The figure re-runs a sample of worlds: drawn first, so a failure there leaves no other file behind.
    if args.plot is not None:
        replaceable(args.plot)
        _plot_sample(suites, report, gains, cfg, args.plot)
        print(f"wrote {args.plot}", file=out)
    if args.json is not None:
        write_report(report, args.json, force=replaceable(args.json))
        print(f"wrote {args.json}", file=out)
    if args.csv is not None:
        write_text_atomic(worlds_csv(report["worlds"]), args.csv, force=replaceable(args.csv))
        print(f"wrote {args.csv}", file=out)
    if journal is not None:
        journal.finish()
    return NON_FINITE_STATUS if flagged else 0


NON_FINITE_STATUS = 3  # eval wrote its outputs, but some results are NaN or infinite (flagged rows)


def _warn(message: str) -> None:
    print(f"{PROG}: warning: {' '.join(str(message).split())}", file=sys.stderr, flush=True)


def _check_settings(suites, cfg: SimConfig, gains: Gains, skipped: list | None):
    """Check every world's robot profile and time limit now; leave out (into ``skipped``) bad ones."""
    kept = []
    for suite in suites:
        specs = []
        for spec in suite.specs:
            try:
                world_setting(spec, cfg, gains)
            except WorldError as e:
                if skipped is None:
                    raise
                skipped.append(e)
                continue
            specs.append(spec)
        if not specs:
            raise WorldError(suite.label, "(worlds)", "names no valid worlds (every one was skipped)")
        kept.append(dataclasses.replace(suite, specs=tuple(specs)))
    return kept


def _journal_outputs(args: argparse.Namespace) -> tuple[Path | None, set[str]]:
    """The eval's journal file (None without a file output) and the outputs a resumed run may write again.

    With ``--resume`` and a journal, those are the outputs the journal says the interrupted run had begun
    to write (it stopped before deleting the journal), and writing them again gives the same bytes; the
    journal's fingerprint still has to match the run (``_open_journal``). Any other existing file needs
    ``--force``."""
    from turnpoint_jax.journal import journal_path, recorded_outputs

    output = args.json if args.json is not None else args.csv
    if output is None:
        return None, set()
    path = journal_path(output)
    return path, recorded_outputs(path) if args.resume and path.exists() else set()


def _open_journal(args: argparse.Namespace, suites, gains: Gains, cfg: SimConfig):
    """The eval's journal beside its first file output (--json, else --csv); None without one."""
    from turnpoint_jax.journal import EvalJournal, journal_path, run_fingerprint

    output = args.json if args.json is not None else args.csv
    if output is None:
        if args.resume:
            raise CliError("--resume needs --json or --csv (the journal lives beside that file)")
        return None
    import jax

    if jax.process_count() > 1:
        if args.resume:
            raise CliError("--resume works in a single process")
        return None
    entries = [(suite.label, spec) for suite in suites for spec in suite.specs]
    fingerprint = run_fingerprint(entries, gains, cfg, shortest=not args.no_shortest)
    return EvalJournal(journal_path(output), fingerprint, len(entries), resume=args.resume, force=args.force)


_PLOT_SAMPLE = 12  # worlds drawn by eval --plot


def _plot_sample(suites, report, gains: Gains, cfg: SimConfig, path: str) -> None:
    """Re-run a sample of worlds (failures first) with records and draw them in a grid."""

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
    rec_cfg = rec_cfg.replace(record=True)
    results, records = simulate(pack_worlds(chosen), rec_gains, rec_cfg)
    outcomes = [
        outcome({"reached": bool(r), "collided": bool(c)})
        for r, c in zip(results.reached, results.collided, strict=True)
    ]
    save_figure(suite_grid_figure(chosen, records, results, outcomes), path)


def cmd_eval(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint eval``: many worlds in streaming batches; per-world and per-suite tables and files."""
    return _evaluate(args.worlds, args, out)


def cmd_demo(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint demo``: the paper comparison, the generated suite, the figures folder (``demo.py``)."""
    from turnpoint_jax.demo import DemoError, choose_folder, run_demo

    profile = _robot(args)
    gains = _tuned_gains(args, profile)
    cfg = _config(args.max_time, record=False, settings=args.settings)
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


def cmd_compare(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint compare``: several planners on the same suites, tabulated as the paper's Tables 3-4."""
    from turnpoint_jax.compare import compare, compare_csv_rows, suite_tables

    suites = resolve_suites(args.worlds, data_dir=args.data)
    from turnpoint_jax.baselines import DEFAULT_PARAMS, default_params

    profile = _robot(args)
    planners = tuple(args.planners)
    tuned = [name for name in planners if planners_registry.get(name).tuned_presets]
    if not tuned and not isinstance(args.gains, _DefaultGains):
        raise CliError("--gains names the turning-point method's gains, and --planners leaves out tps")
    params, names = {}, {}
    for name in planners:  # --gains is the turning-point method's; the baselines run their defaults
        if name in tuned:
            params[name] = _tuned_gains(args, profile)
            names[name] = args.gains
        else:
            params[name], names[name] = default_params(name), DEFAULT_PARAMS
    _check_outputs(args.force, args.json, args.plot, args.csv)
    cfg = _config(args.max_time, record=False, settings=args.settings)
    for name in planners:
        robot_cfg, params[name] = _with_robot(profile, cfg, params[name])
    cfg = robot_cfg
    suites = _check_settings(suites, cfg, params[planners[0]], None)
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
    )
    report["config"]["settings"] = cfg.settings()
    report["config"]["robot"] = _report_robot(
        [s for u in suites for s in u.specs], cfg, params[planners[0]], profile
    )
    runs = ", ".join(f"{p} {timing[p]['seconds']:.1f} s" for p in planners)
    gains = f", gains {args.gains}, settings {args.settings}" if tuned else ""
    print(
        f"planners {','.join(planners)}{gains}, horizon {cfg.rollout.max_time:g} s, "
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
        results, records = _simulate([spec], g, c)
        tracks[name] = track(records, results, c)
    return tracks


def _bench_parser(sub) -> None:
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
    p.add_argument(
        "--cpu-devices",
        type=arguments.positive_int_up_to(MAX_CPU_DEVICES),
        default=None,
        metavar="N",
        help=f"split the CPU into N devices (<= {MAX_CPU_DEVICES})",
    )
    p.add_argument(
        "--skip", nargs="+", default=[], metavar="SECTION", help="early-exit, gradient, numpy, planners"
    )
    p.add_argument("--json", metavar="OUT.json", help="write the figures as JSON")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    _robot_option(p)
    p.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint bench``: raycast, step and gradient throughput against numpy (``bench.py``)."""
    from turnpoint_jax import bench

    try:
        planners = bench.parse_planners(args.planners)
        skip = bench.parse_names(args.skip, bench.SECTIONS, "section")
    except ValueError as e:
        raise CliError(f"--planners/--skip: {e}") from None
    _check_outputs(args.force, args.json)
    if args.cpu_devices is not None:
        from turnpoint_jax.sharding import cpu_devices

        try:
            cpu_devices(args.cpu_devices)
        except RuntimeError as e:
            raise CliError(f"--cpu-devices: {e}") from None
    opts = bench.BenchOptions(
        worlds=args.worlds,
        steps=args.steps,
        beams=args.beams,
        boxes=args.boxes,
        repeats=args.repeats,
        planners=planners,
        skip=skip,
        robot=_robot(args),
    )
    report = bench.run_benchmark(opts, log=_progress)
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
    if preset is not None and preset.provenance:
        print(provenance_text(preset.provenance), file=out, end="")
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
    try:
        parser = build_parser()  # its help lists the presets: a bad $TURNPOINT_PRESETS shows here
    except GainsError as e:
        return _error(str(e))
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help", "--version")):
        argv = ["demo", *argv]  # options without a command are the demo's
    try:
        args = parser.parse_args(argv)
    except _UsageError as e:
        return _error(str(e))
    except SystemExit as e:  # --help
        return e.code if isinstance(e.code, int) else 0
    compile_cache.enable(warn=_warn)  # compiled programs are kept between calls (compile_cache.py)
    try:
        return args.func(args, sys.stdout)
    except (WorldError, GainsError, InputError, SpecError, CliError) as e:  # InputError: journal too
        return _error(str(e))
    except OSError as e:  # an output that exists (use --force), a missing folder, a failed write
        return _error(_os_message(e))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
