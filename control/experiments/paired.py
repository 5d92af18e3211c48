"""Paired comparisons on held-out patients: every policy meets the same episodes (patients,
preference weights and noise), under each renderer condition asked for (A: a perfect reader of
the patient's frames; B-noise: the perception-error model), beside the baselines a learner has
to beat:

* the best constant action, alone and behind the turn manager, each searched on training
  patients with several search seeds; the better of the two, chosen on other training episodes,
  is the constant every Δ is taken against;
* the refit hand rules (reference, reactive) and a model-based estimator, their parameters
  fitted on training patients (``python -m control.experiments.fit_rules``), behind the turn
  manager; the best of them on the same selection episodes is the rule every learner's Δ vs the
  rule is taken against;
* the privileged reference: the reference rule's timing with the immediacy that suits the
  patient's true response law, behind the turn manager. It is told what no robot can see, but it
  is not an upper bound (its timing is the rule's), so a capture ratio above 1 can happen.

Differences are reported with 95 % intervals clustered by patient (episodes of one patient are
not independent), and the capture ratio (policy − best constant) / (privileged − best constant)
with a patient-cluster bootstrap interval.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from control.interview.batched import BatchedInterviewEnv
from control.interview.reference import (
    batched_returns,
    immediacy_gain,
    model_based_action,
    reactive_reference_action,
    reference_action,
    search_constant,
)
from dialogue.turns import ACTION_HIGH, ACTION_LOW

BOOTSTRAP = 2000  # patient-cluster resamples for the capture ratio's interval
PRIVILEGED = "privileged reference + turn manager"
CONSTANT_ALONE, CONSTANT_MANAGED = "best constant alone", "best constant + turn manager"
RULES = {"reference rule + turn manager": (reference_action, "vector"),
         "reactive rule + turn manager": (reactive_reference_action, "dict"),
         "model-based estimator + turn manager": (model_based_action, "dict")}
SEARCH_SEEDS = 3  # constant searches per kind, each on its own training episodes
SEARCH_ROWS = 4096  # episodes played side by side when scoring constant candidates
MIN_SELECTION_EPISODES = 512  # the choice among searched candidates needs more episodes than one search
CONDITIONS = ("A", "B-noise")


class _VectorView:
    """A dict-observation batched env seen as its 20-D vector observation."""

    def __init__(self, env) -> None:
        self.env, self.num_envs, self.metadata = env, env.num_envs, env.metadata
        self.single_observation_space = env.single_observation_space["vector"]
        self.observation_space = env.observation_space["vector"]
        self.single_action_space, self.action_space = env.single_action_space, env.action_space

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs["vector"], info

    def step(self, actions):
        obs, reward, terminated, truncated, info = self.env.step(actions)
        return obs["vector"], reward, terminated, truncated, info


def paired_returns(policies: dict, episodes: int, seed: int, split: str = "heldout",
                   privileged: bool = True, rule_shares: dict | None = None,
                   condition: str = "A") -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The return of each policy on the same ``episodes`` episodes (one per sub-environment of one
    batched env reset with ``seed``, features perceived under ``condition``), and each episode's
    patient index. A policy is a callable on the vector observation, or a
    ``control.closed_loop.session.Controller`` (its observation kind, behind its turn manager);
    with ``privileged`` the privileged reference is added. ``rule_shares`` (a dict) receives, per
    policy behind a turn manager, the share of its turns each manager rule changed."""
    from control.learners.turn_manager import ManagedEnv, TurnManager

    env = BatchedInterviewEnv(episodes, observation="dict", perception=condition)  # the same draws for every policy
    vector_env = _VectorView(env)
    out, patients = {}, None
    rows = dict(policies)
    if privileged:
        rows[PRIVILEGED] = _Managed(privileged_policy(env), TurnManager())
    for name, policy in rows.items():
        if callable(policy):
            act, manager, uncertainty, kind = policy, None, None, "vector"
        else:
            act, manager, uncertainty, kind = policy.act, policy.manager, policy.uncertainty, policy.observation
        base = env if kind == "dict" else vector_env
        run_env = ManagedEnv(base, manager, uncertainty) if manager is not None else base
        obs, start = run_env.reset(seed=seed, options={"split": split})
        if patients is None:
            patients = np.asarray(start["patient_index"]).copy()
        elif not np.array_equal(patients, start["patient_index"]):
            raise RuntimeError("paired_returns: the episodes differ between policies")
        total, active = np.zeros(episodes), np.ones(episodes, bool)
        fired, turns = {}, 0
        while active.any():  # 25 items, fewer where a crisis handed the interview over
            action = np.asarray(act(obs), float)
            obs, reward, terminated, _, _ = run_env.step(np.tile(action, (episodes, 1)) if action.ndim == 1 else action)
            total += np.where(active, reward, 0.0)
            if manager is not None and manager.enabled:
                for rule, changed in run_env.rules_fired.items():
                    fired[rule] = fired.get(rule, 0) + int(np.count_nonzero(changed & active))
                turns += int(active.sum())
            active &= ~np.asarray(terminated, bool)
        out[name] = total
        if rule_shares is not None and turns:
            rule_shares[name] = {rule: count / turns for rule, count in fired.items()}
    return out, patients


