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


def update_ms(observation: str = "dict", repeats: int = 60, hidden: int = 256) -> float:
    """Median ms of one TD3 update (batch 256, the study's fusion encoder for "dict", one thread)."""
    import torch

    from control.learners.td3 import TD3, TD3Config

    torch.set_num_threads(1)
    config = TD3Config(hidden=hidden, d_model=16, cf_weight=0.0, saturation_penalty=0.01, normalise_reward=True)
    agent = TD3(observation, np.zeros(5), np.ones(5), config, 0)
    rng = np.random.default_rng(0)
    width = agent.flat_obs_dim
    batch = {"obs": rng.random((256, width), dtype=np.float32), "next_obs": rng.random((256, width), dtype=np.float32),
             "action": rng.random((256, 5), dtype=np.float32), "reward": rng.random(256, dtype=np.float32),
             "done": np.zeros(256, np.float32)}
    if observation == "dict":  # speech flags and κ as the encoder sees them
        from control.interview.spaces import flatten, unflatten

        parts = unflatten(batch["obs"])
        parts["kappa"] = (parts["kappa"] > 0.2).astype(np.float32)
        batch["obs"] = batch["next_obs"] = flatten(parts)
    times = []
    for k in range(repeats + 10):
        start = time.perf_counter()
        agent.update(batch)
        if k >= 10:
            times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times))


