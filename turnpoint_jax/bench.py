"""``turnpoint bench``: throughput of the scanner, the step and the gradient, against plain numpy.

Every figure is taken after compilation (a first call, timed apart as ``compile_s``: with a warm
persistent compilation cache, named in the report's ``compilation_cache``, the time to load the program)
as the best of ``repeats`` calls (the raycast's of ``RAYCAST_REPEATS`` x ``repeats``: one scan of the
batch takes milliseconds), each ended by ``block_until_ready``. The batch is split over this process's devices
(``turnpoint_jax.sharding``): one CPU, a GPU, or several host devices. The worlds are rooms of 10 m x 8 m
with random 0.4 m boxes (``box_worlds``; 4 + 4 x boxes wall segments, 64 by default), every robot at the
room's start pose.

* raycast: scans/s, and ray-segment tests/s = scans/s x beams x segments;
* step: world-steps/s of the full turning-point step (scan, corners, search, control, motion), every world
  running for the whole horizon, and its cost in raycasts;
* early exit: a batch whose worlds all arrive early, against the same batch with a goal out of reach, at
  one horizon: the share of the horizon the finished batch pays;
* gradient: the tuner's gradient (every world's surrogate, ``optimise.objective``, differentiated in its
  own gains, as ``turnpoint tune`` runs it) against the surrogate's forward value on the same batch, and
  the share of worlds whose gradient is finite;
* numpy: the same raycast and step in plain numpy (``benchmarks/numpy_reference.py``), in this process;
* planners: world-steps/s of the baseline planners (``turnpoint_jax.baselines``) in the same simulator;
* pipeline: ``turnpoint eval``'s own path (``evaluate.evaluate``: capacity classes, the streaming batch
  with slots refilled, the per-world rows and the statistics; no shortest paths) on the same worlds with
  a horizon of the step figure's ``steps``, so that it runs the same world-steps: its world-steps/s over
  the whole call beside the step's, cold (its first call in this process) and warm, and the same for one
  world alone (the time to a first result);
* memory: the process's peak resident set (``ru_maxrss``) and device memory statistics where reported.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import resource
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from turnpoint_jax import planner, registry
from turnpoint_jax.raycast import raycast
from turnpoint_jax.robots import RobotProfile
from turnpoint_jax.rollout import advance, default_keys, init_states
from turnpoint_jax.sharding import device_summary, machine_summary, replicate, shard_batch, world_mesh
from turnpoint_jax.types import Gains, SimConfig, World
from turnpoint_jax.world import WorldSpec, pack_worlds, world_from_dict


@dataclasses.dataclass(frozen=True, kw_only=True)
class BenchOptions:
    """Sizes of one benchmark run."""

    worlds: int = 4096  # batch of the raycast and step figures
    steps: int = 200  # horizon of the step figures (every world runs all of them)
    beams: int = 181  # beams per scan
    boxes: int = 15  # boxes per room: 4 + 4 * boxes wall segments
    repeats: int = 3  # timed calls after the compiling one; the best counts
    planners: tuple[str, ...] = registry.BUILT_IN  # step figures for these planners
    numpy_worlds: int = 256  # batch of the numpy reference (fewer: it is slow)
    numpy_steps: int = 3  # steps of the numpy reference's timed rollout
    gradient_worlds: int = 64  # batch of the gradient figure
    early_exit_worlds: int = 256  # batch of the early-exit figure (up to this, it shares the step's program)
    skip: tuple[str, ...] = ()  # sections left out (SECTIONS), reported as {"skipped": true}
    seed: int = 0
    robot: RobotProfile | None = None  # the robot's limits, scan (its beams replace ``beams``) and Vmax


#: The raycast's timed calls per ``repeats`` (one scan of the batch takes milliseconds).
RAYCAST_REPEATS = 10

#: Sections of the report that ``--skip`` may leave out (the raycast and the step always run).
SECTIONS = ("early-exit", "gradient", "numpy", "planners", "pipeline")


def box_worlds(n: int, boxes: int, seed: int = 0) -> list[WorldSpec]:
    """Rooms of 10 m x 8 m with ``boxes`` random 0.4 m boxes (they may overlap; start and goal stay clear)."""
    rng = np.random.default_rng(seed)
    room = world_from_dict({"name": "room", "bounds": [0, 0, 10, 8], "start": [1, 4, 0], "goal": [9, 4]})
    specs = []
    for i in range(n):
        corners = rng.uniform([2.0, 1.0], [7.6, 6.6], size=(boxes, 2))
        obstacles = tuple(
            np.array([[x, y], [x + 0.4, y], [x + 0.4, y + 0.4], [x, y + 0.4]]) for x, y in corners
        )
        specs.append(dataclasses.replace(room, name=f"boxes_{i}", obstacles=obstacles))
    return specs


def best_of(fn: Callable[[], Any], repeats: int) -> tuple[float, float, Any]:
    """(seconds of the first call, best seconds of ``repeats`` later calls, the last output).

    Each call is timed to ``block_until_ready`` of its output; the first one includes compilation.
    """
    t = time.perf_counter()
    out = jax.block_until_ready(fn())
    first = time.perf_counter() - t
    best = float("inf")
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        out = jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t)
    return first, best, out


def _host_best(fn: Callable[[], Any], repeats: int) -> float:
    best = float("inf")
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _peak_rss_mb() -> float:
    # ru_maxrss is in kilobytes on Linux and in bytes on macOS.
    scale = 1.0 if sys.platform == "darwin" else 1024.0
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale / 2**20, 1)


def _device_memory() -> list[dict[str, Any]] | None:
    stats = []
    for d in jax.local_devices():
        try:
            s = d.memory_stats()
        except Exception:  # backends without the query
            s = None
        if s:
            keep = ("bytes_in_use", "peak_bytes_in_use", "bytes_limit")
            stats.append({"id": d.id, **{k: int(s[k]) for k in keep if k in s}})
    return stats or None


def numpy_reference():
    """The plain-numpy reference module (``benchmarks/numpy_reference.py``), or None where not shipped."""
    for name in ("turnpoint_jax._numpy_reference",):
        try:
            return importlib.import_module(name)
        except ImportError:
            pass
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "numpy_reference.py"
    if not path.exists():
        return None
    spec = importlib.util.spec_from_file_location("turnpoint_numpy_reference", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _subset(worlds: World, n: int) -> World:
    return jax.tree.map(lambda a: np.asarray(a)[:n], worlds)


def _rates(n: int, steps: int, seconds: float) -> float:
    return n * steps / seconds if seconds > 0 else float("nan")


def _round(x: float, digits: int = 1) -> float | None:
    return None if x is None or not np.isfinite(x) else round(float(x), digits)


def run_benchmark(opts: BenchOptions, *, log: Callable[[str], None] = lambda _: None) -> dict[str, Any]:
    """Run every measurement of ``opts``; the report as a JSON-ready dict (layout: the module docstring).

    Args:
      opts: sizes and selections.
      log: called with a line of progress before each measurement.
    """
    mesh = world_mesh()
    cfg, gains, opts = _bench_config(opts)
    specs = box_worlds(opts.worlds, opts.boxes, opts.seed)
    host_worlds = jax.tree.map(np.asarray, pack_worlds(specs))
    segments = int(host_worlds.segments.shape[1])
    n = opts.worlds
    worlds = shard_batch(host_worlds, mesh)
    keys = shard_batch(default_keys(n), mesh)
    report = _report_head(opts, host_worlds, worlds)

    log(f"raycast: {n} worlds x {opts.beams} beams x {segments} segments")
    report["raycast"] = _raycast_figures(worlds, cfg, n, opts, report)
    scans = n / report["raycast"]["seconds"]

    # The full step: ``steps`` steps of every world from its start (what ``evaluate`` runs per chunk).
    log(f"step: {n} worlds x {opts.steps} steps")
    report["step"] = _step_figures(worlds, keys, gains, cfg, n, opts, report, scans, cfg.planner)
    report["memory"] = {"peak_rss_mb_after_step": _peak_rss_mb()}
    _optional_figures(specs, host_worlds, worlds, keys, gains, cfg, opts, mesh, report, scans, log)
    report["memory"]["peak_rss_mb"] = _peak_rss_mb()
    report["memory"]["devices"] = _device_memory()
    return report


def _bench_config(opts: BenchOptions) -> tuple[SimConfig, Gains, BenchOptions]:
    """The one configuration of the step, the early exit and the planners, the gains, and ``opts`` with
    the beams of ``opts.robot`` where it names one."""
    # ``advance`` runs ``steps`` steps per call, and a horizon of at least 40 s keeps every step figure
    # free of time-outs.
    chunk_s = opts.steps * SimConfig().robot.dt
    cfg = SimConfig.create(
        num_beams=opts.beams, chunk_steps=opts.steps, max_time=chunk_s * -(-40.0 // chunk_s)
    )
    gains = Gains.paper_dm()
    if opts.robot is not None:
        cfg, gains = opts.robot.apply(cfg, gains)
        opts = dataclasses.replace(opts, beams=cfg.scanner.num_beams)
    return cfg, gains, opts


def _report_head(opts: BenchOptions, host_worlds: World, worlds: World) -> dict[str, Any]:
    """The report's sizes, devices, machine and compilation cache; ``compile_s`` still empty."""
    return {
        "sizes": {
            "worlds": opts.worlds,
            "steps": opts.steps,
            "beams": opts.beams,
            "segments": int(host_worlds.segments.shape[1]),
            "circles": int(host_worlds.circles.shape[1]),
            "repeats": opts.repeats,
            "raycast_repeats": RAYCAST_REPEATS * opts.repeats,
            "padded_batch": int(worlds.start.shape[0]),
        },
        "devices": device_summary(),
        "machine": machine_summary(),
        # With a persistent compilation cache that already holds a program (a second bench on this
        # machine through the command line: turnpoint_jax/compile_cache.py), its compile_s is the time to
        # load it.
        "compilation_cache": jax.config.jax_compilation_cache_dir,
        "compile_s": {},
    }


