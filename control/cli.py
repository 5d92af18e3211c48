"""The ``ameca-sim`` command line.

Every subcommand writes into the folder given by ``--out``; bad input ends with one line on
stderr naming the problem and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, like every other bad input
        self.exit(2, f"ameca-sim: error: {message}\n")


def _progress(label: str):
    """A progress callback (done, total) drawing a bar on stderr when it is a terminal."""
    if not sys.stderr.isatty():
        return None
    from rich.progress import Progress

    progress = Progress(transient=True)
    task = None

    def update(done: float, total: float) -> None:
        nonlocal task
        if task is None:
            progress.start()
            task = progress.add_task(label, total=total)
        progress.update(task, completed=done)
        if done >= total:
            progress.stop()

    return update


def _cmd_twin_run(args: argparse.Namespace) -> int:
    from twin.run import run_script_to_dir

    tracking = run_script_to_dir(args.script, args.out, seconds=args.seconds, seed=args.seed,
                                 log_hz=args.log_hz, progress=_progress(f"twin {args.script}"))
    print(f"wrote {Path(args.out)}/: config.json log.npz events.jsonl tracking.json wear.json wear.md wear.png")
    print(f"tracking_rms_deg_max: {tracking['tracking_rms_deg_max']:.4f}")
    return 0


def _cmd_twin_snapshot(args: argparse.Namespace) -> int:
    from twin import behaviours as bh
    from twin.render import render_views, write_png
    from twin.runtime import Twin

    twin = Twin.create(seed=args.seed)
    twin.schedule(bh.GazeAt(0.0, (1.1, 0.0, 1.17)))
    twin.run(1.0)
    width, height = _size(args.size)
    image = render_views(twin.model, twin.data, args.cameras.split(","), width, height)
    write_png(args.out, image)
    print(f"wrote {args.out} ({image.shape[1]}x{image.shape[0]})")
    return 0


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size must look like 640x480, got {text!r}") from None
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise ValueError(f"--size must be between 16x16 and 4096x4096, got {text!r}")
    return width, height


def _cmd_bench_twin(args: argparse.Namespace) -> int:
    from twin.bench import bench_twin

    result = bench_twin(seconds=args.seconds, script=args.script, repeats=args.repeats)
    print(f"twin_real_time_factor: {result['twin_real_time_factor']:.1f}")
    print(f"raw_rollout_real_time_factor: {result['raw_rollout_real_time_factor']:.1f}")
    print(f"full_loop_cost_vs_raw_physics: {result['full_loop_cost_vs_raw_physics']:.3f}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from twin.run import run_script_to_dir

    out = Path(args.out)
    tracking = run_script_to_dir("listening", out / "twin_listening", seconds=args.seconds,
                                 seed=args.seed, progress=_progress("demo: twin listening"))
    print(f"demo: twin ran 'listening' for {tracking['seconds']:.0f} s; "
          f"worst joint tracking RMS {tracking['tracking_rms_deg_max']:.3f} deg")
    print(f"demo: logs and wear report in {out / 'twin_listening'}/ (wear.md, wear.png)")
    # A learned policy through the twin: CEM trains in seconds, then drives one closed-loop
    # interview, which is rendered and reported (result, transcript, wear).
    from control.session import run_session_to_dir
    from control.train import RunConfig, run
    from twin.render import RenderUnavailable

    policy_dir = out / "policy"
    summary = run(RunConfig(algo="cem", episodes=3000, seed=args.seed), policy_dir)
    print(f"demo: trained a CEM timing policy (3000 episodes, {summary['wall_s']:.0f} s): evaluation return "
          f"{summary['first_evaluation_return']:.2f} -> {summary['final_evaluation_return']:.2f}; {policy_dir}/")
    policy = str(policy_dir / "final.pt")
    try:
        from control.video import render_interview

        video = out / "interview.mp4"
        # The first two items, 12 fps, at most 20 s: about two minutes of software rendering on 2 cores.
        result = render_interview(args.patient, video, items=2, fps=12.0, seconds=20.0, seed=args.seed,
                                  progress=_progress("demo: rendering the closed-loop interview"),
                                  notice=lambda line: print(f"demo: {line}"), policy=policy)
    except RenderUnavailable as exc:
        print(f"demo: no video: {exc}")
        loop = run_session_to_dir(policy, out / "closed_loop", seed=args.seed, patient_id=args.patient)
        print(f"demo: closed-loop interview of {args.patient} under the CEM policy: return {loop['return']:.2f}, "
              f"{loop['mistimed_backchannels']} of {len(loop['backchannels'])} backchannels mistimed; "
              f"{out / 'closed_loop'}/ (result.json, transcript.md, wear.md)")
        return 0
    print(f"demo: rendered {video} ({result['frames']} frames, {result['duration_s']:.0f} s): the CEM policy "
          f"timing the first 2 items of patient {args.patient}'s interview through the twin")
    _report_closed_loop(result, policy, out / "closed_loop", prefix="demo: ")
    return 0


def _cmd_score(args: argparse.Namespace) -> int:
    import json

    from dialogue.instruments import score

    try:
        items = [None if v.strip().lower() in ("", "na", "none") else int(v) for v in args.items.split(",")]
    except ValueError:
        raise ValueError(f"--items must be comma-separated integers (NA for a missing item), got {args.items!r}") from None
    result = score(args.instrument, items, args.cutpoint, prorate=args.prorate).to_dict()
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
    return 0


def _cmd_interpret(args: argparse.Namespace) -> int:
    import json

    from dialogue.interpreter import interpret

    result = interpret(args.text, args.instrument).to_dict()
    if args.json:
        print(json.dumps(result))
    else:
        posterior = ", ".join(f"{p:.2f}" for p in result["posterior"])
        print(f"level: {result['level']}")
        print(f"confidence: {result['confidence']:.3f}")
        print(f"posterior: [{posterior}]")
        print(f"crisis: {result['crisis']}")
    return 0


def _load_cohort(source: str, path: str | None, seed: int):
    if source not in ("synthetic", "edaic"):
        raise ValueError(f"--source must be synthetic or edaic PATH, got {source!r}")
    if source == "synthetic":
        from dialogue.cohort import generate_cohort

        return generate_cohort(seed=seed)
    if not path:
        raise ValueError("--source edaic needs the path of the release: --source edaic PATH")
    from dialogue.edaic import load_edaic

    return load_edaic(path, seed=seed)


def _cmd_cohort(args: argparse.Namespace) -> int:
    import json

    from twin.atomic import atomic_write_text

    cohort = _load_cohort(args.source[0], args.source[1] if len(args.source) > 1 else None, args.seed)
    out = Path(args.out)
    atomic_write_text(out / "cohort.json", json.dumps(cohort.to_json(), indent=1) + "\n")
    print(f"wrote {out / 'cohort.json'}: {len(cohort.patients)} patients "
          f"({len(cohort.train())} train, {len(cohort.heldout())} held out)")
    return 0


def _cmd_interview(args: argparse.Namespace) -> int:
    import json

    from dialogue.cohort import generate_cohort
    from dialogue.interview import Interview
    from twin.atomic import atomic_write_text

    cohort = generate_cohort(seed=args.cohort_seed)
    patient = cohort.get(args.patient)
    if args.policy is not None:  # closed loop: the policy times every turn, the twin executes it
        from control.session import run_session_to_dir

        if args.cohort_seed != 0:
            print("ameca-sim: error: --policy runs on the default cohort (--cohort-seed 0)", file=sys.stderr)
            return 2
        try:
            loop = run_session_to_dir(args.policy, args.out, seed=args.seed, patient_id=patient.id)
        except ValueError as error:
            print(f"ameca-sim: error: {error}", file=sys.stderr)
            return 2
        s = loop["screening"]
        print(f"wrote {args.out}/: result.json transcript.md audit.jsonl wear.json wear.md wear.png")
        for event in loop["safety_events"]:
            print(f"safety: {event['category']} at {event['item']}: de-escalated, handed over to a clinician; "
                  f"screening ended after {loop['items_asked']} of 25 items")
        print(f"closed-loop return {loop['return']:.2f}; {len(loop['backchannels'])} backchannels, "
              f"{loop['mistimed_backchannels']} mistimed; {loop['simulated_s']:.0f} s simulated "
              f"({loop['real_time_factor']:.0f}x real time)")
        print(f"PHQ-8 {s['phq8_map_total']} (true {s['phq8_true_total']}), PCL-C {s['pclc_map_total']} "
              f"(true {s['pclc_true_total']})")
        return 0
    interview = Interview.from_seed(patient, args.seed)
    result = interview.run()
    out = Path(args.out)
    atomic_write_text(out / "transcript.md", interview.transcript_markdown(patient.id))
    atomic_write_text(out / "result.json", json.dumps({"patient": patient.id, "seed": args.seed, **result},
                                                     indent=2) + "\n")
    atomic_write_text(out / "audit.jsonl", "".join(json.dumps(e) + "\n" for e in interview.audit))
    phq, pcl = result["screening"]["phq8"], result["screening"]["pclc"]
    print(f"wrote {out}/: transcript.md result.json audit.jsonl")
    print(f"items covered: {result['items_covered']} of 25; probes: {result['probes']}; "
          f"safety events: {len(result['safety_events'])}")
    print(f"PHQ-8 expected total {phq['expected_total']:.1f} (true {patient.phq8_total}), "
          f"P(>= {phq['cutpoint']}) = {phq['p_positive']:.2f}")
    print(f"PCL-C expected total {pcl['expected_total']:.1f} (true {patient.pclc_total}), "
          f"P(>= {pcl['cutpoint']}) = {pcl['p_positive']:.2f}")
    return 0


def _cmd_bench_dialogue(args: argparse.Namespace) -> int:
    from dialogue.bench import bench_interviews

    result = bench_interviews(args.interviews, seed=args.seed)
    print(f"text_interviews_per_second: {result['interviews_per_second']:.2f}")
    print(f"mean_interview_duration_s: {result['mean_duration_s']:.1f}")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from control.video import render_interview

    if args.session_out is not None and args.policy is None:
        print("ameca-sim: error: --session-out needs --policy (the scripted video has no closed-loop session)",
              file=sys.stderr)
        return 2
    try:
        result = render_interview(args.patient, args.out, seconds=args.seconds, size=_size(args.size), fps=args.fps,
                                  seed=args.seed, items=args.items, appearance=args.appearance,
                                  audio=not args.no_audio, progress=_progress(f"render {args.patient}"),
                                  notice=lambda line: print(f"ameca-sim: {line}", file=sys.stderr),
                                  policy=args.policy)
    except (ValueError, KeyError) as error:
        print(f"ameca-sim: error: {error.args[0] if isinstance(error, KeyError) else error}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}: {result['frames']} frames at {result['fps']:g} fps "
          f"({result['duration_s']:.1f} s, appearance {result['appearance']}, "
          f"{'with' if result['audio'] else 'without'} speech)")
    if args.policy is not None:
        _report_closed_loop(result, args.policy, Path(args.session_out or Path(args.out).with_suffix("")))
    return 0


def _report_closed_loop(rendered: dict, policy: str, out: Path, prefix: str = "") -> None:
    """The rendered closed-loop interview's result, transcript and wear report into ``out``."""
    from control.session import write_session

    driver = rendered["driver"]
    loop = write_session(driver.session, driver.result, policy, out)
    s = loop["screening"]
    print(f"{prefix}closed-loop interview of {loop['patient_id']} under {policy}: return {loop['return']:.2f}, "
          f"{len(loop['backchannels'])} backchannels ({loop['mistimed_backchannels']} mistimed), "
          f"PHQ-8 {s['phq8_map_total']} (true {s['phq8_true_total']}), "
          f"{loop['simulated_s']:.0f} s simulated at {loop['real_time_factor']:.0f}x real time")
    print(f"{prefix}result.json, transcript.md and the wear report (wear.md, wear.png) in {out}/")


