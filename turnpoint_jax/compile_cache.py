"""The command line's persistent compilation cache: a program is compiled once per machine, not per call.

``turnpoint`` turns on JAX's persistent compilation cache in a per-user folder before it runs a command:
a second ``turnpoint run`` or ``eval`` of the same setting loads its compiled programs from disk
instead of compiling them again (README, 'Compile once per machine'). The folder is, in this order:

* none, when ``JAX_COMPILATION_CACHE_DIR`` is set: JAX then uses that folder, and this module leaves
  JAX's own setting alone (traced programs still go in its ``traced`` subfolder);
* ``$TURNPOINT_CACHE_DIR``; ``off`` (or ``0``, ``none``, empty) turns the cache off;
* ``$XDG_CACHE_HOME/turnpoint-jax/xla``, else ``~/.cache/turnpoint-jax/xla``.

Beside the compiled programs, the ``traced`` subfolder keeps the traced programs (``programs.py``), so
that a warm call neither compiles nor traces the rollout. Several processes may share the folder (JAX
writes each entry under its own key; a half-written entry that another process reads is a warning from
JAX and a fresh compilation, never a wrong program). A folder that cannot be made or written is one
warning line, and the command runs without the cache. The Python API never turns the cache on by
itself: ``enable()`` does, or JAX's own settings.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

#: Environment variable naming the cache folder ("off" turns it off).
ENV = "TURNPOINT_CACHE_DIR"
_OFF = ("", "0", "off", "none", "false")


def cache_folder(environ: Mapping[str, str] = os.environ) -> Path | None:
    """The folder the command line caches compiled programs in, or None (off, or JAX's own setting)."""
    if environ.get("JAX_COMPILATION_CACHE_DIR"):
        return None
    if ENV in environ:
        value = environ[ENV]
        return None if value.strip().lower() in _OFF else Path(value).expanduser()
    base = environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "turnpoint-jax" / "xla"


def enable(environ: Mapping[str, str] = os.environ, warn: Callable[[str], None] | None = None) -> Path | None:
    """Turn JAX's persistent compilation cache on in ``cache_folder(environ)``; returns the folder used.

    A folder that cannot be made or written is reported through ``warn`` (one line) and the cache stays
    off: None is returned, as it is when the cache is off or JAX's own setting stands. Traced programs
    (``programs``) are kept in the ``traced`` subfolder of the folder in use, JAX's own included.
    """
    from turnpoint_jax import programs

    folder = cache_folder(environ)
    if folder is None:
        own = environ.get("JAX_COMPILATION_CACHE_DIR")
        programs.enable(Path(own).expanduser() / programs.SUBFOLDER if own else None, warn=warn)
        return None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass  # writable
    except OSError as e:
        if warn is not None:
            reason = e.strerror or type(e).__name__
            warn(f"compilation cache {folder}: {reason}; compiling without it (set {ENV} to move it)")
        programs.enable(None)
        return None
    import jax

    jax.config.update("jax_compilation_cache_dir", str(folder))
    programs.enable(folder / programs.SUBFOLDER, warn=warn)
    return folder
