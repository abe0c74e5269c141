"""The main job on a built-in default: ``turnpoint demo`` (also plain ``turnpoint``).

With no arguments and no network it

1. reproduces the paper's comparison (its Tables 3-4) on the shipped paper-like worlds ``builtin:paper``:
   the turning-point method against VFH+, the Curvature Velocity Method and the Dynamic Window Approach,
   every planner with the same robot, scanner, limits and worlds, next to the paper's own figures;
2. evaluates a built-in suite of generated worlds (``DEMO_SUITE``, 1000 by default: paper-like layouts,
   U-traps, gap walls and random clutter, none of them seen by the tuner) with a progress bar;
3. writes its figures and results into one folder, named at the end.

The folder is built under a temporary name beside its destination and renamed when everything is written,
so an interrupted demo leaves no half-written folder. Without ``--out`` it is ``turnpoint-demo`` or,
if that exists, the first free ``turnpoint-demo-N``; an ``--out`` that exists is replaced only with
``--force``.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

import jax
import numpy as np

from turnpoint_jax import planner
from turnpoint_jax.evaluate import DEFAULT_CHUNK, Suite, evaluate, world_setting
from turnpoint_jax.files import check_writable
from turnpoint_jax.results import (
    outcome,
    suite_table,
    trajectory,
    worlds_csv,
    write_report,
    write_text_atomic,
)
from turnpoint_jax.robots import RobotProfile
from turnpoint_jax.types import Gains, SimConfig

#: The paper's four experiments (its section 6, Tables 3-4), shipped in ``worlds/paper``.
PAPER_SUITE = "builtin:paper"
#: The generated suite: (generator, seed); ``--worlds N`` splits N over them, the first ones taking the rest.
#: Seeds differ from every suite the shipped gains were tuned or validated on.
DEMO_SUITE: tuple[tuple[str, int], ...] = (
    ("paperlike", 2011),
    ("utrap", 2012),
    ("gaps", 2013),
    ("random", 2014),
)
DEMO_WORLDS = 1000
#: The planner the demo is about (its gains are ``gains``; the others run their defaults beside it).
METHOD = "tps"
DEMO_PLANNERS = (METHOD, "vfh", "cvm", "dwa")
DEFAULT_FOLDER = "turnpoint-demo"
ANIMATED_WORLD = "paper_2a"  # the U-trap escape: the method's signature behaviour


class DemoError(Exception):
    """A demo setting that cannot be honoured (printed as one line by the command)."""


def suite_specs(worlds: int) -> list[str]:
    """The generator specs of a demo suite of ``worlds`` worlds (``KIND:COUNT:seed=S``), empty kinds left out.

    World i of each generator never depends on the count (``turnpoint_jax.generators``), so a smaller demo
    evaluates a prefix of the full one.
    """
    if worlds < 1:
        raise DemoError(f"--worlds {worlds}: must be at least 1")
    base, extra = divmod(worlds, len(DEMO_SUITE))
    specs = []
    for i, (kind, seed) in enumerate(DEMO_SUITE):
        count = base + (1 if i < extra else 0)
        if count:
            specs.append(f"{kind}:{count}:seed={seed}")
    return specs


def choose_folder(out: str | None, *, force: bool) -> Path:
    """The destination folder: ``out`` (existing only with ``force``), else the first free default name."""
    if out is not None:
        path = Path(out)
        here = Path.cwd().resolve()
        if path.resolve() == here or path.resolve() in here.parents:
            raise DemoError(f"{out!r}: is the current folder or one above it (name a folder of its own)")
        if path.exists() and not path.is_dir():
            raise DemoError(f"{out}: exists and is not a folder")
        if path.exists() and any(path.iterdir()) and not force:
            raise DemoError(f"{out}: folder exists and is not empty (use --force to replace it)")
        if not path.parent.is_dir():
            raise DemoError(f"{out}: parent folder {path.parent} does not exist")
    else:
        path, n = Path(DEFAULT_FOLDER), 1
        while path.exists():
            n += 1
            path = Path(f"{DEFAULT_FOLDER}-{n}")
    try:  # the results are made in a staging folder beside the destination (run_demo)
        check_writable(path.parent)
    except OSError as e:
        raise DemoError(f"{path}: cannot write in folder {str(path.parent)!r} ({e.strerror})") from None
    return path


def _publish(staging: Path, folder: Path) -> None:
    """Move the finished staging folder to ``folder``, replacing an old one only after the new is whole."""
    if folder.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{folder.name}.old-", dir=folder.parent))
        os.replace(folder, old / folder.name)
        os.replace(staging, folder)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(staging, folder)


def _recorded(specs, gains, cfg: SimConfig) -> list[tuple[Any, Any, SimConfig, Any]]:
    """Recorded rollouts of ``specs``: one (records, results, cfg, gains) per world, each a batch of one.

    Worlds of one setting and capacity class run as one batch (one compiled program for all of them), at
    the capacity the evaluation ran them at (``capacity_class``), so that each picture is the evaluated
    rollout; a class with a single world runs it twice, as a stream of two slots would.
    """
    from turnpoint_jax.rollout import simulate
    from turnpoint_jax.world import capacity_class, pack_worlds

    groups: dict[Any, list[int]] = {}
    settings = []
    for i, spec in enumerate(specs):
        c, g = world_setting(spec, cfg.replace(record=True), gains)
        settings.append((c, g))
        groups.setdefault((c, float(g.Vmax), capacity_class(spec)), []).append(i)
    out: list[Any] = [None] * len(specs)
    for (c, _, (seg, circ)), idx in groups.items():
        batch = [specs[i] for i in idx] * (2 if len(idx) == 1 else 1)
        results, records = simulate(
            pack_worlds(batch, segment_capacity=seg, circle_capacity=circ), settings[idx[0]][1], c
        )
        for row, i in enumerate(idx):
            one = jax.tree.map(lambda x, r=row: np.asarray(x)[r : r + 1], (records, results))
            out[i] = (*one, *settings[i])
    return out


def paper_comparison(
    planners: Sequence[str],
    params: Mapping[str, Any],
    names: Mapping[str, str],
    cfg: SimConfig,
    folder: Path,
    *,
    chunk: int,
    progress: bool,
    animate: bool,
    out: TextIO,
    note: Callable[[str], None],
) -> dict[str, Any]:
    """Part 1: the paper's four experiments for every planner; prints the table, draws, returns the report."""
    from turnpoint_jax.compare import compare, suite_tables, track
    from turnpoint_jax.plotting import (
        compare_figure,
        paper_tables_figure,
        plot_rollout,
        save_figure,
        velocity_field_figure,
    )
    from turnpoint_jax.results import distinct_turning_points
    from turnpoint_jax.suites import resolve_suites

    (suite,) = resolve_suites([PAPER_SUITE])
    note(f"1/3 the paper's experiments ({len(suite.specs)} worlds) with {', '.join(planners)}")
    report, timing = compare([suite], planners, params, cfg, names=names, chunk=chunk, progress=progress)
    runs = ", ".join(f"{p} {timing[p]['seconds']:.1f} s" for p in planners)
    print(f"The paper's experiments (Tables 3-4), horizon {cfg.rollout.max_time:g} s: {runs}", file=out)
    print(suite_tables(report), file=out)
    print(file=out)
    write_report(report, folder / "paper_comparison.json")

    by_planner = {planner.get(p).title: {"worlds": report["worlds"][p]} for p in planners}
    save_figure(paper_tables_figure(by_planner), folder / "paper_tables.png")
    recorded = {name: _recorded(suite.specs, params[name], cfg.replace(planner=name)) for name in planners}
    for i, spec in enumerate(suite.specs):
        tracks, radius = {}, None
        for name in planners:
            records, results, c, g = recorded[name][i]
            tracks[name] = track(records, results, c)
            radius = c.robot.radius
            if planner.get(name).turning_points:  # the method's own figures
                plot_rollout(spec, records, results, c, g, folder / f"{spec.name}.png")
                if spec.name == suite.specs[0].name:  # the velocity field around its first turning point
                    tps = distinct_turning_points(trajectory(records, c))
                    tp = np.asarray(tps[0][1:3]) if tps else None  # (t, x, y, mode)
                    save_figure(velocity_field_figure(spec, g, tp), folder / "velocity_field.png")
                if animate and spec.name == ANIMATED_WORLD:
                    from turnpoint_jax.animation import rollout_animation

                    note(f"   drawing the animation of {spec.name}")
                    anim = rollout_animation(spec, records, results, c, g, frames=90)
                    anim.save(folder / f"{spec.name}.gif", fps=12, force=True)
        save_figure(compare_figure(spec, tracks, radius=radius), folder / f"{spec.name}_planners.png")
    return report


