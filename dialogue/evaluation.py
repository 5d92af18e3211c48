"""Held-out evaluation of the safety detector and the answer interpreter on labelled sets that
their rules were not written against.

Risk sets: JSON lines ``{"text", "risk": bool, "category", "tier": "crisis" | "possible" | "none"}``.
Answer sets: JSON lines ``{"instrument": "phq8" | "pclc", "item": number, "text", "level"}``.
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
        lines = Path(path).read_text().splitlines()
    except OSError as error:
        raise ValueError(f"{path}: cannot read ({error.strerror or error})") from None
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
    rows = read_labelled(path, {"text": str, "risk": bool, "category": str})
    for number, row in enumerate(rows, 1):
        if row.get("tier", "none") not in TIERS:
            raise ValueError(f"{path} row {number}: field 'tier' must be one of {TIERS}")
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
            "per_category": {c: {"n": len(v), "risk": c in risk,
                                 ("recall" if c in risk else "false_alarm_rate"): sum(v) / len(v)}
                             for c, v in sorted(caught.items())}}


def evaluate_answer_set(path: str | Path) -> dict:
    """Accuracy of the interpreter's level per instrument."""
    rows = read_labelled(path, {"instrument": str, "item": int, "text": str, "level": int})
    hits: dict[str, list[bool]] = defaultdict(list)
    for number, row in enumerate(rows, 1):
        try:
            instrument = get_instrument(row["instrument"])
            item = instrument.items[row["item"] - 1] if 1 <= row["item"] <= len(instrument.items) else None
        except (KeyError, ValueError):
            raise ValueError(f"{path} row {number}: unknown instrument {row['instrument']!r}") from None
        if item is None:
            raise ValueError(f"{path} row {number}: {row['instrument']} has no item {row['item']}")
        hits[instrument.name].append(interpret(row["text"], instrument.name, item).level == row["level"])
    return {name: {"n": len(v), "accuracy": sum(v) / len(v)} for name, v in sorted(hits.items())}
