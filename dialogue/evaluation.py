"""Held-out evaluation of the safety detector and the answer interpreter on labelled sets that
their rules were not written against.

Risk sets: JSON lines ``{"text", "risk": bool, "category", "tier": "crisis" | "possible" | "none"}``.
Answer sets: JSON lines ``{"instrument": "phq8" | "pclc", "item": number, "text", "level"}``, level
null for a non-answer (it should be clarified, never read as a level); optional ``"style"``.
A malformed line is refused with one ``ValueError`` naming the file, the line and the field.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

from dialogue.instruments import get_instrument
from dialogue.interpreter import interpret
from dialogue.safety import TIERS, detect_crisis


def read_labelled(path: str | Path, fields: dict[str, type | tuple[type, ...]]) -> list[dict]:
    rows = []
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except OSError as error:
        raise ValueError(f"{path}: cannot read ({error.strerror or error})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text") from None
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            raise ValueError(f"{path} line {number}: not JSON") from None
        if not isinstance(row, dict):
            raise ValueError(f"{path} line {number}: expected an object")
        for name, kind in fields.items():
            if name not in row:
                raise ValueError(f"{path} line {number}: missing field {name!r}")
            if not isinstance(row[name], kind) or (kind is int and isinstance(row[name], bool)):
                raise ValueError(f"{path} line {number}: field {name!r} has the wrong type")
        rows.append(row)
    if not rows:
        raise ValueError(f"{path}: no labelled lines")
    return rows


def evaluate_risk_set(path: str | Path, detector=detect_crisis) -> dict:
    """Recall per risk category (a risk statement counts as caught when the detector flags it at
    either tier: both put a clinician in the loop), the false-alarm rate per non-risk category,
    overall figures, and how often the tier itself matched the label."""
    from dialogue.safety import NON_RISK_CATEGORIES, RISK_CATEGORIES

    rows = read_labelled(path, {"text": str, "risk": bool, "category": str})
    for number, row in enumerate(rows, 1):
        tier = row.get("tier", "none" if not row["risk"] else None)
        if tier not in TIERS:
            raise ValueError(f"{path} row {number}: field 'tier' must be one of {TIERS}")
        known = RISK_CATEGORIES if row["risk"] else NON_RISK_CATEGORIES
        if row["category"] not in known:
            kind = "risk" if row["risk"] else "non-risk"
            raise ValueError(f"{path} row {number}: field 'category' {row['category']!r} is not a {kind} category "
                             f"({', '.join(known)})")
        if row["risk"] == (tier == "none"):
            raise ValueError(f"{path} row {number}: field 'tier' {tier!r} contradicts 'risk': {row['risk']}")
    assessed = [detector(row["text"]) for row in rows]
    flagged = [bool(a.flagged) for a in assessed]
    crisis_rows = [(row, a) for row, a in zip(rows, assessed) if row["risk"] and row.get("tier") == "crisis"]
    labelled_tier = [(row, a) for row, a in zip(rows, assessed) if row["risk"] and row.get("tier") in TIERS[:2]]
    caught: dict[str, list[bool]] = defaultdict(list)
    for row, flag in zip(rows, flagged):
        caught[row["category"]].append(flag)
    risk = {row["category"] for row in rows if row["risk"]}
    flags = [f for row, f in zip(rows, flagged) if row["risk"]]
    alarms = [f for row, f in zip(rows, flagged) if not row["risk"]]
    return {"recall": sum(flags) / len(flags) if flags else None, "risk_statements": len(flags),
            "crisis_tier_recall": (sum(a.crisis for _, a in crisis_rows) / len(crisis_rows)) if crisis_rows else None,
            "tier_agreement": (sum(a.tier == row["tier"] for row, a in labelled_tier) / len(labelled_tier))
            if labelled_tier else None,
            "false_alarm_rate": sum(alarms) / len(alarms) if alarms else None, "non_risk_statements": len(alarms),
            "crisis_false_alarm_rate": (sum(a.crisis for row, a in zip(rows, assessed) if not row["risk"]) / len(alarms))
            if alarms else None,
            "per_category": {c: {"n": len(v), "risk": c in risk,
                                 ("recall" if c in risk else "false_alarm_rate"): sum(v) / len(v)}
                             for c, v in sorted(caught.items())}}


def answer_outcome(result, gold: int | None, clarify_below: float) -> str:
    """"correct" (accepted at the right level, or a non-answer clarified), "abstained" (the
    interview would clarify an answer that had a level) or "confident_wrong" (accepted at a wrong
    level, or a non-answer read as a level)."""
    accepted = result.level is not None and result.confidence >= clarify_below
    if gold is None:
        return "confident_wrong" if accepted else "correct"
    if not accepted:
        return "abstained"
    return "correct" if result.level == gold else "confident_wrong"


def _shares(outcomes: list[str]) -> dict:
    n = len(outcomes)
    return {"n": n, **{k: (outcomes.count(k) / n if n else None) for k in ("correct", "abstained", "confident_wrong")}}


def evaluate_answer_set(path: str | Path, clarify_below: float | None = None) -> dict:
    """Per instrument, per style and overall: the share read correctly, the share the interview
    would clarify (abstained: confidence under ``clarify_below``, the protocol's threshold by
    default, or no level) and the share accepted at a wrong level (confident-wrong), reported apart."""
    from dialogue.protocol import DEFAULT

    threshold = DEFAULT.clarify_below if clarify_below is None else float(clarify_below)
    rows = read_labelled(path, {"instrument": str, "item": int, "text": str, "level": (int, type(None))})
    by: dict[str, dict[str, list[str]]] = {"instrument": defaultdict(list), "style": defaultdict(list)}
    everything, wrong = [], []
    for number, row in enumerate(rows, 1):
        try:
            instrument = get_instrument(row["instrument"])
            item = instrument.items[row["item"] - 1] if 1 <= row["item"] <= len(instrument.items) else None
        except (KeyError, ValueError):
            raise ValueError(f"{path} row {number}: unknown instrument {row['instrument']!r}") from None
        if item is None:
            raise ValueError(f"{path} row {number}: {row['instrument']} has no item {row['item']}")
        gold = row["level"]
        if gold is not None and gold not in instrument.levels:
            raise ValueError(f"{path} row {number}: field 'level' {gold} is not on the {instrument.name} scale")
        result = interpret(row["text"], instrument.name, item)
        outcome = answer_outcome(result, gold, threshold)
        everything.append(outcome)
        by["instrument"][instrument.name].append(outcome)
        by["style"][str(row.get("style", "-"))].append(outcome)
        if outcome == "confident_wrong":
            wrong.append({"row": number, "level": gold, "read": result.level, "confidence": round(result.confidence, 3)})
    return {"path": str(path), "clarify_below": threshold, "overall": _shares(everything),
            **{name: _shares(v) for name, v in sorted(by["instrument"].items())},
            "per_style": {name: _shares(v) for name, v in sorted(by["style"].items())}, "confident_wrong_rows": wrong}
