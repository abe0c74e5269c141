"""The entry point: parse, run the command, and turn every expected failure into one line and status 2."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from turnpoint_jax import compile_cache
from turnpoint_jax.cli.common import PROG, CliError, UsageError, split_cpu, warn
from turnpoint_jax.cli.parser import build_parser
from turnpoint_jax.files import InputError
from turnpoint_jax.gains_io import GainsError
from turnpoint_jax.generators import SpecError
from turnpoint_jax.world import WorldError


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
    except UsageError as e:
        return _error(str(e))
    except SystemExit as e:  # --help
        return e.code if isinstance(e.code, int) else 0
    compile_cache.enable(warn=warn)  # compiled programs are kept between calls (compile_cache.py)
    try:
        split_cpu(args)  # --cpu-devices, before the command starts JAX's CPU backend
        return args.func(args, sys.stdout)
    except (WorldError, GainsError, InputError, SpecError, CliError) as e:  # InputError: journal too
        return _error(str(e))
    except OSError as e:  # an output that exists (use --force), a missing folder, a failed write
        return _error(_os_message(e))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
