"""Atomic writes: a failed write leaves the old file whole and no temporary file behind."""

import json

import pytest

from turnpoint_jax.files import DuplicateKeyError, atomic_write, atomic_write_text, reject_duplicate_keys


def test_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path):
    path = tmp_path / "out.json"
    path.write_text("old")

    def boom(f):
        f.write("half")
        raise RuntimeError("killed mid-write")

    with pytest.raises(RuntimeError):
        atomic_write(path, boom, force=True)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_existing_file_needs_force(tmp_path):
    path = tmp_path / "a.txt"
    atomic_write_text(path, "one")
    with pytest.raises(FileExistsError, match="a.txt"):
        atomic_write_text(path, "two")
    atomic_write_text(path, "two", force=True)
    assert path.read_text() == "two"


def test_repeated_json_key_is_refused():
    assert json.loads('{"a": 1, "b": 2}', object_pairs_hook=reject_duplicate_keys) == {"a": 1, "b": 2}
    with pytest.raises(DuplicateKeyError) as err:
        json.loads('{"a": 1, "a": 2}', object_pairs_hook=reject_duplicate_keys)
    assert err.value.key == "a"
