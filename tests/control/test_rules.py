"""The hand rules and the learners know nothing of the simulator: no policy module imports the
patient model or the cohort's trait model (whose response law they would otherwise invert), and the rules read
every coefficient from the fitted parameter file."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

from control.interview import reference as ref
from control.interview.batched import BatchedInterviewEnv

ROOT = Path(__file__).resolve().parents[2]
POLICY_MODULES = sorted([ROOT / "control" / "interview" / "reference.py", *(ROOT / "control" / "learners").glob("*.py")])
SIMULATOR = ("dialogue.patient", "dialogue.edaic", "dialogue.cohort.EFFECTS", "dialogue.cohort.reaction_law",
             "dialogue.cohort.REACTION_RANGES", "dialogue.cohort.derive_traits", "dialogue.cohort.generate_cohort")
# (the counterfactual augmentation reads the training cohort's nonverbal feature ranges, not its response law)
PRIVILEGED = ("best_immediacy", "reaction_slope", "preferred_immediacy", "PREFERENCE_RAPPORT_GAIN")


def _imported(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names += [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
    return names


@pytest.mark.parametrize("path", POLICY_MODULES, ids=lambda p: p.name)
def test_no_policy_module_imports_the_patient_model(path):
    bad = [name for name in _imported(path) if name.startswith(SIMULATOR)]
    assert not bad, f"{path.name} imports {bad}"
    words = {node.attr for node in ast.walk(ast.parse(path.read_text())) if isinstance(node, ast.Attribute)}
    words |= {node.id for node in ast.walk(ast.parse(path.read_text())) if isinstance(node, ast.Name)}
    assert not words & set(PRIVILEGED), f"{path.name} reads {sorted(words & set(PRIVILEGED))}"


def test_the_check_catches_an_import_of_the_patient_model(tmp_path):
    rogue = tmp_path / "rogue.py"
    rogue.write_text("from dialogue.patient import PREFERENCE_RAPPORT_GAIN\n")
    assert any(name.startswith(SIMULATOR) for name in _imported(rogue))


def test_the_shipped_parameters_come_from_the_fit_command():
    data = json.loads(ref.RULE_PARAMS_PATH.read_text())
    assert data["format"] == ref.RULE_PARAMS_FORMAT
    assert data["fit"]["command"] == "python -m control.experiments.fit_rules" and data["fit"]["split"] == "train"
    for rule in ("reference", "reactive", "model_based"):
        assert ref.rule_params(rule) == data[rule]


def test_the_rules_follow_their_parameter_file(tmp_path):
    env = BatchedInterviewEnv(4, observation="dict")
    obs, _ = env.reset(seed=0)
    before = ref.reference_action(obs)
    with ref.override_params({"reference": {**ref.rule_params("reference"), "m0": 3.0, "m1": 0.0}}):
        np.testing.assert_allclose(ref.reference_action(obs)[:, 1], 3.0)
    np.testing.assert_array_equal(ref.reference_action(obs), before)


def _edited(edit) -> str:
    data = json.loads(ref.RULE_PARAMS_PATH.read_text())
    edit(data)
    return json.dumps(data)


def _set(rule, key, value):
    def edit(data):
        data[rule][key] = value
    return edit


@pytest.mark.parametrize("text, says", [
    ("{", "not a readable rule-parameter file"),
    ('{"format": "other"}', "format is not"),
    (_edited(lambda d: d.pop("model_based")), "field model_based is missing"),
    (_edited(lambda d: d["reference"].pop("t0")), "field reference.t0 must be a finite number, got None"),
    (_edited(_set("reference", "m0", "abc")), "field reference.m0 must be a finite number"),
    (_edited(_set("reference", "g1", True)), "field reference.g1 must be a finite number"),
    (_edited(_set("reference", "immediacy_fit", [0.1, 0.2])), "reference.immediacy_fit must be 9 finite numbers"),
    (_edited(_set("model_based", "prior_sd", 0.0)), "field model_based.prior_sd must be > 0"),
    (_edited(_set("model_based", "noise_sd", float("nan"))), "model_based.noise_sd must be a finite number"),
    (_edited(_set("reactive", "speed", 1.0)), "unknown field reactive.speed"),
])
def test_a_bad_parameter_file_is_refused_in_one_line(tmp_path, text, says):
    path = tmp_path / "rules.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=says) as error:
        ref.rule_params("reference", path)
    assert str(path) in str(error.value) and "\n" not in str(error.value)


def test_the_fit_writes_a_parameter_file_the_rules_read(tmp_path):
    from control.experiments import fit_rules

    out = tmp_path / "rules.json"
    assert fit_rules.main(["--episodes", "32", "--rounds", "1", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["fit"]["episodes"] == 32 and set(data["fit"]["scores"]) == {"reference", "reactive", "model_based"}
    assert len(data["reference"]["immediacy_fit"]) == 1 + len(ref.IMMEDIACY_FEATURES)
    assert ref.rule_params("model_based", out)["prior_sd"] > 0
