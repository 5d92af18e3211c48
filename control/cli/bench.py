"""Speed benchmarks: ``bench twin | dialogue | render | perception | env | learners | session | help``. Each prints
figures measured side by side in one run."""

from __future__ import annotations

import argparse

from control.cli.common import Parser, fail, positive_float, positive_int, size


def _print(result: dict) -> int:
    for key, value in result.items():
        print(f"{key}: {value}")
    return 0


def _twin(args: argparse.Namespace) -> int:
    from twin.bench import bench_twin

    result = bench_twin(seconds=args.seconds, script=args.script, repeats=args.repeats)
    for preset, r in result.items():
        default = " (the default)" if preset == "accurate" else ""
        print(f"{preset}{default}: {r['physics']}")
        print(f"  twin_real_time_factor: {r['twin_real_time_factor']:.1f}")
        print(f"  raw_rollout_real_time_factor: {r['raw_rollout_real_time_factor']:.1f}")
        print(f"  full_loop_cost_vs_raw_physics: {r['full_loop_cost_vs_raw_physics']:.3f}")
        print(f"  joint_deviation_vs_1ms_reference_rad: {r['deviation_vs_1ms_reference_rad']:.1e}")
        print(f"  joint_deviation_vs_converged_rad: {r['deviation_vs_converged_rad']:.1e} ({r['worst_joint']})")
    return 0


def _dialogue(args: argparse.Namespace) -> int:
    from dialogue.bench import bench_interviews

    result = bench_interviews(args.interviews, seed=args.seed)
    print(f"text_interviews_per_second: {result['interviews_per_second']:.2f}")
    print(f"mean_interview_duration_s: {result['mean_duration_s']:.1f}")
    return 0


def _perception(args: argparse.Namespace) -> int:
    from twin.perception import bench

    if args.loop_turns < 0:
        return fail(f"--loop-turns must be 0 or more, got {args.loop_turns}")
    from twin.render import RenderUnavailable, check_gl

    try:
        check_gl()
    except RenderUnavailable as error:
        return fail(f"bench perception needs off-screen rendering: {error}")
    try:
        result = bench(frames=args.frames, seed=args.seed)
    except ValueError as error:
        return fail(str(error))
    if args.loop_turns and "audio" not in result:  # espeak-ng is there: the loop as the swap pays it
        from control.experiments.bench import bench_perceived_loop

        result.update(bench_perceived_loop(episodes=2, steps=max(1, args.loop_turns // 2), seed=args.seed))
    return _print(result)


def _render(args: argparse.Namespace) -> int:
    from twin.bench import bench_render

    result = bench_render(frames=args.frames, size=size(args.size))
    print(f"composite_frames_per_second: {result['composite_fps']:.2f}")
    print(f"bare_renderer_frames_per_second: {result['bare_fps']:.2f}")
    print(f"pipeline_cost_vs_bare_render: {result['ratio']:.3f}")
    return 0


def _env(args: argparse.Namespace) -> int:
    from control.experiments.bench import bench_env

    return _print(bench_env(batch=args.batch, steps=args.steps, check=not args.no_check, seed=args.seed))


def _learners(args: argparse.Namespace) -> int:
    from control.experiments.bench import bench_learners

    return _print(bench_learners(steps=args.steps, eval_episodes=args.eval_episodes, seed=args.seed))


def _session(args: argparse.Namespace) -> int:
    from control.experiments.bench import bench_session

    try:
        return _print(bench_session(seed=args.seed, policy=args.policy))
    except ValueError as error:
        return fail(str(error))


def _help(args: argparse.Namespace) -> int:
    from control.experiments.bench import bench_help

    return _print(bench_help(args.repeats))


def add_commands(sub) -> None:
    bench = sub.add_parser("bench", help="speed benchmarks").add_subparsers(
        dest="bench_command", required=True, parser_class=Parser)
    twin = bench.add_parser("twin", help="full twin loop vs raw mujoco.rollout, per physics preset, "
                                                "with the joint deviation from 1 ms and converged physics")
    twin.add_argument("--seconds", type=positive_float, default=20.0, help="simulated seconds per run (default 20)")
    twin.add_argument("--script", default="listening", help="behaviour script (default listening)")
    twin.add_argument("--repeats", type=positive_int, default=3, help="runs, best taken (default 3)")
    twin.set_defaults(func=_twin)
    dialogue = bench.add_parser("dialogue", help="text interviews per second (event timing only)")
    dialogue.add_argument("--interviews", type=positive_int, default=50, help="interviews (default 50)")
    dialogue.add_argument("--seed", type=int, default=0, help="cohort seed (default 0)")
    dialogue.set_defaults(func=_dialogue)
    render = bench.add_parser("render", help="composite video pipeline vs a bare mujoco.Renderer loop")
    render.add_argument("--frames", type=positive_int, default=60, help="frames (default 60)")
    render.add_argument("--size", default="960x540", help="WIDTHxHEIGHT (default 960x540)")
    render.set_defaults(func=_render)
    perception = bench.add_parser("perception", help="per-turn cost of the robot's perception: eye-camera "
                                                     "render and face extractor")
    perception.add_argument("--frames", type=positive_int, default=64, help="frames timed (default 64)")
    perception.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    perception.add_argument("--loop-turns", type=int, default=12,
                            help="turns of two interviews played under B, perception timed in the loop (default 12; 0: skip)")
    perception.set_defaults(func=_perception)
    env = bench.add_parser("env", help="batched vs single environments; reference vs best constant action")
    env.add_argument("--batch", type=positive_int, default=256, help="sub-environments of the batched env (default 256)")
    env.add_argument("--steps", type=positive_int, default=200, help="steps timed (default 200)")
    env.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    env.add_argument("--no-check", action="store_true", help="skip the reference-vs-constant comparison")
    env.set_defaults(func=_env)
    learners = bench.add_parser("learners", help="our TD3 vs Stable-Baselines3's TD3, same budget")
    learners.add_argument("--steps", type=positive_int, default=25_000,
                          help="environment steps per learner (default 25000: 1000 interviews)")
    learners.add_argument("--eval-episodes", type=positive_int, default=1024,
                          help="held-out evaluation episodes, the same for every policy (default 1024)")
    learners.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    learners.set_defaults(func=_learners)
    session = bench.add_parser("session", help="one closed-loop 25-item interview on the twin, no rendering, "
                                                  "under each physics preset")
    session.add_argument("--policy", default="reference", help="reference, rule or a checkpoint")
    session.add_argument("--seed", type=int, default=0, help="interview seed (default 0)")
    session.set_defaults(func=_session)
    help_ = bench.add_parser("help", help="wall time of `ameca-sim --help` as a new process (best of 5)")
    help_.add_argument("--repeats", type=positive_int, default=5, help="processes timed (default 5)")
    help_.set_defaults(func=_help)