def _raycast_figures(worlds: World, cfg: SimConfig, n: int, opts: BenchOptions, report) -> dict[str, Any]:
    """Raycast alone, at every world's start pose."""
    segments = report["sizes"]["segments"]
    scan = jax.jit(jax.vmap(lambda p, w: raycast(p, w, cfg)))
    first, t_scan, _ = best_of(lambda: scan(worlds.start, worlds), RAYCAST_REPEATS * opts.repeats)
    report["compile_s"]["raycast"] = _round(first - t_scan, 2)
    scans = n / t_scan
    return {
        "seconds": t_scan,
        "scans_per_s": _round(scans),
        "ray_hits_per_s": _round(scans * opts.beams, 0),
        "ray_segment_tests_per_s": _round(scans * opts.beams * segments, 0),
    }


def _optional_figures(specs, host_worlds, worlds, keys, gains, cfg, opts, mesh, report, scans, log) -> None:
    """The measurements that ``opts.skip`` can leave out: the early exit, the gradient, the numpy
    reference, the other planners and the pipeline."""
    n = opts.worlds
    skipped = {"skipped": True}
    if "early-exit" in opts.skip:
        report["early_exit"] = skipped
    else:
        log("early exit")
        report["early_exit"] = _early_exit(host_worlds, gains, cfg, opts, mesh)

    if "gradient" in opts.skip:
        report["gradient"] = {**skipped, "available": False, "note": "skipped (--skip gradient)"}
    else:
        log(f"gradient: {min(n, opts.gradient_worlds)} worlds x {opts.steps} steps")
        report["gradient"] = _gradient(host_worlds, gains, cfg, opts, mesh, report)
        report["memory"]["peak_rss_mb_after_gradient"] = _peak_rss_mb()

    if "numpy" in opts.skip:
        report["numpy"] = {**skipped, "available": False, "note": "skipped (--skip numpy)"}
    else:
        log(f"numpy reference: {min(n, opts.numpy_worlds)} worlds")
        report["numpy"] = _numpy_figures(host_worlds, gains, cfg, opts, report)

    report["planners"] = {cfg.planner: report["step"]}  # the main step's planner, measured above
    for name in () if "planners" in opts.skip else opts.planners:
        if name == cfg.planner:
            continue
        log(f"planner {name}: {n} worlds x {opts.steps} steps")
        report["planners"][name] = _planner_figures(name, worlds, keys, cfg, n, opts, report, scans)

    if "pipeline" in opts.skip:
        report["pipeline"] = skipped
    else:
        log(f"pipeline: evaluate of the {n} worlds, {opts.steps} steps each")
        report["pipeline"] = _pipeline(specs, gains, cfg, opts, report)


