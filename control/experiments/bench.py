"""Benchmarks of the control package, printed as ``name: value`` lines by ``ameca-sim bench``.

``bench_env``: the batched environment against the same number of single environments stepped
in a Python loop (both the fast engine, so the ratio is the batching alone), measured side by
side in one run, plus the DESIGN.md worth-learning check (reference vs best constant action
on held-out patients)."""

from __future__ import annotations

import time

import numpy as np

from control.interview.batched import BatchedInterviewEnv
from control.interview.env import AmecaInterviewEnv
from control.interview.reference import compare_batched, reference_action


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


def sb3_td3(env, config, seed: int):
    """Stable-Baselines3's TD3 at our hyperparameters (``control.learners.td3.TD3Config``), noise scales
    converted from our [0, 1] action units to SB3's internal [-1, 1] (x 2)."""
    import torch

    try:
        from stable_baselines3 import TD3 as SB3TD3
        from stable_baselines3.common.noise import NormalActionNoise
    except ImportError:
        raise ValueError("Stable-Baselines3 is not installed: pip install -e '.[test]' (or stable-baselines3)") from None

    dim = env.action_space.shape[0]
    noise = NormalActionNoise(np.zeros(dim), np.full(dim, 2 * config.exploration_noise))
    return SB3TD3("MlpPolicy", env, learning_rate=config.learning_rate, buffer_size=config.replay_size,
                  learning_starts=config.learning_starts, batch_size=config.batch_size, tau=config.tau,
                  gamma=config.gamma, train_freq=1, gradient_steps=1, action_noise=noise,
                  policy_delay=config.policy_delay, target_policy_noise=2 * config.target_noise,
                  target_noise_clip=2 * config.target_noise_clip, seed=seed, device="cpu",
                  policy_kwargs={"net_arch": [config.hidden, config.hidden], "activation_fn": torch.nn.SiLU})


def bench_learners(steps: int = 5000, eval_episodes: int = 32, seed: int = 0) -> dict:
    """Our TD3 against SB3's TD3 on ``AmecaInterview-v0`` (vector observation, one env), same
    hyperparameters and sample budget, one update per step; final reward on held-out patients."""
    import torch

    from control.interview.reference import episode_returns
    from control.learners.td3 import TD3Config, train

    torch.set_num_threads(1)
    config = TD3Config()
    start = time.perf_counter()
    ours = train(AmecaInterviewEnv(), steps, config, seed=seed, eval_every=steps + 1, eval_episodes=1,
                 eval_env=AmecaInterviewEnv())["agent"]
    ours_s = time.perf_counter() - start
    model = sb3_td3(AmecaInterviewEnv(), config, seed)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    sb3_s = time.perf_counter() - start

    def score(policy) -> float:
        return float(episode_returns(policy, AmecaInterviewEnv, eval_episodes, seed + 10_000, "heldout").mean())

    return {"steps": steps, "ours_td3_wall_s": round(ours_s, 1), "sb3_td3_wall_s": round(sb3_s, 1),
            "wall_time_ratio_ours_over_sb3": round(ours_s / sb3_s, 3),
            "ours_td3_heldout_return": round(score(lambda o: ours.act(o, explore=False)), 3),
            "sb3_td3_heldout_return": round(score(lambda o: model.predict(o, deterministic=True)[0]), 3),
            "reference_policy_heldout_return": round(score(reference_action), 3),
            "eval_episodes": eval_episodes}


def bench_session(seed: int = 0, policy: str = "reference") -> dict:
    """Time of one closed-loop 25-item interview on the twin, no rendering."""
    from control.closed_loop.session import policy_from

    session = policy_from(policy).session(seed=seed)
    result = session.run()
    return {"policy": policy, "seed": seed, "patient": result["patient_id"],
            "interview_simulated_s": round(result["simulated_s"], 1), "interview_wall_s": round(result["wall_s"], 2),
            "session_real_time_factor": round(result["real_time_factor"], 1),
            "backchannels": len(result["backchannels"]), "mistimed_backchannels": result["mistimed_backchannels"]}


def bench_help(repeats: int = 5) -> dict:
    """Wall time of ``ameca-sim --help`` as a whole new process (best and median of ``repeats``),
    beside a bare ``python -c pass`` start-up measured the same way."""
    import subprocess
    import sys
    import time

    def timed(args) -> list[float]:
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            subprocess.run([sys.executable, *args], check=True, stdout=subprocess.DEVNULL)
            times.append(time.perf_counter() - start)
        return sorted(times)

    cli, bare = timed(["-m", "control.cli", "--help"]), timed(["-c", "pass"])
    return {"help_wall_s_best": round(cli[0], 3), "help_wall_s_median": round(cli[len(cli) // 2], 3),
            "python_startup_s_best": round(bare[0], 3), "repeats": repeats}
