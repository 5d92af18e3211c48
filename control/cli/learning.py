"""Training and the comparative study: ``train``, ``study``, ``ablate``, ``tradeoff``, ``robustness``."""

from __future__ import annotations

import argparse
from pathlib import Path

from control.cli.common import (
    executor_options,
    fail,
    grid_progress,
    hardware_weight,
    keep_options,
    log,
    non_negative_int,
    positive_float,
    positive_int,
    print_tables,
    progress,
    seeds,
    unit_interval,
    weights,
)

ALGOS = ("td3", "ppo", "cem")


def _algos(text: str) -> tuple[str, ...]:
    names = tuple(text.split(","))
    unknown = [n for n in names if n not in ALGOS]
    if unknown or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected a subset of {','.join(ALGOS)} without repeats, got {text!r}")
    return names


def _anchor(text: str):
    """``best_constant``, ``reference``, ``none`` or five comma-separated actions in the box's units."""
    if text in ("best_constant", "reference"):
        return text
    if text == "none":
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 5:
        raise argparse.ArgumentTypeError(f"expected best_constant, reference, none or 5 comma-separated numbers, got {text!r}")
    return values


# what `train` writes into its folder (an unfinished run's files are replaced on --resume; anything
# else in the folder means it is not a run, and it is refused)
RUN_FILES = frozenset({".lock", "config.json", "train.csv", "eval.csv", "checkpoint.pt", "final.pt", "summary.json",
                       "curve.png", "tensorboard"})


def _train(args: argparse.Namespace) -> int:
    import json
    import shutil

    import torch

    from control.experiments.train import RunConfig, run
    from twin.atomic import is_partial_write
    from twin.runfolder import LOCK_NAME, FolderError, claim, holds_anything

    torch.set_num_threads(args.threads)
    try:
        cfg = RunConfig(algo=args.algo, episodes=args.episodes, seed=args.seed, observation=args.observation,
                        envs=args.envs, eval_every=args.eval_every, eval_envs=args.eval_envs,
                        eval_split=args.eval_split, modality_dropout=args.modality_dropout,
                        cf=not args.no_cf, ua=not args.no_turn_manager, tr=not args.no_rapport_reward,
                        xf=not args.late_fusion, pr=not args.no_prosody,
                        updates_per_transition=args.updates_per_transition, hardware_weight=args.hardware_weight,
                        anchor=args.anchor, renderer=args.renderer, generations=args.generations)
    except ValueError as error:
        return fail(str(error))
    out = Path(args.out)
    try:
        lock = claim(out, resume=args.resume, overwrite=args.overwrite, what="run", log=log)
    except FolderError as error:
        return fail(str(error))
    try:
        from control.experiments.studies import StudyError, config_differences, finished_run

        try:
            kept = args.resume and finished_run(out, cfg)
            changed = config_differences(out, cfg) if args.resume else None
        except StudyError as error:
            return fail(str(error))
        if changed:
            return fail(f"{out} holds an unfinished run of another configuration (differs in {changed}); "
                        "--overwrite moves it aside")
        others = sorted(p.name for p in out.iterdir() if p.name not in RUN_FILES and not is_partial_write(p.name))
        if args.resume and not kept and (others or (holds_anything(out) and changed is None)):
            return fail(f"{out} does not hold a run of `ameca-sim train` ({', '.join(others[:3]) or 'no config.json'}); "
                        "--overwrite moves it aside")
        if kept:
            print(f"{out} holds this run, finished; kept (--overwrite to train it again)")
            summary = json.loads((out / "summary.json").read_text())
        else:
            partial = [p.name for p in out.iterdir() if is_partial_write(p.name)]
            for name in sorted(RUN_FILES - {LOCK_NAME}) + partial:  # an unfinished run starts again from scratch
                path = out / name
                if path.is_dir():
                    shutil.rmtree(path)
                elif path.exists():
                    path.unlink()
            summary = run(cfg, out, progress=progress(f"train {args.algo}"), log=log)
    finally:
        lock.release()
    m = summary["metrics"]
    print(f"wall_s: {summary['wall_s']}")
    if "generations" in summary:
        print(f"generations: {summary['generations']} ({summary['episodes']} episodes)")
    for name in ("reward", "coverage", "rapport", "balance", "pace"):
        print(f"{name}_last_n: {m[name]['last_n']:.4f}  {name}_delta: {m[name]['delta']:+.4f}")
    print(f"summary: {Path(args.out) / 'summary.json'}")
    return 0


