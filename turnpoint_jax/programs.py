"""Traced programs kept on disk, so that a second command does not trace the rollout again.

JAX's persistent compilation cache (``compile_cache``) keeps compiled executables, but it finds one by
the key of the lowered program, so every call still traces the Python model first: 2-3 s of a warm
``turnpoint run`` on the 2-core machine. Here the traced and lowered program itself is kept, serialised
with ``jax.export``; a later process that asks for the same program loads it, wraps it in a small
``jax.jit`` (whose executable the compilation cache then finds) and runs it without tracing the model.

A program is found by a key of everything that shapes its trace: the package's source (every ``.py``
file of ``turnpoint_jax``), the JAX and jaxlib versions, the backend, the JAX settings that change a
trace (dtypes, precision, random bits), the function, its static arguments' ``repr`` (a ``SimConfig``'s
holds every field) and the tree, shapes and dtypes of its arguments. Anything the key cannot vouch for
runs the plain way: tracers among the arguments (a gradient or a ``vmap`` over the call), more than one
device (sharded batches), a static argument whose ``repr`` names an object's address, a planner
registered from outside the package (its source is not in the key), a program that cannot be exported.
The key reads the source files, not the running code: a traced function replaced at run time (a patched
module in a test) is not seen, so keep programs off while doing that (the Python API has them off). A
file that cannot be read back is one warning and a fresh trace; files are written whole (temporary
file, then rename), so processes may share the folder. A kept file is read with ``pickle``: the folder
is trusted as the compiled executables beside it are (the user's own cache).

The command line turns this on with the compilation cache (``compile_cache.enable``), in the ``traced``
folder beside the compiled programs; the Python API leaves it off unless ``enable`` is called.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import re
import tempfile
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import jax

_FOLDER: list[Path] = []  # the folder in use ([]: off); set by ``enable``
_WARN: list[Callable[[str], None]] = []  # where a warning goes (``enable``'s ``warn``; default warnings.warn)
_LOADED: dict[str, Callable] = {}  # key -> the jitted wrapper of a program already found in this process
_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")
_FORMAT = 1  # the layout of a kept file (bump when it changes)

#: JAX settings that change what a trace gives (dtypes, precision, random bits, partitioning).
_TRACE_SETTINGS = (
    "jax_enable_x64",
    "jax_numpy_dtype_promotion",
    "jax_default_matmul_precision",
    "jax_default_prng_impl",
    "jax_threefry_partitionable",
    "jax_use_shardy_partitioner",
)

#: The subfolder of the compilation cache's folder that the command line keeps traced programs in.
SUBFOLDER = "traced"


def enable(folder: str | os.PathLike | None, warn: Callable[[str], None] | None = None) -> None:
    """Keep traced programs in ``folder`` (made when first written); None turns it off. A file that
    cannot be written or read back is reported through ``warn`` (one line; default ``warnings.warn``)."""
    _FOLDER.clear()
    _LOADED.clear()
    _WARN.clear()
    if folder is not None:
        _FOLDER.append(Path(folder))
    if warn is not None:
        _WARN.append(warn)


def _warn(message: str) -> None:
    if _WARN:
        _WARN[0](message)
    else:
        warnings.warn(message, stacklevel=4)


def folder() -> Path | None:
    """The folder traced programs are kept in, or None (off)."""
    return _FOLDER[0] if _FOLDER else None


@functools.cache
def source_hash() -> str:
    """A hash of the package's Python source: a kept program is for exactly this code."""
    return tree_hash(Path(__file__).resolve().parent)


