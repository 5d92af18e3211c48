"""Baselines for ``AmecaInterview-v0``: the hand-written rules, a model-based estimator, a search for
the best constant action, and an evaluator.

No rule here knows the simulator: every coefficient is read from ``RULE_PARAMS_PATH``, which
``python -m control.experiments.fit_rules`` writes from a fit on TRAIN patients (the file records
the episodes, seeds and scores of the fit), and no module of this package's policies imports the
patient model (a test holds this).

* **Reference rule** (``reference_action``, the 20-D vector): interruption tolerance
  t0 + t1 * flatness of the voice (cue noise grows as pitch variability falls); maximum wait
  m0 + m1 * slowness (long thinking pauses grow with the mean pause); latency part of the way
  (l1) toward the observed onset latency above 1 s; backchannel rate 0.40; immediacy from a
  least-squares map of the observed features onto the best immediacy of training patients,
  shrunk toward the middle by g1 and shifted by g0.
* **Reactive rule** (``reactive_reference_action``, the dict observation): the reference rule,
  whose immediacy also follows the gaze response the history shows. On the first
  ``probe_turns`` turns it offers ``probe`` above and below its own level in turn (a robot that
  never varies what it offers cannot see how the patient responds); after that it moves its
  immediacy against the estimated response (``reaction_estimate``: aversion rising with
  immediacy reads as too much, falling as welcome) with gain ``follow``.
* **Model-based estimator** (``model_based_action``): a Bayesian linear regression of each
  turn's perceived aversion share on the immediacy offered before it (the history's last turns),
  its prior on the response slope and its noise fitted on training patients; it offers the most
  immediacy where the slope is probably negative (a patient who returns immediacy) and the
  reference rule's level otherwise, weighted by that probability, probing like the reactive rule.

Full comparison: ``ameca-sim compare`` (control.experiments.paired).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.special import ndtr

from control.interview.problem import N_STEPS, ONSET_MAX_S, PAUSE_MAX_S, PITCH_VAR_MAX_ST, read_fitted
from control.interview.spaces import HISTORY_NAMES, HISTORY_TURNS, MODALITIES
from dialogue.turns import ACTION_HIGH, ACTION_LOW, RULE_ACTION

RULE_PARAMS_PATH = Path(__file__).with_name("data") / "rule_params.json"
RULE_PARAMS_FORMAT = "ameca-sim/rule-params/1"
# Population defaults used when a modality is masked (roughly the cohort's means).
DEFAULT_ONSET_S, DEFAULT_PAUSE_S, DEFAULT_PITCH_VAR_ST, DEFAULT_GAZE = 1.0, 0.5, 2.7, 0.25
IMMEDIACY_FEATURES = [0, 1, 2, 3, 4, 5, 6, 8]  # the vector features the immediacy map reads
# The immediacy action's span (the gain bounds): offered immediacy 0..1 <-> gain.
GAIN_LOW, GAIN_SPAN = 0.85, 0.30


# Every field of a rule-parameter file: (number of values, 1 for a scalar; whether it must be > 0).
SCHEMA = {"reference": {"t0": (1, False), "t1": (1, False), "m0": (1, False), "m1": (1, False), "l1": (1, False),
                        "g0": (1, False), "g1": (1, False), "immediacy_fit": (1 + len(IMMEDIACY_FEATURES), False),
                        "feature_means": (len(IMMEDIACY_FEATURES), False)},
          "reactive": {"probe": (1, False), "probe_turns": (1, False), "follow": (1, False)},
          "model_based": {"prior_mean": (1, False), "prior_sd": (1, True), "noise_sd": (1, True), "high": (1, False),
                          "probe": (1, False), "probe_turns": (1, False), "follow": (1, False)}}


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and bool(np.isfinite(value))


@lru_cache(maxsize=4)
def _read_params(path: str) -> dict:
    data = read_fitted(path, RULE_PARAMS_FORMAT, "rule-parameter file", "python -m control.experiments.fit_rules")
    for rule, fields in SCHEMA.items():
        values = data.get(rule)
        if not isinstance(values, dict):
            raise ValueError(f"{path}: field {rule} is missing")
        for key, (size, positive) in fields.items():
            value = values.get(key)
            flat = value if isinstance(value, list) else [value]
            if key not in values or len(flat) != size or (size > 1) != isinstance(value, list) \
                    or not all(_number(v) for v in flat):
                what = f"{size} finite numbers" if size > 1 else "a finite number"
                raise ValueError(f"{path}: field {rule}.{key} must be {what}, got {value!r}")
            if positive and not value > 0:
                raise ValueError(f"{path}: field {rule}.{key} must be > 0, got {value!r}")
        unknown = set(values) - set(fields)
        if unknown:
            raise ValueError(f"{path}: unknown field {rule}.{sorted(unknown)[0]}")
    return data


_OVERRIDES: list[dict] = []


def rule_params(rule: str, path: Path | str = RULE_PARAMS_PATH) -> dict:
    """The fitted parameters of ``rule`` ("reference", "reactive" or "model_based")."""
    for override in reversed(_OVERRIDES):
        if rule in override:
            return dict(override[rule])
    return dict(_read_params(str(path))[rule])


@contextmanager
def override_params(params: dict):
    """Within the block, ``rule_params`` returns these rules' parameters (for fitting)."""
    _OVERRIDES.append(params)
    try:
        yield
    finally:
        _OVERRIDES.pop()


