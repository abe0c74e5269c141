"""Gradient estimators of the mean surrogate: pathwise, zeroth-order, and their blend.

The tuner descends the minibatch mean of the surrogate, J(theta) = (1/B) sum_i J_i(theta), theta the raw
parameters (``optimise.params``). Three estimates of its gradient, each with its variance:

* **pathwise** (first order): each world's autodiff gradient through the rollout, with the backward
  pass's damping (``objective._damp``) and each world cut to ``world_clip`` times the minibatch median
  norm (``batches.aggregate``). Cheap (one forward and one backward pass) and of low variance where the
  rollout is smooth, but biased where the turning-point search switches or the closed loop amplifies
  small changes: on a fast robot its direction can point uphill (docs: ``optimise/README.md``).
* **zeroth order**: for each world i, K antithetic Gaussian samples eps_ik of its own,

      g_i = (1/K) sum_k [J_i(theta + sigma eps_ik) - J_i(theta - sigma eps_ik)] / (2 sigma) eps_ik,

  an unbiased estimate of the gradient of the Gaussian-smoothed surrogate E[J_i(theta + sigma eps)].
  It sees every jump the search makes, at 2 K forward rollouts per world and a variance that grows with
  the dimension D.
* **blend** (Suh, Simchowitz, Zhang & Tedrake, ICML 2022, the alpha-order gradient; inverse-variance
  weighting as in Onoda et al. 2026): g = alpha g_FO + (1 - alpha) g_ZO with

      alpha* = var_ZO / (var_FO + var_ZO),       var_X = trace of the covariance of the mean of g_X,

  the weight that minimises the blend's variance were both unbiased; and since the pathwise one may not
  be, alpha is cut so that the blend keeps at most eps of the two means' disagreement Delta = |g_FO -
  g_ZO|: alpha = min(alpha*, eps / Delta), with eps one standard error of the zeroth-order mean
  (sqrt(var_ZO)), the disagreement that noise alone explains. Where the two agree within noise the blend
  is the low-variance pathwise gradient; where they do not, it falls back to the zeroth-order one.

``python -m optimise.estimators`` measures each against central differences of the mean surrogate along
its own direction (the check that a descent step along it lowers the objective).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from typing import NamedTuple

import jax
import numpy as np

from optimise.batches import clip_worlds, row_losses, world_gradients

#: The estimators ``turnpoint tune --estimator`` takes.
ESTIMATORS = ("pathwise", "zeroth", "blend")
#: How the zeroth-order estimate weighs its antithetic differences (``turnpoint tune --zo-shaping``).
SHAPINGS = ("none", "signed-rank")


def signed_ranks(diff: np.ndarray) -> np.ndarray:
    """Each antithetic difference replaced by its sign times the rank of its size among all of them,
    scaled to (0, 1]: ties share their mean rank, a zero difference stays 0.

    The plain estimate is the mean of diff_ik eps_ik, so one world whose outcome flips (a collision on
    one side of the pair, an arrival on the other: a difference of the whole horizon) outweighs every
    other world's small change of time. Ranking the sizes bounds each pair's weight, as fitness shaping
    does in evolution strategies, while the sign keeps the estimate odd in eps (the two sides of a pair
    swapped give the same direction); the rank order of |diff| keeps the largest changes the heaviest.
    """
    from scipy.stats import rankdata  # here, not at the top: scipy.stats takes ~0.9 s to import

    diff = np.asarray(diff, np.float64)
    ranks = rankdata(np.abs(diff), method="average").reshape(diff.shape)  # ties share their mean rank
    return np.sign(diff) * ranks / diff.size


class Estimate(NamedTuple):
    """A gradient estimate of the minibatch mean surrogate and what it was made of (host numpy)."""

    grad: np.ndarray  # (D,) [s per raw unit]
    losses: np.ndarray  # (B,) [s] each world's surrogate at theta
    alpha: float  # weight of the pathwise part (1: pathwise, 0: zeroth order)
    var_fo: float  # trace of the covariance of the pathwise mean (nan if not computed)
    var_zo: float  # trace of the covariance of the zeroth-order mean (nan if not computed)
    disagreement: float  # |g_FO - g_ZO| (nan unless both were computed)
    rollouts: int  # forward rollouts spent (a pathwise world counts as one)


def mean_and_variance(rows: np.ndarray) -> tuple[np.ndarray, float]:
    """(mean (D,), trace of the covariance of the mean) of per-world estimates ``rows`` (B, D)."""
    rows = np.asarray(rows, np.float64)
    b = rows.shape[0]
    mean = rows.mean(axis=0)
    if b < 2:
        return mean, float("inf")
    return mean, float(((rows - mean) ** 2).sum(axis=1).sum() / (b - 1) / b)


def blend_weight(g_fo: np.ndarray, var_fo: float, g_zo: np.ndarray, var_zo: float) -> tuple[float, float]:
    """(alpha, disagreement): the pathwise part's weight (module docstring) and |g_FO - g_ZO|."""
    delta = float(np.linalg.norm(np.asarray(g_fo, np.float64) - np.asarray(g_zo, np.float64)))
    if not np.isfinite(var_fo) or not np.all(np.isfinite(g_fo)):
        return 0.0, delta
    total = var_fo + var_zo
    alpha = var_zo / total if total > 0.0 else 1.0
    eps = float(np.sqrt(var_zo))
    if delta > 0.0 and alpha * delta > eps:
        alpha = eps / delta
    return float(min(max(alpha, 0.0), 1.0)), delta


