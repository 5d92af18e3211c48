"""The comparative study (``ameca-sim study``), the ablations (``ablate``) and the robustness
tests (``robustness``), built on ``control.experiments.train.run``.

Every run lives in ``OUT/runs/<name>/`` and is finished when its ``summary.json`` exists; a study
rerun with ``resume=True`` skips finished runs (after checking that each one was made with the
same configuration), redoes unfinished ones from scratch, and then rebuilds every table and
figure from the runs' files. Each run depends only on its configuration and seed (one torch
thread, every generator seeded), so an interrupted-and-resumed study writes the same tables as an
uninterrupted one. Independent runs go to ``jobs`` worker processes.

Statistics: per run, LastN (the final 120 evaluation steps) and Δ (last 35-step window minus the
first), as ``control.experiments.train.summarise``; across seeds, the mean and a 95 % Student-t interval
(mean ± t(0.975, n-1)·sd/√n; none for a single seed).
"""

from __future__ import annotations

import csv
import io
import json
import math
import shutil
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import asdict
from pathlib import Path

import numpy as np

from control.experiments.executors import check_executor
from control.experiments.train import ALGOS, DECISION_QUALITY, SUMMARY_METRICS, RunConfig
from twin.atomic import atomic_save_figure, atomic_write_text

PRESETS = {
    # a few minutes on 2 cores: 3 learners x 2 seeds x 150 episodes (CEM: 4 generations)
    "quick": {"episodes": 150, "seeds": (0, 1), "eval_every": 25, "paired_episodes": 256, "constant_episodes": 32,
              "heldout_episodes": 512, "cem_generations": 4},
    # the paper's scale: 3 learners x 5 seeds x 3000 episodes; CEM 40 generations
    "paper": {"episodes": 3000, "seeds": (0, 1, 2, 3, 4), "eval_every": 100, "paired_episodes": 2048,
              "constant_episodes": 256, "heldout_episodes": 512, "cem_generations": 40,
              "train_renderers": ("A", "B-noise")},
}
# CEM's budget is in generations ("cem_generations"; None: the preset's episodes, as TD3/PPO). One
# generation is population 64 x 16 common episodes per candidate (from the reference prior) =
# 1024 batched episodes, about 1 s on one core, so 3000 episodes would be 3 generations: no search.
# 40 generations are 40 960 episodes (about 30 s a run, evaluations included), within the 100 over
# which the extra noise decays; the episodes of TD3 and PPO are unchanged.

ABLATIONS = {"CF": {"cf": False}, "UA": {"ua": False}, "TR": {"tr": False}, "XF": {"xf": False}, "PR": {"pr": False}}
LABELS = {"reward": "Reward", "coverage": "Coverage", "rapport": "Rapport", "balance": "Balance (severity accuracy)", "pace": "Pace",
          "wasted_wait_s": "Wasted wait (s)", "overlap_s": "Overlap (s)", "clarification_rate": "Clarifications",
          "cut_consistency": "Cut consistency", "backchannel_precision": "Backchannel precision"}


class StudyError(ValueError):
    """A study folder that cannot be used as asked (mismatched runs, refusing to overwrite)."""


# --- running ---------------------------------------------------------------------------------------

ATTEMPTS = ".attempts"  # runs in progress: OUT/.attempts/<name>.<host>-<pid>-<ns>/, renamed into OUT/runs/<name>


class _ProgressFile:
    """A run's progress as OUT/.attempts/<attempt>/progress.json, at most once a second (the study's
    bar reads it, whichever machine runs the run)."""

    def __init__(self, path: Path, name: str):
        self.path, self.name, self.last = path, name, 0.0

    def __call__(self, done: float, total: float) -> None:
        import time

        now = time.monotonic()
        if now - self.last >= 1.0 or done >= total:
            self.last = now
            atomic_write_text(self.path, json.dumps({"run": self.name, "done": done, "total": total}))


def run_task(cfg_dict: dict, root: str, name: str) -> dict:
    """One run of a grid, on whichever worker: trained from scratch in its own attempt folder,
    which is renamed into ``root/name`` when finished (so a run folder is always a finished run);
    a run some other try has already finished is returned as it is."""
    import os
    import socket
    import time

    from control.experiments.executors import prepare_worker
    from control.experiments.train import run

    prepare_worker()
    cfg = RunConfig(**cfg_dict)
    final = Path(root) / name
    if finished_run(final, cfg):
        return json.loads((final / "summary.json").read_text())
    attempt = Path(root).parent / ATTEMPTS / f"{name}.{socket.gethostname()}-{os.getpid()}-{time.time_ns()}"
    summary = run(cfg, attempt, progress=_ProgressFile(attempt / "progress.json", name))
    (attempt / "progress.json").unlink(missing_ok=True)
    try:
        os.rename(attempt, final)
    except OSError:
        if not finished_run(final, cfg):
            raise
        shutil.rmtree(attempt, ignore_errors=True)  # another try finished first: the same numbers
        return json.loads((final / "summary.json").read_text())
    return summary


def run_name(cfg: RunConfig, variant: str = "") -> str:
    return f"{cfg.algo}{'_' + variant if variant else ''}_s{cfg.seed}"


# The face and pose features a study's learners can be trained under (RunConfig.renderer) and
# the tag their runs carry (A: none, so a study of A alone keeps its run names: td3_s0, ...).
TRAIN_RENDERERS = {"A": "", "B-noise": "bnoise", "B'-noise": "bpnoise"}


def check_train_renderers(renderers) -> tuple[str, ...]:
    """The renderers a study trains under, checked (StudyError: unknown, repeated or none)."""
    renderers = (renderers,) if isinstance(renderers, str) else tuple(renderers)
    unknown = [r for r in renderers if r not in TRAIN_RENDERERS]
    if unknown:
        raise StudyError(f"unknown training renderer {unknown[0]!r}; use {', '.join(TRAIN_RENDERERS)} (the rendered "
                         "conditions B and B' are evaluated by `ameca-sim robustness --renderer swap`)")
    if not renderers or len(set(renderers)) != len(renderers):
        raise StudyError(f"training renderers must be one or more of {', '.join(TRAIN_RENDERERS)} without repeats, "
                         f"got {list(renderers)}")
    return renderers


