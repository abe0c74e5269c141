"""World arguments of the command line: files, folders, shipped suites, generators and benchmarks.

One argument names one suite:

- ``WORLD.json`` or a folder of them;
- ``builtin:SUITE`` (a shipped suite) or ``builtin:SUITE/NAME`` (one shipped world);
- a generator spec ``KIND:COUNT[:key=value,...]`` such as ``random:4096:seed=0``
  (``turnpoint_jax.generators``);
- ``barn:all``, ``barn:train`` or ``barn:test`` (the BARN worlds, from the data folder);
- ``movingai:MAP[:count=N,first=K,mpc=M]``, a ``.map`` file under the data folder's ``movingai/`` (or a
  path) with its ``.map.scen`` scenarios;
- ``rosmap:MAP.yaml[:count=N,seed=S,robot_radius=R,margin=M,min_dist=D]`` or
  ``rosmap:MAP.yaml:tasks=FILE.json``, a ROS map_server occupancy grid (``turnpoint_jax.rosmap``).

Benchmark data is not shipped: its folder comes from ``data_dir`` (``--data DIR``) or the
``TURNPOINT_DATA`` environment variable.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from turnpoint_jax.evaluate import Suite
from turnpoint_jax.world import BUILTIN_PREFIX, WorldError, WorldSpec, builtin_suite_dir, expand_world_args

DATA_ENV = "TURNPOINT_DATA"


def data_folder(arg: str, data_dir: str | os.PathLike | None) -> Path:
    """The benchmark data folder for ``arg``: ``data_dir``, else $TURNPOINT_DATA; it must exist."""
    folder = data_dir if data_dir is not None else os.environ.get(DATA_ENV)
    if not folder:
        raise WorldError(arg, "data", f"needs the benchmark data folder: pass --data DIR or set {DATA_ENV}")
    path = Path(folder)
    if not path.is_dir():
        problem = "is not a folder" if path.exists() else "does not exist"
        where = "--data" if data_dir is not None else f"${DATA_ENV}"
        raise WorldError(arg, "data", f"data folder {str(path)!r} ({where}) {problem}")
    return path


def _builtin_world(arg: str) -> str:
    """``builtin:SUITE/NAME`` -> the path of that shipped world."""
    suite, _, name = arg[len(BUILTIN_PREFIX) :].partition("/")
    folder = builtin_suite_dir(suite)
    path = folder / (name if name.endswith(".json") else f"{name}.json")
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in folder.glob("*.json")))
        raise WorldError(arg, "(world)", f"no world {name!r} in suite {suite!r} (available: {known})")
    return str(path)


def _options(arg: str, text: str, allowed: dict[str, type]) -> dict:
    out = {}
    for item in filter(None, text.replace(":", ",").split(",")):
        key, sep, value = item.partition("=")
        if not sep or key not in allowed:
            raise WorldError(arg, "(spec)", f"unknown option {item!r} (options: {', '.join(allowed)})")
        if key in out:
            raise WorldError(arg, key, "given twice")
        try:
            out[key] = allowed[key](value)
        except ValueError:
            raise WorldError(arg, key, f"expected {allowed[key].__name__}, got {value!r}") from None
    return out


def _movingai(arg: str, data_dir) -> list[WorldSpec]:
    from turnpoint_jax.movingai import load_movingai

    rest = arg[len("movingai:") :]
    name, _, opts = rest.partition(":")
    options = _options(arg, opts, {"count": int, "first": int, "mpc": float})
    path = Path(name)
    if not path.is_absolute() and not path.is_file():
        path = data_folder(arg, data_dir) / "movingai" / name
    if path.suffix != ".map":
        path = path.with_name(path.name + ".map")
    if not path.is_file():
        raise WorldError(arg, "(map)", f"no map file {str(path)!r}")
    scen = path.with_name(path.name + ".scen")
    if not scen.is_file():
        raise WorldError(arg, "(scen)", f"no scenario file {str(scen)!r} beside the map")
    try:
        return load_movingai(
            path,
            scen,
            metres_per_cell=options.get("mpc", 0.1),
            count=options.get("count", 100),
            first=options.get("first", 0),
        )
    except WorldError:
        raise
    except ValueError as err:  # an option out of range (count < 0, mpc <= 0, ...)
        raise WorldError(arg, "(options)", str(err)) from None


def _rosmap(arg: str) -> list[WorldSpec]:
    from turnpoint_jax.rosmap import load_rosmap

    name, _, opts = arg[len("rosmap:") :].partition(":")
    allowed = {
        "count": int,
        "seed": int,
        "tasks": str,
        "robot_radius": float,
        "margin": float,
        "min_dist": float,
    }
    options = _options(arg, opts, allowed)
    path = Path(name)
    if not path.is_file():
        raise WorldError(arg, "(map)", f"no map YAML file {name!r}")
    if "tasks" in options and ("count" in options or "seed" in options):
        raise WorldError(arg, "tasks", "give tasks=FILE or count and seed, not both")
    try:
        return load_rosmap(path, **options)
    except WorldError:
        raise
    except ValueError as err:  # an option out of range (count < 1, robot_radius <= 0, ...)
        raise WorldError(arg, "(options)", str(err)) from None


def resolve_suite(
    arg: str, *, data_dir: str | os.PathLike | None = None, skipped: list | None = None
) -> Suite:
    """The worlds one command-line argument names, labelled by the argument.

    Args:
        arg: the argument.
        data_dir: the benchmark data folder (else $TURNPOINT_DATA).
        skipped: if given, each invalid world file (a world file, one of a folder, a BARN world) is
            appended to it as its ``WorldError`` and left out; a bad argument still raises.

    Raises:
        WorldError: a bad argument, an invalid world (without ``skipped``), or no worlds at all.
        SpecError: a bad generator spec.
    """
    from turnpoint_jax.barn import BARN_SPLITS

    if not arg.strip():  # a path would read it as the current folder
        raise WorldError(repr(arg), "(argument)", "an empty world argument (name a file, folder or suite)")
    if arg.startswith(BUILTIN_PREFIX) and "/" in arg:
        specs = expand_world_args([_builtin_world(arg)], skipped=skipped)
    elif arg.startswith("barn:"):
        from turnpoint_jax.barn import load_barn

        split = arg[len("barn:") :]
        if split not in BARN_SPLITS:
            raise WorldError(arg, "(split)", f"unknown BARN split {split!r} (use {', '.join(BARN_SPLITS)})")
        specs = load_barn(data_folder(arg, data_dir), split, skipped=skipped)
    elif arg.startswith("movingai:"):
        specs = _movingai(arg, data_dir)
    elif arg.startswith("rosmap:"):
        specs = _rosmap(arg)
    elif _is_generator_spec(arg):
        from turnpoint_jax.generators import worlds_from_spec

        # Generated worlds are valid by construction (tests check them against the validator); the
        # validator would add about a fifth to the generation time.
        try:
            specs = worlds_from_spec(arg, validate=False)
        except RuntimeError as err:  # no feasible world within the draws allowed
            raise WorldError(arg, "(spec)", str(err)) from None
    else:
        _check_path_like(arg)
        specs = expand_world_args([arg], skipped=skipped)
    if not specs:
        problem = "names no valid worlds (every one was skipped)" if skipped else "names no worlds"
        raise WorldError(arg, "(worlds)", problem)
    return Suite(label=arg, specs=tuple(specs))


def _check_path_like(arg: str) -> None:
    """A ``WORD:...`` argument that is no file and no known source names an unknown generator."""
    from turnpoint_jax.generators import GENERATORS

    kind, sep, _ = arg.partition(":")
    pathlike = "/" in kind or "\\" in kind or f"{kind}:" == BUILTIN_PREFIX
    if sep and kind and not pathlike and not Path(arg).exists():
        known = ", ".join(GENERATORS)
        raise WorldError(
            arg,
            "(spec)",
            f"no such file, and {kind!r} is no world source (generators: {known}; "
            "or builtin:, barn:, movingai:, rosmap:)",
        )


def _is_generator_spec(arg: str) -> bool:
    from turnpoint_jax.generators import GENERATORS

    kind = arg.partition(":")[0]
    return ":" in arg and kind in GENERATORS and not Path(arg).exists()


def resolve_suites(
    args: Sequence[str], *, data_dir: str | os.PathLike | None = None, skipped: list | None = None
) -> list[Suite]:
    """``resolve_suite`` of each argument, in order."""
    return [resolve_suite(a, data_dir=data_dir, skipped=skipped) for a in args]
