"""The tuner's gradient estimators: the blend's weights by hand, and the zeroth-order and blended
estimates against the exact gradient where the surrogate is smooth (no discrete switch happens); the
gradient tuner's line search by hand and on one step of real rollouts."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from optimise.batches import population_losses, row_losses
from optimise.estimators import blend_weight, directional_check, estimate, mean_and_variance, signed_ranks
from optimise.gradient import (
    RPROP_ETA,
    SCALE_BOUNDS,
    line_search_lengths,
    next_scale,
    pick_length,
)
from optimise.objective import SurrogateConfig
from optimise.params import from_gains, make_space
from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.world import pack_worlds, world_from_dict

from scenes import gradient_tuner


def test_mean_and_variance_of_per_world_estimates():
    # x: 1, 3, 5 (sample variance 4), y: 0, 0, 3 (sample variance 3): trace 7, over 3 worlds 7 / 3.
    mean, var = mean_and_variance(np.array([[1.0, 0.0], [3.0, 0.0], [5.0, 3.0]]))
    np.testing.assert_allclose(mean, [3.0, 1.0])
    assert var == pytest.approx(7.0 / 3.0)
    assert mean_and_variance(np.array([[1.0, 2.0]]))[1] == float("inf")  # one world: no spread known


@pytest.mark.parametrize(
    ("g_fo", "var_fo", "g_zo", "var_zo", "alpha", "delta"),
    [
        # They agree within noise: the inverse-variance weight 4 / (1 + 4).
        ([1.0, 0.0], 1.0, [1.5, 0.0], 4.0, 0.8, 0.5),
        # They disagree by 10, ten standard errors of the zeroth-order mean: the blend may keep only one
        # standard error (1) of it, alpha = 1 / 10 instead of 0.5.
        ([10.0, 0.0], 1.0, [0.0, 0.0], 1.0, 0.1, 10.0),
        # A pathwise estimate of unknown spread is not used.
        ([1.0, 0.0], float("inf"), [1.0, 0.0], 1.0, 0.0, 0.0),
    ],
    ids=["agree", "disagree", "unknown-spread"],
)
def test_blend_weight(g_fo, var_fo, g_zo, var_zo, alpha, delta):
    a, d = blend_weight(np.array(g_fo), var_fo, np.array(g_zo), var_zo)
    assert a == pytest.approx(alpha) and d == pytest.approx(delta)


def test_signed_ranks_by_hand():
    # Sizes 3, 1, 0, 3: ranks 3.5, 2, 1, 3.5 (the two 3s share ranks 3 and 4), over 4 differences, with
    # their signs; the zero keeps a weight of 0.
    out = signed_ranks(np.array([[3.0, -1.0], [0.0, -3.0]]))
    np.testing.assert_allclose(out, [[0.875, -0.5], [0.0, -0.875]])


def test_signed_rank_shaping_keeps_the_direction_when_a_few_pairs_flip():
    """A linear objective g . x seen through the tuner's antithetic pairs (16 worlds x 4 pairs), with
    three pairs' differences replaced by flips unrelated to g (a failure on one side of the pair: the
    30 s horizon over 2 sigma = 0.2, so 150). The plain mean follows the flips; the signed ranks keep
    g's direction (for an odd, increasing weighting f of g . eps, E[f(g . eps) eps] is parallel to g)."""
    rng = np.random.default_rng(0)
    g = rng.normal(size=10)
    eps = rng.normal(size=(16, 4, 10))
    diff = eps @ g
    for i, k in ((3, 1), (7, 2), (11, 0)):
        diff[i, k] = 150.0 * rng.choice([-1.0, 1.0])
    plain = (diff[:, :, None] * eps).mean(axis=(0, 1))
    shaped = (signed_ranks(diff)[:, :, None] * eps).mean(axis=(0, 1))
    assert _cosine(shaped, g) > 0.85
    assert _cosine(plain, g) < 0.3


def _room(name, start, goal, circles=()):
    return {
        "name": name,
        "bounds": [0.0, 0.0, 4.0, 4.0],
        "start": start,
        "goal": goal,
        "circles": [list(c) for c in circles],
    }


