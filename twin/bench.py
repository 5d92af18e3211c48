"""Speed of the full twin loop against raw MuJoCo physics of the same model, side by side."""

from __future__ import annotations

import time

import mujoco
import numpy as np
from mujoco import rollout

from twin.behaviours import load_script
from twin.runtime import Twin


def bench_twin(seconds: float = 20.0, script: str = "listening", repeats: int = 3) -> dict[str, float]:
    """Real-time factor of the full twin loop (behaviours, ruckig, servo feed-forward, wear
    ledger, logging) on ``script``, and of ``mujoco.rollout`` over the same model and number
    of physics steps. Each is timed ``repeats`` times, interleaved, and the best kept."""
    twin_times, raw_times = [], []
    n_steps = 0
    for _ in range(repeats):
        twin = Twin.create(seed=0)
        parsed = load_script(script, frozenset(twin.names))
        for command in parsed.commands:
            twin.schedule(command)
        t0 = time.perf_counter()
        twin.run(seconds)
        twin_times.append(time.perf_counter() - t0)
        n_steps = twin.tick * twin.substeps

        model = twin.model
        data = mujoco.MjData(model)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state = np.zeros((1, mujoco.mj_stateSize(model, spec)))
        mujoco.mj_getState(model, data, state[0], spec)
        control = np.zeros((1, n_steps, model.nu))
        t0 = time.perf_counter()
        rollout.rollout(model, data, state, control)
        raw_times.append(time.perf_counter() - t0)
    sim_s = n_steps * twin.model.opt.timestep
    full, raw = min(twin_times), min(raw_times)
    return {
        "twin_real_time_factor": sim_s / full,
        "raw_rollout_real_time_factor": sim_s / raw,
        "full_loop_cost_vs_raw_physics": full / raw,
        "physics_steps": float(n_steps),
    }
