"""The study, ablation and robustness commands: every table and figure, resume after a kill,
held-out evaluation on held-out patients only, clear errors on mismatched folders."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from control.cli import main
from control.experiments.studies import StudyError, evaluate_checkpoint, mean_ci, study

SMALL = ["--algos", "ppo,cem", "--seeds", "0,1", "--episodes", "64", "--jobs", "1"]
TABLES = ("key_outcomes", "decision_quality")


def _tables(folder: Path) -> dict[str, str]:
    return {f"{t}.{ext}": (folder / f"{t}.{ext}").read_text() for t in TABLES for ext in ("md", "csv", "tex")}


def test_mean_ci_is_a_student_t_interval():
    mean, half = mean_ci([1.0, 2.0, 3.0])
    assert mean == 2.0 and half == pytest.approx(4.302653 * 1.0 / np.sqrt(3), rel=1e-5)
    assert mean_ci([5.0]) == (5.0, None)


def test_study_writes_every_table_and_figure_and_refuses_to_overwrite(tmp_path, capsys, small_study):
    out = tmp_path / "study"
    assert main(["study", "--out", str(out), *SMALL]) == 0
    for name in [f"{t}.{ext}" for t in TABLES for ext in ("md", "csv", "tex")] + \
            ["learning_curves.png", "core_metrics.png", "delta_bars.png", "study.json", "timing.json",
             "paired.json", "paired.md", "paired.csv", "paired.tex", "paired.png"]:
        assert (out / name).stat().st_size > 0, name
    key = (out / "key_outcomes.md").read_text()
    assert "| PPO | 2 |" in key and "| CEM | 2 |" in key and "±" in key
    assert r"\begin{tabular}" in (out / "key_outcomes.tex").read_text()
    paired = json.loads((out / "paired.json").read_text())
    assert set(paired["conditions"]) == {"A", "B-noise"}
    for table in paired["conditions"].values():
        assert {"PPO seed 0", "CEM seed 1", "best constant alone", "reference rule + turn manager",
                "privileged reference + turn manager"} <= set(table["policies"])
        assert all(isinstance(entry["beats_rule"], bool) for entry in table["pooled"].values())
    assert r"\begin{tabular}" in (out / "paired.tex").read_text() and "PPO seed 0" in (out / "paired.md").read_text()
    assert main(["study", "--out", str(out), *SMALL]) == 2  # exists, no --resume
    assert "--resume" in capsys.readouterr().err
    changed = ["--algos", "ppo,cem", "--seeds", "0,1", "--episodes", "32", "--jobs", "1"]
    assert main(["study", "--out", str(out), "--resume", *changed]) == 2  # made with other settings
    assert "different configuration" in capsys.readouterr().err

    # Robustness on the finished study: tables, and held-out means held-out patients only.
    assert main(["robustness", "--study", str(out), "--episodes", "32"]) == 0
    for name in ("robustness_returns.md", "robustness_cutpoints.csv", "robustness.json"):
        assert (out / name).exists()
    assert "PHQ-8 ≥ 15" in (out / "robustness_cutpoints.md").read_text()
    ev = evaluate_checkpoint(out / "runs" / "ppo_s0" / "final.pt", "dict", 48, seed=3, split="heldout")
    from control.interview.problem import default_cohort

    cohort = default_cohort(276, 0)
    heldout = {p.id for p in cohort.heldout()}
    assert {cohort.patients[i].id for i in ev["patients"]} <= heldout


def test_killed_study_resumes_without_redoing_finished_runs(tmp_path, small_study):
    reference = tmp_path / "uninterrupted"
    study(reference, algos=("ppo", "cem"), seeds=(0, 1), episodes=64, jobs=1)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "control.cli", "study", "--out", str(out), *SMALL]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    first = out / "runs" / "ppo_s0" / "summary.json"
    deadline = time.time() + 300
    while not first.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert first.exists(), "the first run never finished"
    assert not (out / "key_outcomes.md").exists()  # killed before the tables
    stamp = first.stat().st_mtime_ns
    assert main(["study", "--out", str(out), "--resume", *SMALL]) == 0
    assert first.stat().st_mtime_ns == stamp  # the finished run was kept, not redone
    assert _tables(out) == _tables(reference)


def test_unknown_preset_and_learner_fail_clearly(tmp_path):
    with pytest.raises(StudyError, match="preset"):
        study(tmp_path, preset="huge")
    with pytest.raises(StudyError, match="learner"):
        study(tmp_path, algos=("sac",))


def test_tradeoff_weight_buys_less_wear_and_writes_its_table_and_figure(tmp_path, capsys):
    """CEM trained with hardware weight 0 and 0.9 (same seed): the weight is the only difference,
    and the 0.9 policy wears the head less per interview."""
    import json

    out = tmp_path / "trade"
    assert main(["tradeoff", "--out", str(out), "--algos", "cem", "--weights", "0,0.9", "--episodes", "640",
                 "--eval-every", "320", "--eval-episodes", "128", "--twin-sessions", "0", "--jobs", "1"]) == 0
    for name in ("tradeoff.md", "tradeoff.csv", "tradeoff.tex", "tradeoff.png", "tradeoff.json"):
        assert (out / name).stat().st_size > 0
    result = json.loads((out / "tradeoff.json").read_text())
    cem = result["points"]["CEM"]
    assert cem["0.9"][0]["wear"] < cem["0"][0]["wear"]
    assert set(result["baselines"]) == {"rule", "reference"}
    assert "| CEM | 0.9 | 1 |" in (out / "tradeoff.md").read_text() and "Wear against rapport" in capsys.readouterr().out
    config = json.loads((out / "runs" / "cem_hw0.9_s0" / "config.json").read_text())
    assert config["environment"]["hardware_weight"] == 0.9


@pytest.mark.parametrize("argv", [["tradeoff", "--out", "x", "--weights", "0,1.5"],
                                  ["tradeoff", "--out", "x", "--weights", "0.2,0.2"],
                                  ["train", "--out", "x", "--hardware-weight", "-0.1"],
                                  ["train", "--out", "x", "--hardware-weight", "nan"]])
def test_bad_hardware_weights_are_refused(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and ("hardware_weight must be" in err or "weights repeat" in err), err


def test_twin_wear_check_replays_the_first_evaluation_episodes(monkeypatch):
    """Closed-loop session k plays evaluation episode k: the twin's wear and the surrogate's on
    that episode agree within the surrogate's fit error (held-out relative RMS 8 %, margin 2x).
    On the model's own physics, which the surrogate is fitted to."""
    monkeypatch.delenv("AMECA_SIM_PHYSICS", raising=False)
    from control.closed_loop.session import policy_from
    from control.experiments.studies import _tradeoff_episodes, _twin_wear
    from control.interview.reference import reference_action

    surrogate = _tradeoff_episodes(reference_action, "vector", 2, 7, 0.0)["wear"][0]
    twin = _twin_wear(policy_from("reference"), 1, 7)
    assert abs(twin / surrogate - 1.0) < 0.2
    with pytest.raises(StudyError, match="twin_sessions"):
        from control.experiments.studies import tradeoff

        tradeoff("unused", eval_episodes=2, twin_sessions=3)


def test_hardware_weight_zero_trains_exactly_as_the_paper_reward(tmp_path):
    import csv

    from control.experiments.train import RunConfig, run

    for name, weight in (("none", None), ("zero", 0.0)):
        run(RunConfig(algo="cem", episodes=128, eval_every=64, hardware_weight=weight), tmp_path / name)
    rows = [list(csv.DictReader(open(tmp_path / name / "eval.csv"))) for name in ("none", "zero")]
    assert [r["reward"] for r in rows[0]] == [r["reward"] for r in rows[1]]
    assert [r["episode_return"] for r in rows[0]] == [r["episode_return"] for r in rows[1]]
