"""The eval journal: finished worlds saved as they finish, so that an interrupted eval can resume.

An eval that writes ``--json OUT.json`` (or only ``--csv OUT.csv``) keeps ``OUT.json.journal`` beside it
while it runs: an append-only file of JSON lines,

- line 1, the header: ``{"journal": "turnpoint-eval", "version": 1, "fingerprint": F, "worlds": N}``,
  where ``F`` is the SHA-256 of everything that decides the results (every world's geometry, label
  and meta, in order; the gains; every ``SimConfig`` field; whether shortest paths are computed; the
  float width), so that resuming a different run is refused;
- then one line per finished rollout ``{"i": INDEX, "result": {field: value, ...}}`` (every ``Result``
  field, floats written exactly) and one per finished shortest path ``{"i": INDEX, "shortest": M}``
  (``Infinity`` for an unreachable goal);
- at the end, one line ``{"output": PATH}`` (the absolute path) before each final output is written. An
  output file that existed when the run began was refused without ``--force``, so a file at such a path
  is this run's own; ``--resume`` may write it again, and refuses any other existing file.

Lines are flushed and fsynced after every batch of finished worlds. A process killed at any moment, even
by SIGKILL, leaves at most a torn last line, which is ignored (and cut off before appending). Resuming
reads the journal, recomputes nothing it holds, and gives the same results as an uninterrupted run; the
journal is deleted once the final outputs are written.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from turnpoint_jax.files import InputError
from turnpoint_jax.types import ROBOT_NOISE, Result

MAGIC = "turnpoint-eval"
VERSION = 1
SUFFIX = ".journal"


class JournalError(InputError):
    """A journal that cannot be used; one line ``"<file>: (journal): <problem>"``."""


def journal_path(output: str | os.PathLike) -> Path:
    """Where the journal of an eval writing ``output`` lives: ``output`` + ``.journal``."""
    return Path(f"{output}{SUFFIX}")


def _feed_array(h, a: Any) -> None:
    a = np.ascontiguousarray(np.asarray(a, np.float64))
    h.update(repr(a.shape).encode())
    h.update(a.tobytes())


# The robot's noise fields came after journals were first written; off (0) they are left out of the
# fingerprint, so that a noise-free run's journal keeps the fingerprint it had before and still resumes.


def run_fingerprint(entries: Sequence[tuple[str, Any]], gains: Any, cfg: Any, *, shortest: bool) -> str:
    """SHA-256 (hex) of what decides an eval's results.

    Args:
      entries: (suite label, ``WorldSpec``) of every world, in evaluation order.
      gains: the ``Gains``.
      cfg: the base ``SimConfig`` (every field of every part counts, by name: ``SimConfig.flat``).
      shortest: whether shortest paths are computed.
    """
    import jax

    h = hashlib.sha256()
    head = {
        "version": VERSION,
        "x64": bool(jax.config.jax_enable_x64),
        "gains": [float(np.asarray(g)) for g in gains],
        "config": {k: repr(v) for k, v in sorted(cfg.flat().items()) if not (k in ROBOT_NOISE and v == 0.0)},
        "shortest": bool(shortest),
        "worlds": len(entries),
    }
    h.update(json.dumps(head, sort_keys=True).encode())
    for label, spec in entries:
        h.update(json.dumps([label, spec.name, spec.source, spec.meta], sort_keys=True).encode())
        for a in (spec.bounds, spec.start, spec.goal, spec.goal_radius, spec.circles, spec.walls):
            _feed_array(h, a)
        h.update(str(len(spec.obstacles)).encode())
        for v in spec.obstacles:
            _feed_array(h, v)
    return h.hexdigest()


def _plain(a: np.ndarray) -> Any:
    """A ``Result`` leaf as JSON: bools, ints and floats (floats exactly, inf and NaN as JSON constants)."""
    return np.asarray(a).tolist()


def _float_dtype():
    import jax

    return np.float64 if jax.config.jax_enable_x64 else np.float32


#: What each ``Result`` field holds in a journal line: "bool", "count" (an int >= 0), "float" (a number,
#: infinity and NaN included) or "pose" (a list of three of them).
_KINDS = {
    "reached": "bool",
    "collided": "bool",
    "timed_out": "bool",
    "time_to_goal": "float",
    "steps": "count",
    "path_length": "float",
    "mean_speed": "float",
    "min_clearance": "float",
    "final_pose": "pose",
    "turning_steps": "count",
    "local_minimum_steps": "count",
    "local_minima": "count",
    "escapes": "count",
    "turning_points": "count",
    "angular_accel": "float",
}
assert set(_KINDS) == set(Result._fields)


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _leaf(name: str, value: Any) -> np.ndarray:
    """Inverse of ``_plain`` for field ``name``: the leaf with the dtype the rollout gives it.

    Raises:
        ValueError: the value is not of the field's kind (the message says which kind).
    """
    kind = _KINDS[name]
    if kind == "bool":
        if not isinstance(value, bool):
            raise ValueError("expected true or false")
        return np.asarray(value)
    if kind == "count":
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**31:
            raise ValueError("expected a whole number from 0 to 2**31 - 1")
        return np.asarray(value, np.int32)
    if kind == "pose":
        if not isinstance(value, list) or len(value) != 3 or not all(map(_is_number, value)):
            raise ValueError("expected a list of 3 numbers")
    elif not _is_number(value):
        raise ValueError("expected a number")
    return np.asarray(value, _float_dtype())


def output_key(path: str | os.PathLike) -> str:
    """How an output is named in an ``{"output": ...}`` line: its absolute, resolved path."""
    return str(Path(path).resolve())


def recorded_outputs(path: str | os.PathLike) -> set[str]:
    """The outputs a journal's ``{"output": ...}`` lines name (``output_key`` form); empty without any.

    A quick reading for the checks made before simulating: the lines are not validated here (resuming
    does that, before anything is written).
    """
    found = set()
    try:
        lines = Path(path).read_bytes().split(b"\n")
    except OSError:
        return found
    for raw in lines:
        try:
            record = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            continue
        if isinstance(record, dict) and isinstance(record.get("output"), str):
            found.add(record["output"])
    return found


class EvalJournal:
    """An open journal (see the module docstring); ``results``, ``lengths`` and ``outputs`` hold what it
    has saved."""

    def __init__(self, path: Path, fingerprint: str, worlds: int, *, resume: bool, force: bool):
        self.path = Path(path)
        self.results: dict[int, Result] = {}
        self.lengths: dict[int, float] = {}
        self.outputs: set[str] = set()
        header = {"journal": MAGIC, "version": VERSION, "fingerprint": fingerprint, "worlds": worlds}
        if self.path.exists() and resume:
            keep = self._read(fingerprint, worlds)
            with open(self.path, "r+b") as f:  # drop a torn last line before appending
                f.truncate(keep)
            self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 (held open while running)
        elif self.path.exists() and not force:
            raise JournalError(
                str(self.path),
                "(journal)",
                "an interrupted eval left this journal: continue it with --resume, "
                "or start over with --force",
            )
        else:
            self._file = open(self.path, "w", encoding="utf-8")  # noqa: SIM115
            self._write(header)
            self.commit()

    # -- reading --------------------------------------------------------------------------------

    def _fail(self, problem: str) -> JournalError:
        return JournalError(str(self.path), "(journal)", problem)

    def _read(self, fingerprint: str, worlds: int) -> int:
        """Load the saved records; the byte length of the whole lines to keep.

        The last line is dropped if it has no newline or does not parse (a write cut short); any other
        line that does not parse is an error.
        """
        lines = self.path.read_bytes().split(b"\n")
        whole = lines[:-1]  # the piece after the last newline is empty or torn
        keep = 0
        for number, raw in enumerate(whole, start=1):
            try:
                record = json.loads(raw.decode("utf-8"))
                if not isinstance(record, dict):
                    raise ValueError("not an object")
            except (UnicodeDecodeError, ValueError):
                if number == len(whole) and number > 1:
                    break
                problem = f"line {number} is not a JSON object; delete the journal to start over"
                raise self._fail(problem) from None
            if number == 1:
                if record.get("journal") != MAGIC or record.get("version") != VERSION:
                    raise self._fail("not a turnpoint eval journal (version 1)")
                if record.get("fingerprint") != fingerprint or record.get("worlds") != worlds:
                    raise self._fail(
                        "belongs to a different run (the worlds, gains or settings differ); "
                        "start over with --force"
                    )
            else:
                self._load(record, number, worlds)
            keep += len(raw) + 1
        if keep == 0:
            raise self._fail("has no header line; delete it to start over")
        return keep

    def _load(self, record: dict, number: int, worlds: int) -> None:
        if "output" in record:
            if set(record) != {"output"} or not isinstance(record["output"], str):
                raise self._fail(f"line {number}: bad output record")
            self.outputs.add(record["output"])
            return
        i = record.get("i")
        if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < worlds:
            raise self._fail(f"line {number}: bad world index {i!r}")
        if "result" in record:
            fields = record["result"]
            if not isinstance(fields, dict) or set(fields) != set(Result._fields):
                raise self._fail(f"line {number}: result fields differ from this version's")
            leaves = {}
            for k in Result._fields:
                try:
                    leaves[k] = _leaf(k, fields[k])
                except (ValueError, OverflowError) as e:
                    raise self._fail(f"line {number}: result field {k!r}: {e}") from None
            self.results[i] = Result(**leaves)
        elif "shortest" in record:
            length = record["shortest"]
            try:
                metres = float(length) if _is_number(length) else math.nan
            except OverflowError:  # an integer beyond any float
                metres = math.nan
            if math.isnan(metres) or metres < 0:
                shown = repr(length)[:40]
                raise self._fail(f"line {number}: bad shortest path {shown} (expected a length >= 0)")
            self.lengths[i] = metres
        else:
            raise self._fail(f"line {number}: neither a result nor a shortest path")

    # -- writing --------------------------------------------------------------------------------

    def _write(self, record: dict) -> None:
        self._file.write(json.dumps(record, separators=(",", ":")) + "\n")

    def add_results(self, finished: Iterable[tuple[int, Result]]) -> None:
        """Append finished rollouts (world index, unbatched ``Result``); ``commit`` makes them durable."""
        for i, r in finished:
            self.results[i] = r
            fields = {k: _plain(v) for k, v in zip(Result._fields, r, strict=True)}
            self._write({"i": int(i), "result": fields})

    def add_length(self, i: int, length: float) -> None:
        """Append a world's shortest path length [m] (inf: unreachable)."""
        self.lengths[i] = float(length)
        self._write({"i": int(i), "shortest": float(length)})

    def add_output(self, path: str | os.PathLike) -> None:
        """Record, durably, that the final output ``path`` is about to be written."""
        key = output_key(path)
        self.outputs.add(key)
        if self._file.closed:  # closed after the rollouts (``close``): the journal is kept until the end
            self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115
        self._write({"output": key})
        self.commit()

    def commit(self) -> None:
        """Flush and fsync what was appended."""
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """Close the file, keeping it (an interrupted run)."""
        if not self._file.closed:
            self.commit()
            self._file.close()

    def finish(self) -> None:
        """Close and delete the journal: the final outputs are written."""
        if not self._file.closed:
            self._file.close()
        self.path.unlink(missing_ok=True)