def study_label(algo: str, renderer: str, labelled: bool) -> str:
    """A study group's label: the learner ("PPO"), with its training renderer ("PPO (B-noise)")
    when the study names renderers (any but A alone)."""
    return f"{algo.upper()} ({renderer})" if labelled else algo.upper()


def study_runs(p: dict, algos=ALGOS, train_renderers=("A",)) -> dict[str, tuple[str, RunConfig]]:
    """The runs of a study with preset values ``p``: name -> (group label, RunConfig); every
    learner x seed under each training renderer, CEM budgeted in ``p["cem_generations"]``."""
    renderers = check_train_renderers(train_renderers)
    labelled = renderers != ("A",)
    common = {"episodes": int(p["episodes"]), "eval_every": int(p["eval_every"])}
    generations = p.get("cem_generations")
    runs = {}
    for renderer in renderers:
        for algo in algos:
            for s in p["seeds"]:
                cfg = RunConfig(algo=algo, seed=int(s), renderer=renderer, **common,
                                generations=int(generations) if algo == "cem" and generations is not None else None)
                runs[run_name(cfg, TRAIN_RENDERERS[renderer])] = (study_label(algo, renderer, labelled), cfg)
    return runs


def config_differences(run_dir: Path, cfg: RunConfig) -> list[str] | None:
    """The fields in which the run in ``run_dir`` was configured otherwise than ``cfg`` (None
    when it has no config.json)."""
    config = run_dir / "config.json"
    if not config.exists():
        return None
    try:
        saved = json.loads(config.read_text())["run"]
        if not isinstance(saved, dict):
            raise TypeError("run is not an object")
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise StudyError(f"{config}: unreadable ({type(error).__name__}); delete that run folder to redo it") from None
    expected = json.loads(json.dumps(asdict(cfg), default=str))
    # A field added since the run was made reads as its default (None) in the older config.
    return sorted(k for k in set(expected) | set(saved) if saved.get(k) != expected.get(k))


def finished_run(run_dir: Path, cfg: RunConfig) -> bool:
    """Whether ``run_dir`` holds this configuration's run, finished (StudyError: another one's)."""
    if not (run_dir / "summary.json").exists():
        return False
    changed = config_differences(run_dir, cfg)
    try:
        json.loads((run_dir / "summary.json").read_text())
    except (OSError, ValueError) as error:
        raise StudyError(f"{run_dir / 'summary.json'}: unreadable ({type(error).__name__}); delete that run folder "
                         "to redo it") from None
    if changed is None:
        raise StudyError(f"{run_dir} has a summary.json but no config.json; delete that run folder to redo it")
    if changed:
        raise StudyError(f"{run_dir} was made with a different configuration (differs in {changed}); "
                         "use another --out, or --overwrite to move the folder aside")
    return True


@contextmanager
def owned(out: Path, resume: bool, overwrite: bool, what: str, log=None):
    """``out`` claimed for this process (``twin.runfolder.claim``) for the block's duration."""
    from twin.runfolder import FolderError, claim

    try:
        lock = claim(out, resume=resume, overwrite=overwrite, what=what, log=log)
    except FolderError as error:
        raise StudyError(str(error)) from None
    try:
        yield lock
    finally:
        lock.release()


def _running(out: Path) -> list[tuple[str, float, float]]:
    """(run, done, total) of every run in progress, from their progress files."""
    found = []
    for path in (out / ATTEMPTS).glob("*/progress.json"):
        try:
            p = json.loads(path.read_text())
            found.append((str(p["run"]), float(p["done"]), float(p["total"])))
        except (OSError, ValueError, KeyError, TypeError):
            continue  # being written or just renamed away
    return found


def run_all(runs: dict[str, RunConfig], out: Path, jobs: int = 2, resume: bool = False,
            log: Callable[[str], None] | None = None, executor: str = "local", scheduler: str | None = None,
            progress: Callable[[int, int, str], None] | None = None) -> dict[str, dict]:
    """Run every configuration (name -> RunConfig) into ``out/runs/name``; returns name -> summary.
    The caller owns ``out`` (``owned``); ``executor``/``scheduler``: ``control.experiments.executors``.
    ``progress(done, total, slowest)`` follows the grid: runs finished and the slowest running run.

    A "best_constant" anchor is searched here, once per distinct environment set-up, and handed
    to the runs as numbers (the workers do not each repeat the search)."""
    from dataclasses import replace

    from control.experiments.executors import Task, TaskFailed, run_tasks
    from control.experiments.train import resolve_anchor

    runs = {name: replace(cfg, anchor=resolve_anchor(cfg)) if cfg.anchor == "best_constant" else cfg
            for name, cfg in runs.items()}
    out = Path(out)
    root = out / "runs"
    root.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(out / ATTEMPTS, ignore_errors=True)  # tries of a study that was stopped: redone from scratch
    todo, summaries = {}, {}
    for name, cfg in runs.items():
        run_dir = root / name
        if run_dir.exists() and any(run_dir.iterdir()):
            if not resume:
                raise StudyError(f"{run_dir} already exists; rerun with --resume to continue this study "
                                 "or choose another --out")
            if finished_run(run_dir, cfg):
                summaries[name] = json.loads((run_dir / "summary.json").read_text())
                if log:
                    log(f"{name}: finished earlier, kept")
                continue
            shutil.rmtree(run_dir)  # an unfinished run restarts from scratch: its seed fixes every number
        todo[name] = cfg

    def describe() -> str:
        running = [r for r in _running(out) if r[0] in todo and r[0] not in summaries]
        if not running:
            return ""
        name, done, total = min(running, key=lambda r: r[1] / max(r[2], 1.0))
        return f"slowest running: {name} {done:.0f}/{total:.0f} episodes"

    def done(name: str, summary: dict) -> None:
        summaries[name] = summary
        slowest = describe()
        if log:
            log(f"{name}: done in {summary['wall_s']} s ({len(summaries)}/{len(runs)})"
                + (f"; {slowest}" if slowest else ""))
        if progress:
            progress(len(summaries), len(runs), slowest)

    def tick() -> None:
        if progress:
            progress(len(summaries), len(runs), describe())

    if progress:
        progress(len(summaries), len(runs), "")
    tasks = [Task(name, run_task, (asdict(cfg), str(root), name)) for name, cfg in todo.items()]
    try:
        run_tasks(tasks, executor, jobs, scheduler, on_done=done, on_tick=tick, log=log)
    except TaskFailed as error:
        raise StudyError(f"{error} (finished runs are kept; rerun with --resume)") from None
    shutil.rmtree(out / ATTEMPTS, ignore_errors=True)  # every run is in runs/: what is left are dead tries
    return {name: summaries[name] for name in runs}


