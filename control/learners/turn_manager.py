"""A safety / quality layer between a learned timing policy and the interview (the UA ablation
switches it off).

``TurnManager(config).adjust(actions, obs_vector, uncertainty, last_info)`` takes the policy's
5-D actions ``[latency_ds, max_wait_s, backchannel_rate, interruption_tolerance, immediacy_gain]``
(``dialogue.turns.ACTION_LOW`` / ``ACTION_HIGH``) for a batch of environments and applies, in
this order (each rule's assumptions are on its ``TurnManagerConfig`` fields):

1. clip into the action box (exploration noise may leave it);
2. overlap regulation: after an exchange with an interruption or overlap in env i, its
   interruption tolerance is lowered by a step for the next k steps, the step decaying;
3. backchannel injection: when the policy's uncertainty passes a threshold, the backchannel rate
   is raised toward a listening level (show attention instead of acting on a guess);
4. minimum dwell: max wait >= a floor that grows with the observed mean pause (slow, pausing
   patients are not cut off);
5. maximum dwell: max wait + latency / 10 <= a cap (one item does not stall), taken first from
   the max wait (never below the floor), then from the latency;
6. clip into the box again.

``counts`` holds, per env, how often each rule changed an action since the last ``reset``
(``last`` the same for the latest call, as booleans), for logging. ``enabled=False`` returns the
actions unchanged (a copy) and counts nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from control.interview.problem import PAUSE_MAX_S
from control.interview.spaces import MODALITIES, VECTOR_DIM, vector_part
from dialogue.turns import ACTION_HIGH, ACTION_LOW

LATENCY, MAX_WAIT, BACKCHANNEL, TOLERANCE, IMMEDIACY = range(5)
RULES = ("min_dwell", "max_dwell", "backchannel", "overlap")
_PAUSE_FEATURE = 1  # mean pause, normalised / PAUSE_MAX_S


@dataclass(frozen=True)
class TurnManagerConfig:
    # --- minimum dwell: max_wait >= clip(floor_base_s + floor_per_pause * pause_s, box) ---------
    # Assumption: thinking pauses grow with the mean pause (the patient model draws them with a
    # median of ~5x the mean pause: ~2 s for a brisk 0.4 s pauser, ~5 s for a severe 1 s one), so
    # giving up before ~1.5 s + 4x the mean pause cuts off more than half of a slow patient's
    # thinking pauses: 3.1 s at 0.4 s, 5.5 s at 1 s, the box's 9 s from 1.9 s.
    floor_base_s: float = 1.5
    floor_per_pause: float = 4.0
    # Assumption: with audio dropped (features 0, 1, 2, 6 all 0) the pause is unknown; assume a
    # slow pauser, since waiting too long costs a little pace but cutting off costs rapport.
    unknown_pause_s: float = 1.0
    # --- maximum dwell: max_wait + latency / 10 <= max_dwell_s ---------------------------------
    # Assumption: ~10 s of silence is the longest an interviewer lets an item hang before
    # stepping in (the box alone allows 9 + 2.4 s). Must be >= the highest floor + the lowest
    # latency (9 + 1 s), so both dwell rules can always hold together.
    max_dwell_s: float = 10.0
    # --- backchannel injection ------------------------------------------------------------------
    # Assumption: ``uncertainty`` is a non-negative score of how unsure the policy is, roughly
    # on [0, 1] (e.g. actor-ensemble SD over the action range, or the twin critics' relative
    # disagreement); above the threshold the robot should listen rather than act on a guess.
    uncertainty_threshold: float = 0.5
    # The pull toward the listening level grows linearly from 0 at the threshold to 1 at
    # threshold + ramp (no jump in the action as uncertainty crosses the threshold).
    uncertainty_ramp: float = 0.25
    # Assumption: 0.70 shows attention without crowding: backchannels within 1.5 s of each other
    # or a third in one answer read as mechanical (dialogue.turns), so not the box's 0.85.
    listening_rate: float = 0.70
    # --- overlap regulation -----------------------------------------------------------------------
    # Assumption: an interruption means this patient's mid-answer pauses carry cues the policy
    # took for ends; a stricter cue threshold for a few items lets rapport recover. 0.15 of
    # tolerance raises the cue threshold by ~0.11 (dialogue.turns.CUE_THRESHOLD_SLOPE).
    overlap_step: float = 0.15
    overlap_steps: int = 3  # k: items the reduction lasts after the event
    overlap_decay: float = 0.5  # the reduction is multiplied by this after each item
    overlap_max: float = 0.35  # repeated events add up to at most this reduction
    # Overlap shorter than this (s) is not an event on its own (an interruption always is).
    overlap_min_s: float = 0.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"TurnManagerConfig.{name} must be a finite number >= 0, got {value!r}")
        if self.max_dwell_s < ACTION_HIGH[MAX_WAIT] + ACTION_LOW[LATENCY] / 10.0:
            raise ValueError(f"TurnManagerConfig.max_dwell_s must be >= {ACTION_HIGH[MAX_WAIT]} + "
                             f"{ACTION_LOW[LATENCY] / 10.0} s (the highest floor plus the lowest latency), "
                             f"got {self.max_dwell_s}")
        if not ACTION_LOW[BACKCHANNEL] <= self.listening_rate <= ACTION_HIGH[BACKCHANNEL]:
            raise ValueError(f"TurnManagerConfig.listening_rate must lie in [{ACTION_LOW[BACKCHANNEL]}, "
                             f"{ACTION_HIGH[BACKCHANNEL]}], got {self.listening_rate}")
        if self.uncertainty_ramp <= 0:
            raise ValueError("TurnManagerConfig.uncertainty_ramp must be > 0")
        if self.overlap_decay > 1:
            raise ValueError(f"TurnManagerConfig.overlap_decay must be in [0, 1], got {self.overlap_decay}")
        if int(self.overlap_steps) != self.overlap_steps:
            raise ValueError(f"TurnManagerConfig.overlap_steps must be an integer, got {self.overlap_steps}")


class TurnManager:
    """Batched rule layer over policy actions; per-env memory for overlap regulation (``reset``)."""

    def __init__(self, config: TurnManagerConfig | None = None, enabled: bool = True) -> None:
        self.config = config if config is not None else TurnManagerConfig()
        self.enabled = bool(enabled)
        self.n: int | None = None
        self.counts: dict[str, np.ndarray] = {}
        self.last: dict[str, np.ndarray] = {}

    # -- memory -----------------------------------------------------------------------------------

    def reset(self, n: int, envs=None) -> None:
        """Clear the per-env memory and counts: all of it for ``n`` envs, or (``envs``: indices or
        a boolean mask of length n) only those envs, e.g. the ones starting a new episode."""
        n = int(n)
        if n < 1:
            raise ValueError(f"TurnManager.reset: n must be >= 1, got {n}")
        if envs is None or self.n != n:
            if envs is not None:
                raise ValueError(f"TurnManager.reset: envs given for n={n}, but the memory holds "
                                 f"{self.n} envs; call reset({n}) first")
            self.n = n
            self._penalty = np.zeros(n)
            self._left = np.zeros(n, dtype=int)
            self.counts = {rule: np.zeros(n, dtype=int) for rule in RULES}
            self.last = {rule: np.zeros(n, dtype=bool) for rule in RULES}
            return
        idx = np.asarray(envs)
        if idx.dtype == bool and idx.shape != (n,):
            raise ValueError(f"TurnManager.reset: a boolean envs mask needs shape ({n},), got {idx.shape}")
        self._penalty[idx] = 0.0
        self._left[idx] = 0
        for rule in RULES:
            self.counts[rule][idx] = 0
            self.last[rule][idx] = False

    def tolerance_penalty(self) -> np.ndarray:
        """The tolerance reduction each env's next step will get (0 where none is pending)."""
        if self.n is None:
            return np.zeros(0)
        return np.where(self._left > 0, self._penalty, 0.0)

    # -- the rules --------------------------------------------------------------------------------

    def floor_s(self, obs_vector) -> np.ndarray:
        """The minimum max-wait (s) for each observation row."""
        x = np.atleast_2d(np.asarray(vector_part(obs_vector), dtype=float))
        cfg = self.config
        audio_dropped = np.all(x[:, list(MODALITIES["audio"])] == 0.0, axis=1)
        pause_s = np.where(audio_dropped, cfg.unknown_pause_s, x[:, _PAUSE_FEATURE] * PAUSE_MAX_S)
        return np.clip(cfg.floor_base_s + cfg.floor_per_pause * pause_s, ACTION_LOW[MAX_WAIT], ACTION_HIGH[MAX_WAIT])

    def adjust(self, actions, obs_vector, uncertainty=None, last_info: dict | None = None) -> np.ndarray:
        """The managed actions, same shape as ``actions`` ((n, 5) or (5,)); see the module docstring.

        ``obs_vector``: (n, 20) (or a dict observation, whose "vector" is used); ``uncertainty``:
        (n,) or None (rule off); ``last_info``: the info of the step that produced ``obs_vector``,
        with ``"interrupted"`` (n,) bool and ``"overlap_s"`` (n,) float (missing keys: no event;
        a gymnasium vector env's ``"_interrupted"`` / ``"_overlap_s"`` masks are honoured).
        """
        a, single = self._actions(actions)
        n = a.shape[0]
        x = np.asarray(vector_part(obs_vector), dtype=float)
        if x.shape == (VECTOR_DIM,) and n == 1:
            x = x[None]
        if x.shape != (n, VECTOR_DIM):
            raise ValueError(f"TurnManager.adjust: obs_vector must have shape ({n}, {VECTOR_DIM}) to match the "
                             f"actions, got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError("TurnManager.adjust: obs_vector contains NaN or infinite values")
        u = None if uncertainty is None else self._per_env(uncertainty, n, "uncertainty", float)
        if u is not None and not np.all(np.isfinite(u)):
            raise ValueError("TurnManager.adjust: uncertainty contains NaN or infinite values")
        if not self.enabled:
            return np.array(actions, copy=True)
        if self.n is None:
            self.reset(n)
        elif self.n != n:
            raise ValueError(f"TurnManager.adjust: {n} envs but the memory holds {self.n}; call reset({n})")
        cfg = self.config
        out = np.clip(a, ACTION_LOW, ACTION_HIGH)
        fired = {}

        # Overlap regulation: register the last exchange's events, then apply the pending reduction.
        events = self._events(last_info, n)
        self._penalty = np.where(events, np.minimum(np.where(self._left > 0, self._penalty, 0.0) + cfg.overlap_step,
                                                    cfg.overlap_max), self._penalty)
        self._left = np.where(events, int(cfg.overlap_steps), self._left)
        active = (self._left > 0) & (self._penalty > 0)
        tol = np.where(active, np.maximum(out[:, TOLERANCE] - self._penalty, ACTION_LOW[TOLERANCE]), out[:, TOLERANCE])
        fired["overlap"] = tol < out[:, TOLERANCE]
        out[:, TOLERANCE] = tol
        self._penalty = np.where(active, self._penalty * cfg.overlap_decay, self._penalty)
        self._left = np.maximum(self._left - active, 0)
        self._penalty = np.where(self._left > 0, self._penalty, 0.0)

        # Backchannel injection when the policy is unsure.
        if u is not None:
            pull = np.clip((u - cfg.uncertainty_threshold) / cfg.uncertainty_ramp, 0.0, 1.0)
            rate = out[:, BACKCHANNEL]
            raised = np.where(rate < cfg.listening_rate, rate + pull * (cfg.listening_rate - rate), rate)
            fired["backchannel"] = raised > rate
            out[:, BACKCHANNEL] = raised
        else:
            fired["backchannel"] = np.zeros(n, dtype=bool)

        # Minimum dwell.
        floor = self.floor_s(x)
        fired["min_dwell"] = out[:, MAX_WAIT] < floor
        out[:, MAX_WAIT] = np.maximum(out[:, MAX_WAIT], floor)

        # Maximum dwell: from the max wait first (down to the floor), then from the latency.
        excess = out[:, MAX_WAIT] + out[:, LATENCY] / 10.0 - cfg.max_dwell_s
        fired["max_dwell"] = excess > 1e-12
        excess = np.maximum(excess, 0.0)
        cut_wait = np.minimum(excess, out[:, MAX_WAIT] - floor)
        out[:, MAX_WAIT] -= cut_wait
        out[:, LATENCY] = np.maximum(out[:, LATENCY] - 10.0 * (excess - cut_wait), ACTION_LOW[LATENCY])

        out = np.clip(out, ACTION_LOW, ACTION_HIGH)
        for rule in RULES:
            self.last[rule] = fired[rule].astype(bool)
            self.counts[rule] += self.last[rule]
        dtype = np.asarray(actions).dtype
        out = out.astype(dtype) if dtype.kind == "f" else out
        return out[0] if single else out

    # -- input checks -----------------------------------------------------------------------------

    @staticmethod
    def _actions(actions) -> tuple[np.ndarray, bool]:
        a = np.asarray(actions)
        if a.dtype.kind not in "fiu":
            raise ValueError(f"TurnManager.adjust: actions must be numeric, got dtype {a.dtype}")
        a = a.astype(float)
        if a.shape == (5,):
            a, single = a[None], True
        elif a.ndim == 2 and a.shape[1] == 5 and a.shape[0] >= 1:
            single = False
        else:
            raise ValueError(f"TurnManager.adjust: actions must have shape (5,) or (n, 5), got {a.shape}")
        bad = ~np.isfinite(a)
        if bad.any():
            rows, cols = np.nonzero(bad)
            names = ("latency_ds", "max_wait_s", "backchannel_rate", "interruption_tolerance", "immediacy_gain")
            where = ", ".join(f"env {r} {names[c]}={a[r, c]}" for r, c in zip(rows[:5], cols[:5]))
            raise ValueError(f"TurnManager.adjust: actions must be finite, got NaN/inf at {where}")
        return a, single

    @staticmethod
    def _per_env(values, n: int, name: str, dtype) -> np.ndarray:
        v = np.asarray(values, dtype=dtype)
        if v.shape == () and n == 1:  # a single env's info / score
            v = v.reshape(1)
        if v.shape != (n,):
            raise ValueError(f"TurnManager.adjust: {name} must have shape ({n},), got {v.shape}")
        return v

    def _events(self, last_info: dict | None, n: int) -> np.ndarray:
        events = np.zeros(n, dtype=bool)
        if not last_info:
            return events
        if "interrupted" in last_info:
            hit = self._per_env(last_info["interrupted"], n, 'last_info["interrupted"]', bool)
            events |= hit & self._mask(last_info, "interrupted", n)
        if "overlap_s" in last_info:
            overlap = self._per_env(last_info["overlap_s"], n, 'last_info["overlap_s"]', float)
            if not np.all(np.isfinite(overlap)):
                raise ValueError('TurnManager.adjust: last_info["overlap_s"] contains NaN or infinite values')
            events |= (overlap > self.config.overlap_min_s) & self._mask(last_info, "overlap_s", n)
        return events

    def _mask(self, last_info: dict, key: str, n: int) -> np.ndarray:
        mask = last_info.get(f"_{key}")
        return np.ones(n, dtype=bool) if mask is None else self._per_env(mask, n, f'last_info["_{key}"]', bool)


class ManagedEnv:
    """The batched environment seen through the turn manager: the learner's actions are adjusted
    (minimum / maximum dwell, backchannels when the learner is uncertain, overlap regulation)
    before the environment executes them; ``infos["action"]`` is what was executed."""

    def __init__(self, env, manager, uncertainty: Callable | None):
        self.env, self.manager, self.uncertainty = env, manager, uncertainty
        self.num_envs = env.num_envs
        self.single_observation_space, self.single_action_space = env.single_observation_space, env.single_action_space
        self.observation_space, self.action_space = env.observation_space, env.action_space
        self.metadata = env.metadata
        self._obs, self._info = None, None
        self.rules_fired: dict[str, np.ndarray] = {}  # which rules changed each env's latest action

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.manager.reset(self.num_envs)
        self._obs, self._info = obs, None
        return obs, info

    def step(self, actions):
        vector = self._obs["vector"] if isinstance(self._obs, dict) else self._obs
        u = self.uncertainty(self._obs) if self.uncertainty is not None else None
        adjusted = self.manager.adjust(np.asarray(actions, float), vector, u, self._info)
        self.rules_fired = {rule: changed.copy() for rule, changed in self.manager.last.items()}  # before any reset
        obs, reward, terminated, truncated, info = self.env.step(adjusted)
        if terminated.any():  # the sub-envs starting a new episode forget the old one's events
            self.manager.reset(self.num_envs, envs=terminated)
            info = {**info, "_interrupted": ~terminated, "_overlap_s": ~terminated}
        self._info = info
        self._obs = obs
        return obs, reward, terminated, truncated, info