def bench_learners(steps: int = 25_000, eval_episodes: int = 1024, seed: int = 0) -> dict:
    """Our TD3 against Stable-Baselines3's TD3 at the same sample budget (``steps`` environment
    steps), measured side by side in one run, and their returns on the same held-out episodes.

    SB3: its single environment (``AmecaInterviewEnv``, vector observation), one update per
    step, its uniform warm-up of 1000 steps, the paper's hyperparameters. Ours: the study's TD3
    on the batched environment (16 patients, vector observation, no turn manager: SB3 has none),
    started at the best constant action (searched on training patients), rewards normalised,
    the conservative pull toward that start, warm-up transitions around it (a tenth of the
    budget, 1 000 to 8 000, as ``train``); once at the study's 0.25 updates per transition and
    once at SB3's 1 (like for like). Also one update's
    cost in ms (batch 256, one thread) for the vector and dict observations."""
    import torch

    from control.experiments.paired import best_constant, clustered_difference, paired_returns
    from control.learners.td3 import TD3, TD3Config, learn
    from dialogue.turns import ACTION_HIGH, ACTION_LOW

    torch.set_num_threads(1)
    out = {"steps": steps, "update_ms_vector": round(update_ms("vector"), 2),
           "update_ms_dict": round(update_ms("dict"), 2)}
    from control.experiments.train import ANCHOR_SEARCH

    constant = best_constant(ANCHOR_SEARCH["episodes"], 0, ANCHOR_SEARCH["candidates"], ANCHOR_SEARCH["refine_rounds"])
    anchor = tuple(float(v) for v in (constant - ACTION_LOW) / (ACTION_HIGH - ACTION_LOW))
    episodes = max(1, steps // 25)
    policies = {"best constant": lambda obs: constant}
    warmup = int(min(8000, max(1000, steps // 10)))
    for label, upt in (("ours_td3", 0.25), ("ours_td3_1upt", 1.0)):
        config = TD3Config(anchor=anchor, normalise_reward=True, anchor_weight=1.0, learning_starts=warmup,
                           saturation_penalty=0.01, updates_per_transition=upt)
        env = BatchedInterviewEnv(16)
        agent = TD3(env.single_observation_space, env.single_action_space.low, env.single_action_space.high,
                    config, seed)
        start = time.perf_counter()
        learn(agent, env, episodes, seed=seed)
        out[f"{label}_wall_s"] = round(time.perf_counter() - start, 1)
        policies[label] = lambda obs, agent=agent: agent.act(obs, explore=False)
    model = sb3_td3(AmecaInterviewEnv(), TD3Config(), seed)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    out["sb3_td3_wall_s"] = round(time.perf_counter() - start, 1)
    policies["sb3_td3"] = lambda obs: model.predict(obs, deterministic=True)[0]
    policies["reference"] = reference_action
    returns, patients = paired_returns(policies, eval_episodes, seed + 10_000, privileged=False)
    for name, values in returns.items():
        out[f"{name.replace(' ', '_')}_heldout_return"] = round(float(values.mean()), 3)
    diff = clustered_difference(returns["ours_td3"], returns["sb3_td3"], patients)
    out.update({"wall_time_ratio_ours_over_sb3": round(out["ours_td3_wall_s"] / out["sb3_td3_wall_s"], 3),
                "wall_time_ratio_ours_1upt_over_sb3": round(out["ours_td3_1upt_wall_s"] / out["sb3_td3_wall_s"], 3),
                "ours_minus_sb3_heldout": round(diff["mean"], 3),
                "ours_minus_sb3_ci95": [round(v, 3) for v in diff["ci95"]], "eval_episodes": eval_episodes})
    return out


def bench_session(seed: int = 0, policy: str = "reference", presets: tuple[str, ...] = ("accurate", "fast")) -> dict:
    """Time of one closed-loop 25-item interview on the twin, no rendering, under each physics
    preset (twin.physics): the same patient and policy, so the interviews differ only by the
    physics."""
    from control.closed_loop.session import policy_from
    from twin.runtime import Twin

    controller = policy_from(policy)
    out: dict = {"policy": policy, "seed": seed}
    for preset in presets:
        session = controller.session(seed=seed, twin=Twin.create(seed=seed, log_hz=None, physics=preset))
        result = session.run()
        out["patient"] = result["patient_id"]
        out[f"{preset}_interview_simulated_s"] = round(result["simulated_s"], 1)
        out[f"{preset}_interview_wall_s"] = round(result["wall_s"], 2)
        out[f"{preset}_session_real_time_factor"] = round(result["real_time_factor"], 1)
        out[f"{preset}_backchannels"] = len(result["backchannels"])
        out[f"{preset}_mistimed_backchannels"] = result["mistimed_backchannels"]
    return out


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


def bench_perceived_loop(episodes: int = 2, steps: int = 6, seed: int = 0, condition: str = "B") -> dict:
    """Perception as the batched interview pays it under a rendered condition: ``episodes``
    interviews played ``steps`` turns by the reactive rule, with the time spent in the frame hook
    (render, camera flaws, extractor, gaze reader) and in the speech hook (espeak-ng voicing of
    answers not met before, analysis) per perceived turn. Played twice: cold (every answer voiced
    for the first time: one policy's run) and warm (the voicings cached: the swap's later
    policies meet the same answers)."""
    import torch

    from control.interview.perceived import hearer, perceiver
    from control.interview.reference import reactive_reference_action

    torch.set_num_threads(1)
    frames, ears = perceiver(condition), hearer(condition)
    spent = {"video": 0.0, "audio": 0.0}

    def timed(hook, key):
        def call(*args):
            start = time.perf_counter()
            try:
                return hook(*args)
            finally:
                spent[key] += time.perf_counter() - start
        return call

    result = {"condition": condition, "turns": episodes * steps}
    try:
        for label in ("cold", "warm"):
            env = BatchedInterviewEnv(episodes, observation="dict", split="heldout")
            env.core.perceive, env.core.hear = timed(frames, "video"), timed(ears, "audio")
            obs, _ = env.reset(seed=seed)
            spent.update(video=0.0, audio=0.0)  # the greeting's window builds the GL context: not timed
            voiced = ears.synthesised
            for _ in range(steps):
                obs, *_ = env.step(reactive_reference_action(obs))
            turns = episodes * steps
            result.update({f"loop_{label}_units_voiced": ears.synthesised - voiced,
                           f"loop_{label}_video_ms_per_turn": round(1000 * spent["video"] / turns, 1),
                           f"loop_{label}_audio_ms_per_turn": round(1000 * spent["audio"] / turns, 1),
                           f"loop_{label}_perception_ms_per_turn": round(1000 * (spent["video"] + spent["audio"])
                                                                         / turns, 1)})
    finally:
        frames.readings.close()
    return result
