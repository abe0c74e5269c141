"""Data parallelism over worlds: one device mesh over the world axis, and several processes.

Rollouts of different worlds never interact, so the only parallelism the simulator needs is a split of
the leading world axis of every batch over devices. ``world_mesh`` is a one-axis ``Mesh`` over the
devices (one CPU, a GPU, or many), ``shard_batch`` pads a batch to a multiple of the device count and
places it with that axis split; ``jax.jit`` then runs each device's share of the vmapped step on that
device, with no communication (a reduction over worlds, such as a mean loss, adds one all-reduce).

Several machines: ``initialize`` starts ``jax.distributed`` (coordinator address, process count and
id), each process evaluates its own share of the worlds on its local devices (``process_share``), and
``allgather_rows`` collects fixed-size numeric rows from every process (on CPU over gloo) so that each
process can build the same report; process 0 writes it (docs/scaling.md).

On a CPU, ``--xla_force_host_platform_device_count=N`` in ``XLA_FLAGS`` (or ``cpu_devices(N)`` before
JAX starts) splits the host into N devices: each runs its share of the batch on its own thread, which
also spreads XLA's sequential loops over the cores.
"""

from __future__ import annotations

import os
import platform
from collections.abc import Sequence
from typing import Any

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

WORLD_AXIS = "world"  # name of the mesh axis the world batch is split over


MAX_CPU_DEVICES = 256  # host devices at most: XLA starts one thread pool per device


def cpu_devices(count: int) -> None:
    """Split the host CPU into ``count`` JAX devices; effective only before JAX's backends start.

    Raises:
      RuntimeError: JAX already started its CPU backend with another device count.
    """
    if count < 1:
        raise ValueError(f"expected a positive device count, got {count}")
    try:
        jax.config.update("jax_num_cpu_devices", int(count))
    except RuntimeError as e:  # raised once the backend exists
        if jax.local_device_count("cpu") != count:
            raise RuntimeError(f"JAX's CPU backend has already started: {e}") from None


def world_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
    """A one-axis mesh named ``WORLD_AXIS`` over ``devices`` (default: this process's local devices).

    A process only steps the worlds it holds, so the default is the local devices: the same call serves
    one process with one or many devices, and each process of a multi-process run.
    """
    devices = list(jax.local_devices() if devices is None else devices)
    return Mesh(np.array(devices, dtype=object), (WORLD_AXIS,))


def world_sharding(mesh: Mesh | None = None) -> NamedSharding:
    """Sharding that splits an array's leading (world) axis over the mesh."""
    return NamedSharding(world_mesh() if mesh is None else mesh, PartitionSpec(WORLD_AXIS))


def replicated(mesh: Mesh | None = None) -> NamedSharding:
    """Sharding that keeps a full copy of an array on every device of the mesh (gains, constants)."""
    return NamedSharding(world_mesh() if mesh is None else mesh, PartitionSpec())


