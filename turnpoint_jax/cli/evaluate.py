"""``turnpoint eval``: many worlds in streaming batches (``turnpoint_jax.evaluate``), with a journal to
resume from; per-world and per-suite tables and files.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from turnpoint_jax import planner as planners_registry
from turnpoint_jax.cli.common import (
    NON_FINITE_STATUS,
    CliError,
    batch_options,
    check_outputs,
    check_world_settings,
    distributed_options,
    horizon_text,
    output_options,
    planner_option,
    planner_params,
    report_robot,
    robot_arg,
    sim_config,
    start_processes,
    warn,
    with_robot,
)
from turnpoint_jax.evaluate import evaluate, world_setting
from turnpoint_jax.results import (
    eval_table,
    outcome,
    suite_table,
    worlds_csv,
    write_report,
    write_text_atomic,
)
from turnpoint_jax.suites import DATA_ENV, resolve_suites
from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.world import WorldError, WorldSpec, pack_worlds


def add_parser(sub) -> None:
    """The ``eval`` subcommand's arguments."""
    p_eval = sub.add_parser("eval", help="simulate many worlds in one batch and tabulate the outcomes")
    p_eval.add_argument(
        "worlds",
        nargs="+",
        metavar="WORLD",
        help="world JSON file, folder, builtin:SUITE or builtin:SUITE/NAME",
    )
    output_options(p_eval)
    planner_option(p_eval)
    _eval_options(p_eval)
    p_eval.set_defaults(func=cmd_eval)


def _eval_options(p: argparse.ArgumentParser) -> None:
    distributed_options(p)
    p.add_argument("--csv", metavar="OUT.csv", help="write one row per world as CSV")
    p.add_argument(
        "--data", metavar="DIR", help=f"benchmark data folder for barn: and movingai: (or ${DATA_ENV})"
    )
    p.add_argument("--no-shortest", action="store_true", help="skip the true shortest paths (no path ratios)")
    p.add_argument(
        "--skip-invalid",
        action="store_true",
        help="leave out invalid world files (each reason on stderr and under 'skipped' in --json)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted eval from its journal (OUT.json.journal beside --json, or --csv)",
    )
    batch_options(p, progress_default="on a terminal")


_WORLD_TABLE_LIMIT = 40  # worlds: above this only the per-suite table is printed


_PLOT_SAMPLE = 12  # worlds drawn by eval --plot


def cmd_eval(args: argparse.Namespace, out: TextIO) -> int:
    """``turnpoint eval``: many worlds in streaming batches; per-world and per-suite tables and files."""
    return _evaluate(args.worlds, args, out)


def _evaluate(world_args: Sequence[str], args: argparse.Namespace, out: TextIO) -> int:
    from turnpoint_jax.sharding import is_writer

    start_processes(args)
    skipped: list[WorldError] | None = [] if args.skip_invalid else None
    suites = resolve_suites(world_args, data_dir=args.data, skipped=skipped)
    profile = robot_arg(args)
    gains = planner_params(args, profile, [s for u in suites for s in u.specs])
    journal_file, rewrite = _journal_outputs(args)
    if is_writer():  # with several processes, process 0 alone prints and writes
        check_outputs(args.force, args.json, args.plot, args.csv, journal=journal_file, rewrite=rewrite)
    cfg, gains = with_robot(profile, sim_config(args.max_time, record=False, settings=args.settings), gains)
    cfg = cfg.replace(planner=args.planner)
    suites = check_world_settings(suites, cfg, gains, skipped)
    specs = [s for u in suites for s in u.specs]  # the worlds that run
    for e in skipped or []:
        warn(f"skipped {e}")
    n = sum(len(s.specs) for s in suites)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    journal = _open_journal(args, suites, gains, cfg) if is_writer() else None

    try:
        report, timing = evaluate(
            suites,
            gains,
            cfg,
            gains_name=args.gains,
            chunk=args.chunk,
            shortest=not args.no_shortest,
            progress=progress,
            journal=journal,
            warn=warn,
        )
    finally:
        if journal is not None:
            journal.close()  # kept until the outputs are written: an interrupted run resumes from it
    report["config"]["settings"] = cfg.settings()
    report["config"]["robot"] = report_robot(specs, cfg, gains, profile)
    if skipped is not None:
        report["skipped"] = [{"source": e.source, "reason": str(e)} for e in skipped]
    flagged = [w for w in report["worlds"] if "non_finite" in w]
    if flagged:
        report["non_finite"] = [w["name"] for w in flagged]
    if not is_writer():
        return 0
    for w in flagged:
        warn(f"{w['name']}: non-finite result ({', '.join(w['non_finite'])}); flagged 'non_finite'")
    which = (
        f"gains {args.gains}, settings {args.settings}"
        if planners_registry.get(args.planner).tuned_presets
        else f"planner {args.planner}, params {args.gains}"
    )
    print(
        f"{which}, {horizon_text(specs, cfg)}, "
        f"{n} worlds in {len(suites)} suite(s): "
        f"{timing['seconds']:.1f} s, {timing['worlds_per_s']:.1f} worlds/s, "
        f"{timing['world_steps_per_s']:,.0f} world-steps/s",
        file=out,
    )
    if n <= _WORLD_TABLE_LIMIT:
        print(eval_table(report), file=out)
        print(file=out)
    print(suite_table(report), file=out)

    _write_outputs(args, suites, report, gains, cfg, journal, rewrite, out)
    if journal is not None:
        journal.finish()
    return NON_FINITE_STATUS if flagged else 0


