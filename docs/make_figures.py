"""Regenerate every picture in docs/img/ (the README's and docs/figures.md's) with today's defaults.

    python docs/make_figures.py

Each picture is made by the command or the code shown under it in docs/figures.md; this script runs them
all, with the default gains preset and settings, and overwrites the images.
"""

from __future__ import annotations

import sys
from pathlib import Path

import turnpoint_jax as tp
from turnpoint_jax import cli, lyapunov, plotting
from turnpoint_jax.animation import compare_animation
from turnpoint_jax.baselines import default_params
from turnpoint_jax.compare import PAPER_TABLES
from turnpoint_jax.gains_io import DEFAULT_GAINS, load_gains
from turnpoint_jax.results import unbatch, world_row
from turnpoint_jax.suites import resolve_suite

IMG = Path(__file__).resolve().parent / "img"


def commands() -> None:
    """The pictures that one ``turnpoint`` command draws."""
    for argv in (
        ["run", "builtin:paper/paper_2a", "--plot", str(IMG / "paper_2a.png")],
        ["run", "builtin:paper/paper_1a", "--plot", str(IMG / "paper_1a_step.png"), "--plot-step", "200"],
        ["field", "builtin:paper/paper_1a", "--turning-point", "4.3,6.0", "--profile"]
        + ["--plot", str(IMG / "field_paper_1a.png")],
        ["compare", "builtin:paper", "--plot", str(IMG / "compare_paper_1a.png"), "--no-progress"],
    ):
        code = cli.main([*argv, "--force"])
        if code != 0:
            raise SystemExit(f"failed: turnpoint {' '.join(argv)}")


def planner_pictures() -> None:
    """The side-by-side animation, the suite figure and Tables 3-4 (docs/figures.md's code)."""
    gains = load_gains(DEFAULT_GAINS)
    paper = list(resolve_suite("builtin:paper").specs)
    cfg = tp.SimConfig.create(record=True, max_time=45.0)
    runs = {
        p: tp.simulate(
            tp.pack_worlds(paper),
            gains if p == "tps" else default_params(p),
            cfg.replace(planner=p),
        )
        for p in ("tps", "vfh", "dwa")
    }
    anim = compare_animation(
        paper[3],
        {p: unbatch(rec, 3) for p, (res, rec) in runs.items()},
        cfg,
        gains,
        results_by_planner={p: unbatch(res, 3) for p, (res, rec) in runs.items()},
        frames=24,
    )
    anim.save(IMG / "paper_2b_planners.gif", fps=4, dpi=60, force=True)

    suites = [resolve_suite(a) for a in ("builtin:paper", "builtin:utrap", "builtin:gaps")]
    specs = [(s.label, w) for s in suites for w in s.specs]
    shortest = [tp.shortest_path_length(w, 0.25) for _, w in specs]
    reports = {}
    for p in ("tps", "vfh", "cvm", "dwa"):
        params = gains if p == "tps" else default_params(p)
        res, _ = tp.simulate(tp.pack_worlds([w for _, w in specs]), params, tp.SimConfig.create(planner=p))
        reports[p] = {
            "worlds": [
                world_row(w, unbatch(res, i), vmax=float(params.Vmax), shortest=shortest[i], suite=label)
                for i, (label, w) in enumerate(specs)
            ]
        }
    plotting.save_figure(plotting.suite_figure(reports), IMG / "suite_planners.png", dpi=90)
    names = set(PAPER_TABLES["tps"])
    paper_only = {
        p: {"worlds": [r for r in rep["worlds"] if r["name"] in names]} for p, rep in reports.items()
    }
    plotting.save_figure(plotting.paper_tables_figure(paper_only), IMG / "paper_tables.png")


def lyapunov_picture() -> None:
    """V and its changes by cause along paper_2a (docs/lyapunov.md's code)."""
    gains = load_gains(DEFAULT_GAINS)
    (spec,) = resolve_suite("builtin:paper/paper_2a").specs
    cfg = tp.SimConfig.create(record=True, max_time=45.0)
    _, records = tp.simulate(tp.pack_worlds([spec]), gains, cfg)
    steps = lyapunov.analyse(unbatch(records, 0), gains, cfg)
    fig = plotting.lyapunov_figure(steps, cfg.robot.dt, "paper_2a")
    plotting.save_figure(fig, IMG / "lyapunov_paper_2a.png", dpi=80)


def main() -> int:
    commands()
    planner_pictures()
    lyapunov_picture()
    print(f"wrote the pictures in {IMG}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
