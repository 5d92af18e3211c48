"""The twin: ``twin run``, ``twin snapshot``, ``sysid``."""

from __future__ import annotations

import argparse
from pathlib import Path

from control.cli.common import Parser, fail, positive_float, progress, size


def _twin_run(args: argparse.Namespace) -> int:
    from twin.run import run_script_to_dir

    tracking = run_script_to_dir(args.script, args.out, seconds=args.seconds, seed=args.seed,
                                 log_hz=args.log_hz, progress=progress(f"twin {args.script}"))
    print(f"wrote {Path(args.out)}/: config.json log.npz events.jsonl tracking.json wear.json wear.md wear.png")
    print(f"tracking_rms_deg_max: {tracking['tracking_rms_deg_max']:.4f}")
    return 0


def _twin_snapshot(args: argparse.Namespace) -> int:
    from twin.run import snapshot_to_png

    width, height = snapshot_to_png(args.out, size(args.size), tuple(args.cameras.split(",")), args.seed)
    print(f"wrote {args.out} ({width}x{height})")
    return 0


def _sysid(args: argparse.Namespace) -> int:
    from twin.transfer import LogFormatError, identify_log

    try:
        fits = identify_log(args.log, args.actuator, args.out)
    except LogFormatError as error:
        return fail(str(error))
    for name, fit in fits.items():
        p = fit["params"]
        print(f"{name}: gain_scale {p['gain_scale']:.4f}  damping {p['damping']:.4f} N m s/rad  "
              f"friction {p['friction']:.4f} N m  delay {1000 * p['delay_s']:.1f} ms  "
              f"residual {fit['residual_rms_deg']:.4f} deg RMS")
    return 0


def add_commands(sub) -> None:
    twin = sub.add_parser("twin", help="the physical twin").add_subparsers(
        dest="twin_command", required=True, parser_class=Parser)
    run = twin.add_parser("run", help="run a behaviour script and write logs and a wear report")
    run.add_argument("--script", required=True,
                     help="built-in script name (listening, gaze_shifts, speaking) or a JSON path")
    run.add_argument("--seconds", type=positive_float, default=None,
                     help="run time in seconds (default: the script's duration)")
    run.add_argument("--out", required=True, help="output folder")
    run.add_argument("--seed", type=int, default=0, help="seed of the twin (default 0)")
    run.add_argument("--log-hz", type=positive_float, default=None,
                     help="log rate, at most the 100 Hz control rate (default: 100 Hz, "
                          "decimated for runs over ~20 minutes to keep the log under ~200 MB)")
    run.set_defaults(func=_twin_run)

    snap = twin.add_parser("snapshot", help="render the head at rest to a PNG")
    snap.add_argument("--out", required=True, help="PNG path")
    snap.add_argument("--size", default="480x400", help="per-view size, WIDTHxHEIGHT")
    snap.add_argument("--cameras", default="face_front,three_quarter", help="comma-separated camera names")
    snap.add_argument("--seed", type=int, default=0, help="seed of the twin (default 0)")
    snap.set_defaults(func=_twin_snapshot)

    sysid = sub.add_parser("sysid", help="fit gain, damping, friction and delay to a joint log (twin.transfer format)")
    sysid.add_argument("--log", required=True, help="CSV: time_s,actuator,target_rad,measured_rad")
    sysid.add_argument("--actuator", default=None, help="default: every actuator in the log")
    sysid.add_argument("--out", default=None, help="folder for sysid.json")
    sysid.set_defaults(func=_sysid)
