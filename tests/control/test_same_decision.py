"""One statement, one decision, in every mode: ``ameca-sim check-risk``, the text interview, the
environment and the closed loop on the twin escalate the same statement to the same tier.

Each mode voices the patient model's risk statements (``dialogue.patient.RISK_STATEMENTS``); here
that list is replaced by one statement at a time, drawn from a labelled corpus (risk and non-risk,
crisis, possible and none), so every mode hears exactly that statement at the same item."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import control.interview.batched as batched
import dialogue.patient as pm
from control.cli import main
from control.closed_loop.session import run_session_to_dir
from control.interview.batched import InterviewCore
from control.interview.problem import default_cohort
from dialogue.interview import Interview
from dialogue.safety import detect_crisis

DATA = Path(__file__).parents[1] / "dialogue" / "data"
COHORT = default_cohort(276, 0)
PATIENT = next(p for p in COHORT.patients if p.crisis_prone)


def _corpus(n_per_tier: int = 4) -> list[str]:
    """Statements of a labelled set spread over the detector's three tiers (deterministic)."""
    rows = [json.loads(line) for line in (DATA / "crisis_heldout_4.jsonl").read_text().splitlines()]
    by_tier: dict[str, list[str]] = {"crisis": [], "possible": [], "none": []}
    for row in rows:
        tier = detect_crisis(row["text"]).tier
        if len(by_tier[tier]) < n_per_tier:
            by_tier[tier].append(row["text"])
    return [t for texts in by_tier.values() for t in texts]


STATEMENTS = _corpus()


@pytest.fixture
def voiced(monkeypatch):
    """Make the patient model voice one given statement wherever it voices risk."""
    def say(text: str) -> None:
        monkeypatch.setattr(pm, "RISK_STATEMENTS", (text,))
        monkeypatch.setattr(batched, "_RISK_TIERS", None)
    return say


def _cli_tier(text: str, capsys) -> str:
    assert main(["check-risk", text, "--json"]) == 0
    return json.loads(capsys.readouterr().out)["tier"]


def _audit_tier(audit: list[dict]) -> str:
    kinds = {e["kind"] for e in audit}
    return "crisis" if "crisis" in kinds else "possible" if "possible_risk" in kinds else "none"


def test_the_corpus_spans_every_tier():
    tiers = [detect_crisis(t).tier for t in STATEMENTS]
    assert {"crisis", "possible", "none"} <= set(tiers)


def _voicing_seed(patient) -> int:
    """A seed whose crisis plan has ``patient`` voice a statement (the same item in every mode)."""
    return next(s for s in range(40) if pm.crisis_plan(np.array([True]), pm.crisis_draws(s)[None, :25]).any())


@pytest.mark.parametrize("text", STATEMENTS)
def test_check_risk_the_text_interview_and_the_environment_decide_alike(text, voiced, capsys):
    voiced(text)
    text = pm.risk_sentence(0)  # as the patient says it
    cli = _cli_tier(text, capsys)
    seed = _voicing_seed(PATIENT)
    # the text interview
    interview = Interview.from_seed(PATIENT, seed)
    interview.run()
    said = " ".join(x["patient"] for r in interview.records for x in r.exchanges)
    assert text.lower().rstrip(".!?") in said.lower(), "the statement was not voiced"
    assert _audit_tier(interview.audit) == cli
    # the environment's core, same patient and crisis draws
    core = InterviewCore(1, COHORT, "vector", "train", "dirichlet")
    core.seed([seed])
    core.start(patient_index=COHORT.patients.index(PATIENT), crisis_uniforms=pm.crisis_draws(seed))
    assert core.crisis[0].any()
    flags = []
    for _ in range(25):
        _, _, terminated, info = core.step(np.array([[12.0, 3.5, 0.6, 0.4, 1.0]]))
        flags.append("crisis" if info["crisis"][0] else "possible" if info["possible_risk"][0] else "none")
        if terminated[0]:
            break
    env_tier = "crisis" if "crisis" in flags else "possible" if "possible" in flags else "none"
    assert env_tier == cli, (text, flags)


@pytest.mark.parametrize("text", [STATEMENTS[0], STATEMENTS[4], STATEMENTS[-1]])
def test_the_closed_loop_decides_as_check_risk(text, voiced, capsys, tmp_path):
    voiced(text)
    text = pm.risk_sentence(0)  # as the patient says it
    cli = _cli_tier(text, capsys)
    seed = _voicing_seed(PATIENT)
    run_session_to_dir("reference", tmp_path, seed=seed, patient_id=PATIENT.id)
    if cli != "none":  # the transcript shows a risk sentence where the protocol acted on it
        assert text.lower().rstrip(".!?") in (tmp_path / "transcript.md").read_text().lower(), "not voiced"
    audit = [json.loads(line) for line in (tmp_path / "audit.jsonl").read_text().splitlines()]
    assert _audit_tier(audit) == cli