def _write_outputs(args, suites, report, gains: Gains, cfg: SimConfig, journal, rewrite, out: TextIO) -> None:
    """--plot, --json and --csv, each recorded in the journal before it is written."""
    from turnpoint_jax.journal import output_key

    def replaceable(path: str) -> bool:
        """Record ``path`` in the journal (a resumed run may write it again); whether it may replace a
        file, as checked before simulating."""
        if journal is not None:
            journal.add_output(path)
        return args.force or output_key(path) in rewrite

    # The figure re-runs a sample of worlds: drawn first, so a failure there leaves no other file behind.
    if args.plot is not None:
        replaceable(args.plot)
        _plot_sample(suites, report, gains, cfg, args.plot)
        print(f"wrote {args.plot}", file=out)
    if args.json is not None:
        write_report(report, args.json, force=replaceable(args.json))
        print(f"wrote {args.json}", file=out)
    if args.csv is not None:
        write_text_atomic(worlds_csv(report["worlds"]), args.csv, force=replaceable(args.csv))
        print(f"wrote {args.csv}", file=out)


def _journal_outputs(args: argparse.Namespace) -> tuple[Path | None, set[str]]:
    """The eval's journal file (None without a file output) and the outputs a resumed run may write again.

    With ``--resume`` and a journal, those are the outputs the journal says the interrupted run had begun
    to write (it stopped before deleting the journal), and writing them again gives the same bytes; the
    journal's fingerprint still has to match the run (``_open_journal``). Any other existing file needs
    ``--force``."""
    from turnpoint_jax.journal import journal_path, recorded_outputs

    output = args.json if args.json is not None else args.csv
    if output is None:
        return None, set()
    path = journal_path(output)
    return path, recorded_outputs(path) if args.resume and path.exists() else set()


def _open_journal(args: argparse.Namespace, suites, gains: Gains, cfg: SimConfig):
    """The eval's journal beside its first file output (--json, else --csv); None without one."""
    from turnpoint_jax.journal import EvalJournal, journal_path, run_fingerprint

    output = args.json if args.json is not None else args.csv
    if output is None:
        if args.resume:
            raise CliError("--resume needs --json or --csv (the journal lives beside that file)")
        return None
    import jax

    if jax.process_count() > 1:
        if args.resume:
            raise CliError("--resume works in a single process")
        return None
    entries = [(suite.label, spec) for suite in suites for spec in suite.specs]
    fingerprint = run_fingerprint(entries, gains, cfg, shortest=not args.no_shortest)
    return EvalJournal(journal_path(output), fingerprint, len(entries), resume=args.resume, force=args.force)


def _plot_sample(suites, report, gains: Gains, cfg: SimConfig, path: str) -> None:
    """Re-run a sample of worlds (failures first) with records and draw them in a grid."""

    from turnpoint_jax.plotting import save_figure, suite_grid_figure
    from turnpoint_jax.rollout import simulate

    specs = [spec for suite in suites for spec in suite.specs]
    rows = report["worlds"]
    order = sorted(range(len(rows)), key=lambda i: (rows[i]["reached"], i))[:_PLOT_SAMPLE]
    chosen = [specs[i] for i in order]
    # Worlds of one robot profile share a batch; plot those of the first world's profile.
    rec_cfg, rec_gains = world_setting(chosen[0], cfg, gains)

    def same_robot(spec: WorldSpec) -> bool:
        c, g = world_setting(spec, cfg, gains)
        return c == rec_cfg and float(g.Vmax) == float(rec_gains.Vmax)

    chosen = [s for s in chosen if same_robot(s)]
    rec_cfg = rec_cfg.replace(record=True)
    results, records = simulate(pack_worlds(chosen), rec_gains, rec_cfg)
    outcomes = [
        outcome({"reached": bool(r), "collided": bool(c)})
        for r, c in zip(results.reached, results.collided, strict=True)
    ]
    save_figure(suite_grid_figure(chosen, records, results, outcomes), path)