def padded_size(n: int, mesh: Mesh | None = None) -> int:
    """``n`` rounded up to a multiple of the mesh's device count (at least one row per device)."""
    d = (world_mesh() if mesh is None else mesh).size
    return max(d, -(-n // d) * d)


def pad_batch(tree: Any, size: int) -> Any:
    """Every leaf's leading axis padded to ``size`` rows with copies of its last row (host numpy).

    Copies of a real row are valid inputs for any step (finite, feasible), so padding slots run like
    any other and their results are ignored by the caller.
    """

    def pad(x):
        x = np.asarray(x)
        extra = size - x.shape[0]
        if extra < 0:
            raise ValueError(f"batch of {x.shape[0]} rows is larger than {size}")
        if extra == 0:
            return x
        return np.concatenate([x, np.repeat(x[-1:], extra, axis=0)])

    return jax.tree.map(pad, tree)


def shard_batch(tree: Any, mesh: Mesh | None = None, *, pad: bool = True) -> Any:
    """Place a batch (every leaf with the same leading world axis B) with that axis split over devices.

    Args:
      tree: pytree of arrays with a common leading axis B (worlds, states, keys, per-world gains).
      mesh: the mesh to split over (default ``world_mesh()``).
      pad: round B up to a multiple of the device count with copies of the last row; the rows from B on
        are padding whose results the caller drops. With ``pad=False`` a B that does not divide raises.

    Returns:
      The same pytree as ``jax.Array``s sharded along ``WORLD_AXIS``, of leading size ``padded_size(B)``
      (B itself on one device, or when B already divides).
    """
    mesh = world_mesh() if mesh is None else mesh
    leaves = jax.tree.leaves(tree)
    if not leaves:
        return tree
    b = int(np.shape(leaves[0])[0])
    size = padded_size(b, mesh)
    if size != b:
        if not pad:
            raise ValueError(f"a batch of {b} does not split over {mesh.size} devices")
        tree = pad_batch(tree, size)
    return jax.device_put(tree, world_sharding(mesh))


def replicate(tree: Any, mesh: Mesh | None = None) -> Any:
    """Place a pytree (gains, shared constants) fully on every device of the mesh."""
    return jax.device_put(tree, replicated(mesh))


# ---------------------------------------------------------------------------------------------
# Several processes (machines).


# How long [s] a process waits for the others at the start, before each exchange and at the shutdown
# barrier, and how long a silent process is still taken to be alive (JAX's defaults: 300, -, 300, 100).
DEFAULT_TIMEOUT_S = 300
_timeout_s = [DEFAULT_TIMEOUT_S]  # the running multi-process run's timeout, set by ``initialize``


def initialize(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    *,
    timeout_s: int | None = None,
) -> bool:
    """Start ``jax.distributed`` for a run over several processes; a no-op for a single process.

    Values left out are read from ``JAX_COORDINATOR_ADDRESS``, ``JAX_NUM_PROCESSES`` and
    ``JAX_PROCESS_ID``; if none of them is set either, the run is a single process and nothing starts.
    With a coordinator but no process count or id, JAX's cluster detection (SLURM, Open MPI, ...) fills
    them in. CPU collectives go over gloo.

    ``timeout_s`` (default ``DEFAULT_TIMEOUT_S``, or ``$TURNPOINT_DISTRIBUTED_TIMEOUT_S``) bounds the
    wait for the other processes at the start, before each exchange (``allgather_rows``) and at the
    shutdown barrier, and is the heartbeat timeout after which a silent process is taken for dead.
    Processes that share a loaded machine, or that finish their shares far apart in time, need it
    longer than JAX's defaults.

    Returns:
      True if this call started a multi-process run.

    Raises:
      ValueError: a variable that is not a whole number in range, or a process id not below the count
        (the message names the variable or the argument).
    """
    coordinator = coordinator or os.environ.get("JAX_COORDINATOR_ADDRESS") or None
    if num_processes is None:
        num_processes = _env_int("JAX_NUM_PROCESSES", 1)
    if process_id is None:
        process_id = _env_int("JAX_PROCESS_ID", 0)
    if num_processes is not None and process_id is not None and process_id >= num_processes:
        raise ValueError(f"process id {process_id} must be below the process count {num_processes}")
    single = num_processes == 1 or (coordinator is None and num_processes is None)
    if single and process_id not in (None, 0):
        raise ValueError(f"process id {process_id} given for a single process (set the process count too)")
    if single:
        return False
    if timeout_s is None:
        timeout_s = _env_int("TURNPOINT_DISTRIBUTED_TIMEOUT_S", 1) or DEFAULT_TIMEOUT_S
    elif isinstance(timeout_s, bool) or not isinstance(timeout_s, int) or timeout_s < 1:
        raise ValueError(f"timeout_s: expected a whole number of seconds >= 1, got {timeout_s!r}")
    _timeout_s[0] = timeout_s
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(
        coordinator_address=coordinator,
        num_processes=num_processes,
        process_id=process_id,
        initialization_timeout=timeout_s,
        heartbeat_timeout_seconds=timeout_s,
        shutdown_timeout_seconds=timeout_s,
    )
    return True


def _env_int(name: str, low: int) -> int | None:
    """The whole number >= ``low`` in environment variable ``name``; None where it is unset or empty."""
    text = os.environ.get(name, "").strip()
    if not text:
        return None
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"${name}: expected a whole number >= {low}, got {text!r}") from None
    if value < low:
        raise ValueError(f"${name}: expected a whole number >= {low}, got {text!r}")
    return value


def process_share(n: int, process_id: int | None = None, num_processes: int | None = None) -> list[int]:
    """The indices of ``n`` items this process handles: a contiguous block, the first ones a row longer.

    Every process derives the same split from (n, process count), so no process needs to be told what
    the others do.
    """
    p = jax.process_count() if num_processes is None else num_processes
    i = jax.process_index() if process_id is None else process_id
    base, extra = divmod(n, p)
    start = i * base + min(i, extra)
    return list(range(start, start + base + (1 if i < extra else 0)))


_barriers = [0]  # barriers passed by this process; every process passes the same ones in the same order


def _barrier(name: str) -> None:
    """Wait, up to the run's timeout, until every process is here.

    The first exchange over gloo sets up its context with a fixed 30 s wait for the other processes'
    keys, so a process that finished its share 30 s before the others failed there ("Gloo context
    initialization failed: DEADLINE_EXCEEDED"). This barrier of JAX's coordination service waits as
    long as ``initialize`` was told, and the exchange after it starts with every process present.
    """
    from jax._src import distributed  # the coordination client; JAX has no public barrier without gloo

    _barriers[0] += 1
    distributed.global_state.client.wait_at_barrier(f"{name}.{_barriers[0]}", _timeout_s[0] * 1000)


def allgather_rows(rows: np.ndarray, n: int) -> np.ndarray:
    """The (n, F) float64 rows of every process, each having filled the rows of its ``process_share``.

    Rows travel as uint32 words, so the float64 values arrive bit for bit (without JAX's 64-bit mode).
    With one process this returns ``rows`` unchanged.

    Args:
      rows: (n, F) float64; the rows of this process's share hold its results, the others anything.
      n: number of items over all processes.
    """
    rows = np.ascontiguousarray(rows, np.float64)
    if jax.process_count() == 1:
        return rows
    from jax.experimental import multihost_utils

    longest = len(process_share(n, 0))
    mine = process_share(n)
    block = np.zeros((longest, rows.shape[1]), np.float64)
    block[: len(mine)] = rows[mine]
    words = block.view(np.uint32)  # (longest, 2F)
    _barrier("turnpoint_jax.allgather_rows")
    gathered = np.asarray(multihost_utils.process_allgather(words))  # (P, longest, 2F)
    out = np.empty_like(rows)
    for p in range(jax.process_count()):
        share = process_share(n, p)
        out[share] = np.ascontiguousarray(gathered[p, : len(share)]).view(np.float64)
    return out


def is_writer() -> bool:
    """True in the process that prints and writes files (process 0)."""
    return jax.process_index() == 0


def device_summary() -> dict[str, Any]:
    """The devices in use: ``{"count", "local_count", "processes", "kind", "description"}``."""
    devices = jax.devices()
    kinds = sorted({d.device_kind for d in devices})
    return {
        "count": len(devices),
        "local_count": jax.local_device_count(),
        "processes": jax.process_count(),
        "kind": devices[0].platform,
        "description": ", ".join(kinds),
    }


def machine_summary() -> dict[str, Any]:
    """The host: ``{"cpu_count", "platform", "machine", "processor", "python", "jax", "jaxlib"}``."""
    import jaxlib

    return {
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": getattr(jaxlib, "__version__", None),
    }


# Result fields as rows of numbers: (field, values per world, dtype).
_RESULT_LAYOUT = (
    ("reached", 1, np.bool_),
    ("collided", 1, np.bool_),
    ("timed_out", 1, np.bool_),
    ("time_to_goal", 1, np.float32),
    ("steps", 1, np.int32),
    ("path_length", 1, np.float32),
    ("mean_speed", 1, np.float32),
    ("min_clearance", 1, np.float32),
    ("final_pose", 3, np.float32),
    ("turning_steps", 1, np.int32),
    ("local_minimum_steps", 1, np.int32),
    ("local_minima", 1, np.int32),
    ("escapes", 1, np.int32),
    ("turning_points", 1, np.int32),
    ("angular_accel", 1, np.float32),
)


def gather_results(results: dict[int, Any], lengths: dict[int, float | None], n: int):
    """Every process's per-world ``Result``s and shortest-path lengths, keyed by world index 0..n-1.

    Each process passes the entries of its ``process_share(n)``; a ``Result``'s fields and the length
    (NaN for None) travel as one float64 row per world, which holds float32, int32 and bool values
    exactly. With one process the inputs come back as given.

    Returns:
      (results, lengths): dicts over all n worlds, ``Result``s of numpy values.
    """
    if jax.process_count() == 1:
        return results, lengths
    from turnpoint_jax.types import Result

    assert tuple(name for name, _, _ in _RESULT_LAYOUT) == Result._fields
    width = sum(size for _, size, _ in _RESULT_LAYOUT) + 1
    rows = np.zeros((n, width), np.float64)
    for i, r in results.items():
        parts = [np.ravel(np.asarray(getattr(r, name), np.float64)) for name, _, _ in _RESULT_LAYOUT]
        length = lengths.get(i)
        rows[i] = np.concatenate(parts + [np.array([np.nan if length is None else length])])
    rows = allgather_rows(rows, n)
    out_results, out_lengths = {}, {}
    for i in range(n):
        fields, at = {}, 0
        for name, size, dtype in _RESULT_LAYOUT:
            value = rows[i, at : at + size].astype(dtype)
            fields[name] = value if size > 1 else value[0]
            at += size
        out_results[i] = Result(**fields)
        out_lengths[i] = None if np.isnan(rows[i, -1]) else float(rows[i, -1])
    return out_results, out_lengths