def _grid(args: argparse.Namespace, label: str) -> dict:
    """The keyword arguments every grid command passes on: where its runs go and what is kept."""
    return {"jobs": args.jobs, "resume": args.resume, "overwrite": args.overwrite, "executor": args.executor,
            "scheduler": args.scheduler, "log": log, "progress": grid_progress(label)}


def _evaluation(args: argparse.Namespace) -> dict:
    """The grid options of an evaluation of a finished study (nothing to resume: one table)."""
    return {"jobs": args.jobs, "overwrite": args.overwrite, "executor": args.executor, "scheduler": args.scheduler,
            "log": log, "progress": grid_progress("robustness")}


GRID_ERRORS = (ValueError,)  # StudyError, FolderError, ExecutorError, a bad option: each one line


def _study(args: argparse.Namespace) -> int:
    from control.experiments.studies import TRAIN_RENDERERS, study

    renderers = None if args.train_renderer is None else tuple(args.train_renderer)
    unknown = [r for r in renderers or () if r not in TRAIN_RENDERERS]
    if unknown:
        return fail(f"--train-renderer: unknown renderer {unknown[0]!r}; use {', '.join(TRAIN_RENDERERS)} (the "
                    "rendered conditions B and B' are evaluated by `ameca-sim robustness --renderer swap`)")
    if renderers is not None and len(set(renderers)) != len(renderers):
        return fail(f"--train-renderer: repeated renderer in {' '.join(renderers)}")
    try:
        result = study(args.out, preset=args.preset, algos=args.algos or ALGOS, seeds=args.seeds,
                       episodes=args.episodes, cem_generations=args.cem_generations, train_renderers=renderers,
                       **_grid(args, "study"))
    except GRID_ERRORS as error:
        return fail(str(error))
    print_tables(result["key_outcomes"], result["decision_quality"])
    print(f"tables and figures: {args.out}")
    return 0


def _ablate(args: argparse.Namespace) -> int:
    from control.experiments.studies import ablate

    try:
        result = ablate(args.out, preset=args.preset, seeds=args.seeds, episodes=args.episodes, algo=args.algo,
                        **_grid(args, "ablate"))
    except GRID_ERRORS as error:
        return fail(str(error))
    print_tables(result["key_outcomes"], result["decision_quality"])
    return 0


def _tradeoff(args: argparse.Namespace) -> int:
    from control.experiments.studies import tradeoff

    try:
        result = tradeoff(args.out, weights=args.weights, algos=args.algos, seeds=args.seeds,
                          episodes=args.episodes, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                          twin_sessions=args.twin_sessions, **_grid(args, "tradeoff"))
    except GRID_ERRORS as error:
        return fail(str(error))
    print_tables(result["table"])
    print(f"table and figure: {Path(args.out) / 'tradeoff.md'}, {Path(args.out) / 'tradeoff.png'}")
    return 0


def _robustness(args: argparse.Namespace) -> int:
    from control.experiments.studies import robustness

    if args.renderer == "swap":
        return _renderer_swap(args)
    for flag, value in (("--conditions", args.conditions), ("--seeds", args.seeds), ("--policy", args.policy)):
        if value is not None:
            return fail(f"{flag} needs --renderer swap")
    try:
        result = robustness(args.study, args.out, episodes=args.episodes or 256, seed=args.seed, **_evaluation(args))
    except GRID_ERRORS as error:
        return fail(str(error))
    print_tables(result["returns"], result["cutpoints"])
    for condition, order in result["ranking"].items():
        print(f"ranking {condition}: {' > '.join(order)}")
    return 0


