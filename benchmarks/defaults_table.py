"""The evidence table for the shipped defaults: every gains preset with the paper's and the default settings.

Runs, for each preset and each of ``--settings paper`` and ``--settings default``, the two commands

    turnpoint eval builtin:paper builtin:utrap builtin:gaps builtin:rooms --gains G --settings S --json ...
    turnpoint eval barn:test --data DIR --gains G --settings S --json ...

(the second only when the BARN data is there), and prints one Markdown row per (preset, settings, suite
group): successes, collisions and time-outs as counts, the median path / true shortest path and the
median time / (shortest path / Vmax) over the reached worlds, and the command. The JSON reports stay in
``--out`` (a finished one is reused, so an interrupted run continues where it stopped).

    python benchmarks/defaults_table.py --data ../shared/data --out runs/defaults
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import sys
from pathlib import Path

from turnpoint_jax import cli
from turnpoint_jax.presets import preset_names

SHIPPED = ("builtin:paper", "builtin:utrap", "builtin:gaps", "builtin:rooms")
SETTINGS = ("paper", "default")


def _median(rows, key):
    values = [r[key] for r in rows if r["reached"] and r.get(key) is not None]
    return f"{statistics.median(values):.3f}" if values else "-"


def row(report_path: Path, preset: str, settings: str, label: str, command: str) -> str:
    """One Markdown row from an eval report."""
    rows = json.loads(report_path.read_text(encoding="utf-8"))["worlds"]
    n = len(rows)
    reached = sum(r["reached"] for r in rows)
    collided = sum(r["collided"] for r in rows)
    timed_out = sum(r["timed_out"] for r in rows)
    return (
        f"| `{preset}` | `{settings}` | {label} | {reached} / {n} | {collided} | {timed_out} | "
        f"{_median(rows, 'path_ratio')} | {_median(rows, 'time_ratio')} | `{command}` |"
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default=None, help="benchmark data folder (BARN rows need it)")
    p.add_argument("--out", default="runs/defaults", help="folder for the eval reports")
    p.add_argument("--presets", default=",".join(preset_names()), help="comma-separated presets")
    p.add_argument("--settings", default=",".join(SETTINGS), help="comma-separated planner settings")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    groups = [("shipped suites (16)", list(SHIPPED), [])]
    if args.data is not None:
        groups.append(("BARN test (50)", ["barn:test"], ["--data", args.data]))
    lines = [
        "| gains | settings | worlds | reached | collided | timed out | path / shortest | "
        "time / (shortest / Vmax) | command |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for preset in args.presets.split(","):
        for settings in args.settings.split(","):
            for label, worlds, extra in groups:
                tag = "barn" if worlds == ["barn:test"] else "shipped"
                path = out / f"{preset}_{settings}_{tag}.json"
                argv_ = ["eval", *worlds, *extra, "--gains", preset, "--settings", settings]
                if not path.exists():
                    with contextlib.redirect_stdout(sys.stderr):  # the eval's own tables
                        code = cli.main([*argv_, "--json", str(path), "--no-progress"])
                    if code != 0:
                        print(f"failed ({code}): turnpoint {' '.join(argv_)}", file=sys.stderr)
                        return code
                shown = " ".join(a if a != args.data else "DIR" for a in argv_)
                lines.append(row(path, preset, settings, label, f"turnpoint {shown}"))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