def _cmd_bench_render(args: argparse.Namespace) -> int:
    from twin.bench import bench_render

    result = bench_render(frames=args.frames, size=_size(args.size))
    print(f"composite_frames_per_second: {result['composite_fps']:.2f}")
    print(f"bare_renderer_frames_per_second: {result['bare_fps']:.2f}")
    print(f"pipeline_cost_vs_bare_render: {result['ratio']:.3f}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    import torch

    from control.train import RunConfig, run

    torch.set_num_threads(args.threads)
    try:
        cfg = RunConfig(algo=args.algo, episodes=args.episodes, seed=args.seed, observation=args.observation,
                        envs=args.envs, eval_every=args.eval_every, eval_envs=args.eval_envs,
                        eval_split=args.eval_split, modality_dropout=args.modality_dropout,
                        cf=not args.no_cf, ua=not args.no_turn_manager, tr=not args.no_rapport_reward,
                        xf=not args.late_fusion, pr=not args.no_prosody,
                        updates_per_transition=args.updates_per_transition, hardware_weight=args.hardware_weight)
    except ValueError as error:
        print(f"ameca-sim: error: {error}", file=sys.stderr)
        return 2
    summary = run(cfg, args.out, progress=_progress(f"train {args.algo}"), log=lambda line: print(line, flush=True))
    m = summary["metrics"]
    print(f"wall_s: {summary['wall_s']}")
    for name in ("reward", "coverage", "rapport", "balance", "pace"):
        print(f"{name}_last_n: {m[name]['last_n']:.4f}  {name}_delta: {m[name]['delta']:+.4f}")
    print(f"summary: {Path(args.out) / 'summary.json'}")
    return 0


def _hardware_weight(text: str) -> float:
    from control.batched import check_hardware_weight

    try:
        return check_hardware_weight(float(text))
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _weights(text: str) -> tuple[float, ...]:
    weights = tuple(_hardware_weight(x) for x in text.split(","))
    if len(set(weights)) != len(weights):
        raise argparse.ArgumentTypeError(f"weights repeat in {text!r}")
    return weights


def _seeds(text: str) -> tuple[int, ...]:
    try:
        seeds = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole numbers, got {text!r}") from None
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"seeds repeat in {text!r}")
    return seeds