def immediacy_gain(offered):
    """The gain action that offers immediacy ``offered`` (0..1)."""
    return GAIN_LOW + GAIN_SPAN * np.asarray(offered, float)


def offered_immediacy(gain):
    """The immediacy (0..1) a gain action offers (``immediacy_gain`` inverted)."""
    return (np.asarray(gain, float) - GAIN_LOW) / GAIN_SPAN


def _decode(obs: np.ndarray) -> dict:
    """Observed onset, pause, pitch variability and gaze, rows of (n, 20); population defaults
    where a modality is masked."""
    audio = ~np.all(obs[:, list(MODALITIES["audio"])] == 0.0, axis=1)
    face = ~np.all(obs[:, list(MODALITIES["face"])] == 0.0, axis=1)
    return {"onset": np.where(audio, obs[:, 0] * ONSET_MAX_S, DEFAULT_ONSET_S),
            "pause": np.where(audio, obs[:, 1] * PAUSE_MAX_S, DEFAULT_PAUSE_S),
            "pitch_var": np.where(audio, obs[:, 6] * PITCH_VAR_MAX_ST, DEFAULT_PITCH_VAR_ST),
            "gaze": np.where(face, obs[:, 4], DEFAULT_GAZE)}


def immediacy_inputs(x: np.ndarray, means) -> np.ndarray:
    """The immediacy map's inputs (``IMMEDIACY_FEATURES`` of the vectors ``x``), the features of a
    dropped modality (all of its features 0) replaced by their training means."""
    feats = x[:, IMMEDIACY_FEATURES].astype(float)
    means = np.asarray(means, float)
    for index in MODALITIES.values():
        columns = [IMMEDIACY_FEATURES.index(j) for j in index if j in IMMEDIACY_FEATURES]
        dropped = np.all(x[:, list(index)] == 0.0, axis=1)
        feats[:, columns] = np.where(dropped[:, None], means[columns], feats[:, columns])
    return feats


def reference_action(obs, params: dict | None = None) -> np.ndarray:
    """The hand-written timing rule for the patient the observation shows (see module docstring).

    ``obs``: one 20-D vector, a batch (n, 20), or a Dict observation (its ``"vector"``);
    ``params``: overrides of the fitted parameters."""
    p = {**rule_params("reference"), **(params or {})}
    x = np.asarray(obs["vector"] if isinstance(obs, dict) else obs, dtype=float)
    single = x.ndim == 1
    x = np.atleast_2d(x)
    f = _decode(x)
    flat = 1.0 - np.clip(f["pitch_var"] / 3.0, 0.0, 1.0)  # cue noise grows with flatness
    slow = np.clip((f["pause"] - 0.4) / 0.6, 0.0, 1.5)  # thinking pauses grow with the mean pause
    tolerance = p["t0"] + p["t1"] * flat
    max_wait = p["m0"] + p["m1"] * slow
    latency_ds = 10.0 + p["l1"] * np.maximum(0.0, f["onset"] - 1.0)
    rate = np.full(len(x), 0.40)
    fit = np.asarray(p["immediacy_fit"], float)
    best = fit[0] + immediacy_inputs(x, p["feature_means"]) @ fit[1:]
    offered = np.clip(0.5 + p["g1"] * (best - p["g0"] - 0.5), 0.0, 1.0)
    action = np.clip(np.stack([latency_ds, max_wait, rate, tolerance, immediacy_gain(offered)], axis=1),
                     ACTION_LOW, ACTION_HIGH).astype(np.float32)
    return action[0] if single else action


