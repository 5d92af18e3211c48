"""The cross-entropy method (Rubinstein 1999; for policy search Szita & Lörincz 2006, "Learning
Tetris Using the Noisy Cross-Entropy Method") on the batched interview env, as DESIGN.md
("Learners") specifies it: population 64, elite 25 %.

The policy is linear-sigmoid, ``a01 = sigmoid(W x + b)`` with ``x = [vector ‖ κ]`` (23 inputs;
κ = ones for the vector layout), and the env action is ``low + a01 · (high − low)``: 5 × 23 + 5
= 120 parameters; on the dict layout ``x`` also holds the interview's history (44 inputs, 225
parameters). Black-box search over the fusion encoder's weights (tens of thousands of
parameters) with 64 samples per generation is not meaningful: the elite's diagonal Gaussian fit
would be pure noise in that many dimensions, so CEM searches the small linear policy only.

One generation: sample ``population`` parameter vectors from N(μ, diag σ²), run them all in ONE
batched episode (candidate i drives sub-envs ``i·k … i·k + k − 1`` for k episodes per
candidate, so ``env.num_envs`` must be ``population · episodes_per_candidate``), keep the
elite (top ``elite_frac`` by mean undiscounted return), refit μ and σ to it, and add the
decaying extra noise of Szita & Lörincz: ``σ² = var(elite) + Z_g`` with
``Z_g = extra_noise · max(0, 1 − g / extra_noise_generations)``, which stops the search
collapsing early. ``act`` uses μ (the elite mean). All randomness comes from ``seed`` through a
``numpy.random.Generator``; nothing global is seeded.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from control.interview.spaces import HISTORY_DIM, MODALITIES, OBSERVATIONS, VECTOR_DIM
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
from control.learners.fusion import is_single, obs_to_tensors, vector_and_kappa

CHECKPOINT_FORMAT = "ameca-sim/cem/2"  # 2: history inputs on the dict layout, anchor, calibrated uncertainty
INPUTS = VECTOR_DIM + len(MODALITIES)  # [vector ‖ κ]
# uncertainty(): parameter draws, and the action SD (normalised units) that reads as 1
# (assumption: 0.1 of the span, the scale of the differences between good timing settings).
UNCERTAINTY_DRAWS, UNCERTAINTY_SCALE = 16, 0.1


@dataclass(frozen=True)
class CEMConfig:
    population: int = 64  # candidates per generation (DESIGN.md)
    elite_frac: float = 0.25  # share of the population kept as the elite (DESIGN.md)
    initial_std: float = 0.3  # σ of every parameter at the start: the logit's σ ≈ 0.3·√(23/3) ≈ 0.8 for x ~ U(0, 1)
    extra_noise: float = 0.003  # Z_0, variance added to the elite's refit at generation 0 (Szita & Lörincz)
    extra_noise_generations: int = 100  # Z_g decays linearly to 0 over this many generations
    episodes_per_candidate: int = 1  # episodes each candidate is scored on per generation
    observation: str = "vector"  # layout of the env's observations ("vector" or "dict": κ then comes from the obs)
    # Common random numbers: every candidate of a generation meets the same episodes (seeds drawn
    # from this learner's generator), so the elite is chosen by the policy, not by which patients
    # and preference weights a candidate happened to draw; False: the env's own autoreset.
    common_episodes: bool = False
    # σ of the linear weights at the start, when it should differ from initial_std (None: the
    # same): small around an anchor, so generation 0 samples policies near it.
    initial_weight_std: float | None = None
    # Residual start: the bias mean starts at this normalised action's logits (None: zeros, the
    # box centre), so generation 0 samples linear policies around it. "reference": a
    # state-dependent start (control.learners.common.PRIORS), the linear logits a residual on it.
    anchor: tuple | str | None = None

    def __post_init__(self):
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {self.observation!r}")
        if self.population < 2 or self.episodes_per_candidate < 1 or self.extra_noise_generations < 1:
            raise ValueError("need population >= 2, episodes_per_candidate >= 1, extra_noise_generations >= 1")
        if not 0.0 < self.elite_frac <= 1.0 or self.elite_count < 1:
            raise ValueError(f"elite_frac must leave at least one elite in (0, 1], got {self.elite_frac}")
        if self.initial_weight_std is not None and not self.initial_weight_std > 0.0:
            raise ValueError("initial_weight_std must be > 0 (or None)")
        if self.initial_std <= 0.0 or self.extra_noise < 0.0:
            raise ValueError("initial_std must be > 0 and extra_noise >= 0")
        object.__setattr__(self, "anchor", check_anchor(self.anchor))

    @property
    def elite_count(self) -> int:
        return max(1, int(math.ceil(self.elite_frac * self.population - 1e-9)))


class CEM:
    def __init__(self, observation_space: gym.Space, action_low, action_high, config: CEMConfig = CEMConfig(),
                 seed: int = 0):
        self.config = config
        self.observation_shapes = space_shapes(observation_space)
        check_space(self.observation_shapes, config.observation)
        self.action_low, self.action_high = check_bounds(action_low, action_high)
        self.action_dim = self.action_low.size
        anchor_for(config.anchor, self.action_dim)
        # the dict layout adds the interview's history to the inputs (the linear policy can then
        # follow the patient's reactions); the vector layout keeps the paper's [vector ‖ κ]
        self.inputs = INPUTS + (HISTORY_DIM if config.observation == "dict" else 0)
        self.parameter_count = self.action_dim * (self.inputs + 1)
        self.rng = np.random.default_rng(seed)
        self.mean = np.zeros(self.parameter_count)  # μ: W (action_dim, 23) row-major, then b (action_dim,)
        self.mean[self.action_dim * self.inputs:] = anchor_logits(config.anchor, self.action_dim)
        self.std = np.full(self.parameter_count, config.initial_std)
        if config.initial_weight_std is not None:
            self.std[:self.action_dim * self.inputs] = config.initial_weight_std
        self.generations = 0
        self.episodes_done = 0
        self.uncertainty_reference: float | None = None  # calibrate_uncertainty

    # --- The policy ------------------------------------------------------------------------------

    def _inputs(self, obs) -> tuple[np.ndarray, np.ndarray | float]:
        """The linear policy's inputs (n, inputs) and the prior's logits (n, action_dim; 0 without one)."""
        tensors = obs_to_tensors(obs)
        x = vector_and_kappa(tensors)  # (n, 23)
        if self.config.observation == "dict":
            if not isinstance(tensors, dict):
                raise ValueError("a dict-observation CEM needs the dict layout (with its history)")
            x = torch.cat([x, tensors["history"]], dim=-1)
        prior = prior_logits(self.config.anchor, tensors) if is_prior(self.config.anchor) else 0.0
        return x.numpy().astype(np.float64), prior

    def _policy(self, params: np.ndarray, inputs: tuple) -> np.ndarray:
        """Env actions of parameter vectors ``params`` (m, P) on ``inputs`` (``_inputs``: m rows): (m, action_dim)."""
        x, prior = inputs
        w = params[:, :self.action_dim * self.inputs].reshape(-1, self.action_dim, self.inputs)
        b = params[:, self.action_dim * self.inputs:]
        action01 = 1.0 / (1.0 + np.exp(-(np.einsum("mai,mi->ma", w, x) + b + prior)))
        action = self.action_low + action01 * (self.action_high - self.action_low)
        return np.clip(action, self.action_low, self.action_high).astype(np.float32)

    def act(self, obs, explore: bool = False) -> np.ndarray:
        """The elite mean's env action: (5,) for one observation, (n, 5) for a batch (``explore`` unused)."""
        x = self._inputs(obs)
        action = self._policy(np.broadcast_to(self.mean, (x[0].shape[0], self.parameter_count)), x)
        return action[0] if is_single(obs) else action

    def uncertainty(self, obs) -> np.ndarray:
        """``raw_uncertainty`` on the turn manager's scale (``calibrate_uncertainty``)."""
        return calibrated_uncertainty(self.raw_uncertainty(obs), self.uncertainty_reference)

    def calibrate_uncertainty(self, obs) -> None:
        """Fix the scale from a batch of training observations (control.learners.common)."""
        self.uncertainty_reference = uncertainty_reference(self.raw_uncertainty(obs))

    def raw_uncertainty(self, obs) -> np.ndarray:
        """How much the search distribution still disagrees at ``obs``: the SD of the normalised
        action over UNCERTAINTY_DRAWS parameter vectors from N(μ, σ²), mean over the action dims,
        divided by UNCERTAINTY_SCALE. The draws are fixed per generation (seeded by its number),
        so the same agent gives the same answer and no training randomness is used."""
        x = self._inputs(obs)
        draws = self.mean + self.std * np.random.default_rng(self.generations).standard_normal(
            (UNCERTAINTY_DRAWS, self.parameter_count))
        span = self.action_high - self.action_low
        actions = np.stack([self._policy(np.broadcast_to(d, (x[0].shape[0], self.parameter_count)), x) for d in draws])
        values = ((actions.astype(np.float64) / span).std(0).mean(-1) / UNCERTAINTY_SCALE).astype(np.float32)
        return np.asarray(values[0]) if is_single(obs) else values

    # --- One generation --------------------------------------------------------------------------

    def generation(self, env, obs):
        """Samples, scores and refits once; returns (stats, the obs after the generation's episodes)."""
        cfg = self.config
        k = cfg.episodes_per_candidate
        candidates = self.mean + self.std * self.rng.standard_normal((cfg.population, self.parameter_count))
        per_env = np.repeat(candidates, k, axis=0)  # sub-env j is driven by candidate j // k
        n = env.num_envs
        if cfg.common_episodes:  # candidate j's k episodes: the same k seeds for every candidate
            base = int(self.rng.integers(2**31))
            obs, _ = env.reset(seed=[base + (i % k) for i in range(n)])
        returns, finished = np.zeros(n), np.zeros(n, bool)
        aligned = True
        while not finished.all():
            obs, reward, terminated, truncated, _ = env.step(self._policy(per_env, self._inputs(obs)))
            returns += np.where(finished, 0.0, np.asarray(reward, np.float64).reshape(n))
            done = np.asarray(terminated, bool).reshape(n) | np.asarray(truncated, bool).reshape(n)
            aligned &= not (done.any() and not done.all())
            finished |= done
        if not aligned:  # an episode ended early (a crisis hand-over): start the next generation together
            obs, _ = env.reset()
        scores = returns.reshape(cfg.population, k).mean(axis=1)
        elite = np.argsort(-scores, kind="stable")[:cfg.elite_count]
        extra = cfg.extra_noise * max(0.0, 1.0 - self.generations / cfg.extra_noise_generations)
        self.mean = candidates[elite].mean(axis=0)
        self.std = np.sqrt(candidates[elite].var(axis=0) + extra)
        self.generations += 1
        self.episodes_done += n
        stats = {"mean_return": float(returns.mean()), "episodes": n, "elite_mean_return": float(scores[elite].mean()),
                 "best_return": float(scores.max()), "std": float(self.std.mean()), "extra_noise": extra,
                 "generation": self.generations}
        return stats, obs

    def learn(self, env, episodes: int, callback: Callable[[int, dict], None] | None = None) -> dict:
        """Runs generations until at least ``episodes`` more training episodes have finished.

        ``env.num_envs`` must be ``population · episodes_per_candidate``. Resets ``env`` once
        (seeded from this agent's generator), then relies on its same-step autoreset. After
        every generation calls ``callback(episodes_done, stats)``: episodes finished in this call
        so far; ``stats`` has ``mean_return`` (of the whole population's episodes), ``episodes``,
        ``elite_mean_return``, ``best_return``, ``std`` (mean σ after the refit), ``extra_noise``
        and ``generation``. Returns the last stats.
        """
        cfg = self.config
        if episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {episodes}")
        if env.num_envs != cfg.population * cfg.episodes_per_candidate:
            raise ValueError(f"CEM needs env.num_envs == population * episodes_per_candidate = "
                             f"{cfg.population} * {cfg.episodes_per_candidate}, got {env.num_envs}")
        check_env(env, self.action_low, self.action_high)
        obs, _ = env.reset(seed=int(self.rng.integers(2**31)))
        done, stats = 0, {}
        while done < episodes:
            stats, obs = self.generation(env, obs)
            done += stats["episodes"]
            if callback is not None:
                callback(done, stats)
        return stats

    # --- Checkpoints -----------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Config, layout, bounds, μ, σ, counters and the RNG state (atomic write)."""
        atomic_torch_save({
            "format": CHECKPOINT_FORMAT, "config": asdict(self.config),
            "observation_shapes": {k: list(v) for k, v in self.observation_shapes.items()},
            "action_low": self.action_low.tolist(), "action_high": self.action_high.tolist(),
            "mean": torch.as_tensor(self.mean), "std": torch.as_tensor(self.std),
            "generations": self.generations, "episodes_done": self.episodes_done, "rng": rng_state(self.rng),
            "uncertainty_reference": self.uncertainty_reference,
        }, path)

    @classmethod
    def load(cls, path: str | Path, observation_space: gym.Space | None = None, action_low=None,
             action_high=None) -> CEM:
        """Rebuilds a saved CEM; given a space/bounds, refuses a checkpoint made for another problem."""
        state = read_checkpoint(path, CHECKPOINT_FORMAT, "CEM")
        with rebuilding(path, "CEM policy"):
            check_saved(path, state, observation_space, action_low, action_high)
            config = saved_config(CEMConfig, state)
            shapes = {k: tuple(v) for k, v in state["observation_shapes"].items()}
            agent = cls(space_from_shapes(shapes), state["action_low"], state["action_high"], config)
            mean, std = (np.asarray(state[k], np.float64) for k in ("mean", "std"))
            if mean.shape != (agent.parameter_count,) or std.shape != (agent.parameter_count,):
                raise ValueError(f"mean/std have shapes {mean.shape}/{std.shape}, expected ({agent.parameter_count},)")
            agent.mean, agent.std = mean, std
            set_rng_state(agent.rng, state["rng"])
            agent.generations, agent.episodes_done = int(state["generations"]), int(state["episodes_done"])
            ref = state.get("uncertainty_reference")
            agent.uncertainty_reference = None if ref is None else float(ref)
        return agent
