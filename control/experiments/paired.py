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
from control.interview.reference import REFERENCE_PARAMS, batched_returns, reference_action, search_constant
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
                   oracle: bool = True) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The return of each policy on the same ``episodes`` episodes (one per sub-environment of one
    batched env reset with ``seed``), and each episode's patient index. A policy is a callable on
    the vector observation, or a ``control.closed_loop.session.Controller`` (its observation kind,
    behind its turn manager); with ``oracle`` an "oracle" row is added."""
    from control.experiments.train import ManagedEnv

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
        while active.any():  # 25 items, fewer where a crisis handed the interview over
            action = np.asarray(act(obs), float)
            obs, reward, terminated, _, _ = run_env.step(np.tile(action, (episodes, 1)) if action.ndim == 1 else action)
            total += np.where(active, reward, 0.0)
            active &= ~np.asarray(terminated, bool)
        out[name] = total
    return out, patients


def oracle_policy(env: BatchedInterviewEnv) -> Callable:
    """The reference rule told each patient's true preferred immediacy (it estimates it otherwise):
    an upper bound on what reading that one latent trait is worth."""
    p = REFERENCE_PARAMS

    def act(obs):
        action = np.array(reference_action(obs), dtype=float)
        preferred = env.core.P["preferred"]
        offered = 0.5 + p["g1"] * (preferred - p["g0"] - 0.5)
        action[:, 4] = 0.85 + 0.30 * offered
        return np.clip(action, ACTION_LOW, ACTION_HIGH).astype(np.float32)

    return act


def _oracle_gains(episodes: int, seed: int, split: str) -> tuple[np.ndarray, np.ndarray]:
    """(vector observation, the oracle's immediacy gain) at every step of ``episodes`` episodes."""
    env = BatchedInterviewEnv(episodes, observation="dict")
    act = oracle_policy(env)
    obs, _ = env.reset(seed=seed, options={"split": split})
    xs, ys, active = [], [], np.ones(episodes, bool)
    while active.any():
        action = act(obs)
        xs.append(obs["vector"][active])
        ys.append(action[active, 4])
        obs, _, terminated, _, _ = env.step(action)
        active &= ~np.asarray(terminated, bool)
    return np.concatenate(xs).astype(float), np.concatenate(ys).astype(float)


def headroom(episodes: int = 512, seed: int = 0) -> dict:
    """How much of the oracle's one privileged input the observation carries: R² on held-out
    patients of a least-squares fit (on training patients) of the oracle's immediacy gain from the
    20-D observation. Near 1: a learner could in principle read it; near 0: it cannot."""
    x_train, y_train = _oracle_gains(episodes, seed + 20_000, "train")
    x_test, y_test = _oracle_gains(episodes, seed + 30_000, "heldout")

    def design(x):
        return np.hstack([np.ones((len(x), 1)), x])

    coef, *_ = np.linalg.lstsq(design(x_train), y_train, rcond=None)
    residual = y_test - design(x_test) @ coef
    total = ((y_test - y_test.mean()) ** 2).sum()
    r2 = float(1.0 - (residual ** 2).sum() / total) if total > 0 else 0.0
    return {"r2_oracle_gain_from_observation": r2, "steps_fitted": int(len(y_train)), "steps_scored": int(len(y_test))}


def best_constant(episodes: int = 256, seed: int = 0, candidates: int = 96, refine_rounds: int = 4) -> np.ndarray:
    """The constant action with the best mean return on TRAINING patients (random search, then
    coordinate refinement), every candidate on the same ``episodes`` episodes."""
    env = BatchedInterviewEnv(episodes)

    def score(a: np.ndarray) -> float:
        return float(batched_returns(lambda obs: np.tile(a, (episodes, 1)), env, seed + 100, "train").mean())

    action, _ = search_constant(score, np.random.default_rng(seed), candidates, refine_rounds)
    return action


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


def compare(policies: dict[str, Callable], episodes: int = 2048, seed: int = 0, constant_episodes: int = 256,
            progress: Callable[[str], None] | None = None) -> dict:
    """The paired table: every policy, the reference and the oracle against the best constant on
    ``episodes`` held-out episodes."""
    say = progress or (lambda message: None)
    say(f"searching the best constant on {constant_episodes} training episodes")
    action = best_constant(constant_episodes, seed)
    rows = {"best constant": lambda obs: action, "reference": reference_action, **policies}
    say(f"playing {len(rows) + 1} policies on the same {episodes} held-out episodes")
    returns, patients = paired_returns(rows, episodes, seed + 10_000)
    base = returns["best constant"]
    rng = np.random.default_rng([seed, 0xCA97])
    table = {}
    for name, values in returns.items():
        entry = {"mean_return": float(values.mean())}
        if name != "best constant":
            entry["difference_from_best_constant"] = clustered_difference(values, base, patients)
            if name != "oracle":
                entry["capture_ratio"] = capture_ratio(values, base, returns["oracle"], patients, rng)
        table[name] = entry
    say("measuring how much of the oracle's input the observation carries")
    room = headroom(min(episodes, 512), seed)
    room["oracle_gap"] = table["oracle"]["difference_from_best_constant"]["mean"]
    return {"best_constant_action": [round(float(v), 4) for v in action], "episodes": episodes,
            "patients": int(np.unique(patients).size), "split": "heldout", "seed": seed, "headroom": room,
            "policies": table}


def markdown(result: dict) -> str:
    lines = [f"Paired comparison on {result['episodes']} held-out episodes ({result['patients']} patients), "
             f"every policy on the same episodes; best constant {result['best_constant_action']} "
             "(searched on training patients). Intervals: 95 %, clustered by patient.", "",
             "| policy | mean return | difference from the best constant | 95 % interval | capture ratio |",
             "|---|---|---|---|---|"]
    for name, entry in result["policies"].items():
        diff = entry.get("difference_from_best_constant")
        cap = entry.get("capture_ratio")
        d = "–" if diff is None else f"{diff['mean']:+.3f}"
        ci = "–" if diff is None else f"[{diff['ci95'][0]:+.3f}, {diff['ci95'][1]:+.3f}]"
        c = "–" if not cap or cap["ratio"] is None else f"{cap['ratio']:.2f} [{cap['ci95'][0]:.2f}, {cap['ci95'][1]:.2f}]"
        lines.append(f"| {name} | {entry['mean_return']:.3f} | {d} | {ci} | {c} |")
    room = result.get("headroom")
    if room:
        lines += ["", f"Headroom: the oracle beats the best constant by {room['oracle_gap']:+.3f}; a linear read-out "
                  f"of the observation explains R² = {room['r2_oracle_gain_from_observation']:.2f} of the oracle's "
                  f"immediacy gain on held-out patients (fitted on training patients)."]
    return "\n".join(lines) + "\n"


def write(result: dict, out: Path) -> None:
    """paired.json, paired.md, paired.csv, paired.tex and paired.png into ``out`` (each written to a
    temporary file, then renamed)."""
    from twin.atomic import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "paired.json", json.dumps(result, indent=1, allow_nan=False) + "\n")
    atomic_write_text(out / "paired.md", markdown(result))
    csv = ["policy,mean_return,difference,ci_low,ci_high,se_clustered,capture_ratio"]
    for name, entry in result["policies"].items():
        diff = entry.get("difference_from_best_constant") or {}
        cap = (entry.get("capture_ratio") or {}).get("ratio")
        cells = [name, f"{entry['mean_return']:.6f}"] + [f"{v:.6f}" if v is not None else "" for v in (
            diff.get("mean"), *(diff.get("ci95") or (None, None)), diff.get("se_clustered"), cap)]
        csv.append(",".join(cells))
    atomic_write_text(out / "paired.csv", "\n".join(csv) + "\n")
    atomic_write_text(out / "paired.tex", latex(result))
    _figure(result, out / "paired.png")


