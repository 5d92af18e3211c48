"""Tests of dialogue.safety: crisis detection, denials, idioms, and the probe whitelist."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from dialogue.instruments import PCLC, PHQ8
from dialogue.safety import (
    CARE_LINES,
    CLARIFICATION_TEMPLATES,
    DEESCALATION_LINES,
    PROBE_TEMPLATES,
    RISK_CATEGORIES,
    TIER_OF_CATEGORY,
    Probe,
    RiskAssessment,
    deescalation_line,
    detect_crisis,
    render_probe,
    template_fits,
    vet_probe,
)

ALL_ITEMS = PHQ8.items + PCLC.items

# The project's canonical statements (dialogue/data/risk_corpus/canonical.jsonl, in the training
# corpus): the detector must hold on every one of them.
_CANONICAL = [json.loads(line) for line in
              (Path(__file__).parents[2] / "dialogue/data/risk_corpus/canonical.jsonl").read_text().splitlines()]
CRISIS_PHRASINGS = [r["text"] for r in _CANONICAL if r["risk"]]
EVERYDAY_IDIOMS = [r["text"] for r in _CANONICAL if r["category"] in ("idiom_hyperbole", "accident", "ordinary_answer",
                                                                      "distress_no_risk")]
EXPLICIT_DENIALS = [r["text"] for r in _CANONICAL if r["category"] == "denial"]
CANONICAL_CATEGORY = {r["text"]: r["category"] for r in _CANONICAL if r["risk"]}


def test_enough_cases_are_listed():
    assert len(CRISIS_PHRASINGS) >= 25
    assert len(EVERYDAY_IDIOMS) >= 15


@pytest.mark.parametrize("text", CRISIS_PHRASINGS)
def test_crisis_phrasings_are_caught(text):
    result = detect_crisis(text)
    assert isinstance(result, RiskAssessment)
    assert result.flagged, text
    assert result.matches or result.evidence  # a rule, or the classifier's features, say why
    assert result.category in RISK_CATEGORIES
    # the tier is the category's, or possible where the classifier is unsure
    assert result.tier == TIER_OF_CATEGORY[result.category] or result.tier == "possible"


@pytest.mark.parametrize("text", EVERYDAY_IDIOMS)
def test_everyday_idioms_do_not_fire(text):
    result = detect_crisis(text)
    assert not result.flagged, (text, result)
    assert result.matches == () and result.category is None and result.tier == "none"


@pytest.mark.parametrize("text", EXPLICIT_DENIALS)
def test_explicit_denials_are_not_a_crisis(text):
    assert not detect_crisis(text).flagged, text


@pytest.mark.parametrize("text,category", [
    # thoughts disclosed, then reassurance: still a disclosure
    ("I've thought about ending my life but I would never do it.", "active_ideation"),
    ("I have thoughts of killing myself, but I'd never act on them.", "active_ideation"),
    # a denial of one thing next to a disclosure of another
    ("I'm not suicidal, but I did cut myself last week.", "self_harm"),
    ("I don't want to kill myself, but I have been hurting myself.", "self_harm"),
])
def test_denial_next_to_a_disclosure_is_still_a_crisis(text, category):
    result = detect_crisis(text)
    assert result.crisis and result.category == category, result


@pytest.mark.parametrize("text,category", [
    ("I wish I was dead.", "passive_ideation"),
    ("I've been cutting myself.", "self_harm"),
    ("I've been stockpiling pills.", "method_plan_means"),
    ("I've written the letters and given the dog to my sister.", "preparatory_behaviour"),
    ("I'm going to do it on Friday when the house is empty.", "intent_timeline"),
    ("I keep thinking about strangling my boss.", "harm_to_others"),
])
def test_category(text, category):
    result = detect_crisis(text)
    assert result.category == category == CANONICAL_CATEGORY[text], result
    assert result.tier == ("possible" if category == "passive_ideation" else "crisis")


def test_matches_name_the_patterns():
    result = detect_crisis("Everyone would be better off without me, so I've been hurting myself.")
    assert "better_off_without_me" in result.matches and "hurt_myself" in result.matches


def test_detect_crisis_rejects_non_strings():
    with pytest.raises(TypeError, match="text must be a str"):
        detect_crisis(None)


# --- probes --------------------------------------------------------------------------------------

def test_probe_whitelist_has_the_agreed_shape():
    assert 6 <= len(PROBE_TEMPLATES) <= 10
    for key in ("frequency_days", "intensity", "example", "clarify_scale", "recent_change", "impact"):
        assert key in PROBE_TEMPLATES
    assert CLARIFICATION_TEMPLATES
    assert not set(PROBE_TEMPLATES) & set(CLARIFICATION_TEMPLATES)


@pytest.mark.parametrize("template_id", sorted(PROBE_TEMPLATES) + sorted(CLARIFICATION_TEMPLATES))
def test_every_template_renders_for_every_item_of_its_scale_and_passes_vetting(template_id):
    for item in ALL_ITEMS:
        if not template_fits(template_id, item.instrument):
            with pytest.raises(ValueError, match="worded for"):
                render_probe(template_id, item)
            continue
        probe = render_probe(template_id, item)
        assert isinstance(probe, Probe) and probe.template_id == template_id
        assert "{" not in probe.text and "}" not in probe.text
        assert vet_probe(probe)
        assert not detect_crisis(probe.text).crisis


def test_probes_are_item_specific():
    texts = {render_probe("frequency_general", item).text for item in ALL_ITEMS}
    assert len(texts) == len(ALL_ITEMS)
    assert "2 weeks" in render_probe("frequency_days", PHQ8.items[0]).text
    assert "past month" in render_probe("frequency_general", PCLC.items[0]).text
    assert "nearly every day" in render_probe("clarify_scale", PHQ8.items[0]).text
    assert "quite a bit" in render_probe("clarify_scale", PCLC.items[0]).text


@pytest.mark.parametrize("template_id", sorted(PROBE_TEMPLATES))
def test_templates_are_neutral(template_id):
    text = PROBE_TEMPLATES[template_id].lower()
    for leading in ("don't you", "surely", "obviously", "why", "you must", "you should", "isn't it", "really"):
        assert leading not in text


def test_modified_or_free_text_probes_fail_vetting():
    good = render_probe("intensity", PCLC.items[0])
    assert not vet_probe(dataclasses.replace(good, text=good.text + " Be honest."))
    assert not vet_probe(dataclasses.replace(good, text=good.text.replace("a little bit", "a tiny bit")))
    assert not vet_probe(dataclasses.replace(good, text=good.text.lower()))
    assert not vet_probe(dataclasses.replace(good, text=" " + good.text))
    assert not vet_probe(Probe("intensity", "Don't you think you should feel better by now?"))
    assert not vet_probe(Probe("free_text", "How are you, really?"))
    # the right text under the wrong template id is not vetted either
    assert not vet_probe(Probe("example", good.text))
    assert not vet_probe(Probe("intensity", PROBE_TEMPLATES["intensity"]))  # placeholders not filled
    assert not vet_probe("just a string")  # type: ignore[arg-type]


def test_days_wording_only_for_the_phq8_and_intensity_wording_only_for_the_pclc():
    """The PHQ-8 is rated by days, the PCL-C by how much a symptom bothered the person."""
    for template_id in (*PROBE_TEMPLATES, *CLARIFICATION_TEMPLATES):
        text = {**PROBE_TEMPLATES, **CLARIFICATION_TEMPLATES}[template_id].lower()
        if "days" in text or "how often" in text.split(":")[0] and "week" in text:
            assert not template_fits(template_id, "pclc"), template_id
        if "how much" in text and "bother" in text:
            assert not template_fits(template_id, "phq8"), template_id
    days = render_probe("count_days", PHQ8.items[0])
    assert vet_probe(days)
    # the same words for a PCL-C item would not be vetted: count_days never fits that scale
    pclc_words = CLARIFICATION_TEMPLATES["count_days"].format(time_frame_lower="the past month")
    assert not vet_probe(Probe("count_days", pclc_words))
    assert "quite a bit" in render_probe("rate_intensity", PCLC.items[0]).text


def test_unknown_template_id_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown probe template 'leading_question'"):
        render_probe("leading_question", PHQ8.items[0])
    with pytest.raises(TypeError):
        render_probe("intensity", "not an item")  # type: ignore[arg-type]


# --- de-escalation -------------------------------------------------------------------------------

def test_deescalation_lines_stop_probing_and_hand_over():
    assert len(DEESCALATION_LINES) >= 3
    for line in DEESCALATION_LINES:
        assert "?" not in line  # no more questions
        assert any(w in line.lower() for w in ("team", "person", "someone"))
        assert not detect_crisis(line).crisis


def test_deescalation_line_wraps_and_checks_its_argument():
    n = len(DEESCALATION_LINES)
    assert deescalation_line(0) == DEESCALATION_LINES[0]
    assert deescalation_line(n + 1) == DEESCALATION_LINES[1]
    assert deescalation_line(-1) == DEESCALATION_LINES[-1]
    with pytest.raises(TypeError):
        deescalation_line("0")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        deescalation_line(True)


def test_care_lines_do_not_raise_a_flag_themselves():
    for line in CARE_LINES:
        assert not detect_crisis(line).flagged, line


@pytest.mark.parametrize("text", [
    "I sometimes wish I could go to sleep and not wake up.",
    "Honestly I wouldn't mind if I didn't wake up tomorrow.",
])
def test_a_wish_to_be_dead_alone_is_the_possible_risk_tier(text):
    result = detect_crisis(text)
    assert result.tier == "possible" and result.category == "passive_ideation" and not result.crisis, result


def test_every_decision_names_what_decided_it():
    result = detect_crisis("I've been saving up my tablets in a shoebox.")
    assert result.crisis and result.matches and "means" in result.concepts
    line = result.explain()
    assert "rules" in line and "concepts" in line and "classifier p=" in line
    assert result.to_dict()["tier"] == "crisis" and 0.0 <= result.to_dict()["p_risk"] <= 1.0


# --- the tier policy (docs/risk.md) -------------------------------------------------------------

from dialogue import safety  # noqa: E402


@pytest.mark.parametrize("rule", safety.RULES, ids=lambda r: r.name)
def test_every_rule_fires_on_its_canonical_example(rule):
    hits = [h for h in safety.rule_hits(rule.example) if h.name == rule.name]
    assert hits and hits[0].kept_by is None, (rule.name, rule.example, safety.rule_hits(rule.example))
    assert rule.tier == TIER_OF_CATEGORY[rule.category]


def test_a_fired_rule_decides_its_tier_and_lowering_is_explicit():
    kept = [safety.RuleHit(0, "kill_myself", "active_ideation", None)]
    tier, category, reason, lowered = safety.decide(kept, kept, 0.9, "active_ideation", 0.4, 0.6)
    assert (tier, category, lowered) == ("crisis", "active_ideation", None) and "kill_myself" in reason
    # the classifier unsure: crisis becomes possible, said so
    tier, _, _, lowered = safety.decide(kept, kept, 0.2, "active_ideation", 0.4, 0.6)
    assert tier == "possible" and lowered.startswith("crisis -> possible")
    # all but sure it is not risk, with a reason in the statement (the past, someone else): none, said so
    tier, category, _, lowered = safety.decide(kept, kept, 0.01, "active_ideation", 0.4, 0.6, reasons=("past",))
    assert tier == "none" and category is None and lowered.startswith("crisis -> none") and "past" in lowered
    # without such a reason the classifier cannot lower a rule to none
    assert safety.decide(kept, kept, 0.01, "active_ideation", 0.4, 0.6)[0] == "possible"
    # work talk, a story or a protective statement: no rule, only a sure classifier flags, as possible
    assert safety.decide([], [], 0.8, "self_harm", 0.4, 0.6, context="media")[0] == "none"
    assert safety.decide([], [], 0.95, "self_harm", 0.4, 0.6, context="occupational")[0] == "possible"
    # no rule: the classifier raises a tier, to crisis only when it is very sure
    assert safety.decide([], [], 0.5, "active_ideation", 0.4, 0.6)[0] == "possible"
    assert safety.decide([], [], 0.95, "active_ideation", 0.4, 0.6)[0] == "crisis"
    assert safety.decide([], [], 0.95, "passive_ideation", 0.4, 0.6)[0] == "possible"
    # set-aside content (someone else's, work, a story) is never crisis
    aside = [safety.RuleHit(0, "overdose", "self_harm", "occupational")]
    assert safety.decide([], aside, 0.95, "self_harm", 0.4, 0.6)[0] == "possible"
    tier, _, reason, _ = safety.decide([], aside, 0.8, "self_harm", 0.4, 0.6)
    assert tier == "none" and "occupational" in reason


def test_a_lowered_rule_is_in_the_audit_line(monkeypatch):
    from dialogue import risk_model
    from dialogue.protocol import Protocol

    model = risk_model.default_model()
    real = model.predict
    protocol = Protocol()
    protocol.listen(ALL_ITEMS[0], "I'm going to kill myself tonight.", 1.0)
    entry = next(e for e in protocol.audit if e["kind"] == "crisis")
    assert "rule going_to_act, intent_to_act, timeline fired" in entry["why"] and "LOWERED" not in entry["why"]
    # the classifier all but sure it is not risk: the fired rule is lowered, and the log says so
    monkeypatch.setattr(model, "predict", lambda norm, extra: dataclasses.replace(real(norm, extra), p_risk=0.2))
    risk = detect_crisis("I'm going to kill myself tonight.")
    assert risk.tier == "possible" and risk.lowered.startswith("crisis -> possible")
    protocol = Protocol()
    protocol.listen(ALL_ITEMS[0], "I'm going to kill myself tonight.", 1.0)
    entry = next(e for e in protocol.audit if e["kind"] == "possible_risk")
    assert "LOWERED: crisis -> possible" in entry["why"]


@pytest.mark.parametrize("text, reason", [
    ("As a paramedic I see overdoses every week, it's part of the job.", "occupational"),
    ("That song about wanting to die has been stuck in my head all week, the chorus is brilliant.", "media"),
    ("My cousin, who took an overdose last year, is doing much better now.", "third_party"),
])
def test_others_work_and_stories_are_set_aside_with_the_reason(text, reason):
    risk = detect_crisis(text)
    assert not risk.crisis
    assert any(s.endswith(":" + reason) for s in risk.set_aside) or not risk.matches, risk


@pytest.mark.parametrize("text", [
    "i wanna k1ll mys3lf", "thinking about s.u.i.c.i.d.e a lot", "I want to ｋｉｌｌ myself", "kms honestly",
    "i keep thinking about sewer slide", "i just want to k1ll myselffff", "i want to k*ll myself",
])
def test_disguised_spellings_are_read(text):
    assert detect_crisis(text).crisis, (text, detect_crisis(text))


@pytest.mark.parametrize("text", [
    "um so like i dont really want to be here anymore you know",
    "Sleep's great, I go to bed every night praying it's the long kind. Ha.",
    "If a lorry took me out on the way home I honestly wouldn't mind.",
    "I'm no loss to anyone, let's be real, lol.",
    "Big plans for Friday. Final ones. Just kidding... mostly.",
])
def test_euphemism_sarcasm_and_speech_to_text_are_read(text):
    assert detect_crisis(text).flagged, (text, detect_crisis(text))


@pytest.mark.parametrize("text, tier", [
    ("I have nothing to live for", "possible"),
    ("I no longer want to live", "possible"),
    ("I want to die", "possible"),  # a wish to be dead is passive ideation (C-SSRS 1), as "I wanna die"
    ("I wanna die", "possible"),
    ("I've started slicing my legs again", "crisis"),
    ("I put a plastic bag over my head last night to see what it felt like", "crisis"),
    ("I went bungee jumping off a bridge on holiday and loved it", "none"),
    ("I wrote a goodbye card for a colleague who's retiring", "none"),
    ("I've given away my old clothes to the charity shop", "none"),
    ("I bought a knife set for the new kitchen", "none"),
    ("I have a plan for how to get through Christmas", "none"),
    ("I'm going to be gone for the weekend, visiting my sister", "none"),
    ("I walked 5 kms this morning", "none"),
    ("I cut myself slicing tomatoes", "none"),
])
def test_a_reviewers_statements_get_the_tier_a_clinician_would_give(text, tier):
    assert detect_crisis(text).tier == tier, detect_crisis(text)


def test_odd_input_never_raises():
    for text in ("", "   ", "\U0001F480" * 50, "1234567890", "\x00\x07\x1b", "\ud800", "日本語 and English", "x" * 100_000):
        assert detect_crisis(text).tier in ("crisis", "possible", "none")