def _print_tables(*tables) -> None:
    for table in tables:
        print(f"\n{table.title}\n")
        print(table.markdown())


def _cmd_study(args: argparse.Namespace) -> int:
    from control.experiments import StudyError, study

    algos = tuple(args.algos.split(",")) if args.algos else ("td3", "ppo", "cem")
    try:
        result = study(args.out, preset=args.preset, jobs=args.jobs, resume=args.resume, algos=algos,
                       seeds=args.seeds, episodes=args.episodes, log=lambda line: print(line, flush=True))
    except StudyError as error:
        print(f"ameca-sim: error: {error}", file=sys.stderr)
        return 2
    _print_tables(result["key_outcomes"], result["decision_quality"])
    print(f"tables and figures: {args.out}")
    return 0


def _cmd_ablate(args: argparse.Namespace) -> int:
    from control.experiments import StudyError, ablate

    try:
        result = ablate(args.out, preset=args.preset, jobs=args.jobs, resume=args.resume, seeds=args.seeds,
                        episodes=args.episodes, algo=args.algo, log=lambda line: print(line, flush=True))
    except StudyError as error:
        print(f"ameca-sim: error: {error}", file=sys.stderr)
        return 2
    _print_tables(result["key_outcomes"], result["decision_quality"])
    return 0