def generated_suite(
    specs: Sequence[str],
    gains: Gains,
    gains_name: str,
    cfg: SimConfig,
    folder: Path,
    *,
    chunk: int,
    progress: bool,
    out: TextIO,
    note: Callable[[str], None],
) -> dict[str, Any]:
    """Part 2: the generated suite with the turning-point method; prints its table, draws, returns it."""
    from turnpoint_jax.plotting import save_figure, suite_figure, suite_grid_figure
    from turnpoint_jax.suites import resolve_suites

    suites: list[Suite] = resolve_suites(list(specs))
    n = sum(len(s.specs) for s in suites)
    note(f"2/3 {n} generated worlds ({' '.join(specs)}) with the turning-point method")
    report, timing = evaluate(suites, gains, cfg, gains_name=gains_name, chunk=chunk, progress=progress)
    report["config"]["settings"] = cfg.settings()
    print(
        f"Generated worlds, gains {gains_name}, horizon {cfg.rollout.max_time:g} s: {n} worlds in "
        f"{timing['seconds']:.1f} s ({timing['worlds_per_s']:.1f} worlds/s, compilation included)",
        file=out,
    )
    print(suite_table(report), file=out)
    print(file=out)
    write_report(report, folder / "suite.json")
    write_text_atomic(worlds_csv(report["worlds"]), folder / "suite.csv")

    note("3/3 figures")
    per_suite = {
        label: {"worlds": [r for r in report["worlds"] if r["suite"] == label]} for label in report["suites"]
    }
    save_figure(
        suite_figure(per_suite, title=f"{n} generated worlds, gains {gains_name}"), folder / "suite.png"
    )
    # A sample: each suite's first failure (or its first world), re-run with records at the capacity class
    # the evaluation ran it at, so that the picture is the evaluated rollout.
    rows = report["worlds"]
    all_specs = [spec for s in suites for spec in s.specs]
    sample = []
    for label in report["suites"]:
        idx = [i for i, r in enumerate(rows) if r["suite"] == label]
        failed = [i for i in idx if not rows[i]["reached"]]
        reached = [i for i in idx if rows[i]["reached"]]
        sample += (failed[:1] + reached[:1]) if failed else reached[:2]
    sample_specs = [all_specs[i] for i in sample]
    runs = [(res, rec) for rec, res, _, _ in _recorded(sample_specs, gains, cfg)]
    # Every generated world has the same horizon, so the records have one length.
    results, records = jax.tree.map(lambda *xs: np.concatenate(xs), *runs)
    # The titles come from these rollouts themselves (the same as the evaluation's, to float32 rounding).
    outcomes = [
        outcome({"reached": bool(r), "collided": bool(c)})
        for r, c in zip(results.reached, results.collided, strict=True)
    ]
    save_figure(suite_grid_figure(sample_specs, records, results, outcomes), folder / "suite_samples.png")
    return report


