"""Data parallelism: batches split over devices, and evaluations split over processes.

The sharded runs happen in subprocesses (a JAX process fixes its device count and process group when it
starts): one eval on one CPU device, the same eval on four host devices, and the same eval as two
``jax.distributed`` processes on localhost. All three must write the same report; only the record of the
devices differs. The tuner's gradient on four host devices is checked against one device. The
subprocesses share a compilation cache and run at most two at a time.
"""

from __future__ import annotations

import json
import os
import random
import socket
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from turnpoint_jax import sharding

from child import HANG_GUARD_S

ROOT = Path(__file__).resolve().parents[1]
# 4 worlds of one capacity class (one compiled program per process): within 30 s two are reached and two
# time out, one of them after a local minimum.
WORLDS = ["builtin:paper"]
EVAL = ["eval", *WORLDS, "--max-time", "30", "--chunk", "3", "--no-progress"]


def test_process_share_splits_every_item_once():
    for n in (0, 1, 5, 8, 13):
        for p in (1, 2, 3, 5):
            shares = [sharding.process_share(n, i, p) for i in range(p)]
            assert sum(shares, []) == list(range(n))  # contiguous, in order, each item once
            sizes = [len(s) for s in shares]
            assert max(sizes) - min(sizes) <= 1


def test_the_gather_layout_holds_every_result_field():
    """The multi-process gather packs every ``Result`` field (a field added without it fails the
    two-process eval only, which is why this is checked here directly)."""
    from turnpoint_jax.types import Result

    assert tuple(name for name, _, _ in sharding._RESULT_LAYOUT) == Result._fields


def test_padded_size_and_pad_batch():
    mesh = sharding.world_mesh()
    d = mesh.size
    assert sharding.padded_size(1, mesh) == d
    assert sharding.padded_size(d * 3 + 1, mesh) == d * 4
    tree = {"a": np.arange(10.0).reshape(5, 2), "b": np.array([1, 2, 3, 4, 5])}
    padded = sharding.pad_batch(tree, 8)
    assert padded["a"].shape == (8, 2) and padded["b"].tolist() == [1, 2, 3, 4, 5, 5, 5, 5]
    np.testing.assert_array_equal(padded["a"][5:], np.repeat(tree["a"][-1:], 3, axis=0))
    with pytest.raises(ValueError):
        sharding.pad_batch(tree, 4)


def test_single_process_gather_is_identity():
    rows = np.random.default_rng(0).normal(size=(6, 3))
    assert sharding.allgather_rows(rows, 6) is not None
    np.testing.assert_array_equal(sharding.allgather_rows(rows, 6), rows)
    assert sharding.is_writer()
    info = sharding.device_summary()
    assert info["count"] == len(jax.devices()) and info["processes"] == 1
    assert set(sharding.machine_summary()) >= {"cpu_count", "platform", "jax"}


_SHARD_SCRIPT = """
import numpy as np, jax
from turnpoint_jax import sharding
mesh = sharding.world_mesh()
assert mesh.size == 4, mesh
tree = {"x": np.arange(10.0), "k": np.ones((10, 2), np.uint32)}
out = sharding.shard_batch(tree, mesh)
assert out["x"].shape == (12,) and out["k"].shape == (12, 2)
assert len(out["x"].sharding.device_set) == 4
assert [s.data.shape for s in out["x"].addressable_shards] == [(3,)] * 4
np.testing.assert_array_equal(np.asarray(out["x"]), np.r_[np.arange(10.0), 9.0, 9.0])
try:
    sharding.shard_batch(tree, mesh, pad=False)
    raise SystemExit("expected a ValueError")
except ValueError:
    pass
# A jitted, vmapped function of a sharded batch runs on every device and keeps the split.
y = jax.jit(jax.vmap(lambda v: v * 2.0))(out["x"])
assert len(y.sharding.device_set) == 4
print("ok")
"""


