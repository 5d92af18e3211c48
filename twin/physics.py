"""The physics step and integrator: the presets and how a model is set to one.

Presets: ``accurate`` (the model file's default: RK4 at 1/700 s, seven steps per control tick)
and ``fast`` (implicitfast at 5 ms, about three times the speed, with the errors the study
reports: joints within a few hundredths of a radian, but the wear figures of the fast face
servos are several times off and are not to be read from it). ``python -m twin.physics_study``
runs the comparison that chose the default.

``AMECA_SIM_PHYSICS=fast`` (or ``accurate``) in the environment sets the preset wherever none is
given (``Twin.create``, sysid's replay, transfer trials, sessions, videos): the test suite's
default run uses it to stay quick; the tests of physical figures name their preset.
"""

from __future__ import annotations

import math
import os

import mujoco

PRESETS: dict[str, tuple[float, str]] = {
    "accurate": (1 / 700, "RK4"),
    "fast": (0.005, "implicitfast"),
}
_INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4,
                "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}

ENV_VAR = "AMECA_SIM_PHYSICS"


def default_preset() -> str | None:
    """The preset named by ``AMECA_SIM_PHYSICS``, or None (the model file's own) when unset."""
    value = os.environ.get(ENV_VAR, "")
    if not value:
        return None
    if value not in PRESETS:
        raise ValueError(f"{ENV_VAR}={value!r}: unknown physics preset; known: {', '.join(PRESETS)}")
    return value


def configure(model: mujoco.MjModel, physics: str | tuple[float, str]) -> mujoco.MjModel:
    """Set ``model``'s step and integrator from a preset name or a (step_s, integrator) pair."""
    if isinstance(physics, str):
        if physics not in PRESETS:
            raise ValueError(f"unknown physics preset {physics!r}; known: {', '.join(PRESETS)}")
        physics = PRESETS[physics]
    if not (isinstance(physics, (tuple, list)) and len(physics) == 2 and isinstance(physics[1], str)):
        raise ValueError(f"physics must be a preset name or a (step_s, integrator name) pair, got {physics!r}")
    step, integrator = physics
    if isinstance(step, bool) or not (isinstance(step, (int, float)) and math.isfinite(step) and 1e-5 <= step <= 0.01):
        raise ValueError(f"physics step must be in [1e-5, 0.01] s, got {step!r}")
    if integrator.lower() not in _INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r}; known: {', '.join(_INTEGRATORS)}")
    model.opt.timestep = float(step)
    model.opt.integrator = _INTEGRATORS[integrator.lower()]
    return model


def integrator_name(model: mujoco.MjModel) -> str:
    return {v: k for k, v in _INTEGRATORS.items()}[mujoco.mjtIntegrator(model.opt.integrator)]