@pytest.fixture(scope="module")
def smooth():
    """Two rooms where the robot drives straight for 2 s, never arriving or colliding (the scene where
    ``tests/test_optimise.py`` checks the surrogate's gradient against central differences), and their
    exact pathwise gradient: no damping, no cut."""
    worlds = pack_worlds(
        [
            world_from_dict(_room("a", [1.0, 2.0, 0.5], [3.0, 2.4], circles=[(2.0, 1.2, 0.2)])),
            world_from_dict(_room("b", [1.0, 1.5, -0.3], [3.5, 1.2], circles=[(2.5, 0.5, 0.25)])),
        ]
    )
    setting = {
        "worlds": jax.tree.map(np.asarray, worlds),
        "cfg": SimConfig.create(
            max_time=2.0,
            num_beams=31,
            max_corners=8,
            split_iterations=1,
            max_segment_tries=1,
            path_test_iterations=1,
        ),
        "scfg": SurrogateConfig(temperature=0.5, offset=0.0, margin=1.2, softness=0.3, chunk=10),
        "space": make_space(tune_rd=False),
        "base": Gains.paper_dm(),
    }
    setting["raw"] = np.asarray(from_gains(setting["base"], setting["space"]), np.float64)
    setting["exact"] = _estimate(setting, "pathwise").grad
    return setting


def _estimate(smooth, name, **kw):
    return estimate(
        name,
        smooth["raw"],
        smooth["worlds"],
        smooth["base"],
        key=jax.random.PRNGKey(0),
        damping=np.asarray([1.0, np.inf], np.float32),
        world_clip=np.inf,
        samples=64,
        sigma=0.003,  # the surrogate's kinks (speed limits, margins) bend it beyond about 0.01 raw units
        space=smooth["space"],
        cfg=smooth["cfg"],
        scfg=smooth["scfg"],
        **kw,
    )


def _cosine(a, b):
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


def test_zeroth_order_estimate_finds_the_exact_gradient_where_the_surrogate_is_smooth(smooth):
    # 64 antithetic pairs per world in 10 dimensions: a relative error of about sqrt(10 / 128) ~ 0.3.
    # A larger sigma smooths over the kinks, and the smoothed surrogate's gradient is then another one.
    zo = _estimate(smooth, "zeroth")
    assert zo.alpha == 0.0 and zo.rollouts == 2 * (2 * 64 + 1)
    assert _cosine(zo.grad, smooth["exact"]) > 0.85
    assert 0.6 < np.linalg.norm(zo.grad) / np.linalg.norm(smooth["exact"]) < 1.6


def test_the_signed_rank_estimate_finds_the_exact_direction_where_the_surrogate_is_smooth(smooth):
    # Same draws as the plain estimate; only the weights of the differences change. Where every
    # difference is g . eps (no flip), ranks drop their sizes and so some information: the direction is
    # found less closely than by the plain estimate (cosine above 0.85 there), but it is found.
    zo = _estimate(smooth, "zeroth", shaping="signed-rank")
    assert zo.rollouts == 2 * (2 * 64 + 1)
    assert _cosine(zo.grad, smooth["exact"]) > 0.6


def test_the_blend_leans_on_the_pathwise_gradient_where_both_agree(smooth):
    blend = _estimate(smooth, "blend")
    assert blend.disagreement <= np.sqrt(blend.var_zo) / max(blend.alpha, 1e-9) + 1e-9  # the cut holds
    assert blend.alpha >= 0.5  # the zeroth-order mean is the noisier one here
    assert _cosine(blend.grad, smooth["exact"]) > 0.95


def test_the_pathwise_estimate_is_the_slope_of_the_mean_surrogate(smooth):
    # Central differences of the minibatch mean along the estimate's direction (float32: a step small
    # enough to stay off the kinks, large enough for float32) give its norm back.
    s = smooth
    check = directional_check(
        s["raw"],
        s["exact"],
        0.0,
        [3e-3],
        worlds=s["worlds"],
        base=s["base"],
        space=s["space"],
        cfg=s["cfg"],
        scfg=s["scfg"],
    )
    assert check["central_differences"]["0.003"] == pytest.approx(check["norm"], rel=0.15)


# ---------------------------------------------------------------------------------------------
# The gradient tuner's line search (optimise/gradient.py).


def test_the_lengths_tried_by_hand():
    np.testing.assert_array_equal(line_search_lengths(1.0, 5), [0.0, 0.25, 0.5, 1.0, 2.0, 4.0])
    np.testing.assert_array_equal(line_search_lengths(2.0, 4), [0.0, 0.5, 1.0, 2.0, 4.0])
    np.testing.assert_array_equal(line_search_lengths(0.5, 1), [0.0, 0.5])


