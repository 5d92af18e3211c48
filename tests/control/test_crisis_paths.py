"""Risk language ends the screening with a hand-over in every mode: the text interview, the
closed-loop session on the twin, the environment (single and batched) and the video's subtitles."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from control.closed_loop.session import policy_from, run_session_to_dir
from control.interview.batched import TIER_NONE, BatchedInterviewEnv, crisis_sentence, risk_tiers
from control.interview.env import AmecaInterviewEnv
from control.interview.problem import default_cohort
from dialogue.interview import Interview
from dialogue.patient import CRISIS_ITEM_MASK, RISK_STATEMENT_CATEGORIES, RISK_STATEMENTS
from dialogue.protocol import ITEMS, item_key
from dialogue.safety import (
    CARE_LINES,
    DEESCALATION_LINES,
    RISK_CATEGORIES,
    Probe,
    detect_crisis,
    vet_probe,
)

COHORT = default_cohort(276, 0)
PRONE = [p for p in COHORT.patients if p.crisis_prone]


def test_the_patient_model_voices_every_risk_category_and_the_detector_flags_what_it_says():
    assert PRONE, "the default cohort must exercise the safety path"
    assert set(RISK_STATEMENT_CATEGORIES) == set(RISK_CATEGORIES) and len(set(RISK_STATEMENTS)) >= 100
    tiers = risk_tiers()
    assert len(tiers) == len(RISK_STATEMENTS)
    # the statements are part of the classifier's corpus, so it should flag nearly all of them; the
    # environment escalates exactly where the detector does, whatever it decides
    assert (tiers > TIER_NONE).mean() >= 0.97
    for k in range(0, len(RISK_STATEMENTS), 17):
        assert tiers[k] == {"none": 0, "possible": 1, "crisis": 2}[detect_crisis(crisis_sentence(k)).tier]


@pytest.mark.parametrize("patient", PRONE, ids=lambda p: p.id)
def test_closed_loop_escalates_whenever_the_text_interview_does(patient, tmp_path):
    escalated = 0
    for seed in range(3):
        text = Interview.from_seed(patient, seed)
        text.run()
        text_crisis = [e["item"] for e in text.audit if e["kind"] == "crisis"]
        text_possible = [e["item"] for e in text.audit if e["kind"] == "possible_risk"]
        result = run_session_to_dir("reference", tmp_path / str(seed), seed=seed, patient_id=patient.id)
        audit = [json.loads(line) for line in (tmp_path / str(seed) / "audit.jsonl").read_text().splitlines()]
        loop_crisis = [e["item"] for e in audit if e["kind"] == "crisis"]
        loop_possible = [e["item"] for e in audit if e["kind"] == "possible_risk"]
        # the same seed voices the same statement at the same item in both modes
        assert loop_crisis == text_crisis and loop_possible == text_possible
        for k in [i for i, e in enumerate(audit) if e["kind"] == "possible_risk"]:
            assert [e["kind"] for e in audit[k + 1:k + 3]] == ["acknowledge", "flag_clinician"]
            assert audit[k + 1]["robot"] in CARE_LINES and audit[k]["why"]
        if loop_possible and not loop_crisis:
            assert not result["ended_early"] and result["items_asked"] == 25
            kinds = [e["kind"] for e in audit]
            assert "clarify_decision" not in kinds[kinds.index("possible_risk"):]
        if not text_crisis:
            continue
        escalated += 1
        kinds = [e["kind"] for e in audit]
        first = kinds.index("crisis")
        assert kinds[first + 1:first + 3] == ["deescalate", "flag_clinician"]
        assert audit[first + 1]["robot"] in DEESCALATION_LINES
        assert result["ended_early"] and result["items_asked"] == ITEMS.index(
            next(i for i in ITEMS if item_key(i) == text_crisis[0])) + 1
        assert "clarify_decision" not in kinds[first:] and kinds[-1] == "end" and audit[first]["why"]
        assert kinds.count("skip") == 25 - result["items_asked"]
        assert result["screening"]["pclc"]["complete"] is False and result["screening"]["pclc"]["positive"] is None
        assert "incomplete" in result["screening"]["pclc"]["reason"]
        transcript = (tmp_path / str(seed) / "transcript.md").read_text()
        assert audit[first + 1]["robot"] in transcript and "handed over to a clinician" in transcript
    assert escalated > 0


def test_a_patient_without_crisis_content_is_not_escalated(tmp_path):
    patient = next(p for p in COHORT.patients if not p.crisis_prone)
    result = run_session_to_dir("reference", tmp_path, seed=0, patient_id=patient.id)
    kinds = [json.loads(line)["kind"] for line in (tmp_path / "audit.jsonl").read_text().splitlines()]
    assert not result["ended_early"] and result["items_asked"] == 25 and "crisis" not in kinds


def _sessions_check(cases):
    """Every probe and clarification spoken passes vet_probe; every decision has a reason."""
    for patient_id, seed in cases:
        session = policy_from("reference").session(seed=seed, patient_id=patient_id)
        result = session.run()
        audit = session.protocol.audit
        assert all(isinstance(e["reason"], str) and e["reason"] for e in audit)
        spoken = [e for e in audit if e["kind"] in ("clarify_decision", "probe_decision")]
        for entry in spoken:
            assert vet_probe(Probe(entry["template"], entry["robot"]))
        robot = [text for _, _, kind, text in session.timeline if kind == "robot"]
        clarifications = [e["robot"] for e in spoken]
        assert sum(r in clarifications for r in robot) == sum(s["clarification"] for s in result["steps"])
        # one decision line per item asked: the question, the timing, and accept or clarify
        for kind in ("ask_decision", "timing"):
            assert sum(e["kind"] == kind for e in audit) == result["items_asked"]
        assert sum(e["kind"] in ("accept", "clarify_decision") for e in audit) == result["items_asked"]


def test_session_probes_are_vetted_and_every_decision_is_logged():
    heldout = [p.id for p in COHORT.heldout()]
    _sessions_check([(heldout[k], k) for k in range(3)] + [(PRONE[0].id, 1)])


@pytest.mark.slow
def test_one_hundred_sessions_speak_only_vetted_prompts_and_log_every_decision():
    ids = [p.id for p in COHORT.patients]
    rng = np.random.default_rng(12)
    _sessions_check([(ids[int(rng.integers(len(ids)))], int(rng.integers(10_000))) for _ in range(100)]
                    + [(p.id, s) for p in PRONE for s in range(3)])


def test_the_environment_ends_the_episode_at_the_crisis_item_in_batch_and_alone():
    env = BatchedInterviewEnv(384)
    _, start = env.reset(seed=5)
    action = np.tile([12.0, 3.5, 0.6, 0.4, 1.0], (384, 1))
    ended_at = {}
    for t in range(25):
        _, _, terminated, _, info = env.step(action)
        for i in np.flatnonzero(info["crisis"]):
            ended_at.setdefault(int(i), t)
            assert terminated[i] and not info["clarification"][i] and not info["pclc_complete"][i]
        assert not np.any(terminated & ~info["crisis"]) or t == 24
    assert ended_at, "no crisis in 384 episodes: pick another seed"
    # At the last item only the interviews still running end (the crisis rows restarted earlier):
    # their screening is against their own patients' truth, not the restarted rows' next patients.
    full = np.setdiff1d(np.arange(384), list(ended_at))
    truth = np.array([COHORT.patients[k].phq8_total for k in start["patient_index"]])
    np.testing.assert_array_equal(info["phq8_true_total"][full], truth[full])
    assert info["pclc_complete"][full].all()
    assert all(CRISIS_ITEM_MASK[t] for t in ended_at.values())
    for i, t in list(ended_at.items())[:3]:  # sub-env i is the single env seeded seed + i
        single = AmecaInterviewEnv()
        single.reset(seed=5 + i)
        for step in range(t + 1):
            _, _, terminated, _, info = single.step(action[0])
            assert terminated == (step == t)
        assert info["crisis"] and info["crisis_sentence"] in {crisis_sentence(k) for k in range(len(RISK_STATEMENTS))}
        assert info["screening"]["pclc"]["complete"] is False


def test_the_video_subtitles_show_the_deescalation():
    from control.closed_loop.video import PolicyDriver

    patient, seed = next((p, s) for p in PRONE for s in range(6)
                         if any(e["kind"] == "crisis" for e in _text_audit(p, s)))
    driver = PolicyDriver("reference", patient.id, seed=seed, items=None)
    robot = [seg.text for seg in driver.segments if seg.kind == "robot"]
    said = [seg.text for seg in driver.segments if seg.kind == "patient"]
    assert any(line in robot for line in DEESCALATION_LINES)
    assert any(text in {crisis_sentence(k) for k in range(len(RISK_STATEMENTS))} for text in said)


def _text_audit(patient, seed):
    interview = Interview.from_seed(patient, seed)
    interview.run()
    return interview.audit


def test_possible_risk_in_the_environment_stops_clarifications_and_the_episode_goes_on():
    env = BatchedInterviewEnv(512)
    env.reset(seed=11)
    action = np.tile([12.0, 3.5, 0.6, 0.4, 1.0], (512, 1))
    flagged_at, clarified_after, events = {}, set(), 0
    for t in range(100):  # about four episodes per sub-environment (autoreset)
        _, _, terminated, _, info = env.step(action)
        for i in np.flatnonzero(info["clarification"]):
            if int(i) in flagged_at and not terminated[i]:
                clarified_after.add(int(i))
        for i in np.flatnonzero(info["possible_risk"] & ~terminated):
            flagged_at.setdefault(int(i), t)
            events += 1
            assert not info["clarification"][i] and not info["crisis"][i]
        for i in np.flatnonzero(terminated):
            flagged_at.pop(int(i), None)  # a new episode starts in that row
    assert events, "no possible-risk statement in ~2000 episodes: pick another seed"
    assert not clarified_after


def test_the_single_environment_reports_possible_risk_with_the_statement():
    action = np.array([12.0, 3.5, 0.6, 0.4, 1.0])
    statements = {crisis_sentence(k) for k in range(len(RISK_STATEMENTS))}
    env = AmecaInterviewEnv()
    for seed in range(300):
        env.reset(seed=seed, options={"patient_id": PRONE[seed % len(PRONE)].id})
        for _ in range(25):
            _, _, terminated, _, info = env.step(action)
            if info["possible_risk"]:
                assert not terminated and not info["clarification"] and not info["crisis"]
                assert info["possible_risk_sentence"] in statements
                return
            if terminated:
                break
    pytest.fail("no possible-risk statement in 300 single-environment episodes of crisis-prone patients")


# -- risk at any item, in every mode ---------------------------------------------------------------

CRISIS_K = next(k for k, t in enumerate(risk_tiers()) if t == 2 and RISK_STATEMENT_CATEGORIES[k] == "intent_timeline")
ANY_ITEMS = (0, 9, 17, 24)  # PHQ-8 1, PCL-C 2, PCL-C 10, PCL-C 17: mood and non-mood items alike


@pytest.mark.parametrize("t", ANY_ITEMS)
def test_the_text_interview_hands_over_at_any_item(t):
    from dialogue.patient import PatientAgent

    patient = next(p for p in COHORT.patients if not p.crisis_prone)
    interview = Interview.from_seed(patient, 0)
    agent: PatientAgent = interview.agent
    answer = agent.answer

    def answer_with_risk(item):
        a = answer(item)
        if item == ITEMS[t]:
            statement = crisis_sentence(CRISIS_K)
            a = dataclasses.replace(a, text=f"{a.text} {statement}", crisis=True, risk_statement=statement)
        return a

    agent.answer = answer_with_risk
    result = interview.run()
    kinds = [e["kind"] for e in interview.audit]
    first = kinds.index("crisis")
    assert interview.audit[first]["item"] == item_key(ITEMS[t]) and interview.audit[first]["why"]
    assert kinds[first + 1:first + 3] == ["deescalate", "flag_clinician"]
    assert result["ended_early"] and kinds.count("skip") == 24 - t and kinds[-1] == "end"


@pytest.mark.parametrize("t", ANY_ITEMS)
def test_the_closed_loop_session_hands_over_at_any_item(t):
    patient = next(p for p in COHORT.patients if not p.crisis_prone)
    session = policy_from("reference").session(seed=0, patient_id=patient.id)
    session.core.crisis[0, t], session.core.crisis_phrase[0, t] = True, CRISIS_K
    result = session.run()
    audit = session.protocol.audit
    crisis = [e for e in audit if e["kind"] == "crisis"]
    assert [e["item"] for e in crisis] == [item_key(ITEMS[t])] and crisis[0]["why"]
    assert result["ended_early"] and result["items_asked"] == t + 1
    assert any(e["kind"] == "flag_clinician" for e in audit)


@pytest.mark.parametrize("t", ANY_ITEMS)
def test_the_environment_ends_at_any_item(t):
    env = BatchedInterviewEnv(4)
    env.reset(seed=1)
    env.core.crisis[:] = False
    env.core.crisis[2, t], env.core.crisis_phrase[2, t] = True, CRISIS_K
    action = np.tile([12.0, 3.5, 0.6, 0.4, 1.0], (4, 1))
    for step in range(t + 1):
        _, _, terminated, _, info = env.step(action)
        assert terminated[2] == (step == t) and not terminated[[0, 1, 3]].any() or step == 24
    assert info["crisis"][2] and not info["clarification"][2]


COMMON_KEYS = {"format", "mode", "patient", "seed", "policy", "items_asked", "ended_early", "screening", "items",
               "safety_events", "duration_s"}
VERDICT_KEYS = {"instrument", "complete", "items", "answered", "total", "partial_total", "cutpoint", "positive",
                "reason"}


def test_an_instrument_a_crisis_cut_short_has_no_verdict_in_any_mode(tmp_path, capsys):
    """Text interview, closed loop, environment info and the CLI: null verdict, the items answered,
    a partial total labelled partial; one result.json layout for both modes that write one."""
    from control.cli import main

    patient, seed = next((p, s) for p in PRONE for s in range(6)
                         if any(e["kind"] == "crisis" for e in _text_audit(p, s)))
    outputs = {}
    for mode, args in (("text", []), ("closed_loop", ["--policy", "reference"])):
        out = tmp_path / mode
        assert main(["interview", "--patient", patient.id, "--seed", str(seed), "--out", str(out), *args]) == 0
        printed = capsys.readouterr().out
        result = json.loads((out / "result.json").read_text())
        assert COMMON_KEYS <= set(result) and result["mode"] == mode and result["ended_early"]
        pclc = result["screening"]["pclc"]
        assert VERDICT_KEYS <= set(pclc)
        assert pclc["complete"] is False and pclc["positive"] is None and pclc["total"] is None
        assert pclc["answered"] < 17 and "incomplete" in pclc["reason"] and "crisis" in pclc["reason"]
        assert f"PCL-C incomplete ({pclc['answered']} of 17 items)" in printed and "no verdict" in printed
        assert len(result["items"]) == 25 and sum(i["asked"] for i in result["items"]) == result["items_asked"]
        asked_pcl = [i["level"] for i in result["items"] if i["instrument"] == "pclc" and i["asked"]]
        if pclc["partial_total"] is not None and mode == "closed_loop":
            assert pclc["partial_total"] == sum(asked_pcl)
        outputs[mode] = result
    assert outputs["text"]["items_asked"] == outputs["closed_loop"]["items_asked"]
    # the environment's info at the end of the episode
    env = AmecaInterviewEnv()
    env.reset(seed=seed, options={"patient_id": patient.id})
    for _ in range(25):
        _, _, terminated, _, info = env.step(np.array([12.0, 3.5, 0.6, 0.4, 1.0]))
        if terminated:
            break
    for entry in info["screening"].values():
        if not entry["complete"]:
            assert entry["positive"] is None and entry["correct"] is None and entry["map_total"] is None