_ESTIMATE = HISTORY_NAMES.index("reaction_estimate")
_OFFERED_K = [HISTORY_NAMES.index(f"offered_{k}") for k in range(1, HISTORY_TURNS + 1)]
_SHARE_K = [HISTORY_NAMES.index(f"share_{k}") for k in range(1, HISTORY_TURNS + 1)]
_SEEN_K = [HISTORY_NAMES.index(f"seen_{k}") for k in range(1, HISTORY_TURNS + 1)]


def _dict_rows(obs) -> tuple[np.ndarray, np.ndarray, bool]:
    if not isinstance(obs, dict) or "history" not in obs:
        raise ValueError("this rule needs the dict observation (with its history)")
    vector, history = np.asarray(obs["vector"], dtype=float), np.asarray(obs["history"], dtype=float)
    return np.atleast_2d(vector), np.atleast_2d(history), vector.ndim == 1


def _probe(base_offered: np.ndarray, vector: np.ndarray, p: dict) -> tuple[np.ndarray, np.ndarray]:
    """(the offered immediacy with the probing schedule applied, whether the turn probes)."""
    turn = np.rint(vector[:, 9] * N_STEPS).astype(int)  # the progress feature is turns / N_STEPS
    probing = turn < int(p["probe_turns"])
    sign = np.where(turn % 2 == 0, 1.0, -1.0)
    return np.where(probing, np.clip(base_offered + sign * p["probe"], 0.0, 1.0), base_offered), probing


def reactive_reference_action(obs, params: dict | None = None) -> np.ndarray:
    """``reference_action`` whose immediacy probes, then follows the gaze response the history
    shows (a dict observation, single or batched; see the module docstring)."""
    p = {**rule_params("reactive"), **(params or {})}
    vector, history, single = _dict_rows(obs)
    action = np.array(reference_action(vector), dtype=float)
    base = offered_immediacy(action[:, 4])
    slope = history[:, _ESTIMATE] - 0.5
    probed, probing = _probe(base, vector, p)
    offered = np.where(probing, probed, np.clip(base - p["follow"] * slope, 0.0, 1.0))
    action[:, 4] = immediacy_gain(offered)
    action = np.clip(action, ACTION_LOW, ACTION_HIGH).astype(np.float32)
    return action[0] if single else action


def response_posterior(history: np.ndarray, p: dict) -> tuple[np.ndarray, np.ndarray]:
    """Posterior mean and SD of each row's response slope (aversion share per unit of immediacy)
    from the history's last turns: Bayesian linear regression with a flat intercept, the prior
    N(prior_mean, prior_sd²) and noise SD ``noise_sd`` fitted on training patients."""
    offered, share = history[:, _OFFERED_K], history[:, _SHARE_K]
    seen = history[:, _SEEN_K] > 0.5
    count = seen.sum(1)
    mean_o = np.where(count > 0, (offered * seen).sum(1) / np.maximum(count, 1), 0.0)
    mean_s = np.where(count > 0, (share * seen).sum(1) / np.maximum(count, 1), 0.0)
    sxx = (((offered - mean_o[:, None]) ** 2) * seen).sum(1)
    sxy = ((offered - mean_o[:, None]) * (share - mean_s[:, None]) * seen).sum(1)
    precision = sxx / p["noise_sd"] ** 2 + 1.0 / p["prior_sd"] ** 2
    mean = (sxy / p["noise_sd"] ** 2 + p["prior_mean"] / p["prior_sd"] ** 2) / precision
    return mean, 1.0 / np.sqrt(precision)