def _step_figures(worlds, keys, params, cfg, n, opts, report, scans, name) -> dict[str, Any]:
    cfg = cfg.replace(planner=name)
    params = replicate(params)
    start = init_states(worlds, keys, cfg=cfg)
    first, t, states = best_of(lambda: advance(start, worlds, params, cfg=cfg), opts.repeats)
    report["compile_s"][f"step_{name}"] = _round(first - t, 2)
    steps_run = int(np.asarray(states.steps)[:n].sum())
    rate = _rates(n, opts.steps, t)
    return {
        "planner": name,
        "seconds": t,
        "world_steps_per_s": _round(rate),
        "live_world_steps_per_s": _round(steps_run / t),
        "step_over_raycast": _round(scans / rate, 2),
    }


def _planner_figures(name, worlds, keys, cfg, n, opts, report, scans) -> dict[str, Any]:
    try:
        from turnpoint_jax.baselines import default_params
    except ImportError as e:
        return {"planner": name, "note": f"baseline planners are not available here: {e}"}
    return _step_figures(worlds, keys, default_params(name), cfg, n, opts, report, scans, name)


def _early_exit(host_worlds, gains: Gains, cfg: SimConfig, opts: BenchOptions, mesh) -> dict[str, Any]:
    """Chunks of ``advance`` until every rollout is done (``evaluate``'s loop) on two batches: open rooms
    where every robot arrives in about 8 s, and long halls where none can arrive within the horizon. The
    first pays the chunks it needs, the second the whole horizon. Both are packed to the step's
    capacities, so up to ``early_exit_worlds`` worlds they reuse the step's compiled program.
    """
    n = min(opts.worlds, opts.early_exit_worlds)
    keys = shard_batch(default_keys(n), mesh)
    capacity = {
        "segment_capacity": host_worlds.segments.shape[1],
        "circle_capacity": host_worlds.circles.shape[1],
    }
    near = world_from_dict({"name": "near", "bounds": [0, 0, 10, 8], "start": [1, 4, 0], "goal": [3.5, 4]})
    far = world_from_dict({"name": "far", "bounds": [0, 0, 40, 8], "start": [1, 4, 0], "goal": [39, 4]})
    g = replicate(gains)
    chunks = -(-cfg.num_steps // cfg.rollout.chunk_steps)

    def until_done(worlds):
        states = init_states(worlds, keys, cfg=cfg)
        ran = 0
        while ran < chunks:
            states = advance(states, worlds, g, cfg=cfg)
            ran += 1
            if np.asarray(states.done).all():
                break
        return states, ran

    out = {
        "worlds": n,
        "horizon_s": cfg.rollout.max_time,
        "chunk_steps": cfg.rollout.chunk_steps,
        "horizon_chunks": chunks,
    }
    for label, spec in (("arriving", near), ("running", far)):
        worlds = shard_batch(jax.tree.map(np.asarray, pack_worlds([spec] * n, **capacity)), mesh)
        t = float("inf")
        for _ in range(max(1, opts.repeats)):
            start = time.perf_counter()
            states, ran = until_done(worlds)
            t = min(t, time.perf_counter() - start)
        out[f"seconds_{label}"] = t
        out[f"chunks_{label}"] = ran
        if label == "arriving":
            out["all_arrived"] = bool(np.asarray(states.reached)[:n].all())
            out["arrival_s"] = _round(float(np.asarray(states.metrics.time_to_goal)[:n].max()), 2)
    out["cost_share"] = _round(out["seconds_arriving"] / out["seconds_running"], 3)
    out["horizon_share"] = _round(out["arrival_s"] / cfg.rollout.max_time, 3)
    return out


def _gradient(host_worlds, gains: Gains, cfg: SimConfig, opts: BenchOptions, mesh, report) -> dict[str, Any]:
    """The tuner's gradient (``optimise.batches.world_gradients``: every world's surrogate in its own raw
    gains, the backward pass damped as ``turnpoint tune`` does) against the same surrogate's forward
    value, on the same batch and horizon."""
    try:
        from optimise.batches import world_gradients
        from optimise.methods import Hyper
        from optimise.objective import SurrogateConfig, surrogate_terms
        from optimise.params import from_gains, make_space, to_gains
    except ImportError as e:
        return {
            "available": False,
            "note": f"the tuner's objective (optimise/objective.py) is not importable: {e}",
        }
    n = min(opts.worlds, opts.gradient_worlds)
    host = _subset(host_worlds, n)
    worlds = shard_batch(host, mesh)
    cfg = cfg.replace(max_time=opts.steps * cfg.robot.dt)  # the gradient's horizon: ``steps``
    scfg = SurrogateConfig(chunk=max(1, min(SurrogateConfig().chunk, opts.steps)))
    space = make_space(radius=cfg.robot.radius)
    hyper = Hyper()
    damping = jnp.asarray([hyper.decay, hyper.state_clip], jnp.float32)
    raw = np.broadcast_to(np.asarray(from_gains(gains, space), np.float32), (n, space.size))
    raw_sharded = shard_batch(raw, mesh)
    base, damping_r = replicate((gains, damping), mesh)

    @jax.jit
    def forward(r, w):
        g = jax.vmap(lambda x: to_gains(x, base, space))(r)
        return surrogate_terms(w, g, cfg, scfg, gains_batched=True, damping=damping_r).total

    def gradient():
        return world_gradients(raw, host, gains, damping, space=space, cfg=cfg, scfg=scfg, mesh=mesh)

    first_f, t_forward, _ = best_of(lambda: forward(raw_sharded, worlds), opts.repeats)
    first_g, t_grad, (_, grads) = best_of(gradient, opts.repeats)
    report["compile_s"]["surrogate"] = _round(first_f - t_forward, 2)
    report["compile_s"]["gradient"] = _round(first_g - t_grad, 2)
    # The same world-steps at the step figure's rate (a batch of n worlds runs at most that fast).
    t_steps = n * opts.steps / report["step"]["world_steps_per_s"]
    return {
        "available": True,
        "objective": "optimise.batches.world_gradients of optimise.objective.surrogate_terms",
        "worlds": n,
        "steps": opts.steps,
        "surrogate_s": t_forward,
        "value_and_grad_s": t_grad,
        "gradient_over_forward": _round(t_grad / t_forward, 2),
        "gradient_over_steps": _round(t_grad / t_steps, 2),
        "finite_share": _round(float(np.mean(np.isfinite(np.asarray(grads)).all(axis=1))), 3),
    }


def _pipeline(specs, gains: Gains, cfg: SimConfig, opts: BenchOptions, report) -> dict[str, Any]:
    """``evaluate`` of the step figure's worlds for its ``steps`` (the same world-steps), twice, and of
    one world twice; world-steps/s over each whole call, against the step's."""
    from turnpoint_jax.evaluate import Suite, evaluate

    pipe_cfg = cfg.replace(max_time=opts.steps * cfg.robot.dt)

    def run(worlds) -> tuple[float, int]:
        start = time.perf_counter()
        _, timing = evaluate([Suite("bench", tuple(worlds))], gains, pipe_cfg, shortest=False)
        seconds = time.perf_counter() - start
        return seconds, timing["world_steps"]

    cold_s, steps = run(specs)
    warm_s, _ = run(specs)
    one_cold_s, _ = run(specs[:1])
    one_warm_s, _ = run(specs[:1])
    rate = steps / warm_s
    step_rate = report["step"]["world_steps_per_s"]
    return {
        "worlds": len(specs),
        "world_steps": steps,
        "cold_s": _round(cold_s, 3),
        "warm_s": _round(warm_s, 3),
        "eval_world_steps_per_s": _round(rate),
        "eval_over_step": _round(rate / step_rate, 3),
        "first_result_cold_s": _round(one_cold_s, 3),
        "first_result_warm_s": _round(one_warm_s, 3),
    }


def _numpy_figures(host_worlds, gains: Gains, cfg: SimConfig, opts: BenchOptions, report) -> dict[str, Any]:
    ref = numpy_reference()
    if ref is None:
        return {
            "available": False,
            "note": "benchmarks/numpy_reference.py is not present (source checkout only)",
        }
    n = min(opts.worlds, opts.numpy_worlds)
    sub = _subset(host_worlds, n)
    world = ref.world_arrays(sub)
    pose = np.asarray(sub.start, np.float64)
    t_scan = _host_best(lambda: ref.raycast(pose, world, cfg), opts.repeats)
    states = init_states(World(*(jnp.asarray(a) for a in sub)), jnp.zeros((n, 2), jnp.uint32), cfg=cfg)
    state = ref.state_arrays(states)
    g = ref.gains_dict(gains)
    steps = max(1, min(opts.numpy_steps, opts.steps))
    t_step = _host_best(lambda: ref.rollout_steps(state, world, g, cfg, steps), max(1, opts.repeats // 2))
    scans = n / t_scan
    step_rate = _rates(n, steps, t_step)
    segments = report["sizes"]["segments"]
    jax_scans = report["raycast"]["scans_per_s"]
    jax_steps = report["step"]["world_steps_per_s"]
    return {
        "available": True,
        **ref.describe(),
        "worlds": n,
        "steps": steps,
        "raycast": {
            "scans_per_s": _round(scans),
            "ray_hits_per_s": _round(scans * opts.beams, 0),
            "ray_segment_tests_per_s": _round(scans * opts.beams * segments, 0),
        },
        "step": {"world_steps_per_s": _round(step_rate), "step_over_raycast": _round(scans / step_rate, 2)},
        "jax_over_numpy": {
            "raycast": _round(jax_scans / scans, 1),
            "step": _round(jax_steps / step_rate, 1),
        },
    }


def format_report(report: dict[str, Any]) -> str:
    """The report as the lines ``turnpoint bench`` prints."""
    return "\n".join(_table_lines(report) + _planner_lines(report) + _measurement_lines(report))


def _table_lines(report: dict[str, Any]) -> list[str]:
    """The devices, the batch, and the raycast and step figures of JAX beside numpy's."""
    s, d = report["sizes"], report["devices"]
    lines = [
        f"devices: {d['count']} x {d['kind']} ({d['description']}), {report['machine']['cpu_count']} CPUs, "
        f"{report['machine']['platform']}",
        f"batch: {s['worlds']} worlds, {s['beams']} beams, {s['segments']} segments, {s['steps']} steps "
        f"(best of {s['repeats']}, the raycast of {s['raycast_repeats']}, after compilation)",
        "",
        f"{'':28s}{'JAX':>16s}{'numpy':>16s}{'JAX / numpy':>14s}",
    ]
    ray, step, npy = report["raycast"], report["step"], report["numpy"]

    def row(label, jax_value, np_value, ratio, unit):
        def fmt(v):
            return "-" if v is None else f"{v:,.0f}"

        r = "-" if ratio is None else f"{ratio:,.1f}x"
        lines.append(f"{label:28s}{fmt(jax_value):>16s}{fmt(np_value):>16s}{r:>14s}  {unit}")

    have_np = npy.get("available", False)
    row(
        "raycast",
        ray["scans_per_s"],
        npy["raycast"]["scans_per_s"] if have_np else None,
        npy["jax_over_numpy"]["raycast"] if have_np else None,
        "scans/s",
    )
    row(
        "raycast",
        ray["ray_hits_per_s"],
        npy["raycast"]["ray_hits_per_s"] if have_np else None,
        None,
        "ray hits/s (beams resolved)",
    )
    row(
        "raycast",
        ray["ray_segment_tests_per_s"] / 1e6,
        npy["raycast"]["ray_segment_tests_per_s"] / 1e6 if have_np else None,
        None,
        "M ray-segment tests/s",
    )
    row(
        "full step (tps)",
        step["world_steps_per_s"],
        npy["step"]["world_steps_per_s"] if have_np else None,
        npy["jax_over_numpy"]["step"] if have_np else None,
        "world-steps/s",
    )
    lines.append(f"step cost / raycast cost: {step['step_over_raycast']:.2f} (JAX)")
    if have_np:
        lines.append(f"step cost / raycast cost: {npy['step']['step_over_raycast']:.2f} (numpy)")
    else:
        lines.append(f"numpy: {npy['note']}")
    return lines


def _planner_lines(report: dict[str, Any]) -> list[str]:
    """One line per planner measured besides the main step's."""
    lines = []
    for name, p in report["planners"].items():
        if name == report["step"]["planner"]:
            continue
        if "world_steps_per_s" in p:
            lines.append(
                f"planner {name}: {p['world_steps_per_s']:,.0f} world-steps/s "
                f"({p['step_over_raycast']:.2f} raycasts per step)"
            )
        else:
            lines.append(f"planner {name}: {p['note']}")
    return lines


def _measurement_lines(report: dict[str, Any]) -> list[str]:
    """The early exit, the pipeline, the gradient and the peak memory."""
    lines = []
    e = report["early_exit"]
    if not e.get("skipped"):
        lines.append(
            f"early exit: worlds that all arrive by {e['arrival_s']} s of a {e['horizon_s']:g} s horizon "
            f"stop after {e['chunks_arriving']} of {e['horizon_chunks']} chunks and cost "
            f"{e['cost_share']:.2f} of a batch that runs the whole horizon"
        )
    pipe = report.get("pipeline", {"skipped": True})
    if not pipe.get("skipped"):
        lines.append(
            f"pipeline (evaluate, {pipe['worlds']} worlds): {pipe['eval_world_steps_per_s']:,.0f} "
            f"world-steps/s warm, {pipe['eval_over_step']:.2f} of the step's; {pipe['cold_s']:.1f} s cold, "
            f"{pipe['warm_s']:.1f} s warm; one world {pipe['first_result_cold_s']:.1f} s cold, "
            f"{pipe['first_result_warm_s']:.1f} s warm"
        )
    g = report["gradient"]
    if g.get("available"):
        lines.append(
            f"gradient ({g['worlds']} worlds x {g['steps']} steps): value_and_grad / surrogate "
            f"{g['gradient_over_forward']:.2f}, / the same world-steps {g['gradient_over_steps']:.2f}"
        )
    else:
        lines.append(f"gradient: not measured ({g['note']})")
    m = report["memory"]
    line = f"peak memory: {m['peak_rss_mb']:,.0f} MB resident"
    for x in m.get("devices") or []:
        line += f"; device {x['id']}: {x.get('peak_bytes_in_use', 0) / 2**20:,.0f} MB peak"
    lines.append(line)
    return lines


def parse_names(values: Sequence[str], known: Sequence[str], what: str) -> tuple[str, ...]:
    """Names from a list option (space or comma separated), each checked against ``known``."""
    names = [v.strip() for value in values for v in value.split(",") if v.strip()]
    for name in names:
        if name not in known:
            raise ValueError(f"unknown {what} {name!r} (known: {', '.join(known)})")
    return tuple(dict.fromkeys(names))


def parse_planners(values: Sequence[str]) -> tuple[str, ...]:
    """Planner names from ``--planners``, checked against the registered planners."""
    return parse_names(values, planner.names(), "planner")
