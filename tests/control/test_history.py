"""The dict observation's history: what the robot did, what it saw of the turn, the patient's
reaction to its immediacy, and the running means."""

from __future__ import annotations

import numpy as np

from control.interview.batched import BatchedInterviewEnv
from control.interview.spaces import HISTORY_DIM, HISTORY_NAMES, observation_space
from dialogue import patient as pm
from dialogue.turns import ACTION_HIGH, ACTION_LOW

COL = {name: i for i, name in enumerate(HISTORY_NAMES)}


def test_the_history_is_in_the_space_and_starts_empty():
    env = BatchedInterviewEnv(8, observation="dict")
    obs, _ = env.reset(seed=0)
    assert observation_space("dict")["history"].shape == (HISTORY_DIM,) == obs["history"].shape[1:]
    h = obs["history"]
    assert np.all(h[:, :COL["mean_immediacy_reaction"] + 1] == 0.0) and h[:, COL["mean_immediacy"]].max() == 0.0
    # the greeting's own features are the first means
    np.testing.assert_allclose(h[:, COL["mean_onset_latency"]], obs["vector"][:, 0], atol=1e-6)


def test_the_history_remembers_the_executed_action_and_averages_the_turns():
    env = BatchedInterviewEnv(16, observation="dict")
    obs, _ = env.reset(seed=1)
    action = np.array([14.0, 5.0, 0.6, 0.3, 1.0], np.float32)
    onsets = [obs["vector"][:, 0]]
    for _ in range(3):
        obs, *_ = env.step(np.tile(action, (16, 1)))
        onsets.append(obs["vector"][:, 0])
    h = obs["history"]
    np.testing.assert_allclose(h[:, :5], np.tile((action - ACTION_LOW) / (ACTION_HIGH - ACTION_LOW), (16, 1)), atol=1e-6)
    np.testing.assert_allclose(h[:, COL["mean_onset_latency"]], np.mean(onsets, axis=0), atol=1e-5)


def test_an_over_immediate_robot_is_met_with_withdrawal():
    env = BatchedInterviewEnv(256, observation="dict")
    means = {}
    for gain in (0.85, 1.15):
        obs, _ = env.reset(seed=2)
        for _ in range(5):
            obs, *_ = env.step(np.tile([12.0, 6.0, 0.5, 0.4, gain], (256, 1)))
        means[gain] = obs["history"][:, COL["mean_immediacy_reaction"]].mean()
    assert means[1.15] > 0.55 > 0.5 > means[0.85]  # 0.5 means no reaction


def test_the_reaction_is_a_face_reading():
    env = BatchedInterviewEnv(64, observation="dict", modality_dropout=1.0)
    obs, _ = env.reset(seed=3)
    obs, *_ = env.step(np.tile([12.0, 6.0, 0.5, 0.4, 1.15], (64, 1)))
    assert np.all(obs["history"][:, COL["immediacy_reaction"]] == 0.0)
    assert np.all(obs["history"][:, COL["mean_immediacy_reaction"]] == 0.0)


def test_the_reaction_leaves_every_other_draw_of_a_seed_as_it_was():
    vector, full = BatchedInterviewEnv(8), BatchedInterviewEnv(8, observation="dict")
    a, _ = vector.reset(seed=4)
    b, _ = full.reset(seed=4)
    for _ in range(30):  # past an episode boundary
        np.testing.assert_array_equal(a, b["vector"])
        a, ra, *_ = vector.step(np.tile([12.0, 6.0, 0.5, 0.4, 1.0], (8, 1)))
        b, rb, *_ = full.step(np.tile([12.0, 6.0, 0.5, 0.4, 1.0], (8, 1)))
        np.testing.assert_array_equal(ra, rb)


def test_compensation_is_signed_and_stronger_for_wary_patients():
    assert pm.immediacy_reaction(1.15, 0.5, 0.0) > 0 > pm.immediacy_reaction(0.85, 0.5, 0.0)
    assert pm.immediacy_reaction(1.15, 0.5, 1.0) > pm.immediacy_reaction(1.15, 0.5, 0.0)
    assert pm.immediacy_reaction(0.85, 0.5, 1.0) == pm.immediacy_reaction(0.85, 0.5, 0.0)
