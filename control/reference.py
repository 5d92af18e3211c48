"""Baselines for ``AmecaInterview-v0``: a hand-written state-dependent policy built from the patient
model, a search for the best constant action, and an evaluator.

DESIGN.md asks that the reference policy beat the best constant action on held-out patients by
a clear margin (otherwise the environment, not the learners, is wrong).

How the reference reads the patient model (``dialogue.turns`` / ``dialogue.patient``):

* Interruption tolerance. The robot takes the turn on a prosodic cue above
  ``0.95 - tolerance * 0.5 / 0.7``. Mid-answer pause cues lie at most at ``0.5 + 0.15 c`` and
  end-of-turn cues at least at ``0.5 + 0.20 c``, c the prosodic contrast
  ``clip(pitch variability / 3 st, 0.6, 1)``. The reference puts the threshold between the two
  at the contrast it estimates from the observed pitch variability (plus a margin when the
  patient pauses long and often, where one missed cut costs more than a slow take-over). So a
  flat-voiced (depressed) patient gets a *higher* tolerance than a brisk, expressive one:
  their end cues are weaker and a strict threshold leaves the robot waiting out the maximum.
* Maximum wait. Only a pause longer than the maximum wait (>= 3 s) or a missed end cue
  reaches it: kept at 3 s, longer for patients whose mean pause is long.
* Latency. Half-way toward the patient's observed onset latency above 1 s (slow patients:
  longer latency; the pace metric charges every extra tenth, so only half the way).
* Backchannel rate. A backchannel lands only in pauses >= 0.5 s: raised only for patients
  whose mean pause is well above that (>= 0.8 s), low otherwise.
* Immediacy. Gaze-avoidant patients (estimated from observed gaze aversion, the cohort's
  percentile definition) prefer less; offering a little less than preferred is the safer side.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.special import ndtr

from control.env import MODALITIES, ONSET_MAX_S, PAUSE_MAX_S, PITCH_VAR_MAX_ST
from dialogue.cohort import model_feature_moments
from dialogue.turns import ACTION_HIGH, ACTION_LOW, CUE_THRESHOLD_AT_ZERO, CUE_THRESHOLD_SLOPE, RULE_ACTION

# Population defaults used when a modality is masked (roughly the cohort's means).
DEFAULT_ONSET_S, DEFAULT_PAUSE_S, DEFAULT_PITCH_VAR_ST, DEFAULT_GAZE = 1.0, 0.5, 2.7, 0.25
MEAN_PREFERRED_IMMEDIACY = 0.63  # cohort mean of the trait (0.75 minus the average illness drive)


def _decode(obs: np.ndarray) -> dict:
    obs = np.asarray(obs, dtype=float)
    audio = not np.all(obs[list(MODALITIES["audio"])] == 0.0)
    face = not np.all(obs[list(MODALITIES["face"])] == 0.0)
    return {"onset": obs[0] * ONSET_MAX_S if audio else DEFAULT_ONSET_S,
            "pause": obs[1] * PAUSE_MAX_S if audio else DEFAULT_PAUSE_S,
            "pitch_var": obs[6] * PITCH_VAR_MAX_ST if audio else DEFAULT_PITCH_VAR_ST,
            "gaze": obs[4] if face else DEFAULT_GAZE}


def reference_action(obs) -> np.ndarray:
    """The hand-written timing rule for the patient the observation shows (see module docstring)."""
    f = _decode(obs)
    contrast = float(np.clip(f["pitch_var"] / 3.0, 0.6, 1.0))
    long_pauser = float(np.clip((f["pause"] - 0.5) / 0.7, 0.0, 1.0))
    threshold = 0.5 + 0.175 * contrast + 0.015 * long_pauser
    tolerance = (CUE_THRESHOLD_AT_ZERO - threshold) / CUE_THRESHOLD_SLOPE
    max_wait = 3.0 + 3.0 * max(0.0, f["pause"] - 0.9)
    latency_ds = 10.0 + 5.0 * max(0.0, f["onset"] - 1.0)  # pace penalises every 0.1 s above 1 s
    rate = 0.45 + 0.40 * float(np.clip((f["pause"] - 0.8) / 0.5, 0.0, 1.0))
    ga_mean, ga_sd = model_feature_moments("gaze_aversion")
    gaze_avoidant = float(ndtr((f["gaze"] - ga_mean) / ga_sd))
    preferred = MEAN_PREFERRED_IMMEDIACY - 0.25 * (gaze_avoidant - 0.5)
    gain = 0.85 + 0.30 * float(np.clip(preferred - 0.05, 0.0, 1.0))
    action = np.array([latency_ds, max_wait, rate, tolerance, gain])
    return np.clip(action, ACTION_LOW, ACTION_HIGH).astype(np.float32)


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


def best_constant_action(env_factory: Callable, n_episodes: int = 16, seed: int = 0, n_candidates: int = 48,
                         refine_rounds: int = 3) -> tuple[np.ndarray, float]:
    """Best constant action on TRAIN patients: ``n_candidates`` random actions (plus the box
    centre and the interview's default rule), then coordinate refinement around the best
    (steps of a quarter of each range, halved each round). Every candidate is scored on the same
    episode seeds. Returns (action, mean episode reward)."""
    rng = np.random.default_rng(seed)
    span = ACTION_HIGH - ACTION_LOW

    def score(a: np.ndarray) -> float:
        return evaluate(constant(a), env_factory, n_episodes, seed, "train")

    candidates = [0.5 * (ACTION_LOW + ACTION_HIGH), RULE_ACTION.to_array()]
    candidates += list(ACTION_LOW + rng.random((max(n_candidates - 2, 0), 5)) * span)
    scores = [score(a) for a in candidates]
    best = np.array(candidates[int(np.argmax(scores))])
    best_score = float(np.max(scores))
    step = 0.25 * span
    for _ in range(refine_rounds):
        for d in range(5):
            for sign in (-1.0, 1.0):
                trial = best.copy()
                trial[d] = np.clip(trial[d] + sign * step[d], ACTION_LOW[d], ACTION_HIGH[d])
                if np.array_equal(trial, best):
                    continue
                s = score(trial)
                if s > best_score:
                    best, best_score = trial, s
        step = step / 2
    return best.astype(np.float32), best_score


def compare(n_train: int = 24, n_candidates: int = 48, n_heldout: int = 200, seed: int = 0) -> dict:
    """The DESIGN.md check: reference vs best constant (searched on train) on held-out patients,
    same episode seeds for both (paired), means with standard errors."""
    from control.env import AmecaInterviewEnv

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


if __name__ == "__main__":  # python -m control.reference
    import json

    print(json.dumps(compare(), indent=2))