@pytest.mark.parametrize(
    ("losses", "margin", "index"),
    [
        ([[3, 3], [2, 2], [1, 1], [4, 4]], 0.0, 2),  # the lowest
        ([[3, 3], [2, 2], [2, 2], [4, 4]], 0.0, 1),  # a tie goes to the shorter step
        ([[2, 2], [2, 2], [2, 2]], 0.0, 0),  # nothing changes: stand still
        ([[3, 3], [1, np.nan], [2, 2]], 0.0, 2),  # a length with a failed rollout is never taken
        ([[np.nan, 3], [np.nan, 2]], 0.0, 0),  # standing still failed: no change is measurable
        ([[5, 5], [np.inf, 1], [6, 6]], 0.0, 0),
        # Standing still at 10 on four worlds; length 1 lowers each by 1 (no spread); length 2 changes them
        # by -8, 4, -8, -1: mean -3.25, standard deviation 5.85, standard error 2.93.
        ([[10, 10, 10, 10], [9, 9, 9, 9], [2, 14, 2, 9]], 0.0, 2),
        ([[10, 10, 10, 10], [9, 9, 9, 9], [2, 14, 2, 9]], 1.0, 2),  # -3.25 + 2.93 < 0
        ([[10, 10, 10, 10], [9, 9, 9, 9], [2, 14, 2, 9]], 2.0, 1),  # -3.25 + 5.85 > 0: length 1's sure -1
        ([[10, 10, 10, 10], [2, 14, 2, 9]], 2.0, 0),  # nothing beats noise: stand still
    ],
)
def test_pick_length_by_hand(losses, margin, index):
    assert pick_length(np.asarray(losses, np.float64), margin) == index


def test_the_next_centre_follows_the_choice_and_stays_in_bounds():
    lengths = line_search_lengths(1.0, 5)  # 0, 0.25, 0.5, 1, 2, 4
    assert next_scale(lengths, 5) == 4.0  # the longest won: look longer
    assert next_scale(lengths, 2) == 0.5
    assert next_scale(lengths, 0) == 0.125  # standing still won: half the shortest tried
    lo, hi = SCALE_BOUNDS
    assert next_scale(line_search_lengths(hi, 5), 5) == hi
    assert next_scale(line_search_lengths(lo, 5), 0) == lo


def _line_search_tuner(smooth, **hyper):
    """The gradient tuner (pathwise) on the smooth scene's two rooms, a minibatch of both."""
    return gradient_tuner(smooth["space"], smooth["cfg"], smooth["scfg"], start=smooth["base"], **hyper)


def test_a_searched_step_moves_along_adams_first_update_and_never_raises_its_minibatch_loss(smooth):
    s = smooth
    method = _line_search_tuner(s, line_search=5)
    raw0 = np.asarray(s["raw"], np.float32)
    # The smooth scene bends within about 0.01 raw units (the zeroth-order tests above), less than one
    # Adam step of 0.05: the search starts from lengths of 1/256 to 1/16 of it.
    state = {**method.init(raw0), "scale": np.float32(1.0 / 64.0)}
    grad, _, _ = method._pathwise(state, jax.random.PRNGKey(0), s["worlds"])  # the direction's source
    new, info = method.step(state, 0, jax.random.PRNGKey(0), s["worlds"])
    raw1 = method.params(new)
    before, after = np.asarray(
        population_losses(np.stack([raw0, raw1]), s["worlds"], s["base"], **method.static)
    )
    assert info.loss == pytest.approx(after, rel=1e-6)  # the step reports the loss where it went
    assert info.rollouts == 2 + 6 * 2  # the pathwise estimate's 2 worlds, then 6 lengths x 2 worlds
    # Adam's first update, by hand: the gradient cut to global norm 10, then -lr * g / (|g| + 1e-8).
    g = np.asarray(grad, np.float64)
    g = g * min(1.0, method.s.hyper.global_clip / np.linalg.norm(g))
    u = -method.s.hyper.lr * g / (np.abs(g) + 1e-8)
    lengths = line_search_lengths(1.0 / 64.0, 5)
    taken = float((raw1 - raw0) @ u / (u @ u))
    index = int(np.argmin(np.abs(lengths - taken)))
    assert abs(lengths[index] - taken) < 1e-3 * max(taken, lengths[1])
    assert lengths[index] > 0.0  # a short enough step against a smooth surrogate's gradient lowers it
    assert after < before
    np.testing.assert_allclose(raw1 - raw0, lengths[index] * u, atol=1e-5)
    assert float(new["scale"]) == next_scale(lengths, index)


