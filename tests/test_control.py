"""Tracking controller (the paper's section 4, Eqs. 2-7; saturation per docs/method-notes.md, table row 6).

Known values are computed by hand; the Lyapunov checks compare autodiff of ``lyapunov`` along
``error_dynamics`` with ``lyapunov_derivative`` and with a plain-numpy float64 reading of Eq. 7.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from turnpoint_jax import control
from turnpoint_jax.robot import saturate
from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.velocity import next_linear_velocity

PI = math.pi
E_HALF_PI = math.exp(PI / 2.0)  # 4.810477...

# --------------------------------------------------------------------------------------------------
# Plain-numpy float64 readings of the paper's section 4 (written from the text, not from control.py).


def np_wrap(a):
    """Wrap to (-pi, pi]."""
    return PI - np.mod(PI - a, 2.0 * PI)


def np_control_law(e, v_nv, w_nv, k1, k2, k3, k4):
    e1, e2, e3 = e[..., 0], e[..., 1], e[..., 2]
    v = k1 * e1 + v_nv * np.cos(e3)
    w = w_nv + k2 * v_nv * e2 + v_nv * (k3 * np.exp(np.abs(e3)) + k4) * np.sin(e3)
    return v, w


def np_error_dynamics(e, v, w, v_nv, w_nv):
    e1, e2, e3 = e[..., 0], e[..., 1], e[..., 2]
    return np.stack([w * e2 - v + v_nv * np.cos(e3), -w * e1 + v_nv * np.sin(e3), w_nv - w], axis=-1)


def np_lyapunov(e, k2):
    return 0.5 * (e[..., 0] ** 2 + e[..., 1] ** 2) + (1.0 - np.cos(e[..., 2])) / k2


def np_eq7(e, v_nv, k1, k2, k3, k4):
    e1, e3 = e[..., 0], e[..., 2]
    return -k1 * e1**2 - (v_nv / k2) * (k3 * np.exp(np.abs(e3)) + k4) * np.sin(e3) ** 2


def np_gains(g: Gains):
    return tuple(np.asarray(getattr(g, k), np.float64) for k in ("k1", "k2", "k3", "k4"))


def gains_with(base: Gains, **fields) -> Gains:
    return base._replace(**{k: jnp.asarray(v, jnp.float32) for k, v in fields.items()})


def to_f64(tree):
    return jax.tree.map(lambda a: jnp.asarray(a, jnp.float64), tree)


PRESETS = {"paper": Gains.paper, "paper_dm": Gains.paper_dm, "paper_cm": Gains.paper_cm}

# --------------------------------------------------------------------------------------------------
# Known values.

TRACKING_CASES = [
    # pose, via pose, expected e (by hand)
    pytest.param((0.0, 0.0, 0.0), (1.0, 2.0, 0.5), (1.0, 2.0, 0.5), id="identity-frame"),
    pytest.param((1.0, 1.0, PI / 2), (1.0, 3.0, PI / 2), (2.0, 0.0, 0.0), id="facing-up-via-ahead"),
    pytest.param((0.0, 0.0, PI / 2), (1.0, 0.0, 0.0), (0.0, -1.0, -PI / 2), id="via-on-the-right"),
    pytest.param((2.0, 1.0, PI), (1.0, 1.0, PI), (1.0, 0.0, 0.0), id="facing-minus-x"),
    pytest.param((0.0, 0.0, PI / 4), (1.0, 1.0, PI / 4), (math.sqrt(2.0), 0.0, 0.0), id="diagonal-ahead"),
    pytest.param((0.0, 0.0, 3.0), (0.0, 0.0, -3.0), (0.0, 0.0, 2 * PI - 6.0), id="e3-wraps-up"),
    pytest.param((0.0, 0.0, -3.0), (0.0, 0.0, 3.0), (0.0, 0.0, 6.0 - 2 * PI), id="e3-wraps-down"),
    pytest.param((5.0, -2.0, 0.0), (5.0, -2.0, 7.0), (0.0, 0.0, 7.0 - 2 * PI), id="e3-over-2pi"),
]


@pytest.mark.parametrize(("pose", "via", "expected"), TRACKING_CASES)
def test_tracking_error_known_values(pose, via, expected):
    e = control.tracking_error(jnp.asarray(pose, jnp.float32), jnp.asarray(via, jnp.float32))
    assert e.shape == (3,)
    np.testing.assert_allclose(np.asarray(e), expected, atol=2e-6)


def test_tracking_error_e3_half_open_interval():
    # (-pi, pi]: a heading error of exactly +-pi reads +pi.
    for via_theta in (PI, -PI):
        e = control.tracking_error(jnp.zeros(3), jnp.asarray([0.0, 0.0, via_theta]))
        assert -PI < float(e[2]) <= PI + 1e-6
        assert abs(float(e[2]) - PI) < 1e-6


def test_tracking_error_against_numpy_and_invariants():
    rng = np.random.default_rng(0)
    pose = np.concatenate([rng.uniform(-5, 5, (500, 2)), rng.uniform(-10, 10, (500, 1))], axis=1)
    via = np.concatenate([rng.uniform(-5, 5, (500, 2)), rng.uniform(-10, 10, (500, 1))], axis=1)
    e = np.asarray(control.tracking_error(jnp.asarray(pose, jnp.float32), jnp.asarray(via, jnp.float32)))
    d = via[:, :2] - pose[:, :2]
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    ref = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
    np.testing.assert_allclose(e[:, :2], ref, atol=2e-5)
    # A rotation keeps the distance; e3 is the heading difference mod 2 pi, in (-pi, pi].
    np.testing.assert_allclose(np.hypot(e[:, 0], e[:, 1]), np.hypot(d[:, 0], d[:, 1]), atol=2e-5)
    assert np.all(e[:, 2] > -PI) and np.all(e[:, 2] <= PI + 1e-6)
    diff = np_wrap(e[:, 2] - (via[:, 2] - pose[:, 2]))
    np.testing.assert_allclose(diff, 0.0, atol=1e-5)


CONTROL_CASES = [
    # e, v_nv, w_nv, expected (v, w) with Gains.paper(): k1=1, k2=0.3, k3=0.1, k4=0.4
    pytest.param((1.0, 0.0, 0.0), 0.5, 0.1, (1.5, 0.1), id="along-track-only"),
    pytest.param((0.0, 2.0, PI / 2), 1.0, 0.0, (0.0, 0.6 + 0.1 * E_HALF_PI + 0.4), id="cross-and-heading"),
    pytest.param((0.0, 0.0, -PI / 2), 0.5, 0.0, (0.0, -0.5 * (0.1 * E_HALF_PI + 0.4)), id="heading-right"),
    pytest.param((-2.0, 1.0, 0.0), 0.0, 0.7, (-2.0, 0.7), id="v_nv-zero"),
    pytest.param((0.0, 0.0, PI), 1.0, 0.0, (-1.0, 0.0), id="facing-away"),
    pytest.param(
        (0.5, -1.0, PI / 3),
        0.2,
        -0.3,
        (0.5 + 0.2 * 0.5, -0.3 - 0.3 * 0.2 + 0.2 * (0.1 * math.exp(PI / 3) + 0.4) * math.sqrt(3) / 2),
        id="generic",
    ),
    pytest.param((0.0, 0.0, 0.0), 0.33, 0.825, (0.33, 0.825), id="on-track-feedforward"),
]


@pytest.mark.parametrize(("e", "v_nv", "w_nv", "expected"), CONTROL_CASES)
def test_control_law_known_values(e, v_nv, w_nv, expected):
    v, w = control.control_law(jnp.asarray(e), jnp.float32(v_nv), jnp.float32(w_nv), Gains.paper())
    np.testing.assert_allclose([float(v), float(w)], expected, rtol=1e-5, atol=1e-6)


LYAPUNOV_CASES = [
    # e, k2, expected V
    pytest.param((0.0, 0.0, 0.0), 0.3, 0.0, id="zero"),
    pytest.param((1.0, 2.0, PI), 0.3, 2.5 + 2.0 / 0.3, id="facing-away"),
    pytest.param((3.0, 4.0, PI / 2), 0.3, 12.5 + 1.0 / 0.3, id="pythagoras"),
    pytest.param((0.0, 0.0, -PI / 3), 3000.0, 0.5 / 3000.0, id="paper_cm-k2"),
    pytest.param((0.0, 0.0, 2 * PI), 0.3, 0.0, id="e3-periodic"),
]


@pytest.mark.parametrize(("e", "k2", "expected"), LYAPUNOV_CASES)
def test_lyapunov_known_values(e, k2, expected):
    g = gains_with(Gains.paper(), k2=k2)
    np.testing.assert_allclose(float(control.lyapunov(jnp.asarray(e), g)), expected, rtol=1e-5, atol=1e-6)


def test_lyapunov_derivative_known_value():
    # e = (1, 0, pi/2), v_nv = 0.5, paper gains: -1 - (0.5/0.3)(0.1 e^{pi/2} + 0.4)
    expected = -1.0 - (0.5 / 0.3) * (0.1 * E_HALF_PI + 0.4)
    got = control.lyapunov_derivative(jnp.asarray([1.0, 0.0, PI / 2]), jnp.float32(0.5), Gains.paper())
    np.testing.assert_allclose(float(got), expected, rtol=1e-5)


def test_broadcasting_over_leading_axes():
    rng = np.random.default_rng(1)
    shape = (4, 5)
    e = rng.uniform(-2, 2, shape + (3,)).astype(np.float32)
    v_nv = rng.uniform(0, 1, shape).astype(np.float32)
    w_nv = rng.uniform(-1, 1, shape).astype(np.float32)
    k = rng.uniform(0.2, 3.0, (4,) + shape).astype(np.float32)
    # Gains both as scalars and as per-element (4, 5) arrays.
    scalar = Gains.paper()
    batched = gains_with(Gains.paper(), k1=k[0], k2=k[1], k3=k[2], k4=k[3])
    for g in (scalar, batched):
        v, w = control.control_law(jnp.asarray(e), jnp.asarray(v_nv), jnp.asarray(w_nv), g)
        lv = control.lyapunov(jnp.asarray(e), g)
        dv = control.lyapunov_derivative(jnp.asarray(e), jnp.asarray(v_nv), g)
        f = control.error_dynamics(jnp.asarray(e), v, w, jnp.asarray(v_nv), jnp.asarray(w_nv))
        assert v.shape == w.shape == lv.shape == dv.shape == shape
        assert f.shape == shape + (3,)
        kg = [np.broadcast_to(np.asarray(getattr(g, n), np.float64), shape) for n in ("k1", "k2", "k3", "k4")]
        for i in range(shape[0]):
            for j in range(shape[1]):
                ki = [x[i, j] for x in kg]
                ref_v, ref_w = np_control_law(e[i, j].astype(np.float64), v_nv[i, j], w_nv[i, j], *ki)
                np.testing.assert_allclose([v[i, j], w[i, j]], [ref_v, ref_w], rtol=2e-5, atol=2e-6)
                np.testing.assert_allclose(lv[i, j], np_lyapunov(e[i, j], ki[1]), rtol=2e-5, atol=2e-6)
                np.testing.assert_allclose(dv[i, j], np_eq7(e[i, j], v_nv[i, j], *ki), rtol=2e-5, atol=2e-6)
                np.testing.assert_allclose(
                    f[i, j],
                    np_error_dynamics(e[i, j], ref_v, ref_w, v_nv[i, j], w_nv[i, j]),
                    rtol=2e-5,
                    atol=5e-6,
                )


def test_error_dynamics_known_value():
    # e = (1, 2, pi/2), v = 0.5, w = 0.25, v_nv = 1, w_nv = 1:
    # e1' = 0.25*2 - 0.5 + cos(pi/2) = 0; e2' = -0.25*1 + 1 = 0.75; e3' = 0.75
    f = control.error_dynamics(jnp.asarray([1.0, 2.0, PI / 2]), 0.5, 0.25, 1.0, 1.0)
    np.testing.assert_allclose(np.asarray(f), [0.0, 0.75, 0.75], atol=1e-6)


# --------------------------------------------------------------------------------------------------
# Lyapunov, numerically over 1e5 random states.

N_STATES = 100_000


def _random_states(rng, n):
    e = np.stack([rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-PI, PI, n)], axis=1)
    v_nv = rng.uniform(0.0, 1.0, n)
    v_nv[: n // 50] = 0.0  # the boundary v_nv = 0 explicitly
    w_nv = rng.uniform(-2.0, 2.0, n)
    return e, v_nv, w_nv


def _random_gains(rng, n):
    # Log-uniform positive gains over three decades.
    k = np.exp(rng.uniform(np.log(0.05), np.log(50.0), (4, n)))
    return gains_with(Gains.paper(), k1=k[0], k2=k[1], k3=k[2], k4=k[3])


def _vdot_autodiff_jvp(e, v_nv, w_nv, gains):
    v, w = control.control_law(e, v_nv, w_nv, gains)
    f = control.error_dynamics(e, v, w, v_nv, w_nv)
    # lyapunov is elementwise over the batch, so one jvp gives every state's directional derivative.
    _, vdot = jax.jvp(lambda x: control.lyapunov(x, gains), (e,), (f,))
    return vdot, f, v, w


@pytest.mark.parametrize("which", ["random", "paper", "paper_dm", "paper_cm"])
def test_lyapunov_derivative_matches_autodiff_and_is_nonpositive(which):
    rng = np.random.default_rng({"random": 1, "paper": 2, "paper_dm": 3, "paper_cm": 4}[which])
    e, v_nv, w_nv = _random_states(rng, N_STATES)
    gains = _random_gains(rng, N_STATES) if which == "random" else PRESETS[which]()
    k1, k2, k3, k4 = (np.broadcast_to(k, (N_STATES,)) for k in np_gains(gains))

    ej, vj, wj = (jnp.asarray(x, jnp.float32) for x in (e, v_nv, w_nv))
    vdot, f, v, w = jax.jit(_vdot_autodiff_jvp)(ej, vj, wj, gains)
    eq7 = np.asarray(jax.jit(control.lyapunov_derivative)(ej, vj, gains), np.float64)
    vdot = np.asarray(vdot, np.float64)
    assert np.all(np.isfinite(vdot)) and np.all(np.isfinite(eq7))

    # The same states in float32 then float64, so the reference sees what the code saw.
    e32 = np.asarray(ej, np.float64)
    v32, w32 = np.asarray(vj, np.float64), np.asarray(wj, np.float64)
    ref = np_eq7(e32, v32, k1, k2, k3, k4)
    # Independent chain rule in numpy: grad V . f, grad V = (e1, e2, sin(e3)/k2).
    rv, rw = np_control_law(e32, v32, w32, k1, k2, k3, k4)
    rf = np_error_dynamics(e32, rv, rw, v32, w32)
    chain = e32[:, 0] * rf[:, 0] + e32[:, 1] * rf[:, 1] + np.sin(e32[:, 2]) / k2 * rf[:, 2]
    np.testing.assert_allclose(chain, ref, rtol=1e-9, atol=1e-9 * (1 + np.abs(rw).max()))

    # float32 tolerance scaled by the size of the terms that cancel in grad V . f (w e1 e2 etc.).
    scale = (
        np.abs(e32[:, 0]) * (np.abs(rw * e32[:, 1]) + np.abs(rv) + v32)
        + np.abs(e32[:, 1]) * (np.abs(rw * e32[:, 0]) + v32)
        + np.abs(np.sin(e32[:, 2])) / k2 * (np.abs(w32) + np.abs(rw))
    )
    tol = 2e-6 * scale + 1e-6
    assert np.all(np.abs(eq7 - ref) <= 1e-5 * np.abs(ref) + 1e-6), "lyapunov_derivative != Eq. 7"
    bad = np.abs(vdot - ref) > tol
    assert not bad.any(), (
        f"{bad.sum()} states: autodiff dV/dt != Eq. 7, worst {np.abs(vdot - ref)[bad].max()}"
    )
    bad = np.abs(vdot - eq7) > tol
    assert not bad.any(), f"{bad.sum()} states: autodiff dV/dt != lyapunov_derivative"
    assert np.all(vdot <= tol), f"dV/dt > 0 at {np.sum(vdot > tol)} states"
    assert np.all(eq7 <= 0.0)
    # Eq. 7 is strictly negative off the set e1 = 0, sin e3 = 0 when v_nv > 0.
    assert np.all(ref[(np.abs(e32[:, 0]) > 1e-3) & (v32 > 0)] < 0)


def test_lyapunov_derivative_in_float64_is_exact():
    # The identity dV/dt = Eq. 7 holds to rounding: check it tightly with x64 on.
    rng = np.random.default_rng(7)
    e, v_nv, w_nv = _random_states(rng, 20_000)
    with jax.enable_x64(True):
        gains = to_f64(_random_gains(rng, 20_000))
        ej, vj, wj = jnp.asarray(e), jnp.asarray(v_nv), jnp.asarray(w_nv)
        vdot, _, _, w = jax.jit(_vdot_autodiff_jvp)(ej, vj, wj, gains)
        eq7 = control.lyapunov_derivative(ej, vj, gains)
        assert vdot.dtype == jnp.float64
        k = np_gains(gains)
        ref = np_eq7(e, v_nv, *k)
        scale = 1.0 + np.abs(np.asarray(w)) * 9.0
        np.testing.assert_array_less(np.abs(np.asarray(vdot) - ref), 1e-11 * scale)
        np.testing.assert_allclose(np.asarray(eq7), ref, rtol=1e-12, atol=1e-12)


def test_lyapunov_gradient_by_grad_matches_closed_form():
    # grad V = (e1, e2, sin(e3) / k2), by jax.grad per state.
    rng = np.random.default_rng(3)
    e = np.stack([rng.uniform(-3, 3, 64), rng.uniform(-3, 3, 64), rng.uniform(-PI, PI, 64)], axis=1)
    g = Gains.paper()
    grads = jax.vmap(jax.grad(lambda x: control.lyapunov(x, g)))(jnp.asarray(e, jnp.float32))
    ref = np.stack([e[:, 0], e[:, 1], np.sin(e[:, 2]) / 0.3], axis=1)
    np.testing.assert_allclose(np.asarray(grads), ref, rtol=1e-5, atol=1e-5)


# --------------------------------------------------------------------------------------------------
# Closed-loop integration (RK4, float64).

N_TRAJ = 200
# [s] RK4's step: fine enough for the stiffest runs here (paper_dm, v_nv near 1 m/s, |e3| near pi: at
# 2.5 ms one run of 200 rose by 0.09 from integration error alone; at 1.25 ms and 0.625 ms none of 108
# seeds x gains x references did).
DT = 0.00125
N_STEPS = 4800  # 6 s


def _references(rng, n, time_varying):
    """Per-trajectory reference signals v_nv(t) >= 0, w_nv(t) as parameters of sinusoids."""
    if time_varying:
        mean = rng.uniform(0.0, 1.0, n)
        amp_v = mean * rng.uniform(0.0, 1.0, n)  # amp <= mean keeps v_nv >= 0
        amp_w = rng.uniform(0.0, 2.0, n)
        freq = rng.uniform(0.2, 3.0, (2, n))
        phase = rng.uniform(0, 2 * PI, (2, n))
        w0 = np.zeros(n)
    else:
        mean = rng.uniform(0.0, 1.0, n)
        amp_v = amp_w = np.zeros(n)
        freq = np.zeros((2, n))
        phase = np.zeros((2, n))
        w0 = rng.uniform(-2.0, 2.0, n)
    return dict(mean=mean, amp_v=amp_v, amp_w=amp_w, freq=freq, phase=phase, w0=w0)


def _field_references(rng, n, gains):
    """Reference signals from the velocity field and the DRC: the via pose travels at Vmax from 0-2 m past
    its start, toward a goal 1-8 m ahead, past a turning point 0.5-4 m ahead; v_nv is Eqs. 8-9 of those
    distances (``velocity.next_linear_velocity``) and, within 1 m of the turning point, the via pose
    turns on the DRC (w_nv = side v_nv / R_D, ``velocity.next_angular_velocity``)."""
    return dict(
        d_ci0=rng.uniform(0.0, 2.0, n),
        d_cg0=rng.uniform(1.0, 8.0, n),
        d_ct0=rng.uniform(0.5, 4.0, n),
        side=rng.choice([-1.0, 1.0], n),
        field=gains,
    )


def _ref_at(ref, t):
    if "field" in ref:
        g = ref["field"]
        travel = g.Vmax * t
        d_ct = jnp.abs(ref["d_ct0"] - travel)
        v_nv = next_linear_velocity(ref["d_ci0"] + travel, jnp.maximum(ref["d_cg0"] - travel, 0.0), d_ct, g)
        return v_nv, jnp.where(d_ct < 1.0, ref["side"] * v_nv / g.RD, 0.0)
    v_nv = ref["mean"] + ref["amp_v"] * jnp.sin(ref["freq"][0] * t + ref["phase"][0])
    w_nv = ref["w0"] + ref["amp_w"] * jnp.sin(ref["freq"][1] * t + ref["phase"][1])
    return v_nv, w_nv


def _make_rhs(gains, limits=None):
    """Closed-loop de/dt; with limits, the commanded speeds are clipped by robot.saturate (speeds only)."""

    def rhs(e, t, ref):
        v_nv, w_nv = _ref_at(ref, t)
        v, w = control.control_law(e, v_nv, w_nv, gains)
        clipped = jnp.zeros(v.shape, bool)
        if limits is not None:
            cfg, v_max = limits
            # v_prev = v_cmd makes the acceleration clip a no-op: only the speed limits act.
            vs, ws = saturate(v, w, v, w, v_max, cfg)
            clipped = (vs != v) | (ws != w)
            v, w = vs, ws
        return control.error_dynamics(e, v, w, v_nv, w_nv), clipped

    return rhs


def _rk4_lyapunov_trace(e0, ref, gains, limits=None, dt=DT, n_steps=N_STEPS, law_gains=None):
    """V at every step of an RK4 run, and whether saturation acted during each step. ``law_gains``: the
    law's gains where they differ from V's (a wrong law)."""
    rhs = _make_rhs(gains if law_gains is None else law_gains, limits)

    def step(carry, _):
        e, t = carry
        k1, c1 = rhs(e, t, ref)
        k2, c2 = rhs(e + 0.5 * dt * k1, t + 0.5 * dt, ref)
        k3, c3 = rhs(e + 0.5 * dt * k2, t + 0.5 * dt, ref)
        k4, c4 = rhs(e + dt * k3, t + dt, ref)
        e_next = e + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return (e_next, t + dt), (control.lyapunov(e_next, gains), c1 | c2 | c3 | c4)

    (e_end, _), (v_trace, clipped) = jax.lax.scan(step, (e0, jnp.float64(0.0)), None, length=n_steps)
    v0 = control.lyapunov(e0, gains)
    return jnp.concatenate([v0[None], v_trace], axis=0), clipped, e_end


def _initial_errors(rng, n):
    return np.stack([rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-PI, PI, n)], axis=1)


INTEGRATION_GAINS = {
    "paper": Gains.paper,
    "paper_dm": Gains.paper_dm,
    # Random moderate gains (paper_cm's k2 = 3000 is too stiff for explicit RK4 at this step).
    "random": lambda: gains_with(Gains.paper(), k1=0.7, k2=2.5, k3=0.3, k4=1.7),
}


@pytest.mark.parametrize("reference", ["constant", "time-varying", "field"])
@pytest.mark.parametrize("which", list(INTEGRATION_GAINS))
def test_closed_loop_lyapunov_never_increases(which, reference):
    # Reference velocities drawn independently (constant or sinusoids), or those of the velocity field
    # and the DRC along a nominal path (Eqs. 8-9).
    kind = ["constant", "time-varying", "field"].index(reference)
    rng = np.random.default_rng(10 + 3 * list(INTEGRATION_GAINS).index(which) + kind)
    e0 = _initial_errors(rng, N_TRAJ)
    with jax.enable_x64(True):
        gains = to_f64(INTEGRATION_GAINS[which]())
        if reference == "field":
            ref = _field_references(rng, N_TRAJ, gains)
        else:
            ref = _references(rng, N_TRAJ, reference == "time-varying")
        ref64 = jax.tree.map(jnp.asarray, ref)
        v_trace, _, _ = _rk4_trace_jit(jnp.asarray(e0), ref64, gains)
        v_trace = np.asarray(v_trace)
    assert v_trace.shape == (N_STEPS + 1, N_TRAJ)
    assert np.all(np.isfinite(v_trace))
    np.testing.assert_allclose(v_trace[0], np_lyapunov(e0, float(gains.k2)), rtol=1e-12)
    increments = np.diff(v_trace, axis=0)
    tol = 1e-10 * (1.0 + v_trace[:-1])
    assert np.all(increments <= tol), (
        f"V increased by up to {increments.max():.3e} (tolerance {tol.max():.1e})"
    )
    # And it does decrease: every trajectory with v_nv > 0 or e1 != 0 ends lower than it started.
    assert np.all(v_trace[-1] < v_trace[0])


def test_closed_loop_integration_can_detect_a_wrong_law():
    # The check above is not vacuous: the k2 term of the law negated, V keeping the true k2 (positive
    # definite), adds 2 v_nv e2 sin e3 to V', and V rises wherever that outweighs Eq. 7.
    rng = np.random.default_rng(99)
    e0 = _initial_errors(rng, 50)
    ref = _references(rng, 50, False)
    ref["mean"] = rng.uniform(0.5, 1.0, 50)
    with jax.enable_x64(True):
        gains = to_f64(Gains.paper())
        bad = gains._replace(k2=-gains.k2)

        def bad_law_trace(e0_, ref_):
            v_trace, _, _ = _rk4_lyapunov_trace(e0_, ref_, gains, n_steps=400, law_gains=bad)
            return v_trace

        v_trace = np.asarray(jax.jit(bad_law_trace)(jnp.asarray(e0), jax.tree.map(jnp.asarray, ref)))
        good = np.asarray(_rk4_trace_jit(jnp.asarray(e0), jax.tree.map(jnp.asarray, ref), gains)[0])
    rises = np.diff(v_trace, axis=0) > 1e-6
    assert rises.any(axis=0).sum() >= 10  # V rises on many of the 50 runs
    assert np.all(np.diff(good, axis=0) <= 1e-10 * (1.0 + good[:-1]))  # the true law, same runs: never


# --------------------------------------------------------------------------------------------------
# Saturation (docs/method-notes.md, table row 6): the Lyapunov result is for the unsaturated law;
# report what limits do.


def _accel_limited_trace(e0, ref, gains, cfg, v_max, substeps=20):
    """20 Hz zero-order hold with robot.saturate (speed and acceleration limits), RK4 inside a period."""
    h = cfg.robot.dt / substeps

    def period(carry, _):
        e, t, v_prev, w_prev = carry
        v_nv, w_nv = _ref_at(ref, t)
        v_cmd, w_cmd = control.control_law(e, v_nv, w_nv, gains)
        v, w = saturate(v_cmd, w_cmd, v_prev, w_prev, v_max, cfg)

        def sub(c, _):
            x, s = c
            f = lambda y, tt: control.error_dynamics(y, v, w, *_ref_at(ref, tt))  # noqa: E731
            k1 = f(x, s)
            k2 = f(x + 0.5 * h * k1, s + 0.5 * h)
            k3 = f(x + 0.5 * h * k2, s + 0.5 * h)
            k4 = f(x + h * k3, s + h)
            return (x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), s + h), None

        (e_next, t_next), _ = jax.lax.scan(sub, (e, t), None, length=substeps)
        return (e_next, t_next, v, w), control.lyapunov(e_next, gains)

    zeros = jnp.zeros(e0.shape[0])
    steps = int(round(6.0 / cfg.robot.dt))
    _, v_trace = jax.lax.scan(period, (e0, jnp.float64(0.0), zeros, zeros), None, length=steps)
    return jnp.concatenate([control.lyapunov(e0, gains)[None], v_trace], axis=0)


_rk4_trace_jit = jax.jit(_rk4_lyapunov_trace, static_argnames=("limits", "dt", "n_steps"))
_accel_trace_jit = jax.jit(_accel_limited_trace, static_argnums=(3, 4, 5))


@pytest.mark.parametrize("which", ["paper", "paper_dm"])
def test_saturation_report(which):
    cfg = SimConfig()  # |w| <= 1.5 rad/s, v >= 0, 0.5 m/s^2, 3 rad/s^2, 20 Hz
    v_max = 0.33  # [m/s]
    rng = np.random.default_rng(2024)
    n = N_TRAJ
    e0 = _initial_errors(rng, n)
    ref = _references(rng, n, False)
    ref["mean"] = rng.uniform(0.0, v_max, n)  # references the robot can follow
    ref["w0"] = rng.uniform(-1.0, 1.0, n)
    with jax.enable_x64(True):
        gains = to_f64(PRESETS[which]())
        ref64 = jax.tree.map(jnp.asarray, ref)
        e0j = jnp.asarray(e0)
        free, _, _ = _rk4_trace_jit(e0j, ref64, gains)
        sat, clipped, _ = _rk4_trace_jit(e0j, ref64, gains, limits=(cfg, v_max))
        acc = _accel_trace_jit(e0j, ref64, gains, cfg, v_max)
        # The same 20 Hz zero-order hold with limits too wide to act: what sampling alone does.
        wide = SimConfig.create(w_max=1e9, a_max=1e9, alpha_max=1e9, v_min=-1e9)
        zoh = _accel_trace_jit(e0j, ref64, gains, wide, 1e9)
        free, sat, clipped, acc, zoh = (np.asarray(x) for x in (free, sat, clipped, acc, zoh))

    def rises(trace):
        return np.diff(trace, axis=0) > 1e-9 * (1.0 + trace[:-1])

    inc_sat = rises(sat)
    frac = {
        name: rises(tr).any(axis=0).mean()
        for name, tr in [("free", free), ("sat", sat), ("acc", acc), ("zoh", zoh)]
    }
    print(
        f"\n[saturation, {which} gains, {n} initial errors, 6 s] share of trajectories in which V rises: "
        f"continuous unsaturated {frac['free']:.1%}; "
        f"continuous with speed limits (0 <= v <= 0.33, |w| <= 1.5) "
        f"{frac['sat']:.1%} (steepest rise dV/dt {np.diff(sat, axis=0).max() / DT:.3g} /s); "
        f"20 Hz hold without limits {frac['zoh']:.1%}; 20 Hz hold with speed and acceleration limits "
        f"{frac['acc']:.1%} (largest rise over one period {np.diff(acc, axis=0).max():.3g})."
    )
    frac_free, frac_sat = frac["free"], frac["sat"]
    # The unsaturated law never increases V; the saturated one does for some of the same initial errors.
    assert frac_free == 0.0
    assert frac_sat > 0.0
    # V can only rise while a limit is acting (otherwise Eq. 7 applies and V' <= 0).
    assert not np.any(inc_sat & ~clipped), "V rose during a step in which no limit was active"


def test_saturation_makes_lyapunov_rise_hand_case():
    # Via pose 2 m behind, heading the other way, moving at 0.2 m/s: e = (-2, 0, pi), w_nv = 0.
    # Eq. 4 asks v = -2 - 0.2 < 0, and w = 0. With v >= 0 the robot stands: v = 0, w = 0, and
    # dV/dt = e1 (v_nv cos e3 - v) + e2 v_nv sin e3 + sin e3 (w_nv - w) / k2 = (-2)(-0.2) = +0.4.
    cfg = SimConfig()
    e = jnp.asarray([-2.0, 0.0, PI])
    g = Gains.paper()
    v_cmd, w_cmd = control.control_law(e, jnp.float32(0.2), jnp.float32(0.0), g)
    np.testing.assert_allclose([float(v_cmd), float(w_cmd)], [-2.2, 0.0], atol=1e-6)
    v, w = saturate(v_cmd, w_cmd, v_cmd, w_cmd, jnp.float32(0.33), cfg)
    f = control.error_dynamics(e, v, w, jnp.float32(0.2), jnp.float32(0.0))
    _, vdot = jax.jvp(lambda x: control.lyapunov(x, g), (e,), (f,))
    np.testing.assert_allclose(float(vdot), 0.4, atol=1e-6)
    # Unsaturated, Eq. 7: -k1 e1^2 - 0 = -4.
    np.testing.assert_allclose(float(control.lyapunov_derivative(e, jnp.float32(0.2), g)), -4.0, atol=1e-5)


# --------------------------------------------------------------------------------------------------
# Gradients.

GRAD_POINTS = [
    pytest.param((0.3, -0.7, 0.9), 0.4, -0.3, id="generic-left"),
    pytest.param((-1.2, 0.5, -2.1), 0.9, 1.1, id="generic-right"),
    pytest.param((2.0, 1.5, 0.2), 0.05, 0.0, id="slow"),
]


@pytest.mark.parametrize(("e", "v_nv", "w_nv"), GRAD_POINTS)
def test_check_grads_control_law_and_lyapunov(e, v_nv, w_nv):
    with jax.enable_x64(True):
        gains = to_f64(Gains.paper_dm())
        args = (jnp.asarray(e, jnp.float64), jnp.float64(v_nv), jnp.float64(w_nv), gains)
        law = jax.jit(lambda *a: jnp.stack(control.control_law(*a)))
        check_grads(law, args, order=1, modes=("fwd", "rev"))
        check_grads(jax.jit(control.lyapunov), (args[0], gains), order=1, modes=("fwd", "rev"))
        check_grads(
            jax.jit(control.lyapunov_derivative), (args[0], args[1], gains), order=1, modes=("fwd", "rev")
        )
        check_grads(
            jax.jit(control.tracking_error),
            (jnp.asarray([0.1, 0.2, 0.3]), jnp.asarray([1.0, -1.0, 1.3])),
            order=1,
            modes=("fwd", "rev"),
        )


def test_control_law_gradient_known_values():
    # At e = 0 with v_nv = 0.5: dv/de = (k1, 0, 0) and dw/de = (0, k2 v_nv, v_nv (k3 + k4)).
    g = Gains.paper()
    e = jnp.asarray([0.0, 0.0, 0.0])
    law = lambda x: jnp.stack(control.control_law(x, jnp.float32(0.5), jnp.float32(0.0), g))  # noqa: E731
    jac = jax.jit(jax.jacfwd(law))(e)
    np.testing.assert_allclose(np.asarray(jac[0]), [1.0, 0.0, -0.0], atol=1e-6)
    # dw/de3 at e3 = 0: v_nv (k3 + k4) (the |e3| kink multiplies sin e3 = 0, so it does not show).
    np.testing.assert_allclose(np.asarray(jac[1]), [0.0, 0.3 * 0.5, 0.5 * (0.1 + 0.4)], rtol=1e-6, atol=1e-7)
