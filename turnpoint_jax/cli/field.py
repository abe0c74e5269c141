"""``turnpoint field``: the velocity fields of Eqs. 8-9 over a world as heat maps."""

from __future__ import annotations

import argparse
from typing import TextIO

from turnpoint_jax import arguments
from turnpoint_jax.cli.common import (
    CliError,
    DefaultGains,
    check_outputs,
    robot_arg,
    robot_option,
    tuned_gains,
    with_robot,
)
from turnpoint_jax.evaluate import world_setting
from turnpoint_jax.gains_io import DEFAULT_GAINS
from turnpoint_jax.results import check_output_path
from turnpoint_jax.suites import DATA_ENV, resolve_suites
from turnpoint_jax.types import SimConfig
from turnpoint_jax.world import COORDINATE_LIMIT


def add_parser(sub) -> None:
    """The ``field`` subcommand's arguments."""
    p_field = sub.add_parser("field", help="draw the velocity fields of Eqs. 8-9 over a world as heat maps")
    p_field.add_argument("world", metavar="WORLD", help="world JSON file or builtin:SUITE/NAME")
    p_field.add_argument(
        "--gains",
        default=DefaultGains(DEFAULT_GAINS),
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
    robot_option(p_field)
    p_field.set_defaults(func=cmd_field)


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


def cmd_field(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint field``: the velocity fields of Eqs. 8-9 over a world as heat maps (--plot)."""
    (suite,) = resolve_suites([args.world], data_dir=args.data)
    (spec, *rest) = suite.specs
    if rest:
        raise CliError(f"{args.world}: holds {len(rest) + 1} worlds; 'field' takes one")
    profile = robot_arg(args)
    gains = tuned_gains(args, profile)
    check_outputs(args.force, None, args.plot)
    cfg, gains = with_robot(profile, SimConfig(), gains)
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
