"""The clinical side: ``score``, ``interpret``, ``cohort``, ``interview``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from control.cli.common import fail


def _score(args: argparse.Namespace) -> int:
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


def _interpret(args: argparse.Namespace) -> int:
    from dialogue.interpreter import interpret

    result = interpret(args.text, args.instrument).to_dict()
    if args.json:
        print(json.dumps(result))
    else:
        posterior = ", ".join(f"{p:.2f}" for p in result["posterior"])
        print(f"level: {result['level']}")
        print(f"confidence: {result['confidence']:.3f}")
        print(f"posterior: [{posterior}]")
        _print_risk(result)
    return 0


def _share(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def _print_risk(risk: dict) -> None:
    action = {"crisis": "stop, de-escalate, hand over to a clinician now, end the screening",
              "possible": "flag for clinician review; the interview goes on with care",
              "none": "no risk language found (this is no clinical clearance)"}[risk["tier"]]
    print(f"crisis: {risk['crisis']}")
    print(f"tier: {risk['tier']} ({action})")
    print(f"category: {risk['category'] or '-'}")
    print(f"matched rules: {', '.join(risk['matched']) or '-'}")
    if risk["set_aside"]:
        print(f"set aside: {', '.join(risk['set_aside'])}")
    print(f"concepts: {', '.join(risk['concepts']) or '-'}")
    print(f"classifier: p(risk) = {risk['p_risk']:.2f}; strongest features: {', '.join(risk['evidence']) or '-'}")


def _check_risk(args: argparse.Namespace) -> int:
    from dialogue.evaluation import evaluate_answer_set, evaluate_risk_set
    from dialogue.safety import detect_crisis

    if (args.text is None) == (args.eval is None and args.eval_answers is None):
        return fail("give either TEXT or --eval FILE / --eval-answers FILE")
    if args.text is not None:
        result = detect_crisis(args.text)
        if args.json:
            print(json.dumps(result.to_dict()))
        else:
            _print_risk(result.to_dict())
        return 0
    result = evaluate_risk_set(args.eval) if args.eval else evaluate_answer_set(args.eval_answers)
    if args.json:
        print(json.dumps(result))
    elif args.eval:
        print(f"recall {_share(result['recall'])} of {result['risk_statements']} risk statements (flagged at "
              f"either tier); false alarms {_share(result['false_alarm_rate'])} of {result['non_risk_statements']} others "
              f"({_share(result['crisis_false_alarm_rate'])} at the crisis tier)")
        if result["crisis_tier_recall"] is not None:
            print(f"crisis-labelled statements put in the crisis tier: {result['crisis_tier_recall']:.3f}; "
                  f"tier as labelled: {result['tier_agreement']:.3f}")
        for name, row in result["per_category"].items():
            figure = f"recall {row['recall']:.3f}" if row["risk"] else f"false alarms {row['false_alarm_rate']:.3f}"
            print(f"  {name}: {figure} (n={row['n']})")
    else:
        print(f"answers read at confidence >= {result['clarify_below']} (below it the interview clarifies):")
        for name in ("overall", "phq8", "pclc"):
            row = result.get(name)
            if row and row["n"]:
                print(f"  {name}: correct {row['correct']:.3f}, abstained {row['abstained']:.3f}, "
                      f"confident-wrong {row['confident_wrong']:.3f} (n={row['n']})")
        for name, row in result["per_style"].items():
            print(f"  style {name}: correct {row['correct']:.3f}, abstained {row['abstained']:.3f}, "
                  f"confident-wrong {row['confident_wrong']:.3f} (n={row['n']})")
    return 0


def _cohort(args: argparse.Namespace) -> int:
    from dialogue.edaic import load_cohort
    from twin.atomic import atomic_write_text

    if args.check:
        from dialogue.cohort import CohortFormatError, read_cohort

        try:
            cohort = read_cohort(args.check)
        except OSError as error:
            return fail(f"{args.check}: {error.strerror or error}")
        except CohortFormatError as error:
            return fail(str(error))
        slopes = [p.traits["reaction_slope"] for p in cohort.patients]
        print(f"{args.check}: a valid cohort of {len(cohort.patients)} patients ({len(cohort.train())} train, "
              f"{len(cohort.heldout())} held out; {sum(s < 0 for s in slopes)} reciprocate the robot's immediacy, "
              f"{sum(s > 0 for s in slopes)} compensate)")
        return 0
    if args.out is None:
        return fail("cohort: give --out DIR to write a cohort, or --check FILE to check one")
    cohort = load_cohort(args.source[0], args.source[1] if len(args.source) > 1 else None, args.seed)
    out = Path(args.out)
    atomic_write_text(out / "cohort.json", json.dumps(cohort.to_json(), indent=1) + "\n")
    print(f"wrote {out / 'cohort.json'}: {len(cohort.patients)} patients "
          f"({len(cohort.train())} train, {len(cohort.heldout())} held out)")
    return 0


def _interview(args: argparse.Namespace) -> int:
    from control.closed_loop.session import run_session_to_dir, run_text_interview_to_dir
    from dialogue import protocol
    from dialogue.instruments import verdict_line

    if args.log_csv is not None and args.policy is None:
        return fail("--log-csv needs --policy (the text interview does not run the twin)")
    if args.policy is None:
        result = run_text_interview_to_dir(args.patient, args.out, seed=args.seed, cohort_seed=args.cohort_seed)
        phq, pcl = result["screening"]["phq8"], result["screening"]["pclc"]
        print(f"wrote {args.out}/: transcript.md result.json audit.jsonl")
        print(f"items covered: {result['items_covered']} of 25; probes: {result['probes']}; "
              f"safety events: {len(result['safety_events'])}")
        for event in result["safety_events"]:
            print(f"safety: {protocol.describe_event(event)}")
        for entry, name in ((phq, "phq8"), (pcl, "pclc")):
            line = verdict_line({**entry, "true_total": result["true_totals"][name]})
            if entry["complete"]:
                line += f"; expected total {entry['expected_total']:.1f}, P(>= {entry['cutpoint']}) = {entry['p_positive']:.2f}"
            print(line)
        return 0
    # closed loop: the policy times every turn, the twin executes it
    if args.cohort_seed != 0:
        return fail("--policy runs on the default cohort (--cohort-seed 0)")
    loop = run_session_to_dir(args.policy, args.out, seed=args.seed, patient_id=args.patient, log_csv=args.log_csv)
    s = loop["screening"]
    print(f"wrote {args.out}/: result.json transcript.md audit.jsonl wear.json wear.md wear.png")
    if args.log_csv:
        print(f"wrote {args.log_csv}: the twin's setpoint and angle per actuator and control tick (sysid log)")
    for event in loop["safety_events"]:
        print(f"safety: {protocol.describe_event(event)} ({loop['items_asked']} of 25 items asked)")
    print(f"closed-loop return {loop['return']:.2f}; {len(loop['backchannels'])} backchannels, "
          f"{loop['mistimed_backchannels']} mistimed; {loop['simulated_s']:.0f} s simulated "
          f"({loop['real_time_factor']:.0f}x real time)")
    print(verdict_line(s["phq8"]))
    print(verdict_line(s["pclc"]))
    return 0


def add_commands(sub) -> None:
    score = sub.add_parser("score", help="score a PHQ-8 or PCL-C by hand")
    score.add_argument("--instrument", required=True, choices=["phq8", "pclc"], help="the questionnaire")
    score.add_argument("--items", required=True, help="comma-separated answers, NA for a missing item")
    score.add_argument("--cutpoint", type=int, default=None, help="default 10 (PHQ-8) or 44 (PCL-C)")
    score.add_argument("--prorate", action="store_true", help="prorate up to a quarter of missing items")
    score.add_argument("--json", action="store_true", help="print JSON instead of lines")
    score.set_defaults(func=_score)

    interp = sub.add_parser("interpret", help="interpret one answer")
    interp.add_argument("--instrument", required=True, choices=["phq8", "pclc"], help="the questionnaire")
    interp.add_argument("text", help="the answer text")
    interp.add_argument("--json", action="store_true", help="print JSON instead of lines")
    interp.set_defaults(func=_interpret)

    risk = sub.add_parser("check-risk", help="the safety detector on one answer, or its recall and false alarms "
                                             "on a labelled set")
    risk.add_argument("text", nargs="?", default=None, help="the answer text")
    risk.add_argument("--eval", default=None, metavar="FILE",
                      help="a labelled risk set (JSON lines: text, risk, category, tier)")
    risk.add_argument("--eval-answers", default=None, metavar="FILE",
                      help="a labelled answer set (JSON lines: instrument, item, text, level): interpreter accuracy")
    risk.add_argument("--json", action="store_true", help="print JSON instead of lines")
    risk.set_defaults(func=_check_risk)

    cohort = sub.add_parser("cohort", help="write the patient cohort as JSON, or check a cohort file")
    cohort.add_argument("--out", default=None, help="output folder")
    cohort.add_argument("--check", default=None, metavar="FILE",
                        help="check a cohort file (every field finite, the response law inside its documented "
                             "ranges) instead of writing one")
    cohort.add_argument("--source", nargs="+", default=["synthetic"], metavar="synthetic|edaic PATH",
                        help="synthetic (default) or edaic PATH to a licensed E-DAIC release")
    cohort.add_argument("--seed", type=int, default=0, help="cohort seed (default 0)")
    cohort.set_defaults(func=_cohort)

    interview = sub.add_parser("interview", help="one screening interview: text, or closed loop on the twin "
                                                 "with --policy")
    interview.add_argument("--patient", required=True, help="patient id, e.g. S012 (see `ameca-sim cohort`)")
    interview.add_argument("--seed", type=int, default=0,
                           help="interview seed: fixes the patient's draws, the crisis plan included (default 0)")
    interview.add_argument("--cohort-seed", type=int, default=0, help="seed of the synthetic cohort (default 0)")
    interview.add_argument("--out", required=True, help="output folder")
    interview.add_argument("--policy", default=None,
                           help="reference, rule or a checkpoint: a closed-loop interview on the twin instead")
    interview.add_argument("--log-csv", default=None, metavar="PATH",
                           help="with --policy: also write the twin's sysid log (CSV time_s,actuator,target_rad,"
                                "measured_rad, every actuator at 100 Hz; tens of MB for a full interview)")
    interview.set_defaults(func=_interview)
