"""Behaviour commands and behaviour scripts.

A script is a small JSON document::

    {"name": "listening", "description": "...", "duration_s": 60,
     "commands": [{"t": 0.0, "cmd": "gaze_at", "point": [1.0, 0.0, 1.15]},
                  {"t": 2.0, "cmd": "nod", "amplitude_rad": 0.08, "count": 2}]}

Commands (``t`` is the start time in seconds from the script start):

* ``gaze_at``: ``point`` [x, y, z] in metres, world frame (the patient sits along +x).
* ``nod``: ``amplitude_rad`` (0.1), ``count`` (2), ``frequency_hz`` (2.0).
* ``backchannel``: ``kinds``, a list from ``nod``, ``brow_raise``, ``smile``; ``intensity`` (1).
* ``blink``: ``duration_s`` (0.25).
* ``speak``: ``duration_s`` of the utterance; ``syllable_rate_hz`` (4.5).
* ``idle``: ``enabled`` (true): idle micro-motion of the neck and spontaneous blinks.
* ``set``: ``actuator`` (joint name), ``target_rad``; ``duration_s`` (optional minimum time).

Out-of-range joint targets are clamped to the joint's soft range and the clamp is logged;
non-finite numbers, unknown commands, unknown fields and unknown actuators are errors.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

BACKCHANNEL_KINDS = ("nod", "brow_raise", "smile")


class CommandError(ValueError):
    """A behaviour command or script that cannot be executed as written."""


@dataclass(frozen=True)
class GazeAt:
    t: float
    point: tuple[float, float, float]


@dataclass(frozen=True)
class Nod:
    t: float
    amplitude_rad: float = 0.1
    count: int = 2
    frequency_hz: float = 2.0


@dataclass(frozen=True)
class Backchannel:
    t: float
    kinds: tuple[str, ...] = ("nod",)
    intensity: float = 1.0


@dataclass(frozen=True)
class Blink:
    t: float
    duration_s: float = 0.25


@dataclass(frozen=True)
class Speak:
    t: float
    duration_s: float
    syllable_rate_hz: float = 4.5


@dataclass(frozen=True)
class Idle:
    t: float
    enabled: bool = True


@dataclass(frozen=True)
class SetJoint:
    t: float
    actuator: str
    target_rad: float
    duration_s: float | None = None


Command = GazeAt | Nod | Backchannel | Blink | Speak | Idle | SetJoint

_COMMANDS: dict[str, type] = {
    "gaze_at": GazeAt,
    "nod": Nod,
    "backchannel": Backchannel,
    "blink": Blink,
    "speak": Speak,
    "idle": Idle,
    "set": SetJoint,
}
COMMAND_NAMES = {cls: name for name, cls in _COMMANDS.items()}


# The longest run a script or command time may ask for: a day of simulated time (an assumption:
# longer is a typo, and 1e308 would run forever).
MAX_RUN_S = 86_400.0


def _number(label: str, key: str, value: Any, *, lo: float | None = None, hi: float | None = None,
            positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CommandError(f"{label}: {key} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise CommandError(f"{label}: {key} must be finite, got {value!r}")
    if positive and value <= 0:
        raise CommandError(f"{label}: {key} must be > 0, got {value!r}")
    if lo is not None and value < lo or hi is not None and value > hi:
        raise CommandError(f"{label}: {key} must be in [{lo}, {hi}], got {value!r}")
    return value


def validate(command: Command, label: str | None = None,
             actuators: frozenset[str] | None = None) -> Command:
    """Check one command's values; returns it unchanged or raises ``CommandError``."""
    label = label or COMMAND_NAMES.get(type(command), type(command).__name__)
    if type(command) not in COMMAND_NAMES:
        raise CommandError(f"{label}: not a behaviour command")
    _number(label, "t", command.t, lo=0.0, hi=MAX_RUN_S)
    if isinstance(command, GazeAt):
        if len(command.point) != 3:
            raise CommandError(f"{label}: point must be [x, y, z]")
        for axis, value in zip("xyz", command.point):
            _number(label, f"point.{axis}", value, lo=-100.0, hi=100.0)
    elif isinstance(command, Nod):
        _number(label, "amplitude_rad", command.amplitude_rad, lo=0.0, hi=0.5)
        if isinstance(command.count, bool) or not isinstance(command.count, int) or not 1 <= command.count <= 20:
            raise CommandError(f"{label}: count must be an integer in [1, 20], got {command.count!r}")
        _number(label, "frequency_hz", command.frequency_hz, lo=0.2, hi=6.5)
    elif isinstance(command, Backchannel):
        if not command.kinds or any(k not in BACKCHANNEL_KINDS for k in command.kinds):
            raise CommandError(f"{label}: kinds must be a non-empty list from {BACKCHANNEL_KINDS}, "
                               f"got {list(command.kinds)!r}")
        _number(label, "intensity", command.intensity, lo=0.0, hi=2.0)
    elif isinstance(command, Blink):
        _number(label, "duration_s", command.duration_s, lo=0.1, hi=2.0)
    elif isinstance(command, Speak):
        _number(label, "duration_s", command.duration_s, lo=0.0, hi=600.0, positive=True)
        _number(label, "syllable_rate_hz", command.syllable_rate_hz, lo=1.0, hi=10.0)
    elif isinstance(command, Idle):
        if not isinstance(command.enabled, bool):
            raise CommandError(f"{label}: enabled must be true or false")
    elif isinstance(command, SetJoint):
        if actuators is not None and command.actuator not in actuators:
            raise CommandError(f"{label}: unknown actuator {command.actuator!r}")
        _number(label, "target_rad", command.target_rad)
        if command.duration_s is not None:
            _number(label, "duration_s", command.duration_s, lo=0.0, hi=60.0)
    return command


