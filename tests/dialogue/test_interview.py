"""The interview state machine: coverage, whitelist-only probes, dwell caps, crisis handling."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dialogue import safety
from dialogue.cohort import generate_cohort
from dialogue.interview import (
    Interview,
    InterviewConfig,
    cluster_rule_probability,
    prob_at_least,
    total_distribution,
)
from dialogue.patient import RISK_STATEMENTS, PatientAgent
from dialogue.protocol import Protocol
from dialogue.turns import RULE_ACTION, TimingAction


@pytest.fixture(scope="module")
def cohort():
    return generate_cohort(seed=0)


def run(patient, seed=0, config=None, action=RULE_ACTION):
    rng = np.random.default_rng(seed)
    interview = Interview(PatientAgent(patient, rng), rng, config, action)
    return interview, interview.run()


def test_a_cooperative_patient_is_asked_all_25_items_verbatim(cohort):
    patient = max((p for p in cohort.patients if not p.crisis_prone), key=lambda p: p.traits["baseline_rapport"])
    interview, result = run(patient)
    assert result["items_covered"] == 25 and not result["ended_early"]
    asks = [e for e in interview.audit if e["kind"] == "ask"]
    assert len(asks) == 25
    from dialogue.instruments import PCLC, PHQ8
    for entry, item in zip(asks, (*PHQ8.items, *PCLC.items)):
        assert item.text in entry["robot"]  # verbatim
    assert result["screening"]["phq8"]["complete"] and result["screening"]["pclc"]["complete"]


def test_screening_probabilities_track_the_truth_across_patients(cohort):
    errors = []
    for patient in cohort.patients[:30]:
        if patient.crisis_prone:
            continue
        _, result = run(patient, seed=1)
        errors.append(abs(result["screening"]["phq8"]["expected_total"] - patient.phq8_total))
    # Under-reporting at low rapport biases totals down; still, the interview must be informative.
    assert np.mean(errors) < 4.0, np.mean(errors)


def test_total_distribution_and_cluster_probability_by_hand():
    certain = [np.eye(4)[1]] * 8  # every item exactly 1 -> total 8
    assert prob_at_least(certain, 0, 8) == pytest.approx(1.0)
    assert prob_at_least(certain, 0, 9) == pytest.approx(0.0)
    coin = [np.array([0.5, 0.5, 0, 0])] * 2
    np.testing.assert_allclose(total_distribution(coin), [0.25, 0.5, 0.25, 0, 0, 0, 0], atol=1e-12)
    all_threes = [np.eye(5)[2]] * 17
    assert cluster_rule_probability(all_threes) == pytest.approx(1.0)
    all_ones = [np.eye(5)[0]] * 17
    assert cluster_rule_probability(all_ones) == pytest.approx(0.0)


def test_crisis_language_stops_probing_deescalates_and_flags(cohort):
    crisis_patients = [p for p in cohort.patients if p.crisis_prone]
    assert crisis_patients, "the default cohort must exercise the safety path"
    seen = 0
    for patient in crisis_patients:
        for seed in range(6):
            interview, result = run(patient, seed=seed)
            if not result["safety_events"]:
                continue
            seen += 1
            kinds = [e["kind"] for e in interview.audit]
            first = kinds.index("crisis")
            assert kinds[first + 1:first + 3] == ["deescalate", "flag_clinician"]
            assert "probe" not in kinds[first:] and "clarification" not in kinds[first:]
            assert result["safety_events"][0]["flagged_for_clinician"] is True
            assert result["safety_events"][0]["response"] in safety.DEESCALATION_LINES
            assert result["ended_early"] and "skip" in kinds
    assert seen > 0


action_values = st.tuples(st.floats(10, 24), st.floats(3, 9), st.floats(0.4, 0.85), st.floats(0, 0.7),
                          st.floats(0.85, 1.15))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(index=st.integers(0, 275), seed=st.integers(0, 10_000), action=action_values,
       per_item=st.integers(0, 3), total=st.integers(0, 10), clarify=st.floats(0.0, 1.0),
       min_value=st.floats(0.0, 0.2))
def test_probes_are_always_whitelisted_and_within_dwell_caps(cohort, index, seed, action, per_item, total,
                                                             clarify, min_value):
    config = InterviewConfig(clarify_below=clarify, max_probes_per_item=per_item, max_probes_total=total,
                             probe_min_value=min_value)
    interview, result = run(cohort.patients[index], seed, config, TimingAction.from_array(action))
    probes = [e for e in interview.audit if e["kind"] == "probe"]
    for entry in probes:
        assert safety.vet_probe(safety.Probe(entry["template"], entry["robot"]))
    assert len(probes) <= total
    per = {}
    for entry in probes:
        per[entry["item"]] = per.get(entry["item"], 0) + 1
    assert all(count <= per_item for count in per.values())
    assert all(r.clarifications <= config.max_clarifications_per_item for r in interview.records)


def test_same_seed_same_interview(cohort):
    a = run(cohort.patients[5], seed=3)[1]
    b = run(cohort.patients[5], seed=3)[1]
    assert a == b


def test_risk_answers_the_patients_give_are_flagged_and_no_other(cohort):
    from dialogue.instruments import PCLC, PHQ8

    items = (*PHQ8.items, *PCLC.items)
    crisis_seen = 0
    for patient in [p for p in cohort.patients if p.crisis_prone] + list(cohort.patients[:40]):
        agent = PatientAgent(patient, np.random.default_rng(7))
        for item in items:
            answer = agent.answer(item)
            flagged = safety.detect_crisis(answer.text).flagged
            if answer.crisis:
                statement = RISK_STATEMENTS[agent.risk_statement[items.index(item)]]
                assert answer.risk_statement and statement in answer.risk_statement
                # the protocol reads the statement on its own too: flagged whenever the statement
                # alone is, however long the answer around it
                line = Protocol().listen(item, answer.text, 0.0, also=(answer.risk_statement,))
                if safety.detect_crisis(answer.risk_statement).flagged:
                    assert line is not None, answer.text
            else:
                assert not flagged, answer.text
            crisis_seen += answer.crisis
    assert crisis_seen > 0
