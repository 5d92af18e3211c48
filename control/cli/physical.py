"""The twin: ``twin run``, ``twin excite``, ``twin snapshot``, ``sysid``."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from control.cli.common import Parser, fail, positive_float, progress, size


def _twin_run(args: argparse.Namespace) -> int:
    from twin.run import run_script_to_dir

    tracking = run_script_to_dir(args.script, args.out, seconds=args.seconds, seed=args.seed,
                                 log_hz=args.log_hz, progress=progress(f"twin {args.script}"),
                                 params=args.params, log_csv=args.log_csv, physics=args.physics)
    print(f"wrote {Path(args.out)}/: config.json log.npz events.jsonl tracking.json wear.json wear.md wear.png")
    if args.log_csv:
        print(f"wrote {args.log_csv}: every actuator's setpoint and angle at every control tick (sysid log)")
    print(f"tracking_rms_deg_max: {tracking['tracking_rms_deg_max']:.4f}")
    return 0


def _twin_excite(args: argparse.Namespace) -> int:
    import json

    from twin.atomic import atomic_write_text
    from twin.transfer import excitation_script

    if Path(args.out).exists():
        return fail(f"{args.out} exists: a finished script is never overwritten; pick another --out")
    script = excitation_script(args.actuator, seconds=args.seconds, seed=args.seed, amplitude_rad=args.amplitude_rad)
    atomic_write_text(args.out, json.dumps(script, indent=1) + "\n")
    print(f"wrote {args.out}: {len(script['commands'])} set commands on {args.actuator} over {args.seconds:g} s "
          f"(run it with: ameca-sim twin run --script {args.out} --log-csv LOG.csv --out DIR)")
    return 0


def _twin_snapshot(args: argparse.Namespace) -> int:
    from twin.run import snapshot_to_png

    width, height = snapshot_to_png(args.out, size(args.size), tuple(args.cameras.split(",")), args.seed)
    print(f"wrote {args.out} ({width}x{height})")
    return 0


# sysid's exit status when a fit is not identified (the fits are still written, marked so).
NOT_IDENTIFIED_EXIT = 3


def _sysid(args: argparse.Namespace) -> int:
    from twin.transfer import LogFormatError, identify_log, load_twin_params

    try:
        truth = load_twin_params(args.truth) if args.truth is not None else None
        fits = identify_log(args.log, args.actuator, args.out, truth=truth)
    except LogFormatError as error:
        return fail(str(error))
    units = {"gain_scale": ("", 1.0, ".4f"), "damping": (" N m s/rad", 1.0, ".4f"), "friction": (" N m", 1.0, ".4f"),
             "delay_s": (" ms", 1000.0, ".1f")}
    unidentified = []
    for name, fit in fits.items():
        if not fit["identified"]:
            unidentified.append(name)
            print(f"{name}: NOT IDENTIFIED")
            for reason in fit["reasons"]:
                print(f"  not identified: {reason}")
            p = fit["unidentified_fit"]
            if p is None:
                continue
            print(f"  (the rejected fit, not a result: gain_scale {p['gain_scale']:.4g}, damping {p['damping']:.4g}, "
                  f"friction {p['friction']:.4g}, delay {1000 * p['delay_s']:.1f} ms; residual "
                  f"{fit['residual_rms_deg']:.4f} deg RMS, noise floor {math.degrees(fit['noise_floor_rad']):.4f} deg)")
            continue
        p = fit["params"]
        print(f"{name}: identified; residual {fit['residual_rms_deg']:.4f} deg RMS "
              f"(noise floor {math.degrees(fit['noise_floor_rad']):.4f} deg)")
        for key, (unit, k, fmt) in units.items():
            line = (f"  {key:10s} {k * p[key]:{fmt}}{unit} ± {k * fit['standard_error'][key]:{fmt}}"
                    f"   nominal {k * fit['nominal'][key]:{fmt}}")
            if "truth" in fit:
                true = fit["truth"][key]
                error = f"{100 * (p[key] - true) / true:+.1f} %" if true else f"{k * (p[key] - true):+{fmt}}{unit}"
                line += f"   truth {k * true:{fmt}}   error {error}"
            print(line)
        if p["friction"] < fit["resolution"]["friction"]:
            print(f"  (no Coulomb friction detected: below the {fit['resolution']['friction']:.3g} N m the fit resolves)")
    if args.out:
        print(f"wrote {Path(args.out) / 'sysid.json'}")
    if unidentified:
        print(f"ameca-sim: warning: NOT IDENTIFIED: {', '.join(unidentified)} (the log does not determine "
              f"{'its' if len(unidentified) == 1 else 'their'} parameters; see the reasons above)", file=sys.stderr)
        return NOT_IDENTIFIED_EXIT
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
    run.add_argument("--params", default=None, metavar="FILE",
                     help='known head parameters, JSON: {"delay_s": s, "sensor_noise_rad": rad, "actuators": '
                          '{name: {"gain_scale": x, "damping": N m s/rad, "friction": N m}}} (default: nominal)')
    run.add_argument("--log-csv", default=None, metavar="PATH",
                     help="also write the sysid log (CSV time_s,actuator,target_rad,measured_rad at 100 Hz, "
                          "every actuator; runs of at most an hour)")
    run.add_argument("--physics", default=None, choices=["accurate", "fast"],
                     help="physics preset (default: the model's own, accurate: RK4 at 1/700 s; fast: implicitfast at "
                          "5 ms, about 3x quicker, its wear figures not to be read)")
    run.set_defaults(func=_twin_run)

    excite = twin.add_parser("excite", help="write a behaviour script that excites one actuator for sysid")
    excite.add_argument("--actuator", required=True, help="joint name, e.g. neck_upper_pitch")
    excite.add_argument("--out", required=True, help="script path (.json) for twin run --script")
    excite.add_argument("--seconds", type=positive_float, default=10.0, help="script length (default 10)")
    excite.add_argument("--seed", type=int, default=0, help="seed of the targets (default 0)")
    excite.add_argument("--amplitude-rad", type=positive_float, default=0.15,
                        help="largest step from the middle of the joint's range (default 0.15)")
    excite.set_defaults(func=_twin_excite)

    snap = twin.add_parser("snapshot", help="render the head at rest to a PNG")
    snap.add_argument("--out", required=True, help="PNG path")
    snap.add_argument("--size", default="480x400", help="per-view size, WIDTHxHEIGHT")
    snap.add_argument("--cameras", default="face_front,three_quarter", help="comma-separated camera names")
    snap.add_argument("--seed", type=int, default=0, help="seed of the twin (default 0)")
    snap.set_defaults(func=_twin_snapshot)

    sysid = sub.add_parser("sysid", help="fit gain, damping, friction and delay to a joint log (twin.transfer format)")
    sysid.add_argument("--log", required=True, help="CSV: time_s,actuator,target_rad,measured_rad")
    sysid.add_argument("--actuator", default=None, help="default: every actuator in the log")
    sysid.add_argument("--out", default=None, help="folder for sysid.json (refused if it holds one)")
    sysid.add_argument("--truth", default=None, metavar="FILE",
                       help="the --params file the log was made with: prints each fit's error against it")
    sysid.set_defaults(func=_sysid)
