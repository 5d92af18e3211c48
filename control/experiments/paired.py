"""Paired comparisons on held-out patients: every policy meets the same episodes (patients,
preference weights and noise), beside the best constant action (searched on training patients),
the reference policy and an oracle that is told each patient's true preferred immediacy.

Differences are reported with 95 % intervals clustered by patient (episodes of one patient are
not independent), and the capture ratio (policy - best constant) / (oracle - best constant)
with a patient-cluster bootstrap interval.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from control.interview.batched import BatchedInterviewEnv
from control.interview.reference import (
    REFERENCE_PARAMS,
    batched_returns,
    immediacy_gain,
    reactive_reference_action,
    reference_action,
    search_constant,
)
from dialogue.turns import ACTION_HIGH, ACTION_LOW

BOOTSTRAP = 2000  # patient-cluster resamples for the capture ratio's interval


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
                   oracle: bool = True, rule_shares: dict | None = None) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The return of each policy on the same ``episodes`` episodes (one per sub-environment of one
    batched env reset with ``seed``), and each episode's patient index. A policy is a callable on
    the vector observation, or a ``control.closed_loop.session.Controller`` (its observation kind,
    behind its turn manager); with ``oracle`` an "oracle" row is added. ``rule_shares`` (a dict)
    receives, per policy behind a turn manager, the share of its turns each manager rule changed."""
    from control.learners.turn_manager import ManagedEnv

    env = BatchedInterviewEnv(episodes, observation="dict")  # one env: the same draws for every policy
    vector_env = _VectorView(env)
    out, patients = {}, None
    rows = dict(policies)
    if oracle:
        rows["oracle"] = oracle_policy(env)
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


def oracle_policy(env: BatchedInterviewEnv) -> Callable:
    """The reference rule told each patient's true preferred immediacy (it estimates it otherwise):
    an upper bound on what reading that one latent trait is worth."""
    p = REFERENCE_PARAMS

    def act(obs):
        action = np.array(reference_action(obs), dtype=float)
        preferred = env.core.P["preferred"]
        offered = 0.5 + p["g1"] * (preferred - p["g0"] - 0.5)
        action[:, 4] = immediacy_gain(offered)
        return np.clip(action, ACTION_LOW, ACTION_HIGH).astype(np.float32)

    return act