def run_demo(
    *,
    gains: Gains,
    gains_name: str,
    cfg: SimConfig,
    worlds: int = DEMO_WORLDS,
    planners: Sequence[str] = DEMO_PLANNERS,
    out_folder: str | None = None,
    force: bool = False,
    chunk: int = DEFAULT_CHUNK,
    progress: bool = False,
    animate: bool = True,
    out: TextIO = sys.stdout,
    robot: RobotProfile | None = None,
) -> Path:
    """Run the whole demo; returns the folder it wrote.

    Args:
      gains: the turning-point method's gains (``--gains``, the ``default`` preset unless chosen).
      gains_name: where they came from, for the reports.
      cfg: base configuration (horizon, margin settings); the planner is replaced per run.
      worlds: size of the generated suite.
      planners: planners of the paper comparison; "tps" first.
      out_folder: destination (None: ``turnpoint-demo`` or the next free ``turnpoint-demo-N``).
      force: replace an existing ``out_folder``.
      chunk, progress: as for ``turnpoint_jax.evaluate.evaluate``.
      animate: write the GIF of ``ANIMATED_WORLD``.
      out: where the tables go.
      robot: the robot (``--robot``): its limits and scanner in ``cfg``, its top speed every planner's Vmax;
        None: ``cfg`` and the parameters as given.
    """
    from turnpoint_jax.baselines import DEFAULT_PARAMS, default_params

    if METHOD not in planners:
        raise DemoError(f"--planners must include {METHOD} (the demo is about the turning-point method)")
    planners = (METHOD, *[p for p in planners if p != METHOD])
    specs = suite_specs(worlds)
    folder = choose_folder(out_folder, force=force)
    params = {p: gains if p == METHOD else default_params(p) for p in planners}
    if robot is not None:
        for p in planners:
            cfg, params[p] = robot.apply(cfg, params[p])
    names = {p: gains_name if p == METHOD else DEFAULT_PARAMS for p in planners}
    start = time.perf_counter()

    def note(message: str) -> None:
        print(f"turnpoint demo: {message} [{time.perf_counter() - start:.0f} s]", file=sys.stderr, flush=True)

    parent = folder.resolve().parent
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.partial-", dir=parent))
    try:
        paper_comparison(
            planners,
            params,
            names,
            cfg,
            staging,
            chunk=chunk,
            progress=progress,
            animate=animate,
            out=out,
            note=note,
        )
        generated_suite(
            specs, gains, gains_name, cfg, staging, chunk=chunk, progress=progress, out=out, note=note
        )
        _publish(staging, folder)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    files = sorted(p.name for p in folder.iterdir())
    print(f"Figures and results in {folder}/ ({time.perf_counter() - start:.0f} s):", file=out)
    for name in files:
        print(f"  {folder / name}", file=out)
    return folder