def pathwise_rows(raw, worlds, base, damping, world_clip, *, space, cfg, scfg):
    """(losses (B,), per-world gradients (B, D) cut as ``batches.aggregate`` cuts them, worlds dropped)."""
    b = int(worlds.start.shape[0])
    raw_b = np.broadcast_to(np.asarray(raw, np.float32), (b, np.size(raw)))
    losses, grads = world_gradients(raw_b, worlds, base, damping, space=space, cfg=cfg, scfg=scfg)
    g, finite = clip_worlds(grads, world_clip)
    return np.asarray(losses, np.float64), g[finite], int((~finite).sum())


def zeroth_order_rows(
    raw, worlds, base, key, samples: int, sigma: float, *, space, cfg, scfg, shaping: str = "none"
):
    """Per-world antithetic estimates (B, D) and each world's surrogate at ``raw`` (B,).

    Rows are laid out world-major: world i's 2K perturbed rollouts, then its unperturbed one. With
    ``shaping="signed-rank"`` the differences are ``signed_ranks`` of themselves (times the mean size of
    a difference, so the estimate keeps the units of a gradient).
    """
    b, d = int(worlds.start.shape[0]), int(np.size(raw))
    eps = np.asarray(jax.random.normal(key, (b, samples, d)), np.float64)
    raw = np.asarray(raw, np.float64)
    plus, minus = raw + sigma * eps, raw - sigma * eps  # (B, K, D)
    rows = np.concatenate([plus, minus, raw[None, None, :].repeat(b, axis=0)], axis=1)  # (B, 2K+1, D)
    per = 2 * samples + 1
    tiled = jax.tree.map(lambda x: np.repeat(np.asarray(x), per, axis=0), worlds)
    losses = row_losses(rows.reshape(b * per, d), tiled, base, space=space, cfg=cfg, scfg=scfg)
    losses = np.asarray(losses, np.float64).reshape(b, per)
    diff = (losses[:, :samples] - losses[:, samples : 2 * samples]) / (2.0 * sigma)  # (B, K)
    if shaping == "signed-rank":
        diff = signed_ranks(diff) * 2.0 * np.abs(diff).mean()  # mean |rank weight| is about 1/2
    elif shaping != "none":
        raise ValueError(f"unknown shaping {shaping!r} (known: {', '.join(SHAPINGS)})")
    grads = (diff[:, :, None] * eps).mean(axis=1)
    return losses[:, -1], grads


