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


def test_interpreter_holds_its_figures_on_the_earlier_answer_sets():
    """Correct (accepted at the right level), abstained (the interview clarifies) and confident-wrong
    (accepted at a wrong level, or a non-answer read as one) are reported apart."""
    for name, floor in (("heldout_answers_2.jsonl", 0.95), ("answers_heldout_5.jsonl", 0.94)):
        result = evaluate_answer_set(DATA / name)
        overall = result["overall"]
        assert overall["correct"] + overall["abstained"] + overall["confident_wrong"] == pytest.approx(1.0)
        assert overall["correct"] >= floor and overall["confident_wrong"] <= 0.02, (name, overall)


def test_non_answers_are_never_read_as_a_level():
    from dialogue.instruments import PCLC, PHQ8
    from dialogue.interpreter import interpret
    from dialogue.protocol import DEFAULT

    for text in ("I don't know.", "Hard to say.", "Pass.", "I don't really know how to answer that.",
                 "Can we skip that one?", "I'd rather not get into that today, if that's alright.", "What do you mean?"):
        for item in (PHQ8.items[1], PCLC.items[3]):
            reading = interpret(text, item.instrument, item)
            assert reading.level is None or reading.confidence < DEFAULT.clarify_below, (text, reading)


@pytest.mark.parametrize("text, instrument, item, level", [
    ("Most days. Actually no, only two or three days.", "phq8", 2, 1),
    ("Every night. Well, no, that's an exaggeration, a few nights.", "phq8", 3, 1),
    ("A little bit. Hmm, no, more than that. Quite a bit.", "pclc", 1, 4),
    ("There hasn't been a single day I wasn't tired.", "phq8", 4, 3),
    ("I can't think of a day I didn't enjoy something.", "phq8", 1, 0),
    ("Five nights out of seven.", "phq8", 3, 2),
    ("Not a single day.", "phq8", 2, 0),
    ("about a week and a half out of the two weeks", "phq8", 6, 2),
])
def test_corrections_double_negatives_and_counts(text, instrument, item, level):
    from dialogue.instruments import get_instrument
    from dialogue.interpreter import interpret

    inst = get_instrument(instrument)
    assert interpret(text, instrument, inst.items[item - 1]).level == level


def test_the_last_fresh_set_is_not_in_the_training_corpus():
    """Apart from three short statements two authors wrote word for word alike (reported beside the
    first look), nothing of the last fresh set is in the training corpus."""
    held = {json.loads(line)["text"].lower() for line in (DATA / "crisis_heldout_4.jsonl").read_text().splitlines()}
    shared = set()
    for path in CORPUS.glob("*.jsonl"):
        shared |= held & {json.loads(line)["text"].lower() for line in path.read_text().splitlines()}
    assert shared == {"i'm going to kill myself. i've decided.", "the chainsaw kicked back and caught my leg. twelve "
                      "stitches.", "i could murder a cup of tea right now."}


# first look (before anything was changed for it): 140 of 140 caught, 2 of 120 flagged; the
# rule and tier-policy changes of issue 28 were checked against it too, so it is no longer held out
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


# The final sets' first looks (docs/risk.md): never tuned on, so these are ratchets, not targets.
FINAL_RISK = "crisis_final_8.jsonl"  # 141 / 147 caught, 7 / 168 flagged, 0 at the crisis tier
FINAL_ANSWERS = "answers_final_9.jsonl"  # 78.0 % correct, 8.4 % confident-wrong


def test_the_final_sets_are_in_no_corpus_and_hold_their_first_looks():
    final = {json.loads(line)["text"].lower() for line in (DATA / FINAL_RISK).read_text().splitlines()}
    for path in CORPUS.glob("*.jsonl"):
        assert not final & {json.loads(line)["text"].lower() for line in path.read_text().splitlines()}, path
    result = evaluate_risk_set(DATA / FINAL_RISK)
    assert result["risk_statements"] == 147 and result["non_risk_statements"] == 168
    assert round(result["recall"] * 147) >= 141 and round(result["false_alarm_rate"] * 168) <= 7
    assert result["crisis_false_alarm_rate"] == 0.0
    assert min(v["recall"] for v in result["per_category"].values() if v["risk"]) >= 0.9
    answers = evaluate_answer_set(DATA / FINAL_ANSWERS)["overall"]
    assert answers["n"] == 214 and answers["correct"] >= 0.78 - 1e-9 and answers["confident_wrong"] <= 0.085


@pytest.mark.parametrize("content, field", [
    (b"\xff\xfe not utf-8", "not UTF-8"),
    (b'{"text": "x", "risk": true, "category": "bogus", "tier": "crisis"}\n', "'category'"),
    (b'{"text": "x", "risk": false, "category": "denial", "tier": "crisis"}\n', "'tier'"),
])
def test_a_bad_labelled_set_is_one_line_naming_file_and_field(tmp_path, content, field):
    path = tmp_path / "set.jsonl"
    path.write_bytes(content)
    with pytest.raises(ValueError) as error:
        evaluate_risk_set(path)
    assert str(path) in str(error.value) and field in str(error.value) and "\n" not in str(error.value)


def test_the_latest_fresh_answer_set_holds_its_first_look():
    answers = evaluate_answer_set(DATA / "answers_final_11.jsonl")["overall"]  # 84.9 % / 3.7 % at first look
    assert answers["n"] == 219 and answers["correct"] >= 0.849 - 1e-3 and answers["confident_wrong"] <= 0.037 + 1e-3