# The tuner's data-parallel gradient: 6 worlds on 4 devices (padded to 8, the last two rows weight 0)
# against the same call on a mesh of one device, in one process. Each world's loss and gradient, and the
# tuner's aggregated gradient, must agree to float32 rounding.
_TUNER_SCRIPT = """
import json
import numpy as np, jax
from optimise import batches
from optimise.objective import SurrogateConfig
from optimise.params import from_gains, make_space
from turnpoint_jax import sharding
from turnpoint_jax.types import Gains, SimConfig
from turnpoint_jax.world import pack_worlds, world_from_dict

def room(i):
    return world_from_dict({"name": f"r{i}", "bounds": [0, 0, 6, 4], "goal": [2.0 + 0.2 * i, 2.2],
                            "start": [1.0, 1.0 + 0.3 * i, 0.2 * i - 0.5],
                            "circles": [[4.5, 3.0, 0.3]] if i % 2 else []})
worlds = jax.tree.map(np.asarray, pack_worlds([room(i) for i in range(6)]))
# A small scanner and search budget: the two compilations of the gradient are this file's costliest part.
cfg = SimConfig.create(max_time=2.0, num_beams=31, max_corners=8, split_iterations=1, max_segment_tries=1,
                path_test_iterations=1)
static = {"space": make_space(tune_rd=False, radius=cfg.robot.radius), "cfg": cfg,
          "scfg": SurrogateConfig(chunk=20, remat_step=False)}
base = Gains.paper_dm()
raw0 = np.asarray(from_gains(base, static["space"]), np.float32)
raw_b = raw0[None] + 0.1 * np.asarray(jax.random.normal(jax.random.PRNGKey(3), (6, raw0.size)), np.float32)
damping = np.asarray([1.0, 10.0], np.float32)
mesh = sharding.world_mesh()
assert mesh.size == 4, mesh
placed, weight = batches.place(worlds, mesh)
assert placed.start.shape[0] == 8 and np.asarray(weight).tolist() == [1.0] * 6 + [0.0] * 2
assert len(weight.sharding.device_set) == 4
out = {}
for name, m in (("one", sharding.world_mesh(jax.devices()[:1])), ("four", mesh)):
    losses, grads = batches.world_gradients(raw_b, worlds, base, damping, **static, mesh=m)
    out[name] = {"losses": np.asarray(losses).tolist(), "grads": np.asarray(grads).tolist(),
                 "mean": batches.aggregate(np.asarray(grads), 3.0)[0].tolist()}
print(json.dumps(out))
"""


# One process on four host devices (the eval's --cpu-devices 4) runs the eval (its command line as
# arguments), then the batch sharding checks, then the tuner's gradient (one JAX start-up instead of
# three). The eval's one capacity class is one program of the stream's step: fresh states are split over
# the devices as the step returns them (``_cache_size``: the programs a jitted function holds, one per
# input layout).
_FOUR_DEVICE_SCRIPT = (
    "import importlib, sys\nfrom turnpoint_jax import cli\nassert cli.main(sys.argv[1:]) == 0\n"
    "steps = importlib.import_module('turnpoint_jax.rollout')._advance._cache_size()\n"
    "assert steps == 1, f'the stream compiled its step {steps} times'\n" + _SHARD_SCRIPT + _TUNER_SCRIPT
)


def _env(cache: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)  # a device count comes from the command line (--cpu-devices) alone
    env["JAX_PLATFORMS"] = "cpu"
    # The session's cache where there is one (tests/conftest.py), else this module's own.
    env["JAX_COMPILATION_CACHE_DIR"] = os.environ.get("JAX_COMPILATION_CACHE_DIR") or str(cache)
    env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


# The coordinated pair's timeouts (--process-timeout): far above any wait on a loaded machine, so that a
# starved partner slows the pair down instead of killing it at JAX's barrier (300 s by default).
PROCESS_TIMEOUT_S = 1200
_CLASH = ("Failed to start RPC server", "Failed to add port")  # process 0 could not bind its port


def _candidate_port(rng: random.Random) -> int:
    """A port that is free now, below Linux's ephemeral range (32768-60999): the ports the kernel hands
    out itself (outgoing connections, bind to port 0) cannot take it in the meantime."""
    while True:
        port = rng.randrange(20000, 32768)
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        return port


