"""The ``turnpoint`` argument parser: every subcommand's arguments, its help and its examples."""

from __future__ import annotations

import argparse

from turnpoint_jax.cli import bench, compare, demo, evaluate, field, gains, run
from turnpoint_jax.cli.common import PROG, Parser
from turnpoint_jax.version import __version__


def build_parser() -> argparse.ArgumentParser:
    """The ``turnpoint`` argument parser with every subcommand and its help."""
    parser = Parser(
        prog=PROG,
        description="Turning-point robot navigation (Hong & Park 2011) in JAX. "
        "With no command, runs the demo (the paper's comparison, a thousand generated worlds, figures).",
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    for command in (run, evaluate, gains, demo, compare, bench, field):  # the order of the help
        command.add_parser(sub)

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
