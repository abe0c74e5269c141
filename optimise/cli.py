"""``turnpoint tune``: tune the gains on training worlds, validate on others, write gains and curves.

    turnpoint tune --train SPEC... --val SPEC... --steps N --out DIR [--method grad|cmaes|random]
                   [--resume] [--batch B] [--seed S] [--max-time S] [--force] [--gains START]
                   [--tune-rd] [--data DIR] [--lr LR] [--state-clip C] [--decay G] [--smooth SIGMA]
                   [--population P] [--val-every K] [--progress | --no-progress]

Method M writes DIR/M/{gains.json, history.csv, run.json, checkpoint.npz} and redraws
DIR/learning_curve.png with every method in DIR. An existing DIR/M with outputs is refused unless
``--resume`` (continue from its checkpoint, same settings) or ``--force`` (start again) is given.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TextIO

from optimise.estimators import ESTIMATORS, SHAPINGS
from optimise.methods import Hyper
from optimise.tune import METHODS, OUTPUT_FILES
from turnpoint_jax.arguments import max_time, positive_int, positive_int_up_to  # shared by every command
from turnpoint_jax.cli.common import cpu_devices_option, gains_settings_default, settings_option
from turnpoint_jax.files import check_writable
from turnpoint_jax.turning_point import parse_settings

_DEFAULTS = Hyper()
MAX_POPULATION = 10_000  # candidates per step at most: each is a rollout of every world of the minibatch


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if not 0 <= value < 2**31:
        raise argparse.ArgumentTypeError(f"expected an integer in [0, 2^31), got {text!r}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def _line_search(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer from 0 to 16, got {text!r}") from None
    if not 0 <= value <= 16:
        raise argparse.ArgumentTypeError(f"expected an integer from 0 to 16, got {text!r}")
    return value


def _clip(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or inf, got {text!r}") from None
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"expected a number > 0 or inf, got {text!r}")
    return value


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return value


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``tune`` command to the ``turnpoint`` subparsers; returns its parser."""
    p = subparsers.add_parser("tune", help="tune the gains on training worlds (gradient, CMA-ES, random)")
    _add_run_options(p)
    _add_start_options(p)
    _add_gradient_options(p)
    _add_zeroth_order_options(p)
    _add_line_search_options(p)
    _add_objective_options(p)
    p.add_argument(
        "--population",
        type=positive_int_up_to(MAX_POPULATION),
        default=_DEFAULTS.population,
        metavar="P",
        help=f"cmaes/random: candidates per step ({_DEFAULTS.population}; <= {MAX_POPULATION:,})",
    )
    p.add_argument(
        "--val-every",
        type=positive_int,
        default=_DEFAULTS.val_every,
        metavar="K",
        help=f"validate every K steps ({_DEFAULTS.val_every})",
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: on a terminal)",
    )
    cpu_devices_option(p)
    p.set_defaults(func=run)
    return p


