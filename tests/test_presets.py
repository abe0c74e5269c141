"""Gains presets: the built-in readings of Table 1, packaged preset files with their provenance, and the
``turnpoint gains`` command. Packaged files are tested in a temporary folder ($TURNPOINT_PRESETS), so
these tests hold before and after the tuned ``default`` preset ships.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from turnpoint_jax import cli
from turnpoint_jax.gains_io import DEFAULT_GAINS, PRESETS, GainsError, gains_to_dict, load_gains
from turnpoint_jax.presets import (
    PACKAGED_FOLDER,
    PRESETS_ENV,
    PROVENANCE_KEYS,
    find_preset,
    get_preset,
    list_presets,
    load_preset_file,
    make_provenance,
    packaged_names,
    preset_folder,
    preset_names,
    save_preset,
)
from turnpoint_jax.types import PAPER_SETTINGS, Gains, SimConfig

# Table 1 (docs/method-notes.md, table row 5) and its two unit readings of k2 [1/length^2], k3 and k4
# [1/length].
TABLE_1 = {
    "k1": 1.0,
    "k2": 0.3,
    "k3": 0.1,
    "k4": 0.4,
    "Vmax": 0.33,
    "Ki": 0.538,
    "Ka": 7.97,
    "Kg": 0.7,
    "Kd": 7.97,
    "Ktp": 1.0,
    "Kdc": 9.21,
    "RD": 0.4,
}
READINGS = {
    "paper": TABLE_1,
    "paper-dm": {**TABLE_1, "k2": 0.3 / 0.1**2, "k3": 0.1 / 0.1, "k4": 0.4 / 0.1},
    "paper-cm": {**TABLE_1, "k2": 0.3 / 0.01**2, "k3": 0.1 / 0.01, "k4": 0.4 / 0.01},
}
TUNED = {**TABLE_1, "k2": 12.5, "k3": 0.75, "k4": 6.0, "Kdc": 5.5, "RD": 0.55}  # made-up test values


def call(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


def provenance(**changes):
    d = make_provenance(
        command="turnpoint tune random:256:seed=1 --validate random:128:seed=2 --steps 400",
        training_suites=["random:256:seed=1", "utrap:64:seed=1"],
        validation_suites=["random:128:seed=2"],
        validation={"success_rate": 0.71, "collision_rate": 0.2},
        cfg=SimConfig.create(side_guard=0.37, corridor_margin=0.013),
        date="2025-01-31",
        seed=1,
    )
    d.update(changes)
    return d


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """A preset folder with one valid preset "tuned", read instead of the packaged one."""
    monkeypatch.setenv(PRESETS_ENV, str(tmp_path))
    save_preset(
        Gains.from_dict(TUNED),
        tmp_path / "tuned.json",
        description="tuned for the test on random and U-trap worlds",
        provenance=provenance(),
    )
    return tmp_path


@pytest.mark.parametrize("name", list(READINGS))
def test_builtin_presets_are_table_1_under_each_reading(name):
    got = gains_to_dict(load_gains(name))
    assert got == pytest.approx(READINGS[name], rel=1e-6)
    preset = get_preset(name)
    assert preset.source == "built-in" and preset.description and preset.provenance["source"]


def test_default_gains_name_a_preset_that_loads():
    assert DEFAULT_GAINS in preset_names()
    assert find_preset(DEFAULT_GAINS) is not None
    # Against the packaged file read as plain JSON: the values load unchanged (float32 round trip).
    on_disk = json.loads((PACKAGED_FOLDER / f"{DEFAULT_GAINS}.json").read_text(encoding="utf-8"))["gains"]
    loaded = gains_to_dict(load_gains(DEFAULT_GAINS))
    for name, value in on_disk.items():
        if name != "robot":
            assert loaded[name] == pytest.approx(value, rel=1e-6), name


def test_folder_comes_from_the_argument_then_the_environment(tmp_path, monkeypatch):
    monkeypatch.delenv(PRESETS_ENV, raising=False)
    assert preset_folder() == PACKAGED_FOLDER
    monkeypatch.setenv(PRESETS_ENV, str(tmp_path))
    assert preset_folder() == tmp_path
    assert preset_folder(tmp_path / "x") == tmp_path / "x"
    assert packaged_names() == [] and preset_names() == list(PRESETS)


def test_save_then_load_gives_the_same_values_and_provenance(folder):
    preset = load_preset_file(folder / "tuned.json")
    assert preset.name == "tuned"
    assert gains_to_dict(preset.gains) == pytest.approx(TUNED, rel=1e-7)
    # float32 values are written at their shortest: 0.33, not 0.33000001.
    assert json.loads((folder / "tuned.json").read_text())["gains"]["Vmax"] == 0.33
    assert preset.provenance == json.loads(json.dumps(provenance()))
    # Saved again from what was read: the same file.
    save_preset(
        preset.gains,
        folder / "again.json",
        description=preset.description,
        provenance=preset.provenance,
    )
    assert (folder / "again.json").read_text() == (folder / "tuned.json").read_text()


def test_packaged_loader_reads_the_provenance(folder):
    assert preset_names() == [*PRESETS, "tuned"]
    preset = find_preset("tuned")
    assert preset is not None and preset.source == str(folder / "tuned.json")
    p = preset.provenance
    assert set(PROVENANCE_KEYS) <= set(p)
    assert p["command"].startswith("turnpoint tune")
    assert p["training_suites"] == ["random:256:seed=1", "utrap:64:seed=1"]
    assert p["validation_suites"] == ["random:128:seed=2"]
    assert p["validation"]["success_rate"] == 0.71 and p["date"] == "2025-01-31" and p["seed"] == 1
    # The planner settings the gains were tuned with, by field.
    assert p["settings"] == {**SimConfig().settings(), "side_guard": 0.37, "corridor_margin": 0.013}
    assert set(p["settings"]) == set(PAPER_SETTINGS)
    assert gains_to_dict(load_gains("tuned")) == gains_to_dict(preset.gains)
    assert [x.name for x in list_presets()] == preset_names()


def test_make_provenance_records_the_default_settings_and_today():
    p = make_provenance(
        command=["turnpoint", "tune", "x"],
        training_suites=["a"],
        validation_suites=["b"],
        validation={},
    )
    assert p["command"] == "turnpoint tune x"
    assert p["settings"] == SimConfig().settings()
    assert len(p["date"]) == 10 and p["date"][4] == "-"


def test_a_preset_file_is_also_accepted_as_a_gains_file(folder, tmp_path_factory):
    elsewhere = tmp_path_factory.mktemp("other") / "candidate.json"
    elsewhere.write_text((folder / "tuned.json").read_text())
    assert gains_to_dict(load_gains(str(elsewhere))) == gains_to_dict(Gains.from_dict(TUNED))


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda d: d.pop("provenance"), "provenance"),
        (lambda d: d["provenance"].pop("command"), "provenance.command"),
        (lambda d: d["provenance"].update(date=20250131), "provenance.date"),
        (lambda d: d["provenance"].update(training_suites=[]), "provenance.training_suites"),
        (lambda d: d["provenance"].update(validation_suites=["ok", 3]), "provenance.validation_suites[1]"),
        (lambda d: d["provenance"].update(settings=None), "provenance.settings"),
        (lambda d: d["gains"].update(k1=-1.0), "gains.k1"),
        (lambda d: d["gains"].pop("RD"), "gains.RD"),
        (lambda d: d.update(description=""), "description"),
        (lambda d: d.update(notes="x"), "notes"),
    ],
    ids=[
        "no-provenance",
        "no-command",
        "date-not-text",
        "no-training-suite",
        "suite-not-text",
        "settings-null",
        "bad-gain",
        "missing-gain",
        "empty-description",
        "unknown-key",
    ],
)
def test_invalid_preset_files_are_one_line_errors(folder, change, field):
    d = json.loads((folder / "tuned.json").read_text())
    change(d)
    (folder / "broken.json").write_text(json.dumps(d))
    with pytest.raises(GainsError) as e:
        load_gains("broken")
    assert str(e.value).startswith(f"{folder / 'broken.json'}: {field}: ")
    code, out, err = call(["gains", "show", "broken"])
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "broken.json" in err and field in err


def test_save_preset_refuses_to_overwrite_and_checks_first(folder):
    with pytest.raises(FileExistsError):
        save_preset(Gains.paper(), folder / "tuned.json", description="x", provenance=provenance())
    with pytest.raises(GainsError, match="provenance.validation"):
        save_preset(
            Gains.paper(), folder / "new.json", description="x", provenance=provenance(validation=[1])
        )
    assert not (folder / "new.json").exists()
    assert gains_to_dict(load_gains("tuned")) == gains_to_dict(Gains.from_dict(TUNED))


def test_unknown_preset_lists_the_presets(folder):
    code, _, err = call(["gains", "show", "tunde"])
    assert code == 2 and "tunde" in err and "paper-dm" in err and "tuned" in err


# ---------------------------------------------------------------------------------------------
# The gains command.


def test_gains_lists_every_preset_with_its_description(folder):
    code, out, _ = call(["gains"])
    assert code == 0
    lines = out.splitlines()
    for name in [*PRESETS, "tuned"]:
        assert any(line.split()[0] == name for line in lines), name
    tuned = next(line for line in lines if line.startswith("tuned"))
    assert "tuned for the test on random and U-trap worlds" in tuned
    # The test folder replaces the packaged presets, so the packaged default is listed only if built in.
    marked = [line for line in lines if line and line.split()[0] == DEFAULT_GAINS]
    assert all("(default)" in line for line in marked)
    assert not any("(default)" in line for line in lines if line and line.split()[0] != DEFAULT_GAINS)


def test_gains_show_prints_values_and_provenance(folder):
    code, out, _ = call(["gains", "show", "tuned"])
    assert code == 0
    assert "k2   = 12.5" in out and "RD   = 0.55" in out and "[1/m^2]" in out
    assert "provenance" in out
    assert "turnpoint tune random:256:seed=1 --validate random:128:seed=2 --steps 400" in out
    assert "random:256:seed=1 utrap:64:seed=1" in out and "2025-01-31" in out
    assert '"side_guard": 0.37' in out
    # Tuned with settings other than today's defaults: said so.
    assert "differ" in out and "side_guard" in out.splitlines()[-1]


def test_gains_show_json_is_a_plain_gains_file(folder, tmp_path_factory):
    code, out, _ = call(["gains", "show", "tuned", "--json"])
    assert code == 0
    assert set(json.loads(out)) == set(Gains._fields)
    path = tmp_path_factory.mktemp("g") / "g.json"
    path.write_text(out)
    assert gains_to_dict(load_gains(str(path))) == gains_to_dict(Gains.from_dict(TUNED))


def test_gains_show_of_a_builtin_prints_its_source():
    code, out, _ = call(["gains", "show", "paper-cm"])
    assert code == 0 and "k2   = 3000" in out and "centimetres" in out


def test_omitting_gains_uses_the_default_through_the_cli(tmp_path):
    # An empty room, 0.5 s horizon: a short recorded run is enough to see what was used.
    world = tmp_path / "room.json"
    world.write_text(
        json.dumps({"name": "room", "bounds": [0, 0, 4, 3], "start": [0.6, 1.5, 0.0], "goal": [3.4, 1.5]})
    )
    out_json = tmp_path / "out.json"
    code, out, err = call(["run", str(world), "--max-time", "0.5", "--json", str(out_json)])
    assert code == 0, err
    report = json.loads(out_json.read_text())
    assert report["config"]["gains"] == DEFAULT_GAINS
    assert report["gains"] == gains_to_dict(load_gains(DEFAULT_GAINS))
    assert report["config"]["settings"] == SimConfig().settings()
    rows = [line.split() for line in out.splitlines()]
    assert ["gains", DEFAULT_GAINS] in rows and ["settings", "default"] in rows


def test_packaged_preset_files_are_valid():
    # Whatever ships in the package (nothing, or the tuned default) loads, with its settings recorded.
    for name in packaged_names(PACKAGED_FOLDER):
        preset = load_preset_file(Path(PACKAGED_FOLDER) / f"{name}.json")
        assert set(preset.provenance["settings"]) == set(PAPER_SETTINGS), name
        assert name not in PRESETS, name


# ---------------------------------------------------------------------------------------------
# Gains that name the planner settings they run with (the gains object's "settings").


def test_format_settings_reads_back_and_takes_the_nearer_set():
    from turnpoint_jax.turning_point import format_settings, parse_settings

    cases = {
        "default": "default",
        "paper": "paper",
        "default,passage_margin=0.05": "default,passage_margin=0.05",
        "paper,corridor_margin=0.05": "paper,corridor_margin=0.05",  # one field from paper, six from default
        "default,side_guard=off,turn_hold=0.125": "default,side_guard=off,turn_hold=0.125",
    }
    for text, expected in cases.items():
        values = parse_settings(text)
        assert format_settings(values) == expected
        assert parse_settings(format_settings(values)) == values
    odd = {**SimConfig().settings(), "clearance_brake": 0.1 + 0.2}  # not a short decimal
    assert parse_settings(format_settings(odd)) == odd


@pytest.mark.parametrize(
    ("value", "problem"),
    [
        (3, "expected settings such as"),
        ("papr", "unknown settings 'papr'"),
        ("default,side_guard=-1", "side_guard"),
    ],
)
def test_a_bad_settings_key_in_gains_is_one_error(tmp_path, value, problem):
    path = tmp_path / "g.json"
    path.write_text(json.dumps({**TUNED, "settings": value}))
    with pytest.raises(GainsError) as info:
        load_gains(str(path))
    assert str(info.value).startswith(f"{path}: settings: ") and problem in str(info.value)


def test_gains_that_name_settings_run_with_them_unless_settings_is_given(tmp_path, monkeypatch):
    """A preset whose gains name their settings (as the barn preset does) runs with them when --settings is
    not given, and a tuning run records its own settings in its gains file only when they are not the
    default ones; --settings on the command line wins."""
    from optimise.tune import settings_text
    from turnpoint_jax.gains_io import load_gains_settings
    from turnpoint_jax.turning_point import parse_settings

    presets = tmp_path / "presets"
    presets.mkdir()
    text = "default,passage_margin=0.05,side_guard=off"
    save_preset(
        Gains.from_dict(TUNED), presets / "narrow.json", description="made up", provenance=provenance(),
        settings=text,
    )  # fmt: skip
    monkeypatch.setenv(PRESETS_ENV, str(presets))
    assert get_preset("narrow").settings == text and load_gains_settings("narrow") == text
    assert load_gains_settings("paper-dm") is None and load_gains_settings(DEFAULT_GAINS) is None
    assert settings_text(SimConfig()) is None
    assert settings_text(SimConfig().replace(**parse_settings(text))) == text
    code, out, _ = call(["gains", "show", "narrow"])
    assert code == 0 and f"runs with --settings {text} (unless --settings is given)" in out

    # The room of test_omitting_gains_uses_the_default_through_the_cli.
    world = tmp_path / "room.json"
    world.write_text(
        json.dumps({"name": "room", "bounds": [0, 0, 4, 3], "start": [0.6, 1.5, 0.0], "goal": [3.4, 1.5]})
    )
    for extra, expected, shown in (
        ([], parse_settings(text), text),
        (["--settings", "default"], SimConfig().settings(), "default"),
    ):
        out_json = tmp_path / f"out{len(extra)}.json"
        argv = ["run", str(world), "--gains", "narrow", "--max-time", "0.5", "--json", str(out_json), *extra]
        code, out, err = call(argv)
        assert code == 0, err
        assert json.loads(out_json.read_text())["config"]["settings"] == expected
        assert ["settings", shown] in [line.split() for line in out.splitlines()]