def command_from_dict(raw: Any, label: str, actuators: frozenset[str] | None = None) -> Command:
    if not isinstance(raw, dict):
        raise CommandError(f"{label}: expected an object, got {type(raw).__name__}")
    name = raw.get("cmd")
    if name not in _COMMANDS:
        raise CommandError(f"{label}: unknown command {name!r}; known: {sorted(_COMMANDS)}")
    label = f"{label} ({name})"
    cls = _COMMANDS[name]
    fields = {k: v for k, v in raw.items() if k != "cmd"}
    allowed = set(cls.__dataclass_fields__)
    unknown = set(fields) - allowed
    if unknown:
        raise CommandError(f"{label}: unknown fields {sorted(unknown)}; allowed: {sorted(allowed)}")
    if "t" not in fields:
        raise CommandError(f"{label}: missing start time 't'")
    if "point" in fields:
        if not isinstance(fields["point"], (list, tuple)):
            raise CommandError(f"{label}: point must be [x, y, z]")
        fields["point"] = tuple(fields["point"])
    if "kinds" in fields:
        kinds = fields["kinds"]
        fields["kinds"] = (kinds,) if isinstance(kinds, str) else tuple(kinds) if isinstance(kinds, list) else kinds
        if not isinstance(fields["kinds"], tuple):
            raise CommandError(f"{label}: kinds must be a list of names")
    if "count" in fields and isinstance(fields["count"], float) and fields["count"].is_integer():
        fields["count"] = int(fields["count"])
    try:
        command = cls(**fields)
    except TypeError as exc:
        raise CommandError(f"{label}: {exc}") from None
    return validate(command, label, actuators)


@dataclass(frozen=True)
class Script:
    name: str
    duration_s: float
    commands: tuple[Command, ...]
    description: str = ""
    source: str = field(default="", compare=False)


def builtin_scripts_dir() -> Path:
    return Path(__file__).resolve().parent / "scripts"


def builtin_script_names() -> list[str]:
    return sorted(p.stem for p in builtin_scripts_dir().glob("*.json"))


def parse_script(raw: Any, source: str, actuators: frozenset[str] | None = None) -> Script:
    if not isinstance(raw, dict):
        raise CommandError(f"{source}: a script is a JSON object with 'commands'")
    unknown = set(raw) - {"name", "description", "duration_s", "commands"}
    if unknown:
        raise CommandError(f"{source}: unknown keys {sorted(unknown)}")
    commands_raw = raw.get("commands")
    if not isinstance(commands_raw, list):
        raise CommandError(f"{source}: 'commands' must be a list")
    commands = tuple(
        command_from_dict(item, f"{source}: command #{i}", actuators)
        for i, item in enumerate(commands_raw)
    )
    last = max((c.t for c in commands), default=0.0)
    duration = _number(source, "duration_s", raw.get("duration_s", last + 2.0), lo=0.0, hi=MAX_RUN_S, positive=True)
    name = raw.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise CommandError(f"{source}: name must be a string")
    return Script(name=name, duration_s=duration, commands=commands,
                  description=str(raw.get("description", "")), source=source)


def load_script(name_or_path: str | os.PathLike[str],
                actuators: frozenset[str] | None = None) -> Script:
    """A built-in script by name (``listening``) or a JSON file by path."""
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        builtin = builtin_scripts_dir() / f"{path}.json"
        if not builtin.exists():
            raise CommandError(f"unknown script {str(name_or_path)!r}; built-in scripts: "
                               f"{', '.join(builtin_script_names())}, or give a path to a .json file")
        path = builtin
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CommandError(f"{path}: script file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CommandError(f"{path}: cannot read script ({exc})") from None
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CommandError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    return parse_script(raw, str(path), actuators)
