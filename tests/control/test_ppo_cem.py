"""PPO and CEM on a small fake batched env: bounds, determinism, checkpoints, learning; a smoke run on
the real batched env."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from control.interview.spaces import MODALITIES, VECTOR_DIM, WINDOW_OF, observation_space
from control.learners.cem import CEM, CEMConfig
from control.learners.fusion import random_dict_batch
from control.learners.ppo import PPO, PPOConfig

LOW = np.array([10, 3, 0.40, 0.00, 0.85], np.float32)
HIGH = np.array([24, 9, 0.85, 0.70, 1.15], np.float32)
STEPS = 25


pytestmark = pytest.mark.usefixtures("one_torch_thread")


class FakeBatchedEnv(VectorEnv):
    """The batched-env contract with a learnable toy reward: −‖a01 − target(obs)‖², target = 0.2 + 0.6·x[:5].

    Observations are fresh uniform draws every step (in the dict layout with each modality
    dropped with probability ``modality_dropout``); every episode is 25 steps, in lockstep,
    autoreset SAME_STEP.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int, observation: str = "vector", modality_dropout: float = 0.0):
        self.num_envs, self.kind, self.p = num_envs, observation, modality_dropout
        self.single_observation_space = observation_space(observation)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.single_action_space = spaces.Box(LOW, HIGH, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.rng, self.t, self.steps = np.random.default_rng(0), 0, 0

    def _draw(self):
        obs = random_dict_batch(self.num_envs, self.rng)
        obs["kappa"] = (self.rng.random((self.num_envs, len(MODALITIES))) >= self.p).astype(np.float32)
        for m, (name, index) in enumerate(MODALITIES.items()):
            gone = obs["kappa"][:, m] == 0
            obs[WINDOW_OF[name]][gone] = 0.0
            obs["vector"][np.ix_(gone, list(index))] = 0.0
        self._vector = obs["vector"]
        return obs if self.kind == "dict" else obs["vector"]

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.t = 0
        return self._draw(), {}

    def step(self, actions):
        actions = np.asarray(actions, np.float64)
        assert actions.shape == (self.num_envs, 5)
        assert np.all(actions >= LOW - 1e-5) and np.all(actions <= HIGH + 1e-5), "action out of bounds"
        a01 = (actions - LOW) / (HIGH - LOW)
        reward = -((a01 - (0.2 + 0.6 * self._vector[:, :5])) ** 2).sum(-1)
        self.t += 1
        self.steps += 1
        terminated = np.full(self.num_envs, self.t == STEPS)
        infos = {"metrics": np.zeros((self.num_envs, 10))}
        if self.t == STEPS:
            infos["final_obs"] = self._vector.copy()
            self.t = 0
        return self._draw(), reward.astype(np.float32), terminated, np.zeros(self.num_envs, bool), infos


def evaluate(agent, observation: str = "vector", n: int = 16, seed: int = 12345) -> float:
    env = FakeBatchedEnv(n, observation)
    obs, _ = env.reset(seed=seed)
    total = np.zeros(n)
    for _ in range(STEPS):
        obs, reward, *_ = env.step(agent.act(obs, explore=False))
        total += reward
    return float(total.mean())


SMALL_PPO = PPOConfig(hidden=32, d_model=16, heads=2, epochs=2, minibatch_size=64)
# The toy reward of a step depends on that step's action only, so a short horizon (γ 0.5) keeps the
# unrelated rewards of later steps out of the advantages; the learner's default stays DESIGN.md's γ.
VECTOR_PPO = PPOConfig(observation="vector", hidden=64, learning_rate=3e-3, epochs=5, minibatch_size=200, gamma=0.5)
SMALL_CEM = CEMConfig(population=16)


def make_ppo(config=SMALL_PPO, seed=0, observation="dict"):
    return PPO(observation_space(observation), LOW, HIGH, config, seed)


def params(module_or_agent) -> list[torch.Tensor]:
    return [p.detach().clone() for p in (*module_or_agent.actor.parameters(), *module_or_agent.critic.parameters())]


# --- PPO -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("fusion", ["transformer", "concat"])
def test_ppo_actions_in_bounds_and_shapes(fusion):
    agent = make_ppo(PPOConfig(hidden=32, fusion=fusion, init_log_std=1.0))  # σ ≈ 2.7: most samples clipped
    obs = random_dict_batch(50, np.random.default_rng(0))
    for explore in (True, False):
        action = agent.act(obs, explore)
        assert action.shape == (50, 5) and action.dtype == np.float32
        assert np.all(action >= LOW) and np.all(action <= HIGH)
    single = agent.act({k: v[0] for k, v in obs.items()}, explore=True)
    assert single.shape == (5,)
    unc = agent.uncertainty(obs)
    assert unc.shape == (50,) and np.allclose(unc, np.exp(1.0), rtol=1e-5)
    assert np.ndim(agent.uncertainty({k: v[0] for k, v in obs.items()})) == 0


def test_ppo_is_deterministic_and_uses_the_callback():
    runs = []
    for _ in range(2):
        agent, calls = make_ppo(PPOConfig(hidden=32, d_model=16, heads=2, epochs=2, minibatch_size=64,
                                          channel_dropout=0.3)), []
        agent.learn(FakeBatchedEnv(4, "dict", modality_dropout=0.2), episodes=8,
                    callback=lambda done, stats, calls=calls: calls.append((done, stats)))
        runs.append((params(agent), calls))
    for a, b in zip(runs[0][0], runs[1][0]):
        assert torch.equal(a, b)
    calls = runs[0][1]
    assert [done for done, _ in calls] == [4, 8]
    assert {"mean_return", "episodes", "policy_loss", "value_loss", "entropy", "approx_kl", "std"} <= set(calls[0][1])
    assert calls[0][1]["episodes"] == 4 and np.isfinite(calls[-1][1]["mean_return"])
    other = make_ppo(seed=1)
    assert not all(torch.equal(a, b) for a, b in zip(params(other), params(make_ppo(seed=0))))


def test_ppo_save_load_round_trip_and_bad_checkpoints(tmp_path):
    agent = make_ppo(SMALL_PPO)
    agent.learn(FakeBatchedEnv(4, "dict"), episodes=4)
    path = tmp_path / "ppo.pt"
    agent.save(path)
    assert list(tmp_path.iterdir()) == [path]  # no temp file left behind
    loaded = PPO.load(path, observation_space("dict"), LOW, HIGH)
    obs = random_dict_batch(9, np.random.default_rng(1))
    np.testing.assert_array_equal(loaded.act(obs, explore=False), agent.act(obs, explore=False))
    np.testing.assert_array_equal(loaded.act(obs, explore=True), agent.act(obs, explore=True))  # RNG state too
    assert loaded.config == agent.config and loaded.updates == agent.updates == 1

    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable PPO checkpoint"):
        PPO.load(tmp_path / "junk.pt")
    torch.save({"format": "ameca-sim/td3/1"}, tmp_path / "td3.pt")
    with pytest.raises(ValueError, match="format ameca-sim/ppo/2"):
        PPO.load(tmp_path / "td3.pt")
    with pytest.raises(ValueError, match="observation shapes"):
        PPO.load(path, observation_space("vector"))
    with pytest.raises(ValueError, match="action_high"):
        PPO.load(path, action_high=HIGH + 1)
    state = torch.load(path, weights_only=True)
    state["config"]["hidden"] = 16  # the weights no longer fit the networks
    torch.save(state, tmp_path / "mismatch.pt")
    with pytest.raises(ValueError, match="does not match the PPO networks"):
        PPO.load(tmp_path / "mismatch.pt")


def test_ppo_rejects_bad_spaces_and_envs():
    with pytest.raises(ValueError, match="layout"):
        PPO(observation_space("vector"), LOW, HIGH, PPOConfig(observation="dict"))
    with pytest.raises(ValueError, match="high > low"):
        PPO(observation_space("dict"), HIGH, LOW)
    agent = make_ppo(SMALL_PPO)
    env = FakeBatchedEnv(2, "dict")
    env.single_action_space = spaces.Box(LOW, HIGH + 1)
    with pytest.raises(ValueError, match="action space"):
        agent.learn(env, episodes=2)


def test_ppo_improves_the_fake_return():
    agent = make_ppo(VECTOR_PPO, observation="vector")
    before = evaluate(agent)
    agent.learn(FakeBatchedEnv(16, "vector"), episodes=16 * 30)  # 30 updates
    after = evaluate(agent)
    assert after > before + 0.5 * abs(before), (before, after)


# --- CEM -----------------------------------------------------------------------------------------


def make_cem(config=SMALL_CEM, seed=0, observation="vector"):
    return CEM(observation_space(observation), LOW, HIGH, config, seed)


def test_cem_actions_in_bounds_and_dict_input():
    agent = make_cem()
    agent.mean = np.random.default_rng(0).normal(0, 30, agent.parameter_count)  # saturating sigmoids
    obs = random_dict_batch(20, np.random.default_rng(0))
    action = agent.act(obs["vector"], explore=False)
    assert action.shape == (20, 5) and np.all(action >= LOW) and np.all(action <= HIGH)
    assert agent.act(obs["vector"][0], explore=False).shape == (5,)
    u = agent.uncertainty(obs["vector"])  # the search distribution's spread of actions at each state
    assert u.shape == (20,) and np.all(np.isfinite(u)) and np.all(u >= 0) and u.std() > 0
    agent.std[:] = 0.0  # a collapsed search is sure everywhere
    np.testing.assert_allclose(agent.uncertainty(obs["vector"]), np.zeros(20), atol=1e-9)
    dict_agent = make_cem(CEMConfig(population=16, observation="dict"), observation="dict")
    assert dict_agent.act(obs, explore=False).shape == (20, 5)


def test_cem_is_deterministic_and_checks_the_population():
    agents = [make_cem(seed=3) for _ in range(2)]
    calls = []
    for agent in agents:
        agent.learn(FakeBatchedEnv(16), episodes=32, callback=lambda done, stats: calls.append(done))
    np.testing.assert_array_equal(agents[0].mean, agents[1].mean)
    np.testing.assert_array_equal(agents[0].std, agents[1].std)
    assert calls == [16, 32, 16, 32] and agents[0].generations == 2
    with pytest.raises(ValueError, match="num_envs == population"):
        make_cem().learn(FakeBatchedEnv(8), episodes=8)
    with pytest.raises(ValueError, match="num_envs == population"):
        make_cem(CEMConfig(population=8, episodes_per_candidate=2)).learn(FakeBatchedEnv(8), episodes=8)
    make_cem(CEMConfig(population=4, episodes_per_candidate=2)).learn(FakeBatchedEnv(8), episodes=8)


def test_cem_save_load_round_trip_and_bad_checkpoints(tmp_path):
    agent = make_cem()
    agent.learn(FakeBatchedEnv(16), episodes=16)
    path = tmp_path / "cem.pt"
    agent.save(path)
    loaded = CEM.load(path, observation_space("vector"), LOW, HIGH)
    obs = np.random.default_rng(2).random((7, VECTOR_DIM), np.float32)
    np.testing.assert_array_equal(loaded.act(obs, explore=False), agent.act(obs, explore=False))
    assert loaded.generations == 1 and loaded.rng.random() == agent.rng.random()
    (tmp_path / "junk.pt").write_bytes(b"\x00" * 10)
    with pytest.raises(ValueError, match="not a readable CEM checkpoint"):
        CEM.load(tmp_path / "junk.pt")
    with pytest.raises(ValueError, match="format ameca-sim/cem/2"):
        CEM.load(_save_other(tmp_path))
    with pytest.raises(ValueError, match="observation shapes"):
        CEM.load(path, observation_space("dict"))
    state = torch.load(path, weights_only=True)
    state["mean"] = state["mean"][:-1]
    torch.save(state, tmp_path / "short.pt")
    with pytest.raises(ValueError, match="does not match the CEM policy"):
        CEM.load(tmp_path / "short.pt")


def _save_other(tmp_path):
    make_ppo(SMALL_PPO).save(tmp_path / "ppo.pt")
    return tmp_path / "ppo.pt"


def test_cem_improves_the_fake_return():
    agent = make_cem(CEMConfig())
    before = evaluate(agent)
    agent.learn(FakeBatchedEnv(64), episodes=64 * 120)  # 120 generations
    after = evaluate(agent)
    assert after > before + 0.4 * abs(before), (before, after)  # about half the gap closes


# --- Smoke test on the real batched env ----------------------------------------------------------


@pytest.mark.parametrize("observation", ["vector", "dict"])
def test_learners_run_on_the_real_batched_env(observation):
    batched = pytest.importorskip("control.interview.batched")
    ppo_env = batched.BatchedInterviewEnv(4, observation=observation, modality_dropout=0.2)
    low, high = ppo_env.single_action_space.low, ppo_env.single_action_space.high
    ppo = PPO(ppo_env.single_observation_space, low, high,
              PPOConfig(observation=observation, hidden=32, d_model=16, heads=2, epochs=1, channel_dropout=0.1), 0)
    calls = []
    ppo.learn(ppo_env, episodes=8, callback=lambda done, stats: calls.append((done, stats)))
    assert [done for done, _ in calls] == [4, 8] and np.isfinite(calls[-1][1]["mean_return"])
    obs, _ = ppo_env.reset(seed=7)
    action = ppo.act(obs, explore=False)
    assert action.shape == (4, 5) and np.all(action >= low) and np.all(action <= high)

    cem_env = batched.BatchedInterviewEnv(8, observation=observation)
    cem = CEM(cem_env.single_observation_space, low, high, CEMConfig(population=8, observation=observation), 0)
    stats = cem.learn(cem_env, episodes=16)
    assert cem.generations == 2 and np.isfinite(stats["mean_return"])
    assert cem.act(cem_env.reset(seed=1)[0], explore=False).shape == (8, 5)
