"""TD3 (Fujimoto, van Hoof & Meger 2018, "Addressing Function Approximation Error in Actor-Critic
Methods") for any Gymnasium env with a 1-D Box observation and a Box action, as DESIGN.md
("Learners") specifies it.

Reads top to bottom: config, networks, the agent (acting, the update, checkpoints), the loop.
Noise scales are in units of the normalised [0, 1] action, so they are multiplied by
``high - low``. All randomness comes from the ``seed``: a local ``torch.Generator`` (weight
init, exploration and target-policy noise) and a ``numpy.random.Generator`` (warm-up actions,
replay sampling, counterfactuals); nothing global is seeded.

Beyond the paper (DESIGN.md):

* Observations go through a ``control.learners.fusion.FusionEncoder`` (the transformer fusion of the
  Dict layout, its late-concatenation variant, or the plain vector), shared by actor and critics
  as in DrQ (Yarats et al. 2021): the critic loss trains it, the actor reads its features
  detached; the target networks have a Polyak-averaged copy. Any other 1-D Box environment
  (Pendulum) gets the identity.
* The counterfactual consistency loss λ_cf·‖π(s) − π(s′)‖², added to the actor loss, where s′
  comes from a ``counterfactual(obs_batch, rng)`` callable (``control.learners.counterfactual``); measured
  on the normalised [0, 1] action so every action channel weighs alike.
* Reliability-aware channel dropout (``control.learners.fusion.channel_dropout``): in every update each
  modality of each replayed observation is dropped with probability ``channel_dropout``, exactly
  as the environment drops a sensor (features and window zeroed, κ = 0), so the policy learns
  to lean on the channels κ says are there.
* ``learn`` runs on the batched environment (``control.interview.batched``): every step adds
  ``num_envs`` transitions and makes ``updates_per_transition * num_envs`` updates.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from control.interview.spaces import DICT_FLAT_DIM, OBSERVATIONS, VECTOR_DIM, flatten, unflatten
from control.learners.checkpoint import atomic_torch_save, read_checkpoint, rebuilding, saved_config
from control.learners.common import (
    anchor_for,
    anchor_logits,
    calibrated_uncertainty,
    check_anchor,
    is_prior,
    prior_logits,
    uncertainty_reference,
)
from control.learners.fusion import FusionEncoder, channel_dropout, is_single, obs_to_tensors
from control.learners.replay import ReplayBuffer

# Warm-up spread around an anchor, normalised units (twice the exploration noise: the critic
# needs the slope of Q around the start, not only its value there).
WARMUP_SD = 0.12
CHECKPOINT_FORMAT = "ameca-sim/td3/2"  # 2: the twin critics stacked into one module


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
    channel_dropout: float = 0.0  # per-modality drop probability in updates (the environment's modality layouts only)
    fusion: str = "transformer"  # dict observations: "transformer" (ours) or "concat" (the XF ablation)
    d_model: int = 32  # fusion encoder width
    updates_per_transition: float = 1.0  # gradient updates per stored transition in ``learn`` (the paper: 1)
    saturation_penalty: float = 0.0  # weight of mean((pre-sigmoid output - anchor's)²) in the actor loss (0: the paper)
    # Residual start (Silver et al. 2018, "Residual Policy Learning"): the actor's output layer
    # starts at this normalised action everywhere (None: the paper's random init), and the
    # saturation penalty then pulls the logits toward the anchor's rather than toward 0.
    # "reference": a state-dependent start, the reference rule's action in each state
    # (control.learners.common.PRIORS); the actor's output is then a residual on its logits.
    anchor: tuple | str | None = None
    # Rewards are centred and scaled by the mean and SD of the warm-up transitions before the
    # critic sees them (fixed afterwards): Q then spans O(1) and 1 % return differences between
    # actions are not lost against a value of ~18 (the episode length fixes the horizon, so a
    # constant shift changes no action's ranking).
    normalise_reward: bool = False
    # Conservative improvement over the anchor (as TD3+BC, Fujimoto & Gu 2021, regularises toward
    # the data): weight of sum((π(s) − anchor)²) in the actor loss, normalised units; the actor
    # leaves the anchor only where the critic's gain pays for it (0: off; needs an anchor).
    anchor_weight: float = 0.0
    # n-step targets in ``learn`` (Sutton 1988; as in D4PG and Rainbow): the reward of n steps
    # discounted, then γ^n times the bootstrap, so a rapport gain that pays off items later
    # reaches the critic in fewer updates. 1: the paper's one-step target.
    n_step: int = 1
    # Temporally correlated exploration in ``learn`` (AR(1) noise, Korenkevych et al. 2019): the
    # behaviour noise follows ε_t = ρ ε_{t-1} + √(1 − ρ²) ξ_t within an episode (warm-up included),
    # so a deviation is held for several items; 0: independent Gaussian noise (the paper).
    noise_correlation: float = 0.0

    def __post_init__(self):
        if not 0.0 <= self.channel_dropout <= 1.0:
            raise ValueError(f"channel_dropout must be in [0, 1], got {self.channel_dropout}")
        if not 0.0 <= self.noise_correlation < 1.0:
            raise ValueError(f"noise_correlation must be in [0, 1), got {self.noise_correlation}")
        if self.n_step < 1:
            raise ValueError(f"n_step must be >= 1, got {self.n_step}")
        if self.policy_delay < 1 or self.batch_size < 1 or self.replay_size < 1:
            raise ValueError("policy_delay, batch_size and replay_size must be >= 1")
        if self.cf_weight < 0 or self.updates_per_transition <= 0:
            raise ValueError("cf_weight must be >= 0 and updates_per_transition > 0")
        object.__setattr__(self, "anchor", check_anchor(self.anchor))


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
        return torch.sigmoid(self.logits(obs))

    def logits(self, obs: torch.Tensor) -> torch.Tensor:
        """The pre-sigmoid outputs (for the saturation penalty)."""
        return self.net[:-1](obs)


class TwinCritic(nn.Module):
    """Two independent Q(s, a) heads, each Dense+SiLU ×2 → 1, fed the normalised action.

    The heads' weights are stacked on a leading axis of 2 and run as one batched matmul per layer
    (the same arithmetic as two separate networks, at half the kernel launches)."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: int):
        super().__init__()
        sizes = ((obs_dim + action_dim, hidden), (hidden, hidden), (hidden, 1))
        self.weights = nn.ParameterList(nn.Parameter(torch.zeros(2, i, o)) for i, o in sizes)
        self.biases = nn.ParameterList(nn.Parameter(torch.zeros(2, 1, o)) for _, o in sizes)

    def reset_from(self, generator: torch.Generator) -> None:
        """PyTorch's Linear init, U(±1/√fan_in), head 1 then head 2, layer by layer."""
        with torch.no_grad():
            for head in range(2):
                for w, b in zip(self.weights, self.biases):
                    bound = 1.0 / math.sqrt(w.shape[1])
                    w[head].uniform_(-bound, bound, generator=generator)
                    b[head].uniform_(-bound, bound, generator=generator)

    def forward(self, obs: torch.Tensor, action01: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([obs, action01], dim=-1).expand(2, -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = torch.baddbmm(b, x, w)
            if i < last:
                x = F.silu(x)
        q = x.squeeze(-1)
        return q[0], q[1]

    def q1_frozen(self, obs: torch.Tensor, action01: torch.Tensor) -> torch.Tensor:
        """Q1 with the critic's weights detached: the actor's gradient flows through the action only."""
        x = torch.cat([obs, action01], dim=-1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = torch.addmm(b[0].detach(), x, w[0].detach())
            if i < last:
                x = F.silu(x)
        return x.squeeze(-1)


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
    """``observation``: an int (a plain 1-D Box of that size, identity encoder), "vector" or
    "dict" (the interview's layouts, ``control.interview.spaces``), or the single observation space."""

    def __init__(self, observation, action_low, action_high, config: TD3Config = TD3Config(), seed: int = 0):
        self.observation = _layout(observation)
        self.config = config
        self.action_low = np.asarray(action_low, np.float32).reshape(-1)
        self.action_high = np.asarray(action_high, np.float32).reshape(-1)
        if self.action_low.shape != self.action_high.shape or not np.all(self.action_high > self.action_low):
            raise ValueError(f"action bounds must have equal shapes and high > low, got {action_low}, {action_high}")
        if isinstance(self.observation, int) and config.channel_dropout > 0:
            raise ValueError("channel_dropout needs the interview's modality layout ('vector' or 'dict')")
        self.action_dim = self.action_low.size
        self._low, self._span = torch.as_tensor(self.action_low), torch.as_tensor(self.action_high - self.action_low)
        self.generator = torch.Generator().manual_seed(seed)
        self.encoder = self._make_encoder()
        self.encoder_target = self._make_encoder()
        self.encoder_target.load_state_dict(self.encoder.state_dict())
        feat = self.encoder.out_dim
        self.obs_dim = feat if isinstance(self.observation, int) else self.observation
        with torch.random.fork_rng(devices=[]):  # nn.Linear's own init draws from the global RNG; keep it untouched
            self.actor = Actor(feat, self.action_dim, config.hidden)
            self.critic = TwinCritic(feat, self.action_dim, config.hidden)
            self.actor_target = Actor(feat, self.action_dim, config.hidden)
            self.critic_target = TwinCritic(feat, self.action_dim, config.hidden)
        _init_from(self.actor, self.generator)
        self.critic.reset_from(self.generator)
        if is_prior(config.anchor) and isinstance(self.observation, int):
            raise ValueError(f"the {config.anchor!r} anchor needs the interview's layouts ('vector' or 'dict')")
        if config.anchor is not None:
            anchor_for(config.anchor, self.action_dim)  # one line naming the count
            with torch.no_grad():  # every state starts at the anchor; the residual is learned
                last = self.actor.net[-2]
                last.weight.mul_(0.01)
                last.bias.copy_(torch.as_tensor(anchor_logits(config.anchor, self.action_dim), dtype=torch.float32))
        self._anchor_logits = torch.as_tensor(anchor_logits(config.anchor, self.action_dim), dtype=torch.float32)
        self._anchor01 = torch.sigmoid(self._anchor_logits)
        self.reward_shift, self.reward_scale = 0.0, 1.0  # set from the warm-up transitions (normalise_reward)
        self.uncertainty_reference: float | None = None  # calibrate_uncertainty
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critic_target.load_state_dict(self.critic.state_dict())
        # fused Adam: one kernel per step instead of a dozen per parameter (same update rule)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=config.learning_rate, fused=True)
        self.critic_optimizer = torch.optim.Adam([*self.critic.parameters(), *self.encoder.parameters()],
                                                 lr=config.learning_rate, fused=True)
        self._polyak = [(list(net.parameters()), list(target.parameters())) for net, target in (
            (self.actor, self.actor_target), (self.critic, self.critic_target), (self.encoder, self.encoder_target))]
        self.updates = 0  # critic updates done; the actor moves every policy_delay-th

    def _make_encoder(self) -> nn.Module:
        if isinstance(self.observation, int):
            return _Identity(self.observation)
        return FusionEncoder(self.observation, self.config.fusion, self.config.d_model, generator=self.generator)

    @property
    def flat_obs_dim(self) -> int:
        """Width of one observation in the replay buffer."""
        if isinstance(self.observation, int):
            return self.observation
        return DICT_FLAT_DIM if self.observation == "dict" else VECTOR_DIM

    def _tensors(self, obs):
        if isinstance(self.observation, int):
            obs_t = torch.as_tensor(np.asarray(obs, np.float32))
            if obs_t.shape[-1:] != (self.observation,) or obs_t.ndim > 2:
                raise ValueError(f"obs has shape {tuple(obs_t.shape)}, expected ({self.observation},) "
                                 f"or (n, {self.observation})")
            return obs_t.reshape(-1, self.observation)
        return obs_to_tensors(obs)

    def _features(self, obs, target: bool = False) -> torch.Tensor:
        return (self.encoder_target if target else self.encoder)(self._tensors(obs))

    def _prior(self, obs_t) -> torch.Tensor | float:
        """The anchor's state-dependent logits for encoder input ``obs_t`` (0 without a prior)."""
        if not is_prior(self.config.anchor):
            return 0.0
        return torch.as_tensor(prior_logits(self.config.anchor, obs_t), dtype=torch.float32)

    def policy01(self, obs_t, features: torch.Tensor | None = None, target: bool = False) -> torch.Tensor:
        """The (target) actor's normalised action for encoder input ``obs_t`` (its features when given)."""
        actor = self.actor_target if target else self.actor
        if features is None:
            features = (self.encoder_target if target else self.encoder)(obs_t)
        return torch.sigmoid(actor.logits(features) + self._prior(obs_t))

    def prior01(self, obs) -> np.ndarray:
        """Where the policy started, in normalised units, at each observation of a batch: the
        prior's action (state-dependent anchor), the anchor, or the box centre."""
        n = len(obs["vector"]) if isinstance(obs, dict) else len(obs)
        if is_prior(self.config.anchor):
            return 1.0 / (1.0 + np.exp(-prior_logits(self.config.anchor, obs)))
        return np.broadcast_to(self._anchor01.numpy(), (n, self.action_dim))

    def act(self, obs, explore: bool) -> np.ndarray:
        """The policy's action in [low, high] for one observation or a batch."""
        single = is_single(obs) if not isinstance(self.observation, int) else np.ndim(obs) == 1
        with torch.no_grad():
            action01 = self.policy01(self._tensors(obs))
            if explore:
                noise = torch.randn(action01.shape, generator=self.generator) * self.config.exploration_noise
                action01 = (action01 + noise).clamp(0.0, 1.0)
        action = self._to_env(action01).numpy()
        return action[0] if single else action

    def raw_uncertainty(self, obs) -> np.ndarray:
        """|Q1 − Q2| at the policy's action: where the twin critics disagree, the value of acting
        is least known (in the critic's, possibly normalised, reward units)."""
        with torch.no_grad():
            obs_t = self._tensors(obs)
            f = self.encoder(obs_t)
            q1, q2 = self.critic(f, self.policy01(obs_t, f))
            values = (q1 - q2).abs().numpy()
        return values[0] if is_single(obs) and values.size == 1 else values

    def uncertainty(self, obs) -> np.ndarray:
        """``raw_uncertainty`` on the turn manager's scale (``calibrate_uncertainty``)."""
        return calibrated_uncertainty(self.raw_uncertainty(obs), self.uncertainty_reference)

    def calibrate_uncertainty(self, obs) -> None:
        """Fix the scale from a batch of training observations (control.learners.common)."""
        self.uncertainty_reference = uncertainty_reference(self.raw_uncertainty(obs))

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
        obs, next_obs = (self._batch_obs(batch[k]) for k in ("obs", "next_obs"))
        if cfg.channel_dropout > 0.0:
            obs = channel_dropout(obs, cfg.channel_dropout, self.generator)
            next_obs = channel_dropout(next_obs, cfg.channel_dropout, self.generator)
        action01 = self._to_unit(torch.as_tensor(batch["action"], dtype=torch.float32))
        reward = torch.as_tensor(batch["reward"], dtype=torch.float32)
        discount = torch.full_like(reward, cfg.gamma)
        if "discount" in batch:  # n-step rows carry γ^k; NaN marks a one-step row
            given = torch.as_tensor(batch["discount"], dtype=torch.float32)
            discount = torch.where(torch.isnan(given), discount, given)
        # a k-step sum holds k shifted rewards: Σ_j<k γ^j = (1 − γ^k) / (1 − γ)
        reward = (reward - self.reward_shift * (1.0 - discount) / (1.0 - cfg.gamma)) / self.reward_scale
        done = torch.as_tensor(batch["done"], dtype=torch.float32)

        # Clipped double-Q target with target-policy smoothing (paper eq. 15 and 14).
        with torch.no_grad():
            next_features = self.encoder_target(next_obs)
            noise = (torch.randn(action01.shape, generator=self.generator) * cfg.target_noise).clamp(
                -cfg.target_noise_clip, cfg.target_noise_clip)
            next_action01 = (self.policy01(next_obs, next_features, target=True) + noise).clamp(0.0, 1.0)
            target_q1, target_q2 = self.critic_target(next_features, next_action01)
            y = reward + discount * (1.0 - done) * torch.minimum(target_q1, target_q2)
        features = self.encoder(obs)
        q1, q2 = self.critic(features, action01)
        critic_loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        self.critic_optimizer.zero_grad()
        critic_loss.backward()
        self.critic_optimizer.step()
        self.updates += 1
        losses = {"critic_loss": critic_loss.item()}
        if self.updates % cfg.policy_delay:
            return losses

        # Delayed deterministic policy gradient through Q1 (the encoder is the critic's: detached),
        # then Polyak-average every target.
        features = features.detach()
        logits = self.actor.logits(features)  # with a prior: the residual on its logits
        prior = self._prior(obs)
        policy01 = torch.sigmoid(logits + prior)
        actor_loss = -self.critic.q1_frozen(features, policy01).mean()
        total = actor_loss  # every term below adds to it
        if cfg.saturation_penalty > 0.0:  # keeps the sigmoid out of its flat tails, where no gradient returns
            # a pull toward the start (the box centre, or the anchor): the critic's extrapolation
            # otherwise drags the actor into the box's corners within a few hundred episodes
            saturation = (logits - self._anchor_logits).pow(2).mean()
            total = total + cfg.saturation_penalty * saturation
            losses["saturation_loss"] = saturation.item()
        if cfg.anchor_weight > 0.0 and cfg.anchor is not None:
            start01 = torch.sigmoid(prior) if is_prior(cfg.anchor) else self._anchor01
            leave = (policy01 - start01).pow(2).sum(-1).mean()
            total = total + cfg.anchor_weight * leave
            losses["anchor_loss"] = leave.item()
        if cfg.cf_weight > 0.0 and "counterfactual_obs" in batch:
            with torch.no_grad():
                cf_obs = self._batch_obs(batch["counterfactual_obs"])
                cf_features = self.encoder(cf_obs)
            cf_loss = (policy01 - self.policy01(cf_obs, cf_features)).pow(2).sum(-1).mean()
            total = total + cfg.cf_weight * cf_loss
            losses["cf_loss"] = cf_loss.item()
        self.actor_optimizer.zero_grad()
        total.backward()
        self.actor_optimizer.step()
        with torch.no_grad():
            for params, targets in self._polyak:
                if params:
                    torch._foreach_lerp_(targets, params, cfg.tau)
        losses["actor_loss"] = actor_loss.item()
        return losses

    def _batch_obs(self, flat):
        """Replay rows (flattened observations) back into encoder input."""
        if self.observation == "dict":
            return obs_to_tensors(unflatten(flat))
        return torch.as_tensor(np.asarray(flat, np.float32))

    # --- Checkpoints -----------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Everything needed to resume: config, dims, bounds, weights, optimisers, RNG state (atomic write)."""
        state = {
            "format": CHECKPOINT_FORMAT, "config": asdict(self.config), "observation": self.observation,
            "action_low": self.action_low.tolist(), "action_high": self.action_high.tolist(),
            "updates": self.updates, "generator": self.generator.get_state(),
            "reward_shift": self.reward_shift, "reward_scale": self.reward_scale,
            "uncertainty_reference": self.uncertainty_reference,
            **{name: getattr(self, name).state_dict() for name in self._MODULES},
        }
        atomic_torch_save(state, path)

    _MODULES = ("encoder", "encoder_target", "actor", "critic", "actor_target", "critic_target", "actor_optimizer",
                "critic_optimizer")

    @classmethod
    def load(cls, path: str | Path, observation=None, action_low=None, action_high=None, *,
             obs_dim: int | None = None) -> TD3:
        """Rebuilds a saved agent; given the observation layout (or ``obs_dim``) and bounds,
        refuses a checkpoint made for another problem."""
        state = read_checkpoint(path, CHECKPOINT_FORMAT, "TD3")
        expected = observation if observation is not None else obs_dim
        if expected is not None and state.get("observation") != _layout(expected):
            raise ValueError(f"{path} was made for observation {state.get('observation')!r}, "
                             f"expected {_layout(expected)!r}")
        for name, bound in (("action_low", action_low), ("action_high", action_high)):
            if bound is not None and not np.allclose(np.asarray(bound, np.float32).reshape(-1), state[name]):
                raise ValueError(f"{path} was made for {name} {state[name]}, expected {list(np.ravel(bound))}")
        with rebuilding(path, "TD3 networks"):
            config = saved_config(TD3Config, state)
            agent = cls(state["observation"], state["action_low"], state["action_high"], config)
            for name in cls._MODULES:
                getattr(agent, name).load_state_dict(state[name])
            agent.generator.set_state(state["generator"])
            agent.updates = int(state["updates"])
            agent.reward_shift = float(state.get("reward_shift", 0.0))
            agent.reward_scale = float(state.get("reward_scale", 1.0))
            ref = state.get("uncertainty_reference")
            agent.uncertainty_reference = None if ref is None else float(ref)
        return agent

    def set_reward_normalisation(self, rewards) -> None:
        """Fixes the critic's reward shift and scale from ``rewards`` (the warm-up transitions)."""
        r = np.asarray(rewards, float)
        if r.size >= 2 and np.all(np.isfinite(r)):
            self.reward_shift, self.reward_scale = float(r.mean()), float(max(r.std(), 1e-3))


class _Identity(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.out_dim = int(dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return obs


def _layout(observation):
    """int (plain Box size), "vector" or "dict", from an int, a layout name or a space."""
    if isinstance(observation, gym.spaces.Dict):
        return "dict"
    if isinstance(observation, gym.spaces.Box):
        return "vector" if observation.shape == (VECTOR_DIM,) and float(observation.high.max()) == 1.0 \
            and float(observation.low.min()) == 0.0 else int(np.prod(observation.shape))
    if isinstance(observation, str):
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")
        return observation
    if isinstance(observation, (int, np.integer)) and observation >= 1:
        return "vector" if int(observation) == VECTOR_DIM else int(observation)
    raise ValueError(f"observation must be a size, 'vector', 'dict' or a Box/Dict space, got {observation!r}")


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
    low, high = env.action_space.low, env.action_space.high
    agent = TD3(env.observation_space, low, high, config, seed)
    rng = np.random.default_rng(seed)
    replay = ReplayBuffer(config.replay_size, agent.flat_obs_dim, low.size)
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


class _NStep:
    """Per sub-environment, the last n transitions; each full window becomes one n-step
    transition, and an episode's end flushes the shorter ones (no bootstrap after a
    termination; after a truncation, γ^k times the bootstrap from where it stopped)."""

    def __init__(self, n_envs: int, n: int, gamma: float):
        self.n, self.gamma = int(n), float(gamma)
        self.queues: list[list] = [[] for _ in range(n_envs)]

    def push(self, obs, action, reward, next_obs, terminated, truncated, replay) -> None:
        rows = []
        for i, queue in enumerate(self.queues):
            queue.append((obs[i], action[i], float(reward[i])))
            end = bool(terminated[i]) or bool(truncated[i])
            while queue and (len(queue) == self.n or end):
                k = len(queue)
                ret = sum(self.gamma ** j * r for j, (_, _, r) in enumerate(queue))
                first = queue.pop(0)
                rows.append((first[0], first[1], ret, next_obs[i], bool(terminated[i]) if end else False,
                             self.gamma ** k))
                if not end:
                    break
        if rows:
            o, a, r, nxt, d, g = (np.stack([row[j] for row in rows]) for j in range(6))
            replay.add_batch(o, a, r, nxt, d, g)


def learn(agent: TD3, env, episodes: int, seed: int = 0, callback: Callable[[int, dict], None] | None = None,
          counterfactual: Callable | None = None, replay: ReplayBuffer | None = None) -> ReplayBuffer:
    """Trains ``agent`` on a batched environment (``control.interview.batched.BatchedInterviewEnv``, or any
    Gymnasium vector env with SAME_STEP autoreset) until ``episodes`` episodes have finished.

    Each step stores ``num_envs`` transitions (the action the policy chose, clipped into the box:
    a turn manager in front of the environment is part of the environment to the critic, so
    Q(s, a) is learned for the actions the actor proposes, where its gradient is used; storing
    the manager's adjusted action instead lets the actor chase the critic's guesses about
    actions that are never executed) and then makes ``updates_per_transition * num_envs`` updates
    once ``learning_starts`` transitions are stored. ``callback(episodes_done, stats)`` is called
    whenever episodes finish (stats: ``train_return`` of those episodes, mean losses since the
    last call, ``transitions``). Returns the replay buffer (for checkpoints)."""
    cfg = agent.config
    rng = np.random.default_rng(seed)
    n = env.num_envs
    replay = replay or ReplayBuffer(cfg.replay_size, agent.flat_obs_dim, agent.action_dim)
    obs, _ = env.reset(seed=seed)
    episodes_done, transitions, debt = 0, len(replay), 0.0
    normalised = agent.updates > 0  # a resumed agent keeps its shift and scale
    pending = _NStep(n, cfg.n_step, cfg.gamma) if cfg.n_step > 1 else None
    warm_rewards: list[np.ndarray] = []  # one-step rewards before the first update (normalisation)
    returns = np.zeros(n)
    losses: list[dict] = []
    rho = cfg.noise_correlation
    noise = rng.standard_normal((n, agent.action_dim)) if rho > 0.0 else None
    span = agent.action_high - agent.action_low
    while episodes_done < episodes:
        if rho > 0.0:
            noise = rho * noise + math.sqrt(1.0 - rho * rho) * rng.standard_normal((n, agent.action_dim))
        if transitions < cfg.learning_starts and cfg.anchor is None:
            action = rng.uniform(agent.action_low, agent.action_high, (n, agent.action_dim)).astype(np.float32)
        elif transitions < cfg.learning_starts:  # warm-up around the anchor, where the critic will be queried
            step = noise if rho > 0.0 else rng.standard_normal((n, agent.action_dim))
            a01 = np.clip(agent.prior01(obs) + WARMUP_SD * step, 0.0, 1.0)  # the start the actor has
            action = (agent.action_low + a01 * span).astype(np.float32)
        elif rho > 0.0:
            a01 = (agent.act(obs, explore=False) - agent.action_low) / span
            a01 = np.clip(a01 + cfg.exploration_noise * noise, 0.0, 1.0)
            action = (agent.action_low + a01 * span).astype(np.float32)
        else:
            action = agent.act(obs, explore=True)
        next_obs, reward, terminated, truncated, info = env.step(action)
        executed = np.clip(action, agent.action_low, agent.action_high).astype(np.float32)
        final = info["final_obs"] if terminated.any() and "final_obs" in info else next_obs
        if cfg.n_step == 1:
            replay.add_batch(flatten(obs), executed, reward, flatten(final), terminated)  # truncation bootstraps
        else:
            pending.push(flatten(obs), executed, reward, flatten(final), terminated, truncated, replay)
        transitions += n
        if cfg.normalise_reward and not normalised:
            warm_rewards.append(np.asarray(reward, float).copy())
        returns += reward
        obs = next_obs
        if transitions >= cfg.learning_starts:
            if cfg.normalise_reward and not normalised:
                agent.set_reward_normalisation(np.concatenate(warm_rewards) if warm_rewards else replay.reward[:len(replay)])
                normalised = True
            debt += cfg.updates_per_transition * n
            while debt >= 1.0:
                batch = replay.sample(cfg.batch_size, rng)
                if counterfactual is not None and cfg.cf_weight > 0.0:
                    cf = counterfactual(unflatten(batch["obs"]) if agent.observation == "dict" else batch["obs"], rng)
                    batch["counterfactual_obs"] = flatten(cf)
                losses.append(agent.update(batch))
                debt -= 1.0
        done = terminated | truncated
        if rho > 0.0 and done.any():  # a new episode starts with fresh noise
            noise[done] = rng.standard_normal((int(done.sum()), agent.action_dim))
        if done.any():
            finished = int(done.sum())
            episodes_done += finished
            stats = {"train_return": float(returns[done].mean()), "transitions": transitions}
            for key in ("critic_loss", "actor_loss", "cf_loss"):
                values = [loss[key] for loss in losses if key in loss]
                if values:
                    stats[key] = float(np.mean(values))
            returns[done] = 0.0
            losses = []
            if callback is not None:
                callback(episodes_done, stats)
    return replay
