"""TD3 (Fujimoto, van Hoof & Meger 2018, "Addressing Function Approximation Error in Actor-Critic
Methods") for any Gymnasium env with a 1-D Box observation and a Box action, as DESIGN.md
("Learners") specifies it.

Reads top to bottom: config, networks, the agent (acting, the update, checkpoints), the loop.
Noise scales are in units of the normalised [0, 1] action, so they are multiplied by
``high - low``. All randomness comes from the ``seed``: a local ``torch.Generator`` (weight
init, exploration and target-policy noise) and a ``numpy.random.Generator`` (warm-up actions,
replay sampling, counterfactuals); nothing global is seeded.

Beyond the paper (DESIGN.md): the counterfactual consistency loss λ_cf·‖π(s) − π(s′)‖², added
to the actor loss, where s′ comes from a ``counterfactual(obs_batch, rng)`` callable passed to
``train`` (the counterfactual generator of a later step; without one the loss is off). It is
measured on the normalised [0, 1] action so every action channel weighs alike. Reliability-aware
channel dropout needs the fusion encoder's per-channel reliabilities, which this learner does
not have yet, so ``channel_dropout`` must stay 0.0 here.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from control.replay import ReplayBuffer

CHECKPOINT_FORMAT = "ameca-sim/td3/1"


@dataclass(frozen=True)
class TD3Config:
    hidden: int = 256  # width of every hidden layer, actor and critics
    learning_rate: float = 3e-4  # Adam step size, actor and critics
    gamma: float = 0.985  # discount per step
    tau: float = 0.005  # Polyak rate of the target networks
    replay_size: int = 200_000  # transitions the replay buffer keeps
    batch_size: int = 256  # transitions per update
    exploration_noise: float = 0.06  # Gaussian σ of the behaviour policy, normalised action units
    target_noise: float = 0.04  # Gaussian σ of target-policy smoothing, normalised action units
    target_noise_clip: float = 0.08  # the smoothing noise is clipped to ±this, normalised action units
    policy_delay: int = 2  # critic updates per actor (and target) update
    learning_starts: int = 1000  # env steps of uniform random actions before the first update
    cf_weight: float = 0.0  # λ_cf of the counterfactual consistency loss (needs a counterfactual generator)
    channel_dropout: float = 0.0  # reliability-aware channel dropout rate (needs the fusion encoder; 0 only)

    def __post_init__(self):
        if self.channel_dropout != 0.0:
            raise ValueError("channel_dropout needs the fusion encoder's channel reliabilities; only 0.0 is supported")
        if self.policy_delay < 1 or self.batch_size < 1 or self.replay_size < 1:
            raise ValueError("policy_delay, batch_size and replay_size must be >= 1")


# --- Networks ------------------------------------------------------------------------------------


class Actor(nn.Module):
    """Dense+LayerNorm+SiLU → Dense+SiLU → Dense(act_dim) → Sigmoid: an action in [0, 1]^act_dim."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: int):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(obs_dim, hidden), nn.LayerNorm(hidden), nn.SiLU(),
            nn.Linear(hidden, hidden), nn.SiLU(),
            nn.Linear(hidden, action_dim), nn.Sigmoid(),
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)


class TwinCritic(nn.Module):
    """Two independent Q(s, a) heads, each Dense+SiLU ×2 → 1, fed the normalised action."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: int):
        super().__init__()

        def q_net():
            return nn.Sequential(nn.Linear(obs_dim + action_dim, hidden), nn.SiLU(),
                                 nn.Linear(hidden, hidden), nn.SiLU(), nn.Linear(hidden, 1))

        self.q1, self.q2 = q_net(), q_net()

    def forward(self, obs: torch.Tensor, action01: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([obs, action01], dim=-1)
        return self.q1(x).squeeze(-1), self.q2(x).squeeze(-1)


def _init_from(module: nn.Module, generator: torch.Generator) -> None:
    """PyTorch's default Linear init, U(±1/√fan_in), drawn from a local generator."""
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            bound = 1.0 / math.sqrt(layer.in_features)
            with torch.no_grad():
                layer.weight.uniform_(-bound, bound, generator=generator)
                layer.bias.uniform_(-bound, bound, generator=generator)


# --- The agent -----------------------------------------------------------------------------------