def privileged_policy(env: BatchedInterviewEnv) -> Callable:
    """The reference rule's timing with the immediacy that suits each patient now by the true
    response law (``InterviewCore.best_immediacy``): told what no robot sees, not an upper bound."""

    def act(obs):
        action = np.array(reference_action(obs), dtype=float)
        action[:, 4] = immediacy_gain(env.core.best_immediacy())
        return np.clip(action, ACTION_LOW, ACTION_HIGH).astype(np.float32)

    return act


HEADROOM_PROBING = {"probe": 0.2, "probe_turns": 6, "follow": 0.0}


def _privileged_gains(episodes: int, seed: int, split: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vector, history, the privileged immediacy) at every step of ``episodes`` episodes played by
    the reactive rule probing (±0.2 on the first 6 turns, so the history holds responses to read;
    the fitted rule itself need not probe)."""
    env = BatchedInterviewEnv(episodes, observation="dict")
    obs, _ = env.reset(seed=seed, options={"split": split})
    xs, hs, ys, active = [], [], [], np.ones(episodes, bool)
    while active.any():
        xs.append(obs["vector"][active])
        hs.append(obs["history"][active])
        ys.append(env.core.best_immediacy()[active])
        obs, _, terminated, _, _ = env.step(reactive_reference_action(obs, HEADROOM_PROBING))
        active &= ~np.asarray(terminated, bool)
    return (np.concatenate(xs).astype(float), np.concatenate(hs).astype(float), np.concatenate(ys).astype(float))


def _is_response(name: str) -> bool:
    """A history entry that shows how the patient's gaze followed the robot's immediacy."""
    return name in ("reaction_estimate", "share_change") or name.startswith(("offered_", "share_", "seen_"))


def headroom(episodes: int = 512, seed: int = 0) -> dict:
    """How much of the privileged input the observation carries: R² on held-out patients of a
    least-squares fit (on training patients) of the immediacy that suits the patient, from the
    20-D vector, from it and the history without the gaze-response entries, and from both with
    them. Near 1: a learner could in principle read it; near 0: it cannot."""
    from control.interview.spaces import HISTORY_NAMES

    x_train, h_train, y_train = _privileged_gains(episodes, seed + 20_000, "train")
    x_test, h_test, y_test = _privileged_gains(episodes, seed + 30_000, "heldout")
    no_response = [i for i, name in enumerate(HISTORY_NAMES) if not _is_response(name)]

    def r2(train, test) -> float:
        design_train = np.hstack([np.ones((len(train), 1)), train])
        coef, *_ = np.linalg.lstsq(design_train, y_train, rcond=None)
        residual = y_test - np.hstack([np.ones((len(test), 1)), test]) @ coef
        total = ((y_test - y_test.mean()) ** 2).sum()
        return float(1.0 - (residual ** 2).sum() / total) if total > 0 else 0.0

    return {"r2_privileged_immediacy_from_observation": r2(x_train, x_test),
            "r2_with_history_no_response": r2(np.hstack([x_train, h_train[:, no_response]]),
                                              np.hstack([x_test, h_test[:, no_response]])),
            "r2_with_history": r2(np.hstack([x_train, h_train]), np.hstack([x_test, h_test])),
            "steps_fitted": int(len(y_train)), "steps_scored": int(len(y_test))}


def best_constant(episodes: int = 256, seed: int = 0, candidates: int = 96, refine_rounds: int = 4,
                  managed: bool = False, **env_options) -> np.ndarray:
    """The constant action with the best mean return on TRAINING patients (random search, then
    coordinate refinement), every candidate on the same ``episodes`` episodes; ``managed``: as
    executed behind the turn manager (``control.learners.turn_manager``)."""
    from control.learners.turn_manager import ManagedEnv, TurnManager

    envs: dict[int, object] = {}

    def score_many(actions: np.ndarray) -> np.ndarray:
        # candidates side by side, each on the same episodes (a row's episode depends only on its
        # seed, so this is what scoring them one at a time gives, bit for bit)
        out = []
        per = max(1, SEARCH_ROWS // episodes)
        for start in range(0, len(actions), per):
            chunk = np.asarray(actions[start:start + per], float)
            k = len(chunk)
            if k not in envs:
                env = BatchedInterviewEnv(episodes * k, **env_options)
                envs[k] = ManagedEnv(env, TurnManager(), None) if managed else env
            rows = np.repeat(chunk, episodes, axis=0)
            seeds = [seed + 100 + i for i in range(episodes)] * k
            returns = batched_returns(lambda obs, rows=rows: rows, envs[k], seeds, "train")
            out.extend(float(r.mean()) for r in returns.reshape(k, episodes))  # as one at a time sums them
        return np.asarray(out)

    action, _ = search_constant(lambda a: float(score_many(np.asarray(a)[None])[0]), np.random.default_rng(seed),
                                candidates, refine_rounds, score_many)
    return action


def static_cem(episodes_per_candidate: int = 16, seed: int = 0, generations: int = 30, population: int = 64,
               elite_frac: float = 0.25, managed: bool = True) -> np.ndarray:
    """The paper's static CEM: the cross-entropy method over ONE 5-D action (not a policy),
    population 64, elite 25 %, each candidate scored on ``episodes_per_candidate`` training
    episodes per generation (new episodes every generation), behind the turn manager when
    ``managed``. Starts at the box centre with σ = 0.3 of the span; returns the final mean."""
    from control.learners.turn_manager import ManagedEnv, TurnManager

    rng = np.random.default_rng([seed, 0xCE5])
    n = population * episodes_per_candidate
    env = BatchedInterviewEnv(n)
    if managed:
        env = ManagedEnv(env, TurnManager(), None)
    span = ACTION_HIGH - ACTION_LOW
    mean, std = np.full(5, 0.5), np.full(5, 0.3)
    elite_n = max(1, int(np.ceil(elite_frac * population)))
    for g in range(generations):
        candidates = np.clip(mean + std * rng.standard_normal((population, 5)), 0.0, 1.0)
        actions = np.repeat(ACTION_LOW + candidates * span, episodes_per_candidate, axis=0).astype(np.float32)
        returns = batched_returns(lambda obs, actions=actions: actions, env, seed + 200 + g * n, "train")
        scores = returns.reshape(population, episodes_per_candidate).mean(1)
        elite = candidates[np.argsort(-scores, kind="stable")[:elite_n]]
        mean, std = elite.mean(0), np.sqrt(elite.var(0) + 1e-4 * max(0.0, 1.0 - g / generations))
    return (ACTION_LOW + mean * span).astype(np.float32)


INERT_RANGE = 0.1  # a metric whose mean moves less than this over the whole action box cannot carry a claim


def metric_ranges(episodes: int = 256, seed: int = 0) -> dict:
    """How far each metric's mean (per item, over ``episodes`` held-out episodes) can move with the
    action: its lowest and highest mean over the 32 corners and the centre of the action box
    played as constants, and whether that range is under INERT_RANGE."""
    from itertools import product

    from control.interview.spaces import METRIC_NAMES

    env = BatchedInterviewEnv(episodes)
    corners = [ACTION_LOW + np.array(c) * (ACTION_HIGH - ACTION_LOW) for c in product((0.0, 1.0), repeat=5)]
    means = []
    for action in corners + [0.5 * (ACTION_LOW + ACTION_HIGH)]:
        obs, _ = env.reset(seed=seed, options={"split": "heldout"})
        total, count, active = np.zeros(len(METRIC_NAMES)), 0, np.ones(episodes, bool)
        while active.any():
            obs, _, terminated, _, info = env.step(np.tile(action.astype(np.float32), (episodes, 1)))
            total += info["metrics"][active, :len(METRIC_NAMES)].sum(0)
            count += int(active.sum())
            active &= ~np.asarray(terminated, bool)
        means.append(total / count)
    means = np.array(means)
    return {name: {"low": float(means[:, k].min()), "high": float(means[:, k].max()),
                   "inert": bool(means[:, k].max() - means[:, k].min() < INERT_RANGE)}
            for k, name in enumerate(METRIC_NAMES)}


def rule_effects(groups: dict, episodes: int = 2048, seed: int = 0, progress: Callable[[str], None] | None = None) -> dict:
    """What the turn manager does for trained policies, without retraining: each group (a learner:
    a list of ``Controller``s, one per seed) played on the same held-out episodes as trained
    (behind its turn manager), with the manager's uncertain-backchannel rule off (no uncertainty
    passed), and with no turn manager. Per group, the paired differences full − variant over all
    its seeds' episodes, 95 % intervals clustered by patient, and the rule's firing share."""
    from control.closed_loop.session import Controller
    from control.learners.turn_manager import TurnManager

    rows, members = {}, {}
    for label, controllers in groups.items():
        for k, c in enumerate(controllers):
            enabled = c.manager is not None and getattr(c.manager, "enabled", False)
            if not enabled:
                continue
            rows[(label, k, "full")] = c
            rows[(label, k, "no_ub")] = Controller(c.act, None, c.observation, TurnManager(), c.name)
            rows[(label, k, "no_tm")] = Controller(c.act, None, c.observation, None, c.name)
            members.setdefault(label, []).append(k)
    if not rows:
        return {}
    if progress:
        progress(f"turn-manager effects: {len(rows)} plays of {episodes} held-out episodes")
    names = {key: f"{key[0]}|{key[1]}|{key[2]}" for key in rows}
    shares: dict = {}
    returns, patients = paired_returns({names[k]: v for k, v in rows.items()}, episodes, seed + 10_000, privileged=False,
                                       rule_shares=shares)
    out = {}
    for label, seeds in members.items():
        full = np.concatenate([returns[names[(label, k, "full")]] for k in seeds])
        clusters = np.tile(patients, len(seeds))
        entry = {"seeds": len(seeds)}
        for variant, key in (("no_ub", "minus_without_uncertain_backchannels"), ("no_tm", "minus_without_turn_manager")):
            other = np.concatenate([returns[names[(label, k, variant)]] for k in seeds])
            entry[key] = clustered_difference(full, other, clusters)
        entry["uncertain_backchannel_share"] = float(np.mean(
            [shares.get(names[(label, k, "full")], {}).get("backchannel", 0.0) for k in seeds]))
        out[label] = entry
    return out


def rule_effects_markdown(effects: dict, episodes: int) -> str:
    lines = [f"The turn manager on the trained policies (no retraining; {episodes} held-out episodes, the same for "
             "every play; Δ = as trained − the variant, pooled over seeds, 95 % interval clustered by patient).", "",
             "| learner | seeds | UB share | Δ vs no uncertain backchannels | 95 % interval | Δ vs no turn manager "
             "| 95 % interval |", "|---|---|---|---|---|---|---|"]
    for label, e in effects.items():
        ub, tm = e["minus_without_uncertain_backchannels"], e["minus_without_turn_manager"]
        lines.append(f"| {label} | {e['seeds']} | {100 * e['uncertain_backchannel_share']:.1f} % | {ub['mean']:+.3f} | "
                     f"[{ub['ci95'][0]:+.3f}, {ub['ci95'][1]:+.3f}] | {tm['mean']:+.3f} | "
                     f"[{tm['ci95'][0]:+.3f}, {tm['ci95'][1]:+.3f}] |")
    return "\n".join(lines) + "\n"


def clustered_difference(a: np.ndarray, b: np.ndarray, clusters: np.ndarray) -> dict:
    """Mean of a - b, its standard error clustered by ``clusters`` (CR1), and the 95 % and 90 %
    intervals (Student t with G - 1 degrees of freedom, G clusters)."""
    from scipy.stats import t as student

    a, b, clusters = np.asarray(a, float), np.asarray(b, float), np.asarray(clusters)
    if not (a.shape == b.shape == clusters.shape) or a.ndim != 1 or a.size < 2:
        raise ValueError("clustered_difference: a, b and clusters must be equal-length, with >= 2 episodes")
    d = a - b
    mean = float(d.mean())
    groups = np.unique(clusters)
    g = groups.size
    if g < 2:
        raise ValueError("clustered_difference: needs episodes from >= 2 patients")
    sums = np.array([(d[clusters == c] - mean).sum() for c in groups])
    se = float(np.sqrt(g / (g - 1) * (sums ** 2).sum()) / d.size)
    half = float(student.ppf(0.975, g - 1)) * se
    half90 = float(student.ppf(0.95, g - 1)) * se
    return {"mean": mean, "se_clustered": se, "ci95": [mean - half, mean + half],
            "ci90": [mean - half90, mean + half90], "patients": int(g),
            "episodes": int(d.size), "se_unclustered": float(d.std(ddof=1) / np.sqrt(d.size))}


def capture_ratio(policy: np.ndarray, constant: np.ndarray, privileged: np.ndarray, clusters: np.ndarray,
                  rng: np.random.Generator) -> dict:
    """(policy - constant) / (privileged - constant) on means, with a patient-cluster bootstrap 95 %
    interval; None where the privileged reference does not beat the constant."""
    clusters = np.asarray(clusters)
    groups = np.unique(clusters)
    members = [np.flatnonzero(clusters == c) for c in groups]

    def ratio(index):
        gap = privileged[index].mean() - constant[index].mean()
        return None if gap <= 0 else float((policy[index].mean() - constant[index].mean()) / gap)

    point = ratio(np.arange(policy.size))
    if point is None:
        return {"ratio": None, "ci95": None}
    draws = []
    for _ in range(BOOTSTRAP):
        pick = rng.integers(groups.size, size=groups.size)
        value = ratio(np.concatenate([members[k] for k in pick]))
        if value is not None:
            draws.append(value)
    lo, hi = np.percentile(draws, [2.5, 97.5])
    return {"ratio": point, "ci95": [float(lo), float(hi)]}


def _selection_returns(rows: dict, episodes: int, seed: int) -> dict[str, float]:
    """Mean return of each row on training episodes no search used (the choice among searched
    candidates is made there, so it is not the search's own luck)."""
    returns, _ = paired_returns(rows, episodes, seed, split="train", privileged=False)
    return {name: float(values.mean()) for name, values in returns.items()}


def selection_size(constant_episodes: int, selection_episodes: int | None = None) -> int:
    """Training episodes the searched candidates are chosen among on: four times a search's, at
    least ``MIN_SELECTION_EPISODES``, unless given."""
    if selection_episodes is not None:
        if int(selection_episodes) < 1:
            raise ValueError(f"selection_episodes must be at least 1, got {selection_episodes}")
        return int(selection_episodes)
    return max(int(constant_episodes) * 4, MIN_SELECTION_EPISODES)


def baselines(seed: int = 0, constant_episodes: int = 256, search_seeds: int = SEARCH_SEEDS,
              say: Callable[[str], None] = lambda message: None, selection_episodes: int | None = None) -> dict:
    """The searched baselines of ``compare``: the best constant alone and behind the turn manager
    (``search_seeds`` searches each, the best of each kind and then the better kind chosen on
    ``selection_size`` separate training episodes), the static 5-D CEM, the refit rules and the
    best of them."""
    from control.learners.turn_manager import TurnManager

    n_select = selection_size(constant_episodes, selection_episodes)

    say(f"searching the best constant ({search_seeds} search seeds, alone and behind the turn manager, "
        f"{constant_episodes} training episodes each)")
    candidates = {}
    for k in range(search_seeds):
        alone = best_constant(constant_episodes, seed + 1000 * k)
        managed = best_constant(constant_episodes, seed + 1000 * k, managed=True)
        candidates[f"alone, search seed {k}"] = (alone, False)
        candidates[f"managed, search seed {k}"] = (managed, True)
    rows = {name: _Managed(lambda obs, a=a: a, TurnManager()) if managed else (lambda obs, a=a: a)
            for name, (a, managed) in candidates.items()}
    for name, (act, kind) in RULES.items():
        rows[name] = _Managed(act, TurnManager(), kind)
    selection = _selection_returns(rows, n_select, seed + 5_000)
    say("choosing among them on separate training episodes: " + ", ".join(f"{n} {v:.3f}" for n, v in selection.items()))
    pick = {kind: max((n for n in candidates if n.startswith(kind)), key=selection.get) for kind in ("alone", "managed")}
    constant_name = CONSTANT_ALONE if selection[pick["alone"]] >= selection[pick["managed"]] else CONSTANT_MANAGED
    rule_name = max(RULES, key=selection.get)
    say("running the static 5-D CEM on training patients")
    cem_action = static_cem(max(constant_episodes // 16, 1), seed)
    return {"constant_alone": candidates[pick["alone"]][0], "constant_managed": candidates[pick["managed"]][0],
            "constant": constant_name, "rule": rule_name, "static_cem": cem_action,
            "selection": {"episodes": n_select, "seed": seed + 5_000, "split": "train",
                          "returns": {n: round(v, 4) for n, v in selection.items()},
                          "candidates": {n: [round(float(x), 4) for x in a] for n, (a, _) in candidates.items()}}}


def _entry(values: np.ndarray, returns: dict, patients: np.ndarray, base: dict, rng, k: int = 1) -> dict:
    """One row's Δ vs the best constant and vs the best rule, and its capture ratio (``k`` plays of
    the same episodes pooled, clustered by patient)."""
    clusters = np.tile(patients, k)
    constant, rule = np.tile(returns[base["constant"]], k), np.tile(returns[base["rule"]], k)
    entry = {"mean_return": float(values.mean()),
             "difference_from_best_constant": clustered_difference(values, constant, clusters),
             "difference_from_best_rule": clustered_difference(values, rule, clusters),
             "capture_ratio": capture_ratio(values, constant, np.tile(returns[PRIVILEGED], k), clusters, rng)}
    entry["beats_constant"] = bool(entry["difference_from_best_constant"]["ci95"][0] > 0.0)
    entry["beats_rule"] = bool(entry["difference_from_best_rule"]["ci95"][0] > 0.0)
    return entry


def compare(policies: dict, episodes: int = 2048, seed: int = 0, constant_episodes: int = 256,
            progress: Callable[[str], None] | None = None, groups: dict[str, list[str]] | None = None,
            conditions=("A",), search_seeds: int = SEARCH_SEEDS, selection_episodes: int | None = None) -> dict:
    """The paired tables: every policy beside the baselines (module docstring) on the same
    ``episodes`` held-out episodes, under each renderer condition of ``conditions``. ``groups``
    ({label: [policy names]}, e.g. a learner's seeds) adds a pooled row per group: its policies'
    episodes together, intervals still clustered by patient, with ``beats_constant`` and
    ``beats_rule`` (the pooled 95 % interval above 0)."""
    from control.interview.batched import TRAINABLE_PERCEPTION, check_perception
    from control.learners.turn_manager import TurnManager

    if not conditions:
        raise ValueError(f"compare: give at least one condition ({', '.join(TRAINABLE_PERCEPTION)})")
    for condition in conditions:
        check_perception(condition)  # the rendered B and B' are the renderer swap's
    say = progress or (lambda message: None)
    base = baselines(seed, constant_episodes, search_seeds, say, selection_episodes)
    rows = {CONSTANT_ALONE: lambda obs: base["constant_alone"],
            CONSTANT_MANAGED: _Managed(lambda obs: base["constant_managed"], TurnManager()),
            "static CEM (5-D) + turn manager": _Managed(lambda obs: base["static_cem"], TurnManager()),
            **{name: _Managed(act, TurnManager(), kind) for name, (act, kind) in RULES.items()}, **policies}
    rng = np.random.default_rng([seed, 0xCA97])
    tables = {}
    for condition in conditions:
        say(f"condition {condition}: playing {len(rows) + 1} policies on the same {episodes} held-out episodes")
        shares: dict = {}
        returns, patients = paired_returns(rows, episodes, seed + 10_000, rule_shares=shares, condition=condition)
        table = {}
        for name, values in returns.items():
            entry = _entry(values, returns, patients, base, rng)
            if name in shares:
                entry["turn_manager_rule_shares"] = shares[name]
            table[name] = entry
        pooled = {}
        for label, names in (groups or {}).items():
            names = [n for n in names if n in returns]
            if names:
                values = np.concatenate([returns[n] for n in names])
                pooled[label] = {"policies": names, **_entry(values, returns, patients, base, rng, len(names))}
                shares_of = [table[n].get("turn_manager_rule_shares", {}).get("backchannel") for n in names]
                if all(v is not None for v in shares_of):
                    pooled[label]["uncertain_backchannel_share"] = float(np.mean(shares_of))
        tables[condition] = {"policies": table, "pooled": pooled, "patients": int(np.unique(patients).size)}
    say("measuring how much of the privileged input the observation carries")
    room = headroom(min(episodes, 512), seed)
    say("measuring how far each metric can move with the action")
    ranges = metric_ranges(min(episodes, 256), seed + 40_000)
    first = tables[conditions[0]]
    return {"metric_ranges": ranges, "best_constant": base["constant"], "best_rule": base["rule"],
            "best_constant_action": [round(float(v), 4) for v in base["constant_alone"]],
            "best_managed_constant_action": [round(float(v), 4) for v in base["constant_managed"]],
            "static_cem_action": [round(float(v), 4) for v in base["static_cem"]], "selection": base["selection"],
            "search_seeds": search_seeds, "episodes": episodes, "patients": first["patients"], "split": "heldout",
            "seed": seed, "headroom": room, "conditions": tables}


class _Managed:
    """A policy behind a turn manager (what ``paired_returns`` plays), on the vector observation
    unless told "dict"."""

    def __init__(self, act: Callable, manager, observation: str = "vector") -> None:
        self.act, self.manager, self.uncertainty, self.observation = act, manager, None, observation


def _cells(entry: dict, key: str, digits: str = "+.3f") -> tuple[str, str]:
    diff = entry.get(key)
    if diff is None:
        return "–", "–"
    return f"{diff['mean']:{digits}}", f"[{diff['ci95'][0]:{digits}}, {diff['ci95'][1]:{digits}}]"


def _share(entry: dict) -> str:
    shares = entry.get("turn_manager_rule_shares")
    ub = entry.get("uncertain_backchannel_share", None if shares is None else shares.get("backchannel", 0.0))
    return "–" if ub is None else f"{100 * ub:.1f} %"


def _capture(entry: dict) -> str:
    cap = entry.get("capture_ratio")
    return "–" if not cap or cap["ratio"] is None else f"{cap['ratio']:.2f} [{cap['ci95'][0]:.2f}, {cap['ci95'][1]:.2f}]"


def _yes(flag: bool) -> str:
    return "**yes**" if flag else "no"


def markdown(result: dict) -> str:
    lines = [f"Paired comparison on {result['episodes']} held-out episodes ({result['patients']} patients), every "
             "policy on the same episodes in each condition. Best constant alone "
             f"{result['best_constant_action']}, behind the turn manager {result['best_managed_constant_action']} "
             f"({result['search_seeds']} searches each on training patients, the best of each and then the better "
             f"kind chosen on {result['selection']['episodes']} other training episodes: **{result['best_constant']}**); "
             f"the best refit hand rule on the same selection episodes: **{result['best_rule']}**. "
             "Δ const, Δ rule: paired difference of mean return from that constant and that rule, 95 % interval "
             "clustered by patient. Capture: (policy − best constant) / (privileged − best constant), "
             "patient-bootstrap interval; the privileged reference is told the patient's true response law but "
             "keeps the rule's timing, so it is no upper bound. UB: share of turns the turn manager's "
             "uncertain-backchannel rule changed.", ""]
    for condition, table in result["conditions"].items():
        lines += [f"### Condition {condition}", "",
                  "| policy | mean return | Δ const | 95 % interval | Δ rule | 95 % interval | capture | UB |",
                  "|---|---|---|---|---|---|---|---|"]
        for name, entry in table["policies"].items():
            d, ci = _cells(entry, "difference_from_best_constant")
            r, cr = _cells(entry, "difference_from_best_rule")
            lines.append(f"| {name} | {entry['mean_return']:.3f} | {d} | {ci} | {r} | {cr} | {_capture(entry)} | "
                         f"{_share(entry)} |")
        if table["pooled"]:
            lines += ["", f"Pooled over each learner's seeds (condition {condition}; every seed's episodes together, "
                      "intervals clustered by patient):", "",
                      "| learner | policies | mean return | Δ const | 95 % interval | beats constant | Δ rule | "
                      "95 % interval | beats rule | capture | UB |", "|---|---|---|---|---|---|---|---|---|---|---|"]
            for label, entry in table["pooled"].items():
                d, ci = _cells(entry, "difference_from_best_constant")
                r, cr = _cells(entry, "difference_from_best_rule")
                lines.append(f"| {label} | {len(entry['policies'])} | {entry['mean_return']:.3f} | {d} | {ci} | "
                             f"{_yes(entry['beats_constant'])} | {r} | {cr} | {_yes(entry['beats_rule'])} | "
                             f"{_capture(entry)} | {_share(entry)} |")
        lines.append("")
    room = result.get("headroom")
    if room:
        lines += [f"Headroom: a linear read-out (fitted on training patients) explains, on held-out patients, R² = "
                  f"{room['r2_privileged_immediacy_from_observation']:.2f} of the privileged immediacy from the 20-D "
                  f"vector, {room['r2_with_history_no_response']:.2f} with the history without its gaze-response "
                  f"entries, and {room['r2_with_history']:.2f} with them (observations of interviews whose "
                  "immediacy was varied on the first 6 turns)."]
    ranges = result.get("metric_ranges")
    if ranges:
        inert = [name for name, r in ranges.items() if r["inert"]]
        lines += ["", "How far each metric's mean per item moves over the action box (the 32 corners and the centre "
                  "played as constants, held-out episodes): "
                  + "; ".join(f"{name} {r['low']:.2f}–{r['high']:.2f}" for name, r in ranges.items()) + ". "
                  + (f"Inert (range under {INERT_RANGE}): {', '.join(inert)}; no claim rests on them."
                     if inert else "None is inert.")]
    return "\n".join(lines) + "\n"


def _csv_values(entry: dict) -> list:
    const = entry.get("difference_from_best_constant") or {}
    rule = entry.get("difference_from_best_rule") or {}
    ub = entry.get("uncertain_backchannel_share", (entry.get("turn_manager_rule_shares") or {}).get("backchannel"))
    return [const.get("mean"), *(const.get("ci95") or (None, None)), const.get("se_clustered"),
            rule.get("mean"), *(rule.get("ci95") or (None, None)), (entry.get("capture_ratio") or {}).get("ratio"), ub]


def write(result: dict, out: Path) -> None:
    """paired.json, paired.md, paired.csv, paired.tex and paired.png into ``out`` (each written to a
    temporary file, then renamed)."""
    from twin.atomic import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "paired.json", json.dumps(result, indent=1, allow_nan=False) + "\n")
    atomic_write_text(out / "paired.md", markdown(result))
    csv = ["condition,policy,pooled,mean_return,difference_constant,ci_low_constant,ci_high_constant,"
           "se_clustered_constant,difference_rule,ci_low_rule,ci_high_rule,capture_ratio,uncertain_backchannel_share,"
           "beats_constant,beats_rule"]
    for condition, table in result["conditions"].items():
        for pooled, rows in ((False, table["policies"]), (True, table["pooled"])):
            for name, entry in rows.items():
                flags = [str(entry["beats_constant"]).lower(), str(entry["beats_rule"]).lower()]
                csv.append(",".join([condition, f'"{name}"', str(pooled).lower(), f"{entry['mean_return']:.6f}"]
                                    + [f"{v:.6f}" if v is not None else "" for v in _csv_values(entry)] + flags))
    atomic_write_text(out / "paired.csv", "\n".join(csv) + "\n")
    atomic_write_text(out / "paired.tex", latex(result))
    _figure(result, out / "paired.png")


def latex(result: dict) -> str:
    rows = [r"\begin{tabular}{llrrrrr}", r"\hline",
            r"condition & policy & return & $\Delta$ vs constant & 95\% CI & $\Delta$ vs rule & 95\% CI \\",
            r"\hline"]
    for condition, table in result["conditions"].items():
        entries = list(table["policies"].items()) + [(f"{n} (pooled)", e) for n, e in table["pooled"].items()]
        for name, entry in entries:
            d, ci = _cells(entry, "difference_from_best_constant")
            r, cr = _cells(entry, "difference_from_best_rule")
            label = name.replace("_", "\\_").replace("%", r"\%")
            rows.append(f"{condition} & {label} & {entry['mean_return']:.3f} & {d} & {ci} & {r} & {cr} \\\\")
    rows += [r"\hline", r"\end{tabular}"]
    return "\n".join(rows) + "\n"


def _figure(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = "difference_from_best_constant"
    conditions = list(result["conditions"])
    first = result["conditions"][conditions[0]]
    names = list(first["policies"]) + [f"{n} (pooled)" for n in first["pooled"]]
    fig, axes = plt.subplots(1, len(conditions), figsize=(4.2 * len(conditions) + 2.6, 0.32 * len(names) + 1.6),
                             sharey=True, squeeze=False)
    y = np.arange(len(names))[::-1]
    for ax, condition in zip(axes[0], conditions):
        table = result["conditions"][condition]
        entries = {**table["policies"], **{f"{n} (pooled)": e for n, e in table["pooled"].items()}}
        for yi, name in zip(y, names):
            e = entries.get(name)
            if e is None:
                continue
            m, c = e[key]["mean"], e[key]["ci95"]
            colour = "tab:red" if name.endswith("(pooled)") else "tab:grey" if name in RULES or "constant" in name \
                or "CEM (5-D)" in name or name == PRIVILEGED else "tab:blue"
            ax.errorbar([m], [yi], xerr=[[m - c[0]], [c[1] - m]], fmt="o", capsize=3, color=colour)
        ax.axvline(0.0, color="grey", lw=1)
        ax.set_title(f"condition {condition}", fontsize=9)
        ax.set_xlabel("return minus the best constant's\n(95 % interval, clustered by patient)", fontsize=8)
    axes[0][0].set_yticks(y, names, fontsize=7)
    fig.suptitle(f"{result['episodes']} held-out episodes, {result['patients']} patients", fontsize=9)
    fig.tight_layout()
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)
