"""The BARN converter (``turnpoint_jax.barn_convert``) against the data folder's own files.

The challenge's Gazebo worlds are not here, so the test writes ``.world`` files in their layout (a
ground plane, one ``unit_cylinder_k`` model per line of the data folder's CSV with its pose and
collision radius, and a saved ``<state>`` block whose poses must not be read) for three worlds, and
checks that the converter gives back the data folder's files byte for byte. The same converter run on a
clone of the challenge's repository at bf5a226 reproduces all 300 worlds of the data folder byte for
byte (the command is in ``docs/data.md``).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from turnpoint_jax.barn import load_barn_world, read_barn_cylinders
from turnpoint_jax.barn_convert import main

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "barn"
WORLDS = (0, 6, 131)

_MODEL = """    <model name='unit_cylinder_{k}'>
      <static>1</static>
      <pose frame=''>{x:.6f} {y:.6f} 0.000000 0.000000 0.000000 0.000000</pose>
      <link name='link'>
        <collision name='collision'>
          <geometry><cylinder><radius>{r:.6f}</radius><length>1</length></cylinder></geometry>
        </collision>
        <visual name='visual'>
          <geometry><cylinder><radius>{r:.6f}</radius><length>1</length></cylinder></geometry>
        </visual>
      </link>
    </model>
"""
_STATE_MODEL = "      <model name='unit_cylinder_{k}'><pose frame=''>9 9 0 0 0 0</pose></model>\n"


def _world_file(cylinders: np.ndarray) -> str:
    models = "".join(_MODEL.format(k=k, x=x, y=y, r=r) for k, (x, y, r) in enumerate(cylinders))
    state = "".join(_STATE_MODEL.format(k=k) for k in range(len(cylinders)))
    return (
        "<sdf version='1.6'>\n  <world name='default'>\n"
        "    <model name='ground_plane'><static>1</static><link name='link'/></model>\n"
        f"{models}    <state world_name='default'>\n{state}    </state>\n  </world>\n</sdf>\n"
    )


@pytest.fixture
def clone(tmp_path) -> Path:
    if not (DATA / "cylinders").is_dir():
        pytest.fail(f"BARN data not found at {DATA} (see docs/data.md)")
    folder = tmp_path / "the-barn-challenge" / "jackal_helper" / "worlds" / "BARN"
    (folder / "path_files").mkdir(parents=True)
    for n in WORLDS:
        cylinders = read_barn_cylinders(DATA / "cylinders" / f"world_{n}_cylinders.csv")
        (folder / f"world_{n}.world").write_text(_world_file(cylinders))
        shutil.copyfile(DATA / "path_files" / f"path_{n}.npy", folder / "path_files" / f"path_{n}.npy")
    shutil.copyfile(DATA / "LICENSE", tmp_path / "the-barn-challenge" / "LICENSE")
    return tmp_path / "the-barn-challenge"


def test_the_converted_folder_is_the_data_folder_byte_for_byte(clone, tmp_path, capsys):
    out = tmp_path / "barn"
    assert main([str(clone), str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {len(WORLDS)} worlds to {out}"
    for n in WORLDS:
        name = f"cylinders/world_{n}_cylinders.csv"
        assert (out / name).read_bytes() == (DATA / name).read_bytes(), name
        name = f"path_files/path_{n}.npy"
        assert (out / name).read_bytes() == (DATA / name).read_bytes(), name
        a, b = load_barn_world(out, n).to_dict(), load_barn_world(DATA, n).to_dict()
        assert a == b
    assert (out / "LICENSE").read_bytes() == (DATA / "LICENSE").read_bytes()


def test_an_existing_folder_or_a_bad_world_is_one_line_and_leaves_the_folder_as_it_was(
    clone, tmp_path, capsys
):
    out = tmp_path / "barn"
    assert main([str(clone), str(out)]) == 0
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    capsys.readouterr()
    assert main([str(clone), str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists, use --force" in err[0]
    world = clone / "jackal_helper" / "worlds" / "BARN" / "world_6.world"
    world.write_text(world.read_text()[:2000])  # cut short: no longer XML
    assert main([str(clone), str(out), "--force"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "world_6.world" in err[0] and "not valid XML" in err[0]
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before  # nothing replaced, nothing half-written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["barn", "the-barn-challenge"]  # no leftovers
    (clone / "jackal_helper" / "worlds" / "BARN" / "path_files" / "path_0.npy").unlink()
    world.write_text(_world_file(read_barn_cylinders(DATA / "cylinders" / "world_6_cylinders.csv")))
    assert main([str(clone), str(out), "--force"]) == 2
    assert "path_0.npy: (file): missing" in capsys.readouterr().err