def _python(args, env) -> subprocess.Popen:
    """``python ARGS`` in the repository, its output captured."""
    return subprocess.Popen(
        [sys.executable, *args], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _cli(args, env) -> subprocess.Popen:
    return _python(["-m", "turnpoint_jax.cli", *args], env)


def _finish(runs: dict[str, subprocess.Popen]) -> dict[str, tuple[int, str, str]]:
    """Wait for every process of a group; a hung one kills the whole group."""
    outputs = {}
    for name, proc in runs.items():
        try:
            out, err = proc.communicate(timeout=HANG_GUARD_S)
        except subprocess.TimeoutExpired:
            for p in runs.values():
                p.kill()
            raise
        outputs[name] = (proc.returncode, out, err)
    return outputs


def _two_processes(tmp: Path, cache: Path) -> dict[str, tuple[int, str, str]]:
    """The two-process eval on localhost, by itself. Its coordinator port is drawn afresh and the pair
    started again when process 0 could not bind it (another program took it between the draw and the
    bind); process 1 is then stopped at once instead of waiting out its start-up timeout."""
    rng = random.Random()
    for _attempt in range(5):
        coordinator = ["--coordinator", f"127.0.0.1:{_candidate_port(rng)}", "--num-processes", "2",
                       "--process-timeout", str(PROCESS_TIMEOUT_S)]  # fmt: skip
        argv = [*EVAL, "--json", str(tmp / "two.json"), *coordinator]
        first = _cli([*argv, "--process-id", "0"], _env(cache))
        second = _cli([*argv, "--process-id", "1"], _env(cache))
        try:
            out0, err0 = first.communicate(timeout=HANG_GUARD_S)
        except subprocess.TimeoutExpired:
            first.kill()
            second.kill()
            raise
        if first.returncode != 0 and any(c in err0 for c in _CLASH):
            second.kill()
            second.communicate()
            continue
        outputs = {"process_0": (first.returncode, out0, err0)}
        outputs.update(_finish({"process_1": second}))
        return outputs
    raise AssertionError(f"no free coordinator port in 5 draws; process 0 said:\n{err0[-3000:]}")


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """Every subprocess of this file, at most two at a time, so that none starves another on a 2-core
    machine (beside the other test worker): the coordinated pair first, alone, then the rest in pairs."""
    tmp = tmp_path_factory.mktemp("sharding")
    cache = tmp / "cache"
    outputs = _two_processes(tmp, cache)
    four = [*EVAL, "--json", str(tmp / "four.json"), "--cpu-devices", "4"]  # the rest of the script too
    outputs.update(
        _finish({
            "one": _cli([*EVAL, "--json", str(tmp / "one.json")], _env(cache)),
            "four_devices": _python(["-c", _FOUR_DEVICE_SCRIPT, *four], _env(cache)),
        })
    )  # fmt: skip
    for name, (code, out, err) in outputs.items():
        assert code == 0, f"{name} exited {code}:\n{out}\n{err[-3000:]}"
    files = {name: json.loads((tmp / f"{name}.json").read_text()) for name in ("one", "four", "two")}
    return files, outputs


def _without_devices(report: dict) -> dict:
    report = json.loads(json.dumps(report))
    report["config"].pop("devices")
    return report


def test_shard_batch_on_four_devices(reports):
    _, outputs = reports
    assert "ok" in outputs["four_devices"][1].splitlines()


def test_tuner_gradient_on_four_devices_matches_one_device(reports):
    _, outputs = reports
    out = json.loads(outputs["four_devices"][1].strip().splitlines()[-1])
    one, four = out["one"], out["four"]
    losses, grads = np.asarray(one["losses"]), np.asarray(one["grads"])
    assert losses.shape == (6,) and grads.shape[0] == 6  # the padding rows were dropped
    np.testing.assert_allclose(four["losses"], losses, rtol=1e-6)
    np.testing.assert_allclose(four["grads"], grads, rtol=1e-5, atol=1e-6 * np.abs(grads).max())
    np.testing.assert_allclose(four["mean"], one["mean"], rtol=1e-5, atol=1e-6 * np.abs(grads).max())
    # Not vacuous: the gradient is not zero, and counting the two padding copies of the last world would
    # move the mean loss.
    assert np.abs(grads).max() > 1e-6
    padded_mean = np.r_[losses, losses[-1], losses[-1]].mean()
    assert abs(padded_mean - losses.mean()) > 1e-3


def test_four_device_eval_matches_one_device(reports):
    files, _ = reports
    one, four = files["one"], files["four"]
    assert one["config"]["devices"]["count"] == 1
    assert four["config"]["devices"] == {
        **four["config"]["devices"],
        "count": 4,
        "local_count": 4,
        "kind": "cpu",
    }
    assert _without_devices(four) == _without_devices(one)
    # Not a vacuous comparison: the worlds end in different ways.
    outcomes = {(w["reached"], w["timed_out"]) for w in one["worlds"]}
    assert len(one["worlds"]) == 4 and len(outcomes) >= 2


def test_two_process_eval_matches_one_process(reports):
    files, outputs = reports
    two = files["two"]
    assert two["config"]["devices"]["processes"] == 2 and two["config"]["devices"]["count"] == 2
    assert _without_devices(two) == _without_devices(files["one"])
    # Process 0 printed the tables; process 1 only took part.
    assert "wrote" in outputs["process_0"][1]
    assert "wrote" not in outputs["process_1"][1]


def test_initialize_refuses_a_bad_timeout_before_starting(monkeypatch):
    """Checked before any process group is joined (nothing listens on port 1)."""
    with pytest.raises(ValueError, match="timeout_s"):
        sharding.initialize("127.0.0.1:1", 2, 0, timeout_s=0)
    monkeypatch.setenv("TURNPOINT_DISTRIBUTED_TIMEOUT_S", "soon")
    with pytest.raises(ValueError, match=r"\$TURNPOINT_DISTRIBUTED_TIMEOUT_S"):
        sharding.initialize("127.0.0.1:1", 2, 0)
    assert sharding.initialize(None, 1, 0) is False  # one process: nothing starts, nothing is read
