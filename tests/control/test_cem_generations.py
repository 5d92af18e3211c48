"""CEM budgeted in generations: a run performs exactly the generations asked (recorded in its
config.json and summary.json), the paper preset gives CEM at least 30 of them, and every candidate
of a generation meets the same episodes (common random numbers)."""

from __future__ import annotations

import csv
import json
from dataclasses import asdict

import numpy as np
import pytest

from control.experiments.studies import PRESETS, study_runs
from control.experiments.train import RunConfig, cem_batch, cem_options, run
from control.interview.batched import BatchedInterviewEnv
from control.learners.cem import CEM, CEMConfig
from control.learners.common import load_learner

TINY = {"population": 4, "episodes_per_candidate": 2}  # 8 episodes a generation


def test_a_cem_run_performs_exactly_the_generations_asked(tmp_path):
    cfg = RunConfig(algo="cem", generations=3, learner=TINY, eval_every=8, eval_envs=2)
    assert cfg.episodes == 3 * 4 * 2 and RunConfig(**asdict(cfg)) == cfg  # the budget survives a resume's round trip
    summary = run(cfg, tmp_path / "run")
    assert summary["generations"] == 3 and summary["episodes"] == 24
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["run"]["generations"] == 3 and config["run"]["episodes"] == 24
    assert config["learner_config"]["common_episodes"] is True
    with open(tmp_path / "run" / "train.csv", newline="") as f:
        assert [int(float(r["generation"])) for r in csv.DictReader(f)] == [1, 2, 3]
    assert load_learner(tmp_path / "run" / "final.pt").generations == 3
    # one seed reproduces the run
    again = run(cfg, tmp_path / "again")
    assert again["metrics"] == summary["metrics"]
    assert (tmp_path / "again" / "eval.csv").read_text() == (tmp_path / "run" / "eval.csv").read_text()


def test_the_paper_preset_gives_cem_at_least_30_generations_of_common_episodes():
    runs = study_runs(PRESETS["paper"])
    cem = {name: cfg for name, (_, cfg) in runs.items() if cfg.algo == "cem"}
    assert sorted(cem) == [f"cem_s{s}" for s in range(5)]
    for cfg in cem.values():
        options = cem_options(cfg)
        population = CEMConfig(**{k: v for k, v in options.items() if k != "anchor"}).population
        assert cfg.generations == 40 >= 30 and population == 64
        assert options["common_episodes"] is True and 8 <= options["episodes_per_candidate"] <= 16
        assert cem_batch(cfg) == population * options["episodes_per_candidate"] == 1024
        assert cfg.episodes == 40 * 1024
    others = [cfg for _, cfg in runs.values() if cfg.algo != "cem"]
    assert others and all(cfg.episodes == 3000 and cfg.generations is None for cfg in others)
    assert all(cfg.generations == PRESETS["quick"]["cem_generations"]
               for _, cfg in study_runs(PRESETS["quick"]).values() if cfg.algo == "cem")


def test_generations_are_checked():
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="generations"):
            RunConfig(algo="cem", generations=bad)
    with pytest.raises(ValueError, match="CEM budget"):
        RunConfig(algo="td3", generations=3)


def test_cli_generations_is_cem_only(tmp_path, capsys):
    from control.cli import main

    assert main(["train", "--algo", "ppo", "--generations", "2", "--out", str(tmp_path / "r")]) == 2
    assert "CEM budget" in capsys.readouterr().err


class _Recording(BatchedInterviewEnv):
    """The batched env, remembering each reset's seeds and patients."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.resets = []

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed, options=options)
        self.resets.append((seed, np.asarray(info["patient_index"]).copy()))
        return obs, info


def test_every_candidate_of_a_generation_meets_the_same_episodes():
    population, k, generations = 4, 3, 3
    env = _Recording(population * k, observation="vector")
    config = CEMConfig(population=population, episodes_per_candidate=k, common_episodes=True)
    agent = CEM(env.single_observation_space, env.single_action_space.low, env.single_action_space.high, config, 5)
    agent.learn(env, population * k * generations)
    assert agent.generations == generations
    per_generation = [(s, p) for s, p in env.resets if isinstance(s, list)]  # the first reset has one int seed
    assert len(per_generation) == generations
    firsts = []
    for seeds, patients in per_generation:
        seeds, patients = np.asarray(seeds).reshape(population, k), patients.reshape(population, k)
        assert (seeds == seeds[0]).all() and len(set(seeds[0])) == k  # k distinct episodes, the same for all
        assert (patients == patients[0]).all()
        firsts.append(int(seeds[0, 0]))
    assert len(set(firsts)) == generations  # each generation meets new episodes
