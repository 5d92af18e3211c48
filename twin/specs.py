"""Per-actuator specifications: the joint range from the MJCF, the rest from the side file.

``models/ameca/actuators.json`` holds what MuJoCo has no place for (trajectory limits, torque
rating, gear ratio, thermal constants). Families give defaults; an actuator entry overrides
them. Every value is an assumption documented in ``models/ameca/README.md``.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from twin.paths import models_dir
from twin.wear import ActuatorRating, WearBudget

# The twin plans references inside the joint range by this share of the span on each side, so
# that servo overshoot and ruckig's braking distance stay inside the physical range.
SOFT_MARGIN_FRACTION = 0.02

_LIMIT_KEYS = ("max_velocity", "max_acceleration", "max_jerk")
_RATING_KEYS = (
    "rated_torque_nm",
    "gear_ratio",
    "torque_constant_nm_per_a",
    "winding_resistance_ohm",
    "c_winding_j_per_k",
    "c_housing_j_per_k",
    "r_winding_housing_k_per_w",
    "r_housing_ambient_k_per_w",
    "rated_life_h",
    "rated_speed_rad_s",
)
# A family's service plan (twin.wear.WearBudget); an actuator's "budget" overrides single keys.
_BUDGET_KEYS = ("service_interval_h", "travel_rad_per_h", "reversals_per_h", "motion_cycles_per_h")


class SpecError(ValueError):
    """A malformed or inconsistent actuator side file."""


@dataclass(frozen=True)
class ActuatorSpec:
    name: str  # the joint's name; the MuJoCo actuator is f"{name}_act"
    family: str
    range_rad: tuple[float, float]  # physical joint range (MJCF)
    soft_range_rad: tuple[float, float]  # where the twin plans references
    max_velocity: float  # rad/s
    max_acceleration: float  # rad/s^2
    max_jerk: float  # rad/s^3
    rating: ActuatorRating


def default_specs_path() -> Path:
    return models_dir() / "ameca" / "actuators.json"


def _positive_number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{where}: expected a number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise SpecError(f"{where}: must be finite and > 0, got {value!r}")
    return float(value)


def load_specs(
    model: mujoco.MjModel, path: str | os.PathLike[str] | None = None
) -> list[ActuatorSpec]:
    """Specs for every ``<joint>_act`` position actuator of ``model``, in actuator order."""
    path = Path(path) if path is not None else default_specs_path()
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SpecError(f"{path}: actuator side file not found") from None
    except json.JSONDecodeError as exc:
        raise SpecError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("families"), dict):
        raise SpecError(f"{path}: expected an object with 'families' and 'actuators'")
    families, entries = raw["families"], raw.get("actuators")
    if not isinstance(entries, dict):
        raise SpecError(f"{path}: 'actuators' must be an object keyed by joint name")

    specs = []
    for act_id in range(model.nu):
        act_name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, act_id)
        joint_id = int(model.actuator_trnid[act_id, 0])
        joint = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint_id)
        if act_name != f"{joint}_act":
            raise SpecError(f"actuator {act_name!r} should be named {joint}_act")
        entry = entries.get(joint)
        if not isinstance(entry, dict):
            raise SpecError(f"{path}: no entry for actuator joint {joint!r}")
        family = entry.get("family")
        if family not in families:
            raise SpecError(f"{path}: {joint}: unknown family {family!r}")
        values = {**families[family], **{k: v for k, v in entry.items() if k != "family"}}
        budget = _budget(families[family].get("budget"), entry.get("budget"), family, f"{path}: {joint}")
        values.pop("budget", None)
        unknown = set(values) - set(_LIMIT_KEYS) - set(_RATING_KEYS)
        if unknown:
            raise SpecError(f"{path}: {joint}: unknown keys {sorted(unknown)}")
        missing = (set(_LIMIT_KEYS) | set(_RATING_KEYS)) - set(values)
        if missing:
            raise SpecError(f"{path}: {joint}: missing keys {sorted(missing)}")
        numbers = {k: _positive_number(v, f"{path}: {joint}.{k}") for k, v in values.items()}
        lo, hi = (float(v) for v in model.jnt_range[joint_id])
        if not model.jnt_limited[joint_id] or not lo < hi:
            raise SpecError(f"joint {joint!r} must have a finite range")
        margin = SOFT_MARGIN_FRACTION * (hi - lo)
        specs.append(
            ActuatorSpec(
                name=joint,
                family=family,
                range_rad=(lo, hi),
                soft_range_rad=(lo + margin, hi - margin),
                max_velocity=numbers["max_velocity"],
                max_acceleration=numbers["max_acceleration"],
                max_jerk=numbers["max_jerk"],
                rating=ActuatorRating(name=joint, **{k: numbers[k] for k in _RATING_KEYS}, budget=budget),
            )
        )
    extra = set(entries) - {s.name for s in specs}
    if extra:
        raise SpecError(f"{path}: entries for joints the model lacks: {sorted(extra)}")
    return specs


def _budget(family: object, entry: object, plan: str, where: str) -> WearBudget | None:
    """The family's budget with the actuator's keys over it; None where neither gives one."""
    if family is None and entry is None:
        return None
    merged = {}
    for part, label in ((family, f"family {plan!r}"), (entry, "entry")):
        if part is None:
            continue
        if not isinstance(part, dict):
            raise SpecError(f"{where}.budget ({label}): expected an object, got {part!r}")
        unknown = set(part) - set(_BUDGET_KEYS)
        if unknown:
            raise SpecError(f"{where}.budget ({label}): unknown keys {sorted(unknown)}")
        merged.update(part)
    missing = set(_BUDGET_KEYS) - set(merged)
    if missing:
        raise SpecError(f"{where}.budget: missing keys {sorted(missing)}")
    numbers = {k: _positive_number(v, f"{where}.budget.{k}") for k, v in merged.items()}
    return WearBudget(**numbers, plan=plan if entry is None else f"{plan} (own)")


def limits_array(specs: list[ActuatorSpec]) -> dict[str, np.ndarray]:
    """Vectors of the trajectory limits and soft ranges, in actuator order."""
    return {
        "max_velocity": np.array([s.max_velocity for s in specs]),
        "max_acceleration": np.array([s.max_acceleration for s in specs]),
        "max_jerk": np.array([s.max_jerk for s in specs]),
        "soft_lo": np.array([s.soft_range_rad[0] for s in specs]),
        "soft_hi": np.array([s.soft_range_rad[1] for s in specs]),
        "lo": np.array([s.range_rad[0] for s in specs]),
        "hi": np.array([s.range_rad[1] for s in specs]),
    }
