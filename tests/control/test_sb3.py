"""Stable-Baselines3's TD3 trains on AmecaInterview-v0 unchanged (a tiny budget: it runs, learns
from the env's own spaces and acts within bounds)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import control  # noqa: F401  (registers AmecaInterview-v0)
from control.experiments.bench import sb3_td3
from control.learners.td3 import TD3Config

sb3 = pytest.importorskip("stable_baselines3")


def test_sb3_env_checker_and_tiny_td3_run():
    from stable_baselines3.common.env_checker import check_env

    env = gym.make("AmecaInterview-v0")
    check_env(env.unwrapped, warn=False)
    config = TD3Config(hidden=32, batch_size=32, learning_starts=50, replay_size=1000)
    model = sb3_td3(env, config, seed=0)
    model.learn(total_timesteps=150)
    assert model.num_timesteps == 150 and model.replay_buffer.size() == 150
    obs, _ = env.reset(seed=1)
    for _ in range(25):
        action, _ = model.predict(obs, deterministic=True)
        assert np.all(action >= env.action_space.low) and np.all(action <= env.action_space.high)
        obs, reward, terminated, truncated, _ = env.step(action)
        assert 0.0 <= reward <= 1.0
    assert terminated and not truncated
