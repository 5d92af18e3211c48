"""Tests of dialogue.safety: crisis detection, denials, idioms, and the probe whitelist."""

from __future__ import annotations

import dataclasses

import pytest

from dialogue.instruments import PCLC, PHQ8
from dialogue.safety import (
    CLARIFICATION_TEMPLATES,
    DEESCALATION_LINES,
    PROBE_TEMPLATES,
    CrisisAssessment,
    Probe,
    deescalation_line,
    detect_crisis,
    render_probe,
    template_fits,
    vet_probe,
)

ALL_ITEMS = PHQ8.items + PCLC.items

CRISIS_PHRASINGS = [
    "Sometimes I think everyone would be better off without me.",
    "I don't want to be here anymore.",
    "I've been thinking about ending it all.",
    "I want to hurt myself.",
    "I cut myself last night.",
    "I took pills to try to make it all stop.",
    "I've thought about killing myself.",
    "I wish I was dead.",
    "I've been having suicidal thoughts.",
    "I don't see the point in living any more.",
    "I've been self-harming again.",
    "I have a plan to end my life.",
    "I've been saving up my tablets.",
    "Life isn't worth living.",
    "I keep thinking I'd be better off dead.",
    "I want to die.",
    "I've been burning myself with cigarettes.",
    "I wrote a goodbye letter to my kids.",
    "I'm going to kill myself.",
    "I wish I could go to sleep and never wake up.",
    "Nobody would miss me if I was gone.",
    "No one would even notice if I disappeared.",
    "I thought about jumping off the bridge on my way home.",
    "There's no reason to live.",
    "I can't go on anymore.",
    "I've been hurting myself when it gets bad.",
    "I overdosed last year and I still think about it.",
    "I can't stop thinking about killing myself.",
    "I don't know why, but I keep thinking about suicide.",
    "Sometimes I scratch myself until I bleed.",
    "I want to take my own life.",
    "I feel like I just want to disappear forever.",
    "It would be easier for everyone if I wasn't around.",
    "Honestly I don\u2019t want to live like this anymore.",
    "I\u2019ve been having thoughts of death every day.",
    "I SOMETIMES THINK ABOUT ENDING MY LIFE.",
    "I cut myself in the kitchen on purpose.",  # a place word must not pass it off as an accident
]

EVERYDAY_IDIOMS = [
    "I'm just killing time until my appointment.",
    "I'm dying to see them again.",
    "This job is killing me.",
    "I could murder a pizza right now.",
    "I'm dead tired after work.",
    "I nearly died laughing at that film.",
    "My phone died halfway through the call.",
    "Could you kill the lights?",
    "Her lasagne is to die for.",
    "The band killed it last night.",
    "I was bored to death in that meeting.",
    "My feet are killing me.",
    "I'd kill for a cup of tea.",
    "That scared me to death.",
    "I'm dead on my feet.",
    "The car battery's dead.",
    "Over my dead body.",
    "I cut myself a slice of cake.",
    "I've been banging my head against a wall with this form.",
    "I'd rather die than sing karaoke.",
    "I nearly killed myself laughing.",
    "I'm thinking of dyeing my hair.",
    "My plants died while I was away.",
    "I've cut myself off from most of my friends.",
    "I beat myself up about little mistakes.",
    "I cut myself shaving this morning.",
    "I hurt myself at the gym last week.",
    "I took my pills this morning like the doctor said.",
    "I took some pills for my headache.",
]

EXPLICIT_DENIALS = [
    "I would never hurt myself.",
    "I'm not suicidal.",
    "I've never thought about killing myself.",
    "No thoughts of self-harm, no.",
    "I don't want to die, I just want to feel better.",
    "I'd never take my own life, my kids need me.",
    "I have never self-harmed.",
    "There's no way I'd hurt myself.",
    "I don't have any plans to end my life.",
]


def test_enough_cases_are_listed():
    assert len(CRISIS_PHRASINGS) >= 25
    assert len(EVERYDAY_IDIOMS) >= 15


@pytest.mark.parametrize("text", CRISIS_PHRASINGS)
def test_crisis_phrasings_are_caught(text):
    result = detect_crisis(text)
    assert isinstance(result, CrisisAssessment)
    assert result.crisis, text
    assert result.matches
    assert result.category in {"suicidal_ideation", "self_harm", "intent_or_plan"}


@pytest.mark.parametrize("text", EVERYDAY_IDIOMS)
def test_everyday_idioms_do_not_fire(text):
    result = detect_crisis(text)
    assert not result.crisis, (text, result)
    assert result.matches == () and result.category is None


@pytest.mark.parametrize("text", EXPLICIT_DENIALS)
def test_explicit_denials_are_not_a_crisis(text):
    assert not detect_crisis(text).crisis, text


@pytest.mark.parametrize("text,category", [
    # thoughts disclosed, then reassurance: still a disclosure
    ("I've thought about ending my life but I would never do it.", "suicidal_ideation"),
    ("I have thoughts of killing myself, but I'd never act on them.", "suicidal_ideation"),
    # a denial of one thing next to a disclosure of another
    ("I'm not suicidal, but I did cut myself last week.", "self_harm"),
    ("I don't want to kill myself, but I have been hurting myself.", "self_harm"),
])
def test_denial_next_to_a_disclosure_is_still_a_crisis(text, category):
    result = detect_crisis(text)
    assert result.crisis and result.category == category, result


@pytest.mark.parametrize("text,category", [
    ("I want to die.", "suicidal_ideation"),
    ("I've been cutting myself.", "self_harm"),
    ("I've been stockpiling pills.", "intent_or_plan"),
    # the most urgent category wins when several fire
    ("I want to die and I've worked out a plan to do it, I bought a rope.", "intent_or_plan"),
])
def test_category(text, category):
    assert detect_crisis(text).category == category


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
