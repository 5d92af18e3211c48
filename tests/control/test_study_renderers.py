"""`ameca-sim study --train-renderer A B-noise`: every learner x seed trained under each renderer,
the A runs under today's names, the others tagged; tables, the paired comparison and robustness
grouped per learner and training renderer; unknown renderers refused in one line."""

from __future__ import annotations

import json
from functools import partial
from unittest import mock

import pytest

from control.cli import main
from control.experiments.studies import PRESETS, _base, robustness, run_all, study, study_runs


def test_study_runs_name_and_label_by_training_renderer():
    default = study_runs(PRESETS["quick"])
    assert sorted(default) == sorted(f"{a}_s{s}" for a in ("td3", "ppo", "cem") for s in (0, 1))
    assert {label for label, _ in default.values()} == {"TD3", "PPO", "CEM"}
    runs = study_runs(PRESETS["quick"], ("td3",), ("A", "B-noise", "B'-noise"))
    assert {n: (label, cfg.renderer) for n, (label, cfg) in runs.items() if n.endswith("_s0")} == {
        "td3_s0": ("TD3 (A)", "A"), "td3_bnoise_s0": ("TD3 (B-noise)", "B-noise"),
        "td3_bpnoise_s0": ("TD3 (B'-noise)", "B'-noise")}


@pytest.fixture
def smaller_baselines(small_study):
    """The reduced study, its paired comparison's baselines searched once and chosen on 64 episodes."""
    from control.experiments import paired

    select = paired._selection_returns
    with mock.patch.object(paired, "compare", partial(paired.compare, search_seeds=1)), \
            mock.patch.object(paired, "_selection_returns", lambda rows, episodes, seed: select(rows, 64, seed)):
        yield


def test_a_study_under_two_renderers_trains_and_groups_both(tmp_path, smaller_baselines):
    out = tmp_path / "study"
    result = study(out, algos=("cem",), seeds=(0,), episodes=64, jobs=1, train_renderers=("A", "B-noise"))
    for name, renderer in (("cem_s0", "A"), ("cem_bnoise_s0", "B-noise")):
        assert (out / "runs" / name / "summary.json").exists(), name
        config = json.loads((out / "runs" / name / "config.json").read_text())
        assert config["run"]["renderer"] == renderer
        assert config["environment"].get("perception", "A") == renderer
    key = (out / "key_outcomes.md").read_text()
    assert "| CEM (A) | 1 |" in key and "| CEM (B-noise) | 1 |" in key
    assert "| CEM (B-noise) | 1 |" in (out / "heldout_outcomes.md").read_text()
    paired = json.loads((out / "paired.json").read_text())
    assert set(paired["conditions"]) == {"A", "B-noise"}  # every policy played under both feature conditions
    for table in paired["conditions"].values():
        assert {"CEM (A) seed 0", "CEM (B-noise) seed 0"} <= set(table["policies"])
        assert table["pooled"]["CEM (A)"]["policies"] == ["CEM (A) seed 0"]
        assert table["pooled"]["CEM (B-noise)"]["policies"] == ["CEM (B-noise) seed 0"]
    assert "CEM (B-noise) seed 0" in (out / "paired.md").read_text()
    meta = json.loads((out / "study.json").read_text())
    assert meta["train_renderers"] == ["A", "B-noise"] and meta["paired_conditions"] == ["A", "B-noise"]
    assert meta["groups"] == {"CEM (A)": ["cem_s0"], "CEM (B-noise)": ["cem_bnoise_s0"]}
    assert set(result["turn_manager_effects"]) == {"CEM (A)", "CEM (B-noise)"}

    # --resume keeps both finished runs (their configurations differ only by renderer): the study's
    # own grid, rerun with resume=True (run_all, what study() runs first; the tables are as above)
    p, _ = _base("quick", episodes=64, seeds=(0,))
    runs = {n: cfg for n, (_, cfg) in study_runs(p, ("cem",), ("A", "B-noise")).items()}
    stamps = {n: (out / "runs" / n / "summary.json").stat().st_mtime_ns for n in runs}
    kept = []
    assert set(run_all(runs, out, jobs=1, resume=True, log=kept.append)) == set(stamps)
    assert kept == ["cem_s0: finished earlier, kept", "cem_bnoise_s0: finished earlier, kept"]
    assert stamps == {n: (out / "runs" / n / "summary.json").stat().st_mtime_ns for n in stamps}

    # robustness groups the study's runs as the study does
    r = robustness(out, episodes=4, jobs=1)
    assert set(r["results"]) == {"CEM (A)", "CEM (B-noise)"}


def test_unknown_or_repeated_training_renderers_fail_in_one_line(tmp_path, capsys):
    out = tmp_path / "s"
    for values, text in ((["A", "C"], "unknown renderer 'C'"), (["B"], "unknown renderer 'B'"),
                         (["A", "A"], "repeated")):
        assert main(["study", "--out", str(out), "--train-renderer", *values]) == 2
        err = capsys.readouterr().err
        assert text in err and err.count("\n") == 1, err
    assert not out.exists()  # refused before anything was made


def test_the_cli_passes_the_renderers_and_cem_generations_on(tmp_path, capsys):
    from control.experiments import studies

    with mock.patch.object(studies, "study", side_effect=ValueError("stopped here")) as called:
        assert main(["study", "--out", str(tmp_path / "s"), "--train-renderer", "A", "B'-noise",
                     "--cem-generations", "7"]) == 2
    assert "stopped here" in capsys.readouterr().err
    kwargs = called.call_args.kwargs
    assert kwargs["train_renderers"] == ("A", "B'-noise") and kwargs["cem_generations"] == 7
