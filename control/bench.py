"""Benchmarks of the control package, printed as ``name: value`` lines by ``ameca-sim bench``.

``bench_env``: the batched environment against the same number of single environments stepped
in a Python loop (both the fast engine, so the ratio is the batching alone), measured side by
side in one run, plus the DESIGN.md worth-learning check (reference vs best constant action
on held-out patients)."""

from __future__ import annotations

import time

from control.batched import BatchedInterviewEnv
from control.env import AmecaInterviewEnv
from control.reference import compare_batched, reference_action


def bench_env(batch: int = 256, steps: int = 200, single_steps: int = 25, check: bool = True, seed: int = 0) -> dict:
    """Steps per second of one ``BatchedInterviewEnv(batch)`` and of ``batch`` single environments."""
    env = BatchedInterviewEnv(batch)
    obs, _ = env.reset(seed=seed)
    actions = reference_action(obs)
    env.step(actions)  # warm caches
    start = time.perf_counter()
    for _ in range(steps):
        obs, *_ = env.step(actions)
    batched_sps = batch * steps / (time.perf_counter() - start)
    singles = [AmecaInterviewEnv() for _ in range(batch)]
    for i, e in enumerate(singles):
        e.reset(seed=seed + i)
    action = actions[0]
    start = time.perf_counter()
    for _ in range(single_steps):
        for e in singles:
            _, _, terminated, _, _ = e.step(action)
            if terminated:
                e.reset()
    single_sps = batch * single_steps / (time.perf_counter() - start)
    out = {"batch": batch, "batched_env_steps_per_second": round(batched_sps),
           "single_envs_loop_steps_per_second": round(single_sps),
           "batched_vs_single_loop_ratio": round(batched_sps / single_sps, 1)}
    if check:
        c = compare_batched(seed=seed)
        out.update({"reference_policy_heldout_mean_return": round(c["reference_mean"], 3),
                    "best_constant_heldout_mean_return": round(c["constant_mean"], 3),
                    "reference_minus_constant": round(c["paired_difference"], 3),
                    "reference_minus_constant_se": round(c["paired_difference_se"], 3),
                    "best_constant_action": c["best_constant_action"],
                    "heldout_episodes": c["n_heldout_episodes"]})
    return out
