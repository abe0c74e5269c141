"""Next heading velocity (the paper's section 5, Eqs. 8-9, re-centred as docs/method-notes.md, table
row 1, reads them)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from turnpoint_jax import velocity
from turnpoint_jax.types import PAPER_GAINS, Gains

INF = math.inf
P = PAPER_GAINS  # Vmax = 0.33, Ki = 0.538, Ka = 7.97, Kg = 0.7, Kd = 7.97, Ktp = 1, Kdc = 9.21, RD = 0.4


# Plain-numpy float64 reading of Eqs. 8-9 (from the paper and docs/method-notes.md, not from velocity.py).
def np_s(K, a, d):
    with np.errstate(over="ignore"):
        return 2.0 / (1.0 + K * np.exp(-a * np.asarray(d, np.float64)))


def np_v_nv(d_ci, d_cg, d_ct, g):
    v_n = g["Vmax"] * (np_s(g["Ki"], g["Ka"], d_ci) + np_s(g["Kg"], g["Kd"], d_cg) - 3.0)
    v_o = g["Vmax"] * (np_s(g["Ktp"], g["Kdc"], d_ct) - 1.0)  # d_ct = inf: exp(-inf) = 0, v_o = Vmax
    return np.maximum(0.0, v_n + v_o - g["Vmax"])


def v_nv(d_ci, d_cg, d_ct, gains=None):
    gains = Gains.paper() if gains is None else gains
    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    return velocity.next_linear_velocity(f32(d_ci), f32(d_cg), f32(d_ct), gains)


VMAX = P["Vmax"]
KNOWN = [
    # d_ci, d_cg, d_ct, expected v_nv (by hand, paper gains)
    pytest.param(100.0, 100.0, INF, VMAX, id="free-space"),
    pytest.param(100.0, 100.0, 100.0, VMAX, id="far-turning-point"),
    pytest.param(0.0, 100.0, INF, VMAX * (2.0 / 1.538 - 1.0), id="at-start"),  # 0.099129...
    pytest.param(100.0, 0.0, INF, VMAX * (2.0 / 1.7 - 1.0), id="at-goal"),  # 0.058235...
    pytest.param(0.0, 0.0, INF, 0.0, id="start-is-goal-clamped"),  # 2/1.538 + 2/1.7 - 3 < 0
    pytest.param(100.0, 100.0, 0.0, 0.0, id="at-turning-point"),  # s(1, ., 0) = 1: v_o = 0
    pytest.param(
        100.0, 100.0, 0.4, VMAX * (2.0 / (1.0 + math.exp(-9.21 * 0.4)) - 1.0), id="on-the-DRC"
    ),  # 0.95097 Vmax
    pytest.param(1.0 / 7.97, 100.0, INF, VMAX * (2.0 / (1.0 + 0.538 / math.e) - 1.0), id="one-start-length"),
]


@pytest.mark.parametrize(("d_ci", "d_cg", "d_ct", "expected"), KNOWN)
def test_next_linear_velocity_known_values(d_ci, d_cg, d_ct, expected):
    got = float(v_nv(d_ci, d_cg, d_ct))
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(got, float(np_v_nv(d_ci, d_cg, d_ct, P)), rtol=1e-5, atol=1e-7)


def test_vo_is_095_vmax_on_the_drc():
    # docs/method-notes.md, 'Via pose and velocities': with the paper's gains v_o = 0.95 Vmax at d_ct = R_D.
    ratio = float(v_nv(100.0, 100.0, P["RD"])) / VMAX
    assert abs(ratio - 0.951) < 1e-3
    assert round(ratio, 2) == 0.95


def test_start_value_formula():
    # At d_ci = 0, far from the goal, no turning point: Vmax (2 / (1 + Ki) - 1), for several Ki.
    for ki in (0.1, 0.538, 0.9):
        g = Gains.paper()._replace(Ki=jnp.float32(ki))
        np.testing.assert_allclose(float(v_nv(0.0, 50.0, INF, g)), VMAX * (2 / (1 + ki) - 1), rtol=1e-5)


def test_sigmoid_field_endpoints():
    np.testing.assert_allclose(float(velocity.sigmoid_field(0.538, 7.97, 0.0)), 2 / 1.538, rtol=1e-6)
    np.testing.assert_allclose(float(velocity.sigmoid_field(0.538, 7.97, jnp.inf)), 2.0, rtol=1e-6)
    np.testing.assert_allclose(float(velocity.sigmoid_field(0.538, 7.97, 1e6)), 2.0, rtol=1e-6)


def test_against_numpy_over_random_inputs_and_bounds():
    rng = np.random.default_rng(0)
    n = 20_000
    d = rng.uniform(0.0, 3.0, (3, n)) ** 2  # dense near 0, where the fields vary
    d[2, : n // 5] = np.inf  # no turning point
    keys = ("Vmax", "Ki", "Ka", "Kg", "Kd", "Ktp", "Kdc")
    gv = {k: np.exp(rng.uniform(np.log(0.05), np.log(20.0), n)) for k in keys}
    gv["Vmax"] = rng.uniform(0.05, 2.0, n)
    gains = Gains.paper()._replace(**{k: jnp.asarray(v, jnp.float32) for k, v in gv.items()})
    got = np.asarray(
        jax.jit(velocity.next_linear_velocity)(*(jnp.asarray(x, jnp.float32) for x in d), gains), np.float64
    )
    # Reference on the float32-rounded inputs.
    d32 = [np.asarray(np.float32(x), np.float64) for x in d]
    g32 = {k: np.asarray(np.float32(v), np.float64) for k, v in gv.items()}
    ref = np_v_nv(*d32, g32)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-6 * g32["Vmax"].max())
    assert np.all(got >= 0.0)
    assert np.all(got <= g32["Vmax"] * (1 + 1e-6))
    # Slower nearer the turning point: v_nv is non-decreasing in d_ct (and in d_ci, d_cg).
    for axis in range(3):
        bumped = [x.copy() for x in d32]
        bumped[axis] = bumped[axis] + 0.05
        gb = np.asarray(
            velocity.next_linear_velocity(*(jnp.asarray(x, jnp.float32) for x in bumped), gains), np.float64
        )
        assert np.all(gb >= got - 1e-6)


def test_no_turning_point_equals_far_turning_point():
    # v_o = Vmax with no turning point: inf reads like a point very far away.
    d = jnp.asarray([0.0, 0.1, 0.5, 2.0, 30.0], jnp.float32)
    f = jax.jit(velocity.next_linear_velocity)
    a = f(d, d[::-1], jnp.full(5, jnp.inf), Gains.paper())
    b = f(d, d[::-1], jnp.full(5, 1e3), Gains.paper())
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_infinite_d_ct_gives_finite_value_and_gradients():
    g = Gains.paper()
    for d_ci, d_cg in [(100.0, 100.0), (0.0, 100.0), (0.2, 0.3), (100.0, 0.05)]:
        args = (jnp.float32(d_ci), jnp.float32(d_cg), jnp.float32(jnp.inf))
        val = velocity.next_linear_velocity(*args, g)
        assert np.isfinite(float(val))
        grads = jax.grad(lambda gg, *a: velocity.next_linear_velocity(*a, gg))(g, *args)
        for name, gr in zip(g._fields, grads, strict=True):
            assert np.isfinite(float(gr)), f"d v_nv / d {name} is {float(gr)} at d_ct = inf"
        dd = jax.grad(velocity.next_linear_velocity, argnums=(0, 1, 2))(*args, g)
        assert all(np.isfinite(float(x)) for x in dd)
        assert float(dd[2]) == 0.0
        # The turning-point field is flat at inf: no gradient into its coefficients.
        assert abs(float(grads.Ktp)) < 1e-12 and abs(float(grads.Kdc)) < 1e-12


def test_gradients_known_values():
    g = Gains.paper()
    # Free space: v_nv = Vmax, so d/dVmax = 1 and every other coefficient has (near) zero effect.
    grads = jax.grad(lambda gg: velocity.next_linear_velocity(100.0, 100.0, jnp.inf, gg))(g)
    np.testing.assert_allclose(float(grads.Vmax), 1.0, rtol=1e-6)
    for name in ("Ki", "Ka", "Kg", "Kd", "Ktp", "Kdc"):
        assert abs(float(getattr(grads, name))) < 1e-6, name
    # At the start: v_nv = Vmax (2 / (1 + Ki) - 1), d/dKi = -2 Vmax / (1 + Ki)^2 = -0.279 ...
    grads = jax.grad(lambda gg: velocity.next_linear_velocity(0.0, 100.0, jnp.inf, gg))(g)
    np.testing.assert_allclose(float(grads.Ki), -2 * VMAX / 1.538**2, rtol=1e-5)
    np.testing.assert_allclose(float(grads.Vmax), 2 / 1.538 - 1, rtol=1e-5)
    # On the DRC, d v_nv / d d_ct = Vmax * 2 Ktp Kdc e^{-Kdc d} / (1 + Ktp e^{-Kdc d})^2.
    x = math.exp(-9.21 * 0.4)
    dd = jax.grad(velocity.next_linear_velocity, argnums=2)(100.0, 100.0, 0.4, g)
    np.testing.assert_allclose(float(dd), VMAX * 2 * 9.21 * x / (1 + x) ** 2, rtol=1e-4)


def test_check_grads_where_positive():
    with jax.enable_x64(True):
        g = jax.tree.map(lambda a: jnp.asarray(a, jnp.float64), Gains.paper())
        for d in [(0.3, 2.0, 0.7), (5.0, 0.25, 1.2), (0.1, 0.1, 3.0)]:
            args = tuple(jnp.float64(x) for x in d) + (g,)
            assert float(velocity.next_linear_velocity(*args)) > 0.01
            check_grads(jax.jit(velocity.next_linear_velocity), args, order=1, modes=("fwd", "rev"))


ANGULAR = [
    # v_nv, inside_drc, side, expected w_nv (RD = 0.4)
    pytest.param(0.2, False, 1, 0.0, id="outside"),
    pytest.param(0.2, False, -1, 0.0, id="outside-right"),
    pytest.param(0.2, True, 1, 0.5, id="on-drc-left"),
    pytest.param(0.2, True, -1, -0.5, id="on-drc-right"),
    pytest.param(0.33, True, 1, 0.825, id="vmax-left"),
    pytest.param(0.0, True, -1, 0.0, id="stopped"),
]


@pytest.mark.parametrize(("v", "inside", "side", "expected"), ANGULAR)
def test_next_angular_velocity(v, inside, side, expected):
    got = velocity.next_angular_velocity(jnp.float32(v), jnp.asarray(inside), jnp.int32(side), Gains.paper())
    np.testing.assert_allclose(float(got), expected, rtol=1e-6, atol=1e-7)


def test_next_angular_velocity_broadcasts_and_differentiates():
    v = jnp.asarray([0.1, 0.2, 0.3, 0.0], jnp.float32)
    inside = jnp.asarray([True, False, True, True])
    side = jnp.asarray([1, 1, -1, -1], jnp.int32)
    got = velocity.next_angular_velocity(v, inside, side, Gains.paper())
    np.testing.assert_allclose(np.asarray(got), [0.25, 0.0, -0.75, 0.0], rtol=1e-6, atol=1e-7)
    # d w_nv / d RD = -side v_nv / RD^2 on the DRC.
    grad = jax.grad(lambda g: velocity.next_angular_velocity(0.2, True, 1, g))(Gains.paper())
    np.testing.assert_allclose(float(grad.RD), -0.2 / 0.16, rtol=1e-5)
