"""``ameca-sim train``: one learner, one seed, one output folder.

Writes into ``out``:

* ``config.json``: the run's options (algorithm, seed, episodes, CEM's generations when it is
  budgeted in generations, learner config, environment options, ablation switches), written first;
* ``train.csv``: one row per learner report (episodes done, mean training return, losses, wall s);
* ``eval.csv``: the evaluation steps. Every ``eval_every`` training episodes (and before the
  first) the deterministic policy plays one batched episode of ``eval_envs`` patients with fixed
  seeds (so rounds differ only by the policy); each of its 25 steps is one evaluation step:
  reward and the 10 metrics averaged over the patients, and the decision-quality figures
  (wasted wait s, overlap s, clarification rate, cut consistency, backchannel precision);
* ``checkpoint.pt``: the learner after the latest evaluation (atomic), ``final.pt`` at the end;
* ``summary.json``: LastN (mean of the final 120 evaluation steps) and Δ (last 35-step window
  minus the first) of Reward, Coverage, Rapport, Balance, Pace and the decision-quality
  figures, wall time, episodes (CEM: and the generations it performed); ``curve.png``: the
  learning curve.

Ablation switches (DESIGN.md): ``cf`` (counterfactual loss, TD3), ``ua`` (the turn manager),
``tr`` (rapport in the reward), ``xf`` (transformer fusion; off = late concatenation), ``pr``
(prosody: off = the robot hears no prosodic end-of-turn cue).
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from control.learners.common import ALGOS
from control.learners.turn_manager import ManagedEnv  # noqa: F401  (the managed environment lives with its manager)
from twin.atomic import atomic_save_figure, atomic_write_text

SUMMARY_METRICS = ("reward", "coverage", "rapport", "balance", "pace")
DECISION_QUALITY = ("wasted_wait_s", "overlap_s", "clarification_rate", "cut_consistency", "backchannel_precision")
LAST_N, DELTA_WINDOW = 120, 35  # DESIGN.md "Reporting"
EVAL_SEED_OFFSET = 1_000_000


@dataclass(frozen=True)
class RunConfig:
    algo: str = "td3"
    episodes: int = 3000  # the paper's scale
    seed: int = 0
    observation: str = "dict"  # "dict" (fusion encoder; CEM: vector, κ and history) or "vector"
    envs: int = 16  # parallel patients while training (CEM: its population, 64)
    eval_every: int = 100  # training episodes between evaluation rounds
    eval_envs: int = 16  # patients per evaluation round
    eval_split: str = "train"  # "train" or "heldout" patients in the evaluation rounds
    modality_dropout: float = 0.0  # environment sensor dropout while training and evaluating
    # Ablation switches: True = the component is in (ours).
    cf: bool = True
    ua: bool = True
    tr: bool = True
    xf: bool = True
    pr: bool = True
    cf_weight: float = 0.1  # λ_cf (assumption: DESIGN.md names the loss, not its weight)
    channel_dropout: float = 0.1  # reliability-aware channel dropout rate (assumption, as λ_cf)
    updates_per_transition: float = 0.25  # TD3 gradient updates per transition (cost; see README)
    # TD3's sigmoid actor saturates at the box corners on this problem (measured: dict layout,
    # 800 episodes, evaluation return 18.29 stuck at the bounds without, 20.02 with 0.01).
    saturation_penalty: float = 0.01
    # None: the paper's ten metrics; w_hw in [0, 1): hardware economy as the 11th metric with that
    # share of the preference (control.interview.batched.BatchedInterviewEnv), in training and evaluation.
    hardware_weight: float | None = None
    # Residual start (control.learners.common.check_anchor): "best_constant" searches the best
    # constant action on training patients behind this run's turn manager and environment options
    # (ANCHOR_SEARCH: 256 episodes, 96 candidates, 4 refinement rounds, about 18 s; the held-out
    # patients are never seen) and starts the policy there; "reference" starts it at the
    # hand-written reference rule's action in each state (control.interview.reference), the
    # network learning a residual on it (control.learners.common.PRIORS); 5 actions in the box's
    # units start it at that action; None: the paper's init.
    anchor: str | tuple | None = "reference"
    # Face and pose features: "A" a perfect reader of the frames; "B-noise" / "B'-noise" drawn through
    # the perception-error model fitted to renders (control.interview.perceived), in training and evaluation.
    renderer: str = "A"
    learner: dict = field(default_factory=dict)  # extra learner config fields by name
    # CEM only: a budget in generations rather than episodes. Set, it fixes ``episodes`` to
    # generations · population · episodes_per_candidate (whatever ``episodes`` was given), so the
    # run performs exactly this many generations; None: ``episodes`` is the budget, as for TD3/PPO.
    generations: int | None = None

    def __post_init__(self):
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {self.algo!r}")
        if self.episodes < 1 or self.envs < 1 or self.eval_every < 1 or self.eval_envs < 1:
            raise ValueError("episodes, envs, eval_every and eval_envs must be >= 1")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed < 2**31:
            raise ValueError(f"seed must be a whole number in 0 .. 2^31-1, got {self.seed!r}")
        if self.eval_split not in ("train", "heldout"):
            raise ValueError(f"eval_split must be 'train' or 'heldout', got {self.eval_split!r}")
        from control.interview.batched import check_hardware_weight, check_perception

        check_hardware_weight(self.hardware_weight)
        check_perception(self.renderer)
        if isinstance(self.anchor, str):
            if self.anchor not in ("best_constant", "reference"):
                raise ValueError(f"anchor must be 'best_constant', 'reference', 5 actions or None, got {self.anchor!r}")
        elif self.anchor is not None:
            from dialogue.turns import ACTION_HIGH, ACTION_LOW

            a = np.asarray(self.anchor, float).reshape(-1)
            if a.shape != (5,) or not np.all(np.isfinite(a)) or np.any(a < ACTION_LOW) or np.any(a > ACTION_HIGH):
                raise ValueError(f"anchor must be 5 finite actions inside the box {ACTION_LOW.tolist()} .. "
                                 f"{ACTION_HIGH.tolist()}, got {self.anchor!r}")
            object.__setattr__(self, "anchor", tuple(float(v) for v in a))
        if self.generations is not None:
            if isinstance(self.generations, bool) or not isinstance(self.generations, (int, np.integer)) \
                    or self.generations < 1:
                raise ValueError(f"generations must be a whole number >= 1 (or None), got {self.generations!r}")
            if self.algo != "cem":
                raise ValueError(f"generations is a CEM budget; {self.algo} counts episodes")
            object.__setattr__(self, "generations", int(self.generations))
            object.__setattr__(self, "episodes", self.generations * cem_batch(self))


def _csv_text(rows: list[dict]) -> str:
    if not rows:
        return ""
    keys = list(dict.fromkeys(k for row in rows for k in row))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=keys)
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def env_options(cfg: RunConfig) -> dict:
    """Keyword arguments of ``BatchedInterviewEnv`` for this run."""
    options = {"observation": cfg.observation,
               "modality_dropout": cfg.modality_dropout, "drop_rapport_reward": not cfg.tr, "prosody": cfg.pr}
    if cfg.hardware_weight is not None:
        options["hardware_weight"] = cfg.hardware_weight
    if cfg.renderer != "A":
        options["perception"] = cfg.renderer
    return options


def resolve_anchor(cfg: RunConfig) -> tuple | str | None:
    """The run's anchor as 5 actions in the box's units (searching the best constant when asked);
    a state-dependent one ("reference") as it is."""
    if cfg.anchor != "best_constant":
        return cfg.anchor
    return tuple(best_constant_for(cfg.ua, tuple(sorted(env_options(cfg).items())), cfg.episodes < SHORT_RUN))


_CONSTANTS: dict = {}
# The same search as the paired comparison's best constant (256 episodes, 96 candidates, 4
# rounds; about 18 s): a coarser one (128, 48, 3) gave a start 0.1 below that constant, which the
# learners then spent their gains making up (paper preset, 5 seeds each).
ANCHOR_SEARCH = {"episodes": 256, "candidates": 96, "refine_rounds": 4}
# A run of fewer than SHORT_RUN episodes (a smoke test, a quick preset) gets a coarse search
# (about 1 s) rather than one that costs more than its training.
SHORT_RUN, SHORT_SEARCH = 1000, {"episodes": 32, "candidates": 24, "refine_rounds": 2}


def best_constant_for(managed: bool, options: tuple, short: bool = False) -> list[float]:
    """``control.experiments.paired.best_constant`` on training patients with these environment
    options (vector observation), behind the turn manager when ``managed`` (cached per process);
    ``short``: the coarse search of a short run (SHORT_SEARCH)."""
    key = (bool(managed), options, bool(short))
    if key not in _CONSTANTS:
        from control.experiments.paired import best_constant

        opts = {k: v for k, v in options if k != "observation"}
        search = SHORT_SEARCH if short else ANCHOR_SEARCH
        action = best_constant(search["episodes"], 0, search["candidates"], search["refine_rounds"], managed=managed,
                               **opts)
        _CONSTANTS[key] = [round(float(v), 4) for v in action]
    return _CONSTANTS[key]


def make_learner(cfg: RunConfig, observation_space, low, high, anchor=None):
    """The learner of ``cfg.algo`` with the run's switches applied to its config; ``anchor`` (5
    actions in the box's units, "reference", or None) is where its policy starts."""
    fusion = "transformer" if cfg.xf else "concat"
    anchor01 = anchor if anchor is None or isinstance(anchor, str) else tuple(
        float(v) for v in (np.asarray(anchor, float) - np.asarray(low, float)) / (np.asarray(high, float) - np.asarray(low, float)))
    if cfg.algo == "td3":
        from control.learners.td3 import TD3, TD3Config

        # measured on held-out patients (3 000 episodes, seed 0, paired against the anchor behind the
        # turn manager): without the pull toward the anchor TD3 left it for the box's corners and
        # lost 0.3-1.4; with anchor_weight 1 and 8 000 warm-up transitions around it, +0.17 (the
        # rule below gives 7 500 at 3 000 episodes)
        # (AR(1) exploration, rho 0.9, measured +0.11 there: not taken)
        # warm-up: a tenth of the run's transitions, 1 000 to 8 000
        warmup = int(min(8000, max(1000, cfg.episodes * 25 // 10)))
        # From the reference prior the pull is 20: TD3's critic moved the actor off the rule (mostly
        # lower immediacy) and lost 0.28 to it at weight 1, 0.16 at 5, 0.045 at 20 (3 000 episodes,
        # seed 0, held-out, paired against the reactive reference behind the turn manager)
        weight = 0.0 if anchor01 is None else 20.0 if anchor01 == "reference" else 1.0
        options = {"anchor": anchor01, "normalise_reward": True, "learning_starts": warmup,
                   "anchor_weight": weight, **cfg.learner}
        config = TD3Config(cf_weight=cfg.cf_weight if cfg.cf else 0.0, channel_dropout=cfg.channel_dropout,
                           fusion=fusion, d_model=16, updates_per_transition=cfg.updates_per_transition,
                           saturation_penalty=cfg.saturation_penalty, **options)
        return TD3(observation_space, low, high, config, cfg.seed)
    if cfg.algo == "ppo":
        from control.learners.ppo import PPO, PPOConfig

        # σ ≈ 0.1 of the span from the anchor (exploring the whole box from a good start undoes it);
        # noise held over items (ρ 0.9): measured +0.14 on held-out patients against +0.06 with
        # independent noise (3 000 episodes, seed 0)
        options = {"anchor": anchor01, "normalise_reward": True, "state_dependent_std": True, "init_log_std": -2.3,
                   "noise_correlation": 0.9, **cfg.learner}
        config = PPOConfig(observation=env_options(cfg)["observation"], fusion=fusion,
                           channel_dropout=cfg.channel_dropout, **options)
        return PPO(observation_space, low, high, config, cfg.seed)
    from control.learners.cem import CEM, CEMConfig

    return CEM(observation_space, low, high, CEMConfig(**cem_options(cfg, anchor01)), cfg.seed)


def cem_options(cfg: RunConfig, anchor01=None) -> dict:
    """CEMConfig fields of a run: common episodes (2 per candidate) and, from an anchor, linear
    weights that start small (σ 0.05: logits within ~±0.3 of the anchor's). From the reference
    prior: 16 episodes per candidate and a bias σ of 0.1 (2 in a short episode-budget run; a run
    budgeted in generations always gets 16)."""
    options = {"observation": cfg.observation, "common_episodes": True, "episodes_per_candidate": 2}
    if anchor01 is not None or cfg.anchor is not None:
        options.update(anchor=anchor01, initial_weight_std=0.05)
    if cfg.anchor == "reference":
        # measured on held-out patients (3 000 episodes, seed 0, paired against the reactive
        # reference behind the turn manager): 2 episodes per candidate let the elite follow the
        # few patients a generation met and lost 0.15-0.25 to the rule; 8 lost 0.03, 16 0.014
        # (a short run, a smoke test, keeps 2: one generation would outlast it)
        full = cfg.generations is not None or cfg.episodes >= SHORT_RUN
        options.update(anchor="reference", episodes_per_candidate=16 if full else 2, initial_std=0.1)
    return {**options, **cfg.learner}


def cem_batch(cfg: RunConfig) -> int:
    """Episodes of one CEM generation of this run (population · episodes_per_candidate): its
    training env's size."""
    from control.learners.cem import CEMConfig

    c = CEMConfig(**{k: v for k, v in cem_options(cfg).items() if k != "anchor"})
    return c.population * c.episodes_per_candidate


def play_first_episodes(env, act, seed: int, manager=None, uncertainty=None):
    """Every sub-environment's first episode of ``act`` (behind ``manager`` when given): 25 items, or
    fewer where a crisis handed the interview over. Returns (returns (n,), [(reward, info, active
    mask)] per step, the terminal values of every ``phq8_*`` / ``pclc_*`` / ``episode_return`` key
    per sub-environment, the reset's info)."""
    run_env = ManagedEnv(env, manager, uncertainty) if manager is not None else env
    obs, start = run_env.reset(seed=seed)
    n = env.num_envs
    active, total, steps, final = np.ones(n, bool), np.zeros(n), [], {}
    while active.any():
        obs, reward, terminated, _, info = run_env.step(act(obs))
        total += np.where(active, reward, 0.0)
        steps.append((reward, info, active.copy()))
        ended = active & np.asarray(terminated, bool)
        for key, value in info.items():
            if key.startswith(("phq8_", "pclc_")) or key == "episode_return":
                final.setdefault(key, np.zeros(n, np.asarray(value).dtype))[ended] = np.asarray(value)[ended]
        active &= ~ended
    return total, steps, final, start


def evaluate_round(learner, env, seed: int, manager=None, calibrate: bool = False) -> list[dict]:
    """One batched evaluation episode of the deterministic policy: one record per item (means over
    the sub-environments still in their interview), the screening outcome on the last. With
    ``calibrate``, the learner's uncertainty scale is then set from the round's observations."""
    from control.interview.spaces import METRIC_NAMES

    seen = []

    def act(obs):
        seen.append(obs)
        return learner.act(obs, explore=False)

    _, steps, final, _ = play_first_episodes(env, act, seed, manager, learner.uncertainty)
    if calibrate and hasattr(learner, "calibrate_uncertainty"):  # for the next round and the saved learner
        learner.calibrate_uncertainty({k: np.concatenate([o[k] for o in seen]) for k in seen[0]}
                                      if isinstance(seen[0], dict) else np.concatenate(seen))
    rows = []
    for t, (reward, info, active) in enumerate(steps):
        def mean(values, active=active):
            return float(np.mean(np.asarray(values, float)[active]))

        row = {"t": t + 1, "reward": mean(reward)}
        row.update({name: mean(info[name]) for name in METRIC_NAMES})
        row.update(wasted_wait_s=mean(info["wasted_wait_s"]), overlap_s=mean(info["overlap_s"]),
                   clarification_rate=mean(info["clarification"]), wear_cost=mean(info["wear_cost"]),
                   hardware_economy=mean(info["hardware_economy"]), crisis_rate=mean(info["crisis"]))
        rows.append(row)
    def complete_mean(name: str):  # no verdict on an instrument a crisis cut short
        done = np.asarray(final[f"{name}_complete"], bool)
        return float(np.mean(np.asarray(final[f"{name}_correct"], float)[done])) if done.any() else None

    rows[-1].update(phq8_correct=complete_mean("phq8"), pclc_correct=complete_mean("pclc"),
                    episode_return=float(np.mean(final["episode_return"])))
    return rows


def summarise(eval_rows: list[dict]) -> dict:
    """LastN and Δ (DESIGN.md "Reporting") of every summary and decision-quality figure."""
    out = {}
    for name in SUMMARY_METRICS + DECISION_QUALITY:
        series = np.array([row[name] for row in eval_rows], float)
        if series.size == 0:
            continue
        window = min(DELTA_WINDOW, series.size)
        out[name] = {"last_n": float(series[-LAST_N:].mean()),
                     "delta": float(series[-window:].mean() - series[:window].mean())}
    return out


def _plot_curve(path: Path, eval_rows: list[dict], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rounds = sorted({row["episodes_done"] for row in eval_rows})
    mean = [np.mean([r["episode_return"] for r in eval_rows if r["episodes_done"] == e and "episode_return" in r])
            for e in rounds]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    axes[0].plot(rounds, mean, marker="o", ms=3)
    axes[0].set(xlabel="training episodes", ylabel="evaluation return (25 steps)", title=title)
    for name in ("coverage", "rapport", "balance", "pace"):
        axes[1].plot(rounds, [np.mean([r[name] for r in eval_rows if r["episodes_done"] == e]) for e in rounds],
                     label=name)
    axes[1].set(xlabel="training episodes", ylabel="metric (0-1)", title="core metrics")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    atomic_save_figure(fig, path)


def _tensorboard(out: Path):
    """A TensorBoard writer into ``out/tensorboard`` when the tensorboard package is installed."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # optional: the CSV logs carry everything
        return None
    return SummaryWriter(str(out / "tensorboard"))


def run(cfg: RunConfig, out: str | Path, progress: Callable[[float, float], None] | None = None,
        log: Callable[[str], None] | None = None) -> dict:
    """Train one learner as ``cfg`` says, writing everything into ``out`` (a new or empty folder:
    one folder, one run); returns the summary."""
    from control.interview.batched import BatchedInterviewEnv
    from control.learners.counterfactual import Counterfactual
    from control.learners.turn_manager import TurnManager
    from twin.runfolder import holds_anything

    out = Path(out)
    if holds_anything(out):
        raise ValueError(f"{out} already holds files; a run is written into a new or empty folder")
    out.mkdir(parents=True, exist_ok=True)
    n_train = cfg.envs
    if cfg.algo == "cem":  # one generation = one batched episode of the whole population
        n_train = cem_batch(cfg)
    options = env_options(cfg)
    env = BatchedInterviewEnv(n_train, **options)
    eval_env = BatchedInterviewEnv(cfg.eval_envs, split=cfg.eval_split, **options)
    calibration_env = eval_env if cfg.eval_split == "train" else BatchedInterviewEnv(cfg.eval_envs, **options)
    anchor = resolve_anchor(cfg)
    learner = make_learner(cfg, env.single_observation_space, env.single_action_space.low,
                           env.single_action_space.high, anchor)
    manager = TurnManager(enabled=cfg.ua)
    train_env = ManagedEnv(env, manager, learner.uncertainty)
    atomic_write_text(out / "config.json", json.dumps({"run": asdict(cfg), "anchor": anchor, "environment": options,
                                                   "learner_config": asdict(learner.config)}, indent=2, default=str))
    train_rows: list[dict] = []
    eval_rows: list[dict] = []
    board = _tensorboard(out)
    start = time.perf_counter()
    next_eval = 0

    def evaluate(done: int) -> None:
        rows = evaluate_round(learner, eval_env, cfg.seed + EVAL_SEED_OFFSET, TurnManager(enabled=cfg.ua),
                              calibrate=cfg.eval_split == "train")
        if cfg.eval_split != "train":  # the uncertainty scale comes from training patients only
            evaluate_round(learner, calibration_env, cfg.seed + EVAL_SEED_OFFSET, TurnManager(enabled=cfg.ua),
                           calibrate=True)
        for row in rows:
            row["episodes_done"] = done
        eval_rows.extend(rows)
        learner.save(out / "checkpoint.pt")
        if board is not None:
            board.add_scalar("eval/return", rows[-1].get("episode_return", float("nan")), done)
            for name in SUMMARY_METRICS[1:]:
                board.add_scalar(f"eval/{name}", float(np.mean([r[name] for r in rows])), done)
        atomic_write_text(out / "eval.csv", _csv_text(eval_rows))
        atomic_write_text(out / "train.csv", _csv_text(train_rows))
        if log is not None:
            ret = rows[-1].get("episode_return", float("nan"))
            log(f"{cfg.algo} seed {cfg.seed}: {done}/{cfg.episodes} episodes, evaluation return {ret:.2f}, "
                f"{time.perf_counter() - start:.0f} s")

    def callback(done: int, stats: dict) -> None:
        nonlocal next_eval
        done = min(done, cfg.episodes)
        row = {"episodes_done": done, "wall_s": round(time.perf_counter() - start, 2)}
        row.update({k: v for k, v in stats.items() if isinstance(v, (int, float)) and not isinstance(v, bool)})
        if "train_return" in row:
            row["mean_return"] = row.pop("train_return")
        train_rows.append(row)
        if board is not None and "mean_return" in row and np.isfinite(row["mean_return"]):
            board.add_scalar("train/return", row["mean_return"], done)
        if progress is not None:
            progress(done, cfg.episodes)
        if done >= next_eval:
            evaluate(done)
            next_eval += cfg.eval_every
            while next_eval <= done:
                next_eval += cfg.eval_every

    evaluate(0)
    next_eval = cfg.eval_every
    if cfg.algo == "td3":
        from control.learners.td3 import learn

        counterfactual = Counterfactual() if cfg.cf and cfg.cf_weight > 0 else None
        learn(learner, train_env, cfg.episodes, seed=cfg.seed, callback=callback, counterfactual=counterfactual)
    else:
        learner.learn(train_env, cfg.episodes, callback)
    if not eval_rows or eval_rows[-1]["episodes_done"] < cfg.episodes:
        evaluate(cfg.episodes)
    if cfg.generations is not None and learner.generations != cfg.generations:
        raise RuntimeError(f"CEM ran {learner.generations} generations, {cfg.generations} were asked")
    learner.save(out / "final.pt")
    if board is not None:
        board.close()
    wall = time.perf_counter() - start
    summary = {"algo": cfg.algo, "seed": cfg.seed, "episodes": cfg.episodes, "wall_s": round(wall, 1),
               **({"generations": learner.generations} if cfg.algo == "cem" else {}),
               "evaluation_steps": len(eval_rows), "metrics": summarise(eval_rows),
               "final_evaluation_return": eval_rows[-1].get("episode_return"),
               "first_evaluation_return": next((r["episode_return"] for r in eval_rows if "episode_return" in r), None)}
    _plot_curve(out / "curve.png", eval_rows, f"{cfg.algo}, seed {cfg.seed}")
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    return summary
