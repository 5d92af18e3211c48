"""ameca-sim train: every file written, LastN / Δ as DESIGN.md defines them, determinism,
checkpoints that reload and fail clearly when corrupt."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from control.cli import main
from control.experiments.train import LAST_N, RunConfig, run, summarise
from control.learners.common import load_learner

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_summarise_uses_the_last_120_steps_and_35_step_windows():
    rows = [{"reward": float(i), "coverage": 1.0, "rapport": 0.5, "balance": 0.0, "pace": 1.0, "wasted_wait_s": 0.0,
             "overlap_s": 0.0, "clarification_rate": 0.0, "cut_consistency": 1.0, "backchannel_precision": 1.0}
            for i in range(200)]
    s = summarise(rows)
    assert s["reward"]["last_n"] == pytest.approx(np.mean(np.arange(200)[-LAST_N:]))
    assert s["reward"]["delta"] == pytest.approx(np.mean(np.arange(165, 200)) - np.mean(np.arange(35)))
    assert s["coverage"]["delta"] == 0.0


@pytest.mark.parametrize("algo", ["td3", "ppo", "cem"])
def test_train_cli_writes_every_file(tmp_path, algo, capsys):
    out = tmp_path / algo
    episodes = 256 if algo == "cem" else 64  # CEM finishes 128 episodes (64 candidates x 2) at a time
    args = ["train", "--algo", algo, "--episodes", str(episodes), "--eval-every", str(episodes // 2),
            "--eval-envs", "4", "--out", str(out)]
    if algo == "td3":
        args += ["--observation", "vector", "--envs", "8"]
    assert main(args) == 0
    for name in ("config.json", "train.csv", "eval.csv", "checkpoint.pt", "final.pt", "summary.json", "curve.png"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == episodes and summary["evaluation_steps"] == 3 * 25  # rounds at 0, half, end
    for name in ("reward", "coverage", "rapport", "balance", "pace", "wasted_wait_s", "overlap_s",
                 "clarification_rate", "cut_consistency", "backchannel_precision"):
        assert set(summary["metrics"][name]) == {"last_n", "delta"}
    with open(out / "eval.csv") as f:
        assert len(list(csv.DictReader(f))) == 75
    learner = load_learner(out / "final.pt", algo)
    from control.interview.spaces import DICT_SHAPES

    obs = {k: np.zeros(shape, np.float32) for k, shape in DICT_SHAPES.items()}  # every learner reads the dict layout
    obs["vector"][:], obs["kappa"][:] = 0.5, 1.0
    assert learner.act(obs, explore=False).shape == (5,)
    assert "reward_last_n" in capsys.readouterr().out


def test_same_seed_same_run(tmp_path):
    cfg = RunConfig(algo="ppo", episodes=32, eval_every=16, eval_envs=4, observation="vector", envs=8)
    a, b = run(cfg, tmp_path / "a"), run(cfg, tmp_path / "b")
    assert a["metrics"] == b["metrics"]
    assert (tmp_path / "a" / "eval.csv").read_text() == (tmp_path / "b" / "eval.csv").read_text()


def test_corrupt_or_wrong_checkpoints_fail_clearly(tmp_path, capsys):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00garbage")
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        load_learner(bad)
    with pytest.raises(ValueError, match="does not exist"):
        load_learner(tmp_path / "missing.pt")
    torch.save({"format": "other"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not an ameca-sim learner"):
        load_learner(tmp_path / "other.pt")
    run(RunConfig(algo="cem", episodes=64, eval_every=64, eval_envs=2), tmp_path / "cem")
    with pytest.raises(ValueError, match="is a cem checkpoint, expected td3"):
        load_learner(tmp_path / "cem" / "final.pt", "td3")


def test_bad_options_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["train", "--algo", "sac", "--out", str(tmp_path)])
    assert stop.value.code == 2
    with pytest.raises(SystemExit) as stop:
        main(["train", "--episodes", "0", "--out", str(tmp_path)])
    assert stop.value.code == 2
    with pytest.raises(SystemExit) as stop:
        main(["train", "--modality-dropout", "1.5", "--out", str(tmp_path)])
    assert stop.value.code == 2