def _add_run_options(p: argparse.ArgumentParser) -> None:
    """The worlds, the method, the length of the run, its folder, minibatch, seed and horizon."""
    p.add_argument(
        "--train", nargs="+", required=True, metavar="SPEC", help="training worlds (any world argument)"
    )
    p.add_argument(
        "--val", nargs="+", required=True, metavar="SPEC", help="validation worlds, never trained on"
    )
    p.add_argument(
        "--steps",
        type=positive_int,
        default=None,
        metavar="N",
        help="optimisation steps (at most; needed unless --time-budget is given)",
    )
    p.add_argument(
        "--time-budget",
        type=_positive_float,
        default=None,
        metavar="SECONDS",
        help="wall time of the run (training and validation, over every --resume): no step starts "
        "after it; the run then validates, keeps the best on validation and writes its outputs",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (DIR/METHOD/ per method)")
    p.add_argument("--method", choices=METHODS, default="grad", help="tuner (default: grad)")
    p.add_argument("--resume", action="store_true", help="continue DIR/METHOD from its checkpoint")
    p.add_argument("--force", action="store_true", help="replace DIR/METHOD's outputs and start again")
    p.add_argument("--batch", type=positive_int, default=16, metavar="B", help="worlds per minibatch (16)")
    p.add_argument("--seed", type=_seed, default=0, metavar="S", help="seed of minibatches and samples (0)")
    p.add_argument(
        "--max-time",
        type=max_time,
        default=None,
        metavar="S",
        help="horizon of the tuning rollouts [s] (default: the worlds' own, 90 s or BARN's 100 s)",
    )


def _add_start_options(p: argparse.ArgumentParser) -> None:
    """Where the tuning starts: the gains, the robot and the benchmark data."""
    p.add_argument(
        "--gains", default="paper-dm", metavar="START", help="start gains: preset or file (paper-dm)"
    )
    p.add_argument("--tune-rd", action="store_true", help="also tune R_D, the DRC radius")
    p.add_argument(
        "--robot",
        default=None,
        metavar="NAME|FILE",
        help="robot profile or robot JSON file to tune for: its size, limits, scanner and Vmax "
        "(default: gimor, the paper's robot, with the start gains' Vmax); worlds that name their own "
        "robot (BARN's) keep it",
    )
    p.add_argument("--data", metavar="DIR", help="benchmark data folder for barn: and movingai:")
    settings_option(p)


def _add_gradient_options(p: argparse.ArgumentParser) -> None:
    """The gradient method's step: its rate, smoothing, backward pass and estimate."""
    p.add_argument(
        "--lr",
        type=_positive_float,
        default=_DEFAULTS.lr,
        help=f"grad: Adam's peak rate, or rprop's first step per coordinate ({_DEFAULTS.lr:g})",
    )
    p.add_argument(
        "--optimizer",
        choices=("adam", "rprop"),
        default=_DEFAULTS.optimizer,
        help="grad: the update: adam, or rprop (each coordinate's step grows while its sign holds and "
        f"halves when it flips; optimise/gradient.py) (default: {_DEFAULTS.optimizer})",
    )
    p.add_argument(
        "--smooth",
        type=_non_negative_float,
        default=_DEFAULTS.smooth,
        metavar="SIGMA",
        help="grad: randomised smoothing, per-world Gaussian perturbation of the raw gains (0: off)",
    )
    p.add_argument(
        "--state-clip",
        type=_clip,
        default=_DEFAULTS.state_clip,
        metavar="C",
        help=f"grad: cut the backward pass's cotangent of the robot state to norm C per step "
        f"({_DEFAULTS.state_clip:g}; inf: the exact pathwise gradient)",
    )
    p.add_argument(
        "--decay",
        type=_positive_float,
        default=_DEFAULTS.decay,
        metavar="G",
        help=f"grad: a step's influence on later costs fades by G per step in the backward pass "
        f"({_DEFAULTS.decay:g}: none)",
    )
    p.add_argument(
        "--estimator",
        choices=ESTIMATORS,
        default=_DEFAULTS.estimator,
        help="grad: the gradient estimate followed: pathwise (autodiff through the rollout), zeroth "
        "(antithetic Gaussian differences) or blend (their alpha-order, inverse-variance blend; "
        f"optimise/estimators.py) (default: {_DEFAULTS.estimator})",
    )


def _add_zeroth_order_options(p: argparse.ArgumentParser) -> None:
    """The zeroth-order estimate of the gradient method (``--estimator zeroth`` or ``blend``)."""
    p.add_argument(
        "--zo-samples",
        type=positive_int_up_to(MAX_POPULATION),
        default=_DEFAULTS.zo_samples,
        metavar="K",
        help=f"grad, zeroth and blend: antithetic pairs per world ({_DEFAULTS.zo_samples})",
    )
    p.add_argument(
        "--zo-sigma",
        type=_positive_float,
        default=_DEFAULTS.zo_sigma,
        metavar="SIGMA",
        help="grad, zeroth and blend: smoothing of the zeroth-order estimate [raw units] "
        f"({_DEFAULTS.zo_sigma:g})",
    )
    p.add_argument(
        "--zo-shaping",
        choices=SHAPINGS,
        default=_DEFAULTS.zo_shaping,
        help="grad, zeroth and blend: the antithetic differences as they are (none) or as signed ranks "
        f"of their sizes, so that no single world's flip outweighs the rest ({_DEFAULTS.zo_shaping})",
    )


def _add_line_search_options(p: argparse.ArgumentParser) -> None:
    """The gradient method's line search along Adam's update."""
    p.add_argument(
        "--line-search",
        type=_line_search,
        default=_DEFAULTS.line_search,
        metavar="N",
        help="grad: try N lengths of each step along Adam's update (and standing still) on the step's "
        "minibatch and take the best; the lengths follow the last choice (optimise/gradient.py) "
        f"(default: {_DEFAULTS.line_search}, off)",
    )
    p.add_argument(
        "--ls-margin",
        type=_non_negative_float,
        default=_DEFAULTS.ls_margin,
        metavar="Z",
        help="grad, line search: take a length only where it beats standing still by Z standard errors "
        f"of the paired change over the minibatch's worlds ({_DEFAULTS.ls_margin:g}; 0: any decrease)",
    )
    p.add_argument(
        "--ls-split",
        action="store_true",
        help="grad, line search: estimate the direction on the first half of each minibatch and choose "
        "the length on the other half (--batch counts both)",
    )


def _add_objective_options(p: argparse.ArgumentParser) -> None:
    """The training objective: noise draws per world and the smoothness term."""
    p.add_argument(
        "--noise-samples",
        type=positive_int_up_to(MAX_POPULATION),
        default=1,
        metavar="K",
        help="average the training objective over K draws of the robot's noise per world (domain "
        "randomisation; needs a robot with range, command or pose noise, --robot FILE) (default: 1)",
    )
    p.add_argument(
        "--smoothness",
        type=_non_negative_float,
        default=0.0,
        metavar="W",
        help="weight of the smoothness term of the training objective: W seconds per rad/s of summed "
        "change of the angular speed (0: time only; the validation that keeps the best counts time) "
        "(default: 0)",
    )


class TuneError(ValueError):
    """A problem with a ``turnpoint tune`` command line or its run folder; reported as one line."""


def _have_evosax() -> bool:
    """Whether evosax (CMA-ES, the ``cmaes`` extra) can be imported."""
    try:
        import evosax  # noqa: F401
    except ImportError:
        return False
    return True


def _cli_error(message: str) -> Exception:
    return TuneError(message)


def _check_out(out: str) -> None:
    """Refuse an ``--out`` that is a file, or under which no folder can be made (missing folders are
    made, as in ``mkdir -p``)."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise _cli_error(f"--out {out}: exists and is not a folder")
    base = path
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise _cli_error(f"--out {out}: {base} is not a folder")
    try:
        check_writable(base)
    except OSError as e:
        raise _cli_error(f"--out {out}: cannot make folders in {base} ({e.strerror})") from None


def _prepare_folder(folder: Path, *, resume: bool, force: bool) -> None:
    if resume and force:
        raise _cli_error("--resume and --force exclude each other (continue a run, or start it again)")
    if folder.exists() and not folder.is_dir():
        raise _cli_error(f"{folder}: exists and is not a folder")
    outputs = [folder / f for f in OUTPUT_FILES if (folder / f).exists()]
    if outputs and not (resume or force):
        raise _cli_error(
            f"{folder}: holds a tuning run's outputs ({outputs[0].name}); pass --resume to continue it "
            "or --force to replace it"
        )
    if force:
        for path in outputs:
            path.unlink()
    folder.mkdir(parents=True, exist_ok=True)


def run(args: argparse.Namespace, out: TextIO) -> int:
    """Run ``turnpoint tune`` with parsed ``args``; print a summary on ``out``; return the exit status.

    Problems of the command line or the run folder print ``turnpoint: error: ...`` (one line) and return
    2 here; those of worlds and gains files are raised to ``turnpoint_jax.cli.main``, which does the same.
    """
    try:
        return _run(args, out)
    except TuneError as e:
        print(f"turnpoint: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2


def _robot_name(train, robot) -> str:
    """The robot a run tunes for: the one its worlds name (BARN's Jackal), else ``--robot``'s, else the
    default (``load_sets`` has checked that every world runs the same robot setting)."""
    from turnpoint_jax.evaluate import robot_profile
    from turnpoint_jax.robots import DEFAULT_ROBOT

    named = robot_profile(train.specs[0])
    if named is not None:
        return named.name
    return DEFAULT_ROBOT if robot is None else robot.name


def _run(args: argparse.Namespace, out: TextIO) -> int:
    from optimise.tune import RunError, Tuner

    _check_out(args.out)
    if args.steps is None and args.time_budget is None:
        raise _cli_error("give --steps N, --time-budget SECONDS, or both")
    if args.method == "cmaes" and not _have_evosax():
        raise _cli_error(
            "--method cmaes needs evosax, an optional dependency: pip install 'turnpoint-jax[cmaes]'"
        )
    folder = Path(args.out) / args.method
    train, val, cfg, start, space, raw0, robot = _load(args)
    _check_with_worlds(args, cfg)
    settings = _settings(args, train, cfg, start, space, robot)
    _prepare_folder(folder, resume=args.resume, force=args.force)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    print(
        f"tune {args.method}: {train.size} training worlds ({train.label}), {val.size} validation worlds, "
        f"batch {min(args.batch, train.size)}, horizon {cfg.rollout.max_time:g} s, "
        f"tuning {', '.join(space.fields)}",
        file=out,
        flush=True,
    )
    try:
        summary = Tuner(settings, train, val, folder).run(
            raw0,
            args.steps if args.steps is not None else 2**31 - 1,
            resume=args.resume,
            progress_bar=progress,
            time_budget=args.time_budget,
        )
    except RunError as e:
        raise _cli_error(str(e)) from None
    _print_summary(args, summary, folder, out)
    return 0


def _load(args: argparse.Namespace):
    """The start gains, the robot (warning about its scanner and R_D on stderr), the world sets, the
    search space and the start point in it: ``(train, val, cfg, start, space, raw0, robot)``."""
    from optimise.data import SettingError, load_sets
    from optimise.params import BoundsError, from_gains, make_space
    from turnpoint_jax.gains_io import load_gains
    from turnpoint_jax.robots import load_robot

    start = load_gains(args.gains)
    gains_settings_default(args)  # without --settings, those the start gains name (the barn preset's)
    robot = None if args.robot is None else load_robot(args.robot)
    if robot is not None:
        _, note = robot.planner_scanner()
        rd_note = None if args.tune_rd else robot.rd_note(float(start.RD), str(args.gains))
        for line in (note, rd_note):
            if line is not None:
                print(f"turnpoint: warning: {line}", file=sys.stderr)
    try:
        train, val, cfg, start = load_sets(
            args.train,
            args.val,
            data_dir=args.data,
            max_time=args.max_time,
            gains=start,
            robot=robot,
            settings=parse_settings(args.settings),
        )
    except SettingError as e:
        raise _cli_error(str(e)) from None
    space = make_space(tune_rd=args.tune_rd, radius=cfg.robot.radius)
    try:
        raw0 = from_gains(start, space, source=args.gains)
    except BoundsError as e:
        raise _cli_error(str(e)) from None
    return train, val, cfg, start, space, raw0, robot


def _check_with_worlds(args: argparse.Namespace, cfg) -> None:
    """The option checks that need the run's configuration (its robot's noise) or come after it."""
    if args.noise_samples > 1 and not cfg.noisy():
        raise _cli_error(
            f"--noise-samples {args.noise_samples}: the robot has no noise to draw (give --robot a file "
            "with scanner.range_noise_m, command_noise_v_mps, command_noise_w_radps, pose_noise_m or "
            "pose_noise_rad)"
        )
    if args.ls_split and (args.line_search == 0 or args.batch < 2):
        raise _cli_error("--ls-split: needs --line-search N > 0 and --batch of at least 2 (a half for each)")
    if args.decay > 1.0:
        raise _cli_error(f"--decay: must be in (0, 1], got {args.decay:g}")


def _settings(args: argparse.Namespace, train, cfg, start, space, robot):
    """The run's ``RunSettings`` (what a ``--resume`` must match) from the options and what was loaded."""
    from optimise.methods import RunSettings
    from optimise.objective import SurrogateConfig

    hyper = Hyper(
        lr=args.lr,
        smooth=args.smooth,
        population=args.population,
        val_every=args.val_every,
        decay=args.decay,
        state_clip=args.state_clip,
        estimator=args.estimator,
        zo_samples=args.zo_samples,
        zo_sigma=args.zo_sigma,
        zo_shaping=args.zo_shaping,
        optimizer=args.optimizer,
        line_search=args.line_search,
        ls_margin=args.ls_margin,
        ls_split=args.ls_split,
    )
    return RunSettings(
        method=args.method,
        train=tuple(args.train),
        val=tuple(args.val),
        batch=args.batch,
        seed=args.seed,
        gains_name=str(args.gains),
        start=start,
        space=space,
        cfg=cfg,
        scfg=SurrogateConfig(noise_samples=args.noise_samples, smoothness_weight=args.smoothness),
        hyper=hyper,
        robot=_robot_name(train, robot),
    )


def _print_summary(args: argparse.Namespace, summary: dict, folder: Path, out: TextIO) -> None:
    """The start and best validation figures, the tuned gains and the files written."""
    s, b = summary["start"], summary["best"]
    print(
        f"start gains ({args.gains}): validation time {s['time_s']:.2f} s, success {s['success']:.3f}, "
        f"collisions {s['collisions']:.3f}",
        file=out,
    )
    print(
        f"best (step {b['step']}): validation time {b['time_s']:.2f} s, success {b['success']:.3f}, "
        f"collisions {b['collisions']:.3f}; {summary['steps']} steps, {summary['rollouts']} training "
        f"rollouts, {summary['wall_s']:.0f} s",
        file=out,
    )
    print(f"gains: {json.dumps(summary['gains'])}", file=out)
    print(
        f"wrote {folder / 'gains.json'}, {folder / 'history.csv'}, {Path(args.out) / 'learning_curve.png'}",
        file=out,
    )
