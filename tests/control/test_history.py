"""The dict observation's history: what the robot did, what it saw of the turn, how the patient's
perceived gaze aversion followed the robot's immediacy, and the running means."""

from __future__ import annotations

import numpy as np

from control.interview.batched import BatchedInterviewEnv, reaction_slope
from control.interview.spaces import HISTORY_DIM, HISTORY_NAMES, HISTORY_TURNS, observation_space
from dialogue.turns import ACTION_HIGH, ACTION_LOW

COL = {name: i for i, name in enumerate(HISTORY_NAMES)}


def test_the_history_is_in_the_space_and_starts_empty():
    env = BatchedInterviewEnv(8, observation="dict")
    obs, _ = env.reset(seed=0)
    assert observation_space("dict")["history"].shape == (HISTORY_DIM,) == obs["history"].shape[1:]
    h = obs["history"]
    assert np.all(h[:, :COL["last_clarification"] + 1] == 0.0) and h[:, COL["mean_immediacy"]].max() == 0.0
    assert np.all(h[:, COL["reaction_estimate"]] == 0.5) and np.all(h[:, COL["share_change"]] == 0.5)
    assert np.all(h[:, COL["offered_1"]:] == 0.0)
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


def test_the_per_turn_record_holds_what_was_offered_and_the_share_perceived_after_it():
    env = BatchedInterviewEnv(16, observation="dict")
    obs, _ = env.reset(seed=5)
    gains = [0.85, 1.15, 1.0]
    shares = []
    for gain in gains:
        obs, *_ = env.step(np.tile([12.0, 6.0, 0.5, 0.4, gain], (16, 1)))
        shares.append(obs["vector"][:, 4])
    going = env.core.t == len(gains)  # not restarted after a crisis hand-over
    h = obs["history"][going]
    offered = (np.array(gains[::-1]) - 0.85) / 0.30
    np.testing.assert_allclose(h[:, [COL[f"offered_{k}"] for k in (1, 2, 3)]], np.tile(offered, (len(h), 1)), atol=1e-6)
    seen = obs["kappa"][going, 1] > 0
    np.testing.assert_allclose(h[seen, COL["share_1"]], shares[-1][going][seen], atol=1e-6)
    np.testing.assert_array_equal(h[:, COL["seen_1"]], seen.astype(np.float32))  # a share of 0 can be a real reading
    assert np.all(h[:, COL[f"offered_{HISTORY_TURNS}"]] == 0.0)


def _estimate_after(env, gains, seed, turns=12):
    obs, _ = env.reset(seed=seed)
    for t in range(turns):
        obs, *_ = env.step(np.tile([12.0, 6.0, 0.5, 0.4, gains[t % 2]], (env.num_envs, 1)))
    return obs["history"][:, COL["reaction_estimate"]] - 0.5


def test_the_reaction_estimate_reads_the_sign_of_the_patients_response_from_perceived_shares():
    """Alternating immediacy: patients who compensate show a positive slope on average, those who
    reciprocate a negative one; a robot that never varies what it offers reads none."""
    env = BatchedInterviewEnv(1024, observation="dict")
    slope = _estimate_after(env, (0.85, 1.15), seed=6)
    true = env.core.P["reaction_slope"]
    assert slope[true > 0.2].mean() > 0.05 > 0.0 > -0.05 > slope[true < -0.2].mean()
    assert np.corrcoef(slope, true)[0, 1] > 0.3
    flat = _estimate_after(env, (1.0, 1.0), seed=6)
    assert np.all(flat == 0.0)


def test_the_response_readings_are_face_readings():
    env = BatchedInterviewEnv(64, observation="dict", modality_dropout=1.0)
    obs, _ = env.reset(seed=3)
    for gain in (0.85, 1.15, 0.85):
        obs, *_ = env.step(np.tile([12.0, 6.0, 0.5, 0.4, gain], (64, 1)))
    h = obs["history"]
    assert np.all(h[:, COL["reaction_estimate"]] == 0.5) and np.all(h[:, COL["share_change"]] == 0.5)
    assert np.all(h[:, [COL[f"share_{k}"] for k in range(1, HISTORY_TURNS + 1)]] == 0.0)
    assert np.all(h[:, [COL[f"seen_{k}"] for k in range(1, HISTORY_TURNS + 1)]] == 0.0)


def test_the_ridge_slope_needs_two_pairs_and_shrinks_toward_zero():
    one = np.array([[1.0, 0.5, 0.3, 0.25, 0.15]])
    assert reaction_slope(one)[0] == 0.0
    o, s = np.array([0.0, 1.0, 0.0, 1.0]), np.array([0.2, 0.4, 0.2, 0.4])
    pairs = np.array([[4.0, o.sum(), s.sum(), (o ** 2).sum(), (o * s).sum()]])
    assert 0.0 < reaction_slope(pairs)[0] < 0.2  # OLS gives 0.2; the prior shrinks it


def test_the_frames_leave_every_other_draw_of_a_seed_as_it_was():
    vector, full = BatchedInterviewEnv(8), BatchedInterviewEnv(8, observation="dict")
    a, _ = vector.reset(seed=4)
    b, _ = full.reset(seed=4)
    for _ in range(30):  # past an episode boundary
        np.testing.assert_array_equal(a, b["vector"])
        a, ra, *_ = vector.step(np.tile([12.0, 6.0, 0.5, 0.4, 1.0], (8, 1)))
        b, rb, *_ = full.step(np.tile([12.0, 6.0, 0.5, 0.4, 1.0], (8, 1)))
        np.testing.assert_array_equal(ra, rb)
