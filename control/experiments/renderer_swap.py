"""The renderer swap: a finished study's policies, trained on condition A (a perfect reader of the
patient's frames), evaluated on the same held-out episodes with those features perceived from frames
rendered from the robot's eye (B: the extractor's training appearances; B′: appearances and a
dimmer room it never saw), and optionally from the perception-error model (B-noise, B′-noise:
no rendering). ``control.interview.perceived`` says what a frame shows and what is read from it.

Per policy and condition: the mean return and decision-quality figures (wasted wait, overlap,
interruptions, backchannel precision, clarifications, screening accuracy, κ of the face channel),
the paired difference from A with a 95 % interval clustered by patient, and the ranking of the
policies with the paired difference between each adjacent pair. Writes ``renderer_swap.{md,csv,
tex,json,png}``; a finished table is never overwritten.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from control.interview.perceived import CONDITIONS

DEFAULT_CONDITIONS = ("A", "B-perfect", "B", "B'", "B-noise")
# Equivalence margin on the mean return (docs/renderer_swap_protocol.md, fixed before the run):
# "stable" only where the whole 90 % interval of Δ lies inside ±MARGIN.
MARGIN = 0.15
# Controls that are not learned, played with the turn manager on the same episodes.
CONTROLS = {"reactive rule": "reactive", "reference rule (20-D)": "reference"}
CONTROL_PREFIX = "rule:"
QUALITY = ("wasted_wait_s", "overlap_s", "interruption_rate", "backchannel_precision", "clarification_rate",
           "phq8_correct", "kappa_face")


def evaluate(run_dir: str, condition: str, episodes: int, seed: int, voicings: str | None = None) -> dict:
    """One policy on ``episodes`` held-out first episodes under ``condition``: per-episode return
    and decision-quality figures (a grid task: one torch thread, off-screen GL). ``voicings``: a
    folder the answers' espeak-ng voicings are cached in, shared by the tasks."""
    from control.experiments.executors import prepare_worker

    prepare_worker()
    from control.experiments.train import play_first_episodes
    from control.interview.batched import BatchedInterviewEnv
    from control.interview.perceived import hearer, perceiver
    from control.learners.common import load_learner
    from control.learners.turn_manager import TurnManager

    start = time.perf_counter()
    if str(run_dir).startswith(CONTROL_PREFIX):  # a hand rule, not a trained run
        from control.interview.reference import reactive_reference_action, reference_action

        rule = str(run_dir)[len(CONTROL_PREFIX):]
        act, observation = {"reactive": (reactive_reference_action, "dict"), "reference": (reference_action, "vector")}[rule]
        env = BatchedInterviewEnv(episodes, observation=observation, split="heldout")
        manager, uncertainty = TurnManager(), None
    else:
        run_dir = Path(run_dir)
        saved = json.loads((run_dir / "config.json").read_text())
        cfg, env_opts = saved["run"], saved["environment"]
        learner = load_learner(run_dir / "final.pt")
        env = BatchedInterviewEnv(episodes, observation=env_opts["observation"], split="heldout", prosody=cfg["pr"],
                                  drop_rapport_reward=not cfg["tr"])

        def act(obs):
            return learner.act(obs, explore=False)

        manager, uncertainty = TurnManager(enabled=cfg["ua"]), learner.uncertainty
    hook = perceiver(condition)
    env.core.perceive = hook
    env.core.hear = hearer(condition, cache_dir=voicings)
    try:
        total, steps, final, begin = play_first_episodes(env, act, seed, manager, uncertainty)
    finally:
        if hook is not None and hasattr(hook.readings, "close"):
            hook.readings.close()
    n = env.num_envs
    asked = np.zeros(n)
    sums = {k: np.zeros(n) for k in ("wasted_wait_s", "overlap_s", "interrupted", "clarification", "kappa_face")}
    bcs, good = np.zeros(n), np.zeros(n)
    for _, info, active in steps:
        a = active.astype(float)
        asked += a
        sums["wasted_wait_s"] += a * info["wasted_wait_s"]
        sums["overlap_s"] += a * info["overlap_s"]
        sums["interrupted"] += a * info["interrupted"]
        sums["clarification"] += a * info["clarification"]
        sums["kappa_face"] += a * np.asarray(info["kappa"])[:, 1]
        bcs += a * info["backchannels"]
        good += a * info["good_backchannels"]
    asked = np.maximum(asked, 1.0)
    out = {"return": total, "patients": begin["patient_index"],
           "wasted_wait_s": sums["wasted_wait_s"] / asked, "overlap_s": sums["overlap_s"] / asked,
           "interruption_rate": sums["interrupted"] / asked, "clarification_rate": sums["clarification"] / asked,
           "backchannel_precision": np.where(bcs > 0, good / np.maximum(bcs, 1.0), np.nan),
           # no verdict where a crisis cut the PHQ-8 short (NaN here, left out of the means)
           "phq8_correct": np.where(np.asarray(final["phq8_complete"], bool), np.asarray(final["phq8_correct"], float),
                                    np.nan), "kappa_face": sums["kappa_face"] / asked}
    frames = getattr(getattr(hook, "readings", None), "frames", 0)
    answers = getattr(env.core.hear, "answers", 0)
    return {"arrays": {k: np.asarray(v).tolist() for k, v in out.items()}, "frames": int(frames),
            "answers_heard": int(answers),
            "seconds": time.perf_counter() - start}


