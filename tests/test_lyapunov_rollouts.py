"""The Lyapunov function along real rollouts (``turnpoint_jax.lyapunov``, docs/lyapunov.md).

The zero-order-hold bound is checked against the motion itself, integrated finely in plain numpy; the
split of each step's change of V, and the causes of rises, on steps built by hand (the law's command,
a wrong law, each margin and limit, a re-planned via pose); and over recorded rollouts of the shipped
suites and 200 generated worlds (30 s each) with the default and the paper settings: no step on which the law's
own command was applied raises V by more than the bound.
"""

import numpy as np
import pytest

import turnpoint_jax as tp
from turnpoint_jax import lyapunov as lyap
from turnpoint_jax import plotting
from turnpoint_jax.gains_io import load_gains
from turnpoint_jax.suites import resolve_suite
from turnpoint_jax.types import MODE_STRAIGHT, MODE_TURNING, StepRecord

DT = 0.05


def _v_world(p_robot, th_robot, p_via, th_via, k2):
    """Eq. 6 from world-frame positions and headings (not through the tracking error)."""
    d = p_via - p_robot
    return 0.5 * np.sum(d**2, axis=-1) + (1.0 - np.cos(th_via - th_robot)) / k2


def _law(e, v_nv, w_nv, k1, k2, k3, k4, k2_sign=1.0):
    """Eq. 4 in numpy; ``k2_sign`` -1 negates the k2 term of the law only (a wrong law)."""
    e1, e2, e3 = e[..., 0], e[..., 1], e[..., 2]
    v = k1 * e1 + v_nv * np.cos(e3)
    w = w_nv + k2_sign * k2 * v_nv * e2 + v_nv * (k3 * np.exp(np.abs(e3)) + k4) * np.sin(e3)
    return v, w


def _random_steps(rng, n):
    pose = np.stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.uniform(-np.pi, np.pi, n)], -1)
    via = pose + np.stack([rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-np.pi, np.pi, n)], -1)
    v, w = rng.uniform(-1.5, 1.5, n), rng.uniform(-3, 3, n)
    v_nv, w_nv = rng.uniform(0, 1.5, n), rng.uniform(-3, 3, n)
    return pose, via, v, w, v_nv, w_nv


def test_hold_bound_holds_along_the_exact_motion():
    # Any command and any reference: over the period, |d^2 V / dt^2| <= M, and so Taylor's bound on the
    # change of V, checked on 400 substeps of the exact motion in world coordinates.
    rng = np.random.default_rng(0)
    n, k2 = 4000, 2.5
    pose, via, v, w, v_nv, w_nv = _random_steps(rng, n)
    t = np.linspace(0.0, DT, 401)[:, None]
    p = lyap.unicycle(np.broadcast_to(pose, (401, n, 3)), v, w, t)
    q = lyap.unicycle(np.broadcast_to(via, (401, n, 3)), v_nv, w_nv, t)
    g = _v_world(p[..., :2], p[..., 2], q[..., :2], q[..., 2], k2)  # (401, n)
    h = DT / 400
    second = (g[2:] - 2 * g[1:-1] + g[:-2]) / h**2
    first = (g[1] - g[0]) / h - 0.5 * h * second[0]  # dV/dt at t = 0, to O(h^2)
    e = lyap.error(pose, via)
    m = lyap.hold_bound(e, v, w, v_nv, w_nv, k2, DT)
    assert np.all(np.abs(second) <= m * (1 + 1e-6) + 1e-6)
    taylor = g[0] + DT * first + 0.5 * m * DT**2
    assert np.all(g[-1] <= taylor + 1e-7)
    # The bound is not vacuous: somewhere |V''| comes within 20% of it.
    assert np.max(np.abs(second).max(axis=0) / m) > 0.8


def test_law_rate_along_the_motion_is_eq7():
    # With the law's command applied, dV/dt at the period's start (from the motion) is Eq. 7.
    rng = np.random.default_rng(1)
    n = 2000
    pose, via, _, _, v_nv, w_nv = _random_steps(rng, n)
    gains = load_gains("default")
    k = [float(getattr(gains, f)) for f in ("k1", "k2", "k3", "k4")]
    e = lyap.error(pose, via)
    v, w = _law(e, v_nv, w_nv, *k)
    h = 1e-5
    g = [
        _v_world(p[..., :2], p[..., 2], q[..., :2], q[..., 2], k[1])
        for p, q in ((lyap.unicycle(pose, v, w, s), lyap.unicycle(via, v_nv, w_nv, s)) for s in (-h, h))
    ]
    rate = (g[1] - g[0]) / (2 * h)
    eq7 = lyap.eq7(e, v_nv, gains)
    np.testing.assert_allclose(rate, eq7, rtol=1e-5, atol=1e-5)
    assert np.all(eq7 <= 0.0)


