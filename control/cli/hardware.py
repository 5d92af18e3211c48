"""Hardware-facing reports: ``wear-report``, ``transfer``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from control.cli.common import fail, keep_options, log, non_negative_int, positive_float, positive_int


def _wear_report(args: argparse.Namespace) -> int:
    from control.closed_loop.session import checkpoint_paths, policy_from
    from control.closed_loop.wear_report import wear_report
    from twin.runfolder import FolderError, claim

    for spec in args.policy or []:  # every policy readable before the folder is made
        try:
            policy_from(spec)
        except (OSError, ValueError, KeyError) as error:
            return fail(f"--policy {spec}: {error}")
    try:
        lock = claim(args.out, overwrite=args.overwrite, what="wear report", log=log, resumable=False,
                     inputs=checkpoint_paths(args.policy))
    except FolderError as error:
        return fail(str(error))
    try:
        report = wear_report(args.policy, args.out, patients=args.patients, hours=args.hours, seed=args.seed, log=log)
    except ValueError as error:
        return fail(str(error))
    finally:
        lock.release()
    print((Path(args.out) / "wear_report.md").read_text())
    print(f"policies: {', '.join(report['policies'])}")
    return 0


# transfer --replay-trial's exit status when the rerun differs from the record.
REPLAY_DIFFERS_EXIT = 3


def _transfer(args: argparse.Namespace) -> int:
    from control.closed_loop.transfer_test import describe, replay_trial, transfer

    if args.replay_trial is not None or args.from_ is not None:
        if args.replay_trial is None or args.from_ is None:
            return fail("--replay-trial N and --from DIR/transfer.json go together")
        given = [flag for flag, value in (("--policy", args.policy), ("--trials", args.trials),
                                          ("--ranges", args.ranges), ("--thresholds", args.thresholds),
                                          ("--seed", args.seed), ("--out", args.out),
                                          ("--physics", args.physics)) if value is not None]
        given += ["--overwrite"] if args.overwrite else []
        if given:
            return fail(f"a replay takes its policy, draw, seed and thresholds from --from; drop {', '.join(given)}")
        result = replay_trial(args.from_, args.replay_trial, log=log)
        row = result["replayed"]
        print(f"trial {args.replay_trial}: {describe(row)} (tracking {row['tracking_rms_deg']:.4f} deg, gaze "
              f"{row['gaze_error_deg']:.4f} deg, degradation {row['return_degradation']:+.4f})")
        if result["same"]:
            print(f"same result as recorded in {args.from_}")
            return 0
        print(f"ameca-sim: warning: the rerun differs from {args.from_} in {', '.join(result['differences'])}",
              file=sys.stderr)
        return REPLAY_DIFFERS_EXIT
    missing = [flag for flag, value in (("--policy", args.policy), ("--out", args.out)) if value is None]
    if missing:
        return fail(f"the following arguments are required: {', '.join(missing)}")
    try:
        transfer(args.policy, 5 if args.trials is None else args.trials, args.out, ranges=args.ranges,
                 thresholds=args.thresholds, seed=0 if args.seed is None else args.seed, log=log,
                 physics=args.physics, overwrite=args.overwrite)
    except ValueError as error:
        return fail(str(error))
    print((Path(args.out) / "transfer.md").read_text())
    return 0


def add_commands(sub) -> None:
    wear = sub.add_parser("wear-report", help="actuator wear of closed-loop interviews, per policy")
    wear.add_argument("--policy", action="append", required=True,
                      help="reference, rule or a checkpoint; repeat to compare policies")
    wear.add_argument("--patients", type=positive_int, default=3, help="closed-loop interviews per policy (default 3)")
    wear.add_argument("--hours", type=positive_float, default=100.0,
                      help="deployment to project the rates over (default 100)")
    wear.add_argument("--seed", type=non_negative_int, default=0, help="seed of the first interview (default 0)")
    wear.add_argument("--out", required=True, help="output folder (an existing one needs --overwrite)")
    keep_options(wear)
    wear.set_defaults(func=_wear_report)

    transfer = sub.add_parser("transfer", help="a policy's interviews on randomised heads, pass / fail")
    transfer.add_argument("--policy", default=None, help="reference, rule or a checkpoint")
    transfer.add_argument("--trials", type=positive_int, default=None, help="randomised heads (default 5)")
    transfer.add_argument("--ranges", default=None, help="JSON randomisation ranges (twin.transfer.DEFAULT_RANGES)")
    transfer.add_argument("--thresholds", default=None, help="JSON pass / fail thresholds")
    transfer.add_argument("--seed", type=non_negative_int, default=None, help="seed of the draws (default 0)")
    transfer.add_argument("--out", default=None, help="output folder (a new or empty one, unless --overwrite)")
    keep_options(transfer)
    transfer.add_argument("--physics", default=None, choices=["accurate", "fast"],
                          help="physics preset (default: the model's own, accurate; fast is about 3x quicker "
                               "but its wear figures, the service interval, are not to be read)")
    transfer.add_argument("--replay-trial", type=non_negative_int, default=None, metavar="N",
                          help="rerun trial N of --from on its recorded draw and check the result is the same")
    transfer.add_argument("--from", dest="from_", default=None, metavar="FILE",
                          help="the transfer.json to replay a trial of")
    transfer.set_defaults(func=_transfer)