def _policies(study_dir: Path, seeds: int) -> dict[str, Path]:
    """Seeds 0..``seeds``-1 of each of the study's learners, the runs trained under the
    perception-error model (``td3_bnoise_s0``, ...) where the study has them, else those trained
    under A (``td3_s0``); ablation runs such as ``td3_nocf_s0`` are not part of the swap."""
    finished = [d for d in (study_dir / "runs").glob("*_s*") if (d / "final.pt").exists()]
    noise = sorted(d for d in finished if d.name.count("_") == 2 and d.name.split("_")[1] == "bnoise")
    runs = noise or sorted(d for d in finished if d.name.count("_") == 1)
    chosen: dict[str, Path] = {}
    for d in runs:
        algo, s = d.name.split("_")[0], d.name.rsplit("_s", 1)[1]
        if s.isdigit() and int(s) < seeds:
            chosen[f"{algo.upper()}{' (B-noise)' if noise else ''} s{s}"] = d
    return chosen


def renderer_swap(study_dir: str | Path, out: str | Path | None = None, episodes: int = 64, seed: int = 7,
                  conditions=DEFAULT_CONDITIONS, seeds: int = 3, jobs: int = 2, extra: dict | None = None,
                  log: Callable[[str], None] | None = None, executor: str = "local", scheduler: str | None = None,
                  overwrite: bool = False, progress: Callable[[int, int, str], None] | None = None) -> dict:
    """The study's first ``seeds`` runs of each learner, and ``extra`` runs by name (a run folder
    of `ameca-sim train`, e.g. one trained under B-noise), under each renderer condition."""
    from control.experiments.executors import check_executor
    from control.experiments.studies import StudyError, check_run_configs, owned_outputs

    study_dir = Path(study_dir)
    out = Path(out) if out is not None else study_dir
    conditions = list(dict.fromkeys(conditions))
    for c in conditions:
        if c not in CONDITIONS:
            raise StudyError(f"unknown renderer condition {c!r}; use {', '.join(CONDITIONS)}")
    if "A" not in conditions:
        conditions.insert(0, "A")
    if episodes < 2:
        raise StudyError(f"episodes must be >= 2, got {episodes}")
    check_executor(executor, scheduler)
    policies = _policies(study_dir, seeds)
    learned = len(policies)
    for name, rule in CONTROLS.items():
        policies[name] = f"{CONTROL_PREFIX}{rule}"
    for name, run_dir in (extra or {}).items():
        if name in policies:
            raise StudyError(f"--policy name {name!r} is already a study run's name")
        if not (Path(run_dir) / "final.pt").exists():
            raise StudyError(f"{run_dir}: no final.pt (a finished `ameca-sim train` folder)")
        policies[name] = Path(run_dir)
    if not learned and not extra:
        raise StudyError(f"{study_dir} has no finished runs of seeds 0..{seeds - 1} (runs/<algo>_s<k>/final.pt); "
                         "run `ameca-sim study` first")
    check_run_configs([p for p in policies.values() if not str(p).startswith(CONTROL_PREFIX)])
    for c in conditions:  # so do a missing error model, extractor or GL context
        if c != "A":
            from control.interview.perceived import load_avert, load_noise

            load_avert()
            if c.endswith("-noise"):
                load_noise(c.split("-")[0])
            else:
                from twin.camera import Motion
                from twin.perception import Extractor
                from twin.render import RenderUnavailable, check_gl
                from twin.video import espeak_exe

                Extractor.load()
                Motion()
                if espeak_exe() is None:
                    raise StudyError(f"renderer {c} hears the answers voiced: it needs espeak-ng "
                                     "(e.g. apt-get install espeak-ng)")
                try:
                    check_gl()
                except RenderUnavailable as error:
                    raise StudyError(f"renderer {c} needs off-screen rendering: {error}") from None
            if c.endswith("-noise"):
                from control.interview.perceived import hearer

                hearer(c)  # the audio part of the error model is there
    with owned_outputs(out, study_dir, "renderer_swap.json", ("renderer_swap", "renderer_swap_ranking"), overwrite,
                       log, inputs=tuple(policies.values())):
        summary = _swap(policies, conditions, episodes, seed, jobs, executor, scheduler, log, progress,
                        str(out / ".voicings"))
        write(summary, out)
    return summary


