"""The tuner's study and bookkeeping modules against values worked out by hand (issue 24, part 3):
``optimise.bias`` (finite differences, zeroth-order estimates and the pathwise summary, on objectives
whose gradients are known), ``optimise.compare`` (the held-out table) and ``optimise.data`` (world sets,
one robot setting, held-out folders), and how ``optimise.objective`` cuts a horizon into chunks.

No rollout runs here: ``optimise.bias``'s rollouts are replaced by analytic objectives, so what is tested
is the arithmetic around them (the rollouts' own gradients are ``tests/test_tuner_gradient.py``'s).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import runpy
import sys

import jax
import numpy as np
import pytest

from optimise import bias, objective
from optimise import compare as compare_mod
from optimise.data import SettingError, export_subset, load_set, load_sets, pack_host, take
from optimise.params import make_space
from turnpoint_jax.robots import load_robot
from turnpoint_jax.types import Gains
from turnpoint_jax.world import load_world

from scenes import room

D = 10  # tuned gains without R_D (k1..k4, Ki..Kdc)

# ---------------------------------------------------------------------------------------------
# optimise.bias: the helpers.


@pytest.mark.parametrize(
    ("a", "b", "expected"),
    [
        ([1.0, 0.0], [0.0, 2.0], 0.0),
        ([1.0, 2.0], [2.0, 4.0], 1.0),
        ([1.0, 2.0], [-3.0, -6.0], -1.0),
        ([3.0, 4.0], [4.0, 3.0], 24.0 / 25.0),
    ],
    ids=["orthogonal", "parallel", "opposite", "3-4-5"],
)
def test_cosine_of_hand_picked_vectors(a, b, expected):
    assert bias.cosine(np.asarray(a), np.asarray(b)) == pytest.approx(expected, abs=1e-12)


def test_cosine_with_a_zero_vector_is_nan():
    assert math.isnan(bias.cosine(np.zeros(3), np.ones(3)))


def _quadratic(q: np.ndarray, b: np.ndarray):
    """f(x) = x^T Q x / 2 + b.x on rows (P, D) -> (P,): gradient Q x + b (Q symmetric)."""
    return lambda rows: 0.5 * np.einsum("pi,ij,pj->p", rows, q, rows) + rows @ b


def test_central_differences_are_exact_on_a_quadratic_and_take_one_call():
    rng = np.random.default_rng(3)
    m = rng.normal(size=(4, 4))
    q, b, x = m + m.T, rng.normal(size=4), rng.normal(size=4)
    calls = []
    f = _quadratic(q, b)

    def counted(rows):
        calls.append(rows.shape)
        return f(rows)

    # (f(x + h e_i) - f(x - h e_i)) / 2h has no error term for a quadratic, whatever h.
    np.testing.assert_allclose(bias.central_differences(counted, x, 0.3), q @ x + b, rtol=1e-10, atol=1e-10)
    assert calls == [(8, 4)]  # all 2 D points in one call


@pytest.mark.parametrize(
    ("n", "size", "calls"), [(7, 3, 3), (6, 3, 2), (2, 5, 1)], ids=["pad", "even", "short"]
)
def test_in_chunks_calls_one_shape_and_keeps_the_rows_order(n, size, calls):
    rows = np.arange(n * 2, dtype=np.float64).reshape(n, 2)
    shapes = []

    def f(chunk):
        shapes.append(chunk.shape)
        return chunk[:, 0] * 10.0 + chunk[:, 1]

    out = bias.in_chunks(f, rows, size)
    assert shapes == [(size, 2)] * calls  # padded with copies of the last row, never a smaller call
    np.testing.assert_array_equal(out, rows[:, 0] * 10.0 + rows[:, 1])


@pytest.mark.parametrize(
    ("total", "chunk", "expected"),
    [(320, 50, (7, 46)), (300, 50, (6, 50)), (600, 7, (86, 7)), (40, 50, (1, 40)), (1, 50, (1, 1))],
)
def test_the_horizon_is_cut_into_equal_chunks_past_it_by_less_than_one_step_each(total, chunk, expected):
    count, size = objective.chunks(total, chunk)
    assert (count, size) == expected  # by hand: ceil(total / chunk) chunks of ceil(total / count) steps
    assert size <= chunk and 0 <= count * size - total < count


@pytest.mark.parametrize(
    ("text", "expected"), [("1", (1.0, math.inf)), ("0.99,10", (0.99, 10.0))], ids=["decay-only", "clip"]
)
def test_damping_arguments(text, expected):
    assert bias._damping(text) == expected


# ---------------------------------------------------------------------------------------------
# optimise.bias: the references and the pathwise summary on analytic objectives.

TARGET = np.linspace(-1.0, 1.0, D)  # minimum of the fake surrogate
HARD_SLOPE = np.arange(1.0, D + 1.0)  # gradient of the fake hard objective [s per raw unit]


def _fake_rollouts(monkeypatch, worlds_seen: list | None = None):
    """Replace bias's rollouts: surrogate 1.5 |raw - TARGET|^2 per candidate (gradient 3 (raw - TARGET)),
    hard time 20 + HARD_SLOPE . raw, and per-world gradients 3 (row - TARGET) + world offset (world 1
    with a NaN gradient)."""

    def population_losses(raw_p, worlds, base, **static):
        if worlds_seen is not None:
            worlds_seen.append(int(worlds.start.shape[0]))
        r = np.asarray(raw_p, np.float64)
        return 1.5 * np.sum((r - TARGET) ** 2, axis=1)

    def hard_mean_times(raw_p, worlds, base, space, cfg):
        return 20.0 + np.asarray(raw_p, np.float64) @ HARD_SLOPE

    def world_gradients(raw_b, worlds, base, damping, **static):
        r = np.asarray(raw_b, np.float64)
        offsets = np.zeros_like(r)
        offsets[:, 0] = np.arange(r.shape[0])  # world i leans by i along k1
        grads = 3.0 * (r - TARGET) + offsets
        grads[1] = np.nan
        return np.full(r.shape[0], 7.0), grads

    monkeypatch.setattr(bias, "population_losses", population_losses)
    monkeypatch.setattr(bias, "hard_mean_times", hard_mean_times)
    monkeypatch.setattr(bias, "world_gradients", world_gradients)


class _Batch:
    """A stand-in batch of ``b`` worlds: the fakes and the code around them read only its size."""

    def __init__(self, b: int):
        self.start = np.zeros((b, 3))


def test_references_recover_known_gradients(monkeypatch):
    """Central differences of a quadratic and of a linear function are exact; the antithetic zeroth-order
    estimate of both is unbiased, so with 4000 pairs it lies within 4 of its own standard errors of the
    true gradient; the rollouts each reference costs are 2 D b and 2 K b."""
    _fake_rollouts(monkeypatch)
    raw = np.linspace(0.5, -0.5, D)
    b, pairs = 3, 4000
    refs = bias.references(
        _Batch(b), None, raw, make_space(), None, None, steps=(0.01, 0.1), hard_steps=(0.3,), zo_samples=pairs
    )
    surrogate_grad = 3.0 * (raw - TARGET)
    for h in (0.01, 0.1):
        # Exact but for the candidates' rounding to float32 (about 6e-8 over 2 h).
        np.testing.assert_allclose(refs[f"fd_surrogate_h={h}"], surrogate_grad, rtol=1e-4, atol=1e-5)
        assert refs["rollouts"][f"fd_surrogate_h={h}"] == 2 * D * b
    np.testing.assert_allclose(refs["fd_hard_h=0.3"], HARD_SLOPE, rtol=1e-5)
    for name, true in (("surrogate", surrogate_grad), ("hard", HARD_SLOPE)):
        est = np.asarray(refs[f"zeroth_order_{name}"])
        se = np.asarray(refs[f"zeroth_order_{name}_stderr"])
        assert np.all(np.abs(est - true) <= 4.0 * se), (name, est, true, se)
        # Each pair's term is (g.z) z_i (the antithetic difference of a quadratic or linear function is
        # exactly linear), of variance E[(g.z)^2 z_i^2] - g_i^2 = |g|^2 + g_i^2 for a unit Gaussian z.
        expected_se = np.sqrt(np.sum(true**2) + true**2) / math.sqrt(pairs)
        np.testing.assert_allclose(se, expected_se, rtol=0.1, err_msg=name)
        assert refs["rollouts"][f"zeroth_order_{name}"] == 2 * pairs * b
    assert refs["sigma"] == 0.1


def test_pathwise_drops_non_finite_worlds_and_smooths_about_the_point(monkeypatch):
    """Five worlds at the same point: gradients 3 (raw - TARGET) + (i, 0, ..., 0), world 1 NaN. By hand:
    the finite ones are worlds 0, 2, 3, 4 and their mean leans by (0 + 2 + 3 + 4) / 4 = 2.25 along k1;
    the per-world cut at 3 x the median norm touches none of them here."""
    _fake_rollouts(monkeypatch)
    raw = np.zeros(D)
    out = bias.pathwise(_Batch(5), None, raw, make_space(), None, None, damping=(1.0, 10.0), samples=2)
    base = 3.0 * (raw - TARGET)
    expected = base.copy()
    expected[0] += 2.25
    np.testing.assert_allclose(out["autodiff"], expected, rtol=1e-12)
    np.testing.assert_allclose(out["autodiff_clipped"], expected, rtol=1e-12)  # norms 6.1-8.8: none cut
    norms = [np.linalg.norm(base + np.eye(D)[0] * i) for i in (0, 2, 3, 4)]
    assert out["norms"]["non_finite_worlds"] == 1
    assert out["norms"]["max"] == pytest.approx(max(norms))
    assert out["damping"] == [1.0, 10.0] and out["rollouts"] == 5 * 3 and out["surrogate_mean_s"] == 7.0
    # Smoothing perturbs each world by N(0, 0.1^2); the fake's gradient is linear, so the smoothed mean is
    # the plain one plus 3 x the mean perturbation: within 4 standard errors (3 x 0.1 / sqrt(2 x 4)).
    np.testing.assert_allclose(out["smoothed"], expected, atol=4 * 3 * 0.1 / math.sqrt(8))


def test_pathwise_clipping_cuts_a_world_to_three_medians(monkeypatch):
    """Per-world gradients with norms 1, 1, 1 and 30 (plus one NaN world): the cut at 3 x the median
    (1) brings the last to norm 3, so the clipped mean is (1 + 1 + 1 + 3) / 4 = 1.5 along its axis."""
    rows = np.zeros((5, D))
    rows[[0, 2, 3], 0] = 1.0
    rows[4, 0] = 30.0
    rows[1] = np.nan
    monkeypatch.setattr(bias, "world_gradients", lambda raw_b, *a, **k: (np.zeros(5), rows))
    out = bias.pathwise(_Batch(5), None, np.zeros(D), make_space(), None, None, samples=1)
    assert out["autodiff"][0] == pytest.approx((1 + 1 + 1 + 30) / 4)
    assert out["autodiff_clipped"][0] == pytest.approx(1.5)
    assert out["norms"]["max_over_median"] == pytest.approx(30.0)


def test_compare_and_markdown_report_cosines_and_norm_ratios():
    refs = {
        "fd_surrogate_h=0.1": [1.0, 0.0],
        "zeroth_order_surrogate": [1.0, 1.0],
        "zeroth_order_surrogate_stderr": [0.5, 0.5],  # not a reference of its own
        "rollouts": {},
        "seconds": {},
        "sigma": 0.1,
    }
    path = {
        "damping": [1.0, 10.0],
        "autodiff": [2.0, 0.0],
        "autodiff_clipped": [0.0, 3.0],
        "smoothed": [-1.0, 0.0],
        "smoothed_clipped": [1.0, 1.0],
        "norms": {"median": 1.0, "max": 2.0, "max_over_median": 2.0},
        "rollouts": 8,
        "seconds": 0.1,
    }
    rows = bias.compare(refs, [path])
    assert [r["estimate"] for r in rows] == ["autodiff", "autodiff_clipped", "smoothed", "smoothed_clipped"]
    by = {r["estimate"]: r for r in rows}
    assert set(by["autodiff"]) == {"damping", "estimate", "fd_surrogate_h=0.1", "zeroth_order_surrogate"}
    assert by["autodiff"]["fd_surrogate_h=0.1"] == {"cosine": 1.0, "norm_ratio": 2.0}
    assert by["autodiff"]["zeroth_order_surrogate"] == {"cosine": 0.707, "norm_ratio": 1.414}
    assert by["autodiff_clipped"]["fd_surrogate_h=0.1"] == {"cosine": 0.0, "norm_ratio": 3.0}
    assert by["smoothed"]["fd_surrogate_h=0.1"]["cosine"] == -1.0
    assert by["smoothed_clipped"]["zeroth_order_surrogate"] == {"cosine": 1.0, "norm_ratio": 1.0}
    report = {
        "spec": ["random:2"],
        "worlds": 2,
        "gains": "paper-dm",
        "fields": ["k1", "k2"],
        "max_time_s": 40.0,
        "references": refs,
        "pathwise": [path],
        "comparisons": rows,
    }
    text = bias.markdown(report, "python -m optimise.bias --worlds random:2")
    assert text.startswith("Command: `python -m optimise.bias --worlds random:2`\n")
    assert "| (1.0, 10.0) | autodiff | 1.0 (2) | 0.707 (1.41) |" in text
    assert "| fd_surrogate_h=0.1 | zeroth_order_surrogate | 0.707 |" in text
    assert "| (1.0, 10.0) | 1 | 2 | 2 |" in text


def test_the_study_runs_on_one_suite_and_reuses_its_references(monkeypatch, tmp_path, capsys):
    """``python -m optimise.bias`` on a single suite (it once refused one: "every world is also a
    validation world") writes PREFIX.json and PREFIX.md; ``--reference`` reads the references back
    instead of measuring them again."""
    worlds_seen: list = []
    _fake_rollouts(monkeypatch, worlds_seen)
    spec = "random:3:seed=5,room_width=6,room_height=6"
    first = tmp_path / "first"
    argv = ["--worlds", spec, "--max-time", "5", "--zo-samples", "3", "--samples", "1"]
    assert bias.main([*argv, "--damping", "1", "0.99,10", "--out", str(first)]) == 0
    report = json.loads((tmp_path / "first.json").read_text())
    assert report["worlds"] == 3 and report["spec"] == [spec] and report["max_time_s"] == 5.0
    assert report["fields"] == list(make_space().fields)
    assert [p["damping"] for p in report["pathwise"]] == [[1.0, math.inf], [0.99, 10.0]]
    assert len(report["comparisons"]) == 2 * 4
    assert set(worlds_seen) == {3}  # every world of the one suite is studied
    md = (tmp_path / "first.md").read_text()
    assert (
        md.startswith(f"Command: `python -m optimise.bias {' '.join(argv)}") and md in capsys.readouterr().out
    )

    def no_measuring(*args, **kwargs):
        raise AssertionError("references measured again")

    monkeypatch.setattr(bias, "references", no_measuring)
    again = tmp_path / "again"
    assert bias.main([*argv, "--reference", str(tmp_path / "first.json"), "--out", str(again)]) == 0
    assert json.loads((tmp_path / "again.json").read_text())["references"] == report["references"]


# ---------------------------------------------------------------------------------------------
# optimise.compare: the held-out table.


def _report(times: list[float | None], success: float, mean_reached: float | None) -> dict:
    """An eval report over worlds w0.. with ``times`` (None: not reached)."""
    worlds = [
        {"name": f"w{i}", "reached": t is not None, "time_to_goal_s": t if t is not None else 0.0}
        for i, t in enumerate(times)
    ]
    summary = {
        "success_rate": success,
        "collision_rate": 0.25,
        "timeout_rate": 1.0 - success - 0.25,
        "mean_time_to_goal_s": mean_reached,
    }
    return {"worlds": worlds, "summary": summary}


A = _report([10.0, 20.0, None, 30.0], 0.75, 20.0)
B = _report([8.0, None, 40.0, 24.0], 0.5, 24.0)


def test_compare_table_by_hand():
    """Horizon 90 s. A: 10, 20, fail, 30 -> mean 37.5 s with the failure at 90; B: 8, fail, 40, 24 ->
    40.5 s (+8.0%). Both reach w0 and w3: A 20.0 s, B 16.0 s (-20.0%)."""
    text = compare_mod.table([("A", A), ("B", B)], 90.0)
    lines = text.splitlines()
    assert lines[0] == "4 worlds; horizon 90 s; 2 worlds reached by every gains."
    assert lines[4] == "| A | 0.750 | 0.250 | 0.000 | 20.0 | 37.50 | +0.0% | 20.00 | +0.0% |"
    assert lines[5] == "| B | 0.500 | 0.250 | 0.250 | 24.0 | 40.50 | +8.0% | 16.00 | -20.0% |"


def test_compare_table_without_a_reached_mean_and_other_worlds():
    none_reached = _report([None, None, None, None], 0.0, None)
    text = compare_mod.table([("A", A), ("none", none_reached)], 100.0)
    assert "0 worlds reached by every gains." in text
    # A with its failure at 100 s: (10 + 20 + 100 + 30) / 4 = 40 s; never reaching: 100 s, +150%.
    assert "| none | 0.000 | 0.250 | 0.750 | - | 100.00 | +150.0% | nan |" in text
    other = _report([1.0, 2.0, 3.0], 1.0, 2.0)
    with pytest.raises(ValueError, match="same worlds in the same order"):
        compare_mod.table([("A", A), ("other", other)], 90.0)


def test_compare_command_writes_and_prints_the_table(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(A))
    b.write_text(json.dumps(B))
    out = tmp_path / "table.md"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        assert compare_mod.main(["--horizon", "90", f"A={a}", f"B={b}", "--out", str(out)]) == 0
    assert stdout.getvalue() == out.read_text() == compare_mod.table([("A", A), ("B", B)], 90.0)
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), pytest.raises(SystemExit) as exit_info:
        compare_mod.main(["--horizon", "90", str(a)])
    assert exit_info.value.code == 2 and f"expected NAME=REPORT.json, got '{a}'" in stderr.getvalue()


# ---------------------------------------------------------------------------------------------
# optimise.data: world sets of one robot setting.


def _write(folder, worlds: list[dict]) -> str:
    folder.mkdir(parents=True, exist_ok=True)
    for w in worlds:
        (folder / f"{w['name']}.json").write_text(json.dumps(w), encoding="utf-8")
    return str(folder)


def test_a_run_of_two_robot_settings_names_both(tmp_path):
    """A Jackal world (radius 0.333 m, 2 m/s, turnpoint_jax/robots/jackal.json) beside default-robot
    worlds (0.25 m, the gains' 0.33 m/s, 90 s); and a world with a 100 s time limit, which differs in the
    horizon alone."""
    plain = _write(tmp_path / "plain", [room("a", [1.0, 2.0, 0.0], [5.0, 2.0])])
    jackal = _write(
        tmp_path / "jackal", [{**room("j", [1.0, 2.0, 0.0], [5.0, 2.0]), "meta": {"robot_profile": "jackal"}}]
    )
    longer = _write(
        tmp_path / "long", [{**room("l", [1.0, 2.0, 0.0], [5.0, 2.0]), "meta": {"time_limit_s": 100}}]
    )
    gains = Gains.paper_dm()
    with pytest.raises(SettingError) as err:
        load_sets([plain], [jackal], data_dir=None, max_time=None, gains=gains)
    assert str(err.value) == (
        f"{plain} (radius 0.25 m, Vmax 0.33 m/s, horizon 90 s) and {jackal} (radius 0.333 m, Vmax 2 m/s, "
        "horizon 90 s) need different robot settings; tune one setting per run"
    )
    with pytest.raises(SettingError, match=r"\(radius 0.25 m, Vmax 0.33 m/s, horizon 100 s\)"):
        load_sets([plain], [longer], data_dir=None, max_time=None, gains=gains)


def test_the_horizon_is_shortened_never_lengthened_and_the_robot_sets_vmax(tmp_path):
    folder = _write(tmp_path / "w", [room("a", [1.0, 2.0, 0.0], [5.0, 2.0])])
    gains = Gains.paper_dm()
    for max_time, horizon in ((None, 90.0), (12.0, 12.0), (500.0, 90.0)):
        _, cfg, _ = load_set([folder], data_dir=None, max_time=max_time, gains=gains)
        assert cfg.rollout.max_time == horizon
    # turnpoint_jax/robots/turtlebot3-burger.json: radius 0.15 m, 0.22 m/s (the gains' 0.33 is replaced).
    robot = load_robot("turtlebot3-burger")
    _, cfg, tuned = load_set([folder], data_dir=None, max_time=None, gains=gains, robot=robot)
    assert float(tuned.Vmax) == pytest.approx(0.22, rel=1e-6) and cfg.robot.radius == 0.15


def test_packed_worlds_hold_each_worlds_own_geometry(tmp_path):
    """Capacities are the largest counts rounded up to 16; each row's valid segments are its 4 bounds
    edges plus its polygon edges and walls, its valid circles its own discs; ``take`` picks rows."""
    worlds = [
        room("bare", [1.0, 2.0, 0.0], [5.0, 2.0]),
        {**room("box", [1.0, 2.0, 0.0], [5.0, 2.0]), "obstacles": [[[2.5, 1.0], [3.5, 1.0], [3.5, 3.0]]]},
        room("discs", [1.0, 2.0, 0.0], [5.0, 2.0], circles=[(3.0, 1.0, 0.3), (3.0, 3.0, 0.2)]),
    ]
    s = load_set([_write(tmp_path / "w", worlds)], data_dir=None, max_time=None, gains=Gains.paper_dm())[0]
    assert [spec.name for spec in s.specs] == ["bare", "box", "discs"] and s.size == 3
    packed = pack_host(s.specs)
    assert packed.segments.shape == (3, 16, 2, 2) and packed.circles.shape == (3, 16, 3)
    np.testing.assert_array_equal(packed.segment_valid.sum(axis=1), [4, 4 + 3, 4])
    np.testing.assert_array_equal(packed.circle_valid.sum(axis=1), [0, 0, 2])
    np.testing.assert_allclose(
        packed.circles[2, :2], [[3.0, 1.0, 0.3], [3.0, 3.0, 0.2]], rtol=1e-7
    )  # float32
    rows = take(packed, np.array([2, 0]))
    assert isinstance(rows.start, jax.Array)
    np.testing.assert_array_equal(np.asarray(rows.circle_valid).sum(axis=1), [2, 0])
    np.testing.assert_array_equal(np.asarray(rows.goal), [[5.0, 2.0], [5.0, 2.0]])


def test_held_out_worlds_written_by_export_are_never_trained_on(tmp_path, monkeypatch):
    """``python -m optimise.data SUITE --every 2 --offset 1 --out DIR`` writes worlds 1 and 3 of the four
    paper worlds, unchanged; a run given that folder as ``--val`` trains on the other two only."""
    out = tmp_path / "held"
    argv = ["optimise.data", "builtin:paper", "--every", "2", "--offset", "1", "--out", str(out)]
    monkeypatch.setattr(sys, "argv", argv)
    monkeypatch.delitem(sys.modules, "optimise.data")  # run afresh as __main__, as ``python -m`` does
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        runpy.run_module("optimise.data", run_name="__main__")
    assert stdout.getvalue() == f"wrote 2 worlds to {out}\n"
    suite = load_set(["builtin:paper"], data_dir=None, max_time=None, gains=Gains.paper_dm())[0]
    assert [s.name for s in suite.specs] == ["paper_1a", "paper_1b", "paper_2a", "paper_2b"]
    assert sorted(p.name for p in out.iterdir()) == ["paper_1b.json", "paper_2b.json"]
    for name in ("paper_1b", "paper_2b"):
        original = next(s for s in suite.specs if s.name == name)
        assert load_world(out / f"{name}.json").to_dict() == original.to_dict()
    train, val, _, _ = load_sets(
        ["builtin:paper"], [str(out)], data_dir=None, max_time=None, gains=Gains.paper_dm()
    )
    assert [s.name for s in train.specs] == ["paper_1a", "paper_2a"]
    assert [s.name for s in val.specs] == ["paper_1b", "paper_2b"]
    assert export_subset("builtin:paper", str(tmp_path / "all"), every=1) == 4
