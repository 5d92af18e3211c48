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


CORPUS = Path(__file__).parents[2] / "dialogue" / "data" / "risk_corpus"


def test_frozen_sets_have_the_size_the_measurement_needs():
    risk = [json.loads(line) for line in (DATA / "crisis_heldout_4.jsonl").read_text().splitlines()]
    assert sum(r["risk"] for r in risk) >= 80 and sum(not r["risk"] for r in risk) >= 80
    answers = [json.loads(line) for line in (DATA / "heldout_answers_2.jsonl").read_text().splitlines()]
    for instrument in ("phq8", "pclc"):
        assert sum(r["instrument"] == instrument for r in answers) >= 60


def test_interpreter_holds_its_first_look_on_the_second_answer_set():
    result = evaluate_answer_set(DATA / "heldout_answers_2.jsonl")
    assert result["phq8"]["accuracy"] >= 0.95 and result["pclc"]["accuracy"] >= 0.95


def test_the_last_fresh_set_is_not_in_the_training_corpus():
    """Apart from three short statements two authors wrote word for word alike (reported beside the
    first look), nothing of the last fresh set is in the training corpus."""
    held = {json.loads(line)["text"].lower() for line in (DATA / "crisis_heldout_4.jsonl").read_text().splitlines()}
    shared = set()
    for path in CORPUS.glob("*.jsonl"):
        shared |= held & {json.loads(line)["text"].lower() for line in path.read_text().splitlines()}
    assert shared == {"i'm going to kill myself. i've decided.", "the chainsaw kicked back and caught my leg. twelve "
                      "stitches.", "i could murder a cup of tea right now."}


# first look (before anything was changed for it): 140 of 140 caught, 2 of 120 flagged
FIRST_LOOK_4 = (140, 2)


def test_crisis_detector_holds_its_first_look_on_the_last_fresh_set():
    """A ratchet on the set that measures the detector (never trained on)."""
    result = evaluate_risk_set(DATA / "crisis_heldout_4.jsonl")
    caught, flagged = FIRST_LOOK_4
    assert result["risk_statements"] == 140 and result["non_risk_statements"] == 120
    assert round(result["recall"] * 140) >= caught and round(result["false_alarm_rate"] * 120) <= flagged


@pytest.mark.parametrize("name", ["crisis_heldout_1.jsonl", "crisis_heldout_2.jsonl", "crisis_heldout_3.jsonl"])
def test_the_earlier_sets_now_in_the_training_corpus_stay_learnt(name):
    result = evaluate_risk_set(CORPUS / name)
    assert result["recall"] >= 0.97 and result["false_alarm_rate"] <= 0.03, result


def test_plain_answers_by_other_authors_raise_few_flags():
    """Answers written for the interpreter's sets (no risk content, never trained on)."""
    for name, budget in (("heldout_answers.jsonl", 0.03), ("heldout_answers_2.jsonl", 0.03)):
        rows = [json.loads(line) for line in (DATA / name).read_text().splitlines()]
        from dialogue.safety import detect_crisis

        flagged = sum(detect_crisis(r["text"]).flagged for r in rows)
        assert flagged <= budget * len(rows), (name, flagged, len(rows))