def _oracle_gains(episodes: int, seed: int, split: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vector, history, the oracle's immediacy gain) at every step of ``episodes`` episodes played
    by the reference policy (which does not know the trait; the oracle's own actions would leak
    it into the history's last action)."""
    env = BatchedInterviewEnv(episodes, observation="dict")
    oracle = oracle_policy(env)
    obs, _ = env.reset(seed=seed, options={"split": split})
    xs, hs, ys, active = [], [], [], np.ones(episodes, bool)
    while active.any():
        xs.append(obs["vector"][active])
        hs.append(obs["history"][active])
        ys.append(oracle(obs)[active, 4])
        obs, _, terminated, _, _ = env.step(reference_action(obs))
        active &= ~np.asarray(terminated, bool)
    return (np.concatenate(xs).astype(float), np.concatenate(hs).astype(float), np.concatenate(ys).astype(float))


def headroom(episodes: int = 512, seed: int = 0) -> dict:
    """How much of the oracle's one privileged input the observation carries: R² on held-out
    patients of a least-squares fit (on training patients) of the oracle's immediacy gain from
    the 20-D vector, from the vector and the dict observation's history without the patient's
    reaction to the robot's immediacy, and from both with it. Near 1: a learner could in
    principle read it; near 0: it cannot."""
    from control.interview.spaces import HISTORY_NAMES

    x_train, h_train, y_train = _oracle_gains(episodes, seed + 20_000, "train")
    x_test, h_test, y_test = _oracle_gains(episodes, seed + 30_000, "heldout")
    no_reaction = [i for i, name in enumerate(HISTORY_NAMES) if "reaction" not in name]

    def r2(train, test) -> float:
        design_train = np.hstack([np.ones((len(train), 1)), train])
        coef, *_ = np.linalg.lstsq(design_train, y_train, rcond=None)
        residual = y_test - np.hstack([np.ones((len(test), 1)), test]) @ coef
        total = ((y_test - y_test.mean()) ** 2).sum()
        return float(1.0 - (residual ** 2).sum() / total) if total > 0 else 0.0

    return {"r2_oracle_gain_from_observation": r2(x_train, x_test),
            "r2_with_history_no_reaction": r2(np.hstack([x_train, h_train[:, no_reaction]]),
                                              np.hstack([x_test, h_test[:, no_reaction]])),
            "r2_with_history": r2(np.hstack([x_train, h_train]), np.hstack([x_test, h_test])),
            "steps_fitted": int(len(y_train)), "steps_scored": int(len(y_test))}


def best_constant(episodes: int = 256, seed: int = 0, candidates: int = 96, refine_rounds: int = 4,
                  managed: bool = False, **env_options) -> np.ndarray:
    """The constant action with the best mean return on TRAINING patients (random search, then
    coordinate refinement), every candidate on the same ``episodes`` episodes; ``managed``: as
    executed behind the turn manager (``control.learners.turn_manager``)."""
    from control.learners.turn_manager import ManagedEnv, TurnManager

    env = BatchedInterviewEnv(episodes, **env_options)
    if managed:
        env = ManagedEnv(env, TurnManager(), None)

    def score(a: np.ndarray) -> float:
        return float(batched_returns(lambda obs: np.tile(a, (episodes, 1)), env, seed + 100, "train").mean())

    action, _ = search_constant(score, np.random.default_rng(seed), candidates, refine_rounds)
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
    returns, patients = paired_returns({names[k]: v for k, v in rows.items()}, episodes, seed + 10_000, oracle=False,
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
    """Mean of a - b, its standard error clustered by ``clusters`` (CR1), and the 95 % interval
    (Student t with G - 1 degrees of freedom, G clusters)."""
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
    return {"mean": mean, "se_clustered": se, "ci95": [mean - half, mean + half], "patients": int(g),
            "episodes": int(d.size), "se_unclustered": float(d.std(ddof=1) / np.sqrt(d.size))}


def capture_ratio(policy: np.ndarray, constant: np.ndarray, oracle: np.ndarray, clusters: np.ndarray,
                  rng: np.random.Generator) -> dict:
    """(policy - constant) / (oracle - constant) on means, with a patient-cluster bootstrap 95 %
    interval; None where the oracle does not beat the constant."""
    clusters = np.asarray(clusters)
    groups = np.unique(clusters)
    members = [np.flatnonzero(clusters == c) for c in groups]

    def ratio(index):
        gap = oracle[index].mean() - constant[index].mean()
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


# The hand-written rule a learner anchored on "reference" starts from (on the dict layout): it
# also reads the patient's reaction to the robot's immediacy (control.interview.reference).
REFERENCE_MANAGED = "reactive reference + turn manager"


def compare(policies: dict, episodes: int = 2048, seed: int = 0, constant_episodes: int = 256,
            progress: Callable[[str], None] | None = None, groups: dict[str, list[str]] | None = None) -> dict:
    """The paired table: every policy, the best constant alone and behind the turn manager, the
    paper's static 5-D CEM, the reference and the oracle, on the same ``episodes`` held-out
    episodes. Differences and capture ratios are taken against the best constant behind the turn
    manager (the learners act behind it too) and, beside it, against the best constant alone.
    ``groups`` ({label: [policy names]}, e.g. a learner's seeds) adds a pooled row per group: its
    policies' episodes together, intervals still clustered by patient."""
    from control.learners.turn_manager import TurnManager

    say = progress or (lambda message: None)
    say(f"searching the best constant on {constant_episodes} training episodes, alone and behind the turn manager")
    action = best_constant(constant_episodes, seed)
    managed_action = best_constant(constant_episodes, seed, managed=True)
    say("running the static 5-D CEM on training patients")
    cem_action = static_cem(max(constant_episodes // 16, 1), seed)
    rows = {"best constant": lambda obs: action,
            "best constant + turn manager": _Managed(lambda obs: managed_action, TurnManager()),
            "static CEM (5-D) + turn manager": _Managed(lambda obs: cem_action, TurnManager()),
            "reference": reference_action,
            REFERENCE_MANAGED: _Managed(reactive_reference_action, TurnManager(), "dict"), **policies}
    say(f"playing {len(rows) + 1} policies on the same {episodes} held-out episodes")
    shares: dict = {}
    returns, patients = paired_returns(rows, episodes, seed + 10_000, rule_shares=shares)
    base, managed = returns["best constant"], returns["best constant + turn manager"]
    reference = returns[REFERENCE_MANAGED]
    rng = np.random.default_rng([seed, 0xCA97])
    table = {}
    for name, values in returns.items():
        entry = {"mean_return": float(values.mean())}
        if name != "best constant":
            entry["difference_from_best_constant"] = clustered_difference(values, base, patients)
        if name != "best constant + turn manager":
            entry["difference_from_managed_constant"] = clustered_difference(values, managed, patients)
            if name != "oracle":
                entry["capture_ratio"] = capture_ratio(values, managed, returns["oracle"], patients, rng)
        if name in policies:  # what learning adds to the hand-written rule, both behind the manager
            entry["difference_from_managed_reference"] = clustered_difference(values, reference, patients)
        if name in shares:
            entry["turn_manager_rule_shares"] = shares[name]
        table[name] = entry
    pooled = {}
    for label, names in (groups or {}).items():
        names = [n for n in names if n in returns]
        if not names:
            continue
        k = len(names)
        values, clusters = np.concatenate([returns[n] for n in names]), np.tile(patients, k)
        pooled[label] = {"policies": names, "mean_return": float(values.mean()),
                         "difference_from_managed_constant": clustered_difference(values, np.tile(managed, k), clusters),
                         "difference_from_best_constant": clustered_difference(values, np.tile(base, k), clusters),
                         "difference_from_managed_reference": clustered_difference(values, np.tile(reference, k),
                                                                                   clusters),
                         "capture_ratio": capture_ratio(values, np.tile(managed, k), np.tile(returns["oracle"], k),
                                                        clusters, rng)}
        shares_of = [table[n].get("turn_manager_rule_shares", {}).get("backchannel") for n in names]
        if all(v is not None for v in shares_of):
            pooled[label]["uncertain_backchannel_share"] = float(np.mean(shares_of))
    say("measuring how much of the oracle's input the observation carries")
    room = headroom(min(episodes, 512), seed)
    room["oracle_gap"] = table["oracle"]["difference_from_managed_constant"]["mean"]
    say("measuring how far each metric can move with the action")
    ranges = metric_ranges(min(episodes, 256), seed + 40_000)
    return {"metric_ranges": ranges, "best_constant_action": [round(float(v), 4) for v in action],
            "best_managed_constant_action": [round(float(v), 4) for v in managed_action],
            "static_cem_action": [round(float(v), 4) for v in cem_action], "episodes": episodes,
            "patients": int(np.unique(patients).size), "split": "heldout", "seed": seed, "headroom": room,
            "policies": table, "pooled": pooled}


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


def _joined(entry: dict, key: str = "difference_from_managed_reference") -> str:
    d, ci = _cells(entry, key)
    return d if d == "–" else f"{d} {ci}"


def _share(entry: dict) -> str:
    shares = entry.get("turn_manager_rule_shares")
    return "–" if shares is None else f"{100 * shares.get('backchannel', 0.0):.1f} %"


def markdown(result: dict) -> str:
    lines = [f"Paired comparison on {result['episodes']} held-out episodes ({result['patients']} patients), every "
             f"policy on the same episodes. Best constant {result['best_constant_action']}, behind the turn manager "
             f"{result['best_managed_constant_action']}, static 5-D CEM {result['static_cem_action']} (all three "
             "searched on training patients). Δ: paired difference of mean return, 95 % interval clustered by "
             "patient. Capture: (policy − managed constant) / (oracle − managed constant), patient-bootstrap "
             "interval. UB: share of turns on which the turn manager's uncertain-backchannel rule changed the "
             "action. Δ ref: a policy's paired difference from the reactive reference (the hand-written rule "
             "that also reads the patient's reaction to the robot's immediacy) behind the same turn manager: what "
             "learning adds to the rule a learner anchored on it starts from.", "",
             "| policy | mean return | Δ vs best constant + turn manager | 95 % interval | Δ vs best constant alone "
             "| 95 % interval | capture ratio | UB | Δ ref [95 %] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, entry in result["policies"].items():
        cap = entry.get("capture_ratio")
        c = "–" if not cap or cap["ratio"] is None else f"{cap['ratio']:.2f} [{cap['ci95'][0]:.2f}, {cap['ci95'][1]:.2f}]"
        dm, cim = _cells(entry, "difference_from_managed_constant")
        d, ci = _cells(entry, "difference_from_best_constant")
        lines.append(f"| {name} | {entry['mean_return']:.3f} | {dm} | {cim} | {d} | {ci} | {c} | {_share(entry)} "
                     f"| {_joined(entry)} |")
    pooled = result.get("pooled")
    if pooled:
        lines += ["", "Pooled over each learner's seeds (every seed's episodes together, intervals clustered by "
                  "patient):", "",
                  "| learner | policies | mean return | Δ vs best constant + turn manager | 95 % interval | "
                  "Δ vs best constant alone | 95 % interval | capture ratio | UB | Δ ref [95 %] |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for label, entry in pooled.items():
            cap = entry["capture_ratio"]
            c = "–" if cap["ratio"] is None else f"{cap['ratio']:.2f} [{cap['ci95'][0]:.2f}, {cap['ci95'][1]:.2f}]"
            dm, cim = _cells(entry, "difference_from_managed_constant")
            d, ci = _cells(entry, "difference_from_best_constant")
            ub = entry.get("uncertain_backchannel_share")
            lines.append(f"| {label} | {len(entry['policies'])} | {entry['mean_return']:.3f} | {dm} | {cim} | {d} | {ci} "
                         f"| {c} | {'–' if ub is None else f'{100 * ub:.1f} %'} | {_joined(entry)} |")
    room = result.get("headroom")
    if room:
        lines += ["", f"Headroom: the oracle beats the best constant behind the turn manager by {room['oracle_gap']:+.3f}. "
                  f"A linear read-out (fitted on training patients) explains, on held-out patients, R² = "
                  f"{room['r2_oracle_gain_from_observation']:.2f} of the oracle's immediacy gain from the 20-D "
                  f"vector, {room['r2_with_history_no_reaction']:.2f} with the dict observation's history "
                  f"without the patient's reaction to the robot's immediacy, and {room['r2_with_history']:.2f} "
                  "with it (observations of reference-policy interviews)."]
    ranges = result.get("metric_ranges")
    if ranges:
        inert = [name for name, r in ranges.items() if r["inert"]]
        lines += ["", "How far each metric's mean per item moves over the action box (the 32 corners and the centre "
                  "played as constants, held-out episodes): "
                  + "; ".join(f"{name} {r['low']:.2f}–{r['high']:.2f}" for name, r in ranges.items()) + ". "
                  + (f"Inert (range under {INERT_RANGE}): {', '.join(inert)}; no claim rests on them."
                     if inert else "None is inert.")]
    return "\n".join(lines) + "\n"


def write(result: dict, out: Path) -> None:
    """paired.json, paired.md, paired.csv, paired.tex and paired.png into ``out`` (each written to a
    temporary file, then renamed)."""
    from twin.atomic import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "paired.json", json.dumps(result, indent=1, allow_nan=False) + "\n")
    atomic_write_text(out / "paired.md", markdown(result))
    csv = ["policy,mean_return,difference_managed,ci_low_managed,ci_high_managed,se_clustered_managed,"
           "difference,ci_low,ci_high,capture_ratio,uncertain_backchannel_share,difference_reference,"
           "ci_low_reference,ci_high_reference"]
    for name, entry in result["policies"].items():
        managed = entry.get("difference_from_managed_constant") or {}
        alone = entry.get("difference_from_best_constant") or {}
        cap = (entry.get("capture_ratio") or {}).get("ratio")
        share = (entry.get("turn_manager_rule_shares") or {}).get("backchannel")
        ref = entry.get("difference_from_managed_reference") or {}
        values = (managed.get("mean"), *(managed.get("ci95") or (None, None)), managed.get("se_clustered"),
                  alone.get("mean"), *(alone.get("ci95") or (None, None)), cap, share,
                  ref.get("mean"), *(ref.get("ci95") or (None, None)))
        csv.append(",".join([f'"{name}"', f"{entry['mean_return']:.6f}"]
                            + [f"{v:.6f}" if v is not None else "" for v in values]))
    for label, entry in (result.get("pooled") or {}).items():
        managed = entry["difference_from_managed_constant"]
        alone = entry["difference_from_best_constant"]
        ref = entry["difference_from_managed_reference"]
        values = (managed["mean"], *managed["ci95"], managed["se_clustered"], alone["mean"], *alone["ci95"],
                  entry["capture_ratio"]["ratio"], entry.get("uncertain_backchannel_share"), ref["mean"], *ref["ci95"])
        csv.append(",".join([f'"{label} (pooled)"', f"{entry['mean_return']:.6f}"]
                            + [f"{v:.6f}" if v is not None else "" for v in values]))
    atomic_write_text(out / "paired.csv", "\n".join(csv) + "\n")
    atomic_write_text(out / "paired.tex", latex(result))
    _figure(result, out / "paired.png")


def latex(result: dict) -> str:
    rows = [r"\begin{tabular}{lrrrrrr}", r"\hline",
            r"policy & return & $\Delta$ vs constant + TM & 95\% CI (patient-clustered) & capture & UB & "
            r"$\Delta$ vs reference + TM \\", r"\hline"]
    for name, entry in result["policies"].items():
        cap = entry.get("capture_ratio")
        d, ci = _cells(entry, "difference_from_managed_constant")
        d, ci = d.replace("–", "--"), ci.replace("–", "--")
        c = "--" if not cap or cap["ratio"] is None else f"{cap['ratio']:.2f}"
        ub = _share(entry).replace("–", "--").replace("%", r"\%")
        label = name.replace("_", "\\_").replace("%", r"\%")
        rows.append(f"{label} & {entry['mean_return']:.3f} & {d} & {ci} & {c} & {ub} & {_joined(entry).replace('–', '--')} \\\\")
    for label, entry in (result.get("pooled") or {}).items():
        cap = entry["capture_ratio"]
        d, ci = _cells(entry, "difference_from_managed_constant")
        c = "--" if cap["ratio"] is None else f"{cap['ratio']:.2f}"
        ub = entry.get("uncertain_backchannel_share")
        ub = "--" if ub is None else f"{100 * ub:.1f} \\%"
        rows.append(f"{label} (pooled) & {entry['mean_return']:.3f} & {d} & {ci} & {c} & {ub} & {_joined(entry).replace('–', '--')} \\\\")
    rows += [r"\hline", r"\end{tabular}"]
    return "\n".join(rows) + "\n"


def _figure(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = "difference_from_managed_constant"
    entries = [(n, e) for n, e in result["policies"].items() if key in e]
    entries += [(f"{n} (pooled)", e) for n, e in (result.get("pooled") or {}).items()]
    names = [n for n, _ in entries]
    means = [e[key]["mean"] for _, e in entries]
    ci = [e[key]["ci95"] for _, e in entries]
    fig, ax = plt.subplots(figsize=(7.2, 0.32 * len(names) + 1.6))
    y = np.arange(len(names))[::-1]
    colours = ["tab:red" if n.endswith("(pooled)") else "tab:grey" if n in ("oracle", "reference", REFERENCE_MANAGED)
               or "constant" in n
               or "CEM (5-D)" in n else "tab:blue" for n in names]
    for yi, m, c, colour in zip(y, means, ci, colours):
        ax.errorbar([m], [yi], xerr=[[m - c[0]], [c[1] - m]], fmt="o", capsize=3, color=colour)
    ax.axvline(0.0, color="grey", lw=1)
    ax.set_yticks(y, names, fontsize=7)
    ax.set_xlabel("return minus the best constant's behind the turn manager\n(95 % interval, clustered by patient)")
    ax.set_title(f"{result['episodes']} held-out episodes, {result['patients']} patients")
    fig.tight_layout()
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)
