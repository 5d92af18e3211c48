"""TD3 learner and replay buffer: bounds, determinism, checkpoints, and (slow) solving Pendulum-v1."""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import pytest
import torch

import control.interview.env  # noqa: F401  (registers AmecaInterview-v0)
from control.learners.replay import ReplayBuffer
from control.learners.td3 import TD3, TD3Config, train

LOW = np.array([10, 3, 0.40, 0.00, 0.85], np.float32)
HIGH = np.array([24, 9, 0.85, 0.70, 1.15], np.float32)
SMALL = TD3Config(hidden=32, batch_size=16, learning_starts=50, replay_size=1000)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def random_batch(rng: np.random.Generator, n: int = 16, obs_dim: int = 20) -> dict:
    return {"obs": rng.random((n, obs_dim), np.float32), "action": rng.uniform(LOW, HIGH, (n, 5)).astype(np.float32),
            "reward": rng.random(n, np.float32), "next_obs": rng.random((n, obs_dim), np.float32),
            "done": (rng.random(n) < 0.1).astype(np.float32)}


# --- Replay buffer -------------------------------------------------------------------------------


def test_replay_wraps_around_keeping_the_newest():
    buffer = ReplayBuffer(capacity=4, obs_dim=2, action_dim=1)
    for i in range(6):
        buffer.add([i, i], [i], i, [i + 1, i + 1], i == 5)
    assert len(buffer) == 4 and buffer.next_index == 2
    assert sorted(buffer.reward.tolist()) == [2, 3, 4, 5]
    assert buffer.done[1] == 1.0  # transition 5 landed in slot 1


def test_replay_sampling_is_seeded_and_consistent():
    buffer = ReplayBuffer(capacity=10, obs_dim=2, action_dim=1)
    for i in range(7):
        buffer.add([i, -i], [i], i, [i + 1, 0], False)
    a = buffer.sample(32, np.random.default_rng(3))
    b = buffer.sample(32, np.random.default_rng(3))
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])
    assert a["obs"].shape == (32, 2) and a["action"].shape == (32, 1) and a["reward"].shape == (32,)
    assert set(a["reward"].tolist()) <= set(range(7))  # never an empty slot
    np.testing.assert_array_equal(a["obs"][:, 0], a["reward"])  # fields of one transition stay together


def test_replay_rejects_bad_shapes_and_empty_sampling():
    buffer = ReplayBuffer(capacity=4, obs_dim=3, action_dim=2)
    with pytest.raises(ValueError, match="obs has shape"):
        buffer.add([0, 0], [0, 0], 0, [0, 0, 0], False)
    with pytest.raises(ValueError, match="action has shape"):
        buffer.add([0, 0, 0], [0], 0, [0, 0, 0], False)
    with pytest.raises(ValueError, match="empty"):
        buffer.sample(1, np.random.default_rng(0))


def test_replay_save_load_round_trip_and_corrupt_file(tmp_path):
    buffer = ReplayBuffer(capacity=5, obs_dim=2, action_dim=1)
    for i in range(7):
        buffer.add([i, i], [i], i, [i, i], i % 2 == 0)
    buffer.save(tmp_path / "replay.npz")
    loaded = ReplayBuffer.load(tmp_path / "replay.npz")
    assert (loaded.size, loaded.next_index) == (buffer.size, buffer.next_index)
    np.testing.assert_array_equal(loaded.obs, buffer.obs)
    np.testing.assert_array_equal(loaded.done, buffer.done)
    assert list(tmp_path.iterdir()) == [tmp_path / "replay.npz"]  # no temp file left behind
    (tmp_path / "bad.npz").write_bytes(b"not an npz")
    with pytest.raises(ValueError, match="not a readable replay buffer"):
        ReplayBuffer.load(tmp_path / "bad.npz")


# --- TD3 -----------------------------------------------------------------------------------------


def test_actions_have_the_right_shape_and_stay_in_bounds():
    agent = TD3(20, LOW, HIGH, SMALL, seed=0)
    obs = np.random.default_rng(0).normal(0, 50, (500, 20)).astype(np.float32)  # extreme inputs saturate
    for explore in (False, True):
        batch = agent.act(obs, explore)
        assert batch.shape == (500, 5) and batch.dtype == np.float32
        assert np.all(batch >= LOW) and np.all(batch <= HIGH)
        assert agent.act(obs[0], explore).shape == (5,)
    with pytest.raises(ValueError, match="obs has shape"):
        agent.act(np.zeros(7), explore=False)


def test_update_reports_losses_and_moves_the_actor_every_policy_delay():
    agent = TD3(20, LOW, HIGH, SMALL, seed=0)
    rng = np.random.default_rng(0)
    first, second = agent.update(random_batch(rng)), agent.update(random_batch(rng))
    assert set(first) == {"critic_loss"} and set(second) == {"critic_loss", "actor_loss"}


def test_counterfactual_loss_is_reported_when_on():
    agent = TD3(20, LOW, HIGH, TD3Config(hidden=32, cf_weight=0.5, policy_delay=1), seed=0)
    batch = random_batch(np.random.default_rng(0))
    batch["counterfactual_obs"] = batch["obs"] + 0.1
    losses = agent.update(batch)
    assert losses["cf_loss"] > 0.0