def _renderer_swap(args: argparse.Namespace) -> int:
    from control.experiments.renderer_swap import DEFAULT_CONDITIONS, renderer_swap, tables

    extra = {}
    for spec in args.policy or []:
        name, sep, path = spec.partition("=")
        if not sep or not name.strip() or not path.strip():
            return fail(f"--policy wants NAME=RUN_DIR, got {spec!r}")
        extra[name.strip()] = path.strip()
    try:
        summary = renderer_swap(args.study, args.out, episodes=args.episodes or 64, seed=args.seed, extra=extra,
                                conditions=args.conditions or DEFAULT_CONDITIONS, seeds=args.seeds or 3,
                                **_evaluation(args))
    except GRID_ERRORS as error:
        return fail(str(error))
    print_tables(*tables(summary))
    for c, holds in summary["ranking_holds"].items():
        if c != "A":
            order = "same order" if summary["same_order"][c] else "order of means changed"
            print(f"ranking under {c}: {'holds' if holds else 'does not hold'} ({order}: "
                  f"{' > '.join(summary['ranking'][c]['order'])})")
    out = Path(args.out) if args.out else Path(args.study)
    print(f"tables and figure: {out / 'renderer_swap.md'}, {out / 'renderer_swap.png'}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from control.closed_loop.session import checkpoint_paths, policy_from
    from control.experiments.paired import compare, write
    from twin.runfolder import FolderError, claim

    out = Path(args.out)
    policies = {}
    for spec in args.policy or []:
        try:
            controller = policy_from(spec)
        except (OSError, ValueError, KeyError) as error:
            return fail(f"--policy {spec}: {error}")
        policies[spec] = controller
    try:
        lock = claim(out, overwrite=args.overwrite, what="comparison", log=log, resumable=False,
                     inputs=checkpoint_paths(args.policy))
    except FolderError as error:
        return fail(str(error))
    try:
        result = compare(policies, args.episodes, args.seed, args.constant_episodes, progress=print,
                         conditions=tuple(dict.fromkeys(args.conditions)),
                         selection_episodes=args.selection_episodes)
        write(result, out)
    finally:
        lock.release()
    print((out / "paired.md").read_text(), end="")
    print(f"wrote {out}/: paired.json paired.md paired.csv paired.tex paired.png")
    return 0


def _grid_options(cmd, what: str = "runs") -> None:
    cmd.add_argument("--jobs", type=positive_int, default=2,
                     help=f"{what} in parallel: local worker processes, or the ephemeral Dask cluster's workers "
                          "(default 2)")
    executor_options(cmd, "with --executor dask: an existing Dask scheduler (e.g. tcp://10.0.0.5:8786); every "
                          "worker must see the output folder (a shared filesystem)")
    keep_options(cmd, "move an existing output folder aside (to OUT.replaced-DATE) and start afresh",
                 resume_help="keep finished runs, redo the rest")


def add_commands(sub) -> None:
    cmp = sub.add_parser("compare", help="paired comparison on held-out patients: policies against the best "
                                         "constant, the refit hand rules, a model-based estimator and the "
                                         "privileged reference, intervals clustered by patient")
    cmp.add_argument("--policy", action="append", metavar="reference|rule|CKPT",
                     help="a policy to compare (repeat; the baselines are always in)")
    cmp.add_argument("--conditions", nargs="+", default=["A"], choices=["A", "B-perfect", "B-noise", "B'-noise"],
                     help="renderer conditions to compare under (default A; e.g. --conditions A B-noise)")
    cmp.add_argument("--episodes", type=positive_int, default=2048, help="held-out episodes (default 2048)")
    cmp.add_argument("--constant-episodes", type=positive_int, default=256,
                     help="training episodes scoring each constant candidate (default 256)")
    cmp.add_argument("--selection-episodes", type=positive_int, default=None,
                     help="other training episodes the searched candidates and refit rules are chosen on "
                          "(default 4 x --constant-episodes, at least 512)")
    cmp.add_argument("--seed", type=non_negative_int, default=0, help="seed (default 0)")
    cmp.add_argument("--out", required=True, help="output folder (an existing one needs --overwrite)")
    keep_options(cmp)
    cmp.set_defaults(func=_compare)

    train = sub.add_parser("train", help="train a timing policy (TD3, PPO or CEM) on the batched interview")
    train.add_argument("--algo", choices=ALGOS, default="td3", help="learner (default td3)")
    train.add_argument("--episodes", type=positive_int, default=3000, help="training episodes (default 3000)")
    train.add_argument("--generations", type=positive_int, default=None,
                       help="CEM only: the budget in generations (episodes = generations x population x episodes "
                            "per candidate; replaces --episodes)")
    train.add_argument("--seed", type=non_negative_int, default=0, help="seed of the run (default 0)")
    train.add_argument("--out", required=True,
                       help="output folder (an existing one needs --resume or --overwrite; one folder, one run)")
    keep_options(train, "move an existing output folder aside (to OUT.replaced-DATE) and train afresh",
                 resume_help="keep the folder's run if it is this one, finished; otherwise train it from scratch")
    train.add_argument("--observation", choices=("dict", "vector"), default="dict",
                       help="observation layout (default dict)")
    train.add_argument("--envs", type=positive_int, default=16, help="patients stepped together (not CEM)")
    train.add_argument("--eval-every", type=positive_int, default=100, help="evaluate every N episodes (default 100)")
    train.add_argument("--eval-envs", type=positive_int, default=16, help="evaluation patients per round (default 16)")
    train.add_argument("--eval-split", choices=("train", "heldout"), default="train",
                       help="patients the evaluation rounds draw from (default train)")
    train.add_argument("--modality-dropout", type=unit_interval, default=0.0,
                       help="probability in [0, 1] that each modality drops per step (default 0)")
    train.add_argument("--renderer", default="A",
                       help="face and pose features: A (a perfect reader of the frames, default), B-noise or B'-noise (the perception-"
                            "error model of the rendered head: train under perception noise without rendering)")
    train.add_argument("--updates-per-transition", type=positive_float, default=0.25, help="TD3 only (default 0.25)")
    train.add_argument("--threads", type=positive_int, default=1, help="torch threads (default 1)")
    train.add_argument("--anchor", type=_anchor, default="reference",
                       help="where the policy starts: reference (the reference rule's action in each state, the "
                            "reactive rule on the dict layout; the policy learns a residual on it; default), "
                            "best_constant (searched on training patients behind this run's turn manager), none "
                            "(the paper's init) or 5 comma-separated actions")
    train.add_argument("--no-cf", action="store_true", help="ablation CF: no counterfactual consistency loss")
    train.add_argument("--no-turn-manager", action="store_true", help="ablation UA: turn manager off")
    train.add_argument("--no-rapport-reward", action="store_true", help="ablation TR: rapport dropped from the reward")
    train.add_argument("--late-fusion", action="store_true", help="ablation XF: late concatenation, no transformer")
    train.add_argument("--no-prosody", action="store_true", help="ablation PR: no prosodic turn-end cue")
    train.add_argument("--hardware-weight", type=hardware_weight, default=None,
                       help="w_hw in [0, 1): hardware economy (wear) as an 11th metric with this share of the "
                            "preference (default: off, the paper's ten metrics); pair it with --anchor best_constant, "
                            "searched under this weight (the reference rule ignores wear)")
    train.set_defaults(func=_train)

    for name, text in (("study", "the three learners over several seeds: tables and figures"),
                       ("ablate", "ours and each of CF, UA, TR, XF, PR removed, one at a time")):
        cmd = sub.add_parser(name, help=text)
        cmd.add_argument("--preset", choices=("quick", "paper"), default="quick",
                         help="quick (minutes) or paper (the paper's budget) (default quick)")
        cmd.add_argument("--out", required=True, help="output folder (an existing one needs --resume or --overwrite)")
        _grid_options(cmd)
        cmd.add_argument("--seeds", type=seeds, default=None, help="override the preset's seeds, e.g. 0,1,2")
        cmd.add_argument("--episodes", type=positive_int, default=None, help="override the preset's episodes")
        if name == "study":
            cmd.add_argument("--algos", type=_algos, default=None, help="subset of td3,ppo,cem (default all)")
            cmd.add_argument("--cem-generations", type=positive_int, default=None,
                             help="override the preset's CEM budget in generations (quick 4, paper 40; one "
                                  "generation: 64 candidates x 16 common episodes); --episodes is TD3's and PPO's")
            cmd.add_argument("--train-renderer", nargs="+", default=None, metavar="RENDERER",
                             help="train every learner x seed under each of these face and pose features: A "
                                  "(a perfect reader of the frames), B-noise, B'-noise (the perception-error model; "
                                  "default: the preset's, quick A, paper A B-noise); runs "
                                  "under B-noise are named e.g. td3_bnoise_s0 and grouped as 'TD3 (B-noise)'")
            cmd.set_defaults(func=_study)
        else:
            cmd.add_argument("--algo", choices=("td3", "ppo"), default="td3", help="learner (default td3)")
            cmd.set_defaults(func=_ablate)

    trade = sub.add_parser("tradeoff", help="each learner trained at several hardware weights: rapport and "
                                            "coverage against wear per interview")
    trade.add_argument("--out", required=True, help="output folder (an existing one needs --resume or --overwrite)")
    trade.add_argument("--weights", type=weights, default=(0.0, 0.3, 0.6, 0.9),
                       help="hardware weights w_hw in [0, 1), comma-separated (default 0,0.3,0.6,0.9)")
    trade.add_argument("--algos", type=_algos, default=ALGOS, help="subset of td3,ppo,cem (default all)")
    trade.add_argument("--seeds", type=seeds, default=(0,), help="comma-separated seeds (default 0)")
    trade.add_argument("--episodes", type=positive_int, default=1000, help="training episodes per run (default 1000)")
    trade.add_argument("--eval-every", type=positive_int, default=100, help="evaluate every N episodes (default 100)")
    trade.add_argument("--eval-episodes", type=positive_int, default=256,
                       help="evaluation episodes per final policy (default 256)")
    trade.add_argument("--twin-sessions", type=non_negative_int, default=2,
                       help="closed-loop twin interviews per policy to check the wear surrogate (0: none)")
    _grid_options(trade)
    trade.set_defaults(func=_tradeoff)

    robust = sub.add_parser("robustness", help="a finished study's policies under dropout, held-out patients, cutpoints")
    robust.add_argument("--study", required=True, help="the folder of a finished `ameca-sim study`")
    robust.add_argument("--out", default=None, help="default: the study folder")
    robust.add_argument("--episodes", type=positive_int, default=None,
                        help="episodes per run and condition (default 256; 64 with --renderer swap)")
    robust.add_argument("--seed", type=int, default=7, help="seed of the evaluation episodes (default 7)")
    robust.add_argument("--renderer", choices=("none", "swap"), default="none",
                        help="swap: evaluate the policies with face and pose features perceived from rendered "
                             "frames (B, B') beside a perfect reader of the same frames (A), instead of the dropout table")
    robust.add_argument("--conditions", nargs="+", default=None, metavar="RENDERER",
                        help="with --renderer swap: renderers to compare (A B-perfect B B' B-noise B'-noise; default A B-perfect B B' B-noise)")
    robust.add_argument("--seeds", type=positive_int, default=None,
                        help="with --renderer swap: runs per learner, seeds 0..N-1 (default 3)")
    robust.add_argument("--policy", action="append", default=None, metavar="NAME=RUN_DIR",
                        help="with --renderer swap: also a run folder of `ameca-sim train` (repeatable)")
    robust.add_argument("--jobs", type=positive_int, default=2,
                        help="evaluations in parallel: local worker processes, or the ephemeral Dask cluster's "
                             "workers (default 2)")
    executor_options(robust, "with --executor dask: an existing Dask scheduler")
    keep_options(robust, "move a finished robustness (or renderer-swap) table aside first: in the study folder "
                         "its files into replaced-DATE/ there; another --out to OUT.replaced-DATE")
    robust.set_defaults(func=_robustness)
