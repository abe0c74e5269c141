"""Named gains presets: the readings of Table 1 built in, and packaged JSON files with their provenance.

The built-in presets (``paper``, ``paper-dm``, ``paper-cm``; ``turnpoint_jax.gains_format.PRESETS``) are
Table 1 of the paper under three unit readings (docs/method-notes.md, table row 5). Any other preset is a
file ``NAME.json`` in this folder (``default``, once this project's tuner has produced it), one JSON
object::

    {"description": "one line for 'turnpoint gains'",
     "gains": {"k1": ..., "k2": ..., ...},            # every field of Gains, as in a gains file (and
                                                    # optionally "robot" and "settings")
     "provenance": {
        "command": "the exact command that produced the gains",
        "date": "YYYY-MM-DD",
        "training_suites": ["random:512:seed=1", ...],
        "validation_suites": ["random:256:seed=2", ...],
        "validation": {...},                        # figures measured on the validation suites
        "settings": {...},                          # planner settings used, SimConfig().settings()
        ...}}                                       # any further facts (seeds, versions)

``make_provenance`` builds the provenance object and ``save_preset`` writes a checked file atomically.
The folder read is this package's own; ``$TURNPOINT_PRESETS`` names another one (to try a preset
before packaging it, and for tests), and every function also takes a ``folder`` argument.
Every problem with a preset file raises ``GainsError`` with one line ``"<file>: <field>: <problem>"``.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from turnpoint_jax.files import atomic_write_text, read_json_file
from turnpoint_jax.gains_format import (
    PRESET_DESCRIPTIONS,
    PRESETS,
    ROBOT_KEY,
    SETTINGS_KEY,
    GainsError,
    gains_from_dict,
    gains_robot,
    gains_settings,
    gains_to_dict,
)
from turnpoint_jax.types import Gains, SimConfig

#: Environment variable naming a folder of preset files read instead of the packaged one.
PRESETS_ENV = "TURNPOINT_PRESETS"
#: The packaged presets (installed with the wheel).
PACKAGED_FOLDER = Path(__file__).resolve().parent

#: Keys of a preset file, and those its provenance must hold (with their JSON types).
PRESET_KEYS = ("description", "gains", "provenance")
PROVENANCE_KEYS: dict[str, type] = {
    "command": str,
    "date": str,
    "training_suites": list,
    "validation_suites": list,
    "validation": dict,
    "settings": dict,
}

_NAME = re.compile(r"^[a-z0-9][a-z0-9_-]*$")

#: Where the built-in presets come from (the paper's Table 1; docs/method-notes.md, table row 5).
BUILTIN_PROVENANCE: dict[str, dict[str, Any]] = {
    "paper": {
        "source": "Table 1 of Hong & Park (2011), every value read in SI units",
        "reading": "k2 [1/m^2], k3 and k4 [1/m] as printed; fails on most worlds (docs/method-notes.md)",
    },
    "paper-dm": {
        "source": "Table 1 of Hong & Park (2011), the controller's lengths in decimetres",
        "reading": "k2 = 0.3 / (0.1 m)^2 = 30, k3 = 0.1 / 0.1 m = 1, k4 = 4; the rest as printed",
    },
    "paper-cm": {
        "source": "Table 1 of Hong & Park (2011), the controller's lengths in centimetres",
        "reading": "k2 = 0.3 / (0.01 m)^2 = 3000, k3 = 10, k4 = 40; the rest as printed",
    },
}


@dataclasses.dataclass(frozen=True)
class Preset:
    """One named set of gains and where it came from."""

    name: str
    description: str  # one line
    gains: Gains
    provenance: dict[str, Any]  # JSON-like facts: the command, suites, date, figures, settings
    source: str  # the file it was read from, or "built-in"
    robot: str | None = None  # the robot profile the gains were tuned for (the gains object's "robot")
    settings: str | None = None  # planner settings to run them with (the gains object's "settings")


def preset_folder(folder: str | os.PathLike | None = None) -> Path:
    """The folder of preset files: ``folder``, else ``$TURNPOINT_PRESETS``, else the packaged one.

    Raises:
        GainsError: ``$TURNPOINT_PRESETS`` is set to something that is not a folder.
    """
    if folder is not None:
        return Path(folder)
    env = os.environ.get(PRESETS_ENV)
    if env and not Path(env).is_dir():
        raise GainsError(f"${PRESETS_ENV}", "(folder)", f"{env}: not a folder of preset files")
    return Path(env) if env else PACKAGED_FOLDER


def packaged_names(folder: str | os.PathLike | None = None) -> list[str]:
    """Names of the preset files in the folder (``NAME.json``), sorted; none if the folder is missing."""
    path = preset_folder(folder)
    if not path.is_dir():
        return []
    return sorted(p.stem for p in path.glob("*.json") if p.is_file() and not p.name.startswith("."))


def preset_names(folder: str | os.PathLike | None = None) -> list[str]:
    """Every preset name: the built-in ones, then the packaged files not shadowed by one."""
    return [*PRESETS, *(n for n in packaged_names(folder) if n not in PRESETS)]


def _type_name(value: Any) -> str:
    names = {bool: "a boolean", str: "a string", list: "an array", dict: "an object"}
    return "null" if value is None else names.get(type(value), type(value).__name__)


def check_provenance(provenance: Any, source: str) -> dict[str, Any]:
    """Check a provenance object: an object with at least ``PROVENANCE_KEYS``, suites as strings.

    Raises:
        GainsError: a missing key or a value of the wrong type.
    """
    if not isinstance(provenance, dict):
        raise GainsError(source, "provenance", f"expected an object, got {_type_name(provenance)}")
    for key, kind in PROVENANCE_KEYS.items():
        if key not in provenance:
            raise GainsError(
                source, f"provenance.{key}", f"missing key (provenance needs {', '.join(PROVENANCE_KEYS)})"
            )
        value = provenance[key]
        if not isinstance(value, kind) or isinstance(value, bool):
            raise GainsError(
                source, f"provenance.{key}", f"expected {_type_name(kind())}, got {_type_name(value)}"
            )
        if kind is str and not value.strip():
            raise GainsError(source, f"provenance.{key}", "is empty")
    for key in ("training_suites", "validation_suites"):
        suites = provenance[key]
        if not suites:
            raise GainsError(source, f"provenance.{key}", "names no suite")
        for i, suite in enumerate(suites):
            if not isinstance(suite, str) or not suite:
                raise GainsError(source, f"provenance.{key}[{i}]", f"expected a suite, got {suite!r}")
    return provenance


def preset_from_dict(d: Any, name: str, source: str) -> Preset:
    """Validate a preset object (``{"description", "gains", "provenance"}``) and build the ``Preset``.

    Raises:
        GainsError: not an object, unknown or missing keys, invalid gains or provenance.
    """
    if not isinstance(d, dict):
        raise GainsError(source, "(top level)", f"expected an object, got {_type_name(d)}")
    for key in d:
        if key not in PRESET_KEYS:
            raise GainsError(source, str(key), f"unknown key (a preset holds {', '.join(PRESET_KEYS)})")
    for key in PRESET_KEYS:
        if key not in d:
            raise GainsError(source, key, f"missing key (a preset holds {', '.join(PRESET_KEYS)})")
    description = d["description"]
    if not isinstance(description, str) or not description.strip() or "\n" in description:
        raise GainsError(source, "description", "expected one non-empty line of text")
    if not isinstance(d["gains"], dict):
        raise GainsError(source, "gains", f"expected an object, got {_type_name(d['gains'])}")
    try:
        gains = gains_from_dict(d["gains"], source=source)
    except GainsError as e:
        raise GainsError(source, f"gains.{e.field}", e.problem) from None
    provenance = check_provenance(d["provenance"], source)
    return Preset(
        name=name,
        description=description,
        gains=gains,
        provenance=provenance,
        source=source,
        robot=gains_robot(d["gains"], source),
        settings=gains_settings(d["gains"], source),
    )


def is_preset_object(d: Any) -> bool:
    """A JSON value that is a preset (an object with a "gains" object) rather than a plain gains file."""
    return isinstance(d, dict) and isinstance(d.get("gains"), dict)


def is_preset_file(path: str | os.PathLike) -> bool:
    """The file holds a preset object; False for a plain gains file and for unreadable or malformed JSON
    (which the gains-file reader then reports)."""
    try:
        return is_preset_object(read_json_file(path, GainsError, allow_constants=False))
    except GainsError:
        return False


def load_preset_file(path: str | os.PathLike, name: str | None = None) -> Preset:
    """Read and validate one preset file (its name: the file's stem unless given).

    Raises:
        GainsError: unreadable file, malformed JSON, or an invalid preset.
    """
    path = Path(path)
    data = read_json_file(path, GainsError, allow_constants=False)
    return preset_from_dict(data, name if name is not None else path.stem, str(path))


def _builtin(name: str) -> Preset:
    return Preset(
        name=name,
        description=PRESET_DESCRIPTIONS.get(name, ""),
        gains=PRESETS[name](),
        provenance=dict(BUILTIN_PROVENANCE.get(name, {})),
        source="built-in",
    )


def find_preset(name: str, folder: str | os.PathLike | None = None) -> Preset | None:
    """The preset called ``name`` (built-in first, then ``NAME.json`` in the folder), or None.

    Raises:
        GainsError: the preset file exists but is invalid.
    """
    if name in PRESETS:
        return _builtin(name)
    if not _NAME.match(name):
        return None
    path = preset_folder(folder) / f"{name}.json"
    if not path.is_file():
        return None
    return load_preset_file(path, name)


def get_preset(name: str, folder: str | os.PathLike | None = None) -> Preset:
    """Like ``find_preset``, but an unknown name raises ``GainsError`` listing the presets."""
    preset = find_preset(name, folder)
    if preset is None:
        raise GainsError(name, "(preset)", f"no such preset (presets: {', '.join(preset_names(folder))})")
    return preset


def list_presets(folder: str | os.PathLike | None = None) -> list[Preset]:
    """Every preset, built-in ones first, each packaged file validated."""
    return [get_preset(name, folder) for name in preset_names(folder)]


def provenance_text(provenance: dict[str, Any]) -> str:
    """A preset's provenance as indented ``key  value`` lines under a ``provenance`` heading.

    Lists are joined with spaces and objects written as compact JSON. Recorded planner settings that
    differ from the current defaults (``SimConfig().settings()``) get a note naming the differences.
    """
    width = max(len(str(k)) for k in provenance)
    lines = ["provenance"]
    for key, value in provenance.items():
        if isinstance(value, list):
            text = " ".join(str(v) for v in value)
        elif isinstance(value, dict):
            text = json.dumps(value, separators=(", ", ": "))
        else:
            text = str(value)
        lines.append(f"  {str(key).ljust(width)}  {text}")
    recorded = provenance.get("settings")
    if isinstance(recorded, dict):
        current = SimConfig().settings()
        differ = [k for k in current if k in recorded and recorded[k] != current[k]]
        differ += [k for k in recorded if k not in current]
        if differ:
            lines.append(f"  note: the current default settings differ in {', '.join(differ)}")
    return "\n".join(lines) + "\n"


def make_provenance(
    *,
    command: str | Sequence[str],
    training_suites: Sequence[str],
    validation_suites: Sequence[str],
    validation: dict[str, Any],
    cfg: SimConfig | None = None,
    date: str | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """The provenance object of a preset: what produced the gains, on what, when, and how well.

    Args:
      command: the exact command line (a string, or its words, joined with spaces).
      training_suites, validation_suites: the world arguments trained and validated on.
      validation: figures measured on the validation suites (success rate, ...).
      cfg: the configuration the gains were tuned with; its planner settings (``SimConfig.settings``) are
        recorded (default: ``SimConfig()``'s, the default settings).
      date: ISO date (default: today, UTC).
      extra: any further JSON-able facts (seed, versions, ...).

    Returns:
      A dict with ``PROVENANCE_KEYS`` and ``extra``, checked by ``check_provenance``.
    """
    cfg = SimConfig() if cfg is None else cfg
    if not isinstance(command, str):
        command = " ".join(command)
    provenance = {
        "command": command,
        "date": date if date is not None else datetime.datetime.now(datetime.UTC).date().isoformat(),
        "training_suites": list(training_suites),
        "validation_suites": list(validation_suites),
        "validation": dict(validation),
        "settings": cfg.settings(),
        **extra,
    }
    return check_provenance(provenance, "<provenance>")


def format_preset_json(
    gains: Gains,
    *,
    description: str,
    provenance: dict[str, Any],
    robot: str | None = None,
    settings: str | None = None,
) -> str:
    """A preset file's text, checked to load back (``load_preset_file``) to the same gains; ``robot``
    names the robot profile they were tuned for, ``settings`` the planner settings to run them with (a
    ``--settings`` text; None: the default settings).

    Raises:
        GainsError: invalid gains, description or provenance, or provenance that is not JSON.
    """
    values: dict[str, Any] = dict(gains_to_dict(gains))
    if robot is not None:
        values[ROBOT_KEY] = robot
    if settings is not None:
        values[SETTINGS_KEY] = settings
    d = {"description": description, "gains": values, "provenance": provenance}
    try:
        text = json.dumps(d, indent=2, allow_nan=False) + "\n"
    except (TypeError, ValueError) as e:
        raise GainsError("<preset>", "provenance", f"not JSON: {e}") from None
    preset_from_dict(json.loads(text), "<preset>", "<preset>")
    return text


def save_preset(
    gains: Gains,
    path: str | os.PathLike,
    *,
    description: str,
    provenance: dict[str, Any],
    force: bool = False,
    robot: str | None = None,
    settings: str | None = None,
) -> None:
    """Write a preset file atomically after checking that it loads back (``robot``, ``settings``: as
    ``format_preset_json``).

    Raises:
        FileExistsError: ``path`` exists and ``force`` is False.
        GainsError: invalid gains, description or provenance (nothing is written).
    """
    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path}: exists (pass force=True to overwrite)")
    try:
        text = format_preset_json(
            gains, description=description, provenance=provenance, robot=robot, settings=settings
        )
    except GainsError as e:
        raise GainsError(str(path), e.field, e.problem) from None
    atomic_write_text(path, text, force=force)
