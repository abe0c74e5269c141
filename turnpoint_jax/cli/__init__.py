"""The ``turnpoint`` command: run one world, evaluate many, show gains, run the demo.

    turnpoint run WORLD [--planner tps|vfh|cvm|dwa] [--gains NAME|FILE] [--plot OUT.png] [--json OUT.json]
                  [--max-time S] [--data DIR] [--plot-step N] [--animate OUT.gif|OUT.mp4] [--fps N]
                  [--frames N]
    turnpoint eval WORLDS... [--planner ...] [--gains ...] [--json OUT] [--csv OUT] [--plot OUT.png]
                   [--max-time S] [--data DIR] [--chunk N] [--no-shortest] [--progress | --no-progress]
                   [--skip-invalid] [--resume] [--cpu-devices N]
    turnpoint compare SUITE... [--planners tps,vfh,cvm,dwa] [--gains NAME|FILE] [--json OUT] [--csv OUT]
                   [--plot OUT.png] [--max-time S] [--data DIR] [--chunk N] [--no-shortest] [--force]
                   [--cpu-devices N]
    turnpoint gains [list | show [NAME|FILE] [--json]]
    turnpoint field WORLD --plot OUT.png [--gains ...] [--turning-point X,Y] [--fields NAMES] [--profile]
    turnpoint tune --train SPEC... --val SPEC... --steps N --out DIR [--method grad|cmaes|random] [--resume]
                   [--batch B] [--seed S] [--max-time S] [--force] [--gains START] [--tune-rd] [--data DIR]
                   [--cpu-devices N]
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

One module per command (``run``, ``field``, ``evaluate`` for eval, ``compare``, ``gains``, ``demo``,
``bench``; ``tune`` lives in ``optimise.cli``), what they share in ``common``, the parser in ``parser`` and
the entry point in ``entry``.
"""

from turnpoint_jax.cli.common import NON_FINITE_STATUS, PROG, CliError
from turnpoint_jax.cli.entry import main
from turnpoint_jax.cli.parser import EXAMPLES, build_parser

__all__ = ["EXAMPLES", "NON_FINITE_STATUS", "PROG", "CliError", "build_parser", "main"]
