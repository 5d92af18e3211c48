"""Fit the hand rules' parameters on training patients (``control.interview.reference``).

``python -m control.experiments.fit_rules [--episodes N] [--seed S] [--out PATH]`` plays ``N``
training-split interviews per candidate (default 1024, the same episodes for every candidate of a
stage: common random numbers), every rule behind the turn manager it is evaluated behind, and
writes ``control/interview/data/rule_params.json`` (atomically) with the fitted values, the seeds
and each stage's score:

1. the reference rule's immediacy map: least squares of the immediacy that suits each training
   patient at each turn (``InterviewCore.best_immediacy``, known for training patients only) on
   the observed vector features, over interviews played by the rule;
2. the reference rule's timing and immediacy coefficients (t0, t1, m0, m1, l1, g0, g1) by
   coordinate search (steps halved each round);
3. the reactive rule's probing and following (a grid);
4. the model-based estimator's prior: per interview played with probing, the least-squares slope
   of the perceived aversion share on the immediacy offered before it; the prior mean and SD of
   the slope by the method of moments (the slopes' spread less their sampling noise), the noise SD
   from the residuals; then its decision parameters (a grid).

No rule reads a patient-model constant: everything it knows comes from here.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

from control.interview import reference as ref
from control.interview.batched import BatchedInterviewEnv
from control.interview.spaces import HISTORY_NAMES
from control.learners.turn_manager import ManagedEnv, TurnManager

STEPS = {"t0": 0.05, "t1": 0.05, "m0": 0.5, "m1": 0.5, "l1": 0.5, "g0": 0.05, "g1": 0.1}
BOUNDS = {"t0": (0.0, 0.7), "t1": (0.0, 0.7), "m0": (3.0, 9.0), "m1": (0.0, 8.0), "l1": (0.0, 6.0),
          "g0": (-0.5, 0.5), "g1": (0.0, 1.5)}
REACTIVE_GRID = {"probe": (0.0, 0.1, 0.2, 0.3), "probe_turns": (2, 4, 6), "follow": (0.0, 0.5, 1.0, 2.0, 4.0)}
MODEL_GRID = {"high": (0.7, 0.85, 1.0), "follow": (0.0, 0.5, 1.0, 2.0)}
_OFFERED, _SHARE, _SEEN = (HISTORY_NAMES.index(f"{name}_1") for name in ("offered", "share", "seen"))


def play(policy, env: BatchedInterviewEnv, seed: int, record=None) -> float:
    """Mean undiscounted return of ``policy`` behind the turn manager on ``env``'s training
    episodes from ``seed``; ``record(obs, env)`` sees every observation acted on."""
    run = ManagedEnv(env, TurnManager(), None)
    obs, _ = run.reset(seed=seed, options={"split": "train"})
    total, active = np.zeros(env.num_envs), np.ones(env.num_envs, bool)
    while active.any():
        if record is not None:
            record(obs, env, active)
        obs, reward, terminated, _, _ = run.step(policy(obs))
        total += np.where(active, reward, 0.0)
        active &= ~np.asarray(terminated, bool)
    return float(total.mean())


def fit_immediacy_map(env, seed: int, reference: dict) -> tuple[list[float], list[float]]:
    """(intercept and 8 coefficients, the features' training means) of the immediacy map."""
    xs, ys = [], []

    def record(obs, env, active):
        xs.append(obs["vector"][active].astype(float))
        ys.append(env.core.best_immediacy()[active])

    play(lambda obs: ref.reference_action(obs, reference), env, seed, record)
    x, y = np.concatenate(xs), np.concatenate(ys)
    present = ~np.isnan(ref.immediacy_inputs(x, np.full(len(ref.IMMEDIACY_FEATURES), np.nan)))
    feats = x[:, ref.IMMEDIACY_FEATURES]
    means = [float(column[ok].mean()) if ok.any() else 0.0 for column, ok in zip(feats.T, present.T)]
    filled = ref.immediacy_inputs(x, means)
    design = np.concatenate([np.ones((len(filled), 1)), filled], 1)
    coef = np.linalg.solve(design.T @ design + 1e-6 * np.eye(design.shape[1]), design.T @ y)
    return [round(float(c), 5) for c in coef], [round(m, 4) for m in means]


def coordinate_search(score, start: dict, steps: dict, bounds: dict, rounds: int, log) -> tuple[dict, float]:
    best, best_score = dict(start), score(start)
    step = dict(steps)
    for r in range(rounds):
        for key in steps:
            for sign in (-1.0, 1.0):
                trial = dict(best)
                trial[key] = float(np.clip(best[key] + sign * step[key], *bounds[key]))
                if trial[key] != best[key] and (value := score(trial)) > best_score:
                    best, best_score = trial, value
        log(f"  round {r + 1}: {best_score:.4f} {json.dumps({k: round(v, 4) for k, v in best.items()})}")
        step = {k: v / 2 for k, v in step.items()}
    return best, best_score


def grid_search(score, grid: dict, fixed: dict) -> tuple[dict, float]:
    best, best_score = None, -np.inf
    for values in itertools.product(*grid.values()):
        trial = {**fixed, **dict(zip(grid, values))}
        if (value := score(trial)) > best_score:
            best, best_score = trial, value
    return best, best_score


def fit_response_prior(env, seed: int, probing: dict) -> dict:
    """Prior mean and SD of the response slope and the share's noise SD, from interviews played
    by the reactive rule's probing (no following) on training patients."""
    pairs: list[list[tuple[float, float]]] = [[] for _ in range(env.num_envs)]

    def record(obs, env, active):
        history = obs["history"]
        for i in np.flatnonzero(active & (history[:, _SEEN] > 0.5)):
            pairs[i].append((float(history[i, _OFFERED]), float(history[i, _SHARE])))

    play(lambda obs: ref.reactive_reference_action(obs, {**probing, "follow": 0.0}), env, seed, record)
    slopes, sampling, residual = [], [], []
    for rows in pairs:
        if len(rows) < 4:
            continue
        o, s = np.array(rows).T
        sxx = float(((o - o.mean()) ** 2).sum())
        if sxx < 1e-6:
            continue
        b = float(((o - o.mean()) * (s - s.mean())).sum() / sxx)
        r = s - s.mean() - b * (o - o.mean())
        var = float((r ** 2).sum() / (len(rows) - 2))
        slopes.append(b)
        sampling.append(var / sxx)
        residual.append(var)
    if len(slopes) < 8:
        raise ValueError(f"fit_rules: only {len(slopes)} probed interviews had 4 or more seen turns; "
                         "use more --episodes")
    slopes = np.array(slopes)
    spread = max(float(slopes.var(ddof=1) - np.mean(sampling)), 1e-4)
    return {"prior_mean": round(float(slopes.mean()), 5), "prior_sd": round(float(np.sqrt(spread)), 5),
            "noise_sd": round(float(np.sqrt(np.mean(residual))), 5), "interviews": int(slopes.size)}


def fit(episodes: int = 1024, seed: int = 0, start: dict | None = None, rounds: int = 2, log=print) -> dict:
    """Every stage (module docstring); returns the parameter document."""
    started = time.perf_counter()
    env = BatchedInterviewEnv(episodes, observation="dict", split="train")
    start = start if start is not None else json.loads(ref.RULE_PARAMS_PATH.read_text())
    reference = dict(start["reference"])
    seeds = {"immediacy_map": seed + 1, "reference": seed + 2, "reactive": seed + 3, "prior": seed + 4,
             "model_based": seed + 5}
    log(f"1/4 immediacy map on {episodes} training interviews")
    reference["immediacy_fit"], reference["feature_means"] = fit_immediacy_map(env, seeds["immediacy_map"], reference)
    log("2/4 reference rule: coordinate search")
    timing = {k: float(reference[k]) for k in STEPS}

    def score_reference(p):
        return play(lambda obs: ref.reference_action(obs, {**reference, **p}), env, seeds["reference"])

    timing, reference_score = coordinate_search(score_reference, timing, STEPS, BOUNDS, rounds, log)
    reference.update({k: round(v, 4) for k, v in timing.items()})
    log("3/4 reactive rule: grid")

    def score_reactive(p):
        return play(lambda obs: ref.reactive_reference_action(obs, p), env, seeds["reactive"])

    with ref.override_params({"reference": reference}):
        reactive, reactive_score = grid_search(score_reactive, REACTIVE_GRID, {})
        log(f"  {reactive_score:.4f} {reactive}")
        log("4/4 model-based estimator: prior, then grid")
        probing = {"probe": max(reactive["probe"], 0.1), "probe_turns": max(reactive["probe_turns"], 4)}
        prior = fit_response_prior(env, seeds["prior"], probing)
        log(f"  prior {prior}")
        fixed = {**{k: prior[k] for k in ("prior_mean", "prior_sd", "noise_sd")}, **probing}

        def score_model(p):
            return play(lambda obs: ref.model_based_action(obs, p), env, seeds["model_based"])

        model, model_score = grid_search(score_model, MODEL_GRID, fixed)
        log(f"  {model_score:.4f} {model}")
    return {"format": ref.RULE_PARAMS_FORMAT,
            "fit": {"command": "python -m control.experiments.fit_rules", "episodes": episodes, "split": "train",
                    "seeds": seeds, "condition": "A", "behind_turn_manager": True,
                    "scores": {"reference": round(reference_score, 4), "reactive": round(reactive_score, 4),
                               "model_based": round(model_score, 4)},
                    "prior_interviews": prior["interviews"], "wall_s": round(time.perf_counter() - started, 1)},
            "reference": reference, "reactive": reactive, "model_based": model}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m control.experiments.fit_rules", description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=1024, help="training interviews per candidate (default 1024)")
    parser.add_argument("--seed", type=int, default=0, help="first episode seed (default 0)")
    parser.add_argument("--rounds", type=int, default=2, help="coordinate-search rounds (default 2)")
    parser.add_argument("--out", default=str(ref.RULE_PARAMS_PATH), help="where to write the parameters")
    args = parser.parse_args(argv)
    if args.episodes < 16 or args.seed < 0 or args.rounds < 1:
        print("fit_rules: --episodes must be >= 16, --seed >= 0, --rounds >= 1", file=sys.stderr)
        return 2
    from twin.atomic import atomic_write_text

    document = fit(args.episodes, args.seed, rounds=args.rounds)
    atomic_write_text(Path(args.out), json.dumps(document, indent=1, allow_nan=False) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
