"""Residual starts (anchors), reward normalisation and calibrated uncertainty of the learners."""

from __future__ import annotations

import numpy as np
import pytest

from control.interview.batched import BatchedInterviewEnv
from control.interview.spaces import observation_space
from control.learners.cem import CEM, CEMConfig
from control.learners.common import (
    UNCERTAINTY_QUANTILE,
    calibrated_uncertainty,
    check_anchor,
    uncertainty_reference,
)
from control.learners.ppo import PPO, PPOConfig
from control.learners.td3 import TD3, TD3Config
from control.learners.turn_manager import TurnManagerConfig
from dialogue.turns import ACTION_HIGH, ACTION_LOW

ANCHOR = (0.1, 0.6, 0.3, 0.7, 0.5)


def _obs(n=32, seed=0):
    env = BatchedInterviewEnv(n, observation="dict")
    return env.reset(seed=seed)[0]


@pytest.mark.parametrize("make", [
    lambda: TD3("dict", ACTION_LOW, ACTION_HIGH, TD3Config(anchor=ANCHOR, d_model=16), 0),
    lambda: PPO(observation_space("dict"), ACTION_LOW, ACTION_HIGH, PPOConfig(anchor=ANCHOR), 0),
    lambda: CEM(observation_space("vector"), ACTION_LOW, ACTION_HIGH, CEMConfig(anchor=ANCHOR, initial_std=0.3), 0),
])
def test_an_anchored_policy_starts_at_its_anchor_everywhere(make):
    agent = make()
    obs = _obs()
    action = agent.act(obs if not isinstance(agent, CEM) else obs["vector"], explore=False)
    expected = ACTION_LOW + np.array(ANCHOR) * (ACTION_HIGH - ACTION_LOW)
    tolerance = 0.05 if isinstance(agent, CEM) else 0.02
    if isinstance(agent, CEM):  # the linear weights' mean starts at 0: the bias alone decides
        np.testing.assert_allclose(action, np.tile(expected, (32, 1)), rtol=1e-5)
    else:
        assert np.all(np.abs(action - expected) <= tolerance * (ACTION_HIGH - ACTION_LOW))


@pytest.mark.parametrize("make", [
    lambda: TD3("dict", ACTION_LOW, ACTION_HIGH, TD3Config(anchor="reference", d_model=16), 0),
    lambda: TD3("vector", ACTION_LOW, ACTION_HIGH, TD3Config(anchor="reference"), 0),
    lambda: PPO(observation_space("dict"), ACTION_LOW, ACTION_HIGH, PPOConfig(anchor="reference"), 0),
    lambda: CEM(observation_space("dict"), ACTION_LOW, ACTION_HIGH,
                CEMConfig(anchor="reference", observation="dict", initial_std=0.3), 0),
])
def test_a_reference_anchored_policy_starts_at_the_reference_in_each_state(make, tmp_path):
    from control.interview.reference import reactive_reference_action, reference_action

    agent = make()
    env = BatchedInterviewEnv(64, observation="dict")
    obs = env.reset(seed=0)[0]
    for _ in range(6):  # a few turns in: the history holds the patient's reactions
        obs = env.step(reference_action(obs["vector"]))[0]
    dict_layout = agent.__class__ is not TD3 or agent.observation == "dict"
    view = obs if dict_layout else obs["vector"]
    action = agent.act(view, explore=False)
    expected = reactive_reference_action(obs) if dict_layout else reference_action(obs["vector"])
    span = ACTION_HIGH - ACTION_LOW
    # within the sigmoid's kept range (a reference at a bound starts 2 % of the span inside it)
    assert np.all(np.abs(action - expected) <= 0.03 * span)
    assert np.ptp(action, axis=0).max() > 0.05 * span.max()  # it varies with the state, as the reference does
    agent.save(tmp_path / "a.pt")  # the prior is part of the saved config
    again = type(agent).load(tmp_path / "a.pt")
    assert again.config.anchor == "reference"
    np.testing.assert_array_equal(again.act(view, explore=False), action)


def test_the_reactive_rule_is_the_rule_until_a_reaction_is_seen():
    from control.interview.reference import reactive_reference_action, reference_action

    obs = _obs(32)  # the greeting: no reaction yet
    np.testing.assert_array_equal(reactive_reference_action(obs), reference_action(obs["vector"]))


def test_the_reference_anchor_needs_the_interview_layout():
    with pytest.raises(ValueError, match="reference"):
        TD3(3, [-2.0], [2.0], TD3Config(anchor="reference"), 0)
    with pytest.raises(ValueError, match="anchor"):
        check_anchor("references")


def test_bad_anchors_are_refused():
    for bad in ((0.1, 0.2, 0.3, 0.4, 1.5), (0.1, 0.2, 0.3, 0.4, float("nan")), "centre", ()):
        with pytest.raises(ValueError, match="anchor"):
            check_anchor(bad)
    with pytest.raises(ValueError, match="anchor must be 5"):
        check_anchor((0.1, 0.2), 5)
    with pytest.raises(ValueError, match="anchor must be 5"):  # the learner checks the count
        TD3("vector", ACTION_LOW, ACTION_HIGH, TD3Config(anchor=(0.1, 0.2)), 0)
    assert check_anchor((0.3,)) == (0.3,)  # a 1-D action (Pendulum) may be anchored