def test_a_split_step_takes_its_direction_from_one_half_and_its_length_from_the_other(smooth):
    """A minibatch of four rooms: the smooth scene's two, then two more of its kind (the robot steers off
    a heading error of 0.4 rad and 0.2 rad and drives on for 2 s, never arriving or colliding), of the
    same shapes: each half of two rooms runs the programs of the tests above."""
    s = smooth
    others = [
        world_from_dict(_room("c", [1.0, 2.0, -0.2], [3.2, 2.5], circles=[(2.2, 3.1, 0.2)])),
        world_from_dict(_room("d", [1.0, 1.2, 0.4], [3.4, 1.6], circles=[(2.4, 0.4, 0.25)])),
    ]
    second = jax.tree.map(np.asarray, pack_worlds(others))
    minibatch = jax.tree.map(lambda a, b: np.concatenate([a, b]), s["worlds"], second)
    method = _line_search_tuner(s, line_search=5, ls_split=True)
    raw0 = np.asarray(s["raw"], np.float32)
    state = {**method.init(raw0), "scale": np.float32(1.0 / 64.0)}  # lengths below the scene's kinks
    new, info = method.step(state, 0, jax.random.PRNGKey(0), minibatch)
    assert info.rollouts == 2 + 6 * 2  # the first two rooms' pathwise gradient, then 6 lengths on c and d
    # The same step by hand: the first half's gradient, Adam's first update, each length's loss on the
    # second half (rows built here candidate by candidate, world by world).
    grad, _, _ = method._pathwise(state, jax.random.PRNGKey(0), s["worlds"])
    g = np.asarray(grad, np.float64)
    g = g * min(1.0, method.s.hyper.global_clip / np.linalg.norm(g))
    u = -method.s.hyper.lr * g / (np.abs(g) + 1e-8)
    lengths = line_search_lengths(1.0 / 64.0, 5)
    candidates = (raw0[None, :] + lengths[:, None] * u[None, :]).astype(np.float32)
    rows = np.stack([c for c in candidates for _ in range(2)])

    def mean_losses(half):  # (6,) each length's mean loss over the two rooms of ``half``
        worlds = jax.tree.map(lambda x: np.stack([x[i] for _ in candidates for i in range(2)]), half)
        losses = row_losses(rows, worlds, s["base"], **method.static)
        return np.asarray(losses, np.float64).reshape(6, 2).mean(axis=1)

    on_b = mean_losses(second)
    expected = int(np.argmin(np.where(on_b < on_b[0], on_b, np.inf))) if np.any(on_b < on_b[0]) else 0
    np.testing.assert_allclose(method.params(new), candidates[expected], atol=1e-5)
    assert info.loss == pytest.approx(on_b[expected], rel=1e-6)
    assert info.loss <= on_b[0]  # never above standing still on the second half
    # The halves disagree here (on the first, the longest length is best; on the second, none beats
    # standing still): a length searched on the first half would fail the checks above.
    assert int(np.argmin(mean_losses(s["worlds"]))) != expected


def test_rprop_steps_grow_while_the_sign_holds_and_a_flip_skips():
    """``--optimizer rprop``: the update of each coordinate, by hand, for estimates of steady sign and one
    flip. optax's iRprop- applies each step's sign-step one step late: nothing moves on the first step;
    then -lr sign(g), -1.2 lr sign(g), ...; a coordinate whose sign flips halves its step and moves
    neither on that step nor on the next. The global clip (10) only scales the estimate: signs are kept."""
    space = make_space()
    method = gradient_tuner(space, SimConfig(), SurrogateConfig(), optimizer="rprop", lr=0.1)
    state = method.init(from_gains(Gains.paper_dm(), space))
    raw, opt = np.asarray(state["raw"]), state["opt"]
    g = np.linspace(-50.0, 50.0, space.size)  # a norm far above the clip
    g[g == 0.0] = 1.0
    flip = np.ones(space.size)
    flip[0] = -1.0
    lr, (down, up) = 0.1, RPROP_ETA
    sign = np.sign(g)
    expected = [
        np.zeros(space.size),
        -lr * sign,
        -lr * up * sign,
        np.where(flip < 0, 0.0, -lr * up**2 * sign),  # coordinate 0 flips here: it stays
        np.where(flip < 0, 0.0, -lr * up**3 * sign),  # and stays once more
        np.where(flip < 0, -lr * up**2 * down * sign, -lr * up**4 * sign),
    ]
    for k, estimate_k in enumerate([g, g, g, g * flip, g, g]):
        update, opt = method._update(raw, opt, np.asarray(estimate_k, np.float32))
        np.testing.assert_allclose(np.asarray(update), expected[k], rtol=1e-5, atol=1e-7, err_msg=f"step {k}")
        raw = raw + np.asarray(update)