# --- statistics --------------------------------------------------------------------------------------


def mean_ci(values) -> tuple[float, float | None]:
    """Mean and the half-width of a 95 % Student-t interval (None below two values)."""
    from scipy import stats

    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], float)
    if x.size == 0:
        return float("nan"), None
    if x.size < 2:
        return float(x.mean()), None
    return float(x.mean()), float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))


def _fmt(mean: float, half: float | None, digits: int = 3) -> str:
    if not math.isfinite(mean):
        return "n/a"
    return f"{mean:.{digits}f}" if half is None else f"{mean:.{digits}f} ± {half:.{digits}f}"


def _eval_rows(run_dir: Path) -> list[dict]:
    with open(run_dir / "eval.csv", newline="") as f:
        return [{k: float(v) if v not in ("", None) else None for k, v in row.items()} for row in csv.DictReader(f)]


class Table:
    """A results table written as Markdown, CSV and LaTeX with the same cells."""

    def __init__(self, title: str, header: list[str], rows: list[list[str]]):
        self.title, self.header, self.rows = title, header, rows

    def markdown(self) -> str:
        lines = [f"| {' | '.join(self.header)} |", f"|{'|'.join('---' for _ in self.header)}|"]
        lines += [f"| {' | '.join(row)} |" for row in self.rows]
        return "\n".join(lines) + "\n"

    def csv(self) -> str:
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerow(self.header)
        writer.writerows(self.rows)
        return buffer.getvalue()

    def latex(self) -> str:
        def esc(text: str) -> str:
            return text.replace("±", r"$\pm$").replace("%", r"\%").replace("_", r"\_").replace("Δ", r"$\Delta$")

        lines = [r"\begin{tabular}{l" + "r" * (len(self.header) - 1) + "}", r"\toprule",
                 " & ".join(esc(h) for h in self.header) + r" \\", r"\midrule"]
        lines += [" & ".join(esc(c) for c in row) + r" \\" for row in self.rows]
        lines += [r"\bottomrule", r"\end{tabular}"]
        return "\n".join(lines) + "\n"

    def write(self, out: Path, stem: str) -> None:
        atomic_write_text(out / f"{stem}.md", f"**{self.title}**\n\n" + self.markdown())
        atomic_write_text(out / f"{stem}.csv", self.csv())
        atomic_write_text(out / f"{stem}.tex", self.latex())


def outcome_tables(groups: dict[str, list[dict]]) -> tuple[Table, Table]:
    """Key outcomes (Last / Δ of the summary metrics) and decision quality (LastN), one row per
    group (a learner or a variant), mean ± 95 % interval across its seeds."""
    header = ["Method", "Seeds"] + [f"{LABELS[m]} {k}" for m in SUMMARY_METRICS for k in ("Last", "Δ")]
    rows = []
    for group, summaries in groups.items():
        row = [group, str(len(summaries))]
        for m in SUMMARY_METRICS:
            for k in ("last_n", "delta"):
                row.append(_fmt(*mean_ci([s["metrics"][m][k] for s in summaries])))
        rows.append(row)
    key = Table("Key outcomes: LastN (final 120 evaluation steps) and Δ (last 35 minus first 35), mean ± 95 % CI "
                "across seeds", header, rows)
    header = ["Method", "Seeds"] + [LABELS[m] for m in DECISION_QUALITY]
    rows = [[group, str(len(summaries))] + [_fmt(*mean_ci([s["metrics"][m]["last_n"] for s in summaries]))
                                            for m in DECISION_QUALITY]
            for group, summaries in groups.items()]
    quality = Table("Decision quality over the final 120 evaluation steps, mean ± 95 % CI across seeds", header, rows)
    return key, quality


HELDOUT_EPISODES, HELDOUT_SEED = 512, 11


def heldout_outcomes(groups: dict[str, list[Path]], episodes: int = HELDOUT_EPISODES,
                     seed: int = HELDOUT_SEED) -> tuple[Table, Table]:
    """The key outcomes and decision quality of each group's final policies on held-out patients:
    every run's final policy plays the same ``episodes`` held-out episodes behind its turn manager
    (as trained); per-item means over the episodes, then mean ± 95 % interval across seeds."""
    from control.experiments.train import evaluate_round
    from control.interview.batched import BatchedInterviewEnv
    from control.learners.common import load_learner
    from control.learners.turn_manager import TurnManager

    values: dict[str, dict[str, list[float]]] = {}
    for group, run_dirs in groups.items():
        for run_dir in run_dirs:
            saved = json.loads((run_dir / "config.json").read_text())
            env_opts = {k: v for k, v in saved["environment"].items() if k != "modality_dropout"}
            env = BatchedInterviewEnv(episodes, split="heldout", **env_opts)
            rows = evaluate_round(load_learner(run_dir / "final.pt"), env, seed, TurnManager(enabled=saved["run"]["ua"]))
            v = values.setdefault(group, {})
            for m in SUMMARY_METRICS + DECISION_QUALITY:
                v.setdefault(m, []).append(float(np.mean([r[m] for r in rows])))
    header = ["Method", "Seeds"] + [LABELS[m] for m in SUMMARY_METRICS]
    rows = [[g, str(len(v["reward"]))] + [_fmt(*mean_ci(v[m])) for m in SUMMARY_METRICS] for g, v in values.items()]
    key = Table(f"Key outcomes of the final policies on held-out patients ({episodes} episodes, the same for every "
                "run; per-item means), mean ± 95 % CI across seeds", header, rows)
    header = ["Method", "Seeds"] + [LABELS[m] for m in DECISION_QUALITY]
    rows = [[g, str(len(v["reward"]))] + [_fmt(*mean_ci(v[m])) for m in DECISION_QUALITY] for g, v in values.items()]
    quality = Table(f"Decision quality of the final policies on held-out patients ({episodes} episodes), mean ± 95 % "
                    "CI across seeds", header, rows)
    return key, quality


# --- figures ------------------------------------------------------------------------------------


