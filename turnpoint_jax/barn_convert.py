"""Rebuild the BARN data folder from a clone of the BARN Challenge repository.

``python -m turnpoint_jax.barn_convert SOURCE OUT [--force]``: ``SOURCE`` is a clone of
<https://github.com/Daffan/the-barn-challenge> (or its ``jackal_helper/worlds/BARN`` folder). For every
``world_N.world`` (Gazebo SDF) it writes ``OUT/cylinders/world_N_cylinders.csv``: a ``#`` header line,
then one ``x,y,radius`` line per ``unit_cylinder_k`` model of the world, in file order, the model's
``<pose>`` x and y and its collision cylinder's ``<radius>`` with six decimals (the saved ``<state>``
block that repeats the poses is not read). It copies ``path_files/path_N.npy`` unchanged (each checked
with ``read_barn_path``) and the repository's ``LICENSE``. ``OUT`` is then a data folder for ``barn:``
arguments (``turnpoint_jax.barn``; layout in ``docs/data.md``).

The folder is built beside ``OUT`` and renamed into place when complete, so an interrupted or failed
run leaves ``OUT`` as it was. An existing ``OUT`` is refused unless ``--force``. A problem is one line
naming the file, the field and the problem, exit status 2.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from turnpoint_jax.barn import read_barn_path
from turnpoint_jax.world import WorldError

CSV_HEADER = "# x,y,radius (gazebo world frame, metres)"
_WORLD = re.compile(r"world_(\d+)\.world")
_CYLINDER_MODEL = "unit_cylinder"


def _worlds_folder(source: Path) -> Path:
    for folder in (source / "jackal_helper" / "worlds" / "BARN", source):
        if folder.is_dir() and any(_WORLD.fullmatch(p.name) for p in folder.iterdir()):
            return folder
    raise WorldError(str(source), "(folder)", "no world_N.world files here or in jackal_helper/worlds/BARN/")


def world_cylinders(path: str | os.PathLike) -> np.ndarray:
    """(C, 3) x, y, radius [m] of the ``unit_cylinder`` models of one BARN ``.world`` file, in file order."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except OSError as e:
        raise WorldError(str(path), "(file)", f"cannot read: {e.__class__.__name__}: {e}") from None
    except ET.ParseError as e:
        raise WorldError(str(path), f"line {e.position[0]}", f"not valid XML: {e}") from None
    world = root.find("world")
    if world is None:
        raise WorldError(str(path), "(sdf)", "no <world> element")
    rows = []
    for model in world.findall("model"):  # the world's own models, not those of its saved <state>
        name = model.get("name", "")
        if not name.startswith(_CYLINDER_MODEL):
            continue
        pose = model.findtext("pose")
        radius = model.findtext("link/collision/geometry/cylinder/radius")
        try:
            x, y = (float(v) for v in pose.split()[:2])
            r = float(radius)
        except (AttributeError, ValueError):
            raise WorldError(
                str(path), f"model {name}", "expected a <pose> and a collision <cylinder><radius>"
            ) from None
        rows.append((x, y, r))
    if not rows:
        raise WorldError(str(path), "(sdf)", f"no {_CYLINDER_MODEL} models")
    return np.asarray(rows, np.float64)


def cylinders_csv(cylinders: np.ndarray) -> str:
    lines = [CSV_HEADER, *(f"{x:.6f},{y:.6f},{r:.6f}" for x, y, r in cylinders)]
    return "\n".join(lines) + "\n"


def convert_barn(source: str | os.PathLike, out: str | os.PathLike, *, force: bool = False) -> int:
    """Write the data folder ``out`` from a clone ``source``; returns the number of worlds converted.

    Raises:
        WorldError: no worlds in ``source``, a bad world or path file, a missing path file, or ``out``
            existing without ``force``.
    """
    source, out = Path(source), Path(out)
    if out.exists() and not force:
        raise WorldError(str(out), "(folder)", "exists, use --force to replace it")
    worlds = _worlds_folder(source)
    numbers = sorted(int(m.group(1)) for p in worlds.iterdir() if (m := _WORLD.fullmatch(p.name)))
    out.parent.mkdir(parents=True, exist_ok=True)
    building = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        (building / "cylinders").mkdir()
        (building / "path_files").mkdir()
        for n in numbers:
            cylinders = world_cylinders(worlds / f"world_{n}.world")
            (building / "cylinders" / f"world_{n}_cylinders.csv").write_text(cylinders_csv(cylinders))
            path_file = worlds / "path_files" / f"path_{n}.npy"
            if not path_file.is_file():
                raise WorldError(str(path_file), "(file)", f"missing: world {n} has no path file")
            read_barn_path(path_file)
            shutil.copyfile(path_file, building / "path_files" / path_file.name)
        for folder in (source, *worlds.parents):
            if (folder / "LICENSE").is_file():
                shutil.copyfile(folder / "LICENSE", building / "LICENSE")
                break
        if out.exists():
            shutil.rmtree(out)
        building.rename(out)
    finally:
        if building.exists():
            shutil.rmtree(building)
    return len(numbers)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m turnpoint_jax.barn_convert",
        description="Rebuild the BARN data folder (cylinders/, path_files/, LICENSE) from a clone of the "
        "BARN Challenge repository.",
    )
    parser.add_argument("source", metavar="SOURCE", help="the clone, or its jackal_helper/worlds/BARN folder")
    parser.add_argument("out", metavar="OUT", help="the data folder to write")
    parser.add_argument("--force", action="store_true", help="replace OUT if it exists")
    args = parser.parse_args(argv)
    try:
        count = convert_barn(args.source, args.out, force=args.force)
    except WorldError as e:
        print(f"barn_convert: error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {count} worlds to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