class TD3:
    def __init__(self, obs_dim: int, action_low, action_high, config: TD3Config = TD3Config(), seed: int = 0):
        self.obs_dim, self.config = int(obs_dim), config
        self.action_low = np.asarray(action_low, np.float32).reshape(-1)
        self.action_high = np.asarray(action_high, np.float32).reshape(-1)
        if self.action_low.shape != self.action_high.shape or not np.all(self.action_high > self.action_low):
            raise ValueError(f"action bounds must have equal shapes and high > low, got {action_low}, {action_high}")
        self.action_dim = self.action_low.size
        self._low, self._span = torch.as_tensor(self.action_low), torch.as_tensor(self.action_high - self.action_low)
        self.generator = torch.Generator().manual_seed(seed)
        with torch.random.fork_rng(devices=[]):  # nn.Linear's own init draws from the global RNG; keep it untouched
            self.actor = Actor(self.obs_dim, self.action_dim, config.hidden)
            self.critic = TwinCritic(self.obs_dim, self.action_dim, config.hidden)
        _init_from(self.actor, self.generator)
        _init_from(self.critic, self.generator)
        self.actor_target = Actor(self.obs_dim, self.action_dim, config.hidden)
        self.critic_target = TwinCritic(self.obs_dim, self.action_dim, config.hidden)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=config.learning_rate)
        self.critic_optimizer = torch.optim.Adam(self.critic.parameters(), lr=config.learning_rate)
        self.updates = 0  # critic updates done; the actor moves every policy_delay-th

    def act(self, obs, explore: bool) -> np.ndarray:
        """The policy's action in [low, high] for one obs (obs_dim,) or a batch (n, obs_dim)."""
        obs_t = torch.as_tensor(np.asarray(obs, np.float32))
        if obs_t.shape[-1:] != (self.obs_dim,) or obs_t.ndim > 2:
            raise ValueError(f"obs has shape {tuple(obs_t.shape)}, expected ({self.obs_dim},) or (n, {self.obs_dim})")
        with torch.no_grad():
            action01 = self.actor(obs_t)
            if explore:
                noise = torch.randn(action01.shape, generator=self.generator) * self.config.exploration_noise
                action01 = (action01 + noise).clamp(0.0, 1.0)
        return self._to_env(action01).numpy()

    def _to_env(self, action01: torch.Tensor) -> torch.Tensor:
        return torch.minimum(torch.maximum(self._low + self._span * action01, self._low), self._low + self._span)

    def _to_unit(self, action: torch.Tensor) -> torch.Tensor:
        return ((action - self._low) / self._span).clamp(0.0, 1.0)

    def update(self, batch: dict) -> dict[str, float]:
        """One TD3 step on a replay batch (obs, action, reward, next_obs, done[, counterfactual_obs]).

        Returns ``critic_loss`` always; ``actor_loss`` (and ``cf_loss`` when a counterfactual batch
        is given and cf_weight > 0) only on the policy_delay-th update, when the actor moves.
        """
        cfg = self.config
        obs, next_obs = (torch.as_tensor(batch[k], dtype=torch.float32) for k in ("obs", "next_obs"))
        action01 = self._to_unit(torch.as_tensor(batch["action"], dtype=torch.float32))
        reward = torch.as_tensor(batch["reward"], dtype=torch.float32)
        done = torch.as_tensor(batch["done"], dtype=torch.float32)

        # Clipped double-Q target with target-policy smoothing (paper eq. 15 and 14).
        with torch.no_grad():
            noise = (torch.randn(action01.shape, generator=self.generator) * cfg.target_noise).clamp(
                -cfg.target_noise_clip, cfg.target_noise_clip)
            next_action01 = (self.actor_target(next_obs) + noise).clamp(0.0, 1.0)
            target_q1, target_q2 = self.critic_target(next_obs, next_action01)
            y = reward + cfg.gamma * (1.0 - done) * torch.minimum(target_q1, target_q2)
        q1, q2 = self.critic(obs, action01)
        critic_loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        self.critic_optimizer.zero_grad()
        critic_loss.backward()
        self.critic_optimizer.step()
        self.updates += 1
        losses = {"critic_loss": critic_loss.item()}
        if self.updates % cfg.policy_delay:
            return losses

        # Delayed deterministic policy gradient through Q1, then Polyak-average both targets.
        policy01 = self.actor(obs)
        actor_loss = -self.critic(obs, policy01)[0].mean()
        total = actor_loss
        if cfg.cf_weight > 0.0 and "counterfactual_obs" in batch:
            cf_obs = torch.as_tensor(batch["counterfactual_obs"], dtype=torch.float32)
            cf_loss = (policy01 - self.actor(cf_obs)).pow(2).sum(-1).mean()
            total = actor_loss + cfg.cf_weight * cf_loss
            losses["cf_loss"] = cf_loss.item()
        self.actor_optimizer.zero_grad()
        total.backward()
        self.actor_optimizer.step()
        with torch.no_grad():
            for net, target in ((self.actor, self.actor_target), (self.critic, self.critic_target)):
                for p, p_target in zip(net.parameters(), target.parameters()):
                    p_target.lerp_(p, cfg.tau)
        losses["actor_loss"] = actor_loss.item()
        return losses

    # --- Checkpoints -----------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Everything needed to resume: config, dims, bounds, weights, optimisers, RNG state (atomic write)."""
        state = {
            "format": CHECKPOINT_FORMAT, "config": asdict(self.config), "obs_dim": self.obs_dim,
            "action_low": self.action_low.tolist(), "action_high": self.action_high.tolist(),
            "updates": self.updates, "generator": self.generator.get_state(),
            **{name: getattr(self, name).state_dict() for name in self._MODULES},
        }
        path = Path(path)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                torch.save(state, f)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    _MODULES = ("actor", "critic", "actor_target", "critic_target", "actor_optimizer", "critic_optimizer")

    @classmethod
    def load(cls, path: str | Path, obs_dim: int | None = None, action_low=None, action_high=None) -> TD3:
        """Rebuilds a saved agent; given dims/bounds, refuses a checkpoint made for another problem."""
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as error:  # torch.load raises many types for a truncated or foreign file
            raise ValueError(f"{path} is not a readable TD3 checkpoint ({type(error).__name__})") from None
        if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"{path} is not a TD3 checkpoint of format {CHECKPOINT_FORMAT}")
        if obs_dim is not None and state["obs_dim"] != obs_dim:
            raise ValueError(f"{path} was made for obs_dim {state['obs_dim']}, expected {obs_dim}")
        for name, expected in (("action_low", action_low), ("action_high", action_high)):
            if expected is not None and not np.allclose(np.asarray(expected, np.float32).reshape(-1), state[name]):
                raise ValueError(f"{path} was made for {name} {state[name]}, expected {list(np.ravel(expected))}")
        try:
            known = {f.name for f in fields(TD3Config)}
            config = TD3Config(**{k: v for k, v in state["config"].items() if k in known})
            agent = cls(state["obs_dim"], state["action_low"], state["action_high"], config)
            for name in cls._MODULES:
                getattr(agent, name).load_state_dict(state[name])
            agent.generator.set_state(state["generator"])
            agent.updates = int(state["updates"])
        except (KeyError, RuntimeError, TypeError, ValueError) as error:
            raise ValueError(f"{path} does not match the TD3 networks ({type(error).__name__}: {error})") from None
        return agent