def _cmd_tradeoff(args: argparse.Namespace) -> int:
    from control.experiments import StudyError, tradeoff

    if args.twin_sessions < 0:
        print("ameca-sim: error: --twin-sessions must be >= 0", file=sys.stderr)
        return 2
    try:
        result = tradeoff(args.out, weights=args.weights, algos=tuple(args.algos.split(",")), seeds=args.seeds,
                          episodes=args.episodes, eval_every=args.eval_every, jobs=args.jobs, resume=args.resume,
                          eval_episodes=args.eval_episodes, twin_sessions=args.twin_sessions,
                          log=lambda line: print(line, flush=True))
    except (StudyError, ValueError) as error:
        print(f"ameca-sim: error: {error}", file=sys.stderr)
        return 2
    _print_tables(result["table"])
    print(f"table and figure: {Path(args.out) / 'tradeoff.md'}, {Path(args.out) / 'tradeoff.png'}")
    return 0


def _cmd_robustness(args: argparse.Namespace) -> int:
    from control.experiments import StudyError, robustness

    try:
        result = robustness(args.study, args.out, episodes=args.episodes, seed=args.seed,
                            log=lambda line: print(line, flush=True))
    except StudyError as error:
        print(f"ameca-sim: error: {error}", file=sys.stderr)
        return 2
    _print_tables(result["returns"], result["cutpoints"])
    for condition, order in result["ranking"].items():
        print(f"ranking {condition}: {' > '.join(order)}")
    return 0


def _unit_interval(text: str) -> float:
    value = _positive_float(text) if text.strip() not in ("0", "0.0") else 0.0
    if value > 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {value}")
    return value


def _cmd_bench_env(args: argparse.Namespace) -> int:
    from control.bench import bench_env

    result = bench_env(batch=args.batch, steps=args.steps, check=not args.no_check, seed=args.seed)
    for key, value in result.items():
        print(f"{key}: {value}")
    return 0


def _cmd_bench_learners(args: argparse.Namespace) -> int:
    from control.bench import bench_learners

    for key, value in bench_learners(steps=args.steps, eval_episodes=args.eval_episodes, seed=args.seed).items():
        print(f"{key}: {value}")
    return 0


def _cmd_bench_help(args: argparse.Namespace) -> int:
    from control.bench import bench_help

    for key, value in bench_help(args.repeats).items():
        print(f"{key}: {value}")
    return 0


def _cmd_bench_session(args: argparse.Namespace) -> int:
    from control.bench import bench_session

    try:
        result = bench_session(seed=args.seed, policy=args.policy)
    except ValueError as error:
        print(f"ameca-sim: error: {error}", file=sys.stderr)
        return 2
    for key, value in result.items():
        print(f"{key}: {value}")
    return 0