def model_based_action(obs, params: dict | None = None) -> np.ndarray:
    """The reference rule's timing, with the immediacy a Bayesian estimate of the patient's
    response law says is best (see the module docstring)."""
    p = {**rule_params("model_based"), **(params or {})}
    vector, history, single = _dict_rows(obs)
    action = np.array(reference_action(vector), dtype=float)
    base = offered_immediacy(action[:, 4])
    mean, sd = response_posterior(history, p)
    returns = ndtr(-mean / sd)  # P(slope < 0): the patient returns immediacy
    probed, probing = _probe(base, vector, p)
    offered = np.where(probing, probed, returns * p["high"] + (1.0 - returns) * np.clip(base - p["follow"] * mean,
                                                                                        0.0, 1.0))
    action[:, 4] = immediacy_gain(offered)
    action = np.clip(action, ACTION_LOW, ACTION_HIGH).astype(np.float32)
    return action[0] if single else action


def episode_returns(policy: Callable, env_factory: Callable, n_episodes: int, seed: int = 0,
                    split: str = "heldout") -> np.ndarray:
    """Undiscounted return of each episode, seeds ``seed .. seed + n_episodes - 1`` (common random
    numbers: two policies evaluated with the same seed meet the same patients and weights)."""
    env = env_factory()
    out = np.empty(n_episodes)
    for k in range(n_episodes):
        obs, _ = env.reset(seed=seed + k, options={"split": split})
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total += reward
            done = terminated or truncated
        out[k] = total
    return out


def evaluate(policy: Callable, env_factory: Callable, n_episodes: int = 50, seed: int = 0,
             split: str = "heldout") -> float:
    """Mean undiscounted episode reward of ``policy(obs) -> action``."""
    return float(np.mean(episode_returns(policy, env_factory, n_episodes, seed, split)))


def constant(action) -> Callable:
    a = np.asarray(action, dtype=np.float32)
    return lambda obs: a


def search_constant(score: Callable[[np.ndarray], float], rng: np.random.Generator, n_candidates: int,
                    refine_rounds: int, score_many: Callable[[np.ndarray], np.ndarray] | None = None
                    ) -> tuple[np.ndarray, float]:
    """Random search over the action box (``n_candidates`` actions, the centre and the interview's
    rule among them), then coordinate refinement around the best: steps of a quarter of each
    range, halved each round. Returns (action, its score). ``score_many`` ((k, 5) actions → k
    scores, each what ``score`` gives) lets candidates be played together; the search and its
    result are the same either way."""
    many = score_many or (lambda actions: np.array([score(a) for a in actions], float))
    memo: dict[bytes, float] = {}

    def prefetch(actions) -> None:
        todo = list({a.tobytes(): a for a in actions if a.tobytes() not in memo}.values())
        if todo:
            memo.update(zip((a.tobytes() for a in todo), np.asarray(many(np.asarray(todo)), float).tolist()))

    def value(a: np.ndarray) -> float:
        prefetch([a])
        return memo[a.tobytes()]

    span = ACTION_HIGH - ACTION_LOW
    candidates = [0.5 * (ACTION_LOW + ACTION_HIGH), RULE_ACTION.to_array()]
    candidates += list(ACTION_LOW + rng.random((max(n_candidates - 2, 0), 5)) * span)
    candidates = [np.asarray(c, float) for c in candidates]
    prefetch(candidates)
    scores = [value(a) for a in candidates]
    best, best_score = np.array(candidates[int(np.argmax(scores))]), float(np.max(scores))
    step = 0.25 * span

    def moved(base: np.ndarray, d: int, sign: float) -> np.ndarray:
        trial = base.copy()
        trial[d] = np.clip(trial[d] + sign * step[d], ACTION_LOW[d], ACTION_HIGH[d])
        return trial

    for _ in range(refine_rounds):
        for d in range(5):
            prefetch([t for t in (moved(best, d, -1.0), moved(best, d, 1.0)) if not np.array_equal(t, best)])
            for sign in (-1.0, 1.0):
                trial = moved(best, d, sign)
                if not np.array_equal(trial, best) and (s := value(trial)) > best_score:
                    best, best_score = trial, s
        step = step / 2
    return best, best_score