def test_calibrated_uncertainty_puts_the_quantile_on_the_threshold():
    raw = np.random.default_rng(0).gamma(2.0, size=4000)
    ref = uncertainty_reference(raw)
    u = calibrated_uncertainty(raw, ref)
    share = float(np.mean(u > TurnManagerConfig.uncertainty_threshold))
    assert share == pytest.approx(1.0 - UNCERTAINTY_QUANTILE, abs=0.01)
    assert uncertainty_reference(np.zeros(10)) is None  # nothing to scale by: left raw


def test_ppo_state_dependent_sigma_varies_and_is_saved(tmp_path):
    agent = PPO(observation_space("dict"), ACTION_LOW, ACTION_HIGH, PPOConfig(state_dependent_std=True), 0)
    import torch

    with torch.no_grad():
        agent.actor.std_head.weight.normal_(0.0, 0.5, generator=torch.Generator().manual_seed(1))
    obs = _obs(64)
    raw = agent.raw_uncertainty(obs)
    assert raw.shape == (64,) and raw.std() > 0
    agent.calibrate_uncertainty(obs)
    agent.save(tmp_path / "p.pt")
    again = PPO.load(tmp_path / "p.pt")
    assert again.uncertainty_reference == agent.uncertainty_reference
    np.testing.assert_array_equal(again.uncertainty(obs), agent.uncertainty(obs))


def test_td3_critic_disagreement_is_calibrated_and_saved(tmp_path):
    agent = TD3("dict", ACTION_LOW, ACTION_HIGH, TD3Config(d_model=16), 0)
    obs = _obs(64)
    agent.calibrate_uncertainty(obs)
    u = agent.uncertainty(obs)
    assert 0.0 < float(np.mean(u > TurnManagerConfig.uncertainty_threshold)) < 0.2
    agent.save(tmp_path / "t.pt")
    np.testing.assert_array_equal(TD3.load(tmp_path / "t.pt").uncertainty(obs), u)


def test_n_step_transitions_sum_the_discounted_rewards_and_stop_at_the_end():
    from control.learners.replay import ReplayBuffer
    from control.learners.td3 import _NStep

    replay, window = ReplayBuffer(100, 2, 1), _NStep(1, 3, 0.9)
    for t in range(5):  # a 5-step episode of reward 1, terminated at the last step
        window.push(np.full((1, 2), t, np.float32), np.zeros((1, 1), np.float32), np.array([1.0]),
                    np.full((1, 2), t + 1, np.float32), np.array([t == 4]), np.array([False]), replay)
    assert len(replay) == 5
    np.testing.assert_allclose(replay.reward[:5], [2.71, 2.71, 2.71, 1.9, 1.0], rtol=1e-6)
    np.testing.assert_allclose(replay.discount[:5], [0.729, 0.729, 0.729, 0.81, 0.9], rtol=1e-6)
    np.testing.assert_array_equal(replay.done[:5], [0, 0, 1, 1, 1])
    np.testing.assert_array_equal(replay.next_obs[:5, 0], [3, 4, 5, 5, 5])


def test_a_normalised_k_step_reward_is_the_sum_of_k_normalised_rewards():
    import torch

    agent = TD3("vector", ACTION_LOW, ACTION_HIGH, TD3Config(normalise_reward=True), 0)
    agent.reward_shift, agent.reward_scale = 0.8, 0.2
    gamma = agent.config.gamma
    # the update's target for a 3-step row of rewards 1, 1, 1 with no bootstrap (done)
    rows = {"obs": np.zeros((1, 20), np.float32), "next_obs": np.zeros((1, 20), np.float32),
            "action": np.zeros((1, 5), np.float32), "done": np.ones(1, np.float32),
            "reward": np.array([1 + gamma + gamma ** 2], np.float32), "discount": np.array([gamma ** 3], np.float32)}
    captured = {}
    original = torch.nn.functional.mse_loss
    torch.nn.functional.mse_loss = lambda q, y: captured.setdefault("y", y) is not None and original(q, y)
    try:
        agent.update(rows)
    finally:
        torch.nn.functional.mse_loss = original
    expected = sum(gamma ** j * (1.0 - 0.8) / 0.2 for j in range(3))
    assert float(captured["y"][0]) == pytest.approx(expected, rel=1e-5)


def test_correlated_exploration_is_held_within_an_episode():
    env = BatchedInterviewEnv(64, observation="vector")
    steps = {}
    for rho in (0.0, 0.9):
        agent = PPO(observation_space("vector"), ACTION_LOW, ACTION_HIGH,
                    PPOConfig(observation="vector", noise_correlation=rho, rollout_steps=6), 0)
        obs, _ = env.reset(seed=0)
        batch, *_ = agent._rollout(env, __import__("control.learners.fusion", fromlist=["x"]).obs_to_tensors(obs),
                                   np.zeros(64), [])
        a = batch[1].numpy().reshape(6, 64, 5)
        mean = a.mean(1, keepdims=True)
        d = a - mean
        steps[rho] = float(np.mean(d[1:] * d[:-1]) / np.mean(d * d))  # lag-1 autocorrelation
    assert steps[0.0] < 0.3 < 0.6 < steps[0.9]
