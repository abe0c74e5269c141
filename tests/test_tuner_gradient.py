"""The tuner's own gradient against central finite differences, in float64, where the events happen.

The gradient tuner (``optimise.gradient.GradientDescent``) differentiates each world of its minibatch with
``optimise.batches.world_gradients`` and the backward-pass damping ``(Hyper.decay, Hyper.state_clip)``
(``optimise.objective._damp``). Here that very function, with the tuner's default damping, with the
damping off (decay 1, no clip) and with a decay of 0.9, is compared with central differences of the same
surrogate (``SurrogateConfig()``, the tuner's) on five hand-made 2.5 s worlds: three where a turning
point is searched and followed for the whole horizon, one where the robot arrives, one where it hits a
2 cm post that its 31-beam scan (6 degrees between beams) sees only on and off.

**Why differences with h = 1e-6 measure what the gradient claims.** The surrogate smooths the arrival
(a sigmoid of the distance, centred 3 temperatures outside the goal disc) and the clearance (a softplus
barrier), but the events themselves stay discrete: the step at which ``reached`` or ``collided`` flips,
each step's mode and the search's choice of corner and side. The surrogate is therefore smooth between
events and jumps where one moves by a step: an arrival a step earlier drops about dt * a = 0.05 *
sigmoid(-3 + v dt / tau) ~ 3e-3 s, a collision a step later adds a barrier step (up to 0.05 s) and
changes the frozen pose, a different corner moves the via pose by centimetres. The pathwise gradient is
the derivative inside one such piece. A difference step of 1e-6 raw units moves the robot by at most
5e-6 m here, far inside the sigmoid's width (0.05 m) and the barrier's softness (0.02 m), and
``test_every_difference_stays_on_the_same_piece`` asserts that no event moved at any of the 20 points
per world. The differences' error is then the truncation, h^2 / 6 |J'''|, and the rounding of the
rollout (J is 3-9 s; float64 leaves about 1e-15 |J| / h per step of arithmetic, amplified along the
closed loop): ``GRAD_TOL``, 1e-4 of the largest component, is eleven times the worst error measured
(8.7e-6 of it, in ``turning-clipped``, whose gradient is small). A step of 0.01 raw units could cross
events: one arrival step more or less is an error of about 0.15 s per raw unit.

**The damping's expected bias.** ``_damp`` is the identity on the robot's state (pose, v, w) entering
each step; in the backward pass its cotangent is multiplied by ``decay`` and then cut to norm ``clip``.

- A decay gamma < 1 without a clip is linear: the damped gradient is *exactly* the gradient of the
  pulled-back objective J_gamma(theta), the surrogate of the rollout whose state, entering every step,
  is pulled toward the nominal trajectory (the one at theta_0): x_in = x0 + gamma (x - x0). In forward
  mode the state's tangent shrinks by gamma per step, the transpose of the backward pass's factor;
  ``test_decay_is_the_gradient_of_the_pulled_back_objective`` checks it against central differences of
  J_gamma. The influence of the gains at step s on a cost at step t is weighted by gamma^(t - s): a
  truncated, discounted backpropagation through time, biased toward short-range effects, with no sign
  guarantee against the exact gradient.
- The clip (default 10, decay 1) is exact while every state cotangent's norm stays at or below 10;
  where one exceeds it, the influence of every step before that one on the costs after it is scaled
  down by 10 / norm. In three of the worlds the tuner's gradient equals the exact one to the
  tolerance: the clip does not bind within 2.5 s. Where it binds the bias can be of any size and sign:
  a shrunk early contribution that cancelled a late one leaves the late one alone. In
  ``turning-clipped`` the damped gradient stays a descent direction (cosine 0.97 with the differences,
  1.8 times their slope along them); in ``turning-uphill`` it points uphill (cosine -0.99, 14 times the
  norm of the differences). The measured values are printed by ``pytest -rP``.

The per-world cut of ``optimise.batches.aggregate`` (3 x the minibatch median) is another bias of the
tuner's step, tested in ``tests/test_optimise.py``; here each world is differentiated on its own row.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import optimise.gradient
from optimise.batches import world_gradients
from optimise.methods import Hyper
from optimise.objective import SurrogateConfig
from optimise.params import from_gains, make_space, to_gains
from turnpoint_jax.geometry import safe_norm
from turnpoint_jax.robot import clearance
from turnpoint_jax.rollout import default_keys, init_state, step
from turnpoint_jax.types import MODE_STRAIGHT, MODE_TURNING, Gains, SimConfig
from turnpoint_jax.world import pack_worlds, world_from_dict

from scenes import gradient_tuner, room

# 2.5 s = 50 steps: one chunk of the surrogate's default 50 (one program to compile). A small scanner
# and search budget keep the compilations short; the planner margins are the defaults the tuner runs.
CFG = SimConfig.create(
    max_time=2.5, num_beams=31, max_corners=8, split_iterations=1, max_segment_tries=1, path_test_iterations=1
)
SCFG = SurrogateConfig()  # the tuner's: ``turnpoint tune`` changes only noise_samples and smoothness
SPACE = make_space()  # the tuner's default: k1..k4, Ki..Kdc (no RD)
H = 1e-6  # [raw units] difference step (module docstring)
GRAD_TOL = 1e-4  # of the largest difference: the error allowed of a gradient that claims to be exact

EXACT = (1.0, math.inf)
DEFAULT = (Hyper().decay, Hyper().state_clip)  # what GradientDescent passes (test_the_tuner_passes_...)
DECAY = 0.9  # a --decay the tuner accepts, without a clip
DIRECTIONS = 3  # per world, for the pulled-back objective's differences: k2's axis and two random ones


# A circle of radius 0.3 m across the straight way (its centre 0.05 m or 0.2 m left of it): the robot
# turns around it for the whole 2.5 s (the goal is 2 m away). With its edge 0.6 m ahead the default clip
# does not bind; 0.9 m ahead, with the start heading 0.4 rad off either way, it binds (the tests below
# measure both, nothing is assumed).
SCENES = {
    "turning": room("turning", [1.0, 2.0, 0.0], [3.0, 2.0], circles=[(1.9, 2.05, 0.3)]),
    "turning-clipped": room("turning-clipped", [1.0, 2.0, 0.4], [3.0, 2.0], circles=[(2.2, 2.05, 0.3)]),
    "turning-uphill": room("turning-uphill", [1.0, 2.0, -0.4], [3.0, 2.0], circles=[(2.2, 2.2, 0.3)]),
    # 0.46 m to the goal, heading 0.18 rad off its bearing, nothing in the way: reached at step 29.
    "arrival": room("arrival", [1.0, 2.0, 0.4], [1.45, 2.1]),
    # A 2 cm post 0.7 m ahead, 7 cm right of the way: it slips in and out of the beams (the mode flips
    # between straight and turning) and the robot hits it at step 39.
    "collision": room("collision", [1.0, 2.0, 0.0], [3.5, 2.0], circles=[(1.7, 1.93, 0.01)]),
}
NAMES = list(SCENES)
TURNING = ("turning", "turning-clipped", "turning-uphill")
CLIP_IDLE = ("turning", "arrival", "collision")  # the default clip never binds here


def _f64(tree):
    return jax.tree.map(
        lambda x: jnp.asarray(x, jnp.float64) if jnp.issubdtype(x.dtype, jnp.floating) else x, tree
    )


def _reference_step(base: Gains):
    """One step of every row, its robot state entering the step pulled toward a nominal one.

    Row r runs world r with raw parameters r; the state entering the step is x0 + gamma (x - x0) for its
    robot (pose, v, w), x0 given per row (the row's own state: no pull), on every step or, with
    ``pull_frozen`` false, only while the rollout runs. Besides the step's record it returns the
    surrogate's per-step parts read from the module docstring of ``optimise.objective``: the
    not-arrived sigmoid a_t and the barrier b_t after the step, and whether the step ran.
    """

    def one(state, world, raw, nominal, gamma, pull_frozen):
        pulled = jax.tree.map(lambda x, x0: x0 + gamma * (x - x0), state.robot, nominal)
        pull = ~state.done | pull_frozen
        robot = jax.tree.map(lambda p, x: jnp.where(pull, p, x), pulled, state.robot)
        new, record = step(state._replace(robot=robot), world, to_gains(raw, base, SPACE), CFG)
        d = safe_norm(new.pose[:2] - world.goal)
        centre = world.goal_radius + SCFG.offset * SCFG.temperature
        a = jnp.where(new.reached, 0.0, jax.nn.sigmoid((d - centre) / SCFG.temperature))
        c = clearance(new.pose[:2], world, CFG.robot.radius)
        b = jax.nn.softplus((SCFG.margin - c) / SCFG.softness) * (SCFG.softness / SCFG.margin)
        parts = (a, b, ~state.done, d, new.reached, new.collided)
        return new, (record.mode, record.turning_point, record.via, record.pose, *parts)

    return jax.jit(jax.vmap(one))


def _in_x64(f, *args):
    """``f(*args)`` with float64 on in this thread (``jax.enable_x64`` holds for the thread it is set in)."""
    with jax.enable_x64(True):
        return f(*args)


def _reference_rollouts(base: Gains, worlds, raw, source: np.ndarray, gamma: np.ndarray, pull_frozen):
    """Every row's rollout (``_reference_step``), row r pulled toward the rollout of row ``source[r]``
    (itself: not pulled; the source rows must not be pulled). Returns per-step arrays (R, T, ...) and
    the surrogate J of each row, computed from the documented formula:
    J = dt sum_t a_t + [not reached] d_T / Vmax + w_b dt sum_(t ran) b_t."""
    advance = _reference_step(base)
    n = int(raw.shape[0])
    states = jax.vmap(lambda w, k: init_state(w, k, CFG))(worlds, jnp.asarray(default_keys(n)))
    steps = []
    for _ in range(CFG.num_steps):
        nominal = jax.tree.map(lambda x: x[source], states.robot)
        states, out = advance(states, worlds, raw, nominal, gamma, pull_frozen)
        steps.append(out)
    mode, tp, via, pose, a, b, ran, d, reached, collided = (
        np.stack(x, axis=1) for x in zip(*steps, strict=True)
    )
    dt = CFG.robot.dt
    remaining = np.where(reached[:, -1], 0.0, d[:, -1] / float(base.Vmax))
    total = dt * a.sum(1) + remaining + SCFG.barrier_weight * dt * np.where(ran, b, 0.0).sum(1)
    return types.SimpleNamespace(
        mode=mode, tp=tp, via=via, pose=pose, ran=ran, reached=reached, collided=collided, total=total
    )


@pytest.fixture(scope="module")
def measured():
    """Everything the tests read, computed once in float64. Two programs are compiled, the tuner's
    gradient and one reference step, at the same time on two threads (XLA compiles without holding
    Python's lock); what each computes does not depend on the other."""
    s, dim = len(NAMES), SPACE.size
    with jax.enable_x64(True):
        base = _f64(Gains.paper_dm())
        raw0 = from_gains(base, SPACE)
        # Per world: the point, then -h and +h along each coordinate.
        offsets = np.concatenate([np.zeros((1, dim)), np.kron(np.eye(dim), [[-H], [H]])])
        per = offsets.shape[0]
        rows = np.broadcast_to(raw0 + offsets, (s, per, dim)).reshape(s * per, dim)
        packed = _f64(pack_worlds([world_from_dict(SCENES[n]) for n in NAMES]))
        scene = np.repeat(np.arange(s), per)
        worlds = jax.tree.map(lambda x: x[scene], packed)

        # The pulled-back objective of the decay: +-h along each direction, pulled toward the world's
        # point (the first row of its block), on live steps only and on every step.
        # k2 is the gain each of the five surrogates is most sensitive to (the largest differences).
        dirs = np.random.default_rng(0).normal(size=(s, DIRECTIONS, dim))
        dirs[:, 0] = np.eye(dim)[SPACE.fields.index("k2")]
        dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
        signs = np.array([-1.0, 1.0])
        pulled = raw0 + H * signs[None, None, :, None] * dirs[:, :, None, :]  # (S, K, 2, D)
        pulled = np.broadcast_to(pulled[None], (2, s, DIRECTIONS, 2, dim)).reshape(-1, dim)
        pulled_scene = np.broadcast_to(np.arange(s)[None, :, None, None], (2, s, DIRECTIONS, 2)).reshape(-1)
        frozen_too = np.repeat([False, True], s * DIRECTIONS * 2)
        all_raw = np.concatenate([rows, pulled])
        source = np.concatenate([np.arange(s * per), pulled_scene * per])
        gamma = np.concatenate([np.ones(s * per), np.full(pulled.shape[0], DECAY)])
        frozen = np.concatenate([np.zeros(s * per, bool), frozen_too])
        ref_worlds = jax.tree.map(lambda x: x[np.concatenate([scene, pulled_scene])], packed)
        args = (base, ref_worlds, jnp.asarray(all_raw), source, jnp.asarray(gamma), frozen)

        with concurrent.futures.ThreadPoolExecutor(1) as pool:
            reference = pool.submit(_in_x64, _reference_rollouts, *args)
            grads, values = {}, {}
            for name, damping in (("exact", EXACT), ("default", DEFAULT), ("decay", (DECAY, math.inf))):
                l, g = world_gradients(
                    jnp.asarray(rows), worlds, base, np.asarray(damping), space=SPACE, cfg=CFG, scfg=SCFG
                )
                grads[name] = np.asarray(g).reshape(s, per, dim)[:, 0]
                values[name] = np.asarray(l).reshape(s, per)
            ref = reference.result()
        losses = values["exact"]
        fd = (losses[:, 2::2] - losses[:, 1::2]) / (2 * H)

    n = s * per
    j = ref.total[n:].reshape(2, s, DIRECTIONS, 2)
    pulled_fd = (j[..., 1] - j[..., 0]) / (2 * H)  # (2: live only / every step, S, K)
    rec = {k: getattr(ref, k)[:n].reshape(s, per, *getattr(ref, k).shape[1:]) for k in vars(ref)}
    return types.SimpleNamespace(
        fd=fd,
        grads=grads,
        losses=losses,
        values=values,
        reference_losses=ref.total[:n].reshape(s, per),
        records=types.SimpleNamespace(**rec),
        dirs=dirs,
        pulled_fd_live=pulled_fd[0],
        pulled_fd_every=pulled_fd[1],
    )


def _index(name: str) -> int:
    return NAMES.index(name)


def _cosine(a: np.ndarray, b: np.ndarray) -> float:
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


# ---------------------------------------------------------------------------------------------
# The worlds have their events, and the differences do not cross one.


@pytest.mark.parametrize("name", NAMES)
def test_each_world_has_its_event(measured, name):
    r = measured.records
    i = _index(name)
    mode = r.mode[i, 0]  # (T,) at the point
    ran = r.ran[i, 0]
    reached, collided = bool(r.reached[i, 0, -1]), bool(r.collided[i, 0, -1])
    live = int(ran.sum())  # steps that ran
    print(f"steps run: {live}, in turning mode: {np.count_nonzero(mode[:live] == MODE_TURNING)}")  # -rP
    if name in TURNING:
        # A turning point is searched and followed on every step, and the horizon ends the rollout.
        assert live == CFG.num_steps and not reached and not collided
        assert np.all(mode == MODE_TURNING)
    elif name == "arrival":
        assert reached and not collided and live < CFG.num_steps
        assert np.all(mode[:live] == MODE_STRAIGHT)
    else:
        assert collided and not reached and live < CFG.num_steps
        # It saw the post before it hit: turning-point steps among its straight ones.
        assert np.count_nonzero(mode[:live] == MODE_TURNING) >= 5
        assert np.count_nonzero(mode[:live] == MODE_STRAIGHT) >= 5


@pytest.mark.parametrize("name", NAMES)
def test_every_difference_stays_on_the_same_piece(measured, name):
    """At each of the 20 points +-h e_i the same steps run, in the same modes, with the same arrival or
    collision step, and the turning point and via pose move by no more than 1000 h (a different corner
    or side would move them by centimetres)."""
    r = measured.records
    i = _index(name)
    for field in ("mode", "ran", "reached", "collided"):
        values = getattr(r, field)[i]
        assert np.all(values == values[0]), field
    for field in ("tp", "via", "pose"):
        values = getattr(r, field)[i]
        assert np.max(np.abs(values - values[0])) <= 1e3 * H, field


def test_the_reference_reads_the_surrogate(measured):
    """The documented formula, summed from the reference's steps, gives the tuner's surrogate at every
    one of the 105 points (it is what the pulled-back objective below is built from), and the damping
    changes no value, only the gradient."""
    np.testing.assert_allclose(measured.reference_losses, measured.losses, rtol=0.0, atol=1e-12)
    for name in ("default", "decay"):
        np.testing.assert_array_equal(measured.values[name], measured.losses)


# ---------------------------------------------------------------------------------------------
# The exact gradient and the tuner's default damping.


def _report_bias(g: np.ndarray, fd: np.ndarray) -> None:
    """The measured bias of a damped gradient g against the differences (``pytest -rP`` shows it)."""
    norm = np.linalg.norm(fd)
    off, ratio, length = np.linalg.norm(g - fd) / norm, (g @ fd) / norm**2, np.linalg.norm(g) / norm
    print(
        f"|fd| {norm:.2g}, |g - fd| / |fd| {off:.2f}, cosine {_cosine(g, fd):.3f},"
        f" slope along fd (g . fd) / |fd|^2 {ratio:.2f}, |g| / |fd| {length:.2f}"
    )


def _assert_matches(g: np.ndarray, fd: np.ndarray) -> None:
    scale = np.max(np.abs(fd))
    print(f"max |g - fd| / max |fd|: {np.max(np.abs(g - fd)) / scale:.2g}")  # pytest -rP shows it
    assert scale > 1e-3
    assert np.count_nonzero(np.abs(fd) > 1e-2 * scale) >= 4  # several gains matter
    np.testing.assert_allclose(g, fd, rtol=0.0, atol=GRAD_TOL * scale)


@pytest.mark.parametrize("name", NAMES)
def test_exact_gradient_matches_central_differences(measured, name):
    i = _index(name)
    _assert_matches(measured.grads["exact"][i], measured.fd[i])


@pytest.mark.parametrize("name", CLIP_IDLE)
def test_default_damping_is_exact_where_the_clip_does_not_bind(measured, name):
    """The tuner's gradient as it runs (decay 1, clip 10): in these worlds no state cotangent reaches 10
    within 2.5 s, so it is the exact gradient, to the same tolerance."""
    i = _index(name)
    _assert_matches(measured.grads["default"][i], measured.fd[i])


def test_default_damping_where_the_clip_binds_is_biased_but_descends(measured):
    """``turning-clipped``: the clip binds (the tuner's gradient is off the differences by 0.93 of their
    norm, measured), yet its cosine with them is above 0.9 (0.97), and a step along -g lowers the
    surrogate (positive slope of the differences along g). Its slope along the differences' direction
    is 1.8 times theirs: the clip shrank an early contribution that cancelled part of a later one."""
    i = _index("turning-clipped")
    g, fd = measured.grads["default"][i], measured.fd[i]
    _report_bias(g, fd)
    assert np.linalg.norm(g - fd) > 0.5 * np.linalg.norm(fd)
    assert _cosine(g, fd) > 0.9
    assert fd @ g > 0.0
    assert 1.2 < (g @ fd) / (fd @ fd) < 3.0


def test_default_damping_can_point_uphill(measured):
    """``turning-uphill``: the surrogate is nearly flat (|differences| 4e-3 s per raw unit) and the clip
    cuts an early contribution that cancelled a large later one: the tuner's gradient is 14 times as
    long as the differences and points against them (cosine -0.99), so a step along -g raises the
    surrogate. The clip's bias has no bound on its size or sign."""
    i = _index("turning-uphill")
    g, fd = measured.grads["default"][i], measured.fd[i]
    _report_bias(g, fd)
    assert _cosine(g, fd) < -0.9
    assert fd @ g < 0.0
    assert np.linalg.norm(g) > 5.0 * np.linalg.norm(fd)


# ---------------------------------------------------------------------------------------------
# A decay per step: the exact gradient of the pulled-back objective.


@pytest.mark.parametrize("name", ("turning", "turning-clipped", "turning-uphill", "arrival"))
def test_decay_is_the_gradient_of_the_pulled_back_objective(measured, name):
    """With decay 0.9 (no clip) the tuner's gradient along each of three directions u (k2's axis and
    two random ones) is the central difference of J_0.9 along u (module docstring); it is not the
    surrogate's own gradient."""
    i = _index(name)
    g = measured.grads["decay"][i]
    predicted = measured.dirs[i] @ g
    np.testing.assert_allclose(
        measured.pulled_fd_live[i], predicted, rtol=0.0, atol=GRAD_TOL * np.linalg.norm(g)
    )
    _report_bias(g, measured.fd[i])
    # The decay moves the gradient far beyond that tolerance (by 0.24 to 0.94 of the differences' norm).
    assert np.linalg.norm(g - measured.fd[i]) > 0.1 * np.linalg.norm(measured.fd[i])


def test_decay_damps_only_the_steps_that_ran(measured):
    """After a collision the rollout is frozen; the chunks that still run for the other worlds of the
    minibatch pass its state on unchanged, and the decay acts on the steps that ran only
    (``objective._one_step``). So the tuner's gradient is that of the objective pulled back on the live
    steps, not of the one pulled back on every step (which differs by about 2% of |g| along k2 here, far
    beyond the tolerance: the check can tell the two apart)."""
    i = _index("collision")
    g = measured.grads["decay"][i]
    predicted = measured.dirs[i] @ g
    tol = GRAD_TOL * np.linalg.norm(g)
    np.testing.assert_allclose(measured.pulled_fd_live[i], predicted, rtol=0.0, atol=tol)
    assert np.max(np.abs(measured.pulled_fd_every[i] - predicted)) > 50 * tol


def test_a_collided_worlds_decayed_gradient_does_not_depend_on_its_minibatch(measured):
    """The collision world's gradient with decay 0.9, computed beside the worlds that run to the horizon
    (the fixture's minibatch, one chunk of 50 steps), equals the one computed in a minibatch of that
    world alone in chunks of 10 steps, where every row is done after the collision (step 39) and the last
    chunk is skipped: the frozen steps that one runs and the other skips change nothing."""
    i, s, dim = _index("collision"), len(NAMES), SPACE.size
    with jax.enable_x64(True):
        base = _f64(Gains.paper_dm())
        raw0 = from_gains(base, SPACE)
        offsets = np.concatenate([np.zeros((1, dim)), np.kron(np.eye(dim), [[-H], [H]])])
        rows = np.broadcast_to(raw0 + offsets, (s, offsets.shape[0], dim)).reshape(-1, dim)
        packed = _f64(pack_worlds([world_from_dict(SCENES[n]) for n in NAMES]))
        alone = jax.tree.map(lambda x: x[np.full(rows.shape[0], i)], packed)
        _, g = world_gradients(
            jnp.asarray(rows),
            alone,
            base,
            np.asarray((DECAY, math.inf)),
            space=SPACE,
            cfg=CFG,
            scfg=dataclasses.replace(SCFG, chunk=10),
        )
    g_alone = np.asarray(g)[i * offsets.shape[0]]  # the row at the world's point
    np.testing.assert_allclose(g_alone, measured.grads["decay"][i], rtol=1e-10, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# The damping above is the one the tuner passes.


def test_the_tuner_passes_hyper_damping_to_world_gradients(monkeypatch):
    """``GradientDescent``'s pathwise step hands ``world_gradients`` (decay, clip) = (Hyper.decay,
    Hyper.state_clip), the values this file calls the tuner's default, and one row of the current
    gains per world."""
    seen = {}

    def spy(raw_b, worlds, base, damping, **static):
        seen["damping"], seen["raw_b"] = np.asarray(damping), np.asarray(raw_b)
        b = raw_b.shape[0]
        return np.zeros(b), np.ones((b, SPACE.size))

    monkeypatch.setattr(optimise.gradient, "world_gradients", spy)
    worlds = pack_worlds([world_from_dict(SCENES[n]) for n in ("turning", "arrival")])
    tuner = gradient_tuner(SPACE, CFG, SCFG)
    raw0 = from_gains(Gains.paper_dm(), SPACE)
    grad, _, rollouts = tuner._pathwise(tuner.init(raw0), jax.random.PRNGKey(0), worlds)
    np.testing.assert_array_equal(seen["damping"], np.asarray(DEFAULT, np.float32))
    assert DEFAULT == (1.0, 10.0)  # the values the docstrings above and optimise/README.md speak of
    np.testing.assert_allclose(seen["raw_b"], np.broadcast_to(raw0, (2, SPACE.size)), rtol=1e-6)
    np.testing.assert_allclose(grad, np.ones(SPACE.size))  # the mean of the per-world rows
    assert rollouts == 2