def estimate(
    name: str,
    raw,
    worlds,
    base,
    *,
    key,
    damping,
    world_clip: float,
    samples: int,
    sigma: float,
    space,
    cfg,
    scfg,
    shaping: str = "none",
) -> Estimate:
    """One estimate ``name`` (``ESTIMATORS``) of the minibatch mean surrogate's gradient at ``raw``;
    ``shaping`` weighs the zeroth-order part's differences (``SHAPINGS``)."""
    if name not in ESTIMATORS:
        raise ValueError(f"unknown estimator {name!r} (known: {', '.join(ESTIMATORS)})")
    b = int(worlds.start.shape[0])
    nan = float("nan")
    static = {"space": space, "cfg": cfg, "scfg": scfg}
    if name == "pathwise":
        losses, rows, _ = pathwise_rows(raw, worlds, base, damping, world_clip, **static)
        grad, var = mean_and_variance(rows) if len(rows) else (np.zeros(np.size(raw)), nan)
        return Estimate(grad, losses, 1.0, var, nan, nan, b)
    zo_losses, zo_rows = zeroth_order_rows(raw, worlds, base, key, samples, sigma, **static, shaping=shaping)
    g_zo, var_zo = mean_and_variance(zo_rows)
    zo_cost = b * (2 * samples + 1)
    if name == "zeroth":
        return Estimate(g_zo, zo_losses, 0.0, nan, var_zo, nan, zo_cost)
    losses, rows, dropped = pathwise_rows(raw, worlds, base, damping, world_clip, **static)
    if len(rows) < 2:
        return Estimate(g_zo, zo_losses, 0.0, nan, var_zo, nan, zo_cost + b)
    g_fo, var_fo = mean_and_variance(rows)
    alpha, delta = blend_weight(g_fo, var_fo, g_zo, var_zo)
    return Estimate(alpha * g_fo + (1.0 - alpha) * g_zo, losses, alpha, var_fo, var_zo, delta, zo_cost + b)


# ---------------------------------------------------------------------------------------------
# The study: each estimator against central differences along its own direction.


def directional_check(raw, g, mean_loss, hs, *, worlds, base, space, cfg, scfg) -> dict:
    """Central differences of the mean surrogate along the unit vector u = g / |g|, against g . u.

    A descent step along -g lowers the objective to first order when the differences are positive.
    """
    norm = float(np.linalg.norm(g))
    u = np.asarray(g, np.float64) / max(norm, 1e-30)
    b = int(worlds.start.shape[0])
    rows = []
    for h in hs:
        rows += [np.asarray(raw) + h * u, np.asarray(raw) - h * u]
    per = len(rows)
    tiled = jax.tree.map(lambda x: np.tile(np.asarray(x), (per,) + (1,) * (np.ndim(x) - 1)), worlds)
    rr = np.repeat(np.asarray(rows), b, axis=0)
    means = np.asarray(row_losses(rr, tiled, base, space=space, cfg=cfg, scfg=scfg)).reshape(per, b).mean(1)
    fd = {f"{h:g}": float((means[2 * j] - means[2 * j + 1]) / (2 * h)) for j, h in enumerate(hs)}
    return {"norm": norm, "predicted": norm, "central_differences": fd, "mean_surrogate_s": mean_loss}


