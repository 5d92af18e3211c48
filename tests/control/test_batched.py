"""The batched event-level interview: agreement with the single environment, determinism, the
answer bank, and the statistical agreement of the fast engine with the text engine."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from control.interview import answer_bank
from control.interview.batched import BatchedInterviewEnv
from control.interview.env import AmecaInterviewEnv
from control.interview.reference import reference_action
from control.interview.spaces import DICT_SHAPES, MODALITIES, vector_part
from dialogue.turns import RULE_ACTION


def policy(obs) -> np.ndarray:
    """State-dependent, so a mismatch in any observation shows up in the actions too."""
    v = vector_part(obs)
    return np.stack([reference_action(row) for row in v]) if v.ndim == 2 else reference_action(v)


@pytest.mark.parametrize("observation", ["vector", "dict"])
def test_batched_matches_single_environments_episode_after_episode(observation):
    n, seed = 3, 11
    batched = BatchedInterviewEnv(n, observation=observation, modality_dropout=0.2)
    obs_b, _ = batched.reset(seed=seed)
    singles = [AmecaInterviewEnv(observation=observation, modality_dropout=0.2) for _ in range(n)]
    obs_s = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    for step in range(2 * 25):  # two episodes: the autoreset continues each sub-env's generator
        for i in range(n):
            for key in (DICT_SHAPES if observation == "dict" else [None]):
                a = obs_b[key][i] if key else obs_b[i]
                b = obs_s[i][key] if key else obs_s[i]
                np.testing.assert_array_equal(a, b, err_msg=f"step {step} env {i} {key}")
        obs_b, rew_b, term_b, trunc_b, info_b = batched.step(policy(obs_b))
        for i, env in enumerate(singles):
            o, r, term, trunc, info = env.step(policy(obs_s[i]))
            assert r == rew_b[i] and term == term_b[i] and not trunc_b[i]
            np.testing.assert_array_equal(info["metrics"], info_b["metrics"][i])
            if term:
                assert info["screening"]["phq8"]["map_total"] == info_b["phq8_map_total"][i]
                assert info["screening"]["pclc"]["correct"] == info_b["pclc_correct"][i]
                for name in ("phq8", "pclc"):  # the finished episode's truth, not the next patient's
                    assert info["screening"][name]["true_total"] == info_b[f"{name}_true_total"][i]
                    assert info["screening"][name]["correct"] == info_b[f"{name}_correct"][i]
                final = info_b["final_obs"]
                np.testing.assert_array_equal(vector_part(o), vector_part(final)[i])
                o, _ = env.reset()
            obs_s[i] = o


def test_same_seed_same_numbers_and_different_seed_different_numbers():
    def run(seed):
        env = BatchedInterviewEnv(8)
        obs, _ = env.reset(seed=seed)
        out = []
        for _ in range(25):
            obs, reward, *_ = env.step(policy(obs))
            out.append(reward)
        return np.array(out)

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_check_env_on_fast_dict_and_text_engines():
    check_env(AmecaInterviewEnv(observation="dict"), skip_render_check=True)
    check_env(AmecaInterviewEnv(engine="text"), skip_render_check=True)
    assert gym.make("AmecaInterview-v0").unwrapped.engine == "fast"


def test_heldout_split_draws_only_heldout_patients():
    env = BatchedInterviewEnv(64, split="heldout")
    heldout = {p.id for p in env.core.cohort.heldout()}
    _, info = env.reset(seed=0)
    seen = {env.core.cohort.patients[i].id for i in info["patient_index"]}
    obs = None
    for _ in range(25):
        obs, *_ = env.step(np.tile(RULE_ACTION.to_array(), (64, 1)))
    seen |= {env.core.cohort.patients[i].id for i in env.core.patient}
    assert obs is not None and seen <= heldout and len(seen) > 20


def test_modality_dropout_blanks_features_windows_and_kappa():
    env = BatchedInterviewEnv(32, observation="dict", modality_dropout=1.0)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.tile(RULE_ACTION.to_array(), (32, 1)))
    for index in MODALITIES.values():
        assert np.all(obs["vector"][:, list(index)] == 0.0)
    assert np.all(obs["kappa"] == 0.0)
    for key in ("speech", "face", "pose"):
        assert np.all(obs[key] == 0.0)
    kept = BatchedInterviewEnv(32, observation="dict").reset(seed=0)[0]
    # audio is present or not; face and pose read as the share of frames the eye saw the face
    assert np.all(kept["kappa"][:, 0] == 1.0) and np.all(kept["kappa"][:, 1:] > 0.0) and kept["face"].any()


def test_bad_actions_and_options_fail_clearly():
    env = BatchedInterviewEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((2, 5)))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full((2, 5), np.nan))
    with pytest.raises(ValueError, match="unknown option"):
        env.reset(options={"splitt": "train"})
    with pytest.raises(ValueError, match="observation"):
        BatchedInterviewEnv(2, observation="pixels")
    with pytest.raises(ValueError, match="text engine"):
        AmecaInterviewEnv(engine="text", observation="dict")


def test_answer_bank_rebuilds_identically_and_rejects_a_corrupt_file(tmp_path):
    shipped = answer_bank.load()
    cells = answer_bank._cells()[::701]  # a spread of items, kinds, levels, structures
    fresh = answer_bank.build(cells=cells, processes=1, progress=False)
    for cell in cells:
        i = answer_bank.cell_index(*cell)
        for key in ("least", "most", "syllables", "sentence_end", "level"):
            np.testing.assert_array_equal(fresh[key][i], shipped[key][i], err_msg=f"{key} cell {cell}")
    bad = tmp_path / "bank.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="unreadable"):
        answer_bank.load(bad)


def test_fast_engine_agrees_with_the_text_engine_on_average():
    """The bank replaces composing and reading words; the two levels must tell the same story.
    Measured with 200 episodes each (README): rewards within 0.1, metrics within 0.03."""
    n = 60
    for pol in (lambda o: RULE_ACTION.to_array(), reference_action):
        means = {}
        for engine in ("fast", "text"):
            env = AmecaInterviewEnv(engine=engine)
            metrics, returns = [], []
            for ep in range(n):
                obs, _ = env.reset(seed=500 + ep)
                total = 0.0
                for _ in range(25):
                    obs, reward, _, _, info = env.step(pol(obs))
                    total += reward
                    metrics.append(info["metrics"])
                returns.append(total)
            means[engine] = (np.mean(returns), np.mean(metrics, axis=0))
        assert abs(means["fast"][0] - means["text"][0]) < 0.8  # episode returns ~20, SE ~0.2 each
        np.testing.assert_allclose(means["fast"][1], means["text"][1], atol=0.06)
