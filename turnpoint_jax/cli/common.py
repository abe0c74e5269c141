"""What every ``turnpoint`` command shares: the one-line errors, the shared options and their checks, the
gains and robot a command runs, its configuration, and the checks of its outputs before anything runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Collection, Sequence
from pathlib import Path

from turnpoint_jax import arguments
from turnpoint_jax import planner as planners_registry
from turnpoint_jax.evaluate import DEFAULT_CHUNK, world_setting
from turnpoint_jax.gains_io import DEFAULT_GAINS, load_gains, load_gains_robot, load_gains_settings
from turnpoint_jax.presets import preset_names
from turnpoint_jax.results import check_output_path, robot_dict
from turnpoint_jax.robots import DEFAULT_ROBOT, RobotProfile, load_robot, robot_names
from turnpoint_jax.turning_point import parse_settings
from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.world import WorldError, WorldSpec, pack_worlds

PROG = "turnpoint"


NON_FINITE_STATUS = 3  # eval wrote its outputs, but some results are NaN or infinite (flagged rows)


class CliError(Exception):
    """A problem with the command line or its files, reported as one line."""


class UsageError(Exception):
    pass


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump), raised instead of exiting."""

    def error(self, message: str):  # type: ignore[override]
        raise UsageError(f"{message} (see '{self.prog} --help')")


def warn(message: str) -> None:
    print(f"{PROG}: warning: {' '.join(str(message).split())}", file=sys.stderr, flush=True)


def progress(message: str) -> None:
    if sys.stderr.isatty():
        print(f"{PROG}: {message}", file=sys.stderr, flush=True)


def host_port(text: str) -> str:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return text


def cpu_devices_option(p: argparse.ArgumentParser) -> None:
    """--cpu-devices: this process's CPU split into several JAX devices (docs/scaling.md)."""
    from turnpoint_jax.sharding import MAX_CPU_DEVICES

    p.add_argument(
        "--cpu-devices",
        type=arguments.positive_int_up_to(MAX_CPU_DEVICES),
        default=None,
        metavar="N",
        help=f"split the CPU into N devices, each running its share of the batch (<= {MAX_CPU_DEVICES})",
    )


def split_cpu(args: argparse.Namespace) -> None:
    """Apply --cpu-devices where the command has it (the entry point calls this before the command)."""
    if getattr(args, "cpu_devices", None) is None:
        return
    from turnpoint_jax.sharding import cpu_devices

    try:
        cpu_devices(args.cpu_devices)
    except RuntimeError as e:
        raise CliError(f"--cpu-devices: {e}") from None


def distributed_options(p: argparse.ArgumentParser) -> None:
    """Several devices or processes (machines) sharing one evaluation (turnpoint_jax.sharding,
    docs/scaling.md)."""
    cpu_devices_option(p)
    p.add_argument(
        "--coordinator",
        type=host_port,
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


def start_processes(args: argparse.Namespace) -> None:
    """Join a multi-process run if one is asked for (before anything else uses JAX)."""
    from turnpoint_jax.sharding import initialize

    n, i = args.num_processes, args.process_id
    if n is not None and i is not None and i >= n:
        raise CliError(f"--process-id {i} must be below --num-processes {n}")
    try:
        initialize(args.coordinator, n, i, timeout_s=args.process_timeout)
    except (RuntimeError, ValueError) as e:
        raise CliError(f"multi-process start failed: {e}") from None


def batch_options(p: argparse.ArgumentParser, *, progress_default: str) -> None:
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


class DefaultGains(str):
    """The ``--gains`` default, told apart from the same name given on the command line."""


class DefaultSettings(str):
    """The ``--settings`` default, told apart from the same name given on the command line: it gives
    way to the settings the gains name (``tuned_gains``)."""


def planner_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--planner",
        choices=planners_registry.names(),
        default="tps",
        help="the turning-point method (tps, default) or a baseline in the same simulator: vector field "
        "histogram (vfh), curvature velocity method (cvm), dynamic window approach (dwa)",
    )


def planner_list(text: str) -> tuple[str, ...]:
    from turnpoint_jax.compare import parse_planners

    try:
        return parse_planners(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def robot_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robot",
        default=None,
        metavar="NAME|FILE",
        help=f"robot profile ({', '.join(robot_names())}) or robot JSON file: the robot's size, limits, "
        "scanner and top speed (Vmax); with no --gains, its tuned preset (default: gimor, the paper's "
        "robot, with the gains' own Vmax)",
    )


def robot_arg(args: argparse.Namespace) -> RobotProfile | None:
    """The profile ``--robot`` names (None without it), with a note on stderr when the planners read only
    the front of its scanner."""
    if getattr(args, "robot", None) is None:
        return None
    profile = load_robot(args.robot)
    _, note = profile.planner_scanner()
    if note is not None:
        warn(note)
    return profile


def running_robots(specs: Sequence[WorldSpec] | None, profile: RobotProfile | None) -> list[str]:
    """The robots ``specs`` run on, sorted: each world's own (``meta.robot_profile``, BARN's Jackal), else
    ``--robot``'s, else the default; with no worlds given, ``--robot``'s or the default."""
    from turnpoint_jax.evaluate import robot_profile

    base = DEFAULT_ROBOT if profile is None else profile.name
    if not specs:
        return [base]
    return sorted({p.name if (p := robot_profile(s)) is not None else base for s in specs})


def gains_settings_default(args: argparse.Namespace) -> None:
    """Without ``--settings``, ``args.settings`` becomes the settings ``args.gains`` name (a preset's or
    a gains file's ``"settings"``, such as the ``barn`` preset's), when they name any."""
    if isinstance(getattr(args, "settings", None), DefaultSettings):
        own = load_gains_settings(args.gains)
        if own is not None:
            args.settings = own


