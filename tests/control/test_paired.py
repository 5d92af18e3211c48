"""Paired comparisons on held-out patients: the clustered interval, pairing, the privileged
reference, the baselines, the conditions and the command's files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from control.cli import main
from control.experiments.paired import capture_ratio, clustered_difference, paired_returns
from control.interview.reference import reference_action


def test_the_clustered_standard_error_is_the_cr1_formula():
    a = np.array([1.0, 2.0, 3.0, 5.0, 4.0, 6.0])
    b = np.zeros(6)
    clusters = np.array([0, 0, 1, 1, 2, 2])
    out = clustered_difference(a, b, clusters)
    d = a - a.mean()
    sums = np.array([d[:2].sum(), d[2:4].sum(), d[4:].sum()])
    assert out["mean"] == pytest.approx(3.5)
    assert out["se_clustered"] == pytest.approx(np.sqrt(3 / 2 * (sums ** 2).sum()) / 6)
    lo, hi = out["ci95"]
    assert lo < 3.5 < hi and out["patients"] == 3 and out["episodes"] == 6
    # one patient's episodes moving together widen the interval against the unclustered one
    assert out["se_clustered"] > out["se_unclustered"]


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="equal-length"):
        clustered_difference(np.ones(3), np.ones(2), np.zeros(3))
    with pytest.raises(ValueError, match=">= 2 patients"):
        clustered_difference(np.ones(3), np.zeros(3), np.zeros(3))


def test_every_policy_meets_the_same_episodes():
    from control.experiments.paired import PRIVILEGED

    returns, patients = paired_returns({"a": reference_action, "b": reference_action}, 64, seed=3)
    np.testing.assert_array_equal(returns["a"], returns["b"])
    diff = clustered_difference(returns["a"], returns["b"], patients)
    assert diff["mean"] == 0.0 and diff["ci95"] == [0.0, 0.0]
    assert PRIVILEGED in returns and len(np.unique(patients)) > 10


def test_the_privileged_reference_told_the_response_law_beats_the_refit_rule():
    from control.experiments.paired import PRIVILEGED, _Managed
    from control.learners.turn_manager import TurnManager

    rule = _Managed(reference_action, TurnManager())
    returns, patients = paired_returns({"rule": rule}, 512, seed=7)
    diff = clustered_difference(returns[PRIVILEGED], returns["rule"], patients)
    assert diff["ci95"][0] > 0.0, diff


def test_the_same_episodes_under_b_noise_differ_only_in_what_is_perceived():
    a, patients_a = paired_returns({"rule": reference_action}, 64, seed=3, privileged=False)
    b, patients_b = paired_returns({"rule": reference_action}, 64, seed=3, privileged=False, condition="B-noise")
    np.testing.assert_array_equal(patients_a, patients_b)
    assert not np.array_equal(a["rule"], b["rule"])
    again, _ = paired_returns({"rule": reference_action}, 64, seed=3, privileged=False, condition="B-noise")
    np.testing.assert_array_equal(b["rule"], again["rule"])


def test_the_reactive_reference_needs_the_history():
    from control.interview.reference import reactive_reference_action

    with pytest.raises(ValueError, match="history"):
        reactive_reference_action(np.zeros(20))


def test_capture_ratio_is_one_for_the_privileged_reference_and_zero_for_the_constant():
    rng = np.random.default_rng(0)
    constant = rng.normal(size=40)
    privileged = constant + 1.0
    clusters = np.repeat(np.arange(10), 4)
    assert capture_ratio(privileged, constant, privileged, clusters, rng)["ratio"] == pytest.approx(1.0)
    assert capture_ratio(constant, constant, privileged, clusters, rng)["ratio"] == pytest.approx(0.0)
    assert capture_ratio(privileged, constant, constant, clusters, rng)["ratio"] is None


BASELINES = {"best constant alone", "best constant + turn manager", "static CEM (5-D) + turn manager",
             "reference rule + turn manager", "reactive rule + turn manager", "model-based estimator + turn manager",
             "privileged reference + turn manager"}


def test_compare_writes_its_tables_per_condition_and_never_overwrites(tmp_path, capsys):
    out = tmp_path / "cmp"
    args = ["compare", "--policy", "rule", "--episodes", "48", "--constant-episodes", "16",
            "--selection-episodes", "96", "--conditions", "A", "B-noise", "--out", str(out)]
    assert main(args) == 0
    result = json.loads((out / "paired.json").read_text())
    assert set(result["conditions"]) == {"A", "B-noise"}
    assert result["best_constant"] in ("best constant alone", "best constant + turn manager")
    assert result["best_rule"] in ("reference rule + turn manager", "reactive rule + turn manager",
                                   "model-based estimator + turn manager")
    # three searches of each kind, chosen among on other training episodes
    assert result["search_seeds"] == 3 and len(result["selection"]["candidates"]) == 6
    assert result["selection"]["split"] == "train" and result["selection"]["seed"] != result["seed"] + 10_000
    assert result["selection"]["episodes"] == 96
    for table in result["conditions"].values():
        assert set(table["policies"]) == BASELINES | {"rule"}
        rule = table["policies"]["rule"]
        assert rule["difference_from_best_constant"]["episodes"] == 48 and "capture_ratio" in rule
        assert rule["difference_from_best_rule"]["episodes"] == 48
        assert isinstance(rule["beats_constant"], bool) and isinstance(rule["beats_rule"], bool)
        base = table["policies"][result["best_constant"]]["difference_from_best_constant"]
        assert base["mean"] == 0.0
        managed = table["policies"]["best constant + turn manager"]
        assert set(managed["turn_manager_rule_shares"]) == {"min_dwell", "max_dwell", "backchannel", "overlap"}
        assert "turn_manager_rule_shares" not in rule  # the rule policy acts alone
    a, b = (result["conditions"][c]["policies"] for c in ("A", "B-noise"))
    assert a["rule"]["mean_return"] == b["rule"]["mean_return"]  # a constant reads nothing: perception cannot move it
    assert a["reference rule + turn manager"]["mean_return"] != b["reference rule + turn manager"]["mean_return"]
    for name in ("paired.md", "paired.csv", "paired.png"):
        assert (out / name).stat().st_size > 0
    text = (out / "paired.md").read_text()
    assert "NaN" not in (out / "paired.json").read_text() and "| rule |" in text
    assert "### Condition A" in text and "### Condition B-noise" in text and "no upper bound" in text
    room = result["headroom"]
    assert -1.0 <= room["r2_privileged_immediacy_from_observation"] <= 1.0 and room["steps_scored"] > 0
    assert "static CEM (5-D) + turn manager" in (out / "paired.tex").read_text()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "never written over" in err and "--overwrite" in err and "--resume" not in err


def test_compare_refuses_a_rendered_condition(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["compare", "--conditions", "B", "--out", str(tmp_path / "o")])
    from control.experiments.paired import compare

    with pytest.raises(ValueError, match="renderer swap"):
        compare({}, 8, conditions=("B",))


def test_a_dict_observation_learner_is_compared_behind_its_turn_manager(tmp_path, capsys):
    from control.experiments.train import RunConfig, run

    run(RunConfig(algo="ppo", episodes=32, eval_every=32, envs=8), tmp_path / "ppo")
    out = tmp_path / "cmp"
    checkpoint = str(tmp_path / "ppo" / "final.pt")
    assert main(["compare", "--policy", checkpoint, "--episodes", "32", "--constant-episodes", "8",
                 "--selection-episodes", "32", "--out", str(out)]) == 0
    result = json.loads((out / "paired.json").read_text())
    row = result["conditions"]["A"]["policies"][checkpoint]
    assert row["difference_from_best_constant"]["episodes"] == 32
    assert 0.0 <= row["turn_manager_rule_shares"]["backchannel"] <= 1.0  # measured, not assumed


def test_the_history_carries_what_the_privileged_reference_knows():
    from control.experiments.paired import headroom

    room = headroom(256, 0)
    # the dict observation's history explains more of the privileged immediacy than the vector alone
    assert room["r2_with_history"] > room["r2_privileged_immediacy_from_observation"]
    assert room["r2_with_history"] >= room["r2_with_history_no_response"] - 0.01


def test_a_bad_checkpoint_is_one_clear_line(tmp_path, capsys):
    bad = tmp_path / "final.pt"
    bad.write_bytes(b"not a checkpoint")
    assert main(["compare", "--policy", str(bad), "--episodes", "8", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0]


def test_rule_effects_compare_a_policy_with_and_without_its_turn_manager():
    from control.closed_loop.session import Controller
    from control.experiments.paired import rule_effects, rule_effects_markdown
    from control.learners.turn_manager import TurnManager

    always_unsure = Controller(reference_action, lambda obs: np.ones(len(np.asarray(obs))), "vector",
                               TurnManager(), "reference, always unsure")
    effects = rule_effects({"REF": [always_unsure]}, 64, seed=1)
    entry = effects["REF"]
    assert entry["seeds"] == 1 and entry["uncertain_backchannel_share"] > 0.9  # uncertainty 1 everywhere
    no_ub, no_tm = entry["minus_without_uncertain_backchannels"], entry["minus_without_turn_manager"]
    assert no_ub["episodes"] == 64 and no_ub["mean"] != 0.0 and no_tm["mean"] != no_ub["mean"]
    assert "| REF | 1 |" in rule_effects_markdown(effects, 64)
    # a policy acting alone has nothing to compare
    assert rule_effects({"REF": [Controller(reference_action, None, "vector", None, "alone")]}, 16) == {}


def test_a_learners_seeds_are_pooled_with_patient_clusters(tmp_path):
    from control.experiments.paired import compare, markdown, write
    from dialogue.turns import RULE_ACTION

    rule = RULE_ACTION.to_array()
    result = compare({"rule a": lambda obs: rule, "rule b": lambda obs: rule}, episodes=32, constant_episodes=16,
                     groups={"RULE": ["rule a", "rule b"]}, search_seeds=1, selection_episodes=32)
    pooled = result["conditions"]["A"]["pooled"]["RULE"]
    single = result["conditions"]["A"]["policies"]["rule a"]["difference_from_best_constant"]
    both = pooled["difference_from_best_constant"]
    assert pooled["beats_constant"] == (both["ci95"][0] > 0.0)
    # the same policy twice: the same mean, twice the episodes, the same patients as clusters
    assert both["episodes"] == 64 and both["patients"] == single["patients"]
    assert both["mean"] == pytest.approx(single["mean"])
    assert "| RULE | 2 |" in markdown(result)
    write(result, tmp_path)
    assert 'A,"RULE",true,' in (tmp_path / "paired.csv").read_text()
    assert "RULE (pooled)" in (tmp_path / "paired.tex").read_text()


def test_constant_candidates_played_side_by_side_score_as_one_at_a_time():
    from control.experiments.paired import best_constant
    from control.interview.batched import BatchedInterviewEnv
    from control.interview.reference import batched_returns, search_constant

    # the search itself: the same path and result whether candidates are scored together or not
    def score(a):
        return -float(np.sum((np.asarray(a) - np.array([3.0, 1.0, 0.4, 0.6, 0.8])) ** 2))

    calls = []

    def many(actions):
        calls.append(len(actions))
        return np.array([score(a) for a in actions])

    one = search_constant(score, np.random.default_rng(3), 24, 3)
    both = search_constant(score, np.random.default_rng(3), 24, 3, many)
    assert np.array_equal(one[0], both[0]) and one[1] == both[1] and max(calls) == 24
    # a row's episode depends only on its seed: candidates side by side score as alone
    action = best_constant(4, 0, candidates=6, refine_rounds=1)
    env = BatchedInterviewEnv(4)
    alone = batched_returns(lambda obs: np.tile(action, (4, 1)), env, 100, "train")
    wide = BatchedInterviewEnv(12)
    rows = np.repeat(np.stack([action, action * 0.9, action]), 4, axis=0)
    side = batched_returns(lambda obs: rows, wide, [100 + i for i in range(4)] * 3, "train")
    assert np.array_equal(alone, side[:4]) and np.array_equal(alone, side[8:])