def _record(pose, via, v, w, v_nv, w_nv, v_law, w_law, v_cmd, w_cmd, mode, done=None):
    """A StepRecord (T, ...) built by hand."""
    T = len(pose)
    f = lambda x: np.asarray(x, np.float64)  # noqa: E731
    return StepRecord(
        pose=f(pose),
        v=f(v),
        w=f(w),
        v_nv=f(v_nv),
        w_nv=f(w_nv),
        v_law=f(v_law),
        w_law=f(w_law),
        v_cmd=f(v_cmd),
        w_cmd=f(w_cmd),
        mode=np.asarray(mode, np.int32),
        turning_point=np.zeros((T, 2)),
        via=f(via),
        lyapunov=np.zeros(T),
        done=np.zeros(T, bool) if done is None else np.asarray(done, bool),
    )


CFG = tp.SimConfig()


def _one_step(
    *, k2_sign=1.0, via_jump=0.0, mode_next=MODE_TURNING, w_change=None, v_change=None, limit=None, e=None
):
    """Two records: a step from a pose with error ``e`` toward a via pose moving on an arc, then the next
    record at the exact motion's end, the via pose carried on (or moved by ``via_jump`` metres)."""
    gains = load_gains("default")
    k = [float(getattr(gains, f)) for f in ("k1", "k2", "k3", "k4")]
    pose = np.array([1.0, 2.0, 0.3])
    e = np.array([0.05, 0.05, 0.2]) if e is None else np.asarray(e)
    c, s = np.cos(pose[2]), np.sin(pose[2])
    via = np.array([pose[0] + c * e[0] - s * e[1], pose[1] + s * e[0] + c * e[1], pose[2] + e[2]])
    v_nv, w_nv = 0.3, 0.5
    v_law, w_law = _law(e, v_nv, w_nv, *k, k2_sign=k2_sign)
    w_cmd = w_law if w_change is None else w_change
    v_cmd = v_law if v_change is None else v_change
    v, w = (v_cmd, w_cmd) if limit is None else limit
    pose1 = lyap.unicycle(pose, v, w, DT)
    via1 = lyap.unicycle(via, v_nv, w_nv, DT) + np.array([via_jump, 0.0, 0.0])
    rec = _record(
        [pose, pose1],
        [via, via1],
        [v, 0.0],
        [w, 0.0],
        [v_nv, v_nv],
        [w_nv, w_nv],
        [v_law, 0.0],
        [w_law, 0.0],
        [v_cmd, 0.0],
        [w_cmd, 0.0],
        [MODE_TURNING, mode_next],
    )
    return lyap.analyse(rec, gains, CFG), e, (v_nv, w_nv), gains


def test_the_law_step_falls_and_splits_into_motion_only():
    steps, e, (v_nv, _), gains = _one_step()
    assert bool(steps.law[0])
    assert int(steps.cause[0]) == lyap.NO_RISE
    assert steps.dv_motion[0] < 0 and abs(steps.dv_replan[0]) < 1e-12
    # Taylor's theorem both ways: dt times Eq. 7, give or take M dt^2 / 2 (bound = dt Eq. 7 + M dt^2 / 2).
    first = DT * float(lyap.eq7(e, v_nv, gains))
    assert 2 * first - steps.bound[0] <= steps.dv_motion[0] <= steps.bound[0]
    assert steps.bound[0] < 0.0  # the bound alone proves that V falls on this step
    np.testing.assert_allclose(steps.v[0], lyap.value(e, float(gains.k2)), rtol=1e-12)


def test_a_wrong_law_is_caught_by_the_bound():
    # The k2 term negated in the law only (V keeps the true k2): V' gains 2 v_nv e2 sin e3 > 0, and V
    # rises beyond the bound.
    steps, *_ = _one_step(k2_sign=-1.0, e=[0.05, 0.4, 0.6])
    assert int(_one_step(e=[0.05, 0.4, 0.6])[0].cause[0]) == lyap.NO_RISE  # the true law there: no rise
    assert bool(steps.law[0]) and steps.dv_motion[0] > steps.bound[0] > 0
    assert lyap.CAUSES[int(steps.cause[0])] == "law"


@pytest.mark.parametrize(
    ("kwargs", "cause"),
    [
        ({"via_jump": 1.0}, "re-planning"),
        ({"via_jump": 1.0, "mode_next": MODE_STRAIGHT}, "mode switch"),
        ({"w_change": -1.5}, "turn_hold"),
        ({"v_change": -0.2}, "brake"),
        ({"limit": (-0.2, 1.5)}, "limits"),
        # e1 and e3 near 0, e2 not: Eq. 7 is about 0, and the held command lets V rise a little.
        ({"e": [-0.006, 0.27, 0.0]}, "discretisation"),
    ],
)
def test_each_rise_gets_its_cause(kwargs, cause):
    steps, *_ = _one_step(**kwargs)
    assert steps.dv[0] > 2e-6, "the hand-built step must raise V"
    assert lyap.CAUSES[int(steps.cause[0])] == cause
    if cause in ("turn_hold", "brake", "limits"):
        assert not bool(steps.law[0])
    if cause == "discretisation":
        assert bool(steps.law[0]) and 0.0 < steps.dv_motion[0] <= steps.bound[0]


