"""Rendered interviews, the demo and a patient's answers voiced and heard: ``demo``, ``render``, ``hear``."""

from __future__ import annotations

import argparse
from pathlib import Path

from control.cli.common import fail, positive_float, positive_int, progress, size


def _demo(args: argparse.Namespace) -> int:
    from control.experiments.demo import run_demo
    from twin.runfolder import FolderError

    try:
        run_demo(args.out, seconds=args.seconds, seed=args.seed, patient=args.patient,
                 progress=progress, log=lambda line: print(f"demo: {line}", flush=True))
    except FolderError as error:
        return fail(str(error))
    return 0


def _render(args: argparse.Namespace) -> int:
    from control.closed_loop.video import render_interview, write_rendered_session
    from dialogue import protocol
    from dialogue.instruments import verdict_line

    if args.session_out is not None and args.policy is None:
        return fail("--session-out needs --policy (the scripted video has no closed-loop session)")
    try:
        result = render_interview(args.patient, args.out, seconds=args.seconds, size=size(args.size), fps=args.fps,
                                  seed=args.seed, items=args.items, appearance=args.appearance,
                                  audio=not args.no_audio, progress=progress(f"render {args.patient}"),
                                  notice=lambda line: print(f"ameca-sim: {line}", flush=True),
                                  policy=args.policy)
    except (ValueError, KeyError) as error:
        return fail(error.args[0] if isinstance(error, KeyError) else str(error))
    print(f"wrote {args.out}: {result['frames']} frames at {result['fps']:g} fps "
          f"({result['duration_s']:.1f} s, appearance {result['appearance']}, "
          f"{'with' if result['audio'] else 'without'} speech)")
    if args.policy is not None:
        out = Path(args.session_out or Path(args.out).with_suffix(""))
        loop = write_rendered_session(result, args.policy, out)
        s = loop["screening"]
        print(f"closed-loop interview of {loop['patient_id']} under {args.policy}: return {loop['return']:.2f}, "
              f"{len(loop['backchannels'])} backchannels ({loop['mistimed_backchannels']} mistimed), "
              f"{verdict_line(s['phq8'])}, "
              f"{loop['simulated_s']:.0f} s simulated at {loop['real_time_factor']:.0f}x real time")
        for event in loop["safety_events"]:
            print(f"safety: {protocol.describe_event(event)}")
        print(f"result.json, audit.jsonl, transcript.md and the wear report (wear.md, wear.png) in {out}/")
    return 0


def _hear(args: argparse.Namespace) -> int:
    from control.closed_loop.hearing import hear_patient, markdown
    from twin.atomic import atomic_write_json
    from twin.video import espeak_exe

    if espeak_exe() is None:
        return fail("espeak-ng is not installed (Debian: apt-get install espeak-ng): the answers cannot be voiced")
    if args.json is not None and Path(args.json).exists():
        return fail(f"{args.json} exists: a finished result is never overwritten")
    try:
        result = hear_patient(args.patient, args.answers, args.seed, args.snr_db, args.wav_dir)
    except ValueError as error:
        return fail(str(error))
    print(markdown(result), end="")
    if args.json is not None:
        atomic_write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


def add_commands(sub) -> None:
    demo = sub.add_parser("demo", help="short end-to-end demo on built-in defaults")
    demo.add_argument("--out", default="renders/demo", help="output folder (default renders/demo)")
    demo.add_argument("--seconds", type=positive_float, default=60.0,
                      help="length of the twin listening run in seconds (default 60)")
    demo.add_argument("--seed", type=int, default=0, help="seed of every draw (default 0)")
    demo.add_argument("--patient", default="S012", help="patient of the rendered interview (default S012)")
    demo.set_defaults(func=_demo)

    hear = sub.add_parser("hear", help="a patient's answers voiced with espeak-ng and heard back: pauses, "
                                       "end-of-turn cues, κ")
    hear.add_argument("--patient", default="S012", help="patient id (default S012)")
    hear.add_argument("--answers", type=positive_int, default=4, help="answers, from the first item (default 4)")
    hear.add_argument("--seed", type=int, default=0, help="seed of the patient's answers and the noise (default 0)")
    hear.add_argument("--snr-db", type=float, default=None, help="add white noise at this SNR (default: clean)")
    hear.add_argument("--wav-dir", default=None, help="also write each answer's audio there")
    hear.add_argument("--json", default=None, help="also write the result as JSON there")
    hear.set_defaults(func=_hear)

    render = sub.add_parser("render", help="render an interview to a video (closed loop with --policy)")
    render.add_argument("--patient", required=True, help="patient id, e.g. S012")
    render.add_argument("--seconds", type=positive_float, default=None, help="cut the video at this length")
    render.add_argument("--items", type=positive_int, default=2,
                        help="questionnaire items to play (default 2; 25 for all)")
    render.add_argument("--size", default="960x540", help="WIDTHxHEIGHT (default 960x540)")
    render.add_argument("--fps", type=positive_float, default=30.0, help="frames per second (default 30)")
    render.add_argument("--seed", type=int, default=0, help="interview seed (default 0)")
    render.add_argument("--appearance", default=None, help="patient look preset (default: one per patient)")
    render.add_argument("--no-audio", action="store_true", help="skip espeak-ng speech even where installed")
    render.add_argument("--out", required=True, help="output .mp4 (or .gif)")
    render.add_argument("--policy", default=None,
                        help="reference, rule or a checkpoint: the policy times every turn through the twin "
                             "(default: the scripted text interview)")
    render.add_argument("--session-out", default=None,
                        help="with --policy: folder for result.json, audit.jsonl, transcript.md and the wear "
                             "report (default: the video's path without its suffix)")
    render.set_defaults(func=_render)
