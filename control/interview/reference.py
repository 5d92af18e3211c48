"""Baselines for ``AmecaInterview-v0``: a hand-written state-dependent policy built from the patient
model, a search for the best constant action, and an evaluator.

DESIGN.md asks that the reference policy beat the best constant action on held-out patients by
a clear margin (otherwise the environment, not the learners, is wrong).

How the reference reads the patient model (``dialogue.turns`` / ``dialogue.patient``); the
coefficients (``REFERENCE_PARAMS``) were tuned by coordinate search on TRAIN episodes only:

* Interruption tolerance. Cue noise grows as the voice flattens (pitch variability below 3 st),
  so pause and end cues overlap for flat-voiced, depressed patients; a strict threshold then
  waits out the maximum on most ends. Tolerance = t0 + t1 * flatness.
* Maximum wait. Long "thinking" pauses (3-8 s for severe depression) become more frequent and
  longer as the mean pause grows: max wait = m0 + m1 * slowness (slowness from the observed
  mean pause), so a slow pauser is not cut off while a brisk one is not kept waiting.
* Latency. Part of the way toward the observed onset latency above 1 s (latency alignment
  rewards matching it, pace charges the extra time).
* Backchannel rate. Low (0.40): backchannels too close together or too many per answer are bad.
* Immediacy. Preferred immediacy estimated from the observed features by a least-squares fit
  on TRAIN episodes (gaze aversion carries most of it); gaze-avoidant / vigilant patients are
  hurt more by an over-immediate robot.

The reactive reference (``reactive_reference_action``, dict observation) also reads the patient's
reaction to the robot's immediacy from the history: over-immediacy is met by gaze withdrawal and
under-immediacy by approach (``dialogue.patient.immediacy_reaction``), so the mean reaction so far
against the mean immediacy offered is an estimate of the preferred immediacy,
``mean offered - (mean reaction - 0.5) / slope``. It is blended with the vector's estimate by
``k / (k + k0)`` after ``k`` turns (the reaction is noisy, one turn is a weak reading).

Full comparison: ``python -m control.interview.reference`` (best constant searched on train, 200 held-out
episodes, paired).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from control.interview.problem import N_STEPS, ONSET_MAX_S, PAUSE_MAX_S, PITCH_VAR_MAX_ST
from control.interview.spaces import HISTORY_NAMES, MODALITIES
from dialogue.turns import ACTION_HIGH, ACTION_LOW, RULE_ACTION

# Population defaults used when a modality is masked (roughly the cohort's means).
DEFAULT_ONSET_S, DEFAULT_PAUSE_S, DEFAULT_PITCH_VAR_ST, DEFAULT_GAZE = 1.0, 0.5, 2.7, 0.25
MEAN_PREFERRED_IMMEDIACY = 0.63  # cohort mean of the trait (0.75 minus the average illness drive)


def _decode(obs: np.ndarray) -> dict:
    """Observed onset, pause, pitch variability and gaze, rows of (n, 20); population defaults
    where a modality is masked."""
    audio = ~np.all(obs[:, list(MODALITIES["audio"])] == 0.0, axis=1)
    face = ~np.all(obs[:, list(MODALITIES["face"])] == 0.0, axis=1)
    return {"onset": np.where(audio, obs[:, 0] * ONSET_MAX_S, DEFAULT_ONSET_S),
            "pause": np.where(audio, obs[:, 1] * PAUSE_MAX_S, DEFAULT_PAUSE_S),
            "pitch_var": np.where(audio, obs[:, 6] * PITCH_VAR_MAX_ST, DEFAULT_PITCH_VAR_ST),
            "gaze": np.where(face, obs[:, 4], DEFAULT_GAZE)}


# Coefficients of the reference rule, tuned by coordinate search on TRAIN episodes only (seeds
# 500..539, split "train"); the DESIGN.md comparison is on held-out patients.
IMMEDIACY_FIT = np.array([0.7092, -0.1213, -0.1088, 0.2331, -0.0349, -0.6923, 0.0375, 0.1892, -0.0601])
IMMEDIACY_FEATURE_MEANS = np.array([0.36, 0.26, 0.48, 0.53, 0.30, 0.65, 0.45, 0.57])  # train means, for masked inputs
# The immediacy action's span (the gain bounds): offered immediacy 0..1 <-> gain.
GAIN_LOW, GAIN_SPAN = 0.85, 0.30


def immediacy_gain(offered):
    """The gain action that offers immediacy ``offered`` (0..1)."""
    return GAIN_LOW + GAIN_SPAN * offered


def offered_immediacy(gain):
    """The immediacy (0..1) a gain action offers (``immediacy_gain`` inverted)."""
    return (gain - GAIN_LOW) / GAIN_SPAN


REFERENCE_PARAMS = {"t0": 0.475, "t1": 0.15, "m0": 5.0, "m1": 5.0, "l1": 2.25, "r1": 0.0, "g0": 0.025, "g1": 0.85}


def reference_action(obs, params: dict | None = None) -> np.ndarray:
    """The hand-written timing rule for the patient the observation shows (see module docstring).

    ``obs``: one 20-D vector, a batch (n, 20), or a Dict observation (its ``"vector"``)."""
    p = REFERENCE_PARAMS if params is None else {**REFERENCE_PARAMS, **params}
    x = np.asarray(obs["vector"] if isinstance(obs, dict) else obs, dtype=float)
    single = x.ndim == 1
    x = np.atleast_2d(x)
    f = _decode(x)
    flat = 1.0 - np.clip(f["pitch_var"] / 3.0, 0.0, 1.0)  # cue noise grows with flatness
    slow = np.clip((f["pause"] - 0.4) / 0.6, 0.0, 1.5)  # thinking pauses grow with the mean pause
    tolerance = p["t0"] + p["t1"] * flat
    max_wait = p["m0"] + p["m1"] * slow
    latency_ds = 10.0 + p["l1"] * np.maximum(0.0, f["onset"] - 1.0)
    rate = 0.40 + p["r1"] * slow
    # Preferred immediacy estimated from the observed features: a least-squares fit on TRAIN
    # episodes (seeds 3000..3059, 25 steps each; R^2 0.28, gaze aversion carries most of it).
    # Masked modalities fall back to the population means.
    feats = x[:, [0, 1, 2, 3, 4, 5, 6, 8]]
    preferred = IMMEDIACY_FIT[0] + np.where(feats == 0.0, IMMEDIACY_FEATURE_MEANS, feats) @ IMMEDIACY_FIT[1:]
    offered = 0.5 + p["g1"] * (preferred - p["g0"] - 0.5)
    gain = immediacy_gain(offered)
    action = np.clip(np.stack([latency_ds, max_wait, rate, tolerance, gain], axis=1), ACTION_LOW, ACTION_HIGH)
    action = action.astype(np.float32)
    return action[0] if single else action


# Coefficients of the reactive rule, tuned on TRAIN episodes only (1 024 episodes, seed 123, split
# "train"; a grid over k0 2..5 and slope 0.25..0.35, each with the rule's own immediacy gain g1 and
# with 1: every cell within 0.06 of the best, the rule's g1 within 0.02). The rule's own g1 is kept,
# so without a reaction seen the reactive rule is the rule.
REACTIVE_PARAMS = {"k0": 3.0, "slope": 0.25}
_REACTION = HISTORY_NAMES.index("mean_immediacy_reaction")
_OFFERED = HISTORY_NAMES.index("mean_immediacy")


def reactive_reference_action(obs, params: dict | None = None) -> np.ndarray:
    """``reference_action`` whose immediacy also follows the patient's reaction so far (a dict
    observation, single or batched, with its ``history``; see the module docstring)."""
    if not isinstance(obs, dict) or "history" not in obs:
        raise ValueError("the reactive reference needs the dict observation (with its history)")
    p = REACTIVE_PARAMS if params is None else {**REACTIVE_PARAMS, **params}
    vector = np.asarray(obs["vector"], dtype=float)
    history = np.asarray(obs["history"], dtype=float)
    single = vector.ndim == 1
    vector, history = np.atleast_2d(vector), np.atleast_2d(history)
    action = np.array(reference_action(vector), dtype=float)
    q = REFERENCE_PARAMS
    offered = offered_immediacy(action[:, 4])  # the rule's own immediacy map, inverted to its estimate
    from_vector = (offered - 0.5) / q["g1"] + q["g0"] + 0.5
    reaction, mean_offered = history[:, _REACTION], history[:, _OFFERED]
    from_reaction = mean_offered - (reaction - 0.5) / p["slope"]
    turns = vector[:, 9] * N_STEPS  # the progress feature is turns / N_STEPS
    weight = np.where(reaction > 0.0, turns / (turns + p["k0"]), 0.0)  # 0: no face seen yet
    preferred = (1.0 - weight) * from_vector + weight * from_reaction
    action[:, 4] = immediacy_gain(np.clip(0.5 + q["g1"] * (preferred - q["g0"] - 0.5), 0.0, 1.0))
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
                    refine_rounds: int) -> tuple[np.ndarray, float]:
    """Random search over the action box (``n_candidates`` actions, the centre and the interview's
    rule among them), then coordinate refinement around the best: steps of a quarter of each
    range, halved each round. Returns (action, its score)."""
    span = ACTION_HIGH - ACTION_LOW
    candidates = [0.5 * (ACTION_LOW + ACTION_HIGH), RULE_ACTION.to_array()]
    candidates += list(ACTION_LOW + rng.random((max(n_candidates - 2, 0), 5)) * span)
    scores = [score(a) for a in candidates]
    best, best_score = np.array(candidates[int(np.argmax(scores))]), float(np.max(scores))
    step = 0.25 * span
    for _ in range(refine_rounds):
        for d in range(5):
            for sign in (-1.0, 1.0):
                trial = best.copy()
                trial[d] = np.clip(trial[d] + sign * step[d], ACTION_LOW[d], ACTION_HIGH[d])
                if not np.array_equal(trial, best) and (s := score(trial)) > best_score:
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
    """One episode per sub-environment of ``env`` (a ``BatchedInterviewEnv``), seeds ``seed + i``:
    the undiscounted return of each. ``policy`` maps a batch of observations to a batch of actions."""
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