def _swap(policies, conditions, episodes, seed, jobs, executor, scheduler, log, progress, voicings=None) -> dict:
    """Every policy under every condition on the executor, then the paired comparison."""
    from control.experiments.executors import Task, TaskFailed, run_tasks
    from control.experiments.paired import clustered_difference
    from control.experiments.studies import StudyError

    jobs_list = [(name, c) for c in sorted(conditions, key=lambda c: c not in ("B", "B'")) for name in policies]
    results: dict[str, dict[str, dict]] = {}
    start = time.perf_counter()
    rendered = sum(c in ("B", "B'") for _, c in jobs_list)
    state = {"done": 0, "rendered": 0, "rendered_s": 0.0}

    def done(key: str, r: dict) -> None:
        name, c = key.split("\t")
        results.setdefault(name, {})[c] = {k: np.asarray(v, float) for k, v in r["arrays"].items()}
        state["done"] += 1
        if c in ("B", "B'"):
            state["rendered"] += 1
            state["rendered_s"] += r["seconds"]
        if log:
            elapsed = time.perf_counter() - start
            # rendered jobs dominate: their mean time, the ones left, the workers sharing them
            left_s = state["rendered_s"] / max(state["rendered"], 1) * (rendered - state["rendered"]) / max(1, int(jobs))
            left = f", about {left_s / 60:.0f} min left" if state["rendered"] and rendered > state["rendered"] else ""
            log(f"renderer swap: {name} under {c} ({state['done']}/{len(jobs_list)}, {r['frames']} frames, "
                f"{r['seconds']:.0f} s; {elapsed:.0f} s in all{left})")
        if progress:
            progress(state["done"], len(jobs_list), "")

    tasks = [Task(f"{name}\t{c}", evaluate, (str(policies[name]), c, episodes, seed, voicings))
             for name, c in jobs_list]
    try:  # one line, and the other jobs are not waited for
        run_tasks(tasks, executor, jobs, scheduler, on_done=done, log=log)
    except TaskFailed as error:
        raise StudyError(f"renderer swap: {str(error).replace(chr(9), ' under ', 1)}") from None
    names = list(policies)
    patients = results[names[0]]["A"]["patients"]
    for name in names:  # every policy met the same episodes
        for c in conditions:
            if not np.array_equal(results[name][c]["patients"], patients):
                raise StudyError(f"renderer swap: {name} under {c} met other patients than {names[0]} under A")
    summary: dict = {"episodes": episodes, "seed": seed, "conditions": conditions, "margin": MARGIN,
                     "controls": list(CONTROLS), "policies": {}, "ranking": {}}
    for name in names:
        entry = summary["policies"][name] = {}
        base = results[name]["A"]
        for c in conditions:
            r = results[name][c]
            e = {"return": float(r["return"].mean())}
            for q in QUALITY:
                v = r[q][np.isfinite(r[q])]
                e[q] = float(v.mean()) if v.size else None
            if c != "A":
                e["difference_from_A"] = d = clustered_difference(r["return"], base["return"], patients)
                e["verdict"] = verdict(d)
                if c in ("B", "B'") and "B-perfect" in conditions:  # the perception effect
                    e["perception_effect"] = p = clustered_difference(r["return"], results[name]["B-perfect"]["return"],
                                                                      patients)
                    e["perception_verdict"] = verdict(p)
                per_patient = np.array([r["kappa_face"][patients == g].mean() for g in np.unique(patients)])
                e["kappa_face_across_patients"] = {"sd": float(per_patient.std()), "min": float(per_patient.min()),
                                                   "max": float(per_patient.max())}
            entry[c] = e
    for c in conditions:
        order = sorted(names, key=lambda g: -results[g][c]["return"].mean())
        gaps = [clustered_difference(results[a][c]["return"], results[b][c]["return"], patients)
                for a, b in zip(order, order[1:])]
        summary["ranking"][c] = {"order": order, "adjacent_differences": gaps}
    # The ranking holds under c where no pair ranked under A is reversed under c with a paired
    # interval that excludes 0; "same_order" is the stricter equality of the means' orders.
    a_order = summary["ranking"]["A"]["order"]
    summary["ranking_holds"], summary["same_order"], summary["reversals"] = {}, {}, {}
    for c in conditions:
        reversed_pairs = []
        for i, hi in enumerate(a_order):
            for lo in a_order[i + 1:]:
                d = clustered_difference(results[hi][c]["return"], results[lo][c]["return"], patients)
                if d["ci95"][1] < 0:
                    reversed_pairs.append({"above_under_A": hi, "below_under_A": lo, "difference": d})
        summary["reversals"][c] = reversed_pairs
        summary["ranking_holds"][c] = not reversed_pairs
        summary["same_order"][c] = summary["ranking"][c]["order"] == a_order
    return summary