def test_actor_loss_keeps_the_saturation_penalty_beside_the_counterfactual_loss():
    """Each actor-loss term moves the actor: with the counterfactual loss on, adding the saturation
    penalty must still change the update (it was once dropped when both were on)."""
    def actor_after(penalty: float) -> list[torch.Tensor]:
        cfg = TD3Config(hidden=32, cf_weight=0.5, policy_delay=1, saturation_penalty=penalty)
        agent = TD3(20, LOW, HIGH, cfg, seed=0)
        batch = random_batch(np.random.default_rng(0))
        batch["counterfactual_obs"] = batch["obs"] + 0.1
        losses = agent.update(batch)
        assert ("saturation_loss" in losses) == (penalty > 0) and "cf_loss" in losses
        return [p.detach().clone() for p in agent.actor.parameters()]

    without, with_penalty = actor_after(0.0), actor_after(10.0)
    assert any(not torch.equal(a, b) for a, b in zip(without, with_penalty))


def test_channel_dropout_needs_the_interview_layout():
    with pytest.raises(ValueError, match="modality layout"):
        TD3(3, [-2.0], [2.0], TD3Config(channel_dropout=0.1))  # Pendulum has no modalities
    with pytest.raises(ValueError, match="channel_dropout"):
        TD3Config(channel_dropout=1.5)


def test_same_seed_gives_identical_first_500_training_losses():
    def losses(seed):
        env = gym.make("Pendulum-v1")
        run = train(env, 550, SMALL, seed=seed, eval_every=10_000, eval_episodes=1)
        return run["losses"]

    a, b = losses(7), losses(7)
    assert len(a) == 500 and a == b
    assert losses(8) != a


def test_train_runs_on_the_interview_env_with_a_counterfactual():
    calls = []

    def counterfactual(obs_batch, rng):
        calls.append(obs_batch.shape)
        return np.clip(obs_batch + rng.normal(0, 0.05, obs_batch.shape), 0, 1).astype(np.float32)

    config = TD3Config(hidden=32, batch_size=16, learning_starts=30, cf_weight=0.1)
    run = train(gym.make("AmecaInterview-v0"), 60, config, seed=0, eval_every=60, eval_episodes=1,
                counterfactual=counterfactual)
    assert calls and calls[0] == (16, 20)
    assert any("cf_loss" in step for step in run["losses"])
    assert np.isfinite(run["evaluations"][-1]["mean_return"])


def test_checkpoint_round_trip_gives_identical_actions(tmp_path):
    agent = TD3(20, LOW, HIGH, SMALL, seed=3)
    rng = np.random.default_rng(0)
    for _ in range(4):
        agent.update(random_batch(rng))
    agent.save(tmp_path / "td3.pt")
    loaded = TD3.load(tmp_path / "td3.pt", obs_dim=20, action_low=LOW, action_high=HIGH)
    obs = rng.random((8, 20), np.float32)
    np.testing.assert_array_equal(loaded.act(obs, explore=False), agent.act(obs, explore=False))
    np.testing.assert_array_equal(loaded.act(obs, explore=True), agent.act(obs, explore=True))  # RNG state too
    assert loaded.config == agent.config and loaded.updates == agent.updates
    assert list(tmp_path.iterdir()) == [tmp_path / "td3.pt"]


def test_corrupt_or_mismatched_checkpoint_raises_value_error(tmp_path):
    TD3(20, LOW, HIGH, SMALL, seed=0).save(tmp_path / "td3.pt")
    with pytest.raises(ValueError, match="observation 'vector', expected 3"):
        TD3.load(tmp_path / "td3.pt", obs_dim=3)
    with pytest.raises(ValueError, match="action_high"):
        TD3.load(tmp_path / "td3.pt", action_high=HIGH + 1)
    data = (tmp_path / "td3.pt").read_bytes()
    (tmp_path / "truncated.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="not a readable TD3 checkpoint"):
        TD3.load(tmp_path / "truncated.pt")
    torch.save({"format": "something else"}, tmp_path / "foreign.pt")
    with pytest.raises(ValueError, match="not a TD3 checkpoint"):
        TD3.load(tmp_path / "foreign.pt")
    state = torch.load(tmp_path / "td3.pt", weights_only=True)
    state["config"]["hidden"] = 64  # weights no longer fit the networks
    torch.save(state, tmp_path / "mismatched.pt")
    with pytest.raises(ValueError, match="does not match the TD3 networks"):
        TD3.load(tmp_path / "mismatched.pt")


@pytest.mark.slow
def test_td3_solves_pendulum_within_20000_steps():
    """The paper's hyperparameters unchanged; Pendulum's 200-step time limit is a truncation."""
    start = time.perf_counter()
    run = train(gym.make("Pendulum-v1"), 20_000, TD3Config(), seed=0, eval_every=5000, eval_episodes=10,
                progress=lambda step, record: print(step, record, flush=True))
    final = run["evaluations"][-1]
    print(f"final mean return {final['mean_return']:.1f} at step {final['step']}, "
          f"{time.perf_counter() - start:.0f} s", flush=True)
    assert final["mean_return"] >= -250