def test_the_figure_marks_each_rise_by_its_cause():
    steps, *_ = _one_step(via_jump=1.0)
    fig = plotting.lyapunov_figure(steps, DT, "hand-built")
    top, bottom = fig.axes[:2]
    assert [line.get_label() for line in top.lines if line.get_marker() == "o"] == ["re-planning"]
    assert [line.get_label() for line in bottom.lines[:2]] == ["the motion", "the re-planning"]
    with pytest.raises(ValueError, match="one rollout"):
        batch = steps._replace(v=np.stack([steps.v, steps.v]))
        plotting.lyapunov_figure(batch, DT)


def test_the_check_refuses_pose_noise():
    rec = _record(*([[np.zeros(3)] * 2] * 2), *([[0.0, 0.0]] * 8), [0, 0])
    noisy = tp.SimConfig.create(pose_noise_xy=0.01)
    with pytest.raises(ValueError, match="pose noise"):
        lyap.analyse(rec, load_gains("default"), noisy)


# ---------------------------------------------------------------------------------------------
# Recorded rollouts: the shipped suites and 200 generated worlds, default and paper settings.


def _suite_specs():
    specs = []
    for name in ("paper", "gaps", "rooms", "utrap"):
        specs += list(resolve_suite(f"builtin:{name}").specs)
    # 6 x 6 m rooms, so that most are reached within the 30 s horizon at 0.33 m/s.
    return specs + list(resolve_suite("random:200:seed=5,room_width=6,room_height=6").specs)


@pytest.fixture(scope="module")
def specs():
    return _suite_specs()


@pytest.mark.parametrize(("gains_name", "settings"), [("default", "default"), ("paper-dm", "paper")])
def test_recorded_rollouts_never_raise_v_by_the_law(specs, gains_name, settings):
    gains = load_gains(gains_name)
    cfg = tp.SimConfig.create(record=True, max_time=30.0).with_settings(settings)
    results, records = tp.simulate(tp.pack_worlds(specs), gains, cfg)
    rec = jax_to_numpy(records)
    steps = lyap.analyse(rec, gains, cfg)
    counts = lyap.summary(steps)
    # The robot moved with the applied command (exact unicycle motion): the decomposition's premise.
    ran = steps.counted
    moved = lyap.unicycle(rec.pose[:, :-1], rec.v[:, :-1], rec.w[:, :-1], cfg.robot.dt)
    gap = np.abs(moved[..., :2] - rec.pose[:, 1:, :2])[ran]
    assert gap.max() < 1e-4
    # The recorded V (float32, at the step's start) is Eq. 6 of the recorded poses.
    np.testing.assert_allclose(rec.lyapunov[:, :-1][ran], steps.v[ran], rtol=1e-4, atol=1e-4)
    # The claim: no step on which the law's own command was applied raises V beyond the bound.
    assert counts["rises"]["law"] == 0
    law = ran & steps.law
    assert law.sum() >= 50, "too few steps of the unsaturated law to say anything"
    assert np.all(steps.dv_motion[law] <= steps.bound[law] + lyap.ATOL + lyap.RTOL * steps.v[law])
    # Each cause is what it says.
    cause = steps.cause
    for name, held in (
        ("re-planning", steps.dv_replan > steps.dv_motion),
        ("mode switch", steps.dv_replan > steps.dv_motion),
        ("turn_hold", np.abs(rec.w_cmd - rec.w_law)[:, :-1] > 1e-6),
        ("brake", (rec.v_law - rec.v_cmd)[:, :-1] > 1e-6),
        ("limits", np.hypot(rec.v - rec.v_cmd, rec.w - rec.w_cmd)[:, :-1] > 1e-6),
    ):
        mask = cause == lyap.CAUSES.index(name)
        assert np.all(held[mask]), name
    mode = rec.mode
    switch = cause == lyap.MODE_SWITCH
    assert np.all(mode[:, 1:][switch] != mode[:, :-1][switch])
    # Most steps do not raise V, and the rises are mostly re-planning.
    assert counts["not_rising"] >= 0.8 * counts["steps"]
    replanned = counts["rises"]["re-planning"] + counts["rises"]["mode switch"]
    assert replanned >= 0.5 * (counts["steps"] - counts["not_rising"])
    assert counts["steps"] == int(ran.sum()) and float(np.mean(results.reached)) > 0.6


def jax_to_numpy(records):
    return StepRecord(*(np.asarray(x, np.float64) for x in records))