def verdict(d: dict, margin: float = MARGIN) -> str:
    """"stable" where the 90 % interval of Δ lies inside ±margin, "worse" / "better" where it lies
    wholly beyond it, "undecided" otherwise."""
    lo, hi = d["ci90"]
    if -margin < lo and hi < margin:
        return "stable"
    if hi < -margin:
        return "worse"
    if lo > margin:
        return "better"
    return "undecided"


def _ci90(d: dict) -> str:
    lo, hi = d["ci90"]
    return f"{d['mean']:+.3f} [{lo:+.3f}, {hi:+.3f}]"


def _ci(d: dict) -> str:
    lo, hi = d["ci95"]
    return f"{d['mean']:+.3f} [{lo:+.3f}, {hi:+.3f}]"


def tables(summary: dict):
    from control.experiments.studies import Table

    conditions = summary["conditions"]
    header = ["Policy", "Renderer", "Return", "Δ vs A [90 % CI]", f"±{summary.get('margin', MARGIN):g}",
              "Δ vs B-perfect [90 % CI]", "Wasted wait (s/item)", "Overlap (s/item)",
              "Interruptions", "Backchannel precision", "Clarifications", "PHQ-8 ≥ 10 correct",
              "κ face (patients' range)"]
    rows = []
    for name, entry in summary["policies"].items():
        for c in conditions:
            e = entry[c]

            def f(key, digits=3, e=e):
                return "n/a" if e[key] is None else f"{e[key]:.{digits}f}"

            effect = e.get("perception_effect")
            rows.append([name, c, f"{e['return']:.3f}", "—" if c == "A" else _ci90(e["difference_from_A"]),
                         "—" if c == "A" else e.get("verdict", verdict(e["difference_from_A"])),
                         "—" if effect is None else f"{_ci90(effect)} {e['perception_verdict']}",
                         f("wasted_wait_s", 2), f("overlap_s", 3), f("interruption_rate"),
                         f("backchannel_precision"), f("clarification_rate"), f("phq8_correct"),
                         f("kappa_face", 2) + ("" if c == "A" else " ({min:.2f}–{max:.2f})".format(
                             **e["kappa_face_across_patients"]))])
    main = Table(f"Renderer swap: {summary['episodes']} held-out episodes per policy and renderer (the same "
                 "episodes everywhere); Δ paired, 90 % interval clustered by patient; stable only where the "
                 f"interval lies inside ±{summary.get('margin', MARGIN):g} (docs/renderer_swap_protocol.md); "
                 "Δ vs B-perfect is the perception effect", header, rows)
    rank_rows = []
    for c in conditions:
        r = summary["ranking"][c]
        gaps = "; ".join(f"{a} − {b}: {_ci(d)}" for a, b, d in zip(r["order"], r["order"][1:], r["adjacent_differences"]))
        flips = "; ".join(f"{x['below_under_A']} above {x['above_under_A']}" for x in summary["reversals"][c]) or "none"
        rank_rows.append([c, " > ".join(r["order"]), gaps, "yes" if summary["same_order"][c] else "no", flips,
                          "yes" if summary["ranking_holds"][c] else "no"])
    ranking = Table("Policy ranking per renderer, with the paired difference between neighbours (95 % CI, "
                    "clustered by patient); the ranking holds where no pair ranked under A is reversed with an "
                    "interval excluding 0",
                    ["Renderer", "Ranking", "Adjacent differences", "Same order as A", "Reversed (CI excludes 0)",
                     "Ranking holds"], rank_rows)
    return main, ranking


