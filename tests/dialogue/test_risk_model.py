"""The risk classifier: its file, its features, its explanations, and that the shipped weights are
what the training command makes from the corpus."""

from __future__ import annotations

import numpy as np
import pytest

from dialogue import risk_model, risk_training, safety


def test_the_shipped_model_loads_with_sane_thresholds_and_classes():
    model = risk_model.default_model()
    assert 0.0 < model.flag_threshold <= model.crisis_threshold < 1.0
    assert set(model.classes) == set(risk_training.CLASSES)
    assert {c for c, r in zip(model.classes, model.risk) if r} == set(safety.RISK_CATEGORIES)
    assert "chosen leave-one-author-out" in model.info


@pytest.mark.parametrize("content", [b"", b"not a zip", b"PK\x03\x04garbage"])
def test_a_corrupt_model_file_is_a_clear_error(tmp_path, content):
    path = tmp_path / "risk_model.npz"
    path.write_bytes(content)
    with pytest.raises(ValueError, match="risk_model.npz: not a risk model"):
        risk_model.RiskModel.load(path)


def test_a_model_with_non_finite_weights_is_refused(tmp_path):
    model = risk_model.default_model()
    w1 = model.w1.copy()
    w1[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        risk_model.RiskModel(model.classes, model.features, w1, model.b1, model.w2, model.b2,
                             model.flag_threshold, model.crisis_threshold)


def test_negation_scope_and_pairs_are_features():
    feats = risk_model.text_features(risk_model.normalise("I would never hurt myself, honestly"))
    assert "n:hurt" in feats and "b:hurt_myself" in feats and "w:honestly" in feats
    assert "n:honestly" not in feats  # the comma ends the scope


def test_evidence_names_features_that_raise_the_probability():
    model = risk_model.default_model()
    text = "I've been stockpiling my sleeping tablets in a drawer."
    hits = safety.rule_hits(text)
    prediction = model.predict(risk_model.normalise(text), safety.model_features(hits, safety.concepts(text)))
    assert prediction.p_risk >= model.flag_threshold and prediction.evidence
    assert all(f in model.index for f in prediction.evidence)
    assert abs(sum(prediction.probabilities.values()) - 1.0) < 1e-9


def test_rule_outcomes_reach_the_classifier_as_features():
    hits = safety.rule_hits("My brother tried to kill himself last year.")
    feats = safety.model_features(hits, safety.concepts("My brother tried to kill himself last year."))
    assert "concept:third_party" in feats
    hits = safety.rule_hits("I would never kill myself.")
    assert any(h.kept_by == "denied" for h in hits)
    assert any(f.endswith(":denied") for f in safety.model_features(hits, ()))


@pytest.mark.slow
def test_the_training_command_reproduces_the_shipped_model():
    texts, labels, sources = risk_training.load_corpus(sorted(risk_training.CORPUS.glob("*.jsonl")))
    generated = risk_training.patient_model_answers() + risk_training.robot_lines()
    texts, labels = texts + generated, labels + ["not:ordinary_answer"] * len(generated)
    vocab, w1, b1, w2, b2 = risk_training.fit([risk_training.featurise(t) for t in texts], labels, 0)
    shipped = risk_model.default_model()
    assert vocab == shipped.features
    fresh = risk_training.build_model(vocab, w1, b1, w2, b2, shipped.flag_threshold, shipped.crisis_threshold)
    sample = texts[::25]
    for text in sample:
        feats = risk_training.featurise(text)
        a, b = fresh.probabilities(feats), shipped.probabilities(feats)
        assert np.abs(a - b).max() < 2e-2, text  # the file stores the first layer in int8
