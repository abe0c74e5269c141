"""The command line's persistent compilation cache (``turnpoint_jax/compile_cache.py``): where it lives,
that a bad folder is a warning and not a failure, and that a second call loads what the first compiled."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import jax

from turnpoint_jax import compile_cache, programs

from child import HANG_GUARD_S

ROOT = Path(__file__).resolve().parents[1]


def test_the_folder_follows_the_environment(tmp_path):
    home = Path.home()
    assert compile_cache.cache_folder({}) == home / ".cache" / "turnpoint-jax" / "xla"
    assert compile_cache.cache_folder({"XDG_CACHE_HOME": "/x"}) == Path("/x/turnpoint-jax/xla")
    mine = {"XDG_CACHE_HOME": "/x", "TURNPOINT_CACHE_DIR": str(tmp_path)}
    assert compile_cache.cache_folder(mine) == tmp_path
    for off in ("off", "0", "", "None"):
        assert compile_cache.cache_folder({"TURNPOINT_CACHE_DIR": off}) is None
    # JAX's own setting stands: the command line does not touch it.
    assert (
        compile_cache.cache_folder({"JAX_COMPILATION_CACHE_DIR": "/j", "TURNPOINT_CACHE_DIR": "/t"}) is None
    )


def test_a_folder_that_cannot_be_made_is_one_warning_and_no_cache(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    before = jax.config.jax_compilation_cache_dir
    said = []
    env = {"TURNPOINT_CACHE_DIR": str(blocker / "xla")}
    assert compile_cache.enable(env, warn=said.append) is None
    assert len(said) == 1 and said[0].startswith(f"compilation cache {blocker / 'xla'}: ")
    assert "compiling without it" in said[0]
    assert jax.config.jax_compilation_cache_dir == before  # unchanged


def test_a_second_call_loads_the_programs_the_first_compiled(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_COMPILATION_CACHE")}
    env.update(XDG_CACHE_HOME=str(tmp_path), JAX_PLATFORMS="cpu", JAX_LOG_COMPILES="1")
    env.pop(compile_cache.ENV, None)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    argv = [sys.executable, "-m", "turnpoint_jax.cli", "run", "builtin:paper/paper_1a", "--max-time", "2"]
    folder = tmp_path / "turnpoint-jax" / "xla"
    runs = []
    for _ in range(2):
        proc = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=HANG_GUARD_S)
        assert proc.returncode == 0, proc.stderr[-3000:]
        runs.append(proc.stderr)
    entries = [p for p in folder.iterdir() if p.is_file()]
    assert entries, "the first call wrote nothing to the cache"
    assert list((folder / "traced").glob("*.jaxprogram")), "the first call kept no traced program"
    hit = "Persistent compilation cache hit for 'jit_kept_simulate'"
    traced = "Finished tracing traced_simulate"
    assert hit not in runs[0] and "Finished XLA compilation of jit(kept_simulate)" in runs[0]
    assert traced in runs[0]
    # The second call loaded the traced rollout instead of tracing it again, and its compiled program
    # instead of compiling it again.
    assert traced not in runs[1] and hit in runs[1]


def test_traced_programs_go_in_jax_own_folder_too(tmp_path):
    # (Beside the command line's own folder: the subprocess test above, which finds them in xla/traced.)
    before = jax.config.jax_compilation_cache_dir
    try:
        # JAX's own folder is left to JAX, and the traced programs go in its subfolder.
        assert compile_cache.enable({"JAX_COMPILATION_CACHE_DIR": str(tmp_path / "own")}) is None
        assert programs.folder() == tmp_path / "own" / "traced"
        assert compile_cache.enable({"TURNPOINT_CACHE_DIR": "off"}) is None
        assert programs.folder() is None
        assert jax.config.jax_compilation_cache_dir == before  # neither touched JAX's setting
    finally:
        programs.enable(None)
