"""PPO (Schulman, Wolski, Dhariwal, Radford & Klimov 2017, "Proximal Policy Optimization
Algorithms") on the batched interview env, as DESIGN.md ("Learners") specifies it: a SiLU
actor-critic, GAE (Schulman et al. 2016) with λ 0.92, the clipped surrogate with ε 0.2 and an
entropy bonus of 0.004, γ 0.985.

Reads top to bottom like the paper: config, the actor-critic, acting (Gaussian policy), the
rollout with GAE advantages, the clipped-surrogate update (Algorithm 1, "PPO, Actor-Critic
Style"), checkpoints.

The policy is a Gaussian over the *normalised* action a01 ∈ [0, 1]^5 with a state-independent
log-std; the env gets ``low + clip(a01, 0, 1) · (high − low)``. Why normalised: the five action
channels have very different units and spans (deciseconds, counts, fractions), and in [0, 1]
units one initial σ and one entropy coefficient fit all of them. Why clip outside the
likelihood: the log-probability is that of the unclipped sample, so the importance ratio
π_new/π_old stays exact (clipping is treated as part of the environment, as in the usual PPO
implementations); the mean goes through a sigmoid so the deterministic action always lies
inside the box and the mean cannot drift far outside it, where clipping would make the
gradient vanish.

Actor and critic each have their own ``FusionEncoder`` (not one shared trunk): with a shared
trunk the value loss and the policy loss pull on one representation, need a tuned weighting,
and Andrychowicz et al. 2021 ("What matters in on-policy RL") found separate networks better on
continuous control; the encoders are small, so twice the encoder cost is affordable.

Every episode of the batched env lasts exactly 25 steps and ends in a true termination: no
bootstrap from the last state (the contract never truncates; a truncation would be treated as a
termination too). All randomness comes from ``seed``: a local ``torch.Generator`` (init,
sampling, minibatch order, channel dropout) and a ``numpy.random.Generator`` (env reset seeds);
nothing global is seeded.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from control.interview.spaces import OBSERVATIONS
from control.learners.checkpoint import (
    atomic_torch_save,
    read_checkpoint,
    rebuilding,
    rng_state,
    saved_config,
    set_rng_state,
)
from control.learners.common import (
    anchor_for,
    anchor_logits,
    calibrated_uncertainty,
    check_anchor,
    check_bounds,
    check_env,
    check_saved,
    check_space,
    is_prior,
    prior_logits,
    space_from_shapes,
    space_shapes,
    uncertainty_reference,
)
from control.learners.fusion import (
    FUSIONS,
    FusionEncoder,
    channel_dropout,
    index_obs,
    init_from,
    is_single,
    obs_to_tensors,
)

CHECKPOINT_FORMAT = "ameca-sim/ppo/2"  # 2: the dict layout's history, σ per state, reward normalisation


@dataclass(frozen=True)
class PPOConfig:
    hidden: int = 256  # width of the two SiLU hidden layers of the actor and of the critic (DESIGN.md)
    learning_rate: float = 3e-4  # Adam step size (the paper's MuJoCo setting)
    gamma: float = 0.985  # discount per step (DESIGN.md)
    gae_lambda: float = 0.92  # GAE λ (DESIGN.md)
    clip: float = 0.2  # ε of the clipped surrogate (DESIGN.md)
    entropy_coef: float = 0.004  # c2, entropy bonus weight (DESIGN.md)
    value_coef: float = 0.5  # c1, value-loss weight (separate networks, so it only rescales the critic's step)
    max_grad_norm: float = 0.5  # global gradient-norm clip (the common PPO implementations' value)
    rollout_steps: int = 25  # steps per sub-env per update: exactly one 25-step episode per sub-env
    epochs: int = 10  # passes over each rollout (the paper's MuJoCo setting)
    minibatch_size: int = 256  # samples per gradient step (the last one of an epoch may be smaller)
    init_log_std: float = -1.6  # initial log σ of the policy, normalised units: σ ≈ 0.2 of the span
    observation: str = "dict"  # "dict" (fusion encoder) or "vector" (the plain 20-D paper layout)
    fusion: str = "transformer"  # "transformer" (ours) or "concat" (XF ablation); unused for "vector"
    d_model: int = 16  # fusion encoder width (16 keeps a transformer forward+backward at batch 256 ≈ 4 ms on 1 CPU thread)
    heads: int = 4  # attention heads of the transformer fusion
    layers: int = 1  # transformer layers
    channel_dropout: float = 0.0  # reliability-aware channel dropout rate applied to the rollout observations
    # Residual start (Silver et al. 2018): the policy mean starts at this normalised action in
    # every state (None: the box centre, the paper's init); the network learns the residual.
    # "reference": a state-dependent start, the reference rule's action in each state
    # (control.learners.common.PRIORS), the mean's logits then a residual on it.
    anchor: tuple | str | None = None
    # A state-dependent log σ (a linear head on the actor's features, zero-initialised at
    # init_log_std): the policy can be sure where the return is clear and explore where it is
    # not, and its σ is then a per-state uncertainty for the turn manager. False: one free log σ.
    state_dependent_std: bool = False
    # Rewards centred and scaled by the first rollout's mean and SD (fixed afterwards) before the
    # value function sees them: values span O(1) rather than ~18 (cf. TD3Config.normalise_reward).
    normalise_reward: bool = False
    # Temporally correlated exploration (autoregressive noise, Korenkevych et al. 2019): the
    # rollout's standard-normal noise follows ε_t = ρ ε_{t-1} + √(1 − ρ²) ξ_t within an episode
    # (fresh at each episode's start), so a deviation is held for several items and its effect on
    # rapport, which builds over items, shows in the return; each step's marginal stays N(μ, σ²),
    # the likelihood the clipped surrogate uses. 0: independent noise (the paper).
    noise_correlation: float = 0.0

    def __post_init__(self):
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {self.observation!r}")
        if self.fusion not in FUSIONS:
            raise ValueError(f"fusion must be one of {FUSIONS}, got {self.fusion!r}")
        if not 0.0 <= self.channel_dropout <= 1.0:
            raise ValueError(f"channel_dropout must be in [0, 1], got {self.channel_dropout}")
        if not 0.0 <= self.noise_correlation < 1.0:
            raise ValueError(f"noise_correlation must be in [0, 1), got {self.noise_correlation}")
        if min(self.rollout_steps, self.epochs, self.minibatch_size, self.hidden) < 1:
            raise ValueError("rollout_steps, epochs, minibatch_size and hidden must be >= 1")
        object.__setattr__(self, "anchor", check_anchor(self.anchor))


# --- The actor-critic ----------------------------------------------------------------------------


def _mlp(in_dim: int, hidden: int, out_dim: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, hidden), nn.SiLU(), nn.Linear(hidden, hidden), nn.SiLU(),
                         nn.Linear(hidden, out_dim))


class Actor(nn.Module):
    """FusionEncoder → Dense+SiLU ×2 → Dense(5) → Sigmoid: the mean of a01; plus a free log σ (5,)."""

    def __init__(self, config: PPOConfig, action_dim: int, generator: torch.Generator):
        super().__init__()
        self.encoder = FusionEncoder(config.observation, config.fusion, config.d_model, config.heads, config.layers,
                                     generator)
        with torch.random.fork_rng(devices=[]):
            self.head = _mlp(self.encoder.out_dim, config.hidden, action_dim)
        init_from(self.head, generator)
        with torch.no_grad():  # a small last layer: every mean starts at the anchor (default: the box centre)
            self.head[-1].weight.mul_(0.01)
            self.head[-1].bias.copy_(torch.as_tensor(anchor_logits(config.anchor, action_dim), dtype=torch.float32))
        self.prior = config.anchor if is_prior(config.anchor) else None
        self.log_std = nn.Parameter(torch.full((action_dim,), float(config.init_log_std)))
        self.std_head = None
        if config.state_dependent_std:  # from the last hidden layer; starts at log_std everywhere
            with torch.random.fork_rng(devices=[]):  # zeroed below; its default init must not touch the global RNG
                self.std_head = nn.Linear(config.hidden, action_dim)
            with torch.no_grad():
                self.std_head.weight.zero_()
                self.std_head.bias.zero_()

    def forward(self, obs) -> torch.Tensor:
        return self.mean_and_log_std(obs)[0]

    def mean_and_log_std(self, obs) -> tuple[torch.Tensor, torch.Tensor]:
        """The mean of a01 and log σ (the free log σ, broadcast; or per state, clamped to [-5, 0])."""
        hidden = self.head[:-1](self.encoder(obs))
        logits = self.head[-1](hidden)
        if self.prior is not None:  # the head is a residual on the prior's logits
            logits = logits + torch.as_tensor(prior_logits(self.prior, obs), dtype=torch.float32)
        mean = torch.sigmoid(logits)
        if self.std_head is None:
            return mean, self.log_std.expand_as(mean)
        return mean, (self.log_std + self.std_head(hidden)).clamp(-5.0, 0.0)


class Critic(nn.Module):
    """FusionEncoder → Dense+SiLU ×2 → Dense(1): V(s)."""

    def __init__(self, config: PPOConfig, generator: torch.Generator):
        super().__init__()
        self.encoder = FusionEncoder(config.observation, config.fusion, config.d_model, config.heads, config.layers,
                                     generator)
        with torch.random.fork_rng(devices=[]):
            self.head = _mlp(self.encoder.out_dim, config.hidden, 1)
        init_from(self.head, generator)

    def forward(self, obs) -> torch.Tensor:
        return self.head(self.encoder(obs)).squeeze(-1)


def _log_prob(mean: torch.Tensor, log_std: torch.Tensor, action01: torch.Tensor) -> torch.Tensor:
    """log N(a01; mean, σ²) summed over the action dims."""
    z = (action01 - mean) * torch.exp(-log_std)
    return (-0.5 * z.pow(2) - log_std - 0.5 * math.log(2.0 * math.pi)).sum(-1)


# --- The agent -----------------------------------------------------------------------------------


class PPO:
    def __init__(self, observation_space: gym.Space, action_low, action_high, config: PPOConfig = PPOConfig(),
                 seed: int = 0):
        self.config = config
        self.observation_shapes = space_shapes(observation_space)
        check_space(self.observation_shapes, config.observation)
        self.action_low, self.action_high = check_bounds(action_low, action_high)
        self.action_dim = self.action_low.size
        self._low, self._span = torch.as_tensor(self.action_low), torch.as_tensor(self.action_high - self.action_low)
        self.generator = torch.Generator().manual_seed(seed)
        self.rng = np.random.default_rng(seed)
        anchor_for(config.anchor, self.action_dim)
        self.actor = Actor(config, self.action_dim, self.generator)
        self.critic = Critic(config, self.generator)
        self.optimizer = torch.optim.Adam([*self.actor.parameters(), *self.critic.parameters()],
                                          lr=config.learning_rate)
        self.updates = 0  # rollout updates done
        self.reward_shift, self.reward_scale = 0.0, 1.0  # normalise_reward: set from the first rollout
        self.reward_fixed = False
        self._noise: torch.Tensor | None = None  # the rollout's correlated exploration noise
        self.uncertainty_reference: float | None = None  # calibrate_uncertainty
        self.episodes_done = 0  # training episodes finished over all learn calls

    # --- Acting ----------------------------------------------------------------------------------

    def _to_env(self, action01: torch.Tensor) -> torch.Tensor:
        return self._low + self._span * action01.clamp(0.0, 1.0)

    def act(self, obs, explore: bool) -> np.ndarray:
        """An env action in [low, high]: (5,) for one observation, (n, 5) for a batch.

        ``explore=False`` gives the policy mean; ``explore=True`` a sample of the Gaussian policy.
        """
        obs_t = obs_to_tensors(obs)
        with torch.no_grad():
            action01, log_std = self.actor.mean_and_log_std(obs_t)
            if explore:
                noise = torch.randn(action01.shape, generator=self.generator)
                action01 = action01 + noise * log_std.exp()
        action = self._to_env(action01).numpy()
        return action[0] if is_single(obs) else action

    def raw_uncertainty(self, obs) -> np.ndarray:
        """The policy's σ at ``obs`` in normalised action units, mean over the action dims: (n,), or
        () for one obs. With ``state_dependent_std`` it varies by state; otherwise it is one value."""
        with torch.no_grad():
            _, log_std = self.actor.mean_and_log_std(obs_to_tensors(obs))
            values = log_std.exp().mean(-1).numpy().astype(np.float32)
        return np.asarray(values[0]) if is_single(obs) else values

    def uncertainty(self, obs) -> np.ndarray:
        """``raw_uncertainty`` on the turn manager's scale (``calibrate_uncertainty``)."""
        return calibrated_uncertainty(self.raw_uncertainty(obs), self.uncertainty_reference)

    def calibrate_uncertainty(self, obs) -> None:
        """Fix the scale from a batch of training observations (control.learners.common)."""
        self.uncertainty_reference = uncertainty_reference(self.raw_uncertainty(obs))

    # --- Rollout and GAE -------------------------------------------------------------------------

    def _rollout(self, env, obs_t, running: np.ndarray, finished: list[float]):
        """``rollout_steps`` steps of every sub-env; returns the batch, the last obs and episode count."""
        cfg, n = self.config, env.num_envs
        observations, actions, log_probs, values, rewards, dones = [], [], [], [], [], []
        episodes = 0
        for _ in range(cfg.rollout_steps):
            policy_obs = channel_dropout(obs_t, cfg.channel_dropout, self.generator)
            with torch.no_grad():
                (mean, log_std), value = self.actor.mean_and_log_std(policy_obs), self.critic(policy_obs)
                fresh = torch.randn(mean.shape, generator=self.generator)
                rho = cfg.noise_correlation
                if rho > 0.0 and self._noise is not None and self._noise.shape == fresh.shape:
                    fresh = rho * self._noise + math.sqrt(1.0 - rho * rho) * fresh
                self._noise = fresh
                action01 = mean + fresh * log_std.exp()
                log_prob = _log_prob(mean, log_std, action01)
            next_obs, reward, terminated, truncated, _ = env.step(self._to_env(action01).numpy())
            reward = np.asarray(reward, np.float64).reshape(n)
            running += reward
            done = np.asarray(terminated, bool).reshape(n) | np.asarray(truncated, bool).reshape(n)
            if cfg.noise_correlation > 0.0 and done.any():  # a new episode starts with fresh noise
                self._noise[torch.as_tensor(done)] = torch.randn(int(done.sum()), self.action_dim,
                                                                 generator=self.generator)
            observations.append(policy_obs)
            actions.append(action01)
            log_probs.append(log_prob)
            values.append(value)
            rewards.append(torch.as_tensor(reward, dtype=torch.float32))
            dones.append(torch.as_tensor(done, dtype=torch.float32))
            for i in np.flatnonzero(done):
                finished.append(float(running[i]))
                running[i] = 0.0
            episodes += int(done.sum())
            obs_t = obs_to_tensors(next_obs)  # on a termination: already the next episode's first obs
        with torch.no_grad():
            last_value = self.critic(obs_t)
        raw = torch.stack(rewards)
        if cfg.normalise_reward and not self.reward_fixed:  # once, from the first rollout's rewards
            self.reward_shift, self.reward_scale = float(raw.mean()), float(max(raw.std().item(), 1e-3))
            self.reward_fixed = True
        advantages = self._gae((raw - self.reward_shift) / self.reward_scale, torch.stack(values), torch.stack(dones), last_value)
        returns = advantages + torch.stack(values)
        stacked = (_stack_obs(observations), torch.cat(actions), torch.cat(log_probs), advantages.reshape(-1),
                   returns.reshape(-1))
        return stacked, obs_t, episodes

    def _gae(self, rewards, values, dones, last_value) -> torch.Tensor:
        """Generalised advantage estimates (T, n); a termination cuts both the bootstrap and the trace."""
        cfg = self.config
        advantages = torch.zeros_like(rewards)
        trace = torch.zeros_like(last_value)
        for t in reversed(range(rewards.shape[0])):
            next_value = last_value if t == rewards.shape[0] - 1 else values[t + 1]
            live = 1.0 - dones[t]
            delta = rewards[t] + cfg.gamma * live * next_value - values[t]
            trace = delta + cfg.gamma * cfg.gae_lambda * live * trace
            advantages[t] = trace
        return advantages

    # --- The clipped-surrogate update ------------------------------------------------------------

    def update(self, batch) -> dict[str, float]:
        """``epochs`` passes of minibatch Adam on L^CLIP − c1·L^VF + c2·S over one rollout."""
        cfg = self.config
        obs, actions, old_log_probs, advantages, returns = batch
        count = actions.shape[0]
        totals = {"policy_loss": 0.0, "value_loss": 0.0, "entropy": 0.0, "approx_kl": 0.0, "clip_fraction": 0.0}
        steps = 0
        for _ in range(cfg.epochs):
            order = torch.randperm(count, generator=self.generator)
            for start in range(0, count, cfg.minibatch_size):
                index = order[start:start + cfg.minibatch_size]
                adv = advantages[index]
                if adv.numel() > 1:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                mb_obs = index_obs(obs, index)
                mean, log_std = self.actor.mean_and_log_std(mb_obs)
                log_prob = _log_prob(mean, log_std, actions[index])
                log_ratio = log_prob - old_log_probs[index]
                ratio = log_ratio.exp()
                policy_loss = -torch.minimum(ratio * adv, ratio.clamp(1.0 - cfg.clip, 1.0 + cfg.clip) * adv).mean()
                value_loss = 0.5 * (self.critic(mb_obs) - returns[index]).pow(2).mean()
                entropy = (log_std + 0.5 * math.log(2.0 * math.pi * math.e)).sum(-1).mean()  # of N(μ, σ²)
                loss = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * entropy
                self.optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_([*self.actor.parameters(), *self.critic.parameters()], cfg.max_grad_norm)
                self.optimizer.step()
                with torch.no_grad():
                    totals["policy_loss"] += policy_loss.item()
                    totals["value_loss"] += value_loss.item()
                    totals["entropy"] += entropy.item()
                    totals["approx_kl"] += ((ratio - 1.0) - log_ratio).mean().item()  # Schulman's k3 estimator
                    totals["clip_fraction"] += ((ratio - 1.0).abs() > cfg.clip).float().mean().item()
                steps += 1
        self.updates += 1
        return {k: v / steps for k, v in totals.items()}

    def learn(self, env, episodes: int, callback: Callable[[int, dict], None] | None = None) -> dict:
        """Trains on the batched ``env`` until at least ``episodes`` more training episodes have finished.

        Resets ``env`` once (seeded from this agent's generator), then alternates rollouts of
        ``rollout_steps`` steps per sub-env and updates. After every update calls
        ``callback(episodes_done, stats)``: episodes finished in this call so far; ``stats`` has
        ``mean_return`` (undiscounted, of the episodes finished since the last call; NaN if none),
        ``episodes`` (that count), the mean losses of the update, ``std`` (mean policy σ) and
        ``update``. Returns the last stats.
        """
        if episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {episodes}")
        check_env(env, self.action_low, self.action_high)
        obs, _ = env.reset(seed=int(self.rng.integers(2**31)))
        obs_t = obs_to_tensors(obs)
        running, finished = np.zeros(env.num_envs), []
        done, stats = 0, {}
        while done < episodes:
            batch, obs_t, count = self._rollout(env, obs_t, running, finished)
            losses = self.update(batch)
            done += count
            self.episodes_done += count
            stats = {"mean_return": float(np.mean(finished)) if finished else float("nan"), "episodes": len(finished),
                     **losses, "std": float(self.actor.log_std.detach().exp().mean()), "update": self.updates}
            finished.clear()
            if callback is not None:
                callback(done, stats)
        return stats

    # --- Checkpoints -----------------------------------------------------------------------------

    _MODULES = ("actor", "critic", "optimizer")

    def save(self, path: str | Path) -> None:
        """Everything needed to resume: config, layout, bounds, weights, optimiser, RNG states (atomic)."""
        atomic_torch_save({
            "format": CHECKPOINT_FORMAT, "config": asdict(self.config),
            "observation_shapes": {k: list(v) for k, v in self.observation_shapes.items()},
            "action_low": self.action_low.tolist(), "action_high": self.action_high.tolist(),
            "updates": self.updates, "episodes_done": self.episodes_done,
            "reward_normalisation": [self.reward_shift, self.reward_scale, self.reward_fixed],
            "uncertainty_reference": self.uncertainty_reference,
            "generator": self.generator.get_state(), "rng": rng_state(self.rng),
            **{name: getattr(self, name).state_dict() for name in self._MODULES},
        }, path)

    @classmethod
    def load(cls, path: str | Path, observation_space: gym.Space | None = None, action_low=None,
             action_high=None) -> PPO:
        """Rebuilds a saved agent; given a space/bounds, refuses a checkpoint made for another problem."""
        state = read_checkpoint(path, CHECKPOINT_FORMAT, "PPO")
        with rebuilding(path, "PPO networks"):
            check_saved(path, state, observation_space, action_low, action_high)
            config = saved_config(PPOConfig, state)
            shapes = {k: tuple(v) for k, v in state["observation_shapes"].items()}
            agent = cls(space_from_shapes(shapes), state["action_low"], state["action_high"], config)
            for name in cls._MODULES:
                getattr(agent, name).load_state_dict(state[name])
            agent.generator.set_state(state["generator"])
            set_rng_state(agent.rng, state["rng"])
            agent.updates, agent.episodes_done = int(state["updates"]), int(state["episodes_done"])
            shift, scale, fixed = state.get("reward_normalisation", (0.0, 1.0, False))
            agent.reward_shift, agent.reward_scale, agent.reward_fixed = float(shift), float(scale), bool(fixed)
            ref = state.get("uncertainty_reference")
            agent.uncertainty_reference = None if ref is None else float(ref)
        return agent


def _stack_obs(observations: list) -> torch.Tensor | dict[str, torch.Tensor]:
    """T batched observations → one batch of T·n, time-major (matching the flattened advantages)."""
    if isinstance(observations[0], dict):
        return {k: torch.cat([o[k] for o in observations]) for k in observations[0]}
    return torch.cat(observations)
