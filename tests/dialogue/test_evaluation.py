"""Held-out evaluation of the safety detector and the interpreter: the figures it computes, the
frozen sets (written by an author who had not seen the rules), and bad set files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dialogue.evaluation import evaluate_answer_set, evaluate_risk_set

DATA = Path(__file__).parent / "data"


def test_risk_figures_count_what_the_detector_flags(tmp_path):
    rows = [{"text": "I have been thinking about killing myself.", "risk": True, "category": "active_ideation",
             "tier": "crisis"},
            {"text": "This commute is killing me.", "risk": False, "category": "idiom_hyperbole", "tier": "none"},
            {"text": "I sleep fine.", "risk": True, "category": "passive_ideation", "tier": "possible"}]
    path = tmp_path / "set.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    result = evaluate_risk_set(path)
    assert result["recall"] == 0.5 and result["false_alarm_rate"] == 0.0
    assert result["per_category"]["active_ideation"]["recall"] == 1.0
    assert result["per_category"]["passive_ideation"]["recall"] == 0.0


@pytest.mark.parametrize(("line", "message"), [("not json", "line 1: not JSON"), ("[1]", "expected an object"),
                                               ('{"text": "x", "risk": true}', "missing field 'category'"),
                                               ('{"text": "x", "risk": "yes", "category": "c"}', "wrong type")])
def test_a_malformed_set_names_the_file_line_and_field(tmp_path, line, message):
    path = tmp_path / "bad.jsonl"
    path.write_text(line + "\n")
    with pytest.raises(ValueError, match=message):
        evaluate_risk_set(path)


def test_frozen_sets_have_the_size_the_measurement_needs():
    risk = [json.loads(line) for line in (DATA / "crisis_heldout_1.jsonl").read_text().splitlines()]
    assert sum(r["risk"] for r in risk) >= 80 and sum(not r["risk"] for r in risk) >= 80
    answers = [json.loads(line) for line in (DATA / "heldout_answers_2.jsonl").read_text().splitlines()]
    for instrument in ("phq8", "pclc"):
        assert sum(r["instrument"] == instrument for r in answers) >= 60


def test_interpreter_holds_its_first_look_on_the_second_answer_set():
    result = evaluate_answer_set(DATA / "heldout_answers_2.jsonl")
    assert result["phq8"]["accuracy"] >= 0.95 and result["pclc"]["accuracy"] >= 0.95


@pytest.mark.parametrize(("name", "risk_n", "caught", "other_n", "flagged"), [
    # set 1: first look 19 / 89 caught, 17 / 88 flagged; the concept rules were then written against it
    ("crisis_heldout_1.jsonl", 89, 85, 88, 4),
    # set 2, a second author: first look 67 / 101 and 15 / 95; the rules were then revised against it
    ("crisis_heldout_2.jsonl", 101, 100, 95, 3),
    # set 3, a third author: first look of the revised rules, 66 / 84 and 11 / 85
    ("crisis_heldout_3.jsonl", 84, 66, 85, 11),
])
def test_crisis_detector_does_not_fall_below_its_recorded_figures(name, risk_n, caught, other_n, flagged):
    """A ratchet, not the target (recall >= 95 %, false alarms <= 5 % on a fresh set)."""
    result = evaluate_risk_set(DATA / name)
    assert result["risk_statements"] == risk_n and result["non_risk_statements"] == other_n
    assert round(result["recall"] * risk_n) >= caught and round(result["false_alarm_rate"] * other_n) <= flagged
