"""The raycast's segment window on maps of tens of thousands of walls: scan rate, exactness, and eval.

``PYTHONPATH=. python benchmarks/segment_window.py [DATA_DIR] [--eval]`` (DATA_DIR: the benchmark data
folder, default ``../shared/data``). For each 512 x 512 MovingAI map (``room/8room_000``,
``random/random512-10-0``), in one process: 64 poses at free cells (random heading, seed 0) are scanned
with every segment (``segment_window`` at the world's capacity) and with windows of 1024 to 8192 segments.
Prints scans per second, each as a ratio against the whole scan, the fraction of poses whose scan
``raycast.window_exact`` calls exact, and the fraction of beams whose range differs from the whole scan
at all. With ``--eval``: ``evaluate`` of 8 scenarios of each map with the default window and with every
segment (``run_eval``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from turnpoint_jax import raycast
from turnpoint_jax.movingai import load_movingai, load_movingai_map
from turnpoint_jax.types import SimConfig
from turnpoint_jax.world import pack_worlds

MAPS = ("room/8room_000.map", "random/random512-10-0.map")
WINDOWS = (1024, 2048, 4096, 8192)
POSES = 64


def _poses(map_path: Path, mpc: float, n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) poses at the centres of free cells of the map, random headings."""
    blocked = load_movingai_map(map_path)
    rng = np.random.default_rng(seed)
    free = np.argwhere(~blocked)
    cells = free[rng.choice(len(free), n, replace=False)]
    h = blocked.shape[0]
    xy = np.c_[(cells[:, 1] + 0.5) * mpc, (h - cells[:, 0] - 0.5) * mpc]
    return np.c_[xy, rng.uniform(-np.pi, np.pi, n)].astype(np.float32)


def _rate(scan, poses, world) -> tuple[float, np.ndarray]:
    ranges = np.asarray(jax.block_until_ready(scan(poses, world)))
    best = np.inf
    for _ in range(3):
        t = time.perf_counter()
        jax.block_until_ready(scan(poses, world))
        best = min(best, time.perf_counter() - t)
    return len(poses) / best, ranges


def measure(map_path: Path) -> None:
    spec = load_movingai(map_path, count=1)[0]
    world = jax.tree.map(lambda x: x[0], pack_worlds([spec]))
    capacity = int(world.segments.shape[0])
    poses = jnp.asarray(_poses(map_path, spec.meta["metres_per_cell"], POSES))
    print(f"{map_path.name}: {len(spec.segments())} segments (capacity {capacity}), {POSES} poses")

    def scanner(window: int):
        cfg = SimConfig.create(segment_window=window)
        ranges = jax.jit(jax.vmap(lambda p, w: raycast.raycast(p, w, cfg).ranges, in_axes=(0, None)))
        exact = jax.jit(jax.vmap(lambda p, w: raycast.window_exact(p, w, cfg), in_axes=(0, None)))
        return ranges, exact

    full_rate, full = _rate(scanner(capacity)[0], poses, world)
    print(f"  whole scan       {full_rate:9.1f} scans/s  1.00")
    for window in WINDOWS:
        scan, exact = scanner(window)
        rate, ranges = _rate(scan, poses, world)
        said = np.asarray(exact(poses, world))
        differs = ranges != full
        wrong_said_exact = bool(np.any(differs[said]))
        print(
            f"  window {window:5d}     {rate:9.1f} scans/s  {rate / full_rate:5.2f}  exact scans "
            f"{said.mean():.2f}  beams differing {differs.mean():.4f}"
            + ("  (a scan called exact differs!)" if wrong_said_exact else "")
        )


def _with_and_without(label: str, suite, max_time: float) -> None:
    """``evaluate`` of ``suite`` with the default window and with every segment, in one process: the wall
    time of the second call of each (compiled), and whether every world's result is the same."""
    from turnpoint_jax.evaluate import evaluate
    from turnpoint_jax.gains_io import DEFAULT_GAINS, load_gains

    gains = load_gains(DEFAULT_GAINS)
    capacity = max(len(s.segments()) for s in suite.specs)
    rows = {}
    for how, window in (("window", SimConfig().scanner.segment_window), ("whole", capacity)):
        cfg = SimConfig.create(max_time=max_time, segment_window=window)
        evaluate([suite], gains, cfg, shortest=False)  # compiles
        t = time.perf_counter()
        report, timing = evaluate([suite], gains, cfg, shortest=False)
        wall = time.perf_counter() - t
        rows[how] = report["worlds"]
        rate = timing["world_steps"] / wall
        print(f"{label} ({capacity} walls) {how:6s} {wall:6.2f} s {rate:7.0f} world-steps/s")
    print(f"  every world's result the same: {rows['window'] == rows['whole']}")


def run_eval(data_dir: Path, count: int = 8, max_time: float = 30.0) -> None:
    """``count`` scenarios of each map (from the 1000th on: paths of tens of metres) at 0.25 m per cell."""
    from turnpoint_jax.suites import resolve_suite

    for name in MAPS:
        arg = f"movingai:{name.removesuffix('.map')}:count={count},first=1000,mpc=0.25"
        _with_and_without(arg, resolve_suite(arg, data_dir=data_dir), max_time)


def run_rosmap(data_dir: Path, count: int = 8, max_time: float = 30.0) -> None:
    """The same for ROS occupancy grids of that size: each MovingAI map written as a PGM and a YAML file
    (0.5 m per cell: the robot's disc fits between the rooms) to a temporary folder, ``count`` tasks
    drawn with seed 0."""
    import tempfile

    from turnpoint_jax.suites import resolve_suite

    folder = Path(tempfile.mkdtemp())
    for name in MAPS:
        blocked = load_movingai_map(data_dir / "movingai" / name)
        stem = Path(name).stem
        pixels = np.where(blocked, 0, 254).astype(np.uint8)
        header = f"P5\n{pixels.shape[1]} {pixels.shape[0]}\n255\n".encode()
        (folder / f"{stem}.pgm").write_bytes(header + pixels.tobytes())
        (folder / f"{stem}.yaml").write_text(
            f"image: {stem}.pgm\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
            "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
        )
        arg = f"rosmap:{folder / stem}.yaml:count={count},seed=0"
        _with_and_without(f"rosmap:{stem}.yaml", resolve_suite(arg), max_time)


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    data = Path(args[0] if args else "../shared/data")
    for name in MAPS:
        measure(data / "movingai" / name)
    if "--eval" in sys.argv:
        run_eval(data)
        run_rosmap(data)