def tuned_gains(
    args: argparse.Namespace, profile: RobotProfile | None, specs: Sequence[WorldSpec] | None = None
) -> Gains:
    """The gains ``--gains`` names, or with ``--robot`` and no ``--gains`` the robot's tuned preset; a note
    on stderr when they were tuned for another robot than one they run on (``running_robots``: a world
    that names its own robot runs on it)."""
    said = False
    if profile is not None and isinstance(args.gains, DefaultGains):
        if profile.gains is not None:
            args.gains = DefaultGains(profile.gains)
        else:
            warn(
                f"robot {profile.name} has no tuned gains preset; running the '{DEFAULT_GAINS}' gains "
                f"(tuned for {DEFAULT_ROBOT}) with its Vmax {profile.v_max:g} m/s"
            )
            said = True
    gains = load_gains(args.gains)
    gains_settings_default(args)
    tuned_for = load_gains_robot(args.gains)
    others = [name for name in running_robots(specs, profile) if name != tuned_for]
    if tuned_for is not None and others and not said:
        robots = f"robot {others[0]}" if len(others) == 1 else f"robots {', '.join(others)}"
        warn(f"gains {args.gains} were tuned for robot {tuned_for}; running them on {robots}")
    if profile is not None and (note := profile.rd_note(float(gains.RD), str(args.gains))) is not None:
        warn(note)
    return gains


def report_robot(specs, cfg: SimConfig, params, profile: RobotProfile | None) -> dict:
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


def horizon_text(specs: Sequence[WorldSpec], cfg: SimConfig) -> str:
    """A header's 'horizon H s': ``cfg``'s, and the time limits of the worlds that set their own
    (``meta.time_limit_s``, BARN's 100 s), which replace it (``evaluate.world_setting``)."""
    own = [float(s.meta["time_limit_s"]) for s in specs if s.meta.get("time_limit_s") is not None]
    limits = ", ".join(f"{x:g}" for x in sorted(set(own)))
    if own and len(own) == len(specs):
        return f"horizon {limits} s (the worlds' own)"
    text = f"horizon {cfg.rollout.max_time:g} s"
    return f"{text} ({len(own)} of the worlds their own: {limits} s)" if own else text


def with_robot(profile: RobotProfile | None, cfg: SimConfig, params):
    """``cfg`` and ``params`` for the robot (unchanged without ``--robot``)."""
    return (cfg, params) if profile is None else profile.apply(cfg, params)


def planner_params(
    args: argparse.Namespace, profile: RobotProfile | None = None, specs: Sequence[WorldSpec] | None = None
):
    """The parameters ``--gains`` names for ``--planner``: gains for tps (``tuned_gains``), else the
    baseline's parameters (its defaults unless ``--gains`` was given); ``args.gains`` is set to the name
    they go by."""
    from turnpoint_jax.baselines import DEFAULT_PARAMS, load_params

    planner = args.planner
    if planners_registry.get(planner).tuned_presets:
        return tuned_gains(args, profile, specs)
    given = not isinstance(args.gains, DefaultGains)
    params = load_params(planner, args.gains if given else None)
    if not given:
        args.gains = DEFAULT_PARAMS
    return params


def settings_arg(text: str) -> str:
    try:
        parse_settings(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


def sim_config(max_time: float | None, *, record: bool, settings: str = "default") -> SimConfig:
    cfg = (
        SimConfig.create(record=record)
        if max_time is None
        else SimConfig.create(record=record, max_time=max_time)
    )
    return cfg.replace(**parse_settings(settings))


def simulate_worlds(specs: Sequence[WorldSpec], gains: Gains, cfg: SimConfig):
    from turnpoint_jax.rollout import simulate

    progress(
        f"simulating {len(specs)} world(s), up to {cfg.rollout.max_time:g} s each (the first call compiles)"
    )
    results, records = simulate(pack_worlds(specs), gains, cfg)
    results.reached.block_until_ready()
    return results, records


def check_outputs(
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


def check_world_settings(suites, cfg: SimConfig, gains: Gains, skipped: list | None):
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


def settings_option(p: argparse.ArgumentParser) -> None:
    """--settings: the planner margins (run, eval, compare and demo)."""
    p.add_argument(
        "--settings",
        type=settings_arg,
        default=DefaultSettings("default"),
        metavar="paper|default",
        help="planner margins: 'default' (measured, docs/margins.md) or 'paper' (the method as printed); "
        "',FIELD=VALUE' overrides one margin (in its unit, or 'off') (default: the settings the gains "
        "name, as the barn preset does, else 'default')",
    )


def max_time_option(p: argparse.ArgumentParser) -> None:
    """--max-time: the horizon of each rollout (run, eval, compare and demo)."""
    p.add_argument(
        "--max-time",
        type=arguments.max_time,
        default=None,
        metavar="S",
        help=f"horizon of each rollout in seconds (default: {SimConfig().rollout.max_time:g})",
    )


def output_options(p: argparse.ArgumentParser) -> None:
    """--gains, --settings, --json, --plot, --max-time, --force and --robot (run, eval and compare)."""
    p.add_argument(
        "--gains",
        default=DefaultGains(DEFAULT_GAINS),
        metavar="NAME|FILE",
        help=f"preset ({', '.join(preset_names())}) or gains JSON file (default: {DEFAULT_GAINS})",
    )
    settings_option(p)
    p.add_argument("--json", metavar="OUT.json", help="write the results as JSON")
    p.add_argument(
        "--plot",
        metavar="OUT.png",
        help="draw it (run: the rollout; eval: a grid of sample worlds, failures first; compare: the "
        "planners' paths on the first world); the format from the suffix (.png, .pdf, .svg)",
    )
    max_time_option(p)
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    robot_option(p)
