"""How biased is the pathwise gradient of the surrogate on this problem? Autodiff against finite differences.

The turning-point search makes discrete choices (which free segment, which corner in B2, straight or
turning, local minimum) and the rollout ends on discrete events (arrival, collision). Pathwise gradients
see none of the jumps those switches put in the objective (Suh, Simchowitz, Zhang & Tedrake, ICML 2022),
and through a long, chaotic rollout they can also be dominated by a few worlds whose sensitivity
explodes. This module measures, on one batch of worlds and at one point of the raw parameter space:

* the pathwise (autodiff) gradient of the mean surrogate, plain and with the tuner's per-world clipping;
* central finite differences of the mean surrogate and of the hard mean time-to-goal (failures counted
  as the horizon), coordinate by coordinate, at several step sizes h (in raw units);
* randomised smoothing: the pathwise gradient averaged over Gaussian perturbations of the raw gains
  (each world its own perturbations), against a zeroth-order (antithetic Gaussian) estimate of the
  gradient of the same smoothed objective;

and reports cosine similarities and per-gain ratios. ``python -m optimise.bias --help``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from optimise.batches import aggregate, population_losses, world_gradients
from optimise.data import load_set
from optimise.objective import SurrogateConfig
from optimise.params import from_gains, make_space
from turnpoint_jax.gains_io import load_gains
from turnpoint_jax.rollout import simulate
from turnpoint_jax.types import Gains, SimConfig, World


def cosine(a: np.ndarray, b: np.ndarray) -> float:
    """Cosine similarity of two vectors (nan if either is zero)."""
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    return float(a @ b / (na * nb)) if na > 0 and nb > 0 else float("nan")


def _tile(worlds: World, p: int) -> World:
    return jax.tree.map(lambda x: jnp.tile(x, (p,) + (1,) * (x.ndim - 1)), worlds)


def hard_mean_times(raw_p: np.ndarray, worlds: World, base: Gains, space, cfg: SimConfig) -> np.ndarray:
    """(P,) [s] mean time to goal (failures = horizon) of each candidate row of ``raw_p`` (P, D)."""
    from optimise.params import to_gains

    p, b = raw_p.shape[0], worlds.start.shape[0]
    raw = jnp.repeat(jnp.asarray(raw_p, jnp.float32), b, axis=0)
    gains = jax.vmap(lambda r: to_gains(r, base, space))(raw)
    res, _ = simulate(_tile(worlds, p), gains, cfg.replace(record=False), gains_batched=True)
    t = np.where(np.asarray(res.reached), np.asarray(res.time_to_goal, np.float64), cfg.rollout.max_time)
    return t.reshape(p, b).mean(axis=1)


def in_chunks(f, rows: np.ndarray, size: int) -> np.ndarray:
    """``f`` over ``rows`` (N, D) in calls of exactly ``size`` rows (the last padded): one compiled shape."""
    n = rows.shape[0]
    pad = -n % size
    padded = np.concatenate([rows, np.repeat(rows[-1:], pad, axis=0)], axis=0) if pad else rows
    out = [np.asarray(f(padded[i : i + size])) for i in range(0, padded.shape[0], size)]
    return np.concatenate(out, axis=0)[:n]


def central_differences(f, raw: np.ndarray, h: float) -> np.ndarray:
    """(D,) central differences of ``f`` (rows (P, D) -> (P,)) at ``raw``, all 2D points in one call."""
    d = raw.shape[0]
    eye = np.eye(d)
    points = np.concatenate([raw + h * eye, raw - h * eye], axis=0)
    values = np.asarray(f(points), np.float64)
    return (values[:d] - values[d:]) / (2.0 * h)


def references(
    worlds: World,
    base: Gains,
    raw: np.ndarray,
    space,
    cfg: SimConfig,
    scfg: SurrogateConfig,
    *,
    steps=(0.01, 0.03, 0.1),
    hard_steps=(0.1, 0.3),
    sigma: float = 0.1,
    zo_samples: int = 30,
    seed: int = 0,
) -> dict:
    """Forward-only references at ``raw``: central differences and zeroth-order estimates (D,) each.

    Returns:
      {name: (D,) list} for ``fd_surrogate_h=H``, ``fd_hard_h=H``, ``zeroth_order_surrogate``,
      ``zeroth_order_hard`` (antithetic Gaussian, ``zo_samples`` pairs at ``sigma``) and the standard
      error of the surrogate's zeroth-order estimate; plus the rollouts and seconds each took.
    """
    static = {"space": space, "cfg": cfg, "scfg": scfg}
    d = raw.shape[0]
    chunk = 2 * d  # candidates per forward call (every call has this shape)
    out: dict = {"rollouts": {}, "seconds": {}}
    b = worlds.start.shape[0]

    def surrogate_rows(rows):
        return in_chunks(
            lambda r: population_losses(jnp.asarray(r, jnp.float32), worlds, base, **static), rows, chunk
        )

    def hard_rows(rows):
        return in_chunks(lambda r: hard_mean_times(r, worlds, base, space, cfg), rows, chunk)

    def timed(name, fn, rollouts):
        t0 = time.perf_counter()
        value = fn()
        out["seconds"][name] = round(time.perf_counter() - t0, 1)
        out["rollouts"][name] = rollouts
        return value

    for h in steps:
        out[f"fd_surrogate_h={h}"] = timed(
            f"fd_surrogate_h={h}", lambda h=h: central_differences(surrogate_rows, raw, h), 2 * d * b
        ).tolist()
    for h in hard_steps:
        out[f"fd_hard_h={h}"] = timed(
            f"fd_hard_h={h}", lambda h=h: central_differences(hard_rows, raw, h), 2 * d * b
        ).tolist()
    z = np.asarray(jax.random.normal(jax.random.fold_in(jax.random.PRNGKey(seed), 2), (zo_samples, d)))
    z = z.astype(np.float64)
    rows = np.concatenate([raw + sigma * z, raw - sigma * z], axis=0)
    for name, fn in (("surrogate", surrogate_rows), ("hard", hard_rows)):
        values = np.asarray(timed(f"zeroth_order_{name}", lambda fn=fn: fn(rows), 2 * zo_samples * b))
        diff = (values[:zo_samples] - values[zo_samples:]) / (2.0 * sigma)
        out[f"zeroth_order_{name}"] = (diff[:, None] * z).mean(axis=0).tolist()
        se = (diff[:, None] * z).std(axis=0, ddof=1) / np.sqrt(zo_samples)
        out[f"zeroth_order_{name}_stderr"] = se.tolist()
    out["sigma"] = sigma
    return out


def pathwise(
    worlds: World,
    base: Gains,
    raw: np.ndarray,
    space,
    cfg: SimConfig,
    scfg: SurrogateConfig,
    *,
    damping=(1.0, math.inf),
    sigma: float = 0.1,
    samples: int = 4,
    world_clip: float = 3.0,
    seed: int = 0,
) -> dict:
    """Autodiff estimates at ``raw`` with one backward damping (decay, clip), plain and smoothed.

    Returns:
      {"autodiff", "autodiff_clipped", "smoothed", "smoothed_clipped": (D,) lists, "norms": per-world
      gradient norm statistics, "surrogate_mean_s", "seconds"}. ``_clipped``: the tuner's aggregation
      (per-world cut at ``world_clip`` x the median norm); ``smoothed``: every world's raw gains perturbed
      by N(0, sigma^2), ``samples`` perturbations per world.
    """
    static = {"space": space, "cfg": cfg, "scfg": scfg}
    b, d = worlds.start.shape[0], raw.shape[0]
    damp = jnp.asarray(damping, jnp.float32)

    def grads_of(rows):
        return world_gradients(jnp.asarray(rows, jnp.float32), worlds, base, damp, **static)

    t0 = time.perf_counter()
    losses, grads = grads_of(np.broadcast_to(raw, (b, d)))
    grads = np.asarray(grads, np.float64)
    eps = np.asarray(jax.random.normal(jax.random.fold_in(jax.random.PRNGKey(seed), 1), (samples, b, d)))
    smoothed = np.concatenate(
        [np.asarray(grads_of(raw[None, :] + sigma * eps[i])[1], np.float64) for i in range(samples)]
    )
    finite = np.all(np.isfinite(grads), axis=1)
    norms = np.linalg.norm(np.where(finite[:, None], grads, 0.0), axis=1)
    s_finite = np.all(np.isfinite(smoothed), axis=1)
    return {
        "damping": [float(damping[0]), float(damping[1])],
        "surrogate_mean_s": float(np.mean(np.asarray(losses))),
        "autodiff": grads[finite].mean(axis=0).tolist(),
        "autodiff_clipped": aggregate(grads, world_clip)[0].tolist(),
        "smoothed": smoothed[s_finite].mean(axis=0).tolist(),
        "smoothed_clipped": aggregate(smoothed, world_clip)[0].tolist(),
        "norms": {
            "median": float(np.median(norms)),
            "max": float(norms.max()),
            "max_over_median": float(norms.max() / max(float(np.median(norms)), 1e-30)),
            "non_finite_worlds": int((~finite).sum()),
        },
        "rollouts": b * (1 + samples),
        "seconds": round(time.perf_counter() - t0, 1),
    }


def compare(refs: dict, paths: list[dict]) -> list[dict]:
    """Cosine similarity and norm ratio of every pathwise estimate against every reference."""
    ref_names = [k for k in refs if k.startswith(("fd_", "zeroth_order")) and not k.endswith("stderr")]
    rows = []
    for p in paths:
        for est in ("autodiff", "autodiff_clipped", "smoothed", "smoothed_clipped"):
            e = np.asarray(p[est])
            row = {"damping": p["damping"], "estimate": est}
            for r in ref_names:
                ref = np.asarray(refs[r])
                row[r] = {
                    "cosine": round(cosine(e, ref), 3),
                    "norm_ratio": round(float(np.linalg.norm(e) / max(np.linalg.norm(ref), 1e-30)), 3),
                }
            rows.append(row)
    return rows


def markdown(report: dict, command: str) -> str:
    """The report as markdown: cosines of each pathwise estimate against each reference, gradients."""
    refs, fields = report["references"], report["fields"]
    ref_names = [k for k in refs if k.startswith(("fd_", "zeroth_order")) and not k.endswith("stderr")]
    lines = [
        f"Command: `{command}`",
        "",
        f"{report['worlds']} worlds ({' '.join(report['spec'])}), horizon {report['max_time_s']:g} s, at "
        f"gains {report['gains']}; smoothing sigma {refs['sigma']} raw units.",
        "",
        "Cosine similarity (norm ratio) of each autodiff estimate with each reference:",
        "",
        "| damping (decay, clip) | estimate | " + " | ".join(ref_names) + " |",
        "|---" * (len(ref_names) + 2) + "|",
    ]
    for row in report["comparisons"]:
        cells = [f"{row[r]['cosine']} ({row[r]['norm_ratio']:.3g})" for r in ref_names]
        lines.append(f"| {tuple(row['damping'])} | {row['estimate']} | " + " | ".join(cells) + " |")
    lines += ["", "Cosine similarity between references:", "", "| a | b | cosine |", "|---|---|---|"]
    for i, a in enumerate(ref_names):
        for b in ref_names[i + 1 :]:
            lines.append(f"| {a} | {b} | {cosine(np.asarray(refs[a]), np.asarray(refs[b])):.3f} |")
    lines += ["", "Per-world gradient norms (plain autodiff):", ""]
    lines += ["| damping | median | max | max / median |", "|---|---|---|---|"]
    for p in report["pathwise"]:
        n = p["norms"]
        lines.append(
            f"| {tuple(p['damping'])} | {n['median']:.3g} | {n['max']:.3g} | {n['max_over_median']:.3g} |"
        )
    lines += ["", "Gradients (seconds per raw unit):", ""]
    lines.append("| estimate | " + " | ".join(fields) + " |")
    lines.append("|---" * (len(fields) + 1) + "|")
    for r in ref_names + [k for k in refs if k.endswith("stderr")]:
        lines.append(f"| {r} | " + " | ".join(f"{v:.3g}" for v in refs[r]) + " |")
    for p in report["pathwise"]:
        for est in ("autodiff_clipped", "smoothed_clipped"):
            lines.append(f"| {est} {tuple(p['damping'])} | " + " | ".join(f"{v:.3g}" for v in p[est]) + " |")
    lines += [
        "",
        f"Rollouts: references {json.dumps(refs['rollouts'])}; each damping "
        f"{report['pathwise'][0]['rollouts']} gradient rollouts. Seconds: references "
        f"{json.dumps(refs['seconds'])}, pathwise {[p['seconds'] for p in report['pathwise']]}.",
        "",
    ]
    return "\n".join(lines)


def _damping(text: str) -> tuple[float, float]:
    decay, _, clip = text.partition(",")
    return float(decay), float(clip) if clip else math.inf


def main(argv=None) -> int:
    """``python -m optimise.bias``: the gradient-estimator study on the given worlds; exit status."""
    parser = argparse.ArgumentParser(prog="python -m optimise.bias", description=__doc__.split("\n\n")[0])
    parser.add_argument("--worlds", nargs="+", required=True, metavar="SPEC")
    parser.add_argument("--gains", default="paper-dm")
    parser.add_argument("--max-time", type=float, default=40.0)
    parser.add_argument("--sigma", type=float, default=0.1)
    parser.add_argument("--samples", type=int, default=4)
    parser.add_argument("--zo-samples", type=int, default=30)
    parser.add_argument(
        "--damping",
        nargs="+",
        type=_damping,
        default=[(1.0, math.inf)],
        metavar="DECAY[,CLIP]",
        help="backward damping(s) to measure (default 1: the exact pathwise gradient)",
    )
    parser.add_argument("--reference", metavar="JSON", help="reuse the references of an earlier report")
    parser.add_argument("--tune-rd", action="store_true")
    parser.add_argument("--data")
    parser.add_argument("--out", required=True, metavar="PREFIX", help="writes PREFIX.json and PREFIX.md")
    args = parser.parse_args(argv)
    start = load_gains(args.gains)
    train, cfg, start = load_set(args.worlds, data_dir=args.data, max_time=args.max_time, gains=start)
    space = make_space(tune_rd=args.tune_rd, radius=cfg.robot.radius)
    raw = np.asarray(from_gains(start, space, source=args.gains), np.float32).astype(np.float64)
    worlds = jax.tree.map(jnp.asarray, train.worlds)
    scfg = SurrogateConfig()
    if args.reference:
        refs = json.loads(Path(args.reference).read_text(encoding="utf-8"))["references"]
    else:
        refs = references(worlds, start, raw, space, cfg, scfg, sigma=args.sigma, zo_samples=args.zo_samples)
    paths = [
        pathwise(worlds, start, raw, space, cfg, scfg, damping=d, sigma=args.sigma, samples=args.samples)
        for d in args.damping
    ]
    report = {
        "spec": args.worlds,
        "worlds": train.size,
        "gains": args.gains,
        "fields": list(space.fields),
        "max_time_s": cfg.rollout.max_time,
        "references": refs,
        "pathwise": paths,
        "comparisons": compare(refs, paths),
    }
    command = "python -m optimise.bias " + " ".join(sys.argv[1:] if argv is None else argv)
    Path(args.out + ".json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    Path(args.out + ".md").write_text(markdown(report, command), encoding="utf-8")
    print(markdown(report, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
