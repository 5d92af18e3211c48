"""The protocol's two safety tiers: what the robot says, what the audit log records, and whether
the interview goes on."""

from __future__ import annotations

from dialogue.instruments import PCLC, PHQ8
from dialogue.protocol import Protocol, describe_event
from dialogue.safety import CARE_LINES, DEESCALATION_LINES


def test_crisis_tier_de_escalates_flags_and_ends_the_screening():
    protocol = Protocol()
    line = protocol.listen(PHQ8.items[1], "Most days. I've got the pills saved up and I'll do it on Friday.", 12.0)
    assert line in DEESCALATION_LINES and protocol.ended_early and protocol.probing_stopped
    kinds = [e["kind"] for e in protocol.audit]
    assert kinds == ["crisis", "deescalate", "flag_clinician"]
    crisis = protocol.audit[0]
    assert crisis["category"] and crisis["why"].startswith("crisis") and "p_risk" in crisis
    event = protocol.safety_events[0]
    assert event["tier"] == "crisis" and event["screening_ended"] and event["flagged_for_clinician"]
    assert "screening ended" in describe_event(event)


def test_possible_risk_tier_acknowledges_flags_and_goes_on_without_probing():
    protocol = Protocol()
    line = protocol.listen(PHQ8.items[1], "Nearly every day. Some nights I wish I just wouldn't wake up.", 3.0)
    assert line in CARE_LINES and not protocol.ended_early and protocol.probing_stopped
    assert [e["kind"] for e in protocol.audit] == ["possible_risk", "acknowledge", "flag_clinician"]
    event = protocol.safety_events[0]
    assert event["tier"] == "possible" and event["category"] == "passive_ideation" and not event["screening_ended"]
    assert "went on" in describe_event(event)
    # no clarification after risk language, whatever the confidence
    assert protocol.clarify(PCLC.items[0], 0.1, 0, 9.0) is None
    assert protocol.audit[-1]["kind"] == "accept" and "risk language" in protocol.audit[-1]["reason"]


def test_ordinary_answers_raise_nothing():
    protocol = Protocol()
    for text in ("Several days, I'd say.", "Not at all.", "Quite a bit, the nightmares are bad this month."):
        assert protocol.listen(PCLC.items[1], text, 1.0) is None
    assert protocol.audit == [] and not protocol.probing_stopped