def tree_hash(root: Path) -> str:
    """A hash of the names and contents of every ``.py`` file under ``root``."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def program_key(fn: Callable, args: tuple, statics: Mapping[str, Any]) -> str | None:
    """The key of ``fn(*args, **statics)``'s program, or None when it cannot be keyed safely."""
    leaves, tree = jax.tree.flatten(args)
    if any(isinstance(leaf, jax.core.Tracer) for leaf in leaves):
        return None
    static_text = repr(sorted(statics.items()))
    if _ADDRESS.search(static_text):
        return None
    import jaxlib

    parts = [
        f"format {_FORMAT}",
        source_hash(),
        f"jax {jax.__version__} jaxlib {jaxlib.__version__} {jax.default_backend()}",
        " ".join(f"{name} {getattr(jax.config, name, None)}" for name in _TRACE_SETTINGS),
        f"{fn.__module__}.{getattr(fn, '__qualname__', fn.__name__)}",
        static_text,
        str(tree),
        " ".join(str(jax.typeof(leaf)) for leaf in leaves),
    ]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _ours(f: Callable) -> bool:
    """``f`` is defined in this package, so the source hash covers it."""
    return (getattr(f, "__module__", None) or "").split(".")[0] == __name__.split(".")[0]


def call(fn: Callable, args: tuple, statics: Mapping[str, Any], uses: tuple[Callable, ...] = ()):
    """``fn(*args, **statics)``, from the program kept on disk when there is one (and kept there when
    there is not); the plain call when keeping is off or the call cannot be keyed (module docstring).
    ``uses``: functions the trace calls that the caller chose (a registered planner's ``init`` and
    ``act``); one defined outside this package (a user's own planner, whose source the key does not
    read) makes it the plain call."""
    where = folder()
    if where is None or jax.device_count() != 1 or not all(_ours(f) for f in (fn, *uses)):
        return fn(*args, **statics)
    key = program_key(fn, args, statics)
    if key is None:
        return fn(*args, **statics)
    program = _LOADED.get(key)
    if program is None:
        path = where / f"{key}.jaxprogram"
        program = _read(path, fn)
        if program is None:
            program = _export(fn, args, statics, path)
            if program is None:
                return fn(*args, **statics)
        _LOADED[key] = program
    return program(*args)


def _name(fn: Callable) -> str:
    return getattr(fn, "__name__", "program").lstrip("_")


def _wrap(exported, out_tree, fn: Callable) -> Callable:
    """A kept program as a function of ``fn``'s arguments; its jit is named ``kept_NAME`` in JAX's logs."""

    def kept(*leaves):
        return exported.call(*leaves)

    kept.__name__ = f"kept_{_name(fn)}"
    run = jax.jit(kept)

    def program(*args):
        return jax.tree.unflatten(out_tree, run(*jax.tree.leaves(args)))

    return program


def _export(fn: Callable, args: tuple, statics: Mapping[str, Any], path: Path) -> Callable | None:
    """Trace ``fn`` on flat arguments, export and keep it at ``path``; None when it cannot be exported."""
    in_tree = jax.tree.structure(args)
    trees = []

    def flat(*leaves):
        out_leaves, out_tree = jax.tree.flatten(fn(*jax.tree.unflatten(in_tree, leaves), **statics))
        trees.append(out_tree)
        return out_leaves

    flat.__name__ = f"traced_{_name(fn)}"  # as JAX's logs name the trace

    try:
        exported = jax.export.export(jax.jit(flat))(*jax.tree.leaves(args))
        blob = pickle.dumps({"exported": exported.serialize(), "out_tree": trees[-1]})
    except Exception:  # noqa: BLE001 - any program that cannot be exported runs the plain way
        return None
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        os.replace(tmp, path)
    except OSError as e:
        _warn(f"traced programs {path.parent}: {e.strerror or type(e).__name__}; this one is not kept")
        if tmp is not None and os.path.exists(tmp):
            os.remove(tmp)
    return _wrap(exported, trees[-1], fn)


def _read(path: Path, fn: Callable) -> Callable | None:
    """The program kept at ``path``, or None (none there; a damaged file is one warning)."""
    try:
        blob = path.read_bytes()
    except OSError:
        return None
    try:
        kept = pickle.loads(blob)
        exported = jax.export.deserialize(bytearray(kept["exported"]))
        return _wrap(exported, kept["out_tree"], fn)
    except Exception as e:  # noqa: BLE001 - a damaged or foreign file is traced afresh
        _warn(f"traced program {path}: cannot be read ({type(e).__name__}); tracing it again")
        return None