def _curves(run_dirs: list[Path], column: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per evaluation round: episodes, mean and 95 % half-width across runs of ``column``
    (the round's episode return, or the mean of a per-step metric)."""
    per_run = []
    for run_dir in run_dirs:
        rows = _eval_rows(run_dir)
        rounds = sorted({r["episodes_done"] for r in rows})
        if column == "episode_return":
            values = [next(r["episode_return"] for r in rows if r["episodes_done"] == e and r.get("episode_return")
                           is not None) for e in rounds]
        else:
            values = [np.mean([r[column] for r in rows if r["episodes_done"] == e]) for e in rounds]
        per_run.append((rounds, values))
    length = min(len(r) for r, _ in per_run)
    episodes = np.array(per_run[0][0][:length])
    stacked = np.array([v[:length] for _, v in per_run])
    stats = [mean_ci(stacked[:, i]) for i in range(length)]
    return episodes, np.array([m for m, _ in stats]), np.array([h or 0.0 for _, h in stats])


def figures(groups: dict[str, list[Path]], summaries: dict[str, list[dict]], out: Path, prefix: str = "",
            baselines: dict[str, float] | None = None) -> list[str]:
    """Learning curves (with optional horizontal ``baselines``: name -> return on the same
    evaluation patients), core metrics over training, Δ bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    curves = {group: {column: _curves(dirs, column) for column in ("episode_return", "coverage", "rapport", "balance",
                                                                   "pace")} for group, dirs in groups.items()}
    # budgets far apart (CEM counts generations of 1 024 episodes): a symmetric log axis, linear
    # up to the first evaluation, so the shorter runs' curves are not squeezed against the origin
    ends = [c["episode_return"][0][-1] for c in curves.values() if c["episode_return"][0].size]
    firsts = [x[x > 0].min() for x in (c["episode_return"][0] for c in curves.values()) if (x > 0).any()]
    log_x = bool(ends) and bool(firsts) and min(ends) > 0 and max(ends) > 3 * min(ends)
    xlabel = "training episodes (symmetric log scale)" if log_x else "training episodes"

    def scale(ax) -> None:
        if log_x:
            ax.set_xscale("symlog", linthresh=float(min(firsts)))

    fig, ax = plt.subplots(figsize=(6.4, 4))
    for group in groups:
        x, m, h = curves[group]["episode_return"]
        ax.plot(x, m, label=group)
        ax.fill_between(x, m - h, m + h, alpha=0.2)
    for k, (name, value) in enumerate((baselines or {}).items()):
        ax.axhline(value, color="0.3", ls=("--", ":", "-.")[k % 3], lw=1, label=name)
    scale(ax)
    ax.set(xlabel=xlabel, ylabel="evaluation return (25 steps)", title="Learning curves (mean ± 95 % CI)")
    ax.legend()
    fig.tight_layout()
    atomic_save_figure(fig, out / f"{prefix}learning_curves.png")
    written.append(f"{prefix}learning_curves.png")

    fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
    for ax, metric in zip(axes.flat, ("coverage", "rapport", "balance", "pace")):
        for group in groups:
            x, m, h = curves[group][metric]
            ax.plot(x, m, label=group)
            ax.fill_between(x, m - h, m + h, alpha=0.2)
        scale(ax)
        ax.set(title=LABELS[metric], xlabel=xlabel)
    axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    atomic_save_figure(fig, out / f"{prefix}core_metrics.png")
    written.append(f"{prefix}core_metrics.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    width = 0.8 / max(len(summaries), 1)
    for k, (group, runs) in enumerate(summaries.items()):
        stats = [mean_ci([s["metrics"][m]["delta"] for s in runs]) for m in SUMMARY_METRICS]
        ax.bar(np.arange(len(SUMMARY_METRICS)) + k * width, [s[0] for s in stats], width,
               yerr=[s[1] or 0.0 for s in stats], capsize=3, label=group)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks(np.arange(len(SUMMARY_METRICS)) + width * (len(summaries) - 1) / 2,
                  [LABELS[m] for m in SUMMARY_METRICS])
    ax.set(ylabel="Δ (last 35 − first 35 evaluation steps)", title="Change over training (mean ± 95 % CI)")
    ax.legend()
    fig.tight_layout()
    atomic_save_figure(fig, out / f"{prefix}delta_bars.png")
    written.append(f"{prefix}delta_bars.png")
    return written


# --- the three commands ----------------------------------------------------------------------------


def _base(preset: str, **overrides) -> tuple[dict, dict]:
    if preset not in PRESETS:
        raise StudyError(f"unknown preset {preset!r}; use one of {sorted(PRESETS)}")
    p = dict(PRESETS[preset])
    for key, value in overrides.items():
        if value is not None:
            p[key] = value
    common = {"episodes": int(p["episodes"]), "eval_every": int(p["eval_every"])}
    return p, common


def study(out: str | Path, preset: str = "quick", jobs: int = 2, resume: bool = False, algos=ALGOS,
          seeds=None, episodes: int | None = None, log: Callable[[str], None] | None = None,
          overwrite: bool = False, executor: str = "local", scheduler: str | None = None,
          progress: Callable[[int, int, str], None] | None = None, train_renderers=None,
          cem_generations: int | None = None) -> dict:
    """The three learners over the preset's seeds; writes the tables and figures into ``out``.

    ``episodes`` overrides the preset's episodes (TD3, PPO), ``cem_generations`` its CEM
    generations. ``train_renderers`` (None: the preset's, quick A, paper A and B-noise): every
    learner x seed is trained under each of these face and pose feature conditions (A; B-noise,
    B'-noise: the perception-error model); runs under A keep
    their names (``td3_s0``), the others carry the renderer (``td3_bnoise_s0``), and with any but
    A alone the tables and the paired comparison label each group with its training renderer
    ("PPO (B-noise)", "PPO (B-noise) seed 0"). The held-out tables evaluate every run under the
    features it was trained under; the paired comparison plays every policy on the same episodes
    under A, under B-noise and under each other training renderer (one table per condition)."""
    out = Path(out)
    if cem_generations is not None and (isinstance(cem_generations, bool) or int(cem_generations) != cem_generations
                                        or cem_generations < 1):
        raise StudyError(f"cem_generations must be a whole number >= 1, got {cem_generations!r}")
    p, common = _base(preset, episodes=episodes, seeds=seeds, cem_generations=cem_generations)
    for algo in algos:
        if algo not in ALGOS:
            raise StudyError(f"unknown learner {algo!r}; use {ALGOS}")
    renderers = check_train_renderers(p.get("train_renderers", ("A",)) if train_renderers is None else train_renderers)
    grid = study_runs(p, algos, renderers)
    runs = {name: cfg for name, (_, cfg) in grid.items()}
    label_of = {name: label for name, (label, _) in grid.items()}
    labels = list(dict.fromkeys(label_of.values()))  # renderer-major, then learner: the grid's order
    # the paired comparison's feature conditions: always A and the perception-error model, and any other
    # a learner was trained under
    conditions = tuple(dict.fromkeys(("A", "B-noise", *renderers)))
    check_executor(executor, scheduler)
    with owned(out, resume, overwrite, "study", log):
        summaries = run_all(runs, out, jobs, resume, log, executor, scheduler, progress)
        cem = [c for c in runs.values() if c.algo == "cem"]
        atomic_write_text(out / "study.json", json.dumps(
            {"preset": preset, "runs": sorted(runs), **common, "seeds": list(p["seeds"]),
             "train_renderers": list(renderers), "groups": {g: [n for n in runs if label_of[n] == g] for g in labels},
             **({"cem_generations": cem[0].generations, "cem_episodes": cem[0].episodes} if cem else {}),
             "paired_conditions": list(conditions)}, indent=2))
        by_algo = {g: [summaries[n] for n in runs if label_of[n] == g] for g in labels}
        dirs = {g: [out / "runs" / n for n in runs if label_of[n] == g] for g in labels}
        key, quality = outcome_tables(by_algo)
        key.title = "Learning curves (evaluation rounds on training patients): " + key.title
        quality.title = "Learning curves (evaluation rounds on training patients): " + quality.title
        key.write(out, "key_outcomes")
        quality.write(out, "decision_quality")
        held_key, held_quality = heldout_outcomes(dirs, int(p["heldout_episodes"]))
        held_key.write(out, "heldout_outcomes")
        held_quality.write(out, "heldout_decision_quality")
        written = figures(dirs, by_algo, out)
        # every final policy on the same held-out episodes, beside the best constant, the refit rules and
        # the privileged reference
        from control.closed_loop.session import policy_from
        from control.experiments import paired

        policy_name = {n: f"{label_of[n]} seed {c.seed}" for n, c in runs.items()}
        policies = {policy_name[n]: policy_from(str(out / "runs" / n / "final.pt")) for n in runs}
        seeds_of = {g: [policy_name[n] for n in runs if label_of[n] == g] for g in labels}
        comparison = paired.compare(policies, int(p["paired_episodes"]), 0, int(p["constant_episodes"]),
                                    progress=log, groups=seeds_of, conditions=conditions)
        paired.write(comparison, out)
        groups = {g: [policies[name] for name in names] for g, names in seeds_of.items()}
        effects = paired.rule_effects(groups, int(p["paired_episodes"]), 0, progress=log)
        if effects:
            atomic_write_text(out / "turn_manager_effects.json", json.dumps(effects, indent=1, allow_nan=False) + "\n")
            atomic_write_text(out / "turn_manager_effects.md", paired.rule_effects_markdown(effects, int(p["paired_episodes"])))
        timing = {n: s["wall_s"] for n, s in summaries.items()}
        atomic_write_text(out / "timing.json", json.dumps(timing, indent=2))  # wall times vary; kept out of the tables
        return {"key_outcomes": key, "decision_quality": quality, "heldout_outcomes": held_key,
                "heldout_decision_quality": held_quality, "figures": written, "summaries": summaries,
                "paired": comparison, "turn_manager_effects": effects}


def ablate(out: str | Path, preset: str = "quick", jobs: int = 2, resume: bool = False, seeds=None,
           episodes: int | None = None, algo: str = "td3", log: Callable[[str], None] | None = None,
           overwrite: bool = False, executor: str = "local", scheduler: str | None = None,
           progress: Callable[[int, int, str], None] | None = None) -> dict:
    """Ours and each of CF, UA, TR, XF, PR removed (one at a time), for ``algo``."""
    out = Path(out)
    p, common = _base(preset, episodes=episodes, seeds=seeds)
    variants = {"ours": {}, **{f"-{k}": v for k, v in ABLATIONS.items()}}
    runs = {}
    for variant, switch in variants.items():
        for s in p["seeds"]:
            cfg = RunConfig(algo=algo, seed=int(s), **common, **switch)
            runs[run_name(cfg, "ours" if variant == "ours" else "no" + variant[1:])] = cfg
    check_executor(executor, scheduler)
    with owned(out, resume, overwrite, "study", log):
        summaries = run_all(runs, out, jobs, resume, log, executor, scheduler, progress)
        groups = {}
        for variant in variants:
            tag = "ours" if variant == "ours" else "no" + variant[1:]
            label = f"{algo.upper()} (ours)" if variant == "ours" else f"{algo.upper()} {variant}"
            groups[label] = [summaries[n] for n in runs if n.startswith(f"{algo}_{tag}_s")]
        key, quality = outcome_tables(groups)
        key.title = "Ablations (one component removed at a time), learning curves on training patients: " + key.title
        key.write(out, "ablation_outcomes")
        quality.write(out, "ablation_decision_quality")
        tags = {label: ("ours" if label.endswith("(ours)") else "no" + label.split(" -")[1]) for label in groups}
        held_key, held_quality = heldout_outcomes(
            {label: [out / "runs" / n for n in runs if n.startswith(f"{algo}_{tag}_s")] for label, tag in tags.items()},
            int(p["heldout_episodes"]))
        held_key.title = "Ablations: " + held_key.title
        held_key.write(out, "ablation_heldout_outcomes")
        held_quality.write(out, "ablation_heldout_decision_quality")
        # every variant's final policies on the same held-out episodes (PR is left out: its policies
        # were trained for a robot that hears no prosody, so the prosody environment is not theirs)
        from control.closed_loop.session import policy_from
        from control.experiments import paired

        policies = {f"{algo.upper()} {'(ours)' if n.split('_')[1] == 'ours' else '-' + n.split('_')[1][2:].upper()} "
                    f"seed {c.seed}": policy_from(str(out / "runs" / n / "final.pt")) for n, c in runs.items() if c.pr}
        comparison = paired.compare(policies, int(p["paired_episodes"]), 0, int(p["constant_episodes"]), progress=log)
        paired.write(comparison, out)
        return {"key_outcomes": key, "decision_quality": quality, "summaries": summaries, "paired": comparison}


ROBUST_DROPOUT = (0.0, 0.2, 0.4)
ROBUST_PHQ8_CUTS = (5, 10, 15, 20)
ROBUST_PCLC_CUTS = tuple(range(44, 51))


def evaluate_checkpoint(path: Path, observation: str, episodes: int, seed: int, split: str = "train",
                        modality_dropout: float = 0.0, ua: bool = True, pr: bool = True, tr: bool = True) -> dict:
    """Mean return and per-episode screening totals of a checkpoint's deterministic policy on
    ``episodes`` fresh patients-episodes of ``split``."""
    from control.experiments.train import play_first_episodes
    from control.interview.batched import BatchedInterviewEnv
    from control.learners.common import load_learner
    from control.learners.turn_manager import TurnManager

    learner = load_learner(path)
    env = BatchedInterviewEnv(episodes, observation=observation, split=split, modality_dropout=modality_dropout,
                              prosody=pr, drop_rapport_reward=not tr)
    total, _, final, start = play_first_episodes(env, lambda obs: learner.act(obs, explore=False), seed,
                                                 TurnManager(enabled=ua), learner.uncertainty)
    return {"return": total, "patients": start["patient_index"], "phq8_map": final["phq8_map_total"],
            "phq8_true": final["phq8_true_total"], "pclc_map": final["pclc_map_total"],
            "pclc_true": final["pclc_true_total"], "phq8_complete": np.asarray(final["phq8_complete"], bool),
            "pclc_complete": np.asarray(final["pclc_complete"], bool)}


def screening_accuracy(mapped: np.ndarray, true: np.ndarray, complete: np.ndarray, cut: int) -> list[float]:
    """Agreement with the true screen at ``cut``, over the episodes whose instrument is complete
    (no verdict on an instrument a crisis cut short; none complete: no figure)."""
    complete = np.asarray(complete, bool)
    if not complete.any():
        return []
    return [float(np.mean(((mapped >= cut) == (true >= cut))[complete]))]


def check_run_configs(run_dirs) -> None:
    """Every run's config.json holds what an evaluation of its final policy reads (StudyError,
    one line, before any worker starts)."""
    for run_dir in run_dirs:
        try:
            saved = json.loads((Path(run_dir) / "config.json").read_text())
            _ = [saved["run"][k] for k in ("algo", "ua", "pr", "tr")], saved["environment"]["observation"]
        except (OSError, ValueError, KeyError, TypeError):
            raise StudyError(f"{Path(run_dir) / 'config.json'}: missing or incomplete (run, environment)") from None


def robust_task(run_dir: str, episodes: int, seed: int) -> dict[str, list]:
    """One run's final policy under each dropout level and at each cutpoint (a grid task)."""
    from control.experiments.executors import prepare_worker

    prepare_worker()
    run_dir = Path(run_dir)
    saved = json.loads((run_dir / "config.json").read_text())
    cfg, env_opts = saved["run"], saved["environment"]
    r: dict[str, list] = {}
    common = {"observation": env_opts["observation"], "episodes": episodes, "ua": cfg["ua"], "pr": cfg["pr"],
              "tr": cfg["tr"]}
    for p in ROBUST_DROPOUT:
        ev = evaluate_checkpoint(run_dir / "final.pt", seed=seed, split="heldout", modality_dropout=p, **common)
        r[f"dropout {p:g}"] = [float(ev["return"].mean())]
        if p == 0.0:
            for cut in ROBUST_PHQ8_CUTS:
                r[f"PHQ-8 ≥ {cut}"] = screening_accuracy(ev["phq8_map"], ev["phq8_true"], ev["phq8_complete"], cut)
            for cut in ROBUST_PCLC_CUTS:
                r[f"PCL-C ≥ {cut}"] = screening_accuracy(ev["pclc_map"], ev["pclc_true"], ev["pclc_complete"], cut)
            r["_heldout_patients"] = [int(i) for i in ev["patients"]]
    return r


@contextmanager
def owned_outputs(out: Path, study_dir: Path, marker: str, stems: tuple[str, ...], overwrite: bool, log=None,
                  inputs=()):
    """The outputs of an evaluation of a finished study (``marker`` and ``stems``.*), written into
    the study's own folder (locked meanwhile: no study writes it at the same time) or into another
    ``out`` (claimed). A finished evaluation is refused unless ``overwrite``, which first moves
    its files aside (into ``replaced-DATE/`` in the study folder)."""
    import datetime

    from twin.runfolder import FolderError, FolderLock, claim

    try:
        if out.resolve() != study_dir.resolve():
            lock = claim(out, overwrite=overwrite, what="finished table", log=log, resumable=False,
                         inputs=(study_dir, *inputs))
        else:
            lock = FolderLock(out).acquire()
    except FolderError as error:
        raise StudyError(str(error)) from None
    try:
        if (out / marker).exists():
            if not overwrite:
                raise StudyError(f"{out / marker} exists: a finished table is never overwritten; pick another --out "
                                 "or --overwrite to move it aside")
            aside = out / f"replaced-{datetime.datetime.now().strftime('%Y%m%d-%H%M%S')}"
            aside.mkdir(exist_ok=True)
            for path in sorted(out.iterdir()):
                if path.is_file() and (path.name == marker or path.name.split(".")[0] in stems):
                    path.rename(aside / path.name)
            if log:
                log(f"{out}: the earlier {marker} and its tables were moved aside to {aside}")
        yield lock
    finally:
        lock.release()


def robustness(study_dir: str | Path, out: str | Path | None = None, episodes: int = 256, seed: int = 7,
               log: Callable[[str], None] | None = None, jobs: int = 2, executor: str = "local",
               scheduler: str | None = None, overwrite: bool = False,
               progress: Callable[[int, int, str], None] | None = None) -> dict:
    """Evaluate a finished study's final checkpoints on held-out patients under modality dropout and
    at other screening cutpoints (no retraining; every run meets the same episodes); tables into
    ``out`` (default: the study). One task per run, on ``executor``."""
    from control.experiments.executors import Task, TaskFailed, run_tasks

    study_dir = Path(study_dir)
    out = Path(out) if out is not None else study_dir
    check_executor(executor, scheduler)
    run_dirs = sorted(d for d in (study_dir / "runs").glob("*_s*") if (d / "final.pt").exists())
    if not run_dirs:
        raise StudyError(f"{study_dir} has no finished runs (runs/*/final.pt); run `ameca-sim study` first")
    check_run_configs(run_dirs)
    with owned_outputs(out, study_dir, "robustness.json", ("robustness_returns", "robustness_cutpoints"),
                       overwrite, log):
        finished: dict[str, dict] = {}

        def done(name: str, r: dict) -> None:
            finished[name] = r
            if log:
                log(f"robustness: {name} evaluated ({len(finished)}/{len(run_dirs)})")
            if progress:
                progress(len(finished), len(run_dirs), "")

        tasks = [Task(d.name, robust_task, (str(d), int(episodes), int(seed))) for d in run_dirs]
        try:
            run_tasks(tasks, executor, jobs, scheduler, on_done=done, log=log)
        except TaskFailed as error:
            raise StudyError(f"robustness: {error}") from None
        results: dict[str, dict[str, list]] = {}
        # a study's runs (<algo>_s<k>, or <algo>_<renderer tag>_s<k> when trained under another
        # renderer) are grouped by learner and training renderer, as the study labels them
        trained = {}
        for run_dir in run_dirs:
            run = json.loads((run_dir / "config.json").read_text())["run"]
            renderer = run.get("renderer") or "A"
            tag = TRAIN_RENDERERS.get(renderer)
            if tag is not None and run_dir.name == f"{run['algo']}{'_' + tag if tag else ''}_s{run.get('seed')}":
                trained[run_dir] = (run["algo"], renderer)
        labelled = any(renderer != "A" for _, renderer in trained.values())
        for run_dir in run_dirs:  # in the runs' order, whichever finished first
            if run_dir in trained:
                group = study_label(*trained[run_dir], labelled)
            elif run_dir.name.count("_") == 1:
                group = json.loads((run_dir / "config.json").read_text())["run"]["algo"].upper()
            else:
                group = run_dir.name.rsplit("_s", 1)[0]
            r = results.setdefault(group, {})
            for key, values in finished[run_dir.name].items():
                r.setdefault(key, []).extend(values)
        return _robustness_tables(results, out, episodes, seed)


def _robustness_tables(results: dict, out: Path, episodes: int, seed: int) -> dict:
    conditions = [f"dropout {p:g}" for p in ROBUST_DROPOUT]
    rows = [[g, str(len(r[conditions[0]]))] + [_fmt(*mean_ci(r[c])) for c in conditions] for g, r in results.items()]
    returns = Table(f"Evaluation return (one interview) on held-out patients under sensor dropout, {episodes} episodes "
                    "per run (the same for every run), mean ± 95 % CI across seeds", ["Method", "Seeds"] + conditions,
                    rows)
    cuts = [f"PHQ-8 ≥ {c}" for c in ROBUST_PHQ8_CUTS] + [f"PCL-C ≥ {c}" for c in ROBUST_PCLC_CUTS]
    rows = [[g, str(len(r[cuts[0]]))] + [_fmt(*mean_ci(r[c]), digits=3) for c in cuts] for g, r in results.items()]
    screening = Table("Screening accuracy (MAP totals vs truth, complete instruments only) on held-out patients at "
                      "other cutpoints, mean ± 95 % "
                      "CI across seeds",
                      ["Method", "Seeds"] + cuts, rows)
    ranking = {c: sorted(results, key=lambda g: -np.mean(results[g][c])) for c in conditions}
    returns.write(out, "robustness_returns")
    screening.write(out, "robustness_cutpoints")
    atomic_write_text(out / "robustness.json", json.dumps({"ranking": ranking, "episodes": episodes, "seed": seed,
                                                       "values": {g: {c: v for c, v in r.items()
                                                                      if not c.startswith("_")}
                                                                  for g, r in results.items()}}, indent=2))
    return {"returns": returns, "cutpoints": screening, "ranking": ranking, "results": results}


# --- the wear / rapport trade-off ------------------------------------------------------------------

TRADEOFF_WEIGHTS = (0.0, 0.3, 0.6, 0.9)


def _tradeoff_episodes(act, observation: str, episodes: int, seed: int, hardware_weight: float,
                       manager=None, uncertainty=None) -> dict[str, np.ndarray]:
    """Per episode: mean rapport and coverage over the items asked, the wear surrogate's life used
    by the interview, and the return under the run's 11-metric reward."""
    from control.experiments.train import play_first_episodes
    from control.interview.batched import BatchedInterviewEnv

    env = BatchedInterviewEnv(episodes, observation=observation, hardware_weight=hardware_weight)
    total, steps, _, _ = play_first_episodes(env, act, seed, manager, uncertainty)
    asked = sum(active for _, _, active in steps)
    return {"rapport": sum(info["rapport"] * active for _, info, active in steps) / asked,
            "coverage": sum(info["coverage"] * active for _, info, active in steps) / asked,
            "wear": sum(info["wear_cost"] * active for _, info, active in steps), "return": total}


def _twin_wear(controller, sessions: int, seed: int) -> float:
    """Mean life used per closed-loop interview on the nominal twin (the surrogate's check)."""
    used = []
    for k in range(sessions):
        result = controller.session(seed=seed + k).run()
        used.append(sum(step["life_used"] for step in result["steps"]))
    return float(np.mean(used))


def tradeoff(out: str | Path, weights=TRADEOFF_WEIGHTS, algos=ALGOS, seeds=(0,), episodes: int = 1000,
             eval_every: int = 100, jobs: int = 2, resume: bool = False, eval_episodes: int = 256,
             twin_sessions: int = 2, seed: int = 7, log: Callable[[str], None] | None = None,
             overwrite: bool = False, executor: str = "local", scheduler: str | None = None,
             progress: Callable[[int, int, str], None] | None = None) -> dict:
    """Each learner trained at each hardware weight w_hw (the share of the preference given to
    the hardware-economy metric), then its final policy evaluated on the same ``eval_episodes``
    patients-episodes: rapport and coverage against wear per interview (the surrogate, and the
    twin over ``twin_sessions`` closed-loop interviews per run). The rule and reference policies
    are the fixed points of comparison. Writes ``tradeoff.{md,csv,tex}``, ``tradeoff.png`` and
    ``tradeoff.json``."""
    from control.closed_loop.session import policy_from
    from control.interview.reference import reference_action
    from control.learners.common import load_learner
    from control.learners.turn_manager import TurnManager
    from dialogue.turns import RULE_ACTION

    out = Path(out)
    if not 0 <= twin_sessions <= eval_episodes:
        raise StudyError(f"twin_sessions must be in 0..eval_episodes ({eval_episodes}), got {twin_sessions}")
    weights = [float(w) for w in weights]  # each checked by RunConfig below, before any run starts
    for algo in algos:
        if algo not in ALGOS:
            raise StudyError(f"unknown learner {algo!r}; use {ALGOS}")
    runs = {}
    for algo in algos:
        for w in weights:
            for s in seeds:
                # started at the best constant searched under this weight: the reference rule
                # knows nothing of wear, and a policy held near it would trade none
                cfg = RunConfig(algo=algo, seed=int(s), episodes=int(episodes), eval_every=int(eval_every),
                                hardware_weight=w, anchor="best_constant")
                runs[run_name(cfg, f"hw{w:g}")] = cfg
    check_executor(executor, scheduler)
    with owned(out, resume, overwrite, "study", log):
        summaries = run_all(runs, out, jobs, resume, log, executor, scheduler, progress)
        points: dict[str, dict[float, list[dict]]] = {}
        for name, cfg in runs.items():
            path = out / "runs" / name / "final.pt"
            learner = load_learner(path)
            observation = cfg.observation  # every learner reads its run's layout (CEM: vector, κ and history)
            ev = _tradeoff_episodes(lambda obs, learner=learner: learner.act(obs, explore=False), observation,
                                    eval_episodes, seed,
                                    cfg.hardware_weight, TurnManager(enabled=cfg.ua), learner.uncertainty)
            point = {k: float(v.mean()) for k, v in ev.items()}
            if twin_sessions > 0:  # session k plays the patient and draws of evaluation episode k
                point["twin_wear"] = _twin_wear(policy_from(str(path)), twin_sessions, seed)
                point["surrogate_wear_same"] = float(ev["wear"][:twin_sessions].mean())
            points.setdefault(cfg.algo.upper(), {}).setdefault(cfg.hardware_weight, []).append(point)
            if log:
                log(f"tradeoff: {name} evaluated (wear {1e6 * point['wear']:.1f} ppm per interview, "
                    f"rapport {point['rapport']:.3f})")
        rule = RULE_ACTION.to_array()
        baselines = {}
        for label, act in (("rule", lambda obs: np.tile(rule, (len(obs), 1))), ("reference", reference_action)):
            ev = _tradeoff_episodes(act, "vector", eval_episodes, seed, 0.0)
            point = {k: float(v.mean()) for k, v in ev.items()}
            if twin_sessions > 0:
                point["twin_wear"] = _twin_wear(policy_from(label), twin_sessions, seed)
                point["surrogate_wear_same"] = float(ev["wear"][:twin_sessions].mean())
            baselines[label] = point

        header = ["Method", "w_hw", "Seeds", "Rapport", "Coverage", "Wear / interview (ppm, surrogate)"]
        if twin_sessions > 0:
            header.append(f"Twin / surrogate wear, first {twin_sessions} episodes")
        header.append("Return (its own reward)")

        def cells(pts: list[dict]) -> list[str]:
            row = [_fmt(*mean_ci([p["rapport"] for p in pts])), _fmt(*mean_ci([p["coverage"] for p in pts])),
                   _fmt(*mean_ci([1e6 * p["wear"] for p in pts]), digits=2)]
            if twin_sessions > 0:
                row.append(_fmt(*mean_ci([p["twin_wear"] / p["surrogate_wear_same"] for p in pts]), digits=3))
            return row + [_fmt(*mean_ci([p["return"] for p in pts]))]

        rows = [[algo, f"{w:g}", str(len(pts))] + cells(pts) for algo, by_w in points.items() for w, pts in by_w.items()]
        rows += [[label, "-", "-"] + cells([p]) for label, p in baselines.items()]
        table = Table(f"Wear against rapport and coverage: each learner trained at hardware weight w_hw, "
                      f"{episodes} episodes; final policies on the same {eval_episodes} episodes; wear = life used "
                      f"per interview in parts per million, summed over the actuators (mean ± 95 % CI across seeds)",
                      header, rows)
        table.write(out, "tradeoff")
        _tradeoff_figure(points, baselines, out / "tradeoff.png")
        atomic_write_text(out / "tradeoff.json", json.dumps(
            {"weights": weights, "episodes": episodes, "eval_episodes": eval_episodes, "seed": seed,
             "twin_sessions": twin_sessions, "points": {a: {f"{w:g}": p for w, p in by_w.items()}
                                                        for a, by_w in points.items()},
             "baselines": baselines}, indent=2))
        timing = {n: s["wall_s"] for n, s in summaries.items()}
        atomic_write_text(out / "timing.json", json.dumps(timing, indent=2))
        return {"table": table, "points": points, "baselines": baselines, "summaries": summaries}


def _tradeoff_figure(points: dict, baselines: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, metric in zip(axes, ("rapport", "coverage")):
        for algo, by_w in points.items():
            ws = sorted(by_w)
            x = [np.mean([1e6 * p["wear"] for p in by_w[w]]) for w in ws]
            y = [np.mean([p[metric] for p in by_w[w]]) for w in ws]
            line, = ax.plot(x, y, marker="o", label=algo)
            for xi, yi, w in zip(x, y, ws):
                ax.annotate(f"{w:g}", (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=7,
                            color=line.get_color())
        for (label, p), marker in zip(baselines.items(), ("s", "D")):
            ax.plot(1e6 * p["wear"], p[metric], marker, color="0.2", label=label)
        ax.set(xlabel="wear per interview (ppm of service life, surrogate)", ylabel=f"{metric} (mean over items)",
               title=f"{metric.capitalize()} against wear (labels: w_hw)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    atomic_save_figure(fig, path)