def best_constant_action(env_factory: Callable, n_episodes: int = 16, seed: int = 0, n_candidates: int = 48,
                         refine_rounds: int = 3) -> tuple[np.ndarray, float]:
    """Best constant action on TRAIN patients: ``n_candidates`` random actions (plus the box
    centre and the interview's default rule), then coordinate refinement around the best
    (steps of a quarter of each range, halved each round). Every candidate is scored on the same
    episode seeds. Returns (action, mean episode reward)."""
    def score(a: np.ndarray) -> float:
        return evaluate(constant(a), env_factory, n_episodes, seed, "train")

    best, best_score = search_constant(score, np.random.default_rng(seed), n_candidates, refine_rounds)
    return best.astype(np.float32), best_score


def compare(n_train: int = 24, n_candidates: int = 48, n_heldout: int = 200, seed: int = 0) -> dict:
    """The DESIGN.md check: reference vs best constant (searched on train) on held-out patients,
    same episode seeds for both (paired), means with standard errors."""
    from control.interview.env import AmecaInterviewEnv

    action, train_score = best_constant_action(AmecaInterviewEnv, n_train, seed + 100, n_candidates)
    ref = episode_returns(reference_action, AmecaInterviewEnv, n_heldout, seed + 10_000, "heldout")
    con = episode_returns(constant(action), AmecaInterviewEnv, n_heldout, seed + 10_000, "heldout")

    def se(x: np.ndarray) -> float:
        return float(x.std(ddof=1) / np.sqrt(len(x)))

    return {"best_constant_action": action.tolist(), "best_constant_train_mean": train_score,
            "reference_mean": float(ref.mean()), "reference_se": se(ref),
            "constant_mean": float(con.mean()), "constant_se": se(con),
            "paired_difference": float((ref - con).mean()), "paired_difference_se": se(ref - con),
            "n_heldout_episodes": n_heldout}


if __name__ == "__main__":  # python -m control.interview.reference
    import json

    print(json.dumps(compare(), indent=2))


# --- The same check on the batched environment (many more episodes per candidate) ---------------


def batched_returns(policy: Callable, env, seed: int, split: str) -> np.ndarray:
    """One episode per sub-environment of ``env`` (a ``BatchedInterviewEnv``), seeds ``seed + i``
    (or the list ``seed``, one per sub-environment): the undiscounted return of each. ``policy``
    maps a batch of observations to a batch of actions."""
    obs, _ = env.reset(seed=seed, options={"split": split})
    total, active = np.zeros(env.num_envs), np.ones(env.num_envs, bool)
    while active.any():  # 25 items, fewer where a crisis handed the interview over
        obs, reward, terminated, _, _ = env.step(policy(obs))
        total += np.where(active, reward, 0.0)
        active &= ~terminated
    return total


def compare_batched(n_train: int = 256, n_heldout: int = 1024, n_candidates: int = 96, refine_rounds: int = 4,
                    seed: int = 0) -> dict:
    """Reference vs the best constant action on held-out patients, on the batched environment.

    The constant is searched on TRAIN patients (``n_candidates`` random actions plus the box
    centre and the interview's rule, then coordinate refinement), every candidate scored on the
    same ``n_train`` episodes; both policies then meet the same ``n_heldout`` held-out episodes."""
    from control.interview.batched import BatchedInterviewEnv

    train_env = BatchedInterviewEnv(n_train)

    def score(a: np.ndarray) -> float:
        return float(batched_returns(lambda obs: np.tile(a, (n_train, 1)), train_env, seed + 100, "train").mean())

    best, best_score = search_constant(score, np.random.default_rng(seed), n_candidates, refine_rounds)
    env = BatchedInterviewEnv(n_heldout)
    ref = batched_returns(reference_action, env, seed + 10_000, "heldout")
    con = batched_returns(lambda obs: np.tile(best, (n_heldout, 1)), env, seed + 10_000, "heldout")
    diff = ref - con
    return {"best_constant_action": best.round(4).tolist(), "best_constant_train_mean": best_score,
            "reference_mean": float(ref.mean()), "constant_mean": float(con.mean()),
            "paired_difference": float(diff.mean()), "paired_difference_se": float(diff.std(ddof=1) / np.sqrt(diff.size)),
            "n_heldout_episodes": n_heldout, "n_train_episodes": n_train}
