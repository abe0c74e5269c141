"""Robot profiles: a robot's body, limits and scanner, described once and named on the command line.

A profile is one JSON object (the built-in ones are ``NAME.json`` files in this folder)::

    {"name": "my-robot",                      # letters, digits, '.', '_' and '-'
     "radius_m": 0.25,                        # [m] the disc the collision test and the planners use
     "v_max_mps": 0.33,                       # [m/s] top speed: the velocity field's Vmax
     "w_max_radps": 1.5,                      # [rad/s] angular speed limit
     "a_max_mps2": 0.5,                       # [m/s^2] linear acceleration limit
     "alpha_max_radps2": 3.0,                 # [rad/s^2] angular acceleration limit
     "dt_s": 0.05,                            # [s] control period
     "scanner": {"beams": 181,                # beams over the field of view
                 "fov_deg": 180.0,            # (0, 360], centred on the heading
                 "max_range_m": 8.0,          # a beam with no return reads this
                 "range_noise_m": 0.0,        # optional: Gaussian range noise (standard deviation)
                 "read_fov_deg": 180.0},      # optional: the front part the planners read
     "v_min_mps": 0.0,                        # optional: lowest linear speed (0: no reversing)
     "command_noise_v_mps": 0.0,              # optional: std of the executed v about the command
     "command_noise_w_radps": 0.0,            # optional: std of the executed w about the command
     "pose_noise_m": 0.0,                     # optional: std of each coordinate of the pose estimate
     "pose_noise_rad": 0.0,                   # optional: std of the pose estimate's heading
     "description": "...", "source": "...",  # optional: one line each, the datasheet it comes from
     "gains": "default"}                      # optional: the gains preset tuned for this robot

Every field is checked; an unknown one (a typo) is refused too. Every problem raises ``RobotError`` with
one line ``"<file>: <field>: <problem>"``.

**Vmax belongs to the robot.** The velocity field's top speed ``Gains.Vmax`` is the robot's ``v_max_mps``:
running a robot sets it in whatever gains are used (``RobotProfile.apply``), as a world's
``meta.robot_profile`` always has; the tuner never tunes it. A gains file records the robot it was tuned
for, and the command line says so on stderr when it is used with another robot.

**Scanners wider than 180 degrees.** The turning-point method is written for a 180-degree scan in front
of the robot (the paper, section 6). A wider scanner is described as it is built; by default the planners
read its front 180 degrees at the scanner's own angular step (``RobotProfile.planner_scanner``), and the
command line says so on stderr. ``scanner.read_fov_deg`` sets how much of it they read, up to all of it
(a full turn included): in scan order from the robot's right round to its left, a full turn cut straight
behind the robot, each side of the cut an edge of the field of view as METHOD.md's reading 8.4 describes
(docs/method-notes.md, 'Scanners wider than 180 degrees').
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import os
import re
from pathlib import Path
from typing import Any

from turnpoint_jax.files import InputError, read_json_file
from turnpoint_jax.types import Robot, Scanner, SimConfig

#: The robot used when none is named: the paper's.
DEFAULT_ROBOT = "gimor"
#: The built-in profiles (installed with the package).
FOLDER = Path(__file__).resolve().parent
#: The method's field of view, in degrees (the paper's 180-degree scanner).
PLANNER_FOV_DEG = 180.0
#: [m] the least R_D - radius the tuner allows: a DRC of radius R_D about a corner keeps the disc this
#: far off it.
MIN_RD_CLEARANCE = 0.05

#: Required number fields: (least value, whether the least value itself is allowed), with their units.
_NUMBERS: dict[str, tuple[float, bool]] = {
    "radius_m": (0.0, False),
    "v_max_mps": (0.0, False),
    "w_max_radps": (0.0, False),
    "a_max_mps2": (0.0, False),
    "alpha_max_radps2": (0.0, False),
    "dt_s": (0.0, False),
}
_SCANNER_NUMBERS: dict[str, tuple[float, bool]] = {
    "fov_deg": (0.0, False),
    "max_range_m": (0.0, False),
    "range_noise_m": (0.0, True),
}
#: Optional scanner fields: (least value, whether the least value itself is allowed).
_SCANNER_OPTIONAL: dict[str, tuple[float, bool]] = {"read_fov_deg": (0.0, False)}
#: Optional noise fields of a profile (>= 0, default 0: off) and the ``Robot`` field each sets.
NOISE_KEYS: dict[str, str] = {
    "command_noise_v_mps": "command_noise_v",
    "command_noise_w_radps": "command_noise_w",
    "pose_noise_m": "pose_noise_xy",
    "pose_noise_rad": "pose_noise_heading",
}
_TEXT = ("description", "source", "gains")
_KEYS = ("name", *_NUMBERS, "scanner", "v_min_mps", *NOISE_KEYS, *_TEXT)
_SCANNER_KEYS = ("beams", *_SCANNER_NUMBERS, *_SCANNER_OPTIONAL)
_NAME = re.compile(r"[A-Za-z0-9._-]{1,64}")
#: Sanity limits: larger values are a unit mistake, and they must fit the float32 simulation.
_LIMITS = {
    "radius_m": 5.0,
    "v_max_mps": 50.0,
    "w_max_radps": 50.0,
    "a_max_mps2": 100.0,
    "alpha_max_radps2": 1000.0,
    "dt_s": 1.0,
    "max_range_m": 1000.0,
    "range_noise_m": 1.0,
    "fov_deg": 360.0,
    "command_noise_v_mps": 10.0,
    "command_noise_w_radps": 10.0,
    "pose_noise_m": 10.0,
    "pose_noise_rad": math.pi,
}
_MAX_BEAMS = 4096


class RobotError(InputError):
    """An invalid robot profile; the message is one line ``"<file>: <field>: <problem>"``."""


@dataclasses.dataclass(frozen=True)
class RobotProfile:
    """A robot as one described thing: its static limits, its scanner as built, and its top speed."""

    name: str
    robot: Robot  # body, limits, control period (static: part of SimConfig)
    scanner: Scanner  # the scanner as built (the planners may read a part of it: planner_scanner)
    v_max: float  # [m/s] top speed, the velocity field's Vmax
    description: str = ""
    source: str = ""
    gains: str | None = None  # the gains preset tuned for this robot, if any
    read_fov_deg: float | None = None  # [deg] the front part of the scan the planners read (None: 180)

    def planner_scanner(self) -> tuple[Scanner, str | None]:
        """The scan the planners read, and a one-line note when it is the front part of the scan.

        The planners read ``read_fov_deg`` (the method's 180 degrees when None). A scanner no wider than
        that is read whole. Otherwise the scanner keeps its angular step (fov / beams for a full turn,
        fov / (beams - 1) otherwise) and is read over the widest symmetric window of whole steps within
        half of ``read_fov_deg`` of the heading on either side.
        """
        s = self.scanner
        fov_deg = math.degrees(s.fov)
        read = PLANNER_FOV_DEG if self.read_fov_deg is None else self.read_fov_deg
        if read >= fov_deg - 1e-9:
            return s, None
        step = fov_deg / (s.num_beams if s.full_circle else s.num_beams - 1)
        half = int(math.floor(0.5 * read / step + 1e-9))  # whole steps on either side
        beams = 2 * half + 1
        front = dataclasses.replace(s, num_beams=beams, fov=math.radians(2 * half * step))
        note = (
            f"robot {self.name}: its scanner covers {fov_deg:g} degrees; the planners read its front "
            f"{2 * half * step:g} degrees ({beams} beams; scanner.read_fov_deg up to {fov_deg:g} reads more)"
        )
        return front, note

    def rd_note(self, rd: float, gains_name: str) -> str | None:
        """A one-line note when the gains' DRC radius ``rd`` lies within ``MIN_RD_CLEARANCE`` of this robot's
        radius: the turning-point path keeps R_D from a corner, so the disc would run onto it (R_D is a
        gain, not part of the robot; nothing replaces it as ``Vmax`` is replaced)."""
        radius = self.robot.radius
        if rd >= radius + MIN_RD_CLEARANCE - 1e-9:
            return None
        return (
            f"gains {gains_name}: R_D {rd:g} m is less than robot {self.name}'s radius {radius:g} m + "
            f"{MIN_RD_CLEARANCE:g} m, so its turning-point path runs the robot onto corners; set RD in a "
            "gains file or tune it (turnpoint tune --tune-rd)"
        )

    def apply(self, cfg: SimConfig, params):
        """``cfg`` with this robot and the scan its planners read, and ``params`` with ``Vmax`` its top speed.

        ``params`` is any planner's parameter ``NamedTuple`` with a ``Vmax`` field (``Gains`` or a
        baseline's); its dtype is kept.
        """
        import numpy as np

        scanner, _ = self.planner_scanner()
        dtype = np.asarray(params.Vmax).dtype
        vmax = (dtype.type if dtype.kind == "f" else np.float32)(self.v_max)
        return cfg.replace(robot=self.robot, scanner=scanner), params._replace(Vmax=vmax)

    def to_dict(self) -> dict[str, Any]:
        """The profile as its JSON object (``robot_from_dict(p.to_dict()) == p``)."""
        r, s = self.robot, self.scanner
        out: dict[str, Any] = {
            "name": self.name,
            "radius_m": r.radius,
            "v_max_mps": self.v_max,
            "w_max_radps": r.w_max,
            "a_max_mps2": r.a_max,
            "alpha_max_radps2": r.alpha_max,
            "dt_s": r.dt,
            "scanner": {
                "beams": s.num_beams,
                "fov_deg": math.degrees(s.fov),
                "max_range_m": s.max_range,
                "range_noise_m": s.range_noise_std,
            },
            "v_min_mps": r.v_min,
        }
        if self.read_fov_deg is not None:
            out["scanner"]["read_fov_deg"] = self.read_fov_deg
        for key, field in NOISE_KEYS.items():
            if getattr(r, field):
                out[key] = getattr(r, field)
        for key in _TEXT:
            value = getattr(self, key)
            if value:
                out[key] = value
        return out


def _number(source: str, field: str, value: Any, low: float, inclusive: bool, limit: float | None) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise RobotError(source, field, f"expected a finite number, got {value!r}")
    if value < low or (value == low and not inclusive):
        raise RobotError(
            source, field, f"expected a number {'>=' if inclusive else '>'} {low:g}, got {value!r}"
        )
    if limit is not None and value > limit:
        raise RobotError(source, field, f"expected at most {limit:g}, got {value!r}")
    return float(value)


def _unknown(source: str, where: str, data: dict, known: tuple[str, ...]) -> None:
    for key in data:
        if key not in known:
            raise RobotError(source, f"{where}{key}", f"unknown field (known: {', '.join(known)})")


def robot_from_dict(data: Any, source: str = "(robot)") -> RobotProfile:
    """A checked ``RobotProfile`` from a profile's JSON object.

    Raises:
      RobotError: not an object, a missing, unknown or bad field (naming ``source`` and the field).
    """
    name, values, v_min, text = _profile_fields(data, source)
    scan, beams = _scanner_object(data, source)
    noise = {
        field: _number(source, key, data.get(key, 0.0), 0.0, True, _LIMITS[key])
        for key, field in NOISE_KEYS.items()
    }
    sv = {
        k: _number(source, f"scanner.{k}", scan.get(k, 0.0), *_SCANNER_NUMBERS[k], _LIMITS.get(k))
        for k in _SCANNER_NUMBERS
    }
    read_fov = None
    if "read_fov_deg" in scan:
        read_fov = _number(
            source, "scanner.read_fov_deg", scan["read_fov_deg"], *_SCANNER_OPTIONAL["read_fov_deg"],
            sv["fov_deg"],
        )  # fmt: skip
    try:
        robot = Robot(
            radius=values["radius_m"],
            w_max=values["w_max_radps"],
            a_max=values["a_max_mps2"],
            alpha_max=values["alpha_max_radps2"],
            v_min=float(v_min),
            dt=values["dt_s"],
            **noise,
        )
        scanner = Scanner(
            num_beams=beams,
            fov=math.radians(sv["fov_deg"]),
            max_range=sv["max_range_m"],
            range_noise_std=sv["range_noise_m"],
        )
    except ValueError as e:  # the parts' own checks (the ones above should have caught everything)
        raise RobotError(source, "(profile)", str(e)) from None
    return RobotProfile(
        name=name,
        robot=robot,
        scanner=scanner,
        v_max=values["v_max_mps"],
        description=text["description"],
        source=text["source"],
        gains=text["gains"],
        read_fov_deg=read_fov,
    )


def _profile_fields(data: Any, source: str) -> tuple[str, dict[str, float], Any, dict[str, str | None]]:
    """The object's keys, its name, its limits, ``v_min_mps`` and its text fields, checked:
    ``(name, {number key: value}, v_min, {text key: value})``."""
    if not isinstance(data, dict):
        raise RobotError(source, "(file)", f"expected a JSON object, got {type(data).__name__}")
    _unknown(source, "", data, _KEYS)
    for key in ("name", *_NUMBERS, "scanner"):
        if key not in data:
            raise RobotError(source, key, "missing")
    name = data["name"]
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise RobotError(source, "name", f"expected 1 to 64 letters, digits, '.', '_' or '-', got {name!r}")
    values = {k: _number(source, k, data[k], *_NUMBERS[k], _LIMITS.get(k)) for k in _NUMBERS}
    v_min = data.get("v_min_mps", 0.0)
    if isinstance(v_min, bool) or not isinstance(v_min, numbers.Real) or not math.isfinite(v_min):
        raise RobotError(source, "v_min_mps", f"expected a finite number, got {v_min!r}")
    if v_min > values["v_max_mps"]:
        raise RobotError(
            source, "v_min_mps", f"expected at most v_max_mps ({values['v_max_mps']:g}), got {v_min!r}"
        )
    text = {}
    for key in _TEXT:
        value = data.get(key, "" if key != "gains" else None)
        if value is not None and not isinstance(value, str):
            raise RobotError(source, key, f"expected a string, got {value!r}")
        text[key] = value
    return name, values, v_min, text


def _scanner_object(data: dict, source: str) -> tuple[dict, int]:
    """The ``scanner`` object, its keys checked, and its beam count."""
    scan = data["scanner"]
    if not isinstance(scan, dict):
        raise RobotError(source, "scanner", f"expected an object, got {scan!r}")
    _unknown(source, "scanner.", scan, _SCANNER_KEYS)
    for key in ("beams", "fov_deg", "max_range_m"):
        if key not in scan:
            raise RobotError(source, f"scanner.{key}", "missing")
    beams = scan["beams"]
    if isinstance(beams, bool) or not isinstance(beams, int) or not 2 <= beams <= _MAX_BEAMS:
        raise RobotError(
            source, "scanner.beams", f"expected a whole number from 2 to {_MAX_BEAMS}, got {beams!r}"
        )
    return scan, beams


def robot_names() -> list[str]:
    """The built-in profiles, the default first."""
    names = sorted(p.stem for p in FOLDER.glob("*.json"))
    return [DEFAULT_ROBOT, *(n for n in names if n != DEFAULT_ROBOT)]


@functools.cache
def _builtin(name: str) -> RobotProfile:
    """A built-in profile, read once per process (every world naming it asks again; profiles are frozen)."""
    path = FOLDER / f"{name}.json"
    return robot_from_dict(read_json_file(path, RobotError, allow_constants=False), str(path))


def load_robot(spec: str | os.PathLike) -> RobotProfile:
    """A robot named on a command line or in a world's ``meta.robot_profile``: a built-in name or a file.

    Raises:
      RobotError: neither a built-in profile nor a readable file, or an invalid profile.
    """
    name = str(spec)
    if _NAME.fullmatch(name) and (FOLDER / f"{name}.json").is_file():
        return _builtin(name)
    path = Path(name)
    if not path.is_file():
        problem = "not a file" if path.exists() else "no such robot profile or file"
        raise RobotError(name, "(robot)", f"{problem} (built in: {', '.join(robot_names())})")
    return robot_from_dict(read_json_file(path, RobotError, allow_constants=False), name)
