"""Hardware-facing reports: ``wear-report``, ``transfer``."""

from __future__ import annotations

import argparse
from pathlib import Path

from control.cli.common import fail, log, positive_float, positive_int


def _wear_report(args: argparse.Namespace) -> int:
    from control.closed_loop.wear_report import wear_report

    try:
        report = wear_report(args.policy, args.out, patients=args.patients, hours=args.hours, seed=args.seed, log=log)
    except ValueError as error:
        return fail(str(error))
    print((Path(args.out) / "wear_report.md").read_text())
    print(f"policies: {', '.join(report['policies'])}")
    return 0


def _transfer(args: argparse.Namespace) -> int:
    from control.closed_loop.transfer_test import transfer

    try:
        transfer(args.policy, args.trials, args.out, ranges=args.ranges, thresholds=args.thresholds, seed=args.seed,
                 log=log)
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
    wear.add_argument("--seed", type=int, default=0, help="seed of the first interview (default 0)")
    wear.add_argument("--out", required=True, help="output folder")
    wear.set_defaults(func=_wear_report)

    transfer = sub.add_parser("transfer", help="a policy's interviews on randomised heads, pass / fail")
    transfer.add_argument("--policy", required=True, help="reference, rule or a checkpoint")
    transfer.add_argument("--trials", type=positive_int, default=5, help="randomised heads (default 5)")
    transfer.add_argument("--ranges", default=None, help="JSON randomisation ranges (twin.transfer.DEFAULT_RANGES)")
    transfer.add_argument("--thresholds", default=None, help="JSON pass / fail thresholds")
    transfer.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    transfer.add_argument("--out", required=True, help="output folder")
    transfer.set_defaults(func=_transfer)