def main(argv=None) -> int:
    from optimise.data import load_set
    from optimise.objective import SurrogateConfig
    from optimise.params import from_gains, make_space
    from turnpoint_jax.gains_io import load_gains
    from turnpoint_jax.robots import load_robot

    p = argparse.ArgumentParser(
        prog="python -m optimise.estimators",
        description="Each gradient estimator of the mean surrogate against central differences along it.",
    )
    p.add_argument("--worlds", nargs="+", default=["random:16:seed=7"], metavar="SPEC")
    p.add_argument("--gains", default="default", help="gains preset or file (default: default)")
    p.add_argument("--robot", default=None, metavar="NAME|FILE", help="robot profile (default: none)")
    p.add_argument("--vmax", type=float, default=None, help="set Vmax [m/s] after the robot (a study knob)")
    p.add_argument("--max-time", type=float, default=20.0, help="horizon [s] (default: 20)")
    p.add_argument("--samples", type=int, default=8, help="zeroth order: antithetic pairs per world (8)")
    p.add_argument("--sigma", type=float, default=0.1, help="zeroth order: smoothing [raw units] (0.1)")
    p.add_argument("--decay", type=float, default=1.0, help="pathwise: backward decay per step (1)")
    p.add_argument("--state-clip", type=float, default=10.0, help="pathwise: state cotangent clip (10)")
    p.add_argument("--world-clip", type=float, default=3.0, help="pathwise: times the median norm (3)")
    p.add_argument("--h", nargs="+", type=float, default=[0.01, 0.03, 0.1], help="difference steps")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None, metavar="OUT.json")
    args = p.parse_args(argv)

    robot = None if args.robot is None else load_robot(args.robot)
    gains = load_gains(args.gains)
    if args.vmax is not None:
        gains = gains._replace(Vmax=np.float32(args.vmax))
    if robot is not None and args.vmax is not None:
        robot = dataclasses.replace(robot, v_max=args.vmax)
    world_set, cfg, gains = load_set(
        args.worlds, data_dir=None, max_time=args.max_time, gains=gains, robot=robot
    )
    space = make_space(tune_rd=False, radius=cfg.robot.radius)
    raw = np.asarray(from_gains(gains, space, source=args.gains), np.float64)
    scfg = SurrogateConfig()
    worlds = world_set.worlds
    damping = np.asarray([args.decay, args.state_clip], np.float32)
    key = jax.random.PRNGKey(args.seed)
    static = {"space": space, "cfg": cfg, "scfg": scfg}
    report = {"worlds": args.worlds, "gains": args.gains, "vmax_mps": float(gains.Vmax), "estimators": {}}
    exact = estimate(
        "pathwise", raw, worlds, gains, key=key, damping=np.asarray([1.0, np.inf], np.float32),
        world_clip=np.inf, samples=args.samples, sigma=args.sigma, **static,
    )  # fmt: skip
    found = {"exact pathwise": exact}
    for name in ESTIMATORS:
        t0 = time.perf_counter()
        found[name] = estimate(
            name, raw, worlds, gains, key=key, damping=damping, world_clip=args.world_clip,
            samples=args.samples, sigma=args.sigma, **static,
        )  # fmt: skip
        print(f"{name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    ref = found["zeroth"].grad
    for name, e in found.items():
        check = directional_check(
            raw, e.grad, float(e.losses.mean()), args.h, worlds=worlds, base=gains, **static
        )
        cos = float(e.grad @ ref / max(np.linalg.norm(e.grad) * np.linalg.norm(ref), 1e-30))
        report["estimators"][name] = {
            **check,
            "cosine_with_zeroth_order": cos,
            "alpha": e.alpha,
            "var_fo": e.var_fo,
            "var_zo": e.var_zo,
            "disagreement": e.disagreement,
            "rollouts": e.rollouts,
        }
        fd = ", ".join(f"h={h}: {v:+.3g}" for h, v in check["central_differences"].items())
        print(
            f"{name:<15} |g| {check['norm']:10.3g}  alpha {e.alpha:5.2f}  cos(zo) {cos:+.2f}  "
            f"central differences along g: {fd}  (g . u predicts {check['predicted']:+.3g})"
        )
    if args.json:
        from turnpoint_jax.files import atomic_write_text

        atomic_write_text(args.json, json.dumps(report, indent=2) + "\n", force=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