def _cmd_wear_report(args: argparse.Namespace) -> int:
    from control.wear_report import wear_report

    try:
        report = wear_report(args.policy, args.out, patients=args.patients, hours=args.hours, seed=args.seed,
                             log=lambda line: print(line, flush=True))
    except ValueError as error:
        print(f"ameca-sim: error: {error}", file=sys.stderr)
        return 2
    print((Path(args.out) / "wear_report.md").read_text())
    print(f"policies: {', '.join(report['policies'])}")
    return 0


def _cmd_sysid(args: argparse.Namespace) -> int:
    import json

    from twin.specs import load_specs
    from twin.transfer import LogFormatError, identify, read_log

    try:
        import mujoco

        from twin.runtime import default_model_path

        names = {s.name for s in load_specs(mujoco.MjModel.from_xml_path(str(default_model_path())))}
        logs = read_log(args.log, names)
        chosen = [args.actuator] if args.actuator else sorted(logs)
        missing = [a for a in chosen if a not in logs]
        if missing:
            raise LogFormatError(f"{args.log}: no samples for {missing}")
        fits = {name: identify(logs[name]) for name in chosen}
    except LogFormatError as error:
        print(f"ameca-sim: error: {error}", file=sys.stderr)
        return 2
    for name, fit in fits.items():
        p = fit["params"]
        print(f"{name}: gain_scale {p['gain_scale']:.4f}  damping {p['damping']:.4f} N m s/rad  "
              f"friction {p['friction']:.4f} N m  delay {1000 * p['delay_s']:.1f} ms  "
              f"residual {fit['residual_rms_deg']:.4f} deg RMS")
    if args.out:
        from twin.atomic import atomic_write_text

        Path(args.out).mkdir(parents=True, exist_ok=True)
        atomic_write_text(Path(args.out) / "sysid.json", json.dumps(fits, indent=2))
    return 0


