"""Training and the comparative study: ``train``, ``study``, ``ablate``, ``tradeoff``, ``robustness``."""

from __future__ import annotations

import argparse
from pathlib import Path

from control.cli.common import (
    fail,
    hardware_weight,
    log,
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


def _train(args: argparse.Namespace) -> int:
    import torch

    from control.experiments.train import RunConfig, run

    torch.set_num_threads(args.threads)
    try:
        cfg = RunConfig(algo=args.algo, episodes=args.episodes, seed=args.seed, observation=args.observation,
                        envs=args.envs, eval_every=args.eval_every, eval_envs=args.eval_envs,
                        eval_split=args.eval_split, modality_dropout=args.modality_dropout,
                        cf=not args.no_cf, ua=not args.no_turn_manager, tr=not args.no_rapport_reward,
                        xf=not args.late_fusion, pr=not args.no_prosody,
                        updates_per_transition=args.updates_per_transition, hardware_weight=args.hardware_weight,
                        anchor=args.anchor, renderer=args.renderer)
    except ValueError as error:
        return fail(str(error))
    summary = run(cfg, args.out, progress=progress(f"train {args.algo}"), log=log)
    m = summary["metrics"]
    print(f"wall_s: {summary['wall_s']}")
    for name in ("reward", "coverage", "rapport", "balance", "pace"):
        print(f"{name}_last_n: {m[name]['last_n']:.4f}  {name}_delta: {m[name]['delta']:+.4f}")
    print(f"summary: {Path(args.out) / 'summary.json'}")
    return 0


def _study(args: argparse.Namespace) -> int:
    from control.experiments.studies import StudyError, study

    try:
        result = study(args.out, preset=args.preset, jobs=args.jobs, resume=args.resume, algos=args.algos or ALGOS,
                       seeds=args.seeds, episodes=args.episodes, log=log)
    except StudyError as error:
        return fail(str(error))
    print_tables(result["key_outcomes"], result["decision_quality"])
    print(f"tables and figures: {args.out}")
    return 0


def _ablate(args: argparse.Namespace) -> int:
    from control.experiments.studies import StudyError, ablate

    try:
        result = ablate(args.out, preset=args.preset, jobs=args.jobs, resume=args.resume, seeds=args.seeds,
                        episodes=args.episodes, algo=args.algo, log=log)
    except StudyError as error:
        return fail(str(error))
    print_tables(result["key_outcomes"], result["decision_quality"])
    return 0


def _tradeoff(args: argparse.Namespace) -> int:
    from control.experiments.studies import StudyError, tradeoff

    if args.twin_sessions < 0:
        return fail("--twin-sessions must be >= 0")
    try:
        result = tradeoff(args.out, weights=args.weights, algos=args.algos, seeds=args.seeds,
                          episodes=args.episodes, eval_every=args.eval_every, jobs=args.jobs, resume=args.resume,
                          eval_episodes=args.eval_episodes, twin_sessions=args.twin_sessions, log=log)
    except (StudyError, ValueError) as error:
        return fail(str(error))
    print_tables(result["table"])
    print(f"table and figure: {Path(args.out) / 'tradeoff.md'}, {Path(args.out) / 'tradeoff.png'}")
    return 0


def _robustness(args: argparse.Namespace) -> int:
    from control.experiments.studies import StudyError, robustness

    if args.renderer == "swap":
        return _renderer_swap(args)
    for flag, value in (("--conditions", args.conditions), ("--seeds", args.seeds), ("--jobs", args.jobs),
                        ("--policy", args.policy)):
        if value is not None:
            return fail(f"{flag} needs --renderer swap")
    try:
        result = robustness(args.study, args.out, episodes=args.episodes or 256, seed=args.seed, log=log)
    except StudyError as error:
        return fail(str(error))
    print_tables(result["returns"], result["cutpoints"])
    for condition, order in result["ranking"].items():
        print(f"ranking {condition}: {' > '.join(order)}")
    return 0


def _renderer_swap(args: argparse.Namespace) -> int:
    from control.experiments.renderer_swap import DEFAULT_CONDITIONS, renderer_swap, tables
    from control.experiments.studies import StudyError

    extra = {}
    for spec in args.policy or []:
        name, sep, path = spec.partition("=")
        if not sep or not name.strip() or not path.strip():
            return fail(f"--policy wants NAME=RUN_DIR, got {spec!r}")
        extra[name.strip()] = path.strip()
    try:
        summary = renderer_swap(args.study, args.out, episodes=args.episodes or 64, seed=args.seed, extra=extra,
                                conditions=args.conditions or DEFAULT_CONDITIONS, seeds=args.seeds or 1,
                                jobs=args.jobs or 2,
                                log=log)
    except (StudyError, ValueError) as error:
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
    from control.closed_loop.session import policy_from
    from control.experiments.paired import compare, write

    out = Path(args.out)
    if (out / "paired.json").exists():
        return fail(f"{out / 'paired.json'} exists: a finished comparison is never overwritten; pick another --out")
    policies = {}
    for spec in args.policy or []:
        try:
            controller = policy_from(spec)
        except (OSError, ValueError, KeyError) as error:
            return fail(f"--policy {spec}: {error}")
        policies[spec] = controller
    result = compare(policies, args.episodes, args.seed, args.constant_episodes, progress=print)
    write(result, out)
    print((out / "paired.md").read_text(), end="")
    print(f"wrote {out}/: paired.json paired.md paired.csv paired.tex paired.png")
    return 0


def add_commands(sub) -> None:
    cmp = sub.add_parser("compare", help="paired comparison on held-out patients: policies against the best "
                                         "constant, the reference and an oracle, intervals clustered by patient")
    cmp.add_argument("--policy", action="append", metavar="reference|rule|CKPT",
                     help="a policy to compare (repeat; the reference and the oracle are always in)")
    cmp.add_argument("--episodes", type=positive_int, default=2048, help="held-out episodes (default 2048)")
    cmp.add_argument("--constant-episodes", type=positive_int, default=256,
                     help="training episodes scoring each constant candidate (default 256)")
    cmp.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    cmp.add_argument("--out", required=True, help="output folder")
    cmp.set_defaults(func=_compare)

    train = sub.add_parser("train", help="train a timing policy (TD3, PPO or CEM) on the batched interview")
    train.add_argument("--algo", choices=ALGOS, default="td3", help="learner (default td3)")
    train.add_argument("--episodes", type=positive_int, default=3000, help="training episodes (default 3000)")
    train.add_argument("--seed", type=int, default=0, help="seed of the run (default 0)")
    train.add_argument("--out", required=True, help="output folder")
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
                       help="face and pose features: A (synthesised, default), B-noise or B'-noise (the perception-"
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
        cmd.add_argument("--out", required=True, help="output folder (an existing one needs --resume)")
        cmd.add_argument("--resume", action="store_true", help="keep finished runs, redo the rest")
        cmd.add_argument("--jobs", type=positive_int, default=2, help="runs in parallel processes (default 2)")
        cmd.add_argument("--seeds", type=seeds, default=None, help="override the preset's seeds, e.g. 0,1,2")
        cmd.add_argument("--episodes", type=positive_int, default=None, help="override the preset's episodes")
        if name == "study":
            cmd.add_argument("--algos", type=_algos, default=None, help="subset of td3,ppo,cem (default all)")
            cmd.set_defaults(func=_study)
        else:
            cmd.add_argument("--algo", choices=("td3", "ppo"), default="td3", help="learner (default td3)")
            cmd.set_defaults(func=_ablate)

    trade = sub.add_parser("tradeoff", help="each learner trained at several hardware weights: rapport and "
                                            "coverage against wear per interview")
    trade.add_argument("--out", required=True, help="output folder (an existing one needs --resume)")
    trade.add_argument("--weights", type=weights, default=(0.0, 0.3, 0.6, 0.9),
                       help="hardware weights w_hw in [0, 1), comma-separated (default 0,0.3,0.6,0.9)")
    trade.add_argument("--algos", type=_algos, default=ALGOS, help="subset of td3,ppo,cem (default all)")
    trade.add_argument("--seeds", type=seeds, default=(0,), help="comma-separated seeds (default 0)")
    trade.add_argument("--episodes", type=positive_int, default=1000, help="training episodes per run (default 1000)")
    trade.add_argument("--eval-every", type=positive_int, default=100, help="evaluate every N episodes (default 100)")
    trade.add_argument("--eval-episodes", type=positive_int, default=256,
                       help="evaluation episodes per final policy (default 256)")
    trade.add_argument("--twin-sessions", type=int, default=2,
                       help="closed-loop twin interviews per policy to check the wear surrogate (0: none)")
    trade.add_argument("--jobs", type=positive_int, default=2, help="runs in parallel processes (default 2)")
    trade.add_argument("--resume", action="store_true", help="keep finished runs, redo the rest")
    trade.set_defaults(func=_tradeoff)

    robust = sub.add_parser("robustness", help="a finished study's policies under dropout, held-out patients, cutpoints")
    robust.add_argument("--study", required=True, help="the folder of a finished `ameca-sim study`")
    robust.add_argument("--out", default=None, help="default: the study folder")
    robust.add_argument("--episodes", type=positive_int, default=None,
                        help="episodes per run and condition (default 256; 64 with --renderer swap)")
    robust.add_argument("--seed", type=int, default=7, help="seed of the evaluation episodes (default 7)")
    robust.add_argument("--renderer", choices=("none", "swap"), default="none",
                        help="swap: evaluate the policies with face and pose features perceived from rendered "
                             "frames (B, B') beside the synthesised ones (A), instead of the dropout table")
    robust.add_argument("--conditions", nargs="+", default=None, metavar="RENDERER",
                        help="with --renderer swap: renderers to compare (A B B' B-noise B'-noise; default A B B')")
    robust.add_argument("--seeds", type=positive_int, default=None,
                        help="with --renderer swap: runs per learner, seeds 0..N-1 (default 1)")
    robust.add_argument("--policy", action="append", default=None, metavar="NAME=RUN_DIR",
                        help="with --renderer swap: also a run folder of `ameca-sim train` (repeatable)")
    robust.add_argument("--jobs", type=positive_int, default=None,
                        help="with --renderer swap: parallel processes (default 2)")
    robust.set_defaults(func=_robustness)