def latex(result: dict) -> str:
    rows = [r"\begin{tabular}{lrrrr}", r"\hline",
            r"policy & return & $\Delta$ vs best constant & 95\% CI (patient-clustered) & capture \\", r"\hline"]
    for name, entry in result["policies"].items():
        diff, cap = entry.get("difference_from_best_constant"), entry.get("capture_ratio")
        d = "--" if diff is None else f"{diff['mean']:+.3f}"
        ci = "--" if diff is None else f"[{diff['ci95'][0]:+.3f}, {diff['ci95'][1]:+.3f}]"
        c = "--" if not cap or cap["ratio"] is None else f"{cap['ratio']:.2f}"
        label = name.replace("_", "\\_")
        rows.append(f"{label} & {entry['mean_return']:.3f} & {d} & {ci} & {c} \\\\")
    rows += [r"\hline", r"\end{tabular}"]
    return "\n".join(rows) + "\n"


def _figure(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n, e in result["policies"].items() if "difference_from_best_constant" in e]
    means = [result["policies"][n]["difference_from_best_constant"]["mean"] for n in names]
    ci = [result["policies"][n]["difference_from_best_constant"]["ci95"] for n in names]
    fig, ax = plt.subplots(figsize=(6.4, 0.6 * len(names) + 1.4))
    y = np.arange(len(names))
    ax.errorbar(means, y, xerr=[[m - c[0] for m, c in zip(means, ci)], [c[1] - m for m, c in zip(means, ci)]],
                fmt="o", capsize=4)
    ax.axvline(0.0, color="grey", lw=1)
    ax.set_yticks(y, names)
    ax.set_xlabel("return minus the best constant's (95 % interval, clustered by patient)")
    ax.set_title(f"{result['episodes']} held-out episodes, {result['patients']} patients")
    fig.tight_layout()
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)