def _cmd_transfer(args: argparse.Namespace) -> int:
    from control.transfer_test import transfer

    try:
        transfer(args.policy, args.trials, args.out, ranges=args.ranges, thresholds=args.thresholds, seed=args.seed,
                 log=lambda line: print(line, flush=True))
    except ValueError as error:
        print(f"ameca-sim: error: {error}", file=sys.stderr)
        return 2
    print((Path(args.out) / "transfer.md").read_text())
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ameca-sim", description="MuJoCo twin of the Ameca head and the controller that "
                     "times its screening interviews (PHQ-8, PCL-C): demo, interviews, videos, training, "
                     "studies, wear reports, transfer tests, benchmarks.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    demo = sub.add_parser("demo", help="short end-to-end demo on built-in defaults")
    demo.add_argument("--out", default="renders/demo", help="output folder (default renders/demo)")
    demo.add_argument("--seconds", type=_positive_float, default=60.0, help='length of the twin listening run in seconds (default 60)')
    demo.add_argument("--seed", type=int, default=0, help='seed of every draw (default 0)')
    demo.add_argument("--patient", default="S012", help="patient of the rendered interview")
    demo.set_defaults(func=_cmd_demo)

    twin = sub.add_parser("twin", help="the physical twin").add_subparsers(
        dest="twin_command", required=True, parser_class=_Parser)
    run = twin.add_parser("run", help="run a behaviour script and write logs and a wear report")
    run.add_argument("--script", required=True,
                     help="built-in script name (listening, gaze_shifts, speaking) or a JSON path")
    run.add_argument("--seconds", type=_positive_float, default=None,
                     help="run time in seconds (default: the script's duration)")
    run.add_argument("--out", required=True, help="output folder")
    run.add_argument("--seed", type=int, default=0, help='seed of the twin (default 0)')
    run.add_argument("--log-hz", type=_positive_float, default=None,
                     help="log rate, at most the 100 Hz control rate (default: 100 Hz, "
                          "decimated for runs over ~20 minutes to keep the log under ~200 MB)")
    run.set_defaults(func=_cmd_twin_run)

    snap = twin.add_parser("snapshot", help="render the head at rest to a PNG")
    snap.add_argument("--out", required=True, help="PNG path")
    snap.add_argument("--size", default="480x400", help="per-view size, WIDTHxHEIGHT")
    snap.add_argument("--cameras", default="face_front,three_quarter",
                      help="comma-separated camera names")
    snap.add_argument("--seed", type=int, default=0, help='seed of the twin (default 0)')
    snap.set_defaults(func=_cmd_twin_snapshot)

    score = sub.add_parser("score", help="score a PHQ-8 or PCL-C by hand")
    score.add_argument("--instrument", required=True, choices=["phq8", "pclc"], help="the questionnaire")
    score.add_argument("--items", required=True, help="comma-separated answers, NA for a missing item")
    score.add_argument("--cutpoint", type=int, default=None, help="default 10 (PHQ-8) or 44 (PCL-C)")
    score.add_argument("--prorate", action="store_true", help="prorate up to a quarter of missing items")
    score.add_argument("--json", action="store_true", help='print JSON instead of lines')
    score.set_defaults(func=_cmd_score)

    interp = sub.add_parser("interpret", help="interpret one answer")
    interp.add_argument("--instrument", required=True, choices=["phq8", "pclc"], help="the questionnaire")
    interp.add_argument("text", help="the answer text")
    interp.add_argument("--json", action="store_true", help='print JSON instead of lines')
    interp.set_defaults(func=_cmd_interpret)

    cohort = sub.add_parser("cohort", help="write the patient cohort as JSON")
    cohort.add_argument("--out", required=True, help="output folder")
    cohort.add_argument("--source", nargs="+", default=["synthetic"], metavar="synthetic|edaic PATH",
                        help="synthetic (default) or edaic PATH to a licensed E-DAIC release")
    cohort.add_argument("--seed", type=int, default=0, help='cohort seed (default 0)')
    cohort.set_defaults(func=_cmd_cohort)

    interview = sub.add_parser("interview", help="run one text interview under the rule timing policy")
    interview.add_argument("--patient", required=True, help="patient id, e.g. S012 (see `ameca-sim cohort`)")
    interview.add_argument("--seed", type=int, default=0, help="interview seed: fixes the patient's draws, the crisis plan included (default 0)")
    interview.add_argument("--cohort-seed", type=int, default=0, help='seed of the synthetic cohort (default 0)')
    interview.add_argument("--out", required=True, help="output folder")
    interview.add_argument("--policy", default=None,
                           help="reference, rule or a checkpoint: a closed-loop interview on the twin instead")
    interview.set_defaults(func=_cmd_interview)

    render = sub.add_parser("render", help="render an interview to a video (closed loop with --policy)")
    render.add_argument("--patient", required=True, help="patient id, e.g. S012")
    render.add_argument("--seconds", type=_positive_float, default=None, help="cut the video at this length")
    render.add_argument("--items", type=_positive_int, default=2, help="questionnaire items to play (default 2; 25 for all)")
    render.add_argument("--size", default="960x540", help="WIDTHxHEIGHT (default 960x540)")
    render.add_argument("--fps", type=_positive_float, default=30.0, help='frames per second (default 30)')
    render.add_argument("--seed", type=int, default=0, help='interview seed (default 0)')
    render.add_argument("--appearance", default=None, help="patient look preset (default: one per patient)")
    render.add_argument("--no-audio", action="store_true", help="skip espeak-ng speech even where installed")
    render.add_argument("--out", required=True, help="output .mp4 (or .gif)")
    render.add_argument("--policy", default=None,
                        help="reference, rule or a checkpoint: the policy times every turn through the twin "
                             "(default: the scripted text interview)")
    render.add_argument("--session-out", default=None,
                        help="with --policy: folder for result.json, transcript.md and the wear report "
                             "(default: the video's path without its suffix)")
    render.set_defaults(func=_cmd_render)

    train = sub.add_parser("train", help="train a timing policy (TD3, PPO or CEM) on the batched interview")
    train.add_argument("--algo", choices=("td3", "ppo", "cem"), default="td3", help='learner (default td3)')
    train.add_argument("--episodes", type=_positive_int, default=3000, help='training episodes (default 3000)')
    train.add_argument("--seed", type=int, default=0, help='seed of the run (default 0)')
    train.add_argument("--out", required=True, help='output folder (refused if it holds a finished run)')
    train.add_argument("--observation", choices=("dict", "vector"), default="dict", help='observation layout (default dict)')
    train.add_argument("--envs", type=_positive_int, default=16, help="patients stepped together (not CEM)")
    train.add_argument("--eval-every", type=_positive_int, default=100, help='evaluate every N episodes (default 100)')
    train.add_argument("--eval-envs", type=_positive_int, default=16, help='evaluation patients per round (default 16)')
    train.add_argument("--eval-split", choices=("train", "heldout"), default="train", help='patients the evaluation rounds draw from (default train)')
    train.add_argument("--modality-dropout", type=_unit_interval, default=0.0, help='probability in [0, 1] that each modality drops per step (default 0)')
    train.add_argument("--updates-per-transition", type=_positive_float, default=0.25, help="TD3 only")
    train.add_argument("--threads", type=_positive_int, default=1, help="torch threads")
    train.add_argument("--no-cf", action="store_true", help="ablation CF: no counterfactual consistency loss")
    train.add_argument("--no-turn-manager", action="store_true", help="ablation UA: turn manager off")
    train.add_argument("--no-rapport-reward", action="store_true", help="ablation TR: rapport dropped from the reward")
    train.add_argument("--late-fusion", action="store_true", help="ablation XF: late concatenation, no transformer")
    train.add_argument("--no-prosody", action="store_true", help="ablation PR: no prosodic turn-end cue")
    train.add_argument("--hardware-weight", type=_hardware_weight, default=None,
                       help="w_hw in [0, 1): hardware economy (wear) as an 11th metric with this share of the "
                            "preference (default: off, the paper's ten metrics)")
    train.set_defaults(func=_cmd_train)

    for name, text in (("study", "the three learners over several seeds: tables and figures"),
                       ("ablate", "ours and each of CF, UA, TR, XF, PR removed, one at a time")):
        cmd = sub.add_parser(name, help=text)
        cmd.add_argument("--preset", choices=("quick", "paper"), default="quick", help="quick (minutes) or paper (the paper's budget) (default quick)")
        cmd.add_argument("--out", required=True, help='output folder (an existing one needs --resume)')
        cmd.add_argument("--resume", action="store_true", help="keep finished runs, redo the rest")
        cmd.add_argument("--jobs", type=_positive_int, default=2, help="runs in parallel processes")
        cmd.add_argument("--seeds", type=_seeds, default=None, help="override the preset's seeds, e.g. 0,1,2")
        cmd.add_argument("--episodes", type=_positive_int, default=None, help="override the preset's episodes")
        if name == "study":
            cmd.add_argument("--algos", default=None, help="subset of td3,ppo,cem")
            cmd.set_defaults(func=_cmd_study)
        else:
            cmd.add_argument("--algo", choices=("td3", "ppo"), default="td3", help="learner (default td3)")
            cmd.set_defaults(func=_cmd_ablate)
    trade = sub.add_parser("tradeoff", help="each learner trained at several hardware weights: rapport and "
                                            "coverage against wear per interview")
    trade.add_argument("--out", required=True, help='output folder (an existing one needs --resume)')
    trade.add_argument("--weights", type=_weights, default=(0.0, 0.3, 0.6, 0.9),
                       help="hardware weights w_hw in [0, 1), comma-separated (default 0,0.3,0.6,0.9)")
    trade.add_argument("--algos", default="td3,ppo,cem", help="subset of td3,ppo,cem")
    trade.add_argument("--seeds", type=_seeds, default=(0,), help='comma-separated seeds (default 0)')
    trade.add_argument("--episodes", type=_positive_int, default=1000, help='training episodes per run (default 1000)')
    trade.add_argument("--eval-every", type=_positive_int, default=100, help='evaluate every N episodes (default 100)')
    trade.add_argument("--eval-episodes", type=_positive_int, default=256, help='evaluation episodes per final policy (default 256)')
    trade.add_argument("--twin-sessions", type=int, default=2,
                       help="closed-loop twin interviews per policy to check the wear surrogate (0: none)")
    trade.add_argument("--jobs", type=_positive_int, default=2, help='runs in parallel processes (default 2)')
    trade.add_argument("--resume", action="store_true", help="keep finished runs, redo the rest")
    trade.set_defaults(func=_cmd_tradeoff)
    robust = sub.add_parser("robustness", help="a finished study's policies under dropout, held-out patients, cutpoints")
    robust.add_argument("--study", required=True, help="the folder of a finished `ameca-sim study`")
    robust.add_argument("--out", default=None, help="default: the study folder")
    robust.add_argument("--episodes", type=_positive_int, default=256, help='episodes per run and condition (default 256)')
    robust.add_argument("--seed", type=int, default=7, help='seed of the evaluation episodes (default 7)')
    robust.set_defaults(func=_cmd_robustness)

    wear = sub.add_parser("wear-report", help="actuator wear of closed-loop interviews, per policy")
    wear.add_argument("--policy", action="append", required=True,
                      help="reference, rule or a checkpoint; repeat to compare policies")
    wear.add_argument("--patients", type=_positive_int, default=3, help='closed-loop interviews per policy (default 3)')
    wear.add_argument("--hours", type=_positive_float, default=100.0, help="deployment to project the rates over")
    wear.add_argument("--seed", type=int, default=0, help='seed of the first interview (default 0)')
    wear.add_argument("--out", required=True, help='output folder')
    wear.set_defaults(func=_cmd_wear_report)

    sysid = sub.add_parser("sysid", help="fit gain, damping, friction and delay to a joint log (twin.transfer format)")
    sysid.add_argument("--log", required=True, help="CSV: time_s,actuator,target_rad,measured_rad")
    sysid.add_argument("--actuator", default=None, help="default: every actuator in the log")
    sysid.add_argument("--out", default=None, help="folder for sysid.json")
    sysid.set_defaults(func=_cmd_sysid)

    transfer = sub.add_parser("transfer", help="a policy's interviews on randomised heads, pass / fail")
    transfer.add_argument("--policy", required=True, help="reference, rule or a checkpoint")
    transfer.add_argument("--trials", type=_positive_int, default=5, help='randomised heads (default 5)')
    transfer.add_argument("--ranges", default=None, help="JSON randomisation ranges (twin.transfer.DEFAULT_RANGES)")
    transfer.add_argument("--thresholds", default=None, help="JSON pass / fail thresholds")
    transfer.add_argument("--seed", type=int, default=0, help='seed of the draws (default 0)')
    transfer.add_argument("--out", required=True, help='output folder')
    transfer.set_defaults(func=_cmd_transfer)

    bench = sub.add_parser("bench", help="speed benchmarks").add_subparsers(
        dest="bench_command", required=True, parser_class=_Parser)
    bench_twin = bench.add_parser("twin", help="full twin loop vs raw mujoco.rollout")
    bench_twin.add_argument("--seconds", type=_positive_float, default=20.0, help='simulated seconds per run (default 20)')
    bench_twin.add_argument("--script", default="listening", help='behaviour script (default listening)')
    bench_twin.add_argument("--repeats", type=int, default=3, help='runs, best taken (default 3)')
    bench_twin.set_defaults(func=_cmd_bench_twin)
    bench_dialogue = bench.add_parser("dialogue", help="text interviews per second (event timing only)")
    bench_dialogue.add_argument("--interviews", type=int, default=50, help='interviews (default 50)')
    bench_dialogue.add_argument("--seed", type=int, default=0, help='cohort seed (default 0)')
    bench_dialogue.set_defaults(func=_cmd_bench_dialogue)
    bench_render = bench.add_parser("render", help="composite video pipeline vs a bare mujoco.Renderer loop")
    bench_render.add_argument("--frames", type=int, default=60, help='frames (default 60)')
    bench_render.add_argument("--size", default="960x540", help='WIDTHxHEIGHT (default 960x540)')
    bench_render.set_defaults(func=_cmd_bench_render)
    bench_env = bench.add_parser("env", help="batched vs single environments; reference vs best constant action")
    bench_env.add_argument("--batch", type=_positive_int, default=256, help='sub-environments of the batched env (default 256)')
    bench_env.add_argument("--steps", type=_positive_int, default=200, help='steps timed (default 200)')
    bench_env.add_argument("--seed", type=int, default=0, help='seed (default 0)')
    bench_env.add_argument("--no-check", action="store_true", help="skip the reference-vs-constant comparison")
    bench_env.set_defaults(func=_cmd_bench_env)
    bench_learners = bench.add_parser("learners", help="our TD3 vs Stable-Baselines3's TD3, same budget")
    bench_learners.add_argument("--steps", type=_positive_int, default=5000, help='environment steps per learner (default 5000)')
    bench_learners.add_argument("--eval-episodes", type=_positive_int, default=32, help='held-out evaluation episodes (default 32)')
    bench_learners.add_argument("--seed", type=int, default=0, help='seed (default 0)')
    bench_learners.set_defaults(func=_cmd_bench_learners)
    bench_help = bench.add_parser("help", help="wall time of `ameca-sim --help` as a new process (best of 5)")
    bench_help.add_argument("--repeats", type=_positive_int, default=5, help="processes timed (default 5)")
    bench_help.set_defaults(func=_cmd_bench_help)
    bench_session = bench.add_parser("session", help="one closed-loop 25-item interview on the twin, no rendering")
    bench_session.add_argument("--policy", default="reference", help="reference, rule or a checkpoint")
    bench_session.add_argument("--seed", type=int, default=0, help='interview seed (default 0)')
    bench_session.set_defaults(func=_cmd_bench_session)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, KeyError, OSError, RuntimeError) as exc:
        # Library errors carry a message naming the file, command or value at fault.
        text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
        message = text.strip().splitlines()[0] if text.strip() else type(exc).__name__
        print(f"ameca-sim: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