def write(summary: dict, out: Path) -> None:
    from twin.atomic import atomic_write_json

    main, ranking = tables(summary)
    main.write(out, "renderer_swap")
    ranking.write(out, "renderer_swap_ranking")
    _figure(summary, out / "renderer_swap.png")
    atomic_write_json(out / "renderer_swap.json", summary)


def _figure(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from twin.atomic import atomic_save_figure

    names, conditions = list(summary["policies"]), summary["conditions"]
    fig, ax = plt.subplots(figsize=(1.6 + 1.5 * len(names), 3.8), dpi=120)
    width = 0.8 / len(conditions)
    for j, c in enumerate(conditions):
        x = np.arange(len(names)) + (j - (len(conditions) - 1) / 2) * width
        means = [summary["policies"][n][c]["return"] for n in names]
        ax.bar(x, means, width, label=c)
        if c != "A":
            for xi, n in zip(x, names):
                d = summary["policies"][n][c]["difference_from_A"]
                base = summary["policies"][n]["A"]["return"]
                lo, hi = d.get("ci90", d["ci95"])
                ax.errorbar(xi, base + d["mean"], yerr=[[d["mean"] - lo], [hi - d["mean"]]], color="k", capsize=3, lw=1)
    margin = summary.get("margin", MARGIN)
    for i, n in enumerate(names):  # the equivalence band around each policy's A return
        base = summary["policies"][n]["A"]["return"]
        ax.fill_between([i - 0.45, i + 0.45], base - margin, base + margin, color="0.85", zorder=0, lw=0)
    ax.set_xticks(np.arange(len(names)), names)
    lo = min(summary["policies"][n][c]["return"] for n in names for c in conditions) - summary.get("margin", MARGIN)
    hi = max(summary["policies"][n][c]["return"] for n in names for c in conditions) + summary.get("margin", MARGIN)
    ax.set_ylim(lo - 0.3 * (hi - lo + 0.1), hi + 0.3 * (hi - lo + 0.1))
    ax.set_ylabel("return on held-out episodes")
    ax.set_title(f"Renderer swap (bars: mean; whiskers: A + paired Δ, 90 % CI; grey: A ± {margin:g}, the "
                 "equivalence margin)", fontsize=9)
    ax.legend(fontsize=8, ncol=len(conditions), loc="upper center", bbox_to_anchor=(0.5, -0.1), frameon=False)
    fig.tight_layout()
    atomic_save_figure(fig, path, dpi=120)
