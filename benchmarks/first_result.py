"""Time to first result: the command line cold, warm, and warm without its kept traced programs.

``python benchmarks/first_result.py [--rounds R] [COMMAND ...]``

Each command (default: ``turnpoint run builtin:paper/paper_1a`` and ``turnpoint eval builtin:paper``)
runs as a user would run it, a fresh process each time, in four states, one round after the other:

- ``off``: no cache at all (``TURNPOINT_CACHE_DIR=off``);
- ``cold``: an empty cache folder (the first call on a machine);
- ``warm``: the same folder again (every later call): compiled programs and traced programs kept;
- ``compiled only``: the folder with its ``traced`` subfolder removed, so the call traces the model again
  and loads only the compiled program (what a warm call was before traced programs were kept).

A round runs every command in every state, each in a cache folder of its own made for the round; every
other round takes the states in the reverse order, so a machine that slows down or speeds up during the
run does not favour one state. Each line gives the wall time of every state and ``warm / cold``, the
ratio issue targets are set in (a warm ``turnpoint run`` at most a third of the cold one). Wall times are
of the whole process: starting Python, importing JAX, reading the world, the rollout and the report.
The commands run in the round's scratch folder, so what they write (a demo's folder) goes with it.
"""

from __future__ import annotations

import argparse
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMMANDS = ("turnpoint run builtin:paper/paper_1a", "turnpoint eval builtin:paper")
STATES = ("off", "cold", "warm", "compiled only")
ORDERS = (("cold", "warm", "compiled only", "off"), ("off", "cold", "compiled only", "warm"))


def _timed(argv: list[str], env: dict[str, str], cwd: Path) -> float:
    start = time.perf_counter()
    proc = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True)
    took = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{shlex.join(argv)}: exit status {proc.returncode}\n{proc.stderr[-2000:]}")
    return took


def _argv(command: str) -> list[str]:
    words = shlex.split(command)
    if words[0] == "turnpoint":  # the installed entry point, from this interpreter's environment
        words = [sys.executable, "-m", "turnpoint_jax.cli", *words[1:]]
    return words


def run_round(command: str, order: tuple[str, ...]) -> dict[str, float]:
    base = {k: v for k, v in os.environ.items() if not k.startswith("JAX_COMPILATION_CACHE")}
    times: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="turnpoint-first-result-") as tmp:
        folder = Path(tmp) / "xla"
        env = {**base, "TURNPOINT_CACHE_DIR": str(folder)}
        for state in order:
            if state == "off":
                times[state] = _timed(_argv(command), {**base, "TURNPOINT_CACHE_DIR": "off"}, Path(tmp))
            elif state == "cold":
                shutil.rmtree(folder, ignore_errors=True)
                times[state] = _timed(_argv(command), env, Path(tmp))
            elif state == "warm":
                times[state] = _timed(_argv(command), env, Path(tmp))
            else:
                shutil.rmtree(folder / "traced", ignore_errors=True)
                times[state] = _timed(_argv(command), env, Path(tmp))  # traces, and keeps the programs again
    return times


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("commands", nargs="*", default=list(COMMANDS))
    p.add_argument("--rounds", type=int, default=2)
    args = p.parse_args(argv)
    for command in args.commands:
        for r in range(args.rounds):
            # cold comes before warm and compiled-only (they use its folder); "off" goes first or last.
            order = ORDERS[r % 2]
            t = run_round(command, order)
            cells = "  ".join(f"{s} {t[s]:5.2f} s" for s in STATES)
            print(f"{command}  round {r + 1}: {cells}  warm / cold {t['warm'] / t['cold']:.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
