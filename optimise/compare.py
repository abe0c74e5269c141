"""Compare ``turnpoint eval --json`` reports of several gains on the same worlds (held-out evaluation).

    python -m optimise.compare --horizon 90 NAME=REPORT.json [NAME=REPORT.json ...] [--out TABLE.md]

For each report: success, collision and timeout rates, the eval's own mean time to goal (over the worlds
that gains reached), the mean time to goal with failures counted as the horizon (every world), and the
mean over the worlds that every compared gains reached (a paired comparison, same worlds for all).
The first report is the reference of the relative changes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def load(path: str) -> dict:
    """An eval report (``turnpoint eval --json``) read from ``path``."""
    return json.loads(Path(path).read_text(encoding="utf-8"))


def table(named: list[tuple[str, dict]], horizon: float) -> str:
    """A markdown table of the reports in ``named`` ((name, eval report) pairs, same worlds)."""
    names = [[r["name"] for r in rep["worlds"]] for _, rep in named]
    if any(n != names[0] for n in names[1:]):
        raise ValueError("the reports do not hold the same worlds in the same order")
    reached = np.array([[bool(r["reached"]) for r in rep["worlds"]] for _, rep in named])
    times = np.array(
        [[r["time_to_goal_s"] if r["reached"] else horizon for r in rep["worlds"]] for _, rep in named],
        np.float64,
    )
    common = reached.all(axis=0)
    rows = []
    for i, (name, rep) in enumerate(named):
        s = rep["summary"]
        all_worlds = float(times[i].mean())
        paired = float(times[i][common].mean()) if common.any() else float("nan")
        rows.append((name, s, all_worlds, paired))
    ref = rows[0]

    def rel(x: float, r: float) -> str:
        return f"{100.0 * (x - r) / r:+.1f}%" if r else "-"

    lines = [
        f"{len(names[0])} worlds; horizon {horizon:g} s; {int(common.sum())} worlds reached by every gains.",
        "",
        "| gains | success | collisions | timeouts | mean time, reached (eval) | mean time, failures = "
        "horizon | vs first | mean time, worlds all reached | vs first |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s, all_worlds, paired in rows:
        reached_mean = s["mean_time_to_goal_s"]
        lines.append(
            f"| {name} | {s['success_rate']:.3f} | {s['collision_rate']:.3f} | {s['timeout_rate']:.3f} | "
            f"{reached_mean if reached_mean is not None else '-'} | {all_worlds:.2f} | "
            f"{rel(all_worlds, ref[2])} | {paired:.2f} | {rel(paired, ref[3])} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """``python -m optimise.compare NAME=REPORT.json ... --horizon S``: the comparison table; exit status."""
    parser = argparse.ArgumentParser(prog="python -m optimise.compare", description=__doc__.split("\n\n")[0])
    parser.add_argument("reports", nargs="+", metavar="NAME=REPORT.json")
    parser.add_argument("--horizon", type=float, required=True, help="[s] the eval's horizon (90; BARN 100)")
    parser.add_argument("--out", metavar="TABLE.md")
    args = parser.parse_args(argv)
    named = []
    for item in args.reports:
        name, sep, path = item.partition("=")
        if not sep:
            parser.error(f"expected NAME=REPORT.json, got {item!r}")
        named.append((name, load(path)))
    text = table(named, args.horizon)
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
