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
    return 0


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ameca-sim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    demo = sub.add_parser("demo", help="short end-to-end demo on built-in defaults")
    demo.add_argument("--out", default="renders/demo", help="output folder (default renders/demo)")
    demo.add_argument("--seconds", type=_positive_float, default=60.0)
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(func=_cmd_demo)

    twin = sub.add_parser("twin", help="the physical twin").add_subparsers(
        dest="twin_command", required=True, parser_class=_Parser)
    run = twin.add_parser("run", help="run a behaviour script and write logs and a wear report")
    run.add_argument("--script", required=True,
                     help="built-in script name (listening, gaze_shifts, speaking) or a JSON path")
    run.add_argument("--seconds", type=_positive_float, default=None,
                     help="run time in seconds (default: the script's duration)")
    run.add_argument("--out", required=True, help="output folder")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--log-hz", type=_positive_float, default=None,
                     help="log rate, at most the 100 Hz control rate (default: 100 Hz, "
                          "decimated for runs over ~20 minutes to keep the log under ~200 MB)")
    run.set_defaults(func=_cmd_twin_run)

    snap = twin.add_parser("snapshot", help="render the head at rest to a PNG")
    snap.add_argument("--out", required=True, help="PNG path")
    snap.add_argument("--size", default="480x400", help="per-view size, WIDTHxHEIGHT")
    snap.add_argument("--cameras", default="face_front,three_quarter",
                      help="comma-separated camera names")
    snap.add_argument("--seed", type=int, default=0)
    snap.set_defaults(func=_cmd_twin_snapshot)

    bench = sub.add_parser("bench", help="speed benchmarks").add_subparsers(
        dest="bench_command", required=True, parser_class=_Parser)
    bench_twin = bench.add_parser("twin", help="full twin loop vs raw mujoco.rollout")
    bench_twin.add_argument("--seconds", type=_positive_float, default=20.0)
    bench_twin.add_argument("--script", default="listening")
    bench_twin.add_argument("--repeats", type=int, default=3)
    bench_twin.set_defaults(func=_cmd_bench_twin)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError, RuntimeError) as exc:
        # Library errors carry a message naming the file, command or value at fault.
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"ameca-sim: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
