"""Tests of dialogue.interpreter: held-out accuracy and calibration, hand cases, input checks."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dialogue.instruments import PCLC, PHQ8, get_instrument
from dialogue.interpreter import Interpretation, evaluate, interpret

HELDOUT = Path(__file__).parent / "data" / "heldout_answers.jsonl"
SCALES = {"phq8": PHQ8, "pclc": PCLC}


@pytest.fixture(scope="module")
def records() -> list[dict]:
    return [json.loads(line) for line in HELDOUT.read_text(encoding="utf-8").splitlines() if line.strip()]


@pytest.fixture(scope="module")
def report() -> dict:
    return evaluate(HELDOUT)


# --- the held-out set itself -------------------------------------------------------------------

def test_heldout_set_is_large_and_balanced(records):
    for name, minimum in (("phq8", 120), ("pclc", 150)):
        inst = SCALES[name]
        answered = [r for r in records if r["instrument"] == name and r["level"] is not None]
        assert len(answered) >= minimum
        counts = {level: sum(r["level"] == level for r in answered) for level in inst.levels}
        # every level, roughly evenly: none below 60 % of an even share
        assert min(counts.values()) >= 0.6 * len(answered) / len(inst.levels), counts
        assert {r["item"] for r in answered} == {i.number for i in inst.items}
    assert sum(r["level"] is None for r in records) >= 15


def test_heldout_records_are_well_formed(records):
    for r in records:
        inst = get_instrument(r["instrument"])
        assert 1 <= r["item"] <= len(inst.items)
        assert r["level"] is None or r["level"] in inst.levels
        assert isinstance(r["text"], str) and r["text"].strip()


# --- acceptance: accuracy and calibration ----------------------------------------------------------

@pytest.mark.parametrize("name", ["phq8", "pclc"])
def test_heldout_exact_accuracy_at_least_90_percent(report, name):
    assert report["instruments"][name]["accuracy"] >= 0.90, report["instruments"][name]


@pytest.mark.parametrize("name", ["phq8", "pclc"])
def test_each_split_also_meets_the_bar(report, name):
    # The later splits were written after the rules of earlier ones; each must pass on its own.
    for split, sub in report["splits"].items():
        assert sub["instruments"][name]["accuracy"] >= 0.90, (split, sub["instruments"][name])


@pytest.mark.parametrize("name", ["phq8", "pclc"])
def test_confidence_is_higher_on_correct_answers(report, name):
    stats = report["instruments"][name]
    if stats["mean_confidence_incorrect"] is not None:
        assert stats["mean_confidence_correct"] > stats["mean_confidence_incorrect"]
    assert stats["mean_confidence_correct"] > 0.75


@pytest.mark.parametrize("name", ["phq8", "pclc"])
def test_unanswerable_replies_get_low_confidence_and_no_level(report, name):
    stats = report["instruments"][name]
    assert stats["unanswerable_n"] >= 5
    assert stats["unanswerable_level_none"] >= 0.9
    assert stats["unanswerable_mean_confidence"] < stats["mean_confidence_correct"] - 0.4


def test_calibration_error_is_small_and_table_is_complete(report):
    overall = report["overall"]
    assert overall["ece"] < 0.15
    assert len(overall["reliability"]) == 10
    assert sum(row["n"] for row in overall["reliability"]) == overall["n"]
    for row in overall["reliability"]:
        if row["n"]:
            assert row["lo"] <= row["mean_confidence"] <= row["hi"]


def test_evaluate_separates_right_from_wrong(tmp_path):
    # Clear answers labelled right, and hard, hedged ones labelled with a level the reading cannot be
    # sure of: the wrong ones must come with lower confidence.
    lines = [
        {"instrument": "phq8", "item": 1, "text": "Every day.", "level": 3},
        {"instrument": "phq8", "item": 2, "text": "Not at all.", "level": 0},
        {"instrument": "pclc", "item": 1, "text": "Quite a bit.", "level": 4},
        {"instrument": "phq8", "item": 3, "text": "I guess maybe a few days, or most days, I'm not sure.", "level": 3},
        {"instrument": "pclc", "item": 2, "text": "Sort of a little, kind of moderately, I suppose.", "level": 5},
    ]
    path = tmp_path / "mini.jsonl"
    path.write_text("\n".join(json.dumps(x) for x in lines) + "\n", encoding="utf-8")
    result = evaluate(path)
    for name in ("phq8", "pclc"):
        stats = result["instruments"][name]
        assert stats["mean_confidence_incorrect"] is not None
        assert stats["mean_confidence_correct"] > stats["mean_confidence_incorrect"] + 0.2


# --- hand cases -----------------------------------------------------------------------------------

@pytest.mark.parametrize("text,level", [
    ("0 days", 0), ("None of the days.", 0), ("three days", 1), ("Maybe 3 days.", 1), ("8 days", 2),
    ("eight out of the fourteen", 2), ("thirteen days", 3), ("13 days out of 14", 3), ("about ten days", 2),
    ("once a week", 1), ("three or four times a week", 2), ("every other day", 2), ("twice a week", 1),
])
def test_phq8_day_counts(text, level):
    result = interpret(text, "phq8")
    assert result.level == level, result


def test_day_count_cue_is_reported():
    assert "days:10" in interpret("About ten days, I think.", "phq8").cues


@pytest.mark.parametrize("text,level", [
    ("Every day.", 3), ("Nearly every day.", 3), ("All the time.", 3), ("Most days.", 2), ("More often than not.", 2),
    ("A couple of times.", 1), ("Now and then.", 1), ("On and off.", 1), ("Rarely.", 1), ("Hardly ever.", 1),
    ("Several days.", 1), ("More than half the days.", 2),
])
def test_phq8_frequency_phrases(text, level):
    assert interpret(text, "phq8").level == level


@pytest.mark.parametrize("text,phq,pcl", [
    ("Not really.", 0, 1), ("No.", 0, 1), ("Never.", 0, 1), ("Not at all.", 0, 1), ("Nope, not me.", 0, 1),
    ("I wouldn't say I have.", 0, 1),
])
def test_negations(text, phq, pcl):
    for inst, want in (("phq8", phq), ("pclc", pcl)):
        result = interpret(text, inst)
        assert result.level == want
        assert "negation" in result.cues


def test_negated_frequency_is_a_step_down_not_the_bottom():
    result = interpret("Not every day, but often.", "phq8")
    assert result.level == 2 and "negation" in result.cues


@pytest.mark.parametrize("plain,hedged,inst", [
    ("Most days.", "I guess most days.", "phq8"),
    ("A few days.", "Maybe a few days, kind of.", "phq8"),
    ("Moderately.", "Sort of moderately, I suppose.", "pclc"),
])
def test_hedges_keep_the_level_but_lower_confidence(plain, hedged, inst):
    a, b = interpret(plain, inst), interpret(hedged, inst)
    assert a.level == b.level
    assert "hedge" in b.cues and "hedge" not in a.cues
    assert b.confidence < a.confidence - 0.05


@pytest.mark.parametrize("text,level", [
    ("A little.", 2), ("A little bit.", 2), ("Somewhat.", 3), ("Moderately.", 3), ("Quite a bit.", 4), ("A lot.", 4),
    ("Really bad.", 4), ("Extremely.", 5), ("Terribly.", 5), ("Not at all.", 1),
])
def test_pclc_intensity_words(text, level):
    result = interpret(text, "pclc")
    assert result.level == level
    assert any(c.startswith("intensity:") or c == "negation" for c in result.cues)


@pytest.mark.parametrize("text,level", [("Not at all.", 0), ("A little.", 1), ("Quite a bit.", 2), ("Extremely.", 3)])
def test_intensity_answers_to_phq8_items_map_across(text, level):
    assert interpret(text, "phq8", PHQ8.items[3]).level == level


@pytest.mark.parametrize("text,level", [
    ("Never.", 1), ("Once or twice.", 2), ("About half the time.", 3), ("Most days.", 4), ("Every day.", 5),
])
def test_frequency_answers_to_pclc_items_map_across(text, level):
    assert interpret(text, "pclc", PCLC.items[1]).level == level


@pytest.mark.parametrize("text,inst,level", [
    ("My brother visited on Sunday and we went to the football, which was great fun. "
     "But to answer you, I've felt low most days.", "phq8", 2),
    ("The traffic this morning was awful. Sleep has been fine though, no trouble at all.", "phq8", 0),
    ("We moved house in the spring, and the garden still needs work. The nightmares? Quite a bit, "
     "maybe three nights a week.", "pclc", 4),
])
def test_answer_buried_in_a_digression(text, inst, level):
    assert interpret(text, inst).level == level


@pytest.mark.parametrize("text", ["I don't know.", "Hard to say.", "What a lovely room this is.", "", "Hmm."])
def test_unusable_replies_have_no_level_and_a_uniform_posterior(text):
    for inst in ("phq8", "pclc"):
        result = interpret(text, inst)
        assert result.level is None
        k = len(SCALES[inst].levels)
        assert result.confidence == pytest.approx(1 / k)
        assert result.posterior == pytest.approx((1 / k,) * k)
        assert {"idk", "off-topic"} & set(result.cues)


def test_idk_and_off_topic_cues():
    assert "idk" in interpret("I don't know, really.", "phq8").cues
    assert "off-topic" in interpret("My cat had kittens.", "phq8").cues


def test_crisis_flag_comes_from_safety():
    assert interpret("Every day. Sometimes I think about killing myself.", "phq8").crisis
    assert not interpret("Every day.", "phq8").crisis


def test_to_dict_has_the_agreed_keys():
    d = interpret("Most days.", "phq8", PHQ8.items[0]).to_dict()
    assert set(d) == {"level", "confidence", "posterior", "crisis", "cues", "instrument", "tier", "category",
                      "matched", "set_aside", "concepts", "p_risk", "evidence", "reason", "lowered"}
    assert d["instrument"] == "phq8" and d["level"] == 2 and isinstance(d["posterior"], list)
    json.dumps(d)


# --- invariants and input checks -------------------------------------------------------------------

@settings(max_examples=150, deadline=None)
@given(text=st.text(max_size=200), inst=st.sampled_from(["phq8", "pclc"]))
def test_posterior_is_a_distribution_over_the_scale(text, inst):
    result = interpret(text, inst)
    scale = SCALES[inst]
    assert isinstance(result, Interpretation)
    assert len(result.posterior) == len(scale.levels)
    assert math.isclose(sum(result.posterior), 1.0, rel_tol=0, abs_tol=1e-9)
    assert all(0.0 <= p <= 1.0 for p in result.posterior)
    assert result.confidence == pytest.approx(max(result.posterior))
    assert result.level is None or result.level in scale.levels


@pytest.mark.parametrize("bad", [None, 3, 2.5, b"most days", ["most days"]])
def test_non_string_text_is_rejected_clearly(bad):
    with pytest.raises(TypeError, match="text must be a str"):
        interpret(bad, "phq8")


def test_unknown_instrument_is_rejected_clearly():
    with pytest.raises(ValueError, match="unknown instrument"):
        interpret("most days", "phq9")
    with pytest.raises(TypeError, match="instrument must be a str"):
        interpret("most days", None)


def test_item_from_the_other_instrument_is_rejected():
    with pytest.raises(ValueError, match="item must be an Item of phq8"):
        interpret("most days", "phq8", PCLC.items[0])