# --- The loop ------------------------------------------------------------------------------------


def evaluate(agent: TD3, env: gym.Env, episodes: int, seed: int) -> float:
    """Mean undiscounted return of the deterministic policy over ``episodes`` seeded episodes."""
    returns = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        total, finished = 0.0, False
        while not finished:
            obs, reward, terminated, truncated, _ = env.step(agent.act(obs, explore=False))
            total += float(reward)
            finished = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def train(env: gym.Env, total_steps: int, config: TD3Config = TD3Config(), seed: int = 0, eval_every: int = 5000,
          eval_episodes: int = 10, progress: Callable[[int, dict], None] | None = None,
          counterfactual: Callable[[np.ndarray, np.random.Generator], np.ndarray] | None = None,
          eval_env: gym.Env | None = None) -> dict:
    """Trains TD3 on ``env`` for ``total_steps`` env steps, one update per step after warm-up.

    Evaluates every ``eval_every`` steps (and at the end) on ``eval_env`` (default: a fresh
    ``gym.make(env.spec)``), calling ``progress(step, record)`` with each record. Returns
    ``{"agent", "evaluations": [{"step", "mean_return", "wall_s"}], "losses": [per-update dicts]}``.
    """
    if not isinstance(env.action_space, gym.spaces.Box) or len(env.observation_space.shape) != 1:
        raise ValueError("TD3 needs a Box action space and a 1-D observation space")
    if eval_env is None:
        if env.spec is None:
            raise ValueError("pass eval_env: env has no spec to make an evaluation copy from")
        eval_env = gym.make(env.spec)
    obs_dim = env.observation_space.shape[0]
    low, high = env.action_space.low, env.action_space.high
    agent = TD3(obs_dim, low, high, config, seed)
    rng = np.random.default_rng(seed)
    replay = ReplayBuffer(config.replay_size, obs_dim, low.size)
    evaluations, losses, start = [], [], time.perf_counter()

    obs, _ = env.reset(seed=seed)
    for step in range(1, total_steps + 1):
        if step <= config.learning_starts:
            action = rng.uniform(low, high).astype(np.float32)
        else:
            action = agent.act(obs, explore=True)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        replay.add(obs, action, reward, next_obs, terminated)  # truncation still bootstraps
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()

        if step > config.learning_starts:
            batch = replay.sample(config.batch_size, rng)
            if counterfactual is not None and config.cf_weight > 0.0:
                batch["counterfactual_obs"] = counterfactual(batch["obs"], rng)
            losses.append(agent.update(batch))

        if step % eval_every == 0 or step == total_steps:
            record = {"step": step, "mean_return": evaluate(agent, eval_env, eval_episodes, seed + 1_000_000),
                      "wall_s": time.perf_counter() - start}
            evaluations.append(record)
            if progress is not None:
                progress(step, record)
    return {"agent": agent, "evaluations": evaluations, "losses": losses}
